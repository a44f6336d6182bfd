"""Reference ZMP trajectory of one step (paper eq. 1-2, MODEL.md §6).

Periodic cubic splines: x(t) = S/2 t/Tc - S/4 + r(t), r of period Tc through 0, Td, Td + Ts;
y of period 2 Tc through the knots of two mirrored steps. A K x K cyclic solve in JAX (no
scipy at run time; scipy's periodic ``CubicSpline`` is the test oracle).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = [
    "periodic_spline_coeffs",
    "periodic_spline_eval",
    "reference",
    "sample_times",
    "zmp_reference",
]


def periodic_spline_coeffs(knots: jax.Array, values: jax.Array, period: jax.Array) -> jax.Array:
    """Second derivatives M (K,) of the C2 periodic cubic spline through the knots.

    Args:
      knots, values: (K,) increasing times in [0, period), K >= 3, and the values there.
      period: () the period (values[0] again at knots[0] + period).

    Returns:
      (K,) second derivatives at the knots.
    """
    k = knots.shape[0]
    t_next = jnp.concatenate([knots[1:], knots[:1] + period])
    h = t_next - knots  # h_i = t_{i+1} - t_i
    h_prev = jnp.roll(h, 1)  # h_{i-1}
    y_next = jnp.roll(values, -1)
    y_prev = jnp.roll(values, 1)
    rhs = 6.0 * ((y_next - values) / h - (values - y_prev) / h_prev)
    row = jnp.arange(k)[:, None]
    col = jnp.arange(k)[None, :]  # the cyclic tridiagonal matrix, by masks (no scatters)
    a = jnp.where(col == row, (2.0 * (h_prev + h))[:, None], 0.0)
    a = jnp.where(col == (row + 1) % k, h[:, None], a)
    a = jnp.where(col == (row - 1) % k, h_prev[:, None], a)
    return jnp.linalg.solve(a.astype(values.dtype), rhs)


def periodic_spline_eval(t, knots, values, second, period) -> jax.Array:
    """The periodic cubic spline of :func:`periodic_spline_coeffs` at times t (any shape)."""
    tau = jnp.mod(t - knots[0], period) + knots[0]
    i = jnp.clip(
        jnp.searchsorted(knots, tau, side="right", method="compare_all") - 1, 0, knots.shape[0] - 1
    )
    t_next = jnp.concatenate([knots[1:], knots[:1] + period])
    y_next = jnp.roll(values, -1)
    m_next = jnp.roll(second, -1)
    t0, t1 = knots[i], t_next[i]
    y0, y1, m0, m1 = values[i], y_next[i], second[i], m_next[i]
    h = t1 - t0
    a, b = t1 - tau, tau - t0
    return (
        (m0 * a**3 + m1 * b**3) / (6.0 * h)
        + (y0 / h - m0 * h / 6.0) * a
        + (y1 / h - m1 * h / 6.0) * b
    )


def reference(t: jax.Array, config) -> jax.Array:
    """Reference ZMP (eq. 1-2) at times t.

    Args:
      t: (T,) times, s (any values).  config: the :class:`~bipedjax.Config`.

    Returns:
      (T, 2) reference (x, y), cm, in the support-foot frame.
    """
    tc, td, ts = (jnp.asarray(v, jnp.float32) for v in (config.t_cycle, config.t_dsp, config.t_ssp))
    s, w = config.step, config.w
    zero = jnp.zeros_like(tc)
    kx = jnp.stack([zero, td, td + ts])
    trend = lambda tt: s / 2.0 * tt / tc - s / 4.0  # noqa: E731
    vx = jnp.stack([-s / 4.0, config.x_leave, config.x_land]) - trend(kx)
    mx = periodic_spline_coeffs(kx, vx, tc)
    x = trend(t) + periodic_spline_eval(t, kx, vx, mx, tc)
    ky = jnp.stack([zero, td, td + ts, tc, tc + td, tc + td + ts])
    yl, yd = config.y_leave, config.y_land
    vy = jnp.stack([-w / 2.0, yl, yd, -w / 2.0, -w - yl, -w - yd])
    my = periodic_spline_coeffs(ky, vy, 2.0 * tc)
    y = periodic_spline_eval(t, ky, vy, my, 2.0 * tc)
    return jnp.stack([x, y], -1)


def sample_times(config) -> jax.Array:
    """(N,) sample times t_k = k Tc / (N - 1) (MODEL.md §4), s."""
    return jnp.arange(config.n_samples, dtype=jnp.float32) * config.dt


@jax.jit
def zmp_reference(config) -> jax.Array:
    """The reference ZMP at the N sample times of one step (paper eq. 1-2).

    Args:
      config: the :class:`~bipedjax.Config`.

    Returns:
      (N, 2) float32 (x_ref, y_ref), cm, in the support-foot frame.
    """
    return reference(sample_times(config), config)
