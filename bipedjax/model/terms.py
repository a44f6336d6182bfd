"""What the paper's E does not see: servo speeds, the ZMP's margin in the foot, the lift.

With ``Config.objective = "walk"`` E gets the penalty (weights in cm^2 per unit^2;
docs/MODEL_NOTES.md)

  P = speed_weight * sum_{k, j} relu(|dq_j/dt|_k - speed_limit)^2      (deg/s)
    + lift_weight * relu(rms_k(H(k) - h_ref) - lift_tol)^2            (cm)
    + margin_weight * sum_k relu(m_ref(k) - m_zmp(k) - margin_tol)^2  (cm)

with m the signed distance to the support region's edge (:func:`support_margin`: the support
sole, or in double support the hull of both soles), dq/dt by :func:`servo_speeds`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from bipedjax.model.kinematics import safe_sqrt, phase
from bipedjax.model.reference import sample_times

__all__ = [
    "mirror_angles",
    "servo_speeds",
    "foot_margin",
    "sole_hull_margin",
    "support_margin",
    "walk_penalty",
]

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
    seq = jnp.concatenate([theta[:-1], nxt], 0)  # theta_0..theta_{N-2}, m(theta_0), m(theta_1)
    d = seq[1:] - seq[:-1]
    speed = d[:-1] * (_DEG / dt)
    accel = (d[1:] - d[:-1]) * (_DEG / (dt * dt))  # centred at theta_1 .. m(theta_0)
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
    return jnp.where(
        (dx <= 0) & (dy <= 0), -jnp.maximum(dx, dy), -jnp.where(out2 > 0, jnp.sqrt(safe), 0.0)
    )


def sole_hull_margin(x, y, bx, by, foot_length, foot_width):
    """Signed distance of points to the edge of the convex hull of two equal soles.

    The hull of the sole R centred at the origin and R + B, B = (bx, by), is R swept along
    the segment 0-B: a hexagon whose edges face +-x, +-y and +-n, n normal to B. Inside, the
    distance to the edge is the least slack over those six half-planes; outside, the distance
    to R, to R + B and to the four segments their corners sweep (which hold the boundary).

    Args:
      x, y: rows, cm.  bx, by: rows (broadcasting), the second sole's centre, cm.
      foot_length, foot_width: each sole (along x, y), cm.

    Returns:
      The broadcast shape, cm: positive inside (to the edge), minus the distance outside.
    """
    a, b = 0.5 * foot_length, 0.5 * foot_width
    nb2 = bx * bx + by * by
    inv = 1.0 / safe_sqrt(jnp.where(nb2 > 0, nb2, 1.0))
    nx = jnp.where(nb2 > 0, -by * inv, 1.0)  # unit normal to B ((1, 0) if B = 0)
    ny = jnp.where(nb2 > 0, bx * inv, 0.0)
    h_n = a * jnp.abs(nx) + b * jnp.abs(ny)  # support of the hull along +-n (n.B = 0)
    p_n = nx * x + ny * y
    depth = jnp.minimum(
        jnp.minimum(
            jnp.minimum(a + jnp.maximum(bx, 0.0) - x, a + jnp.maximum(-bx, 0.0) + x),
            jnp.minimum(b + jnp.maximum(by, 0.0) - y, b + jnp.maximum(-by, 0.0) + y),
        ),
        jnp.minimum(h_n - p_n, h_n + p_n),
    )

    def rect2(u, v):  # squared distance to R, 0 inside
        return jnp.maximum(jnp.abs(u) - a, 0.0) ** 2 + jnp.maximum(jnp.abs(v) - b, 0.0) ** 2

    d2 = jnp.minimum(rect2(x, y), rect2(x - bx, y - by))
    inv_nb2 = 1.0 / jnp.where(nb2 > 0, nb2, 1.0)
    for cx, cy in ((a, b), (a, -b), (-a, b), (-a, -b)):  # corner C to C + B
        ux, uy = x - cx, y - cy
        s = jnp.clip((ux * bx + uy * by) * inv_nb2, 0.0, 1.0)
        ex, ey = ux - s * bx, uy - s * by
        d2 = jnp.minimum(d2, ex * ex + ey * ey)
    return jnp.where(depth >= 0, depth, -safe_sqrt(d2))


def support_margin(x, y, t, S, config):
    """Signed distance of points to the edge of the support region at time t (MODEL.md §2).

    The support sole (:func:`foot_margin`), or in double support (``double_support`` f > 0 and
    t < f Tc/2 or t > Tc - f Tc/2) the hull of it and the swing sole at (-(S/2) cw, -w)
    (:func:`sole_hull_margin`, cw of :func:`~bipedjax.model.kinematics.phase`). With f = 0
    it is :func:`foot_margin` exactly.

    Args:
      x, y: rows, cm.  t: times, s, and S: step lengths, cm, broadcasting against x.
      config: the :class:`~bipedjax.Config` (``foot_length``, ``foot_width``, ``w``, timing).

    Returns:
      The broadcast shape of x, y, t, S, cm: positive inside, negative outside.
    """
    L, W, f = config.foot_length, config.foot_width, config.double_support
    half = (0.5 * f) * config.t_cycle
    double = (f > 0) & ((t < half) | (t > config.t_cycle - half))
    cw = phase(t, config)[2]
    both = sole_hull_margin(x, y, (-0.5 * cw) * S, -config.w, L, W)
    return jnp.where(double, both, foot_margin(x, y, L, W))


def walk_penalty(theta, zx, zy, S, ref, e2, config) -> jax.Array:
    """P (M,) in cm^2 (module docstring) from a population's trajectories.

    Args:
      theta: (N, M, 10) joint angles, rad.
      zx, zy: (N, M) real ZMP, cm.  S: (N, M) step lengths, cm.  ref: (N, 2) reference ZMP, cm.
      e2: (M,) E2 = sum_k (H(k) - h_ref)^2, cm^2.  config: the :class:`~bipedjax.Config`.
    """
    dt = config.dt
    speed, _ = servo_speeds(theta, dt)
    over = jnp.maximum(jnp.abs(speed) - config.speed_limit, 0.0)
    p_speed = config.speed_weight * jnp.sum(over * over, axis=(0, 2))
    lift = jnp.sqrt(e2 / config.n_samples)
    p_lift = config.lift_weight * jnp.maximum(lift - config.lift_tol, 0.0) ** 2
    t = sample_times(config)[:, None]
    m_zmp = support_margin(zx, zy, t, S, config)
    m_ref = support_margin(ref[:, 0:1], ref[:, 1:2], t, S, config)
    gap = jnp.maximum(m_ref - m_zmp - config.margin_tol, 0.0)
    p_margin = config.margin_weight * jnp.sum(gap * gap, axis=0)
    return p_speed + p_lift + p_margin
