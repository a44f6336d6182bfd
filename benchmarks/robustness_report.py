"""The robustness battery on the baselines (and design's gaits), its tables in docs/ROBUSTNESS.md.

For each robot of ``--robots`` (default: the paper's model, ``Config()``, and the same robot
with double support ``double_support = 0.4``, the fraction examples/long_legs.toml uses)
runs :func:`bipedjax.study.robustness.robustness` with the
:data:`~bipedjax.study.robustness.BASELINES` (zero weights, the best constant gait, preview
control) and, with ``--design NAME=RESULTS.json``, every run's chosen gait of a ``design``
results file made for that robot; writes each robot's outputs under ``--out/<robot>``
(robustness.json/.md/.png), checks the battery's targets (a class that the zero weights fail
in >= 50 % of its episodes; no class that every gait fails) and replaces the part of
docs/ROBUSTNESS.md between the ``robustness-report`` markers with the tables, dated, with the
command and the commit.

    PYTHONPATH=$PWD .venv/bin/python benchmarks/robustness_report.py \
        [--battery standard] [--design "double support 0.4=results/design_ds/results.json"]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import shutil
import sys

import numpy as np

import bipedjax as bj
from bipedjax.runner import files
from bipedjax.sim import battery as bt
from bipedjax.study import robustness as rb

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import git_commit, write_section  # noqa: E402

BEGIN, END = "<!-- robustness-report:begin -->", "<!-- robustness-report:end -->"
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOC = os.path.join(ROOT, "docs", "ROBUSTNESS.md")
DATA = os.path.join(ROOT, "docs", "data", "robustness.json")
#: The robots of the report: name -> Config fields changed from Config().
ROBOTS = {"paper model (no double support)": {}, "double support 0.4": {"double_support": 0.4}}


def _slug(name: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in name).strip("_")


def design_gaits(path: str, config: bj.Config) -> dict[str, object]:
    """name -> one step of each run's chosen gait of a design ``results.json``."""
    res = files.read_json(path)
    if bj.Config.from_dict(res["config"]) != config:
        raise SystemExit(f"{path}: its robot is not the report's ({res['config']})")
    out = {}
    for i, run in enumerate(res["runs"]):
        w = np.asarray(run["best_weights"], np.float32)
        out[f"design run {i + 1}"] = bj.rollout(w, config)
    return out


def targets(results: dict) -> dict:
    """The battery's targets on these results: the classes the zero weights fail in >= 50 %
    of their episodes, and the classes that every gait fails (success 0 in each)."""
    gaits = results["gaits"]
    per = {n: g["summary"]["by_disturbance"] for n, g in gaits.items()}
    classes = list(next(iter(per.values())))
    zero = per.get("zero weights", {})
    failed_by_zero = [c for c in classes if zero and 1.0 - zero[c]["success_rate"] >= 0.5]
    failed_by_all = [c for c in classes if all(per[n][c]["success_rate"] == 0.0 for n in per)]
    return {
        "zero_weights_fail_at_least_half": failed_by_zero,
        "every_gait_fails": failed_by_all,
        "discriminates": bool(failed_by_zero) and not failed_by_all,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--battery", default="standard")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--robots", nargs="+", default=list(ROBOTS), choices=list(ROBOTS))
    ap.add_argument(
        "--design",
        action="append",
        default=[],
        metavar="ROBOT=RESULTS",
        help="a design results.json of that robot: its runs' gaits join the table",
    )
    ap.add_argument("--out", default="results/robustness_report")
    ap.add_argument("--no-doc", action="store_true", help="do not edit docs/ROBUSTNESS.md")
    ap.add_argument(
        "--reuse",
        action="store_true",
        help="take the baselines' batteries from the robustness.json files of an "
        "earlier run in --out (same battery and robot) instead of running them "
        "again (--design gaits still run)",
    )
    ap.add_argument(
        "--data",
        default=DATA,
        help="the raw summary committed beside the doc (every robot's results, the stamp)",
    )
    ap.add_argument(
        "--render-only", action="store_true", help="only write the doc's section from --data"
    )
    a = ap.parse_args()
    if a.render_only:
        write_doc(files.read_json(a.data), source=a.data)
        return
    designs = dict(d.split("=", 1) for d in a.design)
    unknown = set(designs) - set(a.robots)
    if unknown:
        sys.exit(f"--design: unknown robot {sorted(unknown)[0]!r}; robots: {a.robots}")
    bat = bt.battery(a.battery, a.seed, a.steps)
    results, summary = {}, {}
    for robot in a.robots:
        config = bj.Config(**ROBOTS[robot])
        out = os.path.join(a.out, _slug(robot))

        def progress(p, robot=robot):
            print(
                f"  {robot}: {p['gait']}: {p['done']}/{p['episodes']} ({p['elapsed_s']:.0f} s)",
                flush=True,
            )

        saved = os.path.join(out, "robustness.json")
        if a.reuse:
            res = files.read_json(saved)
            same = (
                res["battery"] == files.jsonable(bat.to_dict())
                and bj.Config.from_dict(res["config"]) == config
            )
            if not same:
                sys.exit(f"--reuse: {saved} is of another battery or robot")
            print(f"{robot}: reusing {saved}")
        else:
            res = rb.robustness(
                None,
                config,
                bat,
                out_dir=out,
                overwrite=True,  # without --reuse: measured again
                nthread=a.threads,
                log=print,
                progress=progress,
            )
        for name, traj in (
            design_gaits(designs[robot], config) if robot in designs else {}
        ).items():
            digest = rb.trajectory_hash(traj)
            if a.reuse and res.get("design_hashes", {}).get(name) == digest:
                continue  # the same gait, walked by the earlier run
            res.setdefault("design_hashes", {})[name] = digest
            one = rb.robustness(
                (name, traj), config, bat, baselines=False, nthread=a.threads, progress=progress
            )
            res["gaits"][name] = one["gaits"][name]
            res["wall_s"] += one["wall_s"]
        files.atomic_write_json(saved, res)
        png = rb.robustness_figure(res, os.path.join(out, "robustness.png"))
        if not a.no_doc:  # a small copy for the docs
            shutil.copyfile(
                png, os.path.join(ROOT, "docs", "img", f"robustness_{_slug(robot)}.png")
            )
        tg = targets(res)
        summary[robot] = {
            "targets": tg,
            "wall_s": res["wall_s"],
            "summaries": {n: g["summary"] for n, g in res["gaits"].items()},
        }
        results[robot] = res
        print(_check(tg), flush=True)
    files.atomic_write_json(os.path.join(a.out, "report.json"), summary)
    print(json.dumps({r: s["targets"] for r, s in summary.items()}, indent=1))
    if a.no_doc:
        return
    commit = git_commit()
    data = {
        "format": "bipedjax.robustness_report/1",
        "generated": {
            "date": datetime.date.today().isoformat(),
            "command": " ".join(["benchmarks/robustness_report.py"] + sys.argv[1:]),
            "commit": commit,
            "cpus": os.cpu_count(),
            "out": a.out,
        },
        "robots": {robot: summaries(res) for robot, res in results.items()},
    }
    files.atomic_write_json(a.data, data)
    write_doc(files.read_json(a.data), source=a.data)  # as --render-only reads it


