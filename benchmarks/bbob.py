"""COCO/BBOB experiment: bipedjax's DE, EDE, SHADE, L-SHADE beside evosax's DE and CMA-ES,
SciPy's and mutax's ``differential_evolution``, on the noiseless ``bbob`` suite through the real
COCO experiment package (``cocoex``), post-processed by ``cocopp`` (docs/BENCHMARKS.md).

Every point an optimizer evaluates goes through the ``cocoex`` problem with the ``bbob``
observer attached, in the order asked, so COCO's logger records every evaluation; there is no
second implementation of the functions to check (``cocoex`` computes every value the optimizers
see). What the optimizers see is ``f(x) - f_opt`` (``cocoex.BareProblem(...).best_value()``):
bipedjax, evosax and mutax work in float32, which cannot resolve the 1e-8 target of a value
like ``f_opt = 79.48``; every optimizer here is invariant to adding a constant to f (selection
compares values, SHADE's weights use differences), so the offset changes only the rounding.

Per problem (function, dimension, instance) and algorithm: independent restarts (new seed) until
``budget_mult * D`` evaluations are spent or the final target ``f_opt + 1e-8`` is hit. A run
of a bipedjax algorithm or an evosax one ends (and the next starts) when its population's
fitness has collapsed, ``std(f) <= 1e-12 + 1e-8 |mean(f)|``; SciPy's and mutax's runs end by
their own default rule (``tol = 0.01``); a run also ends at the remaining budget (L-SHADE's
schedule spans the remaining budget, and its +inf inactive rows keep the collapse rule from
firing, so it is one run per problem unless it ends early). Settings:

* de, ede, shade: NP = max(10 D, 20), box [-5, 5]^D, the library's defaults (paper / SHADE
  2013); lshade: NP_init = 18 D, the schedule spanning the run's remaining budget.
* evosax_de: ``DifferentialEvolution`` defaults (best/1/bin, F 0.8, CR 0.9), NP = max(10 D,
  20), the initial population uniform in [-5, 5]^D, no bounds (bbob is defined everywhere).
* evosax_cma: ``CMA_ES``, lambda = 4 + floor(3 ln D), mean uniform in [-4, 4]^D, sigma0 = 2
  (COCO's usual start).
* scipy_de: ``scipy.optimize.differential_evolution`` defaults (best1bin, popsize 15, tol 0.01,
  L-BFGS-B polish), ``vectorized=True`` (deferred updating).
* mutax_de: ``mutax.differential_evolution`` defaults (popsize 15, tol 0.01), deferred and
  vectorized, no polish (its objective is a host callback, which has no gradient).

Usage::

    PYTHONPATH=$PWD python benchmarks/bbob.py --dims 2,3,5,10,20 --instances 1-15 \\
        --budget-mult 10000 --out results/bbob          # the full campaign
    PYTHONPATH=$PWD python benchmarks/bbob.py --doc-only --out results/bbob \\
        --doc docs/BENCHMARKS.md                         # the page again, from summary.json

The campaign runs in units of one algorithm on one dimension; each unit's record is written to
``units/<algo>_dNN.json`` when it ends, and a rerun with the same settings skips the finished
units, so a killed campaign loses at most the unit it was in. Several processes may share one
``--out`` when they run different ``--algos`` (then ``--post-only`` with all of them gathers the
units, runs cocopp and writes the page; a unit not finished by then is named on the page as not
run, and its partial COCO data are moved to ``partial/``, out of cocopp's reach).

Output under ``--out``: ``exdata/<algo>/dNN/`` (COCO's layout, one folder per algorithm and
dimension), ``units/``, ``ppdata/`` (cocopp's figures and tables), ``summary.json``; ``--doc``
writes the Markdown page, copies the 5-D (and other) ECDF figures into ``docs/img/`` and the
summary into ``docs/data/bbob.json`` (the page's raw numbers, committed beside it).
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import glob
import json
import math
import os
import shutil
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import meta  # noqa: E402

__all__ = [
    "ALGOS",
    "Objective",
    "OutOfBudget",
    "finished_unit",
    "fractions",
    "main",
    "render_doc",
    "run_problem",
    "run_unit",
    "write_doc",
]

ALGOS = ("de", "ede", "shade", "lshade", "evosax_de", "evosax_cma", "scipy_de", "mutax_de")
LABELS = {
    "de": "DE",
    "ede": "EDE",
    "shade": "SHADE",
    "lshade": "L-SHADE",
    "evosax_de": "evosax-DE",
    "evosax_cma": "evosax-CMA-ES",
    "scipy_de": "SciPy-DE",
    "mutax_de": "mutax-DE",
}
TARGETS = 10.0 ** np.arange(2.0, -8.01, -0.2)  # COCO's 51 targets on f - f_opt
STALL_TOL, STALL_ATOL = 1e-8, 1e-12


class OutOfBudget(Exception):
    """The problem's budget is spent or its final target is hit: the restarts stop."""


