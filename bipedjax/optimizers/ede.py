"""Enhanced differential evolution (EDE), paper §3, Tables 1-2, MODEL.md §8: rand/x (global) or
best/x (local) mutation by the tolerance index delta, F_i and CR_i uniform per individual. Step
by step, and the choices beyond the paper: docs/OPTIMIZERS.md.

Ablations (issue 22): the continuous settings are data in :class:`Params` (the paper's §3
threshold 1e-3 against Table 2's 1e-4; Table 1's F ~ U[0.4, 1], CR ~ U[0.7, 1] against Table
2's ranges: :data:`TABLE1_RANGES`); the two discrete ones are static variants from
:func:`variant`: without the threshold switch (global rand/x search only) and the one-or-two
differences number (``rand > 0.3``, Table 1 lines 12 and 20) drawn once per generation for the
whole population instead of once per individual.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import base
from .sampling import draw_distinct

__all__ = [
    "ALGORITHM",
    "PAPER_S3_THRESHOLD",
    "Params",
    "SWITCH_DRAWS",
    "State",
    "TABLE1_RANGES",
    "ask",
    "default_params",
    "init",
    "local_generations",
    "tell",
    "tolerance_index",
    "variant",
]


class Params(NamedTuple):
    """EDE tunables (traced float32 scalars; Table 2 defaults)."""

    f_lo: jax.Array  # () lower end of F_i ~ U[f_lo, f_hi]
    f_hi: jax.Array  # () upper end
    cr_lo: jax.Array  # () lower end of CR_i ~ U[cr_lo, cr_hi]
    cr_hi: jax.Array  # () upper end
    switch: jax.Array  # () u > switch: one difference, else two
    threshold: jax.Array  # () delta > threshold: global search, else local


def default_params() -> Params:
    """Table 2: F ~ U[0.3, 1], CR ~ U[0.6, 1], threshold 1e-4; Table 1: switch 0.3."""
    f32 = jnp.float32
    return Params(f32(0.3), f32(1.0), f32(0.6), f32(1.0), f32(0.3), f32(1e-4))


class State(NamedTuple):
    """EDE state: the common fields plus the tolerance index."""

    population: jax.Array  # (NP, D) float32
    fitness: jax.Array  # (NP,) float32
    best_x: jax.Array  # (D,) float32
    best_f: jax.Array  # () float32
    generation: jax.Array  # () int32
    evaluations: jax.Array  # () int32
    delta: jax.Array  # () float32, |mean(E)/min(E) - 1| of the current population
    global_steps: jax.Array  # () int32, generations run in global (rand/x) mode
    lower: jax.Array  # (D,) float32, the box
    upper: jax.Array  # (D,) float32


def tolerance_index(fitness: jax.Array) -> jax.Array:
    """``delta = |mean(E) / min(E) - 1|`` (Table 1, line 38) of fitness (NP,); ()."""
    return jnp.abs(jnp.mean(fitness) / jnp.min(fitness) - 1.0)


def init(
    key: jax.Array,
    population: jax.Array,
    fitness: jax.Array,
    lower: jax.Array,
    upper: jax.Array,
    params: Params,
) -> State:
    """The :class:`State` of an evaluated initial population, with its delta (key, params unused).

    Args:
      population, fitness: (NP, D) initial members inside the box (NP >= 6), (NP,) their values.
      lower, upper: (D,) float32 box.
    """
    del key, params
    s = base.init_state(population, fitness, lower, upper)
    return State(
        **s._asdict(), delta=tolerance_index(s.fitness), global_steps=jnp.zeros((), jnp.int32)
    )


TABLE1_RANGES = {"f_lo": 0.4, "f_hi": 1.0, "cr_lo": 0.7, "cr_hi": 1.0}
"""Table 1's (pseudo-code) ranges F ~ U[0.4, 1], CR ~ U[0.7, 1], as :class:`Params` overrides."""

PAPER_S3_THRESHOLD = {"threshold": 1e-3}
"""§3's preferred threshold 10^-3 (Table 2 and the default: 10^-4), a :class:`Params` override."""


def _is_global(state: State, params: Params, local_search: bool = True) -> jax.Array:
    """() bool: global (rand/x) search this generation, ``not delta <= threshold`` (always True
    without the local search)."""
    if not local_search:
        return jnp.ones((), bool)
    return jnp.logical_not(state.delta <= params.threshold)


