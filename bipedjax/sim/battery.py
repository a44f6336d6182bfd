"""The robustness battery: typed, seeded, JSON-able descriptions of disturbed walks.

An :class:`Episode` is one MuJoCo walk of ``steps`` steps of a gait (docs/SIM.md) with one
disturbance: a push on the trunk (a velocity change of the whole robot, cm/s, given as a
short force), or a model mismatch (trunk or link masses, servo stiffness, a servo delay,
friction, a floor tilt), or none. A :class:`Battery` is a named, seeded tuple of episodes;
:func:`battery` makes the named ones ("standard", "quick", "select"), subsets of the standard one
("push,tilt"), seeded random draws (:func:`random_battery`) and reads a JSON file of
episodes. Nothing here needs MuJoCo: :mod:`bipedjax.sim.batch` runs them (docs/ROBUSTNESS.md).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from typing import Any, NamedTuple

import numpy as np
from bipedjax.errors import NO_VALUE, ParamError, refuse_unknown

__all__ = [
    "DIRECTIONS",
    "KINDS",
    "PUSH_PHASES",
    "PUSH_SIZES",
    "Battery",
    "Episode",
    "battery",
    "quick_battery",
    "random_battery",
    "random_pushes",
    "select_battery",
    "standard_battery",
]

#: The disturbances an episode may have.
KINDS = ("nominal", "push", "trunk_mass", "link_mass", "stiffness", "delay", "friction", "tilt")
#: Push directions -> unit (x, y) in the walking frame (x forward, y to the left).
DIRECTIONS = {"forward": (1.0, 0.0), "back": (-1.0, 0.0), "left": (0.0, 1.0), "right": (0.0, -1.0)}
#: The standard battery's push sizes (velocity change of the whole robot, cm/s) and the phases
#: of the step (fraction of Tc) at which a push starts; chosen in docs/ROBUSTNESS.md.
PUSH_SIZES = (5.0, 10.0, 20.0, 30.0, 45.0)
PUSH_PHASES = (0.0, 0.25, 0.5, 0.75)
#: The step in which the standard battery pushes (0-based; the gait has settled by then).
PUSH_STEP = 4
#: Duration of a push's constant force, s.
PUSH_DURATION = 0.05
#: The standard battery's mismatches.
TRUNK_MASS_SCALES = (0.7, 0.85, 1.3, 1.6)
LINK_MASS_DRAWS, LINK_MASS_SPREAD = 4, 0.15  # per-link scales ~ U[1 - spread, 1 + spread]
KP_SCALES = (0.5, 0.75, 1.25, 1.5)
DELAYS = (1, 2)  # control samples Tc / (N - 1)
FRICTIONS = (0.3, 0.5, 0.7)
TILTS_DEG = ((2.0, 0.0), (-2.0, 0.0), (0.0, 2.0), (0.0, -2.0))  # (pitch, roll)
LONG_STEPS = 50  # the long nominal walk
_N_LINKS = 10


def _number(
    name: str,
    v: Any,
    lo: float,
    hi: float = math.inf,
    *,
    lo_open: bool = False,
    unit: str = "",
    owner: str | None = "Episode",
) -> float:
    ok = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
    ok = ok and math.isfinite(float(v)) and (float(v) > lo if lo_open else float(v) >= lo)
    ok = ok and float(v) <= hi
    if not ok:
        bound = f"> {lo:g}" if lo_open else f">= {lo:g}"
        bound += "" if hi == math.inf else f" and <= {hi:g}"
        raise ParamError(name, v, f"allowed a number {bound}{unit}", owner=owner)
    return float(v)


@dataclasses.dataclass(frozen=True)
class Episode:
    """One walk and its disturbance (validated on construction; docs/ROBUSTNESS.md).

    The push acts on the trunk body from ``(push_step + push_phase) Tc`` after the playback
    start, for ``push_duration`` s, with the constant force ``M push_size / push_duration``
    (M the episode's total mass) in ``push_direction`` of the walking frame (the world's x
    forward, y left), so the whole robot's momentum changes by ``M push_size``.
    """

    kind: str = "nominal"
    steps: int = 20
    push_direction: str | None = None  # one of DIRECTIONS (kind "push")
    push_size: float = 0.0  # cm/s, >= 0
    push_phase: float = 0.0  # fraction of the step, [0, 1)
    push_step: int = PUSH_STEP  # the step in which it starts, [0, steps)
    push_duration: float = PUSH_DURATION  # s
    trunk_mass_scale: float = 1.0
    link_mass_scale: tuple[float, ...] = (1.0,) * _N_LINKS  # the 10 links, JOINT_NAMES order
    kp_scale: float = 1.0  # servo stiffness kp (kv unchanged)
    delay_samples: int = 0  # servo delay, control samples of Tc / (N - 1)
    friction: float | None = None  # None: SimConfig.friction
    tilt_deg: tuple[float, float] = (0.0, 0.0)  # floor (pitch: rising ahead, roll: rising left)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ParamError(
                "kind",
                self.kind,
                f"unknown disturbance; allowed: {', '.join(KINDS)}",
                owner="Episode",
            )
        if (
            isinstance(self.steps, bool)
            or not isinstance(self.steps, (int, np.integer))
            or self.steps < 1
        ):
            raise ParamError("steps", self.steps, "allowed an integer >= 1", owner="Episode")
        object.__setattr__(self, "steps", int(self.steps))
        if self.kind == "push" and self.push_direction not in DIRECTIONS:
            raise ParamError(
                "push_direction",
                self.push_direction,
                f"allowed {', '.join(DIRECTIONS)}",
                owner="Episode",
            )
        object.__setattr__(
            self, "push_size", _number("push_size", self.push_size, 0.0, unit=" cm/s")
        )
        object.__setattr__(self, "push_phase", _number("push_phase", self.push_phase, 0.0, 1.0))
        if self.push_phase >= 1.0:
            raise ParamError("push_phase", self.push_phase, "allowed [0, 1)", owner="Episode")
        if (
            isinstance(self.push_step, bool)
            or not isinstance(self.push_step, (int, np.integer))
            or not 0 <= self.push_step < (self.steps if self.kind == "push" else 10**6)
        ):
            raise ParamError(
                "push_step",
                self.push_step,
                f"allowed an integer in [0, {self.steps - 1}] (steps={self.steps})",
                owner="Episode",
            )
        object.__setattr__(self, "push_step", int(self.push_step))
        object.__setattr__(
            self,
            "push_duration",
            _number("push_duration", self.push_duration, 0.0, 1.0, lo_open=True, unit=" s"),
        )
        object.__setattr__(
            self,
            "trunk_mass_scale",
            _number("trunk_mass_scale", self.trunk_mass_scale, 0.0, 10.0, lo_open=True),
        )
        links = tuple(self.link_mass_scale)
        if len(links) != _N_LINKS:
            raise ParamError(
                "link_mass_scale",
                NO_VALUE,
                f"allowed {_N_LINKS} numbers, got {len(links)}",
                owner="Episode",
            )
        object.__setattr__(
            self,
            "link_mass_scale",
            tuple(_number("link_mass_scale", v, 0.0, 10.0, lo_open=True) for v in links),
        )
        object.__setattr__(
            self, "kp_scale", _number("kp_scale", self.kp_scale, 0.0, 10.0, lo_open=True)
        )
        if (
            isinstance(self.delay_samples, bool)
            or not isinstance(self.delay_samples, (int, np.integer))
            or not 0 <= self.delay_samples <= 50
        ):
            raise ParamError(
                "delay_samples",
                self.delay_samples,
                "allowed an integer in [0, 50]",
                owner="Episode",
            )
        object.__setattr__(self, "delay_samples", int(self.delay_samples))
        if self.friction is not None:
            object.__setattr__(
                self, "friction", _number("friction", self.friction, 0.0, 10.0, lo_open=True)
            )
        tilt = tuple(self.tilt_deg)
        if len(tilt) != 2:
            raise ParamError(
                "tilt_deg", self.tilt_deg, "allowed (pitch, roll) in degrees", owner="Episode"
            )
        object.__setattr__(
            self, "tilt_deg", tuple(_number("tilt_deg", v, -30.0, 30.0) for v in tilt)
        )

    @property
    def group(self) -> str:
        """The disturbance class the tables group by ("push forward", "trunk mass", ...)."""
        if self.kind == "push":
            return f"push {self.push_direction}"
        if self.kind == "nominal":
            return "nominal" if self.steps <= LONG_STEPS - 1 else f"nominal {self.steps} steps"
        return {
            "trunk_mass": "trunk mass",
            "link_mass": "link masses",
            "stiffness": "servo stiffness",
            "delay": "servo delay",
            "friction": "friction",
            "tilt": "floor tilt",
        }[self.kind]

    @property
    def label(self) -> str:
        """A short description of this episode."""
        k = self.kind
        if k == "push":
            return (
                f"push {self.push_direction} {self.push_size:g} cm/s at phase "
                f"{self.push_phase:g} of step {self.push_step}"
            )
        if k == "trunk_mass":
            return f"trunk mass x{self.trunk_mass_scale:g}"
        if k == "link_mass":
            return "link masses x[" + " ".join(f"{v:.3f}" for v in self.link_mass_scale) + "]"
        if k == "stiffness":
            return f"servo stiffness x{self.kp_scale:g}"
        if k == "delay":
            return f"servo delay {self.delay_samples} sample(s)"
        if k == "friction":
            return f"friction {self.friction:g}"
        if k == "tilt":
            return f"floor tilt pitch {self.tilt_deg[0]:g} deg, roll {self.tilt_deg[1]:g} deg"
        return f"nominal, {self.steps} steps"

    def to_dict(self) -> dict[str, Any]:
        """JSON-able fields (tuples as lists)."""
        d = dataclasses.asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    @classmethod
    def from_dict(cls, d: Any) -> "Episode":
        """An Episode from :meth:`to_dict`'s form; unknown fields are an error."""
        if not isinstance(d, dict):
            raise ValueError(f"episode: allowed an object of Episode fields, got {d!r:.60}")
        refuse_unknown(d, [f.name for f in dataclasses.fields(cls)], "Episode")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