class Objective:
    """``f - f_opt`` of a ``cocoex`` problem on rows ``(M, D)``, every row evaluated (and logged)
    by the problem in order; raises :class:`OutOfBudget` once the budget is spent or the final
    target hit (``soft``: returns +inf for the remaining rows instead, for host callbacks)."""

    def __init__(self, problem, budget: int, fopt: float, soft: bool = False):
        self.problem, self.budget, self.fopt, self.soft = problem, int(budget), fopt, soft
        self.best = math.inf  # best f - f_opt seen
        self.done = False

    @property
    def remaining(self) -> int:
        return self.budget - self.problem.evaluations

    def __call__(self, x) -> np.ndarray:
        p = self.problem
        x = np.asarray(x, np.float64).reshape(-1, p.dimension)
        out = np.full(x.shape[0], np.inf)
        n = 0 if self.done else min(x.shape[0], self.budget - p.evaluations)
        hit = self.fopt + 1e-8 * (1 + 1e-6)  # the final target, a little wide: confirmed below
        for j in range(n):
            v = out[j] = p(x[j])
            if v <= hit and p.final_target_hit:
                self.done, n = True, j + 1
                break
        out[:n] -= self.fopt
        if n:
            self.best = min(self.best, float(np.min(out[:n])))
        if n < x.shape[0]:
            self.done = True
            if not self.soft:
                raise OutOfBudget
        return out


def _stalled(f) -> bool:
    f = np.asarray(f, np.float64)
    return bool(np.all(np.isfinite(f)) and np.std(f) <= STALL_ATOL + STALL_TOL * abs(np.mean(f)))


def _pop_size(algo: str, d: int) -> int:
    return {"lshade": 18 * d, "evosax_cma": 4 + int(3 * math.log(d))}.get(algo, max(10 * d, 20))


