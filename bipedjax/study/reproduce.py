"""The paper's study (§4.1, Tables 3-4, Figs. 6-9): DE vs EDE, R runs each, tables and figures.

:func:`reproduce` trains DE and EDE (paper Table 2 settings: NP = 50, G = 2000, 10 runs by
default) with :func:`bipedjax.runner.train`, both algorithms on the same seeds ``seed + r``
(so run r of DE and run r of EDE start from the same initial population: a paired
comparison), and writes into ``out``:

* ``results_de.json``, ``results_ede.json`` (the ``bipedjax train`` format) and their
  checkpoints ``checkpoint_de.npz``, ``checkpoint_ede.npz``;
* ``table3.md`` / ``table3.csv``: E of every run and the average (paper Table 3, whose
  numbers stand beside ours in the .md);
* ``table4.md``: best, worst, mean, median, sample variance (ddof = 1, which is what
  reproduces the paper's own Table 4 from its Table 3) and wall time per run, with the
  paper's values; the time split into compile (first chunk minus one chunk of stepping,
  measured through the progress callback) and stepping per run; the best constant gait
  (:func:`bipedjax.study.analysis.best_constant_gait`, no network) as a row; the DE-vs-EDE
  Mann-Whitney p (scipy, where installed); and the walk card
  (:func:`bipedjax.study.walk.walk_card`, no MuJoCo) of each algorithm's best gait;
* ``fig6_convergence.png`` (every run dashed, the mean bold; DE blue, EDE red),
  ``fig7_zmp.png``, ``fig8_joints.png``, ``fig9_gait.png``, ``gait.gif``,
  ``best_gait_joints.csv`` (t and the ten angles in degrees) and ``params.png`` for the best
  gait over both algorithms;
* ``summary.json``: all of the above, machine-readable.

Runs are numbered 1..R wherever a person reads them (Table 3, the messages, ``summary.json``'s
``best.run``); ``best.index`` is the 0-based index into the results file's ``runs``.

Resumable: each algorithm's training has its own checkpoint; with ``resume=True`` an
algorithm whose results file exists with the same fingerprint and generations is not rerun,
an unfinished one (or one asked for more generations) continues from its checkpoint, and any
difference of settings is refused before anything is written. The folder is locked while the
study writes it. Tables and figures are staged in a hidden folder and moved in file by file
(each file appears whole or not at all).
"""

from __future__ import annotations

import csv
import io as _stdio
import math
import os
import time
from typing import Any, Callable

import numpy as np

import bipedjax as bj
from bipedjax.model import Config
from bipedjax.runner import files
from bipedjax.runner.machine import machine_info
from bipedjax.runner.train import TrainSpec, check_resume, make_spec, summarize, train
from bipedjax.study import walk
from bipedjax.study.analysis import best_constant_gait, mann_whitney_u

__all__ = ["ALGOS", "PAPER_TABLE3", "PAPER_TABLE4", "FILES", "reproduce", "reproduce_specs"]

#: The two algorithms of the study, in table order: (key, label).
ALGOS = (("de", "DE"), ("ede", "EDE"))

#: Paper Table 3: E (cm^2) of the 10 runs.
PAPER_TABLE3 = {
    "DE": (544.568, 353.814, 436.233, 343.809, 368.244, 406.201, 680.712, 361.987, 540.523,
           379.065),
    "EDE": (332.307, 353.814, 332.134, 334.724, 332.480, 342.878, 333.311, 332.442, 336.210,
            390.073),
}
#: Paper Table 3's average row.
PAPER_TABLE3_AVERAGE = {"DE": 441.516, "EDE": 342.037}
#: Paper Table 4 (MATLAB 2020b, 2x Xeon Silver 4216).
PAPER_TABLE4 = {
    "DE": {"best": 343.809, "worst": 680.712, "mean": 441.516, "variance": 1.241e4,
           "wall_s_per_run": 17909.2135660000},
    "EDE": {"best": 332.134, "worst": 390.073, "mean": 342.037, "variance": 3.318e2,
            "wall_s_per_run": 18479.5821080000},
}
#: Every file :func:`reproduce` writes.
FILES = ("results_de.json", "results_ede.json", "table3.md", "table3.csv", "table4.md",
         "fig6_convergence.png", "fig7_zmp.png", "fig8_joints.png", "fig9_gait.png", "gait.gif",
         "best_gait_joints.csv", "params.png", "walk.json", "walk.md", "summary.json")

