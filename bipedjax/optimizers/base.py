"""Pieces every box-constrained minimiser here shares (MODEL.md §7-8, paper §3): the
:class:`Algorithm` protocol (docs/OPTIMIZERS.md), initial populations, non-finite fitness as
``+inf`` (:func:`sanitize`), crossover and greedy selection ``f(trial) <= f(target)``.
"""

from __future__ import annotations

import numbers
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "Algorithm",
    "POPULATIONS",
    "State",
    "as_objective",
    "binomial_crossover",
    "check_fitness",
    "init_state",
    "lhs_population",
    "sanitize",
    "select",
    "uniform_int",
    "uniform_population",
]


def as_objective(fn: Callable[[jax.Array], jax.Array]):
    """``fn`` as a pytree callable for jitted programs: a plain function becomes (static)
    ``jax.tree_util.Partial(fn)``; a pytree callable stays (its array leaves are traced).

    Raises:
      TypeError: ``fn`` is not callable, or a leaf is neither an array nor a number.
    """
    if not callable(fn):
        raise TypeError(f"fn must be a callable (M, D) -> (M,), got {type(fn).__name__}")
    leaves, treedef = jax.tree_util.tree_flatten(fn)
    if jax.tree_util.treedef_is_leaf(treedef):
        return jax.tree_util.Partial(fn)
    for leaf in leaves:
        if not isinstance(leaf, (jax.Array, np.ndarray, np.generic, numbers.Number)):
            raise TypeError(
                f"fn is a pytree whose leaf {leaf!r} is not an array or a number; "
                "make such values static (e.g. close over them) so fn can be a jit argument"
            )
    return fn


class State(NamedTuple):
    """Fields every algorithm's state has (DE's state is exactly this)."""

    population: jax.Array  # (NP, D) float32, inside [lower, upper]
    fitness: jax.Array  # (NP,) float32, non-finite values replaced by +inf
    best_x: jax.Array  # (D,) float32, the best member
    best_f: jax.Array  # () float32, its fitness (monotone non-increasing)
    generation: jax.Array  # () int32, generations done (tells)
    evaluations: jax.Array  # () int32, calls of fn per individual so far
    lower: jax.Array  # (D,) float32, the box
    upper: jax.Array  # (D,) float32


class Algorithm(NamedTuple):
    """One optimizer: its name, pure functions, and the static facts the drivers check.

    Attributes:
      name: registry name ("de", "ede", "shade", "lshade").
      init, ask, tell: the protocol (docs/OPTIMIZERS.md): ``init(key, population, fitness,
        lower, upper, params) -> State``, ``ask(key, state, params) -> (x (NP, D), state)``,
        ``tell(x, fitness (NP,), state, params) -> state``.
      default_params: ``() -> Params`` with the paper's values.
      min_pop_size, pop_size_reason: the smallest NP the mutation can draw from, and why.
      param_ranges: ``((name, lo, hi), ...)`` closed intervals each parameter must lie in.
    """

    name: str
    init: Callable[..., Any]
    ask: Callable[..., Any]
    tell: Callable[..., Any]
    default_params: Callable[[], Any]
    min_pop_size: int
    param_ranges: tuple
    pop_size_reason: str


def uniform_int(u: jax.Array, m) -> jax.Array:
    """Uniform integers in ``{0, ..., m - 1}`` from uniforms ``u`` in [0, 1): ``floor(u m)``."""
    m = jnp.asarray(m, jnp.int32)
    return jnp.minimum(jnp.floor(u * m.astype(jnp.float32)).astype(jnp.int32), m - 1)


def sanitize(f: jax.Array) -> jax.Array:
    """Fitness as float32, every non-finite value (NaN, -inf, +inf) as ``+inf`` (MODEL.md §7)."""
    f = jnp.asarray(f, jnp.float32)
    return jnp.where(jnp.isfinite(f), f, jnp.inf)


def uniform_population(key: jax.Array, lower, upper, pop_size: int) -> jax.Array:
    """``(pop_size, D)`` float32 points uniform in the box ``[lower, upper]`` (MODEL.md §8)."""
    lower, upper = jnp.asarray(lower, jnp.float32), jnp.asarray(upper, jnp.float32)
    u = jax.random.uniform(key, (pop_size, lower.shape[0]), jnp.float32)
    return jnp.clip(lower + u * (upper - lower), lower, upper)


