"""The quality study, measuring half: DE, EDE, SHADE (and EDE's ablations) on the gait problem.

For both ``accel`` modes ("fd": the executed motion, "ad": quasi-static; MODEL.md §4) and for
bipedjax DE, EDE and SHADE (paper §3-4, MODEL.md §8: NP = 50, weights in [-20, 20]^76):

* ``--seeds`` independent runs (default 31) of ``--generations`` generations each, all runs of
  one algorithm and mode batched in one ``bipedjax.runner.run`` call. **Paired by design:**
  run r of every algorithm and variant uses seed ``SEED_BASE + r`` (:func:`paired_seeds`), so
  the same initial population (``runner.run`` draws it from the seed alone), and the
  study's tests pair run r of A with run r of B (Wilcoxon signed-rank);
* the gradient-polished variants "<algo>+adam" (``optimizers.polish.adam``), baselines (the
  best constant gait, the paper's Table 5 weights), cross-evaluation and closed-loop gain;
* fd, DE and EDE continued from their checkpoints to ``--budgets`` (10,000 and 40,000
  generations); with ``--ablations`` EDE's ablations too (``bipedjax.optimizers.ede``: no
  threshold switch, §3's threshold 1e-3, Table 1's F and CR ranges, the form drawn once per
  generation), each with its local-search generations (``ede.local_generations``);
* fd, equal wall clock (``--race-seconds``): design against DE / EDE / SHADE, evosax CMA-ES and
  mutax DE (``benchmarks/peers.py``);
* the walk card (``bipedjax.study.walk.walk_card``, MuJoCo ``--sim-steps``) of every distinct
  best gait.

Writes the raw summary as JSON (``--json``; default ``docs/data/results.json`` for the full
study, else ``results/study/results.json``; per-run final
E and weights, best-so-far histories on a log-spaced grid of evaluations, timings, machine)
and then ``benchmarks/study_render.py`` writes ``docs/RESULTS.md`` and its figures from that
JSON alone (the statistics: ``bipedjax.study.stats``). ``--render-only RAW.json`` rewrites
the document from a saved JSON. ``--quick`` is a smoke preset (3 seeds, 40 generations, fd,
DE and EDE, the ablations, no race or MuJoCo) into ``results/study-quick/``.

    python benchmarks/study.py [--quick] [--seeds 31] [--generations 2000] [--ablations]
        [--budgets 10000 40000] [--race-seconds 60] [--render-only RAW.json]
"""

from __future__ import annotations

import argparse
import datetime
import inspect
import json
import os
import platform
import shutil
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
from bipedjax import optimizers as opt
from bipedjax import runner
from bipedjax.optimizers import ede

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # peers.py, study_render.py
import study_render as sr  # noqa: E402
from study_render import ALGOS, BOUND, D, MODES, NP  # noqa: E402

SEED_BASE = 1000
HISTORY_POINTS = 240

# EDE's ablations (issue 22): name -> (algorithm, params overrides); paired with "ede".
ABLATIONS = {
    "ede: no threshold switch (global only)": (ede.variant(local_search=False), None),
    "ede: threshold 1e-3 (paper §3)": (ede.ALGORITHM, ede.PAPER_S3_THRESHOLD),
    "ede: Table 1 F ~ U[0.4, 1], CR ~ U[0.7, 1]": (ede.ALGORITHM, ede.TABLE1_RANGES),
    "ede: form drawn per generation": (ede.variant(switch_draw="generation"), None),
}


def paired_seeds(n):
    """Seeds of runs 0..n-1, the same for every algorithm, variant and mode: run r of each
    starts from the same initial population, so results pair by run."""
    return [SEED_BASE + r for r in range(n)]


def history_grid(generations, points=HISTORY_POINTS):
    """Generation indices (K,) kept of a best-so-far history: 0, G and log-spaced between."""
    g = np.round(np.geomspace(1, generations, points)).astype(int)
    return np.unique(np.r_[0, g, generations])


def _subsample(history, grid):
    h = np.asarray(history, np.float32)
    return h[:, np.minimum(grid, h.shape[1] - 1)]


