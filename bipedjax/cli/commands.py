"""The subcommands of the ``bipedjax`` command line: ``train``, ``evaluate``, ``reproduce``,
``sweep``, ``design``, ``simulate``, ``robustness`` (docs/CLI.md), each a function of the parsed
arguments that checks them, calls :mod:`bipedjax.runner` / :mod:`bipedjax.study` and prints.

A bad argument raises :class:`~bipedjax.cli.errors.ArgError` (or a
:class:`~bipedjax.errors.ParamError` from below, named by its flag in
:mod:`bipedjax.cli.app`); a missing optional package :class:`EnvironmentFailure`.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io as _stdio
import os
import sys
import time
from typing import Sequence

import numpy as np

import bipedjax as bj
from bipedjax.errors import ParamError
from bipedjax.cli.errors import ArgError, from_value_error
from bipedjax.cli.progress import ProgressBar, check_interrupt
from bipedjax.model import Config
from bipedjax.runner import files, job
from bipedjax.runner.config_file import RobotFileError, load_robot
from bipedjax.sim.mjcf import SimConfig
from bipedjax.runner.training import (
    CONFIG_SETTINGS,
    OPTIMIZER_SETTINGS,
    make_spec,
    train,
)
from bipedjax.study import reproduce as rp
from bipedjax.study import walk

__all__ = ["COMMANDS", "EnvironmentFailure", "pip_hint"]


def _config(args, info: dict | None = None) -> Config:
    """The model config: defaults < the results file's < --config FILE < the flags."""
    return _robot(args, info)[0]


def _robot(args, info: dict | None = None) -> tuple[Config, SimConfig]:
    """The robot: the config of :func:`_config` and the physics of --config's [sim] table."""
    config, sim_config = Config(), SimConfig()
    if info is not None and "config" in info:
        try:
            config = Config.from_dict(info["config"])
        except (TypeError, ValueError) as e:  # Config's errors: "Config.<field>..." / "Config: "
            inside = str(e)[len("Config") :] if getattr(e, "owner", None) == "Config" else f": {e}"
            raise ArgError("WEIGHTS", info["source"], f"its field config{inside}") from None
    if args.config is not None:
        try:
            config, sim_config = load_robot(args.config, base=config)
        except RobotFileError as e:
            raise ArgError("--config", args.config, e.reason) from None
    flags = {k: getattr(args, k) for k in CONFIG_SETTINGS if getattr(args, k) is not None}
    if flags:
        try:
            config = config.replace(**flags)
        except ValueError as e:  # a flag's value, else one of the file's
            src = ("--config", args.config) if args.config else ("config", None)
            raise from_value_error(e, args, allowed=set(flags)) or ArgError(*src, str(e)) from None
    return config, sim_config


def _opt_params(args, algos: Sequence[str]) -> dict[str, dict[str, float]]:
    """Optimizer flags as runner parameters per base algorithm; a flag no algo has: ArgError."""
    out: dict[str, dict[str, float]] = {a: {} for a in algos}
    for dest, (names, owners) in OPTIMIZER_SETTINGS.items():
        value = getattr(args, dest, None)
        if value is None:
            continue
        values = value if isinstance(value, list) else [value]
        hits = [a for a in algos if a in owners]
        if not hits:
            shown = " ".join(f"{v:g}" for v in values)
            raise ArgError(
                "--" + dest.replace("_", "-"),
                shown,
                f"only for {'/'.join(o.upper() for o in owners)}, not "
                f"{args.algo if hasattr(args, 'algo') else ', '.join(algos)}",
            )
        for a in hits:
            out[a].update(zip(names, values))
    return out


def _weights(args) -> tuple[np.ndarray, dict, Config, SimConfig]:
    """WEIGHTS, the config they run in (whose ``hidden`` sets their number D), its physics."""
    w, info = files.load_weights(args.weights, dim=None)
    config, sim_config = _robot(args, info)
    src = info["source"]
    what = src if src in ("paper", "array") else f"weights file {src!r}"
    return files.check_weights(w, config.dim, what), info, config, sim_config


def _say(quiet: bool):
    return (lambda s: None) if quiet else (lambda s: print(s, file=sys.stderr, flush=True))


def _f(x) -> str:
    return "-" if x is None else f"{x:.6g}"


