"""The network online on the simulated robot (bipedjax.sim.closed_loop): zero feedback weights
give the open loop's servo targets bit for bit, a network with feedback sees the measured CoP
(its p(k) is the NARX of the CoP measured ``delay`` samples before), the measured CoP's frame
on a synthetic sensor row, bad input."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import bipedjax as bj
from bipedjax.sim import battery as bt

mujoco = pytest.importorskip("mujoco")

from bipedjax.sim import batch, closed_loop as cl  # noqa: E402
from bipedjax.sim.mjcf import SimConfig, build_model, sensor_slices  # noqa: E402

CFG = bj.Config()
SC = SimConfig(settle_time=0.1, hold_time=0.05)


def _weights(feedback: float) -> np.ndarray:
    """A small random network (it walks 2 steps) with its feedback rows of V scaled."""
    g = np.random.default_rng(0)
    q = CFG.hidden
    w = np.zeros(CFG.dim, np.float32)
    w[: 4 * q] = 0.2 * g.standard_normal(4 * q)
    w[5 * q : 9 * q] = 0.5 * g.standard_normal(4 * q)  # W: p(k) depends on the hidden layer
    w[: 2 * q] *= feedback
    return w


@pytest.mark.parametrize("speed", [None, 1.0])
def test_zero_feedback_is_the_open_loop(speed):
    """Zero feedback weights: every servo target of the closed loop equals the open loop's to
    the last bit (mirrored steps, a push, a servo delay); the states agree to the solver's
    tolerance (the rollout's warm start restarts at each segment, and the closed loop has a
    segment per control sample)."""
    w = _weights(0.0)
    assert not cl.has_feedback(w, CFG)
    eps = [
        bt.Episode(steps=2),
        bt.Episode("push", 2, push_direction="left", push_size=10.0, push_step=1, push_phase=0.25),
        bt.Episode("delay", 2, delay_samples=2),
    ]
    sc = SC if speed is None else dataclasses.replace(SC, servo_speed=speed)  # 1 rad/s: limited
    traj = cl.open_loop_trajectory(w, CFG, len(eps))
    # the model's own angles: the same p(k), another XLA program (float32 rounding)
    np.testing.assert_allclose(traj.theta, bj.rollout(w, CFG).theta, atol=2e-6)
    op = batch.run_episodes(traj, CFG, eps, sc, nthread=1, record=True)
    cs = cl.run_closed_loop(w, CFG, eps, sc, nthread=1, record=True)
    if speed is not None:  # the rate limiter did act, in both (same path)
        fast = np.abs(np.diff(traj.theta, axis=0)).max() / CFG.dt
        assert fast > speed
        t = cs[0]["time"]
        inside = cs[0]["control"][(t >= 0) & (t < CFG.t_cycle)]  # no step boundary
        lim = np.abs(np.diff(inside, axis=0)).max() / SC.timestep
        assert lim <= speed * (1 + 1e-4)  # float32 sample times vs the physics grid
    for o, c in zip(op, cs):
        assert o["control"].shape == c["control"].shape
        assert np.array_equal(o["control"], c["control"]), "servo targets, bit for bit"
        np.testing.assert_array_equal(o["time"], c["time"])
        # FULLPHYSICS: time, qpos (trunk position m, quaternion, 10 joints rad), ...; the
        # contact solver's warm start, restarted every segment, leaves ~1e-3 rad at the feet
        np.testing.assert_allclose(c["state"][:, 1:4], o["state"][:, 1:4], atol=2e-5)
        np.testing.assert_allclose(c["state"][:, 8:18], o["state"][:, 8:18], atol=3e-3)
        assert c["fell"] == o["fell"]
        assert c["distance_cm"] == pytest.approx(o["distance_cm"], abs=1e-3)


def test_feedback_sees_the_measured_cop():
    """With feedback weights the targets differ from the open loop's, and each p(k) is the
    NARX of the filtered CoP measured ``delay`` control samples before (x_ref(0) before the
    start): the regressor's indexing, step boundary included."""
    w = _weights(1.0)
    assert cl.has_feedback(w, CFG)
    delay = 2
    out = cl.run_closed_loop(
        w, CFG, [bt.Episode(steps=2)], SC, nthread=1, record=True, delay=delay
    )[0]
    op = batch.run_episodes(
        bj.rollout(w, CFG), CFG, [bt.Episode(steps=2)], SC, nthread=1, record=True
    )[0]
    n = CFG.n_samples
    m = min(len(out["control"]), len(op["control"]))
    assert np.abs(out["control"][:m] - op["control"][:m]).max() > 1e-3
    cop = out["cop"]  # (2 (N - 1) + 1, 2)
    assert cop.shape == (2 * (n - 1) + 1, 2) and not out["fell"], out["why"]
    assert np.all(np.isfinite(cop))
    ref = np.asarray(bj.zmp_reference(CFG))
    for s, k in ((0, 0), (0, 1), (0, 2), (0, 50), (0, n - 1), (1, 0), (1, 1), (1, 130)):
        m = s * (n - 1) + k - delay
        zx, zy = (ref[0, 0], ref[0, 1]) if m < 0 else cop[m]
        p, _ = cl.network_gait(w, np.array([zx]), np.array([zy]), k, CFG)
        np.testing.assert_allclose(out["params"][s, k], p[0], rtol=1e-6, err_msg=f"{s}, {k}")
    # the support sole's frame: the standing robot's CoP lies between the feet (y < 0 of the
    # left sole, about -w/2), in both mirrored steps the CoP is on the sole's side
    assert -CFG.w < cop[0, 1] < 0


