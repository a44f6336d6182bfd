"""SHADE (Tanabe & Fukunaga, IEEE CEC 2013, pp. 71-78), an adaptive-DE reference beside the
paper's DE and EDE (MODEL.md §8's box and selection): current-to-pbest/1 with an archive, F_i and
CR_i drawn around memories updated by eq. 7-9. Step by step, and the choices beyond the paper:
docs/OPTIMIZERS.md.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import base
from .sampling import draw_distinct

__all__ = [
    "ALGORITHM",
    "N_REDRAW",
    "Params",
    "State",
    "archive_update",
    "ask",
    "bound",
    "current_to_pbest",
    "default_params",
    "init",
    "lehmer",
    "tell",
]

N_REDRAW = 16  # Cauchy candidates per individual for F


class Params(NamedTuple):
    """SHADE tunables (traced float32 scalars)."""

    p_max: jax.Array  # () largest p-best fraction (p_i ~ U[2/NP, p_max])
    f_scale: jax.Array  # () Cauchy scale of F_i
    cr_scale: jax.Array  # () normal std of CR_i
    memory_init: jax.Array  # () initial M_F and M_CR


def default_params() -> Params:
    """SHADE 2013: p_max 0.2, scales 0.1, memories start at 0.5."""
    f32 = jnp.float32
    return Params(p_max=f32(0.2), f_scale=f32(0.1), cr_scale=f32(0.1), memory_init=f32(0.5))


class State(NamedTuple):
    """SHADE state: the common fields, the success history, the archive, ask's draws for tell."""

    population: jax.Array  # (NP, D) float32
    fitness: jax.Array  # (NP,) float32
    best_x: jax.Array  # (D,) float32
    best_f: jax.Array  # () float32
    generation: jax.Array  # () int32
    evaluations: jax.Array  # () int32
    m_f: jax.Array  # (H,) float32, memory of F means (H = NP)
    m_cr: jax.Array  # (H,) float32, memory of CR means
    k: jax.Array  # () int32, next memory slot to write
    archive: jax.Array  # (NP, D) float32, first `archive_size` rows valid
    archive_size: jax.Array  # () int32
    f_i: jax.Array  # (NP,) float32, the F_i of the last ask's trials
    cr_i: jax.Array  # (NP,) float32, their CR_i
    priority: jax.Array  # (2 NP,) float32, the last ask's archive priorities (archive | parents)
    lower: jax.Array  # (D,) float32, the box
    upper: jax.Array  # (D,) float32


def init(
    key: jax.Array,
    population: jax.Array,
    fitness: jax.Array,
    lower: jax.Array,
    upper: jax.Array,
    params: Params,
) -> State:
    """The :class:`State` of an evaluated initial population: memories at ``memory_init``, the
    archive empty (key unused).

    Args:
      population, fitness: (NP, D) initial members (NP = H = archive size), (NP,) their values.
      lower, upper, params: (D,) float32 box, :class:`Params`.
    """
    del key
    s = base.init_state(population, fitness, lower, upper)
    n = s.population.shape[0]
    mem = jnp.full((n,), params.memory_init, jnp.float32)
    return State(
        **s._asdict(),
        m_f=mem,
        m_cr=mem,
        k=jnp.zeros((), jnp.int32),
        archive=jnp.zeros_like(s.population),
        archive_size=jnp.zeros((), jnp.int32),
        f_i=jnp.zeros((n,), jnp.float32),
        cr_i=jnp.zeros((n,), jnp.float32),
        priority=jnp.zeros((2 * n,), jnp.float32),
    )


def _sample_f(u, loc, scale):
    """(NP,) F_i ~ Cauchy(loc (NP,), scale) redrawn while <= 0 (over the candidates drawn by
    inversion from ``u`` (NP, N_REDRAW)), truncated to 1."""
    cand = loc[:, None] + scale * jnp.tan(jnp.pi * (u - 0.5))
    pos = cand > 0
    first = jnp.take_along_axis(cand, jnp.argmax(pos, axis=1)[:, None], axis=1)[:, 0]
    return jnp.minimum(jnp.where(jnp.any(pos, axis=1), first, loc), 1.0)


