"""The paper's study (§4.1, Tables 3-4, Figs. 6-9): DE and EDE (paper Table 2) trained on the
same seeds ``seed + r``, R runs each; :data:`FILES` written into ``out`` (docs/CLI.md, "reproduce").
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import functools
import importlib
import itertools
import math
import os
import time
from typing import Any, Callable

import numpy as np

import bipedjax as bj
from bipedjax.model import Config
from bipedjax.runner import files
from bipedjax.runner.job import job
from bipedjax.runner.machine import machine_info
from bipedjax.runner.training import TrainSpec, check_resume, make_spec, summarize, train
from bipedjax.sim.mjcf import SimConfig
from bipedjax.study import walk
from bipedjax.study._common import best_weights, complete, csv_text, energies
from bipedjax.study.analysis import best_constant_gait, mann_whitney_u

__all__ = [
    "ALGOS",
    "FILES",
    "PAPER_TABLE3",
    "PAPER_TABLE4",
    "STATE_FILES",
    "reproduce",
    "reproduce_specs",
]

#: The two algorithms of the study, in table order: (key, label).
ALGOS = (("de", "DE"), ("ede", "EDE"))

#: The study's state in its folder (:func:`bipedjax.runner.job.job`): each training's results
#: and checkpoint.
STATE_FILES = tuple(
    f"{kind}_{key}.{ext}"
    for key, _ in ALGOS
    for kind, ext in (("results", "json"), ("checkpoint", "npz"))
)

#: Paper Table 3: E (cm^2) of the 10 runs.
PAPER_TABLE3 = {
    "DE": (
        544.568,
        353.814,
        436.233,
        343.809,
        368.244,
        406.201,
        680.712,
        361.987,
        540.523,
        379.065,
    ),
    "EDE": (
        332.307,
        353.814,
        332.134,
        334.724,
        332.480,
        342.878,
        333.311,
        332.442,
        336.210,
        390.073,
    ),
}
#: Paper Table 4 (MATLAB 2020b, 2x Xeon Silver 4216).
PAPER_TABLE4 = {
    "DE": {
        "best": 343.809,
        "worst": 680.712,
        "mean": 441.516,
        "variance": 1.241e4,
        "wall_s_per_run": 17909.2135660000,
    },
    "EDE": {
        "best": 332.134,
        "worst": 390.073,
        "mean": 342.037,
        "variance": 3.318e2,
        "wall_s_per_run": 18479.5821080000,
    },
}
#: Every file :func:`reproduce` writes.
FILES = (
    "results_de.json",
    "results_ede.json",
    "table3.md",
    "table3.csv",
    "table4.md",
    "fig6_convergence.png",
    "fig7_zmp.png",
    "fig8_joints.png",
    "fig9_gait.png",
    "gait.gif",
    "best_gait_joints.csv",
    "best_gait_joints.json",
    "params.png",
    "walk.json",
    "walk.md",
    "summary.json",
)
_NO_TIMING = dict.fromkeys(("compile_s", "stepping_s_per_run", "first_chunk_s"))

RECONSTRUCTION_NOTE = (
    "This is a reconstruction: the paper leaves the geometry, the inverse kinematics and its "
    "input/output scalings to its reference [18], and bipedjax fixes them as MODEL.md says, so "
    "the numbers come from a different model than the paper's and are not expected to be the "
    "same; compare the ranking and the "
    "spread of DE and EDE, not the values."
)


def reproduce_specs(
    *,
    runs: int = 10,
    generations: int = 2000,
    pop_size: int = 50,
    seed: int = 0,
    config: Config | None = None,
    chunk: int = 100,
    devices: int | None = None,
    params: dict[str, dict[str, Any]] | None = None,
) -> dict[str, TrainSpec]:
    """The two :class:`~bipedjax.runner.TrainSpec` of the study (validated: ValueError naming
    the parameter, as :func:`~bipedjax.runner.make_spec`)."""
    return {
        key: make_spec(
            key,
            runs=runs,
            generations=generations,
            pop_size=pop_size,
            seed=seed,
            config=config,
            chunk=chunk,
            devices=devices,
            params=(params or {}).get(key),
        )
        for key, _ in ALGOS
    }


def _num(x: Any, fmt: str = "{:.3f}") -> str:
    if x is None:
        return "-"
    return fmt.format(float(x)) if math.isfinite(float(x)) else "inf"


def _sci(x: Any) -> str:
    return _num(x, "{:.4g}") if x is not None and abs(float(x)) < 1e4 else _num(x, "{:.3e}")


def _md(cells) -> str:
    return "| " + " | ".join(cells) + " |"


def _table3(per: dict[str, list[float]], stats: dict[str, dict]) -> tuple[str, str]:
    """Table 3 as (Markdown, CSV) from each algorithm's E per run and :func:`summarize`."""
    labels = list(per)
    n = max(len(v) for v in per.values())
    # run r: each algorithm's E, then the paper's (None past its 10 runs)
    rows = list(itertools.zip_longest(*per.values(), *(PAPER_TABLE3[lb] for lb in labels)))[:n]
    lines = [
        "# Table 3: E (LMS, cm^2) after each training run",
        "",
        "Paired runs: run r of DE and of EDE use the same seed (same initial population).",
        "",
        _md(["Run", *labels, *(f"paper {lb}" for lb in labels)]),
        "|---|" + "---:|" * (2 * len(labels)),
    ]
    lines += [_md([str(r + 1), *map(_num, row)]) for r, row in enumerate(rows)]
    lines.append(
        _md(
            ["Average"]
            + [_num(stats[lb]["mean"]) for lb in labels]
            + [_num(PAPER_TABLE4[lb]["mean"]) for lb in labels]
        )
    )
    lines += ["", RECONSTRUCTION_NOTE, "", "inf: the closed loop exploded (E not finite).", ""]
    csv_rows = (
        [["run", *labels]]
        + [[r + 1, *map(repr, row[: len(labels)])] for r, row in enumerate(rows)]
        + [["average"] + [repr(stats[lb]["mean"]) for lb in labels]]
    )
    return "\n".join(lines), csv_text(csv_rows)


