"""Evaluations per second of ``bipedjax.fitness`` against the NumPy implementation.

One evaluation is a full N-sample closed-loop rollout of one weight vector. For
NP = 50 and NP = 500 and both accel modes the JAX fitness (jit, one vectorized call
per population) and :func:`fitness_numpy` of tests/oracle.py (vectorized over the
population, a Python loop over samples) are timed side by side in one process:
median of several repeats, compile time reported apart. Prints a table and writes
JSON (default ``results/bench/fitness_throughput.json``); with ``--doc PAGE`` also the
section of docs/PERFORMANCE.md between :data:`BEGIN` and :data:`END` (scripts/regenerate_docs.sh:
``--out docs/data/fitness_throughput.json --doc docs/PERFORMANCE.md``); ``--render-only``
writes that section again from ``--out``'s JSON.

    python benchmarks/fitness_throughput.py [--repeats 7] [--out PATH] [--doc PAGE]
        [--render-only]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import jax
import numpy as np

from bipedjax.xla_setup import configure_cpu
import bipedjax as bj
from _common import command, meta, median_time, run_fields, stamp, utc_now, write_json
from _common import write_section

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir, "tests"))
from oracle import fitness_numpy  # noqa: E402  (the NumPy oracle, tests/oracle.py)

#: The markers of the section this script writes in docs/PERFORMANCE.md.
BEGIN = "<!-- fitness_throughput.py writes from here; do not edit by hand -->"
END = "<!-- fitness_throughput.py writes up to here -->"
#: Issue 2's targets ("fd"): evaluations/s at NP, and JAX / NumPy at NP = 50.
TARGETS = {"fd_evals_per_s": {50: 80_000, 500: 180_000}, "fd_speedup": {50: 40.0}}


def main(argv=None):
    configure_cpu(devices=1)  # the scheduler flag; one device: this measures one call
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--numpy-repeats", type=int, default=3)
    ap.add_argument("--sizes", type=int, nargs="+", default=[50, 500])
    ap.add_argument("--out", default="results/bench/fitness_throughput.json")
    ap.add_argument("--doc", default="", help="the page to write the section of ('': none)")
    ap.add_argument("--render-only", action="store_true", help="only --doc, from --out's JSON")
    args = ap.parse_args(argv)
    if args.render_only:
        with open(args.out) as fh:
            write_doc(json.load(fh), args.doc, args.out)
        return None

    started, load_start = utc_now(), os.getloadavg()[0]
    rows = []
    rng = np.random.default_rng(0)
    for accel in ("fd", "ad"):
        cfg = bj.Config(accel=accel)
        # the config as an argument (a pytree of float leaves), as the optimizers pass it
        f = jax.jit(lambda w, c: bj.fitness(w, c))
        for npop in args.sizes:
            w = rng.uniform(-20, 20, (npop, cfg.dim)).astype(np.float32)
            wj = jax.device_put(w)
            t0 = time.perf_counter()
            f(wj, cfg).block_until_ready()
            compile_s = time.perf_counter() - t0
            jax_s, jax_all = median_time(lambda: f(wj, cfg).block_until_ready(), args.repeats)
            np_s, np_all = median_time(lambda: fitness_numpy(w, cfg), args.numpy_repeats)
            rows.append(
                {
                    "accel": accel,
                    "pop_size": npop,
                    "jax_evals_per_s": npop / jax_s,
                    "numpy_evals_per_s": npop / np_s,
                    "speedup": np_s / jax_s,
                    "jax_compile_s": compile_s,
                    "jax_median_s": jax_s,
                    "numpy_median_s": np_s,
                    "jax_times_s": jax_all,
                    "numpy_times_s": np_all,
                }
            )

    print(
        f"device: {jax.devices()[0].device_kind} ({jax.default_backend()}), "
        f"jax {jax.__version__}, numpy {np.__version__}, {os.cpu_count()} cpus"
    )
    print(
        f"{'accel':5} {'NP':>5} {'jax evals/s':>12} {'numpy evals/s':>14} {'ratio':>7} "
        f"{'compile s':>10}"
    )
    for r in rows:
        print(
            f"{r['accel']:5} {r['pop_size']:5d} {r['jax_evals_per_s']:12.0f} "
            f"{r['numpy_evals_per_s']:14.0f} {r['speedup']:7.1f} {r['jax_compile_s']:10.2f}"
        )
    data = {
        "meta": meta(
            n_samples=bj.Config().n_samples,
            repeats=args.repeats,
            numpy_repeats=args.numpy_repeats,
            sizes=args.sizes,
            **run_fields(sys.argv[1:] if argv is None else list(argv), started, load_start),
        ),
        "rows": rows,
    }
    write_json(args.out, data)
    if args.doc:
        write_doc(data, args.doc, args.out)
    return rows


def render(data: dict, source: str) -> str:
    """The section of docs/PERFORMANCE.md for one run of this script (``source``: its JSON)."""
    m, rows = data["meta"], data["rows"]
    lines = [
        f"{command('fitness_throughput.py', m['argv'])}, {m['started']}, {stamp(m)}; "
        f"`XLA_FLAGS` `{m['xla_flags']}` (`configure_cpu(devices=1)`), one device; the jitted "
        "`fitness(w, config)` with the config as an argument; weights "
        f"U(-20, 20), seed 0, N = {m['n_samples']} samples. JAX: a first call (compiles), then "
        f"the median of {m['repeats']} calls; NumPy (`tests/oracle.py`, on the CPU): the median "
        f"of {m['numpy_repeats']} calls. Written by the script from `{source}` "
        "(`--render-only` writes it again).",
        "",
        "| accel | NP | JAX evals/s (median) | JAX, fastest / slowest call (evals/s) | NumPy "
        "evals/s | JAX / NumPy | first call, compile included |",
        "|---|---:|---:|---|---:|---:|---:|",
    ]
    for r in rows:
        n = r["pop_size"]
        lines.append(
            f"| {r['accel']} | {n} | {r['jax_evals_per_s']:,.0f} | "
            f"{n / min(r['jax_times_s']):,.0f} / {n / max(r['jax_times_s']):,.0f} | "
            f"{r['numpy_evals_per_s']:,.0f} | {r['speedup']:,.0f}x | {r['jax_compile_s']:.2f} s |"
        )
    fd = {r["pop_size"]: r for r in rows if r["accel"] == "fd"}
    checks = [
        f">= {want:,} evaluations/s at NP = {n} ({fd[n]['jax_evals_per_s']:,.0f}: "
        + ("met" if fd[n]["jax_evals_per_s"] >= want else "**not met**")
        + ")"
        for n, want in TARGETS["fd_evals_per_s"].items()
        if n in fd
    ] + [
        f">= {want:g}x the NumPy implementation at NP = {n} ({fd[n]['speedup']:,.0f}x: "
        + ("met" if fd[n]["speedup"] >= want else "**not met**")
        + ")"
        for n, want in TARGETS["fd_speedup"].items()
        if n in fd
    ]
    if checks:
        lines += [
            "",
            'Issue 2\'s targets in this run ("fd", medians): '
            + "; ".join(checks)
            + ". One invocation on one host: the medians move between invocations "
            "(earlier runs: [log/PERFORMANCE.md](log/PERFORMANCE.md)).",
        ]
    return "\n".join(lines) + "\n"


def write_doc(data: dict, doc: str, source: str) -> None:
    """Replace the section between :data:`BEGIN` and :data:`END` of ``doc`` by :func:`render`."""
    write_section(doc, BEGIN, END, "\n\n" + render(data, source) + "\n")


if __name__ == "__main__":
    main()