def _train(args) -> int:
    base = args.algo.removesuffix("+adam")
    params = _opt_params(args, [base])[base]
    spec = make_spec(
        args.algo,
        runs=args.runs,
        generations=args.generations,
        pop_size=args.pop_size,
        seed=args.seed,
        config=_config(args),
        chunk=args.chunk,
        devices=args.devices,
        polish_steps=args.polish_steps,
        polish_lr=args.polish_lr,
        params=params,
    )
    bar = ProgressBar(args.algo.upper(), quiet=args.quiet)
    res = train(
        spec,
        args.out,
        resume=args.resume,
        overwrite=args.overwrite,
        progress=bar,
        log=bar.message,
    )
    out = files.check_out_dir(args.out)
    with files.locked(out, log=bar.message):
        walk.write_walk(walk.run_cards(res["runs"], spec.config, simulate=False), out)
    s = res["summary"]
    print(
        f"{args.algo}: {spec.runs} run(s) x {spec.generations} generations, NP = "
        f"{spec.pop_size}: best E {_f(s['best'])} (run {s['best_run']}), worst "
        f"{_f(s['worst'])}, mean {_f(s['mean'])} cm^2; {s['wall_s_per_run']:.2f} s per run; "
        f"wrote {os.path.join(out, 'results.json')}"
    )
    return 0


def _is_preview(source: str) -> bool:
    """WEIGHTS is the word 'preview': the preview-control baseline (bipedjax.study.preview)."""
    return source.lower() == "preview"


def _evaluate_preview(args) -> int:
    from bipedjax.study import preview  # scipy

    config, sim_config = _robot(args)
    out = files.check_out_dir(args.out)
    with files.locked(out, log=_say(False)):
        res = preview.preview_control(config)
        traj, summary = res.trajectory, preview.preview_summary(res, config)
        card = walk.trajectory_card(
            traj,
            config,
            simulate=False if args.no_sim else "auto",
            sim_config=sim_config,
            why_not="--no-sim",
        )
        print(
            f"preview control (Kajita 2003): cart-table ZMP RMSE "
            f"{summary['cart_rmse_cm']:.4f} cm, multibody ZMP RMSE "
            f"{summary['multibody_rmse_cm']:.4f} cm; E = {_f(card['E'])} cm^2"
        )
        print(f"verdict: {card['verdict']}")
        with files.staged_outputs(out) as stage:
            names = ["evaluate.json", "walk.json", "walk.md"]
            walk.write_walk({"preview": card}, stage)
            if not args.no_figures:
                from bipedjax import plots  # matplotlib

                names += sorted(plots.save_all(traj, config, stage))
                csv = walk.write_gait_csv(traj, os.path.join(stage, "best_gait_joints.csv"), config)
                names += [os.path.basename(csv), os.path.basename(walk.gait_csv_meta_path(csv))]
            files.atomic_write_json(
                os.path.join(stage, "evaluate.json"),
                {
                    "format": "bipedjax.evaluate/1",
                    "weights": {"source": "preview"},
                    "E": card["E"],
                    "E1": card["E1"],
                    "E2": card["E2"],
                    "preview": summary,
                    "config": config.to_dict(),
                    "sim_config": sim_config.to_dict(),
                    "files": names,
                },
            )
    print(f"wrote {out}: {' '.join(names)}")
    return 0


def _evaluate(args) -> int:
    if _is_preview(args.weights):
        return _evaluate_preview(args)
    w, info, config, sim_config = _weights(args)
    out = files.check_out_dir(args.out)
    with files.locked(out, log=_say(False)):
        print("compiling the closed loop ...", file=sys.stderr, flush=True)
        e, e1, e2 = (float(v) for v in np.asarray(bj.objective_terms(w, config)))
        src = info["source"] + (
            f" (run {info['run'] + 1}, seed {info['seed']})" if "run" in info else ""
        )
        print(f"weights: {src}; accel {config.accel}, N = {config.n_samples}")
        print(f"E  = {_f(e)} cm^2  (lambda E1 + (1 - lambda) E2, lambda = {config.lam})")
        print(f"E1 = {_f(e1)} cm^2  (ZMP tracking)")
        print(f"E2 = {_f(e2)} cm^2  (foot lift)")
        with files.staged_outputs(out) as stage:
            names = ["evaluate.json"]
            if not args.no_figures:
                from bipedjax import plots  # matplotlib

                roll = bj.rollout(w, config)
                names += sorted(plots.save_all(roll, config, stage))
                walk.write_gait_csv(roll, os.path.join(stage, "best_gait_joints.csv"), config)
                card = walk.walk_card(
                    w,
                    config,
                    simulate=False if args.no_sim else "auto",
                    sim_config=sim_config,
                    roll=roll,
                    why_not="--no-sim",
                )
                walk.write_walk({"weights": card}, stage)
                names += ["best_gait_joints.csv", "best_gait_joints.json", "walk.json", "walk.md"]
                print(f"verdict: {card['verdict']}")
            files.atomic_write_json(
                os.path.join(stage, "evaluate.json"),
                {
                    "format": "bipedjax.evaluate/1",
                    "weights": {k: v for k, v in info.items() if k != "config"},
                    "E": e,
                    "E1": e1,
                    "E2": e2,
                    "config": config.to_dict(),
                    "sim_config": sim_config.to_dict(),
                    "best_weights": w.astype(float).tolist(),
                    "files": names,
                },
            )
    print(f"wrote {out}: {' '.join(names)}")
    return 0


