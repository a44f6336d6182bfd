"""L-SHADE (R. Tanabe and A. Fukunaga, "Improving the Search Performance of SHADE Using Linear
Population Size Reduction", Proc. IEEE CEC 2014, pp. 1658-1665): SHADE (shade.py) with the
population shrunk linearly from NP_init to NP_min over the evaluation budget (LPSR, eq. 10),
memory H = 6, archive rate 2.6, p = 0.11, CR's memory a weighted Lehmer mean with a terminal
value. Static shapes: the state keeps NP_init rows, the first ``n_active`` are the population.
Step by step, and the choices beyond the paper: docs/OPTIMIZERS.md.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import base, shade

__all__ = [
    "ALGORITHM",
    "ARCHIVE_RATE_MAX",
    "MEMORY_SIZE",
    "Params",
    "State",
    "ask",
    "default_params",
    "generations_for",
    "init",
    "schedule",
    "tell",
]

MEMORY_SIZE = 6  # H, the paper's value (static: the memories' shape)
ARCHIVE_RATE_MAX = 3  # the archive holds at most ARCHIVE_RATE_MAX * NP_init rows (static)
TERMINAL = -1.0  # M_CR's terminal value (the paper's ⊥): CR_i = 0 from that slot on


class Params(NamedTuple):
    """L-SHADE tunables (traced float32 scalars)."""

    p: jax.Array  # () p-best fraction: x_pbest among the max(2, round(p NP)) best
    archive_rate: jax.Array  # () r_arc: the archive holds round(r_arc NP) members
    n_min: jax.Array  # () NP_min, the population size at the end of the budget
    max_evals_per_dim: jax.Array  # () MAX_NFE / D, the budget the schedule spans
    f_scale: jax.Array  # () Cauchy scale of F_i
    cr_scale: jax.Array  # () normal std of CR_i
    memory_init: jax.Array  # () initial M_F and M_CR


def default_params() -> Params:
    """L-SHADE 2014: p = 0.11, r_arc = 2.6, NP_min = 4, MAX_NFE = 10 000 D (CEC 2014), scales
    0.1, memories start at 0.5 (NP_init = 18 D is the caller's ``pop_size``)."""
    f32 = jnp.float32
    return Params(
        p=f32(0.11),
        archive_rate=f32(2.6),
        n_min=f32(4.0),
        max_evals_per_dim=f32(10_000.0),
        f_scale=f32(0.1),
        cr_scale=f32(0.1),
        memory_init=f32(0.5),
    )


class State(NamedTuple):
    """L-SHADE state: SHADE's fields over NP_init rows (the first ``n_active`` are the
    population, the others hold fitness +inf and are never drawn) and the active count."""

    population: jax.Array  # (NP, D) float32, NP = NP_init
    fitness: jax.Array  # (NP,) float32, +inf at rows >= n_active
    best_x: jax.Array  # (D,) float32
    best_f: jax.Array  # () float32
    generation: jax.Array  # () int32
    evaluations: jax.Array  # () int32, evaluations of active members only
    n_active: jax.Array  # () int32, the current population size
    m_f: jax.Array  # (H,) float32, memory of F means
    m_cr: jax.Array  # (H,) float32, memory of CR means (TERMINAL: CR = 0)
    k: jax.Array  # () int32, next memory slot to write
    archive: jax.Array  # (A, D) float32, A = ARCHIVE_RATE_MAX NP, first `archive_size` valid
    archive_size: jax.Array  # () int32
    f_i: jax.Array  # (NP,) float32, the F_i of the last ask's trials
    cr_i: jax.Array  # (NP,) float32, their CR_i
    priority: jax.Array  # (A + NP,) float32, the last ask's archive priorities (archive | parents)
    lower: jax.Array  # (D,) float32, the box
    upper: jax.Array  # (D,) float32


def schedule(evaluations, n_init, params: Params, dim) -> jax.Array:
    """Population size after ``evaluations`` (eq. 10):
    ``round(NP_init + (NP_min - NP_init) nfe / MAX_NFE)``, at least NP_min; () int32."""
    max_nfe = params.max_evals_per_dim * jnp.float32(dim)
    n_min = jnp.round(params.n_min)
    frac = jnp.minimum(jnp.asarray(evaluations, jnp.float32) / max_nfe, 1.0)
    size = jnp.round(n_init + (n_min - n_init) * frac)
    return jnp.maximum(size, n_min).astype(jnp.int32)


def _capacity(params: Params, n_active) -> jax.Array:
    return jnp.round(params.archive_rate * n_active.astype(jnp.float32)).astype(jnp.int32)


def init(
    key: jax.Array,
    population: jax.Array,
    fitness: jax.Array,
    lower: jax.Array,
    upper: jax.Array,
    params: Params,
) -> State:
    """The :class:`State` of an evaluated initial population: all NP_init members active,
    memories at ``memory_init``, the archive empty (key unused).

    Args:
      population, fitness: (NP, D) initial members (NP = NP_init), (NP,) their values.
      lower, upper, params: (D,) float32 box, :class:`Params`.
    """
    del key
    s = base.init_state(population, fitness, lower, upper)
    n, d = s.population.shape
    a = ARCHIVE_RATE_MAX * n
    mem = jnp.full((MEMORY_SIZE,), params.memory_init, jnp.float32)
    return State(
        **s._asdict(),
        n_active=jnp.asarray(n, jnp.int32),
        m_f=mem,
        m_cr=mem,
        k=jnp.zeros((), jnp.int32),
        archive=jnp.zeros((a, d), jnp.float32),
        archive_size=jnp.zeros((), jnp.int32),
        f_i=jnp.zeros((n,), jnp.float32),
        cr_i=jnp.zeros((n,), jnp.float32),
        priority=jnp.zeros((a + n,), jnp.float32),
    )


def ask(key: jax.Array, state: State, params: Params) -> tuple[jax.Array, State]:
    """The trial population of one L-SHADE generation.

    Args:
      key, state, params: this generation's PRNG key, the :class:`State`, :class:`Params`.

    Returns:
      ``(x, state)``: x (NP, D) trials inside the box, equal to the members at the inactive
      rows (>= n_active); the state with ask's draws for tell.
    """
    pop, fit, n_act = state.population, state.fitness, state.n_active
    (n, d), a = pop.shape, state.archive.shape[0]
    k_u, k_prio = jax.random.split(key)
    # slot, CR | p-best, r1, r2 | F candidates | mask, j_rand
    u = jax.random.uniform(k_u, (n, 5 + shade.N_REDRAW + d + 1))
    slot = base.uniform_int(u[:, 0], MEMORY_SIZE)
    f = shade._sample_f(u[:, 5 : 5 + shade.N_REDRAW], state.m_f[slot], params.f_scale)
    normal = jnp.sqrt(2.0) * jax.lax.erf_inv(2.0 * u[:, 1] - 1.0)
    m_cr = state.m_cr[slot]
    cr = jnp.where(m_cr == TERMINAL, 0.0, jnp.clip(m_cr + params.cr_scale * normal, 0.0, 1.0))

    n_top = jnp.clip(jnp.round(params.p * n_act.astype(jnp.float32)), 2, n_act)
    n_top = jnp.broadcast_to(n_top.astype(jnp.int32), (n,))
    mutant = shade.current_to_pbest(
        u[:, 2:5], pop, fit, f, n_top, state.archive, state.archive_size, n_act
    )
    trial = base.binomial_crossover(u[:, 5 + shade.N_REDRAW :], pop, mutant, cr)
    trial = shade.bound(trial, pop, state.lower, state.upper)
    trial = jnp.where((jnp.arange(n) < n_act)[:, None], trial, pop)
    priority = jax.random.uniform(k_prio, (a + n,))
    return trial, state._replace(f_i=f, cr_i=cr, priority=priority)


def tell(x: jax.Array, fitness: jax.Array, state: State, params: Params) -> State:
    """Selection, success-history update, archive and population reduction of one generation.

    Args:
      x, fitness: (NP, D) the trials :func:`ask` returned with ``state``, (NP,) their values
        (those of the inactive rows are ignored).
      state, params: the state :func:`ask` returned (with its draws), :class:`Params`.

    Returns:
      The next :class:`State`: the worst members beyond ``schedule(evaluations)`` removed
      (the population sorted by fitness when it shrinks), the archive cut to its new size.
    """
    f_trial = base.check_fitness(x, fitness, state)
    n, d = state.population.shape
    active = jnp.arange(n) < state.n_active
    f_trial = jnp.where(active, f_trial, jnp.inf)
    fit, f, cr = state.fitness, state.f_i, state.cr_i
    success = (f_trial < fit) & active
    w = shade._weights(fit - f_trial, success)
    any_s = jnp.any(success)
    m_f = jnp.where(any_s, state.m_f.at[state.k].set(shade.lehmer(w, f, any_s)), state.m_f)
    terminal = (state.m_cr[state.k] == TERMINAL) | (jnp.max(jnp.where(success, cr, 0.0)) == 0)
    m_cr_k = jnp.where(terminal, TERMINAL, shade.lehmer(w, cr, any_s))
    m_cr = jnp.where(any_s, state.m_cr.at[state.k].set(m_cr_k), state.m_cr)
    k = jnp.where(any_s, (state.k + 1) % MEMORY_SIZE, state.k).astype(jnp.int32)

    new = base.select(state, x, f_trial)
    evaluations = state.evaluations + state.n_active
    n_next = jnp.minimum(schedule(evaluations, n, params, d), state.n_active)
    _, order = jax.lax.top_k(0.0 - new.fitness, n)  # stable argsort: the active rows first
    shrink = n_next < state.n_active
    pop = jnp.where(shrink, new.population[order], new.population)
    fit = jnp.where(
        shrink, jnp.where(jnp.arange(n) < n_next, new.fitness[order], jnp.inf), new.fitness
    )
    archive, archive_size = shade.archive_update(
        state.priority,
        state.archive,
        state.archive_size,
        state.population,
        success,
        _capacity(params, n_next),
    )
    b = jnp.argmin(fit)  # from the kept arrays: XLA may compute a fused trial twice, and the
    # two copies can round apart in the last bit (select's best_x vs the sorted population)
    return new._replace(
        population=pop,
        fitness=fit,
        best_x=pop[b],
        best_f=fit[b],
        evaluations=evaluations,
        n_active=n_next,
        m_f=m_f,
        m_cr=m_cr,
        k=k,
        archive=archive,
        archive_size=archive_size,
    )


def generations_for(max_evals: int, pop_size: int, n_min: int = 4) -> int:
    """Generations after the initial population that spend ``max_evals`` evaluations when the
    schedule spans that budget (``max_evals_per_dim = max_evals / D``): NP_init = ``pop_size``
    evaluations first, then the active count of each generation (eq. 10, float32 as
    :func:`schedule`)."""
    f32 = np.float32
    evals, n_act, g = pop_size, pop_size, 0
    while evals < max_evals:
        evals += n_act
        frac = min(f32(evals) / f32(max_evals), f32(1.0))
        size = np.round(f32(pop_size) + (f32(n_min) - f32(pop_size)) * frac)
        n_act = min(max(int(size), n_min), n_act)
        g += 1
    return g


ALGORITHM = base.Algorithm(
    name="lshade",
    init=init,
    ask=ask,
    tell=tell,
    default_params=default_params,
    min_pop_size=4,
    param_ranges=(
        ("p", 0.0, 1.0),
        ("archive_rate", 0.0, float(ARCHIVE_RATE_MAX)),
        ("n_min", 4.0, float("inf")),
        ("max_evals_per_dim", 1.0, float("inf")),
        ("f_scale", 0.0, float("inf")),
        ("cr_scale", 0.0, float("inf")),
        ("memory_init", 0.0, 1.0),
    ),
    pop_size_reason="current-to-pbest/1 needs i, r1, r2 distinct and 2 p-best members",
)
