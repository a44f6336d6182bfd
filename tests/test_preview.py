"""The preview-control baseline (bipedjax.study.preview, Kajita 2003): the cart-table ZMP
tracks the reference (the target: <= 0.3 cm RMS), the Riccati solution and the gains, an
independent NumPy run of Kajita's summed control law with the jerk integrated by hand, the
CoM -> hips IK (CoM, FK, a constant gait recovered), periodicity, the walk card, the CLI and
two steps in MuJoCo."""

import json

import numpy as np
import pytest

import bipedjax as bj
from bipedjax import cli
from bipedjax.model import kinematics as kin
from bipedjax.study import preview as pv
from bipedjax.study import walk
from oracle import forward_kinematics_numpy, point_masses_numpy, zmp_reference_numpy

try:
    import mujoco
except ImportError:
    mujoco = None

CONFIG = bj.Config()


@pytest.fixture(scope="module")
def res():
    return pv.preview_control(CONFIG)


def _rms(e):
    return float(np.sqrt(np.mean(np.sum(np.asarray(e, np.float64) ** 2, -1))))


def test_cart_table_zmp_tracks_the_reference(res):
    """The target: RMS |p_cart - p_ref| <= 0.3 cm over the steady steps (and the whole walk)."""
    s = pv.preview_summary(res, CONFIG)
    steps = s["steps"]
    steady = (res.step_index >= 1) & (res.step_index <= steps - 2)
    cart = _rms(res.zmp_cart[steady] - res.reference[steady])
    assert cart == pytest.approx(s["cart_rmse_cm"])
    assert cart <= 0.3, f"cart-table ZMP RMSE {cart:.4f} cm"
    walking = (res.step_index >= 0) & (res.step_index < steps)
    assert _rms(res.zmp_cart[walking] - res.reference[walking]) <= 0.3
    # p = C x: the ZMP of the cart-table equation from the returned CoM state
    g = res.gains
    np.testing.assert_allclose(
        res.zmp_cart,
        res.com[:, 0] - g.z_c / CONFIG.g * res.com[:, 2],
        atol=1e-9,
        err_msg="p = c - (z_c/g) c''",
    )


def test_world_reference_is_the_models_step_repeated(res):
    """Every step of the walk, in its support sole's frame, is the project's one-step
    reference (the NumPy oracle of MODEL.md §6): footholds S/2 apart, y mirrored."""
    one = zmp_reference_numpy(CONFIG)
    n, s, w = CONFIG.n_samples, CONFIG.step, CONFIG.w
    for j in (0, 1, 4, 7):
        idx = np.flatnonzero(res.step_index == j)[: n - 1]
        local = pv._to_step(res.reference[idx], j, s, w)
        np.testing.assert_allclose(local, one[: n - 1], atol=2e-4, err_msg=f"step {j}")
    # standing before: the first reference value held
    before = res.reference[res.step_index < 0]
    first = res.reference[res.times == 0]
    np.testing.assert_array_equal(before, np.broadcast_to(first, before.shape))


def test_riccati_solution_satisfies_the_dare(res):
    g = res.gains
    A, B, Q, R, P = g.At, g.Bt[:, None], g.Qt, g.R, g.P
    resid = A.T @ P @ A - P - A.T @ P @ B @ np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A) + Q
    assert np.abs(resid).max() <= 1e-8 * np.abs(P).max()
    np.testing.assert_allclose(P, P.T, rtol=1e-10, atol=1e-12 * np.abs(P).max())
    assert np.linalg.eigvalsh(0.5 * (P + P.T)).min() >= -1e-9 * np.abs(P).max()
    # the closed loop At - Bt K is stable
    K = np.concatenate([[g.G_i], g.G_x])
    assert np.abs(np.linalg.eigvals(A - B @ K[None])).max() < 1.0


def test_preview_gains_decay_and_balance(res):
    g = res.gains
    d = np.abs(g.G_d)
    assert g.G_d[0] == -g.G_i
    assert d[-1] < 1e-3 * d.max(), "the gains have not decayed over the horizon"
    late = d[np.argmax(d) :]
    assert np.all(np.diff(late) <= 1e-12 * d.max()), "|G_d| not decreasing after its peak"
    # at rest on a constant reference the jerk is 0: G_x[0] = -sum G_d (up to the tail cut)
    assert g.G_x[0] == pytest.approx(-g.G_d.sum(), rel=1e-4)
    # a longer horizon adds only small gains: the first ones do not change
    longer = pv.preview_gains(g.z_c, CONFIG.g, g.dt, horizon=2.4)
    np.testing.assert_allclose(longer.G_d[: d.size], g.G_d, rtol=1e-9)


