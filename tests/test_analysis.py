"""Tests of bipedjax.study.analysis: the rank test against scipy, the loop gain, the
constant-gait baseline."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

import bipedjax as bj
from bipedjax.runner.training import summarize
from bipedjax.study import analysis as an
from oracle import gait_kinematics_numpy, narx_numpy, zmp_numpy

from conftest import stable_weights


# ----------------------------------------------------------------------------- Mann-Whitney U
def _samples():
    rng = np.random.default_rng(0)
    yield rng.normal(size=5), rng.normal(0.7, size=7)  # small, no ties: auto -> exact
    yield rng.normal(size=10), rng.normal(0.5, size=10)  # the study's size
    yield rng.normal(size=3), rng.normal(size=15)
    yield rng.integers(0, 4, 9).astype(float), rng.integers(1, 5, 11).astype(float)  # ties
    yield (
        np.r_[rng.normal(size=6), np.inf, np.inf],
        np.r_[rng.normal(1, size=9), np.inf],
    )  # +inf ties
    yield np.array([1.0, 2.0]), np.array([3.0])


@pytest.mark.parametrize("pair", list(_samples()), ids=lambda p: f"{p[0].size}x{p[1].size}")
@pytest.mark.parametrize("alternative", ["two-sided", "less", "greater"])
@pytest.mark.parametrize("method", ["auto", "exact", "asymptotic"])
def test_mann_whitney_matches_scipy(pair, alternative, method):
    x, y = pair
    ours = an.mann_whitney_u(x, y, alternative=alternative, method=method)
    ref = stats.mannwhitneyu(x, y, alternative=alternative, method=method)
    np.testing.assert_allclose(ours.statistic, ref.statistic, rtol=0, atol=1e-12, err_msg="U1")
    np.testing.assert_allclose(ours.pvalue, ref.pvalue, rtol=1e-10, atol=1e-15, err_msg="p-value")


def test_mann_whitney_no_continuity_and_auto_choice():
    rng = np.random.default_rng(3)
    x, y = rng.normal(size=12), rng.normal(0.3, size=14)
    ours = an.mann_whitney_u(x, y, method="asymptotic", use_continuity=False)
    ref = stats.mannwhitneyu(x, y, method="asymptotic", use_continuity=False)
    np.testing.assert_allclose(ours.pvalue, ref.pvalue, rtol=1e-10, err_msg="p-value")
    assert an.mann_whitney_u(x[:5], y, method="auto").method == "exact"
    assert an.mann_whitney_u(x, y, method="auto").method == "asymptotic"


def test_mann_whitney_paper_table3():
    """Paper Table 3 (10 runs each): EDE's E below DE's is significant at 1 % (one-sided)."""
    de = [544.568, 353.814, 436.233, 343.809, 368.244, 406.201, 680.712, 361.987, 540.523, 379.065]
    ede = [332.307, 353.814, 332.134, 334.724, 332.480, 342.878, 333.311, 332.442, 336.210, 390.073]
    r = an.mann_whitney_u(ede, de, alternative="less")
    assert r.pvalue < 0.01
    np.testing.assert_allclose(
        r.pvalue,
        stats.mannwhitneyu(ede, de, alternative="less").pvalue,
        rtol=1e-10,
        err_msg="p-value",
    )


def test_mann_whitney_refuses_nan():
    with pytest.raises(ValueError, match="NaN"):
        an.mann_whitney_u([1.0, np.nan], [2.0])
    with pytest.raises(ValueError, match="alternative"):
        an.mann_whitney_u([1.0], [2.0], alternative="bigger")


def test_summary_uses_sample_variance():
    s = summarize([1.0, 2.0, 3.0, 4.0])
    assert (s["best"], s["worst"], s["mean"]) == (1.0, 4.0, 2.5)
    np.testing.assert_allclose(s["variance"], np.var([1, 2, 3, 4], ddof=1), err_msg="variance")
    assert summarize([1.0, np.inf])["mean"] == np.inf


# ----------------------------------------------------------------------------- loop gain
@pytest.mark.parametrize("accel", ["fd", "ad"])
def test_gain_is_zero_without_feedback_weights(accel):
    w = np.random.default_rng(1).uniform(-5, 5, (2, 76)).astype(np.float32)
    w[:, :16] = 0.0  # V rows 0 and 1: the fed-back real ZMP
    g = an.closed_loop_gain(w, bj.Config(accel=accel))
    assert g.jacobians.shape == (2, bj.Config().n_samples - 1, 2, 2)
    assert np.all(g.jacobians == 0.0), "jacobians"
    assert np.all(g.max_radius == 0.0) and np.all(g.max_norm == 0.0), "max_radius / max_norm"
    assert np.all(g.above_one == 0) and np.all(g.log10_amplification == -np.inf), "amplification"
    assert np.all(g.log10_max_growth == -np.inf), "max growth"


def _numpy_step(z_prev, k, w, ref, times, config):
    """zmp(k) from zmp(k-1) in the NumPy model ("ad"), float64."""
    phi = np.concatenate([z_prev, ref[k]])[None]
    p = narx_numpy(phi, w[None], config)
    kin = gait_kinematics_numpy(times[k], p, config)
    return zmp_numpy(kin["points"], kin["acceleration"], config)[0]


def test_gain_matches_finite_differences_ad():
    """Autodiff J_k (float32) against central differences of the NumPy model (float64)."""
    cfg = bj.Config(accel="ad")
    rng = np.random.default_rng(2)
    w = rng.uniform(-1.0, 1.0, 76).astype(np.float32)
    jac, z_one, z_roll = an.step_jacobians(w, cfg)
    np.testing.assert_allclose(z_one, z_roll, atol=1e-4, err_msg="one-step map vs rollout zmp")
    assert np.abs(jac).max() > 1e-3, "the test needs a non-trivial gain"
    roll = bj.rollout(w, cfg)
    z, ref, times = (np.asarray(a, np.float64) for a in (roll.zmp, roll.reference, roll.times))
    h = 1e-5
    for k in (1, 40, 101, 150, cfg.n_samples - 1):
        fd = np.zeros((2, 2))
        for j in range(2):
            e = np.zeros(2)
            e[j] = h
            fd[:, j] = (
                _numpy_step(z[k - 1] + e, k, w, ref, times, cfg)
                - _numpy_step(z[k - 1] - e, k, w, ref, times, cfg)
            ) / (2 * h)
        np.testing.assert_allclose(
            jac[k - 1],
            fd,
            rtol=2e-3,
            atol=2e-4 * np.abs(fd).max(),
            err_msg=f"d zmp({k}) / d zmp({k - 1})",
        )
    g = an.closed_loop_gain(w, cfg)
    eig = np.abs(np.linalg.eigvals(jac.astype(np.float64))).max(axis=-1)
    np.testing.assert_allclose(g.spectral_radius, eig, rtol=1e-12, err_msg="spectral radius")
    assert np.all(g.norm >= g.spectral_radius - 1e-12), "norm >= spectral radius"
    prod = np.linalg.multi_dot(list(jac.astype(np.float64)[::-1]))
    np.testing.assert_allclose(
        g.log10_amplification,
        np.log10(np.linalg.norm(prod, 2)),
        rtol=1e-9,
        err_msg="log10 ||J_{N-1} ... J_1||",
    )
    assert g.above_one == np.sum(g.norm > 1)
    # worst window, by brute force over a few windows and as a bound
    assert g.log10_max_growth >= np.log10(g.max_norm) - 1e-9
    assert g.log10_max_growth >= g.log10_amplification - 1e-9
    j64 = jac.astype(np.float64)
    for i, j in ((0, 5), (30, 60), (100, 200)):
        w = np.linalg.norm(np.linalg.multi_dot(list(j64[i : j + 1][::-1])), 2)
        assert g.log10_max_growth >= np.log10(w) - 1e-9, (i, j)
    brute = -np.inf  # ||J_j ... J_i|| for i, j in steps of 7, each i's products built up in j
    for i in range(0, 200, 7):
        prod = np.eye(2)
        for m in range(i, 200):
            prod = j64[m] @ prod
            if (m - i) % 7 == 0:
                brute = max(brute, np.log10(np.linalg.norm(prod, 2)))
    assert g.log10_max_growth >= brute - 1e-9


def test_gain_fd_has_the_dt2_amplification():
    """With feedback weights of ordinary size, the "fd" one-step gain is far above "ad"."""
    w = stable_weights(1, seed=4)[0]
    w[:16] = np.random.default_rng(4).uniform(-0.5, 0.5, 16)
    g_fd = an.closed_loop_gain(w, bj.Config(accel="fd")).max_norm
    g_ad = an.closed_loop_gain(w, bj.Config(accel="ad")).max_norm
    assert g_fd > 100 * g_ad, (g_fd, g_ad)


# ----------------------------------------------------------------------------- constant gait
def test_constant_gait_weights_give_constant_params():
    cfg = bj.Config(accel="ad")
    p = np.array([9.0, 1.0, 3.0, 2.5])
    roll = bj.rollout(an.constant_gait_weights(p, cfg), cfg)
    np.testing.assert_allclose(
        np.asarray(roll.params), np.broadcast_to(p, (cfg.n_samples, 4)), rtol=1e-5, err_msg="params"
    )
    with pytest.raises(ValueError, match="strictly inside"):
        an.constant_gait_weights([12.0, 1.0, 3.0, 2.5], cfg)


@pytest.mark.parametrize("accel", ["ad", "fd"])
def test_best_constant_gait_in_box_and_not_worse_than_centre(accel):
    cfg = bj.Config(accel=accel)
    cg = an.best_constant_gait(cfg, grid=5, generations=40)
    lo, hi = np.asarray(cfg.lo), np.asarray(cfg.hi)
    assert cg.p.shape == (4,) and np.all(cg.p >= lo) and np.all(cg.p <= hi), cg.p
    # Evaluate in a batch of 16 (the compiled shape the search used; E is batch-invariant).
    w = np.zeros((16, 76), np.float32)
    w[0], w[1] = an.constant_gait_weights((lo + hi) / 2, cfg), cg.weights
    e = np.asarray(bj.fitness(w, cfg))
    np.testing.assert_allclose(cg.centre_energy, e[0], rtol=1e-6, err_msg="centre E")
    assert cg.energy <= e[0], (cg.energy, e[0])
    np.testing.assert_allclose(e[1], cg.energy, rtol=1e-6, err_msg="E of the returned weights")
    assert cg.evaluations == 5**4 + 16 * 41


def test_cross_evaluate_modes():
    w = stable_weights(16, seed=5)
    out = an.cross_evaluate(w)
    assert set(out) == {"fd", "ad"}
    for m in out:
        np.testing.assert_allclose(
            out[m], np.asarray(bj.fitness(w, bj.Config(accel=m))), rtol=0, err_msg=f"E in {m}"
        )


def test_chained_gain_helpers_against_brute_force():
    rng = np.random.default_rng(7)
    jac = rng.normal(0, 0.8, (3, 12, 2, 2))
    jac[1, 4] = 0.0  # a zero factor: the windows through it are -inf, the others are not
    ok = np.ones(3, bool)
    total, growth = an._log10_chain(jac, ok)
    for b in range(3):
        windows = [
            np.linalg.norm(np.linalg.multi_dot([np.eye(2)] + list(jac[b, i : j + 1][::-1])), 2)
            for i in range(12)
            for j in range(i, 12)
        ]
        np.testing.assert_allclose(
            growth[b], np.log10(max(windows)), rtol=1e-10, err_msg="max window"
        )
        full = np.linalg.norm(np.linalg.multi_dot(list(jac[b][::-1])), 2)
        if b == 1:
            assert total[b] == -np.inf
        else:
            np.testing.assert_allclose(total[b], np.log10(full), rtol=1e-10, err_msg="product")


def test_feedback_gait_weights_gives_the_gait_and_the_gains():
    """At zero deviation the NARX (the NumPy oracle) outputs p; its slopes in the deviation
    x_real - x_ref, y_real - y_ref are the gains asked (central differences, float64)."""
    cfg = bj.Config()
    p = np.array([9.3, 1.1, 2.6, 1.7])
    gains = np.array([[0.5, -0.2], [0.0, 0.3], [-0.4, 0.0], [0.1, 0.8]])
    w = an.feedback_gait_weights(p, gains, cfg).astype(np.float64)
    ref = np.array([1.3, -0.7])
    phi0 = np.array([[ref[0], ref[1], ref[0], ref[1]]])
    np.testing.assert_allclose(narx_numpy(phi0, w[None])[0], p, rtol=1e-5)
    h = 1e-4
    for j in range(2):
        d = np.zeros((1, 4))
        d[0, j] = h
        slope = (narx_numpy(phi0 + d, w[None])[0] - narx_numpy(phi0 - d, w[None])[0]) / (2 * h)
        np.testing.assert_allclose(slope, gains[:, j], atol=2e-3)
    # the reference input enters with the opposite sign: only the deviation counts
    moved = phi0 + np.array([[0.4, 0.4, 0.4, 0.4]])
    np.testing.assert_allclose(narx_numpy(moved, w[None])[0], p, rtol=1e-5)
    with pytest.raises(ValueError, match="gains"):
        an.feedback_gait_weights(p, np.zeros((4, 3)), cfg)
