"""bipedjax design: a run of a few seconds writes every file; resume checks what it resumes."""

import functools
import json

import numpy as np
import pytest

import bipedjax as bj
from bipedjax import ParamError
from bipedjax.model import closed_loop
from bipedjax.study import trajectory as traj
from bipedjax.study.design import DESIGN_DOUBLE_SUPPORT, DISTIL_CHUNKS, design, initial_weights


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


def test_bspline_basis_equals_scipys():
    from scipy.interpolate import BSpline

    for n, k in ((202, 40), (40, 4), (17, 9)):
        t = np.concatenate([[0.0] * 3, np.linspace(0, 1, k - 2), [1.0] * 3])
        want = BSpline.design_matrix(np.linspace(0, 1, n), t, 3).toarray()
        np.testing.assert_allclose(traj.bspline_basis(n, k), want, atol=1e-12)
    with pytest.raises(ValueError, match="k=3"):
        traj.bspline_basis(10, 3)


@pytest.mark.parametrize("accel", ["fd", "ad"])
def test_the_loop_driven_by_a_networks_own_trajectory_is_that_network(accel):
    """closed_loop(params=p(w)) == closed_loop(w) for feedback-free networks: the trajectory
    phase optimises the same E + P as the network phase."""
    import jax

    c = bj.Config(n_samples=60, accel=accel).replace(
        objective="walk", speed_limit=200.0, speed_weight=0.01, lift_weight=10.0
    )
    w = initial_weights(jax.random.PRNGKey(3), 8, c, [9.0, 1.0, 3.0, 2.5], 2.0)
    direct = np.asarray(closed_loop(w, c)[0])
    given = np.asarray(closed_loop(None, c, params=traj.network_params(w, c))[0])
    assert np.all(np.isfinite(direct)) and np.ptp(direct[:, 0]) > 1.0
    np.testing.assert_allclose(given, direct, rtol=2e-5)


def test_spline_fit_recovers_a_spline_and_distil_fits_the_network_to_it():
    import jax
    import jax.numpy as jnp

    c = bj.Config(n_samples=60)
    basis = jnp.asarray(traj.bspline_basis(c.n_samples, 12), jnp.float32)
    coef = jax.random.uniform(jax.random.PRNGKey(0), (3, 12, 4), minval=0.2, maxval=0.8)
    back = traj.spline_fit(traj.spline_params(coef, basis, c), np.asarray(basis), c)
    np.testing.assert_allclose(back, coef, atol=2e-4)
    w = initial_weights(jax.random.PRNGKey(1), 3, c, [9.0, 1.0, 3.0, 2.5])
    target = traj.spline_units(coef, basis)
    mask = jnp.asarray(np.r_[np.zeros(2 * c.hidden), np.ones(c.dim - 2 * c.hidden)], jnp.float32)

    fitted, _ = traj.distil_steps(
        w, traj.rate_adam().init(w), target, jnp.float32(3e-3), mask, c, 300
    )
    before, after = traj.fit_error(w, target, c), traj.fit_error(fitted, target, c)
    assert np.all(np.asarray(after) < 0.5 * np.asarray(before))
    assert np.all(np.asarray(fitted)[:, : 2 * c.hidden] == 0.0)


