"""``robustness``: does a gait walk when the world is not the model's? A MuJoCo battery.

Runs a :class:`~bipedjax.sim.battery.Battery` of disturbed walks (pushes, model mismatch,
the long nominal walk) on a gait and on the baselines of :data:`BASELINES` (the same
battery, robot and physics), through :func:`bipedjax.sim.batch.run_episodes`; checkpoints
the finished episodes (a killed battery resumes with identical episodes, its settings
checked like a training's, :func:`bipedjax.runner.fingerprint.first_difference`) and writes
``robustness.json`` (every episode, the battery, versions), ``robustness.md`` (the tables),
``robustness.png`` (the push envelope per direction and the success by disturbance) and the
gait's walk card with the summary (docs/ROBUSTNESS.md).
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import time
from typing import Any, Callable, Mapping

import numpy as np

from bipedjax.errors import ParamError
from bipedjax.model import Config, rollout
from bipedjax.runner import files
from bipedjax.runner.fingerprint import refuse_other_settings, versions
from bipedjax.runner.job import check as job_check
from bipedjax.runner.job import job
from bipedjax.runner.machine import machine_info
from bipedjax.sim import batch
from bipedjax.sim.battery import DIRECTIONS, Battery, Episode
from bipedjax.sim.closed_loop import COP_DELAY, COP_TAU, has_feedback, run_closed_loop
from bipedjax.sim.closed_loop import MODES as _MODES
from bipedjax.sim.mjcf import SimConfig
from bipedjax.study import preview

__all__ = [
    "BASELINES",
    "RESULTS_FORMAT",
    "STATE_FILES",
    "constant_trajectory",
    "envelope",
    "robustness",
    "robustness_figure",
    "robustness_markdown",
    "summarize",
    "trajectory_hash",
    "zero_trajectory",
]

RESULTS_FORMAT = "bipedjax.robustness/1"
CHECKPOINT = "robustness.checkpoint.json"
#: The battery's state in its folder (:func:`bipedjax.runner.job.job`).
STATE_FILES = ("robustness.json", CHECKPOINT)


def zero_trajectory(config: Config):
    """The step of the zero weights (the constant mid-bound gait), :func:`bipedjax.rollout`."""
    return rollout(np.zeros(config.dim, np.float32), config)


@functools.lru_cache(maxsize=4)
def _constant(config_json: str):
    from bipedjax.study.analysis import best_constant_gait

    return best_constant_gait(Config.from_dict(json.loads(config_json)))


def constant_weights(config: Config) -> np.ndarray:
    """(D,) weights of the best constant gait (:func:`bipedjax.study.analysis.best_constant_gait`,
    cached per config)."""
    return np.asarray(_constant(json.dumps(config.to_dict(), sort_keys=True)).weights, np.float32)


def constant_trajectory(config: Config):
    """The step of the best constant gait (no network feedback), :func:`bipedjax.rollout`."""
    return rollout(constant_weights(config), config)


#: The baselines of every robustness table: name -> function(config) -> one step (a
#: :class:`bipedjax.sim.Trajectory` or :class:`bipedjax.Rollout`). Add one with one line.
BASELINES: dict[str, Callable[[Config], Any]] = {
    "zero weights": zero_trajectory,
    "best constant gait": constant_trajectory,
    "preview control": preview.preview_trajectory,
}


def _sim_code_hash() -> str:
    root = os.path.dirname(os.path.abspath(batch.__file__))
    h = hashlib.sha256()
    for name in sorted(os.listdir(root)):
        if name.endswith(".py"):
            with open(os.path.join(root, name), "rb") as fh:
                h.update(name.encode() + b"\0" + fh.read() + b"\0")
    return "sha256:" + h.hexdigest()[:16]


def trajectory_hash(traj) -> str:
    """A digest of one step's joint angles, points, times and parameters (what a battery walks):
    equal digests, the same walks."""
    h = hashlib.sha256()
    for a in (traj.theta, traj.points, traj.times, traj.params):
        h.update(np.ascontiguousarray(np.asarray(a, np.float64)).tobytes())
    return "sha256:" + h.hexdigest()[:16]


def envelope(episodes: list[Episode], measures: list[dict]) -> dict[str, float | None]:
    """Per push direction, the largest push survived (no fall) at every phase, with every
    smaller push of that direction survived too (cm/s); None if the smallest one falls."""
    out: dict[str, float | None] = {}
    for d in DIRECTIONS:
        rows = [
            (e.push_size, m["fell"])
            for e, m in zip(episodes, measures)
            if e.kind == "push" and e.push_direction == d
        ]
        if not rows:
            continue
        best = None
        for size in sorted({s for s, _ in rows}):
            if any(f for s, f in rows if s == size):
                break
            best = size
        out[d] = best
    return out


def summarize(episodes: list[Episode], measures: list[dict]) -> dict[str, Any]:
    """Success and fall rates, by disturbance class, the push envelope, the nominal walks."""
    groups: dict[str, dict[str, Any]] = {}
    for e, m in zip(episodes, measures):
        g = groups.setdefault(e.group, {"episodes": 0, "success": 0, "fell": 0, "rotated": 0})
        g["episodes"] += 1
        g["success"] += m["success"]
        g["fell"] += m["fell"]
        g["rotated"] += m["foot_rotated"]
    for g in groups.values():
        g["success_rate"] = g["success"] / g["episodes"]
        g["fall_rate"] = g["fell"] / g["episodes"]
    n = len(measures)
    nominal = {
        e.group: {
            k: m[k]
            for k in (
                "fell",
                "distance_ratio",
                "drift_cm",
                "final_yaw_deg",
                "foot_rotated",
                "min_clearance_cm",
                "max_slip_cm",
                "max_trunk_tilt_deg",
                "success",
            )
        }
        for e, m in zip(episodes, measures)
        if e.kind == "nominal"
    }
    return {
        "episodes": n,
        "success_rate": sum(m["success"] for m in measures) / n if n else None,
        "fall_rate": sum(m["fell"] for m in measures) / n if n else None,
        "by_disturbance": groups,
        "push_envelope_cm_s": envelope(episodes, measures),
        "nominal": nominal,
    }


def robustness(
    gait: tuple[str, Any] | None,
    config: Config = Config(),
    bat: Battery | None = None,
    *,
    sim_config: SimConfig = SimConfig(),
    baselines: bool = True,
    out_dir: str | os.PathLike | None = None,
    resume: bool | str = False,
    overwrite: bool = False,
    nthread: int | None = None,
    chunk: int = 32,
    source: Mapping | None = None,
    weights=None,
    progress: Callable[[dict], Any] | None = None,
    log: Callable[[str], Any] | None = None,
    mode: str | None = None,
) -> dict[str, Any]:
    """Run the battery on a gait and the baselines; write the outputs (module docstring).

    Args:
      gait: (name, one step's trajectory) of the gait judged, or None (only the baselines).
      config, sim_config: the robot and step; the physics.
      bat: the battery (default: the standard one, seed 0, 20 steps).
      baselines: also run every :data:`BASELINES` entry.
      out_dir: where robustness.json/.md/.png, walk.json/.md and the checkpoint go (locked);
        None: nothing written.
      resume: continue from ``out_dir``'s checkpoint (the same settings, checked): True,
        "auto", False as for :func:`bipedjax.runner.job.job` over :data:`STATE_FILES`.
      overwrite: with ``resume=False``, delete an earlier battery's :data:`STATE_FILES` first.
      nthread: rollout threads (default: the CPU count).
      chunk: episodes per batch (the checkpoint interval).
      source: a JSON-able description of where the gait came from.
      weights: (D,) the gait's weights, for its walk card (None: no card).
      progress: called after each chunk with {gait, done, episodes, elapsed_s}.
      log: one-line messages.
      mode: "open" (replay the model's angles), "closed" (the network online on the robot,
        :mod:`bipedjax.sim.closed_loop`), "both" (the closed loop as a second gait,
        ``"<name> (closed loop)"``), or None: "both" for ``weights`` with a feedback weight
        not zero, else "open". Without weights, or with zero feedback weights, the closed loop
        is the open loop: "closed" and "both" run the open loop only (said in the log).
        Baselines are open loop.

    Returns:
      The results dict (also ``out_dir/robustness.json``).

    Raises:
      ValueError: a bad chunk, a gait whose legs cannot reach, a resume of other settings.
    """
    from bipedjax.sim.battery import standard_battery

    if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise ValueError(f"chunk={chunk!r}: must be an integer >= 1")
    bat = standard_battery() if bat is None else bat
    say = log or (lambda s: None)
    # the folder's refusals before the baselines are computed
    job_check(out_dir, STATE_FILES, resume=resume, overwrite=overwrite)
    gaits: dict[str, Any] = {}
    if gait is not None:
        gaits[gait[0]] = gait[1]
    if baselines:
        for name, fn in BASELINES.items():
            if name not in gaits:
                gaits[name] = fn(config)
    if not gaits:
        raise ValueError("robustness: no gait to run (give a gait or keep the baselines)")
    if mode not in (None,) + _MODES + ("both",):
        raise ParamError("mode", mode, f"allowed {', '.join(_MODES + ('both',))}")
    feedback = gait is not None and weights is not None and has_feedback(weights, config)
    mode = ("both" if feedback else "open") if mode is None else mode
    if mode != "open" and not feedback:
        say(
            f"robustness: mode {mode}: the gait has no network feedback (no weights or zero "
            "feedback weights), its closed loop is its open loop: open loop only"
        )
        mode = "open"
    closed: dict[str, Any] = {}  # gait name -> weights, run with the network online
    if mode == "closed":
        closed[gait[0]] = weights
    elif mode == "both":
        gaits = {
            gait[0]: gaits[gait[0]],
            f"{gait[0]} (closed loop)": gaits[gait[0]],
            **{k: v for k, v in gaits.items() if k != gait[0]},
        }
        closed[f"{gait[0]} (closed loop)"] = weights
    for name, traj in gaits.items():
        if not (
            np.all(np.isfinite(np.asarray(traj.theta)))
            and np.all(np.isfinite(np.asarray(traj.points)))
        ):
            raise ValueError(
                f"gait {name!r}: its step has non-finite joint angles (the legs "
                "cannot reach it in this config)"
            )
    import mujoco

    fp = files.jsonable(
        {
            "command": "robustness",
            "config": config.to_dict(),
            "sim_config": sim_config.to_dict(),
            "battery": bat.to_dict(),
            "gaits": {k: trajectory_hash(v) for k, v in gaits.items()},
            "closed_loop": {k: {"cop_tau_s": COP_TAU, "cop_delay": COP_DELAY} for k in closed},
            "mujoco": mujoco.__version__,
            "sim_code": _sim_code_hash(),
            **versions(),
        }
    )
    with job(out_dir, STATE_FILES, resume=resume, overwrite=overwrite, log=log) as out:
        return _run(
            gaits,
            config,
            bat,
            sim_config,
            fp,
            out,
            resume,
            nthread,
            chunk,
            source,
            weights,
            gait,
            progress,
            say,
            closed,
        )


def _run(
    gaits,
    config,
    bat,
    sim_config,
    fp,
    out,
    resume,
    nthread,
    chunk,
    source,
    weights,
    gait,
    progress,
    say,
    closed,
):
    t0 = time.perf_counter()
    ck = None if out is None else os.path.join(out, CHECKPOINT)
    done: dict[str, dict[str, dict]] = {name: {} for name in gaits}
    if resume and ck is not None and os.path.exists(ck):
        saved = files.read_json(ck)
        refuse_other_settings(ck, saved.get("fingerprint"), fp, "refusing to mix them")
        for name in gaits:
            done[name] = dict(saved.get("done", {}).get(name, {}))
        say(f"robustness: resuming, {sum(map(len, done.values()))} episode(s) done")
    eps = list(bat.episodes)
    order = sorted(range(len(eps)), key=lambda i: -eps[i].steps)  # long walks first
    for name, traj in gaits.items():
        todo = [i for i in order if str(i) not in done[name]]
        say(f"robustness: {name}: {len(eps)} episode(s), {len(todo)} to run")
        for c in range(0, len(todo), chunk):
            part = todo[c : c + chunk]
            if name in closed:
                res = run_closed_loop(
                    closed[name], config, [eps[i] for i in part], sim_config, nthread=nthread
                )
            else:
                res = batch.run_episodes(
                    traj, config, [eps[i] for i in part], sim_config, nthread=nthread
                )
            done[name].update({str(i): r for i, r in zip(part, res)})
            if ck is not None:
                files.atomic_write_json(ck, {"fingerprint": fp, "done": done})
            if progress is not None:
                progress(
                    {
                        "gait": name,
                        "done": len(done[name]),
                        "episodes": len(eps),
                        "elapsed_s": time.perf_counter() - t0,
                    }
                )
    results: dict[str, Any] = {
        "format": RESULTS_FORMAT,
        "command": "robustness",
        "fingerprint": fp,
        "config": config.to_dict(),
        "sim_config": sim_config.to_dict(),
        "battery": bat.to_dict(),
        "gait": None if gait is None else gait[0],
        "source": source,
        "success_definition": "no fall, distance >= 90 % of the commanded, no support-foot "
        f"rotation (sole tilt > {batch.FOOT_ROTATION_DEG:g} deg)",
        "envelope_definition": "per direction, the largest push (cm/s) survived without a fall "
        "at every phase, all smaller pushes survived too",
        "gaits": {},
        "machine": machine_info(),
        "wall_s": time.perf_counter() - t0,
    }
    for name in gaits:
        ms = [done[name][str(i)] for i in range(len(eps))]
        results["gaits"][name] = {
            "baseline": name in BASELINES and (gait is None or name != gait[0]),
            "mode": "closed" if name in closed else "open",
            "summary": summarize(eps, ms),
            "episodes": [
                {"episode": e.to_dict(), "label": e.label, "group": e.group, **m}
                for e, m in zip(eps, ms)
            ],
        }
    results = files.jsonable(results)
    if out is not None:
        _write(out, results, config, weights, gait, say)
        if ck is not None and os.path.exists(ck):
            os.unlink(ck)
    return results


def _pct(x) -> str:
    return "—" if x is None else f"{100 * x:.0f} %"


def robustness_markdown(results: Mapping[str, Any]) -> str:
    """The tables of robustness.md: success (falls) by disturbance, the push envelope, the
    nominal walks, and the gait's failed episodes; the gait's column beside the baselines'."""
    names = list(results["gaits"])
    sums = {n: results["gaits"][n]["summary"] for n in names}
    head = "| | " + " | ".join(names) + " |\n|---|" + "---|" * len(names) + "\n"
    lines = [
        f"# Robustness battery: {results['battery']['name']} (seed "
        f"{results['battery']['seed']}, {len(results['battery']['episodes'])} episodes)",
        "",
        f"Success: {results['success_definition']}. Cells: success rate (fall rate), "
        "episodes of each class in brackets.",
        "",
        "## Success by disturbance",
        "",
        head.rstrip("\n"),
    ]
    groups = list(dict.fromkeys(g for n in names for g in sums[n]["by_disturbance"]))
    for g in groups:
        cells = []
        for n in names:
            r = sums[n]["by_disturbance"].get(g)
            cells.append(
                "—"
                if r is None
                else f"{_pct(r['success_rate'])} ({_pct(r['fall_rate'])}) [{r['episodes']}]"
            )
        lines.append(f"| {g} | " + " | ".join(cells) + " |")
    lines.append(
        "| **all** | "
        + " | ".join(
            f"**{_pct(sums[n]['success_rate'])}** ({_pct(sums[n]['fall_rate'])})" for n in names
        )
        + " |"
    )
    lines += [
        "",
        "## Push envelope (cm/s)",
        "",
        results["envelope_definition"] + ".",
        "",
        head.rstrip("\n"),
    ]
    for d in DIRECTIONS:
        cells = []
        for n in names:
            env = sums[n]["push_envelope_cm_s"]
            cells.append(
                "—"
                if d not in env
                else ("falls at the smallest" if env[d] is None else f"{env[d]:g}")
            )
        lines.append(f"| {d} | " + " | ".join(cells) + " |")
    keys = (
        ("distance_ratio", "distance / commanded", "{:.2f}"),
        ("drift_cm", "sideways drift (cm)", "{:.1f}"),
        ("final_yaw_deg", "final yaw (deg)", "{:.1f}"),
        ("min_clearance_cm", "least swing clearance (cm)", "{:.2f}"),
        ("max_slip_cm", "largest support slip (cm)", "{:.2f}"),
        ("max_trunk_tilt_deg", "largest trunk tilt (deg)", "{:.1f}"),
    )
    for g in [g for g in groups if g.startswith("nominal")]:
        lines += ["", f"## {g.capitalize()}", "", head.rstrip("\n")]
        nom = {n: sums[n]["nominal"].get(g) for n in names}
        lines.append(
            "| fell / foot rotated | "
            + " | ".join(
                "—"
                if nom[n] is None
                else f"{'yes' if nom[n]['fell'] else 'no'} / "
                f"{'yes' if nom[n]['foot_rotated'] else 'no'}"
                for n in names
            )
            + " |"
        )
        for k, label, f in keys:
            lines.append(
                f"| {label} | "
                + " | ".join(
                    "—" if nom[n] is None or nom[n][k] is None else f.format(nom[n][k])
                    for n in names
                )
                + " |"
            )
    if results.get("gait") is not None:
        eps = results["gaits"][results["gait"]]["episodes"]
        bad = [e for e in eps if not e["success"]]
        lines += [
            "",
            f"## {results['gait']}: episodes that did not succeed ({len(bad)} of {len(eps)})",
            "",
            "| episode | fell | distance / commanded | foot rotated | why |",
            "|---|---|---|---|---|",
        ]
        for e in bad:
            ratio = "—" if e["distance_ratio"] is None else f"{e['distance_ratio']:.2f}"
            lines.append(
                f"| {e['label']} | {'yes' if e['fell'] else 'no'} | {ratio} | "
                f"{'yes' if e['foot_rotated'] else 'no'} | {e['why'] or ''} |"
            )
    return "\n".join(lines) + "\n"


def robustness_figure(results: Mapping[str, Any], path: str) -> str:
    """robustness.png of a results dict: the push envelope per direction (left) and the success
    and fall rates by disturbance (right), one colour per gait; returns ``path``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    names = list(results["gaits"])
    sums = [results["gaits"][n]["summary"] for n in names]
    fig = Figure(figsize=(12, 4.8))
    FigureCanvasAgg(fig)  # its own canvas: pyplot's state and backend untouched
    ax1, ax2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.6]})
    width = 0.8 / len(names)
    dirs = list(DIRECTIONS)
    sizes = sorted({e["push_size"] for e in results["battery"]["episodes"] if e["kind"] == "push"})
    for j, (n, s) in enumerate(zip(names, sums)):
        env = [s["push_envelope_cm_s"].get(d) or 0.0 for d in dirs]
        ax1.bar(np.arange(len(dirs)) + (j - (len(names) - 1) / 2) * width, env, width, label=n)
    ax1.set_xticks(range(len(dirs)), dirs)
    ax1.set_ylabel("largest push survived at every phase (cm/s)")
    ax1.set_title("Push envelope")
    if sizes:
        ax1.set_ylim(0, max(sizes) * 1.05)
        for v in sizes:
            ax1.axhline(v, color="0.85", lw=0.6, zorder=0)
    ax1.legend(fontsize=8)
    groups = list(dict.fromkeys(g for s in sums for g in s["by_disturbance"]))
    y = np.arange(len(groups))
    for j, (n, s) in enumerate(zip(names, sums)):
        rate = [100 * s["by_disturbance"].get(g, {}).get("success_rate", np.nan) for g in groups]
        fall = [100 * s["by_disturbance"].get(g, {}).get("fall_rate", np.nan) for g in groups]
        off = (j - (len(names) - 1) / 2) * width
        bars = ax2.barh(y + off, rate, width, label=f"{n}: success")
        ax2.plot(
            fall, y + off, "x", color=bars.patches[0].get_facecolor(), ms=6, label=f"{n}: fell"
        )
    ax2.set_yticks(y, groups)
    ax2.invert_yaxis()
    ax2.set_xlim(0, 100)
    ax2.set_xlabel("% of the episodes (bars: success, x: fell)")
    ax2.set_title("Success by disturbance")
    ax2.legend(fontsize=7, loc="lower right")
    fig.suptitle(f"MuJoCo robustness battery '{results['battery']['name']}'")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def _write(out, results, config, weights, gait, say):
    from bipedjax.study import walk

    files.atomic_write_json(os.path.join(out, "robustness.json"), results)
    files.atomic_write_text(os.path.join(out, "robustness.md"), robustness_markdown(results))
    robustness_figure(results, os.path.join(out, "robustness.png"))
    names = ["robustness.json", "robustness.md", "robustness.png"]
    if weights is not None and gait is not None:
        card = walk.walk_card(np.asarray(weights, np.float32), config, simulate=False)
        walk.add_robustness(card, results["gaits"][gait[0]]["summary"])
        walk.write_walk({gait[0]: card}, out)
        names += ["walk.json", "walk.md"]
    say(f"robustness: wrote {out}: {' '.join(names)}")
