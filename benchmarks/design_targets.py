"""The targets of "Gaits that hold" (#19) for ``bipedjax design --runs 10 --budget-s 300``.

Runs :func:`bipedjax.study.design.design` (the same call as ``bipedjax design``: the default
robot with the double support design gives it, ``double_support = "auto"``, the physics
search and the select stage on), then the standard battery (``bipedjax.sim.battery``, 103
episodes of 20 steps, one of 50) on each run's chosen gait beside the three baselines
(zero weights, the best constant gait, preview control) in ONE batched rollout per group of
gaits (open loop), and the closed loop (``bipedjax.sim.closed_loop``) of the median run's
network on the push episodes. Checks every #19 target:

* every run's battery success >= the best baseline's + 15 points;
* the median run's push envelope >= 1.5 x the best constant gait's, per direction;
* the 50-step nominal walk without a fall and >= 90 % of the distance in 10 of 10 runs;
* paper E median <= 0.8 x the best constant gait's (same model); margin gap <= 0.5 cm in
  >= 9 of 10 runs; every run's joint speed <= 350 deg/s;
* closed loop >= open loop + 10 points on the pushes (the median run's network);

and writes ``docs/DESIGN.md`` (the tables, the verdicts and the frontier: the measured reasons
for every target not met) and the raw numbers as JSON (checkpointed per group of gaits:
``--resume`` goes on).

    python benchmarks/design_targets.py [--runs 10] [--budget-s 300] [--out results/bench/design]
    python benchmarks/design_targets.py --from-json results/bench/design/design_targets.json
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import sys
import time

import numpy as np

from bipedjax.xla_setup import configure_cpu

from _common import DESIGN_BASELINES as BASE

#: Gaits per batched rollout of the standard battery (memory: one walking step of sensors of
#: gaits x 103 episodes).
GROUP = 5
#: Labels of the physics search's generation-0 points (physics_search.starts' order).
START_LABELS = (
    "the run's candidate",
    "zero weights",
    "constant gait at the candidate's mean",
    "that constant gait, H at mid-range",
    "the candidate, mean H at mid-range",
)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--budget-s", type=float, default=300.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=None, help="rollout threads (CPU count)")
    ap.add_argument("--out", default="results/bench/design")
    ap.add_argument("--doc", default="docs/DESIGN.md")
    ap.add_argument(
        "--json",
        default="docs/data/design_targets.json",
        help="the raw summary the doc cites, committed beside it ('' for none)",
    )
    ap.add_argument("--from-json", default=None, help="render the doc from a saved run's JSON")
    ap.add_argument("--resume", action="store_true", help="go on from --out's JSON")
    ap.add_argument("--note", default=None, help="a line for the doc (e.g. the commit it ran at)")
    args = ap.parse_args(argv)
    configure_cpu()
    if args.from_json:
        with open(args.from_json) as fh:
            payload = json.load(fh)
    else:
        payload = measure(args)
    _complete(payload, os.path.dirname(args.from_json) if args.from_json else args.out)
    if args.note:
        payload["note"] = args.note
    from _common import write_json

    src = args.from_json or os.path.join(args.out, "design_targets.json")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    text = page(payload, os.path.relpath(os.path.abspath(args.json or src), root))
    write_json(src, payload)  # with the targets page() set
    if args.json and os.path.abspath(args.json) != os.path.abspath(src):
        write_json(args.json, payload)
    with open(args.doc, "w") as fh:
        fh.write(text)
    print(f"wrote {args.doc}")
    print(json.dumps(payload["targets"], indent=1))


def page(payload: dict, source: str) -> str:
    """docs/DESIGN.md from a payload (its ``targets`` set from the numbers), citing ``source``."""
    payload["targets"] = [{"target": t, "measured": m, "met": ok} for t, m, ok in _targets(payload)]
    return render(payload, source)


def measure(args) -> dict:
    """Run design, the batteries and the closed loop; the payload (saved as it grows)."""
    import bipedjax as bj
    from bipedjax.sim import battery as bt
    from bipedjax.sim import batch
    from bipedjax.sim.closed_loop import run_closed_loop
    from bipedjax.study import robustness as rb
    from bipedjax.study.analysis import best_constant_gait
    from bipedjax.study.design import design
    from _common import git_commit, meta, write_json

    path = os.path.join(args.out, "design_targets.json")
    say = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    payload = {}
    if args.resume and os.path.exists(path):
        with open(path) as fh:
            payload = json.load(fh)
    if "runs" not in payload:
        t0 = time.perf_counter()
        res = design(
            bj.Config(),
            runs=args.runs,
            budget_s=args.budget_s,
            seed=args.seed,
            out_dir=os.path.join(args.out, "design"),
            overwrite=True,  # a fresh measurement replaces the last one's design
            simulate=True,
            log=say,
            nthread=args.threads,
        )
        cfg = bj.Config.from_dict(res["config"])
        const = best_constant_gait(cfg)
        commit = git_commit() or None
        payload = {
            "meta": meta(
                runs=args.runs,
                budget_s=args.budget_s,
                seed=args.seed,
                date=datetime.date.today().isoformat(),
                commit=commit,
            ),
            "design_wall_s": time.perf_counter() - t0,
            "steps_done": res["steps_done"],
            "config": res["config"],
            "constant_gait": {"E": const.energy, "p": list(map(float, const.p))},
            "runs": res["runs"],
            "physics": res.get("physics"),
            "selection": {k: v for k, v in res.get("selection", {}).items() if k != "battery"},
            "battery": {},
        }
        write_json(path, payload)
    cfg = bj.Config.from_dict(payload["config"])
    bat = bt.standard_battery()
    eps = list(bat.episodes)
    payload["battery_name"] = f"{bat.name} (seed {bat.seed}, {len(eps)} episodes)"
    gaits = {name: fn(cfg) for name, fn in rb.BASELINES.items()}
    for r in payload["runs"]:
        gaits[f"run {r['run']}"] = bj.rollout(np.asarray(r["best_weights"], np.float32), cfg)
    todo = [k for k in gaits if k not in payload["battery"]]
    for g in range(0, len(todo), GROUP):
        names = todo[g : g + GROUP]
        t1 = time.perf_counter()
        walks = batch.run_gaits([gaits[k] for k in names], cfg, eps, nthread=args.threads)
        for k, ms in zip(names, walks):
            payload["battery"][k] = _compact(eps, ms)
        payload["battery_wall_s"] = payload.get("battery_wall_s", 0.0) + time.perf_counter() - t1
        say(f"design_targets: battery: {', '.join(names)} in {time.perf_counter() - t1:.0f} s")
        write_json(path, payload)
    if "closed" not in payload:
        med = _median_run(payload)
        pushes = [e for e in eps if e.kind == "push"]
        w = np.asarray(payload["runs"][med]["best_weights"], np.float32)
        t1 = time.perf_counter()
        ms = run_closed_loop(w, cfg, pushes, nthread=args.threads)
        payload["closed"] = {
            "run": med + 1,
            **_compact(pushes, ms),
            "wall_s": time.perf_counter() - t1,
            "feedback_max_abs": float(np.abs(w[: 2 * cfg.hidden]).max()),
        }
        say(
            f"design_targets: closed loop of run {med + 1} on {len(pushes)} pushes in "
            f"{time.perf_counter() - t1:.0f} s"
        )
        payload["meta"]["loadavg_end"] = list(os.getloadavg())
        write_json(path, payload)
    return payload


def _complete(payload, out) -> None:
    """Fill what a payload of an earlier version of this script lacks: the zero weights' paper
    E, and the physics search's rounds, evaluated points and time per candidate from the
    design's checkpoint (``out/design/checkpoint.npz``, the state the stage ended with)."""
    import bipedjax as bj
    from bipedjax.model import objective_terms

    cfg = bj.Config.from_dict(payload["config"])
    if "baseline_E" not in payload:
        z = np.zeros((1, cfg.dim), np.float32)
        payload["baseline_E"] = {"zero weights": float(objective_terms(z, cfg)[0, 0])}
    phys = payload.get("physics")
    ck = os.path.join(out, "design", "checkpoint.npz")
    if phys is not None and "evaluated" not in phys and os.path.exists(ck):
        from bipedjax.optimizers import checkpoint

        st = checkpoint.load_meta(ck).get("physics") or {}
        for k in ("rounds", "s_per_candidate", "evaluated"):
            if k in st:
                phys[k] = st[k]


