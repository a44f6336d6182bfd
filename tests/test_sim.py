"""MuJoCo physics check (bipedjax.sim): model build, FK agreement, standing, falling, outputs,
and the package without MuJoCo."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import bipedjax as bj
from bipedjax import sim
from oracle import gait_kinematics_numpy, zmp_numpy

try:
    import mujoco
except ImportError:
    mujoco = None

needs_mujoco = pytest.mark.skipif(mujoco is None, reason="MuJoCo is not installed")

CM = 0.01
OTHER = bj.Config(
    d0=10.0,
    d1=4.0,
    d2=7.0,
    d3=6.5,
    d4=3.0,
    w=7.0,
    link_mass=50.0,
    trunk_mass=300.0,
    foot_length=9.0,
    foot_width=5.5,
)


def _site(m, d, name):
    return d.site_xpos[m.site(name).id] / CM


@needs_mujoco
@pytest.mark.parametrize("config", [bj.Config(), OTHER], ids=["paper", "other"])
def test_mass_and_geometry_come_from_config(config):
    m = sim.build_model(config)
    d = mujoco.MjData(m)
    total = (10 * config.link_mass + config.trunk_mass) * 1e-3
    np.testing.assert_allclose(
        m.body_subtreemass[m.body("trunk").id], total, rtol=1e-12, err_msg="total mass"
    )
    np.testing.assert_allclose(
        m.body("trunk").mass[0], config.trunk_mass * 1e-3, rtol=1e-12, err_msg="trunk mass"
    )
    for side in sim.SIDES:
        for body in ("hip_roll_link", "thigh", "shank", "ankle_link", "foot"):
            np.testing.assert_allclose(
                m.body(f"{side}_{body}").mass[0],
                config.link_mass * 1e-3,
                rtol=1e-12,
                err_msg=f"{side}_{body} mass",
            )
    np.testing.assert_allclose(m.opt.gravity, [0, 0, -config.g * CM], err_msg="gravity")
    assert m.nu == 10 and m.nq == 17
    # straight legs (qpos 0)
    mujoco.mj_kinematics(m, d)
    for side in sim.SIDES:
        hip, knee, ankle, sole = (
            _site(m, d, f"{side}_{p}") for p in ("hip", "knee", "ankle", "sole")
        )
        np.testing.assert_allclose(
            np.linalg.norm(hip - ankle), config.d2 + config.d3, atol=1e-9, err_msg="leg length"
        )
        np.testing.assert_allclose(
            np.linalg.norm(knee - ankle), config.d2, atol=1e-9, err_msg="shank"
        )
        np.testing.assert_allclose(
            ankle[2] - sole[2], config.d1, atol=1e-9, err_msg="ankle above sole"
        )
        foot = m.geom(f"{side}_foot")
        np.testing.assert_allclose(
            foot.pos[2] - foot.size[2], -config.d1 * CM, atol=1e-12, err_msg="sole = box bottom"
        )
        np.testing.assert_allclose(
            2 * foot.size[:2],
            [config.foot_length * CM, config.foot_width * CM],
            atol=1e-12,
            err_msg="the sole is the Config's",
        )
    waist, trunk = _site(m, d, "waist"), _site(m, d, "trunk")
    hips = [_site(m, d, f"{s}_hip") for s in sim.SIDES]
    np.testing.assert_allclose(
        hips[0][1] - hips[1][1], config.w, atol=1e-9, err_msg="hip spacing w"
    )
    np.testing.assert_allclose(
        waist - 0.5 * (hips[0] + hips[1]), [0, 0, config.d4], atol=1e-9, err_msg="d4"
    )
    np.testing.assert_allclose(
        trunk - waist, [0, 0, config.d0 / 2], atol=1e-9, err_msg="trunk mass at d0/2"
    )


@needs_mujoco
@pytest.mark.parametrize("config", [bj.Config(), OTHER], ids=["paper", "other"])
def test_mujoco_sites_land_on_the_gait_points(config):
    """qpos from gait() angles -> mj_kinematics -> sites = the model's points, both mirrors."""
    m = sim.build_model(config)
    d = mujoco.MjData(m)
    masses = np.array([2, 1, 2, 2, 1, 2, 0.0]) * config.link_mass
    masses[6] = config.trunk_mass
    rng = np.random.default_rng(1)
    tp = [
        (0.0, config.lo),
        (config.t_cycle, config.hi),
        (0.5 * config.t_cycle, (9.0, 1.25, 3.0, 2.5)),
    ]
    tp += [(rng.uniform(0, config.t_cycle), rng.uniform(config.lo, config.hi)) for _ in range(8)]
    for t, p in tp:
        theta, pts = (
            np.asarray(a, np.float64) for a in bj.gait(t, np.asarray(p, np.float32), config)
        )
        for support, mirror in (("left", 1.0), ("right", -1.0)):
            sw = "right" if support == "left" else "left"
            d.qpos[:] = sim.pose_qpos(theta, pts, config, support)
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            names = [
                f"{support}_ankle",
                f"{support}_knee",
                f"{support}_hip",
                f"{sw}_ankle",
                f"{sw}_knee",
                f"{sw}_hip",
                "trunk",
            ]
            got = np.array([_site(m, d, n) for n in names])
            want = pts * [1.0, mirror, 1.0]
            np.testing.assert_allclose(
                got, want, atol=2e-4, err_msg=f"sites, t={t}, p={p}, support={support}"
            )
            for side in sim.SIDES:
                np.testing.assert_allclose(
                    d.xmat[m.body(f"{side}_foot").id],
                    np.eye(3).ravel(),
                    atol=1e-6,
                    err_msg=f"{side} foot flat",
                )
            com = (masses @ want) / masses.sum()
            np.testing.assert_allclose(
                d.subtree_com[m.body("trunk").id] / CM,
                com,
                atol=2e-4,
                err_msg="CoM = model mass-point CoM",
            )
    # the check discriminates: a wrong pitch sign puts the knee elsewhere
    theta, pts = (
        np.asarray(a, np.float64) for a in bj.gait(0.3, np.float32([9, 1.25, 3, 2.5]), config)
    )
    q = sim.pose_qpos(theta, pts, config, "left")
    q[7 + 2] *= -1.0  # left knee
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    assert np.linalg.norm(_site(m, d, "left_ankle") - pts[0]) > 1.0


