"""Configuration of the biped, the reference ZMP, the NARX-MLP and the objective.

Every number of MODEL.md §1-7 lives in one frozen dataclass, :class:`Config`.
``Config()`` is the paper's set-up (paper §4: d1 = 5.6, d2 = d3 = 6, d4 = 4, d0 = 9,
w = 6.3 cm, m = 70 g, m0 = 200 g; ZMP knots of eq. 1-2; N = 202, q = 8,
H_ref = 1, lambda = 0.9 of eq. 9-11).

Validation happens in ``__post_init__``, before any compute: a bad value raises
``ValueError`` naming the field, its value and the allowed range. This includes
the reach check of MODEL.md §3: both legs must stay inside d2 + d3 (and outside
|d2 - d3|) for every gait-parameter vector in the box [lo, hi] and every t.

Static (shape-setting) values are ``n_samples``, ``hidden`` and ``accel``; all other
numbers are data (see :meth:`Config.arrays`), so changing a length or a mass
never recompiles the jitted fitness.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from typing import Any

import numpy as np

from bipedjax.narx import weight_dim

__all__ = ["Config", "STATIC_FIELDS", "PARAM_NAMES"]

#: Names of the four gait parameters, in NARX output order (MODEL.md §2).
PARAM_NAMES = ("S", "H", "h", "n")

#: Fields that set shapes or code paths; everything else is traced data.
STATIC_FIELDS = ("n_samples", "hidden", "accel")

_POSITIVE = (
    "d0", "d1", "d2", "d3", "d4", "w", "link_mass", "trunk_mass", "g",
    "t_cycle", "t_dsp", "t_ssp",
)


@dataclasses.dataclass(frozen=True)
class Config:
    """All numbers of the model (MODEL.md §9). Units: cm, s, g; angles in rad.

    Robot (MODEL.md §1): ``d0`` trunk height above the waist, ``d1`` sole to ankle,
    ``d2`` shank, ``d3`` thigh, ``d4`` hip to waist, ``w`` leg spacing,
    ``link_mass`` m of each of the 10 joint links, ``trunk_mass`` m0, ``g`` in cm/s^2.

    Reference ZMP (MODEL.md §6, paper eq. 1-2): ``step`` S, ``x_leave``,
    ``y_leave``, ``x_land``, ``y_land``, ``t_cycle`` Tc, ``t_dsp`` Td,
    ``t_ssp`` Ts, ``n_samples`` N.

    Objective (MODEL.md §7, paper eq. 9-11): ``h_ref``, ``lam``.

    NARX (MODEL.md §5, paper eq. 6-8): ``hidden`` q, ``lo``/``hi`` the bounds of
    the outputs (S, H, h, n).

    ``accel``: ``"fd"`` (executed motion, default) or ``"ad"`` (quasi-static),
    MODEL.md §4.
    """

    d0: float = 9.0
    d1: float = 5.6
    d2: float = 6.0
    d3: float = 6.0
    d4: float = 4.0
    w: float = 6.3
    link_mass: float = 70.0
    trunk_mass: float = 200.0
    g: float = 981.0
    step: float = 9.9
    x_leave: float = -1.2
    y_leave: float = 0.9
    x_land: float = 1.6
    y_land: float = 1.0
    t_cycle: float = 0.9
    t_dsp: float = 0.5
    t_ssp: float = 0.18
    n_samples: int = 202
    h_ref: float = 1.0
    lam: float = 0.9
    hidden: int = 8
    lo: tuple[float, float, float, float] = (6.0, 0.0, 2.0, 0.0)
    hi: tuple[float, float, float, float] = (12.0, 2.5, 4.0, 5.0)
    accel: str = "fd"

    def __post_init__(self) -> None:
        # Normalise the bound tuples (lists and arrays are accepted).
        for name in ("lo", "hi"):
            value = getattr(self, name)
            try:
                tup = tuple(float(v) for v in value)
            except (TypeError, ValueError):
                raise ValueError(
                    f"Config.{name}={value!r}: must be 4 finite numbers (S, H, h, n)"
                ) from None
            if len(tup) != 4:
                raise ValueError(
                    f"Config.{name}={value!r}: must have 4 entries (S, H, h, n), got {len(tup)}"
                )
            object.__setattr__(self, name, tup)
        _validate(self)

    # ------------------------------------------------------------------ views
    @property
    def dim(self) -> int:
        """D, the number of NARX weights: (4 + 1) q + (q + 1) 4 (paper eq. 8)."""
        return weight_dim(self.hidden)

    @property
    def static(self) -> tuple[int, int, str]:
        """The shape-setting part: (n_samples, hidden, accel)."""
        return (self.n_samples, self.hidden, self.accel)

    def arrays(self) -> dict[str, Any]:
        """The traced part: every float field as a float32 NumPy scalar (lo/hi as (4,))."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            if f.name in STATIC_FIELDS:
                continue
            out[f.name] = np.asarray(getattr(self, f.name), dtype=np.float32)
        return out

    def replace(self, **changes: Any) -> "Config":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python view for JSON."""
        d = dataclasses.asdict(self)
        d["lo"] = list(self.lo)
        d["hi"] = list(self.hi)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Config":
        """Inverse of :meth:`to_dict`; unknown keys raise ValueError."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"Config: unknown field(s) {unknown}")
        kw = dict(d)
        for k in ("lo", "hi"):
            if k in kw:
                kw[k] = tuple(kw[k])
        return cls(**kw)


