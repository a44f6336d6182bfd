"""The JAX model's analytic identities (MODEL.md §2-6)."""

import numpy as np
import jax
import jax.numpy as jnp
from scipy.interpolate import CubicSpline

import bipedjax as bj
from bipedjax.model import kinematics as kin
from bipedjax.model import reference as refm
from bipedjax.model.zmp import point_masses, zmp_of_points


def _random_tp(n, config, seed=0):
    rng = np.random.default_rng(seed)
    t = rng.uniform(0.0, config.t_cycle, n).astype(np.float32)
    p = rng.uniform(config.lo, config.hi, (n, 4)).astype(np.float32)
    return t, p


def test_fk_after_ik_returns_knee_and_hip():
    c = bj.Config()
    t, p = _random_tp(300, c)
    theta, pts = bj.gait(t, p, c)
    k_s, q_s, k_w, q_w = jax.vmap(kin.forward_kinematics, in_axes=(0, 0, 0, None, None))(
        theta, pts[:, 0], pts[:, 3], c.d2, c.d3
    )
    np.testing.assert_allclose(k_s, pts[:, 1], atol=2e-5, err_msg="support knee")
    np.testing.assert_allclose(q_s, pts[:, 2], atol=2e-5, err_msg="support hip")
    np.testing.assert_allclose(k_w, pts[:, 4], atol=2e-5, err_msg="swing knee")
    np.testing.assert_allclose(q_w, pts[:, 5], atol=2e-5, err_msg="swing hip")
    # link lengths
    np.testing.assert_allclose(np.linalg.norm(pts[:, 1] - pts[:, 0], axis=-1), c.d2, atol=2e-5)
    np.testing.assert_allclose(np.linalg.norm(pts[:, 2] - pts[:, 1], axis=-1), c.d3, atol=2e-5)


def test_paper_angle_identities():
    c = bj.Config()
    t, p = _random_tp(200, c, seed=1)
    th, _ = bj.gait(t, p, c)
    th = np.asarray(th)
    one = np.stack([np.asarray(bj.gait(t[i], p[i], c)[0]) for i in range(5)])
    np.testing.assert_allclose(one, th[:5], atol=1e-6, err_msg="one sample vs a batch")
    np.testing.assert_allclose(th[:, 4], -th[:, 0], atol=1e-7, err_msg="theta5 = -theta1")
    np.testing.assert_allclose(th[:, 5], -th[:, 9], atol=1e-7, err_msg="theta6 = -theta10")
    np.testing.assert_allclose(
        th[:, 1], th[:, 2] - th[:, 3], atol=1e-6, err_msg="theta2 = theta3 - theta4"
    )
    np.testing.assert_allclose(
        th[:, 8], th[:, 7] - th[:, 6], atol=1e-6, err_msg="theta9 = theta8 - theta7"
    )
    assert np.all(th[:, 2] > 0) and np.all(th[:, 7] > 0), "knees flex forward"


def test_algebraic_knee_equals_trigonometric_knee():
    """The law-of-cosines knee (knee_offset) is MODEL.md §3's K = A + d2 (sin phi, ...)."""
    c = bj.Config()
    t, p = _random_tp(300, c, seed=2)
    theta, pts = bj.gait(t, p, c)
    for leg, ankle, knee, roll, phi in (("support", 0, 1, 0, 1), ("swing", 3, 4, 9, 8)):
        r, f = np.asarray(theta[:, roll]), np.asarray(theta[:, phi])
        trig = np.asarray(pts[:, ankle]) + c.d2 * np.stack(
            [np.sin(f), np.cos(f) * np.sin(r), np.cos(f) * np.cos(r)], -1
        )
        np.testing.assert_allclose(pts[:, knee], trig, atol=3e-5, err_msg=f"{leg} knee")


