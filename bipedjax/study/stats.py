"""Statistics of the optimizer study (docs/RESULTS.md, issue 22), lower E better throughout.

Tests: the paired Wilcoxon signed-rank test where runs pair (run r of every algorithm uses the
same seed, so the same initial population) and the Mann-Whitney U test where they do not; Holm's
step-down correction over a table's whole family; Welch's t test for published summaries (mean,
variance, n: the paper's Table 4). Effect sizes: Vargha-Delaney A12 with a BCa bootstrap interval
(Efron 1987; resampling pairs when paired), and the Hodges-Lehmann shift with the interval got by
inverting the rank test (Hollander & Wolfe, *Nonparametric Statistical Methods*, §3.2 and §4.3),
from the exact null distributions of the signed-rank and of the U statistic. Anytime curves and
fixed-target ECDFs (the COCO convention: the fraction of (run, target) pairs reached by a number
of evaluations) from best-so-far histories.

Every function takes NumPy arrays (or lists) and returns Python floats or NumPy arrays; +inf
(an exploded closed loop) is allowed in samples and ties with +inf, NaN is refused.
"""

from __future__ import annotations

import numpy as np
from scipy import special
from scipy import stats as _st

__all__ = [
    "holm",
    "a12",
    "bca_interval",
    "a12_ci",
    "differences",
    "mann_whitney",
    "wilcoxon",
    "mw_null_cdf",
    "signed_rank_null_cdf",
    "hodges_lehmann",
    "hodges_lehmann_ci",
    "compare",
    "welch_from_summary",
    "anytime",
    "log_targets",
    "fixed_target_ecdf",
    "ALPHA",
]

ALPHA = 0.05


def _sample(x, name: str) -> np.ndarray:
    x = np.asarray(x, np.float64).ravel()
    if x.size == 0 or np.isnan(x).any():
        raise ValueError(f"{name} must be a non-empty sample free of NaN")
    return x


def holm(p) -> np.ndarray:
    """Holm-Bonferroni adjusted p-values of a family, in the input order.

    ``p_(i) -> max_{j <= i} min(1, (m - j + 1) p_(j))`` over the ascending order; a test is
    rejected at level alpha iff its adjusted value is <= alpha. Valid under any dependence.

    Args:
      p: (m,) p-values of the whole family.

    Returns:
      (m,) float64 adjusted p-values.
    """
    p = np.asarray(p, np.float64).ravel()
    if np.isnan(p).any() or (p < 0).any() or (p > 1).any():
        raise ValueError("holm: p-values must lie in [0, 1]")
    order = np.argsort(p, kind="stable")
    scaled = np.minimum(1.0, (p.size - np.arange(p.size)) * p[order])
    adj = np.empty_like(p)
    adj[order] = np.maximum.accumulate(scaled)
    return adj


def a12(a, b) -> float:
    """Vargha-Delaney A12 = P(A < B) + P(A = B) / 2: the chance that an A run ends lower.

    0.5: no tendency; 1: every A below every B. Equals ``U_B / (m n)`` with U_B the
    Mann-Whitney statistic of B (pairs with B above A).
    """
    a, b = _sample(a, "a"), _sample(b, "b")
    return float(
        (np.sum(a[:, None] < b[None, :]) + 0.5 * np.sum(a[:, None] == b[None, :]))
        / (a.size * b.size)
    )