def _reproduce(args) -> int:
    config, sim_config = _robot(args)
    params = _opt_params(args, [key for key, _ in rp.ALGOS])
    kw = dict(
        runs=args.runs,
        generations=args.generations,
        pop_size=args.pop_size,
        seed=args.seed,
        config=config,
        chunk=args.chunk,
        devices=args.devices,
        params=params,
    )
    rp.reproduce_specs(**kw)
    out = files.check_out_dir(args.out)
    summary = rp.reproduce(
        **kw,
        out=out,
        resume=args.resume,
        overwrite=args.overwrite,
        progress=lambda label: ProgressBar(label, quiet=args.quiet),
        log=_say(args.quiet),
        simulate=False if args.no_sim else "auto",
        sim_config=sim_config,
    )
    for label, a in summary["algos"].items():
        s = a["summary"]
        print(
            f"{label}: best {_f(s['best'])}, worst {_f(s['worst'])}, mean {_f(s['mean'])} cm^2, "
            f"{s['wall_s_per_run']:.2f} s per run"
        )
    b = summary["best"]
    print(f"best gait ({b['algo']} run {b['run']}): {summary['verdict']}")
    print(f"wrote {out}: {' '.join(summary['files'])}")
    return 0


def _sweep(args) -> int:
    from bipedjax.study import sweep as sw

    try:
        grid = sw.load_grid(args.grid)
        settings = sw.plan(grid, source=args.grid, chunk=args.chunk, devices=args.devices)
    except ValueError as e:
        err = from_value_error(e, args, allowed={"chunk", "devices"})
        raise err or ArgError("--grid", None, str(e)) from None
    out = files.check_out_dir(args.out)
    say = _say(args.quiet)
    say(f"sweep: {len(settings)} setting(s), {sw.programs(settings)} compiled program(s)")
    res = sw.sweep(
        settings,
        out,
        resume=args.resume,
        overwrite=args.overwrite,
        progress=lambda label: ProgressBar(label, quiet=args.quiet),
        log=say,
    )
    print(
        f"sweep: {res['settings']} setting(s) in {res['wall_s']:.1f} s; wrote "
        f"{os.path.join(out, 'sweep.md')} and sweep.csv"
    )
    return 0


def _double_support(text: str) -> float | str:
    """``--double-support``: 'auto' or a number (design() checks its range)."""
    if text == "auto":
        return text
    try:
        return float(text)
    except ValueError:
        raise ValueError(
            f"--double-support={text!r}: allowed 'auto' or a number in [0, 0.9]"
        ) from None


