"""The configuration: every number of MODEL.md §1-8 in one typed pytree, :class:`Config`.

``Config()`` is the paper's set-up (paper §4, eq. 1-2 and 9-11); its pytree layout and
validation: docs/MODEL_NOTES.md.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from typing import Any

import jax
import numpy as np

from bipedjax.errors import ParamError, refuse_unknown
from bipedjax.memory import available_bytes, estimate_bytes
from bipedjax.model.kinematics import gait_positions, phase
from bipedjax.model.narx import weight_dim

__all__ = ["Config", "STATIC_FIELDS", "PARAM_NAMES", "FLOAT_FIELDS"]

#: Names of the four gait parameters, in NARX output order (MODEL.md §2).
PARAM_NAMES = ("S", "H", "h", "n")

#: Fields that set shapes or code paths (static in the pytree); every other one is a leaf.
STATIC_FIELDS = ("n_samples", "hidden", "accel", "objective")

_CHOICES = {"accel": ("fd", "ad"), "objective": ("paper", "walk")}
# (fields, test, allowed) of the range checks, in the order they run
_RANGES = (
    (("n_samples",), lambda v: v >= 8, "an integer >= 8"),
    (("hidden",), lambda v: v >= 1, "an integer >= 1"),
    (
        (
            "d0",
            "d1",
            "d2",
            "d3",
            "d4",
            "w",
            "link_mass",
            "trunk_mass",
            "g",
            "step",
            "t_cycle",
            "t_dsp",
            "t_ssp",
            "foot_length",
            "foot_width",
        ),
        lambda v: v > 0,
        "> 0",
    ),
    (
        (
            "h_ref",
            "speed_limit",
            "speed_weight",
            "lift_tol",
            "lift_weight",
            "margin_tol",
            "margin_weight",
        ),
        lambda v: v >= 0,
        ">= 0",
    ),
    (("double_support",), lambda v: 0.0 <= v <= 0.9, "[0, 0.9] (a fraction of t_cycle)"),
)

#: The largest float32: every float field is a float32 leaf (MODEL_NOTES.md).
_F32_MAX = float(np.finfo(np.float32).max)

#: The single-support window (1 - double_support) Tc spans at least this many sample intervals.
_MIN_SWING_SAMPLES = 4


@dataclasses.dataclass(frozen=True)
class Config:
    """All numbers of the model (MODEL.md §1-9); units cm, s, g, rad.

    Fields are MODEL.md's symbols (``step`` S, ``t_cycle`` Tc, ``t_dsp`` Td, ``t_ssp`` Ts,
    ``n_samples`` N, ``hidden`` q, ``lo``/``hi`` the bounds of (S, H, h, n), ``link_mass`` m,
    ``trunk_mass`` m0); ``accel``: ``"fd"`` or ``"ad"`` (§4); ``objective`` (``"paper"`` or
    ``"walk"``) and the walk penalties' ``speed_*``, ``lift_*``, ``margin_*``, ``foot_*``
    fields, ``double_support`` (the fraction of Tc with both feet down, 0: the paper's gait):
    docs/MODEL_NOTES.md.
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
    objective: str = "paper"
    speed_limit: float = 350.0
    speed_weight: float = 0.0
    lift_tol: float = 0.5
    lift_weight: float = 0.0
    margin_tol: float = 0.5
    margin_weight: float = 0.0
    foot_length: float = 10.0
    foot_width: float = 6.0
    double_support: float = 0.0

    def __post_init__(self) -> None:
        for name in FLOAT_FIELDS:  # finite Python floats; lo and hi 4-tuples of them
            value = getattr(self, name)
            vector = name in ("lo", "hi")
            try:
                norm = tuple(_real(name, v) for v in value) if vector else _real(name, value)
            except TypeError:
                allowed = "4 finite numbers (S, H, h, n)" if vector else "a finite real number"
                _fail(name, value, allowed)
            if vector and len(norm) != 4:
                raise ParamError(
                    name,
                    value,
                    f"must have 4 entries (S, H, h, n), got {len(norm)}",
                    owner="Config",
                )
            object.__setattr__(self, name, norm)
        for name, allowed in _CHOICES.items():
            if getattr(self, name) not in allowed:
                _fail(name, getattr(self, name), " or ".join(map(repr, allowed)))
        for name in ("n_samples", "hidden"):
            v = getattr(self, name)
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
                _fail(name, v, "an integer")
            object.__setattr__(self, name, int(v))
        for names, test, allowed in _RANGES:
            for name in names:
                if not test(getattr(self, name)):
                    _fail(name, getattr(self, name), allowed)
        dt = self.dt  # each reference phase spans a sample interval
        if not dt <= self.t_dsp <= self.t_cycle - 2 * dt:
            _fail(
                "t_dsp",
                self.t_dsp,
                f"[{dt:.6g}, {self.t_cycle - 2 * dt:.6g}] (one sample "
                f"interval Tc/(N-1) = {dt:.6g} s up to t_cycle = {self.t_cycle} less two)",
            )
        if not dt <= self.t_ssp <= self.t_cycle - self.t_dsp - dt:
            _fail(
                "t_ssp",
                self.t_ssp,
                f"[{dt:.6g}, {self.t_cycle - self.t_dsp - dt:.6g}] (at "
                f"least one sample interval, and t_dsp + t_ssp < t_cycle = {self.t_cycle} "
                f"by one; t_dsp = {self.t_dsp})",
            )
        if (1.0 - self.double_support) * self.t_cycle < _MIN_SWING_SAMPLES * dt * (1 - 1e-9):
            top = 1.0 - _MIN_SWING_SAMPLES / (self.n_samples - 1)
            _fail(
                "double_support",
                self.double_support,
                f"[0, {top:.6g}] (the single support "
                f"(1 - double_support) t_cycle must span {_MIN_SWING_SAMPLES} sample "
                f"intervals Tc/(N-1); n_samples = {self.n_samples})",
            )
        if not 0.0 <= self.lam <= 1.0:
            _fail("lam", self.lam, "[0, 1]")
        lo, hi = self.lo, self.hi
        for i, pname in enumerate(PARAM_NAMES):
            if not lo[i] < hi[i]:
                _fail("lo", list(lo), f"lo < hi elementwise; {pname}: lo = {lo[i]} >= hi = {hi[i]}")
        if lo[1] < 0:
            _fail("lo", list(lo), f"a foot lift H >= 0; lo[1] = {lo[1]}")
        need = estimate_bytes(1, self.dim, self.n_samples)  # before _check_reach's (N,) arrays
        have = available_bytes() if need > 2**30 else None
        if have is not None and need > have:
            _fail(
                "n_samples",
                self.n_samples,
                f"an integer whose arrays fit in memory (about "
                f"{need / 1e9:.3g} GB needed, {have / 1e9:.3g} GB available)",
            )
        _check_reach(self)

    @property
    def dt(self) -> float:
        """The sample interval Tc / (N - 1), s (MODEL.md §4)."""
        return self.t_cycle / (self.n_samples - 1)

    @property
    def dim(self) -> int:
        """D, the number of NARX weights: (4 + 1) q + (q + 1) 4 (paper eq. 8)."""
        return weight_dim(self.hidden)

    def replace(self, **changes: Any) -> "Config":
        """A copy with some fields changed (validated again); a name that is no field raises
        :class:`~bipedjax.errors.UnknownNameError` naming the nearest one."""
        refuse_unknown(changes, _FIELD_NAMES, "Config")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python view for JSON (lo/hi as lists)."""
        d = dataclasses.asdict(self)
        d["lo"], d["hi"] = list(self.lo), list(self.hi)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Config":
        """Inverse of :meth:`to_dict`; an unknown key raises
        :class:`~bipedjax.errors.UnknownNameError` (a ValueError) naming it and the nearest
        field."""
        refuse_unknown(d, _FIELD_NAMES, "Config")
        return cls(**dict(d))


_FIELD_NAMES = tuple(f.name for f in dataclasses.fields(Config))
_dataclass_init = Config.__init__


@functools.wraps(_dataclass_init)
def _init(self, *args, **kwargs) -> None:  # Config(lamm=1): "did you mean 'lam'?"
    refuse_unknown(kwargs, _FIELD_NAMES, "Config")
    _dataclass_init(self, *args, **kwargs)


Config.__init__ = _init

#: The float fields: the pytree's leaves (lo and hi four each), in field order.
FLOAT_FIELDS = tuple(f.name for f in dataclasses.fields(Config) if f.name not in STATIC_FIELDS)


def _leaf(v):
    """A host float as a float32 scalar (lo and hi elementwise); tracers stay as they are."""
    if isinstance(v, tuple):
        return tuple(_leaf(x) for x in v)
    return np.float32(v) if isinstance(v, float) else v


def _flatten(c: Config):
    return (
        tuple(_leaf(getattr(c, n)) for n in FLOAT_FIELDS),
        tuple(getattr(c, n) for n in STATIC_FIELDS),
    )


def _flatten_with_keys(c: Config):
    leaves, aux = _flatten(c)
    return tuple((jax.tree_util.GetAttrKey(n), v) for n, v in zip(FLOAT_FIELDS, leaves)), aux


def _unflatten(aux, leaves) -> Config:
    c = object.__new__(Config)  # no validation: leaves may be tracers or placeholders
    for n, v in zip(FLOAT_FIELDS + STATIC_FIELDS, (*leaves, *aux)):
        object.__setattr__(c, n, v)
    return c


jax.tree_util.register_pytree_with_keys(Config, _flatten_with_keys, _unflatten, _flatten)


def _fail(name: str, value: Any, allowed: str) -> None:
    raise ParamError(name, value, f"allowed {allowed}", owner="Config")


def _real(name: str, v: Any) -> float:
    """A finite real number as a Python float; TypeError if not a number."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise TypeError
    if not math.isfinite(float(v)):
        _fail(name, v, "a finite real number")
    if abs(float(v)) > _F32_MAX:  # a leaf is float32: it would be inf, and every E NaN
        _fail(name, v, f"a real number float32 holds (|x| <= {_F32_MAX:.6g})")
    return float(v)


def _check_reach(c: Config) -> None:
    """Refuse bounds whose legs could leave the workspace (MODEL.md §3, docs/MODEL_NOTES.md)."""
    t = np.concatenate(
        [
            np.linspace(0.0, c.t_cycle, 2001),
            np.arange(-2, c.n_samples) * c.t_cycle / (c.n_samples - 1),
        ]
    )
    ph = phase(t, c, xp=np)
    reach = c.d2 + c.d3
    shortest = abs(c.d2 - c.d3)
    for corner in itertools.product(*zip(c.lo, c.hi)):
        hx, hy, hz, ax, az = gait_positions(ph, np.asarray(corner, np.float64), c)
        legs = {"support": (hx, hy, hz - c.d1), "swing": (hx - ax, hy, hz - az)}
        for leg, (x, y, z) in legs.items():
            l = np.sqrt(x * x + y * y + z * z)
            if l.max() > reach * (1 - 1e-6):
                raise ValueError(
                    f"Config.hi={list(c.hi)} / Config.lo={list(c.lo)}: the {leg} leg needs "
                    f"|hip - ankle| = {l.max():.4f} cm at p = {corner}, beyond the reach "
                    f"d2 + d3 = {reach}; allowed: bounds with |hip - ankle| < d2 + d3 "
                    "for every t (lower hi[0] (S) or hi[3] (n), or raise lo[2] (h)"
                    + (", or lower double_support" if c.double_support > 0 else "")
                    + ")"
                )
            if np.min(z) <= shortest + 1e-6:
                raise ValueError(
                    f"Config.hi={list(c.hi)}: the {leg} leg's hip comes within "
                    f"{np.min(z):.4f} cm of its ankle height at p = {corner}; allowed: "
                    f"hip above ankle by more than |d2 - d3| = {shortest} "
                    "(lower hi[1] (H) or hi[2] (h))"
                )