def _weights(gain: jax.Array, success: jax.Array) -> jax.Array:
    """Weights ``|Δf_k| / sum |Δf|`` over the successes (NP,), overflow- and inf-safe (scaled by
    the largest finite gain); equal weights for infinite gains or when all gains are 0."""
    gain = jnp.where(success, gain, 0.0)
    inf = jnp.isinf(gain)
    top = jnp.max(jnp.where(inf, 0.0, gain))
    raw = jnp.where(jnp.any(inf), inf.astype(jnp.float32), gain / jnp.where(top > 0, top, 1.0))
    raw = jnp.where(jnp.sum(raw) > 0, raw, success.astype(jnp.float32))  # all gains 0: equal
    total = jnp.sum(raw)
    return raw / jnp.where(total > 0, total, 1.0)


def archive_update(
    u: jax.Array,
    archive: jax.Array,
    size: jax.Array,
    parents: jax.Array,
    success: jax.Array,
    capacity,
) -> tuple[jax.Array, jax.Array]:
    """The archive with the ``success`` parents added: a random ``capacity``-subset (by the
    priorities ``u``) of the valid archive rows and those parents when they overflow it.

    Args:
      u: (A + NP,) uniforms, priorities of the archive rows then of the parents.
      archive, size: (A, D) rows, the first ``size`` () valid; parents (NP, D), success (NP,).
      capacity: int or () int32 <= A, the archive's size limit.

    Returns:
      ``(archive (A, D), size ())``, the kept rows first (in priority order).
    """
    a = archive.shape[0]
    pool = jnp.concatenate([archive, parents], axis=0)
    valid = jnp.concatenate([jnp.arange(a) < size, success])
    _, order = jax.lax.top_k(-jnp.where(valid, u, 2.0), a)  # argsort(...)[:a], ties in order
    size = jnp.minimum(size + jnp.sum(success, dtype=jnp.int32), capacity)
    return pool[order], size.astype(jnp.int32)


def current_to_pbest(
    u: jax.Array,
    pop: jax.Array,
    fit: jax.Array,
    f: jax.Array,
    n_top,
    archive: jax.Array,
    archive_size,
    n_active,
) -> jax.Array:
    """Mutants of current-to-pbest/1 with an archive (JADE, SHADE 2013 eq. 1), drawn among the
    first ``n_active`` members (the rest are never picked).

    Args:
      u: (NP, 3) uniforms: p-best, r1, r2.
      pop, fit: (NP, D) members, (NP,) fitness (rows >= n_active hold +inf).
      f: (NP,) F_i; n_top: (NP,) int32 p-best pool sizes, ``2 <= n_top <= n_active``.
      archive, archive_size: (A, D) archive, its first ``archive_size`` () rows valid.
      n_active: int or () int32, members that may be drawn (``>= 4``).

    Returns:
      (NP, D) ``v = x_i + F_i (x_pbest - x_i) + F_i (x_r1 - x~_r2)``, i, r1, r2 distinct, r1
      from the population, r2 from population ∪ archive.
    """
    n = pop.shape[0]
    _, by_fitness = jax.lax.top_k(0.0 - fit, n)  # stable argsort(fit) (0 - f: no -0.0)
    pbest = by_fitness[base.uniform_int(u[:, 0], n_top)]
    i = jnp.arange(n, dtype=jnp.int32)
    r1 = draw_distinct(u[:, 1:2], n_active, i[:, None])[:, 0]
    r2 = draw_distinct(u[:, 2:3], n_active + archive_size, jnp.stack([i, r1], axis=1))[:, 0]
    union = jnp.concatenate([pop, archive], axis=0)
    r2 = jnp.where(r2 < n_active, r2, r2 - n_active + n)  # the archive's rows follow NP
    fc = f[:, None]
    return pop + fc * (pop[pbest] - pop) + fc * (pop[r1] - union[r2])


def bound(trial: jax.Array, parent: jax.Array, lower: jax.Array, upper: jax.Array):
    """JADE/SHADE bound rule: a coordinate of ``trial`` (NP, D) outside the box is set half-way
    between the ``parent``'s value and the violated bound (then clipped for safety)."""
    trial = jnp.where(trial < lower, 0.5 * (parent + lower), trial)
    return jnp.clip(jnp.where(trial > upper, 0.5 * (parent + upper), trial), lower, upper)


