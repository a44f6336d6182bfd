"""Double support (``Config.double_support`` f): the best constant gait and its walk card per f.

For each f, :func:`bipedjax.study.analysis.best_constant_gait` (a grid of the box, then DE,
on the paper's E, eq. 11) and the walk card of that gait (:func:`bipedjax.study.walk.walk_card`,
no MuJoCo): its paper E, the margin gap (max over samples of the reference's margin minus the
ZMP's, both in the support region: the support sole, or in double support the hull of both
soles), the least ZMP and reference margins, the largest joint speed, the lift RMSE and the
time of the largest gap. The target of the double-support issue: some f with a margin gap
<= 0.5 cm.

Writes the whole run to ``--out`` (git-ignored), then its robot's entry of ``--data``
(default ``docs/data/double_support.json``, committed: one entry per robot, keyed by
``--config``'s path from the repository root, ``"default"`` without it; an invocation
replaces its own robot's entry and keeps the others; ``--data ''`` for a trial run that
touches neither), then docs/MODEL_NOTES.md's section "Measured: the best constant gait per
f" between the markers :data:`BEGIN` and :data:`END` from every entry of ``--data``
(``--doc ''``: no page). The whole section takes two invocations, one per robot::

    python benchmarks/double_support.py
    python benchmarks/double_support.py --config examples/long_legs.toml \\
        --out results/bench/double_support_long_legs.json

``--render-only`` writes the section again from ``--data`` alone (no measurement).

    python benchmarks/double_support.py [--accel fd] [--grid 7] [--generations 150]
        [--config FILE] [--fractions 0 0.1 0.2 0.3 0.4 0.5 0.6]
        [--out results/bench/double_support.json] [--data docs/data/double_support.json]
        [--doc docs/MODEL_NOTES.md] [--render-only]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
import time

import numpy as np

from bipedjax.xla_setup import configure_cpu

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import command_line, meta, tree_label, tree_state, write_section  # noqa: E402

#: The repository.
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: The markers of the section this script writes in docs/MODEL_NOTES.md.
BEGIN = "<!-- double_support.py writes from here; do not edit by hand -->"
END = "<!-- double_support.py writes up to here -->"
#: The margin-gap target of the double-support issue (cm).
GAP_TARGET_CM = 0.5
#: The key of the default robot (no ``--config``) in ``--data``.
DEFAULT = "default"

_KEYS = (
    ("E", "E (cm^2)", "{:9.1f}"),
    ("margin_gap_cm", "gap (cm)", "{:8.2f}"),
    ("min_margin_cm", "min ZMP margin", "{:14.2f}"),
    ("min_margin_reference_cm", "min ref margin", "{:14.2f}"),
    ("max_joint_speed_deg_s", "max speed (deg/s)", "{:17.0f}"),
    ("lift_rmse_cm", "lift RMSE", "{:9.2f}"),
    ("gap_at_s", "gap at t (s)", "{:12.3f}"),
)


def _cell(fmt: str, v) -> str:
    return fmt.format(v) if v is not None else f"{'—':>{len(fmt.format(0.0))}s}"


def _header() -> str:
    head = " ".join(f"{h:>{len(f.format(0.0))}s}" for _, h, f in _KEYS)
    return f"   f  {'p = (S, H, h, n) cm':>26s} {head}"


def _line(row: dict) -> str:
    p = "(" + ", ".join(f"{v:5.2f}" for v in row["p"]) + ")"
    return f"{row['double_support']:4.2f}  {p:>26s} " + " ".join(
        _cell(fm, row[k]) for k, _, fm in _KEYS
    )


def _met_line(met: list, wall_s: float) -> str:
    return f"margin gap <= {GAP_TARGET_CM:g} cm at f = {met or 'none'}; {wall_s:.0f} s"


def main(argv=None) -> dict:
    argv = sys.argv[1:] if argv is None else list(argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--accel", default="fd", choices=("fd", "ad"))
    ap.add_argument("--grid", type=int, default=7)
    ap.add_argument("--generations", type=int, default=150)
    ap.add_argument(
        "--fractions", type=float, nargs="+", default=[0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    )
    ap.add_argument("--config", default=None, help="a TOML/JSON config (default: the paper's)")
    ap.add_argument("--out", default="results/bench/double_support.json")
    ap.add_argument(
        "--data",
        default="docs/data/double_support.json",
        help="the committed raw summary, one entry per robot ('' for none, and no page)",
    )
    ap.add_argument("--doc", default="docs/MODEL_NOTES.md", help="the page ('' for none)")
    ap.add_argument(
        "--render-only", action="store_true", help="only write --doc's section from --data"
    )
    args = ap.parse_args(argv)
    if args.render_only:
        with open(args.data) as fh:
            write_doc(json.load(fh), args.doc, _source(args.data))
        return {}
    configure_cpu(devices=1)
    import bipedjax as bj
    from bipedjax.study.analysis import best_constant_gait
    from bipedjax.study.walk import walk_card

    base = bj.Config(accel=args.accel)
    if args.config:
        from bipedjax.runner.config_file import load_config

        base = load_config(args.config).replace(accel=args.accel)
    started = datetime.datetime.now(datetime.timezone.utc)
    rows, t0 = [], time.perf_counter()
    print(_header())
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
        print(_line(row), flush=True)
    wall_s = time.perf_counter() - t0
    met = [r["double_support"] for r in rows if r["margin_gap_cm"] <= GAP_TARGET_CM]
    print(_met_line(met, wall_s))
    out = {
        "date": started.date().isoformat(),
        "accel": args.accel,
        "grid": args.grid,
        "generations": args.generations,
        "config": base.to_dict(),
        "rows": rows,
        "target_met_at": met,
        "machine": platform.processor() or platform.machine(),
        "wall_s": wall_s,
        "meta": meta(
            command=command_line("double_support.py", argv),
            config_file=args.config,
            started_utc=started.strftime("%Y-%m-%dT%H:%M"),
            ended_utc=datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M"),
            **tree_state("bipedjax"),
        ),
    }
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    with open(args.out, "w") as fh:
        json.dump(out, fh, indent=1)
    print(f"wrote {args.out}")
    if args.data:
        data = {"robots": {}}
        if os.path.exists(args.data):
            with open(args.data) as fh:
                data = json.load(fh)
        data["robots"][_source(args.config) if args.config else DEFAULT] = out
        os.makedirs(os.path.dirname(os.path.abspath(args.data)), exist_ok=True)
        with open(args.data, "w") as fh:
            json.dump(data, fh, indent=1)
            fh.write("\n")
        print(f"wrote {args.data}")
        if args.doc:
            with open(args.data) as fh:  # the page from the file's numbers, as --render-only
                write_doc(json.load(fh), args.doc, _source(args.data))
    return out


def _source(path: str) -> str:
    """``path`` relative to the repository (as the page cites it)."""
    return os.path.relpath(os.path.abspath(path), ROOT)


def _fs(values) -> str:
    """f values as a list in words: ``0.4, 0.5 and 0.6``."""
    s = [f"{v:g}" for v in values]
    return s[0] if len(s) == 1 else ", ".join(s[:-1]) + " and " + s[-1]


def _span(values, fmt: str) -> str:
    lo, hi = min(values), max(values)
    return (
        fmt.format(lo) if fmt.format(lo) == fmt.format(hi) else f"{fmt.format(lo)}-{fmt.format(hi)}"
    )


def _distinct(values, fmt: str) -> str:
    """The distinct values as ``fmt`` writes them, ascending, in words."""
    s = sorted({fmt.format(v) for v in values}, key=float)
    return s[0] if len(s) == 1 else ", ".join(s[:-1]) + " or " + s[-1]


def _phase(t: float, f: float, tc: float) -> str:
    """Where the sample at time ``t`` of the step lies for double support ``f``."""
    if f > 0 and (t < f * tc / 2 or t > tc - f * tc / 2):
        return "double support (the hull of both soles)"
    return "single support (the support sole alone)"


def findings(entry: dict) -> list[str]:
    """The conclusions the numbers of one robot's entry give, as Markdown bullets."""
    rows = entry["rows"]
    tc = entry["config"]["t_cycle"]
    limit = entry["config"]["speed_limit"]
    gaps = [(r["margin_gap_cm"], r["double_support"]) for r in rows]
    met = [f for g, f in gaps if g <= GAP_TARGET_CM]
    least = min(gaps)
    out = []
    if met:
        first = min(met)
        below = [(f, g) for g, f in gaps if f < first]
        text = (
            f"Margin gap <= {GAP_TARGET_CM:g} cm at f = {_fs(met)} (target met; from f = "
            f"{first:g}: {next(g for g, f in gaps if f == first):.3f} cm"
        )
        if below:
            f_b, g_b = max(below)
            text += f"; f = {f_b:g} gives {g_b:.3f} cm"
        out.append(text + ").")
    else:
        out.append(
            f"Margin gap <= {GAP_TARGET_CM:g} cm at no f (target not met): the gaps span "
            f"{_span([g for g, _ in gaps], '{:.2f}')} cm, the least {least[0]:.3f} cm at "
            f"f = {least[1]:g}."
        )
    by_phase: dict[str, list] = {}
    for r in rows:
        by_phase.setdefault(_phase(r["gap_at_s"], r["double_support"], tc), []).append(r)
    parts = [
        f"in {ph} for f = {_fs([r['double_support'] for r in rs])} "
        f"(t = {_distinct([r['gap_at_s'] for r in rs], '{:.3f}')} s)"
        for ph, rs in by_phase.items()
    ]
    out.append(
        f'The worst gap ("gap at t"; the step lasts Tc = {tc:g} s) sits ' + "; ".join(parts) + "."
    )
    zero = [r for r in rows if r["double_support"] == 0]
    if zero:
        t0 = zero[0]["gap_at_s"]
        inside = [
            r["double_support"]
            for r in rows
            if r["double_support"] > 0 and _phase(t0, r["double_support"], tc).startswith("double")
        ]
        out.append(
            f"f = 0's worst sample, t = {t0:.3f} s, lies in a double-support window "
            f"(t < f Tc/2 or t > Tc - f Tc/2) for "
            + (f"f = {_fs(inside)}." if inside else "no f of the column.")
        )
    speeds = [r["max_joint_speed_deg_s"] for r in rows]
    fastest = max(rows, key=lambda r: r["max_joint_speed_deg_s"])
    within = all(s <= limit for s in speeds)
    out.append(
        f"Largest joint speed {_span(speeds, '{:.0f}')} deg/s over the column, the highest "
        f"{fastest['max_joint_speed_deg_s']:.0f} deg/s at f = {fastest['double_support']:g} "
        f"({fastest['fastest_joint']}); "
        + (
            f"every f within the {limit:g} deg/s servo."
            if within
            else f"above the {limit:g} deg/s servo at f = "
            + _fs([r["double_support"] for r in rows if r["max_joint_speed_deg_s"] > limit])
            + "."
        )
    )
    energies = [r["E"] for r in rows]
    lowest = min(rows, key=lambda r: r["E"])
    text = f"E {_span(energies, '{:.1f}')} cm^2, the lowest at f = {lowest['double_support']:g}"
    if zero:
        dev = max(abs(e / zero[0]["E"] - 1) for e in energies)
        text += f"; every f within {100 * dev:.1f} % of f = 0's"
    out.append(text + ".")
    best = max(rows, key=lambda r: r["min_margin_cm"])
    text = "The ZMP's least margin (negative: outside the support region) "
    if zero:
        text += f"{zero[0]['min_margin_cm']:.2f} cm at f = 0, "
    out.append(
        text + f"the highest {best['min_margin_cm']:.2f} cm at f = {best['double_support']:g}."
    )
    return [f"- {s}" for s in out]