def _design(args) -> int:
    t_start = time.perf_counter()
    from bipedjax.study.design import design

    terms = {
        k: getattr(args, k)
        for k in ("speed_limit", "margin_weight")
        if getattr(args, k) is not None
    }  # design() checks them all, before any compute
    config, sim_config = _robot(args)
    out = files.check_out_dir(args.out)
    say = _say(args.quiet)

    def progress(p) -> None:
        check_interrupt()  # a progress report, as ProgressBar's (cli.progress)
        if p["phase"] == "select":
            ok = [x for x in p["success"] if x is not None]
            say(
                f"design: {p['elapsed_s']:5.0f}/{p['budget_s']:.0f} s  select     "
                f"{p['walked']}/{p['candidates']} candidates walked  best battery success over "
                f"runs {max(ok) if ok else 0:.0%}, lowest {min(ok) if ok else 0:.0%}"
            )
            return
        b = np.asarray(p["best_objective"])
        say(
            f"design: {p['elapsed_s']:5.0f}/{p['budget_s']:.0f} s  {p['phase']:10s} "
            f"{p['steps']} steps  "
            f"best E + P over runs {np.min(b):.1f}, median {np.median(b):.1f} cm^2"
        )

    res = design(
        config,
        runs=args.runs,
        budget_s=args.budget_s,
        seed=args.seed,
        starts=args.starts,
        out_dir=out,
        resume=args.resume,
        overwrite=args.overwrite,
        simulate=False if args.no_sim else "auto",
        progress=progress,
        log=say,
        sim_config=sim_config,
        select=False if args.no_select else "auto",
        plants=args.robust_plants,
        physics=False if args.no_physics else "auto",
        double_support=_double_support(args.double_support),
        **terms,
    )
    e = [r["best_fitness"] for r in res["runs"]]
    wk = res["runs"][res["best_run"] - 1]["walk"]  # the best gait's card
    total = time.perf_counter() - t_start
    print(
        f"design: {args.runs} run(s) in {total:.0f} s for a budget of {res['budget_s']:g} s "
        f"(the search and select stages stop at the chunk or round that crosses it, compiles "
        f"included; then the walk cards, their MuJoCo checks and the files, "
        f"{max(total - res['wall_s'], 0.0):.0f} s)"
    )
    print(
        f"design: {res['steps_done']} steps in {res['wall_s']:.0f} s: paper E "
        f"best {_f(min(e))} (run {res['best_run']}), median {_f(float(np.median(e)))} cm^2; "
        f"best gait: max joint speed {_f(wk['max_joint_speed_deg_s'])} deg/s, lift RMSE "
        f"{_f(wk['lift_rmse_cm'])} cm; wrote {out}"
    )
    print(f"best gait (run {res['best_run']}): {wk['verdict']}")
    if "selection" in res:
        sel = res["selection"]
        rates = [r["selection"]["success_rate"] for r in res["runs"]]
        print(
            f"select: {sel['walked']} of {sel['candidates']} candidate(s) walked through the "
            f"'{sel['battery']['name']}' battery; the chosen gaits' success "
            + ", ".join("-" if x is None else f"{x:.0%}" for x in rates)
            + (f" ({sel['note']})" if sel["note"] else "")
        )
    return 0


def pip_hint() -> str:
    pip = os.path.join(os.path.dirname(sys.executable), "pip")
    rel = os.path.relpath(pip)
    return rel if not rel.startswith("..") else pip


def _simulate(args) -> int:
    if args.steps < 1:
        raise ArgError("--steps", args.steps, "must be >= 1")
    preview = _is_preview(args.weights)
    w, info, config, sim_config = (None, None, *_robot(args)) if preview else _weights(args)
    out = files.check_out_dir(args.out)
    if importlib.util.find_spec("mujoco") is None:
        raise EnvironmentFailure(
            f"MuJoCo is not installed (a dependency of bipedjax); install it "
            f"into this environment with {pip_hint()} install mujoco"
        )
    from bipedjax import sim  # imports mujoco on use

    if preview:  # the preview-control baseline's step (scipy)
        from bipedjax.study.preview import preview_trajectory

        w = preview_trajectory(config)

    with files.locked(out, log=_say(False)), files.staged_outputs(out) as stage:
        buf = _stdio.StringIO()
        with contextlib.redirect_stdout(buf):
            sim.simulate_cli(
                w,
                steps=args.steps,
                out_dir=stage,
                config=config,
                sim_config=sim_config,
                render=args.render,
                mode="open" if preview else args.mode,
            )
    sys.stdout.write(buf.getvalue().replace(stage, out))
    return 0


