"""Servos as they are (bipedjax.sim.mjcf.SERVO, replay.rate_limit): the datasheet's numbers
in SI, the rate limiter against a plain loop, a gait too fast for the servo followed at the
servo's speed, the torque within the stall torque, and the walk card's servo fields."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import bipedjax as bj

mujoco = pytest.importorskip("mujoco")

from bipedjax import sim  # noqa: E402
from bipedjax.sim.replay import rate_limit  # noqa: E402
from bipedjax.study import walk  # noqa: E402

ZEROS = (9.0, 1.25, 3.0, 2.5)
FAST = bj.Config(t_cycle=0.3, t_dsp=0.15, t_ssp=0.06)  # tests/test_sim.py's falling gait


def test_servo_class_is_the_datasheet():
    """MG996R at 4.8 V: 9.4 kgf cm = 9.4 x 9.80665 N x 0.01 m; 0.17 s per 60 deg; the
    playback's defaults are these."""
    s = sim.SERVO
    assert s.stall_torque == pytest.approx(9.4 * 9.80665 / 100, rel=1e-12)
    assert math.degrees(s.no_load_speed) == pytest.approx(60 / 0.17, rel=1e-12)
    d = s.to_dict()
    assert d["stall_torque_kgf_cm"] == pytest.approx(9.4) and d["voltage"] == 4.8
    sc = sim.SimConfig()
    assert (sc.torque_limit, sc.servo_speed) == (s.stall_torque, s.no_load_speed)
    assert 'forcerange="-0.9218' in sim.build_mjcf(bj.Config(), sc)
    with pytest.raises(ValueError, match="servo_speed"):
        sim.SimConfig(servo_speed=-1.0)


def test_rate_limit_against_a_loop():
    """The limiter against a plain per-element loop; within reach the input comes out bit for
    bit (a gait the servo can follow is played unchanged)."""
    g = np.random.default_rng(1)
    tk = np.cumsum(g.uniform(0.001, 0.01, 40))
    x = np.cumsum(g.normal(0, 0.05, (40, 3)), axis=0)
    speed = 3.0
    got = rate_limit(x, tk, speed)
    want = x.copy()
    for k in range(1, len(x)):
        for j in range(3):
            m = speed * (tk[k] - tk[k - 1])
            want[k, j] = min(max(x[k, j], want[k - 1, j] - m), want[k - 1, j] + m)
    np.testing.assert_allclose(got, want, atol=1e-12)
    assert np.all(np.abs(np.diff(got, axis=0)) <= speed * np.diff(tk)[:, None] * (1 + 1e-12))
    assert np.array_equal(rate_limit(x, tk, 1e6), x) and np.array_equal(rate_limit(x, tk, 0), x)


def test_a_fast_gait_is_played_at_the_servo_speed():
    """The fast gait's angles (3.6 rad/s) move faster than a 2 rad/s servo: the playback's
    targets move at most at that speed, and the torque stays within the stall torque; without
    the limiter they move faster."""
    traj = sim.open_loop_rollout(ZEROS, FAST)
    sc = sim.SimConfig(hold_time=0.05, settle_time=0.2, servo_speed=2.0)
    need = np.abs(np.diff(np.asarray(traj.theta), axis=0)).max() / FAST.dt
    assert need > sc.servo_speed
    r = sim.playback(traj, FAST, steps=1, sim_config=sc)
    s = r.summary()
    # float32 sample times (tk) against the float64 physics grid: 1e-4 relative
    assert s["max_target_speed_rad_s"] <= sc.servo_speed * (1 + 1e-4)
    assert 0 < s["max_torque_nm"] <= sc.torque_limit * (1 + 1e-9)
    free = sim.playback(traj, FAST, steps=1, sim_config=dataclasses.replace(sc, servo_speed=0.0))
    assert free.summary()["max_target_speed_rad_s"] > 1.2 * sc.servo_speed


