"""Classic differential evolution, DE/rand/1/bin (Storn & Price 1997), the paper's baseline
(§4.1, Table 2; MODEL.md §8): ``v = x_r1 + F (x_r2 - x_r3)``, r1, r2, r3 distinct and != i.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import base
from .base import State
from .sampling import draw_distinct

__all__ = ["ALGORITHM", "Params", "ask", "default_params", "init", "tell"]


class Params(NamedTuple):
    """DE tunables (traced float32 scalars)."""

    f: jax.Array  # () mutation factor F
    cr: jax.Array  # () crossover rate CR


def default_params() -> Params:
    """Paper Table 2: F = 0.38, CR = 0.88."""
    return Params(f=jnp.float32(0.38), cr=jnp.float32(0.88))


def init(
    key: jax.Array,
    population: jax.Array,
    fitness: jax.Array,
    lower: jax.Array,
    upper: jax.Array,
    params: Params,
) -> State:
    """The :class:`base.State` of an evaluated initial population (key, params unused).

    Args:
      population, fitness: (NP, D) initial members inside the box, (NP,) their values.
      lower, upper: (D,) float32 box.
    """
    del key, params
    return base.init_state(population, fitness, lower, upper)


def ask(key: jax.Array, state: State, params: Params) -> tuple[jax.Array, State]:
    """The trial population of one DE/rand/1/bin generation.

    Args:
      key, state, params: this generation's PRNG key, the :class:`base.State`, :class:`Params`.

    Returns:
      ``(x, state)``: x (NP, D) trials inside the box; the state unchanged.
    """
    pop = state.population
    n, d = pop.shape
    u = jax.random.uniform(key, (n, 3 + d + 1))  # r1..r3 | crossover mask, j_rand
    i = jnp.arange(n, dtype=jnp.int32)
    r = draw_distinct(u[:, 0:3], n, i[:, None])
    mutant = pop[r[:, 0]] + params.f * (pop[r[:, 1]] - pop[r[:, 2]])
    trial = base.binomial_crossover(u[:, 3:], pop, mutant, params.cr)
    return jnp.clip(trial, state.lower, state.upper), state


def tell(x: jax.Array, fitness: jax.Array, state: State, params: Params) -> State:
    """Greedy selection ``f(x_i) <= f(member_i)`` of trials ``x (NP, D)``, ``fitness (NP,)``."""
    del params
    return base.select(state, x, base.check_fitness(x, fitness, state))


ALGORITHM = base.Algorithm(
    name="de",
    init=init,
    ask=ask,
    tell=tell,
    default_params=default_params,
    min_pop_size=4,
    param_ranges=(("f", 0.0, 2.0), ("cr", 0.0, 1.0)),
    pop_size_reason="rand/1 needs 3 distinct members besides i",
)
