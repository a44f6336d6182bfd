"""Two processes against one on the same host, and the memory a run needs per device.

Overhead: the same runs (DE on the biped, "fd", NP = 50, N = 202, R runs, G generations, one
chunk) timed with ``bipedjax.runner.run`` in

* one process with ``--devices`` = 2 XLA CPU devices (the usual one-host setting), and
* two processes of one device each, joined by ``jax.distributed`` (gloo on 127.0.0.1),

each process compiling first (a warm-up call) and then timing ``--repeats`` calls; the
figure is the median wall time of a call on process 0. Both give bit-identical results
(checked here). The ratio is two processes / one.

Memory: the chunk program's ``compile().memory_analysis()`` on CPU for R = 1 and R = 4 runs
at NP = 50 and 500: argument + output + temporary bytes; the per-run working set is the slope
between R = 1 and R = 4 (the state, keys and fitness of a run, and the scan's temporaries), and
runs per GiB = 2^30 / that slope.

Prints a table and writes JSON (default ``docs/data/multiprocess_overhead.json``) and the
newest section of docs/SCALING.md (between :data:`BEGIN` and :data:`END`; ``--doc ''``: no
page); ``--render-only`` writes that section again from the JSON.

    python benchmarks/multiprocess_overhead.py [--runs 4] [--generations 50] [--repeats 3]
        [--render-only]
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
ROOT = os.path.dirname(HERE)
#: The markers of the section this script writes in docs/SCALING.md.
BEGIN = "<!-- multiprocess_overhead.py writes from here; do not edit by hand -->"
END = "<!-- multiprocess_overhead.py writes up to here -->"


def _worker(args) -> None:
    """One process: join (if 2), warm up, time ``repeats`` calls, process 0 writes JSON."""
    from bipedjax.runner import distributed as dist
    from bipedjax.xla_setup import configure_cpu

    configure_cpu(devices=args.local_devices)
    if args.processes > 1:
        dist.initialize(dist.resolve(f"127.0.0.1:{args.port}", args.processes, args.process_id))
    import numpy as np

    import bipedjax as bj
    from bipedjax import optimizers as opt
    from bipedjax import runner

    cfg = bj.Config(accel="fd")
    lo, hi = np.full(cfg.dim, -20.0, np.float32), np.full(cfg.dim, 20.0, np.float32)

    def call():
        return runner.run(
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
    params = driver.as_f32(algo.default_params())
    rows = []
    for np_ in (50, 500):
        sizes = {}
        for r in (1, 4):
            keys = jnp.stack([jax.random.PRNGKey(s) for s in range(r)])
            states, starts, loop_keys = jax.eval_shape(
                lambda k: driver.seed_program(
                    algo, k, lo, hi, params, None, None, pop_size=np_, mode="random"
                ),
                keys,
            )
            m = (
                driver.chunk_program(algo, n_gen=10, stopping=False)
                .lower(fn, states, loop_keys, params, driver.control(10), starts)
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
    ap.add_argument("--out", default="docs/data/multiprocess_overhead.json")
    ap.add_argument("--doc", default=os.path.join(ROOT, "docs", "SCALING.md"))
    ap.add_argument("--render-only", action="store_true", help="only --doc, from --out's JSON")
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
    if a.render_only:
        with open(a.out) as fh:
            write_doc(json.load(fh), a.doc, a.out)
        return
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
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
    from _common import git_commit, meta, write_json

    data = {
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
            memory_method="jax.jit(chunk_program).lower(...).compile()"
            ".memory_analysis() on CPU, 10-generation chunk",
            commit=git_commit(),
            started=started,
        ),
    }
    write_json(a.out, data)
    if a.doc:
        write_doc(data, a.doc, a.out)


def render(d: dict, source: str) -> str:
    """The section of docs/SCALING.md for one run (``source``: its JSON)."""
    m, st = d["meta"], d["settings"]
    one, two = d["one_process_two_devices"], d["two_processes_one_device"]
    lines = [
        f"### {m['started']}, commit {m['commit']}",
        "",
        f"Written by `python benchmarks/multiprocess_overhead.py --runs {st['runs']} "
        f"--generations {st['generations']} --repeats {st['repeats']}` (raw numbers: "
        f"`{source}`; `--render-only` writes this section again). Machine: "
        f"{m.get('cpu_model') or m['machine']}, {m['cpus']} CPUs, jax {m['jax']}; load average "
        f'at the end {m["loadavg_end"][0]:.2f}. DE, "{st["accel"]}", NP = {st["pop_size"]}, '
        f"{st['runs']} runs x {st['generations']} generations a call "
        f"({st['evaluations_per_call']:,} evaluations), the compile cache off; results "
        "bit-identical in both (checked by the script).",
        "",
        "| processes x devices | first call (compiles) | calls after it | median | fastest |",
        "|---|---:|---|---:|---:|",
    ]
    for label, r in (("1 x 2", one), ("2 x 1", two)):
        lines.append(
            f"| {label} | {r['first_call_s']:.2f} s | "
            + ", ".join(f"{t:.3f}" for t in r["times_s"])
            + f" s | {r['median_s']:.3f} s | {min(r['times_s']):.3f} s |"
        )
    lines += [
        "",
        f"Two processes / one: {d['ratio_two_over_one']:.2f} (medians), "
        f"{min(two['times_s']) / min(one['times_s']):.2f} (fastest calls).",
    ]
    if d.get("memory"):
        lines += [
            "",
            "| NP | R = 1: arguments / outputs / temporaries (bytes) | R = 4 total (bytes) | "
            "per run | runs per GiB |",
            "|---:|---|---:|---:|---:|",
        ]
        for r in d["memory"]:
            a = r["R1"]
            lines.append(
                f"| {r['pop_size']} | {a['argument_bytes']:,} / {a['output_bytes']:,} / "
                f"{a['temp_bytes']:,} ({a['total_bytes']:,}) | {r['R4']['total_bytes']:,} | "
                f"{r['per_run_bytes'] / 2**20:.3g} MiB ({r['per_run_bytes']:,.0f} B) | "
                f"{r['runs_per_gib']:,} |"
            )
    return "\n".join(lines) + "\n"


def write_doc(d: dict, doc: str, source: str) -> None:
    """Replace the section between :data:`BEGIN` and :data:`END` of ``doc`` by :func:`render`."""
    sys.path.insert(0, HERE)
    from _common import write_section

    write_section(doc, BEGIN, END, "\n\n" + render(d, source) + "\n")


if __name__ == "__main__":
    main()
