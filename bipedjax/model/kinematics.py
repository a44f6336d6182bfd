"""Walking-pattern generator and leg inverse kinematics (paper eq. 3-4, MODEL.md §1-3).

Functions work on rows of coordinates (a scalar or an array of any shape; points are
(x, y, z) tuples of rows), so the same code is one sample or a whole population. The knee
is placed without trigonometry; the angles are for output only (docs/MODEL_NOTES.md).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = [
    "phase",
    "gait_positions",
    "knee_offset",
    "moving_coordinates",
    "mass_points",
    "point_accelerations",
    "stack_points",
    "leg_angles",
    "safe_sqrt",
    "joint_angles",
    "forward_kinematics",
]


def phase(t, config, xp=jnp):
    """The time factors of eq. 3 (MODEL.md §2), which do not depend on p.

    With f = ``config.double_support`` > 0 both feet are down for f Tc/2 at each end of the
    step: the swing foot moves only in between, on tau = clip((t - f Tc/2) / ((1 - f) Tc), 0, 1)
    in place of t/Tc; the hip keeps eq. 3's (docs/MODEL_NOTES.md). f = 0 is eq. 3 bit for bit.

    Args:
      t: times, s, any shape.  config: the :class:`~bipedjax.Config` (``t_cycle``,
        ``double_support``).
      xp: the array module (NumPy for the config's reach check).

    Returns:
      (c, s, cw, lift), each of t's shape: c = cos(pi t/Tc), s = sin(pi t/Tc) (the hip),
      cw = cos(pi tau) (swing sole x = -(S/2) cw; c where f = 0) and sin(pi (1 - cw)/2)
      (the swing sole's height over H).
    """
    a = xp.pi * t / config.t_cycle
    cs = xp.cos(a)
    f = config.double_support
    u = (t - (0.5 * f) * config.t_cycle) / ((1.0 - f) * config.t_cycle)
    tau = xp.where(u <= 0.0, 0.0, xp.where(u >= 1.0, 1.0, u))  # at rest on the window's ends
    cw = xp.where(f > 0, xp.cos(xp.pi * tau), cs)
    return cs, xp.sin(a), cw, xp.sin(0.5 * xp.pi * (1.0 - cw))


def gait_positions(ph, p, config):
    """The hips and the swing ankle of eq. 3 (MODEL.md §2).

    Args:
      ph: the four factors of :func:`phase`.  p: (S, H, h, n), 4 rows or a (4, ...) array, cm.
      config: the :class:`~bipedjax.Config`.

    Returns:
      (hx, hy, hz, ax, az), cm: hips (hx, hy, hz), (hx, hy - w, hz); swing ankle (ax, -w, az).
    """
    cs, sn, cw, lift = ph
    S, H, h, n = p[0], p[1], p[2], p[3]
    hx = (-0.25 * cs) * S
    hy = sn * n
    hz = (config.d1 + config.d2 + config.d3) - h
    ax = (-0.5 * cw) * S
    az = config.d1 + lift * H
    return hx, hy, hz, ax, az


def safe_sqrt(x):
    """sqrt with a finite gradient at 0 (the "double where")."""
    ok = x > 1e-12
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, x, 1.0)), 0.0)


def _safe_acos(x):
    """acos clipped to [-1, 1] with finite gradients at the ends."""
    lim = 1.0 - 1e-7
    ok = jnp.abs(x) < lim
    return jnp.where(ok, jnp.arccos(jnp.where(ok, x, 0.0)), jnp.arccos(jnp.clip(x, -1.0, 1.0)))


def knee_offset(x, y, z, d2, d3):
    """K - A for leg vectors (x, y, z) = Q - A, by the law of cosines (docs/MODEL_NOTES.md),
    one square root per leg.

    Args:
      x, y, z: rows of equal shape, cm.  d2, d3: shank and thigh lengths, cm.

    Returns:
      (kx, ky, kz), each of x's shape, cm.
    """
    rho2 = y * y + z * z
    l2 = x * x + rho2
    inv_l2 = 1.0 / l2
    along_l = 0.5 * (d2 * d2 - d3 * d3 + l2)  # along * l
    ka = along_l * inv_l2
    # perp / (l rho) = sqrt((perp l)^2 / rho^2) / l^2, perp l = sqrt(d2^2 l^2 - along_l^2)
    kpr = safe_sqrt((d2 * d2 * l2 - along_l * along_l) / rho2) * inv_l2
    return ka * x + kpr * rho2, ka * y - kpr * x * y, ka * z - kpr * x * z


def moving_coordinates(ph, p, config, stack_legs: bool = False):
    """The 11 coordinates of the mass points that move (the rest: :func:`mass_points`).

    Args:
      ph: the four factors of :func:`phase`.  p: (4, ...) gait parameters (S, H, h, n), cm.
      config: the :class:`~bipedjax.Config`.
      stack_legs: both knees as one (2, ...) computation (faster "fd"; "ad" compiles badly).

    Returns:
      (11, ...) cm: support hip xyz, swing ankle xz, support knee xyz, swing knee xyz.
    """
    d1, d2, d3 = config.d1, config.d2, config.d3
    hx, hy, hz, ax, az = gait_positions(ph, p, config)
    # support leg: A = (0, 0, d1), Q = (hx, hy, hz);
    # swing leg: A = (ax, -w, az), Q = (hx, hy - w, hz)
    if stack_legs:
        kx, ky, kz = knee_offset(
            jnp.stack([hx, hx - ax]), jnp.stack([hy, hy]), jnp.stack([hz - d1, hz - az]), d2, d3
        )
        sx, sy, sz, wx, wy, wz = kx[0], ky[0], kz[0], kx[1], ky[1], kz[1]
    else:
        sx, sy, sz = knee_offset(hx, hy, hz - d1, d2, d3)
        wx, wy, wz = knee_offset(hx - ax, hy, hz - az, d2, d3)
    return jnp.stack([hx, hy, hz, ax, az, sx, sy, sz + d1, wx + ax, wy - config.w, wz + az])


def mass_points(mov, config):
    """The 7 mass points (MODEL.md §1), constant coordinates as scalars.

    Args:
      mov: (11, ...) from :func:`moving_coordinates`.  config: the :class:`~bipedjax.Config`.

    Returns:
      Seven (x, y, z) triples in MODEL.md §1 order, cm.
    """
    hx, hy, hz, ax, az, sx, sy, sz, wx, wy, wz = (mov[i] for i in range(11))
    w = config.w
    return (
        (0.0, 0.0, config.d1),
        (sx, sy, sz),
        (hx, hy, hz),
        (ax, -w, az),
        (wx, wy, wz),
        (hx, hy - w, hz),
        (hx, hy - 0.5 * w, hz + (config.d4 + 0.5 * config.d0)),
    )


def point_accelerations(acc):
    """The accelerations of :func:`mass_points` (0.0 where a coordinate does not move).

    Args:
      acc: (11, ...) accelerations of the moving coordinates, cm/s^2.

    Returns:
      Seven (ax, ay, az) triples, cm/s^2.
    """
    hx, hy, hz, ax, az, sx, sy, sz, wx, wy, wz = (acc[i] for i in range(11))
    hip = (hx, hy, hz)  # both hips and the trunk
    return ((0.0, 0.0, 0.0), (sx, sy, sz), hip, (ax, 0.0, az), (wx, wy, wz), hip, hip)


def stack_points(points, shape) -> jax.Array:
    """(..., 7, 3) array of the triples of :func:`mass_points`, constants broadcast to ``shape``."""
    return jnp.stack(
        [
            jnp.stack([jnp.broadcast_to(jnp.asarray(c, jnp.float32), shape) for c in pt], -1)
            for pt in points
        ],
        -2,
    )


def leg_angles(x, y, z, d2, d3):
    """The angles of one leg (eq. 4, MODEL.md §3) for (x, y, z) = Q - A.

    Args:
      x, y, z: rows, cm.  d2, d3: shank and thigh lengths, cm.

    Returns:
      (roll, phi, kappa), rad, each of x's shape.
    """
    roll = jnp.arctan2(y, z)
    rho = safe_sqrt(y * y + z * z)
    l = safe_sqrt(x * x + rho * rho)
    beta = jnp.arctan2(x, rho)
    alpha = _safe_acos((d2 * d2 + l * l - d3 * d3) / (2.0 * d2 * l))
    gamma = _safe_acos((d3 * d3 + l * l - d2 * d2) / (2.0 * d3 * l))
    return roll, beta + alpha, alpha + gamma


def joint_angles(ph, p, config) -> jax.Array:
    """The ten joint angles theta1..theta10 (MODEL.md §3 order).

    Args:
      ph: the four factors of :func:`phase`.  p: (4, ...) gait parameters, cm.
      config: the :class:`~bipedjax.Config`.

    Returns:
      (..., 10) angles, rad.
    """
    hx, hy, hz, ax, az = gait_positions(ph, p, config)
    rs, ps, ks = leg_angles(hx, hy, hz - config.d1, config.d2, config.d3)
    rw, pw, kw = leg_angles(hx - ax, hy, hz - az, config.d2, config.d3)
    return jnp.stack([rs, ps, ks, ks - ps, -rs, -rw, kw - pw, kw, pw, rw], -1)


def forward_kinematics(theta, a_s, a_w, d2, d3):
    """Knees and hips from the ten angles and the two ankle joints (the inverse of eq. 4).

    Args:
      theta: (10,) joint angles, rad.  a_s, a_w: (3,) support and swing ankles, cm.
      d2, d3: link lengths, cm.

    Returns:
      (K_s, Q_s, K_w, Q_w): four (3,) points, cm; shank at pitch phi, thigh at phi - kappa.
    """

    def leg(a, roll, phi, kappa):
        def dirn(pitch):
            return jnp.stack(
                [jnp.sin(pitch), jnp.cos(pitch) * jnp.sin(roll), jnp.cos(pitch) * jnp.cos(roll)]
            )

        k = a + d2 * dirn(phi)
        return k, k + d3 * dirn(phi - kappa)

    k_s, q_s = leg(a_s, theta[0], theta[1], theta[2])
    k_w, q_w = leg(a_w, theta[9], theta[8], theta[7])
    return k_s, q_s, k_w, q_w