def test_design_writes_every_file_and_resumes_only_itself(tmp_path):
    out = tmp_path / "d"
    c = bj.Config(n_samples=40, trunk_mass=250.0)  # as the command-line test: one compile
    seen = []
    res = design(
        c,
        runs=2,
        budget_s=2.0,
        starts=2,
        out_dir=out,
        simulate=False,
        progress=seen.append,
        start=[9.0, 1.0, 3.0, 2.5],
        select=False,
    )
    for name in (
        "results.json",
        "walk.json",
        "walk.md",
        "best_gait_joints.csv",
        "fig7_zmp.png",
        "fig8_joints.png",
        "fig9_gait.png",
        "params.png",
        "checkpoint.npz",
    ):
        assert (out / name).exists(), name
    saved = json.loads((out / "results.json").read_text())
    assert (
        saved["steps_done"] == res["steps_done"] >= 50
        and seen
        and seen[-1]["steps"] == res["steps_done"]
    )
    # design's robot: the config with the double support design gives one that has none
    cd = bj.Config.from_dict(saved["config"])
    assert cd == c.replace(double_support=DESIGN_DOUBLE_SUPPORT) and c.double_support == 0.0
    for r in saved["runs"]:
        w = np.asarray(r["best_weights"], np.float32)
        assert np.all(w[: 2 * c.hidden] == 0.0), "the feedback weights stay cut"
        assert r["best_fitness"] == float(bj.fitness(w, cd)), "best_fitness is the paper's E"
        # E + P with P >= 0; E comes from two compiled programs (walk and paper objective),
        # whose float32 sums may differ in the last bit when P is 0
        assert r["objective"] >= r["best_fitness"] * (1.0 - 1e-6)
        # the card's E is the one-row rollout's, best_fitness the batched program's: with
        # double support their float32 sums may differ in the last bits
        assert r["walk"]["E"] == pytest.approx(r["best_fitness"], rel=1e-6)
        assert r["from_phase"] in ("final", "network")
    cards = json.loads((out / "walk.json").read_text())
    assert set(cards) == {"run 1", "run 2"} and saved["best_run"] in (1, 2)
    assert saved["best_run"] == saved["best_index"] + 1
    again_kw = dict(
        runs=2,
        starts=2,
        out_dir=out,
        simulate=False,
        resume=True,
        start=[9.0, 1.0, 3.0, 2.5],
        select=False,
    )
    with pytest.raises(ValueError, match="config.lam"):
        design(c.replace(lam=0.5), budget_s=2.0, **again_kw)
    # resuming a finished design with its own settings runs nothing and writes nothing: its
    # results.json and joint CSV stay as they were, byte for byte and in their mtimes
    kept = {
        n: ((out / n).read_bytes(), (out / n).stat().st_mtime_ns)
        for n in ("results.json", "best_gait_joints.csv", "checkpoint.npz")
    }
    again = design(c, budget_s=2.0, **again_kw)
    assert again == saved and again["steps_done"] == res["steps_done"]
    assert kept == {n: ((out / n).read_bytes(), (out / n).stat().st_mtime_ns) for n in kept}
    # the budget is not in the fingerprint: a resume may grow it (not below the time spent),
    # and the search goes on from its checkpoint
    with pytest.raises(ParamError, match="budget_s=0.5: must be >= ") as err:
        design(c, budget_s=0.5, **again_kw)
    assert err.value.name == "budget_s"
    assert kept == {n: ((out / n).read_bytes(), (out / n).stat().st_mtime_ns) for n in kept}
    bigger = float(np.ceil(saved["wall_s"])) + 4.0  # the first call's compile took most of it
    more = design(c, budget_s=bigger, **again_kw)
    assert more["budget_s"] == bigger and more["wall_s"] > saved["wall_s"]
    assert more["steps_done"] > saved["steps_done"]
    assert more["phase_log"][: len(saved["phase_log"])] == saved["phase_log"]
    assert more["fingerprint"] == saved["fingerprint"] and "budget_s" not in more["fingerprint"]
    assert json.loads((out / "results.json").read_text())["steps_done"] == more["steps_done"]


def test_every_phase_does_its_part():
    """One chunk of each phase, in order, as design runs them (no clock): the network phase
    lowers E + P, the trajectory phase the E + P of its splines, distil the fit error; the
    feedback weights stay 0 throughout and the network phase's networks are kept."""
    import jax
    import jax.numpy as jnp

    from bipedjax.study import design as d

    c = d.design_config(bj.Config(n_samples=40))
    w = initial_weights(jax.random.PRNGKey(0), 4, c, [9.0, 1.0, 3.0, 2.5])
    basis = jnp.asarray(traj.bspline_basis(c.n_samples, d.KNOTS), jnp.float32)
    mask = jnp.asarray(d._feedback_mask(c))
    zc = jnp.zeros((4, d.KNOTS, 4), jnp.float32)
    s = d._Search(
        w,
        traj.rate_adam().init(w),
        zc,
        traj.rate_adam().init(zc),
        jnp.zeros((c.n_samples, 4, 4), jnp.float32),
        w,
    )
    e0 = np.asarray(bj.objective_terms(w, c))[:, 0]
    s, n = d._advance("network", s, 0.0, basis, mask, c, 50)
    e1 = np.asarray(bj.objective_terms(s.w, c))[:, 0]
    assert n == 50 and np.all(e1 < e0)
    s = d._enter("trajectory", s, basis, c)
    assert np.array_equal(s.kept, s.w)
    networks = s.w
    spline_e = lambda s: np.asarray(
        closed_loop(None, c, params=traj.spline_params(s.coef, basis, c))[0]
    )[:, 0]  # noqa: E731
    t0 = spline_e(s)
    np.testing.assert_allclose(t0, e1, rtol=0.05)  # the spline fit is close to the network
    s, _ = d._advance("trajectory", s, 0.5, basis, mask, c, 50)
    assert np.all(spline_e(s) < t0)
    s = d._enter("distil", s, basis, c)
    f0 = np.asarray(traj.fit_error(s.w, s.target, c))
    s, n = d._advance("distil", s, 0.5, basis, mask, c, 50)
    assert n == 50 * DISTIL_CHUNKS and np.all(np.asarray(traj.fit_error(s.w, s.target, c)) < f0)
    s = d._enter("tune", s, basis, c)

    def tune_loss(w):  # E + P + mu |u - target|^2 at the start of tune (mu = MU)
        terms, (_, _, p_k, _) = closed_loop(w, c, keep=True)
        return float(jnp.sum(terms[:, 0] + d.MU * traj.unit_error(p_k, s.target, c)))

    before, loss0 = s.w, tune_loss(s.w)
    s, n = d._advance("tune", s, 0.0, basis, mask, c, 50)
    assert n == 50 and tune_loss(s.w) < loss0 and not np.array_equal(s.w, before)
    assert np.all(np.isfinite(np.asarray(bj.objective_terms(s.w, c))))
    assert np.all(np.asarray(s.w)[:, : 2 * c.hidden] == 0.0) and not np.array_equal(s.kept, s.w)
    assert np.array_equal(s.kept, networks)  # the network phase's networks, kept throughout


