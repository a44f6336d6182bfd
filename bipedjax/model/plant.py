"""A perturbed plant: the robot the closed loop runs on differs from the planner's.

The NARX (eq. 6) is trained on the planner's model (MODEL.md §1-5); a real robot differs. A
:class:`Plant` changes three things of the closed loop of :func:`bipedjax.model.closed_loop`
(docs/MODEL_NOTES.md, "Perturbed plants"), none of the planner's (the reference, the WPG):

* masses: the real ZMP (eq. 5), the one scored (eq. 9) and fed back, is computed with the
  trunk mass ``m0 * trunk_scale`` and the link masses ``m * link_scale``;
* servo lag: the executed gait parameters follow the commanded ones (the NARX's p(k)) through
  a first-order lag, ``p_exec(k) = lag p(k) + (1 - lag) p_exec(k - 1)``, ``lag`` in (0, 1]
  (1: no lag), ``p_exec(-1) = p*``, the NARX's output at the reference of sample 0 fed
  back unperturbed (the gait the "fd" history of MODEL.md §4 uses, as without a plant); the
  WPG (eq. 3-4) plays ``p_exec``, and E2 and the penalties see it;
* ZMP sensor: the NARX's fed-back input phi(k)[0:2] is the real ZMP of sample
  ``k - 1 - delay`` (``delay`` 0, 1 or 2 samples, the nearest of a float leaf; before sample
  0 the reference of sample 0, as in MODEL.md §5) plus ``(offset_x, offset_y)``, cm.

``Plant()`` is the nominal plant: the loop gives the same bits as without a plant. Leaves are
floats (scalars or rows (M,), one plant per network), so a plant is data, not shape: the
delay selects among three carried samples with ``jnp.where``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from bipedjax.errors import ParamError
from bipedjax.model.narx import narx

__all__ = [
    "PLANT_RANGES",
    "Plant",
    "PlantCarry",
    "check_plant",
    "plant_carry",
    "plant_masses",
    "plant_step",
    "sample_plants",
    "tile_plants",
]

#: The ranges :func:`sample_plants` draws from (uniform; the delay an integer), per field.
PLANT_RANGES = dict(
    trunk_scale=(0.7, 1.6),
    link_scale=(0.85, 1.15),
    lag=(0.5, 1.0),
    offset_x=(-0.5, 0.5),
    offset_y=(-0.5, 0.5),
    delay=(0, 2),
)


class Plant(NamedTuple):
    """The robot the loop runs on; each leaf a float, or rows (M,) (one plant per network).

    Fields: ``trunk_scale``, ``link_scale`` multiply ``Config.trunk_mass``, ``link_mass``
    (> 0); ``lag`` the servo's first-order lag factor in (0, 1] (1: none); ``offset_x``,
    ``offset_y`` the ZMP sensor's offset, cm; ``delay`` its delay in samples, 0..2.
    """

    trunk_scale: float | jax.Array = 1.0
    link_scale: float | jax.Array = 1.0
    lag: float | jax.Array = 1.0
    offset_x: float | jax.Array = 0.0
    offset_y: float | jax.Array = 0.0
    delay: float | jax.Array = 0.0


class PlantCarry(NamedTuple):
    """The loop's carry (:class:`~bipedjax.model.loop.LoopCarry`, ``loop``) plus the plant's
    state: the real ZMP of samples k - 2 and k - 3 (rows (M,), cm) and the executed
    parameters p_exec(k - 1) (4, M), cm."""

    loop: tuple
    zx2: jax.Array
    zy2: jax.Array
    zx3: jax.Array
    zy3: jax.Array
    pe: jax.Array


def check_plant(plant: Plant) -> Plant:
    """``plant`` with leaves as float32 arrays of one shape () or (K,), or ValueError naming
    the field and its allowed range (host values only)."""
    if not isinstance(plant, Plant):
        raise ValueError(f"plant: must be a Plant, got {type(plant).__name__}")
    leaves = [np.asarray(v, np.float64) for v in plant]
    shapes = {v.shape for v in leaves}
    if len(shapes) != 1 or len(next(iter(shapes))) > 1:
        raise ValueError(
            f"plant: leaves must be scalars or rows of one length, got shapes "
            f"{[v.shape for v in leaves]}"
        )
    allowed = dict(
        trunk_scale=("> 0", lambda v: v > 0),
        link_scale=("> 0", lambda v: v > 0),
        lag=("in (0, 1]", lambda v: (v > 0) & (v <= 1)),
        offset_x=("finite, cm", np.isfinite),
        offset_y=("finite, cm", np.isfinite),
        delay=("in [0, 2] samples", lambda v: (v >= 0) & (v <= 2)),
    )
    for name, v in zip(Plant._fields, leaves):
        text, ok = allowed[name]
        if not np.all(np.isfinite(v) & ok(v)):
            bad = v.ravel()[~(np.isfinite(v) & ok(v)).ravel()][0]
            raise ParamError(name, bad, f"must be {text}", owner="plant")
    return Plant(*(jnp.asarray(v, jnp.float32) for v in leaves))


def sample_plants(seed: int, k: int) -> Plant:
    """``k`` plants drawn uniformly from :data:`PLANT_RANGES` (the delay an integer 0..2).

    Args:
      seed: the NumPy seed (the same seed, the same plants).  k: how many (>= 1).

    Returns:
      A :class:`Plant` of float32 rows (k,).
    """
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise ParamError("k", k, "the number of plants must be an integer >= 1")
    rng = np.random.default_rng(seed)
    vals = {}
    for name in Plant._fields:
        lo, hi = PLANT_RANGES[name]
        vals[name] = rng.integers(lo, hi + 1, k) if name == "delay" else rng.uniform(lo, hi, k)
    return Plant(**{n: jnp.asarray(v, jnp.float32) for n, v in vals.items()})


def tile_plants(plants: Plant, m: int) -> Plant:
    """Plants (K,) repeated for m members: rows (m K,), member-major (row i K + j is plant j)."""
    return jax.tree.map(lambda v: jnp.tile(jnp.asarray(v, jnp.float32), m), plants)


def plant_masses(config, plant: Plant) -> tuple:
    """The 7 point masses (MODEL.md §1 order) of ``plant``'s robot, g."""
    m, m0 = config.link_mass * plant.link_scale, config.trunk_mass * plant.trunk_scale
    return (2 * m, m, 2 * m, 2 * m, m, 2 * m, m0)


