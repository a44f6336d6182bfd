"""Tests of bipedjax.study.stats against SciPy, brute force and analytic cases."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy import stats

from bipedjax.study import stats as st


def test_holm_analytic_and_brute_force():
    p = np.array([0.01, 0.04, 0.03, 0.005])
    np.testing.assert_allclose(st.holm(p), [0.03, 0.06, 0.06, 0.02])
    rng = np.random.default_rng(1)
    for _ in range(20):
        p = rng.uniform(0, 0.2, rng.integers(1, 9))
        m = p.size
        order = np.argsort(p)
        brute = np.empty(m)
        for rank, i in enumerate(order):  # max over the smaller-or-equal ones
            brute[i] = max(min(1.0, (m - r) * p[order[r]]) for r in range(rank + 1))
        np.testing.assert_allclose(st.holm(p), brute)
    with pytest.raises(ValueError, match="holm"):
        st.holm([0.1, 1.5])


def test_a12_is_scipy_u_over_mn_and_analytic():
    rng = np.random.default_rng(2)
    a, b = rng.integers(0, 5, 9).astype(float), rng.integers(1, 6, 12).astype(float)
    u_b = stats.mannwhitneyu(b, a).statistic  # pairs with b above a, ties as 1/2
    assert st.a12(a, b) == pytest.approx(u_b / (a.size * b.size))
    assert st.a12([1, 2], [3, 4]) == 1.0 and st.a12([3, 4], [1, 2]) == 0.0
    assert st.a12([1, np.inf], [np.inf, 5]) == pytest.approx((1 + 1 + 0.5) / 4)


def test_bca_matches_scipy_on_a12():
    rng = np.random.default_rng(3)
    a, b = rng.normal(0, 1, 14), rng.normal(0.6, 1, 11)
    mine = st.a12_ci(a, b, paired=False, n_resamples=20000, seed=0)
    ref = stats.bootstrap(
        (a, b),
        lambda x, y, axis=-1: _a12_axis(x, y, axis),
        method="BCa",
        n_resamples=20000,
        rng=np.random.default_rng(5),
        vectorized=True,
    )
    lo, hi = ref.confidence_interval
    width = hi - lo
    assert abs(mine[0] - lo) < 0.1 * width and abs(mine[1] - hi) < 0.1 * width
    assert mine[0] < st.a12(a, b) < mine[1]
    # paired: the same against scipy's paired resampling
    b2 = a + rng.normal(0.4, 0.5, a.size)
    mine = st.a12_ci(a, b2, paired=True, n_resamples=20000, seed=0)
    ref = stats.bootstrap(
        (a, b2),
        lambda x, y, axis=-1: _a12_axis(x, y, axis),
        method="BCa",
        paired=True,
        n_resamples=20000,
        rng=np.random.default_rng(6),
        vectorized=True,
    ).confidence_interval
    width = ref.high - ref.low
    assert abs(mine[0] - ref.low) < 0.1 * width and abs(mine[1] - ref.high) < 0.1 * width


def _a12_axis(x, y, axis):
    x, y = np.moveaxis(x, axis, -1), np.moveaxis(y, axis, -1)
    lt = (x[..., :, None] < y[..., None, :]).sum((-1, -2))
    eq = (x[..., :, None] == y[..., None, :]).sum((-1, -2))
    return (lt + 0.5 * eq) / (x.shape[-1] * y.shape[-1])


def test_a12_ci_degenerate():
    assert st.a12_ci([1, 2, 3], [4, 5, 6], paired=False, n_resamples=200) == (1.0, 1.0)


@pytest.mark.parametrize("m, n", [(1, 1), (3, 4), (6, 5), (9, 12)])
def test_mw_null_cdf_is_scipy_exact(m, n):
    cdf = st.mw_null_cdf(m, n)
    # scipy's exact one-sided p for every achievable U: P(U >= u) = 1 - cdf[u - 1]
    rng = np.random.default_rng(m * 100 + n)
    for _ in range(30):
        z = rng.permutation(m + n).astype(float)
        x, y = z[:m], z[m:]
        u = int(stats.mannwhitneyu(x, y).statistic)
        p_less = stats.mannwhitneyu(x, y, alternative="less", method="exact").pvalue
        assert cdf[u] == pytest.approx(p_less, rel=1e-9)
    assert cdf[-1] == pytest.approx(1.0)


@pytest.mark.parametrize("n", [1, 4, 10, 20])
def test_signed_rank_null_cdf_brute_force(n):
    cdf = st.signed_rank_null_cdf(n)
    if n <= 10:
        sums = [sum(c) for r in range(n + 1) for c in itertools.combinations(range(1, n + 1), r)]
        pmf = np.bincount(sums, minlength=n * (n + 1) // 2 + 1) / 2**n
        np.testing.assert_allclose(cdf, np.cumsum(pmf))
    rng = np.random.default_rng(n)
    for _ in range(10):
        d = rng.permutation(np.arange(1, n + 1)) * rng.choice([-1, 1], n).astype(float)
        t = np.sum(np.arange(1, n + 1)[np.argsort(np.argsort(np.abs(d)))][d > 0])
        p = stats.wilcoxon(d, alternative="less", method="exact").pvalue if n > 1 else None
        if p is not None:
            assert cdf[int(t)] == pytest.approx(p, rel=1e-9)


def test_wilcoxon_and_mann_whitney_against_scipy():
    rng = np.random.default_rng(4)
    a = rng.normal(0, 1, 31)
    b = a + rng.normal(0.3, 1, 31)
    w = st.wilcoxon(a, b)
    ref = stats.wilcoxon(a - b)
    assert w["p_two_sided"] == pytest.approx(ref.pvalue) and w["method"] == "exact"
    assert w["p_less"] < 0.5 < w["p_greater"]
    ident = st.wilcoxon(a, a)
    assert ident["p_two_sided"] == 1.0 and ident["method"] == "identical runs"
    # both runs exploded: a tie (dropped), not NaN
    inf = st.wilcoxon(np.r_[a, np.inf], np.r_[b, np.inf])
    assert inf["n_nonzero"] == 31 and inf["p_two_sided"] == pytest.approx(ref.pvalue)
    m = st.mann_whitney(a, b)
    assert m["p_two_sided"] == pytest.approx(stats.mannwhitneyu(a, b, method="exact").pvalue)


@pytest.mark.parametrize("paired", [False, True])
def test_hodges_lehmann_ci_inverts_the_rank_test(paired):
    """Shifts just inside the interval are not rejected by SciPy's exact test, just outside are."""
    rng = np.random.default_rng(7)
    a, b = rng.normal(0, 1, 12), rng.normal(0.8, 1, 12)
    lo, hi = st.hodges_lehmann_ci(a, b, paired)
    hl = st.hodges_lehmann(a, b, paired)
    assert lo < hl < hi

    def p(delta):
        if paired:
            return stats.wilcoxon(a - delta - b, method="exact").pvalue
        return stats.mannwhitneyu(a - delta, b, method="exact").pvalue

    eps = 1e-7
    assert p(lo + eps) > 0.05 and p(hi - eps) > 0.05
    assert p(lo - eps) <= 0.05 and p(hi + eps) <= 0.05
    if paired:
        d = a - b
        walsh = [(d[i] + d[j]) / 2 for i in range(d.size) for j in range(i, d.size)]
        assert hl == pytest.approx(np.median(walsh))
    else:
        assert hl == pytest.approx(np.median(np.subtract.outer(a, b)))


