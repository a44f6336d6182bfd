"""The targets of ``bipedjax design`` (default robot, "fd", 10 runs, 300 s) and what it reached.

Runs :func:`bipedjax.study.design.design` (the same call as ``bipedjax design``), then checks
every target of the "Gaits that walk" issue against each run's walk card:

* every run's paper E below the best constant gait's, the median at most 0.8 x it;
* every run's largest joint speed at most 350 deg/s;
* the swing foot lifts: RMS of H - h_ref at most 0.5 cm in every run;
* the ZMP's margin never more than 0.5 cm worse than the reference's own, in >= 9 of 10 runs;
* MuJoCo: >= 9 of 10 best gaits walk 6 steps without falling, covering >= 70 % of nominal.

Writes ``docs/DESIGN.md`` (the table and the verdicts) and the raw numbers as JSON.

    python benchmarks/design_targets.py [--runs 10] [--budget-s 300] [--out results/bench/design]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import time

from bipedjax.xla_setup import configure_cpu


#: The robust-plants comparison (hand-run, labelled with its date and commands).
ROBUST = """## Robust plants: `design --robust-plants 8` against the feedback-free design (measured 2026-12-23)

Hand-run, not by this script: 2-core Intel Xeon VM shared with other jobs, jax 0.10.2, the
default robot with `double_support = 0.4` (`results/ds04.toml`, that one line), "fd",
seed 0:
`bipedjax design --config results/ds04.toml --runs 2 --budget-s 60 --no-sim [--robust-plants 8]`,
then `bipedjax robustness RESULTS --no-baselines --battery quick|push --threads 1` on each
design's best run (MuJoCo plays the gait open loop). "Held-out" is
`robust_fitness(w, objective config, sample_plants(123, 32))`.

| | plain (feedback at 0) | `--robust-plants 8` |
|---|---|---|
| Adam steps in 60 s (all phases) | 3450 | 1200 |
| paper E of run 1 / run 2, cm² | 351.7 / 353.9 | 114,722 / 7,683,010 |
| E + P of run 1 / run 2, cm² | 351.7 / 353.9 | 365,798 / 11,338,041 |
| feedback weights (V rows 0-1), max abs / rms, run 1 | 0 / 0 | 0.048 / 0.035 |
| mean E + P over 32 held-out plants, run 1 | 340.3 | 7.5e8 |
| max joint speed / lift RMS, run 1 | 296 deg/s / 0.425 cm | 1330 deg/s / 0.161 cm |
| battery `quick` (8 episodes): success (fell) | 12 % (12 %) | 62 % (0 %) |
| battery `push` (80 episodes): success (fell) | 0 % (41 %) | 41 % (28 %) |
| push envelope fwd / back / left / right, cm/s | 10 / 20 / - / 10 | 20 / 30 / 10 / 20 |

What this says, and what it does not:

- In "fd" the trained feedback makes the model's loop unstable: a feedback weight of a few
  hundredths is enough to make the model's E explode (chatter at 1330 deg/s, far above the
  servo's 350), on the nominal plant and the perturbed ones. Adam at design's rates (0.03)
  moves the feedback weights that far in its first steps, and the mean over plants does not
  stop it. The robust run's best gait is the network phase's (`from_phase` "network"). So
  the robust objective as built does **not** give gaits that hold in the model, by its own
  measure.
- The MuJoCo battery plays the gait open loop, so it never sees the feedback act; the robust
  gait's better battery scores come from its different trajectory (lower lift, 1200 Adam
  steps), not from correcting anything. The plain gait failed the battery's nominal episode
  as well (distance below 90 % of the commanded). Two runs, one battery seed: no claim.
- Not tried for lack of time: "ad" (stable loop), a smaller rate or a norm penalty on the
  feedback weights, a risk measure other than the mean; and the trajectory and distil
  phases read a network with its feedback input at 0 (`trajectory.network_params`), which
  no longer matches the loop once feedback weights are trained.
