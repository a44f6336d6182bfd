"""Tests of the independent NumPy implementation (bipedjax.numpy_model) against MODEL.md.

scipy is used only as a test oracle (periodic cubic splines).
"""

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from bipedjax import Config
import oracle as nm

CFG = Config()
LO, HI = np.array(CFG.lo), np.array(CFG.hi)

# Paper Table 5 (MODEL.md §5 layout): V rows = inputs 1..4 over hidden 1..8, b_h,
# W rows = hidden 1..8 over outputs 1..4, b_0.
_V = [
    [8.073, -9.295, 9.129, 9.684, 10.676, -7.413, -6.026, -9.142],
    [-1.254, 1.697, -2.411, -1.501, -5.090, 0.216, 1.359, -0.251],
    [-13.915, 13.436, -11.240, -13.652, -12.959, 13.956, 10.256, 13.697],
    [11.843, -10.579, 12.652, 11.077, 13.143, -13.565, -12.417, -9.112],
]
_BH = [-8.803, 16.067, -5.757, -0.286, 11.228, -13.738, 13.197, -17.288]
_W = [
    [-12.489, 2.308, -6.216, -14.537],
    [12.470, -1.260, -11.558, 7.235],
    [-12.302, -12.488, -7.976, -9.887],
    [-14.280, 9.119, 0.915, -13.703],
    [-12.544, 1.818, -12.071, -9.930],
    [13.465, -6.578, -3.327, -0.474],
    [10.497, 10.251, 13.682, 10.835],
    [12.987, 4.780, -8.028, -4.887],
]
_BO = [13.843, 3.568, -7.441, -12.884]
TABLE5 = np.concatenate([np.ravel(_V), _BH, np.ravel(_W), _BO])


def random_params(rng, n):
    return LO + (HI - LO) * rng.uniform(size=(n, 4))


def stable_weights(rng, n, scale=3.0):
    """Random weights with zero weight on the two fed-back real-ZMP inputs."""
    w = rng.uniform(-scale, scale, size=(n, CFG.dim))
    w[:, 0 : 2 * CFG.hidden] = 0.0  # V rows of x_real(k-1), y_real(k-1)
    return w