RECONSTRUCTION_NOTE = (
    "This is a reconstruction: the paper leaves the geometry, the inverse kinematics and its "
    "input/output scalings to its reference [18], and bipedjax fixes them as MODEL.md says, so "
    "the numbers come from a different model than the paper's and are not expected to be the "
    "same; compare the ranking and the spread of DE and EDE, not the values."
)


def reproduce_specs(*, runs: int = 10, generations: int = 2000, pop_size: int = 50,
                    seed: int = 0, config: Config | None = None, chunk: int = 100,
                    devices: int | None = None,
                    params: dict[str, dict[str, Any]] | None = None) -> dict[str, TrainSpec]:
    """The two :class:`~bipedjax.runner.TrainSpec` of the study (validated: ValueError naming
    the parameter, as :func:`~bipedjax.runner.make_spec`)."""
    params = params or {}
    return {key: make_spec(key, runs=runs, generations=generations, pop_size=pop_size,
                           seed=seed, config=config, chunk=chunk, devices=devices,
                           params=params.get(key))
            for key, _ in ALGOS}


def _num(x: Any, fmt: str = "{:.3f}") -> str:
    if x is None:
        return "-"
    x = float(x)
    if not math.isfinite(x):
        return "inf"
    return fmt.format(x)


def _sci(x: Any) -> str:
    return _num(x, "{:.4g}") if x is not None and abs(float(x)) < 1e4 else _num(x, "{:.3e}")


def _table3(results: dict[str, dict]) -> tuple[str, str]:
    labels = [label for _, label in ALGOS]
    per = {label: [files.as_float(r["best_fitness"]) for r in results[label]["runs"]]
           for label in labels}
    n = max(len(v) for v in per.values())
    avg = {label: (float(np.mean(v)) if np.all(np.isfinite(v)) else math.inf)
           for label, v in per.items()}
    lines = ["# Table 3: E (LMS, cm^2) after each training run", "",
             "Paired runs: run r of DE and of EDE use the same seed (same initial population).",
             "", "| Run | " + " | ".join(labels) + " | " +
             " | ".join(f"paper {lb}" for lb in labels) + " |",
             "|---|" + "---:|" * (2 * len(labels))]
    for r in range(n):
        ours = [_num(per[lb][r]) if r < len(per[lb]) else "-" for lb in labels]
        paper = [_num(PAPER_TABLE3[lb][r]) if r < len(PAPER_TABLE3[lb]) else "-" for lb in labels]
        lines.append(f"| {r + 1} | " + " | ".join(ours + paper) + " |")
    lines.append("| Average | " + " | ".join([_num(avg[lb]) for lb in labels] +
                                            [_num(PAPER_TABLE3_AVERAGE[lb]) for lb in labels])
                 + " |")
    lines += ["", RECONSTRUCTION_NOTE, "", "inf: the closed loop exploded (E not finite).", ""]
    buf = _stdio.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["run"] + labels)
    for r in range(n):
        w.writerow([r + 1] + [repr(per[lb][r]) if r < len(per[lb]) else "" for lb in labels])
    w.writerow(["average"] + [repr(avg[lb]) for lb in labels])
    return "\n".join(lines), buf.getvalue()


class _ChunkTimes:
    """A progress callback that records (generation, elapsed_s) after every chunk and passes
    the Progress on to ``bar`` (its return value too: True stops the run)."""

    def __init__(self, bar):
        self.bar, self.marks = bar, []

    def __call__(self, p):
        self.marks.append((int(p.generation), float(p.elapsed_s)))
        return self.bar(p) if self.bar is not None else None

    def close(self):
        if self.bar is not None and hasattr(self.bar, "close"):
            self.bar.close()


