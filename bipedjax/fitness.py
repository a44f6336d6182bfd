"""The batched objective E (paper eq. 11, MODEL.md §7): one vectorized call per population.

:func:`fitness` accepts weights of any leading batch shape (..., D), flattens them to
a population of M members, pads M up to a multiple of :data:`BLOCK` and evaluates
the closed-loop rollout of :mod:`bipedjax.rollout` for all members at once (one
``lax.scan`` over the N samples whose body is the whole population's step).

Batch invariance: XLA's CPU code for an elementwise loop treats a trailing partial
vector differently from full vectors, so a member's float32 result could depend on
how many members share its batch. Padding every population to whole blocks of
:data:`BLOCK` lanes keeps each member's arithmetic identical whatever the batch
size (tested in ``tests/test_fitness.py``).

:func:`fitness_fn` binds a config for the optimizers as a :class:`FitnessFn`, a pytree
whose leaves are the config's float values, so that compiled optimizer programs take the
config as data (never as constants XLA or LLVM could fold into the arithmetic) and
flatten vmapped runs into one population: the optimizers see exactly :func:`fitness`'s
numbers.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from jax import custom_batching

from bipedjax.config import Config
from bipedjax.population import population_terms
from bipedjax.rollout import _check_weights

__all__ = ["fitness", "objective_terms", "fitness_fn", "FitnessFn", "BLOCK"]

#: Members are evaluated in whole blocks of this many lanes (padding with zeros).
BLOCK = 8


def _pad(flat: jax.Array) -> tuple[jax.Array, int]:
    m = flat.shape[0]
    pad = (-m) % BLOCK
    if pad:
        flat = jnp.concatenate([flat, jnp.zeros((pad, flat.shape[1]), flat.dtype)])
    return flat, m


@functools.partial(jax.jit, static_argnums=2)
def _terms_flat(flat: jax.Array, c: dict, static: tuple[int, int, str]) -> jax.Array:
    """(M, 3) [E, E1, E2] for (M, D) weights."""
    # The barrier keeps the config opaque when an outer jit makes it a constant, so
    # XLA cannot constant-fold it into different (not bit-identical) arithmetic.
    c = jax.lax.optimization_barrier(c)
    padded, m = _pad(flat)
    return population_terms(padded, c, static)[:m]


def _terms(weights, c: dict, static: tuple[int, int, str]) -> jax.Array:
    """(..., 3) [E, E1, E2] for (..., D) weights, the config as arrays ``c`` (Config.arrays())."""
    w = _check_weights(weights, static[1])
    lead = w.shape[:-1]
    return _terms_flat(w.reshape((-1, w.shape[-1])), c, static).reshape(lead + (3,))


def objective_terms(weights, config: Config = Config()) -> jax.Array:
    """[E, E1, E2] (eq. 9-11) for weights of shape (..., D); returns (..., 3), cm^2."""
    return _terms(weights, config.arrays(), config.static)


def fitness(weights, config: Config = Config()) -> jax.Array:
    """The objective E (eq. 11) for weights of any leading batch shape.

    Args:
      weights: (..., D) NARX-MLP weight vectors (D = 76 for the default q = 8).
      config: the model configuration; its ``accel`` picks "fd" or "ad".

    Returns:
      (...,) float32 E in cm^2; +inf where E is not finite.
    """
    return objective_terms(weights, config)[..., 0]


def _fitness_data(weights, c: dict, static: tuple[int, int, str]) -> jax.Array:
    """E (...,) for (..., D) weights with the config as arrays ``c``."""
    return _terms(weights, c, static)[..., 0]


@functools.lru_cache(maxsize=None)
def _batch_invariant(static: tuple[int, int, str]):
    """``f(x, c)``: :func:`_fitness_data` with the runs-flattening vmap rule and a VJP."""
    plain = functools.partial(_fitness_data, static=static)

    @custom_batching.custom_vmap
    def batched(x, c):
        return plain(x, c)

    @batched.def_vmap
    def _flatten_runs(axis_size, in_batched, x, c):
        x_b, c_b = in_batched
        if any(jax.tree.leaves(c_b)):  # a batch of configs: the plain batching rule
            axes = (0 if x_b else None, jax.tree.map(lambda b: 0 if b else None, c_b))
            return jax.vmap(plain, in_axes=axes, axis_size=axis_size)(x, c), True
        if not x_b:
            return batched(x, c), False
        return batched(x.reshape((-1, x.shape[-1])), c).reshape(x.shape[:-1]), True

    @jax.custom_vjp
    def f(x, c):
        return batched(x, c)

    def fwd(x, c):
        # symbolic zeros: differentiate the config only when asked to, so that the weights'
        # gradient is exactly jax.grad(fitness)'s (the same backward program)
        if any(p.perturbed for p in jax.tree.leaves(c)):
            return jax.vjp(plain, x.value, jax.tree.map(lambda p: p.value, c))
        cv = jax.tree.map(lambda p: p.value, c)
        return jax.vjp(lambda xx: plain(xx, cv), x.value)

    def bwd(pullback, g):
        cts = pullback(g)
        return cts if len(cts) == 2 else (cts[0], None)

    f.defvjp(fwd, bwd, symbolic_zeros=True)
    return f


@jax.tree_util.register_pytree_node_class
class FitnessFn:
    """``fn((..., D)) -> (...,)``: the objective E (eq. 11) of one configuration.

    The callable :func:`fitness_fn` returns. It is a pytree: its leaves are the float
    config values (``arrays``, the dict of :meth:`Config.arrays` as float32 JAX scalars),
    its static part the shape-setting ``(n_samples, hidden, accel)``. The optimizers
    (:func:`bipedjax.optimizers.base.split_fn`) pass the leaves to their compiled programs
    as arguments, so the config is data there, as in a direct :func:`fitness` call:

    * XLA cannot constant-fold the config into the arithmetic, which with the XLA CPU
      flags of :mod:`bipedjax.xla_setup` changed the last bits of E in "ad" mode against
      a direct call (measured: 1 of 60 members); the optimizers see exactly the numbers
      :func:`fitness` gives;
    * configs that differ only in float values (``lam``, ``h_ref``, masses, ...) share
      one compiled program.

    Under ``jax.vmap`` the runs are flattened into one population (see :func:`fitness_fn`).

    Attributes:
      arrays: dict of () / (4,) float32 arrays, the traced config.
      static: ``(n_samples, hidden, accel)``.
    """

    def __init__(self, arrays: dict, static: tuple[int, int, str]):
        self.arrays = arrays
        self.static = static

    def __call__(self, x: jax.Array) -> jax.Array:
        return _batch_invariant(self.static)(x, self.arrays)

    def tree_flatten(self):
        return (self.arrays,), self.static

    @classmethod
    def tree_unflatten(cls, static, children):
        return cls(children[0], static)

    def __repr__(self) -> str:
        return f"FitnessFn(static={self.static})"


@functools.lru_cache(maxsize=None)
def fitness_fn(config: Config = Config()) -> FitnessFn:
    """``fn((NP, D)) -> (NP,)`` for the optimizers: :func:`fitness` bound to a config.

    The optimizers batch R independent runs with ``jax.vmap``. Under a plain vmap the
    population kernel sees an extra leading axis, and XLA's fusion (hence float32
    rounding) can then depend on R: with populations of <= 16 members, a member's E in a
    batch of 3 runs differed in the last bits from the same member alone, which in "fd"
    sends a DE run elsewhere. This function's vmap rule instead flattens the runs into
    one population of R * NP members, along which :func:`fitness` is batch-invariant (it
    pads to whole blocks), so run r of a batch sees exactly the numbers it sees alone.

    The result is a :class:`FitnessFn` pytree whose leaves are the config values, so the
    optimizers trace the config instead of baking it in (bit-identical to :func:`fitness`;
    a float-only config change does not recompile). One object per config (cached).
    Reverse mode (``jax.grad``, the Adam polish) differentiates :func:`fitness` itself,
    with respect to the weights and the config leaves.
    """
    arrays = {k: jnp.asarray(v) for k, v in config.arrays().items()}
    return FitnessFn(arrays, config.static)