def test_robust_plants_train_the_feedback_and_lower_the_mean_over_plants():
    """plants=None is the nominal step (the same bits as Adam on closed_loop's E + P); with
    plants and the mask off, one chunk from the same starts moves the feedback weights and
    lowers the mean E + P over the plants."""
    import jax
    import jax.numpy as jnp

    from bipedjax.model import robust_fitness, sample_plants
    from bipedjax.study import design as d

    c = d.design_config(bj.Config(n_samples=40, accel="fd"))
    w = initial_weights(jax.random.PRNGKey(1), 4, c, [9.0, 1.0, 3.0, 2.5])
    mask = jnp.asarray(d._feedback_mask(c))
    lr, zero, target = jnp.float32(0.01), jnp.float32(0.0), jnp.zeros((40, 4, 4), jnp.float32)
    nominal, _ = d._steps(w, traj.rate_adam().init(w), lr, zero, target, mask, c, 5)

    @functools.partial(jax.jit, static_argnames="n_steps")
    def old_steps(w, state, lr, mu, target, mask, config, n_steps):  # design's before plants
        def loss(x):
            terms, (_, _, p_k, _) = closed_loop(x, config, keep=True)
            return jnp.sum(terms[:, 0] + mu * traj.unit_error(p_k, target, config))

        return traj.adam_steps(loss, w, state, lr, n_steps, mask)

    by_hand, _ = old_steps(w, traj.rate_adam().init(w), lr, zero, target, mask, c, 5)
    np.testing.assert_array_equal(np.asarray(nominal), np.asarray(by_hand))
    plants = sample_plants(0, 3)
    free = jnp.ones(c.dim, jnp.float32)
    robust, _ = d._steps(w, traj.rate_adam().init(w), lr, zero, target, free, c, 5, plants)
    assert np.all(np.asarray(w)[:, :16] == 0.0) and np.all(np.asarray(robust)[:, :16] != 0.0)
    before, after = robust_fitness(w, c, plants), robust_fitness(robust, c, plants)
    assert np.all(np.asarray(after) < np.asarray(before))


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(runs=0), "runs=0"),
        (dict(budget_s=-1.0), "budget_s"),
        (dict(starts=1.5), "starts"),
        (dict(speed_weight=-1.0), "speed_weight"),
        (dict(foo=1.0), "foo"),
        (dict(start=[20.0, 1.0, 3.0, 2.5], runs=1, budget_s=1.0), "start="),
        (dict(phases=(0.5, 0.4, 0.6, 1.0)), "phases="),
        (dict(phases=(0.1, 0.2, 1.0)), "phases="),
        (dict(phases=(0.1, 0.2, 0.3, 0.9)), "phases="),
        (dict(plants=-1), "plants="),
        (dict(plants=2.0), "plants="),
    ],
)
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
    assert (
        cli.main(
            [
                "design",
                "--config",
                str(good),
                "--out",
                str(out),
                "--budget-s",
                "1",
                "--runs",
                "2",
                "--starts",
                "2",
                "--no-sim",
                "--no-select",
                "--quiet",
            ]
        )
        == 0
    )
    res = json.loads((out / "results.json").read_text())
    assert res["config"]["trunk_mass"] == 250.0 and res["config"]["n_samples"] == 40
    assert (out / "best_gait_joints.csv").exists() and (out / "walk.md").exists()
    assert "paper E best" in capsys.readouterr().out


def test_a_grown_budget_reopens_a_stage_only_while_no_later_one_has_begun():
    from bipedjax.study.design import SELECT_FRACTION, _reopen

    done_phys = {"done": True, "rounds": 5}
    # the search ended, nothing later began, time is left in the search's share: it reopens
    assert _reopen(100.0, 20.0, True, None, {}, 50.0) == (False, None)
    # ... but not once the time spent is past the new share
    assert _reopen(100.0, 60.0, True, None, {}, 50.0) == (True, None)
    # the physics search began: the search stays ended; physics reopens below its share
    searched, phys = _reopen(100.0, 60.0, True, done_phys, {}, 50.0)
    assert searched and phys == {"done": False, "rounds": 5} and done_phys["done"]
    late = 100.0 * (1.0 - SELECT_FRACTION) + 1.0
    assert _reopen(100.0, late, True, done_phys, {}, 50.0) == (True, done_phys)
    # a candidate was walked: nothing before the select stage reopens
    walked = {"0:1": {"success": 1}}
    assert _reopen(100.0, 10.0, True, None, walked, 50.0) == (True, None)
    assert _reopen(100.0, 10.0, True, done_phys, walked, 50.0) == (True, done_phys)
    # a search still running is left running
    assert _reopen(100.0, 10.0, False, None, {}, 50.0) == (False, None)