def lehmer(w: jax.Array, v: jax.Array, any_s: jax.Array) -> jax.Array:
    """Weighted Lehmer mean ``sum w v^2 / sum w v`` (eq. 8) of values v (NP,), weights w."""
    return jnp.sum(w * v * v) / jnp.where(any_s, jnp.sum(w * v), 1.0)


def ask(key: jax.Array, state: State, params: Params) -> tuple[jax.Array, State]:
    """The trial population of one SHADE generation.

    Args:
      key, state, params: this generation's PRNG key, the :class:`State`, :class:`Params`.

    Returns:
      ``(x, state)``: x (NP, D) trials inside the box; the state with ask's draws for tell.
    """
    pop, fit = state.population, state.fitness
    (n, d), h = pop.shape, state.m_f.shape[0]
    # slot, CR, p_i | p-best, r1, r2 | archive priorities (2) | F candidates | mask, j_rand
    u = jax.random.uniform(key, (n, 8 + N_REDRAW + d + 1))

    slot = base.uniform_int(u[:, 0], h)
    f = _sample_f(u[:, 8 : 8 + N_REDRAW], state.m_f[slot], params.f_scale)
    normal = jnp.sqrt(2.0) * jax.lax.erf_inv(2.0 * u[:, 1] - 1.0)  # u=0 gives -inf
    cr = jnp.clip(state.m_cr[slot] + params.cr_scale * normal, 0.0, 1.0)

    p_lo = 2.0 / n
    p = p_lo + u[:, 2] * (jnp.maximum(params.p_max, p_lo) - p_lo)
    n_top = jnp.clip(jnp.round(p * n), 2, n).astype(jnp.int32)
    mutant = current_to_pbest(u[:, 3:6], pop, fit, f, n_top, state.archive, state.archive_size, n)
    trial = base.binomial_crossover(u[:, 8 + N_REDRAW :], pop, mutant, cr)
    trial = bound(trial, pop, state.lower, state.upper)
    return trial, state._replace(f_i=f, cr_i=cr, priority=u[:, 6:8].T.reshape(-1))


def tell(x: jax.Array, fitness: jax.Array, state: State, params: Params) -> State:
    """Selection, success-history update and archive of one SHADE generation.

    Args:
      x, fitness: (NP, D) the trials :func:`ask` returned with ``state``, (NP,) their values.
      state, params: the state :func:`ask` returned (with its draws), :class:`Params` (unused).

    Returns:
      The next :class:`State`.
    """
    del params
    f_trial = base.check_fitness(x, fitness, state)
    fit, f, cr, h = state.fitness, state.f_i, state.cr_i, state.m_f.shape[0]
    success = f_trial < fit
    w = _weights(fit - f_trial, success)
    any_s = jnp.any(success)
    m_f = jnp.where(any_s, state.m_f.at[state.k].set(lehmer(w, f, any_s)), state.m_f)
    m_cr = jnp.where(any_s, state.m_cr.at[state.k].set(jnp.sum(w * cr)), state.m_cr)
    k = jnp.where(any_s, (state.k + 1) % h, state.k).astype(jnp.int32)
    archive, archive_size = archive_update(
        state.priority,
        state.archive,
        state.archive_size,
        state.population,
        success,
        state.archive.shape[0],
    )

    new = base.select(state, x, f_trial)
    return new._replace(m_f=m_f, m_cr=m_cr, k=k, archive=archive, archive_size=archive_size)


ALGORITHM = base.Algorithm(
    name="shade",
    init=init,
    ask=ask,
    tell=tell,
    default_params=default_params,
    min_pop_size=4,
    param_ranges=(
        ("p_max", 0.0, 1.0),
        ("f_scale", 0.0, float("inf")),
        ("cr_scale", 0.0, float("inf")),
        ("memory_init", 0.0, 1.0),
    ),
    pop_size_reason="current-to-pbest/1 needs i, r1, r2 distinct and 2 p-best members",
)
