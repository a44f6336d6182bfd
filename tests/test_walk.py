"""The walk card and the walk objective (bipedjax.study.walk, bipedjax.model.terms)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial import ConvexHull

import bipedjax as bj
from bipedjax.model.terms import (
    foot_margin,
    mirror_angles,
    servo_speeds,
    sole_hull_margin,
    support_margin,
)
from bipedjax.sim.mjcf import theta_to_qpos
from bipedjax.study import walk
from bipedjax.study.analysis import constant_gait_weights
from conftest import stable_weights
from oracle import rollout_numpy

P = np.array([9.9, 1.0, 3.0, 2.5])


def test_mirror_is_the_servo_mapping_of_the_next_step():
    """The next step plays the mirrored angles: MuJoCo's right-support mapping of theta
    equals its left-support mapping of mirror(theta) (sim.theta_to_qpos, written apart)."""
    th = np.random.default_rng(0).uniform(-1, 1, (20, 10))
    np.testing.assert_allclose(
        theta_to_qpos(np.asarray(mirror_angles(th), np.float64), "left"),
        theta_to_qpos(th, "right"),
        atol=1e-7,
    )
    np.testing.assert_allclose(mirror_angles(mirror_angles(th)), th, atol=1e-7)


def test_constant_gait_card_against_closed_form():
    """A constant gait (V = 0, W = 0): its joint speeds are d theta / dt of the closed-form
    positions of eq. 3 through the IK (autodiff in t), the reference's worst margin is at the
    step's ends, (-S/4, -w/2) on a 10 x 6 cm foot: 3 - 3.15 = -0.15 cm, and the ZMP margins
    are those of the NumPy oracle's ZMP."""
    c = bj.Config()
    w = constant_gait_weights(P, c)
    card = walk.walk_card(w, c, simulate=False)
    p = jnp.asarray(P, jnp.float32)
    t = jnp.linspace(0.0, c.t_cycle, 2001)
    rate = jax.vmap(jax.jacfwd(lambda tt: bj.gait(tt, p, c)[0]))(t)
    exact = float(np.degrees(np.abs(np.asarray(rate)).max()))
    assert card["max_joint_speed_deg_s"] == pytest.approx(exact, rel=2e-3)
    assert card["boundary_jump_deg"] < 1e-4, "a constant gait closes on its mirror image"
    assert card["min_margin_reference_cm"] == pytest.approx(3.0 - c.w / 2, abs=1e-5)
    assert card["lift_rmse_cm"] == pytest.approx(0.0, abs=1e-5)
    assert all(v == pytest.approx(0.0, abs=1e-4) for v in card["total_variation_cm"].values())
    z = rollout_numpy(w.astype(np.float64), c)["zmp"]
    by_hand = np.where(
        (np.abs(z[:, 0]) <= 5) & (np.abs(z[:, 1]) <= 3),
        np.minimum(5 - np.abs(z[:, 0]), 3 - np.abs(z[:, 1])),
        -np.hypot(np.maximum(np.abs(z[:, 0]) - 5, 0), np.maximum(np.abs(z[:, 1]) - 3, 0)),
    )
    np.testing.assert_allclose(card["samples"]["margin_cm"], by_hand, atol=2e-3)
    assert card["E"] == float(bj.fitness(w, c))


def test_chattering_gait_has_a_fast_servo_and_a_smooth_one_does_not():
    c = bj.Config()
    rng = np.random.default_rng(3)
    smooth = stable_weights(1, seed=1, scale=0.5)[0]
    fast = smooth.copy()
    fast[16:32] = rng.uniform(-20, 20, 16)  # steep in the reference inputs
    v_smooth = walk.walk_card(smooth, c, simulate=False)["max_joint_speed_deg_s"]
    v_fast = walk.walk_card(fast, c, simulate=False)["max_joint_speed_deg_s"]
    assert v_smooth < v_fast


def test_servo_speeds_include_the_step_boundary():
    """A trajectory that does not close on its mirror image jumps at t = Tc: the jump
    appears, over one dt, as the last speed."""
    n, dt = 11, 0.1
    th = np.zeros((n, 10), np.float32)
    th[:, 0] = 0.3  # theta1 = 0.3 rad all step: the next step starts with -theta10 = 0
    speed, accel = servo_speeds(jnp.asarray(th), dt)
    assert speed.shape == (n - 1, 10) and accel.shape == (n - 1, 10)
    np.testing.assert_allclose(np.asarray(speed)[:-1], 0.0, atol=1e-6)
    np.testing.assert_allclose(float(speed[-1, 0]), -np.degrees(0.3) / dt, rtol=1e-5)


