"""A memory estimate of a job before anything is allocated, and the refusal of jobs that cannot
fit (docs/RELIABILITY.md, "Sizes"); it depends on nothing, so that the model's
:class:`~bipedjax.model.Config` checks its ``n_samples`` with it too.

Without it, ``--runs 10^8``, ``--pop-size 10^7`` or ``n_samples = 10^9`` grow until the kernel
kills the process (status 137, no message, the folder's lock left behind). The estimate counts
the arrays that scale: per evaluated member its population rows and the closed loop's per-sample
work (both about :data:`MEMBER_FLOATS` floats), and the winners' rollout (:data:`SAMPLE_FLOATS`
floats per sample). It is a model of the order of magnitude, not a measurement: only a job
beyond all the memory there is is refused.
"""

from __future__ import annotations

import contextlib
import os
from typing import Mapping

from bipedjax.errors import ParamError

__all__ = ["MEMBER_FLOATS", "SAMPLE_FLOATS", "available_bytes", "check_fits", "estimate_bytes"]

#: float32 numbers held per evaluated member: 8 per weight (population, trials, donors,
#: archives, their copies) and 8 per sample of the closed loop's step (the scan's rows).
MEMBER_FLOATS = (8, 8)
#: float32 numbers per sample of one kept rollout (ZMP, reference, params, joints, points, ...).
SAMPLE_FLOATS = 64
#: The defaults a size is compared with to say which one is too large (MODEL.md's N).
_DEFAULTS = {"runs": 1, "pop_size": 50, "n_samples": 202}
#: Below this estimate nothing is read from the system (Config() checks it on every replace).
_SMALL = 2**30


def estimate_bytes(members: int, dim: int, n_samples: int) -> int:
    """Bytes the arrays of a job that evaluates ``members`` rows at once need.

    Args:
      members: rows evaluated together (runs x population for train, runs x starts for design,
        1 for a single gait).
      dim, n_samples: the model's D (weights) and N (samples per step).

    Returns:
      ``4 (members (8 D + 8 N) + 64 N)``: an order-of-magnitude estimate (module docstring).
    """
    per_weight, per_sample = MEMBER_FLOATS
    n = int(n_samples)
    return 4 * (int(members) * (per_weight * int(dim) + per_sample * n) + SAMPLE_FLOATS * n)


def available_bytes() -> int | None:
    """Memory this process can still get: ``MemAvailable`` of /proc/meminfo (Linux), else the
    free physical pages (``os.sysconf``); None where neither is known."""
    with contextlib.suppress(OSError, ValueError, StopIteration):
        with open("/proc/meminfo", encoding="ascii") as fh:
            line = next(ln for ln in fh if ln.startswith("MemAvailable:"))
        return int(line.split()[1]) * 1024
    with contextlib.suppress(OSError, ValueError, AttributeError):
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    return None


def _gb(b: float) -> str:
    return f"{b / 1e9:.3g} GB"


def check_fits(
    dim: int,
    n_samples: int,
    *,
    runs: int = 1,
    pop_size: int = 1,
    available: int | None = None,
    names: Mapping[str, str] | None = None,
) -> int:
    """Refuse a job whose arrays need more memory than there is, naming the size to lower.

    Args:
      dim, n_samples: the model's D and N.  runs, pop_size: the job's sizes (members = runs x
        pop_size).  available: bytes available (None: :func:`available_bytes`).
      names: what the caller calls a size, where not its name (design's ``pop_size`` is
        ``starts``): the error names that setting.

    Returns:
      The estimate, bytes.

    Raises:
      ValueError: ``"<size>=<value>: needs about X GB of memory (...), Y GB are available;
        ..."``, naming of runs, pop_size and n_samples the one whose default shrinks the estimate
        most.
    """
    need = estimate_bytes(runs * pop_size, dim, n_samples)
    if need < _SMALL and available is None:
        return need
    have = available_bytes() if available is None else available
    if have is None or need <= have:
        return need
    sizes = {"runs": runs, "pop_size": pop_size, "n_samples": n_samples}

    def without(name: str) -> int:  # the estimate with this size at its default (or lower)
        s = dict(sizes, **{name: min(sizes[name], _DEFAULTS[name])})
        return estimate_bytes(s["runs"] * s["pop_size"], dim, s["n_samples"])

    name = min(sizes, key=without)
    called = {k: (names or {}).get(k, k) for k in sizes}
    raise ParamError(
        called[name],
        sizes[name],
        f"needs about {_gb(need)} of memory ({called['runs']} {runs} x {called['pop_size']} "
        f"{pop_size} members, {called['n_samples']} {n_samples}), {_gb(have)} are available: "
        "lower it",
    )