def _robustness(args) -> int:
    from bipedjax.sim import battery as bt

    # the battery's own settings (--steps, --seed, --episodes): sim.battery's ParamError below
    for flag, v, lo in (
        ("--chunk", args.chunk, 1),
        ("--run", args.run, 1),
        ("--threads", args.threads, 1),
    ):
        if v is not None and v < lo:
            raise ArgError(flag, v, f"must be >= {lo}")
    if args.episodes is not None and (args.battery is not None or args.push_sizes is not None):
        raise ArgError(
            "--episodes",
            args.episodes,
            "draws its own episodes: give it without --battery and --push-sizes",
        )
    if args.steps is None:
        args.steps = 4 if args.battery == "quick" else 20
    word = args.gait.lower()
    if word in ("zeros", "constant", "preview"):
        info, weights = None, None
        config, sim_config = _robot(args)
    else:
        if args.run is not None:
            weights, info = _run_weights(args.gait, args.run)
        else:
            weights, info = files.load_weights(args.gait, dim=None)
        config, sim_config = _robot(args, info)
        try:
            weights = files.check_weights(weights, config.dim, f"gait {args.gait!r}")
        except files.WeightsError as e:
            raise ArgError("GAIT", args.gait, str(e)) from None
    try:
        if args.episodes is not None:
            bat = bt.random_battery(args.episodes, args.seed, args.steps)
        else:
            bat = bt.battery(
                args.battery or "standard",
                args.seed,
                args.steps,
                args.push_sizes if args.push_sizes is not None else bt.PUSH_SIZES,
            )
    except ParamError as e:  # a battery's own setting by its flag, an episode's by --battery
        mapped = from_value_error(e, args, allowed={"episodes", "push_sizes", "seed", "steps"})
        if mapped is None:
            own = e.name == "battery"
            mapped = ArgError(
                "--battery", e.value if own else args.battery, e.allowed if own else str(e)
            )
        raise mapped from None
    from bipedjax.study import robustness as rb

    # the folder's refusals before the gait is computed (a constant gait's search)
    out = job.check(args.out, rb.STATE_FILES, resume=args.resume, overwrite=args.overwrite)
    if importlib.util.find_spec("mujoco") is None:
        raise EnvironmentFailure(
            f"MuJoCo is not installed; install it into this environment with "
            f"{pip_hint()} install mujoco"
        )

    say = _say(args.quiet)
    if word == "zeros":
        name, traj, weights = "zero weights", rb.zero_trajectory(config), np.zeros(config.dim)
    elif word == "constant":
        say("robustness: finding the best constant gait ...")
        name, traj = "best constant gait", rb.constant_trajectory(config)
        weights = rb.constant_weights(config)
    elif word == "preview":
        name, traj = "preview control", rb.BASELINES["preview control"](config)
    else:
        name = "gait" + (f" (run {info['run'] + 1})" if "run" in info else "")
        traj = bj.rollout(weights, config)
    if not np.all(np.isfinite(np.asarray(traj.theta))):
        raise ArgError(
            "GAIT",
            args.gait,
            "its step has non-finite joint angles: the legs cannot "
            "reach it in this robot (check --config)",
        )

    def progress(p) -> None:
        check_interrupt()
        say(
            f"robustness: {p['gait']}: {p['done']}/{p['episodes']} episodes, {p['elapsed_s']:.0f} s"
        )

    source = None if info is None else {k: v for k, v in info.items() if k != "config"}
    res = rb.robustness(
        (name, traj),
        config,
        bat,
        sim_config=sim_config,
        baselines=not args.no_baselines,
        out_dir=out,
        resume=args.resume,
        overwrite=args.overwrite,
        nthread=args.threads,
        chunk=args.chunk,
        source=source or {"source": word},
        weights=weights,
        progress=progress,
        log=say,
        mode=args.mode,
    )
    for g, r in res["gaits"].items():
        s = r["summary"]
        env = ", ".join(
            f"{d} {'-' if v is None else f'{v:g}'}" for d, v in s["push_envelope_cm_s"].items()
        )
        print(
            f"{g}: success {100 * s['success_rate']:.0f} %, fell {100 * s['fall_rate']:.0f} % "
            f"of {s['episodes']} episodes; push envelope (cm/s) {env or '-'}"
        )
    print(f"wrote {out}: robustness.json robustness.md robustness.png")
    return 0


def _run_weights(path: str, run: int):
    """Weights of run ``run`` (1-based) of a results.json, and its info (as load_weights)."""
    if not (os.path.isfile(path) and path.endswith(".json")):
        raise ArgError("--run", run, "needs GAIT to be a results.json")
    try:
        obj = files.read_json(path)
    except (OSError, ValueError) as e:
        raise ArgError("GAIT", path, f"cannot read as JSON ({e})") from None
    if (
        isinstance(obj, dict)
        and obj.get("format", files.RESULTS_FORMATS[0]) not in files.RESULTS_FORMATS
    ):
        raise ArgError(
            "GAIT",
            path,
            f"its format {obj['format']!r:.60} is not one this "
            f"version reads ({', '.join(files.RESULTS_FORMATS)})",
        )
    runs = obj.get("runs") if isinstance(obj, dict) else None
    if not isinstance(runs, list) or not runs:
        raise ArgError("--run", run, f"{path!r} has no 'runs'")
    if run > len(runs):
        raise ArgError("--run", run, f"{path!r} has {len(runs)} run(s)")
    r = runs[run - 1]
    if not isinstance(r, dict) or "best_weights" not in r:
        raise ArgError("--run", run, "that run has no 'best_weights'")
    info = {"source": path, "run": run - 1, "seed": r.get("seed")}
    if isinstance(obj.get("config"), dict):
        info["config"] = obj["config"]
    return r["best_weights"], info


class EnvironmentFailure(Exception):
    """An environment problem with its fix (exit status 1)."""


COMMANDS = {
    "train": _train,
    "evaluate": _evaluate,
    "reproduce": _reproduce,
    "sweep": _sweep,
    "design": _design,
    "simulate": _simulate,
    "robustness": _robustness,
}