def test_foot_margin():
    x = jnp.array([0.0, 4.0, 6.0, 0.0, 8.0])
    y = jnp.array([0.0, 0.0, 0.0, -3.5, 7.0])
    np.testing.assert_allclose(
        foot_margin(x, y, 10.0, 6.0), [3.0, 1.0, -1.0, -0.5, -5.0], atol=1e-6
    )


def test_walk_objective_adds_the_penalties_and_defaults_to_the_paper():
    """objective="walk" with zero weights is the paper's E bit for bit; the lift term is
    lift_weight * relu(sqrt(E2 / N) - lift_tol)^2 by hand."""
    c = bj.Config()
    w = np.stack([constant_gait_weights(P, c), constant_gait_weights([9.9, 0.2, 3.0, 2.5], c)])
    paper = np.asarray(bj.objective_terms(w, c))
    walk0 = np.asarray(bj.objective_terms(w, c.replace(objective="walk")))
    np.testing.assert_array_equal(walk0, paper)
    cw = c.replace(objective="walk", lift_weight=100.0, lift_tol=0.5)
    got = np.asarray(bj.objective_terms(w, cw))
    lift = np.sqrt(paper[:, 2] / c.n_samples)
    np.testing.assert_allclose(
        got[:, 0], paper[:, 0] + 100.0 * np.maximum(lift - 0.5, 0) ** 2, rtol=1e-5
    )
    # the speed term: a limit below the gait's speed costs exactly sum relu(v - limit)^2
    card = walk.walk_card(w[0], c, simulate=False)
    cs = c.replace(
        objective="walk", speed_weight=1.0, speed_limit=card["max_joint_speed_deg_s"] - 1.0
    )
    extra = float(bj.objective_terms(w[0], cs)[0]) - paper[0, 0]
    assert 0.0 < extra < 10 * 1.0**2 * 20
    with pytest.raises(ValueError, match="Config.objective="):
        bj.Config(objective="smooth")
    with pytest.raises(ValueError, match="Config.speed_weight="):
        bj.Config(speed_weight=-1.0)


def test_walk_card_markdown_and_files(tmp_path):
    c = bj.Config()
    card = walk.walk_card(constant_gait_weights(P, c), c, simulate=False)
    paths = walk.write_walk({"constant gait": card}, tmp_path)
    md = (tmp_path / "walk.md").read_text()
    assert "| constant gait |" in md and "max joint speed" in md
    import json

    assert json.loads((tmp_path / "walk.json").read_text())["constant gait"]["E"] == card["E"]
    assert set(paths) == {"walk.json", "walk.md"}
    assert f"- constant gait: {card['verdict']}" in md


