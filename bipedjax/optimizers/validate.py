"""Argument checks for the drivers, done in Python before anything is traced or compiled: every
failure is a ``ValueError`` that names the argument and the allowed range (a
:class:`bipedjax.errors.ParamError` where it concerns one named setting)."""

from __future__ import annotations

import contextlib
import math
from typing import Any

import jax.numpy as jnp
import numpy as np

from bipedjax.errors import ParamError

from .base import Algorithm

__all__ = [
    "INIT_MODES",
    "check_bounds",
    "check_box",
    "check_callback",
    "check_init",
    "check_int",
    "check_pop_size",
    "check_seeds",
    "check_tol",
    "check_x0",
    "params_to_dict",
    "resolve_params",
]


def check_int(name: str, value: Any, minimum: int, why: str = "") -> int:
    """``value`` as an int ``>= minimum`` (bools refused); ``why`` follows the bound in errors."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ParamError(name, value, f"must be an integer >= {minimum}{why}")
    return int(value)


def check_callback(callback: Any):
    """``callback``: None or a callable (of a ``Progress``)."""
    if callback is not None and not callable(callback):
        raise ValueError("callback must be callable or None")
    return callback


def check_seeds(seeds) -> list[int]:
    """``seeds`` as a non-empty list of ints in [0, 2**32)."""
    seeds = list(seeds) if isinstance(seeds, (list, tuple, range, np.ndarray)) else None
    if not seeds:
        raise ValueError("seeds must be a non-empty list of integers in [0, 2**32)")
    out = [check_int(f"seeds[{i}]", s, 0) for i, s in enumerate(seeds)]
    if max(out) >= 2**32:
        raise ValueError(f"seeds must be integers in [0, 2**32), got {max(out)}")
    return out


def check_box(lower, upper) -> tuple[np.ndarray, np.ndarray]:
    """Bounds as two finite ``(D,) float32`` numpy arrays with ``lower < upper``."""
    lo, hi = np.asarray(lower, np.float32), np.asarray(upper, np.float32)
    if lo.ndim != 1 or lo.shape != hi.shape or lo.shape[0] < 1:
        raise ValueError(
            f"lower and upper must both have shape (D,) with D >= 1, got {lo.shape} and {hi.shape}"
        )
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError("lower and upper must be finite")
    if not np.all(lo < hi):
        j = int(np.argmin(hi - lo))
        raise ValueError(f"lower must be < upper in every coordinate; at {j}: {lo[j]} >= {hi[j]}")
    return lo, hi


def check_pop_size(algo: Algorithm, pop_size: Any) -> int:
    """``pop_size`` as an int, at least the algorithm's minimum."""
    return check_int(
        "pop_size", pop_size, algo.min_pop_size, f" for {algo.name!r} ({algo.pop_size_reason})"
    )


def resolve_params(algo: Algorithm, params: Any = None):
    """The algorithm's ``Params``: its defaults, overridden by ``params``.

    Args:
      algo: the algorithm.
      params: None, a mapping of names to numbers, or a ``Params`` NamedTuple.

    Returns:
      ``Params`` of () float32 arrays, each inside ``algo.param_ranges``.

    Raises:
      ParamError: naming the first bad parameter (``"F=3: must lie in [0, 2] for DE"``).
    """
    defaults = algo.default_params()
    values = params_to_dict(defaults)
    label = algo.name.upper()
    given = {} if params is None else params
    given = given._asdict() if hasattr(given, "_asdict") else dict(given)
    for k, v in given.items():
        if k not in values:
            raise ParamError(
                k, v, f"not a parameter of {label} (its parameters: {', '.join(values)})"
            )
        try:
            if isinstance(v, (bool, str, bytes)):
                raise TypeError
            values[k] = float(np.asarray(v))
        except (TypeError, ValueError):
            raise ParamError(k, v, "must be a number") from None
    for k, lo, hi in algo.param_ranges:
        if not lo <= values[k] <= hi:  # NaN too
            raise ParamError(
                k, values[k], f"must lie in [{lo:g}, {hi:g}] for {label}", shown=f"{values[k]:g}"
            )
    for k, v in values.items():
        hi_key = k[:-3] + "_hi"
        if k.endswith("_lo") and v > values[hi_key]:
            raise ParamError(
                k, v, f"must be <= {hi_key} = {values[hi_key]:g} for {label}", shown=f"{v:g}"
            )
    return type(defaults)(**{k: jnp.float32(v) for k, v in values.items()})


