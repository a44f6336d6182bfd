"""One robot everywhere: every geometry field of a robot file reaches (a) the model, (b) the
figures and (c) the MuJoCo model; the robot file's [sim] table reaches the physics.

For each field a robot file (TOML) changes, each place is probed for the quantity the field
sets and compared with what it must be, computed apart (tests/oracle.py for the model's
points and ZMP, by hand for the foot's margins); the field must also move that quantity away
from the default robot's, so a place that ignored the field fails.
"""

import numpy as np
import pytest

import bipedjax as bj
from bipedjax import plots, sim
from bipedjax.runner.config_file import load_robot
from bipedjax.study import walk
from bipedjax.model import sample_times
from bipedjax.study.analysis import constant_gait_weights
from oracle import gait_kinematics_numpy, rollout_numpy

CM = 0.01
P = np.array([9.9, 1.0, 3.0, 2.5])  # a constant gait, strictly inside the default bounds
#: field -> its value in the changed robot file (every one a valid robot; a short foot, so
#: that its length, not only its width, sets some margins of the gait P)
CHANGES = {
    "d0": 10.5,
    "d1": 4.5,
    "d2": 6.6,
    "d3": 6.5,
    "d4": 4.8,
    "w": 7.0,
    "link_mass": 55.0,
    "trunk_mass": 260.0,
    "g": 900.0,
    "foot_length": 5.5,
    "foot_width": 5.5,
}
#: place -> field -> the quantity of that place the field sets (the keys of the probes)
SETS = {
    "model": {
        "d0": "trunk_above_hips",
        "d1": "ankle_height",
        "d2": "shank",
        "d3": "thigh",
        "d4": "trunk_above_hips",
        "w": "hip_spacing",
        "link_mass": "zmp",
        "trunk_mass": "zmp",
        "g": "zmp",
        "foot_length": "margin",
        "foot_width": "margin",
    },
    "figures": {
        "d0": "trunk",
        "d1": "ankle_above_sole",
        "d2": "shank",
        "d3": "thigh",
        "d4": "waist_above_hips",
        "w": "hip_spacing",
        "link_mass": "zmp_line",
        "trunk_mass": "zmp_line",
        "g": "zmp_line",
        "foot_length": "sole_x",
        "foot_width": "sole_y",
    },
    "mujoco": {f: f for f in CHANGES},
}


def _robot(tmp_path, **fields):
    """The (Config, SimConfig) of a robot file with these fields."""
    path = tmp_path / "robot.toml"
    path.write_text("".join(f"{k} = {v!r}\n" for k, v in fields.items()))
    return load_robot(path)


def _margin(z, L, W):
    """Signed distance of (N, 2) points to the L x W rectangle's edge (negative outside)."""
    dx, dy = np.abs(z[:, 0]) - L / 2, np.abs(z[:, 1]) - W / 2
    inside = (dx <= 0) & (dy <= 0)
    return np.where(inside, np.minimum(-dx, -dy), -np.hypot(np.maximum(dx, 0), np.maximum(dy, 0)))


def _model(c):
    """What the model computes: mass points, ZMP, the walk card's margins."""
    w = constant_gait_weights(P, c)
    roll = bj.rollout(w, c)
    pts = np.asarray(roll.points, np.float64)
    card = walk.walk_card(w, c, simulate=False, roll=roll)
    k = 60  # a sample in single support
    return {
        "ankle_height": pts[k, 0, 2],
        "shank": np.linalg.norm(pts[k, 1] - pts[k, 0]),
        "thigh": np.linalg.norm(pts[k, 2] - pts[k, 1]),
        "trunk_above_hips": pts[k, 6, 2] - pts[k, 2, 2],
        "hip_spacing": pts[k, 2, 1] - pts[k, 5, 1],
        "zmp": np.asarray(roll.zmp, np.float64),
        "margin": np.asarray(card["samples"]["margin_cm"]),
    }


def _model_expected(c):
    kin = gait_kinematics_numpy(np.asarray(sample_times(c), np.float64)[60], P, c)
    pts = kin["points"]
    zmp = rollout_numpy(constant_gait_weights(P, c).astype(np.float64), c)["zmp"]
    return {
        "ankle_height": c.d1,
        "shank": c.d2,
        "thigh": c.d3,
        "trunk_above_hips": pts[6, 2] - pts[2, 2],
        "hip_spacing": c.w,
        "zmp": zmp,
        "margin": _margin(zmp, c.foot_length, c.foot_width),
    }