def summaries(res: dict) -> dict:
    """``res`` (a robot's robustness results) without each gait's per-episode measures: what
    the page is rendered from, small enough to commit (the whole file stays under --out)."""
    gaits = {n: {k: v for k, v in g.items() if k != "episodes"} for n, g in res["gaits"].items()}
    return dict(res, gaits=gaits)


def _check(tg: dict) -> str:
    return (
        f"Targets: classes the zero weights fail in >= 50 % of their episodes: "
        f"{', '.join(tg['zero_weights_fail_at_least_half']) or 'none'}; classes that "
        f"every gait fails: {', '.join(tg['every_gait_fails']) or 'none'}."
    )


def _summary(res: dict) -> str:
    """One line per gait: success and falls over the battery, the push envelope, and the
    distance ratio of the undisturbed walk."""
    lines = []
    for name, g in res["gaits"].items():
        s = g["summary"]
        env = "/".join(f"{v:g}" for v in s["push_envelope_cm_s"].values())
        nominal = s["nominal"].get("nominal", {})
        ratio = nominal.get("distance_ratio")
        lines.append(
            f"- {name}: success {100 * s['success_rate']:.0f} % of {s['episodes']} episodes "
            f"(falls {100 * s['fall_rate']:.0f} %); push envelope "
            f"{'/'.join(s['push_envelope_cm_s'])} {env} cm/s; undisturbed: "
            + ("-" if ratio is None else f"{100 * ratio:.0f} % of the commanded distance")
        )
    return "\n".join(lines)


def section(data: dict, source: str = DATA) -> str:
    """The doc's generated section (between its markers) from the committed data alone, citing
    the data file ``source``."""
    g, sections = data["generated"], []
    for robot, res in data["robots"].items():
        md = rb.robustness_markdown(res).split("\n", 2)[2].replace("\n## ", "\n#### ")
        fields = ", ".join(f"{k}={v}" for k, v in ROBOTS[robot].items())
        fig = f"![{robot}](img/robustness_{_slug(robot)}.png)"
        sections.append(
            f"### {robot} (`Config({fields})`)\n\n{_check(targets(res))}\n\n"
            f"{_summary(res)}\n\n{fig}\n\n{md.strip()}\n"
        )
    wall = sum(res["wall_s"] for res in data["robots"].values())
    stamp = (
        f"Generated {g['date']} by `{g['command']}` (commit {g['commit']}, "
        f"{g['cpus']} CPUs, {wall:.0f} s of batteries); the figures: "
        f"`{g['out']}/<robot>/robustness.png`; raw numbers in "
        f"`{os.path.relpath(os.path.abspath(source), ROOT)}`."
    )
    return "\n" + stamp + "\n\n" + "\n".join(sections)


def write_doc(data: dict, doc: str = DOC, source: str = DATA) -> None:
    """Replace the generated section of ``doc`` (docs/ROBUSTNESS.md) with :func:`section`."""
    write_section(doc, BEGIN, END, section(data, source))


if __name__ == "__main__":
    main()
