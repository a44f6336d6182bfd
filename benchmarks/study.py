"""The quality study: paper Tables 3-4 analogues, rank tests, baselines, loop gain, MuJoCo.

For both ``accel`` modes ("fd": the executed motion, "ad": quasi-static; MODEL.md §4) and for
bipedjax DE, EDE and SHADE (paper §3-4, MODEL.md §8: NP = 50, weights in [-20, 20]^76):

* ``--runs`` independent runs of ``--generations`` generations each, all runs of one
  algorithm and mode batched in one ``bipedjax.optimizers.run`` call (so wall time per run
  = batch time / runs, compile excluded and reported apart), and the gradient-polished
  variants "<algo>+adam": ``optimizers.polish.adam`` (``--polish-steps``) from each run's best
  (through ``bipedjax.fitness_fn``, whose custom VJP differentiates ``bipedjax.fitness``);
* Table 3 / Table 4 analogues (per-run E; best, worst, mean, sample variance, evaluations,
  wall time per run) beside the paper's own numbers;
* Mann-Whitney U tests between every pair (:func:`bipedjax.study.analysis.mann_whitney_u`);
* baselines: the best constant gait (:func:`bipedjax.study.analysis.best_constant_gait`) and the
  paper's Table 5 weights, evaluated in this model;
* cross-evaluation (each mode's best weights in the other mode) and the closed-loop gain of
  every solution (:func:`bipedjax.study.analysis.closed_loop_gain`);
* convergence figures (best E against generations, and against the wall time measured at
  every chunk end by the driver's callback);
* fd, DE and EDE continued from their checkpoints to ``--budgets`` (10,000 and 40,000)
  generations: median difference with a bootstrap 95% interval, Hodges-Lehmann shift,
  Vargha-Delaney A12, Mann-Whitney p (scipy) with Holm's correction over the budgets, and
  EDE's generations in local (best/x) search (``State.global_steps``);
* fd, equal wall clock (``--race-seconds`` for ``--runs`` runs of each contender):
  ``bipedjax.study.design.design`` against bipedjax DE / EDE / SHADE, evosax CMA-ES and
  mutax DE (``benchmarks/peers.py``), in paper E and walk cards;
* the walk card (``bipedjax.study.walk.walk_card``: E, margins, lift RMSE, joint speed and
  acceleration, and the MuJoCo check of ``--sim-steps`` steps) of every distinct best gait.

Writes ``docs/RESULTS.md``, its figures in ``docs/img/`` and the raw numbers as JSON
(``results/study/study.json``). ``--quick`` is a smoke run (3 runs, 60 generations, fewer
polish steps, 2 simulated steps) that writes to ``results/study-quick/`` instead, unless
paths are given. If ``results/bench/optimizer_wall_time.json`` exists (written by
``benchmarks/optimizer_wall_time.py``), its speed tables are copied into the document.

    python benchmarks/study.py [--quick] [--runs 10] [--generations 2000] [--devices N]
        [--budgets 10000 40000] [--race-seconds 60]
"""

from __future__ import annotations

import argparse
import datetime
import inspect
import json
import os
import pickle
import platform
import shlex
import subprocess
import sys
import time
from importlib.metadata import version

import jax
import numpy as np

from bipedjax.xla_setup import configure_cpu
import bipedjax as bj
from bipedjax.study import analysis as an
from bipedjax.runner.files import jsonable
from bipedjax.runner.train import summarize
from bipedjax import optimizers as opt
from bipedjax import plots

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # benchmarks/peers.py

NP, D, BOUND = 50, 76, 20.0
ALGOS = ("de", "ede", "shade")
MODES = ("fd", "ad")
MODE_TEXT = {"fd": "fd (executed motion)", "ad": "ad (quasi-static)"}
ALPHA = 0.05

