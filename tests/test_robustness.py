"""The MuJoCo robustness battery (bipedjax.sim.battery, sim.batch, study.robustness, the CLI):
the batched rollout against the Python-loop playback, pushes as momentum, model mismatch in
the MjModel, the servo delay, the measures on a falling gait and on a synthetic hull, seeds,
resume, bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import bipedjax as bj
from bipedjax import cli
from bipedjax.sim import battery as bt

mujoco = pytest.importorskip("mujoco")

from bipedjax import sim  # noqa: E402
from bipedjax.sim import batch  # noqa: E402
from bipedjax.runner.job import EarlierRunError  # noqa: E402
from bipedjax.sim.replay import initial_qpos  # noqa: E402
from bipedjax.study import robustness as rb  # noqa: E402
from bipedjax.study import walk  # noqa: E402

CFG = bj.Config()
ZEROS = (9.0, 1.25, 3.0, 2.5)  # the zero weights' constant gait (the mid-bounds)
FAST = bj.Config(t_cycle=0.3, t_dsp=0.15, t_ssp=0.06)  # tests/test_sim.py's falling gait


@pytest.fixture(scope="module")
def walk_traj():
    return sim.open_loop_rollout(ZEROS, CFG)


def _run_cli(*argv) -> int:
    try:
        return cli.main([str(a) for a in argv])
    except SystemExit as e:
        return int(e.code or 0)


def test_batch_agrees_with_the_python_playback(walk_traj):
    """Same targets, same model: the batched rollout (segments of one step) and playback's
    mj_step loop give the same trunk path and joint angles (the warm start restarts at each
    segment: agreement to the solver's tolerance, not bit for bit)."""
    sc = sim.SimConfig(hold_time=0.05)
    pb = sim.playback(walk_traj, CFG, steps=2, sim_config=sc)
    out = batch.run_episodes(
        walk_traj, CFG, [bt.Episode("nominal", 2)], sc, nthread=1, record=True
    )[0]
    t = out["time"]
    play = t >= 0
    sl = sim.mjcf.sensor_slices()["trunk_pos"]
    trunk = out["sensordata"][play][:, sl] / sim.CM
    n = min(len(trunk), len(pb.trunk))
    assert n == len(pb.trunk), "the batch covers the playback and its hold"
    np.testing.assert_allclose(trunk[:n], pb.trunk[:n], atol=1e-4, err_msg="trunk point (cm)")
    qpos = out["state"][play][:n, 1 : 1 + 17]  # FULLPHYSICS: time, qpos, qvel, ...
    np.testing.assert_allclose(qpos[:, 7:], pb.qpos[:n, 7:], atol=1e-5, err_msg="joint angles")
    assert not out["fell"] and not pb.fell
    np.testing.assert_allclose(out["distance_cm"], pb.distance, atol=1e-3, err_msg="distance")
    # playback puts the footholds on the measured first sole (its yaw ~1e-7 rad), batch at 0
    np.testing.assert_allclose(out["distance_nominal_cm"], pb.distance_nominal, rtol=1e-5)


def test_push_changes_the_momentum_by_m_dv():
    """A push of dv (cm/s) on the robot in the air: its momentum differs from the unpushed
    one's by M dv in the push direction, and by nothing else."""
    base = sim.build_model(CFG, sensors=True)
    lay = batch._Layout(base, sim.SimConfig())
    tr = sim.open_loop_rollout(ZEROS, CFG)
    q0 = initial_qpos(base, np.asarray(tr.theta), np.asarray(tr.points), CFG)
    q0[2] += 1.0  # 1 m above the floor: no contact during the test
    ep = bt.Episode("push", 2, push_direction="left", push_size=30.0, push_phase=0.0, push_step=0)
    still = bt.Episode("nominal", 2)
    m = batch.episode_model(base, ep)
    d = mujoco.MjData(m)
    d.qpos[:] = q0
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    st = np.zeros(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, st, spec)
    dt = m.opt.timestep
    n = 200  # 0.1 s: the push (0.05 s) and after
    cspec = int(mujoco.mjtState.mjSTATE_CTRL) | int(mujoco.mjtState.mjSTATE_XFRC_APPLIED)
    ctrl = np.stack([batch._controls(tr, CFG, e, lay, m, 0, n, dt) for e in (ep, still)])
    with batch.BatchSim([m, m], np.stack([st, st]), nthread=1) as bs:
        states, _ = bs.advance([0, 1], ctrl, cspec)
    momentum = []
    for k in range(2):
        mujoco.mj_setState(m, d, states[k, -1], spec)
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        momentum.append(m.body_subtreemass[1] * d.subtree_linvel[1])
    total = m.body_subtreemass[1]
    # the semi-implicit step keeps the momentum of the rotating, servoed robot to O(dt) (it
    # changes by 0.1-0.3 % of M dv here), not to rounding; a wrong force or duration is >= 1 %
    np.testing.assert_allclose(
        momentum[0] - momentum[1],
        [0.0, total * 0.30, 0.0],
        atol=5e-3 * total * 0.30,
        err_msg="momentum change = M dv (kg m/s)",
    )


def test_model_mismatch_reaches_the_mjmodel():
    base = sim.build_model(CFG, sensors=True)
    links = tuple(np.linspace(0.85, 1.15, 10))
    ep = bt.Episode(
        "trunk_mass",
        trunk_mass_scale=1.6,
        link_mass_scale=links,
        kp_scale=0.5,
        friction=0.3,
        tilt_deg=(2.0, -1.0),
    )
    m = batch.episode_model(base, ep)
    trunk = m.body("trunk").id
    np.testing.assert_allclose(m.body_mass[trunk], 1.6 * CFG.trunk_mass * 1e-3, rtol=1e-12)
    np.testing.assert_allclose(
        m.body_mass[m.body("right_foot").id], 1.15 * CFG.link_mass * 1e-3, rtol=1e-12
    )
    total = (1.6 * CFG.trunk_mass + CFG.link_mass * sum(links)) * 1e-3
    np.testing.assert_allclose(
        m.body_subtreemass[trunk], total, rtol=1e-12, err_msg="derived masses recomputed"
    )
    np.testing.assert_allclose(m.actuator_gainprm[:, 0], 0.5 * sim.SimConfig().kp)
    np.testing.assert_allclose(m.actuator_biasprm[:, 1], -0.5 * sim.SimConfig().kp)
    for g in ("floor", "left_foot", "right_foot"):
        assert m.geom_friction[m.geom(g).id, 0] == 0.3
    g = np.asarray(m.opt.gravity)
    np.testing.assert_allclose(np.linalg.norm(g), CFG.g * 0.01, rtol=1e-12)
    np.testing.assert_allclose(math.degrees(math.asin(-g[0] / np.linalg.norm(g))), 2.0, rtol=1e-9)
    np.testing.assert_allclose(math.degrees(math.asin(-g[1] / np.linalg.norm(g))), -1.0, rtol=1e-9)
    assert base.body_mass[trunk] == CFG.trunk_mass * 1e-3, "the base model is not changed"


def test_delay_shifts_the_servo_targets():
    """A delay of d control samples: the targets at t are those without delay at t - d Tc/(N-1)
    (a config whose sample interval is 10 physics steps, so the shift is whole samples)."""
    cfg = bj.Config(n_samples=181)  # Tc/(N-1) = 5 ms = 10 physics steps
    tr = sim.open_loop_rollout(ZEROS, cfg)
    base = sim.build_model(cfg, sensors=True)
    lay = batch._Layout(base, sim.SimConfig())
    dt = base.opt.timestep
    n = int(round(2 * cfg.t_cycle / dt))
    c0 = batch._controls(tr, cfg, bt.Episode("nominal", 2), lay, base, 0, n, dt)[:, :10]
    c2 = batch._controls(tr, cfg, bt.Episode("delay", 2, delay_samples=2), lay, base, 0, n, dt)
    c2 = c2[:, :10]
    np.testing.assert_allclose(c2[20:], c0[:-20], atol=1e-9, err_msg="shifted by 2 samples")
    np.testing.assert_array_equal(c2[:21], np.tile(c0[0], (21, 1)), err_msg="held before")
    assert np.max(np.abs(c2 - c0)) > 1e-3, "the delay changes the targets"


def test_falling_gait_is_reported():
    """The zero weights at Tc = 0.3 s fall (tests/test_sim.py): fell, when, why, no success;
    the fall time agrees with playback's."""
    bad = sim.open_loop_rollout((9.0, 1.25, 3.0, 5.0), FAST)
    pb = sim.playback(bad, FAST, steps=4)
    r = batch.run_episodes(bad, FAST, [bt.Episode("nominal", 4)], nthread=1)[0]
    assert r["fell"] and r["fall_reason"] in ("height", "tilt") and not r["success"]
    assert r["fall_direction"] in bt.DIRECTIONS
    assert r["why"].startswith(r["fall_reason"])
    assert abs(r["fall_time_s"] - pb.fall_time) < 0.02
    assert r["fall_step"] == int(pb.fall_time // FAST.t_cycle)
    assert r["steps_completed"] < 4


def test_hull_margin_of_a_synthetic_case():
    """Two 2 x 1 rectangles side by side (a gap of 1): inside, outside, and < 3 points."""
    a = np.array([[0, 0], [2, 0], [2, 1], [0, 1]], float)
    pts = np.concatenate([a, a + [0, 2]])[None].repeat(4, 0)
    valid = np.ones((4, 8), bool)
    valid[2, 4:] = False  # one foot: the rectangle [0, 2] x [0, 1]
    valid[3, 2:] = False  # two points: no hull
    q = np.array([[1.0, 1.5], [1.0, 3.5], [1.9, 0.5], [1.0, 0.0]])
    m = batch.hull_margin(pts, valid, q)
    np.testing.assert_allclose(m[:3], [1.0, -0.5, 0.1], atol=1e-12)
    assert np.isnan(m[3])


@pytest.mark.parametrize(
    "make", [bt.battery, lambda seed, steps: bt.random_battery(3, seed, steps)]
)
def test_a_batterys_seed_and_steps_are_refused_by_name(make):
    """Both battery makers name a bad seed or step count (random_battery's seed used to reach
    NumPy's "expected non-negative integer", its steps an episode's field)."""
    from bipedjax.errors import ParamError

    for seed, steps, name in (
        (-1, 20, "seed"),
        (1.5, 20, "seed"),
        (0, 0, "steps"),
        (0, True, "steps"),
    ):
        with pytest.raises(ParamError) as err:
            make(seed=seed, steps=steps)
        assert err.value.name == name, (seed, steps, str(err.value))


def test_seeds_reproduce_and_episodes_do_not_depend_on_their_batch(walk_traj):
    b1, b2 = bt.standard_battery(seed=3, steps=6), bt.standard_battery(seed=3, steps=6)
    assert b1 == b2 and b1 != bt.standard_battery(seed=4, steps=6)
    assert len(bt.standard_battery().episodes) >= 101
    assert sum(e.steps == 20 for e in bt.standard_battery().episodes) >= 100
    assert bt.random_battery(5, seed=2) == bt.random_battery(5, seed=2)
    eps = [
        bt.Episode("push", 2, push_direction="back", push_size=20.0, push_phase=0.5, push_step=0),
        bt.Episode("friction", 2, friction=0.3),
        bt.Episode("nominal", 3),
    ]
    together = batch.run_episodes(walk_traj, CFG, eps, nthread=2)
    alone = batch.run_episodes(walk_traj, CFG, eps[:1], nthread=1)
    assert together == batch.run_episodes(walk_traj, CFG, eps, nthread=2), "bit for bit"
    assert alone[0] == together[0], "an episode's numbers do not depend on its batch"
    assert together[0] != together[2]


def test_battery_json_round_trip_and_errors(tmp_path):
    b = bt.quick_battery(seed=1, steps=3)
    path = tmp_path / "b.json"
    path.write_text(json.dumps(b.to_dict()))
    assert bt.battery(str(path), seed=1).episodes == b.episodes
    assert {e.group for e in bt.battery("push,tilt").episodes} == {
        "push forward",
        "push back",
        "push left",
        "push right",
        "floor tilt",
    }
    with pytest.raises(ValueError, match="unknown disturbance"):
        bt.battery("wind")
    with pytest.raises(ValueError, match="push_size"):
        bt.Episode("push", push_direction="left", push_size=-1.0)
    with pytest.raises(ValueError, match="push_sizes"):
        bt.standard_battery(push_sizes=(5.0, -5.0))


def test_resume_after_an_interrupt_gives_identical_episodes(tmp_path, walk_traj):
    bat = bt.Battery(
        "t",
        0,
        (
            bt.Episode("nominal", 2),
            bt.Episode("push", 2, push_direction="forward", push_size=10.0, push_step=1),
            bt.Episode("tilt", 2, tilt_deg=(0.0, 2.0)),
        ),
    )
    kw = dict(config=CFG, bat=bat, baselines=False, nthread=1, chunk=1)
    full = rb.robustness(("g", walk_traj), **kw)

    def stop(p):
        if p["done"] == 2:
            raise KeyboardInterrupt

    out = tmp_path / "rb"
    with pytest.raises(KeyboardInterrupt):
        rb.robustness(("g", walk_traj), out_dir=out, progress=stop, **kw)
    saved = json.loads((out / rb.CHECKPOINT).read_text())
    assert len(saved["done"]["g"]) == 2
    seen = []
    res = rb.robustness(("g", walk_traj), out_dir=out, resume=True, progress=seen.append, **kw)
    assert [p["done"] for p in seen] == [3], "only the missing episode ran"
    assert res["gaits"]["g"]["episodes"] == full["gaits"]["g"]["episodes"]
    on_disk = json.loads((out / "robustness.json").read_text())
    assert on_disk["gaits"]["g"]["summary"] == res["gaits"]["g"]["summary"]
    assert (out / "robustness.md").exists() and (out / "robustness.png").exists()
    # a fresh battery over the finished one is refused (nothing touched), unless overwrite
    with pytest.raises(EarlierRunError, match="holds robustness.json of an earlier run"):
        rb.robustness(("g", walk_traj), out_dir=out, progress=stop, **kw)
    assert json.loads((out / "robustness.json").read_text()) == on_disk
    # a resume with other settings is refused
    with pytest.raises(KeyboardInterrupt):
        rb.robustness(("g", walk_traj), out_dir=out, progress=stop, overwrite=True, **kw)
    assert not (out / "robustness.json").exists()
    other = dict(kw, sim_config=sim.SimConfig(kp=25.0))
    with pytest.raises(ValueError, match="resume: .*sim_config.kp"):
        rb.robustness(("g", walk_traj), out_dir=out, resume=True, **other)


def test_summary_envelope_and_walk_card():
    eps = [
        bt.Episode("push", 2, push_direction="left", push_size=s, push_phase=ph, push_step=0)
        for s in (5.0, 10.0, 20.0)
        for ph in (0.0, 0.5)
    ]
    fell = [False, False, False, True, False, False]  # 10 cm/s falls at phase 0.5
    ms = [{"fell": f, "success": not f, "foot_rotated": False} for f in fell]
    assert rb.envelope(eps, ms) == {"left": 5.0}, "20 survived, but 10 did not"
    assert rb.envelope(eps[:2], ms[:2]) == {"left": 5.0}
    assert rb.envelope(eps[2:4], ms[2:4]) == {"left": None}
    s = rb.summarize(eps, ms)
    assert s["by_disturbance"]["push left"]["fall_rate"] == pytest.approx(1 / 6)
    card = walk.add_robustness({}, s)
    assert card["robustness"]["push_envelope_cm_s"] == {"left": 5.0}
    assert "battery: success" in walk.walk_markdown({"g": {**card, "sim": None}})


def test_cli_runs_and_bad_input_exits_2(tmp_path, capsys):
    short = tmp_path / "short.npy"
    np.save(short, np.zeros(10, np.float32))
    cant = tmp_path / "short_legs.toml"
    cant.write_text("d2 = 2.0\nd3 = 2.0\n")
    neg = tmp_path / "neg.json"
    neg.write_text(json.dumps([{"kind": "push", "push_direction": "left", "push_size": -5}]))
    out = tmp_path / "o"
    for argv, names in (
        (["zeros", "--battery", "wind"], "--battery wind"),
        (["zeros", "--push-sizes", "5", "-5"], "--push-sizes"),
        (["zeros", "--battery", neg], "push_size"),
        ([short], "GAIT"),
        (["zeros", "--config", cant], "--config"),  # Config refuses legs that cannot reach
        (["zeros", "--steps", "0"], "--steps 0"),
        (["zeros", "--episodes", "3", "--battery", "quick"], "--episodes"),
        (["zeros", "--episodes", "0"], "--episodes 0: allowed an integer >= 1"),
        (["zeros", "--episodes", "2", "--seed", "-1"], "--seed -1: allowed an integer >= 0"),
        (["zeros", "--seed", "-1"], "--seed -1: allowed an integer >= 0"),
    ):
        assert _run_cli("robustness", *argv, "--out", out) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and names in err[0], (argv, err)
        assert not (out / "robustness.json").exists()
    one = tmp_path / "one.json"
    one.write_text(json.dumps({"episodes": [bt.Episode("nominal", 1).to_dict()]}))
    assert (
        _run_cli(
            "robustness",
            "zeros",
            "--battery",
            one,
            "--no-baselines",
            "--threads",
            "1",
            "--out",
            out,
            "--quiet",
        )
        == 0
    )
    res = json.loads((out / "robustness.json").read_text())
    assert list(res["gaits"]) == ["zero weights"]
    assert len(res["gaits"]["zero weights"]["episodes"]) == 1
    assert (out / "walk.json").exists() and "zero weights: success" in capsys.readouterr().out


def test_random_pushes_are_random_batterys_pushes():
    """``random_pushes`` draws its pushes as ``random_battery`` draws its own (the same rng
    calls per push, one helper): seeded, in the standard ranges, in the step asked for."""
    a = bt.random_pushes(6, seed=3, steps=10, push_step=2)
    assert a == bt.random_pushes(6, seed=3, steps=10, push_step=2)
    assert a != bt.random_pushes(6, seed=4, steps=10, push_step=2)
    for e in a:
        assert e.kind == "push" and e.steps == 10 and e.push_step == 2
        assert 0 <= e.push_size <= max(bt.PUSH_SIZES) and 0 <= e.push_phase < 1
    assert {e.push_step for e in bt.random_pushes(4, steps=20)} == {bt.PUSH_STEP}
    with pytest.raises(ValueError, match="episodes"):
        bt.random_pushes(0)