def test_gait_positions_match_model_equations():
    c = bj.Config()
    S, H, h, n = 9.0, 1.5, 3.0, 2.0
    for t in (0.0, 0.2, 0.45, 0.9):
        _, pts = bj.gait(t, jnp.array([S, H, h, n]), c)
        cs, sn = np.cos(np.pi * t / c.t_cycle), np.sin(np.pi * t / c.t_cycle)
        np.testing.assert_allclose(pts[0], [0, 0, c.d1], atol=1e-6)
        np.testing.assert_allclose(
            pts[2], [-(S / 4) * cs, n * sn, c.d1 + c.d2 + c.d3 - h], atol=1e-5
        )
        np.testing.assert_allclose(pts[5], pts[2] - np.array([0, c.w, 0]), atol=1e-5)
        lift = H * np.sin(np.pi * (-(S / 2) * cs / S + 0.5))
        np.testing.assert_allclose(pts[3], [-(S / 2) * cs, -c.w, c.d1 + lift], atol=1e-5)
        waist = 0.5 * (pts[2] + pts[5]) + np.array([0, 0, c.d4])
        np.testing.assert_allclose(pts[6], waist + np.array([0, 0, c.d0 / 2]), atol=1e-5)
    # foot on the ground at both ends, lifted by exactly H at mid-step
    _, mid = bj.gait(c.t_cycle / 2, jnp.array([S, H, h, n]), c)
    assert abs(float(mid[3, 2]) - (c.d1 + H)) < 1e-5


def test_static_pose_zmp_is_com_projection():
    c = bj.Config()
    _, pts = bj.gait(0.3, jnp.array([10.0, 1.0, 3.0, 3.0]), c)
    m = np.asarray(point_masses(c))
    z = zmp_of_points(pts, jnp.zeros_like(pts), c)
    com = (m[:, None] * np.asarray(pts)).sum(0) / float(m.sum())
    np.testing.assert_allclose(z, com[:2], atol=1e-5, err_msg="static ZMP")


def test_masses_cancel():
    c = bj.Config(accel="ad")
    w = np.zeros(76, np.float32)
    e1 = bj.objective_terms(w, c)
    e2 = bj.objective_terms(w, c.replace(link_mass=7.0, trunk_mass=20.0))
    np.testing.assert_allclose(e1, e2, rtol=1e-5)


def _const_param_zmp(n_samples, accel):
    """Real ZMP for weights whose output is constant (V = 0, W = 0)."""
    c = bj.Config(accel=accel, n_samples=n_samples)
    w = np.zeros(76, np.float32)
    w[72:76] = [0.3, -0.5, 0.8, -0.2]
    return np.asarray(bj.rollout(w, c).zmp)


def test_fd_and_ad_agree_to_first_order_for_constant_parameters():
    """The backward difference is centred at t_{k-1}: the gap is O(dt).

    MODEL.md §4: about 0.006 cm of ZMP at N = 202, halving with dt. In float32 the
    second difference carries ~1e-3 cm of round-off at N = 202 (4x more at N = 403),
    so the halving is checked on N = 101 -> 202 and on the median gap.
    """
    gaps, med = {}, {}
    for n in (101, 202):
        d = np.abs(_const_param_zmp(n, "fd") - _const_param_zmp(n, "ad"))
        gaps[n], med[n] = d.max(), np.median(d)
    assert 3e-3 < gaps[202] < 1.2e-2, gaps
    assert 1.7 < med[101] / med[202] < 2.3, med
    assert 1.6 < gaps[101] / gaps[202] < 2.4, gaps


