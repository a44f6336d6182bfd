"""The fd fitness kernel in three carry layouts, timed side by side in one process.

The closed loop (``bipedjax.model.loop``) carries, from sample k - 1 to k, the real ZMP, the
moving coordinates of the last two samples and the running E1, E2. Which layout XLA's CPU
backend compiles best differed between hosts (an AVX-512 Intel Xeon and an AMD EPYC, issue
#10), so this script keeps the layouts measurable:

- ``shipped``: ``bipedjax.fitness`` as it is (ZMP and sums as (M,) rows, the 11 moving
  coordinates of each past sample as one (11, M) array);
- ``rows``: every moving coordinate carried as its own (M,) row;
- ``one-array``: the whole carry as one (26, M) array.

All three run the model's own step (``loop.loop_step``, fd); only the carry is rearranged
around it. ``bit_identical`` says whether a variant's E equals the shipped one's for every
member. Calls are interleaved (shipped, rows, one-array, repeat) and the median of each is
reported with its ratio to shipped, for NP = 50 and 500 and two weight scales.

    python benchmarks/kernel_variants.py [--repeats 11] [--out PATH]
"""

from __future__ import annotations

import argparse
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

from bipedjax.xla_setup import configure_cpu
import bipedjax as bj
from bipedjax.model import loop
from _common import meta, write_json


def _rows(weights, config):
    """The shipped step, its carry held as 26 separate (M,) rows."""
    net, c0, xs = loop.loop_setup(weights, config)

    def body(c, x):
        zx, zy, p1, p2, e1, e2 = c
        new, _ = loop.loop_step(net, config, loop.LoopCarry(zx, zy, jnp.stack(p1), jnp.stack(p2),
                                                            e1, e2), x)
        return (new.zx, new.zy, tuple(new.p1[i] for i in range(11)), p1, new.e1, new.e2), None

    init = (c0.zx, c0.zy, tuple(c0.p1), tuple(c0.p2), c0.e1, c0.e2)
    (_, _, _, _, e1, e2), _ = jax.lax.scan(body, init, xs)
    return e1, e2


def _one_array(weights, config):
    """The shipped step, its carry held as one (26, M) array."""
    net, c0, xs = loop.loop_setup(weights, config)

    def body(c, x):
        new, _ = loop.loop_step(net, config, loop.LoopCarry(c[0], c[1], c[2:13], c[13:24], c[24],
                                                            c[25]), x)
        return jnp.concatenate([new.zx[None], new.zy[None], new.p1, new.p2, new.e1[None],
                                new.e2[None]]), None

    init = jnp.concatenate([c0.zx[None], c0.zy[None], c0.p1, c0.p2, c0.e1[None], c0.e2[None]])
    last, _ = jax.lax.scan(body, init, xs)
    return last[24], last[25]


def _program(kernel):
    @jax.jit
    def f(w, config):
        config = jax.lax.optimization_barrier(config)
        e1, e2 = kernel(loop._pad(w), config)
        e = config.lam * e1 + (1.0 - config.lam) * e2
        return jnp.where(jnp.isfinite(e), e, jnp.inf)[: w.shape[0]]
    return f


def main(argv=None):
    configure_cpu(devices=1)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=11)
    ap.add_argument("--sizes", type=int, nargs="+", default=[50, 500])
    ap.add_argument("--scales", type=float, nargs="+", default=[1.0, 5.0])
    ap.add_argument("--out", default="results/bench/kernel_variants.json")
    args = ap.parse_args(argv)

    cfg = bj.Config()
    kernels = {"shipped": jax.jit(lambda w, c: bj.fitness(w, c)),
               "rows": _program(_rows), "one-array": _program(_one_array)}
    rng = np.random.default_rng(0)
    rows = []
    for npop in args.sizes:
        for scale in args.scales:
            w = jnp.asarray(rng.normal(0.0, scale, (npop, cfg.dim)).astype(np.float32))
            ref = np.asarray(kernels["shipped"](w, cfg))
            times = {k: [] for k in kernels}
            same = {}
            for k, f in kernels.items():
                same[k] = bool(np.array_equal(np.asarray(f(w, cfg)), ref))
            for _ in range(args.repeats):
                for k, f in kernels.items():
                    t0 = time.perf_counter()
                    f(w, cfg).block_until_ready()
                    times[k].append(time.perf_counter() - t0)
            base = float(np.median(times["shipped"]))
            for k in kernels:
                med = float(np.median(times[k]))
                rows.append({"pop_size": npop, "scale": scale, "kernel": k, "evals_per_s": npop / med,
                             "speed_vs_shipped": base / med, "bit_identical": same[k],
                             "times_s": times[k]})

    print(f"device: {jax.devices()[0].device_kind}, jax {jax.__version__}, {os.cpu_count()} cpus, "
          f"load {os.getloadavg()[0]:.2f}")
    print("| NP | weight scale | kernel | evals/s | speed vs shipped | E bit-identical |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['pop_size']} | {r['scale']:g} | {r['kernel']} | {r['evals_per_s']:.0f} | "
              f"{r['speed_vs_shipped']:.2f} | {'yes' if r['bit_identical'] else 'no'} |")
    write_json(args.out, {"meta": meta(repeats=args.repeats), "rows": rows})
    return rows


if __name__ == "__main__":
    main()