def test_gait_csv_format_drives_mujoco(tmp_path):
    """The one joint CSV: header, rows, rate and sidecar; its columns, put into MuJoCo's
    qpos by joint name, place the robot on the model's points (left support for walking step
    1, the mirror for step 2, after the start step); the sidecar's fastest speed is the
    card's (another code path)."""
    mujoco = pytest.importorskip("mujoco")
    from bipedjax import sim

    c = bj.Config()
    w = stable_weights(1, seed=2, scale=0.5)[0]
    roll = bj.rollout(w, c)
    card = walk.walk_card(w, c, simulate=False, roll=roll)
    path = walk.write_gait_csv(roll, tmp_path / "g.csv", c, steps=2)
    t, q, meta = walk.read_gait_csv(path)
    n = c.n_samples
    assert (tmp_path / "g.csv").read_text().splitlines()[0] == ",".join(meta["columns"])
    assert meta["columns"] == ["t_s"] + [f"{j}_deg" for j in sim.JOINT_NAMES]
    # start step + 2 walking steps of N - 1 rows, the stop step's N rows
    assert meta["format"] == walk.JOINTS_FORMAT and meta["rows"] == len(t) == 3 * (n - 1) + n
    np.testing.assert_allclose(np.diff(t), c.dt, atol=2e-6)
    assert meta["rate_hz"] == pytest.approx(1.0 / c.dt)
    assert meta["servo_speed_limit_deg_s"] == c.speed_limit
    assert [(s["kind"], s["support"]) for s in meta["steps"]] == [
        ("start", "both"),
        ("walk", "left"),
        ("walk", "right"),
        ("stop", "both"),
    ]
    assert meta["steps"][2]["first_row"] == 2 * (n - 1)
    assert t[2 * (n - 1)] == pytest.approx(2 * c.t_cycle)
    assert meta["max_joint_speed_deg_s"] == pytest.approx(card["max_joint_speed_deg_s"], rel=1e-3)
    assert meta["within_speed_limit"] == (card["max_joint_speed_deg_s"] <= c.speed_limit)
    m = sim.build_model(c)
    d = mujoco.MjData(m)
    adr = [m.joint(j).qposadr[0] for j in meta["joints"]]
    assert adr == list(range(7, 17)), "the columns are MuJoCo's qpos order"
    pts = np.asarray(roll.points, np.float64)
    for row, k, support in (
        (n - 1, 0, "left"),
        (n - 1 + 70, 70, "left"),
        (2 * (n - 1) + 40, 40, "right"),
        (3 * (n - 1), n - 1, "right"),
    ):
        mirror = np.array([1.0, 1.0 if support == "left" else -1.0, 1.0])
        d.qpos[:] = 0.0
        d.qpos[:3] = (0.5 * (pts[k, 2] + pts[k, 5]) + [0, 0, c.d4]) * mirror * sim.CM
        d.qpos[3] = 1.0
        d.qpos[adr] = np.radians(q[row])
        mujoco.mj_kinematics(m, d)
        swing = "right" if support == "left" else "left"
        names = [
            f"{support}_ankle",
            f"{support}_knee",
            f"{support}_hip",
            f"{swing}_ankle",
            f"{swing}_knee",
            f"{swing}_hip",
            "trunk",
        ]
        got = np.array([d.site_xpos[m.site(nm).id] / sim.CM for nm in names])
        np.testing.assert_allclose(got, pts[k] * mirror, atol=2e-3, err_msg=f"row {row}")


def test_verdict_lines():
    card = {
        "finite": True,
        "max_joint_speed_deg_s": 7484.2,
        "max_foot_lift_cm": 0.01,
        "lift_rmse_cm": 0.9,
        "min_margin_cm": -0.2,
        "min_margin_reference_cm": -0.15,
        "criteria": {
            "speed_limit_deg_s": 350.0,
            "h_ref_cm": 1.0,
            "lift_tol_cm": 0.5,
            "margin_tol_cm": 0.5,
        },
        "sim": {"steps": 6, "fell": True, "fall_time_s": 1.71, "distance_ratio": 0.1},
    }
    assert walk.verdict(card) == (
        "not playable: 7,484 deg/s > 350, the foot never lifts, falls at 1.7 s in MuJoCo"
    )
    good = {
        **card,
        "max_joint_speed_deg_s": 212.0,
        "max_foot_lift_cm": 1.0,
        "lift_rmse_cm": 0.1,
        "sim": {"steps": 6, "fell": False, "fall_time_s": None, "distance_ratio": 0.85},
    }
    assert walk.verdict(good) == (
        "playable: 212 deg/s <= 350, foot lift 1.00 cm (RMSE 0.10), "
        "ZMP margin -0.20 cm, walks 6 steps in MuJoCo (85% of the "
        "nominal distance)"
    )
    short = {**good, "sim": {**good["sim"], "distance_ratio": 0.3}}
    assert walk.verdict(short) == "not playable: walks 30% of the nominal distance in MuJoCo"
    out = {**good, "min_margin_cm": -0.78, "sim": {"skipped": "--no-sim"}}
    assert walk.verdict(out) == (
        "not playable: the ZMP leaves the foot by 0.78 cm (MuJoCo not run: --no-sim)"
    )
    assert walk.verdict({**good, "sim": {"skipped": "why"}}).startswith(
        "playable in the model (MuJoCo not run: why): 212 deg/s"
    )
    assert walk.verdict({**good, "finite": False}).startswith("not playable: the closed loop")