def test_ad_acceleration_of_hip_is_analytic():
    """The "ad" mode's acceleration is exact: a constant-parameter rollout's hip x and y
    accelerations are (S/4) w^2 cos(w t) and -n w^2 sin(w t), w = pi/Tc; checked through
    its ZMP against eq. 5 with the analytic accelerations of every point."""
    c = bj.Config(accel="ad")
    from bipedjax.model.narx import sigmoid

    w = np.zeros(76, np.float32)
    w[72:76] = [0.3, -0.5, 0.8, -0.2]
    r = bj.rollout(w, c)
    p = np.asarray(c.lo) + (np.asarray(c.hi) - np.asarray(c.lo)) * np.asarray(sigmoid(w[72:76]))
    np.testing.assert_allclose(r.params, np.broadcast_to(p, r.params.shape), rtol=1e-6)
    pts = lambda tt: bj.gait(tt, jnp.asarray(p, jnp.float32), c)[1]  # noqa: E731
    acc = jax.vmap(jax.jacfwd(jax.jacfwd(pts)))(r.times)
    np.testing.assert_allclose(zmp_of_points(r.points, acc, c), r.zmp, atol=2e-4, err_msg="ad zmp")
    om = np.pi / c.t_cycle
    t = jnp.float32(0.37)
    p = jnp.array([9.0, 1.0, 3.0, 2.0])
    acc = jax.jacfwd(jax.jacfwd(lambda tt: bj.gait(tt, p, c)[1]))(t)
    np.testing.assert_allclose(acc[2, 0], (9.0 / 4) * om**2 * np.cos(om * 0.37), rtol=1e-4)
    np.testing.assert_allclose(acc[2, 1], -2.0 * om**2 * np.sin(om * 0.37), rtol=1e-4)
    assert abs(float(acc[2, 2])) < 1e-3


# ---------------------------------------------------------------- reference ZMP
def test_reference_matches_scipy_periodic_spline():
    c = bj.Config()
    ref = np.asarray(bj.zmp_reference(c))
    t = np.arange(c.n_samples) * c.t_cycle / (c.n_samples - 1)
    S, w, tc, td, ts = c.step, c.w, c.t_cycle, c.t_dsp, c.t_ssp
    trend = lambda tt: S / 2 * tt / tc - S / 4
    kx = np.array([0.0, td, td + ts, tc])
    vx = np.array([-S / 4, c.x_leave, c.x_land, S / 4]) - trend(kx)
    x = trend(t) + CubicSpline(kx, vx, bc_type="periodic")(t)
    ky = np.array([0, td, td + ts, tc, tc + td, tc + td + ts, 2 * tc])
    vy = np.array([-w / 2, c.y_leave, c.y_land, -w / 2, -w - c.y_leave, -w - c.y_land, -w / 2])
    y = CubicSpline(ky, vy, bc_type="periodic")(t)
    np.testing.assert_allclose(ref[:, 0], x, atol=2e-5, err_msg="x_ref")
    np.testing.assert_allclose(ref[:, 1], y, atol=2e-5, err_msg="y_ref")


def test_reference_knots_and_c2_across_step_boundary():
    c = bj.Config()
    f = lambda tt: refm.reference(jnp.atleast_1d(tt), c)[0]
    S, w, tc, td, ts = c.step, c.w, c.t_cycle, c.t_dsp, c.t_ssp
    knots = {
        0.0: (-S / 4, -w / 2),
        td: (c.x_leave, c.y_leave),
        td + ts: (c.x_land, c.y_land),
        tc: (S / 4, -w / 2),
    }
    for tk, val in knots.items():
        np.testing.assert_allclose(f(jnp.float32(tk)), val, atol=2e-5, err_msg=f"knot t={tk}")
    d1 = jax.jacfwd(f)
    d2 = jax.jacfwd(d1)
    eps = 1e-4
    # x continues into the next step shifted by S/2; y mirrors: y -> -w - y.
    left = lambda g, tt: g(jnp.float32(tc - eps))
    right = lambda g, tt: g(jnp.float32(eps))
    for g, name in ((f, "value"), (d1, "first"), (d2, "second")):
        end, start = np.asarray(left(g, None)), np.asarray(right(g, None))
        if name == "value":
            start_next = np.array([start[0] + S / 2, -w - start[1]])
        else:
            start_next = np.array([start[0], -start[1]])
        tol = {"value": 1e-2, "first": 0.2, "second": 20.0}[name]
        np.testing.assert_allclose(end, start_next, atol=tol, err_msg=f"{name} derivative at Tc")


