"""Pieces every box-constrained minimiser here shares (MODEL.md §8, paper §3).

An optimizer is an :class:`Algorithm`: a NamedTuple of two pure functions over an immutable
NamedTuple state, in the style of optax/evosax::

    state = algo.init(key, fn, lower, upper, pop_size, params)
    state = algo.step(key, state, fn, lower, upper, params)

``fn`` maps a population ``(NP, D) float32`` to ``(NP,) float32`` and is minimised. The
runners split it with :func:`split_fn`: its array leaves (if it is a pytree callable such as
:func:`bipedjax.fitness_fn`'s, whose leaves are the model configuration) are traced data of
the compiled program, the rest (the function itself) is static; pass the same function
object, or equal pytree structures, to avoid recompiles.
``pop_size`` and ``D`` (from ``lower.shape``) are static; ``params`` (a NamedTuple of float32
scalars) and the bounds are traced, so sweeping them never recompiles.

Shared rules, as MODEL.md §8 fixes them: the initial population is uniform in the box; each
generation evaluates its whole trial population in one call of ``fn``; NaN fitness counts as
``+inf``; greedy selection keeps a trial when ``f(trial) <= f(target)`` (one ``jnp.where``).

Randomness: a step draws all its random numbers as ONE ``(NP, k)`` block of uniforms from its
key and hands named column slices to the helpers below (instead of one subkey per helper).
XLA inlines a threefry loop for every draw, so on CPU each extra draw costs about 0.1 s of
compile time and a few microseconds per generation; one draw keeps both small.
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

Fn = Callable[[jax.Array], jax.Array]


class FnSpec(NamedTuple):
    """The static part of an objective (hashable): its pytree structure and non-array leaves."""

    treedef: Any
    static_leaves: tuple  # the non-array leaves, None where an array leaf goes


def _is_array(leaf) -> bool:
    return isinstance(leaf, (jax.Array, np.ndarray, np.generic))


def split_fn(fn: Fn) -> tuple[FnSpec, tuple]:
    """Split an objective into ``(spec, arrays)``: ``spec`` static, ``arrays`` traced.

    A plain function is one static leaf (``arrays == ()``). A pytree callable (e.g. the
    :class:`bipedjax.fitness.FitnessFn` of :func:`bipedjax.fitness_fn`, or a
    ``jax.tree_util.Partial``) has its array leaves passed to the compiled program as
    arguments, so the program reads them at run time: XLA cannot constant-fold them (which
    could change float32 rounding against a call that takes them as arguments), and
    changing their values never recompiles.
    """
    leaves, treedef = jax.tree_util.tree_flatten(fn)
    static = tuple(None if _is_array(leaf) else leaf for leaf in leaves)
    arrays = tuple(leaf for leaf in leaves if _is_array(leaf))
    return FnSpec(treedef, static), arrays


def join_fn(spec: FnSpec, arrays) -> Fn:
    """Inverse of :func:`split_fn` (inside a trace, ``arrays`` are tracers)."""
    it = iter(arrays)
    leaves = [next(it) if leaf is None else leaf for leaf in spec.static_leaves]
    return jax.tree_util.tree_unflatten(spec.treedef, leaves)


class State(NamedTuple):
    """Fields every algorithm's state starts with (DE uses exactly these)."""

    population: jax.Array  # (NP, D) float32, inside [lower, upper]
    fitness: jax.Array  # (NP,) float32, NaN replaced by +inf
    best_x: jax.Array  # (D,) float32, the best member
    best_f: jax.Array  # () float32, its fitness (monotone non-increasing)
    generation: jax.Array  # () int32, generations done
    evaluations: jax.Array  # () int32, calls of fn per individual so far


class Algorithm(NamedTuple):
    """One optimizer: its name, pure functions, and the static facts the runner checks.

    Attributes:
      name: registry name ("de", "ede", "shade").
      init: ``(key, fn, lower, upper, pop_size, params) -> State``.
      step: ``(key, state, fn, lower, upper, params) -> State``, one generation.
      default_params: ``() -> Params`` with the paper's values.
      min_pop_size: smallest NP the mutation can draw its distinct indices from.
      param_ranges: ``((name, lo, hi), ...)`` closed intervals each parameter must lie in.
      pop_size_reason: why ``min_pop_size`` (for error messages).
    """

    name: str
    init: Callable[..., Any]
    step: Callable[..., Any]
    default_params: Callable[[], Any]
    min_pop_size: int
    param_ranges: tuple
    pop_size_reason: str