def test_theta_to_qpos_mirror():
    theta = np.arange(1.0, 11.0)
    ql, qr = sim.theta_to_qpos(theta, "left"), sim.theta_to_qpos(theta, "right")
    # left support: left leg hip->ankle = (th5, -th4, th3, -th2, th1)
    np.testing.assert_array_equal(ql[:5], [5, -4, 3, -2, 1])
    np.testing.assert_array_equal(ql[5:], [6, -7, 8, -9, 10])
    # mirrored: legs swap, rolls change sign, pitches do not
    roll = np.array([1, 0, 0, 0, 1] * 2, bool)
    np.testing.assert_array_equal(qr, np.where(roll, -1, 1) * np.concatenate([ql[5:], ql[:5]]))
    with pytest.raises(ValueError, match="support"):
        sim.theta_to_qpos(theta, "middle")


@needs_mujoco
def test_standing_stays_up_and_cop_is_com_projection():
    config = bj.Config()
    stand = sim.open_loop_rollout(
        (0.0, 0.0, 1.0, 0.0), config
    )  # feet side by side, knees bent 1 cm
    r = sim.playback(stand, config, steps=3, sim_config=sim.SimConfig(hold_time=0.0))
    assert not r.fell, f"standing fell at {r.fall_time}"
    assert r.time[-1] >= 2.0
    assert r.contact.all(), "both feet on the floor all the time"
    # static: the CoP is the CoM's ground projection (a few mm asked; MuJoCo gives < 0.01 mm)
    np.testing.assert_allclose(
        r.cop, r.com[:, :2], atol=0.05, err_msg="CoP vs CoM ground projection (cm)"
    )
    np.testing.assert_allclose(r.cop, r.zmp, atol=0.1, err_msg="CoP vs model ZMP (cm)")
    assert np.max(r.tilt) < 2.0
    assert abs(r.distance) < 0.2
    np.testing.assert_allclose(
        r.normal_force, 9.81 * 0.9, rtol=0.05, err_msg="feet carry the weight (N)"
    )


@needs_mujoco
def test_zero_weights_walk_and_cop_tracks_model_zmp_in_single_support():
    config = bj.Config()
    r = sim.simulate(np.zeros(config.dim), config, steps=2)
    assert not r.fell
    assert r.steps_completed == 2
    assert r.distance > 0.6 * r.distance_nominal > 0
    assert np.all(r.cop_rmse_zmp_single < 1.0), r.cop_rmse_zmp_single
    assert np.all(np.isfinite(r.cop_rmse_zmp)) and np.all(np.isfinite(r.cop_rmse_ref))
    # step 1 is mirrored: its support (right) sole is about S/2 ahead and w to the right
    np.testing.assert_allclose(r.anchors[1, :2] - r.anchors[0, :2], [4.5, -config.w], atol=1.0)


@needs_mujoco
def test_bad_gait_falls():
    """The zero-weights gait at 3x speed: the hip sway throws the ZMP ~7 cm out of the foot."""
    fast = bj.Config(t_cycle=0.3, t_dsp=0.15, t_ssp=0.06)
    bad = sim.open_loop_rollout((9.0, 1.25, 3.0, 5.0), fast)
    assert np.max(np.asarray(bad.zmp)[:, 1]) > 5.0
    sc = sim.SimConfig()
    r = sim.playback(bad, fast, steps=4, sim_config=sc)
    assert r.fell and r.fall_reason in ("height", "tilt")
    assert 0.0 < r.fall_time < 1.2
    assert r.time[-1] <= r.fall_time + sc.after_fall + 1e-9, "the run stops after the fall"
    assert r.steps_completed < 4
    assert np.isnan(r.cop_rmse_zmp[-1]), "steps after the fall have no RMSE"


