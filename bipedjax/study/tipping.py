"""How large a push the robot takes before its support foot tips: the rigid robot's bound.

The battery's pushes (:class:`bipedjax.sim.battery.Episode`) are a constant horizontal force
F = M dv / T on the trunk for T s, M the robot's mass; an episode fails when the support sole
tilts by more than :data:`bipedjax.sim.batch.FOOT_ROTATION_DEG` (its CoP reached an edge).
With the servos holding the pose, the robot is a rigid body standing on the support region
(the support sole, or in double support the hull of both soles, MODEL.md §2). The ground
holds it flat while the moment of F about the pivot edge, F z_t (z_t the trunk point's height,
MODEL.md §1), is below what the contact can oppose, M g d, d the distance along the push from
the nominal ZMP (paper eq. 5, which carries the gait's own inertial forces) to that edge:

    onset = g d T / z_t                                       (cm/s)

Above it the body pivots about the edge. For small angles theta (the rigid inverted pendulum
on the edge, I_e the 7 point masses' moment of inertia about it, z_c the centre of mass's
height, lambda^2 = M g z_c / I_e):

    theta'' = (F z_t - M g d) / I_e + lambda^2 theta     while the push lasts,
    theta'' = -M g d / I_e + lambda^2 theta              after it,

both solved in closed form (cosh/sinh during the push, energy after it) for the largest tilt
theta_max; the push whose theta_max is theta_lim is found by bisection (:func:`tip_bound`), and
a theta that never turns back is a fall.

A gait acts on the robot only through the joint angles of eq. 3-4, which keep the soles flat
and the trunk upright; this bound is what the pose and the nominal ZMP at the push allow before
any of that motion reacts. It neglects the servos' compliance, the contact's softness and
the motion during the tipping: docs/FEEDBACK.md compares it with the walks in MuJoCo.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from bipedjax.errors import ParamError
from bipedjax.model import Config
from bipedjax.model.kinematics import phase
from bipedjax.model.zmp import point_masses

__all__ = ["TipBound", "support_extent", "tip_bound"]

#: The trunk's mass point (MODEL.md §1 order), where the battery's push acts.
TRUNK_POINT = 6


class TipBound(NamedTuple):
    """The rigid robot's push bound in one direction (module docstring)."""

    onset: float  # cm/s: the largest push that leaves the support region flat
    limit: float  # cm/s: the push that tips it by the angle asked
    margin: float  # cm: the nominal ZMP's distance to the pivot edge along the push
    height: float  # cm: the trunk point's height (where the push acts)
    inertia: float  # g cm^2: the 7 point masses' moment of inertia about the pivot edge


def support_extent(t: float, S: float, u, config: Config = Config()) -> float:
    """How far the support region reaches along the unit direction u, cm.

    Args:
      t: the time in the step, s, [0, Tc].  S: the step length, cm (places the swing sole).
      u: (2,) unit (x, y) in the support sole's frame (x forward, the swing sole at y = -w).
      config: the robot (``foot_length``, ``foot_width``, ``w``, ``double_support``).

    Returns:
      max of u . c over the corners c of the support sole (centred at the origin) and, in a
      double-support window (MODEL.md §2), of the swing sole at (-(S/2) cw, -w).
    """
    ux, uy = float(u[0]), float(u[1])
    a, b = 0.5 * config.foot_length, 0.5 * config.foot_width
    reach = a * abs(ux) + b * abs(uy)
    half = 0.5 * config.double_support * config.t_cycle
    if config.double_support > 0 and (t < half or t > config.t_cycle - half):
        cw = float(phase(np.asarray(t, np.float64), config, xp=np)[2])
        reach = max(reach, ux * (-0.5 * cw * S) + uy * (-config.w) + a * abs(ux) + b * abs(uy))
    return reach


def tip_bound(
    points,
    zmp,
    extent: float,
    u,
    config: Config = Config(),
    *,
    duration: float,
    angle_deg: float,
) -> TipBound:
    """The pushes a rigid pose takes along u before its support tips (module docstring).

    Args:
      points: (7, 3) the mass points at the push, cm, in the support sole's frame.
      zmp: (2,) the nominal ZMP there, cm.  extent: the support region's reach along u, cm
        (:func:`support_extent`).  u: (2,) the push's unit direction.
      config: the robot (masses, g).  duration: the push's force lasts this long, s.
      angle_deg: the tilt counted as a rotated foot, deg.

    Returns:
      :class:`TipBound`; onset = limit = 0 where the nominal ZMP is not inside the edge.

    Raises:
      ParamError: points not (7, 3) finite, u not a unit vector, duration or angle_deg not > 0.
    """
    pts = np.asarray(points, np.float64)
    if pts.shape != (7, 3) or not np.all(np.isfinite(pts)):
        raise ParamError("points", pts.shape, "allowed a finite (7, 3) array of mass points, cm")
    if np.asarray(u).shape != (2,) or not abs(math.hypot(float(u[0]), float(u[1])) - 1) < 1e-6:
        raise ParamError("u", u, "allowed a unit vector (x, y)")
    for name, v in (("duration", duration), ("angle_deg", angle_deg)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ParamError(name, v, "allowed a finite number > 0")
    m = np.asarray(point_masses(config), np.float64)
    ux, uy = float(u[0]), float(u[1])
    mass, g, dt = float(m.sum()), float(config.g), float(duration)
    d = float(extent - (ux * zmp[0] + uy * zmp[1]))
    z_t = float(pts[TRUNK_POINT, 2])
    rho = pts[:, 0] * ux + pts[:, 1] * uy - extent
    inertia = float(np.sum(m * (rho * rho + pts[:, 2] ** 2)))
    if d <= 0:
        return TipBound(0.0, 0.0, d, z_t, inertia)
    onset = g * d * dt / z_t
    lam2 = g * float(m @ pts[:, 2]) / inertia  # M g z_c / I_e
    lam, back = math.sqrt(lam2), mass * g * d / inertia
    theta = math.radians(angle_deg)

    def peak(dv: float) -> float:  # theta_max of a push dv (module docstring)
        a = (mass * dv / dt * z_t - mass * g * d) / inertia
        if a <= 0:
            return 0.0
        th1 = a / lam2 * (math.cosh(lam * dt) - 1.0)
        om1 = a / lam * math.sinh(lam * dt)
        disc = back * back - lam2 * (om1 * om1 - lam2 * th1 * th1 + 2.0 * back * th1)
        return math.inf if disc < 0 else (back - math.sqrt(disc)) / lam2

    lo, hi = onset, 2.0 * onset + 1.0
    while peak(hi) < theta:
        lo, hi = hi, 2.0 * hi
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if peak(mid) < theta else (lo, mid)
    return TipBound(onset, 0.5 * (lo + hi), d, z_t, inertia)