def _a12_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A12 of each row of a (B, m) against the same row of b (B, n): (B,)."""
    lt = (a[:, :, None] < b[:, None, :]).sum((1, 2))
    eq = (a[:, :, None] == b[:, None, :]).sum((1, 2))
    return (lt + 0.5 * eq) / (a.shape[1] * b.shape[1])


def bca_interval(theta: float, boot, jack, confidence: float = 0.95) -> tuple[float, float]:
    """The bias-corrected and accelerated bootstrap interval (Efron 1987), as SciPy computes it.

    Args:
      theta: the statistic on the data.
      boot: (B,) the statistic on the bootstrap resamples.
      jack: list of (n_k,) jackknife values, one array per independent sample (a paired sample
        is one sample of pairs): the statistic with one member of sample k left out.
      confidence: the interval's level.

    Returns:
      ``(low, high)``; ``(theta, theta)`` when every resample gives theta (a degenerate
      distribution, e.g. A12 = 1 for separated samples).
    """
    boot = np.asarray(boot, np.float64)
    if np.all(boot == theta):
        return float(theta), float(theta)
    b = boot.size
    frac = (np.sum(boot < theta) + np.sum(boot <= theta)) / (2.0 * b)  # mid-rank percentile
    z0 = special.ndtri(np.clip(frac, 0.5 / b, 1 - 0.5 / b))
    num, den = 0.0, 0.0
    for j in jack:
        d = np.mean(j) - np.asarray(j, np.float64)
        num += np.sum(d**3)
        den += np.sum(d**2)
    acc = num / (6.0 * den**1.5) if den > 0 else 0.0
    alpha = (1.0 - confidence) / 2.0
    out = []
    for q in (alpha, 1.0 - alpha):
        z = special.ndtri(q)
        q_adj = special.ndtr(z0 + (z0 + z) / (1 - acc * (z0 + z)))
        out.append(float(np.percentile(boot, 100.0 * q_adj)))
    return out[0], out[1]


def a12_ci(
    a, b, paired: bool, confidence: float = 0.95, n_resamples: int = 10000, seed: int = 0
) -> tuple[float, float]:
    """BCa bootstrap interval of :func:`a12` (pairs resampled together when ``paired``).

    Args:
      a, b: samples ((n,) each when paired).
      paired: resample the index r of (a_r, b_r) jointly; else each sample on its own.
      confidence, n_resamples, seed: the level, the resamples, the NumPy generator's seed.

    Returns:
      ``(low, high)`` of A12.
    """
    a, b = _sample(a, "a"), _sample(b, "b")
    if paired and a.size != b.size:
        raise ValueError(f"paired samples must have one size, got {a.size} and {b.size}")
    rng = np.random.default_rng(seed)
    theta = a12(a, b)
    boot = np.empty(n_resamples)
    step = max(1, 2_000_000 // (a.size * b.size))  # resamples per vectorised block
    for s in range(0, n_resamples, step):
        k = min(step, n_resamples - s)
        ia = rng.integers(0, a.size, (k, a.size))
        ib = ia if paired else rng.integers(0, b.size, (k, b.size))
        boot[s : s + k] = _a12_rows(a[ia], b[ib])
    if paired:
        jack = [np.array([a12(np.delete(a, i), np.delete(b, i)) for i in range(a.size)])]
    else:
        jack = [
            np.array([a12(np.delete(a, i), b) for i in range(a.size)]),
            np.array([a12(a, np.delete(b, j)) for j in range(b.size)]),
        ]
    return bca_interval(theta, boot, jack, confidence)


def differences(a, b) -> np.ndarray:
    """Paired differences ``a - b`` (n,), with ``inf - inf`` (both runs exploded) as a tie, 0."""
    a, b = _sample(a, "a"), _sample(b, "b")
    if a.size != b.size:
        raise ValueError(f"paired samples must have one size, got {a.size} and {b.size}")
    with np.errstate(invalid="ignore"):
        d = a - b
    return np.where((a == b), 0.0, d)


def mann_whitney(a, b) -> dict:
    """Mann-Whitney U test of independent a and b (``scipy.stats.mannwhitneyu``): exact without
    ties, asymptotic (tie-corrected, continuity-corrected) with ties.

    Returns:
      ``{"test", "u", "p_two_sided", "p_less", "p_greater", "method"}``; "less": a tends lower.
    """
    a, b = _sample(a, "a"), _sample(b, "b")
    ties = np.unique(np.r_[a, b]).size < a.size + b.size
    method = "asymptotic" if ties else "exact"
    p = {
        alt: float(_st.mannwhitneyu(a, b, alternative=alt, method=method).pvalue)
        for alt in ("two-sided", "less", "greater")
    }
    u = float(_st.mannwhitneyu(a, b, method=method).statistic)
    return {
        "test": "Mann-Whitney U",
        "u": u,
        "p_two_sided": p["two-sided"],
        "p_less": p["less"],
        "p_greater": p["greater"],
        "method": method,
    }


def wilcoxon(a, b) -> dict:
    """Wilcoxon signed-rank test of paired a and b (``scipy.stats.wilcoxon`` on ``a - b``, zero
    differences dropped, Wilcoxon's rule): exact without ties and zeros (n <= 50), else the
    normal approximation with the tie correction.

    Returns:
      ``{"test", "t_plus", "n_nonzero", "p_two_sided", "p_less", "p_greater", "method"}``;
      "less": a tends lower. All differences zero (identical runs): every p is 1.
    """
    d = differences(a, b)
    nz = d[d != 0]
    out = {"test": "Wilcoxon signed-rank", "n_nonzero": int(nz.size)}
    if nz.size == 0:
        return {
            **out,
            "t_plus": 0.0,
            "p_two_sided": 1.0,
            "p_less": 1.0,
            "p_greater": 1.0,
            "method": "identical runs",
        }
    finite = np.where(np.isfinite(nz), nz, np.sign(nz) * 1e300)  # +-inf: the largest |d|
    ties = np.unique(np.abs(finite)).size < nz.size
    method = "approx" if ties or nz.size > 50 else "exact"
    p = {
        alt: float(_st.wilcoxon(finite, alternative=alt, method=method).pvalue)
        for alt in ("two-sided", "less", "greater")
    }
    ranks = _st.rankdata(np.abs(finite))
    return {
        **out,
        "t_plus": float(np.sum(ranks[finite > 0])),
        "p_two_sided": p["two-sided"],
        "p_less": p["less"],
        "p_greater": p["greater"],
        "method": method,
    }


def mw_null_cdf(m: int, n: int) -> np.ndarray:
    """P(U <= u), u = 0..mn, of the Mann-Whitney statistic under H0 without ties: (mn + 1,).

    The counts follow ``f(i, j) = f(i - 1, j) shifted by j + f(i, j - 1)`` (U counts pairs
    with the x member above the y member).
    """
    if m < 1 or n < 1:
        raise ValueError("mw_null_cdf: m and n must be >= 1")
    size = m * n + 1
    # row[j]: the distribution for (i, j) as i grows; f(0, j) = [1, 0, ...]
    row = [np.eye(1, size)[0] for _ in range(n + 1)]
    for _ in range(m):
        new = [np.eye(1, size)[0]]  # f(i, 0): U = 0
        for j in range(1, n + 1):
            new.append(np.r_[np.zeros(j), row[j][: size - j]] + new[j - 1])
        row = new
    pmf = row[n] / row[n].sum()
    return np.minimum(np.cumsum(pmf), 1.0)


def signed_rank_null_cdf(n: int) -> np.ndarray:
    """P(T+ <= t), t = 0..n(n+1)/2, of the signed-rank statistic under H0 without ties and zeros."""
    if n < 1:
        raise ValueError("signed_rank_null_cdf: n must be >= 1")
    top = n * (n + 1) // 2
    counts = np.zeros(top + 1)
    counts[0] = 1.0
    for k in range(1, n + 1):
        counts[k:] = counts[k:] + counts[:-k].copy()
    return np.minimum(np.cumsum(counts / 2.0**n), 1.0)


def _pairwise(a: np.ndarray, b: np.ndarray, paired: bool) -> np.ndarray:
    """Sorted Walsh averages of a - b (paired) or all differences a_i - b_j (unpaired)."""
    if paired:
        d = differences(a, b)
        i, j = np.triu_indices(d.size)
        with np.errstate(invalid="ignore"):
            w = (d[i] + d[j]) / 2.0
        return np.sort(np.where(np.isnan(w), 0.0, w))
    with np.errstate(invalid="ignore"):
        w = (a[:, None] - b[None, :]).ravel()
    return np.sort(np.where(a[:, None] == b[None, :], 0.0, w.reshape(a.size, b.size)).ravel())


def hodges_lehmann(a, b, paired: bool) -> float:
    """The Hodges-Lehmann shift of a against b (negative: a lower): the median of the Walsh
    averages ``(d_i + d_j) / 2, i <= j`` of d = a - b when paired, else of all ``a_i - b_j``."""
    a, b = _sample(a, "a"), _sample(b, "b")
    return float(np.median(_pairwise(a, b, paired)))


def hodges_lehmann_ci(a, b, paired: bool, confidence: float = 0.95) -> tuple[float, float]:
    """The interval of shifts delta that the two-sided rank test at ``1 - confidence`` does not
    reject for ``a - delta`` against b: ``[W_(c+1), W_(N-c)]`` of the N sorted Walsh averages
    (paired: signed-rank test) or pairwise differences (unpaired: U test), c the largest count
    with ``P(statistic <= c) <= alpha / 2`` under the exact null without ties.

    Returns:
      ``(low, high)``; (-inf, inf) when the samples are too small for any rejection.
    """
    a, b = _sample(a, "a"), _sample(b, "b")
    w = _pairwise(a, b, paired)
    cdf = signed_rank_null_cdf(a.size) if paired else mw_null_cdf(a.size, b.size)
    alpha = 1.0 - confidence
    k = int(np.sum(cdf <= alpha / 2 + 1e-12))  # = c + 1: the test rejects T <= c
    if k == 0:
        return float("-inf"), float("inf")
    return float(w[k - 1]), float(w[w.size - k])  # W_(c+1), W_(N-c), 1-based


def compare(a, b, paired: bool, confidence: float = 0.95, seed: int = 0) -> dict:
    """One comparison of a table: a against b (lower E better).

    Args:
      a, b: final E of the runs ((n,) each when paired: run r of a and of b share seed r).
      paired: Wilcoxon signed-rank and pair resampling; else Mann-Whitney.
      confidence, seed: the intervals' level, the bootstrap's seed.

    Returns:
      The test's dict (:func:`wilcoxon` or :func:`mann_whitney`) plus ``paired``, ``n_a``,
      ``n_b``, ``median_a``, ``median_b``, ``median_diff``, ``a12`` (a lower), ``a12_ci``,
      ``hl`` (shift a - b) and ``hl_ci``.
    """
    a, b = _sample(a, "a"), _sample(b, "b")
    out = wilcoxon(a, b) if paired else mann_whitney(a, b)
    with np.errstate(invalid="ignore"):
        md = float(np.median(a) - np.median(b))
    out.update(
        paired=bool(paired),
        n_a=int(a.size),
        n_b=int(b.size),
        median_a=float(np.median(a)),
        median_b=float(np.median(b)),
        median_diff=md if np.isfinite(md) or np.median(a) != np.median(b) else 0.0,
        a12=a12(a, b),
        a12_ci=list(a12_ci(a, b, paired, confidence, seed=seed)),
        hl=hodges_lehmann(a, b, paired),
        hl_ci=list(hodges_lehmann_ci(a, b, paired, confidence)),
    )
    return out


def welch_from_summary(
    mean_a: float, var_a: float, n_a: int, mean_b: float, var_b: float, n_b: int
) -> dict:
    """Welch's two-sample t test from published summaries (mean, sample variance, n): the test
    a table of means and variances supports (``scipy.stats.ttest_ind_from_stats``).

    Returns:
      ``{"test", "t", "df", "p_two_sided"}``.
    """
    r = _st.ttest_ind_from_stats(
        mean_a, np.sqrt(var_a), n_a, mean_b, np.sqrt(var_b), n_b, equal_var=False
    )
    va, vb = var_a / n_a, var_b / n_b
    df = (va + vb) ** 2 / (va**2 / (n_a - 1) + vb**2 / (n_b - 1))
    return {
        "test": "Welch t (from summaries)",
        "t": float(r.statistic),
        "df": float(df),
        "p_two_sided": float(r.pvalue),
    }


def anytime(history) -> dict:
    """Median and interquartile range over runs of best-so-far histories (R, K).

    Returns:
      ``{"median", "q25", "q75"}``, each (K,) float64 (+inf where over half the runs are +inf).
    """
    h = np.asarray(history, np.float64)
    q = np.quantile(
        np.where(np.isnan(h), np.inf, h), [0.25, 0.5, 0.75], axis=0, method="inverted_cdf"
    )  # order statistics: defined with +inf
    return {"q25": q[0], "median": q[1], "q75": q[2]}


def log_targets(lo: float, hi: float, n: int) -> np.ndarray:
    """n targets log-spaced from hi down to lo (> 0): (n,) float64, descending."""
    if not (0 < lo < hi) or n < 2:
        raise ValueError(f"log_targets needs 0 < lo < hi and n >= 2, got {lo}, {hi}, {n}")
    return np.geomspace(hi, lo, n)


def fixed_target_ecdf(history, targets) -> np.ndarray:
    """Fraction of (run, target) pairs reached: ``mean over r, t of [h[r, k] <= target_t]``.

    Args:
      history: (R, K) best-so-far E of each run at K evaluation counts (non-increasing in k).
      targets: (T,) E targets.

    Returns:
      (K,) non-decreasing fractions in [0, 1].
    """
    h = np.asarray(history, np.float64)
    t = np.asarray(targets, np.float64)
    return np.mean(h[:, None, :] <= t[None, :, None], axis=(0, 1))