def test_welch_from_summary_is_welch_on_the_raw_sample():
    rng = np.random.default_rng(8)
    a, b = rng.normal(5, 2, 10), rng.normal(3, 1, 10)
    w = st.welch_from_summary(a.mean(), a.var(ddof=1), 10, b.mean(), b.var(ddof=1), 10)
    ref = stats.ttest_ind(a, b, equal_var=False)
    assert w["p_two_sided"] == pytest.approx(ref.pvalue) and w["t"] == pytest.approx(ref.statistic)
    assert w["df"] == pytest.approx(ref.df)


def test_anytime_and_fixed_target_ecdf():
    h = np.array([[10.0, 5.0, 1.0], [10.0, 10.0, 10.0], [8.0, 4.0, 2.0], [np.inf, 9.0, 3.0]])
    q = st.anytime(h)
    np.testing.assert_array_equal(q["median"], [10.0, 5.0, 2.0])  # 2nd order statistic of 4
    t = st.log_targets(1.0, 100.0, 3)
    np.testing.assert_allclose(t, [100.0, 10.0, 1.0])
    e = st.fixed_target_ecdf(h, t)  # pairs: 4 runs x 3 targets
    np.testing.assert_allclose(e, np.array([3 + 3 + 0, 4 + 4 + 0, 4 + 4 + 1]) / 12)
    assert np.all(np.diff(e) >= 0)
