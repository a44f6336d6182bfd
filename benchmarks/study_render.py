"""The quality study, rendering half: docs/RESULTS.md and its figures from the raw JSON summary
that ``benchmarks/study.py`` writes (nothing is measured here, apart from the rollout of each
mode's best weights for the ZMP figure).

Statistics (``bipedjax.study.stats``), one family per table, Holm over the whole family:

* the runs pair (run r of every algorithm and variant uses the same seed, so the same initial
  population): Wilcoxon signed-rank on the per-run differences, A12 with a BCa bootstrap
  interval over the pairs, the Hodges-Lehmann shift (median Walsh average) with the interval
  from inverting the signed-rank test;
* independent samples (the paper's Table 3 columns, the equal-wall-clock contenders):
  Mann-Whitney U, A12 with a BCa interval, Hodges-Lehmann with the interval from inverting the
  U test; the paper's Table 4 (mean, variance, n): Welch's t test from the summaries.

Budgets are in evaluations, NP + NP x generations; anytime curves (median and IQR of the
best-so-far E against evaluations) and fixed-target ECDFs (fraction of (run, target) pairs
reached, targets log-spaced in E) are the figures.

    python benchmarks/study_render.py RAW.json [--doc docs/RESULTS.md] [--img-dir docs/img]
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
from types import SimpleNamespace

import numpy as np

from bipedjax.runner.training import summarize
from bipedjax.study import reproduce
from bipedjax.study import stats as st

__all__ = ["render", "analyse", "load", "fmt", "table", "FULL_STUDY"]

NP, D, BOUND = 50, 76, 20.0
ALGOS = ("de", "ede", "shade")
MODES = ("fd", "ad")
MODE_TEXT = {"fd": "fd (executed motion)", "ad": "ad (quasi-static)"}
ALPHA = st.ALPHA
FULL_STUDY = dict(
    seeds=31, generations=2000, modes=["fd", "ad"], budgets=[10000, 40000], ablations=True
)
"""The full study's settings (``python benchmarks/study.py --ablations``)."""

# The paper's set-up (§4.1: NP = 50, 2,000 generations, 10 runs) and its results (Table 3: E of
# each of the 10 runs; Table 4: summary; MATLAB 2020b, one run at a time).
PAPER_NP, PAPER_GENERATIONS = 50, 2000
PAPER_EVALUATIONS = PAPER_NP + PAPER_NP * PAPER_GENERATIONS
# Paper (Table 3: E of each of the 10 runs; Table 4: summary; MATLAB 2020b, one run at a time):
# the package's one copy of the published numbers (bipedjax.study.reproduce).
PAPER_TABLE3 = {k: list(v) for k, v in reproduce.PAPER_TABLE3.items()}
PAPER_TABLE4 = {
    k: {**{f: v[f] for f in ("best", "worst", "mean", "variance")}, "time_s": v["wall_s_per_run"]}
    for k, v in reproduce.PAPER_TABLE4.items()
}


# ----------------------------------------------------------------------------- helpers
def fmt(x, digits=4):
    """A number for the tables: 4 significant digits, inf/None spelled out."""
    if x is None:
        return "n/a"
    x = float(x)
    if np.isnan(x):
        return "nan"
    if np.isinf(x):
        return "inf" if x > 0 else "-inf"
    if x != 0 and (abs(x) >= 1e5 or abs(x) < 1e-3):
        return f"{x:.{digits - 1}e}"
    return f"{x:.{digits}g}"


def fmt_p(p):
    return "<1e-4" if p < 1e-4 else f"{p:.4f}"


def table(header, rows):
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def verdict(name_a, name_b, t, key="p_two_sided"):
    if t[key] >= ALPHA:
        return f"no significant difference at {ALPHA:g}"
    return f"{name_a} lower" if t["p_less"] < t["p_greater"] else f"{name_b} lower"


def distinct(ws):
    """Indices of the distinct rows of ws (N, D), first occurrence kept (bit-equal rows are one)."""
    seen, keep = set(), []
    for i, w in enumerate(np.asarray(ws, np.float32)):
        k = w.tobytes()
        if k not in seen:
            seen.add(k)
            keep.append(i)
    return keep


def sim_result(card):
    """The card's MuJoCo summary, None where it was skipped (bipedjax.study.walk.sim_result)."""
    s = card.get("sim")
    return s if isinstance(s, dict) and "fell" in s else None


def walkable(card):
    """design's rule for a gait a servo can play: max joint speed <= the card's servo speed
    (Config.speed_limit, 350 deg/s), lift RMSE <= 0.5 cm."""
    sp, lift = card.get("max_joint_speed_deg_s"), card.get("lift_rmse_cm")
    limit = card.get("servo_speed_limit_deg_s", 350.0)
    return sp is not None and lift is not None and sp <= limit and lift <= 0.5


# ----------------------------------------------------------------------------- the raw summary
def _e(x):
    """Per-run E from JSON: null (a non-finite E) as +inf; (R,) or (R, K) float64."""
    return np.nan_to_num(np.array(x, dtype=float), nan=np.inf, posinf=np.inf)


def _run_arrays(v):
    v = dict(v)
    for k in ("best_f", "history"):
        if v.get(k) is not None:
            v[k] = _e(v[k])
    for k, val in list(v.items()):
        if k.startswith("gain_") or k in (
            "best_x",
            "grid",
            "evaluations",
            "polish_s",
            "rejected",
            "local_generations",
        ):
            v[k] = None if val is None else np.array(val, dtype=float)
    return v


def load(raw):
    """The raw JSON summary (as json.load gives it) with NumPy arrays where the render computes."""
    out = dict(raw)
    out["modes"] = {}
    for mode, m in raw["modes"].items():
        m = dict(m)
        m["variants"] = {n: _run_arrays(v) for n, v in m["variants"].items()}
        if "ablations" in m:
            m["ablations"] = {n: _run_arrays(v) for n, v in m["ablations"].items()}
        if "budgets" in m:
            m["budgets"] = {
                int(g): {n: _run_arrays(v) for n, v in b.items()} for g, b in m["budgets"].items()
            }
            m["long_histories"] = {n: _run_arrays(v) for n, v in m["long_histories"].items()}
        out["modes"][mode] = m
    if raw.get("race"):
        out["race"] = {n: _run_arrays(v) for n, v in raw["race"].items()}
    return out


def evaluations(generations):
    """Evaluations per run of ``generations`` generations at NP: NP + NP x generations."""
    return NP + NP * int(generations)


# ----------------------------------------------------------------------------- the statistics
def _family(tests):
    """Holm over the whole family (every test of one table), in place; returns the list."""
    if tests:
        for t, q in zip(tests, st.holm([t["p_two_sided"] for t in tests])):
            t["p_holm"] = float(q)
    return tests


def _cmp(a, b, name_a, name_b, paired, **extra):
    t = st.compare(a, b, paired=paired)
    t.update(a=name_a, b=name_b, **extra)
    return t