class _ChunkTimes:
    """Progress callback: records (generation, elapsed_s), calls ``after_chunk()``, then ``bar``."""

    def __init__(self, bar, after_chunk: Callable[[], Any]):
        self.bar, self.marks, self.after_chunk = bar, [], after_chunk

    def __call__(self, p):
        self.marks.append((int(p.generation), float(p.elapsed_s)))
        self.after_chunk()
        return self.bar(p) if self.bar is not None else None

    def close(self):
        getattr(self.bar, "close", lambda: None)()

    def timing(self, runs: int) -> dict:
        """Compile and stepping per run, from a fresh training's chunk ends."""
        if len(self.marks) < 2:
            return {**_NO_TIMING, "first_chunk_s": self.marks[0][1] if self.marks else None}
        (g1, t1), (g2, t2) = self.marks[0], self.marks[-1]
        rate = (t2 - t1) / (g2 - g1)  # s per generation, whole batch
        return {
            "compile_s": max(t1 - rate * g1, 0.0),
            "stepping_s_per_run": rate * g2 / runs,
            "first_chunk_s": t1,
        }


def _stats_row(name: str, s: dict, median: float, times: list[str]) -> str:
    return _md(
        [
            name,
            _num(s["best"]),
            _num(s["worst"]),
            _num(s["mean"]),
            _num(median),
            _sci(s["variance"]),
            *times,
        ]
    )