def test_spline_is_exact_on_a_periodic_cubic_free_case():
    # A spline through samples of a constant reproduces the constant.
    k = jnp.array([0.0, 0.3, 0.5, 0.8])
    v = jnp.full(4, 2.5)
    m = refm.periodic_spline_coeffs(k, v, jnp.float32(1.0))
    tt = jnp.linspace(-1.0, 2.0, 31)
    np.testing.assert_allclose(
        refm.periodic_spline_eval(tt, k, v, m, jnp.float32(1.0)), 2.5, atol=1e-6
    )


# ---------------------------------------------------------------- double support
def test_double_support_swing_foot_rests_then_lifts_by_h():
    """With f > 0 the swing sole is on the floor and at rest (position and velocity) through
    both double-support windows, at -S/2 then +S/2; it lifts by exactly H at Tc/2 and follows
    x = -(S/2) cos(pi tau) in between; the hips are eq. 3's, as without double support."""
    f = 0.4
    c, c0 = bj.Config(double_support=f), bj.Config()
    S, H, h, n = 9.0, 1.5, 3.0, 2.0
    p = jnp.array([S, H, h, n])
    half = f * c.t_cycle / 2
    t_ds = np.concatenate(
        [np.linspace(-2 * c.dt, half, 25), np.linspace(c.t_cycle - half, c.t_cycle, 25)]
    )
    _, pts = bj.gait(t_ds, p, c)
    pts = np.asarray(pts)
    np.testing.assert_allclose(pts[:, 3, 2], c.d1, atol=1e-6, err_msg="swing ankle height")
    np.testing.assert_allclose(pts[:, 3, 0], np.where(t_ds <= half, -S / 2, S / 2), atol=1e-6)
    vel = jax.vmap(jax.jacfwd(lambda tt: bj.gait(tt, p, c)[1][3]))(jnp.asarray(t_ds, jnp.float32))
    np.testing.assert_allclose(np.asarray(vel), 0.0, atol=1e-4, err_msg="swing ankle at rest")
    _, mid = bj.gait(c.t_cycle / 2, p, c)
    assert abs(float(mid[3, 2]) - (c.d1 + H)) < 1e-5 and abs(float(mid[3, 0])) < 1e-5
    t = np.linspace(0.0, c.t_cycle, 91)
    _, a = bj.gait(t, p, c)
    _, b = bj.gait(t, p, c0)
    np.testing.assert_array_equal(np.asarray(a)[:, [0, 2, 5, 6]], np.asarray(b)[:, [0, 2, 5, 6]])
    tau = np.clip((t - half) / ((1 - f) * c.t_cycle), 0, 1)
    np.testing.assert_allclose(np.asarray(a)[:, 3, 0], -(S / 2) * np.cos(np.pi * tau), atol=1e-5)
    lift = H * np.sin(np.pi * (-np.cos(np.pi * tau) / 2 + 0.5))
    np.testing.assert_allclose(np.asarray(a)[:, 3, 2], c.d1 + lift, atol=1e-5)
    assert np.all(np.asarray(a)[(t > half + 0.01) & (t < c.t_cycle - half - 0.01), 3, 2] > c.d1)