def analyse(out):
    """Every test of the document, by table: ``{mode: {"rank", "budgets", "ablations"},
    "paper": ..., "race": ...}``; each a list of :func:`bipedjax.study.stats.compare` dicts with
    ``a``, ``b`` and ``p_holm`` (Holm over that list)."""
    res = {}
    for mode, m in out["modes"].items():
        V = m["variants"]
        base = [n for n in V if "+" not in n]
        pol = [n for n in V if n.endswith("+adam")]
        rank = []
        for group in (base, pol):
            for i in range(len(group)):
                for j in range(i + 1, len(group)):
                    x, y = group[i], group[j]
                    rank.append(_cmp(V[x]["best_f"], V[y]["best_f"], x, y, True))
        r = {"rank": _family(rank)}
        if m.get("budgets"):
            b = m["budgets"]
            r["budgets"] = _family(
                [
                    _cmp(
                        b[g]["ede"]["best_f"],
                        b[g]["de"]["best_f"],
                        "ede",
                        "de",
                        True,
                        generations=g,
                    )
                    for g in sorted(b)
                ]
            )
            abl = [n for n in m.get("ablations", {}) if n in b[min(b)]]
            r["ablations"] = _family(
                [
                    _cmp(b[g][n]["best_f"], b[g]["ede"]["best_f"], n, "ede", True, generations=g)
                    for g in sorted(b)
                    for n in abl
                ]
            )
        res[mode] = r
    p3 = {k: np.asarray(v) for k, v in PAPER_TABLE3.items()}
    t4 = PAPER_TABLE4
    paper = [_cmp(p3["EDE"], p3["DE"], "paper EDE", "paper DE", False, source="Table 3")]
    w = st.welch_from_summary(
        t4["EDE"]["mean"], t4["EDE"]["variance"], 10, t4["DE"]["mean"], t4["DE"]["variance"], 10
    )
    w.update(a="paper EDE", b="paper DE", source="Table 4 (mean, variance, n = 10)")
    paper.append(w)
    res["paper"] = _family(paper)
    res["paper_by_index"] = _cmp(
        p3["EDE"],
        p3["DE"],
        "paper EDE",
        "paper DE",
        True,
        source="Table 3, run i of EDE paired with run i of DE",
    )
    res["paper_raw_welch"] = st.welch_from_summary(
        p3["EDE"].mean(), p3["EDE"].var(ddof=1), 10, p3["DE"].mean(), p3["DE"].var(ddof=1), 10
    )
    if out.get("race") and "ede" in out["race"]:
        rc = out["race"]
        res["race"] = _family(
            [_cmp(rc[n]["best_f"], rc["ede"]["best_f"], n, "ede", False) for n in rc if n != "ede"]
        )
    return res


def test_rows(tests, label=lambda t: [t["a"], t["b"]]):
    """Table rows of a family: medians, the shift, A12 and the tests (with Holm)."""
    rows = []
    for t in tests:
        lo, hi = t["hl_ci"]
        rows.append(
            label(t)
            + [
                fmt(t["median_a"]),
                fmt(t["median_b"]),
                fmt(t["hl"]),
                f"[{fmt(lo)}, {fmt(hi)}]",
                f"{t['a12']:.2f} [{t['a12_ci'][0]:.2f}, {t['a12_ci'][1]:.2f}]",
                t["test"].split()[0] + (" (paired)" if t["paired"] else ""),
                fmt_p(t["p_two_sided"]),
                fmt_p(t["p_holm"]),
                verdict(t["a"], t["b"], t, "p_holm")
                + (" (identical runs)" if t.get("method") == "identical runs" else ""),
            ]
        )
    return rows


TEST_HEADER = [
    "median A",
    "median B",
    "shift A − B (Hodges-Lehmann)",
    "95% CI (rank test inverted)",
    "A12 (A lower) [95% BCa]",
    "test",
    "p",
    "p (Holm, whole table)",
    f"verdict (Holm, α = {ALPHA:g})",
]

TEST_NOTE = (
    "A12 = P(an A run ends lower than a B run) + P(tie)/2 (Vargha-Delaney; 0.5: no tendency), "
    "its 95% interval a BCa bootstrap (10,000 resamples; pairs resampled together when the "
    "runs pair). Shift: the Hodges-Lehmann estimate of A − B (paired: the median of the Walsh "
    "averages of the per-run differences; else the median of all pairwise differences), its "
    "95% interval the shifts the two-sided rank test does not reject (exact null). Wilcoxon: "
    "signed-rank on the per-run differences (zero differences dropped; all zero: identical "
    "runs, p = 1); Mann-Whitney: U test of independent samples. p (Holm): Holm's step-down "
    "correction over every test of this table (valid under any dependence)."
)


# ----------------------------------------------------------------------------- figures
def _canvas(w=6.4, h=4.0):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=100)
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot(1, 1, 1)


def _colour(name, i):
    return {"de": "tab:blue", "ede": "tab:red", "shade": "tab:green"}.get(name, f"C{i + 3}")


def _dash(name, i):
    """Ablations dashed (several can coincide with EDE's curve when they never differ)."""
    return (0, (4, 1 + i % 3)) if ":" in name else "-"