def params_to_dict(params: Any) -> dict[str, float]:
    """A ``Params`` NamedTuple as ``{name: float}`` (for metadata and reports)."""
    return {k: float(np.asarray(v)) for k, v in params._asdict().items()}


INIT_MODES = {"random": "random", "lhs": "lhs", "latinhypercube": "lhs"}


def check_tol(name: str, value: Any) -> float:
    """A tolerance as a finite float ``>= 0``."""
    v = math.nan
    with contextlib.suppress(TypeError, ValueError):
        v = float(value)
    if isinstance(value, bool) or not (math.isfinite(v) and v >= 0):
        raise ParamError(name, value, "must be a finite number >= 0")
    return v


def _check_points(name: str, value: Any, lo, hi, shapes: list, expected: str) -> np.ndarray:
    """``value`` of one of ``shapes``, finite, in the box: float32 broadcast to ``shapes[-1]``."""
    a = np.asarray(value, np.float32)
    if a.shape not in shapes:
        raise ValueError(f"{name} must {expected} {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    if np.any(a < lo) or np.any(a > hi):
        raise ValueError(f"{name} must lie inside the box [lower, upper]")
    return np.broadcast_to(a, shapes[-1])


def check_init(init: Any, pop_size: int, lo: np.ndarray, hi: np.ndarray, n_runs: int = 1):
    """``init``: a mode name ("random", "lhs"/"latinhypercube") or a population array.

    Returns:
      The mode ("random" or "lhs"), or the population: float32 (R, NP, D) in the box.
    """
    one, per_run = (pop_size, lo.shape[0]), (n_runs, pop_size, lo.shape[0])
    if not isinstance(init, str):
        return _check_points(
            "init",
            init,
            lo,
            hi,
            [one, per_run],
            f"be a mode name or an array of shape {one} or (R, NP, D) = {per_run}, got shape",
        )
    if init not in INIT_MODES:
        raise ValueError(
            f"init must be one of {sorted(INIT_MODES)} or an array of shape {one}, got {init!r}"
        )
    return INIT_MODES[init]


def check_x0(x0: Any, lo: np.ndarray, hi: np.ndarray, n_runs: int = 1):
    """``x0``: None, or a (D,) / (R, D) point inside the box, as float32 (R, D)."""
    d = lo.shape[0]
    shapes, expected = [(d,), (n_runs, d)], f"have shape ({d},) or (R, D) = ({n_runs}, {d}), got"
    return None if x0 is None else _check_points("x0", x0, lo, hi, shapes, expected)


def check_bounds(
    lower: Any = None, upper: Any = None, bounds: Any = None, dim: Any = None
) -> tuple[np.ndarray, np.ndarray]:
    """The box from SciPy-style arguments, as two (D,) float32 arrays (see ``minimize``).

    Accepts ``lower``/``upper`` as (D,) arrays or scalars (scalars need ``dim``), or
    ``bounds`` as a sequence of D ``(lo, hi)`` pairs (SciPy's form) or an object with
    ``lb``/``ub`` (``scipy.optimize.Bounds``; scalar ``lb``/``ub`` need ``dim``).
    """
    if bounds is not None and (lower is not None or upper is not None):
        raise ValueError("give either bounds or lower/upper, not both")
    if hasattr(bounds, "lb") and hasattr(bounds, "ub"):
        lower, upper = bounds.lb, bounds.ub
    elif bounds is not None:
        try:
            b = np.asarray(bounds, np.float64)
        except (TypeError, ValueError):
            raise ValueError(
                f"bounds must be a sequence of (lo, hi) pairs, got {bounds!r}"
            ) from None
        if b.ndim != 2 or b.shape[1] != 2:
            raise ValueError(f"bounds must be a sequence of D (lo, hi) pairs, got shape {b.shape}")
        lower, upper = b[:, 0], b[:, 1]
    if lower is None or upper is None:
        raise ValueError("give the box: lower and upper, or bounds")
    lo, hi = np.asarray(lower, np.float32), np.asarray(upper, np.float32)
    if dim is not None:
        d = check_int("dim", dim, 1)
        try:
            lo, hi = np.broadcast_to(lo, (d,)).copy(), np.broadcast_to(hi, (d,)).copy()
        except ValueError:
            raise ValueError(
                f"lower and upper must be scalars or have shape (dim,) = ({d},), "
                f"got {lo.shape} and {hi.shape}"
            ) from None
    elif lo.ndim == 0 or hi.ndim == 0:
        if lo.ndim == 0 and hi.ndim == 0:
            raise ValueError("scalar bounds need dim= (the number of coordinates D)")
        lo, hi = np.broadcast_arrays(lo, hi)
    return check_box(lo, hi)