"""

#: What was tried, and why two targets look out of reach together. Not written by this
#: script: measured on 2026-12-15 with throwaway probe scripts (one or two cores of the 2-core
#: Intel Xeon VM; each probe a fixed number of steps, so the load does not change its
#: numbers), so labelled.
FRONTIER = """## The frontier (measured 2026-12-15 with throwaway probe scripts, not in this repository)

- **The median E target, and what met it.** With the network phase alone (the earlier
  code; the variants table) 9 of 10 runs ended in one local minimum (E 350.5-352.6, nearly
  the same gait-parameter trajectories: S from its upper bound down to about 7 cm within
  a tenth of the step, h at its lower bound and n at its upper bound throughout), run 8 in
  another (311.4). Probes on 96 fresh starts of that method (8,000 Adam steps each) all
  ended at 352-356, also with the speed limit ramped from 900 down to 300 deg/s (best
  352.0) or the lift weight ramped up from 1 (353.3); a floor of 0.05 under the output
  sigmoid's derivative made it worse (373.4); earlier probes (h or n started mid-range,
  other learning rates, feedback weights freed, SHADE around the best) moved nothing. The
  gait itself was not stuck: the same networks' trajectories, optimised directly through the
  same closed loop and E + P, fell to 180-200 with every sample free (within the servo
  limit, but nothing a network of the reference ZMP can produce) and to 290-336 (median
  327) as 40-coefficient cubic B-splines. Distilling those splines back into the networks
  and tuning with a decaying proximal term took 21 of the 96 below 337, and the best of
  each group of 8 starts below 337 in 10 of 12 groups; that is what design now runs
  (`bipedjax.study.trajectory`, docs/CLI.md "design"), and this page's table is its run.
- **Why the margin target and the E targets clash.** The best constant gait already misses
  the margin target (gap 1.16 cm) and the lift target (0.58 cm): its worst sample is near
  t = 0.76 s, where the ZMP lags the reference's move toward the next foot; the model has
  no double support (MODEL.md §7b). With the margin term on (`--margin-weight 1000`,
  margin_tol 0.4; its row in the variants table, same code as this page) the margin target
  is met and the gaits walk, but the median E falls back to about the constant gait's (the
  row's median E and runs below the constant gait; a run of the same variant before the
  proximal term took the loop's own gait parameters gave 422.5). Earlier probes, with the network
  phase alone, gave the same picture (margin met, median E 440-448); a direct search of
  smooth trajectories with the margin constraint (gap <= 0.5 cm) found E 389 at best. No
  setting tried meets the median E and the margin targets together.
- **MuJoCo.** The earlier code's gaits walked 0.70-0.83 of nominal in one run of this
  script and 7 of 10 at >= 70 % (misses at 67-69 %) in another, on the 70 % line; this
  page's gaits walk as its walk-card table says (an earlier run of this method 0.80-0.89).
  Every solution sits at the speed cap at the step boundary,
  where playback jumps from one step into the mirrored next; a separate, tighter cap there
  is not tried.
