"""One resumable job's folder: the gate train, reproduce, sweep, design and robustness pass.

Each of them keeps its state in a folder (its *state files*: results and checkpoints) and runs
inside :func:`job`, which owns what they share (docs/CLI.md, "Fresh start, --resume and
--overwrite"):

* the folder is checked writable (:func:`~bipedjax.runner.files.check_out_dir`) and locked
  while the job runs (:func:`~bipedjax.runner.files.locked`: one writer, a dead owner's lock
  taken over, an interrupted writer's leftovers removed);
* the fresh-or-resume rule: a fresh job over an earlier run's state files is refused unless
  ``overwrite`` (then they are deleted, holding the lock), and ``resume=True`` on a folder
  holding none of them is refused; ``resume="auto"`` (a job inside another job: sweep's and
  reproduce's trainings) continues what there is and starts what there is not;
* several processes (SPMD, docs/SCALING.md) pass the gate together: where one cannot, every
  process ends (:class:`~bipedjax.runner.distributed.PeerError` in the others) before any
  of them computes.

Two more pieces are the jobs' own, from shared helpers: the fingerprint check of what a resume
reads (:func:`bipedjax.runner.fingerprint.refuse_other_settings`, the one resume-mismatch
message), and atomic results (:func:`bipedjax.runner.files.atomic_write_json`).
"""

from __future__ import annotations

import contextlib
import os
import shutil
from typing import Any, Callable, Iterator, Sequence

from bipedjax.errors import NO_VALUE, ParamError
from bipedjax.runner import distributed
from bipedjax.runner import files

__all__ = [
    "EarlierRunError",
    "NothingToResumeError",
    "check",
    "job",
    "state_found",
]


class EarlierRunError(files.OutDirError):
    """A fresh job into a folder that holds an earlier run's state files (``found``)."""

    def __init__(self, path: str, found: Sequence[str]):
        self.found = list(found)
        super().__init__(
            path,
            f"holds {', '.join(self.found)} of an earlier run: resume continues it, overwrite "
            "deletes it and starts afresh, or use another folder",
        )


class NothingToResumeError(ParamError):
    """``resume=True`` on a folder (``path``) that holds none of the job's ``state`` files."""

    def __init__(self, path: str, state: Sequence[str]):
        self.path, self.state = path, list(state)
        super().__init__(
            "resume",
            NO_VALUE,
            f"{path} holds nothing to resume (none of {', '.join(self.state)}); start without "
            "resume",
        )


def state_found(out_dir: str | os.PathLike, state: Sequence[str]) -> list[str]:
    """The names of ``state`` (files or folders) that ``out_dir`` holds (links included)."""
    return [n for n in state if os.path.lexists(os.path.join(out_dir, n))]


def check(
    out_dir: str | os.PathLike | None,
    state: Sequence[str],
    *,
    resume: bool | str = False,
    overwrite: bool = False,
) -> str | None:
    """The refusals of :func:`job`, reading only (nothing made or touched): for a caller that
    computes before it opens the job. Returns the folder's absolute path (None: no folder)."""
    if not (isinstance(resume, bool) or (isinstance(resume, str) and resume == "auto")):
        raise ParamError("resume", resume, "allowed False, True or 'auto'")
    if not isinstance(overwrite, bool):
        raise ParamError("overwrite", overwrite, "allowed True or False")
    if resume is True and overwrite:
        raise ParamError(
            "overwrite", NO_VALUE, "give resume (continue) or overwrite (start afresh), not both"
        )
    if out_dir is None:
        return None
    out = files.check_out_dir(out_dir)
    found = state_found(out, state)
    if resume is True and not found:
        raise NothingToResumeError(out, state)
    if resume is False and found and not overwrite:
        raise EarlierRunError(out, found)
    return out


@contextlib.contextmanager
def job(
    out_dir: str | os.PathLike | None,
    state: Sequence[str],
    *,
    resume: bool | str = False,
    overwrite: bool = False,
    log: Callable[[str], Any] | None = None,
) -> Iterator[str]:
    """Run a job in ``out_dir``: checked, locked, fresh or resumed by the rule above.

    The refusals (:func:`check`) come before the folder is made or touched; ``overwrite``
    deletes the earlier state files holding the lock. Re-entrant: a job inside another job of
    the same folder shares its lock.

    Args:
      out_dir: the job's folder (made if missing); None: a job without files (nothing checked,
        locked or written; it yields None).
      state: the names of the job's state files and folders in it.
      resume: False (a fresh start), True (continue; the folder must hold some state) or
        "auto" (continue what there is).
      overwrite: with ``resume=False``, delete an earlier run's state files first.
      log: one-line messages (a lock taken over, leftovers removed).

    Yields:
      The folder's absolute path (None without a folder).

    Raises:
      PeerError: another process of a multi-process command could not pass the gate.
      ParamError: ``resume``/``overwrite`` not allowed values or both given;
        :class:`NothingToResumeError` (``resume``); :class:`EarlierRunError` (``out``).
      OutDirError: the folder cannot be written, or another process writes it.
    """
    with contextlib.ExitStack() as held:
        try:
            out = check(out_dir, state, resume=resume, overwrite=overwrite)
            if out is not None:
                held.enter_context(files.locked(out, log=log))
                if resume is False:
                    _clear(out, state, overwrite)
        except Exception:
            distributed.agree(False)  # several processes (SPMD): each knows who could not
            raise
        failed = distributed.agree(True)
        if failed:
            raise distributed.PeerError(failed)
        yield out


def _clear(out: str, state: Sequence[str], overwrite: bool) -> None:
    """Delete the earlier state files for a fresh start (``overwrite``), holding the lock."""
    for name in state_found(out, state):  # again, holding the lock
        if not overwrite:
            raise EarlierRunError(out, [name])
        path = os.path.join(out, name)
        if os.path.isdir(path) and not os.path.islink(path):
            shutil.rmtree(path)
        else:
            os.unlink(path)
