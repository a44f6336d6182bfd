"""Errors of the command line, named as the user typed them.

The layers below raise :class:`bipedjax.errors.ParamError` naming the *setting*
(``pop_size``, ``Config.lam``, ``resume``); :func:`from_value_error` turns it into its flag
through :data:`PARAM_FLAGS` and the value into what was typed (``"--pop-size 4: must be >= 6
(...)"``). :class:`ArgError` is what the commands raise themselves.
"""

from __future__ import annotations

import dataclasses
import errno
from typing import Any

from bipedjax.errors import NO_VALUE, ParamError
from bipedjax.model.config import Config
from bipedjax.runner.job import EarlierRunError, NothingToResumeError
from bipedjax.runner.training import OPTIMIZER_SETTINGS

__all__ = ["ArgError", "PARAM_FLAGS", "from_value_error", "os_error_message"]

#: Arguments of the runners (train, design, simulate, sweep, multi-process) with a flag.
_RUNNER_ARGS = (
    "algo",
    "runs",
    "generations",
    "pop_size",
    "seed",
    "chunk",
    "devices",
    "polish_steps",
    "polish_lr",
    "out",
    "resume",
    "overwrite",
    "steps",
    "coordinator",
    "num_processes",
    "process_id",
    "budget_s",
    "starts",
    "episodes",
    "push_sizes",
)


def _flag(dest: str) -> str:
    return "--" + dest.replace("_", "-")


#: Setting -> command-line flag, the one table: every Config field, the runners' arguments and
#: every optimizer parameter (``pop_size`` -> ``--pop-size``, ``f_lo`` -> ``--f-range``). A
#: setting the command has no flag for is reported by what holds it (``--config``).
PARAM_FLAGS = {
    **{f.name: _flag(f.name) for f in dataclasses.fields(Config)},
    **{a: _flag(a) for a in _RUNNER_ARGS},
    **{p: _flag(dest) for dest, (params, _) in OPTIMIZER_SETTINGS.items() for p in params},
}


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
      err: an error of the layers below; only a :class:`~bipedjax.errors.ParamError` names a
        setting (anything else: None).
      args: the parsed command line (for what was typed).
      allowed: settings that may be named by their flag (default: all of
        :data:`PARAM_FLAGS` that this command has).
    """
    if isinstance(err, EarlierRunError):  # the job's rule, in the flags that change it
        return ArgError(
            "--out",
            err.value,
            f"holds {', '.join(err.found)} of an earlier run: --resume continues it, "
            "--overwrite deletes it and starts afresh, or use another folder",
        )
    if isinstance(err, NothingToResumeError):
        return ArgError(
            "--resume",
            None,
            f"{err.path} holds nothing to resume (none of {', '.join(err.state)}); run "
            "without --resume to start",
        )
    if not isinstance(err, ParamError) or err.owner not in (None, "Config"):
        return None
    name, reason = err.name, err.allowed
    flag = PARAM_FLAGS.get(name)
    if flag is None or (allowed is not None and name not in allowed):
        return None
    if err.value is NO_VALUE:
        return ArgError(flag, None, reason)
    typed = _typed(args, flag)
    if typed is None and flag != "--out":
        return None
    if flag in ("--f-range", "--cr-range"):
        reason = f"{name} {reason}"
    shown = typed if typed is not None else err.value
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
