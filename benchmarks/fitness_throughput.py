"""Evaluations per second of ``bipedjax.fitness`` against the NumPy implementation.

One evaluation is a full N-sample closed-loop rollout of one weight vector. For
NP = 50 and NP = 500 and both accel modes the JAX fitness (jit, one vectorized call
per population) and :func:`fitness_numpy` of tests/oracle.py (vectorized over the
population, a Python loop over samples) are timed side by side in one process:
median of several repeats, compile time reported apart. Prints a table and writes
JSON (default ``results/bench/fitness_throughput.json``).

    python benchmarks/fitness_throughput.py [--repeats 7] [--out PATH]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import jax
import numpy as np

from bipedjax.xla_setup import configure_cpu
import bipedjax as bj
from _common import meta, median_time, write_json

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir, "tests"))
from oracle import fitness_numpy  # noqa: E402  (the NumPy oracle, tests/oracle.py)


def main(argv=None):
    configure_cpu(devices=1)  # the scheduler flag; one device: this measures one call
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--numpy-repeats", type=int, default=3)
    ap.add_argument("--sizes", type=int, nargs="+", default=[50, 500])
    ap.add_argument("--out", default="results/bench/fitness_throughput.json")
    args = ap.parse_args(argv)

    rows = []
    rng = np.random.default_rng(0)
    for accel in ("fd", "ad"):
        cfg = bj.Config(accel=accel)
        f = jax.jit(lambda w, cfg=cfg: bj.fitness(w, cfg))
        for npop in args.sizes:
            w = rng.uniform(-20, 20, (npop, cfg.dim)).astype(np.float32)
            wj = jax.device_put(w)
            t0 = time.perf_counter()
            f(wj).block_until_ready()
            compile_s = time.perf_counter() - t0
            jax_s, jax_all = median_time(lambda: f(wj).block_until_ready(), args.repeats)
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
    write_json(
        args.out,
        {"meta": meta(n_samples=bj.Config().n_samples, repeats=args.repeats), "rows": rows},
    )
    return rows


if __name__ == "__main__":
    main()
