"""The walk card and the walk objective (bipedjax.study.walk, bipedjax.model.terms)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import bipedjax as bj
from bipedjax.model.terms import foot_margin, mirror_angles, servo_speeds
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
    np.testing.assert_allclose(theta_to_qpos(np.asarray(mirror_angles(th), np.float64), "left"),
                               theta_to_qpos(th, "right"), atol=1e-7)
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
    by_hand = np.where((np.abs(z[:, 0]) <= 5) & (np.abs(z[:, 1]) <= 3),
                       np.minimum(5 - np.abs(z[:, 0]), 3 - np.abs(z[:, 1])),
                       -np.hypot(np.maximum(np.abs(z[:, 0]) - 5, 0), np.maximum(np.abs(z[:, 1]) - 3, 0)))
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
    np.testing.assert_allclose(foot_margin(x, y, 10.0, 6.0), [3.0, 1.0, -1.0, -0.5, -5.0], atol=1e-6)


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
    np.testing.assert_allclose(got[:, 0], paper[:, 0] + 100.0 * np.maximum(lift - 0.5, 0) ** 2, rtol=1e-5)
    # the speed term: a limit below the gait's speed costs exactly sum relu(v - limit)^2
    card = walk.walk_card(w[0], c, simulate=False)
    cs = c.replace(objective="walk", speed_weight=1.0, speed_limit=card["max_joint_speed_deg_s"] - 1.0)
    extra = float(bj.objective_terms(w[0], cs)[0]) - paper[0, 0]
    assert 0.0 < extra < 10 * 1.0 ** 2 * 20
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
    roll = bj.rollout(constant_gait_weights(P, c), c)
    walk.write_gait_csv(roll, tmp_path / "g.csv")
    rows = (tmp_path / "g.csv").read_text().splitlines()
    assert rows[0].startswith("t_s,left_hip_roll_deg") and len(rows) == 1 + 2 * c.n_samples - 1
    t = np.array([float(r.split(",")[0]) for r in rows[1:]])
    np.testing.assert_allclose(np.diff(t), c.t_cycle / (c.n_samples - 1), atol=2e-6)