def plant_carry(init, net, params=None) -> PlantCarry:
    """The plant's initial carry around the loop's ``init``: the real ZMP before sample 0 is
    the reference of sample 0 (init's zx, zy), p_exec(-1) = p* (the NARX at that input
    unperturbed, or ``params[0]``)."""
    p0 = narx(net, (init.zx, init.zy, init.zx, init.zy)) if params is None else params[0]
    return PlantCarry(init, init.zx, init.zy, init.zx, init.zy, p0)


def plant_step(step, net, config, plant: Plant, carry: PlantCarry, xs, p=None):
    """One sample of the loop on ``plant``: the sensed ZMP -> NARX -> lag -> ``step``.

    Args:
      step: the nominal step, ``step(carry, xs, p=, masses=)``
        (:func:`~bipedjax.model.loop.loop_step` bound to net and config).
      net, config: the folded network (or None with ``p``) and the :class:`Config`.
      plant: the :class:`Plant`.  carry: a :class:`PlantCarry`.  xs: this sample's inputs.
      p: None (the NARX), or this sample's commanded (4, M) gait parameters.

    Returns:
      (next carry, (zx, zy (M,) real ZMP, p_exec (4, M), moving coordinates (11, M))).
    """
    base = carry.loop
    d = plant.delay
    sx = jnp.where(d < 0.5, base.zx, jnp.where(d < 1.5, carry.zx2, carry.zx3)) + plant.offset_x
    sy = jnp.where(d < 0.5, base.zy, jnp.where(d < 1.5, carry.zy2, carry.zy3)) + plant.offset_y
    if p is None:
        p = narx(net, (sx, sy, xs.ref[0], xs.ref[1]))
    a = plant.lag
    p = a * p + (1.0 - a) * carry.pe
    new, out = step(base, xs, p=p, masses=plant_masses(config, plant))
    return PlantCarry(new, base.zx, base.zy, carry.zx2, carry.zy2, p), out
