"""The ``bipedjax`` command line: ``train``, ``evaluate``, ``reproduce``, ``sweep``, ``design``,
``simulate``, ``robustness`` (docs/CLI.md).

Every argument is checked before any compute: a bad one ends with status 2 and one line
naming it (``bipedjax train: error: --pop-size 4: must be >= 6 (...)``), nothing written; an
environment failure with status 1 and the fix; Ctrl-C with status 130; never a traceback. It
only parses and prints: :mod:`bipedjax.cli.parser` has the flags, :mod:`bipedjax.cli.commands`
the subcommands; :mod:`bipedjax.runner` and :mod:`bipedjax.study` do the work.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import os
import signal
import sys
import tempfile
from typing import Sequence


from bipedjax.cli.errors import PARAM_FLAGS, ArgError, from_value_error, os_error_message
from bipedjax.cli import supervisor
from bipedjax.cli.progress import check_interrupt, defer_sigint, on_sigint, quiet_interrupts
from bipedjax.model.loop import keep_tables_in
from bipedjax.runner import distributed
from bipedjax.runner import files
from bipedjax.runner.fingerprint import first_difference
from bipedjax.xla_setup import configure_cache, configure_cpu
from bipedjax.cli.commands import COMMANDS, EnvironmentFailure
from bipedjax.cli.parser import build_parser

__all__ = ["main", "build_parser"]

#: Commands that run in several processes (--coordinator ...), and those --resume continues.
_MULTIPROCESS = ("train", "reproduce", "sweep")
_RESUMABLE = _MULTIPROCESS + ("design", "robustness")


class _PeerInterrupt(KeyboardInterrupt):
    """A process other than 0 of a command: process 0's Ctrl-C ended the run."""


def _exit_now(status: int, leave: bool = True) -> None:
    """Leave at once (no interpreter shutdown): a compile thread may still run in XLA.
    ``leave``: first leave the processes of a multi-process command (a barrier)."""
    if leave:
        with contextlib.suppress(Exception):
            distributed.leave()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(status)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``bipedjax`` with ``argv`` (default ``sys.argv[1:]``); returns the exit status.

    Called without ``argv`` (the console script), an interrupt ends the process at once with
    status 130: JAX may be compiling on a background thread, and a normal interpreter
    shutdown under it aborts (SIGABRT, status 134).
    """
    standalone = argv is None
    prog = "bipedjax"
    try:
        if standalone:  # a Ctrl-C swallowed in a callback still ends the run (cli.progress);
            # SIGTERM (what SLURM and kill send) ends it the same way: checkpoint kept, lock
            # released, status 130
            signal.signal(signal.SIGINT, on_sigint)
            signal.signal(signal.SIGTERM, on_sigint)
            sys.unraisablehook = quiet_interrupts(sys.unraisablehook)
        parser = build_parser()
        args = parser.parse_args(argv)
        args.argv = [str(a) for a in (sys.argv[1:] if argv is None else argv)]
        prog = f"{parser.prog} {args.command}"
        # a write past ulimit -f: EFBIG, not a core dump (ValueError: not the main thread)
        with contextlib.suppress(AttributeError, ValueError):
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        # one device per core only where runs are sharded; the scheduler flag everywhere
        configure_cpu(None if args.command in _MULTIPROCESS else 1)
        cache = configure_cache()
        if cache is not None:  # the time-only tables of a config too (their trace is costly)
            keep_tables_in(os.path.join(cache, "bipedjax-tables"))
        with _Guard(args, prog) as guard:  # the command in this frame
            guard.status = _command(args, prog)(args)
        status = guard.status
        check_interrupt()
        return status
    except KeyboardInterrupt as err:
        if standalone:
            with contextlib.suppress(Exception):
                signal.signal(signal.SIGINT, signal.SIG_IGN)
                signal.signal(signal.SIGTERM, signal.SIG_IGN)
        hint = "; rerun with --resume to continue" if prog.endswith(_RESUMABLE) else ""
        if not isinstance(err, _PeerInterrupt):  # process 0 says it for all
            print(f"{prog}: interrupted{hint}", file=sys.stderr, flush=True)
        if standalone:
            _exit_now(130)
        return 130


def _cluster(args) -> distributed.Cluster | None:
    """The processes the flags (or SLURM) name (None: one process), checked."""
    flags = {k: PARAM_FLAGS[k] for k in ("coordinator", "num_processes", "process_id")}
    values = {k: getattr(args, k, None) for k in flags}
    given = [k for k, v in values.items() if v is not None]
    if given and len(given) < len(flags):
        missing = [flags[k] for k in flags if k not in given]
        raise ArgError(flags[given[0]], values[given[0]], f"needs {' and '.join(missing)} too")
    return distributed.resolve(**values)  # a ValueError: named by its flag in _guarded


def _join(args, cluster: distributed.Cluster | None) -> bool:
    """Join ``cluster`` before JAX starts; whether several processes run."""
    try:
        return distributed.initialize(cluster, prog=f"bipedjax {args.command}")
    except RuntimeError as e:
        raise EnvironmentFailure(str(e).replace("coordinator=", "--coordinator ", 1)) from None


def _command(args, prog: str):
    """The command to run: in this process or, with --coordinator (or SLURM), in several (under
    the supervisor, or joined to the others and run as SPMD)."""
    if args.command not in _MULTIPROCESS:
        return COMMANDS[args.command]
    cluster = _cluster(args)
    if cluster is not None and not os.environ.get(supervisor.SUPERVISED):
        return lambda a: supervisor.supervise(a.argv, prog)  # native crashes: one line, status 1
    if not _join(args, cluster):
        return COMMANDS[args.command]
    return lambda a: _failed_leave(_guarded(a, prog, lambda b: _spmd(b, prog)))


#: The flags that may differ between the processes of one command (the rest must not).
_PER_PROCESS = ("argv", "out", "quiet", "process_id")


def _settings(args) -> dict:
    """What every process of a command must share: its flags, a file flag by the file's digest."""
    got = {}
    for k, v in sorted(vars(args).items()):
        if k in ("config", "grid") and v is not None and os.path.isfile(v):
            with open(v, "rb") as fh:
                v = "sha256:" + hashlib.sha256(fh.read()).hexdigest()
        if k not in _PER_PROCESS:
            got[k] = v if v is None or isinstance(v, (bool, int, float, str)) else repr(v)
    got["out"] = args.out is not None
    return got