def test_walk_card_reports_the_servo():
    """The card's sim names the servo class and reports the torque used against its limit."""
    card = walk.walk_card(
        np.zeros(bj.Config().dim, np.float32),
        bj.Config(),
        simulate=True,
        steps=2,
        sim_config=sim.SimConfig(settle_time=0.2, hold_time=0.05),
    )
    s = card["sim"]
    assert s["mode"] == "open" and s["servo_class"]["name"] == sim.SERVO.name
    assert 0 < s["max_torque_nm"] <= s["torque_limit_nm"] * (1 + 1e-9)
    assert card["max_joint_accel_deg_s2"] > 0
    closed = walk.walk_card(
        np.zeros(bj.Config().dim, np.float32),
        bj.Config(),
        simulate=True,
        steps=1,
        sim_config=sim.SimConfig(settle_time=0.2, hold_time=0.05),
        mode="closed",
    )
    assert closed["sim"]["mode"] == "closed" and "fell" in closed["sim"]
    with pytest.raises(ValueError, match="mode="):
        walk.walk_card(np.zeros(bj.Config().dim, np.float32), mode="half")


def _play_csv(path, config: bj.Config, sim_config):
    """Play a joint CSV in MuJoCo by its joint names, as a robot would: the first row held
    0.3 s from the feet on the floor, then the rows interpolated at the physics rate, then the
    last row held 0.5 s. Returns (data, model, trunk height at the start)."""
    t, q, meta = walk.read_gait_csv(path)
    m = sim.build_model(config, sim_config, sensors=True)
    d = mujoco.MjData(m)
    adr = [m.joint(j).qposadr[0] for j in meta["joints"]]
    act = [m.actuator(j).id for j in meta["joints"]]
    d.qpos[3] = 1.0
    d.qpos[adr] = np.radians(q[0])
    mujoco.mj_kinematics(m, d)
    corners = [m.site(nm).id for nm in sim.SITE_NAMES[-8:]]
    d.qpos[2] -= d.site_xpos[corners, 2].min()
    dt = m.opt.timestep
    rad = np.radians(q)
    for _ in range(int(round(0.3 / dt))):
        d.ctrl[act] = rad[0]
        mujoco.mj_step(m, d)
    z0, x0 = d.site_xpos[m.site("trunk").id][2], d.qpos[0]
    for ti in np.arange(0.0, t[-1] + 0.5, dt):
        d.ctrl[act] = [np.interp(ti, t, rad[:, j]) for j in range(10)]
        mujoco.mj_step(m, d)
    return d, m, z0, x0, meta, t, q


def test_servo_file_walks_from_rest_to_rest(tmp_path):
    """The zero-weights gait's CSV (start, 2 steps, stop), played by joint names in MuJoCo:
    the robot walks forward, ends standing on both feet, upright and at rest; every joint
    speed of the file is within the servo class's no-load speed, as the sidecar says."""
    c, sc = bj.Config(), sim.SimConfig()
    roll = bj.rollout(np.zeros(c.dim, np.float32), c)
    path = walk.write_gait_csv(roll, tmp_path / "g.csv", c, steps=2, sim_config=sc)
    d, m, z0, x0, meta, t, q = _play_csv(path, c, sc)
    s = sim.mjcf.sensor_slices()
    assert d.sensordata[s["left_found"]][0] > 0 and d.sensordata[s["right_found"]][0] > 0
    assert d.site_xpos[m.site("trunk").id][2] > 0.98 * z0, "standing, not fallen"
    assert d.xmat[m.body("trunk").id][8] > math.cos(math.radians(5.0)), "upright"
    assert np.abs(d.qvel).max() < 1e-2, "at rest"
    assert (d.qpos[0] - x0) / sim.CM > 0.5 * 2 * 0.5 * float(roll.params[-1, 0])
    speed = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    servo = math.degrees(sc.servo_speed)
    assert speed.max() <= servo * (1 + 1e-3) and meta["within_servo_speed"]
    assert meta["servo_class"]["name"] == sim.SERVO.name
    assert meta["servo_limits"]["torque_nm"] == sc.torque_limit
    # the start and stop steps stand: their first (last) row has every roll joint at 0
    rolls = [i for i, j in enumerate(meta["joints"]) if j.endswith("_roll")]
    assert np.all(q[0, rolls] == 0) and np.all(q[-1, rolls] == 0)
    knees = [i for i, j in enumerate(meta["joints"]) if j.endswith("_knee")]
    first = meta["steps"][1]["first_row"]
    assert np.all(q[0, knees] < q[first, knees] - 5.0), "stands taller than it walks"
    np.testing.assert_allclose(q[first - 1], q[first], atol=0.05)  # the start ends in the pose
    with pytest.raises(ValueError, match="steps="):
        walk.write_gait_csv(roll, tmp_path / "h.csv", c, steps=0)
