"""Gradient polish: optax Adam from one point, projected to the box, with a non-finite guard
(``minimize(algo="<algo>+adam")``, a bipedjax addition to paper §3; docs/OPTIMIZERS.md).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .base import as_objective, sanitize

__all__ = [
    "DEFAULT_LEARNING_RATE",
    "DEFAULT_MAX_GRAD_NORM",
    "DEFAULT_STEPS",
    "PolishResult",
    "adam",
]

#: The polish's defaults, for :func:`adam`, ``minimize(algo="<algo>+adam")`` and ``train``.
DEFAULT_STEPS = 100
DEFAULT_LEARNING_RATE = 1e-2
DEFAULT_MAX_GRAD_NORM = 1.0


class PolishResult(NamedTuple):
    """Outcome of :func:`adam`."""

    best_x: jax.Array  # (D,) best point seen (x0 if nothing better)
    best_f: jax.Array  # () its value, <= f(x0)
    x: jax.Array  # (D,) last accepted iterate
    history: jax.Array  # (steps,) best_f after each step
    rejected: jax.Array  # () int32, proposals rejected as non-finite


@functools.partial(jax.jit, static_argnames=("steps",))
def _adam(fn, x0, lower, upper, learning_rate, max_grad_norm, shrink, steps):
    import optax  # on the first polish: a training without one does not import it (0.1 s)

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


def adam(
    fn,
    x0,
    lower,
    upper,
    *,
    steps: int = DEFAULT_STEPS,
    learning_rate=DEFAULT_LEARNING_RATE,
    max_grad_norm=DEFAULT_MAX_GRAD_NORM,
    shrink=0.5,
) -> PolishResult:
    """Polish ``x0`` by ``steps`` Adam steps on ``fn(x[None])[0]``, projected to the box.

    Args:
      fn: batched objective ``(N, D) -> (N,)``, differentiable by JAX (a jit argument).
      x0, lower, upper: (D,) starting point inside the box, and the box.
      steps: number of Adam steps K >= 1 (static).
      learning_rate, max_grad_norm: Adam's step size and ``clip_by_global_norm`` threshold.
      shrink: factor on the step scale after a rejected, non-finite proposal.

    Returns:
      :class:`PolishResult`; ``best_f <= f(x0)`` (NaN counts as +inf).
    """
    f32 = functools.partial(jnp.asarray, dtype=jnp.float32)
    return _adam(
        as_objective(fn),
        f32(x0),
        f32(lower),
        f32(upper),
        f32(learning_rate),
        f32(max_grad_norm),
        f32(shrink),
        int(steps),
    )
