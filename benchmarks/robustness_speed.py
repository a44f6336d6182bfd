"""Wall time of the standard robustness battery for one gait (bipedjax.sim.batch).

Runs :func:`bipedjax.sim.batch.run_episodes` on the standard battery (its 20-step episodes
and the 50-step nominal walk) of the zero-weights gait, on ``--threads`` rollout threads
(default: the CPU count), and prints episodes x steps, the wall time, the time inside
``mujoco.rollout`` and the physics steps per second; writes the JSON under results/.

    PYTHONPATH=$PWD .venv/bin/python benchmarks/robustness_speed.py [--threads 2] [--repeats 1]
        [--steps 20] [--battery standard|quick] [--mode open|closed]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import meta, write_json  # noqa: E402

import bipedjax as bj  # noqa: E402
from bipedjax.sim import batch, closed_loop  # noqa: E402
from bipedjax.sim import battery as bt  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--battery", default="standard", help="a battery name (standard, quick)")
    ap.add_argument(
        "--mode",
        choices=("open", "closed"),
        default="open",
        help="open: replay the angles (sim.batch); closed: the network online "
        "(sim.closed_loop, one segment per control sample)",
    )
    ap.add_argument("--out", default="results/benchmarks/robustness_speed.json")
    a = ap.parse_args()
    import mujoco

    config = bj.Config()
    traj = bj.rollout(np.zeros(config.dim, np.float32), config)
    bat = bt.battery(a.battery, 0, a.steps)
    n20 = sum(e.steps == a.steps for e in bat.episodes)
    rows = []
    for r in range(a.repeats):
        stats: dict = {}
        t0 = time.perf_counter()
        if a.mode == "closed":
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
                "wall_s": wall,
                **stats,
                "fell": int(sum(m["fell"] for m in res)),
                "steps_per_s": stats["physics_steps"] / wall,
                "rollout_steps_per_s": stats["physics_steps"] / stats["rollout_s"],
            }
        )
    print(
        f"{a.battery} battery, zero weights, {a.mode} loop: {len(bat.episodes)} episodes "
        f"({n20} x {a.steps} "
        f"steps + 1 x {max(e.steps for e in bat.episodes)}), {a.threads} thread(s), "
        f"MuJoCo {mujoco.__version__}"
    )
    print(
        "| repeat | wall (s) | in mujoco.rollout (s) | host (s) | physics steps | steps/s "
        "(wall) | steps/s (rollout) | fell |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for i, r in enumerate(rows):
        print(
            f"| {i} | {r['wall_s']:.1f} | {r['rollout_s']:.1f} | {r['host_s']:.1f} | "
            f"{r['physics_steps']:,} | {r['steps_per_s']:,.0f} | {r['rollout_steps_per_s']:,.0f} "
            f"| {r['fell']} |"
        )
    write_json(
        a.out,
        meta(
            benchmark="robustness_speed",
            mode=a.mode,
            threads=a.threads,
            steps=a.steps,
            episodes=len(bat.episodes),
            mujoco=mujoco.__version__,
            rows=rows,
        ),
    )


if __name__ == "__main__":
    main()
