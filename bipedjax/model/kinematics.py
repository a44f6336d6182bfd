"""Walking-pattern generator and leg inverse kinematics (paper eq. 3-4, MODEL.md §1-3).

Every function works on *rows of coordinates*: a coordinate is a scalar or an array of any
shape, and points are (x, y, z) tuples of such rows, so the same code is one sample and a
whole population. The time factors of eq. 3 do not depend on p (:func:`phase`); the knee is
placed by the law of cosines without trigonometry (:func:`knee_offset`), the angles
(:func:`leg_angles`) are for output only (docs/MODEL_NOTES.md).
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
    "joint_angles",
    "forward_kinematics",
]

_EPS = 1e-12


def phase(t, config, xp=jnp):
    """The time factors of eq. 3: (cos(pi t/Tc), sin(pi t/Tc), sin(pi (1 - cos)/2)).

    Args:
      t: time(s) in s, any shape.
      config: the :class:`~bipedjax.Config` (reads ``t_cycle``).
      xp: the array module (``jax.numpy``; NumPy for the config's reach check).

    Returns:
      (cs, sn, lift), each of t's shape.
    """
    a = xp.pi * t / config.t_cycle
    cs = xp.cos(a)
    return cs, xp.sin(a), xp.sin(0.5 * xp.pi * (1.0 - cs))


def gait_positions(ph, p, config):
    """The moving coordinates of eq. 3 (MODEL.md §2): hips and swing ankle.

    Args:
      ph: the triple of :func:`phase`.
      p: gait parameters (S, H, h, n): a sequence of 4 rows or a (4, ...) array, cm.
      config: the :class:`~bipedjax.Config`.

    Returns:
      (hx, hy, hz, ax, az), cm: the support hip (hx, hy, hz) (the swing hip is
      (hx, hy - w, hz)) and the swing ankle joint (ax, -w, az).
    """
    cs, sn, lift = ph
    S, H, h, n = p[0], p[1], p[2], p[3]
    hx = (-0.25 * cs) * S
    hy = sn * n
    hz = (config.d1 + config.d2 + config.d3) - h
    ax = (-0.5 * cs) * S
    az = config.d1 + lift * H
    return hx, hy, hz, ax, az


def _safe_sqrt(x):
    """sqrt with a finite gradient at 0 (the "double where")."""
    ok = x > _EPS
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, x, 1.0)), 0.0)


def _safe_acos(x):
    """acos clipped to [-1, 1] with finite gradients at the ends."""
    lim = 1.0 - 1e-7
    ok = jnp.abs(x) < lim
    return jnp.where(ok, jnp.arccos(jnp.where(ok, x, 0.0)), jnp.arccos(jnp.clip(x, -1.0, 1.0)))


def knee_offset(x, y, z, d2, d3):
    """Knee minus ankle for leg vectors (x, y, z) = Q - A, by the law of cosines (eq. 4).

    MODEL.md §3's K = A + d2 (sin phi, cos phi sin roll, cos phi cos roll) without
    trigonometry (the construction: docs/MODEL_NOTES.md).

    Args:
      x, y, z: rows of equal shape, cm.
      d2, d3: shank and thigh lengths, cm.

    Returns:
      (kx, ky, kz), each of the shape of x, cm.
    """
    rho2 = y * y + z * z
    l2 = x * x + rho2
    inv_l2 = 1.0 / l2
    along_l = 0.5 * (d2 * d2 - d3 * d3 + l2)              # along * l
    perp_l = _safe_sqrt(d2 * d2 * l2 - along_l * along_l)  # perp * l
    ka = along_l * inv_l2
    kpr = perp_l * inv_l2 / _safe_sqrt(rho2)               # perp / (l rho)
    return ka * x + kpr * rho2, ka * y - kpr * x * y, ka * z - kpr * x * z


def moving_coordinates(ph, p, config, stack_legs: bool = False):
    """The 11 coordinates of the mass points that move, as one (11, ...) array.

    Rows: support hip x, y, z (the swing hip is offset by -w in y), swing ankle x, z,
    support knee x, y, z, swing knee x, y, z (cm). The support ankle, the swing ankle's y
    and the trunk's offset from the hips are constants (:func:`mass_points`).

    Args:
      ph: the triple of :func:`phase` (rows or scalars).
      p: (4, ...) gait parameters (S, H, h, n), cm.
      config: the :class:`~bipedjax.Config`.
      stack_legs: place both knees as one (2, ...) computation (fewer, wider loops: faster
        for "fd"; nested forward-mode autodiff ("ad") compiles badly through the stack).

    Returns:
      (11, ...) array, cm.
    """
    d1, d2, d3 = config.d1, config.d2, config.d3
    hx, hy, hz, ax, az = gait_positions(ph, p, config)
    # support leg: A = (0, 0, d1), Q = (hx, hy, hz); swing leg: A = (ax, -w, az), Q = (hx, hy - w, hz)
    if stack_legs:
        kx, ky, kz = knee_offset(jnp.stack([hx, hx - ax]), jnp.stack([hy, hy]),
                                 jnp.stack([hz - d1, hz - az]), d2, d3)
        sx, sy, sz, wx, wy, wz = kx[0], ky[0], kz[0], kx[1], ky[1], kz[1]
    else:
        sx, sy, sz = knee_offset(hx, hy, hz - d1, d2, d3)
        wx, wy, wz = knee_offset(hx - ax, hy, hz - az, d2, d3)
    return jnp.stack([hx, hy, hz, ax, az, sx, sy, sz + d1, wx + ax, wy - config.w, wz + az])


def mass_points(mov, config):
    """The 7 mass points (MODEL.md §1) as (x, y, z) triples, from the moving coordinates.

    Constant coordinates stay scalars (the support ankle (0, 0, d1), the swing ankle's
    y = -w). The trunk point is the waist centre (midpoint of the hips + (0, 0, d4)) plus
    (0, 0, d0/2).

    Args:
      mov: (11, ...) from :func:`moving_coordinates`.
      config: the :class:`~bipedjax.Config`.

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
    """The accelerations of :func:`mass_points` from those of the moving coordinates.

    A coordinate that does not move has acceleration 0.0.

    Args:
      acc: (11, ...) accelerations of the moving coordinates, cm/s^2.

    Returns:
      Seven (ax, ay, az) triples, cm/s^2.
    """
    hx, hy, hz, ax, az, sx, sy, sz, wx, wy, wz = (acc[i] for i in range(11))
    return (
        (0.0, 0.0, 0.0),
        (sx, sy, sz),
        (hx, hy, hz),
        (ax, 0.0, az),
        (wx, wy, wz),
        (hx, hy, hz),
        (hx, hy, hz),
    )


def stack_points(points, shape) -> jax.Array:
    """(..., 7, 3) array of the triples of :func:`mass_points`, constants broadcast to ``shape``."""
    return jnp.stack([jnp.stack([jnp.broadcast_to(jnp.asarray(c, jnp.float32), shape) for c in pt], -1)
                      for pt in points], -2)


def leg_angles(x, y, z, d2, d3):
    """The angles of one leg (eq. 4, as MODEL.md §3 writes them) for (x, y, z) = Q - A.

    Args:
      x, y, z: rows, cm.  d2: shank, d3: thigh length, cm.

    Returns:
      (roll, phi, kappa), rad, each of the shape of x.
    """
    roll = jnp.arctan2(y, z)
    rho = _safe_sqrt(y * y + z * z)
    l = _safe_sqrt(x * x + rho * rho)
    beta = jnp.arctan2(x, rho)
    alpha = _safe_acos((d2 * d2 + l * l - d3 * d3) / (2.0 * d2 * l))
    gamma = _safe_acos((d3 * d3 + l * l - d2 * d2) / (2.0 * d3 * l))
    return roll, beta + alpha, alpha + gamma


def joint_angles(ph, p, config) -> jax.Array:
    """The ten joint angles theta1..theta10 (MODEL.md §3 order), (..., 10) rad.

    Args:
      ph: the triple of :func:`phase`.
      p: (4, ...) gait parameters, cm.
      config: the :class:`~bipedjax.Config`.
    """
    hx, hy, hz, ax, az = gait_positions(ph, p, config)
    rs, ps, ks = leg_angles(hx, hy, hz - config.d1, config.d2, config.d3)
    rw, pw, kw = leg_angles(hx - ax, hy, hz - az, config.d2, config.d3)
    return jnp.stack([rs, ps, ks, ks - ps, -rs, -rw, kw - pw, kw, pw, rw], -1)


def forward_kinematics(theta, a_s, a_w, d2, d3):
    """Knees and hips from the ten angles and the two ankle joints (the inverse of eq. 4).

    The shank leaves the ankle at pitch phi in the plane rolled by ``roll``; the thigh
    leaves the knee at pitch phi - kappa (the knee flexes by kappa).

    Args:
      theta: (10,) joint angles, rad.
      a_s, a_w: (3,) support and swing ankle joints, cm.
      d2, d3: link lengths, cm.

    Returns:
      (K_s, Q_s, K_w, Q_w): four (3,) points, cm.
    """
    def leg(a, roll, phi, kappa):
        def dirn(pitch):
            return jnp.stack([jnp.sin(pitch), jnp.cos(pitch) * jnp.sin(roll), jnp.cos(pitch) * jnp.cos(roll)])
        k = a + d2 * dirn(phi)
        return k, k + d3 * dirn(phi - kappa)

    k_s, q_s = leg(a_s, theta[0], theta[1], theta[2])
    k_w, q_w = leg(a_w, theta[9], theta[8], theta[7])
    return k_s, q_s, k_w, q_w