def _table4(summary: dict, stats: dict[str, dict]) -> str:
    """Table 4 (Markdown) from the summary.json dict and each algorithm's statistics."""
    head = (
        "| Algorithm | Best (cm^2) | Worst (cm^2) | Mean (cm^2) | Median (cm^2) | "
        "Variance (cm^2) | Time for 1 run (s) | Compile, once per batch (s) | "
        "Stepping, per run (s) |"
    )
    lines = [
        "# Table 4: comparison of E over the runs",
        "",
        head,
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for label, s in stats.items():
        a, t = summary["algos"][label], summary["algos"][label]["timing"]
        lines.append(
            _stats_row(
                f"{label} (bipedjax, {s['n']} runs)",
                s,
                s["median"],
                [
                    _num(a["summary"]["wall_s_per_run"], "{:.2f}"),
                    _num(t["compile_s"], "{:.2f}"),
                    _num(t["stepping_s_per_run"], "{:.3f}"),
                ],
            )
        )
        p = PAPER_TABLE4[label]
        lines.append(
            _stats_row(
                f"{label} (paper)",
                p,
                float(np.median(PAPER_TABLE3[label])),
                [f"{p['wall_s_per_run']:.1f}", "-", "-"],
            )
        )
    cg, rt, machine = summary["constant_gait"], summary["rank_test"], summary["machine"]
    lines.append(
        _md(
            [
                "best constant gait (no network)",
                _num(cg["E"]),
                *["-"] * 4,
                _num(cg["seconds"], "{:.2f}"),
                "-",
                "-",
            ]
        )
    )
    lines += [
        "",
        RECONSTRUCTION_NOTE,
        "",
        "Median and mean side by side: a mean can be carried by one run. DE vs EDE, "
        "Mann-Whitney U (scipy.stats.mannwhitneyu, two-sided, "
        + (
            f"{rt['method']}): U(DE) = {rt['u']:.1f}, p = {rt['p']:.4g}; "
            f"{'significant' if rt['p'] < 0.05 else 'not significant'} at 0.05 with {rt['n']} "
            "runs each."
            if rt.get("p") is not None
            else f"not run: {rt['error']})."
        )
        + " Run r of DE and of EDE share a seed (same initial population).",
        "",
        "Best constant gait: p(k) = (S, H, h, n) = ("
        + ", ".join(f"{v:.3f}" for v in cg["p"])
        + ") cm at every sample (V = 0, W = 0), the best of a 7^4 grid and a 150-generation DE "
        "in this objective (`bipedjax.study.analysis.best_constant_gait`): what the network "
        "has to beat. Its time is the wall time of that search, run on a thread beside the "
        "optimizers (so it shares the cores with them).",
        "",
        "Variance: the sample variance (ddof = 1) of the runs' E, the convention that gives the "
        "paper's Table 4 from its Table 3. Time for 1 run: bipedjax runs all runs of an "
        "algorithm as one batched, compiled program, so this is the wall time of the batch "
        "(compilation included) divided by the number of runs, on "
        f"{machine.get('device')} ({machine.get('cpus')} CPU cores, jax {machine.get('jax')}); "
        "the paper's is MATLAB 2020b on 2x Intel Xeon Silver 4216, one run at a time. Compile: "
        "the first chunk's time less one chunk of stepping, for the whole batch (it does not "
        "shrink with more runs); stepping per run: the later chunks' rate over all generations, "
        "divided by the runs (measured through the progress callback; '-' for a reused result "
        "or a single chunk).",
        "",
        "## Walk card of each algorithm's best gait",
        "",
        walk.walk_markdown(summary["walk"]),
        "MuJoCo plays the best gait over both algorithms (6 steps), the one of the figures and "
        "of best_gait_joints.csv; the other cards say why they were not played.",
        "",
    ]
    return "\n".join(lines)


def _card(w, cfg: Config, roll=None, **sim) -> dict:
    """A walk card without its per-sample arrays; ``sim``: walk_card's MuJoCo arguments."""
    card = walk.walk_card(w, cfg, roll=roll, **{"simulate": False, **sim})
    return {k: v for k, v in card.items() if k != "samples"}


def _constant_gait(cfg: Config) -> tuple[dict, np.ndarray]:
    """The best constant gait as summary.json has it (its search's wall time too), its weights."""
    t0 = time.perf_counter()
    cg = best_constant_gait(cfg)
    seconds = time.perf_counter() - t0
    return {
        "E": cg.energy,
        "p": np.asarray(cg.p).tolist(),
        "evaluations": cg.evaluations,
        "seconds": seconds,
    }, cg.weights


def _preload() -> None:
    """Import what the tables and figures need (matplotlib, PIL, scipy.stats where installed)."""
    for name in (
        "bipedjax.plots",
        "matplotlib.figure",
        "matplotlib.backends.backend_agg",
        "PIL.Image",
        "scipy.stats",
    ):
        with contextlib.suppress(ImportError):
            importlib.import_module(name)


def _history(res: dict) -> np.ndarray:
    return np.asarray([[files.as_float(v) for v in r["history"]] for r in res["runs"]], np.float64)


def _figures(plots, results: dict, roll, cfg: Config, stage: str, runs: int) -> None:
    """Fig. 6 (both algorithms' convergence) and the best gait's figures into ``stage``."""
    plots.plot_convergence(
        {label: _history(results[label]) for _, label in ALGOS},
        os.path.join(stage, "fig6_convergence.png"),
        title=f"Convergence of E, {runs} runs each (cf. paper Fig. 6)",
    )
    plots.save_all(roll, cfg, stage)


def reproduce(
    *,
    runs: int = 10,
    generations: int = 2000,
    pop_size: int = 50,
    seed: int = 0,
    config: Config | None = None,
    chunk: int = 100,
    devices: int | None = None,
    params: dict[str, dict[str, Any]] | None = None,
    out: str | os.PathLike = "results/reproduce",
    resume: bool | str = False,
    overwrite: bool = False,
    progress: Callable[[str], Any] | None = None,
    log: Callable[[str], Any] | None = None,
    simulate: bool | str = "auto",
    sim_config: SimConfig | None = None,
) -> dict[str, Any]:
    """Run the study and write :data:`FILES` into ``out``.

    Args:
      runs, generations, pop_size, seed, config, chunk, devices: of each algorithm, as for
        :func:`~bipedjax.runner.make_spec` (paper: 10, 2000, 50).
      params: algorithm parameters by algorithm, e.g. ``{"de": {"f": 0.5}}`` (default: Table 2).
      out: the output folder (checked before any compute, made if missing).
      resume: continue unfinished trainings and skip finished ones (True, "auto", False: as
        for :func:`bipedjax.runner.job.job` over :data:`STATE_FILES`).
      overwrite: with ``resume=False``, delete an earlier run's :data:`STATE_FILES` first.
      simulate, sim_config: the MuJoCo check of the best gait (as for
        :func:`~bipedjax.study.walk.walk_card`); its verdict is ``summary["verdict"]``.
      progress: ``label -> callable(Progress)`` factory for each training's progress bar.
      log: called with one-line messages.

    Returns:
      The summary.json dict.

    Raises:
      ValueError: a bad argument (before any compute, naming the parameter), ``"resume: ..."``
        (files of other settings), or ``"out=...: in use by ..."``.
      OSError: the files cannot be written (e.g. a full disk).
    """
    specs = reproduce_specs(
        runs=runs,
        generations=generations,
        pop_size=pop_size,
        seed=seed,
        config=config,
        chunk=chunk,
        devices=devices,
        params=params,
    )
    say = log or (lambda s: None)
    with (
        job(out, STATE_FILES, resume=resume, overwrite=overwrite, log=say) as out,
        concurrent.futures.ThreadPoolExecutor(1) as background,
    ):
        paths = {
            key: (
                os.path.join(out, f"checkpoint_{key}.npz"),
                os.path.join(out, f"results_{key}.json"),
            )
            for key, _ in ALGOS
        }
        t0 = time.perf_counter()
        if resume:  # check both algorithms' files before anything is written
            for key, _ in ALGOS:
                check_resume(specs[key], *paths[key])

        @functools.cache
        def constant_gait() -> concurrent.futures.Future:
            # after the first chunk, while the optimizers step (XLA releases the GIL; any
            # earlier, tracing here would slow theirs): the constant gait, then the imports
            future = background.submit(_constant_gait, specs["de"].config)
            background.submit(_preload)
            return future

        results, timing = {}, {}  # by label; timing of the trainings run here only
        for key, label in ALGOS:
            ck, path = paths[key]
            results[label] = complete(path, specs[key], resume)
            if results[label] is not None:
                say(f"{label}: {path} is complete, not rerun")
                continue
            bar = _ChunkTimes(progress(label) if progress is not None else None, constant_gait)
            continued = resume and os.path.exists(ck)  # its first chunk's generation is unknown
            results[label] = files.jsonable(
                train(
                    specs[key],
                    out,
                    resume="auto" if resume else False,
                    progress=bar,
                    log=say,
                    results_name=f"results_{key}.json",
                    checkpoint_name=f"checkpoint_{key}.npz",
                )
            )
            timing[label] = dict(_NO_TIMING) if continued else bar.timing(specs[key].runs)

        from bipedjax import plots  # matplotlib: imported when the figures are drawn

        spec, cfg = specs["de"], specs["de"].config
        per = {label: energies(results[label]) for _, label in ALGOS}
        stats = {lb: {**summarize(e), "median": float(np.median(e))} for lb, e in per.items()}
        best = {lb: best_weights(results[lb], cfg.dim) for lb in per}  # (index, weights)
        rolls = {lb: bj.rollout(w, cfg) for lb, (_, w) in best.items()}
        best_label = min(per, key=lambda lb: per[lb][best[lb][0]])  # DE on ties, as Table 3
        best_i = best[best_label][0]
        best_run = results[best_label]["runs"][best_i]
        constant, constant_weights = constant_gait().result()  # started here if both reused
        try:
            mw = mann_whitney_u(per["DE"], per["EDE"])
            rank = {
                "test": "mann-whitney-u",
                "u": mw.statistic,
                "p": mw.pvalue,
                "method": mw.method,
                "n": len(per["DE"]),
            }
        except ImportError as err:
            rank = {"test": "mann-whitney-u", "p": None, "error": str(err).split(":")[0]}
        with files.staged_outputs(out) as stage:
            # the figures (matplotlib, Python-bound) draw on the background thread while the
            # walk cards and the MuJoCo check (XLA and MuJoCo, which release the GIL) run here
            figures = background.submit(
                _figures, plots, results, rolls[best_label], cfg, stage, spec.runs
            )
            try:
                say("MuJoCo check of the best gait" if simulate is not False else "walk cards")
                played = dict(simulate=simulate, sim_config=sim_config or SimConfig())
                why = "only the best gait over both algorithms is played"
                cards = {
                    f"{lb} best (run {i + 1})": _card(
                        w, cfg, rolls[lb], why_not=why, **(played if lb == best_label else {})
                    )
                    for lb, (i, w) in best.items()
                }
                cards["best constant gait"] = _card(constant_weights, cfg, why_not=why)
                best_card = f"{best_label} best (run {best_i + 1})"
            finally:  # the figures end (or fail) before the stage goes
                figures.exception()
            summary = {
                "format": "bipedjax.reproduce/1",
                "config": cfg.to_dict(),
                "runs": spec.runs,
                "generations": spec.generations,
                "pop_size": spec.pop_size,
                "seeds": spec.seeds,
                "algos": {
                    label: {
                        "results": f"results_{key}.json",
                        "reused": label not in timing,
                        "per_run": [r["best_fitness"] for r in results[label]["runs"]],
                        "summary": results[label]["summary"],
                        "params": results[label]["optimizer"]["params"],
                        "median": stats[label]["median"],
                        "timing": timing.get(label, dict(_NO_TIMING)),
                        "paper": {"per_run": list(PAPER_TABLE3[label]), **PAPER_TABLE4[label]},
                    }
                    for key, label in ALGOS
                },
                "best": {
                    "algo": best_label,
                    "run": best_i + 1,
                    "index": best_i,
                    "seed": best_run["seed"],
                    "E": best_run["best_fitness"],
                    "E1": best_run["E1"],
                    "E2": best_run["E2"],
                },
                "constant_gait": constant,
                "rank_test": rank,
                "walk": cards,
                "verdict": cards[best_card]["verdict"],
                "sim_config": played["sim_config"].to_dict(),
                "files": list(FILES),
                "note": RECONSTRUCTION_NOTE,
                "wall_s": None,  # set once the files are written
                "machine": machine_info(),
            }
            say("writing tables and figures")
            t3_md, t3_csv = _table3(per, stats)
            for name, text in (
                ("table3.md", t3_md),
                ("table3.csv", t3_csv),
                ("table4.md", _table4(summary, stats)),
            ):
                files.atomic_write_text(os.path.join(stage, name), text)
            walk.write_gait_csv(rolls[best_label], os.path.join(stage, "best_gait_joints.csv"), cfg)
            walk.write_walk(cards, stage)
            figures.result()  # its error, if any, here
            summary["wall_s"] = time.perf_counter() - t0
            files.atomic_write_json(os.path.join(stage, "summary.json"), summary)
        say(
            f"best gait: {best_label} run {best_i + 1} (seed {best_run['seed']}; Table 3's "
            f"numbering), E = {_num(per[best_label][best_i])}"
        )
        return summary
