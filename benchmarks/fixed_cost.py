"""Fixed cost of the command line: compile, cache, end-to-end wall time of whole commands.

Each command runs in its own process, as a user types it (``python -m bipedjax ...``), with a
fresh persistent compilation cache (``BIPEDJAX_CACHE_DIR`` set to a new temporary folder):
first with the cache empty, then again (``--warm-repeats`` times, the median reported) with
the cache the first call filled ("warm"), then with the cache off.

* ``train``: ``bipedjax train --algo ede --runs 1 --generations 2000``;
* ``reproduce``: ``bipedjax reproduce`` (the ``make run`` job, full size).

With ``--baseline REV`` the same commands of the package at git revision REV (unpacked with
``git archive`` into a temporary folder, run by the same interpreter) are timed interleaved
with this tree's, run by run (each empty-cache, warm and cache-off run of the tree followed by
the same run of the baseline), so both see the same machine even where its speed drifts over
minutes; the table gives the ratio of the medians.

Targets (issue "The kernel at the speed a pure-JAX kernel reaches on this host"): ``make
run`` at most 20 s with an empty cache and 12 s warm on 2 cores; a warm 2000-generation
``train`` at most 3 s. Prints a table and writes JSON (default
``docs/data/fixed_cost.json``) and the newest section of docs/PERFORMANCE.md's "Fixed cost"
(between the markers :data:`BEGIN` and :data:`END`; ``--doc ''``: no page); ``--render-only``
writes that section again from the JSON.

    python benchmarks/fixed_cost.py [--repeats 1] [--warm-repeats 7] [--skip-reproduce]
        [--baseline REV] [--render-only]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

from _common import git_commit, meta, tree_state, write_json, write_section

TARGETS = {
    "train": {"warm_cache_s": 3.0},
    "reproduce": {"empty_cache_s": 20.0, "warm_cache_s": 12.0},
}
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: The markers of the section this script writes in docs/PERFORMANCE.md.
BEGIN = "<!-- fixed_cost.py writes from here; do not edit by hand -->"
END = "<!-- fixed_cost.py writes up to here -->"


def _run(cmd, cache, out, pythonpath):
    env = dict(os.environ, BIPEDJAX_CACHE_DIR=cache, PYTHONPATH=pythonpath)
    if os.path.exists(out):
        shutil.rmtree(out)
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "bipedjax", *cmd, "--out", out, "--quiet"],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    return wall


def _unpack(rev: str, into: str) -> str:
    """The package of ``rev`` unpacked under ``into``; its folder (for PYTHONPATH)."""
    dest = os.path.join(into, "baseline")
    os.makedirs(dest)
    tar = subprocess.run(
        ["git", "-C", ROOT, "archive", rev, "bipedjax"], capture_output=True, check=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", dest], input=tar, check=True)
    return dest


def _measure(name, cmd, trees, work, rep, warm_repeats):
    """One round of ``cmd`` for every tree, interleaved run by run (the trees' empty-cache runs,
    then each warm repetition for every tree in turn, then the cache off), so that a machine
    whose speed drifts over minutes slows them alike; one row per tree."""
    runs = {tree: {"empty": None, "warm": [], "off": None} for tree in trees}
    cache = {tree: os.path.join(work, f"cache-{tree}-{name}-{rep}") for tree in trees}
    out = {tree: os.path.join(work, f"out-{tree}-{name}") for tree in trees}
    for tree, path in trees.items():
        runs[tree]["empty"] = _run(cmd, cache[tree], out[tree], path)
    for _ in range(max(1, warm_repeats)):
        for tree, path in trees.items():
            runs[tree]["warm"].append(_run(cmd, cache[tree], out[tree], path))
    for tree, path in trees.items():
        runs[tree]["off"] = _run(cmd, "0", out[tree], path)
    rows = []
    for tree in trees:
        r, c = runs[tree], cache[tree]
        size = sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(c) for f in fs)
        row = {
            "tree": tree,
            "command": " ".join(["bipedjax", *cmd]),
            "round": rep + 1,
            "empty_cache_s": r["empty"],
            "warm_cache_s": float(np.median(r["warm"])),
            "warm_cache_all_s": r["warm"],
            "cache_off_s": r["off"],
            "cache_bytes": size,
            "loadavg_1min": os.getloadavg()[0],
        }
        print(
            f"{tree:8s} {name:9s} empty cache {r['empty']:6.1f} s  warm "
            f"{row['warm_cache_s']:6.1f} s (median of {' '.join(f'{w:.1f}' for w in r['warm'])})"
            f"  off {r['off']:6.1f} s  cache {size / 1e6:.1f} MB  load {row['loadavg_1min']:.1f}",
            flush=True,
        )
        rows.append(row)
    return rows


def _summary(rows, trees):
    out = {}
    for name in TARGETS:
        for tree in trees:
            mine = [r for r in rows if r["tree"] == tree and r["command"].split()[1] == name]
            if not mine:
                continue
            s = {
                k: float(np.median([r[k] for r in mine]))
                for k in ("empty_cache_s", "warm_cache_s", "cache_off_s")
            }
            s["met"] = {k: s[k] <= v for k, v in TARGETS[name].items()}
            out.setdefault(name, {})[tree] = s
        if len(out.get(name, {})) == 2:
            a, b = (out[name][t] for t in trees)
            out[name]["ratio_tree_over_baseline"] = {
                k: a[k] / b[k] for k in ("empty_cache_s", "warm_cache_s")
            }
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=1, help="fresh-cache rounds per command")
    ap.add_argument(
        "--warm-repeats",
        type=int,
        default=3,
        help="warm-cache runs after each empty-cache run (their median is reported)",
    )
    ap.add_argument("--skip-reproduce", action="store_true")
    ap.add_argument("--baseline", metavar="REV", help="also time the package at git revision REV")
    ap.add_argument("--out", default="docs/data/fixed_cost.json")
    ap.add_argument("--doc", default=os.path.join(ROOT, "docs", "PERFORMANCE.md"))
    ap.add_argument("--render-only", action="store_true", help="only --doc, from --out's JSON")
    args = ap.parse_args(argv)
    if args.render_only:
        with open(args.out) as fh:
            write_doc(json.load(fh), args.doc, args.out)
        return
    commands = {"train": ["train", "--algo", "ede", "--runs", "1", "--generations", "2000"]}
    if not args.skip_reproduce:
        commands["reproduce"] = ["reproduce"]
    rows = []
    started = datetime.datetime.now(datetime.timezone.utc)
    work = tempfile.mkdtemp(prefix="bipedjax-fixed-cost-")
    try:
        trees = {"tree": ROOT}
        if args.baseline:
            trees["baseline"] = _unpack(args.baseline, work)
        for name, cmd in commands.items():
            for rep in range(args.repeats):  # the trees interleaved run by run
                rows += _measure(name, cmd, trees, work, rep, args.warm_repeats)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    summary = _summary(rows, list(trees))
    for name, s in summary.items():
        print(name, s)
    data = {
        "meta": meta(
            repeats=args.repeats,
            warm_repeats=args.warm_repeats,
            interleave="run",  # each run of a tree followed by the same run of the other
            baseline=args.baseline,
            baseline_commit=args.baseline and git_commit(args.baseline),
            **tree_state("bipedjax"),  # the code the commands run (docs written meanwhile: not)
            started=started.isoformat(timespec="minutes"),
            ended=datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="minutes"),
            targets=TARGETS,
        ),
        "rows": rows,
        "summary": summary,
    }
    write_json(args.out, data)
    if args.doc:
        write_doc(data, args.doc, args.out)


def render(data: dict, source: str) -> str:
    """The section of docs/PERFORMANCE.md for one run of this script (``source``: its JSON)."""
    m, summary = data["meta"], data["summary"]
    tree = m["commit"] + (" with uncommitted changes to bipedjax/" if m.get("dirty") else "")
    base = m.get("baseline_commit") or m.get("baseline")
    when = f"{m['started'].replace('T', ' ')[:16]} UTC"
    lines = [
        f"### {when}, {tree}" + (f" against {base}" if base else "") + ", interleaved, "
        f"{m['warm_repeats']} warm runs",
        "",
        f"Written by `python benchmarks/fixed_cost.py --warm-repeats {m['warm_repeats']}"
        + (f" --baseline {m['baseline']}" if m.get("baseline") else "")
        + f"` from {when} to {m['ended'].replace('T', ' ')[11:16]} UTC (raw numbers: "
        f"`{source}`; `--render-only` writes this section again from them). Machine: "
        f"{m.get('cpu_model') or m['machine']}, {m['cpus']} CPUs, jax {m['jax']}; load average "
        f"at the end {m['loadavg_end'][0]:.2f}. Each tree: {m['repeats']} empty-cache round(s), "
        f"then {m['warm_repeats']} warm runs (median), then the cache off"
        + (", the trees alternating run by run." if m.get("interleave") == "run" else "."),
        "",
        "| command | tree | empty cache | warm cache (median; all) | cache off | target |",
        "|---|---|---|---|---|---|",
    ]
    for name, targets in TARGETS.items():
        rows = [r for r in data["rows"] if r["command"].split()[1] == name]
        for i, r in enumerate(rows):
            label = f"`{r['command']}`" if i == 0 else "the same"
            commit = m["commit"] if r["tree"] == "tree" else base
            met = ""
            if r["tree"] == "tree":
                s = summary[name]["tree"]
                met = ", ".join(f"{k.split('_')[0]} <= {v:g} s" for k, v in targets.items()) + (
                    ": met" if all(s["met"].values()) else ": **not met**"
                )
            lines.append(
                f"| {label} | {commit} | {r['empty_cache_s']:.1f} s | {r['warm_cache_s']:.1f} s; "
                + ", ".join(f"{w:.1f}" for w in r["warm_cache_all_s"])
                + f" | {r['cache_off_s']:.1f} s | {met} |"
            )
    ratios = [
        f"{s['ratio_tree_over_baseline']['warm_cache_s']:.2f} for `{name}`"
        for name, s in summary.items()
        if "ratio_tree_over_baseline" in s
    ]
    if ratios:
        lines += [
            "",
            "- Tree/baseline, warm medians: " + ", ".join(ratios) + ". The empty-cache and "
            "cache-off columns are single runs; only ratios of one run are compared.",
        ]
    return "\n".join(lines) + "\n"


def write_doc(data: dict, doc: str, source: str) -> None:
    """Replace the section between :data:`BEGIN` and :data:`END` of ``doc`` by :func:`render`."""
    write_section(doc, BEGIN, END, "\n\n" + render(data, source) + "\n")


if __name__ == "__main__":
    main()