def _timing(marks: list[tuple[int, float]], runs: int, start_generation: int = 0) -> dict:
    """Compile and stepping apart, from the chunk ends: the first chunk holds the compile
    (and the initial population), the later chunks are stepping alone, so stepping per
    generation = (t_last - t_first) / (g_last - g_first) and compile = t_first - that rate x
    the first chunk's generations. None where there is one chunk only."""
    if len(marks) < 2:
        return {"compile_s": None, "stepping_s_per_run": None, "first_chunk_s": (
            marks[0][1] if marks else None)}
    (g1, t1), (g2, t2) = marks[0], marks[-1]
    rate = (t2 - t1) / (g2 - g1)  # s per generation, whole batch
    total_gens = g2 - start_generation
    return {"compile_s": max(t1 - rate * (g1 - start_generation), 0.0),
            "stepping_s_per_run": rate * total_gens / runs, "first_chunk_s": t1}


def _table4(results: dict[str, dict], machine: dict, extras: dict | None = None) -> str:
    extras = extras or {}
    timing = extras.get("timing", {})
    head = ("| Algorithm | Best (cm^2) | Worst (cm^2) | Mean (cm^2) | Median (cm^2) | "
            "Variance (cm^2) | Time for 1 run (s) | Compile, once per batch (s) | "
            "Stepping, per run (s) |")
    lines = ["# Table 4: comparison of E over the runs", "", head,
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for _, label in ALGOS:
        s = summarize([r["best_fitness"] for r in results[label]["runs"]])
        s["wall_s_per_run"] = results[label]["summary"]["wall_s_per_run"]
        n = len(results[label]["runs"])
        med = float(np.median([files.as_float(r["best_fitness"]) for r in results[label]["runs"]]))
        t = timing.get(label, {})
        lines.append(f"| {label} (bipedjax, {n} runs) | {_num(s['best'])} | {_num(s['worst'])} | "
                     f"{_num(s['mean'])} | {_num(med)} | {_sci(s['variance'])} | "
                     f"{_num(s['wall_s_per_run'], '{:.2f}')} | {_num(t.get('compile_s'), '{:.2f}')} | "
                     f"{_num(t.get('stepping_s_per_run'), '{:.3f}')} |")
        p = PAPER_TABLE4[label]
        lines.append(f"| {label} (paper) | {_num(p['best'])} | {_num(p['worst'])} | "
                     f"{_num(p['mean'])} | {_num(float(np.median(PAPER_TABLE3[label])))} | "
                     f"{_sci(p['variance'])} | {p['wall_s_per_run']:.1f} | - | - |")
    cg = extras.get("constant_gait")
    if cg is not None:
        lines.append(f"| best constant gait (no network) | {_num(cg['E'])} | - | - | - | - | "
                     f"{_num(cg['seconds'], '{:.2f}')} | - | - |")
    lines += ["", RECONSTRUCTION_NOTE, ""]
    rt = extras.get("rank_test")
    if rt is not None:
        lines.append(
            "Median and mean side by side: a mean can be carried by one run. DE vs EDE, "
            "Mann-Whitney U (scipy.stats.mannwhitneyu, two-sided, "
            + (f"{rt['method']}): U(DE) = {rt['u']:.1f}, p = {rt['p']:.4g}; "
               f"{'significant' if rt['p'] < 0.05 else 'not significant'} at 0.05 with {rt['n']} runs each."
               if rt.get("p") is not None else f"not run: {rt['error']}).")
            + " Run r of DE and of EDE share a seed (same initial population).")
        lines.append("")
    if cg is not None:
        lines.append(
            "Best constant gait: p(k) = (S, H, h, n) = (" + ", ".join(f"{v:.3f}" for v in cg["p"])
            + ") cm at every sample (V = 0, W = 0), the best of a 7^4 grid and a 150-generation DE "
            "in this objective (`bipedjax.study.analysis.best_constant_gait`): what the network "
            "has to beat.")
        lines.append("")
    lines.append(
        "Variance: the sample variance (ddof = 1) of the runs' E, the convention that gives the "
        "paper's Table 4 from its Table 3. Time for 1 run: bipedjax runs all runs of an "
        "algorithm as one batched, compiled program, so this is the wall time of the batch "
        "(compilation included) divided by the number of runs, on "
        f"{machine.get('device')} ({machine.get('cpus')} CPU cores, jax {machine.get('jax')}); "
        "the paper's is MATLAB 2020b on 2x Intel Xeon Silver 4216, one run at a time. Compile: "
        "the first chunk's time less one chunk of stepping, for the whole batch (it does not "
        "shrink with more runs); stepping per run: the later chunks' rate over all generations, "
        "divided by the runs (measured through the progress callback; '-' for a reused result "
        "or a single chunk).")
    lines.append("")
    cards = extras.get("walk")
    if cards:
        lines += ["## Walk card of each algorithm's best gait", "", walk.walk_markdown(cards),
                  "MuJoCo is not run here (`bipedjax simulate` or `bipedjax design` do); "
                  "docs/RESULTS.md has the study's walk cards with it.", ""]
    return "\n".join(lines)


def _extras(results: dict[str, dict], cfg: Config, timing: dict) -> dict:
    """Table 4's additions: the constant gait, the rank test, the walk cards."""
    t0 = time.perf_counter()
    cg = best_constant_gait(cfg)
    constant = {"E": cg.energy, "p": np.asarray(cg.p).tolist(), "evaluations": cg.evaluations,
                "seconds": time.perf_counter() - t0}
    e = {label: [files.as_float(r["best_fitness"]) for r in results[label]["runs"]]
         for _, label in ALGOS}
    try:
        mw = mann_whitney_u(e["DE"], e["EDE"])
        rank = {"test": "mann-whitney-u", "u": mw.statistic, "p": mw.pvalue, "method": mw.method,
                "n": len(e["DE"])}
    except ImportError as err:
        rank = {"test": "mann-whitney-u", "p": None, "error": str(err).split(":")[0]}
    cards = {}
    for _, label in ALGOS:
        runs = results[label]["runs"]
        i = int(np.argmin(e[label]))
        w = files.check_weights(runs[i]["best_weights"], cfg.dim, "best_weights")
        c = walk.walk_card(w, cfg, simulate=False)
        c.pop("samples", None)
        cards[f"{label} best (run {i + 1})"] = c
    c = walk.walk_card(cg.weights, cfg, simulate=False)
    c.pop("samples", None)
    cards["best constant gait"] = c
    return {"constant_gait": constant, "rank_test": rank, "walk": cards, "timing": timing}


def _history(res: dict) -> np.ndarray:
    return np.asarray([[files.as_float(v) for v in r["history"]] for r in res["runs"]], np.float64)


def reproduce(*, runs: int = 10, generations: int = 2000, pop_size: int = 50, seed: int = 0,
              config: Config | None = None, chunk: int = 100, devices: int | None = None,
              params: dict[str, dict[str, Any]] | None = None,
              out: str | os.PathLike = "results/reproduce", resume: bool = False,
              progress: Callable[[str], Any] | None = None,
              log: Callable[[str], Any] | None = None) -> dict[str, Any]:
    """Run the study and write its files (module docstring) into ``out``.

    Args:
      runs, generations, pop_size, seed: of each algorithm (paper: 10, 2000, 50).
      config: the model (default ``Config()``, accel "fd").
      chunk: generations per compiled scan (progress/checkpoint interval).
      devices: JAX devices to spread the runs over (None: all).
      params: algorithm parameters by algorithm, e.g. ``{"de": {"f": 0.5}, "ede":
        {"threshold": 1e-3}}`` (default: the paper's Table 2).
      out: the output folder (checked before any compute, made if missing).
      resume: continue unfinished trainings and skip finished ones.
      progress: ``label -> callable(Progress)`` factory for each training's progress bar.
      log: called with one-line messages.

    Returns:
      The summary.json dict.

    Raises:
      ValueError: a bad argument (before any compute, naming the parameter), ``resume``
        with files of other settings (``"resume: ..."``), or another process writing
        ``out`` (``"out=...: in use by ..."``).
      OSError: the files cannot be written (e.g. a full disk).
    """
    specs = reproduce_specs(runs=runs, generations=generations, pop_size=pop_size, seed=seed,
                            config=config, chunk=chunk, devices=devices, params=params)
    out = files.check_out_dir(out)
    say = log or (lambda s: None)
    with files.locked(out, log=say):
        return _reproduce(specs, out, resume=resume, progress=progress, say=say)


def _reproduce(specs: dict[str, TrainSpec], out: str, *, resume: bool,
               progress: Callable[[str], Any] | None, say: Callable[[str], Any]) -> dict:
    t0 = time.perf_counter()
    results: dict[str, dict] = {}
    reused: dict[str, bool] = {}
    timing: dict[str, dict] = {}
    spec = specs["de"]
    runs, generations, pop_size = spec.runs, spec.generations, spec.pop_size
    if resume:  # check both algorithms' files before anything is written
        for key, _ in ALGOS:
            check_resume(specs[key], os.path.join(out, f"checkpoint_{key}.npz"),
                         os.path.join(out, f"results_{key}.json"))
    for key, label in ALGOS:
        spec = specs[key]
        path = os.path.join(out, f"results_{key}.json")
        if resume and os.path.exists(path):
            saved = files.read_json(path)
            if saved.get("optimizer", {}).get("generations") == spec.generations:
                say(f"{label}: {path} is complete, not rerun")
                results[label], reused[label] = saved, True
                continue
        bar = _ChunkTimes(progress(label) if progress is not None else None)
        start = 0
        if resume and os.path.exists(os.path.join(out, f"checkpoint_{key}.npz")):
            start = None  # continued: the first chunk's generation is not known here
        results[label] = files.jsonable(train(spec, out, resume=resume, progress=bar, log=say,
                                              results_name=f"results_{key}.json",
                                              checkpoint_name=f"checkpoint_{key}.npz"))
        reused[label] = False
        timing[label] = (_timing(bar.marks, spec.runs) if start == 0 else
                         {"compile_s": None, "stepping_s_per_run": None, "first_chunk_s": None})

    from bipedjax import plots  # matplotlib: imported when the figures are drawn

    cfg = specs["de"].config
    cands = [(files.as_float(r["best_fitness"]), label, i) for _, label in ALGOS
             for i, r in enumerate(results[label]["runs"])]
    best_e, best_label, best_i = min(cands, key=lambda c: c[0])
    best_run = results[best_label]["runs"][best_i]
    w = files.check_weights(best_run["best_weights"], cfg.dim, "best_weights")
    machine = machine_info()
    t3_md, t3_csv = _table3(results)
    extras = _extras(results, cfg, timing)
    say("writing tables and figures")
    with files.staged_outputs(out) as stage:
        with open(os.path.join(stage, "table3.md"), "w", encoding="utf-8") as fh:
            fh.write(t3_md)
        with open(os.path.join(stage, "table3.csv"), "w", encoding="utf-8") as fh:
            fh.write(t3_csv)
        with open(os.path.join(stage, "table4.md"), "w", encoding="utf-8") as fh:
            fh.write(_table4(results, machine, extras))
        plots.plot_convergence({label: _history(results[label]) for _, label in ALGOS},
                               os.path.join(stage, "fig6_convergence.png"),
                               title=f"Convergence of E, {runs} runs each (cf. paper Fig. 6)")
        ro = bj.rollout(w, cfg)
        plots.save_all(ro, cfg, stage)
        walk.write_walk(extras["walk"], stage)
        summary = {
            "format": "bipedjax.reproduce/1",
            "config": cfg.to_dict(),
            "runs": runs,
            "generations": generations,
            "pop_size": pop_size,
            "seeds": specs["de"].seeds,
            "algos": {label: {
                "results": f"results_{key}.json",
                "reused": reused[label],
                "per_run": [r["best_fitness"] for r in results[label]["runs"]],
                "summary": results[label]["summary"],
                "params": results[label]["optimizer"]["params"],
                "median": float(np.median([files.as_float(r["best_fitness"])
                                           for r in results[label]["runs"]])),
                "timing": timing.get(label, {"compile_s": None, "stepping_s_per_run": None,
                                             "first_chunk_s": None}),
                "paper": {"per_run": list(PAPER_TABLE3[label]), **PAPER_TABLE4[label]},
            } for key, label in ALGOS},
            "best": {"algo": best_label, "run": best_i + 1, "index": best_i,
                     "seed": best_run["seed"],
                     "E": best_run["best_fitness"], "E1": best_run["E1"], "E2": best_run["E2"]},
            "constant_gait": extras["constant_gait"],
            "rank_test": extras["rank_test"],
            "walk": extras["walk"],
            "files": list(FILES),
            "note": RECONSTRUCTION_NOTE,
            "wall_s": time.perf_counter() - t0,
            "machine": machine,
        }
        files.atomic_write_json(os.path.join(stage, "summary.json"), summary)
    say(f"best gait: {best_label} run {best_i + 1} (seed {best_run['seed']}; Table 3's numbering), "
        f"E = {_num(best_e)}")
    return summary