# Paper (Table 3: E of each of the 10 runs; Table 4: summary; MATLAB 2020b, one run at a time).
PAPER_TABLE3 = {
    "DE": [544.568, 353.814, 436.233, 343.809, 368.244, 406.201, 680.712, 361.987, 540.523, 379.065],
    "EDE": [332.307, 353.814, 332.134, 334.724, 332.480, 342.878, 333.311, 332.442, 336.210, 390.073],
}
PAPER_TABLE4 = {
    "DE": {"best": 343.809, "worst": 680.712, "mean": 441.516, "variance": 1.241e4, "time_s": 17909.2},
    "EDE": {"best": 332.134, "worst": 390.073, "mean": 342.037, "variance": 3.318e2, "time_s": 18479.6},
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


def rank_test(a, b):
    """Two-sided and one-sided (a < b) Mann-Whitney p: exact without ties, else asymptotic."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    ties = np.unique(np.r_[a, b]).size < a.size + b.size
    method = "asymptotic" if ties else "exact"
    two = an.mann_whitney_u(a, b, method=method)
    less = an.mann_whitney_u(a, b, alternative="less", method=method)
    greater = an.mann_whitney_u(a, b, alternative="greater", method=method)
    return {"u": two.statistic, "p_two_sided": two.pvalue, "p_less": less.pvalue,
            "p_greater": greater.pvalue, "method": method}


def verdict(name_a, name_b, t):
    if t["p_two_sided"] >= ALPHA:
        return f"no significant difference at {ALPHA:g}"
    return f"{name_a} lower" if t["p_less"] < t["p_greater"] else f"{name_b} lower"


def machine_info():
    info = {"platform": platform.platform(), "machine": platform.machine(),
            "local_devices": [str(d) for d in jax.local_devices()],
            "python": platform.python_version(), "cpus": os.cpu_count(),
            "jax_device": str(jax.devices()[0]), "jax_backend": jax.default_backend()}
    try:
        with open("/proc/cpuinfo") as fh:
            names = [ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")]
        info["cpu"] = names[0] if names else platform.processor()
    except OSError:
        info["cpu"] = platform.processor()
    for pkg in ("jax", "jaxlib", "numpy", "scipy", "optax", "mujoco", "matplotlib", "bipedjax"):
        try:
            info[pkg] = version(pkg)
        except Exception:  # noqa: BLE001
            info[pkg] = None
    try:
        root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True,
                                text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain"], cwd=root, capture_output=True,
                               text=True, check=True).stdout.strip()
        info["git"] = commit + (" (with uncommitted changes)" if dirty else "")
    except Exception:  # noqa: BLE001
        info["git"] = None
    return info


def _devices_kw(devices):
    if devices is None:
        return {}
    if "devices" not in inspect.signature(opt.run).parameters:
        sys.exit("study.py: --devices needs bipedjax.optimizers.run(..., devices=N); this "
                 "bipedjax has no such argument yet")
    return {"devices": devices}


# ----------------------------------------------------------------------------- the runs
BOX = (np.full(D, -BOUND, np.float32), np.full(D, BOUND, np.float32))


def run_algo(algo, fn, mode_i, algo_i, args, checkpoint=None):
    """R batched runs of one algorithm; returns the numbers and timing.

    ``progress``: (generation, seconds) at the end of every chunk, measured by the driver's
    callback (batch time, all runs), for the wall-clock convergence figure. With
    ``checkpoint`` the final state is kept there, so :func:`longer_budgets` can continue it.
    """
    lo, hi = BOX
    seeds = [10000 * (mode_i + 1) + 1000 * (algo_i + 1) + r for r in range(args.runs)]
    kw = dict(pop_size=NP, seeds=seeds, chunk=args.chunk, **_devices_kw(args.devices))
    t0 = time.perf_counter()
    opt.run(algo, fn, lo, hi, generations=args.chunk, **kw)  # compile (init + one chunk)
    warm = time.perf_counter() - t0
    progress = []
    t0 = time.perf_counter()
    res = opt.run(algo, fn, lo, hi, generations=args.generations, checkpoint=checkpoint,
                  callback=lambda p: progress.append((p.generation, p.elapsed_s)), **kw)
    total = time.perf_counter() - t0
    compile_s = max(warm - total * args.chunk / args.generations, 0.0)
    out = {"seeds": seeds, "best_f": np.asarray(res.best_f, np.float64), "best_x": np.asarray(res.best_x),
           "history": np.asarray(res.history, np.float64), "evaluations": np.asarray(res.evaluations),
           "batch_s": total, "wall_per_run_s": total / args.runs, "compile_s": compile_s,
           "progress": progress}
    if hasattr(res.state, "global_steps"):
        out["global_steps"] = np.asarray(res.state.global_steps)
    return out


def longer_budgets(fn, m, args, ckpts):
    """DE and EDE continued from their ``args.generations`` checkpoints to each budget.

    The driver continues a checkpoint bit for bit as an uninterrupted run, so the runs at
    10,000 generations are the first 10,000 generations of the runs at 40,000, and both
    extend the Table 3 runs. Returns {budget: {algo: {best_f, best_x, global_steps, s}}}.
    """
    lo, hi = BOX
    out = {args.generations: {a: {"best_f": m["variants"][a]["best_f"], "best_x": m["variants"][a]["best_x"],
                                  "global_steps": m["variants"][a].get("global_steps"),
                                  "batch_s": m["variants"][a]["batch_s"]} for a in ckpts}}
    for g in args.budgets:
        if g <= args.generations:
            continue
        out[g] = {}
        for a, ck in ckpts.items():
            v = m["variants"][a]
            t0 = time.perf_counter()
            res = opt.run(a, fn, lo, hi, pop_size=NP, generations=g, seeds=v["seeds"], chunk=args.chunk,
                          checkpoint=ck, resume=True, **_devices_kw(args.devices))
            prev = max(k for k in out if k < g)
            out[g][a] = {"best_f": np.asarray(res.best_f, np.float64), "best_x": np.asarray(res.best_x),
                         "global_steps": (np.asarray(res.state.global_steps)
                                          if hasattr(res.state, "global_steps") else None),
                         "batch_s": out[prev][a]["batch_s"] + time.perf_counter() - t0}
            print(f"[fd] {a} at {g} generations: median E {np.median(out[g][a]['best_f']):.5g} "
                  f"({out[g][a]['batch_s']:.0f} s for the batch so far)", flush=True)
    return out


def holm(ps):
    """Holm-Bonferroni adjusted p-values, in the input order."""
    ps = np.asarray(ps, np.float64)
    order = np.argsort(ps)
    adj = np.empty_like(ps)
    run = 0.0
    for i, j in enumerate(order):
        run = max(run, min(1.0, (ps.size - i) * ps[j]))
        adj[j] = run
    return adj


def shift_stats(a, b, seed=0):
    """a (e.g. EDE) against b (DE), lower E better: median difference a - b with a percentile
    bootstrap 95% interval (``scipy.stats.bootstrap``, 10,000 resamples, each sample resampled
    on its own), the Hodges-Lehmann shift (median of all a_i - b_j), Vargha-Delaney A12 =
    P(a < b) + P(a = b) / 2 (the chance that an a run ends lower; 0.5: no tendency) and the
    Mann-Whitney test (:func:`rank_test`)."""
    from scipy import stats

    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    out = {"median_a": float(np.median(a)), "median_b": float(np.median(b)),
           "median_diff": float(np.median(a) - np.median(b)),
           "hodges_lehmann": float(np.median(a[:, None] - b[None, :])),
           "a12_a_lower": float((np.sum(a[:, None] < b[None, :]) + 0.5 * np.sum(a[:, None] == b[None, :]))
                                / (a.size * b.size))}
    if np.all(np.isfinite(a)) and np.all(np.isfinite(b)):
        ci = stats.bootstrap((a, b), lambda x, y, axis=-1: np.median(x, axis=axis) - np.median(y, axis=axis),
                             n_resamples=10000, confidence_level=0.95, method="percentile",
                             rng=np.random.default_rng(seed)).confidence_interval
        out["ci95"] = [float(ci.low), float(ci.high)]
    else:
        out["ci95"] = [float("nan"), float("nan")]
    out.update(rank_test(a, b))
    return out


def distinct(ws):
    """Indices of the distinct rows of ws (N, D), first occurrence kept (bit-equal rows are one)."""
    seen, keep = set(), []
    for i, w in enumerate(np.asarray(ws, np.float32)):
        k = w.tobytes()
        if k not in seen:
            seen.add(k)
            keep.append(i)
    return keep


# ----------------------------------------------------------------------------- equal wall clock
def _bipedjax_race(algo_name, fn, seeds, budget_s, chunk):
    """R runs of a bipedjax optimizer, chunk by chunk, until budget_s (the driver's programs)."""
    lo, hi = BOX
    algo = opt.get_algorithm(algo_name)
    params = algo.default_params()
    keys = jax.numpy.stack([jax.random.PRNGKey(s) for s in seeds])
    t0 = time.perf_counter()
    states, loop_keys = opt.init_batch(algo, fn, lo, hi, NP, keys, params)
    done = 0
    while True:
        states, loop_keys, _ = opt.run_chunk_batch(algo, fn, lo, hi, NP, states, loop_keys, params, chunk)
        done += chunk
        jax.block_until_ready(states.best_f)
        if time.perf_counter() - t0 >= budget_s:
            break
    return {"best_x": np.asarray(states.best_x), "best_f": np.asarray(states.best_f, np.float64),
            "generations": np.full(len(seeds), done), "pop_size": NP,
            "wall_s": time.perf_counter() - t0}


def race(cfg, fn, args):
    """design, bipedjax DE / EDE / SHADE, evosax CMA-ES and mutax DE: args.runs runs each in
    args.race_seconds seconds (all runs of a contender together), programs compiled first."""
    import peers as outside
    from bipedjax.study import design as dz

    R, B = args.runs, args.race_seconds
    out = {}
    # warm-ups: every contender's programs compiled (and timed) before the clock starts
    t0 = time.perf_counter()
    dz.design(cfg, runs=R, budget_s=1e-3, simulate=False)
    compile_s = {"design": time.perf_counter() - t0}
    for a in ALGOS:
        t0 = time.perf_counter()
        _bipedjax_race(a, fn, [0] * R, 0.0, args.chunk)
        compile_s[a] = time.perf_counter() - t0
    t0 = time.perf_counter()
    outside.cma_es(fn, *BOX, seeds=list(range(R)), pop_size=NP, generations=2 * args.chunk,
                   chunk=args.chunk)  # two chunks: the state out of init and out of a chunk differ in type
    compile_s["cma_es"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    outside.mutax_de(fn, *BOX, seeds=[0], generations=10)
    compile_s["mutax_de"] = time.perf_counter() - t0
    probe = outside.mutax_de(fn, *BOX, seeds=[0], generations=200)
    per_gen = probe["wall_s"] / 200
    for j, name in enumerate(["design", *ALGOS, "cma_es", "mutax_de"]):
        seeds = [50000 + 1000 * j + r for r in range(R)]
        print(f"[race] {name}: {R} runs in {B:g} s", flush=True)
        if name == "design":
            res = dz.design(cfg, runs=R, budget_s=B, seed=seeds[0], simulate=False)
            r = {"best_x": np.asarray([x["best_weights"] for x in res["runs"]], np.float32),
                 "best_f": np.asarray([x["best_fitness"] for x in res["runs"]], np.float64),
                 "generations": np.full(R, res["steps_done"]), "pop_size": res["method"]["starts"],
                 "wall_s": res["wall_s"], "unit": "Adam steps x starts"}
        elif name in ALGOS:
            r = _bipedjax_race(name, fn, seeds, B, args.chunk)
        elif name == "cma_es":
            r = outside.cma_es(fn, *BOX, seeds=seeds, pop_size=NP, budget_s=B, chunk=args.chunk)
        else:
            r = outside.mutax_de(fn, *BOX, seeds=seeds, budget_s=0.97 * B, per_gen_s=per_gen)
        r["compile_s"] = compile_s[name]
        r["evaluations_per_run"] = int(r["pop_size"] * (np.median(r["generations"]) + (name != "design")))
        r["cards"] = [_card(w, cfg, False) for w in r["best_x"]]
        i = int(np.argmin(r["best_f"]))
        r["best_card"] = _card(r["best_x"][i], cfg, args.sim_steps > 0, args.sim_steps)
        out[name] = r
        print(f"[race] {name}: median E {np.median(r['best_f']):.5g}, {r['wall_s']:.1f} s", flush=True)
    return out


def _card(w, cfg, simulate, steps=6):
    from bipedjax.study.walk import walk_card

    c = walk_card(np.asarray(w, np.float32), cfg, simulate="auto" if simulate else False,
                  steps=max(int(steps), 1))
    c.pop("samples", None)
    return c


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


def polish_runs(fn, best_x, args):
    lo, hi = np.full(D, -BOUND, np.float32), np.full(D, BOUND, np.float32)
    opt.polish.adam(fn, best_x[0], lo, hi, steps=args.polish_steps, learning_rate=args.polish_lr,
                    max_grad_norm=args.polish_max_grad_norm)  # compile
    xs, fs, ts, rej = [], [], [], []
    for x0 in best_x:
        t0 = time.perf_counter()
        p = opt.polish.adam(fn, x0, lo, hi, steps=args.polish_steps, learning_rate=args.polish_lr,
                            max_grad_norm=args.polish_max_grad_norm)
        fs.append(float(p.best_f))
        ts.append(time.perf_counter() - t0)
        xs.append(np.asarray(p.best_x))
        rej.append(int(p.rejected))
    return {"best_x": np.stack(xs), "best_f": np.asarray(fs), "polish_s": np.asarray(ts),
            "rejected": np.asarray(rej)}


# ----------------------------------------------------------------------------- figures
def gain_figure(gains, mode, path):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 3.6), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for name, g in gains.items():
        r = np.where(np.isfinite(g.norm), g.norm, np.nan)
        ax.plot(np.arange(1, r.size + 1), r, lw=1.2, label=f"{name} (max {fmt(np.nanmax(r) if np.isfinite(r).any() else np.inf)})")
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
    """(G+1,) seconds per run at each generation: the measured chunk ends (driver callback,
    batch time / runs), linear inside a chunk, 0 before the initial population."""
    g = np.array([0] + [p[0] for p in v["progress"]], np.float64)
    t = np.array([0.0] + [p[1] for p in v["progress"]]) / runs
    return np.interp(np.arange(v["history"].shape[1]), g, t)


def wall_figure(variants, args, path, title):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.0), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for i, (name, v) in enumerate(variants.items()):
        col = {"DE": "tab:blue", "EDE": "tab:red"}.get(name, f"C{i + 2}")
        t = chunk_times(v, args.runs)
        h = np.where(np.isfinite(v["history"]) & (v["history"] > 0), v["history"], np.nan)
        for r in range(h.shape[0]):
            ax.plot(t, h[r], color=col, lw=0.6, ls="--", alpha=0.5)
        ax.plot(t, np.nanmean(h, 0), color=col, lw=2.0, label=name)
    ax.set_yscale("log")
    ax.set_xlabel("wall time per run (s): measured at every chunk end, batch time / runs")
    ax.set_ylabel("best E (cm²)")
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


# ----------------------------------------------------------------------------- the study
def study(args):
    t_start = time.perf_counter()
    info = machine_info()
    info["loadavg_start"] = list(os.getloadavg())
    info["started"] = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
    os.makedirs(args.img_dir, exist_ok=True)
    out = {"args": vars(args), "machine": info, "modes": {}}
    sim = None
    if args.sim_steps > 0:
        try:
            from bipedjax import sim  # noqa: F811
        except Exception as e:  # noqa: BLE001
            print(f"MuJoCo check skipped: {e}")

    import tempfile
    ck_dir = tempfile.mkdtemp(prefix="bipedjax-study-")
    fns = {}
    for mode_i, mode in enumerate(args.modes):
        cfg = bj.Config(accel=mode)
        fn = fns[mode] = bj.fitness_fn(cfg)
        m = {"variants": {}}
        ckpts = {}
        for algo_i, algo in enumerate(args.algos):
            print(f"[{mode}] {algo}: {args.runs} runs x {args.generations} generations", flush=True)
            ck = None
            if mode == "fd" and algo in ("de", "ede") and args.budgets:
                ck = ckpts[algo] = os.path.join(ck_dir, f"{algo}.npz")
            r = run_algo(algo, fn, MODES.index(mode), ALGOS.index(algo), args, checkpoint=ck)
            m["variants"][algo] = r
            print(f"[{mode}] {algo}: median E {np.median(r['best_f']):.5g}, "
                  f"{r['batch_s']:.1f} s for the batch", flush=True)
            if args.polish_steps > 0:
                p = polish_runs(fn, r["best_x"], args)
                m["variants"][algo + "+adam"] = {
                    "best_f": p["best_f"], "best_x": p["best_x"], "evaluations": r["evaluations"],
                    "polish_steps": args.polish_steps, "rejected": p["rejected"],
                    "wall_per_run_s": r["wall_per_run_s"] + float(np.median(p["polish_s"])),
                    "polish_s": p["polish_s"], "parent": algo}
                print(f"[{mode}] {algo}+adam: median E {np.median(p['best_f']):.5g}", flush=True)

        # baselines
        t0 = time.perf_counter()
        cg = an.best_constant_gait(cfg, grid=args.const_grid, generations=args.const_generations)
        paper_e = float(bj.fitness(bj.PAPER_WEIGHTS, cfg))
        m["baselines"] = {"constant_gait": {"p": cg.p.tolist(), "energy": cg.energy,
                                            "centre_energy": cg.centre_energy,
                                            "evaluations": cg.evaluations,
                                            "seconds": time.perf_counter() - t0},
                          "paper_table5": paper_e}
        m["constant_weights"] = cg.weights
        # loop gain of every solution (in its own mode)
        for name, v in m["variants"].items():
            g = an.closed_loop_gain(v["best_x"], cfg)
            v["gain_max_radius"], v["gain_max_norm"] = g.max_radius, g.max_norm
            v["gain_above_one"], v["gain_log10_amp"] = g.above_one, g.log10_amplification
            v["gain_log10_growth"] = g.log10_max_growth
        out["modes"][mode] = m
        print(f"[{mode}] baselines and gains done", flush=True)
        if len(ckpts) == 2:
            m["budgets"] = longer_budgets(fn, m, args, ckpts)
            b = m["budgets"]
            ps = []
            m["budget_tests"] = {}
            for g in sorted(b):
                t = shift_stats(b[g]["ede"]["best_f"], b[g]["de"]["best_f"])
                t["ede_local_generations"] = (None if b[g]["ede"]["global_steps"] is None else
                                              (g - np.asarray(b[g]["ede"]["global_steps"])).tolist())
                m["budget_tests"][g] = t
                ps.append(t["p_two_sided"])
            for g, q in zip(sorted(b), holm(ps)):
                m["budget_tests"][g]["p_holm"] = float(q)

    if "fd" in out["modes"] and args.race_seconds > 0:
        out["race"] = race(bj.Config(accel="fd"), fns["fd"], args)

    # cross-evaluation and gain in the other mode, best solution of each variant
    cross = []
    for mode, m in out["modes"].items():
        for name, v in m["variants"].items():
            i = int(np.argmin(v["best_f"]))
            w = v["best_x"][i]
            row = {"variant": name, "trained": mode, "run": i, "E": {}, "gain_radius": {}, "gain_norm": {},
                   "gain_log10_amp": {}, "gain_log10_growth": {}}
            ev = an.cross_evaluate(np.broadcast_to(w, (16, D)), modes=args.modes)
            for other in args.modes:
                row["E"][other] = float(ev[other][0])
                g = an.closed_loop_gain(w, bj.Config(accel=other))
                row["gain_radius"][other] = float(g.max_radius)
                row["gain_norm"][other] = float(g.max_norm)
                row["gain_log10_amp"][other] = float(g.log10_amplification)
                row["gain_log10_growth"][other] = float(g.log10_max_growth)
            cross.append(row)
    out["cross"] = cross
    print("cross-evaluation done", flush=True)

    # walk cards (with the MuJoCo check) of every distinct best gait
    cards = []
    for mode, m in out["modes"].items():
        cfg = bj.Config(accel=mode)
        cands = [(n, v["best_x"][int(np.argmin(v["best_f"]))]) for n, v in m["variants"].items()]
        cands.append(("constant gait", np.asarray(m["constant_weights"], np.float32)))
        seen = {}
        for name, w in cands:
            key = np.asarray(w, np.float32).tobytes()
            if key in seen:  # a polish that changed nothing: the same gait, not another one
                cards.append({"variant": name, "mode": mode, "same_as": seen[key]})
                continue
            seen[key] = name
            t0 = time.perf_counter()
            try:
                c = _card(w, cfg, sim is not None and args.sim_steps > 0, args.sim_steps)
            except Exception as e:  # noqa: BLE001 - an exploded rollout cannot be played
                cards.append({"variant": name, "mode": mode, "error": f"{type(e).__name__}: {e}"})
                continue
            cards.append({"variant": name, "mode": mode, "card": c, "seconds": time.perf_counter() - t0})
            sm = sim_result(c)
            print(f"walk card {mode} {name}: E {c['E']}, max speed {c['max_joint_speed_deg_s']}"
                  + (f", fell={sm['fell']}" if sm else ""), flush=True)
    out["cards"] = cards

    # figures
    figs = {}
    for mode, m in out["modes"].items():
        hist = {k.upper(): v["history"] for k, v in m["variants"].items() if "history" in v}
        name = f"convergence_{mode}_generation.png"
        plots.plot_convergence(hist, os.path.join(args.img_dir, name), x="generation",
                               title=f"Best E, {args.runs} runs each, {MODE_TEXT[mode]}")
        figs[f"{mode}_generation"] = name
        name = f"convergence_{mode}_wall.png"
        wall_figure({k.upper(): v for k, v in m["variants"].items() if "history" in v}, args,
                    os.path.join(args.img_dir, name), f"Best E against measured wall time, {MODE_TEXT[mode]}")
        figs[f"{mode}_wall"] = name
        gains = {}
        cfg = bj.Config(accel=mode)
        for k, v in m["variants"].items():
            gains[k] = an.closed_loop_gain(v["best_x"][int(np.argmin(v["best_f"]))], cfg)
        name = f"gain_{mode}.png"
        gain_figure(gains, mode, os.path.join(args.img_dir, name))
        figs[f"{mode}_gain"] = name
        best_name = min(m["variants"], key=lambda k: np.min(m["variants"][k]["best_f"]))
        v = m["variants"][best_name]
        w = v["best_x"][int(np.argmin(v["best_f"]))]
        name = f"zmp_best_{mode}.png"
        plots.plot_zmp(bj.rollout(w, cfg), cfg, os.path.join(args.img_dir, name),
                       title=f"Best solution ({best_name}, E = {fmt(np.min(v['best_f']))}), {mode}")
        figs[f"{mode}_zmp"] = (name, best_name)
    out["figures"] = figs
    info["loadavg_end"] = list(os.getloadavg())
    info["study_s"] = time.perf_counter() - t_start
    return out


# ----------------------------------------------------------------------------- the document
def render(out, args, bench):
    info, a = out["machine"], args
    L = []
    L.append("# Results: optimizer quality study and speed")
    L.append("")
    L.append("Every number and figure on this page was written by `benchmarks/study.py`"
             + (" (and the speed section by `benchmarks/optimizer_wall_time.py`)" if bench else "")
             + "; do not edit by hand, rerun:")
    L.append("")
    L.append("```")
    L.append("python " + " ".join(shlex.quote(s) for s in a.argv))
    L.append("```")
    L.append("")
    L.append(f"Machine: {info.get('cpu')}, {info['cpus']} CPU cores, JAX device `{info['jax_device']}` "
             f"({info['jax_backend']}); {info['platform']}. Started {info['started']}; the study took "
             f"{info['study_s'] / 60:.1f} min. Load average (1 min) {info['loadavg_start'][0]:.2f} at the start, "
             f"{info['loadavg_end'][0]:.2f} at the end: the machine was shared with other jobs, so wall "
             "times are noisy (compare ratios measured in one run, not absolute seconds).")
    L.append("")
    L.append("Versions: " + ", ".join(f"{k} {info[k]}" for k in
                                      ("python", "jax", "jaxlib", "numpy", "scipy", "optax", "mujoco",
                                       "bipedjax") if info.get(k)) + f"; git {info.get('git')}.")
    L.append("")
    L.append(f"Set-up (MODEL.md §8): NP = {NP}, D = {D}, weights in [-{BOUND:g}, {BOUND:g}]^{D}, "
             f"{a.runs} independent runs per algorithm and mode, {a.generations} generations "
             f"({NP} + {a.generations} x {NP} = {NP + NP * a.generations} evaluations per run). DE: rand/1/bin, "
             "F = 0.38, CR = 0.88; EDE: paper Table 1-2 (F ~ U[0.3, 1], CR ~ U[0.6, 1], threshold 1e-4); "
             "SHADE: Tanabe & Fukunaga 2013. The runs of one algorithm and mode are one batched "
             "program (`bipedjax.optimizers.run`); wall time per run = batch time / runs, compile "
             f"excluded (reported apart); runs spread over {a.devices or len(info['local_devices'])} "
             f"of the local devices {', '.join(info['local_devices'])}. \"+adam\": `optimizers.polish.adam` from each run's best, "
             f"{a.polish_steps} steps, learning rate {a.polish_lr:g}, gradient norm clipped at "
             f"{a.polish_max_grad_norm:g}; its wall time adds the median polish time. Seeds: run r of "
             "algorithm j (0-based, in the order de, ede, shade) in mode i uses "
             "`10000 (i + 1) + 1000 (j + 1) + r`. JAX persistent compilation cache: "
             + (f"on (`{a.cache_dir}`), so a compile time may be a cache load." if a.cache_dir else "off."))
    L.append("")
    L.append("**Not the paper's model.** The paper's E (Tables 3-4) is not the same function as "
             "this package's E, so the numbers below are analogues, not reproductions: the paper "
             "leaves the geometry, the inverse kinematics and the NARX input and output scalings to "
             "its reference [18], and this package fills them in from MODEL.md (a reconstruction: "
             "sigmoid outputs scaled to fixed bounds, Y_land read as 1.0 cm, periodic-spline "
             "reference, no double support, ZMP accelerations by \"fd\" or \"ad\"). The paper's own "
             "best weights (Table 5) are not an optimum here (see Baselines). The paper's times are "
             "MATLAB 2020b runs on a 2 x 16-core Xeon server, one run at a time; ours are batched "
             "JAX programs on the machine above.")
    L.append("")
    summary_at = len(L)

    for mode, m in out["modes"].items():
        V = m["variants"]
        names = list(V)
        L.append(f"## Mode {MODE_TEXT[mode]}")
        L.append("")
        # Table 3
        L.append(f"### Table 3 analogue: E of each run (cm²), {mode}")
        L.append("")
        hdr = ["run"] + names + ["paper DE", "paper EDE"]
        rows = []
        for r in range(a.runs):
            row = [str(r + 1)] + [fmt(V[n]["best_f"][r]) for n in names]
            row += [fmt(PAPER_TABLE3["DE"][r]) if r < 10 else "", fmt(PAPER_TABLE3["EDE"][r]) if r < 10 else ""]
            rows.append(row)
        rows.append(["mean"] + [fmt(summarize(V[n]["best_f"])["mean"]) for n in names]
                    + [fmt(np.mean(PAPER_TABLE3["DE"])), fmt(np.mean(PAPER_TABLE3["EDE"]))])
        L.append(table(hdr, rows))
        L.append("")
        # Table 4
        L.append(f"### Table 4 analogue, {mode}")
        L.append("")
        hdr = ["algorithm", "best (cm²)", "worst (cm²)", "mean (cm²)", "median (cm²)", "variance (cm⁴)",
               "finite runs", "evaluations / run", "wall time / run (s)", "compile (s)"]
        rows = []
        for n in names:
            v, s = V[n], summarize(V[n]["best_f"])
            ev = f"{int(v['evaluations'][0])}" + (f" + {v['polish_steps']} gradient steps" if "parent" in v else "")
            comp = fmt(v["compile_s"], 3) if "compile_s" in v else "-"
            rows.append([n, fmt(s["best"]), fmt(s["worst"]), fmt(s["mean"]),
                         fmt(np.median(v["best_f"])), fmt(s["variance"]), f"{s['finite']}/{s['n']}",
                         ev, fmt(v["wall_per_run_s"], 3), comp])
        for n, p in PAPER_TABLE4.items():
            rows.append([f"paper {n}", fmt(p["best"]), fmt(p["worst"]), fmt(p["mean"]),
                         fmt(np.median(PAPER_TABLE3[n])), fmt(p["variance"]), "10/10", "100050",
                         fmt(p["time_s"], 5), "-"])
        L.append(table(hdr, rows))
        L.append("")
        L.append("Variance is the sample variance (ddof = 1), as the paper's Table 4 (its variances "
                 "are those of its Table 3 columns with ddof = 1). +inf is an exploded closed loop.")
        L.append("")
        # rank tests
        L.append(f"### Rank tests (Mann–Whitney U), {mode}")
        L.append("")
        base = [n for n in names if "+" not in n]
        pol = [n for n in names if n.endswith("+adam")]
        hdr = ["A", "B", "median A", "median B", "U (A)", "p two-sided", "p (A < B)", "p (A > B)",
               "method", f"verdict (α = {ALPHA:g})"]
        rows, tests = [], []
        for group in (base, pol):
            for i in range(len(group)):
                for j in range(i + 1, len(group)):
                    x, y = group[i], group[j]
                    t = rank_test(V[x]["best_f"], V[y]["best_f"])
                    t.update(a=x, b=y)
                    tests.append(t)
                    rows.append([x, y, fmt(np.median(V[x]["best_f"])), fmt(np.median(V[y]["best_f"])),
                                 fmt(t["u"]), fmt_p(t["p_two_sided"]), fmt_p(t["p_less"]),
                                 fmt_p(t["p_greater"]), t["method"], verdict(x, y, t)])
        m["tests"] = tests
        L.append(table(hdr, rows))
        L.append("")
        ede_de = next((t for t in tests if {t["a"], t["b"]} == {"de", "ede"}), None)
        if ede_de is not None:
            p_ede_lower = ede_de["p_less"] if ede_de["a"] == "ede" else ede_de["p_greater"]
            claim = ("a measured claim: EDE's final E is lower than DE's" if ede_de["p_two_sided"] < ALPHA
                     and p_ede_lower < 0.5 else
                     ("a measured non-claim: DE's final E is lower than EDE's" if ede_de["p_two_sided"] < ALPHA
                      else "a measured non-claim: no significant difference between EDE and DE"))
            L.append(f"\"EDE beats DE\" in {mode}: two-sided p = {fmt_p(ede_de['p_two_sided'])}, "
                     f"one-sided p (EDE lower) = {fmt_p(p_ede_lower)} with {a.runs} runs each: {claim} "
                     f"at α = {ALPHA:g}.")
            L.append("")
        if pol:
            L.append("Effect of the polish (paired: each +adam run starts from its parent run's best, "
                     "so it is never worse; the rank test above compares the polished variants among "
                     "themselves):")
            L.append("")
            rows = []
            for n in pol:
                par = V[n]["parent"]
                before, after = V[par]["best_f"], V[n]["best_f"]
                fin = np.isfinite(before) & np.isfinite(after)
                rel = np.where(fin, (before - after) / np.where(before == 0, 1, before), np.nan)
                rows.append([n, f"{int(np.sum(after < before))}/{a.runs}",
                             fmt(np.nanmedian(rel) * 100 if fin.any() else np.nan, 3),
                             fmt(np.nanmax(rel) * 100 if fin.any() else np.nan, 3),
                             f"{int(np.sum(V[n]['rejected']))}", fmt(np.median(V[n]["polish_s"]), 3)])
            L.append(table(["variant", "runs improved", "median improvement (%)", "largest improvement (%)",
                            "rejected (non-finite) steps, all runs", "polish time / run (s)"], rows))
            L.append("")
        # baselines
        b = m["baselines"]
        best_name = min(names, key=lambda k: np.min(V[k]["best_f"]))
        best_e = float(np.min(V[best_name]["best_f"]))
        cgb = b["constant_gait"]
        L.append(f"### Baselines: what the NARX buys, {mode}")
        L.append("")
        p = cgb["p"]
        rows = [["best trained NARX (" + best_name + ")", fmt(best_e), "-"],
                ["best constant gait, no network (S, H, h, n) = (" + ", ".join(fmt(v) for v in p) + ") cm",
                 fmt(cgb["energy"]), f"{cgb['evaluations']} evaluations"],
                ["constant gait at the box centre", fmt(cgb["centre_energy"]), "-"],
                ["paper's Table 5 weights in this model", fmt(b["paper_table5"]), "-"]]
        L.append(table(["solution", "E (cm²)", "cost"], rows))
        L.append("")
        ratio = cgb["energy"] / best_e if best_e > 0 else np.inf
        med = {n: float(np.median(V[n]["best_f"])) for n in names}
        beat = [n for n in names if med[n] < cgb["energy"]]
        L.append(f"The best constant gait (V = 0, W = 0, the four output biases chosen by a "
                 f"{a.const_grid}^4 grid and a {a.const_generations}-generation DE: "
                 "`analysis.best_constant_gait`) reaches E = " + fmt(cgb["energy"]) +
                 f"; the best trained network is {fmt(ratio, 3)} times lower. Variants whose median run "
                 "beats the constant gait: " + (", ".join(beat) if beat else "none") + ".")
        L.append("")
        # gain
        L.append(f"### Closed-loop gain of the solutions, {mode}")
        L.append("")
        L.append("For every run's final weights: J_k = d zmp(k) / d zmp(k-1) (2 x 2) of one NARX step + "
                 "gait + ZMP along the weights' own rollout, by forward-mode autodiff "
                 "(`analysis.closed_loop_gain`; in fd the executed history P(k-1), P(k-2) is held, so "
                 "the 1/dt² of the backward difference is in J_k). Reported: max over k of the spectral "
                 "radius ρ and of the norm ‖J_k‖ (largest singular value), the number of samples with "
                 "‖J_k‖ > 1 and the norm of the chained product, each as median and largest "
                 "value over the runs. max_k ‖J_k‖ < 1: the linearised one-step map contracts all along "
                 "the rollout; max_k ρ < 1 is the weaker frozen-time test. In fd the loop also feeds "
                 "zmp(k-2) and zmp(k-3) through the executed history; that part is not in J_k.")
        L.append("")
        rows = []
        for n in names:
            r_, nn = V[n]["gain_max_radius"], V[n]["gain_max_norm"]
            ab, amp, gr = V[n]["gain_above_one"], V[n]["gain_log10_amp"], V[n]["gain_log10_growth"]
            rows.append([n, fmt(np.median(r_)), fmt(np.max(r_)), f"{int(np.sum(r_ < 1))}/{r_.size}",
                         fmt(np.median(nn)), fmt(np.max(nn)), f"{int(np.sum(nn < 1))}/{nn.size}",
                         fmt(np.median(ab)), fmt(np.max(ab)), fmt(np.median(gr), 3), fmt(np.max(gr), 3),
                         fmt(np.median(amp), 3)])
        L.append(table(["variant", "median max_k ρ", "largest max_k ρ", "runs with ρ < 1",
                        "median max_k ‖J‖", "largest max_k ‖J‖", "runs with ‖J‖ < 1",
                        "median #k with ‖J_k‖ > 1", "largest #k", "median worst-window log10 growth",
                        "largest worst-window log10 growth", "median log10 ‖J_N-1 ⋯ J_1‖"], rows))
        L.append("")
        L.append(f"#k: of the {bj.Config().n_samples - 1} samples, how many have ‖J_k‖ > 1. Worst window: "
                 "max over i <= j of log10 ‖J_j ⋯ J_i‖, the most a perturbation entering the loop at any "
                 "sample is amplified by any later one when the one-step maps are chained. "
                 "log10 ‖J_N-1 ⋯ J_1‖: the same over the whole step, for a perturbation of zmp(0) "
                 "(negative: it decays). In ad the chained maps are exactly the closed loop's derivative. "
                 "The NARX outputs are sigmoids into the parameter box, so a growing perturbation "
                 "saturates: a positive growth with a finite E means the step is sensitive (float32 "
                 "round-off is amplified by that factor), not that it diverges.")
        L.append("")
        f = out["figures"]
        L.append(f"![gain {mode}](img/{f[mode + '_gain']})")
        L.append("")
        L.append(f"### Convergence, {mode}")
        L.append("")
        L.append(f"![convergence {mode} generations](img/{f[mode + '_generation']}) "
                 f"![convergence {mode} wall time](img/{f[mode + '_wall']})")
        L.append("")
        L.append("Thin dashed lines: single runs; bold: the mean over runs (cf. paper Fig. 6). Against "
                 "wall time: the times the driver's callback measured at the end of every chunk of "
                 f"{a.chunk} generations (batch time / runs, the initial population included), linear "
                 "within a chunk; compile excluded (the programs were compiled by a first call).")
        if m.get("budgets"):
            L.extend(budget_section(m, a))
        L.append("")
        zname, zbest = f[mode + "_zmp"]
        L.append(f"![zmp {mode}](img/{zname})")
        L.append("")
        L.append(f"ZMP of the best {mode} solution ({zbest}) against the reference (cf. paper Fig. 7).")
        L.append("")

    # cross-evaluation
    L.append("## Cross-evaluation: does a gait tuned in one mode survive the other?")
    L.append("")
    L.append("The best run of each variant, evaluated in both modes (E) with its loop gain there "
             "(max over k of ρ and ‖J_k‖, and the worst-window growth defined above).")
    L.append("")
    hdr = ["variant", "trained in"] + [f"E in {m2}" for m2 in args.modes] + \
          [f"max ρ in {m2}" for m2 in args.modes] + [f"max ‖J‖ in {m2}" for m2 in args.modes] + \
          [f"worst-window log10 growth in {m2}" for m2 in args.modes]
    rows = []
    for r in out["cross"]:
        rows.append([r["variant"], r["trained"]] + [fmt(r["E"][m2]) for m2 in args.modes]
                    + [fmt(r["gain_radius"][m2]) for m2 in args.modes]
                    + [fmt(r["gain_norm"][m2]) for m2 in args.modes]
                    + [fmt(r["gain_log10_growth"][m2], 3) for m2 in args.modes])
    L.append(table(hdr, rows))
    L.append("")
    if "ad" in args.modes and "fd" in args.modes:
        ad_rows = [r for r in out["cross"] if r["trained"] == "ad"]
        fd_rows = [r for r in out["cross"] if r["trained"] == "fd"]
        worse = [r for r in ad_rows if r["E"]["fd"] > 2 * r["E"]["ad"]]
        L.append(f"Gaits tuned quasi-statically (ad) whose E in fd is more than twice their E in ad: "
                 f"{len(worse)} of {len(ad_rows)}" + (" (" + ", ".join(r["variant"] for r in worse) + ")" if worse else "")
                 + ". Gaits tuned in fd whose E in ad is more than twice their E in fd: "
                 f"{sum(r['E']['ad'] > 2 * r['E']['fd'] for r in fd_rows)} of {len(fd_rows)}.")
        L.append("")

    # walk cards
    L.extend(walk_section(out, a))
    if out.get("race"):
        L.extend(race_section(out["race"], a))

    # speed
    L.append("## Speed: bipedjax against SciPy and evosax")
    L.append("")
    if bench:
        bm = bench["meta"]
        ba = bm.get("args", {})
        L.append(f"From `{a.bench_json}` (written by `benchmarks/optimizer_wall_time.py`, "
                 f"accel {ba.get('accel')}, on {bm.get('device_kind')} with {bm.get('cpus')} CPU cores; "
                 f"jax {bm.get('jax')}, scipy {bm.get('scipy')}, evosax {bm.get('evosax')}; load average at "
                 f"its end {bm.get('loadavg_end', [float('nan')])[0]:.2f}). Fixed budget: "
                 f"{ba.get('generations')} generations, median of {ba.get('repeats')} repeats "
                 f"(scipy+numpy: {ba.get('numpy_repeats')}), peers interleaved; compile excluded.")
        L.append("")
        rows = [[r["peer"], fmt(r["median_s_per_run"], 4), fmt(r["ms_per_generation"], 3),
                 fmt(r.get("us_per_evaluation"), 3), fmt(r["compile_s"], 3), fmt(r["time_ratio_to_ede"], 3),
                 fmt(r.get("evaluation_time_ratio_to_ede"), 3), fmt(r["median_best_f"])]
                for r in bench["fixed"]]
        L.append(table(["peer", "s / run", "ms / generation", "µs / evaluation", "compile (s)", "time / EDE's",
                        "time per evaluation / EDE's", "median best E"], rows))
        L.append("")
        L.append("evosax_cma: evosax `CMA_ES`, population 50, step size 5, mean at a uniform point of the box, "
                 "trials clipped for evaluation with a quadratic penalty outside the box. mutax_de: "
                 "`mutax.differential_evolution`, rand1bin, mutation 0.38, recombination 0.88, deferred, "
                 "vectorized, no polish, tol 0; its population is popsize x D, so 76 members, not 50: compare "
                 "it per evaluation (`benchmarks/peers.py`).")
        L.append("")
        for t in bench.get("targets", []):
            L.append(f"- target: bipedjax EDE at least {t['target']:g} x faster than {t['peer']}: measured "
                     f"{fmt(t['speedup_of_ede'], 3)} x, {'met' if t['met'] else 'not met'}.")
        L.append("")
        if bench.get("in_fitness_units"):
            L.append("\"fitness only\" is the 1 + G fitness calls alone in a compiled scan, no optimizer. "
                     "In units of its time: " + ", ".join(
                         f"{k} {fmt(v, 3)}" for k, v in bench["in_fitness_units"].items())
                     + ". So an optimizer's cost beyond its fitness calls is what exceeds 1. It is a "
                     "reference, not a strict floor: XLA compiles each program whole, and a bipedjax "
                     "run can come in slightly under it.")
            L.append("")
        if bench.get("race"):
            L.append(f"Equal wall clock ({bench['race'][0]['seconds']:g} s per run, compiled programs warm; "
                     f"median over {ba.get('race_seeds')} seeds; the last column charges each peer's compile "
                     "time against the budget):")
            L.append("")
            rows = [[r["rank"], r["peer"], int(np.median(r["generations"])), fmt(r["median_best_f"]),
                     fmt(r["median_best_f_incl_compile"])] for r in sorted(bench["race"], key=lambda r: r["rank"])]
            L.append(table(["rank", "peer", "generations done", "best E", "best E incl. compile"], rows))
            L.append("")
    else:
        L.append(f"`{a.bench_json}` was not found: run `benchmarks/optimizer_wall_time.py` first to "
                 "include the speed tables here.")
        L.append("")
    L[summary_at:summary_at] = summary_lines(out, a, bench)
    return "\n".join(L) + "\n"


def _card_row(name, c):
    sim = sim_result(c)
    return [name, fmt(c["E"]), fmt(c["zmp_rmse_cm"], 3), fmt(c["min_margin_cm"], 3), fmt(c["margin_gap_cm"], 3),
            fmt(c["lift_rmse_cm"], 3), fmt(c["max_joint_speed_deg_s"], 4), fmt(c["max_joint_accel_deg_s2"], 3),
            "yes" if walkable(c) else "no",
            "-" if sim is None else ("yes" if sim["fell"] else "no"),
            "-" if sim is None else f"{sim['steps_completed']}/{sim['steps']}",
            "-" if sim is None or sim["distance_ratio"] is None else fmt(sim["distance_ratio"], 3)]


CARD_HEADER = ["gait", "E (cm²)", "ZMP RMSE (cm)", "min margin (cm)", "margin gap (cm)", "lift RMSE (cm)",
               "max joint speed (deg/s)", "max joint accel (deg/s²)", "walkable", "MuJoCo: fell",
               "steps completed", "distance / nominal"]


def walk_section(out, a):
    L = ["## Walk cards of the best gaits", ""]
    L.append("`bipedjax.study.walk.walk_card(weights, Config(accel=mode))` of the best run of every "
             "variant and of the best constant gait, in the mode it was trained in. A +adam best that is "
             "bit-equal to its parent's is the same gait and is listed once. Walkable: design's rule, max "
             "joint speed <= 350 deg/s (a hobby servo) and foot-lift RMSE <= 0.5 cm. Margin: signed distance "
             "of the ZMP to the support foot's edge (negative: outside); gap: the most it is below the "
             "reference's own margin. MuJoCo: `bipedjax.sim.simulate` of "
             f"{a.sim_steps} steps (docs/SIM.md), position servos playing the joint angles open loop.")
    L.append("")
    for mode in out["modes"]:
        rows = []
        for c in out.get("cards", []):
            if c["mode"] != mode:
                continue
            if "same_as" in c:
                rows.append([c["variant"], f"same gait as {c['same_as']}"] + [""] * (len(CARD_HEADER) - 2))
            elif "error" in c:
                rows.append([c["variant"], "not played: " + c["error"]] + [""] * (len(CARD_HEADER) - 2))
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
    "de": "bipedjax DE", "ede": "bipedjax EDE", "shade": "bipedjax SHADE",
    "cma_es": "evosax CMA_ES (NP 50, step size 5, clipped + quadratic penalty)",
    "mutax_de": "mutax differential_evolution (rand1bin, NP 76 = popsize 1 x D)",
}