def _bipedjax(algo: str, obj: Objective, d: int, seed: int) -> None:
    from bipedjax import optimizers as opt

    n = _pop_size(algo, d)
    left = obj.remaining
    params, gens = {}, max(left // n, 1)
    if algo == "lshade":
        params = {"max_evals_per_dim": max(left / d, 1.0)}
        gens = max(opt.lshade.generations_for(left, n), 1)
    opt.minimize(
        obj,
        -5.0,
        5.0,
        dim=d,
        algo=algo,
        pop_size=n,
        generations=gens,
        seed=seed,
        jax_fn=False,
        tol=STALL_TOL,
        atol=STALL_ATOL,
        **params,
    )


_EVOSAX = {}


def _evosax_programs(algo: str, d: int):
    """evosax's strategy, its default params and one jitted ask and tell per generation (the
    generation's keys split inside, so a generation is two dispatches), made once per (algo, D)."""
    import jax
    import jax.numpy as jnp
    from evosax.algorithms import CMA_ES, DifferentialEvolution

    if (algo, d) not in _EVOSAX:
        n = _pop_size(algo, d)
        cls = CMA_ES if algo == "evosax_cma" else DifferentialEvolution
        es = cls(population_size=n, solution=jnp.zeros(d, jnp.float32))
        params = es.default_params
        if algo == "evosax_cma":
            params = params.replace(std_init=jnp.float32(2.0))

        def ask(key, g, state):
            k_ask, _ = jax.random.split(jax.random.fold_in(key, g))
            return es.ask(k_ask, state, params)

        def tell(key, g, x, f, state):
            _, k_tell = jax.random.split(jax.random.fold_in(key, g))
            return es.tell(k_tell, x, f, state, params)[0]

        _EVOSAX[algo, d] = (es, params, jax.jit(ask), jax.jit(tell))
    return _EVOSAX[algo, d]


def _evosax(algo: str, obj: Objective, d: int, seed: int) -> None:
    import jax
    import jax.numpy as jnp

    n = _pop_size(algo, d)
    es, params, ask, tell = _evosax_programs(algo, d)
    key = jax.random.PRNGKey(seed)
    k_init, k_x, key = jax.random.split(key, 3)
    if algo == "evosax_cma":
        state = es.init(k_init, jax.random.uniform(k_x, (d,), minval=-4.0, maxval=4.0), params)
    else:
        x = jax.random.uniform(k_x, (n, d), minval=-5.0, maxval=5.0)
        state = es.init(k_init, x, jnp.asarray(obj(x), jnp.float32), params)
    for g in range(10**9):
        x, state = ask(key, g, state)
        f = obj(x)
        state = tell(key, g, x, np.asarray(f, np.float32), state)
        if _stalled(f):
            return


def _scipy(obj: Objective, d: int, seed: int) -> None:
    from scipy.optimize import differential_evolution

    n = 15 * d
    maxiter = max(obj.remaining // n - 1, 1)
    differential_evolution(
        lambda x: obj(np.asarray(x).T),
        [(-5.0, 5.0)] * d,
        rng=seed,
        maxiter=maxiter,
        vectorized=True,
        updating="deferred",
    )


_MUTAX = {"obj": None}  # the problem the one compiled mutax objective evaluates now


def _mutax_cols(x):
    """mutax's vectorized objective: x (D, S) -> (S,), evaluated on the host by cocoex (one
    function object, so mutax compiles once per dimension, not once per problem)."""
    import jax
    import jax.numpy as jnp

    spec = jax.ShapeDtypeStruct(x.shape[1:], jnp.float32)
    return jax.pure_callback(
        lambda v: _MUTAX["obj"](np.asarray(v).T).astype(np.float32),
        spec,
        x,
        vmap_method="sequential",
    )


def _mutax(obj: Objective, d: int, seed: int) -> None:
    import jax
    import jax.numpy as jnp
    import mutax

    obj.soft = True
    _MUTAX["obj"] = obj
    maxiter = max(obj.remaining // (15 * d) - 1, 1)
    bounds = jnp.asarray([[-5.0, 5.0]] * d, jnp.float32)
    mutax.differential_evolution(
        _mutax_cols,
        bounds,
        key=jax.random.key(seed),
        maxiter=jnp.asarray(maxiter),
        polish=False,
        updating="deferred",
        vectorized=True,
    )


def run_problem(algo: str, problem, observer, budget_mult: float, seed0: int = 0) -> dict:
    """Independent restarts of ``algo`` on one observed ``cocoex`` problem until the budget or
    the final target; ``{"evals", "restarts", "best", "seconds"}``."""
    import cocoex

    d = problem.dimension
    fopt = cocoex.BareProblem("bbob", problem.id_function, d, problem.id_instance).best_value()
    obj = Objective(problem, int(budget_mult * d), fopt)
    t0, restarts = time.perf_counter(), 0
    while obj.remaining > 0 and not problem.final_target_hit and not (obj.soft and obj.done):
        if restarts:
            observer.signal_restart(problem)
        seed = seed0 + 1000 * restarts + problem.index
        with contextlib.suppress(OutOfBudget):
            if algo in ("de", "ede", "shade", "lshade"):
                _bipedjax(algo, obj, d, seed)
            elif algo.startswith("evosax"):
                _evosax(algo, obj, d, seed)
            elif algo == "scipy_de":
                _scipy(obj, d, seed)
            else:
                _mutax(obj, d, seed)
        restarts += 1
    return dict(
        evals=int(problem.evaluations),
        restarts=restarts,
        best=float(obj.best),
        seconds=time.perf_counter() - t0,
    )


def experiment(algo: str, dim: int, functions, instances, budget_mult: float, out: str) -> list:
    """One algorithm on the selected bbob problems of one dimension, logged by COCO to
    ``out/exdata/<algo>/dNN`` (cocopp reads an algorithm's folder with its dimensions below)."""
    import cocoex

    cocoex.log_level("warning")
    sel = f"dimensions: {dim} function_indices: {','.join(map(str, functions))}"
    suite = cocoex.Suite("bbob", f"instances: {','.join(map(str, instances))}", sel)
    folder = f"{algo}/d{dim:02d}"
    shutil.rmtree(os.path.join(out, "exdata", folder), ignore_errors=True)
    os.makedirs(out, exist_ok=True)
    cwd = os.getcwd()
    os.chdir(out)  # cocoex writes exdata/<result_folder> below the working directory
    try:
        observer = cocoex.Observer(
            "bbob", f"result_folder: {folder} algorithm_name: {LABELS[algo]}"
        )
        rows = []
        for problem in suite:
            problem.observe_with(observer)
            rec = run_problem(algo, problem, observer, budget_mult)
            rows.append(
                dict(
                    rec,
                    id=problem.id,
                    f=problem.id_function,
                    d=problem.dimension,
                    i=problem.id_instance,
                )
            )
            problem.free()
        del observer  # COCO writes the last .info lines when the observer goes
    finally:
        os.chdir(cwd)
    return rows


def unit_path(out: str, algo: str, dim: int) -> str:
    """The record of one finished (algorithm, dimension) unit of the campaign."""
    return os.path.join(out, "units", f"{algo}_d{dim:02d}.json")


def finished_unit(out: str, algo: str, dim: int, settings: dict) -> dict | None:
    """The record of the unit if it finished with ``settings``; None if it has not finished.

    Raises:
      SystemExit: a finished unit of other settings is in ``out`` (move it, or ``--fresh``).
    """
    path = unit_path(out, algo, dim)
    if not os.path.exists(path):
        return None
    with open(path) as fh:
        rec = json.load(fh)
    if rec["settings"] != settings:
        raise SystemExit(
            f"bbob.py: {path} was run with other settings ({rec['settings']}, now {settings}); "
            "use another --out, or --fresh to start over"
        )
    return rec


def run_unit(algo: str, dim: int, settings: dict, out: str) -> dict:
    """One (algorithm, dimension) unit, or its record if it finished before with the same
    settings: a killed campaign resumes at the first unfinished unit, which starts over."""
    rec = finished_unit(out, algo, dim, settings)
    if rec is not None:
        print(f"{algo:11s} d={dim:<2d} done before ({unit_path(out, algo, dim)})", flush=True)
        return rec
    path = unit_path(out, algo, dim)
    t0 = time.perf_counter()
    rows = experiment(
        algo, dim, settings["functions"], settings["instances"], settings["budget_mult"], out
    )
    rec = dict(settings=settings, rows=rows, seconds=time.perf_counter() - t0)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path + ".tmp", "w") as fh:
        json.dump(rec, fh)
    os.replace(path + ".tmp", path)
    n = sum(r["evals"] for r in rows)
    print(
        f"{algo:11s} d={dim:<2d} {rec['seconds']:7.1f} s  {n:>10d} evals  "
        f"solved {fractions(rows)[dim]:.3f}",
        flush=True,
    )
    return rec


def fractions(rows: list) -> dict:
    """Fraction of (function, instance, target) triples reached, per dimension: {d: frac}."""
    by_d: dict = {}
    for r in rows:
        by_d.setdefault(r["d"], []).append(np.mean(r["best"] <= TARGETS + 1e-20))
    return {d: float(np.mean(v)) for d, v in sorted(by_d.items())}


def postprocess(out: str, algos) -> str:
    """``cocopp`` on the algorithms' exdata folders (figures, ERT tables); the ppdata folder."""
    import matplotlib

    matplotlib.use("Agg")
    import cocopp

    cwd = os.getcwd()
    os.chdir(out)
    try:
        cocopp.genericsettings.interactive_mode = False
        cocopp.genericsettings.figure_file_formats = ["png"]
        shutil.rmtree("ppdata", ignore_errors=True)
        cocopp.main(" ".join(["-o", "ppdata"] + [os.path.join("exdata", a) for a in algos]))
    finally:
        os.chdir(cwd)
    return os.path.join(out, "ppdata")


def _ecdf_figures(pp: str) -> dict:
    """{dimension: path} of cocopp's all-functions runtime ECDF figures (pprldmany)."""
    found = {}
    for path in glob.glob(os.path.join(pp, "**", "pprldmany_*D_noiselessall.png"), recursive=True):
        found[int(os.path.basename(path).split("_")[1][:-1])] = path
    return dict(sorted(found.items()))


def write_doc(doc: str, summary: dict, pp: str) -> None:
    """docs/BENCHMARKS.md (:func:`render_doc`), cocopp's all-functions ECDF figures copied into
    ``docs/img/`` and the summary, the page's raw numbers, into ``docs/data/bbob.json``."""
    img = os.path.join(os.path.dirname(doc), "img")
    os.makedirs(img, exist_ok=True)
    figs = _ecdf_figures(pp)
    for d, path in figs.items():
        shutil.copyfile(path, os.path.join(img, f"bbob_ecdf_{d:02d}D.png"))
    summary = {**summary, "ppdata": os.path.relpath(pp)}
    with open(doc, "w") as fh:
        fh.write(render_doc(summary, sorted(figs)))
    print(f"wrote {doc}")
    data = os.path.join(os.path.dirname(doc), "data", "bbob.json")
    os.makedirs(os.path.dirname(data), exist_ok=True)
    with open(data, "w") as fh:
        json.dump(summary, fh, separators=(",", ":"))
    print(f"wrote {data}")


def render_doc(summary: dict, fig_dims) -> str:
    """The text of docs/BENCHMARKS.md from ``summary`` (as docs/data/bbob.json holds it) and the
    dimensions whose ECDF figure ``docs/img/bbob_ecdf_<D>D.png`` shows."""
    s, algos, dims = summary["settings"], summary["algos"], summary["settings"]["dims"]
    lines = [
        "# Benchmarks: COCO/BBOB",
        "",
        "Written by `benchmarks/bbob.py` (do not edit by hand). DE, EDE, SHADE and L-SHADE as",
        "implemented here beside evosax's DE and CMA-ES, SciPy's and mutax's",
        "`differential_evolution`, on COCO's noiseless `bbob` suite through the `cocoex`",
        "experiment package (its logger records every evaluation) and post-processed by",
        '`cocopp`; the reference line "best 2009" in the figures is the best-of-BBOB-2009',
        "data set that ships with cocopp. Settings of each optimizer, the restarts and the",
        "f - f_opt offset: the script's docstring.",
        "",
        "## This run",
        "",
        f"- date: {summary['date']}; machine: {summary['machine']}",
        f"- functions {s['functions_label']}, dimensions {', '.join(map(str, dims))}, "
        f"instances {s['instances_label']}, budget {s['budget_mult']:g} x D evaluations per "
        "problem (restarts included), final target 1e-8",
        f"- command: `{summary['command']}`"
        + (
            " (its units run as several processes, each with a part of `--algos`, then "
            "gathered by the same command with `--post-only`)"
            if summary.get("gathered")
            else ""
        ),
        f"- time: {summary['wall_s']:.0f} s of experiments (summed over the (algorithm, "
        "dimension) units, which may have run side by side in several processes), "
        f"{summary['post_s']:.0f} s for cocopp",
    ]
    if summary.get("reduced"):
        lines += [
            "- **smaller than the full set-up** (all 24 functions, dimensions 2, 3, 5, "
            "10, 20, instances 1-15, 10^4 x D): " + summary["reduced"]
        ]
    if summary.get("missing"):
        lines += [
            "- **units not run** (left out of the figures and the table): "
            + ", ".join(f"{LABELS[a]} {d}-D" for a, d in summary["missing"])
        ]
    lines += [
        "",
        "## Runtime ECDFs (cocopp)",
        "",
        "Fraction of (function, target) pairs reached against evaluations / D, all "
        "functions, 51 targets 10^2 .. 10^-8 (cocopp's `pprldmany`).",
        "",
    ]
    for d in sorted(fig_dims, key=lambda d: (d != 5, d)):
        lines += [f"![{d}-D runtime ECDF, all functions](img/bbob_ecdf_{d:02d}D.png)", ""]
    lines += [
        "## Fraction of (function, instance, target) triples reached within the budget",
        "",
        "From the script's own record of each problem's best f - f_opt (the value "
        "the ECDFs reach at the budget).",
        "",
        "| algorithm | " + " | ".join(f"{d}-D" for d in dims) + " | evals/s | time s |",
        "|---|" + "---:|" * (len(dims) + 2),
    ]
    missing = [tuple(m) for m in summary.get("missing", [])]
    for a in algos:
        fr, rate = summary["fractions"][a], summary["evals_per_s"][a]
        cells = [
            "not run" if (a, d) in missing else f"{fr.get(str(d), fr.get(d, 0)):.2f}" for d in dims
        ]
        secs = sum(summary.get("unit_seconds", {}).get(a, {}).values())
        lines.append(f"| {LABELS[a]} | " + " | ".join(cells) + f" | {rate:,.0f} | {secs:,.0f} |")
    lines += [
        "",
        "evals/s: evaluations logged per second of this run, cocoex's cost included "
        "(this machine, shared); time: the algorithm's units, summed.",
        "",
        "Raw numbers (every problem's evaluations, restarts and best f - f_opt, each unit's "
        "time): `docs/data/bbob.json`. cocopp's full output (per-function ECDFs, ERT tables, "
        f"`index.html`): `{summary['ppdata']}` (git-ignored, remade by the command above).",
        "",
    ]
    lines += [
        "## Caveats",
        "",
        "- bipedjax, evosax and mutax work in float32: near |x| = 4 a coordinate moves in "
        "steps of about 5e-7, so on the ill-conditioned functions (f2, f10-f12, "
        "condition 10^6) f - f_opt can stay above the final target 1e-8 for want of "
        "resolution; SciPy works in float64.",
        "- L-SHADE's population reduction spans the budget it is given: at budgets far "
        "below its design value (10^4 x D) it has few generations at each population "
        "size.",
    ]
    if len(s["instances"]) == 1:
        lines += [
            "- One instance per function gives cocopp one run per (function, dimension): "
            "its ECDFs are of single runs with restarts, not averages over instances."
        ]
    lines += [""]
    if summary.get("full") and (summary.get("reduced") or summary.get("missing")):
        lines += [
            "## The full campaign",
            "",
            f"`{summary['full']['command']}`: {summary['full']['estimate']}",
            "",
        ]
    return "\n".join(lines)


FULL = "python benchmarks/bbob.py --dims 2,3,5,10,20 --instances 1-15 --budget-mult 10000"


def full_estimate(summary: dict) -> dict:
    """An upper bound of the full campaign's time from this run's evaluations per second: every
    problem spends its whole budget (24 functions x 15 instances x sum(D) x 10^4 evaluations
    per algorithm), at each algorithm's measured rate (its compiles included)."""
    evals = 24 * 15 * sum((2, 3, 5, 10, 20)) * 1e4
    secs = sum(evals / max(r, 1e-9) for r in summary["evals_per_s"].values())
    return dict(
        command=FULL,
        seconds=secs,
        estimate=(
            f"at most {evals:.3g} evaluations per algorithm; at this run's rates (evals/s in the "
            f"table) about {secs / 3600:.0f} h on this machine, less where the final target stops "
            "a problem early, more where D = 20's larger populations cost more per generation"
        ),
    )


def _ints(text: str) -> list[int]:
    out = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out += list(range(int(lo), int(hi or lo) + 1))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dims", default="2,3,5,10,20")
    ap.add_argument("--instances", default="1-15")
    ap.add_argument("--functions", default="1-24")
    ap.add_argument("--budget-mult", type=float, default=1e4)
    ap.add_argument("--algos", default=",".join(ALGOS))
    ap.add_argument("--out", default="results/bbob")
    ap.add_argument("--doc", default=None, help="write this Markdown page (docs/BENCHMARKS.md)")
    ap.add_argument("--reduced", default="", help="say why the run is smaller than the full one")
    ap.add_argument(
        "--post-only",
        action="store_true",
        help="only the summary from the finished units, cocopp and the page",
    )
    ap.add_argument(
        "--fresh",
        action="store_true",
        help="run the selected units again (a rerun otherwise skips the finished ones)",
    )
    ap.add_argument("--no-post", action="store_true", help="skip cocopp")
    ap.add_argument(
        "--doc-only",
        action="store_true",
        help="only the page, from summary.json and the existing ppdata",
    )
    args = ap.parse_args(argv)
    dims, instances, functions = _ints(args.dims), _ints(args.instances), _ints(args.functions)
    algos = args.algos.split(",")
    for a in algos:
        if a not in ALGOS:
            ap.error(f"--algos: unknown {a!r}, allowed: {','.join(ALGOS)}")
    if not all(d in (2, 3, 5, 10, 20, 40) for d in dims):
        ap.error(f"--dims must be among 2,3,5,10,20,40 (bbob's), got {args.dims}")
    if not (all(1 <= f <= 24 for f in functions) and args.budget_mult >= 1):
        ap.error("--functions must lie in 1-24 and --budget-mult be >= 1")
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, "summary.json")
    settings = dict(functions=functions, instances=instances, budget_mult=args.budget_mult)
    if args.fresh and not (args.post_only or args.doc_only):
        for a in algos:
            for d in dims:
                with contextlib.suppress(FileNotFoundError):
                    os.remove(unit_path(out, a, d))
    if args.doc_only:
        with open(path) as fh:
            summary = json.load(fh)
    else:
        t0 = time.perf_counter()
        units, missing = {}, []
        for d in dims:  # each unit is written when it ends; a rerun skips the finished ones
            for a in algos:  # dimension by dimension: a cut-short campaign has whole dimensions
                if not args.post_only:
                    units[a, d] = run_unit(a, d, settings, out)
                elif (rec := finished_unit(out, a, d, settings)) is not None:
                    units[a, d] = rec
                else:  # not run, or cut short: its partial COCO data are left out of cocopp
                    missing.append([a, d])
                    part = os.path.join(out, "exdata", a, f"d{d:02d}")
                    if os.path.isdir(part):
                        os.makedirs(os.path.join(out, "partial", a), exist_ok=True)
                        os.replace(part, os.path.join(out, "partial", a, f"d{d:02d}"))
                        print(f"{a} d={d}: unfinished, its data moved to {out}/partial")
        if [a for a in algos if all([a, d] in missing for d in dims)]:
            raise SystemExit(f"bbob.py: no finished unit of some --algos in {out}: {missing}")
        summary = dict(
            date=datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            command="python benchmarks/bbob.py "
            + " ".join(a for a in (sys.argv[1:] if argv is None else argv) if a != "--post-only"),
            gathered=args.post_only,
            algos=algos,
            rows={
                a: [r for (b, _), u in units.items() if b == a for r in u["rows"]] for a in algos
            },
            unit_seconds={
                a: {str(d): u["seconds"] for (b, d), u in units.items() if b == a} for a in algos
            },
            missing=missing,
            settings=dict(
                dims=dims,
                instances=instances,
                functions=functions,
                budget_mult=args.budget_mult,
                functions_label=args.functions,
                instances_label=args.instances,
            ),
            reduced=args.reduced,
            meta=meta(),
            wall_s=sum(u["seconds"] for u in units.values()),
            session_s=time.perf_counter() - t0,
        )
        summary["fractions"] = {a: fractions(summary["rows"][a]) for a in algos}
        summary["evals_per_s"] = {
            a: sum(r["evals"] for r in summary["rows"][a])
            / max(sum(summary["unit_seconds"][a].values()), 1e-9)
            for a in algos
        }
        m = summary["meta"]
        summary["machine"] = f"{m.get('cpu', m.get('machine'))}, {os.cpu_count()} CPUs"
    summary["full"] = full_estimate(summary)
    if args.doc_only:
        pp = os.path.join(out, "ppdata")
    elif not args.no_post:
        t0 = time.perf_counter()
        pp = postprocess(out, summary["algos"])
        summary["post_s"] = time.perf_counter() - t0
    with open(path, "w") as fh:
        json.dump(summary, fh, indent=1)
    print(f"wrote {path}")
    if args.doc and (args.doc_only or not args.no_post):
        write_doc(args.doc, summary, pp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