def test_gait_params_replays_the_networks_outputs():
    """A schedule equal to the network's own outputs (recorded with feedback) plays the same
    servo targets (to float32 rounding: the network's p and theta are one XLA program); a
    schedule that differs from the second sample on changes
    them from that sample's interval on, never before; a wrong shape is refused by name."""
    w = _weights(1.0)
    eps = [
        bt.Episode(steps=2),
        bt.Episode("push", 2, push_direction="back", push_size=10.0, push_step=1),
    ]
    net = cl.run_closed_loop(w, CFG, eps, SC, nthread=1, record=True)
    sched = np.stack([m["params"] for m in net])  # (B, steps, N, 4)
    again = cl.run_closed_loop(w, CFG, eps, SC, nthread=1, record=True, gait_params=sched)
    for a, b in zip(net, again):
        assert a["control"].shape == b["control"].shape
        np.testing.assert_allclose(b["control"], a["control"], rtol=0, atol=2e-6)
        assert a["fell"] == b["fell"]
        assert b["distance_cm"] == pytest.approx(a["distance_cm"], abs=1e-3)
    moved = sched.copy()
    moved[:, 1, 1:, 0] += 1.0  # S + 1 cm in step 1 from its second sample on
    other = cl.run_closed_loop(w, CFG, eps, SC, nthread=1, record=True, gait_params=moved)
    for i, (a, b) in enumerate(zip(again, other)):
        t = a["time"]
        n = min(len(a["control"]), len(b["control"]))
        diff = np.abs(a["control"][:n] - b["control"][:n]).max(1) > 0
        assert diff.any()
        assert t[:n][diff].min() >= CFG.t_cycle - 1e-9  # only from step 1 on
        np.testing.assert_array_equal(b["params"][1, 1:, 0], moved[i, 1, 1:, 0])
    with pytest.raises(ValueError, match="gait_params"):
        cl.run_closed_loop(w, CFG, eps, SC, gait_params=sched[:, :1])


def test_a_law_with_state_gets_what_the_network_gets():
    """``law``: a law that computes the network's own p(k) from the CoP it is given walks the
    network's closed loop (so it is handed the regressor the network gets: the filtered CoP
    ``delay`` samples before, each sample once, in time order, only the rows still walking); a
    law that ignores the CoP and plays a schedule walks ``gait_params``' walk; both at once are
    refused."""
    w = _weights(1.0)
    eps = [
        bt.Episode(steps=2),
        bt.Episode("push", 2, push_direction="back", push_size=10.0, push_step=1),
    ]
    net = cl.run_closed_loop(w, CFG, eps, SC, nthread=1, record=True)
    calls = []

    def narx_law(rows, s, k, cop):
        calls.append((s, k, tuple(rows)))
        zx, zy = np.full(len(eps), np.nan), np.full(len(eps), np.nan)
        zx[rows], zy[rows] = cop[:, 0], cop[:, 1]
        p, _ = cl.network_gait(w, np.nan_to_num(zx), np.nan_to_num(zy), k, CFG)
        return p[rows]

    again = cl.run_closed_loop(w, CFG, eps, SC, nthread=1, record=True, law=narx_law)
    n = CFG.n_samples
    assert [c[:2] for c in calls] == [(0, k) for k in range(1, n)] + [(1, k) for k in range(n)]
    for a, b in zip(net, again):
        assert a["control"].shape == b["control"].shape
        # the law's p goes through another XLA program of the gait (float32 rounding, ~1e-7
        # rad), which the contacts of two steps amplify; a regressor one sample late: ~2e-2
        np.testing.assert_allclose(b["control"], a["control"], rtol=0, atol=5e-5)
        # and p with the CoP (a touchdown amplifies most); one sample late: ~0.5 cm
        np.testing.assert_allclose(b["params"], a["params"], rtol=0, atol=1e-3)
        assert a["fell"] == b["fell"]
    sched = np.stack([m["params"] for m in net])
    played = cl.run_closed_loop(
        w, CFG, eps, SC, nthread=1, record=True, law=lambda rows, s, k, cop: sched[rows, s, k]
    )
    given = cl.run_closed_loop(w, CFG, eps, SC, nthread=1, record=True, gait_params=sched)
    for a, b in zip(given, played):
        np.testing.assert_array_equal(b["control"], a["control"])
    with pytest.raises(ValueError, match="gait_params and law"):
        cl.run_closed_loop(w, CFG, eps, SC, gait_params=sched, law=narx_law)
    with pytest.raises(ValueError, match=r"law.*shape \(2, 3\).*allowed a finite array"):
        cl.run_closed_loop(w, CFG, eps, SC, law=lambda rows, s, k, cop: np.zeros((len(rows), 3)))