def race_section(rc, a):
    L = [f"## Equal wall clock: design against the optimizers, fd, {a.runs} runs in {a.race_seconds:g} s", ""]
    L.append(f"Every contender gets the same {a.race_seconds:g} s of wall time for all its {a.runs} runs "
             "together, after its programs were compiled (compile times apart below). bipedjax DE / EDE / "
             "SHADE: the runs batched, chunks of "
             f"{a.chunk} generations until the budget is spent; evosax CMA-ES: the runs vmapped, likewise; "
             "mutax: one run after another, each with the generations its measured speed fits into "
             "budget / runs (it has no callback); design: `bipedjax.study.design.design(config, runs, "
             "budget_s)` (its best-constant-gait start is inside its budget; it checks the budget after every "
             "chunk of Adam steps; only its first phase's program is compiled beforehand, so the "
             "compiles of its trajectory and distil phases, a few seconds, are inside its budget). Seeds: contender j (in the order below), run r: `50000 + 1000 j + r`. "
             "E is the paper's E (eq. 11) in fd for every contender; design optimises E + P (walk "
             "penalties), the others E alone. Walkable: design's rule (joint speed <= 350 deg/s, lift "
             "RMSE <= 0.5 cm) on each run's best gait.")
    L.append("")
    rows = []
    for n, r in rc.items():
        f = r["best_f"]
        spd = [c["max_joint_speed_deg_s"] for c in r["cards"]]
        spd = [x for x in spd if x is not None]
        rows.append([RACE_TEXT.get(n, n), fmt(r["wall_s"], 3), fmt(r["compile_s"], 3),
                     f"{int(np.median(r['generations']))}" + (" steps x " + str(r["pop_size"]) + " starts"
                                                              if n == "design" else f" x NP {r['pop_size']}"),
                     fmt(np.median(f)), fmt(np.min(f)), fmt(np.max(f)),
                     f"{sum(walkable(c) for c in r['cards'])}/{len(r['cards'])}",
                     fmt(np.median(spd), 4) if spd else "-"])
    L.append(table(["contender", "wall s (all runs)", "compile (s)", "generations / run", "median E", "best E",
                    "worst E", "walkable runs", "median max joint speed (deg/s)"], rows))
    L.append("")
    over = [f"{n} by {r['wall_s'] - a.race_seconds:.1f} s" for n, r in rc.items()
            if r["wall_s"] > 1.1 * a.race_seconds]
    if over:
        L.append("Over the budget by more than 10%: " + ", ".join(over) + " (a last chunk that ran long, or "
                 "a program compiled inside the budget; its generations are then fewer than a warm run's).")
        L.append("")
    L.append("Walk card of each contender's best run (lowest paper E):")
    L.append("")
    L.append(table(CARD_HEADER, [_card_row(n, r["best_card"]) for n, r in rc.items()]))
    L.append("")
    return L


