"""bipedjax design: a run of a few seconds writes every file; resume checks what it resumes."""

import inspect
import json

import numpy as np
import pytest

import bipedjax as bj
from bipedjax.study.design import design, initial_weights


def test_initial_weights_start_at_the_gait_and_cut_the_feedback():
    """Feedback weights 0; with the hidden-to-output weights W cut, the output is the
    start gait up to the N(0, 0.2) noise on the output biases' logits."""
    import jax

    c = bj.Config()
    p0 = np.array([9.0, 1.0, 3.0, 2.5])
    w = np.array(initial_weights(jax.random.PRNGKey(0), 5, c, p0))
    assert w.shape == (5, 76) and np.all(w[:, :16] == 0.0) and np.any(w[:, 16:72] != 0.0)
    w[:, 40:72] = 0.0
    lo, hi = np.asarray(c.lo), np.asarray(c.hi)
    frac = (p0 - lo) / (hi - lo)
    for x in w:
        p = np.asarray(bj.rollout(x, c).params)
        np.testing.assert_allclose(p, np.broadcast_to(p[0], p.shape), rtol=1e-6)
        logit = np.log((p[0] - lo) / (hi - p[0]))
        assert np.all(np.abs(logit - np.log(frac / (1 - frac))) < 1.0)


def test_design_writes_every_file_and_resumes_only_itself(tmp_path):
    out = tmp_path / "d"
    c = bj.Config(n_samples=40, trunk_mass=250.0)  # as the command-line test: one compile
    seen = []
    res = design(c, runs=2, budget_s=2.0, starts=2, out_dir=out, simulate=False,
                 progress=seen.append, start=[9.0, 1.0, 3.0, 2.5])
    for name in ("results.json", "walk.json", "walk.md", "best_gait_joints.csv", "fig7_zmp.png",
                 "fig8_joints.png", "fig9_gait.png", "params.png", "checkpoint.npz"):
        assert (out / name).exists(), name
    saved = json.loads((out / "results.json").read_text())
    assert saved["steps_done"] == res["steps_done"] >= 50 and seen and seen[-1]["steps"] == res["steps_done"]
    for r in saved["runs"]:
        w = np.asarray(r["best_weights"], np.float32)
        assert np.all(w[:2 * c.hidden] == 0.0), "the feedback weights stay cut"
        assert r["best_fitness"] == float(bj.fitness(w, c)), "best_fitness is the paper's E"
        # E + P with P >= 0; E comes from two compiled programs (walk and paper objective),
        # whose float32 sums may differ in the last bit when P is 0
        assert r["objective"] >= r["best_fitness"] * (1.0 - 1e-6)
        assert r["walk"]["E"] == r["best_fitness"]
    cards = json.loads((out / "walk.json").read_text())
    assert set(cards) == {"run 1", "run 2"} and saved["best_run"] in (1, 2)
    with pytest.raises(ValueError, match="config.lam"):
        design(c.replace(lam=0.5), runs=2, budget_s=2.0, starts=2, out_dir=out,
               simulate=False, resume=True, start=[9.0, 1.0, 3.0, 2.5])
    # resuming a finished design with its own settings continues from its checkpoint: its
    # budget is spent, so it adds exactly one chunk (a fresh start would do many in 2 s)
    again = design(c, runs=2, budget_s=2.0, starts=2, out_dir=out, simulate=False,
                   resume=True, start=[9.0, 1.0, 3.0, 2.5])
    chunk = inspect.signature(design).parameters["chunk"].default
    assert again["steps_done"] == res["steps_done"] + chunk


@pytest.mark.parametrize("kw, match", [
    (dict(runs=0), "runs=0"), (dict(budget_s=-1.0), "budget_s"), (dict(starts=1.5), "starts"),
    (dict(speed_weight=-1.0), "speed_weight"), (dict(foo=1.0), "foo"),
    (dict(start=[20.0, 1.0, 3.0, 2.5], runs=1, budget_s=1.0), "start="),
])
def test_design_refuses_bad_arguments_before_compute(kw, match):
    with pytest.raises(ValueError, match=match):
        design(bj.Config(), **kw)


def test_design_command_line(tmp_path, capsys):
    """`bipedjax design` with a robot file: a bad field exits 2 naming it, nothing written;
    a short run writes every file."""
    from bipedjax import cli

    bad = tmp_path / "bad.toml"
    bad.write_text("d2 = 6.0\nknee = 3\n")
    out = tmp_path / "o"
    assert cli.main(["design", "--config", str(bad), "--out", str(out), "--budget-s", "1"]) == 2
    assert "knee" in capsys.readouterr().err and not out.exists()
    assert cli.main(["design", "--out", str(out), "--budget-s", "0"]) == 2
    assert "--budget-s" in capsys.readouterr().err and not out.exists()
    good = tmp_path / "robot.toml"
    good.write_text("n_samples = 40\ntrunk_mass = 250.0\n")
    assert cli.main(["design", "--config", str(good), "--out", str(out), "--budget-s", "1",
                     "--runs", "2", "--starts", "2", "--no-sim", "--quiet"]) == 0
    res = json.loads((out / "results.json").read_text())
    assert res["config"]["trunk_mass"] == 250.0 and res["config"]["n_samples"] == 40
    assert (out / "best_gait_joints.csv").exists() and (out / "walk.md").exists()
    assert "paper E best" in capsys.readouterr().out