class Battery(NamedTuple):
    """A named, seeded list of episodes."""

    name: str
    seed: int
    episodes: tuple[Episode, ...]

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (episodes as dicts)."""
        return {
            "name": self.name,
            "seed": self.seed,
            "episodes": [e.to_dict() for e in self.episodes],
        }


def _sizes(push_sizes) -> tuple[float, ...]:
    sizes = tuple(push_sizes)
    if not sizes:
        raise ParamError("push_sizes", (), "allowed one or more numbers >= 0 cm/s")
    return tuple(sorted({_number("push_sizes", v, 0.0, unit=" cm/s", owner=None) for v in sizes}))


def _push_step(steps: int) -> int:
    return min(PUSH_STEP, steps // 2)


def standard_battery(seed: int = 0, steps: int = 20, push_sizes=PUSH_SIZES) -> Battery:
    """The standard battery: pushes in 4 directions x :data:`PUSH_PHASES` x :data:`PUSH_SIZES`
    in step :data:`PUSH_STEP`, the mismatches of the module constants (link masses seeded), the
    undisturbed walk (all of ``steps`` steps) and a nominal walk of max(50, steps) steps;
    ``push_sizes`` (cm/s, each >= 0) replaces :data:`PUSH_SIZES`."""
    ps = _push_step(steps)
    eps = [
        Episode("push", steps, push_direction=d, push_size=s, push_phase=ph, push_step=ps)
        for d in DIRECTIONS
        for s in _sizes(push_sizes)
        for ph in PUSH_PHASES
    ]
    eps += [Episode("trunk_mass", steps, trunk_mass_scale=s) for s in TRUNK_MASS_SCALES]
    rng = np.random.default_rng(seed)
    for _ in range(LINK_MASS_DRAWS):
        scales = rng.uniform(1 - LINK_MASS_SPREAD, 1 + LINK_MASS_SPREAD, _N_LINKS)
        eps.append(Episode("link_mass", steps, link_mass_scale=tuple(float(v) for v in scales)))
    eps += [Episode("stiffness", steps, kp_scale=s) for s in KP_SCALES]
    eps += [Episode("delay", steps, delay_samples=d) for d in DELAYS]
    eps += [Episode("friction", steps, friction=f) for f in FRICTIONS]
    eps += [Episode("tilt", steps, tilt_deg=t) for t in TILTS_DEG]
    eps += [Episode("nominal", steps), Episode("nominal", max(LONG_STEPS, steps))]
    return Battery("standard", int(seed), tuple(eps))


def quick_battery(seed: int = 0, steps: int = 4) -> Battery:
    """A handful of short episodes for tests and CI: the undisturbed walk, a push forward and one
    to the left (the middle size), the heaviest trunk, the longest delay, the least friction,
    a pitched floor and one seeded link-mass draw."""
    ps = min(1, steps - 1)
    mid = PUSH_SIZES[len(PUSH_SIZES) // 2]
    rng = np.random.default_rng(seed)
    links = rng.uniform(1 - LINK_MASS_SPREAD, 1 + LINK_MASS_SPREAD, _N_LINKS)
    return Battery(
        "quick",
        int(seed),
        (
            Episode("nominal", steps),
            Episode(
                "push", steps, push_direction="forward", push_size=mid, push_phase=0.5, push_step=ps
            ),
            Episode(
                "push", steps, push_direction="left", push_size=mid, push_phase=0.25, push_step=ps
            ),
            Episode("trunk_mass", steps, trunk_mass_scale=max(TRUNK_MASS_SCALES)),
            Episode("link_mass", steps, link_mass_scale=tuple(float(v) for v in links)),
            Episode("delay", steps, delay_samples=max(DELAYS)),
            Episode("friction", steps, friction=min(FRICTIONS)),
            Episode("tilt", steps, tilt_deg=TILTS_DEG[0]),
        ),
    )


#: The selection battery's pushes per direction: (size cm/s, phase of the step), and its
#: mismatches (design's select stage, :func:`select_battery`).
SELECT_PUSHES = ((10.0, 0.25), (20.0, 0.75))
SELECT_TRUNK_MASS, SELECT_FRICTION, SELECT_DELAY = 1.3, 0.5, 1


def select_battery(seed: int = 0, steps: int = 6) -> Battery:
    """A fast subset for choosing among candidate gaits (``design``'s select stage): the
    undisturbed walk, per direction the pushes of :data:`SELECT_PUSHES` in step
    min(:data:`PUSH_STEP`, steps // 2), a heavier trunk, less friction and a servo delay
    (:data:`SELECT_TRUNK_MASS` etc.); 12 episodes of ``steps`` steps. Nothing is drawn:
    ``seed`` is only recorded."""
    ps = _push_step(steps)
    eps = [Episode("nominal", steps)]
    eps += [
        Episode("push", steps, push_direction=d, push_size=s, push_phase=ph, push_step=ps)
        for d in DIRECTIONS
        for s, ph in SELECT_PUSHES
    ]
    eps += [
        Episode("trunk_mass", steps, trunk_mass_scale=SELECT_TRUNK_MASS),
        Episode("friction", steps, friction=SELECT_FRICTION),
        Episode("delay", steps, delay_samples=SELECT_DELAY),
    ]
    return Battery("select", int(seed), tuple(eps))


def _check_seed_steps(seed, steps) -> None:
    """A battery's seed (an integer >= 0) and steps (>= 1), by name, before any episode."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParamError("seed", seed, "allowed an integer >= 0")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ParamError("steps", steps, "allowed an integer >= 1")


def _draw_push(rng: np.random.Generator, steps: int, push_step: int) -> Episode:
    """One push of the standard ranges: a uniform direction, size uniform in
    [0, max(PUSH_SIZES)] cm/s, phase uniform in [0, 1) of step ``push_step``."""
    d = list(DIRECTIONS)[int(rng.integers(4))]
    return Episode(
        "push",
        steps,
        push_direction=d,
        push_step=push_step,
        push_size=float(rng.uniform(0, max(PUSH_SIZES))),
        push_phase=float(rng.uniform(0, 1)),
    )


def random_pushes(n: int, seed: int = 0, steps: int = 20, push_step: int | None = None):
    """``n`` pushes drawn (seeded) as :func:`random_battery` draws its pushes, in step
    ``push_step`` (default its own: min(PUSH_STEP, steps // 2)); a tuple of episodes."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ParamError("episodes", n, "allowed an integer >= 1")
    _check_seed_steps(seed, steps)
    rng = np.random.default_rng(seed)
    ps = _push_step(steps) if push_step is None else push_step
    return tuple(_draw_push(rng, steps, ps) for _ in range(int(n)))


def random_battery(n: int, seed: int = 0, steps: int = 20) -> Battery:
    """``n`` episodes drawn (seeded) from the standard ranges: each a uniformly chosen
    disturbance of :data:`KINDS`, its size uniform in the standard battery's range (pushes in
    [0, max(PUSH_SIZES)], phase in [0, 1))."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ParamError("episodes", n, "allowed an integer >= 1")
    _check_seed_steps(seed, steps)
    rng = np.random.default_rng(seed)
    ps = _push_step(steps)
    eps = []
    for _ in range(int(n)):
        k = KINDS[int(rng.integers(len(KINDS)))]
        if k == "push":
            eps.append(_draw_push(rng, steps, ps))
        elif k == "trunk_mass":
            eps.append(Episode(k, steps, trunk_mass_scale=float(rng.uniform(0.7, 1.6))))
        elif k == "link_mass":
            s = rng.uniform(1 - LINK_MASS_SPREAD, 1 + LINK_MASS_SPREAD, _N_LINKS)
            eps.append(Episode(k, steps, link_mass_scale=tuple(float(v) for v in s)))
        elif k == "stiffness":
            eps.append(Episode(k, steps, kp_scale=float(rng.uniform(0.5, 1.5))))
        elif k == "delay":
            eps.append(Episode(k, steps, delay_samples=int(rng.integers(0, 3))))
        elif k == "friction":
            eps.append(Episode(k, steps, friction=float(rng.uniform(0.3, 1.0))))
        elif k == "tilt":
            eps.append(
                Episode(k, steps, tilt_deg=(float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2))))
            )
        else:
            eps.append(Episode(k, steps))
    return Battery(f"random {n}", int(seed), tuple(eps))