def test_verdict_of_cards_follows_the_robot():
    """The card's checks are the config's: its servo speed, its lift target, its foot."""
    c = bj.Config()
    w = constant_gait_weights(P, c)
    card = walk.walk_card(w, c, simulate=False)
    v = card["max_joint_speed_deg_s"]
    assert card["verdict"].startswith("playable in the model (MuJoCo not run: not asked)")
    assert card["max_foot_lift_cm"] == pytest.approx(P[1], abs=1e-4)  # the swing sole's top
    slow = walk.walk_card(w, c.replace(speed_limit=v - 1.0), simulate=False)
    assert slow["verdict"].startswith(f"not playable: {v:,.0f} deg/s > {v - 1:,.0f}")
    assert slow["servo_speed_limit_deg_s"] == v - 1.0
    flat = walk.walk_card(constant_gait_weights([9.9, 0.01, 3.0, 2.5], c), c, simulate=False)
    assert "the foot never lifts" in flat["verdict"]
    low = walk.walk_card(constant_gait_weights([9.9, 0.3, 3.0, 2.5], c), c, simulate=False)
    assert "the foot lifts only 0.30 cm (H_ref 1)" in low["verdict"]
    fast = bj.Config(t_cycle=0.3, t_dsp=0.15, t_ssp=0.06)  # the hip sway throws the ZMP out
    out = walk.walk_card(constant_gait_weights([9.0, 1.25, 3.0, 4.9], fast), fast, simulate=False)
    assert out["min_margin_cm"] < out["min_margin_reference_cm"] - fast.margin_tol
    assert f"the ZMP leaves the foot by {-out['min_margin_cm']:.2f} cm" in out["verdict"]
    assert "ZMP margin" in card["verdict"], "the slow gait's ZMP passes"


def test_walk_card_says_why_mujoco_did_not_run(monkeypatch, tmp_path):
    import sys

    from bipedjax import sim

    c = bj.Config()
    w = constant_gait_weights(P, c)
    roll = bj.rollout(w, c)
    assert walk.walk_card(w, c, simulate=False, roll=roll, why_not="--no-sim")["sim"] == {
        "skipped": "--no-sim"
    }

    def broken(*a, **k):
        raise RuntimeError("mjWARN_BADQACC")

    monkeypatch.setattr(sim, "playback", broken)
    card = walk.walk_card(w, c, simulate="auto", roll=roll)
    assert card["sim"] == {"skipped": "the playback failed: RuntimeError: mjWARN_BADQACC"}
    with pytest.raises(RuntimeError):
        walk.walk_card(w, c, simulate=True, roll=roll)
    monkeypatch.setitem(sys.modules, "mujoco", None)  # MuJoCo not importable
    card = walk.walk_card(w, c, simulate="auto", roll=roll)
    assert card["sim"]["skipped"].startswith("MuJoCo is not installed")
    assert "MuJoCo not run: MuJoCo is not installed" in card["verdict"]
    walk.write_walk({"g": card}, tmp_path)
    assert "MuJoCo not run: MuJoCo is not installed" in (tmp_path / "walk.md").read_text()
    with pytest.raises(ImportError, match="MuJoCo is not installed"):
        walk.walk_card(w, c, simulate=True, roll=roll)


def _segment_distance(p, a, b):
    """Distance of points p (n, 2) to the segment a-b (2,), brute force."""
    ab = b - a
    s = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[:, None] * ab), axis=1)


def _hull_margin_scipy(p, centres, L, W):
    """Signed distance of points p (n, 2) to the edge of the convex hull of soles L x W centred
    at ``centres`` (scipy's hull of their corners; distance to its edges by brute force)."""
    corners = np.array([[sx * L / 2, sy * W / 2] for sx in (1, -1) for sy in (1, -1)])
    pts = np.concatenate([corners + c for c in centres])
    hull = ConvexHull(pts)
    poly = pts[hull.vertices]
    d = np.min(
        [_segment_distance(p, poly[i], poly[(i + 1) % len(poly)]) for i in range(len(poly))], axis=0
    )
    inside = np.all(p @ hull.equations[:, :2].T + hull.equations[:, 2] <= 0, axis=1)
    return np.where(inside, d, -d)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sole_hull_margin_matches_scipy_hull(seed):
    """The hexagon's signed distance: random points inside and outside, second soles at the
    gait's places (-+S/2, -w) and anywhere (above, beside, diagonal)."""
    rng = np.random.default_rng(seed)
    L, W = 10.0, 6.0
    centres = [(-4.95, -6.3), (6.0, -6.3), tuple(rng.uniform(-9, 9, 2)), (0.0, -7.0), (8.0, 0.0)]
    for bx, by in centres:
        p = rng.uniform([-15, -15], [15, 12], (400, 2))
        p[:100] = rng.uniform(0, 1, (100, 1)) * [bx, by] + rng.uniform([-5, -3], [5, 3], (100, 2))
        want = _hull_margin_scipy(p, [(0.0, 0.0), (bx, by)], L, W)
        px, py = (jnp.asarray(p[:, i], jnp.float32) for i in (0, 1))
        got = np.asarray(sole_hull_margin(px, py, jnp.float32(bx), jnp.float32(by), L, W))
        np.testing.assert_allclose(got, want, atol=2e-5, err_msg=f"centre ({bx}, {by})")
        assert (want > 0).sum() > 50 and (want < 0).sum() > 50, "both sides sampled"
    # the gradient is finite everywhere, on the edge and at the centres included
    g = jax.grad(lambda q: jnp.sum(sole_hull_margin(q[0], q[1], -4.95, -6.3, L, W)))(
        jnp.array([[0.0, 5.0, -4.95, -2.475], [0.0, 0.0, -6.3, -3.15]])
    )
    assert np.all(np.isfinite(np.asarray(g)))