def _figures(c):
    """What fig7 (plot_zmp) and fig9 (plot_gait, the first snapshot) draw."""
    roll = bj.rollout(constant_gait_weights(P, c), c)
    fig7 = plots.plot_zmp(roll, c)
    ax = fig7.axes[0]
    support = next(r for r in ax.patches if r.get_label() == "support foot")
    swing = [r for r in ax.patches if r.get_label().startswith("swing foot")]
    real = next(ln for ln in ax.lines if ln.get_label() == "real ZMP")
    fig9 = plots.plot_gait(roll, c, snapshots=1)
    side, front = fig9.axes[0].lines[1:], fig9.axes[1].lines[1:]  # after the ground line
    # per frame and view: 4 segments (support leg sole-ankle-knee-hip, swing leg, hips,
    # trunk mid-waist-top), 2 joint markers, 2 feet, the trunk mass
    leg = np.stack([side[0].get_xdata(), front[0].get_xdata(), side[0].get_ydata()], -1)
    trunk = np.asarray(side[3].get_ydata())
    hips = np.asarray(front[2].get_xdata())
    foot_x, foot_y = np.asarray(side[6].get_xdata()), np.asarray(front[6].get_xdata())
    return {
        "sole_x": (support.get_width(), np.ptp(foot_x), *[r.get_width() for r in swing]),
        "sole_y": (support.get_height(), np.ptp(foot_y), *[r.get_height() for r in swing]),
        "swing_foot_y": [r.get_y() + 0.5 * r.get_height() for r in swing],
        "ankle_above_sole": leg[1, 2] - leg[0, 2],
        "shank": np.linalg.norm(leg[2] - leg[1]),
        "thigh": np.linalg.norm(leg[3] - leg[2]),
        "waist_above_hips": trunk[1] - trunk[0],
        "trunk": trunk[2] - trunk[1],
        "hip_spacing": hips[0] - hips[1],
        "zmp_line": np.stack([real.get_xdata(), real.get_ydata()], -1),
    }


def _figures_expected(c):
    zmp = rollout_numpy(constant_gait_weights(P, c).astype(np.float64), c)["zmp"]
    return {
        "sole_x": (c.foot_length,) * 4,
        "sole_y": (c.foot_width,) * 4,
        "swing_foot_y": [-c.w, -c.w],
        "ankle_above_sole": c.d1,
        "shank": c.d2,
        "thigh": c.d3,
        "waist_above_hips": c.d4,
        "trunk": c.d0,
        "hip_spacing": c.w,
        "zmp_line": zmp,
    }


def _mujoco(c, s):
    """What the compiled MuJoCo model holds, back in cm and g."""
    m = sim.build_model(c, s)
    links = [
        m.body(f"{side}_{b}").mass[0] * 1e3
        for side in sim.SIDES
        for b in ("hip_roll_link", "thigh", "shank", "ankle_link", "foot")
    ]
    feet = [m.geom(f"{side}_foot").size for side in sim.SIDES]
    return {
        "d0": 2 * m.body("trunk").ipos[2] / CM,
        "d1": -m.site("left_sole").pos[2] / CM,
        "d2": -m.body("left_ankle_link").pos[2] / CM,
        "d3": -m.body("left_shank").pos[2] / CM,
        "d4": -m.body("left_hip_roll_link").pos[2] / CM,
        "w": (m.body("left_hip_roll_link").pos[1] - m.body("right_hip_roll_link").pos[1]) / CM,
        "link_mass": links,
        "trunk_mass": m.body("trunk").mass[0] * 1e3,
        "g": -m.opt.gravity[2] / CM,
        "foot_length": [2 * f[0] / CM for f in feet],
        "foot_width": [2 * f[1] / CM for f in feet],
        "foot_thickness": [2 * f[2] / CM for f in feet],
        "kp": m.actuator_gainprm[:, 0],
        "friction": m.geom("left_foot").friction[0],
    }


def _mujoco_expected(c, s):
    return {
        "d0": c.d0,
        "d1": c.d1,
        "d2": c.d2,
        "d3": c.d3,
        "d4": c.d4,
        "w": c.w,
        "link_mass": [c.link_mass] * 10,
        "trunk_mass": c.trunk_mass,
        "g": c.g,
        "foot_length": [c.foot_length] * 2,
        "foot_width": [c.foot_width] * 2,
        "foot_thickness": [s.foot_thickness] * 2,
        "kp": np.full(10, s.kp),
        "friction": s.friction,
    }


def _places(c, s):
    return {
        "model": (_model(c), _model_expected(c)),
        "figures": (_figures(c), _figures_expected(c)),
        "mujoco": (_mujoco(c, s), _mujoco_expected(c, s)),
    }


@pytest.fixture(scope="module")
def default_places(tmp_path_factory):
    return _places(*_robot(tmp_path_factory.mktemp("default")))