def test_cart_table_against_kajitas_summed_law_by_hand():
    """Kajita's u_k = -G_i sum e - G_x x_k - sum_j G_d(j) p_ref(k + j) (+ the standing
    start's constant), the jerk integrated by hand (piecewise-constant jerk, exact)."""
    cfg = CONFIG
    g = pv.preview_gains(12.0, cfg.g, 0.005, horizon=1.0)
    t = np.arange(700) * 0.005
    ref = np.where(t < 0.5, 0.0, 2.0) + 0.8 * np.sin(3.0 * t) * (t > 0.5)
    x, u, p = pv.cart_table_run(ref, g)
    n_l, dt = g.G_d.size, g.dt
    padded = np.concatenate([ref, np.full(n_l + 1, ref[-1])])
    x0 = np.array([ref[0], 0.0, 0.0])
    const = g.G_x @ x0 + g.G_d @ padded[:n_l]  # sum_j G_d(j) p_ref(j - 1), j = 1..N_L
    c, v, a, sum_e = ref[0], 0.0, 0.0, 0.0
    p_hand = np.empty_like(ref)
    for k in range(ref.size):
        zmp = c - g.z_c / cfg.g * a
        sum_e += zmp - ref[k]
        preview = g.G_d @ padded[k + 1 : k + 1 + n_l]
        uk = -g.G_i * sum_e - g.G_x @ np.array([c, v, a]) - preview + const
        p_hand[k] = zmp
        c, v, a = (
            c + dt * v + dt**2 / 2 * a + dt**3 / 6 * uk,
            v + dt * a + dt**2 / 2 * uk,
            a + dt * uk,
        )
    np.testing.assert_allclose(p, p_hand, atol=1e-8, err_msg="cart-table ZMP")
    assert _rms(p[200:] - ref[200:]) < 0.05  # after the jump at 0.5 s


def test_ik_com_and_fk(res):
    traj = res.trajectory
    pts = np.asarray(traj.points, np.float64)
    m = point_masses_numpy(CONFIG)
    com = np.einsum("i,kij->kj", m, pts[..., :2]) / m.sum()
    np.testing.assert_allclose(com, res.com_step, atol=1e-4, err_msg="7-point CoM = preview CoM")
    fk = forward_kinematics_numpy(np.asarray(traj.theta, np.float64), pts[:, 0], pts[:, 3], CONFIG)
    for name, i in (("support_knee", 1), ("support_hip", 2), ("swing_knee", 4), ("swing_hip", 5)):
        np.testing.assert_allclose(fk[name], pts[:, i], atol=2e-4, err_msg=name)
    # the swing foot is the gait's of eq. 3 (S = config.step, H = h_ref), the hips level
    t = np.asarray(traj.times, np.float64)
    cs = np.cos(np.pi * t / CONFIG.t_cycle)
    np.testing.assert_allclose(pts[:, 3, 0], -0.5 * CONFIG.step * cs, atol=1e-4)
    np.testing.assert_allclose(pts[:, 2, 2], CONFIG.d1 + CONFIG.d2 + CONFIG.d3 - 3.0, atol=1e-5)
    np.testing.assert_allclose(
        pts[:, 5] - pts[:, 2], np.tile([0, -CONFIG.w, 0], (len(t), 1)), atol=1e-5
    )


def test_ik_recovers_a_constant_gait():
    """For the CoM of the constant gait p (eq. 3), hips_for_com gives back its hips."""
    p = np.array([9.0, 1.0, 3.0, 2.5], np.float32)
    t = np.linspace(0.0, CONFIG.t_cycle, CONFIG.n_samples + 2, dtype=np.float32)  # no recompile
    theta, pts = (np.asarray(a, np.float64) for a in bj.gait(t, p, CONFIG))
    m = point_masses_numpy(CONFIG)
    com = np.einsum("i,kij->kj", m, pts) / m.sum()
    ph = kin.phase(t, CONFIG)
    hx, hy, hz, ax, az = kin.gait_positions(ph, np.broadcast_to(p[:, None], (4, t.size)), CONFIG)
    gx, gy = pv.hips_for_com(np.float32(com[:, 0]), np.float32(com[:, 1]), hz, ax, az, CONFIG)
    np.testing.assert_allclose(np.asarray(gx), pts[:, 2, 0], atol=1e-4, err_msg="hip x")
    np.testing.assert_allclose(np.asarray(gy), pts[:, 2, 1], atol=1e-4, err_msg="hip y")
    th, _ = pv._robot(gx, gy, hz, ax, az, CONFIG)
    np.testing.assert_allclose(np.asarray(th), theta, atol=1e-4, err_msg="joint angles")


