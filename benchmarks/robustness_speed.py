"""Wall time of the standard robustness battery for one gait (bipedjax.sim.batch).

Runs :func:`bipedjax.sim.batch.run_episodes` on the standard battery (its 20-step episodes
and the 50-step nominal walk) of the zero-weights gait, on ``--threads`` rollout threads
(default: the CPU count), and prints episodes x steps, the wall time, the time inside
``mujoco.rollout`` and the physics steps per second, for each ``--mode`` (open: the angles
replayed; closed: the network online); writes JSON (default
``results/benchmarks/robustness_speed.json``) and, with ``--doc PAGE``, the section of
docs/PERFORMANCE.md between :data:`BEGIN` and :data:`END` (scripts/regenerate_docs.sh:
``--mode open closed --out docs/data/robustness_speed.json --doc docs/PERFORMANCE.md``);
``--render-only`` writes that section again from ``--out``'s JSON.

    PYTHONPATH=$PWD .venv/bin/python benchmarks/robustness_speed.py [--threads 2] [--repeats 1]
        [--steps 20] [--battery standard|quick] [--mode open closed] [--doc PAGE] [--render-only]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import command, meta, run_fields, stamp, utc_now, write_json  # noqa: E402
from _common import write_section  # noqa: E402

#: The markers of the section this script writes in docs/PERFORMANCE.md.
BEGIN = "<!-- robustness_speed.py writes from here; do not edit by hand -->"
END = "<!-- robustness_speed.py writes up to here -->"
#: The battery issue's target: the open loop's standard battery (>= 100 episodes x 20 steps)
#: in at most this wall time (s) on 2 cores.
TARGET_OPEN_S = 30.0


def _measure(a) -> dict:
    import mujoco

    import bipedjax as bj
    from bipedjax.sim import batch, closed_loop
    from bipedjax.sim import battery as bt

    started, load_start = utc_now(), os.getloadavg()[0]
    config = bj.Config()
    traj = bj.rollout(np.zeros(config.dim, np.float32), config)
    bat = bt.battery(a.battery, 0, a.steps)
    n_steps = sum(e.steps == a.steps for e in bat.episodes)
    rows = []
    for mode in a.mode:
        for r in range(a.repeats):
            stats: dict = {}
            t0 = time.perf_counter()
            if mode == "closed":
                res = closed_loop.run_closed_loop(
                    np.zeros(config.dim, np.float32),
                    config,
                    bat.episodes,
                    nthread=a.threads,
                    stats=stats,
                )
            else:
                res = batch.run_episodes(traj, config, bat.episodes, nthread=a.threads, stats=stats)
            wall = time.perf_counter() - t0
            rows.append(
                {
                    "mode": mode,
                    "repeat": r,
                    "wall_s": wall,
                    **stats,
                    "fell": int(sum(m["fell"] for m in res)),
                    "steps_per_s": stats["physics_steps"] / wall,
                    "rollout_steps_per_s": stats["physics_steps"] / stats["rollout_s"],
                }
            )
            print(
                f"{mode}, repeat {r}: {wall:.1f} s wall, {stats['rollout_s']:.1f} s in "
                f"mujoco.rollout, {stats['physics_steps']:,} physics steps",
                flush=True,
            )
    return {
        "meta": meta(
            benchmark="robustness_speed",
            battery=a.battery,
            modes=a.mode,
            threads=a.threads,
            steps=a.steps,
            repeats=a.repeats,
            episodes=len(bat.episodes),
            episodes_of_steps=n_steps,
            longest_steps=max(e.steps for e in bat.episodes),
            mujoco=mujoco.__version__,
            **run_fields(sys.argv[1:], started, load_start),
        ),
        "rows": rows,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--battery", default="standard", help="a battery name (standard, quick)")
    ap.add_argument(
        "--mode",
        nargs="+",
        choices=("open", "closed"),
        default=["open"],
        help="open: replay the angles (sim.batch); closed: the network online "
        "(sim.closed_loop, one segment per control sample); several: one after the other",
    )
    ap.add_argument("--out", default="results/benchmarks/robustness_speed.json")
    ap.add_argument("--doc", default="", help="the page to write the section of ('': none)")
    ap.add_argument("--render-only", action="store_true", help="only --doc, from --out's JSON")
    a = ap.parse_args()
    if a.render_only:
        with open(a.out) as fh:
            write_doc(json.load(fh), a.doc, a.out)
        return
    data = _measure(a)
    m = data["meta"]
    print(
        f"{a.battery} battery, zero weights: {m['episodes']} episodes "
        f"({m['episodes_of_steps']} x {a.steps} steps + the rest up to {m['longest_steps']}), "
        f"{a.threads} thread(s), MuJoCo {m['mujoco']}"
    )
    print(_table(data["rows"]))
    write_json(a.out, data)
    if a.doc:
        write_doc(data, a.doc, a.out)


def _table(rows) -> str:
    lines = [
        "| mode | repeat | wall (s) | in `mujoco.rollout` (s) | host: targets, network, measures "
        "(s) | physics steps | steps/s (wall) | steps/s (inside the rollout) | fell |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['mode']} | {r['repeat']} | {r['wall_s']:.1f} | {r['rollout_s']:.1f} | "
            f"{r['host_s']:.1f} | {r['physics_steps']:,} | {r['steps_per_s']:,.0f} | "
            f"{r['rollout_steps_per_s']:,.0f} | {r['fell']} |"
        )
    return "\n".join(lines)


def render(data: dict, source: str) -> str:
    """The section of docs/PERFORMANCE.md for one run of this script (``source``: its JSON)."""
    m, rows = data["meta"], data["rows"]
    lines = [
        f"{command('robustness_speed.py', m['argv'])}, {m['started']}, {stamp(m)}; MuJoCo "
        f"{m['mujoco']}, {m['threads']} rollout thread(s), the default `SimConfig`. The "
        f"{m['battery']} battery of the zero-weights gait: {m['episodes']} episodes "
        f"({m['episodes_of_steps']} of {m['steps']} steps, the longest {m['longest_steps']}); "
        f"{m['repeats']} repeat(s) per mode. Written by the script from `{source}` "
        "(`--render-only` writes it again).",
        "",
        _table(rows),
    ]
    open_rows = [r for r in rows if r["mode"] == "open"]
    if open_rows and m["battery"] == "standard" and m["steps"] == 20 and m["episodes"] >= 100:
        best = min(r["wall_s"] for r in open_rows)
        lines += [
            "",
            f"The battery's target (<= {TARGET_OPEN_S:g} s for >= 100 episodes x 20 steps on 2 "
            f"cores, open loop) in this run: {best:.1f} s on {m['cpus']} CPUs, "
            + ("met" if best <= TARGET_OPEN_S else "**not met**")
            + ". One invocation on one host (earlier runs: "
            "[log/PERFORMANCE.md](log/PERFORMANCE.md)).",
        ]
    return "\n".join(lines) + "\n"


def write_doc(data: dict, doc: str, source: str) -> None:
    """Replace the section between :data:`BEGIN` and :data:`END` of ``doc`` by :func:`render`."""
    write_section(doc, BEGIN, END, "\n\n" + render(data, source) + "\n")


if __name__ == "__main__":
    main()