def test_measured_cop_in_the_support_frame():
    """A synthetic sensor row: sole yawed 90 deg at (1, 2) cm, both feet loaded; the CoP in
    its frame by hand, and mirrored (y -> -y) for an odd step (right support)."""
    base = build_model(CFG, SC, sensors=True)
    lay = batch._Layout(base, SC)
    s = sensor_slices()
    row = np.zeros(base.nsensordata)
    yaw = math.pi / 2
    for side, f, p in (("left", 30.0, (0.02, 0.03, 0.0)), ("right", 10.0, (0.06, 0.03, 0.0))):
        row[s[f"{side}_found"]] = 1
        row[s[f"{side}_force"]] = (0.0, 0.0, f)
        row[s[f"{side}_cop"]] = p
        row[s[f"{side}_sole_pos"]] = (0.01, 0.02, 0.0)
        row[s[f"{side}_sole_quat"]] = (math.cos(yaw / 2), 0, 0, math.sin(yaw / 2))
    cop, ok = cl.measured_cop(row[None], lay, 0)
    world = (0.75 * 2 + 0.25 * 6, 3.0)  # cm: force-weighted
    d = (world[0] - 1.0, world[1] - 2.0)
    np.testing.assert_allclose(cop[0], (d[1], -d[0]), atol=1e-9)  # x' = y, y' = -x (yaw 90)
    cop1, _ = cl.measured_cop(row[None], lay, 1)
    np.testing.assert_allclose(cop1[0], (d[1], d[0]), atol=1e-9)
    row[s["left_found"]] = row[s["right_found"]] = 0
    cop, ok = cl.measured_cop(row[None], lay, 0)
    assert not ok[0] and np.isnan(cop[0]).all()


@pytest.mark.parametrize(
    "kw, msg", [({"tau": -0.1}, "tau="), ({"delay": 0}, "delay="), ({"delay": 1.5}, "delay=")]
)
def test_bad_input(kw, msg):
    with pytest.raises(ValueError, match=msg):
        cl.run_closed_loop(_weights(0.0), CFG, [bt.Episode(steps=1)], SC, **kw)


def test_robustness_modes():
    """``robustness``: a network with feedback gets its closed-loop column beside the open
    (default "both"); zero feedback weights run open only, whatever the mode; a bad mode is
    refused by name."""
    from bipedjax.study import robustness as rb

    bat = bt.Battery("t", 0, (bt.Episode(steps=1),))
    w = _weights(1.0)
    r = rb.robustness(
        ("gait", bj.rollout(w, CFG)), CFG, bat, sim_config=SC, baselines=False, weights=w, nthread=1
    )
    assert {k: v["mode"] for k, v in r["gaits"].items()} == {
        "gait": "open",
        "gait (closed loop)": "closed",
    }
    assert "gait (closed loop)" in rb.robustness_markdown(r)
    w0 = _weights(0.0)
    r = rb.robustness(
        ("gait", bj.rollout(w0, CFG)),
        CFG,
        bat,
        sim_config=SC,
        baselines=False,
        weights=w0,
        nthread=1,
        mode="both",
    )
    assert {k: v["mode"] for k, v in r["gaits"].items()} == {"gait": "open"}
    with pytest.raises(ValueError, match="mode="):
        rb.robustness(("gait", bj.rollout(w0, CFG)), CFG, bat, baselines=False, mode="half")


def test_simulate_cli_closed_mode(tmp_path):
    """``bipedjax simulate --mode closed`` writes sim_closed.json: the closed loop's measures
    and the measured CoP at every control sample; a trajectory gait is refused online."""
    import json

    from bipedjax import cli, sim

    wfile = tmp_path / "w.npy"
    np.save(wfile, _weights(1.0))
    out = tmp_path / "sim"
    try:
        rc = cli.main(
            ["simulate", str(wfile), "--steps", "1", "--mode", "closed", "--out", str(out)]
        )
    except SystemExit as e:
        rc = int(e.code or 0)
    assert rc == 0
    d = json.loads((out / "sim_closed.json").read_text())
    assert d["mode"] == "closed" and d["fell"] is False and d["steps_completed"] == 1
    assert len(d["measured_cop_cm"]) == CFG.n_samples and len(d["params"]) == 1
    assert not (out / "sim.json").exists()
    traj = sim.open_loop_rollout((9.0, 1.25, 3.0, 2.5), CFG)
    with pytest.raises(ValueError, match="mode="):
        sim.simulate_cli(traj, 1, str(tmp_path / "x"), CFG, mode="closed")
