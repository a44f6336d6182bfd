"""What the paper's E does not see: servo speeds, the ZMP's margin in the foot, the lift.

With ``Config.objective = "walk"`` E gets the penalty (weights in cm^2 per unit^2;
docs/MODEL_NOTES.md)

  P = speed_weight * sum_{k, j} relu(|dq_j/dt|_k - speed_limit)^2      (deg/s)
    + lift_weight * relu(rms_k(H(k) - h_ref) - lift_tol)^2            (cm)
    + margin_weight * sum_k relu(m_ref(k) - m_zmp(k) - margin_tol)^2  (cm)

with m the signed distance to the foot's edge (:func:`foot_margin`), dq/dt by :func:`servo_speeds`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["mirror_angles", "servo_speeds", "foot_margin", "walk_penalty"]

_DEG = 180.0 / jnp.pi


def mirror_angles(theta: jax.Array) -> jax.Array:
    """The next step's angles (..., 10) in this step's joint order: legs swap, rolls flip.

    Args:
      theta: (..., 10) joint angles, rad.

    Returns:
      (..., 10): theta1' = -theta10, theta2..4' = theta9..7, theta5' = -theta6, and back.
    """
    t = [theta[..., i] for i in range(10)]
    return jnp.stack([-t[9], t[8], t[7], t[6], -t[5], -t[4], t[3], t[2], t[1], -t[0]], -1)


def servo_speeds(theta: jax.Array, dt) -> tuple[jax.Array, jax.Array]:
    """Joint speeds and accelerations of the cyclic two-step servo trajectory.

    Args:
      theta: (N, ..., 10) joint angles of one step, rad (leading axis: samples).
      dt: the sample interval, s.

    Returns:
      (speed deg/s, accel deg/s^2), each (N-1, ..., 10): every transition of the period, the
      jump into the mirrored next step included.
    """
    nxt = mirror_angles(theta[:2])
    seq = jnp.concatenate([theta[:-1], nxt], 0)         # theta_0..theta_{N-2}, m(theta_0), m(theta_1)
    d = seq[1:] - seq[:-1]
    speed = d[:-1] * (_DEG / dt)
    accel = (d[1:] - d[:-1]) * (_DEG / (dt * dt))     # centred at theta_1 .. m(theta_0)
    return speed, accel


def foot_margin(x, y, foot_length, foot_width):
    """Signed distance of points to the edge of a sole centred at the origin.

    Args:
      x, y: rows, cm.  foot_length, foot_width: the sole, cm.

    Returns:
      x's shape, cm: min(L/2 - |x|, W/2 - |y|) inside, minus the distance to the sole outside.
    """
    dx = jnp.abs(x) - 0.5 * foot_length
    dy = jnp.abs(y) - 0.5 * foot_width
    out2 = jnp.maximum(dx, 0.0) ** 2 + jnp.maximum(dy, 0.0) ** 2
    safe = jnp.where(out2 > 0, out2, 1.0)
    return jnp.where((dx <= 0) & (dy <= 0), -jnp.maximum(dx, dy), -jnp.where(out2 > 0, jnp.sqrt(safe), 0.0))


def walk_penalty(theta, zx, zy, ref, e2, config) -> jax.Array:
    """P (M,) in cm^2 (module docstring) from a population's trajectories.

    Args:
      theta: (N, M, 10) joint angles, rad.
      zx, zy: (N, M) real ZMP, cm.  ref: (N, 2) reference ZMP, cm.
      e2: (M,) E2 = sum_k (H(k) - h_ref)^2, cm^2.  config: the :class:`~bipedjax.Config`.
    """
    dt = config.dt
    speed, _ = servo_speeds(theta, dt)
    over = jnp.maximum(jnp.abs(speed) - config.speed_limit, 0.0)
    p_speed = config.speed_weight * jnp.sum(over * over, axis=(0, 2))
    lift = jnp.sqrt(e2 / config.n_samples)
    p_lift = config.lift_weight * jnp.maximum(lift - config.lift_tol, 0.0) ** 2
    m_zmp = foot_margin(zx, zy, config.foot_length, config.foot_width)
    m_ref = foot_margin(ref[:, 0], ref[:, 1], config.foot_length, config.foot_width)[:, None]
    gap = jnp.maximum(m_ref - m_zmp - config.margin_tol, 0.0)
    p_margin = config.margin_weight * jnp.sum(gap * gap, axis=0)
    return p_speed + p_lift + p_margin