def _compact(eps, ms) -> dict:
    """A gait's battery: the summary (robustness.summarize), each episode's success, fall and
    foot rotation, and the push successes; None measures (not playable) count as failures."""
    from bipedjax.study.robustness import summarize

    if ms is None:
        ms = [
            {
                "success": False,
                "fell": True,
                "foot_rotated": False,
                "distance_ratio": None,
                "drift_cm": None,
                "final_yaw_deg": None,
                "min_clearance_cm": None,
                "max_slip_cm": None,
                "max_trunk_tilt_deg": None,
            }
            for _ in eps
        ]
    push = [m for e, m in zip(eps, ms) if e.kind == "push"]
    return {
        "summary": summarize(eps, ms),
        "episodes": [
            {
                "label": e.label,
                "group": e.group,
                "success": bool(m["success"]),
                "fell": bool(m["fell"]),
                "foot_rotated": bool(m["foot_rotated"]),
                "distance_ratio": m.get("distance_ratio"),
                "max_slip_cm": m.get("max_slip_cm"),
            }
            for e, m in zip(eps, ms)
        ],
        "push_success_rate": (sum(bool(m["success"]) for m in push) / len(push) if push else None),
    }


def _median_run(payload) -> int:
    """Index of the median run by standard-battery success (the lower median), or by paper E
    before the battery ran."""
    runs = payload["runs"]
    bat = payload.get("battery", {})
    key = [
        (
            bat[f"run {r['run']}"]["summary"]["success_rate"]
            if f"run {r['run']}" in bat
            else -r["best_fitness"]
        )
        for r in runs
    ]
    return int(np.argsort(key, kind="stable")[(len(runs) - 1) // 2])


def _feedback_section(name: str) -> dict | None:
    """Section ``name`` of docs/data/feedback_gains.json (benchmarks/feedback_gains.py), or
    None without the file or the section."""
    path = os.path.join(os.path.dirname(__file__), "..", "docs", "data", "feedback_gains.json")
    if not os.path.exists(path):
        return None
    with open(path) as fh:
        return json.load(fh).get(name)


def _tipping_ceiling(target: float) -> str:
    """What docs/FEEDBACK.md's tipping section leaves of the battery ``target`` (a success
    rate), or "" without that section."""
    tip = _feedback_section("tipping")
    if not tip or "grid_big" not in tip:
        return ""
    big, n = tip["grid_big"], tip["standard_episodes"]
    most = max(g["held"] for g in big["gaits"])
    bound = max(r["box_limit"] for r in tip["rows"])
    return (
        f" The standard pushes above {big['above']:g} cm/s ({big['pushes']} of the 80) tip "
        "the support sole of the constant gaits of the box: walked, the "
        f"{len(big['gaits'])} gaits of docs/FEEDBACK.md's grid hold at most {most} of them, "
        "and the rigid "
        f"robot's bound of a {len(tip['grid'])}^4 grid is at most {bound:.1f} cm/s in every "
        'push direction and phase (docs/FEEDBACK.md, "How large a push the robot takes '
        'flat-footed"); such a gait reaches at most '
        f"{n - big['pushes'] + most}/{n} = {100 * (n - big['pushes'] + most) / n:.1f} % "
        f"even if it held every other episode, and the target needs "
        f"{math.ceil(target * n - 1e-9)}."
    )


def _rate(payload, name):
    return payload["battery"][name]["summary"]["success_rate"]


def _nominal50(b) -> dict | None:
    rows = [e for e in b["episodes"] if e["group"].startswith("nominal ") and "steps" in e["group"]]
    return rows[0] if rows else None


def _env(b) -> dict:
    return b["summary"]["push_envelope_cm_s"]


def _targets(payload):
    """(target, measured, met) of every #19 target."""
    runs, bat = payload["runs"], payload["battery"]
    n = len(runs)
    names = [f"run {r['run']}" for r in runs]
    best_name = max(BASE, key=lambda k: _rate(payload, k))
    best = _rate(payload, best_name)
    succ = np.array([_rate(payload, k) for k in names])
    med = _median_run(payload)
    env_m, env_c = _env(bat[names[med]]), _env(bat["best constant gait"])
    env_ok = {d: (env_m.get(d) or 0.0) >= 1.5 * (env_c.get(d) or 0.0) for d in env_c}
    noms = [_nominal50(bat[k]) for k in names]
    nom_ok = [m is not None and not m["fell"] and (m["distance_ratio"] or 0.0) >= 0.9 for m in noms]
    e = np.array([r["best_fitness"] for r in runs])
    e_const = payload["constant_gait"]["E"]
    gap = np.array([r["walk"]["margin_gap_cm"] for r in runs], float)
    v = np.array([r["walk"]["max_joint_speed_deg_s"] for r in runs], float)
    cl = payload.get("closed")
    op = bat[names[med]]["push_success_rate"]
    fmt = lambda x: "-" if x is None else f"{x:g}"  # noqa: E731
    out = [
        (
            "every run's standard-battery success >= best baseline + 15 points",
            f"runs {100 * succ.min():.0f}-{100 * succ.max():.0f} % (median "
            f"{100 * np.median(succ):.0f} %); best baseline {best_name} {100 * best:.0f} %, "
            f"target {100 * (best + 0.15):.0f} %; {int(np.sum(succ >= best + 0.15))} of {n} reach it",
            bool(np.all(succ >= best + 0.15 - 1e-12)),
        ),
        (
            "median run's push envelope >= 1.5 x the best constant gait's, each direction",
            f"run {med + 1}: "
            + ", ".join(f"{d} {fmt(env_m.get(d))} vs 1.5 x {fmt(env_c.get(d))}" for d in env_c)
            + " cm/s",
            all(env_ok.values()),
        ),
        (
            "50-step nominal walk: no fall, >= 90 % of the distance, in 10 of 10 runs",
            f"{sum(nom_ok)} of {n} (distance ratios "
            + ", ".join(
                "-" if m is None or m["distance_ratio"] is None else f"{m['distance_ratio']:.2f}"
                for m in noms
            )
            + f"; falls {sum(bool(m and m['fell']) for m in noms)})",
            sum(nom_ok) == n,
        ),
        (
            "paper E median <= 0.8 x the best constant gait's (same model)",
            f"median {np.median(e):.1f} = {np.median(e) / e_const:.3f} x {e_const:.1f} "
            f"(target {0.8 * e_const:.1f})",
            bool(np.median(e) <= 0.8 * e_const),
        ),
        (
            "margin gap <= 0.5 cm in >= 9 of 10 runs",
            f"{int(np.sum(gap <= 0.5))} of {n} (gaps {np.nanmin(gap):.2f}-{np.nanmax(gap):.2f} cm)",
            bool(np.sum(gap <= 0.5) >= 0.9 * n),
        ),
        (
            "every run's max joint speed <= 350 deg/s",
            f"max {np.nanmax(v):.0f} deg/s",
            bool(np.all(v <= 350.0)),
        ),
    ]
    if cl is not None:
        out.append(
            (
                "closed loop >= open loop + 10 points on the pushes (same network)",
                f"run {cl['run']}: closed {100 * cl['push_success_rate']:.1f} %, open "
                f"{100 * op:.1f} % of {len(cl['episodes'])} pushes (feedback weights' largest "
                f"magnitude {cl['feedback_max_abs']:g})",
                cl["push_success_rate"] >= op + 0.10,
            )
        )
    return out


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.0f} %"


def render(payload, source: str) -> str:
    """docs/DESIGN.md from a payload of this script."""
    info, runs, bat = payload["meta"], payload["runs"], payload["battery"]
    names = [f"run {r['run']}" for r in runs]
    cfg = payload["config"]
    const = payload["constant_gait"]
    med = _median_run(payload)
    phys_at = (payload.get("physics") or {}).get("started_s") or float("nan")
    sel_end = (payload.get("selection") or {}).get("wall_s_end") or float("nan")
    lines = (
        [
            '# `bipedjax design`: the targets of "Gaits that hold" and what it reached',
            "",
            f"Written by `benchmarks/design_targets.py` (`python benchmarks/design_targets.py "
            f"--runs {info['runs']} --budget-s {info['budget_s']:g}`, run on {info.get('date', '?')}; "
            f"raw numbers in `{source}`); do not edit by hand. The design call is "
            f"`bipedjax design --runs {info['runs']} --budget-s {info['budget_s']:g}`'s"
            + (f", at commit {info['commit']}" if info.get("commit") else "")
            + "."
            + (f" {payload['note']}" if payload.get("note") else ""),
            "",
            f"Machine: {info.get('cpu_model') or '?'}, {info.get('cpus', '?')} cores shared with other "
            f"jobs (load average at the end {info['loadavg_end'][0]:.2f}); jax {info.get('jax', '?')}. "
            f"The default robot with the double support design gives it (`double_support = "
            f'{cfg["double_support"]:g}`, design\'s `double_support="auto"`; `Config()` keeps 0), '
            f'"{cfg["accel"]}". Budget {info["budget_s"]:g} s: {payload["steps_done"]} Adam steps, '
            f"the physics search from {phys_at:.0f} s, the select stage ended at {sel_end:.0f} s (a "
            "stage's first round always runs), then the walk cards and their MuJoCo checks: the "
            f"design call took {payload['design_wall_s']:.0f} s in all; "
            f"the standard battery of all gaits {payload.get('battery_wall_s', 0):.0f} s. "
            "**E is always the paper's E (eq. 11), cm², under this model** (the design objective "
            f"E + P is labelled as such). Best constant gait: E = {const['E']:.1f} cm² at p = "
            f"{np.round(const['p'], 3).tolist()}. Battery: {payload.get('battery_name', 'standard')}, "
            "open loop (the baselines have no feedback; design's networks neither, see the closed-loop "
            "row). Success: no fall, no support-foot rotation (> 2°), >= 90 % of the commanded "
            "distance (`sim.batch.success`).",
            "",
            "| target | measured | met |",
            "|---|---|---|",
        ]
        + [
            f"| {t['target']} | {t['measured']} | {'yes' if t['met'] else '**no**'} |"
            for t in payload["targets"]
        ]
        + [
            "",
            "## Every run's chosen gait, and the baselines, on the standard battery",
            "",
            "| gait | from | paper E | E + P | search battery (8) | select battery (12) | standard: success | falls | pushes | envelope fwd/back/left/right cm/s | 50 steps: fell, distance | margin gap cm | max joint speed deg/s |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
    )
    fmt = lambda x: "-" if x is None else f"{x:g}"  # noqa: E731

    def nominal(nm):
        if nm is None:
            return "-"
        ratio = "-" if nm["distance_ratio"] is None else f"{nm['distance_ratio']:.2f}"
        return f"{'yes' if nm['fell'] else 'no'}, {ratio}"

    for r, k in zip(runs, names):
        b = bat[k]
        ph = r.get("physics") or {}
        sel = r.get("selection") or {}
        tbl = [t for t in sel.get("table", []) if t["candidate"] == sel.get("chosen")]
        sel_s = f"{tbl[0]['success']}/{tbl[0]['episodes']}" if tbl and tbl[0]["walked"] else "-"
        srch = f"{ph['best_success']}/8" if r["from_phase"] == "physics" and ph else "-"
        first = (payload.get("physics") or {}).get("evaluated") or [{}]
        if r["from_phase"] == "physics start" and "success" in first[0]:
            srch = f"{first[0]['success'][r['run'] - 1][0]}/8"  # round 1: the safe start
        env = b["summary"]["push_envelope_cm_s"]
        lines.append(
            f"| {k}{' (median)' if k == names[med] else ''} | {r['from_phase']} | "
            f"{r['best_fitness']:.1f} | {r['objective']:.1f} | {srch} | {sel_s} | "
            f"{_pct(b['summary']['success_rate'])} | {_pct(b['summary']['fall_rate'])} | "
            f"{_pct(b['push_success_rate'])} | "
            + "/".join(fmt(env.get(d)) for d in ("forward", "back", "left", "right"))
            + " | "
            + nominal(_nominal50(b))
            + f" | {r['walk']['margin_gap_cm']:.2f} | {r['walk']['max_joint_speed_deg_s']:.0f} |"
        )
    e_base = {"best constant gait": const["E"], **payload.get("baseline_E", {})}
    for k in BASE:
        b = bat[k]
        env = b["summary"]["push_envelope_cm_s"]
        e = e_base.get(k)
        lines.append(
            f"| {k} | baseline | {'-' if e is None else f'{e:.1f}'} | - | - | - | "
            f"{_pct(b['summary']['success_rate'])} | {_pct(b['summary']['fall_rate'])} | "
            f"{_pct(b['push_success_rate'])} | "
            + "/".join(fmt(env.get(d)) for d in ("forward", "back", "left", "right"))
            + " | "
            + nominal(_nominal50(b))
            + " | - | - |"
        )
    lines += ["", "Success by disturbance class (standard battery, open loop):", ""]
    groups = list(bat[BASE[0]]["summary"]["by_disturbance"])
    cols = list(BASE) + ["runs: median", "runs: min-max"]
    lines += ["| class | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for g in groups:
        row = [_pct(bat[k]["summary"]["by_disturbance"][g]["success_rate"]) for k in BASE]
        rs = [bat[k]["summary"]["by_disturbance"][g]["success_rate"] for k in names]
        row += [_pct(float(np.median(rs))), f"{_pct(min(rs))}-{_pct(max(rs))}"]
        lines.append(f"| {g} | " + " | ".join(row) + " |")
    lines += [
        "",
        "## The method",
        "",
        _method(payload),
        "",
        "## The frontier: the measured reasons",
    ]
    lines += [""]
    lines += _frontier(payload)
    lines += ["", "## Earlier measurements", "", EARLIER]
    return "\n".join(lines) + "\n"


def _method(payload: dict) -> str:
    """The method paragraph with the run's budget shares (and, where the run had it, the
    physics search's safe start as the select stage's second candidate)."""
    physics = payload["physics"]["fraction"]
    select = payload["selection"]["fraction"]
    runs = payload["runs"]
    safe = any(
        row.get("from_phase") == "physics start"
        for r in runs
        for row in (r.get("selection") or {}).get("table", [])
    )
    return METHOD.format(
        search=f"{100 * (1 - physics - select):.0f}",
        physics=f"{100 * physics:.0f}",
        select=f"{100 * select:.0f}",
        safe=(
            "then its safe start (the constant gait at the network's mean logits with H at "
            "mid-range) "
            if safe
            else ""
        ),
    )


METHOD = """`design` (`bipedjax/study/design.py`'s docstring) searches in the kinematic model first
(multi-start Adam on E + P, a spline-trajectory phase distilled back into the networks, Adam
with a decaying proximal term; the NARX's two fed-back inputs at weight 0) for the first
1 - PHYSICS_FRACTION - SELECT_FRACTION = {search} % of the budget. Then the **physics search**
(`bipedjax/study/physics_search.py`, {physics} % of the budget) moves each run's lowest-E
servo-playable network in a 5-dimensional subspace: offsets of the four output biases (the
logits of S, H, h, n) and a scale on the hidden-to-output weights about their mean over the
step (the scale 0 is a constant gait, 1 the network). Its fitness is an 8-walk MuJoCo battery
of 3 steps (undisturbed; a 30 cm/s push in each direction; trunk x1.6; friction 0.3; servo
delay 2 samples), all runs' candidates x episodes in one batched `mujoco.rollout`
(`sim.batch.run_gaits`), scored continuously (failure, fall, distance shortfall, support-sole
tilt, CoP margin) plus the paper's E above 0.8 x the best constant gait's. Its first
generation walks five fixed points per run, one round of all runs at a time while the budget
lasts (the constant gait at the network's mean logits with H at mid-range, the network with
its mean H at mid-range, the network, that constant gait, the zero weights); a separable
evolution strategy follows where a whole generation still fits. The **select stage** (the
last {select} %) walks each run's physics-search best first, {safe}then its other candidates by
paper E, through the 12-walk `select` battery (one batched rollout a round) and keeps the one
of highest success, then fewest falls, then lowest paper E. Design's robot gets
`double_support = 0.4` where its config has none (`DESIGN_DOUBLE_SUPPORT`)."""


def _frontier(payload) -> list[str]:
    """The measured reasons, from this payload."""
    from bipedjax.study.physics_search import START_ORDER

    runs, bat = payload["runs"], payload["battery"]
    names = [f"run {r['run']}" for r in runs]
    phys = payload.get("physics") or {}
    out = []
    ev = phys.get("evaluated") or []
    if ev:
        out += [
            "**What the physics search saw** (its first generation on the search battery, "
            "8 walks of 3 steps; medians over the runs):",
            "",
            "| point (round) | runs | search-battery successes (of 8) | paper E |",
            "|---|---|---|---|",
        ]
        for k, rnd in enumerate(ev[: len(START_ORDER)]):
            su = np.asarray(rnd["success"], float)[:, 0]
            e = np.asarray(rnd["E"], float)[:, 0]
            ok = su >= 0
            out.append(
                f"| {START_LABELS[START_ORDER[k]]} ({k + 1}) | {int(ok.sum())} | "
                f"{np.median(su[ok]) if ok.any() else float('nan'):.1f} | "
                f"{np.median(e[ok]) if ok.any() else float('nan'):.1f} |"
            )
        out += [
            "",
            f"The search did {phys.get('rounds', 0)} of {len(START_ORDER)} start rounds "
            f"and {phys.get('generations', 0)} evolution-strategy generation(s) "
            f"({phys.get('evaluations', 0)} candidates in {phys.get('wall_s', 0):.0f} s, "
            f"{phys.get('s_per_candidate') or 0:.2f} s per candidate on this machine); the "
            "rounds the budget did not reach are not in the table.",
            "",
        ]
    out += [PROBES, ""]
    chosen = [r["from_phase"] for r in runs]
    e = np.array([r["best_fitness"] for r in runs])
    e_const = payload["constant_gait"]["E"]
    low = []
    for r in runs:  # the run's lowest-E walked candidate of the kinematic search
        t = [
            x
            for x in (r.get("selection") or {}).get("table", [])
            if x["walked"] and x["from_phase"] not in ("physics", "physics start")
        ]
        if t:
            x = min(t, key=lambda x: x["E"])
            low.append((x["E"], x["success_rate"]))
    best_name = max(BASE, key=lambda k: _rate(payload, k))
    succ = [_rate(payload, k) for k in names]
    cand_e = [
        t["E"]
        for r in runs
        for t in (r.get("selection") or {}).get("table", [])
        if t["candidate"] == (r.get("physics") or {}).get("base_candidate")
    ]
    out += [
        f"- **Battery success against E.** {sum(c == 'physics' for c in chosen)} of "
        f"{len(runs)} runs chose the physics search's best"
        + (
            f", {sum(c == 'physics start' for c in chosen)} its safe start"
            if "physics start" in chosen
            else ""
        )
        + "; the chosen gaits' paper E is "
        f"median {np.median(e):.1f} cm² ({np.median(e) / e_const:.2f} x the best constant "
        "gait's)"
        + (
            f", their searches' lowest-E candidates' median {np.median(cand_e):.1f}"
            if cand_e
            else ""
        )
        + ". "
        + (
            f"Of those candidates the select stage walked {len(low)}: select-battery success "
            f"median {100 * np.median([b for _, b in low]):.0f} %. "
            if low
            else "The select stage's budget walked none of those candidates (it walks the "
            "physics search's best and its safe start first). "
        )
        + "The network's time-varying gait parameters are what lowers E below the "
        "constant gaits', and the points that hold the battery are the constant gaits near "
        "the network's mean with the foot lift H at mid-range, at about the constant gait's "
        "E: no point walked is both below 0.8 x the constant gait's E and as robust as the "
        "best baseline, so the E target and the battery target are not met together here."
    ]
    b0 = bat[best_name]["summary"]["by_disturbance"]

    def med_rate(g):
        return float(
            np.median([bat[k]["summary"]["by_disturbance"][g]["success_rate"] for k in names])
        )

    worst = sorted(b0, key=lambda g: med_rate(g) - b0[g]["success_rate"])[:3]
    out += [
        f"- **The battery target** (best baseline {best_name} "
        f"{100 * _rate(payload, best_name):.0f} % + 15 points): the runs reach "
        f"{100 * min(succ):.0f}-{100 * max(succ):.0f} %. The classes where the runs' median "
        f"is furthest below the {best_name}': "
        + "; ".join(
            f"{g} {100 * med_rate(g):.0f} % against {100 * b0[g]['success_rate']:.0f} %"
            for g in worst
        )
        + ". Pushes are 80 of the 103 episodes, and an open-loop gait cannot react to them. "
        "How far any constant gait of the box gets on this battery (the family the network's "
        "outputs span, open loop): docs/FEEDBACK.md, \"The grid's best on the standard "
        'battery", by push size.' + _tipping_ceiling(_rate(payload, best_name) + 0.15)
    ]
    rot = [np.mean([m["foot_rotated"] for m in bat[k]["episodes"]]) for k in names]
    fell = [bat[k]["summary"]["fall_rate"] for k in names]
    out += [
        f"- **How the runs fail**: the support foot rotates in {100 * np.median(rot):.0f} % "
        f"of the episodes (median over runs), the robot falls in {100 * np.median(fell):.0f} %."
    ]
    gap = np.array([r["walk"]["margin_gap_cm"] for r in runs], float)
    out += [
        f"- **Margin gap**: {np.nanmin(gap):.2f}-{np.nanmax(gap):.2f} cm (walk card: the "
        "model ZMP's worst margin in the support foot against the reference's own); the "
        "margin term (`--margin-weight`) is off by default and the physics search does not "
        "see the model's margin."
    ]
    cl = payload.get("closed")
    if cl is not None:
        op = bat[f"run {cl['run']}"]["push_success_rate"]
        out += [
            f"- **Closed loop**: run {cl['run']}'s network has feedback weights of largest "
            f"magnitude {cl['feedback_max_abs']:g}: design holds them at 0 (trained, they made the "
            "model's loop unstable: the robust-plants entry of log/DESIGN.md), so the measured CoP "
            "reaches the network with weight 0 and the closed loop walks what the open "
            f"loop walks; pushes: closed {100 * cl['push_success_rate']:.1f} %, open "
            f"{100 * op:.1f} %. A +10-point gain needs feedback that is trained and stable; "
            "that is not reached. Untrained feedback laws do not reach it either: "
            "docs/FEEDBACK.md (`benchmarks/feedback_gains.py`) walks constant gaits with a "
            "linear law from the measured CoP's deviation to each gait parameter, closed loop, "
            "one entry at a time and all eight searched at once on the robot, and gives the "
            "largest gains over the open loop and over the gait without feedback it measured, "
            "and how far one cm of each gait parameter moves the centre of mass at each phase "
            "of the step (the feedback's lever)." + _oracle_reading()
        ]
    return out


def _and(words: list[str]) -> str:
    """ "a", "a and b", "a, b and c"."""
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]


def _oracle_reading() -> str:
    """The closed-loop bullet's sentence from docs/FEEDBACK.md's oracle section (or "")."""
    orc = _feedback_section("oracle")
    if not orc:
        return ""
    rows = orc["rows"]
    sizes = sorted({r["size"] for r in rows})
    held = sum(1 for r in rows if r["held"])
    return (
        " A schedule of the gait parameters searched on the robot for each push, knowing it "
        "in advance (which can do whatever a feedback law's outputs do in that walk), holds "
        f"{held} of {len(rows)} pushes of {_and([f'{v:g}' for v in sizes])}"
        + ' cm/s that the base gait does not (docs/FEEDBACK.md, "The reaction\'s ceiling").'
        + _ceiling_reading(orc)
    )


def _ceiling_reading(orc: dict) -> str:
    """The closed-loop bullet's sentence from docs/FEEDBACK.md's ceiling section (or "")."""
    ceil = _feedback_section("ceiling")
    if not ceil:
        return ""
    from feedback_gains import ceiling_summary  # beside this script

    sm = ceiling_summary(ceil, orc)
    n, held = sm["cells"], len(sm["held"])
    need = math.ceil(0.10 * n)
    return (
        f" Over all {len(sm['failed'])} of the standard battery's {n} push cells that this "
        "base gait fails without a reaction, the schedules found hold "
        f"{held}: {100 * held / n:.1f} points of the pushes, "
        + ("below" if held < need else "at least")
        + f" the {need} pushes (+10 points) that the target asks of a feedback law over its "
        'open loop (docs/FEEDBACK.md, "The ceiling over the battery\'s pushes")'
        + (
            ": the robot's physics does not rule the closed-loop target out; a law that finds "
            "such a reaction from the measured CoP, without knowing the push, is what is missing."
            if held >= need
            else "."
        )
        + _transfer_reading()
    )


def _transfer_reading() -> str:
    """The closed-loop bullet's sentence from docs/FEEDBACK.md's transfer section (or "")."""
    tr = _feedback_section("transfer")
    if not tr:
        return ""
    from feedback_gains import gained  # beside this script

    rows = tr["rows"]
    serve = sum(1 for r in rows if gained(r))
    calm = sum(1 for r in rows if not r["nominal"]["success"])
    return (
        f" Played on the pushes of the same size and phase in the other directions, {serve} of "
        f"those {len(rows)} schedules {'holds' if serve == 1 else 'hold'} one that the base "
        f"gait fails, and {calm} {'fails' if calm == 1 else 'fail'} the walk without a push "
        '(docs/FEEDBACK.md, "Does a reaction found for one push serve others?"): the law must '
        "tell from the measured CoP that a push came and which way." + _reflex_reading()
    )


def _reflex_reading() -> str:
    """The closed-loop bullet's sentence from docs/REFLEX.md's data (or "")."""
    path = os.path.join(os.path.dirname(__file__), "..", "docs", "data", "reflex_laws.json")
    if not os.path.exists(path):
        return ""
    from reflex_laws import reading  # beside this script

    with open(path) as fh:
        text = reading(json.load(fh))
    return f" Laws that keep such a state (docs/REFLEX.md): {text}"


#: Where the dated hand measurements went (docs/log/DESIGN.md, not regenerated).
PROBES = (
    "**Why the physics search starts where it does**: probes by hand before the run "
    "(throwaway scripts on an earlier search battery) found that the foot lift H decides the "
    "constant gaits' battery, and that the networks' time variation fails it; they are dated "
    "entries of [log/DESIGN.md](log/DESIGN.md#probes-before-the-physics-search-2026-12-23), "
    "not regenerated by this script."
)
EARLIER = (
    "The kinematic search's frontier before the physics stages (2026-12-15, the paper's model "
    "without double support), `design --robust-plants 8` against the feedback-free design "
    "(2026-12-23) and the physics search without its paper-E term (2026-12-24) were measured "
    "by hand or by earlier versions of this script: "
    "[log/DESIGN.md](log/DESIGN.md), each entry with its date, host and commands; not "
    "regenerated."
)


if __name__ == "__main__":
    main()