def lhs_population(key: jax.Array, lower, upper, pop_size: int) -> jax.Array:
    """``(pop_size, D)`` Latin hypercube sample of the box (SciPy's ``init="latinhypercube"``):
    one member per stratum of each coordinate, strata paired by random permutations."""
    lower, upper = jnp.asarray(lower, jnp.float32), jnp.asarray(upper, jnp.float32)
    d = lower.shape[0]
    k_pos, k_perm = jax.random.split(key)
    u = jax.random.uniform(k_pos, (pop_size, d), jnp.float32)
    perm = jax.vmap(lambda k: jax.random.permutation(k, pop_size))(jax.random.split(k_perm, d))
    s = (perm.T.astype(jnp.float32) + u) / pop_size  # (NP, D) in [0, 1)
    return jnp.clip(lower + s * (upper - lower), lower, upper)


#: The initial-population draws by mode name: ``draw(key, lower, upper, pop_size)``.
POPULATIONS = {"random": uniform_population, "lhs": lhs_population}


def init_state(population: jax.Array, fitness: jax.Array, lower, upper) -> State:
    """The common :class:`State` of an evaluated initial population (DE's ``init``).

    Args:
      population, fitness: (NP, D) members inside the box, (NP,) their values (sanitised here).
      lower, upper: (D,) the box.
    """
    pop = jnp.asarray(population, jnp.float32)
    fit = sanitize(fitness)
    if fit.shape != pop.shape[:1]:
        raise ValueError(f"fitness must have shape {pop.shape[:1]}, got {fit.shape}")
    b = jnp.argmin(fit)
    lower = jnp.broadcast_to(jnp.asarray(lower, jnp.float32), pop.shape[1:])
    upper = jnp.broadcast_to(jnp.asarray(upper, jnp.float32), pop.shape[1:])
    return State(
        population=pop,
        fitness=fit,
        best_x=pop[b],
        best_f=fit[b],
        generation=jnp.zeros((), jnp.int32),
        evaluations=jnp.asarray(pop.shape[0], jnp.int32),
        lower=lower,
        upper=upper,
    )


def binomial_crossover(u: jax.Array, target: jax.Array, mutant: jax.Array, cr: jax.Array):
    """Binomial crossover with j_rand (paper Table 1, lines 6-10).

    Args:
      u: (NP, D + 1) uniforms in [0, 1): columns 0..D-1 the mask draws, column D j_rand.
      target, mutant: (NP, D) current members and mutant vectors.
      cr: () or (NP,) crossover rate(s).

    Returns:
      (NP, D) trial: mutant where ``rand < CR or j == j_rand``, target elsewhere.
    """
    n, d = target.shape
    j_rand = uniform_int(u[:, d], d)
    take = (u[:, :d] < jnp.reshape(cr, (-1, 1))) | (jnp.arange(d)[None, :] == j_rand[:, None])
    return jnp.where(take, mutant, target)


def check_fitness(x: jax.Array, f, state) -> jax.Array:
    """``f`` as sanitised ``(NP,)`` float32 for trials ``x (NP, D)`` of ``state``'s shape."""
    f = sanitize(f)
    if x.shape != state.population.shape or f.shape != x.shape[:1]:
        raise ValueError(
            f"tell needs x of shape {state.population.shape} and fitness of shape "
            f"{state.population.shape[:1]}, got {x.shape} and {f.shape}"
        )
    return f


def select(state, trial: jax.Array, f_trial: jax.Array):
    """Greedy selection ``f(trial) <= f(target)`` and the bookkeeping of the common fields.

    Args:
      state: any algorithm state with the :class:`State` fields.
      trial, f_trial: (NP, D) trials inside the box, (NP,) their sanitised fitness.

    Returns:
      The state with population, fitness, best and counters updated.
    """
    replaced = f_trial <= state.fitness
    pop = jnp.where(replaced[:, None], trial, state.population)
    fit = jnp.where(replaced, f_trial, state.fitness)
    b = jnp.argmin(fit)
    return state._replace(
        population=pop,
        fitness=fit,
        best_x=pop[b],
        best_f=fit[b],
        generation=state.generation + jnp.int32(1),
        evaluations=state.evaluations + jnp.int32(pop.shape[0]),
    )