def compact(obj):
    """``obj`` with every float32 array as lists of the shortest decimals that read back as the
    same float32 (about half the JSON of float64 digits; exact after ``astype(float32)``)."""
    if isinstance(obj, np.ndarray) and obj.dtype == np.float32:
        flat = [float(x) for x in obj.ravel().astype(str)]
        return np.asarray(flat, np.float64).reshape(obj.shape)
    if isinstance(obj, dict):
        return {k: compact(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [compact(v) for v in obj]
    return obj


def machine_info():
    info = {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "local_devices": [str(d) for d in jax.local_devices()],
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "jax_device": str(jax.devices()[0]),
        "jax_backend": jax.default_backend(),
    }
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
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=root,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain"], cwd=root, capture_output=True, text=True, check=True
        ).stdout.strip()
        info["git"] = commit + (" (with uncommitted changes)" if dirty else "")
    except Exception:  # noqa: BLE001
        info["git"] = None
    return info


def _devices_kw(devices):
    if devices is None:
        return {}
    if "devices" not in inspect.signature(runner.run).parameters:
        sys.exit(
            "study.py: --devices needs bipedjax.runner.run(..., devices=N); this "
            "bipedjax has no such argument yet"
        )
    return {"devices": devices}


# ----------------------------------------------------------------------------- the runs
BOX = (np.full(D, -BOUND, np.float32), np.full(D, BOUND, np.float32))


def run_algo(algorithm, fn, args, params=None, checkpoint=None):
    """``args.seeds`` batched runs (seeds :func:`paired_seeds`) of one algorithm; numbers, timing.

    ``progress``: (generation, seconds) at the end of every chunk, measured by the driver's
    callback (batch time, all runs). ``history``: best-so-far E (R, K) at the generations
    ``grid`` (:func:`history_grid`). With ``checkpoint`` the final state is kept there, so
    :func:`continue_runs` can continue it.
    """
    lo, hi = BOX
    seeds = paired_seeds(args.seeds)
    kw = dict(
        pop_size=NP, seeds=seeds, chunk=args.chunk, params=params, **_devices_kw(args.devices)
    )
    t0 = time.perf_counter()
    runner.run(algorithm, fn, lo, hi, generations=args.chunk, **kw)  # compile (init + one chunk)
    warm = time.perf_counter() - t0
    progress = []
    t0 = time.perf_counter()
    res = runner.run(
        algorithm,
        fn,
        lo,
        hi,
        generations=args.generations,
        checkpoint=checkpoint,
        callback=lambda p: progress.append((p.generation, p.elapsed_s)),
        **kw,
    )
    total = time.perf_counter() - t0
    compile_s = max(warm - total * args.chunk / args.generations, 0.0)
    grid = history_grid(args.generations)
    out = {
        "seeds": seeds,
        "best_f": np.asarray(res.best_f, np.float32),
        "best_x": np.asarray(res.best_x),
        "grid": grid,
        "history": _subsample(res.history, grid),
        "evaluations": np.asarray(res.evaluations),
        "batch_s": total,
        "wall_per_run_s": total / args.seeds,
        "compile_s": compile_s,
        "progress": progress,
    }
    if hasattr(res.state, "global_steps"):
        out["local_generations"] = np.asarray(ede.local_generations(res.state))
    return out


def continue_runs(fn, runs, args, ckpts):
    """Runs continued from their ``args.generations`` checkpoints to each of ``args.budgets``.

    The driver continues a checkpoint bit for bit as an uninterrupted run, so the runs at
    10,000 generations are the first 10,000 generations of the runs at 40,000, and both
    extend the runs at ``args.generations``.

    Args:
      runs: name -> :func:`run_algo`'s dict at ``args.generations``.
      ckpts: name -> (algorithm, params, checkpoint path).

    Returns:
      ``({budget: {name: {best_f, local_generations, batch_s, evaluations}}},
      {name: {grid, history}})``: the final E at every budget, and the best-so-far histories
      of the longest runs on their grid.
    """
    lo, hi = BOX
    keep = ("best_f", "local_generations", "batch_s", "evaluations")
    out = {args.generations: {a: {k: runs[a].get(k) for k in keep} for a in ckpts}}
    hist = {a: {"grid": runs[a]["grid"], "history": runs[a]["history"]} for a in ckpts}
    for g in sorted(args.budgets):
        if g <= args.generations:
            continue
        out[g] = {}
        for a, (algorithm, params, ck) in ckpts.items():
            t0 = time.perf_counter()
            res = runner.run(
                algorithm,
                fn,
                lo,
                hi,
                pop_size=NP,
                generations=g,
                params=params,
                seeds=runs[a]["seeds"],
                chunk=args.chunk,
                checkpoint=ck,
                resume=True,
                **_devices_kw(args.devices),
            )
            prev = max(k for k in out if k < g)
            out[g][a] = {
                "best_f": np.asarray(res.best_f, np.float32),
                "local_generations": (
                    np.asarray(ede.local_generations(res.state))
                    if hasattr(res.state, "global_steps")
                    else None
                ),
                "batch_s": out[prev][a]["batch_s"] + time.perf_counter() - t0,
                "evaluations": np.asarray(res.evaluations),
            }
            grid = history_grid(g)
            hist[a] = {"grid": grid, "history": _subsample(res.history, grid)}
            print(
                f"[fd] {a} at {g} generations: median E {np.median(out[g][a]['best_f']):.5g} "
                f"({out[g][a]['batch_s']:.0f} s for the batch so far)",
                flush=True,
            )
    return out, hist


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
        states, loop_keys, _ = opt.run_chunk_batch(
            algo, fn, lo, hi, NP, states, loop_keys, params, chunk
        )
        done += chunk
        jax.block_until_ready(states.best_f)
        if time.perf_counter() - t0 >= budget_s:
            break
    return {
        "best_x": np.asarray(states.best_x),
        "best_f": np.asarray(states.best_f, np.float64),
        "generations": np.full(len(seeds), done),
        "pop_size": NP,
        "wall_s": time.perf_counter() - t0,
    }


def race(cfg, fn, args):
    """design, bipedjax DE / EDE / SHADE, evosax CMA-ES and mutax DE: args.runs runs each in
    args.race_seconds seconds (all runs of a contender together), programs compiled first."""
    import peers as outside
    from bipedjax.study import design as dz

    R, B = args.seeds, args.race_seconds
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
    outside.cma_es(
        fn, *BOX, seeds=list(range(R)), pop_size=NP, generations=2 * args.chunk, chunk=args.chunk
    )  # two chunks: the states out of init and of a chunk differ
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
            r = {
                "best_x": np.asarray([x["best_weights"] for x in res["runs"]], np.float32),
                "best_f": np.asarray([x["best_fitness"] for x in res["runs"]], np.float64),
                "generations": np.full(R, res["steps_done"]),
                "pop_size": res["method"]["starts"],
                "wall_s": res["wall_s"],
                "unit": "Adam steps x starts",
            }
        elif name in ALGOS:
            r = _bipedjax_race(name, fn, seeds, B, args.chunk)
        elif name == "cma_es":
            r = outside.cma_es(fn, *BOX, seeds=seeds, pop_size=NP, budget_s=B, chunk=args.chunk)
        else:
            r = outside.mutax_de(fn, *BOX, seeds=seeds, budget_s=0.97 * B, per_gen_s=per_gen)
        r["compile_s"] = compile_s[name]
        r["evaluations_per_run"] = int(
            r["pop_size"] * (np.median(r["generations"]) + (name != "design"))
        )
        r["cards"] = [_card(w, cfg, False) for w in r["best_x"]]
        i = int(np.argmin(r["best_f"]))
        r["best_card"] = _card(r["best_x"][i], cfg, args.sim_steps > 0, args.sim_steps)
        out[name] = r
        print(
            f"[race] {name}: median E {np.median(r['best_f']):.5g}, {r['wall_s']:.1f} s", flush=True
        )
    return out


def _card(w, cfg, simulate, steps=6):
    from bipedjax.study.walk import walk_card

    c = walk_card(
        np.asarray(w, np.float32),
        cfg,
        simulate="auto" if simulate else False,
        steps=max(int(steps), 1),
    )
    c.pop("samples", None)
    return c


def polish_runs(fn, best_x, args):
    lo, hi = np.full(D, -BOUND, np.float32), np.full(D, BOUND, np.float32)
    opt.polish.adam(
        fn,
        best_x[0],
        lo,
        hi,
        steps=args.polish_steps,
        learning_rate=args.polish_lr,
        max_grad_norm=args.polish_max_grad_norm,
    )  # compile
    xs, fs, ts, rej = [], [], [], []
    for x0 in best_x:
        t0 = time.perf_counter()
        p = opt.polish.adam(
            fn,
            x0,
            lo,
            hi,
            steps=args.polish_steps,
            learning_rate=args.polish_lr,
            max_grad_norm=args.polish_max_grad_norm,
        )
        fs.append(float(p.best_f))
        ts.append(time.perf_counter() - t0)
        xs.append(np.asarray(p.best_x))
        rej.append(int(p.rejected))
    return {
        "best_x": np.stack(xs),
        "best_f": np.asarray(fs),
        "polish_s": np.asarray(ts),
        "rejected": np.asarray(rej),
    }


# ----------------------------------------------------------------------------- the study
def study(args):
    """Every measurement of the study; returns the raw summary (NumPy leaves) for JSON."""
    t_start = time.perf_counter()
    info = machine_info()
    info["loadavg_start"] = list(os.getloadavg())
    info["started"] = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
    out = {
        "schema": SCHEMA,
        "args": vars(args),
        "machine": info,
        "modes": {},
        "model": {"n_samples": bj.Config().n_samples},
        "seeding": {
            "seed_base": SEED_BASE,
            "rule": "run r of every algorithm, variant and "
            "mode: seed SEED_BASE + r (the same initial population)",
        },
    }
    sim = None
    if args.sim_steps > 0:
        try:
            from bipedjax import sim  # noqa: F811
        except Exception as e:  # noqa: BLE001
            print(f"MuJoCo check skipped: {e}")

    import tempfile

    ck_dir = tempfile.mkdtemp(prefix="bipedjax-study-")
    fns = {}
    longer = bool(args.budgets) and any(g > args.generations for g in args.budgets)
    for mode in args.modes:
        cfg = bj.Config(accel=mode)
        fn = fns[mode] = bj.fitness_fn(cfg)
        m = {"variants": {}}
        ckpts = {}
        for algo in args.algos:
            print(
                f"[{mode}] {algo}: {args.seeds} runs x {args.generations} generations", flush=True
            )
            ck = None
            if mode == "fd" and algo in ("de", "ede"):
                ck = os.path.join(ck_dir, f"{algo}.npz") if longer else None
                ckpts[algo] = (algo, None, ck)
            r = run_algo(algo, fn, args, checkpoint=ck)
            m["variants"][algo] = r
            print(
                f"[{mode}] {algo}: median E {np.median(r['best_f']):.5g}, "
                f"{r['batch_s']:.1f} s for the batch",
                flush=True,
            )
            if args.polish_steps > 0:
                p = polish_runs(fn, r["best_x"], args)
                m["variants"][algo + "+adam"] = {
                    "best_f": p["best_f"],
                    "best_x": p["best_x"],
                    "evaluations": r["evaluations"],
                    "polish_steps": args.polish_steps,
                    "rejected": p["rejected"],
                    "wall_per_run_s": r["wall_per_run_s"] + float(np.median(p["polish_s"])),
                    "polish_s": p["polish_s"],
                    "parent": algo,
                }
                print(f"[{mode}] {algo}+adam: median E {np.median(p['best_f']):.5g}", flush=True)

        if mode == "fd" and args.ablations and "ede" in m["variants"]:
            m["ablations"] = {}
            for j, (name, (algorithm, params)) in enumerate(ABLATIONS.items()):
                print(
                    f"[fd] {name}: {args.seeds} runs x {args.generations} generations", flush=True
                )
                ck = os.path.join(ck_dir, f"ablation{j}.npz") if longer else None
                r = run_algo(algorithm, fn, args, params=params, checkpoint=ck)
                r["params"] = opt.validate.params_to_dict(
                    opt.validate.resolve_params(algorithm, params)
                )
                r["algorithm"] = algorithm.name
                m["ablations"][name] = r
                ckpts[name] = (algorithm, params, ck)
                print(f"[fd] {name}: median E {np.median(r['best_f']):.5g}", flush=True)

        # baselines
        t0 = time.perf_counter()
        cg = an.best_constant_gait(cfg, grid=args.const_grid, generations=args.const_generations)
        paper_e = float(bj.fitness(bj.PAPER_WEIGHTS, cfg))
        m["baselines"] = {
            "constant_gait": {
                "p": cg.p.tolist(),
                "energy": cg.energy,
                "centre_energy": cg.centre_energy,
                "evaluations": cg.evaluations,
                "seconds": time.perf_counter() - t0,
            },
            "paper_table5": paper_e,
        }
        m["constant_weights"] = cg.weights
        # loop gain of every solution (in its own mode), and of each variant's best for the figure
        for name, v in m["variants"].items():
            g = an.closed_loop_gain(v["best_x"], cfg)
            v["gain_max_radius"], v["gain_max_norm"] = g.max_radius, g.max_norm
            v["gain_above_one"], v["gain_log10_amp"] = g.above_one, g.log10_amplification
            v["gain_log10_growth"] = g.log10_max_growth
            v["gain_norm_best"] = an.closed_loop_gain(
                v["best_x"][int(np.argmin(v["best_f"]))], cfg
            ).norm
        out["modes"][mode] = m
        print(f"[{mode}] baselines and gains done", flush=True)
        base = dict(m["variants"], **m.get("ablations", {}))
        if "de" in ckpts and "ede" in ckpts:  # the budgets' table, at least at args.generations
            m["budgets"], m["long_histories"] = continue_runs(fn, base, args, ckpts)

    if "fd" in out["modes"] and args.race_seconds > 0:
        out["race"] = race(bj.Config(accel="fd"), fns["fd"], args)

    # cross-evaluation and gain in the other mode, best solution of each variant
    cross = []
    for mode, m in out["modes"].items():
        for name, v in m["variants"].items():
            i = int(np.argmin(v["best_f"]))
            w = v["best_x"][i]
            row = {
                "variant": name,
                "trained": mode,
                "run": i,
                "E": {},
                "gain_radius": {},
                "gain_norm": {},
                "gain_log10_amp": {},
                "gain_log10_growth": {},
            }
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
            cards.append(
                {"variant": name, "mode": mode, "card": c, "seconds": time.perf_counter() - t0}
            )
            sm = sr.sim_result(c)
            print(
                f"walk card {mode} {name}: E {c['E']}, max speed {c['max_joint_speed_deg_s']}"
                + (f", fell={sm['fell']}" if sm else ""),
                flush=True,
            )
    out["cards"] = cards
    shutil.rmtree(ck_dir, ignore_errors=True)
    info["loadavg_end"] = list(os.getloadavg())
    info["study_s"] = time.perf_counter() - t_start
    return out


SCHEMA = "bipedjax-study/2"


def parse(argv=None):
    """The command line (``argv`` without the program name; None: sys.argv)."""
    argv_list = list(sys.argv if argv is None else ["benchmarks/study.py", *argv])
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--seeds",
        "--runs",
        dest="seeds",
        type=int,
        default=31,
        help="runs per algorithm and mode, seeds SEED_BASE + r, paired (default 31)",
    )
    ap.add_argument("--generations", type=int, default=2000)
    ap.add_argument("--chunk", type=int, default=100, help="generations per compiled call")
    ap.add_argument("--modes", nargs="+", default=list(MODES), choices=list(MODES))
    ap.add_argument("--algos", nargs="+", default=list(ALGOS), choices=list(ALGOS))
    ap.add_argument(
        "--polish-steps", type=int, default=100, help="Adam steps of the +adam variants (0: none)"
    )
    ap.add_argument("--polish-lr", type=float, default=1e-2)
    ap.add_argument("--polish-max-grad-norm", type=float, default=1.0)
    ap.add_argument("--const-grid", type=int, default=7)
    ap.add_argument("--const-generations", type=int, default=150)
    ap.add_argument("--sim-steps", type=int, default=6, help="MuJoCo steps (0: skip the check)")
    ap.add_argument(
        "--budgets",
        type=int,
        nargs="*",
        default=[10000, 40000],
        help="fd: DE and EDE (and the ablations) continued to these generation counts",
    )
    ap.add_argument(
        "--ablations",
        action="store_true",
        help="fd: EDE's ablations (ABLATIONS) at --generations and every --budgets",
    )
    ap.add_argument(
        "--race-seconds",
        type=float,
        default=60.0,
        help="fd: equal wall clock for design, DE, EDE, SHADE, CMA-ES, mutax (0: skip)",
    )
    ap.add_argument(
        "--devices",
        type=int,
        default=None,
        help="shard the runs axis over N devices (passed to runner.run)",
    )
    ap.add_argument(
        "--quick",
        action="store_true",
        help="smoke preset: 3 seeds, 40 generations (budget 80), fd, DE and EDE, "
        "the ablations, 5 polish steps, no race, no MuJoCo; into "
        "results/study-quick/",
    )
    ap.add_argument("--doc", default=None, help="Markdown out (default docs/RESULTS.md)")
    ap.add_argument("--img-dir", default=None, help="figures (default docs/img; '' for none)")
    ap.add_argument("--json", default=None, help="raw summary (default docs/data/results.json)")
    ap.add_argument("--bench-json", default="results/bench/optimizer_wall_time.json")
    ap.add_argument(
        "--cache-dir",
        default=".jax_cache",
        help="JAX persistent compilation cache ('' for none): reruns skip compiles",
    )
    ap.add_argument(
        "--render-only",
        default=None,
        metavar="RAW.json",
        help="rewrite the document (and figures) from a saved raw summary",
    )
    args = ap.parse_args(argv_list[1:])
    if args.quick:
        args.seeds, args.generations, args.chunk, args.polish_steps = 3, 40, 20, 5
        args.sim_steps, args.const_grid, args.const_generations = 0, 3, 5
        args.budgets, args.race_seconds, args.ablations = [80], 0.0, True
        args.modes, args.algos = ["fd"], ["de", "ede"]
    root = "results/study-quick" if args.quick else None
    args.doc = args.doc or (f"{root}/RESULTS.md" if root else "docs/RESULTS.md")
    if args.img_dir is None:
        args.img_dir = f"{root}/img" if root else "docs/img"
    full = all(
        getattr(args, k) == v if k != "budgets" else sorted(args.budgets) == v
        for k, v in sr.FULL_STUDY.items()
    )
    # only a full study writes the raw summary that is committed beside the docs
    args.json = args.json or (
        f"{root}/results.json"
        if root
        else "docs/data/results.json"
        if full
        else "results/study/results.json"
    )
    if args.seeds < 2:
        ap.error("--seeds must be >= 2")
    if args.generations % args.chunk or any(g % args.chunk for g in args.budgets):
        ap.error("--generations and --budgets must be multiples of --chunk")
    args.argv = argv_list
    return args


def write(path, text):
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as fh:
        fh.write(text)


def main(argv=None):
    args = parse(argv)
    if args.render_only:
        with open(args.render_only) as fh:
            raw = json.load(fh)
    else:
        configure_cpu(devices=1)
        if args.cache_dir:
            jax.config.update("jax_compilation_cache_dir", args.cache_dir)
            jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
        _devices_kw(args.devices)
        # the document is rendered from the JSON text alone, so --render-only gives the same
        raw = json.loads(json.dumps(jsonable(compact(study(args)))))
        write(args.json, json.dumps(raw, separators=(",", ":")) + "\n")
    bench = None
    if args.bench_json and os.path.exists(args.bench_json):
        with open(args.bench_json) as fh:
            bench = json.load(fh)
    doc = sr.render(raw, bench, img_dir=args.img_dir or None, bench_json=args.bench_json)
    write(args.doc, doc)
    print(
        f"wrote {args.doc}"
        + ("" if args.render_only else f", {args.json}")
        + (f" and figures in {args.img_dir}" if args.img_dir else "")
        + f" ({raw['machine']['study_s']:.0f} s of study)"
    )


if __name__ == "__main__":
    main()
