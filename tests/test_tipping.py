"""The rigid robot's push bound (bipedjax.study.tipping) against an integration of the rigid
body pivoting about its edge, exact in the angle, and the support region's reach."""

from __future__ import annotations

import math

import numpy as np
import pytest

import bipedjax as bj
from bipedjax.errors import ParamError
from bipedjax.model.zmp import point_masses
from bipedjax.study import analysis as an
from bipedjax.study import tipping as tp

T_PUSH = 0.05


def _pose(config):
    """(7, 3) the mass points of the mid-range constant gait at a quarter step, cm."""
    lo, hi = np.asarray(config.lo), np.asarray(config.hi)
    r = bj.rollout(an.constant_gait_weights(0.5 * (lo + hi), config), config)
    return np.asarray(r.points, np.float64)[len(r.times) // 4]


def _peak_integrated(points, extent, u, config, dv, dt=1e-4):
    """The largest tilt of the rigid pose pushed by dv (cm/s) for T_PUSH s at its trunk point,
    pivoting about the edge at reach ``extent`` along u (RK4; sin and cos of the angle, not
    their small-angle forms); +inf if it tips over. The pose is static: its ZMP is the ground
    projection of its centre of mass."""
    m = np.asarray(point_masses(config), np.float64)
    mass, g = m.sum(), config.g
    rho = points[:, 0] * u[0] + points[:, 1] * u[1] - extent  # <= 0 inside the edge
    z = points[:, 2]
    inertia = np.sum(m * (rho * rho + z * z))
    force = mass * dv / T_PUSH

    def torque(th, t):  # tipping outward > 0
        c, s = math.cos(th), math.sin(th)
        grav = g * np.sum(m * (rho * c + z * s))
        push = force * (-rho[tp.TRUNK_POINT] * s + z[tp.TRUNK_POINT] * c) if t < T_PUSH else 0.0
        return (grav + push) / inertia

    th, om, t, top = 0.0, 0.0, 0.0, 0.0
    while t < 2.0:
        if th <= 0.0 and om <= 0.0 and torque(0.0, t) <= 0.0:  # the ground holds it flat
            th, om = 0.0, 0.0
            if t >= T_PUSH:
                return top
        else:

            def f(y, tt):
                return np.array([y[1], torque(y[0], tt)])

            y = np.array([th, om])
            k1 = f(y, t)
            k2 = f(y + 0.5 * dt * k1, t + 0.5 * dt)
            k3 = f(y + 0.5 * dt * k2, t + 0.5 * dt)
            k4 = f(y + dt * k3, t + dt)
            th, om = y + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            top = max(top, th)
            if t >= T_PUSH and om < 0.0:  # past its peak
                return top
            if th > 0.5:
                return math.inf
        t += dt
    return top


@pytest.mark.parametrize("u", [(1.0, 0.0), (0.0, -1.0)])
def test_tip_bound_matches_the_rigid_body_integrated(u):
    config = bj.Config()
    pts = _pose(config)
    m = np.asarray(point_masses(config), np.float64)
    com = m @ pts[:, :2] / m.sum()  # a static pose's ZMP
    ext = tp.support_extent(0.25 * config.t_cycle, 9.0, u, config)
    b = tp.tip_bound(pts, com, ext, u, config, duration=T_PUSH, angle_deg=2.0)
    assert 0 < b.onset < b.limit
    assert b.margin == pytest.approx(ext - com @ np.asarray(u))
    # below the onset the ground holds the pose flat; above it, it tilts
    assert _peak_integrated(pts, ext, u, config, 0.98 * b.onset) == 0.0
    assert _peak_integrated(pts, ext, u, config, 1.05 * b.onset) > 0.0
    # the push the integration tips by 2 degrees, by bisection, against the closed form's
    lo, hi = b.onset, 3.0 * b.limit
    for _ in range(18):
        mid = 0.5 * (lo + hi)
        below = _peak_integrated(pts, ext, u, config, mid) < math.radians(2)
        lo, hi = (mid, hi) if below else (lo, mid)
    assert 0.5 * (lo + hi) == pytest.approx(b.limit, rel=0.005)


def test_tip_bound_is_zero_with_the_zmp_at_the_edge():
    config = bj.Config()
    pts = _pose(config)
    b = tp.tip_bound(pts, (5.0, 0.0), 5.0, (1.0, 0.0), config, duration=T_PUSH, angle_deg=2.0)
    assert (b.onset, b.limit) == (0.0, 0.0)


@pytest.mark.parametrize(
    "kw, name",
    [
        ({"points": np.zeros((6, 3))}, "points"),
        ({"u": (1.0, 1.0)}, "u"),
        ({"duration": 0.0}, "duration"),
        ({"angle_deg": -1.0}, "angle_deg"),
    ],
)
def test_tip_bound_refuses_bad_input_by_name(kw, name):
    config = bj.Config()
    args = dict(points=_pose(config), u=(1.0, 0.0), duration=T_PUSH, angle_deg=2.0) | kw
    with pytest.raises(ParamError, match=name):
        tp.tip_bound(
            args["points"],
            (0.0, 0.0),
            5.0,
            args["u"],
            config,
            duration=args["duration"],
            angle_deg=args["angle_deg"],
        )


def test_support_extent_single_and_double_support():
    one = bj.Config()
    L, W = one.foot_length, one.foot_width
    s = 9.0
    t = 0.5 * one.t_cycle
    assert tp.support_extent(t, s, (1, 0), one) == pytest.approx(0.5 * L)
    assert tp.support_extent(t, s, (0, -1), one) == pytest.approx(0.5 * W)
    r2 = 1 / math.sqrt(2)
    assert tp.support_extent(t, s, (r2, r2), one) == pytest.approx(r2 * 0.5 * (L + W))
    two = bj.Config(double_support=0.4)
    assert tp.support_extent(t, s, (0, -1), two) == pytest.approx(0.5 * W)  # mid-step: one sole
    # at the step's start the swing sole is down behind at (-S/2, -w)
    assert tp.support_extent(0.0, s, (0, -1), two) == pytest.approx(two.w + 0.5 * W)
    assert tp.support_extent(0.0, s, (-1, 0), two) == pytest.approx(0.5 * s + 0.5 * L)
    assert tp.support_extent(0.0, s, (1, 0), two) == pytest.approx(0.5 * L)
    # at its end, ahead at (+S/2, -w)
    assert tp.support_extent(two.t_cycle, s, (1, 0), two) == pytest.approx(0.5 * s + 0.5 * L)
