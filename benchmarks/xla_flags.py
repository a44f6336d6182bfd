"""What XLA's small-while-loop threshold (``bipedjax.xla_setup``) does: speed, compile, bits.

XLA flags are process-wide and read when JAX starts, so each setting runs in its own
process (this script with ``--child``), one after another; the settings alternate inside
each of ``--pairs`` rounds, so a change in the machine's load hits them alike. A setting is
a threshold in bytes (``default``: XLA's own, the option left out); the scheduler flag of
``configure_cpu`` is on in all of them, one device. Each process measures:

* ``throughput``: ``jax.jit(fitness)`` evaluations/s, fd and ad, NP 50 and 500 (median of
  ``--repeats`` calls), compile apart;
* ``scan``: ms per fitness call of NP = 50 inside a compiled 50-call ``lax.scan`` (fd);
* ``ede``: EDE on the biped problem (fd, NP 50), R = 1 and R = 10 runs batched: the first
  100-generation chunk (compile included) and ms per generation per run after it;
* ``polish``: the first call of ``optimizers.polish.adam`` (ad, 5 steps) and of a
  ``jax.grad`` of the fitness (ad), compile included;
* ``bits``: fd and ad [E, E1, E2] of a fixed random batch, an fd gradient on stable
  weights, and, ad, how many members' E differ between a direct call and an outer ``jit``
  that bakes the config in as constants.

``--pin`` adds, per round, the last threshold again with the process pinned to one core
(``taskset -c 0``; throughput only). Prints per-round values and medians, and the bit
comparisons against the first setting; writes JSON (default ``results/bench/xla_flags.json``).

    python benchmarks/xla_flags.py [--pairs 3] [--thresholds default 1099511627776] [--pin]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

from _common import meta, median_time, write_json

PARTS = ("throughput", "scan", "ede", "polish", "bits")


def _child(threshold: str, parts: list[str], repeats: int, bits_out: str) -> dict:
    os.environ["BIPEDJAX_XLA_FLAGS"] = "0"  # this process sets its own threshold
    from bipedjax.xla_setup import configure_cpu

    configure_cpu(devices=1, fuse_loops=False)
    if threshold != "default":
        os.environ["XLA_FLAGS"] = (
            os.environ.get("XLA_FLAGS", "") + " --xla_backend_extra_options="
            f"xla_cpu_small_while_loop_byte_threshold={threshold}"
        ).strip()
    import jax
    import jax.numpy as jnp

    import bipedjax as bj
    from bipedjax import optimizers as opt
    from bipedjax.model.loop import _terms_flat

    out: dict = {"xla_flags": os.environ.get("XLA_FLAGS", "")}
    rng = np.random.default_rng(0)

    def first_call(fn):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        return time.perf_counter() - t0

    if "throughput" in parts:
        for accel in ("fd", "ad"):
            cfg = bj.Config(accel=accel)
            f = jax.jit(lambda w, cfg=cfg: bj.fitness(w, cfg))
            for npop in (50, 500):
                w = jax.device_put(rng.uniform(-20, 20, (npop, 76)).astype(np.float32))
                c = first_call(lambda: f(w))
                t, _ = median_time(lambda: f(w).block_until_ready(), repeats)
                out[f"evals_per_s_{accel}_{npop}"] = npop / t
                out[f"compile_s_{accel}_{npop}"] = c - t
    if "scan" in parts:
        fn = bj.fitness_fn(bj.Config())
        x0 = jax.random.uniform(jax.random.PRNGKey(0), (50, 76), minval=-20.0, maxval=20.0)

        @jax.jit
        def loop(x0):
            def body(b, k):
                return jnp.minimum(b, jnp.min(fn(jnp.clip(x0 + 1e-3 * k, -20, 20)))), None

            return jax.lax.scan(body, jnp.float32(jnp.inf), jnp.arange(50.0))[0]

        first_call(lambda: loop(x0))
        t, _ = median_time(lambda: loop(x0).block_until_ready(), repeats)
        out["ms_per_call_in_scan_fd_50"] = 1e3 * t / 50
    if "ede" in parts:
        fn = bj.fitness_fn(bj.Config())
        lo, hi = np.full(76, -20, np.float32), np.full(76, 20, np.float32)
        algo = opt.get_algorithm("ede")
        prm = algo.default_params()
        for runs in (1, 10):
            keys = jnp.stack([jax.random.PRNGKey(s) for s in range(runs)])
            t0 = time.perf_counter()
            st, lk = opt.init_batch(algo, fn, lo, hi, 50, keys, prm)
            st, lk, _ = jax.block_until_ready(
                opt.run_chunk_batch(algo, fn, lo, hi, 50, st, lk, prm, 100)
            )
            out[f"ede_first_chunk_s_R{runs}"] = time.perf_counter() - t0
            t, _ = median_time(
                lambda: jax.block_until_ready(
                    opt.run_chunk_batch(algo, fn, lo, hi, 50, st, lk, prm, 100)
                ),
                3,
            )
            out[f"ede_ms_per_generation_per_run_R{runs}"] = 1e3 * t / 100 / runs
    if "polish" in parts:
        cfg = bj.Config(accel="ad")
        fn = bj.fitness_fn(cfg)
        x = jnp.asarray(rng.uniform(-2, 2, 76).astype(np.float32))
        lo, hi = -20 * jnp.ones(76), 20 * jnp.ones(76)
        out["polish_first_call_s_ad_5"] = first_call(
            lambda: opt.polish.adam(fn, x, lo, hi, steps=5)
        )
        out["grad_first_call_s_ad"] = first_call(
            lambda: jax.jit(jax.grad(lambda v: fn(v[None])[0]))(x)
        )
    if "bits" in parts:
        w = np.random.default_rng(1).uniform(-3, 3, (64, 76)).astype(np.float32)
        stable = np.random.default_rng(2).uniform(-2, 2, (4, 76)).astype(np.float32)
        stable[:, :16] = 0.0
        arrays = {
            f"terms_{a}": np.asarray(bj.objective_terms(w, bj.Config(accel=a)))
            for a in ("fd", "ad")
        }
        fd = bj.Config()
        arrays["grad_fd"] = np.asarray(jax.grad(lambda v: bj.fitness(v, fd).sum())(stable))
        np.savez(bits_out, **arrays)
        ad = bj.Config(accel="ad")
        direct = np.asarray(_terms_flat(w[:60], ad))[:, 0]
        baked = np.asarray(jax.jit(lambda v: _terms_flat(v, ad))(w[:60]))[:, 0]
        out["ad_members_differing_baked_config"] = int(
            np.sum(direct.view(np.uint32) != baked.view(np.uint32))
        )
        out["ad_members_compared"] = 60
    return out


def _compare(a: np.ndarray, b: np.ndarray) -> dict:
    differ = a.view(np.uint32) != b.view(np.uint32)
    rel = np.abs(a - b) / np.maximum(np.abs(a), 1e-30)
    return {
        "differ": int(differ.sum()),
        "of": int(a.size),
        "max_rel": float(np.nanmax(np.where(differ, rel, 0.0))),
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=3, help="rounds; each runs every setting once")
    ap.add_argument("--thresholds", nargs="+", default=["default", str(2**40)])
    ap.add_argument("--parts", nargs="+", default=list(PARTS), choices=PARTS)
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--pin", action="store_true", help="also the last threshold on one core")
    ap.add_argument("--out", default="results/bench/xla_flags.json")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--bits-out", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child is not None:
        print(json.dumps(_child(args.child, args.parts, args.repeats, args.bits_out)))
        return None

    settings = [(t, False) for t in args.thresholds]
    if args.pin:
        if shutil.which("taskset") is None:
            raise SystemExit("--pin needs taskset")
        settings.append((args.thresholds[-1], True))
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    tmp = tempfile.mkdtemp(prefix="xla_flags_")
    rounds = []
    for i in range(args.pairs):
        order = settings if i % 2 == 0 else settings[::-1]
        for threshold, pinned in order:
            name = f"{threshold}{' pinned' if pinned else ''}"
            parts = ["throughput"] if pinned else args.parts
            bits = os.path.join(tmp, f"{i}_{threshold}_{int(pinned)}.npz")
            cmd = [
                sys.executable,
                os.path.abspath(__file__),
                "--child",
                threshold,
                "--repeats",
                str(args.repeats),
                "--bits-out",
                bits,
                "--parts",
                *parts,
            ]
            if pinned:
                cmd = ["taskset", "-c", "0", *cmd]
            res = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
            row = json.loads(res.stdout.strip().splitlines()[-1])
            row.update(
                round=i, setting=name, bits_file=bits if "bits" in parts and not pinned else None
            )
            rounds.append(row)
            print(
                f"round {i + 1}/{args.pairs} {name}: "
                + ", ".join(f"{k} {v:.4g}" for k, v in row.items() if isinstance(v, float)),
                flush=True,
            )

    names = list(dict.fromkeys(r["setting"] for r in rounds))
    keys = sorted(
        {k for r in rounds for k, v in r.items() if isinstance(v, (int, float)) and k != "round"}
    )
    medians = {
        n: {
            k: float(np.median([r[k] for r in rounds if r["setting"] == n and k in r]))
            for k in keys
            if any(k in r for r in rounds if r["setting"] == n)
        }
        for n in names
    }
    print(f"\nmedians over {args.pairs} rounds")
    print(f"{'measure':42}" + "".join(f"{n:>22}" for n in names))
    for k in keys:
        print(f"{k:42}" + "".join(f"{medians[n].get(k, float('nan')):22.4g}" for n in names))

    bits = {}
    files = {r["setting"]: r["bits_file"] for r in rounds if r["round"] == 0 and r["bits_file"]}
    if len(files) > 1:
        ref_name = names[0]
        ref = np.load(files[ref_name])
        for n, path in files.items():
            if n == ref_name:
                continue
            other = np.load(path)
            bits[n] = {k: _compare(ref[k], other[k]) for k in ref.files}
            for k, v in bits[n].items():
                print(
                    f"bits {n} vs {ref_name}, {k}: {v['differ']} of {v['of']} differ "
                    f"(max relative {v['max_rel']:.2g})"
                )
    write_json(
        args.out,
        {
            "meta": meta(
                args={k: v for k, v in vars(args).items() if k not in ("child", "bits_out")}
            ),
            "rounds": rounds,
            "medians": medians,
            "bits_vs_first": bits,
        },
    )
    shutil.rmtree(tmp, ignore_errors=True)
    return medians


if __name__ == "__main__":
    main()