def test_without_double_support_the_phase_tables_are_eq3_bit_for_bit():
    """f = 0: the swing foot's factor cw is c = cos(pi t/Tc) bit for bit in the loop's tables
    (values and both time derivatives, the "fd" history too), and lift is sin(pi (1 - c)/2),
    so the kernel computes eq. 3's numbers; a tiny f > 0 already changes E."""
    from bipedjax.model.loop import loop_setup

    for accel in ("fd", "ad"):
        c = bj.Config(accel=accel)
        w = jnp.zeros((8, 76), jnp.float32)
        _, carry, xs = jax.jit(loop_setup)(w, c)
        for name, tab in zip(("value", "d/dt", "d2/dt2"), (xs.ph0, xs.ph1, xs.ph2)):
            np.testing.assert_array_equal(tab[:, 2], tab[:, 0], err_msg=f"cw {name}")
        t = np.asarray(refm.sample_times(c))
        cs = np.cos(np.pi * t.astype(np.float64) / c.t_cycle)
        np.testing.assert_allclose(xs.ph0[:, 0], cs, atol=1e-6)
        np.testing.assert_allclose(xs.ph0[:, 3], np.sin(0.5 * np.pi * (1 - cs)), atol=1e-6)
        hist = jax.jit(lambda cfg: jnp.stack(kin.phase(jnp.stack([-cfg.dt, -2 * cfg.dt]), cfg)))(c)
        np.testing.assert_array_equal(hist[2], hist[0], err_msg="cw of the fd history")
        wt = np.random.default_rng(0).uniform(-2, 2, (4, 76)).astype(np.float32)
        wt[:, :16] = 0.0
        e0 = np.asarray(bj.fitness(wt, c))
        np.testing.assert_array_equal(e0, np.asarray(bj.fitness(wt, c.replace(double_support=0.0))))
        e_tiny = np.asarray(bj.fitness(wt, c.replace(double_support=1e-3)))
        e_ds = np.asarray(bj.fitness(wt, c.replace(double_support=0.3)))
        assert np.all(e_tiny != e0) and np.all(np.abs(e_ds - e0) > 1e-3 * e0), (e0, e_tiny, e_ds)


def test_folded_tanh_narx_is_the_sigmoid_mlp_of_eq_6():
    """narx(fold(net)) is lo + (hi - lo) sigmoid(sigmoid(phi V + b_h) W + b_o) (eq. 6) with
    exp sigmoids in float64: the 1/2s folded into the weights change only the rounding."""
    from bipedjax.model.loop import param_bounds
    from bipedjax.model.narx import fold, narx, unpack

    c = bj.Config()
    rng = np.random.default_rng(5)
    w = rng.normal(0.0, 2.0, (16, c.dim)).astype(np.float32)
    phi = rng.normal(0.0, 2.0, (4, 16)).astype(np.float32)
    got = np.asarray(narx(fold(unpack(jnp.asarray(w), c.hidden), *param_bounds(c)), tuple(phi)))
    w64 = w.astype(np.float64)
    q = c.hidden
    v, bh = w64[:, : 4 * q].reshape(-1, 4, q), w64[:, 4 * q : 5 * q]
    ww, bo = w64[:, 5 * q : 9 * q].reshape(-1, q, 4), w64[:, 9 * q :]
    sig = lambda x: 1.0 / (1.0 + np.exp(-x))  # noqa: E731
    hid = sig(np.einsum("im,miq->mq", phi.astype(np.float64), v) + bh)
    lo, hi = np.asarray(c.lo), np.asarray(c.hi)
    want = (lo + (hi - lo) * sig(np.einsum("mq,mqo->mo", hid, ww) + bo)).T
    np.testing.assert_allclose(got, want, rtol=2e-6, atol=2e-6, err_msg="p (S, H, h, n)")


def test_phase_tables_are_eq_3s_time_factors():
    """The time-only tables of the closed loop: c, s of the hip, the swing ankle's x factor
    cw (MODEL.md §2: -(S/2) cw is P10x, so cw = c) and its lift sin(pi (1 - cw)/2)."""
    c = bj.Config()
    t = np.linspace(-0.1, c.t_cycle, 57)
    cs, sn, cw, lift = kin.phase(t, c, xp=np)
    a = np.pi * t / c.t_cycle
    np.testing.assert_allclose(cs, np.cos(a), atol=1e-12, err_msg="c")
    np.testing.assert_allclose(sn, np.sin(a), atol=1e-12, err_msg="s")
    np.testing.assert_allclose(cw, np.cos(a), atol=1e-12, err_msg="cw")
    # MODEL.md §2: the sole's height H sin(pi (P10x/S + 1/2)) with P10x = -(S/2) cw
    np.testing.assert_allclose(lift, np.sin(np.pi * (-0.5 * cw + 0.5)), atol=1e-12, err_msg="lift")
