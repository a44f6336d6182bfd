"""The standard robustness battery on the baselines, its tables written into docs/ROBUSTNESS.md.

Runs :func:`bipedjax.study.robustness.robustness` with no gait of its own (only
:data:`~bipedjax.study.robustness.BASELINES`) on the default robot, writes the outputs to
``--out`` (robustness.json/.md/.png) and replaces the part of docs/ROBUSTNESS.md between the
``robustness-report`` markers with robustness.md's tables, dated, with the command.

    PYTHONPATH=$PWD .venv/bin/python benchmarks/robustness_report.py [--battery standard]
"""

from __future__ import annotations

import argparse
import datetime
import os
import subprocess

import bipedjax as bj
from bipedjax.sim import battery as bt
from bipedjax.study import robustness as rb

BEGIN, END = "<!-- robustness-report:begin -->", "<!-- robustness-report:end -->"
DOC = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs",
                   "ROBUSTNESS.md")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--battery", default="standard")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--out", default="results/robustness_report")
    ap.add_argument("--no-doc", action="store_true", help="do not edit docs/ROBUSTNESS.md")
    a = ap.parse_args()
    bat = bt.battery(a.battery, a.seed, a.steps)
    res = rb.robustness(None, bj.Config(), bat, out_dir=a.out, nthread=a.threads,
                        log=print, progress=lambda p: print(
                            f"  {p['gait']}: {p['done']}/{p['episodes']} ({p['elapsed_s']:.0f} s)"))
    md = rb.robustness_markdown(res)
    print(md)
    if a.no_doc:
        return
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    body = md.split("\n", 2)[2]  # without robustness.md's title
    body = body.replace("\n## ", "\n### ")
    stamp = (f"Generated {datetime.date.today().isoformat()} by `benchmarks/robustness_report.py "
             f"--battery {a.battery} --steps {a.steps} --seed {a.seed}` (commit {commit}, "
             f"{res['machine'].get('cpus', '?')} CPUs, {res['wall_s']:.0f} s); the figure: "
             f"`{a.out}/robustness.png`.")
    text = open(DOC).read()
    i, j = text.index(BEGIN), text.index(END)
    with open(DOC, "w") as fh:
        fh.write(text[:i + len(BEGIN)] + "\n" + stamp + "\n\n" + body.strip() + "\n" + text[j:])
    print(f"wrote {DOC}")


if __name__ == "__main__":
    main()