def _title(key: str) -> str:
    return "The default robot (the paper's, `Config()`)" if key == DEFAULT else f"`{key}`"


def render(data: dict, source: str) -> str:
    """The section between the markers from ``data`` (``--data``'s JSON), citing ``source``."""
    keys = sorted(data["robots"], key=lambda k: (k != DEFAULT, k))
    lines = [
        f"Written by `benchmarks/double_support.py` from `{source}` (one entry per robot; each "
        "invocation replaces its own robot's, `--render-only` writes this section again). Per "
        "f: `best_constant_gait(config)` (a grid of the box, then DE, on the paper's E), the "
        'walk card of that gait without MuJoCo; "gap" = max over samples of reference margin '
        '- ZMP margin, both in the support region; "gap at t": the sample of that maximum.',
    ]
    for key in keys:
        e = data["robots"][key]
        m = e["meta"]
        tree = tree_label(m)
        lines += [
            "",
            f"{_title(key)}: `{m['command']}` ({m['started_utc'].replace('T', ' ')} UTC, "
            f"{tree}; {m.get('cpu_model') or m['machine']}, {m['cpus']} CPUs, load average at "
            f'the end {m["loadavg_end"][0]:.2f}; jax {m["jax"]}; "{e["accel"]}", grid '
            f"{e['grid']}, {e['generations']} DE generations; {e['wall_s']:.0f} s):",
            "",
            "```",
            _header(),
            *[_line(r) for r in e["rows"]],
            _met_line(e["target_met_at"], e["wall_s"]),
            "```",
            "",
            *findings(e),
        ]
    return "\n".join(lines) + "\n"


def write_doc(data: dict, doc: str, source: str) -> None:
    """Replace the section between :data:`BEGIN` and :data:`END` of ``doc`` by :func:`render`."""
    write_section(doc, BEGIN, END, "\n\n" + render(data, source) + "\n")


if __name__ == "__main__":
    main()