def budget_section(m, a):
    L = [f"### DE against EDE at {', '.join(str(g) for g in sorted(m['budget_tests']))} generations, fd", ""]
    L.append(f"The {a.runs} runs of each algorithm above (NP {NP}), continued from their checkpoints (the "
             "driver continues a checkpoint bit for bit as one uninterrupted run, so each budget's runs are "
             "the same runs, longer). EDE − DE: the difference of the medians (negative: EDE lower) with a "
             "percentile bootstrap 95% interval (`scipy.stats.bootstrap`, 10,000 resamples, each sample "
             "resampled on its own); Hodges-Lehmann shift: the median of all 100 pairwise differences; "
             "A12 (EDE lower) = P(an EDE run ends lower than a DE run) + P(tie)/2 (Vargha-Delaney; 0.5: no "
             "tendency); p: `scipy.stats.mannwhitneyu`, two-sided, and Holm-corrected over the budgets "
             "(the budgets are the same runs, so the tests are dependent; Holm holds under any dependence). "
             "Local search: generations EDE ran in best/x mode (delta <= 1e-4), from `State.global_steps`.")
    L.append("")
    rows = []
    for g, t in sorted(m["budget_tests"].items()):
        b = m["budgets"][g]
        loc = t.get("ede_local_generations")
        rows.append([str(g), fmt(t["median_b"]), fmt(t["median_a"]), fmt(t["median_diff"]),
                     f"[{fmt(t['ci95'][0])}, {fmt(t['ci95'][1])}]", fmt(t["hodges_lehmann"]),
                     f"{t['a12_a_lower']:.2f}", fmt_p(t["p_two_sided"]), fmt_p(t["p_holm"]),
                     "-" if not loc else f"{fmt(np.median(loc))} (min {int(np.min(loc))}, max {int(np.max(loc))})",
                     fmt(b["de"]["batch_s"] / a.runs, 3), fmt(b["ede"]["batch_s"] / a.runs, 3)])
    L.append(table(["generations", "median DE", "median EDE", "EDE − DE (medians)", "95% bootstrap",
                    "Hodges-Lehmann", "A12 (EDE lower)", "p", "p (Holm)", "EDE local generations, median",
                    "DE s / run", "EDE s / run"], rows))
    L.append("")
    return L