def test_support_margin_is_the_foot_without_double_support_and_the_hull_with_it():
    rng = np.random.default_rng(4)
    n = 500
    x, y = rng.uniform(-12, 8, n).astype(np.float32), rng.uniform(-11, 5, n).astype(np.float32)
    c0 = bj.Config()
    t = rng.uniform(-0.02, c0.t_cycle + 0.02, n).astype(np.float32)
    S = rng.uniform(6, 12, n).astype(np.float32)
    t[:4] = [0.0, c0.t_cycle, -c0.dt, 1e-4]
    np.testing.assert_array_equal(support_margin(x, y, t, S, c0), foot_margin(x, y, 10.0, 6.0))
    f = 0.4
    c = bj.Config(double_support=f)
    got = np.asarray(support_margin(x, y, t, S, c))
    half = f * c.t_cycle / 2
    for i in range(n):
        if half < t[i] < c.t_cycle - half:
            want = _hull_margin_scipy(np.array([[x[i], y[i]]]), [(0.0, 0.0)], 10.0, 6.0)[0]
        else:  # the swing sole at its lift-off (-S/2) or landing (+S/2) point
            sx = -S[i] / 2 if t[i] <= half else S[i] / 2
            want = _hull_margin_scipy(
                np.array([[x[i], y[i]]]), [(0.0, 0.0), (sx, -c.w)], 10.0, 6.0
            )[0]
        assert got[i] == pytest.approx(want, abs=3e-5), (i, t[i])
    # the reference lies between the feet at the step's ends: inside the hull, outside the foot
    ref0 = np.asarray(bj.zmp_reference(c))[0]
    assert float(support_margin(ref0[0], ref0[1], 0.0, c.step, c)) > 0.1
    assert float(support_margin(ref0[0], ref0[1], 0.0, c.step, c0)) < 0.0


def test_walk_card_and_objective_margins_in_double_support():
    """With double support the card's margins and the walk objective's margin term are those
    of the soles' hull, computed here from the oracle's ZMP and scipy's hull."""
    c = bj.Config(accel="ad", double_support=0.3)
    w = constant_gait_weights(P, c)
    card = walk.walk_card(w, c, simulate=False)
    r = rollout_numpy(w.astype(np.float64), c)
    t = np.arange(c.n_samples) * c.dt
    half = 0.5 * c.double_support * c.t_cycle

    def margins(z):
        out = []
        for k in range(c.n_samples):
            cen = [(0.0, 0.0)]
            if not half < t[k] < c.t_cycle - half:
                cen.append((-P[0] / 2 if t[k] <= half else P[0] / 2, -c.w))
            out.append(_hull_margin_scipy(z[k][None], cen, c.foot_length, c.foot_width)[0])
        return np.array(out)

    m_zmp, m_ref = margins(r["zmp"]), margins(r["reference"])
    np.testing.assert_allclose(card["samples"]["margin_cm"], m_zmp, atol=1e-4)
    np.testing.assert_allclose(card["samples"]["margin_reference_cm"], m_ref, atol=1e-4)
    assert card["margin_gap_cm"] == pytest.approx(np.max(m_ref - m_zmp), abs=1e-4)
    assert card["double_support"] == 0.3
    cm = c.replace(objective="walk", margin_weight=10.0, margin_tol=0.0)
    extra = float(bj.objective_terms(w, cm)[0]) - float(bj.objective_terms(w, c)[0])
    want = 10.0 * np.sum(np.maximum(m_ref - m_zmp, 0.0) ** 2)
    assert want > 1.0 and extra == pytest.approx(want, rel=1e-3)