@needs_mujoco
def test_outputs_and_render_fallback(tmp_path, monkeypatch):
    config = bj.Config()
    r = sim.playback(
        sim.open_loop_rollout((9.0, 1.25, 3.0, 2.5), config),
        config,
        steps=1,
        sim_config=sim.SimConfig(hold_time=0.1, fps=10, gif_size=(160, 120)),
    )
    # no usable offscreen GL: "auto" must fall back to the matplotlib stick figure
    monkeypatch.setenv("MUJOCO_GL", "no-such-backend")
    s = sim.save_sim_outputs(r, tmp_path, render="auto")
    assert s["render"].startswith("matplotlib"), s["render"]
    assert s["render_notes"], "the failed GL attempt is recorded"
    on_disk = json.loads((tmp_path / "sim.json").read_text())
    for key in ("fell", "fall_time", "distance", "cop_rmse_zmp", "cop_rmse_ref", "render"):
        assert key in on_disk
    assert len(on_disk["cop_rmse_zmp"]) == 1
    assert (tmp_path / "cop_zmp.png").stat().st_size > 0
    from PIL import Image

    with Image.open(tmp_path / "sim.gif") as im:
        assert im.n_frames >= 9 and im.size == (160, 120)
    assert mujoco.MjModel.from_xml_path(str(tmp_path / "robot.xml")).nu == 10
    # sim.json is a robot file: its Config and SimConfig come back
    from bipedjax.runner.config_file import load_robot

    assert load_robot(tmp_path / "sim.json") == (
        config,
        sim.SimConfig(hold_time=0.1, fps=10, gif_size=(160, 120)),
    )


@needs_mujoco
def test_simulate_cli_and_config_validation(tmp_path):
    with pytest.raises(ValueError, match="shape"):
        sim.simulate_cli(np.zeros(5), out_dir=tmp_path)
    assert not any(tmp_path.iterdir())  # refused before any output
    with pytest.raises(ValueError, match="foot_thickness"):
        sim.SimConfig(foot_thickness=0.0)
    with pytest.raises(ValueError, match="contact_timeconst"):
        sim.SimConfig(timestep=0.01)
    with pytest.raises(ValueError, match="steps"):
        sim.playback(sim.open_loop_rollout((9.0, 1.0, 3.0, 2.0)), bj.Config(), steps=0)


def test_open_loop_rollout_matches_the_numpy_oracle():
    """The constant-gait trajectory (model gait + eq. 5) against tests/oracle.py (float64)."""
    config = bj.Config()
    p = np.array([9.0, 1.25, 3.0, 2.5])
    tr = sim.open_loop_rollout(p, config)
    t = np.asarray(tr.times, np.float64)
    kin = gait_kinematics_numpy(t, np.tile(p, (t.size, 1)), config)
    np.testing.assert_allclose(tr.points, kin["points"], atol=1e-4, err_msg="points (cm)")
    np.testing.assert_allclose(tr.theta, kin["theta"], atol=1e-5, err_msg="theta (rad)")
    z = zmp_numpy(kin["points"], kin["acceleration"], config)
    np.testing.assert_allclose(tr.zmp, z, atol=1e-4, err_msg="ZMP (cm)")
    # the commanded motion's ZMP equals it for a constant gait, away from the one-sided ends
    np.testing.assert_allclose(
        sim.executed_zmp(tr.points, tr.times, config)[2:-2],
        z[2:-2],
        atol=2e-3,
        err_msg="executed ZMP (cm)",
    )
    with pytest.raises(ValueError, match="S, H, h, n"):
        sim.open_loop_rollout((9.0, 1.0, 3.0))


@pytest.mark.slow
def test_import_without_mujoco_and_clear_error():
    """``import bipedjax.sim`` works with MuJoCo hidden; a MuJoCo function says how to install
    it."""
    code = (
        "import sys; sys.modules['mujoco'] = None\n"
        "import numpy as np\n"
        "import bipedjax.sim as sim\n"
        "sim.build_mjcf(); sim.SimConfig(); sim.theta_to_qpos(np.zeros(10))\n"
        "for f in (lambda: sim.simulate(np.zeros(76)), sim.build_model,\n"
        "          lambda: sim.playback(sim.Trajectory(\n"
        "              *(np.zeros((8, 2)),) * 3, np.zeros((8, 10)),\n"
        "              np.zeros((8, 7, 3)), np.linspace(0, 0.9, 8)))):\n"
        "    try:\n"
        "        f()\n"
        "    except ImportError as e:\n"
        "        print('ERR', e)\n"
        "    else:\n"
        "        print('NO ERROR')\n"
    )
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env
    )
    assert proc.returncode == 0, proc.stderr
    errs = [ln for ln in proc.stdout.splitlines() if ln.startswith(("ERR", "NO ERROR"))]
    assert len(errs) == 3 and all(ln.startswith("ERR") for ln in errs), proc.stdout
    for ln in errs:
        assert "MuJoCo is not installed" in ln and ".venv/bin/pip install mujoco" in ln, ln
        assert "bipedjax[sim]" not in ln, ln