def summary_lines(out, a, bench):
    """The measured headlines, generated from the same numbers as the tables."""
    S = ["## Summary (measured)", "",
         "`bipedjax design` against the targets of gaits a robot can play (servo speeds, lift, the "
         "ZMP's margin, MuJoCo), and the frontier where a target is out of reach: "
         "[DESIGN.md](DESIGN.md) (`benchmarks/design_targets.py`).", ""]
    for mode, m in out["modes"].items():
        V = m["variants"]
        best_name = min(V, key=lambda k: np.min(V[k]["best_f"]))
        meds = ", ".join(f"{n} {fmt(np.median(V[n]['best_f']))}" for n in V)
        t = next((t for t in m.get("tests", []) if {t["a"], t["b"]} == {"de", "ede"}), None)
        S.append(f"- **{mode}**: median final E over {a.runs} runs: {meds} cm²; best single run "
                 f"{fmt(np.min(V[best_name]['best_f']))} ({best_name}).")
        if t is not None:
            p_ede = t["p_less"] if t["a"] == "ede" else t["p_greater"]
            S.append(f"  EDE vs DE: two-sided p = {fmt_p(t['p_two_sided'])} (one-sided, EDE lower: "
                     f"{fmt_p(p_ede)}): {verdict(t['a'], t['b'], t)}.")
        cg = m["baselines"]["constant_gait"]["energy"]
        n_beat = sum(np.median(V[n]["best_f"]) < cg for n in V)
        S.append(f"  Best constant gait (no network) E = {fmt(cg)}; variants whose median beats it: "
                 f"{n_beat} of {len(V)}. Paper Table 5 weights here: E = {fmt(m['baselines']['paper_table5'])}.")
        keep = distinct(np.concatenate([V[n]["best_x"] for n in V]))  # a polish that changed nothing
        rad = np.concatenate([V[n]["gain_max_radius"] for n in V])[keep]
        nrm = np.concatenate([V[n]["gain_max_norm"] for n in V])[keep]
        amp = np.concatenate([V[n]["gain_log10_amp"] for n in V])[keep]
        ab = np.concatenate([V[n]["gain_above_one"] for n in V])[keep]
        gr = np.concatenate([V[n]["gain_log10_growth"] for n in V])[keep]
        S.append(f"  Loop gain of the {rad.size} distinct solutions (of {sum(V[n]['best_x'].shape[0] for n in V)} "
                 f"runs; a polish that changed nothing is not another solution): max_k ρ < 1 in {int(np.sum(rad < 1))}, "
                 f"max_k ‖J‖ < 1 in {int(np.sum(nrm < 1))}; median number of samples with ‖J_k‖ > 1: "
                 f"{fmt(np.median(ab))} of {bj.Config().n_samples - 1}; chained over the step the one-step "
                 f"maps shrink a perturbation of zmp(0) in {int(np.sum(amp < 0))}; the worst window "
                 f"amplifies by more than 10x in {int(np.sum(gr > 1))} (median log10 growth {fmt(np.median(gr), 3)}).")
    if "fd" in out["modes"] and "ad" in out["modes"]:
        ad_rows = [r for r in out["cross"] if r["trained"] == "ad"]
        blow = sum(r["E"]["fd"] > 2 * r["E"]["ad"] for r in ad_rows)
        S.append(f"- Cross-evaluation: {blow} of {len(ad_rows)} best ad gaits have more than twice their "
                 "E when executed (fd).")
    for mode, m in out["modes"].items():
        for g, t in sorted(m.get("budget_tests", {}).items()):
            loc = t.get("ede_local_generations")
            S.append(f"- EDE − DE, {mode}, {g} generations: median difference {fmt(t['median_diff'])} cm² "
                     f"(95% bootstrap [{fmt(t['ci95'][0])}, {fmt(t['ci95'][1])}]), Hodges-Lehmann "
                     f"{fmt(t['hodges_lehmann'])}, A12 (EDE lower) {t['a12_a_lower']:.2f}, Mann-Whitney "
                     f"p = {fmt_p(t['p_two_sided'])} (Holm over the {len(m['budget_tests'])} budgets: "
                     f"{fmt_p(t['p_holm'])})" + (f"; EDE in local (best/x) search for a median "
                                                 f"{fmt(np.median(loc))} of {g} generations" if loc else "") + ".")
    played = [c for c in out.get("cards", []) if "card" in c and sim_result(c["card"])]
    if played:
        up = sum(not c["card"]["sim"]["fell"] for c in played)
        S.append(f"- MuJoCo ({a.sim_steps} steps): {up} of {len(played)} distinct best gaits stay up "
                 f"({', '.join(c['variant'] + ' ' + c['mode'] for c in played if not c['card']['sim']['fell']) or 'none'}); "
                 f"walkable by design's rule (max joint speed <= 350 deg/s, lift RMSE <= 0.5 cm): "
                 f"{sum(walkable(c['card']) for c in out['cards'] if 'card' in c)} of "
                 f"{sum('card' in c for c in out['cards'])}.")
    if out.get("race"):
        rc = out["race"]
        S.append(f"- Equal wall clock, fd, {a.runs} runs in {a.race_seconds:g} s per contender: median paper E "
                 + ", ".join(f"{n} {fmt(np.median(r['best_f']))}" for n, r in rc.items())
                 + "; walkable runs: " + ", ".join(f"{n} {sum(walkable(c) for c in r['cards'])}/{len(r['cards'])}"
                                                   for n, r in rc.items()) + ".")
    if bench:
        for t in bench.get("targets", []):
            S.append(f"- Speed target, EDE >= {t['target']:g} x faster than {t['peer']}: "
                     f"{fmt(t['speedup_of_ede'], 3)} x, {'met' if t['met'] else 'not met'}.")
    S.append("")
    return S