- **Before the redesign** (evolutionary search on the paper's E, "fd"): the lowest-E gaits
  chattered at about 7,500 deg/s and walked 1-3 cm of about 35 cm in MuJoCo (docs/RESULTS.md)."""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--budget-s", type=float, default=300.0)
    ap.add_argument("--starts", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--init-scale", type=float, default=1.0)
    ap.add_argument("--margin-weight", type=float, default=None,
                    help="override DESIGN_TERMS['margin_weight'] (cm^2 per cm^2)")
    ap.add_argument("--speed-limit", type=float, default=None,
                    help="override design_terms()['speed_limit'] (deg/s)")
    ap.add_argument("--phases", type=float, nargs=4, default=None, metavar="END",
                    help="where design's four phases end, fractions of the budget "
                         "(default design.PHASES; 1 1 1 1: the network phase alone)")
    ap.add_argument("--out", default="results/bench/design")
    ap.add_argument("--doc", default="docs/DESIGN.md")
    ap.add_argument("--from-json", default=None, help="render the doc from a saved run's JSON")
    ap.add_argument("--variants", nargs="*", default=[],
                    help="JSON files of other runs of this script, summarised in one table")
    args = ap.parse_args(argv)
    configure_cpu()

    import bipedjax as bj
    from bipedjax.study.analysis import best_constant_gait
    from bipedjax.study.design import PHASES, design, design_terms
    from _common import meta, write_json

    terms = {k: v for k, v in (("margin_weight", args.margin_weight),
                               ("speed_limit", args.speed_limit)) if v is not None}
    if args.from_json:
        with open(args.from_json) as fh:
            payload = json.load(fh)
    else:
        c = bj.Config()
        const = best_constant_gait(c)
        t0 = time.perf_counter()
        res = design(c, runs=args.runs, budget_s=args.budget_s, seed=args.seed, starts=args.starts,
                     init_scale=args.init_scale, phases=args.phases, out_dir=args.out, simulate=True,
                     log=lambda s: print(s, file=sys.stderr), **terms)
        payload = {"meta": meta(runs=args.runs, budget_s=args.budget_s, starts=args.starts,
                                seed=args.seed, init_scale=args.init_scale,
                                phases=args.phases or [end for _, end in PHASES],
                                date=datetime.date.today().isoformat()),
                   "constant_gait": {"E": const.energy, "p": list(map(float, const.p))},
                   "design_terms": design_terms(c, **terms), "wall_s": time.perf_counter() - t0,
                   "steps_done": res["steps_done"], "runs": res["runs"]}
        payload["targets"] = [{"target": t, "measured": m, "met": ok} for t, m, ok in _targets(payload)]
        write_json(os.path.join(args.out, "design_targets.json"), payload)
    variants = []
    for path in args.variants:
        with open(path) as fh:
            variants.append(json.load(fh))
    with open(args.doc, "w") as fh:
        src = args.from_json or os.path.join(args.out, "design_targets.json")
        root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        fh.write(render(payload, variants, os.path.relpath(os.path.abspath(src), root)))
    print(f"wrote {args.doc}")
    print(json.dumps(payload["targets"], indent=1))


def _targets(payload):
    """(target, measured, met) of every target, from a payload's walk cards."""
    import numpy as np

    e_const = payload["constant_gait"]["E"]
    runs = payload["runs"]
    cards = [r["walk"] for r in runs]
    e = np.array([r["best_fitness"] for r in runs])
    v = np.array([k["max_joint_speed_deg_s"] for k in cards])
    lift = np.array([k["lift_rmse_cm"] for k in cards])
    gap = np.array([k["margin_gap_cm"] for k in cards])
    from bipedjax.study.walk import sim_result

    sims = [sim_result(k) for k in cards]
    walked = [s is not None and not s["fell"] and (s["distance_ratio"] or 0) >= 0.7 for s in sims]
    stayed = [s is not None and not s["fell"] for s in sims]
    n = len(e)
    return [
        ("every run's paper E below the best constant gait's", f"{int(np.sum(e < e_const))} of {n} below {e_const:.1f}", bool(np.all(e < e_const))),
        ("median E <= 0.8 x the constant gait's", f"median {np.median(e):.1f} = {np.median(e) / e_const:.3f} x (target {0.8 * e_const:.1f})", bool(np.median(e) <= 0.8 * e_const)),
        ("every run's max joint speed <= 350 deg/s", f"max {v.max():.0f} deg/s", bool(np.all(v <= 350.0))),
        ("every run's lift RMS <= 0.5 cm", f"max {lift.max():.3f} cm", bool(np.all(lift <= 0.5))),
        ("margin gap <= 0.5 cm in >= 9 of 10 runs", f"{int(np.sum(gap <= 0.5))} of {n} (gaps {gap.min():.2f}-{gap.max():.2f} cm)", bool(np.sum(gap <= 0.5) >= 0.9 * n)),
        ("MuJoCo: >= 9 of 10 walk 6 steps, >= 70 % of nominal", f"{sum(walked)} of {n} (stay up: {sum(stayed)})", sum(walked) >= 0.9 * n),
    ]


def _flags(payload) -> str:
    import bipedjax as bj
    from bipedjax.study.design import PHASES, design_terms

    defaults = design_terms(bj.Config())
    m = payload["meta"]
    out = f"--runs {m['runs']} --budget-s {m['budget_s']:g}"
    if m.get("starts", 8) != 8:
        out += f" --starts {m['starts']}"
    if m.get("init_scale", 1.0) != 1.0:
        out += f" --init-scale {m['init_scale']:g}"
    for k, v in payload["design_terms"].items():
        if v != defaults.get(k):
            out += f" --{k.replace('_', '-')} {v:g}"
    if "phases" not in m:
        return out + " [earlier code: the network phase alone]"
    if list(m["phases"]) != [end for _, end in PHASES]:
        out += " --phases " + " ".join(f"{e:g}" for e in m["phases"])
    return out


def render(payload, variants, source: str) -> str:
    """docs/DESIGN.md from a payload of this script (and variants' payloads)."""
    import numpy as np

    info, runs = payload["meta"], payload["runs"]
    cards = [r["walk"] for r in runs]
    from bipedjax.study.walk import sim_result

    sims = [sim_result(k) for k in cards]
    const = payload["constant_gait"]
    lines = [
        "# `bipedjax design`: the targets and what it reached",
        "",
        f"Written by `benchmarks/design_targets.py` (`python benchmarks/design_targets.py "
        f"{_flags(payload)}`, run on {info.get('date', '?')}; raw numbers in `{source}`); "
        "do not edit by hand.",
        "",
        f"Machine: {info.get('cpu_model') or '?'}, {info.get('cpus', '?')} cores, load average at "
        f"the end {info['loadavg_end'][0]:.2f}; jax {info.get('jax', '?')}. Default robot, \"fd\", "
        f"{len(runs)} runs x {info['starts']} starts, budget {info['budget_s']:g} s for the whole "
        f"search ({payload['steps_done']} Adam steps done; the search plus the walk cards and "
        f"MuJoCo checks took {payload['wall_s']:.0f} s). Objective E + P with "
        + ", ".join(f"{k} = {v:g}" for k, v in payload["design_terms"].items())
        + " (`bipedjax.model.terms`); E below is always the paper's. Best constant gait "
        f"(no network): E = {const['E']:.1f} cm² at p = {np.round(const['p'], 3).tolist()}.",
        "",
        "| target | measured | met |",
        "|---|---|---|",
    ] + [f"| {t['target']} | {t['measured']} | {'yes' if t['met'] else '**no**'} |"
         for t in payload["targets"]] + [
        "",
        "## Walk card of every run's best gait",
        "",
        "| run | E (cm²) | E + P | max joint speed (deg/s) | lift RMSE (cm) | margin gap (cm) | ZMP RMSE (cm) | MuJoCo: fell | distance / nominal |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r, k, s in zip(runs, cards, sims):
        lines.append(
            f"| {r['run']} | {r['best_fitness']:.1f} | {r['objective']:.1f} | {k['max_joint_speed_deg_s']:.0f} | "
            f"{k['lift_rmse_cm']:.3f} | {k['margin_gap_cm']:.2f} | {k['zmp_rmse_cm']:.2f} | "
            + ("—" if s is None else ("yes" if s["fell"] else "no")) + " | "
            + ("—" if s is None or s["distance_ratio"] is None else f"{s['distance_ratio']:.2f}") + " |")
    if variants:
        lines += ["", "## Variants of the method (the same script with other flags)", "",
                  "| flags | Adam steps | load at end | median E | runs below the constant gait | max joint speed | margin gap <= 0.5 cm | walk >= 70 % |",
                  "|---|---|---|---|---|---|---|---|"]
        for v in [payload] + variants:
            t = [x["measured"] for x in v["targets"]]  # in _targets' order
            e = np.median([r["best_fitness"] for r in v["runs"]])
            lines.append(f"| `{_flags(v)}` | {v['steps_done']} | {v['meta']['loadavg_end'][0]:.1f} | "
                         f"{e:.1f} | {t[0].split(' below')[0]} | {t[2].removeprefix('max ')} | "
                         f"{t[4].split(' (')[0]} | {t[5].split(' (')[0]} |")
    lines += ["", "The method is in `bipedjax/study/design.py`'s docstring.", "", FRONTIER, "",
              ROBUST]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