def _ask(
    key: jax.Array, state: State, params: Params, local_search: bool, switch_per_generation: bool
) -> tuple[jax.Array, State]:
    """:func:`ask` with the two static ablation switches of :func:`variant`."""
    pop = state.population
    n, d = pop.shape
    u = jax.random.uniform(key, (n, 8 + d + 1))  # F, CR, form | r1 | r2..r5 | mask, j_rand
    f = (params.f_lo + u[:, 0] * (params.f_hi - params.f_lo))[:, None]
    cr = params.cr_lo + u[:, 1] * (params.cr_hi - params.cr_lo)
    form = u[:1, 2:3] if switch_per_generation else u[:, 2:3]  # (1, 1) or (NP, 1)
    two_diff = form <= params.switch
    is_global = _is_global(state, params, local_search)

    i = jnp.arange(n, dtype=jnp.int32)
    best = jnp.argmin(state.fitness).astype(jnp.int32)
    r_base = draw_distinct(u[:, 3:4], n, i[:, None])[:, 0]
    base_idx = jnp.where(is_global, r_base, best)  # rand/x: r1; best/x: best
    r = draw_distinct(u[:, 4:8], n, jnp.stack([i, base_idx], axis=1))
    one = pop[base_idx] + f * (pop[r[:, 0]] - pop[r[:, 1]])
    mutant = jnp.where(two_diff, one + f * (pop[r[:, 2]] - pop[r[:, 3]]), one)
    trial = base.binomial_crossover(u[:, 8:], pop, mutant, cr)
    return jnp.clip(trial, state.lower, state.upper), state


def ask(key: jax.Array, state: State, params: Params) -> tuple[jax.Array, State]:
    """The trial population of one EDE generation (Table 1, lines 5-36).

    Args:
      key, state, params: this generation's PRNG key, the :class:`State`, :class:`Params`.

    Returns:
      ``(x, state)``: x (NP, D) trials inside the box; the state unchanged.
    """
    return _ask(key, state, params, True, False)


def _tell(
    x: jax.Array, fitness: jax.Array, state: State, params: Params, local_search: bool
) -> State:
    """:func:`tell` with :func:`variant`'s local-search switch (for the mode count)."""
    new = base.select(state, x, base.check_fitness(x, fitness, state))
    return new._replace(
        delta=tolerance_index(new.fitness),
        global_steps=state.global_steps + _is_global(state, params, local_search).astype(jnp.int32),
    )


def tell(x: jax.Array, fitness: jax.Array, state: State, params: Params) -> State:
    """Greedy selection (Table 1, line 37) and the new delta (line 38).

    Args:
      x, fitness: (NP, D) the trials :func:`ask` returned with ``state``, (NP,) their values.
      state, params: the state :func:`ask` returned, the :class:`Params` given to it.

    Returns:
      The next :class:`State`.
    """
    return _tell(x, fitness, state, params, True)


def local_generations(state: State) -> jax.Array:
    """Generations run in local (best/x) search: ``generation - global_steps``; int32 (...,)."""
    return state.generation - state.global_steps


ALGORITHM = base.Algorithm(
    name="ede",
    init=init,
    ask=ask,
    tell=tell,
    default_params=default_params,
    min_pop_size=6,
    param_ranges=(
        ("f_lo", 0.0, 2.0),
        ("f_hi", 0.0, 2.0),
        ("cr_lo", 0.0, 1.0),
        ("cr_hi", 0.0, 1.0),
        ("switch", 0.0, 1.0),
        ("threshold", 0.0, float("inf")),
    ),
    pop_size_reason="rand/2 needs 5 distinct members besides i",
)


SWITCH_DRAWS = ("individual", "generation")


def variant(local_search: bool = True, switch_draw: str = "individual") -> base.Algorithm:
    """EDE with its discrete ablations (static: each variant is its own compiled program).

    Args:
      local_search: False: no threshold switch, every generation searches globally (rand/x);
        ``State.global_steps`` then counts every generation.
      switch_draw: "individual" (the default, Table 1's ``rand > 0.3`` per member) or
        "generation" (one draw per generation: all members use the same form).

    Returns:
      The :class:`base.Algorithm` (:data:`ALGORITHM` itself for the defaults, so they stay
      bit-identical); the same object for the same arguments. Its name records the ablation,
      e.g. ``"ede[global-only]"``, so a checkpoint of one variant is not resumed by another.

    Raises:
      ValueError: ``switch_draw`` not in :data:`SWITCH_DRAWS`.
    """
    if switch_draw not in SWITCH_DRAWS:
        raise ValueError(f"switch_draw must be one of {SWITCH_DRAWS}, got {switch_draw!r}")
    return _variant(bool(local_search), switch_draw)


@functools.lru_cache(maxsize=None)
def _variant(local_search: bool, switch_draw: str) -> base.Algorithm:
    """:func:`variant`, one object per setting (jit keys its programs on it)."""
    if local_search and switch_draw == "individual":
        return ALGORITHM
    tags = ([] if local_search else ["global-only"]) + (
        ["switch-per-generation"] if switch_draw == "generation" else []
    )
    return ALGORITHM._replace(
        name=f"ede[{','.join(tags)}]",
        ask=functools.partial(
            _ask, local_search=local_search, switch_per_generation=switch_draw == "generation"
        ),
        tell=functools.partial(_tell, local_search=local_search),
    )
