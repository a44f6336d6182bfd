"""The closed loop of one step and its objective (paper eq. 5-11, MODEL.md §4-7).

One kernel, :func:`closed_loop`, scans the samples k for M networks (rows of shape (M,)):
phi(k) -> p(k) (eq. 6) -> gait (eq. 3) -> ZMP(k) (eq. 5) -> phi(k + 1). It is the batched
:func:`fitness` and, padded from M = 1, :func:`rollout`, so ``fitness(w) == rollout(w).E``
bit for bit; padding and barrier: docs/PERFORMANCE.md, docs/ARCHITECTURE.md.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
import pathlib
import platform
import tempfile
import zipfile
from typing import NamedTuple

import jax
import jaxlib
import jax.numpy as jnp
import numpy as np

from bipedjax.model import kinematics as kin
from bipedjax.model.config import Config
from bipedjax.model import plant as pl
from bipedjax.model.narx import Folded, fold, narx, unpack
from bipedjax.model.reference import sample_times, zmp_reference
from bipedjax.model.terms import walk_penalty
from bipedjax.model.zmp import zmp

__all__ = [
    "BLOCK",
    "LoopTables",
    "Rollout",
    "closed_loop",
    "fitness",
    "fitness_fn",
    "gait",
    "keep_tables_in",
    "loop_tables",
    "objective_terms",
    "plant_objective_terms",
    "robust_fitness",
    "robust_loop",
    "rollout",
    "compile_rollout",
    "check_weights",
]

#: Members are evaluated in whole blocks of this many lanes (padding with zeros).
BLOCK = 8


class Rollout(NamedTuple):
    """Result of one closed-loop step (MODEL.md §9), N = n_samples.

    Fields: ``zmp``, ``reference`` (N, 2) real and reference ZMP, cm; ``params`` (N, 4)
    (S, H, h, n), cm; ``theta`` (N, 10) rad; ``points`` (N, 7, 3) cm; ``times`` (N,) s;
    ``E``, ``E1``, ``E2`` () the objective and its terms (eq. 9-11), cm^2.
    """

    zmp: jax.Array
    reference: jax.Array
    params: jax.Array
    theta: jax.Array
    points: jax.Array
    times: jax.Array
    E: jax.Array
    E1: jax.Array
    E2: jax.Array


class LoopInputs(NamedTuple):
    """What the scan of :func:`closed_loop` runs over, per sample k (leading axis N)."""

    ph0: jax.Array  # (N, 4) the four phase factors at t_k
    ph1: jax.Array  # (N, 4) their first time derivative ("ad")
    ph2: jax.Array  # (N, 4) their second time derivative ("ad")
    ref: jax.Array  # (N, 2) reference ZMP, cm


class LoopCarry(NamedTuple):
    """The state carried from sample k - 1 to k (rows (M,))."""

    zx: jax.Array  # (M,) real ZMP x of k - 1, cm
    zy: jax.Array  # (M,) real ZMP y of k - 1, cm
    p1: jax.Array  # (11, M) moving coordinates P_{k-1}, cm
    p2: jax.Array  # (11, M) moving coordinates P_{k-2}, cm
    e1: jax.Array  # (M,) E1 so far, cm^2
    e2: jax.Array  # (M,) E2 so far, cm^2


class LoopTables(NamedTuple):
    """Everything of the closed loop that depends on the config only (time, not weights).

    Fields: ``xs`` the scanned :class:`LoopInputs` (N rows); ``hist`` (4, 2) the phase factors
    at t = -dt and -2 dt (the samples before the first).
    """

    xs: LoopInputs
    hist: jax.Array


@jax.jit
def _tables(config: Config) -> LoopTables:
    t = sample_times(config)
    dt = config.dt
    ref = zmp_reference(config)
    one = jnp.ones_like(t)  # the phase factors (4, N) and two time derivatives, nested jvp
    stacked = lambda u: jnp.stack(kin.phase(u, config))  # noqa: E731
    first = lambda tt: jax.jvp(stacked, (tt,), (one,))  # noqa: E731
    (x0, x1), (_, x2) = jax.jvp(first, (t,), (one,))
    hist = jnp.stack(kin.phase(jnp.stack([-dt, -2.0 * dt]), config))
    return LoopTables(LoopInputs(x0.T, x1.T, x2.T, ref), hist)


_TABLES: dict = {}  # concrete configs' tables (a Config of Python floats is hashable)
_TABLES_DIR: list = [None]  # the folder of keep_tables_in, or None


def keep_tables_in(path: str | os.PathLike | None) -> None:
    """Keep the tables of concrete configs also as files in ``path`` (None: in memory only).

    Tracing the tables' program (the reference spline, the phase factors' nested jvp) costs
    a command about as much as loading all its compiled programs, and JAX's persistent cache
    keeps compilations, not traces; the command line therefore keeps the tables themselves
    beside that cache (docs/CLI.md). A file is named by everything its values depend on: the
    config, this package's model sources, the JAX and jaxlib versions, ``XLA_FLAGS``, the
    backend and the host; one that does not read back as it was written is computed again.

    Args:
      path: a folder (made when the first table is written), or None.
    """
    _TABLES_DIR[0] = None if path is None else os.fspath(path)


@functools.cache
def _sources_digest() -> str:
    """A digest of this package's model sources (what the tables' values are computed by)."""
    h = hashlib.sha256()
    for f in sorted(pathlib.Path(__file__).parent.glob("*.py")):
        h.update(f.name.encode() + b"\0" + f.read_bytes())
    return h.hexdigest()


@functools.cache
def _cpu_features() -> str:
    """A digest of the CPU's model and instruction-set flags where the OS tells them (Linux),
    since XLA compiles for the host's ISA: a cache shared by hosts keeps each one's tables."""
    try:
        text = pathlib.Path("/proc/cpuinfo").read_text()
    except OSError:
        return ""
    keep = sorted(
        {ln for ln in text.splitlines() if ln.split(":")[0].strip() in ("model name", "flags")}
    )
    return hashlib.sha256("\n".join(keep).encode()).hexdigest()[:16]


def _tables_key(config: Config) -> str:
    what = {
        "config": config.to_dict(),
        "model": _sources_digest(),
        "jax": (jax.__version__, jaxlib.__version__),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "backend": (jax.default_backend(), jax.devices()[0].device_kind),
        "host": (platform.machine(), platform.processor(), _cpu_features()),
    }
    return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:32]


def _read_tables(path: str, key: str) -> LoopTables | None:
    """The tables in ``path`` if it holds those of ``key`` (none, damaged, another's: None)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            if str(z["key"]) != key:
                return None
            xs = LoopInputs(*(jnp.asarray(z[name]) for name in LoopInputs._fields))
            return LoopTables(xs, jnp.asarray(z["hist"]))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


def _write_tables(path: str, key: str, tables: LoopTables) -> None:
    """Write ``tables`` atomically (a file that cannot be written costs only a recomputation)."""
    folder, tmp = os.path.dirname(path), None
    try:
        os.makedirs(folder, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            arrays = {k: np.asarray(v) for k, v in tables.xs._asdict().items()}
            np.savez(f, key=np.array(key), hist=np.asarray(tables.hist), **arrays)
        os.replace(tmp, path)
    except OSError:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


def _concrete_tables(config: Config) -> LoopTables:
    """:func:`_tables` of a concrete config, from the folder of :func:`keep_tables_in` if there."""
    folder = _TABLES_DIR[0]
    if folder is None:
        return _tables(config)
    key = _tables_key(config)
    path = os.path.join(folder, f"tables-{key}.npz")
    tables = _read_tables(path, key)
    if tables is None:
        tables = _tables(config)
        _write_tables(path, key, tables)
    return tables


def loop_tables(config: Config) -> LoopTables:
    """The time-only tables of :func:`closed_loop` for ``config`` (MODEL.md §2, §6, eq. 3).

    A program of its own, so that the programs of the loop take the tables as data and do not
    compile the reference spline and the phase factors again; kept per concrete config, in
    memory and, after :func:`keep_tables_in`, on disk.

    Args:
      config: the :class:`Config` (concrete, or traced inside a caller's ``jit``).

    Returns:
      :class:`LoopTables`: ph0, ph1, ph2 (N, 4), ref (N, 2) cm, hist (4, 2).
    """
    try:
        key = hash(config), config
    except TypeError:  # traced or array leaves: no cache
        return _tables(config)
    tables = _TABLES.get(key)
    if tables is None:
        if len(_TABLES) >= 64:
            _TABLES.clear()
        # concrete arrays even inside a caller's jit (a closed-over config): a traced value
        # kept here would leak into the next trace of another shape
        with jax.ensure_compile_time_eval():
            tables = _TABLES[key] = _concrete_tables(config)
    return tables


def loop_setup(
    weights, config: Config, params=None, tables: LoopTables | None = None
) -> tuple[Folded | None, LoopCarry, LoopInputs]:
    """The networks, the initial carry and the scanned inputs of the closed loop.

    Everything that depends on time only (the phase tables of eq. 3 and their derivatives,
    the reference) comes from :func:`loop_tables` for all N samples, and the weights are folded
    for tanh (:func:`~bipedjax.model.narx.fold`) once, so the scan body has no trigonometry.

    Args:
      weights, config, params: as for :func:`closed_loop`.
      tables: :func:`loop_tables` of ``config`` (None: computed here).

    Returns:
      (folded net or None, :class:`LoopCarry`, :class:`LoopInputs`).
    """
    fd = config.accel == "fd"
    xs, hist = loop_tables(config) if tables is None else tables
    ref = xs.ref
    zero = jnp.zeros_like(weights[:, 0] if params is None else params[0, 0])
    rx0, ry0 = ref[0, 0] + zero, ref[0, 1] + zero
    if params is None:
        net = fold(unpack(weights, config.hidden), *param_bounds(config))
        p0 = narx(net, (rx0, ry0, rx0, ry0))
    else:
        net, p0 = None, params[0]
    pm1 = kin.moving_coordinates(hist[:, 0], p0, config, stack_legs=fd)
    pm2 = kin.moving_coordinates(hist[:, 1], p0, config, stack_legs=fd)
    carry = LoopCarry(rx0, ry0, pm1, pm2, zero, zero)
    return net, carry, xs


def param_bounds(config: Config) -> tuple[jax.Array, jax.Array]:
    """The gait parameters' lower bounds and spans (hi - lo), each (4, 1), cm."""
    lo = jnp.stack(config.lo)[:, None]
    return lo, (jnp.stack(config.hi) - jnp.stack(config.lo))[:, None]


def loop_step(
    net: Folded | None, config: Config, carry: LoopCarry, xs: LoopInputs, p=None, masses=None
):
    """One sample of the closed loop (the ``lax.scan`` body of :func:`closed_loop`).

    Args:
      net, config: from :func:`loop_setup`.  carry, xs: the carry and this sample's inputs.
      p: None (the NARX of ``net``), or this sample's (4, M) gait parameters.
      masses: None (the config's), or the 7 point masses of the real ZMP (a plant's), g.

    Returns:
      (next carry, (zx, zy (M,), p (4, M), moving coordinates (11, M))).
    """
    ph0, ph1, ph2, rk = xs
    if p is None:
        p = narx(net, (carry.zx, carry.zy, rk[0], rk[1]))
    if config.accel == "fd":
        dt = config.dt
        pos = kin.moving_coordinates(ph0, p, config, stack_legs=True)
        acc = (pos - 2.0 * carry.p1 + carry.p2) * (1.0 / (dt * dt))
    else:
        g = lambda tau: kin.moving_coordinates(ph0 + tau * ph1 + 0.5 * tau * tau * ph2, p, config)  # noqa: E731
        tau0, one = jnp.zeros_like(ph0[0]), jnp.ones_like(ph0[0])
        dg = lambda tau: jax.jvp(g, (tau,), (one,))  # noqa: E731
        (pos, _), (_, acc) = jax.jvp(dg, (tau0,), (one,))
    zx, zy = zmp(kin.mass_points(pos, config), kin.point_accelerations(acc), config, masses)
    ex, ey = rk[0] - zx, rk[1] - zy
    dh = p[1] - config.h_ref
    carry = LoopCarry(zx, zy, pos, carry.p1, carry.e1 + (ex * ex + ey * ey), carry.e2 + dh * dh)
    return carry, (zx, zy, p, pos)


def closed_loop(
    weights,
    config: Config,
    keep: bool = False,
    params=None,
    plant=None,
    tables: LoopTables | None = None,
):
    """The closed loop of one step for M networks (MODEL.md §4-7).

    Args:
      weights: (M, D) float32 weight vectors, or None with ``params``.
      config: the :class:`Config` (``objective="walk"`` adds :mod:`~bipedjax.model.terms`).
      keep: also return the per-sample trajectories.
      params: None, or (N, 4, M) gait parameters replacing the NARX's at every sample.
      plant: None (the planner's own robot), or a :class:`~bipedjax.model.plant.Plant` whose
        leaves are scalars or rows (M,): the robot the real ZMP is computed on, its servo lag
        and ZMP sensor (:func:`~bipedjax.model.plant.plant_step`); ``Plant()`` gives the same
        bits as None. The trajectories' params are then the executed ones.
      tables: :func:`loop_tables` of ``config`` (None: computed inside, as part of the caller's
        program).

    Returns:
      (terms (M, 3) [E, E1, E2] cm^2, E +inf where it or a weight is not finite; traj None
      or (zx, zy (N, M), params (N, 4, M), moving (N, 11, M))).
    """
    net, init, xs = loop_setup(weights, config, params, tables)
    walk = config.objective == "walk"

    step = functools.partial(loop_step, net, config)
    if plant is not None:  # the plant's carry wraps the nominal one
        init = pl.plant_carry(init, net, params)
        step = functools.partial(pl.plant_step, step, net, config, plant)

    def body(carry, x_p):  # params None: an empty pytree, so p is None (the NARX runs)
        carry, out = step(carry, *x_p)
        return carry, (out if keep or walk else None)

    last, traj = jax.lax.scan(body, init, (xs, params))
    last = last if plant is None else last.loop
    e1, e2 = last.e1, last.e2
    e = config.lam * e1 + (1.0 - config.lam) * e2
    if walk:
        zx, zy, p_k, _ = traj
        t = sample_times(config)[:, None]
        theta = kin.joint_angles(kin.phase(t, config), jnp.moveaxis(p_k, 1, 0), config)
        e = e + walk_penalty(theta, zx, zy, p_k[:, 0], xs.ref, e2, config)
    given = weights if params is None else params.reshape(-1, params.shape[-1]).T
    ok = jnp.isfinite(e) & jnp.all(jnp.isfinite(given), axis=1)
    e = jnp.where(ok, e, jnp.inf)
    return jnp.stack([e, e1, e2], -1), traj


def _pad(flat: jax.Array) -> jax.Array:
    pad = (-flat.shape[0]) % BLOCK
    return jnp.concatenate([flat, jnp.zeros((pad, flat.shape[1]), flat.dtype)]) if pad else flat


def check_weights(weights, dim: int) -> jax.Array:
    """Weights as a float32 array whose last axis is D, or ValueError naming the problem."""
    dtype = weights.dtype if isinstance(weights, jax.Array) else np.asarray(weights).dtype
    if dtype.kind not in "fiu":
        raise ValueError(f"weights: must be real numbers, got dtype {dtype}")
    w = jnp.asarray(weights, dtype=jnp.float32)
    if w.ndim == 0 or w.shape[-1] != dim:
        raise ValueError(
            f"weights: last axis must have length D = {dim}, got shape {tuple(w.shape)}"
        )
    return w


def _terms(weights: jax.Array, config: Config, tables: LoopTables, e_only: bool) -> jax.Array:
    """[E, E1, E2] (..., 3), or E (...,) with ``e_only``, of (..., D) weights: closed_loop on
    their rows, padded to blocks; the body of the compiled kernels below. The weights are
    checked here (at trace time: no operation) for :func:`fitness_fn`'s callers, who reach
    it without :func:`fitness`."""
    w = check_weights(weights, config.dim)
    config = jax.lax.optimization_barrier(config)  # docs/PERFORMANCE.md
    flat = w.reshape((-1, w.shape[-1]))
    terms = closed_loop(_pad(flat), config, tables=tables)[0][: flat.shape[0]]
    return terms[:, 0].reshape(w.shape[:-1]) if e_only else terms.reshape(w.shape[:-1] + (3,))


#: :func:`_terms` compiled: all three terms, and E alone (the objective :func:`fitness_fn` binds).
_terms_kernel = jax.jit(functools.partial(_terms, e_only=False))
_fitness_kernel = jax.jit(functools.partial(_terms, e_only=True))


def objective_terms(
    weights, config: Config = Config(), tables: LoopTables | None = None
) -> jax.Array:
    """[E, E1, E2] (eq. 9-11) for weights of shape (..., D); returns (..., 3), cm^2.

    ``tables``: :func:`loop_tables` of ``config`` (None: looked up or computed).
    """
    w = check_weights(weights, config.dim)
    return _terms_kernel(w, config, loop_tables(config) if tables is None else tables)


def fitness(weights, config: Config = Config(), tables: LoopTables | None = None) -> jax.Array:
    """The objective E (eq. 11) for weights of any leading batch shape.

    Args:
      weights: (..., D) weight vectors (D = 76 for q = 8).  config: the :class:`Config`.
      tables: :func:`loop_tables` of ``config`` (None: looked up, or computed when traced).

    Returns:
      (...,) float32 E, cm^2; +inf where E is not finite.
    """
    w = check_weights(weights, config.dim)
    tables = loop_tables(config) if tables is None else tables
    # by keyword, as fitness_fn's Partial calls it: one cache entry of the kernel for both
    return _fitness_kernel(w, config=config, tables=tables)


def robust_loop(
    weights, config: Config, plants: pl.Plant, keep: bool = False, tables: LoopTables | None = None
):
    """:func:`closed_loop` of M networks on K plants, as one (M K)-row call.

    Args:
      weights: (M, D) weights.  config: the :class:`Config`.
      plants: a :class:`~bipedjax.model.plant.Plant` of rows (K,).  keep, tables: as for
        closed_loop.

    Returns:
      (terms (M, K, 3) [E, E1, E2] cm^2, traj None or closed_loop's with M K columns,
      member-major: column i K + j is network i on plant j).
    """
    m, k = weights.shape[0], jnp.shape(plants.lag)[0]
    terms, traj = closed_loop(
        jnp.repeat(weights, k, axis=0), config, keep, plant=pl.tile_plants(plants, m), tables=tables
    )
    return terms.reshape(m, k, 3), traj


def _pad_plant(plant: pl.Plant, rows: int) -> pl.Plant:
    pad = (-rows) % BLOCK
    return (
        jax.tree.map(
            lambda v, d: jnp.concatenate([v, jnp.full((pad,), d, v.dtype)]), plant, pl.Plant()
        )
        if pad
        else plant
    )


@jax.jit
def _plant_terms_rows(
    flat: jax.Array, config: Config, plant: pl.Plant, tables: LoopTables
) -> jax.Array:
    config = jax.lax.optimization_barrier(config)
    n = flat.shape[0]
    return closed_loop(_pad(flat), config, plant=_pad_plant(plant, n), tables=tables)[0][:n]


def plant_objective_terms(weights, config: Config = Config(), plant: pl.Plant = pl.Plant()):
    """[E, E1, E2] (eq. 9-11, plus P for ``objective="walk"``) of M networks on plants.

    Args:
      weights: (M, D) weights.  config: the :class:`Config`.
      plant: a :class:`~bipedjax.model.plant.Plant` of scalars (one plant for all) or rows
        (M,) (one per network).

    Returns:
      (M, 3) float32, cm^2; E +inf where not finite.
    """
    w = check_weights(weights, config.dim)
    if w.ndim != 2:
        raise ValueError(f"weights: must have shape (M, {config.dim}), got {tuple(w.shape)}")
    plant = pl.check_plant(plant)
    if plant.lag.ndim == 1 and plant.lag.shape[0] != w.shape[0]:
        raise ValueError(f"plant: rows must number M = {w.shape[0]}, got {plant.lag.shape[0]}")
    plant = jax.tree.map(lambda v: jnp.broadcast_to(v, w.shape[:1]), plant)
    return _plant_terms_rows(w, config, plant, loop_tables(config))


@jax.jit
def _robust_flat(w: jax.Array, config: Config, plants: pl.Plant, tables: LoopTables) -> jax.Array:
    m, k = w.shape[0], plants.lag.shape[0]
    e = _plant_terms_rows(jnp.repeat(w, k, axis=0), config, pl.tile_plants(plants, m), tables)[:, 0]
    mean = jnp.mean(e.reshape(m, k), axis=1)
    return jnp.where(jnp.isfinite(mean), mean, jnp.inf)


def robust_fitness(weights, config: Config, plants: pl.Plant) -> jax.Array:
    """The mean over K plants of E (+ P for ``objective="walk"``): one (M K)-row call.

    Args:
      weights: (M, D) weights.  config: the :class:`Config`.
      plants: a :class:`~bipedjax.model.plant.Plant` of rows (K,)
        (e.g. :func:`~bipedjax.model.plant.sample_plants`).

    Returns:
      (M,) float32 cm^2; +inf where any plant's E is not finite.
    """
    w = check_weights(weights, config.dim)
    if w.ndim != 2:
        raise ValueError(f"weights: must have shape (M, {config.dim}), got {tuple(w.shape)}")
    plants = pl.check_plant(plants)
    if plants.lag.ndim != 1:
        raise ValueError("plants: leaves must be rows (K,), e.g. sample_plants(seed, K)")
    return _robust_flat(w, config, plants, loop_tables(config))


def fitness_fn(config: Config = Config()) -> jax.tree_util.Partial:
    """:func:`fitness` bound to ``config`` (its compiled kernel, so weights are arrays): a
    ``Partial`` whose leaves are the config's floats and its :func:`loop_tables` (data, so a
    program built on it does not compile them).

    Returns:
      ``fn((M, D)) -> (M,)`` for the optimizers (docs/ARCHITECTURE.md).
    """
    return jax.tree_util.Partial(_fitness_kernel, config=config, tables=loop_tables(config))


@jax.jit
def _rollout(w: jax.Array, config: Config, tables: LoopTables) -> Rollout:
    config = jax.lax.optimization_barrier(config)
    terms, (zx, zy, params, mov) = closed_loop(_pad(w[None]), config, keep=True, tables=tables)
    t = sample_times(config)
    p = params[:, :, 0].T  # (4, N)
    theta = kin.joint_angles(kin.phase(t, config), p, config)
    points = kin.stack_points(kin.mass_points(mov[:, :, 0].T, config), t.shape)
    return Rollout(
        jnp.stack([zx[:, 0], zy[:, 0]], -1),
        tables.xs.ref,
        p.T,
        theta,
        points,
        t,
        terms[0, 0],
        terms[0, 1],
        terms[0, 2],
    )


def rollout(weights, config: Config = Config()) -> Rollout:
    """The closed loop of one step for one weight vector: :func:`fitness`'s kernel at M = 1.

    Args:
      weights: (D,) weights, Table 5 layout.  config: the :class:`Config`.

    Returns:
      A :class:`Rollout` of N samples, joint angles and mass points included.
    """
    w = check_weights(weights, config.dim)
    if w.ndim != 1:
        raise ValueError(f"rollout: weights must have shape ({config.dim},), got {tuple(w.shape)}")
    return _rollout(w, config, loop_tables(config))


def compile_rollout(config: Config = Config()) -> None:
    """Compile :func:`rollout` for ``config`` without running it (jit's cache keeps it)."""
    _rollout.lower(
        jax.ShapeDtypeStruct((config.dim,), jnp.float32), config, loop_tables(config)
    ).compile()


@jax.jit
def _gait(t, p, config):
    ph = kin.phase(t, config)
    rows = jnp.moveaxis(p, -1, 0)
    theta = kin.joint_angles(ph, rows, config)
    pts = kin.stack_points(
        kin.mass_points(kin.moving_coordinates(ph, rows, config), config), jnp.shape(t)
    )
    return theta, pts


def gait(t, p, config: Config = Config()) -> tuple[jax.Array, jax.Array]:
    """The walking-pattern generator (eq. 3-4, MODEL.md §2-3) at time(s) t.

    Args:
      t: () or (...,) times in the step, s (0 <= t <= Tc; the formulas extend beyond).
      p: (4,) or (..., 4) gait parameters (S, H, h, n), cm.  config: the :class:`Config`.

    Returns:
      (theta (..., 10) rad, points (..., 7, 3) cm in MODEL.md §1 order).
    """
    t = jnp.asarray(t, jnp.float32)
    p = jnp.asarray(p, jnp.float32)
    t = jnp.broadcast_to(t, jnp.broadcast_shapes(t.shape, p.shape[:-1]))
    p = jnp.broadcast_to(p, t.shape + (4,))
    return _gait(t, p, config)
