"""Errors of the command line, named as the user typed them.

The runner raises ``ValueError`` naming the *parameter* (``"pop_size=4: must be >= 6 (...)"``,
``"Config.lam=2.0: allowed [0, 1]"``, ``"resume: ..."``); :func:`from_value_error` turns the
parameter into its flag and the value into what was typed (``"--pop-size 4: must be >= 6
(...)"``). :class:`ArgError` is what the commands raise themselves.
"""

from __future__ import annotations

import errno
import re
from typing import Any

__all__ = ["ArgError", "PARAM_FLAGS", "from_value_error", "os_error_message"]

#: Runner parameter (or Config field) -> command-line flag (``pop_size`` -> ``--pop-size``).
PARAM_FLAGS = {
    name: "--" + name.replace("_", "-")
    for name in (
        "algo",
        "runs",
        "generations",
        "pop_size",
        "seed",
        "chunk",
        "devices",
        "polish_steps",
        "polish_lr",
        "threshold",
        "n_samples",
        "accel",
        "lam",
        "h_ref",
        "out",
        "resume",
        "steps",
        "coordinator",
        "num_processes",
        "process_id",
        "budget_s",
        "starts",
        "speed_limit",
        "margin_weight",
    )
}
PARAM_FLAGS.update(
    f="--F", cr="--CR", f_lo="--f-range", f_hi="--f-range", cr_lo="--cr-range", cr_hi="--cr-range"
)

_MESSAGE = re.compile(r"^(?:Config\.)?([A-Za-z_][\w.]*?)(?:=(.*?))?: (.*)$", re.S)


class ArgError(ValueError):
    """A bad argument, named as on the command line: ``"--pop-size 4: must be >= 6 (...)"``."""

    def __init__(self, flag: str, value: Any, reason: str):
        super().__init__(f"{flag} {value}: {reason}" if value is not None else f"{flag}: {reason}")


def _typed(args, flag: str) -> Any:
    """What the user typed for ``flag`` (None if it is not an option of this command)."""
    v = getattr(args, flag[2:].replace("-", "_"), None)  # --F -> F, --f-range -> f_range
    if isinstance(v, (list, tuple)):
        return " ".join(f"{x:g}" if isinstance(x, float) else str(x) for x in v)
    return v


def from_value_error(err: ValueError, args, *, allowed: set[str] | None = None) -> ArgError | None:
    """The runner's ``err`` as an :class:`ArgError` naming the flag; None if no flag fits.

    Args:
      err: a ``ValueError`` whose message is ``"name=value: reason"`` or ``"name: reason"``.
      args: the parsed command line (for what was typed).
      allowed: parameters that may be named by their flag (default: all of
        :data:`PARAM_FLAGS` that this command has).
    """
    m = _MESSAGE.match(str(err))
    if m is None:
        return None
    name, value, reason = m.groups()
    flag = PARAM_FLAGS.get(name)
    if flag is None or (allowed is not None and name not in allowed):
        return None
    if flag == "--resume":
        return ArgError(flag, None, reason)
    typed = _typed(args, flag)
    if typed is None and flag != "--out":
        return None
    if flag in ("--f-range", "--cr-range"):
        reason = f"{name} {reason}"
    shown = typed if typed is not None else value
    return ArgError(flag, "''" if shown == "" else shown, reason)


def os_error_message(err: OSError, where: str | None, resumable: bool) -> str:
    """One line for an environment failure, with the fix."""
    what = err.strerror or str(err)
    place = err.filename or where
    head = f"cannot write {place}: {what}" if place else what
    fixes = {
        errno.ENOSPC: "the disk is full: free some space or use another --out",
        errno.EDQUOT: "the disk quota is exhausted: free some space or use another --out",
        errno.EFBIG: "the file-size limit is reached (ulimit -f): raise it or use another --out",
        errno.EROFS: "the file system is read-only: use another --out",
        errno.EACCES: "permission denied: use another --out",
        errno.EPERM: "permission denied: use another --out",
        errno.EIO: "an I/O error of the disk: check it, or use another --out",
    }
    fix = fixes.get(err.errno, "check the disk and the folder, or use another --out")
    if resumable:
        fix += ", then rerun with --resume to continue"
    return f"{head} ({fix})"
