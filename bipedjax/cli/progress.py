"""The progress line of ``train`` and ``reproduce``, on stderr; the Ctrl-C flag it checks.

Python swallows a Ctrl-C that lands in a callback (JAX's gc hook), so the command line's SIGINT
handler also sets :data:`INTERRUPTED`, and every progress report and the end of a command
raise KeyboardInterrupt again while it is set (docs/RELIABILITY.md).
"""

from __future__ import annotations

import math
import sys
import threading
from typing import TextIO

import numpy as np

from bipedjax.runner.training import format_e as _fmt

__all__ = [
    "INTERRUPTED",
    "ProgressBar",
    "check_interrupt",
    "defer_sigint",
    "on_sigint",
    "quiet_interrupts",
]

#: Set by :func:`on_sigint`: a Ctrl-C arrived (it may have been swallowed in a callback).
INTERRUPTED = threading.Event()


def on_sigint(signum, frame) -> None:
    """The command line's SIGINT handler: remember it, then interrupt as Python would."""
    INTERRUPTED.set()
    raise KeyboardInterrupt


def defer_sigint(signum, frame) -> None:
    """SIGINT/SIGTERM of process 0 of several: remembered only, raised at the next progress
    report (a chunk's end, where every process stops with it) or the command's end."""
    INTERRUPTED.set()


def check_interrupt() -> None:
    """Raise KeyboardInterrupt if a Ctrl-C arrived (module docstring)."""
    if INTERRUPTED.is_set():
        raise KeyboardInterrupt


def quiet_interrupts(hook):
    """``sys.unraisablehook`` that drops a KeyboardInterrupt raised in a callback (it is in
    :data:`INTERRUPTED`) and passes everything else to ``hook``."""

    def unraisable(args):
        if not (isinstance(args.exc_type, type) and issubclass(args.exc_type, KeyboardInterrupt)):
            hook(args)

    return unraisable


class ProgressBar:
    """A progress line on stderr after every chunk; call it with an ``optimizers.Progress``.

    On a terminal it redraws one line with ``\\r`` (a bar, the generation, the best E over
    the runs, the mean over the runs of their best E, evaluations/s and the elapsed time);
    otherwise it prints one plain line per chunk. ``quiet=True`` prints nothing.
    :meth:`message` prints a line of its own (the runner's ``log``).
    """

    def __init__(
        self, label: str = "", *, stream: TextIO | None = None, quiet: bool = False, width: int = 24
    ):
        self.label, self.quiet, self.width = label, quiet, width
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._open = False
        self._len = 0

    def __call__(self, p) -> None:
        check_interrupt()
        if self.quiet:
            return
        best = np.asarray(p.best_f, np.float64)
        b = float(np.min(best)) if best.size else math.inf
        m = float(np.mean(best)) if np.all(np.isfinite(best)) else math.inf
        frac = p.generation / max(p.generations, 1)
        fill = int(round(frac * self.width))
        bar = "#" * fill + "." * (self.width - fill)
        text = (
            f"{self.label + ' ' if self.label else ''}[{bar}] gen {p.generation}/"
            f"{p.generations}  best E {_fmt(b)}  mean best E {_fmt(m)}  "
            f"{p.evals_per_s:,.0f} evals/s  {p.elapsed_s:.1f} s"
        )
        if self.tty:
            self.stream.write("\r" + text.ljust(self._len))
            self._len = len(text)
            self._open = p.generation < p.generations
            if not self._open:
                self.stream.write("\n")
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def message(self, text: str) -> None:
        """A line of its own (ends an open bar first)."""
        if not self.quiet:
            self.close()
            self.stream.write(text + "\n")
            self.stream.flush()

    def close(self) -> None:
        """End an unfinished bar line."""
        if self._open and not self.quiet:
            self.stream.write("\n")
            self.stream.flush()
        self._open = False