def uniform_int(u: jax.Array, m) -> jax.Array:
    """Uniform integers in ``{0, ..., m - 1}`` from uniforms ``u`` in [0, 1): ``floor(u m)``.

    JAX's float32 uniforms are multiples of 2^-23, so each value has probability ``1/m`` up
    to a relative error below ``m 2^-23``.
    """
    m = jnp.asarray(m, jnp.int32)
    return jnp.minimum(jnp.floor(u * m.astype(jnp.float32)).astype(jnp.int32), m - 1)


def sanitize(f: jax.Array) -> jax.Array:
    """Fitness ``(NP,)`` as float32 with NaN replaced by ``+inf`` (MODEL.md §7)."""
    f = jnp.asarray(f, jnp.float32)
    return jnp.where(jnp.isnan(f), jnp.inf, f)


def evaluate(fn: Fn, x: jax.Array) -> jax.Array:
    """One vectorised call ``fn(x)`` for a population ``x (NP, D)``, sanitised to ``(NP,)``."""
    f = fn(x)
    if f.shape != x.shape[:1]:
        raise ValueError(f"fn must map (NP, D) = {x.shape} to (NP,), got shape {f.shape}")
    return sanitize(f)


def uniform_population(key: jax.Array, lower: jax.Array, upper: jax.Array, pop_size: int):
    """``(pop_size, D)`` points uniform in the box ``[lower, upper]`` (MODEL.md §8)."""
    u = jax.random.uniform(key, (pop_size, lower.shape[0]), jnp.float32)
    return jnp.clip(lower + u * (upper - lower), lower, upper)


def init_state(key: jax.Array, fn: Fn, lower: jax.Array, upper: jax.Array, pop_size: int):
    """Uniform initial population, evaluated once: the common :class:`State`."""
    pop = uniform_population(key, lower, upper, pop_size)
    fit = evaluate(fn, pop)
    b = jnp.argmin(fit)
    return State(
        population=pop,
        fitness=fit,
        best_x=pop[b],
        best_f=fit[b],
        generation=jnp.zeros((), jnp.int32),
        evaluations=jnp.asarray(pop_size, jnp.int32),
    )


def binomial_crossover(u: jax.Array, target: jax.Array, mutant: jax.Array, cr: jax.Array):
    """Binomial crossover with j_rand (paper Table 1, lines 6-10).

    Args:
      u: (NP, D + 1) uniforms in [0, 1): columns 0..D-1 the mask draws, column D j_rand.
      target: (NP, D) current members.
      mutant: (NP, D) mutant vectors.
      cr: () or (NP,) crossover rate(s).

    Returns:
      (NP, D) trial: mutant where ``rand < CR or j == j_rand``, target elsewhere.
    """
    n, d = target.shape
    j_rand = uniform_int(u[:, d], d)
    take = (u[:, :d] < jnp.reshape(cr, (-1, 1))) | (jnp.arange(d)[None, :] == j_rand[:, None])
    return jnp.where(take, mutant, target)


def select(state, trial: jax.Array, f_trial: jax.Array):
    """Greedy selection ``f(trial) <= f(target)`` and the bookkeeping of the common fields.

    Args:
      state: any algorithm state with the :class:`State` fields.
      trial: (NP, D) trial population (already inside the box).
      f_trial: (NP,) its sanitised fitness.

    Returns:
      ``(state, replaced)``: the state with population, fitness, best, counters updated, and
      the (NP,) bool mask of members replaced.
    """
    replaced = f_trial <= state.fitness
    pop = jnp.where(replaced[:, None], trial, state.population)
    fit = jnp.where(replaced, f_trial, state.fitness)
    b = jnp.argmin(fit)
    new = state._replace(
        population=pop,
        fitness=fit,
        best_x=pop[b],
        best_f=fit[b],
        generation=state.generation + jnp.int32(1),
        evaluations=state.evaluations + jnp.int32(pop.shape[0]),
    )
    return new, replaced
