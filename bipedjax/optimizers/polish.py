"""Gradient polish: optax Adam from one point, projected to the box, with a non-finite guard.

Used by ``minimize(algo="<algo>+adam")`` to refine the best member an evolutionary run found
(a bipedjax addition to paper §3, off by default). Each step proposes
``x' = clip(x + s * adam(clip_norm(grad f(x))))`` and accepts it when ``f`` and its gradient
are finite there; else x and the Adam state stay and ``s`` shrinks (docs/OPTIMIZERS.md).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

from .base import as_objective, sanitize


class PolishResult(NamedTuple):
    """Outcome of :func:`adam`."""

    best_x: jax.Array  # (D,) best point seen (x0 if nothing better)
    best_f: jax.Array  # () its value, <= f(x0)
    x: jax.Array  # (D,) last accepted iterate
    history: jax.Array  # (steps,) best_f after each step
    rejected: jax.Array  # () int32, proposals rejected as non-finite


@functools.partial(jax.jit, static_argnames=("steps",))
def _adam(fn, x0, lower, upper, learning_rate, max_grad_norm, shrink, steps):
    value_and_grad = jax.value_and_grad(lambda x: fn(x[None])[0])
    tx = optax.chain(optax.clip_by_global_norm(max_grad_norm), optax.adam(learning_rate))
    f0, g0 = value_and_grad(x0)
    f0 = sanitize(f0)

    def body(carry, _):
        x, g, opt, scale, best_x, best_f, rejected = carry
        upd, opt_new = tx.update(g, opt, x)
        x_new = jnp.clip(x + scale * upd, lower, upper)
        f_new, g_new = value_and_grad(x_new)
        ok = jnp.isfinite(f_new) & jnp.all(jnp.isfinite(g_new))
        x, g = jnp.where(ok, x_new, x), jnp.where(ok, g_new, g)
        opt = jax.tree.map(lambda a, b: jnp.where(ok, a, b), opt_new, opt)
        scale = jnp.where(ok, scale, scale * shrink)
        better = ok & (f_new < best_f)
        best_x, best_f = jnp.where(better, x_new, best_x), jnp.where(better, f_new, best_f)
        rejected = rejected + jnp.logical_not(ok).astype(jnp.int32)
        return (x, g, opt, scale, best_x, best_f, rejected), best_f

    carry = (x0, g0, tx.init(x0), jnp.float32(1.0), x0, f0, jnp.zeros((), jnp.int32))
    (x, _, _, _, best_x, best_f, rejected), hist = jax.lax.scan(body, carry, None, length=steps)
    return PolishResult(best_x, best_f, x, hist, rejected)


def adam(fn, x0, lower, upper, *, steps: int = 100, learning_rate=1e-2, max_grad_norm=1.0,
         shrink=0.5) -> PolishResult:
    """Polish ``x0`` by ``steps`` Adam steps on ``fn(x[None])[0]``, projected to the box.

    Args:
      fn: batched objective ``(N, D) -> (N,)``, differentiable by JAX; a jit argument
        (:func:`bipedjax.optimizers.base.as_objective`: the array leaves of a pytree
        callable are traced, a plain function is static).
      x0: (D,) starting point (inside the box).
      lower, upper: (D,) box.
      steps: number of Adam steps K (static), >= 1.
      learning_rate: Adam step size (traced).
      max_grad_norm: ``optax.clip_by_global_norm`` threshold (traced).
      shrink: factor on the step scale after a rejected, non-finite proposal (traced).

    Returns:
      :class:`PolishResult`; ``best_f <= f(x0)`` (NaN counts as +inf).
    """
    f32 = functools.partial(jnp.asarray, dtype=jnp.float32)
    return _adam(as_objective(fn), f32(x0), f32(lower), f32(upper), f32(learning_rate),
                 f32(max_grad_norm), f32(shrink), int(steps))