def test_com_height_is_the_nominal_poses():
    h = 3.0
    theta, pts = (
        np.asarray(a, np.float64)
        for a in bj.gait(0.0, np.array([0.0, 0.0, h, 0.0], np.float32), CONFIG)
    )
    m = point_masses_numpy(CONFIG)
    assert pv.com_height(CONFIG, h) == pytest.approx(float(m @ pts[:, 2] / m.sum()), abs=1e-5)


def test_step_is_periodic(res):
    s = pv.preview_summary(res, CONFIG)
    assert s["periodic_jump_com_cm"] < 1e-3
    assert s["periodic_jump_points_cm"] < 1e-3
    card = walk.trajectory_card(res.trajectory, CONFIG, simulate=False)
    assert card["boundary_jump_deg"] < 0.05


def test_dynamics_filter_lowers_the_multibody_error(res):
    plain = pv.preview_control(CONFIG, filter_passes=0)
    e_plain = _rms(plain.zmp_multibody - plain.trajectory.reference)
    e_filt = _rms(res.zmp_multibody - res.trajectory.reference)
    assert e_filt < 0.5 * e_plain
    # the cart-table stage is the same
    np.testing.assert_array_equal(plain.zmp_cart, res.zmp_cart)


def test_trajectory_card_terms(res):
    card = walk.trajectory_card(res.trajectory, CONFIG, simulate=False)
    n = CONFIG.n_samples
    assert card["E1"] == pytest.approx(n * card["zmp_rmse_cm"] ** 2, rel=1e-6)
    assert card["E2"] == pytest.approx(0.0, abs=1e-9)  # H = h_ref throughout
    assert card["E"] == pytest.approx(CONFIG.lam * card["E1"], rel=1e-9)


@pytest.mark.parametrize(
    "kw, name",
    [
        ({"steps": 2}, "steps"),
        ({"step": 9}, "step"),
        ({"h": -1.0}, "h"),
        ({"stand": -1.0}, "stand"),
        ({"filter_passes": -1}, "filter_passes"),
    ],
)
def test_bad_options_are_refused(kw, name):
    with pytest.raises(ValueError, match=name):
        pv.preview_control(CONFIG, **kw)
    with pytest.raises(ValueError, match="z_c"):
        pv.preview_gains(0.0, 981.0, 0.005)


def test_out_of_reach_is_refused():
    with pytest.raises(ValueError, match="reach"):
        pv.preview_control(CONFIG, h=0.0, filter_passes=0)  # straight legs cannot sway


def test_cli_evaluate_preview(tmp_path, capsys):
    out = tmp_path / "ev"
    assert cli.main(["evaluate", "preview", "--out", str(out), "--no-figures", "--no-sim"]) == 0
    ev = json.loads((out / "evaluate.json").read_text())
    assert ev["weights"]["source"] == "preview" and ev["preview"]["cart_rmse_cm"] <= 0.3
    cards = json.loads((out / "walk.json").read_text())
    assert set(cards) == {"preview"} and cards["preview"]["sim"] == {"skipped": "--no-sim"}
    assert "preview control" in capsys.readouterr().out


@pytest.mark.skipif(mujoco is None, reason="MuJoCo is not installed")
def test_preview_gait_walks_two_steps_in_mujoco(res):
    from bipedjax import sim

    r = sim.playback(res.trajectory, CONFIG, steps=2, sim_config=sim.SimConfig(hold_time=0.2))
    assert not r.fell, r.fall_reason
    assert r.steps_completed == 2
    assert r.distance > 0.5 * r.distance_nominal
    assert np.max(r.target_jump) < 1e-3


@pytest.mark.skipif(mujoco is None, reason="MuJoCo is not installed")
def test_cli_simulate_preview(tmp_path, capsys):
    out = tmp_path / "sim"
    assert (
        cli.main(["simulate", "preview", "--steps", "1", "--render", "none", "--out", str(out)])
        == 0
    )
    s = json.loads((out / "sim.json").read_text())
    assert s["steps"] == 1 and not s["fell"]
    assert "sim: fell=False" in capsys.readouterr().out
