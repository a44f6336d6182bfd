"""Optimizer bookkeeping cost: everything a generation does besides the objective.

Each algorithm (bipedjax de, ede, shade, and evosax's DifferentialEvolution as a peer) runs
G generations at the paper's shapes (NP = 50, D = 76) on a trivial objective
``fn(x) = sum(x, -1)``, as one compiled ``lax.scan`` (bipedjax: ``optimizers.run_chunk``;
evosax: ask / clip / tell in a scan). The time per generation is then almost all sampling,
mutation, crossover and selection. Compile time is reported apart; run times are the median
of ``--repeats``, the algorithms interleaved in each repeat so machine load hits them alike.
Prints a table and writes JSON (default ``results/bench/optimizer_bookkeeping.json``); with
``--doc PAGE`` also the section of docs/PERFORMANCE.md between :data:`BEGIN` and :data:`END`
(scripts/regenerate_docs.sh: ``--out docs/data/optimizer_bookkeeping.json --doc
docs/PERFORMANCE.md``); ``--render-only`` writes that section again from ``--out``'s JSON.

    python benchmarks/optimizer_bookkeeping.py [--quick] [--generations 2000] [--repeats 7]
        [--algos de ede shade evosax_de] [--out PATH] [--doc PAGE] [--render-only]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from _common import command, meta, run_fields, stamp, utc_now, write_json, write_section
from bipedjax.xla_setup import configure_cpu
from bipedjax import optimizers as opt

D, NP = 76, 50
LO, HI = np.full(D, -20.0, np.float32), np.full(D, 20.0, np.float32)
#: The markers of the section this script writes in docs/PERFORMANCE.md.
BEGIN = "<!-- optimizer_bookkeeping.py writes from here; do not edit by hand -->"
END = "<!-- optimizer_bookkeeping.py writes up to here -->"
#: Issue 3's target: SHADE's bookkeeping of 2000 generations at most this (s).
SHADE_TARGET_S = 0.2


def trivial(x):
    """(NP, D) -> (NP,): the cheapest objective that still depends on every coordinate."""
    return jnp.sum(x, axis=-1)


def bipedjax_runner(name: str, generations: int):
    """A ``() -> best_f`` closure running ``generations`` of bipedjax ``name`` (one scan)."""
    algo = opt.get_algorithm(name)
    params = algo.default_params()
    state, key = opt.init_run(algo, trivial, LO, HI, NP, jax.random.PRNGKey(0), params)

    def go():
        s, _, _ = opt.run_chunk(algo, trivial, LO, HI, NP, state, key, params, generations)
        return float(s.best_f)

    return go


def evosax_runner(generations: int):
    """evosax DifferentialEvolution (rand/1/bin, F 0.38, CR 0.88, clipped trials) in one
    scan: the wall-time benchmark's peer on the trivial objective."""
    from optimizer_wall_time import EvosaxPeer

    peer = EvosaxPeer(trivial, chunk=generations)
    return lambda: peer.fixed(generations, seed=0)


def main(argv=None):
    configure_cpu(devices=1)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generations", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--algos", nargs="+", default=["de", "ede", "shade", "evosax_de"])
    ap.add_argument("--quick", action="store_true", help="200 generations, 3 repeats")
    ap.add_argument("--out", default="results/bench/optimizer_bookkeeping.json")
    ap.add_argument("--doc", default="", help="the page to write the section of ('': none)")
    ap.add_argument("--render-only", action="store_true", help="only --doc, from --out's JSON")
    args = ap.parse_args(argv)
    if args.render_only:
        with open(args.out) as fh:
            write_doc(json.load(fh), args.doc, args.out)
        return None
    started, load_start = utc_now(), os.getloadavg()[0]
    if args.quick:
        args.generations, args.repeats = 200, 3
    g = args.generations

    runners, compile_s = {}, {}
    for name in args.algos:
        t0 = time.perf_counter()
        runners[name] = evosax_runner(g) if name == "evosax_de" else bipedjax_runner(name, g)
        runners[name]()  # compile + first run
        compile_s[name] = time.perf_counter() - t0
    times = {name: [] for name in runners}
    for _ in range(args.repeats):
        for name, go in runners.items():
            t0 = time.perf_counter()
            go()
            times[name].append(time.perf_counter() - t0)

    rows = []
    for name in runners:
        med = float(np.median(times[name]))
        rows.append(
            {
                "algo": name,
                "generations": g,
                "median_s": med,
                "us_per_generation": 1e6 * med / g,
                "first_call_s": compile_s[name],
                "compile_s": max(compile_s[name] - med, 0.0),
                "times_s": times[name],
            }
        )
    ref = next((r for r in rows if r["algo"] == "ede"), rows[0])
    print(
        f"device: {jax.devices()[0].device_kind} ({jax.default_backend()}), jax {jax.__version__}, "
        f"{os.cpu_count()} cpus, load {os.getloadavg()[0]:.2f}; NP={NP}, D={D}, G={g}, trivial fn"
    )
    print(f"{'algo':10} {'us/gen':>9} {'median s':>9} {'compile s':>10} {'vs ' + ref['algo']:>8}")
    for r in rows:
        r["ratio_to_" + ref["algo"]] = r["median_s"] / ref["median_s"]
        print(
            f"{r['algo']:10} {r['us_per_generation']:9.1f} {r['median_s']:9.3f} "
            f"{r['compile_s']:10.2f} "
            f"{r['ratio_to_' + ref['algo']]:8.2f}"
        )
    data = {
        "meta": meta(
            repeats=args.repeats,
            pop_size=NP,
            dim=D,
            generations=g,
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
    g = m["generations"]
    ref = next((r for r in rows if r["algo"] == "ede"), rows[0])
    lines = [
        f"{command('optimizer_bookkeeping.py', m['argv'])}, {m['started']}, {stamp(m)}; "
        f"`configure_cpu(devices=1)`'s flags. NP = {m['pop_size']}, D = {m['dim']}, the trivial "
        f"objective `sum(x)`, {g} generations in one compiled scan; the algorithms interleaved "
        f"in each of {m['repeats']} repeats, medians. Written by the script from `{source}` "
        "(`--render-only` writes it again).",
        "",
        f"| algorithm | s per {g} generations (median) | µs per generation | all repeats (s) | "
        f"first call, compile included | vs {ref['algo']} |",
        "|---|---:|---:|---|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['algo']} | {r['median_s']:.3f} s | {r['us_per_generation']:.1f} | "
            + ", ".join(f"{t:.3f}" for t in r["times_s"])
            + f" | {r['first_call_s']:.2f} s | {r['median_s'] / ref['median_s']:.2f} |"
        )
    shade = next((r for r in rows if r["algo"] == "shade"), None)
    if shade is not None and g == 2000:
        lines += [
            "",
            f"Issue 3's target in this run: SHADE's bookkeeping <= {SHADE_TARGET_S:g} s per "
            f"2000 generations ({shade['median_s']:.3f} s: "
            + ("met" if shade["median_s"] <= SHADE_TARGET_S else "**not met**")
            + "). One invocation on one host (earlier runs: "
            "[log/PERFORMANCE.md](log/PERFORMANCE.md)).",
        ]
    return "\n".join(lines) + "\n"


def write_doc(data: dict, doc: str, source: str) -> None:
    """Replace the section between :data:`BEGIN` and :data:`END` of ``doc`` by :func:`render`."""
    write_section(doc, BEGIN, END, "\n\n" + render(data, source) + "\n")


if __name__ == "__main__":
    main()