def main(argv=None):
    configure_cpu(devices=1)
    argv_list = list(sys.argv if argv is None else ["benchmarks/study.py", *argv])
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--generations", type=int, default=2000)
    ap.add_argument("--chunk", type=int, default=100, help="generations per compiled call")
    ap.add_argument("--modes", nargs="+", default=list(MODES), choices=list(MODES))
    ap.add_argument("--algos", nargs="+", default=list(ALGOS), choices=list(ALGOS))
    ap.add_argument("--polish-steps", type=int, default=100, help="Adam steps of the +adam variants (0: none)")
    ap.add_argument("--polish-lr", type=float, default=1e-2)
    ap.add_argument("--polish-max-grad-norm", type=float, default=1.0)
    ap.add_argument("--const-grid", type=int, default=7)
    ap.add_argument("--const-generations", type=int, default=150)
    ap.add_argument("--sim-steps", type=int, default=6, help="MuJoCo steps (0: skip the check)")
    ap.add_argument("--budgets", type=int, nargs="*", default=[10000, 40000],
                    help="fd: DE and EDE continued to these generation counts (none: skip)")
    ap.add_argument("--race-seconds", type=float, default=60.0,
                    help="fd: equal wall clock for design, DE, EDE, SHADE, CMA-ES, mutax (0: skip)")
    ap.add_argument("--devices", type=int, default=None,
                    help="shard the runs axis over N devices (passed to optimizers.run)")
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: 3 runs, 60 generations, 20 polish steps, 2 MuJoCo steps; "
                         "writes to results/study-quick/")
    ap.add_argument("--doc", default=None, help="Markdown out (default docs/RESULTS.md)")
    ap.add_argument("--img-dir", default=None, help="figures (default docs/img)")
    ap.add_argument("--json", default=None, help="raw numbers (default results/study/study.json)")
    ap.add_argument("--bench-json", default="results/bench/optimizer_wall_time.json")
    ap.add_argument("--cache-dir", default=".jax_cache",
                    help="JAX persistent compilation cache ('' for none): reruns skip most compiles")
    ap.add_argument("--render-only", default=None, metavar="PKL",
                    help="rewrite the document from a saved study (the .pkl beside --json)")
    args = ap.parse_args(argv_list[1:])
    if args.cache_dir:
        jax.config.update("jax_compilation_cache_dir", args.cache_dir)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    if args.quick:
        args.runs, args.generations, args.chunk, args.polish_steps = 3, 60, 20, 20
        args.sim_steps, args.const_grid, args.const_generations = 2, 3, 20
        args.budgets, args.race_seconds = [120], 4.0
    root = "results/study-quick" if args.quick else None
    args.doc = args.doc or (f"{root}/RESULTS.md" if root else "docs/RESULTS.md")
    args.img_dir = args.img_dir or (f"{root}/img" if root else "docs/img")
    args.json = args.json or (f"{root}/study.json" if root else "results/study/study.json")
    if args.generations % args.chunk or any(g % args.chunk for g in args.budgets):
        ap.error("--generations and --budgets must be multiples of --chunk")
    args.argv = argv_list
    _devices_kw(args.devices)

    if args.render_only:
        with open(args.render_only, "rb") as fh:
            out = pickle.load(fh)
        for k in ("runs", "generations", "chunk", "modes", "algos", "polish_steps", "polish_lr",
                  "polish_max_grad_norm", "const_grid", "const_generations", "sim_steps", "devices",
                  "cache_dir", "argv", "budgets", "race_seconds"):
            setattr(args, k, out["args"][k])
    else:
        out = study(args)
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(os.path.splitext(args.json)[0] + ".pkl", "wb") as fh:  # to re-render without rerunning
            pickle.dump(out, fh)
    bench = None
    if args.bench_json and os.path.exists(args.bench_json):
        with open(args.bench_json) as fh:
            bench = json.load(fh)
    doc = render(out, args, bench)
    for path in (args.doc, args.json):
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(args.doc, "w") as fh:
        fh.write(doc)
    with open(args.json, "w") as fh:
        json.dump(jsonable(out), fh, indent=1)  # non-finite numbers as null
    print(f"wrote {args.doc}, {args.json} and figures in {args.img_dir} "
          f"({out['machine']['study_s']:.0f} s)")


if __name__ == "__main__":
    main()