def _spmd(args, prog: str) -> int:
    """Every process runs the command (SPMD, docs/SCALING.md): process 0 in its ``--out``, each
    other in a copy of that folder in a temporary folder of its own (deleted at the end), its
    output held back (but its own error line) and Ctrl-C and SIGTERM left to process 0, which
    stops every process at a chunk's end."""
    main = distributed.is_main()
    ours = _settings(args)
    odd, zero = distributed.differing(ours)
    if odd:
        diff = None if main else first_difference(zero, ours)
        why = f" (here {diff[0]}={diff[2]!r}, process 0: {diff[1]!r})" if diff else ""
        raise ArgError(
            "--process-id",
            args.process_id,
            f"process(es) {', '.join(map(str, odd))} were started with other flags than process "
            f"0{why}; every process needs the same command but --process-id, --out and --quiet",
        )
    data = b""
    if main and args.out is not None:
        with contextlib.suppress(OSError):  # unreadable: the job's gate says so, for all
            data = files.folder_archive(args.out)
    data = distributed.share_bytes(data)
    if main:  # Ctrl-C at a chunk's end, where the others stop with it (not mid-collective)
        signal.signal(signal.SIGINT, defer_sigint)
        signal.signal(signal.SIGTERM, defer_sigint)
        status = _guarded(args, prog, COMMANDS[args.command])
    else:
        status = _as_peer(args, prog, data)
    if status == 0:  # all there at the end: a peer that failed alone after the job's gate
        distributed.agree(True)  # ends this one here at once, not at the shutdown barrier
    return status