def battery(
    spec: str = "standard", seed: int = 0, steps: int = 20, push_sizes=PUSH_SIZES
) -> Battery:
    """The battery ``spec`` names.

    Args:
      spec: "standard", "quick", "select" (:func:`select_battery`), a comma list of
        disturbances (:data:`KINDS`, "push forward" etc.: those episodes of the standard
        battery), or a ``.json`` file (a list of :meth:`Episode.to_dict` objects, or
        ``{"episodes": [...]}``).
      seed: the seed of the random parts (link masses).
      steps: steps of each walk.
      push_sizes: the standard battery's push sizes (cm/s, >= 0).

    Raises:
      ValueError: an unknown name or disturbance, a bad file or episode (one line).
    """
    _check_seed_steps(seed, steps)
    spec = str(spec).strip()
    if spec == "standard":
        return standard_battery(seed, steps, push_sizes)
    if spec == "quick":
        return quick_battery(seed, steps)
    if spec == "select":
        return select_battery(seed, steps)
    if spec.endswith(".json"):
        return _from_file(spec, seed)
    std = standard_battery(seed, steps, push_sizes)
    groups = {e.group for e in std.episodes}
    wanted = [w.strip().replace("_", " ") for w in spec.split(",") if w.strip()]
    alias = {
        "trunk mass": "trunk mass",
        "link mass": "link masses",
        "stiffness": "servo stiffness",
        "delay": "servo delay",
        "tilt": "floor tilt",
    }
    chosen = []
    for w in wanted or [spec]:
        g = alias.get(w, w)
        if g == "push":
            hit = [e for e in std.episodes if e.kind == "push"]
        elif g == "nominal":
            hit = [e for e in std.episodes if e.kind == "nominal"]
        else:
            hit = [e for e in std.episodes if e.group == g]
        if not hit:
            allowed = ["standard", "quick", "select", "FILE.json", "push", *sorted(groups)]
            raise ParamError(
                "battery",
                w,
                f"unknown disturbance; allowed: {', '.join(allowed)} (or a comma list of them)",
            )
        chosen += [e for e in hit if e not in chosen]
    return Battery(spec, int(seed), tuple(chosen))


def _from_file(path: str, seed: int) -> Battery:
    if not os.path.isfile(path):
        raise ParamError("battery", path, "no such file")
    try:
        with open(path) as fh:
            obj = json.load(fh)
    except (OSError, ValueError) as e:
        raise ParamError("battery", path, f"cannot read as JSON ({e})") from None
    rows = obj.get("episodes") if isinstance(obj, dict) else obj
    if not isinstance(rows, list) or not rows:
        raise ParamError(
            "battery", path, 'allowed a non-empty list of episodes (or {"episodes": [...]})'
        )
    try:
        eps = tuple(Episode.from_dict(r) for r in rows)
    except (TypeError, ValueError) as e:
        raise ParamError("battery", path, str(e)) from None
    return Battery(os.path.basename(path), int(seed), eps)