def _check(got, want, what):
    for key, value in want.items():
        np.testing.assert_allclose(
            np.asarray(got[key], np.float64),
            np.asarray(value, np.float64),
            rtol=1e-5,
            atol=2e-3,
            err_msg=f"{what}: {key}",
        )


@pytest.mark.parametrize("field", list(CHANGES))
def test_each_robot_field_reaches_the_model_the_figures_and_mujoco(field, tmp_path, default_places):
    config, sim_config = _robot(tmp_path, **{field: CHANGES[field]})
    assert getattr(config, field) == CHANGES[field] != getattr(bj.Config(), field)
    for place, (got, want) in _places(config, sim_config).items():
        _check(got, want, f"{field} = {CHANGES[field]} in the {place}")
        key = SETS[place][field]
        before = np.asarray(default_places[place][1][key], np.float64)
        after = np.asarray(want[key], np.float64)
        assert before.shape == after.shape and np.max(np.abs(after - before)) > 1e-2, (
            f"{field} does not move the {place}'s {key}: the check could not fail"
        )


def test_default_robot_places_agree(default_places):
    for place, (got, want) in default_places.items():
        _check(got, want, f"default robot, {place}")


def test_issue_foot_the_card_and_fig7_see_the_same_foot(tmp_path):
    """The issue's robot (a 9 x 5.5 cm foot): the card's worst margin is the drawn ZMP's
    distance to the drawn support sole."""
    c, _ = _robot(tmp_path, foot_length=9.0, foot_width=5.5)
    w = constant_gait_weights(P, c)
    roll = bj.rollout(w, c)
    card = walk.walk_card(w, c, simulate=False, roll=roll)
    ax = plots.plot_zmp(roll, c).axes[0]
    rect = next(r for r in ax.patches if r.get_label() == "support foot")
    real = next(ln for ln in ax.lines if ln.get_label() == "real ZMP")
    drawn = _margin(
        np.stack([real.get_xdata(), real.get_ydata()], -1), rect.get_width(), rect.get_height()
    )
    assert card["foot_cm"] == [9.0, 5.5]
    assert card["min_margin_cm"] == pytest.approx(float(drawn.min()), abs=1e-4)
    assert card["min_margin_cm"] < walk.walk_card(w, bj.Config(), simulate=False)["min_margin_cm"]


def test_sim_table_reaches_mujoco_and_is_checked(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text("foot_width = 5.5\n[sim]\nkp = 30.0\nfriction = 0.8\nfoot_thickness = 1.5\n")
    c, s = load_robot(path)
    assert (c.foot_width, s.kp, s.friction, s.foot_thickness) == (5.5, 30.0, 0.8, 1.5)
    _check(_mujoco(c, s), _mujoco_expected(c, s), "the [sim] table")
    assert _mujoco(c, s)["kp"][0] != _mujoco(c, sim.SimConfig())["kp"][0]
    bad = {
        "[sim]\nkpp = 3\n": r"\[sim\] SimConfig: unknown field 'kpp'; did you mean 'kp'\?",
        "[sim]\nfoot_length = 9\n": r"\[sim\] SimConfig.foot_length: not a physics setting; "
        r"the robot's foot_length is Config.foot_length",
        "[sim]\nkp = -1\n": r"\[sim\] SimConfig.kp=-1: allowed a finite number > 0",
        "[sim]\nkv = true\n": r"\[sim\] SimConfig.kv=True: allowed",
        "[sim]\ngif_size = [100]\n": r"\[sim\] SimConfig.gif_size=\[100\]",
        "sim = 3\n": r"\[sim\] must be a table",
        "foot_lenght = 9\n": r"unknown field 'foot_lenght'; did you mean 'foot_length'\?",
        "kp = 30\n": r"unknown field 'kp' \(a physics setting: put it in the \[sim\] table\)",
    }
    for text, match in bad.items():
        path.write_text(text)
        with pytest.raises(ValueError, match=r"robot.toml: " + match):
            load_robot(path)


def test_sim_config_has_no_foot_of_its_own():
    assert not hasattr(sim.SimConfig(), "foot_length")
    with pytest.raises(TypeError):
        sim.SimConfig(foot_length=9.0)
    with pytest.raises(ValueError, match="SimConfig.foot_width: not a physics setting"):
        sim.SimConfig.from_dict({**sim.SimConfig().to_dict(), "foot_width": 6.0})
    assert sim.SimConfig.from_dict(sim.SimConfig(kp=7.0).to_dict()) == sim.SimConfig(kp=7.0)


def test_the_paper_robot_file_is_the_defaults():
    import pathlib

    path = pathlib.Path(__file__).parents[1] / "examples" / "paper_robot.toml"
    assert load_robot(path) == (bj.Config(), sim.SimConfig())
