"""Distinct random member indices (MODEL.md §8's r1, r2, ... != i), one uniform number each and
no permutation: the sorted-exclusion trick of docs/OPTIMIZERS.md, elementwise on (M,) int32.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .base import uniform_int

__all__ = ["draw_distinct"]

_SENTINEL = jnp.iinfo(jnp.int32).max  # stands for "no value": never <= a drawn index


def _insert(cols: list, r: jax.Array) -> list:
    """Insert ``r (M,)`` into the row-wise ascending columns ``cols`` (list of (M,))."""
    if not cols:
        return [r]
    out = [jnp.minimum(cols[0], r)]
    out += [jnp.maximum(cols[j - 1], jnp.minimum(cols[j], r)) for j in range(1, len(cols))]
    return out + [jnp.maximum(cols[-1], r)]


def draw_distinct(u: jax.Array, n, exclude: jax.Array) -> jax.Array:
    """Draw ``num`` indices per row, distinct from each other and from the row's exclusions.

    Args:
      u: (M, num) uniforms in [0, 1), one per index to draw.
      n: int or () int32 array: indices come from ``{0, ..., n - 1}``; needs ``n >= k + num``.
      exclude: (M, k) int indices each row must avoid; entries may repeat, all ``< n``.

    Returns:
      (M, num) int32, each row uniform over ordered tuples of distinct allowed indices.
    """
    if isinstance(n, int) and n < exclude.shape[1] + u.shape[1]:
        raise ValueError(
            f"need n >= {exclude.shape[1] + u.shape[1]} to draw {u.shape[1]} "
            f"indices avoiding {exclude.shape[1]}, got n = {n}"
        )
    exclude = exclude.astype(jnp.int32)
    cols: list = []
    n_free = jnp.asarray(n, jnp.int32) - jnp.zeros(exclude.shape[:1], jnp.int32)
    for c in range(exclude.shape[1]):
        e = exclude[:, c]
        seen = jnp.zeros(e.shape, bool)
        for prev in range(c):
            seen = seen | (exclude[:, prev] == e)
        cols = _insert(cols, jnp.where(seen, _SENTINEL, e))
        n_free = n_free - jnp.logical_not(seen).astype(jnp.int32)
    out = []
    for t in range(u.shape[1]):
        r = uniform_int(u[:, t], n_free)
        for s in cols:
            r = r + (r >= s).astype(jnp.int32)
        out.append(r)
        cols = _insert(cols, r)
        n_free = n_free - 1
    return jnp.stack(out, axis=1)