# ------------------------------------------------------------------ spline, reference
@pytest.mark.parametrize("K", [3, 4, 6, 9])
def test_periodic_spline_matches_scipy(K):
    rng = np.random.default_rng(K)
    period = 1.7
    t = np.sort(rng.uniform(0, period, K))
    y = rng.normal(size=K)
    mine = nm.periodic_cubic_spline(t, y, period)
    ref = CubicSpline(np.append(t, t[0] + period), np.append(y, y[0]), bc_type="periodic")
    tt = rng.uniform(t[0] - 2 * period, t[0] + 3 * period, 2000)
    tt_mod = t[0] + np.mod(tt - t[0], period)
    for nu in (0, 1, 2):
        np.testing.assert_allclose(mine(tt, nu), ref(tt_mod, nu), rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(mine(t), y, atol=1e-13)


def test_reference_matches_scipy_oracle():
    c = CFG
    S, Tc, Td, Ts, w = c.step, c.t_cycle, c.t_dsp, c.t_ssp, c.w
    tk = np.arange(c.n_samples) * Tc / (c.n_samples - 1)
    tx = np.array([0, Td, Td + Ts, Tc])
    trend = S / 2 * tx / Tc - S / 4
    xs = CubicSpline(tx, np.array([-S / 4, c.x_leave, c.x_land, S / 4]) - trend, bc_type="periodic")
    ty = np.array([0, Td, Td + Ts, Tc, Tc + Td, Tc + Td + Ts, 2 * Tc])
    ys = CubicSpline(
        ty,
        [-w / 2, c.y_leave, c.y_land, -w / 2, -w - c.y_leave, -w - c.y_land, -w / 2],
        bc_type="periodic",
    )
    ref = nm.zmp_reference_numpy(c)
    assert ref.shape == (c.n_samples, 2)
    np.testing.assert_allclose(ref[:, 0], S / 2 * tk / Tc - S / 4 + xs(tk), atol=1e-12)
    np.testing.assert_allclose(ref[:, 1], ys(tk), atol=1e-12)


def test_reference_through_knots():
    # N = 91: dt = 0.01 s, so the knots 0, 0.5, 0.68, 0.9 s are samples 0, 50, 68, 90.
    c = CFG.replace(n_samples=91)
    ref = nm.zmp_reference_numpy(c)
    S, w = c.step, c.w
    np.testing.assert_allclose(
        ref[[0, 50, 68, 90], 0], [-S / 4, c.x_leave, c.x_land, S / 4], atol=1e-12
    )
    np.testing.assert_allclose(
        ref[[0, 50, 68, 90], 1], [-w / 2, c.y_leave, c.y_land, -w / 2], atol=1e-12
    )


def test_reference_c2_across_step_boundary():
    c = CFG
    Tc, S, w = c.t_cycle, c.step, c.w
    x, y = nm._reference_splines(c)
    eps = 1e-9
    left, right = Tc - eps, 0.0 + eps  # end of this step / start of the next (own frame)
    # x: the next step's world x is S/2 + x(t - Tc); the trend makes value jumps vanish.
    assert abs(x(left) - (S / 2 + x(right))) < 1e-7
    for nu in (1, 2):
        assert abs(x(left, nu) - x(right, nu)) < 1e-6, nu
    # y: the next step mirrors y -> -w - y about the new support foot.
    assert abs(y(left) - (-w - y(right))) < 1e-7
    for nu in (1, 2):
        assert abs(y(left, nu) - (-y(right, nu))) < 1e-6, nu
    # and the whole second half of the period-2Tc spline is that mirror image
    t = np.linspace(0, Tc, 97)
    np.testing.assert_allclose(y(t + Tc), -w - y(t), atol=1e-12)
    # non-trivial: the derivatives at the boundary are not all zero
    assert abs(x(right, 1)) > 1e-3 and abs(y(right, 2)) > 1e-3


# ------------------------------------------------------------------------ gait, IK
def test_fk_after_ik_and_angle_identities():
    rng = np.random.default_rng(1)
    n = 500
    t = rng.uniform(-0.02, CFG.t_cycle, n)
    p = random_params(rng, n)
    kin = nm.gait_kinematics_numpy(t, p, CFG)
    th, P = kin["theta"], kin["points"]
    assert th.shape == (n, 10) and P.shape == (n, 7, 3)
    fk = nm.forward_kinematics_numpy(th, P[:, 0], P[:, 3], CFG)
    np.testing.assert_allclose(fk["support_knee"], P[:, 1], atol=1e-10)
    np.testing.assert_allclose(fk["support_hip"], P[:, 2], atol=1e-10)
    np.testing.assert_allclose(fk["swing_knee"], P[:, 4], atol=1e-10)
    np.testing.assert_allclose(fk["swing_hip"], P[:, 5], atol=1e-10)
    # link lengths
    for a, b, L in ((0, 1, CFG.d2), (1, 2, CFG.d3), (3, 4, CFG.d2), (4, 5, CFG.d3)):
        np.testing.assert_allclose(np.linalg.norm(P[:, b] - P[:, a], axis=-1), L, atol=1e-10)
    # the paper's identities
    np.testing.assert_allclose(th[:, 4], -th[:, 0], atol=1e-14)
    np.testing.assert_allclose(th[:, 5], -th[:, 9], atol=1e-14)
    np.testing.assert_allclose(th[:, 1], th[:, 2] - th[:, 3], atol=1e-14)
    np.testing.assert_allclose(th[:, 8], th[:, 7] - th[:, 6], atol=1e-14)
    # knees point forward (flexion > 0) and ahead of the ankle-hip line
    assert np.all(th[:, 2] > 0) and np.all(th[:, 7] > 0)


def test_gait_single_sample_and_geometry():
    p = np.array([9.0, 1.3, 2.5, 3.0])
    t = 0.37
    th, P = nm.gait_numpy(t, p, CFG)
    assert th.shape == (10,) and P.shape == (7, 3)
    S, H, h, n = p
    c, s = np.cos(np.pi * t / CFG.t_cycle), np.sin(np.pi * t / CFG.t_cycle)
    hip = np.array([-(S / 4) * c, n * s, CFG.d1 + CFG.d2 + CFG.d3 - h])
    np.testing.assert_allclose(P[0], [0, 0, CFG.d1], atol=1e-14)
    np.testing.assert_allclose(P[2], hip, atol=1e-14)
    np.testing.assert_allclose(P[5], hip - [0, CFG.w, 0], atol=1e-14)
    np.testing.assert_allclose(P[6], hip + [0, -CFG.w / 2, CFG.d4 + CFG.d0 / 2], atol=1e-14)
    P10x = -(S / 2) * c
    np.testing.assert_allclose(
        P[3], [P10x, -CFG.w, CFG.d1 + H * np.sin(np.pi * (P10x / S + 0.5))], atol=1e-14
    )


def test_swing_foot_height():
    rng = np.random.default_rng(2)
    for p in random_params(rng, 20):
        S, H = p[0], p[1]
        for t, height, x in (
            (0.0, 0.0, -S / 2),
            (CFG.t_cycle / 2, H, 0.0),
            (CFG.t_cycle, 0.0, S / 2),
        ):
            _, P = nm.gait_numpy(t, p, CFG)
            assert P[3, 2] - CFG.d1 == pytest.approx(height, abs=1e-12)
            assert P[3, 0] == pytest.approx(x, abs=1e-12)
        # the foot is off the ground on all of (0, Tc) when H > 0
        kin = nm.gait_kinematics_numpy(np.linspace(0.01, CFG.t_cycle - 0.01, 50), p, CFG)
        assert np.all(kin["points"][:, 3, 2] - CFG.d1 > 0) or H == 0


def test_analytic_accelerations_match_finite_differences():
    """The jet (analytic chain-rule) derivatives of all 7 points, knees included, vs
    a 5-point central difference in float64 with step 1e-3 s."""
    rng = np.random.default_rng(3)
    n = 200
    t = rng.uniform(0.0, CFG.t_cycle, n)
    p = random_params(rng, n)
    kin = nm.gait_kinematics_numpy(t, p, CFG)
    e = 1e-3
    f = {j: nm.gait_kinematics_numpy(t + j * e, p, CFG)["points"] for j in (-2, -1, 0, 1, 2)}
    acc_fd = (-f[2] + 16 * f[1] - 30 * f[0] + 16 * f[-1] - f[-2]) / (12 * e * e)
    vel_fd = (-f[2] + 8 * f[1] - 8 * f[-1] + f[-2]) / (12 * e)
    np.testing.assert_allclose(kin["acceleration"], acc_fd, atol=1e-6)
    np.testing.assert_allclose(kin["velocity"], vel_fd, atol=1e-6)
    # closed forms of the hip (MODEL.md §2): P5'' = (S/4 w^2 c, -n w^2 s, 0)
    om = np.pi / CFG.t_cycle
    c, s = np.cos(om * t), np.sin(om * t)
    hip_acc = np.stack([p[:, 0] / 4 * om**2 * c, -p[:, 3] * om**2 * s, 0 * t], -1)
    np.testing.assert_allclose(kin["acceleration"][:, 2], hip_acc, atol=1e-10)
    np.testing.assert_allclose(kin["acceleration"][:, 0], 0.0, atol=0)
    # the knees do move: their acceleration is not trivially zero
    assert np.abs(kin["acceleration"][:, [1, 4]]).max() > 1.0


# --------------------------------------------------------------------------- ZMP
def test_static_zmp_is_com_projection():
    rng = np.random.default_rng(4)
    p = random_params(rng, 30)
    P = nm.gait_kinematics_numpy(rng.uniform(0, CFG.t_cycle, 30), p, CFG)["points"]
    m = np.array([140.0, 70, 140, 140, 70, 140, 200])  # MODEL.md §1 masses
    com = (m[:, None] * P).sum(-2) / m.sum()
    z = nm.zmp_numpy(P, np.zeros_like(P), CFG)
    np.testing.assert_allclose(z, com[:, :2], atol=1e-12)
    # uniform horizontal acceleration a: zmp = com_xy - a * sum(m z) / (M g)
    a = np.array([30.0, -12.0, 0.0])
    z = nm.zmp_numpy(P, np.broadcast_to(a, P.shape), CFG)
    shift = a[:2] * ((m * P[..., 2]).sum(-1) / (m.sum() * CFG.g))[:, None]
    np.testing.assert_allclose(z, com[:, :2] - shift, atol=1e-12)


def _gap(N):
    w = np.zeros(CFG.dim)
    w[-4:] = [0.3, -0.5, 0.8, -0.2]  # constant, non-midpoint p
    rf = nm.rollout_numpy(w, CFG.replace(accel="fd", n_samples=N))
    ra = nm.rollout_numpy(w, CFG.replace(accel="ad", n_samples=N))
    assert np.ptp(rf["params"], axis=0).max() == 0.0  # parameters really constant
    return np.abs(rf["zmp"] - ra["zmp"]).max()


def test_fd_and_ad_agree_to_first_order_for_constant_parameters():
    g202, g403 = _gap(202), _gap(403)
    print(f"fd-ad max |ZMP gap|: N=202 {g202:.6f} cm, N=403 {g403:.6f} cm, ratio {g202 / g403:.3f}")
    assert 1e-3 < g202 < 0.05  # MODEL.md §4: about 0.006 cm
    assert 1.7 < g202 / g403 < 2.3


def test_zero_weights_fitness_and_terms():
    w = np.zeros(CFG.dim)
    for accel in ("fd", "ad"):
        c = CFG.replace(accel=accel)
        e, e1, e2 = nm.objective_terms_numpy(w, c)
        assert np.shape(e) == ()
        # p = midpoint of the box, H = 1.25: E2 = N (0.25)^2
        assert e2 == pytest.approx(c.n_samples * 0.25**2, rel=1e-12)
        assert e == pytest.approx(c.lam * e1 + (1 - c.lam) * e2, rel=1e-12)
        r = nm.rollout_numpy(w, c)
        assert e1 == pytest.approx(((r["zmp"] - r["reference"]) ** 2).sum(), rel=1e-12)
        assert 500 < e < 2000
    # k = 0 input is the reference; in "ad" with constant p the first ZMP is the ad ZMP
    assert np.all(np.isfinite(nm.rollout_numpy(w, CFG)["zmp"]))


def test_non_finite_is_inf_and_shapes():
    rng = np.random.default_rng(5)
    w = stable_weights(rng, 3)
    w[1, 40] = np.nan
    e = nm.fitness_numpy(w, CFG)
    assert e.shape == (3,)
    assert np.isinf(e[1]) and e[1] > 0 and np.all(np.isfinite(e[[0, 2]]))
    with pytest.raises(ValueError):
        nm.fitness_numpy(np.zeros((2, CFG.dim + 1)), CFG)


def test_table5_weights():
    ead = nm.fitness_numpy(TABLE5, CFG.replace(accel="ad"))
    efd = nm.fitness_numpy(TABLE5, CFG.replace(accel="fd"))
    print(f"Table 5: E_ad = {ead:.6g}, E_fd = {efd:.6g}")
    assert 2.2e3 < ead < 2.45e3  # MODEL.md §7b: about 2.3e3
    assert efd > 1e5  # explodes in "fd"


# ----------------------------------------------------------------------- rollout
@pytest.mark.parametrize("accel", ["fd", "ad"])
def test_vectorised_rollout_equals_loop(accel):
    rng = np.random.default_rng(6)
    c = CFG.replace(accel=accel, n_samples=60)
    w = stable_weights(rng, 4) if accel == "fd" else rng.uniform(-20, 20, (4, c.dim))
    r = nm.rollout_numpy(w, c)
    assert r["zmp"].shape == (4, 60, 2) and r["params"].shape == (4, 60, 4)
    assert r["points"].shape == (4, 60, 7, 3) and r["reference"].shape == (60, 2)
    e = nm.fitness_numpy(w, c)
    for i in range(4):
        ri = nm.rollout_numpy(w[i], c)
        for key in ("zmp", "params", "points", "theta"):
            np.testing.assert_allclose(r[key][i], ri[key], rtol=1e-12, atol=1e-12)
        assert e[i] == pytest.approx(float(nm.fitness_numpy(w[i], c)), rel=1e-12)
    assert np.all(np.isfinite(e))


def test_params_inside_bounds_and_first_input_is_reference():
    rng = np.random.default_rng(7)
    w = rng.uniform(-20, 20, (3, CFG.dim))
    r = nm.rollout_numpy(w, CFG.replace(accel="ad", n_samples=30))
    assert np.all(r["params"] >= LO) and np.all(r["params"] <= HI)
    # p(0) from phi(0) = [ref(0), ref(0)]
    phi0 = np.tile(np.concatenate([r["reference"][0], r["reference"][0]]), (3, 1))
    np.testing.assert_allclose(r["params"][:, 0], nm.narx_numpy(phi0, w, CFG), atol=1e-13)
    # p(1) from phi(1) = [zmp(0), ref(1)]
    phi1 = np.concatenate([r["zmp"][:, 0], np.tile(r["reference"][1], (3, 1))], -1)
    np.testing.assert_allclose(r["params"][:, 1], nm.narx_numpy(phi1, w, CFG), atol=1e-13)


@pytest.mark.parametrize("accel", ["fd", "ad"])
def test_float32_close_to_float64(accel):
    rng = np.random.default_rng(8)
    c = CFG.replace(accel=accel)
    w = stable_weights(rng, 3)
    r32 = nm.rollout_numpy(w, c, dtype=np.float32)
    r64 = nm.rollout_numpy(w, c)
    for key in ("zmp", "params", "points", "reference"):
        assert r32[key].dtype == np.float32
    # "fd" divides float32 position round-off (~1e-6 cm) by dt^2 (~2e-5 s^2)
    atol = 1e-2 if accel == "fd" else 1e-4
    np.testing.assert_allclose(r32["zmp"], r64["zmp"], atol=atol)
    e32 = nm.fitness_numpy(w, c, dtype=np.float32)
    assert e32.dtype == np.float32
    np.testing.assert_allclose(e32, nm.fitness_numpy(w, c), rtol=1e-3)


# ----------------------------------------------------------------- double support
def test_double_support_swing_sole_in_the_oracle():
    """f > 0: the swing sole rests on the floor at -S/2 (t <= f Tc/2) and +S/2 (t >= Tc - f Tc/2)
    with zero velocity and acceleration, lifts by H at Tc/2; the hips are those of f = 0; the
    jets' derivatives match finite differences away from the two switching instants."""
    f = 0.3
    c = CFG.replace(double_support=f)
    half = f * c.t_cycle / 2
    rng = np.random.default_rng(9)
    p = random_params(rng, 300)
    t = rng.uniform(-0.02, c.t_cycle, 300)
    kin, kin0 = nm.gait_kinematics_numpy(t, p, c), nm.gait_kinematics_numpy(t, p, CFG)
    rest = (t <= half) | (t >= c.t_cycle - half)
    ankle = kin["points"][:, 3]
    np.testing.assert_allclose(ankle[rest, 2], c.d1, atol=1e-14)
    np.testing.assert_allclose(
        ankle[rest, 0], np.where(t <= half, -p[:, 0], p[:, 0])[rest] / 2, atol=1e-14
    )
    np.testing.assert_array_equal(kin["velocity"][rest, 3], 0.0)
    np.testing.assert_array_equal(kin["acceleration"][rest, 3], 0.0)
    assert np.all(ankle[~rest, 2] - c.d1 > 0) and rest.sum() > 30 and (~rest).sum() > 30
    for i in (0, 2, 5, 6):  # support ankle, hips, trunk: unchanged
        np.testing.assert_allclose(kin["points"][:, i], kin0["points"][:, i], atol=1e-14)
    _, mid = nm.gait_numpy(c.t_cycle / 2, p[0], c)
    assert mid[3, 2] - c.d1 == pytest.approx(p[0, 1], abs=1e-12) and abs(mid[3, 0]) < 1e-12
    e = 1e-4
    far = np.minimum(np.abs(t - half), np.abs(t - (c.t_cycle - half))) > 3 * e
    fdiff = {j: nm.gait_kinematics_numpy(t + j * e, p, c)["points"] for j in (-1, 0, 1)}
    acc_fd = (fdiff[1] - 2 * fdiff[0] + fdiff[-1]) / (e * e)
    np.testing.assert_allclose(kin["acceleration"][far], acc_fd[far], atol=2e-3)
    assert np.abs(kin["acceleration"][~rest & far, 3]).max() > 10.0


def test_double_support_changes_the_oracles_objective():
    w = stable_weights(np.random.default_rng(10), 2)
    e0 = nm.fitness_numpy(w, CFG.replace(accel="ad"))
    e1 = nm.fitness_numpy(w, CFG.replace(accel="ad", double_support=0.3))
    assert np.all(np.abs(e1 - e0) > 1e-3 * e0)
