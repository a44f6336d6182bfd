"""The preview-control baseline's numbers (Kajita 2003, bipedjax.study.preview): its walk card.

Prints and writes: the cart-table ZMP against the reference (RMS over the steady steps and
over the whole walk from standing), the ZMP of eq. 5 of the robot's motion against the
reference (RMS, margin in the foot), the periodic step's boundary jump, the joint speeds, and
the MuJoCo playback of 6 and 20 steps (fell? distance / nominal), for the default preview
gait (one pass of Kajita's dynamics filter), the cart-table CoM alone (no filter), and, for
context, the open-loop constant gait of docs/DESIGN.md's best constant gait. Writes the raw
numbers to ``results/bench/preview_card.json`` (``--out``, git-ignored) and to
``docs/data/preview_card.json`` (``--json``, committed: everything the page shows, with the
run's date, commit, machine and load average), and ``docs/PREVIEW.md`` (:func:`page`) from
them. ``--render-only`` writes the page again from ``--json`` alone (no measurement). About 1
minute on 2 cores.

    python benchmarks/preview_card.py [--doc docs/PREVIEW.md] [--out results/bench]
        [--json docs/data/preview_card.json] [--render-only]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))


from _common import ROOT, command_line, meta, tree_label, tree_state, write_json  # noqa: E402
from bipedjax import Config, sim  # noqa: E402
from bipedjax.study import preview as pv  # noqa: E402
from bipedjax.study import walk  # noqa: E402

#: The best constant gait of docs/DESIGN.md (no network), for context.
CONSTANT_P = (9.577, 0.474, 2.0, 5.0)


def _playback(traj, config, steps):
    s = sim.playback(traj, config, steps=steps).summary()
    nominal = s["distance_nominal"]
    return {
        "steps": steps,
        "fell": s["fell"],
        "fall_time_s": s["fall_time"],
        "steps_completed": s["steps_completed"],
        "distance_cm": s["distance"],
        "distance_ratio": s["distance"] / nominal if nominal else None,
        "cop_rmse_single_support_cm": s["cop_rmse_zmp_single_support_mean"],
    }


def _row(name, traj, config, extra=None):
    card = walk.trajectory_card(traj, config, simulate=False)
    card.pop("samples")
    row = {"gait": name, "card": card, **(extra or {})}
    for steps in (6, 20):
        row[f"sim{steps}"] = _playback(traj, config, steps)
    return row


def measure(config: Config) -> dict:
    t0 = time.perf_counter()
    rows, summaries = [], {}
    for name, passes in (
        ("preview control (dynamics filter, default)", 1),
        ("preview control, cart-table CoM only", 0),
    ):
        res = pv.preview_control(config, filter_passes=passes)
        s = pv.preview_summary(res, config)
        summaries[name] = s
        rows.append(_row(name, res.trajectory, config, {"preview": s}))
    rows.append(
        _row(
            f"constant gait p = {list(CONSTANT_P)} (open loop)",
            sim.open_loop_rollout(CONSTANT_P, config),
            config,
        )
    )
    return {"rows": rows, "wall_s": time.perf_counter() - t0}


def _f(v, fmt="{:.3f}"):
    return "—" if v is None else fmt.format(v)


def page(payload: dict, source: str) -> str:
    """docs/PREVIEW.md from a payload (as ``docs/data/preview_card.json`` holds it), citing
    ``source`` for its raw numbers."""
    info = payload["meta"]
    pre = payload["rows"][0]["preview"]
    tree = tree_label(info)
    lines = [
        "# Preview control of the ZMP: the baseline (Kajita et al., ICRA 2003)",
        "",
        f"Written by `benchmarks/preview_card.py` (`{info['command']}`, run on "
        f"{info['date']} UTC at {tree}; raw numbers in `{source}`, from which `--render-only` "
        "writes this page again); do not edit by hand.",
        "",
        "The method a roboticist would pick instead of the NARX-MLP: the cart-table (linear "
        "inverted pendulum) model p = c - (z_c/g) c'' of each horizontal axis, sampled at "
        "dt = Tc/(N-1) with the jerk as input, and the preview servo of Katayama et al. "
        "(1985) that Kajita 2003 uses: the augmented system of the ZMP error and the state "
        "increments, its discrete algebraic Riccati equation "
        "(`scipy.linalg.solve_discrete_are`), the gains G_i, G_x and the preview gains "
        "G_d(j) over a 1.6 s horizon, Q_e = 1, R = 1e-6 (their ratio is the same in cm as in "
        "m). It runs on the project's own reference ZMP (paper eq. 1-2, MODEL.md §6, "
        "`bipedjax.model.reference`) for a walk of 10 steps in the world frame (footholds "
        "S/2 apart, y alternating 0 and -w), from 1 s of standing; step 5, in its support "
        "sole's frame (mirrored on odd steps), is the periodic step the playback repeats. "
        "Kajita's dynamics filter (a second preview stage driven by p_ref minus the ZMP of "
        "the multibody model, its CoM added) runs once by default (`filter_passes`).",
        "",
        "To the robot: z_c is the 7-point CoM height of the nominal pose (MODEL.md §1, hips "
        f"at d1 + d2 + d3 - h above the ankles): {pre['z_c_cm']:.3f} cm at h = "
        f"{pre['S_H_h_cm'][2]:g} cm (the middle of Config's h bounds; S = {pre['S_H_h_cm'][0]:g} "
        f"cm = the reference's, H = h_ref = {pre['S_H_h_cm'][1]:g} cm). Per sample, the swing "
        "ankle is the gait's of eq. 3 (`bipedjax.model.kinematics.gait_positions`), the "
        "hips level at that height, and (hx, hy) solve 7-point CoM = preview CoM by Newton "
        "(`preview.hips_for_com`, the knees of `knee_offset`); the joint angles are eq. 4's "
        "(`leg_angles`). The trajectory's ZMP is eq. 5 of that motion with central "
        "differences (the step's own formulas one sample beyond each end); its `params` "
        "column n holds the support hip's y (the n sin(pi t/Tc) of eq. 3).",
        "",
        "Use: `bipedjax evaluate preview --out DIR` (walk card, figures, joint CSV), "
        "`bipedjax simulate preview` (MuJoCo), `bipedjax.study.preview.preview_trajectory("
        "config)` (a `bipedjax.sim.Trajectory`), `walk.trajectory_card(traj, config)`.",
        "",
        f"Machine: {info.get('cpu_model', '?')}, {info.get('cpus', '?')} cores, "
        "load average at the "
        f"end {info['loadavg_end'][0]:.2f}; jax {info.get('jax', '?')}, scipy "
        f"{info.get('scipy', '?')}; the whole script took {payload['wall_s']:.0f} s.",
        "",
        "## The preview servo",
        "",
        "| gait | cart-table ZMP RMSE, steady steps (cm) | over the walk from standing (cm) "
        "| multibody ZMP RMSE (cm) | periodic jump of the points (cm) |",
        "|---|---|---|---|---|",
    ]
    for r in payload["rows"]:
        s = r.get("preview")
        if s:
            lines.append(
                f"| {r['gait']} | {s['cart_rmse_cm']:.4f} | {s['cart_rmse_walk_cm']:.4f} "
                f"| {s['multibody_rmse_cm']:.4f} | {s['periodic_jump_points_cm']:.1e} |"
            )
    lines += [
        "",
        "Target: the cart-table ZMP tracks the reference to <= 0.3 cm RMS "
        f"({'met' if pre['cart_rmse_cm'] <= 0.3 else 'NOT met'}).",
        "",
        "## Walk cards and the MuJoCo playback",
        "",
        "| gait | E (cm^2) | ZMP RMSE (cm) | min margin (cm) | margin gap (cm) | "
        "max joint speed (deg/s) | max joint accel (deg/s^2) | boundary jump (deg) | "
        "6 steps: fell, distance / nominal, CoP RMSE (cm) | 20 steps: the same |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in payload["rows"]:
        c = r["card"]

        def sim_cell(s):
            return (
                f"{'fell' if s['fell'] else 'no'}, {_f(s['distance_ratio'], '{:.2f}')}, "
                f"{_f(s['cop_rmse_single_support_cm'], '{:.2f}')}"
            )

        lines.append(
            f"| {r['gait']} | {_f(c['E'], '{:.1f}')} | {_f(c['zmp_rmse_cm'])} "
            f"| {_f(c['min_margin_cm'], '{:.2f}')} | {_f(c['margin_gap_cm'], '{:.2f}')} "
            f"| {_f(c['max_joint_speed_deg_s'], '{:.0f}')} "
            f"| {_f(c['max_joint_accel_deg_s2'], '{:.0f}')} "
            f"| {_f(c['boundary_jump_deg'], '{:.3f}')} | {sim_cell(r['sim6'])} "
            f"| {sim_cell(r['sim20'])} |"
        )
    lines += [
        "",
        "Margins: the ZMP's signed distance to the support foot's edge (negative: "
        "outside; the reference itself leaves the foot at the step's ends, MODEL.md §7b). "
        "Joint speeds by finite differences over dt of two mirrored steps. Distance: "
        "the trunk's x travel in MuJoCo over the model's on the nominal footholds. CoP "
        "RMSE: MuJoCo's centre of pressure against the trajectory's ZMP, single support "
        "only, mean over the steps. The "
        "constant gait is the open-loop gait of eq. 3 at docs/DESIGN.md's best constant "
        "p, its ZMP eq. 5 exact.",
        "",
    ]
    return "\n".join(lines)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--doc", default="docs/PREVIEW.md")
    ap.add_argument("--out", default="results/bench")
    ap.add_argument(
        "--json",
        default="docs/data/preview_card.json",
        help="the raw summary the page cites, committed beside it",
    )
    ap.add_argument(
        "--render-only", action="store_true", help="only write --doc from --json (no runs)"
    )
    args = ap.parse_args(argv)
    source = os.path.relpath(os.path.abspath(args.json), ROOT)
    if args.render_only:
        with open(args.json) as fh:
            _write_page(page(json.load(fh), source), args.doc)
        return
    config = Config()
    payload = measure(config)
    payload["meta"] = meta(
        date=datetime.datetime.now(datetime.timezone.utc).date().isoformat(),
        command=command_line("preview_card.py", argv),
        **tree_state("bipedjax"),
        config=config.to_dict(),
    )
    for r in payload["rows"]:
        c, s6, s20 = r["card"], r["sim6"], r["sim20"]
        pre = r.get("preview") or {}
        print(
            f"{r['gait']}: cart RMSE {_f(pre.get('cart_rmse_cm'), '{:.4f}')} cm, ZMP RMSE "
            f"{c['zmp_rmse_cm']:.4f} cm, min margin {c['min_margin_cm']:.2f} cm, max joint "
            f"speed {c['max_joint_speed_deg_s']:.0f} deg/s; 6 steps fell={s6['fell']} "
            f"ratio {_f(s6['distance_ratio'], '{:.2f}')}; 20 steps fell={s20['fell']} ratio "
            f"{_f(s20['distance_ratio'], '{:.2f}')}"
        )
    write_json(os.path.join(args.out, "preview_card.json"), payload)
    write_json(args.json, payload)
    with open(args.json) as fh:  # the page from the committed file's numbers, as --render-only
        _write_page(page(json.load(fh), source), args.doc)


def _write_page(text: str, doc: str) -> None:
    with open(doc, "w") as fh:
        fh.write(text)
    print(f"wrote {doc}")


if __name__ == "__main__":
    main()