def _as_peer(args, prog: str, data: bytes) -> int:
    """A process other than 0: the command in a copy of process 0's folder (``data``)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    held = io.StringIO()
    with tempfile.TemporaryDirectory(prefix=f"bipedjax-process{distributed.process_index()}-") as t:
        copy = argparse.Namespace(**{**vars(args), "quiet": True})  # no progress held back
        if args.out is not None:
            copy.out = os.path.join(t, "out")

        def command(a) -> int:
            if a.out is not None:
                files.unpack_folder(data, a.out)
            return COMMANDS[a.command](a)

        try:
            with contextlib.redirect_stdout(held), contextlib.redirect_stderr(held):
                status = _guarded(copy, prog, command)
        except KeyboardInterrupt:  # process 0's Ctrl-C, which ended its run in the driver
            raise _PeerInterrupt from None
    if status and not distributed.zero_failed():  # process 0 does not speak for this one
        lines = [ln for ln in held.getvalue().splitlines() if ln.startswith(f"{prog}: error: ")]
        for line in lines[-1:]:
            here = f"{prog}: error: process {distributed.process_index()}: "
            print(line.replace(f"{prog}: error: ", here, 1), file=sys.stderr, flush=True)
    return status


def _failed_leave(status: int) -> int:
    """A failed process of several ends at once: JAX's exit hook would wait at the runtime's
    shutdown barrier for peers that may be gone (a killed peer: a second, native abort)."""
    if status:
        _exit_now(status, leave=False)
    return status


#: What to lower when a command runs out of memory (the flags it has).
_MEMORY_HINTS = {
    "train": "use fewer --runs or a smaller --pop-size",
    "reproduce": "use fewer --runs or a smaller --pop-size",
    "sweep": "use fewer runs or a smaller pop_size in --grid",
    "design": "use fewer --runs or --starts",
    "robustness": "use fewer --threads or a smaller --chunk",
}


def _guarded(args, prog: str, command) -> int:
    """``command(args)``'s status, or its error's (:class:`_Guard`)."""
    with _Guard(args, prog) as guard:
        guard.status = command(args)
    return guard.status


class _Guard:
    """``with _Guard(args, prog) as g: g.status = ...``: an error in the block is printed as one
    line and sets ``g.status`` (2: the arguments, 1: the environment or a bug); a context, so
    the command runs in the caller's own frame. Ctrl-C and ``SystemExit`` pass through; with
    ``BIPEDJAX_DEBUG`` set, so do an OSError, a ValueError that names no flag and an internal
    error (:func:`_report`)."""

    def __init__(self, args, prog: str):
        self.args, self.prog, self.status = args, prog, 1

    def __enter__(self) -> _Guard:
        return self

    def __exit__(self, kind, err, tb) -> bool:
        if not isinstance(err, Exception):  # no error, Ctrl-C or SystemExit
            return False
        reported = _report(err, self.args)
        if reported is None:  # BIPEDJAX_DEBUG: the traceback
            return False
        self.status, text = reported
        lines = text.strip().splitlines() or ["?"]
        line = lines[0] + (" (...)" if len(lines) > 1 else "")
        print(f"{self.prog}: error: {line}", file=sys.stderr, flush=True)
        return True


def _report(e: Exception, args) -> tuple[int, str] | None:
    """The status and line of an error of a command (None: raise it, under BIPEDJAX_DEBUG)."""
    debug = bool(os.environ.get("BIPEDJAX_DEBUG"))
    if isinstance(e, ArgError):
        return 2, str(e)
    if isinstance(e, files.WeightsError):
        return 2, f"WEIGHTS: {e}"
    if isinstance(e, ValueError):
        err = from_value_error(e, args)
        gone = None if err is not None else distributed.peer_gone(e)
        if gone:  # a collective whose peer ended
            return 1, gone
        return None if err is None and debug else (2, str(err or e))
    if isinstance(e, (EnvironmentFailure, distributed.PeerError)):
        return 1, str(e)
    if isinstance(e, OSError):
        out = getattr(args, "out", None)
        return None if debug else (1, os_error_message(e, out, args.command in _RESUMABLE))
    if isinstance(e, MemoryError):
        hint = _MEMORY_HINTS.get(
            args.command, "a smaller n_samples in --config, or a machine with more memory"
        )
        return 1, f"out of memory ({hint})"
    gone = distributed.peer_gone(e)
    if gone:  # a collective whose peer ended
        return 1, gone
    if debug:
        return None
    return 1, (
        f"internal error: {type(e).__name__}: {e} (BIPEDJAX_DEBUG=1 shows the traceback; "
        "please report it)"
    )