def anytime_figure(curves, path, title):
    """Median (line) and IQR (band; not for the ablations) of the best-so-far E against
    evaluations, log-log.

    curves: name -> (evaluations (K,), history (R, K))."""
    fig, ax = _canvas()
    for i, (name, (ev, h)) in enumerate(curves.items()):
        q = st.anytime(h)
        c = _colour(name, i)
        mid = np.where(np.isfinite(q["median"]), q["median"], np.nan)
        ax.plot(ev, mid, color=c, lw=1.6, ls=_dash(name, i), label=name)
        if ":" not in name:  # the ablations' bands would hide the rest: their medians only
            ax.fill_between(
                ev,
                np.where(np.isfinite(q["q25"]), q["q25"], np.nan),
                np.where(np.isfinite(q["q75"]), q["q75"], np.nan),
                color=c,
                alpha=0.2,
                lw=0,
            )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("evaluations (NP + NP x generations)")
    ax.set_ylabel("best-so-far E (cm²): median, IQR")
    ax.set_title(title, fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def ecdf_targets(curves, n=31):
    """n targets log-spaced in E from the median initial E down to the lowest final E."""
    first = np.concatenate([h[:, 0] for _, h in curves.values()])
    last = np.concatenate([h[:, -1] for _, h in curves.values()])
    hi = float(np.median(first[np.isfinite(first)])) if np.isfinite(first).any() else 1e6
    lo = float(np.min(last[np.isfinite(last)])) if np.isfinite(last).any() else hi / 10
    return st.log_targets(min(lo, hi / 1.001), hi, n)


def ecdf_figure(curves, targets, path, title):
    """Fixed-target ECDF: fraction of (run, target) pairs reached against evaluations."""
    fig, ax = _canvas()
    for i, (name, (ev, h)) in enumerate(curves.items()):
        ax.step(
            ev,
            st.fixed_target_ecdf(h, targets),
            where="post",
            color=_colour(name, i),
            lw=1.4,
            ls=_dash(name, i),
            label=name,
        )
    ax.set_xscale("log")
    ax.set_ylim(0, 1)
    ax.set_xlabel("evaluations (NP + NP x generations)")
    ax.set_ylabel("fraction of (run, target) pairs reached")
    ax.set_title(title, fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def gain_figure(gains, mode, path):
    fig, ax = _canvas(6.4, 3.6)
    for name, g in gains.items():
        r = np.where(np.isfinite(g), g, np.nan)
        top = np.nanmax(r) if np.isfinite(r).any() else np.inf
        ax.plot(np.arange(1, r.size + 1), r, lw=1.2, label=f"{name} (max {fmt(top)})")
    ax.axhline(1.0, color="k", ls=":", lw=1.0)
    ax.set_yscale("log")
    ax.set_xlabel("sample k")
    ax.set_ylabel("‖d zmp(k) / d zmp(k-1)‖")
    ax.set_title(f"Closed-loop one-step gain of the best solutions, {mode}", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def chunk_times(v, runs):
    """(K,) seconds per run at each grid generation: the measured chunk ends (driver callback,
    batch time / runs), linear inside a chunk, 0 before the initial population."""
    g = np.array([0] + [p[0] for p in v["progress"]], np.float64)
    t = np.array([0.0] + [p[1] for p in v["progress"]]) / runs
    return np.interp(v["grid"], g, t)


def wall_figure(variants, runs, path, title):
    fig, ax = _canvas()
    for i, (name, v) in enumerate(variants.items()):
        t = chunk_times(v, runs)
        q = st.anytime(v["history"])
        c = _colour(name, i)
        ax.plot(
            t, np.where(np.isfinite(q["median"]), q["median"], np.nan), color=c, lw=1.6, label=name
        )
        ax.fill_between(
            t,
            np.where(np.isfinite(q["q25"]), q["q25"], np.nan),
            np.where(np.isfinite(q["q75"]), q["q75"], np.nan),
            color=c,
            alpha=0.2,
            lw=0,
        )
    ax.set_yscale("log")
    ax.set_xlabel("wall time per run (s): measured at every chunk end, batch time / runs")
    ax.set_ylabel("best-so-far E (cm²): median, IQR")
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def zmp_figure(w, mode, path, title):
    import bipedjax as bj
    from bipedjax import plots

    cfg = bj.Config(accel=mode)
    plots.plot_zmp(bj.rollout(np.asarray(w, np.float32), cfg), cfg, path, title=title)


def figures(out, a, img_dir):
    """File names of every figure (in ``img_dir`` when given, drawn there)."""
    figs = {}
    draw = img_dir is not None
    if draw:
        os.makedirs(img_dir, exist_ok=True)
    path = lambda n: os.path.join(img_dir, n)  # noqa: E731
    for mode, m in out["modes"].items():
        V = {k: v for k, v in m["variants"].items() if v.get("history") is not None}
        curves = {k: (NP + NP * v["grid"], v["history"]) for k, v in V.items()}
        tg = ecdf_targets(curves)
        figs[f"{mode}_targets"] = [float(tg[-1]), float(tg[0]), len(tg)]
        n = figs[f"{mode}_anytime"] = f"anytime_{mode}.png"
        if draw:
            anytime_figure(
                curves, path(n), f"Best-so-far E, {a.seeds} runs each, {MODE_TEXT[mode]}"
            )
        n = figs[f"{mode}_ecdf"] = f"ecdf_{mode}.png"
        if draw:
            ecdf_figure(
                curves,
                tg,
                path(n),
                f"Fixed-target ECDF, {len(tg)} targets log-spaced in "
                f"E [{fmt(tg[-1])}, {fmt(tg[0])}], {MODE_TEXT[mode]}",
            )
        n = figs[f"{mode}_wall"] = f"convergence_{mode}_wall.png"
        if draw:
            wall_figure(
                V, a.seeds, path(n), f"Best E against measured wall time, {MODE_TEXT[mode]}"
            )
        if m.get("long_histories"):
            lh = m["long_histories"]
            curves = {k: (NP + NP * v["grid"], v["history"]) for k, v in lh.items()}
            tg = ecdf_targets(curves)
            figs[f"{mode}_long_targets"] = [float(tg[-1]), float(tg[0]), len(tg)]
            g = max(m["budgets"])
            n = figs[f"{mode}_long_anytime"] = f"anytime_{mode}_{g}.png"
            if draw:
                anytime_figure(
                    curves, path(n), f"Best-so-far E to {g} generations, {MODE_TEXT[mode]}"
                )
            n = figs[f"{mode}_long_ecdf"] = f"ecdf_{mode}_{g}.png"
            if draw:
                ecdf_figure(
                    curves,
                    tg,
                    path(n),
                    f"Fixed-target ECDF to {g} generations, "
                    f"{len(tg)} targets in [{fmt(tg[-1])}, {fmt(tg[0])}], {MODE_TEXT[mode]}",
                )
        n = figs[f"{mode}_gain"] = f"gain_{mode}.png"
        if draw:
            gain_figure({k: v["gain_norm_best"] for k, v in m["variants"].items()}, mode, path(n))
        best_name = min(m["variants"], key=lambda k: np.min(m["variants"][k]["best_f"]))
        v = m["variants"][best_name]
        n = f"zmp_best_{mode}.png"
        figs[f"{mode}_zmp"] = (n, best_name)
        if draw:
            zmp_figure(
                v["best_x"][int(np.argmin(v["best_f"]))],
                mode,
                path(n),
                f"Best solution ({best_name}, E = {fmt(np.min(v['best_f']))}), {mode}",
            )
    return figs


# ----------------------------------------------------------------------------- the document
def scope(a):
    """What the page holds, and whether it is the full study (:data:`FULL_STUDY`)."""
    have = dict(
        seeds=a.seeds,
        generations=a.generations,
        modes=list(a.modes),
        budgets=sorted(g for g in a.budgets if g > a.generations),
        ablations=a.ablations,
    )
    full = all(have[k] == v for k, v in FULL_STUDY.items())
    budgets = [a.generations, *have["budgets"]]
    text = (
        f"**Scope of this page:** {a.seeds} seeds (paired runs) per cell; modes "
        f"{', '.join(a.modes)}; algorithms {', '.join(a.algos)}; budgets "
        + ", ".join(f"{g:,} generations ({evaluations(g):,} evaluations)" for g in budgets)
        + (
            " (DE, EDE" + (" and EDE's ablations" if a.ablations else "") + " beyond the first)"
            if len(budgets) > 1
            else ""
        )
        + "; ablations "
        + ("included" if a.ablations else "not run")
        + "; equal wall clock "
        + (f"{a.race_seconds:g} s" if a.race_seconds > 0 else "not run")
        + "."
    )
    if not full:
        text += (
            " **This is a partial study**, not the full one (31 seeds, fd and ad, 2,000 "
            "generations, budgets 10,000 and 40,000, the ablations: `python "
            "benchmarks/study.py --ablations`)."
        )
    return text


def render(raw, bench=None, img_dir=None, bench_json="results/bench/optimizer_wall_time.json"):
    """docs/RESULTS.md from the raw JSON summary (``json.load`` of ``benchmarks/study.py``'s
    output); draws the figures into ``img_dir`` when given (their names do not depend on it)."""
    out = load(raw)
    a = SimpleNamespace(**raw["args"])
    a.runs = a.seeds
    a.bench_json = bench_json
    args = a
    info = out["machine"]
    tests = analyse(out)
    out["figures"] = figures(out, a, img_dir)
    L = []
    L.append("# Results: optimizer quality study and speed")
    L.append("")
    L.append(scope(a))
    L.append("")
    L.append(
        "Every number and figure on this page was written by `benchmarks/study.py`"
        + (" (and the speed section by `benchmarks/optimizer_wall_time.py`)" if bench else "")
        + "; do not edit by hand, rerun:"
    )
    L.append("")
    L.append("```")
    L.append("python " + " ".join(shlex.quote(s) for s in a.argv))
    L.append("```")
    L.append("")
    L.append(
        f"Machine: {info.get('cpu')}, {info['cpus']} CPU cores, JAX device `{info['jax_device']}` "
        f"({info['jax_backend']}); {info['platform']}. Started {info['started']}; the study took "
        f"{info['study_s'] / 60:.1f} min. Load average (1 min) {info['loadavg_start'][0]:.2f} at "
        "the start, "
        f"{info['loadavg_end'][0]:.2f} at the end: the machine was shared with other jobs, so wall "
        "times are noisy (compare ratios measured in one run, not absolute seconds)."
    )
    L.append("")
    L.append(
        "Versions: "
        + ", ".join(
            f"{k} {info[k]}"
            for k in ("python", "jax", "jaxlib", "numpy", "scipy", "optax", "mujoco", "bipedjax")
            if info.get(k)
        )
        + f"; git {info.get('git')}."
    )
    L.append("")
    L.append(
        f"Set-up (MODEL.md §8): NP = {NP}, D = {D}, weights in [-{BOUND:g}, {BOUND:g}]^{D}, "
        f"{a.runs} independent runs per algorithm and mode, {a.generations} generations "
        f"({NP} + {a.generations} x {NP} = {NP + NP * a.generations} evaluations per run). DE: "
        "rand/1/bin, "
        "F = 0.38, CR = 0.88; EDE: paper Table 1-2 (F ~ U[0.3, 1], CR ~ U[0.6, 1], threshold "
        "1e-4); "
        "SHADE: Tanabe & Fukunaga 2013. Budgets are counted in evaluations, NP + NP x "
        "generations (the initial population included). The runs of one algorithm and mode are "
        "one batched "
        "program (`bipedjax.runner.run`); wall time per run = batch time / runs, compile "
        f"excluded (reported apart); runs spread over {a.devices or len(info['local_devices'])} "
        f"of the local devices {', '.join(info['local_devices'])}. "
        '"+adam": `optimizers.polish.adam` from each run\'s best, '
        f"{a.polish_steps} steps, learning rate {a.polish_lr:g}, gradient norm clipped at "
        f"{a.polish_max_grad_norm:g}; its wall time adds the median polish time. Seeds, **paired "
        "by "
        f"design**: run r (0-based) of every algorithm, variant and mode uses seed "
        f"`{out['seeding']['seed_base']} + r`, so run r of DE, EDE, SHADE and every EDE ablation "
        "starts from the same initial population (the driver draws it from the seed alone), and "
        "the +adam run r starts from run r's best: tests between them pair run r with run r "
        "(Wilcoxon signed-rank). JAX persistent compilation cache: "
        + (
            f"on (`{a.cache_dir}`), so a compile time may be a cache load."
            if a.cache_dir
            else "off."
        )
    )
    L.append("")
    L.append(
        "**Not the paper's model.** The paper's E (Tables 3-4) is not the same function as "
        "this package's E, so the numbers below are analogues, not reproductions: the paper "
        "leaves the geometry, the inverse kinematics and the NARX input and output scalings to "
        "its reference [18], and this package fills them in from MODEL.md (a reconstruction: "
        "sigmoid outputs scaled to fixed bounds, Y_land read as 1.0 cm, periodic-spline "
        'reference, no double support, ZMP accelerations by "fd" or "ad"). The paper\'s own '
        "best weights (Table 5) are not an optimum here (see Baselines). The paper's times are "
        "MATLAB 2020b runs on a 2 x 16-core Xeon server, one run at a time; ours are batched "
        "JAX programs on the machine above."
    )
    L.append("")
    summary_at = len(L)

    for mode, m in out["modes"].items():
        V = m["variants"]
        names = list(V)
        L.append(f"## Mode {MODE_TEXT[mode]}")
        L.append("")
        # Table 3
        L.append(
            f"### Table 3 analogue: E of each run (cm²) after {evaluations(a.generations):,} "
            f"evaluations, {mode}"
        )
        L.append("")
        hdr = ["run"] + names + ["paper DE", "paper EDE"]
        rows = []
        for r in range(a.runs):
            row = [str(r + 1)] + [fmt(V[n]["best_f"][r]) for n in names]
            row += [
                fmt(PAPER_TABLE3["DE"][r]) if r < 10 else "",
                fmt(PAPER_TABLE3["EDE"][r]) if r < 10 else "",
            ]
            rows.append(row)
        rows.append(
            ["mean"]
            + [fmt(summarize(V[n]["best_f"])["mean"]) for n in names]
            + [fmt(np.mean(PAPER_TABLE3["DE"])), fmt(np.mean(PAPER_TABLE3["EDE"]))]
        )
        L.append(table(hdr, rows))
        L.append("")
        # Table 4
        L.append(f"### Table 4 analogue, {mode}")
        L.append("")
        hdr = [
            "algorithm",
            "best (cm²)",
            "worst (cm²)",
            "mean (cm²)",
            "median (cm²)",
            "variance (cm⁴)",
            "finite runs",
            "evaluations / run",
            "wall time / run (s)",
            "compile (s)",
        ]
        rows = []
        for n in names:
            v, s = V[n], summarize(V[n]["best_f"])
            ev = f"{int(v['evaluations'][0])}" + (
                f" + {v['polish_steps']} gradient steps" if "parent" in v else ""
            )
            comp = fmt(v["compile_s"], 3) if "compile_s" in v else "-"
            rows.append(
                [
                    n,
                    fmt(s["best"]),
                    fmt(s["worst"]),
                    fmt(s["mean"]),
                    fmt(np.median(v["best_f"])),
                    fmt(s["variance"]),
                    f"{s['finite']}/{s['n']}",
                    ev,
                    fmt(v["wall_per_run_s"], 3),
                    comp,
                ]
            )
        for n, p in PAPER_TABLE4.items():
            rows.append(
                [
                    f"paper {n}",
                    fmt(p["best"]),
                    fmt(p["worst"]),
                    fmt(p["mean"]),
                    fmt(np.median(PAPER_TABLE3[n])),
                    fmt(p["variance"]),
                    "10/10",
                    f"{PAPER_EVALUATIONS}",
                    fmt(p["time_s"], 5),
                    "-",
                ]
            )
        L.append(table(hdr, rows))
        L.append("")
        L.append(
            "Variance is the sample variance (ddof = 1), as the paper's Table 4 (its variances "
            "are those of its Table 3 columns with ddof = 1). +inf is an exploded closed loop."
        )
        L.append("")
        # rank tests: the whole table one family
        L.append(f"### Paired rank tests, {mode}: every pair, Holm over the whole table")
        L.append("")
        L.append(
            f"Final E after {a.generations:,} generations ({evaluations(a.generations):,} "
            f"evaluations per run; +adam: plus {a.polish_steps} gradient steps), {a.runs} "
            "paired runs each. " + TEST_NOTE
        )
        L.append("")
        fam = tests[mode]["rank"]
        pol = [n for n in names if n.endswith("+adam")]
        L.append(table(["A", "B"] + TEST_HEADER, test_rows(fam)))
        L.append("")
        m["tests"] = fam
        ede_de = next((t for t in fam if {t["a"], t["b"]} == {"de", "ede"}), None)
        if ede_de is not None:
            p_ede_lower = ede_de["p_less"] if ede_de["a"] == "ede" else ede_de["p_greater"]
            sig = ede_de["p_holm"] < ALPHA
            claim = (
                "a measured claim: EDE's final E is lower than DE's"
                if sig and p_ede_lower < 0.5
                else (
                    "a measured non-claim: DE's final E is lower than EDE's"
                    if sig
                    else "a measured non-claim: no significant difference between EDE and DE"
                )
            )
            L.append(
                f'"EDE beats DE" in {mode} at {evaluations(a.generations):,} evaluations: '
                f"Wilcoxon p = {fmt_p(ede_de['p_two_sided'])} (Holm over the table's "
                f"{_n(len(fam), 'test')}: {fmt_p(ede_de['p_holm'])}), one-sided p (EDE lower) = "
                f"{fmt_p(p_ede_lower)}, {a.runs} paired runs: {claim} at α = {ALPHA:g}."
            )
            L.append("")
        if pol:
            L.append(
                "Effect of the polish (paired: each +adam run starts from its parent run's best, "
                "so it is never worse; the rank test above compares the polished variants among "
                "themselves):"
            )
            L.append("")
            rows = []
            for n in pol:
                par = V[n]["parent"]
                before, after = V[par]["best_f"], V[n]["best_f"]
                fin = np.isfinite(before) & np.isfinite(after)
                rel = np.where(fin, (before - after) / np.where(before == 0, 1, before), np.nan)
                rows.append(
                    [
                        n,
                        f"{int(np.sum(after < before))}/{a.runs}",
                        fmt(np.nanmedian(rel) * 100 if fin.any() else np.nan, 3),
                        fmt(np.nanmax(rel) * 100 if fin.any() else np.nan, 3),
                        f"{int(np.sum(V[n]['rejected']))}",
                        fmt(np.median(V[n]["polish_s"]), 3),
                    ]
                )
            L.append(
                table(
                    [
                        "variant",
                        "runs improved",
                        "median improvement (%)",
                        "largest improvement (%)",
                        "rejected (non-finite) steps, all runs",
                        "polish time / run (s)",
                    ],
                    rows,
                )
            )
            L.append("")
        # baselines
        b = m["baselines"]
        best_name = min(names, key=lambda k: np.min(V[k]["best_f"]))
        best_e = float(np.min(V[best_name]["best_f"]))
        cgb = b["constant_gait"]
        L.append(f"### Baselines: what the NARX buys, {mode}")
        L.append("")
        p = cgb["p"]
        rows = [
            ["best trained NARX (" + best_name + ")", fmt(best_e), "-"],
            [
                "best constant gait, no network (S, H, h, n) = ("
                + ", ".join(fmt(v) for v in p)
                + ") cm",
                fmt(cgb["energy"]),
                f"{cgb['evaluations']} evaluations",
            ],
            ["constant gait at the box centre", fmt(cgb["centre_energy"]), "-"],
            ["paper's Table 5 weights in this model", fmt(b["paper_table5"]), "-"],
        ]
        L.append(table(["solution", "E (cm²)", "cost"], rows))
        L.append("")
        ratio = cgb["energy"] / best_e if best_e > 0 else np.inf
        med = {n: float(np.median(V[n]["best_f"])) for n in names}
        beat = [n for n in names if med[n] < cgb["energy"]]
        L.append(
            f"The best constant gait (V = 0, W = 0, the four output biases chosen by a "
            f"{a.const_grid}^4 grid and a {a.const_generations}-generation DE: "
            "`analysis.best_constant_gait`) reaches E = "
            + fmt(cgb["energy"])
            + f"; the best trained network is {fmt(ratio, 3)} times lower. Variants whose median "
            "run "
            "beats the constant gait: " + (", ".join(beat) if beat else "none") + "."
        )
        L.append("")
        # gain
        L.append(f"### Closed-loop gain of the solutions, {mode}")
        L.append("")
        L.append(
            "For every run's final weights: J_k = d zmp(k) / d zmp(k-1) (2 x 2) of one NARX step + "
            "gait + ZMP along the weights' own rollout, by forward-mode autodiff "
            "(`analysis.closed_loop_gain`; in fd the executed history P(k-1), P(k-2) is held, so "
            "the 1/dt² of the backward difference is in J_k). Reported: max over k of the spectral "
            "radius ρ and of the norm ‖J_k‖ (largest singular value), the number of samples with "
            "‖J_k‖ > 1 and the norm of the chained product, each as median and largest "
            "value over the runs. max_k ‖J_k‖ < 1: the linearised one-step map contracts all along "
            "the rollout; max_k ρ < 1 is the weaker frozen-time test. In fd the loop also feeds "
            "zmp(k-2) and zmp(k-3) through the executed history; that part is not in J_k."
        )
        L.append("")
        rows = []
        for n in names:
            r_, nn = V[n]["gain_max_radius"], V[n]["gain_max_norm"]
            ab, amp, gr = V[n]["gain_above_one"], V[n]["gain_log10_amp"], V[n]["gain_log10_growth"]
            rows.append(
                [
                    n,
                    fmt(np.median(r_)),
                    fmt(np.max(r_)),
                    f"{int(np.sum(r_ < 1))}/{r_.size}",
                    fmt(np.median(nn)),
                    fmt(np.max(nn)),
                    f"{int(np.sum(nn < 1))}/{nn.size}",
                    fmt(np.median(ab)),
                    fmt(np.max(ab)),
                    fmt(np.median(gr), 3),
                    fmt(np.max(gr), 3),
                    fmt(np.median(amp), 3),
                ]
            )
        L.append(
            table(
                [
                    "variant",
                    "median max_k ρ",
                    "largest max_k ρ",
                    "runs with ρ < 1",
                    "median max_k ‖J‖",
                    "largest max_k ‖J‖",
                    "runs with ‖J‖ < 1",
                    "median #k with ‖J_k‖ > 1",
                    "largest #k",
                    "median worst-window log10 growth",
                    "largest worst-window log10 growth",
                    "median log10 ‖J_N-1 ⋯ J_1‖",
                ],
                rows,
            )
        )
        L.append("")
        L.append(
            f"#k: of the {out['model']['n_samples'] - 1} samples, how many have ‖J_k‖ > 1. Worst "
            "window: "
            "max over i <= j of log10 ‖J_j ⋯ J_i‖, the most a perturbation entering the loop at "
            "any "
            "sample is amplified by any later one when the one-step maps are chained. "
            "log10 ‖J_N-1 ⋯ J_1‖: the same over the whole step, for a perturbation of zmp(0) "
            "(negative: it decays). In ad the chained maps are exactly the closed loop's "
            "derivative. "
            "The NARX outputs are sigmoids into the parameter box, so a growing perturbation "
            "saturates: a positive growth with a finite E means the step is sensitive (float32 "
            "round-off is amplified by that factor), not that it diverges."
        )
        L.append("")
        f = out["figures"]
        L.append(f"![gain {mode}](img/{f[mode + '_gain']})")
        L.append("")
        L.append(f"### Anytime curves and fixed-target ECDFs, {mode}")
        L.append("")
        tg = f[mode + "_targets"]
        L.append(
            f"![anytime {mode}](img/{f[mode + '_anytime']}) "
            f"![ecdf {mode}](img/{f[mode + '_ecdf']}) "
            f"![convergence {mode} wall time](img/{f[mode + '_wall']})"
        )
        L.append("")
        L.append(
            "Left: median (line) and interquartile range (band) over the runs of the best-so-far E "
            "against evaluations (NP + NP x generations; the histories are kept at "
            f"{len(V[names[0]]['grid']) if V[names[0]].get('grid') is not None else 0} "
            "log-spaced generations). Middle: fixed-target ECDF, the fraction of (run, target) "
            f"pairs whose best-so-far E has reached the target, for {tg[2]} targets log-spaced in "
            f"E from {fmt(tg[1])} (the median initial E) down to {fmt(tg[0])} (the lowest final E "
            "of the figure), as COCO draws runtime ECDFs. Right: the same median and IQR against "
            "the wall time the driver's callback measured at the end of every chunk of "
            f"{a.chunk} generations (batch time / runs), linear within a chunk; compile excluded."
        )
        L.append("")
        if m.get("budgets"):
            L.extend(budget_section(m, a, tests[mode], f))
        if m.get("ablations") and m.get("budgets"):
            L.extend(ablation_section(m, a, tests[mode]))
        L.append("")
        zname, zbest = f[mode + "_zmp"]
        L.append(f"![zmp {mode}](img/{zname})")
        L.append("")
        L.append(
            f"ZMP of the best {mode} solution ({zbest}) against the reference (cf. paper Fig. 7)."
        )
        L.append("")

    L.extend(paper_section(tests))
    # cross-evaluation
    L.append("## Cross-evaluation: does a gait tuned in one mode survive the other?")
    L.append("")
    L.append(
        "The best run of each variant, evaluated in both modes (E) with its loop gain there "
        "(max over k of ρ and ‖J_k‖, and the worst-window growth defined above)."
    )
    L.append("")
    hdr = (
        ["variant", "trained in"]
        + [f"E in {m2}" for m2 in args.modes]
        + [f"max ρ in {m2}" for m2 in args.modes]
        + [f"max ‖J‖ in {m2}" for m2 in args.modes]
        + [f"worst-window log10 growth in {m2}" for m2 in args.modes]
    )
    rows = []
    for r in out["cross"]:
        rows.append(
            [r["variant"], r["trained"]]
            + [fmt(r["E"][m2]) for m2 in args.modes]
            + [fmt(r["gain_radius"][m2]) for m2 in args.modes]
            + [fmt(r["gain_norm"][m2]) for m2 in args.modes]
            + [fmt(r["gain_log10_growth"][m2], 3) for m2 in args.modes]
        )
    L.append(table(hdr, rows))
    L.append("")
    if "ad" in args.modes and "fd" in args.modes:
        ad_rows = [r for r in out["cross"] if r["trained"] == "ad"]
        fd_rows = [r for r in out["cross"] if r["trained"] == "fd"]
        worse = [r for r in ad_rows if r["E"]["fd"] > 2 * r["E"]["ad"]]
        L.append(
            f"Gaits tuned quasi-statically (ad) whose E in fd is more than twice their E in ad: "
            f"{len(worse)} of {len(ad_rows)}"
            + (" (" + ", ".join(r["variant"] for r in worse) + ")" if worse else "")
            + ". Gaits tuned in fd whose E in ad is more than twice their E in fd: "
            f"{sum(r['E']['ad'] > 2 * r['E']['fd'] for r in fd_rows)} of {len(fd_rows)}."
        )
        L.append("")

    # walk cards
    L.extend(walk_section(out, a))
    if out.get("race"):
        L.extend(race_section(out["race"], a, tests.get("race")))

    # speed
    L.append("## Speed: bipedjax against SciPy and evosax")
    L.append("")
    if bench:
        bm = bench["meta"]
        ba = bm.get("args", {})
        L.append(
            f"From `{a.bench_json}` (written by `benchmarks/optimizer_wall_time.py`, "
            f"accel {ba.get('accel')}, on {bm.get('device_kind')} with {bm.get('cpus')} CPU cores; "
            f"jax {bm.get('jax')}, scipy {bm.get('scipy')}, evosax {bm.get('evosax')}; load "
            "average at "
            f"its end {bm.get('loadavg_end', [float('nan')])[0]:.2f}). Fixed budget: "
            f"{ba.get('generations')} generations, median of {ba.get('repeats')} repeats "
            f"(scipy+numpy: {ba.get('numpy_repeats')}), peers interleaved; compile excluded."
        )
        L.append("")
        rows = [
            [
                r["peer"],
                fmt(r["median_s_per_run"], 4),
                fmt(r["ms_per_generation"], 3),
                fmt(r.get("us_per_evaluation"), 3),
                fmt(r["compile_s"], 3),
                fmt(r["time_ratio_to_ede"], 3),
                fmt(r.get("evaluation_time_ratio_to_ede"), 3),
                fmt(r["median_best_f"]),
            ]
            for r in bench["fixed"]
        ]
        L.append(
            table(
                [
                    "peer",
                    "s / run",
                    "ms / generation",
                    "µs / evaluation",
                    "compile (s)",
                    "time / EDE's",
                    "time per evaluation / EDE's",
                    "median best E",
                ],
                rows,
            )
        )
        L.append("")
        L.append(
            "evosax_cma: evosax `CMA_ES`, population 50, step size 5, mean at a uniform point of "
            "the box, "
            "trials clipped for evaluation with a quadratic penalty outside the box. mutax_de: "
            "`mutax.differential_evolution`, rand1bin, mutation 0.38, recombination 0.88, "
            "deferred, "
            "vectorized, no polish, tol 0; its population is popsize x D, so 76 members, not 50: "
            "compare "
            "it per evaluation (`benchmarks/peers.py`)."
        )
        L.append("")
        for t in bench.get("targets", []):
            L.append(
                f"- target: bipedjax EDE at least {t['target']:g} x faster than {t['peer']}: "
                "measured "
                f"{fmt(t['speedup_of_ede'], 3)} x, {'met' if t['met'] else 'not met'}."
            )
        L.append("")
        if bench.get("in_fitness_units"):
            L.append(
                '"fitness only" is the 1 + G fitness calls alone in a compiled scan, no optimizer. '
                "In units of its time: "
                + ", ".join(f"{k} {fmt(v, 3)}" for k, v in bench["in_fitness_units"].items())
                + ". So an optimizer's cost beyond its fitness calls is what exceeds 1. It is a "
                "reference, not a strict floor: XLA compiles each program whole, and a bipedjax "
                "run can come in slightly under it."
            )
            L.append("")
        if bench.get("race"):
            L.append(
                f"Equal wall clock ({bench['race'][0]['seconds']:g} s per run, compiled programs "
                "warm; "
                f"median over {ba.get('race_seeds')} seeds; the last column charges each peer's "
                "compile "
                "time against the budget):"
            )
            L.append("")
            rows = [
                [
                    r["rank"],
                    r["peer"],
                    int(np.median(r["generations"])),
                    fmt(r["median_best_f"]),
                    fmt(r["median_best_f_incl_compile"]),
                ]
                for r in sorted(bench["race"], key=lambda r: r["rank"])
            ]
            L.append(
                table(["rank", "peer", "generations done", "best E", "best E incl. compile"], rows)
            )
            L.append("")
    else:
        L.append(
            f"`{a.bench_json}` was not found: run `benchmarks/optimizer_wall_time.py` first to "
            "include the speed tables here."
        )
        L.append("")
    L[summary_at:summary_at] = summary_lines(out, a, bench, tests)
    return "\n".join(L) + "\n"


def _card_row(name, c):
    sim = sim_result(c)
    return [
        name,
        fmt(c["E"]),
        fmt(c["zmp_rmse_cm"], 3),
        fmt(c["min_margin_cm"], 3),
        fmt(c["margin_gap_cm"], 3),
        fmt(c["lift_rmse_cm"], 3),
        fmt(c["max_joint_speed_deg_s"], 4),
        fmt(c["max_joint_accel_deg_s2"], 3),
        "yes" if walkable(c) else "no",
        "-" if sim is None else ("yes" if sim["fell"] else "no"),
        "-" if sim is None else f"{sim['steps_completed']}/{sim['steps']}",
        "-" if sim is None or sim["distance_ratio"] is None else fmt(sim["distance_ratio"], 3),
    ]


CARD_HEADER = [
    "gait",
    "E (cm²)",
    "ZMP RMSE (cm)",
    "min margin (cm)",
    "margin gap (cm)",
    "lift RMSE (cm)",
    "max joint speed (deg/s)",
    "max joint accel (deg/s²)",
    "walkable",
    "MuJoCo: fell",
    "steps completed",
    "distance / nominal",
]


def walk_section(out, a):
    L = ["## Walk cards of the best gaits", ""]
    L.append(
        "`bipedjax.study.walk.walk_card(weights, Config(accel=mode))` of the best run of every "
        "variant and of the best constant gait, in the mode it was trained in. A +adam best that "
        "is "
        "bit-equal to its parent's is the same gait and is listed once. Walkable: design's rule, "
        "max "
        "joint speed <= 350 deg/s (a hobby servo) and foot-lift RMSE <= 0.5 cm. Margin: signed "
        "distance "
        "of the ZMP to the support foot's edge (negative: outside); gap: the most it is below the "
        "reference's own margin. MuJoCo: `bipedjax.sim.simulate` of "
        f"{a.sim_steps} steps (docs/SIM.md), position servos playing the joint angles open loop."
    )
    L.append("")
    for mode in out["modes"]:
        rows = []
        for c in out.get("cards", []):
            if c["mode"] != mode:
                continue
            if "same_as" in c:
                rows.append(
                    [c["variant"], f"same gait as {c['same_as']}"] + [""] * (len(CARD_HEADER) - 2)
                )
            elif "error" in c:
                rows.append(
                    [c["variant"], "not played: " + c["error"]] + [""] * (len(CARD_HEADER) - 2)
                )
            else:
                rows.append(_card_row(c["variant"], c["card"]))
        L.append(f"### {MODE_TEXT[mode]}")
        L.append("")
        L.append(table(CARD_HEADER, rows))
        L.append("")
    return L


RACE_TEXT = {
    "design": "bipedjax design (Adam on E + walk penalties, feedback weights held at 0, with the "
    "spline-trajectory phase distilled back into the networks)",
    "de": "bipedjax DE",
    "ede": "bipedjax EDE",
    "shade": "bipedjax SHADE",
    "cma_es": "evosax CMA_ES (NP 50, step size 5, clipped + quadratic penalty)",
    "mutax_de": "mutax differential_evolution (rand1bin, NP 76 = popsize 1 x D)",
}


def race_section(rc, a, fam=None):
    L = [
        f"## Equal wall clock: design against the optimizers, fd, {a.runs} runs in "
        f"{a.race_seconds:g} s",
        "",
    ]
    L.append(
        f"Every contender gets the same {a.race_seconds:g} s of wall time for all its {a.runs} "
        "runs "
        "together, after its programs were compiled (compile times apart below). bipedjax DE / "
        "EDE / "
        "SHADE: the runs batched, chunks of "
        f"{a.chunk} generations until the budget is spent; evosax CMA-ES: the runs vmapped, "
        "likewise; "
        "mutax: one run after another, each with the generations its measured speed fits into "
        "budget / runs (it has no callback); design: `bipedjax.study.design.design(config, runs, "
        "budget_s)` (its best-constant-gait start is inside its budget; it checks the budget "
        "after every "
        "chunk of Adam steps; only its first phase's program is compiled beforehand, so the "
        "compiles of its trajectory and distil phases, a few seconds, are inside its budget). "
        "Seeds: contender j (in the order below), run r: `50000 + 1000 j + r`. "
        "E is the paper's E (eq. 11) in fd for every contender; design optimises E + P (walk "
        "penalties), the others E alone. Walkable: design's rule (joint speed <= 350 deg/s, lift "
        "RMSE <= 0.5 cm) on each run's best gait."
    )
    L.append("")
    rows = []
    for n, r in rc.items():
        f = r["best_f"]
        spd = [c["max_joint_speed_deg_s"] for c in r["cards"]]
        spd = [x for x in spd if x is not None]
        rows.append(
            [
                RACE_TEXT.get(n, n),
                fmt(r["wall_s"], 3),
                fmt(r["compile_s"], 3),
                f"{int(np.median(r['generations']))}"
                + (
                    " steps x " + str(r["pop_size"]) + " starts"
                    if n == "design"
                    else f" x NP {r['pop_size']}"
                ),
                f"{int(r['evaluations_per_run']):,}",
                fmt(np.median(f)),
                fmt(np.min(f)),
                fmt(np.max(f)),
                f"{sum(walkable(c) for c in r['cards'])}/{len(r['cards'])}",
                fmt(np.median(spd), 4) if spd else "-",
            ]
        )
    L.append(
        table(
            [
                "contender",
                "wall s (all runs)",
                "compile (s)",
                "generations / run",
                "evaluations / run (design: gradient steps x starts)",
                "median E",
                "best E",
                "worst E",
                "walkable runs",
                "median max joint speed (deg/s)",
            ],
            rows,
        )
    )
    L.append("")
    over = [
        f"{n} by {r['wall_s'] - a.race_seconds:.1f} s"
        for n, r in rc.items()
        if r["wall_s"] > 1.1 * a.race_seconds
    ]
    if over:
        L.append(
            "Over the budget by more than 10%: "
            + ", ".join(over)
            + " (a last chunk that ran long, or "
            "a program compiled inside the budget; its generations are then fewer than a warm "
            "run's)."
        )
        L.append("")
    if fam:
        L.append(
            "Each contender against bipedjax EDE on the paper E of its runs (independent: the "
            "contenders draw their starts differently), Mann-Whitney, Holm over the table. "
            "Evaluations differ by contender (they share the wall clock, not the budget). "
            + TEST_NOTE
        )
        L.append("")
        L.append(table(["A", "B"] + TEST_HEADER, test_rows(fam)))
        L.append("")
    L.append("Walk card of each contender's best run (lowest paper E):")
    L.append("")
    L.append(table(CARD_HEADER, [_card_row(n, r["best_card"]) for n, r in rc.items()]))
    L.append("")
    return L


def budget_section(m, a, tests, f):
    fam = tests["budgets"]
    gens = [t["generations"] for t in fam]
    L = [
        f"### DE against EDE at {', '.join(f'{evaluations(g):,}' for g in gens)} evaluations "
        f"({', '.join(f'{g:,}' for g in gens)} generations), fd",
        "",
    ]
    L.append(
        f"The {a.runs} paired runs of each algorithm above (NP {NP}), continued from their "
        "checkpoints (the driver continues a checkpoint bit for bit as one uninterrupted run, so "
        "each budget's runs are the same runs, longer). A = EDE, B = DE; the family is the "
        f"{len(fam)} budgets (the same runs, so the tests are dependent; Holm holds under any "
        "dependence). " + TEST_NOTE + " Local search: generations EDE ran in best/x mode "
        "(delta <= threshold), `ede.local_generations(state)`."
    )
    L.append("")
    rows = []
    for t in fam:
        g = t["generations"]
        b = m["budgets"][g]
        loc = b["ede"].get("local_generations")
        row = test_rows([t], lambda t: [f"{evaluations(g):,}", f"{g:,}"])[0]
        rows.append(
            row
            + [
                "-" if loc is None else _local(loc, g),
                fmt(b["de"]["batch_s"] / a.runs, 3),
                fmt(b["ede"]["batch_s"] / a.runs, 3),
            ]
        )
    L.append(
        table(
            ["evaluations", "generations"]
            + TEST_HEADER
            + [
                "EDE local generations: median (min, max), runs with any",
                "DE s / run",
                "EDE s / run",
            ],
            rows,
        )
    )
    L.append("")
    if f.get("fd_long_anytime"):
        tg = f["fd_long_targets"]
        L.append(
            f"![anytime fd long](img/{f['fd_long_anytime']}) ![ecdf fd "
            f"long](img/{f['fd_long_ecdf']})"
        )
        L.append("")
        L.append(
            f"The same runs to {max(gens):,} generations (DE, EDE"
            + (" and EDE's ablations" if m.get("ablations") else "")
            + "): median and IQR of the "
            f"best-so-far E, and the fixed-target ECDF of {tg[2]} targets log-spaced in E from "
            f"{fmt(tg[1])} down to {fmt(tg[0])}."
        )
        L.append("")
    return L


def _n(k, word):
    return f"{k} {word}" + ("" if k == 1 else "s")


def _local(loc, g):
    loc = np.asarray(loc)
    return (
        f"{fmt(np.median(loc))} ({int(np.min(loc))}, {int(np.max(loc))}), "
        f"{int(np.sum(loc > 0))}/{loc.size}"
    )


def ablation_section(m, a, tests):
    fam = tests["ablations"]
    L = ["### EDE's ablations, fd", ""]
    L.append(
        "Each ablation changes one part of EDE (`bipedjax.optimizers.ede`: the continuous ones "
        "are `Params` data, the discrete ones `ede.variant`) and is run with the same "
        f"{a.runs} seeds as EDE, so the same initial populations and random numbers: A = the "
        "ablation, B = EDE as published here (Table 2 ranges F ~ U[0.3, 1], CR ~ U[0.6, 1], "
        "threshold 1e-4, the one-or-two-differences draw per individual). No threshold switch: "
        "every generation global (rand/x). Threshold 1e-3: §3's preferred value. Table 1: the "
        "pseudo-code's F ~ U[0.4, 1], CR ~ U[0.7, 1]. Form per generation: the `rand > 0.3` "
        "draw that picks one or two differences made once per generation for the whole "
        f"population. The family is all {len(fam)} comparisons of this table. " + TEST_NOTE
    )
    L.append("")
    rows = []
    for t in fam:
        g = t["generations"]
        b = m["budgets"][g]
        loc = b[t["a"]].get("local_generations")
        rows.append(
            test_rows([t], lambda t: [t["a"], f"{evaluations(g):,}"])[0]
            + [
                "-" if loc is None else _local(loc, g),
                "-"
                if b["ede"].get("local_generations") is None
                else _local(b["ede"]["local_generations"], g),
            ]
        )
    L.append(
        table(
            ["A (ablation)", "evaluations"]
            + TEST_HEADER
            + ["A local generations: median (min, max), runs with any", "EDE local generations"],
            rows,
        )
    )
    L.append("")
    L.append(
        "How often each mode runs: local generations are those in best/x search "
        "(delta <= threshold), the rest are global (rand/x); the one-or-two-differences form "
        "is drawn with P(two) = switch = 0.3 per member (or per generation)."
    )
    L.append("")
    return L


def paper_section(tests):
    fam = tests["paper"]
    mw, welch = fam
    by_index, raw_w = tests["paper_by_index"], tests["paper_raw_welch"]
    L = ["## The paper's Table 3 and 4 through the same tests", ""]
    L.append(
        "The paper reports the 10 final E of each algorithm (Table 3) and their summaries (Table "
        "4). Its runs are independent samples (it does not say that run i of DE and of EDE share "
        "anything), so the per-run values take the Mann-Whitney U test with A12 and the "
        "Hodges-Lehmann shift; a table of means and variances supports Welch's t test (which "
        "assumes near-normal means; with n = 10 and DE's skewed values, a weaker basis than the "
        "rank test). The family is these two tests. Note: run 2 of DE and of EDE have the same "
        "value, 353.814; pairing runs by index (a Wilcoxon test) is shown apart as a "
        "sensitivity check, not as a claim."
    )
    L.append("")
    L.append(
        table(
            ["A", "B", "source"] + TEST_HEADER,
            test_rows([mw], lambda t: [t["a"], t["b"], t["source"]]),
        )
    )
    L.append("")
    L.append(
        table(
            ["A", "B", "source", "test", "t", "df", "p", "p (Holm)"],
            [
                [
                    welch["a"],
                    welch["b"],
                    welch["source"],
                    welch["test"],
                    fmt(welch["t"]),
                    fmt(welch["df"]),
                    fmt_p(welch["p_two_sided"]),
                    fmt_p(welch["p_holm"]),
                ]
            ],
        )
    )
    L.append("")
    L.append(
        f"Welch from Table 3's own values: t = {fmt(raw_w['t'])}, p = "
        f"{fmt_p(raw_w['p_two_sided'])} "
        "(the published summaries reproduce it up to their rounding). Paired by index "
        f"(sensitivity): Wilcoxon p = {fmt_p(by_index['p_two_sided'])}, A12 {by_index['a12']:.2f} "
        f"[{by_index['a12_ci'][0]:.2f}, {by_index['a12_ci'][1]:.2f}]."
    )
    L.append("")
    return L


def summary_lines(out, a, bench, tests):
    """The measured headlines, generated from the same numbers as the tables."""
    S = [
        "## Summary (measured)",
        "",
        "`bipedjax design` against the targets of gaits a robot can play (servo speeds, lift, the "
        "ZMP's margin, MuJoCo), and the frontier where a target is out of reach: "
        "[DESIGN.md](DESIGN.md) (`benchmarks/design_targets.py`).",
        "",
    ]
    for mode, m in out["modes"].items():
        V = m["variants"]
        best_name = min(V, key=lambda k: np.min(V[k]["best_f"]))
        meds = ", ".join(f"{n} {fmt(np.median(V[n]['best_f']))}" for n in V)
        t = next((t for t in tests[mode]["rank"] if {t["a"], t["b"]} == {"de", "ede"}), None)
        S.append(
            f"- **{mode}**: median final E over {a.runs} runs: {meds} cm²; best single run "
            f"{fmt(np.min(V[best_name]['best_f']))} ({best_name})."
        )
        if t is not None:
            p_ede = t["p_less"] if t["a"] == "ede" else t["p_greater"]
            S.append(
                f"  EDE vs DE at {evaluations(a.generations):,} evaluations: Wilcoxon p = "
                f"{fmt_p(t['p_two_sided'])} (Holm over the table: {fmt_p(t['p_holm'])}; one-sided, "
                f"EDE lower: {fmt_p(p_ede)}), A12 {t['a12']:.2f} [{t['a12_ci'][0]:.2f}, "
                f"{t['a12_ci'][1]:.2f}] ({t['a']} lower): {verdict(t['a'], t['b'], t, 'p_holm')}."
            )
        cg = m["baselines"]["constant_gait"]["energy"]
        n_beat = sum(np.median(V[n]["best_f"]) < cg for n in V)
        S.append(
            f"  Best constant gait (no network) E = {fmt(cg)}; variants whose median beats it: "
            f"{n_beat} of {len(V)}. Paper Table 5 weights here: E = "
            f"{fmt(m['baselines']['paper_table5'])}."
        )
        keep = distinct(
            np.concatenate([V[n]["best_x"] for n in V])
        )  # a polish that changed nothing
        rad = np.concatenate([V[n]["gain_max_radius"] for n in V])[keep]
        nrm = np.concatenate([V[n]["gain_max_norm"] for n in V])[keep]
        amp = np.concatenate([V[n]["gain_log10_amp"] for n in V])[keep]
        ab = np.concatenate([V[n]["gain_above_one"] for n in V])[keep]
        gr = np.concatenate([V[n]["gain_log10_growth"] for n in V])[keep]
        S.append(
            f"  Loop gain of the {rad.size} distinct solutions (of "
            f"{sum(V[n]['best_x'].shape[0] for n in V)} "
            "runs; a polish that changed nothing is not another solution): max_k ρ < 1 in "
            f"{int(np.sum(rad < 1))}, "
            f"max_k ‖J‖ < 1 in {int(np.sum(nrm < 1))}; median number of samples with ‖J_k‖ > 1: "
            f"{fmt(np.median(ab))} of {out['model']['n_samples'] - 1}; chained over the step the "
            "one-step "
            f"maps shrink a perturbation of zmp(0) in {int(np.sum(amp < 0))}; the worst window "
            f"amplifies by more than 10x in {int(np.sum(gr > 1))} (median log10 growth "
            f"{fmt(np.median(gr), 3)})."
        )
    if "fd" in out["modes"] and "ad" in out["modes"]:
        ad_rows = [r for r in out["cross"] if r["trained"] == "ad"]
        blow = sum(r["E"]["fd"] > 2 * r["E"]["ad"] for r in ad_rows)
        S.append(
            f"- Cross-evaluation: {blow} of {len(ad_rows)} best ad gaits have more than twice "
            "their "
            "E when executed (fd)."
        )
    for mode, m in out["modes"].items():
        for t in tests[mode].get("budgets", []):
            g = t["generations"]
            loc = m["budgets"][g]["ede"].get("local_generations")
            S.append(
                f"- EDE − DE, {mode}, {evaluations(g):,} evaluations ({g:,} generations): "
                f"Hodges-Lehmann shift {fmt(t['hl'])} cm² (95% [{fmt(t['hl_ci'][0])}, "
                f"{fmt(t['hl_ci'][1])}]), A12 (EDE lower) {t['a12']:.2f} [{t['a12_ci'][0]:.2f}, "
                f"{t['a12_ci'][1]:.2f}], Wilcoxon p = {fmt_p(t['p_two_sided'])} (Holm over the "
                f"{_n(len(tests[mode]['budgets']), 'budget')}: {fmt_p(t['p_holm'])})"
                + (
                    f"; EDE in local (best/x) search for a median {fmt(np.median(loc))} of {g} "
                    "generations"
                    if loc is not None
                    else ""
                )
                + "."
            )
        abl = tests[mode].get("ablations", [])
        if abl:
            sig = [t for t in abl if t["p_holm"] < ALPHA]
            S.append(
                f"- EDE's ablations, {mode}: {len(sig)} of {len(abl)} comparisons with EDE "
                "significant after Holm"
                + (
                    ": "
                    + "; ".join(
                        f"{t['a']} at {evaluations(t['generations']):,} evaluations, A12 "
                        f"{t['a12']:.2f}"
                        for t in sig
                    )
                    if sig
                    else ""
                )
                + "."
            )
    pm = tests["paper"][0]
    S.append(
        f"- The paper's Table 3 (10 runs each, independent): EDE − DE Hodges-Lehmann "
        f"{fmt(pm['hl'])} cm², A12 (EDE lower) {pm['a12']:.2f} [{pm['a12_ci'][0]:.2f}, "
        f"{pm['a12_ci'][1]:.2f}], Mann-Whitney p = {fmt_p(pm['p_two_sided'])} (Holm: "
        f"{fmt_p(pm['p_holm'])}); Welch on Table 4's summaries p = "
        f"{fmt_p(tests['paper'][1]['p_two_sided'])}."
    )
    played = [c for c in out.get("cards", []) if "card" in c and sim_result(c["card"])]
    if played:
        up = sum(not c["card"]["sim"]["fell"] for c in played)
        up_names = [c["variant"] + " " + c["mode"] for c in played if not c["card"]["sim"]["fell"]]
        S.append(
            f"- MuJoCo ({a.sim_steps} steps): {up} of {len(played)} distinct best gaits stay up "
            f"({', '.join(up_names) or 'none'}); "
            f"walkable by design's rule (max joint speed <= 350 deg/s, lift RMSE <= 0.5 cm): "
            f"{sum(walkable(c['card']) for c in out['cards'] if 'card' in c)} of "
            f"{sum('card' in c for c in out['cards'])}."
        )
    if out.get("race"):
        rc = out["race"]
        S.append(
            f"- Equal wall clock, fd, {a.runs} runs in {a.race_seconds:g} s per contender: median "
            "paper E "
            + ", ".join(f"{n} {fmt(np.median(r['best_f']))}" for n, r in rc.items())
            + "; walkable runs: "
            + ", ".join(
                f"{n} {sum(walkable(c) for c in r['cards'])}/{len(r['cards'])}"
                for n, r in rc.items()
            )
            + "."
        )
    if bench:
        for t in bench.get("targets", []):
            S.append(
                f"- Speed target, EDE >= {t['target']:g} x faster than {t['peer']}: "
                f"{fmt(t['speedup_of_ede'], 3)} x, {'met' if t['met'] else 'not met'}."
            )
    S.append("")
    return S


def main(argv=None):
    ap = argparse.ArgumentParser(description="docs/RESULTS.md from benchmarks/study.py's raw JSON")
    ap.add_argument("raw", help="the raw summary (docs/data/results.json)")
    ap.add_argument("--doc", default="docs/RESULTS.md")
    ap.add_argument("--img-dir", default="docs/img", help="figures ('' for none)")
    ap.add_argument("--bench-json", default="results/bench/optimizer_wall_time.json")
    args = ap.parse_args(argv)
    with open(args.raw) as fh:
        raw = json.load(fh)
    bench = None
    if args.bench_json and os.path.exists(args.bench_json):
        with open(args.bench_json) as fh:
            bench = json.load(fh)
    doc = render(raw, bench, img_dir=args.img_dir or None, bench_json=args.bench_json)
    os.makedirs(os.path.dirname(os.path.abspath(args.doc)), exist_ok=True)
    with open(args.doc, "w") as fh:
        fh.write(doc)
    print(f"wrote {args.doc}")


if __name__ == "__main__":
    main()
