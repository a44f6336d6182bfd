"""A multi-process command under a supervisor: native crashes of JAX's distributed runtime as one
line and status 1 (docs/RELIABILITY.md, "Several processes").

The runtime ends a process natively when a peer is missing, duplicated or killed (``abort`` in
a C++ thread, a page of stack; Python cannot catch it). So the command line runs each process's
command in a child, this module's :func:`supervise` in front: it forwards Ctrl-C and SIGTERM,
passes the child's output through without the runtime's native log lines, stack and gloo's
greeting, and where the child dies by a signal prints ``"<prog>: error: ..."`` with the
runtime's reason and returns 1.
"""

from __future__ import annotations

import ctypes
import os
import re
import signal
import subprocess
import sys
import threading
from typing import Sequence

from bipedjax.runner import distributed

__all__ = ["SUPERVISED", "supervise"]

#: Set in the child's environment: it runs the command itself.
SUPERVISED = "BIPEDJAX_SUPERVISED"
# glog lines (E1223 18:50:02.33 123 file.cc:80] ...), stack frames, absl's signal report
_NATIVE = re.compile(
    r"^(?:[EFWI]\d{4} \d\d:\d\d:\d\d\.\d+\s+\d+ \S+\] |\s+@\s|\*\*\* |PC: @|"
    r"RPC: |Fatal Python error|Aborted|terminate called|Stack \(most recent)"
)


# after a native line, its continuation lines are the runtime's too, up to a line of ours:
# "bipedjax train: error: ...", "EDE: compiling ...", "[2/4] setting", a progress bar
_OURS = re.compile(r"^(?:[\w+\-./]+(?: [\w+\-./]+){0,2}: |\[\d+/\d+\] |\S+ \[[#.]+\] )")
_GLOO = "[Gloo] "
#: The runtime's reason where the coordinator (process 0) is gone.
_LEADER_GONE = "leader task was preempted/died"


def _fatal_reason(line: str) -> str | None:
    """The message of a glog FATAL line, else None."""
    if line[:1] == "F" and _NATIVE.match(line):
        return line.split("] ", 1)[1].strip()
    return None


def _die_with_parent() -> None:
    """In the child (Linux): SIGKILL when the supervisor dies, so that no orphan holds the job."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def supervise(argv: Sequence[str], prog: str) -> int:
    """Run ``bipedjax argv`` in a child (``SUPERVISED`` set) and return its exit status.

    Returns:
      The child's status; 1 (after one line on stderr) where a signal other than the ones
      forwarded to it ended it.
    """
    env = dict(os.environ, **{SUPERVISED: "1"})
    child = subprocess.Popen(
        [sys.executable, "-m", "bipedjax", *argv],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        errors="replace",
        preexec_fn=_die_with_parent,
    )
    forwarded: list[int] = []

    def forward(signum, frame) -> None:
        forwarded.append(signum)
        child.send_signal(signum)

    old = {s: signal.signal(s, forward) for s in (signal.SIGINT, signal.SIGTERM)}
    reason: list[str] = []

    def pump() -> None:
        native = False
        for line in child.stderr:
            fatal = _fatal_reason(line)
            if fatal is not None and not reason:
                reason.append(fatal)
            if _NATIVE.match(line) or line.startswith(_GLOO):
                native = True
            elif not native or _OURS.match(line):
                native = False
                sys.stderr.write(line)
                sys.stderr.flush()

    def pump_out() -> None:  # gloo greets on stdout ("[Gloo] Rank 0 is connected ...")
        for line in child.stdout:
            if not line.startswith(_GLOO):
                sys.stdout.write(line)
                sys.stdout.flush()

    reader = threading.Thread(target=pump, name="bipedjax-stderr", daemon=True)
    reader.start()
    out_reader = threading.Thread(target=pump_out, name="bipedjax-stdout", daemon=True)
    out_reader.start()
    try:
        status = child.wait()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    reader.join(10)
    out_reader.join(10)
    if status >= 0:
        return status
    sig = signal.Signals(-status).name
    if -status in forwarded:
        return 130
    why = reason[0] if reason else f"it ended by {sig}"
    why = why.split("absl::Status: ", 1)[-1].split(" Disable Python buffering")[0].rstrip(". ")
    if _LEADER_GONE in why:  # process 0, which holds the coordination service, has ended
        line = distributed.peer_line(why)
    else:
        line = (
            f"the JAX distributed runtime ended this process ({sig}): {why[:300]}; check that "
            "all processes run, each with its own --process-id"
        )
    print(f"{prog}: error: {line}", file=sys.stderr, flush=True)
    return 1