def _fail(name: str, value: Any, allowed: str) -> None:
    raise ValueError(f"Config.{name}={value!r}: allowed {allowed}")


def _validate(c: Config) -> None:
    for f in dataclasses.fields(c):
        v = getattr(c, f.name)
        if f.name in ("lo", "hi"):
            if not all(math.isfinite(x) for x in v):
                _fail(f.name, v, "4 finite numbers")
        elif f.name == "accel":
            if v not in ("fd", "ad"):
                _fail("accel", v, "'fd' or 'ad'")
        elif f.name in ("n_samples", "hidden"):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                _fail(f.name, v, "an integer")
        else:
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
                _fail(f.name, v, "a finite real number")
            if not math.isfinite(float(v)):
                _fail(f.name, v, "a finite real number")
    for name in _POSITIVE:
        if not getattr(c, name) > 0:
            _fail(name, getattr(c, name), "> 0")
    if not c.t_dsp + c.t_ssp < c.t_cycle:
        _fail("t_ssp", c.t_ssp, f"t_dsp + t_ssp < t_cycle = {c.t_cycle} (t_dsp = {c.t_dsp})")
    if c.n_samples < 8:
        _fail("n_samples", c.n_samples, ">= 8")
    if c.hidden < 1:
        _fail("hidden", c.hidden, ">= 1")
    if not 0.0 <= c.lam <= 1.0:
        _fail("lam", c.lam, "[0, 1]")
    for i, pname in enumerate(PARAM_NAMES):
        if not c.lo[i] < c.hi[i]:
            _fail("lo", c.lo, f"lo < hi elementwise; {pname}: lo={c.lo[i]} >= hi={c.hi[i]}")
    _check_reach(c)


def leg_vectors(c: Config, t: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hip-minus-ankle vectors of both legs (MODEL.md §2-3), NumPy.

    Args:
      c: the configuration.
      t: (T,) times in s.
      p: (4,) gait parameters (S, H, h, n).

    Returns:
      (support, swing): each (T, 3), Q - A in cm.
    """
    S, H, h, n = p
    ph = np.pi * t / c.t_cycle
    cc, ss = np.cos(ph), np.sin(ph)
    hip_x, hip_y = -(S / 4) * cc, n * ss
    hip_z = c.d1 + c.d2 + c.d3 - h
    sup = np.stack([hip_x, hip_y, np.full_like(t, hip_z) - c.d1], -1)
    foot_x = -(S / 2) * cc
    lift = H * np.sin(np.pi * (-cc / 2 + 0.5))
    swg = np.stack([hip_x - foot_x, hip_y, hip_z - (c.d1 + lift)], -1)
    return sup, swg


def _check_reach(c: Config) -> None:
    """Refuse bounds whose legs could leave the workspace (MODEL.md §3).

    For fixed t every component of Q - A is affine in p, so |Q - A|^2 is convex in
    p and its maximum over the box is at a corner; the vertical component is affine
    too, so its minimum is at a corner. A dense grid in t (plus the sample times)
    covers the time axis.
    """
    t = np.concatenate([
        np.linspace(0.0, c.t_cycle, 2001),
        np.arange(-2, c.n_samples) * c.t_cycle / (c.n_samples - 1),
    ])
    reach = c.d2 + c.d3
    shortest = abs(c.d2 - c.d3)
    for corner in itertools.product(*zip(c.lo, c.hi)):
        p = np.asarray(corner, dtype=np.float64)
        for leg, v in zip(("support", "swing"), leg_vectors(c, t, p)):
            l = np.sqrt((v ** 2).sum(-1))
            if l.max() > reach * (1 - 1e-6):
                raise ValueError(
                    f"Config.hi={c.hi} / Config.lo={c.lo}: the {leg} leg needs "
                    f"|hip - ankle| = {l.max():.4f} cm at p = {corner}, beyond the reach "
                    f"d2 + d3 = {reach}; allowed: bounds with |hip - ankle| < d2 + d3 "
                    "for every t (lower hi[0] (S) or hi[3] (n), or raise lo[2] (h))"
                )
            if v[:, 2].min() <= shortest + 1e-6:
                raise ValueError(
                    f"Config.hi={c.hi}: the {leg} leg's hip comes within "
                    f"{v[:, 2].min():.4f} cm of its ankle height at p = {corner}; allowed: "
                    f"hip above ankle by more than |d2 - d3| = {shortest} "
                    "(lower hi[1] (H) or hi[2] (h))"
                )
