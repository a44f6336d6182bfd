"""Two processes against one on the same host, and the memory a run needs per device.

Overhead: the same runs (DE on the biped, "fd", NP = 50, N = 202, R runs, G generations, one
chunk) timed with ``bipedjax.optimizers.run`` in

* one process with ``--devices`` = 2 XLA CPU devices (the usual one-host setting), and
* two processes of one device each, joined by ``jax.distributed`` (gloo on 127.0.0.1),

each process compiling first (a warm-up call) and then timing ``--repeats`` calls; the
figure is the median wall time of a call on process 0. Both give bit-identical results
(checked here). The ratio is two processes / one.

Memory: the chunk program's ``compile().memory_analysis()`` on CPU for R = 1 and R = 4 runs
at NP = 50 and 500: argument + output + temporary bytes; the per-run working set is the slope
between R = 1 and R = 4 (the state, keys and fitness of a run, and the scan's temporaries), and
runs per GiB = 2^30 / that slope.

Prints a table and writes JSON (default ``results/bench/multiprocess_overhead.json``).

    python benchmarks/multiprocess_overhead.py [--runs 4] [--generations 50] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def _worker(args) -> None:
    """One process: join (if 2), warm up, time ``repeats`` calls, process 0 writes JSON."""
    from bipedjax.optimizers import distributed as dist
    from bipedjax.xla_setup import configure_cpu

    configure_cpu(devices=args.local_devices)
    if args.processes > 1:
        dist.initialize(dist.resolve(f"127.0.0.1:{args.port}", args.processes, args.process_id))
    import numpy as np

    import bipedjax as bj
    from bipedjax import optimizers as opt

    cfg = bj.Config(accel="fd")
    lo, hi = np.full(cfg.dim, -20.0, np.float32), np.full(cfg.dim, 20.0, np.float32)

    def call():
        return opt.run(
            "de",
            bj.fitness_fn(cfg),
            lo,
            hi,
            pop_size=50,
            generations=args.generations,
            chunk=args.generations,
            seeds=list(range(args.runs)),
        )

    t0 = time.perf_counter()
    res = call()
    first = time.perf_counter() - t0
    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        res = call()
        times.append(time.perf_counter() - t0)
    mesh = opt.make_mesh()
    if args.process_id == 0:
        with open(args.result, "w") as fh:
            json.dump(
                {
                    "first_call_s": first,
                    "times_s": times,
                    "median_s": float(np.median(times)),
                    "best_f": np.asarray(res.fun, np.float64).tolist(),
                    "devices": 1 if mesh is None else mesh.size,
                },
                fh,
            )


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _launch(n_proc: int, local_devices: int, a, tmp: str) -> dict:
    result = os.path.join(tmp, f"p{n_proc}.json")
    port = _port()
    env = dict(os.environ, JAX_PLATFORMS="cpu", BIPEDJAX_CACHE_DIR="0")
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                __file__,
                "--worker",
                "--processes",
                str(n_proc),
                "--process-id",
                str(i),
                "--port",
                str(port),
                "--local-devices",
                str(local_devices),
                "--runs",
                str(a.runs),
                "--generations",
                str(a.generations),
                "--repeats",
                str(a.repeats),
                "--result",
                result,
            ],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        for i in range(n_proc)
    ]
    for p in procs:
        _, err = p.communicate(timeout=1800)
        if p.returncode:
            raise SystemExit(f"worker failed ({p.returncode}):\n{err.decode()[-2000:]}")
    with open(result) as fh:
        return json.load(fh)


def _memory() -> list[dict]:
    """memory_analysis() of the chunk program at NP = 50 and 500, R = 1 and 4 (this process)."""
    from bipedjax.xla_setup import configure_cpu

    configure_cpu(devices=1)
    import jax
    import jax.numpy as jnp
    import numpy as np

    import bipedjax as bj
    from bipedjax import optimizers as opt
    from bipedjax.optimizers import driver

    cfg = bj.Config(accel="fd")
    fn = opt.base.as_objective(bj.fitness_fn(cfg))
    lo, hi = np.full(cfg.dim, -20.0, np.float32), np.full(cfg.dim, 20.0, np.float32)
    algo = opt.ALGOS["de"]
    params = driver._f32(algo.default_params())
    rows = []
    for np_ in (50, 500):
        sizes = {}
        for r in (1, 4):
            keys = jnp.stack([jax.random.PRNGKey(s) for s in range(r)])
            states, loop_keys = jax.eval_shape(
                lambda k: driver._init_batch(
                    algo, fn, k, lo, hi, params, None, None, pop_size=np_, mode="random"
                ),
                keys,
            )
            m = (
                driver._run_chunk_batch.lower(
                    algo,
                    fn,
                    states,
                    loop_keys,
                    params,
                    driver._control(10),
                    n_gen=10,
                    stopping=False,
                )
                .compile()
                .memory_analysis()
            )
            sizes[r] = {
                "argument_bytes": int(m.argument_size_in_bytes),
                "output_bytes": int(m.output_size_in_bytes),
                "temp_bytes": int(m.temp_size_in_bytes),
                "total_bytes": int(
                    m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes
                ),
            }
        per_run = (sizes[4]["total_bytes"] - sizes[1]["total_bytes"]) / 3
        rows.append(
            {
                "pop_size": np_,
                "n_samples": cfg.n_samples,
                "R1": sizes[1],
                "R4": sizes[4],
                "per_run_bytes": per_run,
                "runs_per_gib": int(2**30 // per_run),
            }
        )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("--generations", type=int, default=50)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default="results/bench/multiprocess_overhead.json")
    ap.add_argument("--skip-memory", action="store_true")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--processes", type=int, default=1, help=argparse.SUPPRESS)
    ap.add_argument("--process-id", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--port", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--local-devices", type=int, default=1, help=argparse.SUPPRESS)
    ap.add_argument("--result", default="", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        _worker(a)
        return
    with tempfile.TemporaryDirectory() as tmp:
        one = _launch(1, 2, a, tmp)
        two = _launch(2, 1, a, tmp)
    assert one["best_f"] == two["best_f"], "2 processes gave other results than 1"
    ratio = two["median_s"] / one["median_s"]
    evals = a.runs * 50 * a.generations
    print(
        f"{a.runs} runs x {a.generations} generations, NP = 50, fd: 1 process x 2 devices "
        f"{one['median_s']:.3f} s, 2 processes x 1 device {two['median_s']:.3f} s: "
        f"ratio {ratio:.3f} (same results)"
    )
    memory = [] if a.skip_memory else _memory()
    for m in memory:
        print(
            f"NP = {m['pop_size']}: {m['per_run_bytes'] / 2**20:.2f} MiB per run "
            f"(R=1 total {m['R1']['total_bytes'] / 2**20:.2f} MiB), "
            f"{m['runs_per_gib']} runs per GiB"
        )
    sys.path.insert(0, HERE)
    from _common import meta, write_json

    write_json(
        a.out,
        {
            "date": time.strftime("%Y-%m-%d"),
            "settings": {
                "algo": "de",
                "accel": "fd",
                "pop_size": 50,
                "runs": a.runs,
                "generations": a.generations,
                "repeats": a.repeats,
                "evaluations_per_call": evals,
            },
            "one_process_two_devices": one,
            "two_processes_one_device": two,
            "ratio_two_over_one": ratio,
            "memory": memory,
            "meta": meta(
                memory_method="jax.jit(_run_chunk_batch).lower(...).compile()"
                ".memory_analysis() on CPU, 10-generation chunk"
            ),
        },
    )


if __name__ == "__main__":
    main()
