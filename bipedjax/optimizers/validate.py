"""Argument checks for the drivers, done in Python before anything is traced or compiled.

Every failure is a ``ValueError`` that names the argument and the allowed range.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import jax.numpy as jnp
import numpy as np

from .base import Algorithm


def check_int(name: str, value: Any, minimum: int) -> int:
    """``value`` as an int ``>= minimum`` (bools refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def check_box(lower, upper) -> tuple[np.ndarray, np.ndarray]:
    """Bounds as two finite ``(D,) float32`` numpy arrays with ``lower < upper``."""
    lo = np.asarray(lower, np.float32)
    hi = np.asarray(upper, np.float32)
    if lo.ndim != 1 or lo.shape != hi.shape or lo.shape[0] < 1:
        raise ValueError(f"lower and upper must both have shape (D,) with D >= 1, got {lo.shape} "
                         f"and {hi.shape}")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError("lower and upper must be finite")
    if not np.all(lo < hi):
        j = int(np.argmin(hi - lo))
        raise ValueError(f"lower must be < upper in every coordinate; at {j}: {lo[j]} >= {hi[j]}")
    return lo, hi


def check_pop_size(algo: Algorithm, pop_size: Any) -> int:
    """``pop_size`` as an int, at least the algorithm's minimum."""
    if isinstance(pop_size, bool) or not isinstance(pop_size, (int, np.integer)) \
            or pop_size < algo.min_pop_size:
        raise ValueError(f"pop_size must be an integer >= {algo.min_pop_size} for {algo.name!r} "
                         f"({algo.pop_size_reason}), got {pop_size!r}")
    return int(pop_size)


def resolve_params(algo: Algorithm, params: Any = None):
    """The algorithm's ``Params`` as float32 scalars: its defaults, overridden by ``params``.

    Args:
      algo: the algorithm.
      params: None, a mapping of names to numbers, or a ``Params`` NamedTuple.

    Returns:
      ``Params`` NamedTuple of () float32 arrays, each inside ``algo.param_ranges``.
    """
    defaults = algo.default_params()
    fields = type(defaults)._fields
    values = {k: float(v) for k, v in defaults._asdict().items()}
    given = {} if params is None else params
    given = given._asdict() if hasattr(given, "_asdict") else dict(given)
    for k, v in given.items():
        if k not in values:
            raise ValueError(f"unknown parameter {k!r} for {algo.name!r}; allowed: "
                             f"{', '.join(fields)}")
        values[k] = float(np.asarray(v))
    for k, lo, hi in algo.param_ranges:
        v = values[k]
        if not (lo <= v <= hi) or math.isnan(v):
            raise ValueError(f"parameter {k} of {algo.name!r} must lie in [{lo}, {hi}], got {v}")
    for k in fields:
        if k.endswith("_lo") and values[k] > values[k[:-3] + "_hi"]:
            raise ValueError(f"parameter {k} must be <= {k[:-3]}_hi, got {values[k]} > "
                             f"{values[k[:-3] + '_hi']}")
    return type(defaults)(**{k: jnp.float32(values[k]) for k in fields})


def params_to_dict(params: Mapping | Any) -> dict[str, float]:
    """A ``Params`` NamedTuple as ``{name: float}`` (for metadata and reports)."""
    return {k: float(np.asarray(v)) for k, v in params._asdict().items()}


INIT_MODES = {"random": "random", "lhs": "lhs", "latinhypercube": "lhs"}


def check_tol(name: str, value: Any) -> float:
    """A tolerance as a finite float ``>= 0``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if isinstance(value, bool) or not (math.isfinite(v) and v >= 0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return v


def _check_points(name: str, a: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    if np.any(a < lo) or np.any(a > hi):
        raise ValueError(f"{name} must lie inside the box [lower, upper]")


def check_init(init: Any, pop_size: int, lo: np.ndarray, hi: np.ndarray, n_runs: int = 1):
    """``init``: a mode name ("random", "lhs"/"latinhypercube") or a population array.

    Returns:
      The mode ("random" or "lhs"), or the population as float32 (NP, D) or (R, NP, D),
      finite and inside the box.
    """
    if isinstance(init, str):
        if init not in INIT_MODES:
            raise ValueError(f"init must be one of {sorted(INIT_MODES)} or an array of shape "
                             f"({pop_size}, {lo.shape[0]}), got {init!r}")
        return INIT_MODES[init]
    a = np.asarray(init, np.float32)
    shapes = [(pop_size, lo.shape[0]), (n_runs, pop_size, lo.shape[0])]
    if a.shape not in shapes:
        raise ValueError(f"init must be a mode name or an array of shape {shapes[0]} or "
                         f"(R, NP, D) = {shapes[1]}, got shape {a.shape}")
    _check_points("init", a, lo, hi)
    return a


def check_x0(x0: Any, lo: np.ndarray, hi: np.ndarray, n_runs: int = 1):
    """``x0``: None, or a (D,) / (R, D) point inside the box, as float32."""
    if x0 is None:
        return None
    a = np.asarray(x0, np.float32)
    d = lo.shape[0]
    if a.shape not in [(d,), (n_runs, d)]:
        raise ValueError(f"x0 must have shape ({d},) or (R, D) = ({n_runs}, {d}), got {a.shape}")
    _check_points("x0", a, lo, hi)
    return a


def check_bounds(lower: Any = None, upper: Any = None, bounds: Any = None,
                 dim: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """The box from SciPy-style arguments, as two (D,) float32 arrays (see ``minimize``).

    Accepts ``lower``/``upper`` as (D,) arrays or scalars (scalars need ``dim``), or
    ``bounds`` as a sequence of D ``(lo, hi)`` pairs (SciPy's form) or an object with
    ``lb``/``ub`` (``scipy.optimize.Bounds``; scalar ``lb``/``ub`` need ``dim``).
    """
    if bounds is not None:
        if lower is not None or upper is not None:
            raise ValueError("give either bounds or lower/upper, not both")
        if hasattr(bounds, "lb") and hasattr(bounds, "ub"):
            lower, upper = bounds.lb, bounds.ub
        else:
            try:
                b = np.asarray(bounds, np.float64)
            except (TypeError, ValueError):
                raise ValueError("bounds must be a sequence of (lo, hi) pairs, got "
                                 f"{bounds!r}") from None
            if b.ndim != 2 or b.shape[1] != 2:
                raise ValueError(f"bounds must be a sequence of D (lo, hi) pairs, got shape "
                                 f"{b.shape}")
            lower, upper = b[:, 0], b[:, 1]
    if lower is None or upper is None:
        raise ValueError("give the box: lower and upper, or bounds")
    lo, hi = np.asarray(lower, np.float32), np.asarray(upper, np.float32)
    if dim is not None:
        d = check_int("dim", dim, 1)
        try:
            lo, hi = np.broadcast_to(lo, (d,)).copy(), np.broadcast_to(hi, (d,)).copy()
        except ValueError:
            raise ValueError(f"lower and upper must be scalars or have shape (dim,) = ({d},), "
                             f"got {lo.shape} and {hi.shape}") from None
    elif lo.ndim == 0 or hi.ndim == 0:
        if lo.ndim == 0 and hi.ndim == 0:
            raise ValueError("scalar bounds need dim= (the number of coordinates D)")
        lo, hi = np.broadcast_arrays(lo, hi)
    return check_box(lo, hi)
