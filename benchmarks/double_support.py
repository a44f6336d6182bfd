"""Double support (``Config.double_support`` f): the best constant gait and its walk card per f.

For each f, :func:`bipedjax.study.analysis.best_constant_gait` (a grid of the box, then DE,
on the paper's E, eq. 11) and the walk card of that gait (:func:`bipedjax.study.walk.walk_card`,
no MuJoCo): its paper E, the margin gap (max over samples of the reference's margin minus the
ZMP's, both in the support region: the support sole, or in double support the hull of both
soles), the least ZMP and reference margins, the largest joint speed, the lift RMSE and the
time of the largest gap. The target of the double-support issue: some f with a margin gap
<= 0.5 cm. Quoted in docs/MODEL_NOTES.md ("Double support").

    python benchmarks/double_support.py [--accel fd] [--grid 7] [--generations 150]
        [--config FILE] [--fractions 0 0.1 0.2 0.3 0.4 0.5 0.6]
        [--out results/bench/double_support.json]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import time

import numpy as np

from bipedjax.xla_setup import configure_cpu

_KEYS = (
    ("E", "E (cm^2)", "{:9.1f}"),
    ("margin_gap_cm", "gap (cm)", "{:8.2f}"),
    ("min_margin_cm", "min ZMP margin", "{:14.2f}"),
    ("min_margin_reference_cm", "min ref margin", "{:14.2f}"),
    ("max_joint_speed_deg_s", "max speed (deg/s)", "{:17.0f}"),
    ("lift_rmse_cm", "lift RMSE", "{:9.2f}"),
    ("gap_at_s", "gap at t (s)", "{:12.3f}"),
)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--accel", default="fd", choices=("fd", "ad"))
    ap.add_argument("--grid", type=int, default=7)
    ap.add_argument("--generations", type=int, default=150)
    ap.add_argument(
        "--fractions", type=float, nargs="+", default=[0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    )
    ap.add_argument("--config", default=None, help="a TOML/JSON config (default: the paper's)")
    ap.add_argument("--out", default="results/bench/double_support.json")
    args = ap.parse_args(argv)
    configure_cpu(devices=1)
    import bipedjax as bj
    from bipedjax.study.analysis import best_constant_gait
    from bipedjax.study.walk import walk_card

    base = bj.Config(accel=args.accel)
    if args.config:
        from bipedjax.runner.config_file import load_config

        base = load_config(args.config).replace(accel=args.accel)
    rows, t0 = [], time.perf_counter()
    head = " ".join(f"{h:>{len(f.format(0.0))}s}" for _, h, f in _KEYS)
    print(f"   f  {'p = (S, H, h, n) cm':>26s} {head}")
    for f in args.fractions:
        c = base.replace(double_support=f)
        g = best_constant_gait(c, grid=args.grid, generations=args.generations)
        card = walk_card(g.weights, c, simulate=False)
        gap = np.asarray(card["samples"]["margin_reference_cm"]) - np.asarray(
            card["samples"]["margin_cm"]
        )
        card["gap_at_s"] = float(np.argmax(gap) * c.dt)  # the sample of the largest gap
        row = {
            "double_support": f,
            "p": [float(v) for v in g.p],
            **{k: card[k] for k, _, _ in _KEYS},
            "fastest_joint": card["fastest_joint"],
        }
        rows.append(row)
        p = "(" + ", ".join(f"{v:5.2f}" for v in g.p) + ")"
        print(
            f"{f:4.2f}  {p:>26s} " + " ".join(fm.format(row[k]) for k, _, fm in _KEYS), flush=True
        )
    met = [r["double_support"] for r in rows if r["margin_gap_cm"] <= 0.5]
    print(f"margin gap <= 0.5 cm at f = {met or 'none'}; {time.perf_counter() - t0:.0f} s")
    out = {
        "date": datetime.date.today().isoformat(),
        "accel": args.accel,
        "grid": args.grid,
        "generations": args.generations,
        "config": base.to_dict(),
        "rows": rows,
        "target_met_at": met,
        "machine": platform.processor() or platform.machine(),
    }
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    with open(args.out, "w") as fh:
        json.dump(out, fh, indent=1)
    return out


if __name__ == "__main__":
    main()
