"""The ``bipedjax`` command line: ``train``, ``evaluate``, ``reproduce``, ``sweep``, ``design``,
``simulate``, ``robustness`` (docs/CLI.md).

Every argument is checked before any compute: a bad one ends with status 2 and one line
naming it (``bipedjax train: error: --pop-size 4: must be >= 6 (...)``), nothing written; an
environment failure with status 1 and the fix; Ctrl-C with status 130; never a traceback. It
only parses and prints: :mod:`bipedjax.runner` and :mod:`bipedjax.study` do the work.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import io as _stdio
import os
import shutil
import signal
import sys
from typing import Sequence

import numpy as np

import bipedjax as bj
from bipedjax import __version__
from bipedjax.cli.errors import PARAM_FLAGS, ArgError, from_value_error, os_error_message
from bipedjax.cli import supervisor
from bipedjax.cli.progress import ProgressBar, check_interrupt, on_sigint, quiet_interrupts
from bipedjax.memory import check_fits
from bipedjax.model import Config
from bipedjax.optimizers import distributed
from bipedjax.runner import files
from bipedjax.runner.config_file import load_robot
from bipedjax.sim.mjcf import SimConfig
from bipedjax.runner.train import (
    ALGO_NAMES,
    CONFIG_SETTINGS,
    OPTIMIZER_SETTINGS,
    make_spec,
    train,
)
from bipedjax.study import reproduce as rp
from bipedjax.study import walk
from bipedjax.xla_setup import configure_cache, configure_cpu

__all__ = ["main", "build_parser"]

#: Config fields with a flag of their own (argparse dest = field name).
#: Commands that run in several processes (--coordinator ...), and those --resume continues.
_MULTIPROCESS = ("train", "reproduce", "sweep")
_RESUMABLE = _MULTIPROCESS + ("design", "robustness")


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (no usage block) and exit status 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def _add_config_args(p: argparse.ArgumentParser, from_weights: bool = False) -> None:
    p.add_argument(
        "--config",
        metavar="FILE",
        help="a robot file, .toml or .json: Config fields (geometry, masses, feet, "
        "servo speed_limit, step, timing, h_ref, lam, lo/hi, accel, n_samples, "
        "hidden) and a [sim] table of MuJoCo settings; the flags below "
        "override it" + ("; it overrides the results file's config" if from_weights else ""),
    )
    p.add_argument(
        "--accel",
        choices=("fd", "ad"),
        default=None,
        help="accelerations: 'fd' the executed motion, 'ad' quasi-static "
        "(MODEL.md §4); default: " + ("the results file's, else " if from_weights else "") + "fd",
    )
    p.add_argument(
        "--n-samples",
        type=int,
        default=None,
        metavar="N",
        help="samples per step (default 202, MODEL.md §4)",
    )
    p.add_argument(
        "--lam",
        type=float,
        default=None,
        metavar="LAMBDA",
        help="weight of E1 in E = lambda E1 + (1 - lambda) E2, in [0, 1] (0.9)",
    )
    p.add_argument(
        "--h-ref",
        type=float,
        default=None,
        metavar="CM",
        help="reference foot lift H_ref of E2, cm, >= 0 (1.0)",
    )


def _add_optimizer_args(p: argparse.ArgumentParser, study: bool = False) -> None:
    de, ede = ("DE's", "EDE's") if study else ("DE only:", "EDE only:")
    for name, what in (
        ("F", "mutation factor F, in [0, 2] (paper: 0.38)"),
        ("CR", "crossover rate CR, in [0, 1] (paper: 0.88)"),
    ):
        p.add_argument(
            "--" + name,
            "--" + name.lower(),
            dest=name,
            type=float,
            default=None,
            help=f"{de} {what}",
        )
    for name, what in (
        ("f", "F_i ~ U[LO, HI], in [0, 2] (paper: 0.3 1.0)"),
        ("cr", "CR_i ~ U[LO, HI], in [0, 1] (paper: 0.6 1.0)"),
    ):
        p.add_argument(
            f"--{name}-range",
            nargs=2,
            type=float,
            default=None,
            metavar=("LO", "HI"),
            help=f"{ede} {what}",
        )
    p.add_argument(
        "--threshold",
        type=float,
        default=None,
        help=f"{ede} delta threshold of global/local search (paper Table 2: 1e-4)",
    )


def _add_out_args(
    p: argparse.ArgumentParser, out_default: str | None, resume_help: str | None = None
) -> None:
    """``--out`` (required if ``out_default`` is None); ``--resume``, ``--quiet`` if resumable."""
    p.add_argument(
        "--out",
        required=out_default is None,
        default=out_default,
        metavar="DIR",
        help="output folder" + (f" ({out_default})" if out_default else ""),
    )
    if resume_help is not None:
        p.add_argument("--resume", action="store_true", help=resume_help)
        p.add_argument(
            "--overwrite",
            action="store_true",
            help="start afresh in a DIR that holds an earlier run's files (they are "
            "deleted first); without it such a DIR is refused",
        )
        p.add_argument("--quiet", action="store_true", help="no progress output")


def _add_run_args(p: argparse.ArgumentParser, out_default: str | None) -> None:
    """Options of ``train``, ``reproduce`` and ``sweep``: chunks, devices, output, processes."""
    p.add_argument(
        "--chunk",
        type=int,
        default=100,
        help="generations per compiled chunk: progress and checkpoint interval (100)",
    )
    p.add_argument(
        "--devices",
        type=int,
        default=None,
        metavar="N",
        help="JAX devices to spread the runs over (default: all local devices)",
    )
    _add_out_args(
        p,
        out_default,
        "continue from the checkpoints in DIR; every setting must be "
        "the same (checked), except --generations, which may grow; finished "
        "trainings are not rerun",
    )
    _add_process_args(p)


def _add_process_args(p: argparse.ArgumentParser) -> None:
    """``--coordinator``, ``--num-processes``, ``--process-id`` (issue #12)."""
    g = p.add_argument_group(
        "several processes (docs/SCALING.md; default: SLURM's variables "
        "inside srun, else one process)"
    )
    g.add_argument(
        "--coordinator",
        default=None,
        metavar="HOST:PORT",
        help="address of process 0's coordinator (all processes give the same)",
    )
    g.add_argument(
        "--num-processes", type=int, default=None, metavar="P", help="number of processes"
    )
    g.add_argument(
        "--process-id",
        type=int,
        default=None,
        metavar="I",
        help="this process's index in [0, P-1]; 0 writes the files",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of ``bipedjax`` (one subparser per command)."""
    parser = _Parser(
        prog="bipedjax",
        description=(
            "NARX-MLP walking-pattern generator of a ten-joint biped, trained by DE/EDE in JAX."
        ),
    )
    parser.add_argument("-V", "--version", action="version", version=f"bipedjax {__version__}")
    sub = parser.add_subparsers(
        dest="command", metavar="COMMAND", required=True, parser_class=_Parser
    )

    t = sub.add_parser(
        "train",
        help="train R runs of one algorithm, write DIR/results.json",
        description="Train R independent runs of one algorithm (one batched "
        "program; run r uses seed + r) and write DIR/results.json. "
        "Non-finite numbers are written as null.",
    )
    t.add_argument(
        "--algo",
        required=True,
        choices=ALGO_NAMES,
        help="de (paper baseline), ede (paper), shade, lshade, or <algo>+adam (then "
        "an Adam polish of each run's best)",
    )
    t.add_argument("--runs", type=int, required=True, metavar="R", help="independent runs")
    t.add_argument(
        "--generations",
        type=int,
        required=True,
        metavar="G",
        help="generations per run (paper: 2000)",
    )
    t.add_argument("--pop-size", type=int, default=50, metavar="NP", help="population (50)")
    t.add_argument("--seed", type=int, default=0, help="run r uses seed + r (0)")
    _add_config_args(t)
    _add_optimizer_args(t)
    t.add_argument(
        "--polish-steps",
        type=int,
        default=None,
        metavar="K",
        help="Adam steps of <algo>+adam (default 100)",
    )
    t.add_argument("--polish-lr", type=float, default=1e-2, help="Adam step size (0.01)")
    _add_run_args(t, out_default=None)

    e = sub.add_parser(
        "evaluate",
        help="E, E1, E2 and the figures of one weight vector",
        description="Print E, E1, E2 of a weight vector and write the figures "
        "of its gait (ZMP, joints, gait, GIF, joint CSV).",
    )
    e.add_argument(
        "weights",
        metavar="WEIGHTS",
        help="a results.json (its best run), a .npy of 76 numbers, 'paper' "
        "(Table 5), or 'preview' (the preview-control baseline, no network)",
    )
    _add_config_args(e, from_weights=True)
    _add_out_args(e, "results/evaluate")
    e.add_argument(
        "--no-figures", action="store_true", help="only print E (and write DIR/evaluate.json)"
    )
    e.add_argument(
        "--no-sim",
        action="store_true",
        help="no MuJoCo playback in the walk card (walk.json, walk.md)",
    )

    r = sub.add_parser(
        "reproduce",
        help="the paper's study: DE vs EDE, Tables 3-4, Figs. 6-9",
        description="DE vs EDE, R runs each (paper §4.1): tables 3-4, figures "
        "6-9, a GIF, the best gait's joint CSV and summary.json.",
    )
    r.add_argument("--runs", type=int, default=10, metavar="R", help="runs per algorithm (10)")
    r.add_argument("--generations", type=int, default=2000, metavar="G", help="(2000)")
    r.add_argument("--pop-size", type=int, default=50, metavar="NP", help="(50)")
    _add_config_args(r)
    _add_optimizer_args(r, study=True)
    r.add_argument("--seed", type=int, default=0, help="run r uses seed + r, both algos (0)")
    r.add_argument(
        "--no-sim",
        action="store_true",
        help="no MuJoCo playback of the best gait (its walk card says so)",
    )
    _add_run_args(r, out_default="results/reproduce")

    _add_sweep(sub)
    _add_design(sub)

    s = sub.add_parser(
        "simulate",
        help="play a gait back in MuJoCo (needs mujoco)",
        description="Play the gait of a weight vector back on a MuJoCo robot "
        "(bipedjax.sim; needs the mujoco package).",
    )
    s.add_argument("weights", metavar="WEIGHTS", help="as for evaluate ('preview' too)")
    s.add_argument("--steps", type=int, default=6, help="steps to walk (6)")
    _add_config_args(s, from_weights=True)
    s.add_argument(
        "--render",
        choices=("auto", "mujoco", "matplotlib", "none"),
        default="auto",
        help="how to draw sim.gif (auto)",
    )
    s.add_argument(
        "--mode",
        choices=("open", "closed", "both"),
        default="open",
        help="open: play the model's joint angles back (sim.json, pictures); "
        "closed: the network online, fed the measured CoP (sim_closed.json); "
        "both (open)",
    )
    _add_out_args(s, "results/sim")
    _add_robustness(sub)
    return parser


def _add_robustness(sub) -> None:
    """The ``robustness`` command (the MuJoCo robustness battery, docs/ROBUSTNESS.md)."""
    b = sub.add_parser(
        "robustness",
        help="a battery of disturbed MuJoCo walks (needs mujoco)",
        description="Walk a gait and the baselines (zero weights, the best "
        "constant gait, preview control) through a seeded battery of MuJoCo episodes "
        "(pushes, model mismatch, the long nominal walk) and write "
        "robustness.json, robustness.md, robustness.png and the walk "
        "card (bipedjax.study.robustness; needs the mujoco package).",
    )
    b.add_argument(
        "gait",
        metavar="GAIT",
        help="a results.json of train/design (its best run, or --run K), a weights "
        "file (.npy, JSON list), 'paper', 'zeros', 'constant' (the best "
        "constant gait) or 'preview' (Kajita's preview control)",
    )
    b.add_argument(
        "--run",
        type=int,
        default=None,
        metavar="K",
        help="run K (1-based) of a results.json instead of its best",
    )
    _add_config_args(b, from_weights=True)
    b.add_argument(
        "--steps", type=int, default=None, help="steps of each walk (20; the quick battery: 4)"
    )
    b.add_argument(
        "--battery",
        default=None,
        metavar="NAME",
        help="standard (default), quick, a comma list of disturbances (push, push "
        "forward, trunk_mass, link_mass, stiffness, delay, friction, tilt, "
        "nominal) or a .json file of episodes",
    )
    b.add_argument(
        "--episodes",
        type=int,
        default=None,
        metavar="N",
        help="instead of a named battery: N episodes drawn from the standard ranges",
    )
    b.add_argument(
        "--push-sizes",
        type=float,
        nargs="+",
        default=None,
        metavar="CM_S",
        help="push sizes of the standard battery, cm/s (5 10 20 30 45)",
    )
    b.add_argument("--seed", type=int, default=0, help="seed of the battery's random parts (0)")
    b.add_argument(
        "--threads",
        type=int,
        default=None,
        metavar="T",
        help="rollout threads (default: the CPU count)",
    )
    b.add_argument(
        "--chunk", type=int, default=32, help="episodes per batch: the checkpoint interval (32)"
    )
    b.add_argument(
        "--no-baselines",
        action="store_true",
        help="run only GAIT, not the baselines (faster; tables without them)",
    )
    b.add_argument(
        "--mode",
        choices=("open", "closed", "both"),
        default=None,
        help="open: replay the model's joint angles; closed: the network online, "
        "fed the measured CoP (bipedjax.sim.closed_loop); both: the two side "
        "by side (default for a network with feedback weights; open otherwise; "
        "baselines are open loop)",
    )
    _add_out_args(
        b,
        None,
        "continue a killed battery in DIR (every setting must be the same, "
        "checked); finished episodes are not rerun",
    )


def _add_sweep(sub) -> None:
    """The ``sweep`` command (issue #12)."""
    w = sub.add_parser(
        "sweep",
        help="a grid of algorithms x parameters x config values x seeds",
        description="Train every setting of a grid (bipedjax.study.sweep: "
        "algo, F, CR, f_range, cr_range, threshold, pop_size, lam, "
        "h_ref, accel, n_samples, runs, seed, generations, "
        "polish_steps) and write DIR/sweep.csv, DIR/sweep.md (median, "
        "best, worst, IQR of E and the best gait's walk card per "
        "setting), DIR/sweep.json and DIR/runs/<setting>/results.json.",
    )
    w.add_argument("--grid", required=True, metavar="FILE", help="the grid, .toml or .json")
    _add_run_args(w, out_default=None)


def _add_design(sub) -> None:
    """The ``design`` command (issue #9)."""
    d = sub.add_parser(
        "design",
        help="the best walkable gait for a robot in a time budget",
        description="Search the best gait the project can find for a robot "
        "(bipedjax.study.design): E plus penalties on servo speed and "
        "foot lift, feedback-free NARX, multi-start Adam with a "
        "spline-trajectory phase distilled back into the network, "
        "within a wall-clock budget. Writes results.json, walk.json/.md, "
        "best_gait_joints.csv (20 steps, rest to rest, degrees), the "
        "figures and, where MuJoCo is installed, its check.",
    )
    _add_config_args(d)
    d.add_argument(
        "--budget-s",
        type=float,
        default=300.0,
        metavar="S",
        help="wall-clock seconds for the whole search, all runs together (300)",
    )
    d.add_argument("--runs", type=int, default=10, metavar="R", help="independent runs (10)")
    d.add_argument("--seed", type=int, default=0, help="run r uses seed + r (0)")
    d.add_argument("--starts", type=int, default=8, help="starts per run (8)")
    d.add_argument(
        "--speed-limit",
        type=float,
        default=None,
        metavar="DEG_S",
        help="joint speed above which the objective pays (default: the robot's "
        "speed_limit less 50, 300 deg/s)",
    )
    d.add_argument(
        "--margin-weight",
        type=float,
        default=None,
        metavar="W",
        help="weight of the ZMP-margin penalty, cm^2 per cm^2 (0: off)",
    )
    d.add_argument(
        "--robust-plants",
        type=int,
        default=0,
        metavar="K",
        help="train on the mean E + P over K perturbed plants (masses, servo lag, "
        "ZMP sensor offset and delay), the feedback weights free (0: off)",
    )
    d.add_argument("--no-sim", action="store_true", help="skip the MuJoCo check")
    d.add_argument(
        "--no-select",
        action="store_true",
        help="no select stage: the whole budget searches and each run keeps its "
        "servo-playable candidate of lowest paper E (default: the last 15 %% of "
        "the budget walks the candidates through the MuJoCo 'select' battery)",
    )
    d.add_argument(
        "--no-physics",
        action="store_true",
        help="no physics search before the select stage (default: 35 %% of the budget "
        "moves each run's network in MuJoCo, bipedjax.study.physics_search)",
    )
    d.add_argument(
        "--double-support",
        default="auto",
        metavar="F",
        help="the robot's double-support fraction in [0, 0.9] for the design, or "
        "'auto': the config's own where it is not 0, else 0.4 (auto)",
    )
    _add_out_args(
        d,
        None,
        "continue an interrupted design in DIR with the budget it had left "
        "(every setting must be the same, checked)",
    )


def _config(args, info: dict | None = None) -> Config:
    """The model config: defaults < the results file's < --config FILE < the flags."""
    return _robot(args, info)[0]


def _robot(args, info: dict | None = None) -> tuple[Config, SimConfig]:
    """The robot: the config of :func:`_config` and the physics of --config's [sim] table."""
    config, sim_config = Config(), SimConfig()
    if info is not None and "config" in info:
        try:
            config = Config.from_dict(info["config"])
        except (TypeError, ValueError) as e:
            raise ArgError(
                "WEIGHTS",
                info["source"],
                "its field "
                + str(e).replace("Config.", "config.", 1).replace("Config: ", "config: ", 1),
            ) from None
    if args.config is not None:
        try:
            config, sim_config = load_robot(args.config, base=config)
        except ValueError as e:
            reason = str(e).removeprefix(f"{args.config}: ")
            raise ArgError("--config", args.config, reason) from None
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


#: The files a resumable command keeps in --out (by command): an earlier run's, if present.
_STATE_FILES = {
    "train": ("results.json", "checkpoint.npz"),
    "reproduce": tuple(
        f"{kind}_{key}.{ext}"
        for key, _ in rp.ALGOS
        for kind, ext in (("results", "json"), ("checkpoint", "npz"))
    ),
    "sweep": ("sweep.json", "runs"),
    "design": ("results.json", "checkpoint.npz"),
    "robustness": ("robustness.json", "robustness.checkpoint.json"),
}


def _fresh_or_resume(args, out: str) -> None:
    """Refuse a fresh start over an earlier run's files (unless --overwrite: then delete them)
    and a --resume with nothing to resume, before any compute (docs/CLI.md, "Output folders")."""
    names = _STATE_FILES[args.command]
    found = [n for n in names if os.path.lexists(os.path.join(out, n))]
    if args.resume and args.overwrite:
        raise ArgError(
            "--overwrite", None, "give --resume (continue) or --overwrite (start afresh), not both"
        )
    if args.resume and not found:
        raise ArgError(
            "--resume",
            None,
            f"{out} holds nothing to resume (none of "
            f"{', '.join(names)}); run without --resume to start",
        )
    if args.resume or not found:
        return
    if not args.overwrite:
        raise ArgError(
            "--out",
            out,
            f"holds {', '.join(found)} of an earlier run: --resume "
            "continues it, --overwrite deletes it and starts afresh, or use another "
            "folder",
        )
    if not distributed.is_main():
        return
    with files.locked(out):  # not under another writer's feet
        for n in found:
            path = os.path.join(out, n)
            if os.path.isdir(path) and not os.path.islink(path):
                shutil.rmtree(path)
            else:
                os.unlink(path)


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
    out = files.check_out_dir(args.out)
    _fresh_or_resume(args, out)
    bar = ProgressBar(args.algo.upper(), quiet=args.quiet)
    res = train(spec, out, resume=args.resume, progress=bar, log=bar.message)
    with files.locked(out, log=bar.message):
        walk.write_walk(walk.run_cards(res["runs"], spec.config, simulate=False), out)
    s = res["summary"]
    print(
        f"{args.algo}: {spec.runs} run(s) x {spec.generations} generations, NP = "
        f"{spec.pop_size}: best E {_f(s['best'])} (run {s['best_run'] + 1}), worst "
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
    _fresh_or_resume(args, out)
    summary = rp.reproduce(
        **kw,
        out=out,
        resume=args.resume,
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
    _fresh_or_resume(args, out)
    say = _say(args.quiet)
    say(f"sweep: {len(settings)} setting(s), {sw.programs(settings)} compiled program(s)")
    res = sw.sweep(
        settings,
        out,
        resume=args.resume,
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
    from bipedjax.study.design import design

    terms = {
        k: getattr(args, k)
        for k in ("speed_limit", "margin_weight")
        if getattr(args, k) is not None
    }  # design() checks them all, before any compute
    config, sim_config = _robot(args)
    if args.runs >= 1 and args.starts >= 1:  # design() names smaller values itself
        try:  # R x starts networks at once, before anything is allocated
            check_fits(config.dim, config.n_samples, runs=args.runs, pop_size=args.starts)
        except ValueError as e:
            name, value = str(e).split(":", 1)[0].split("=")
            flag = {"runs": "--runs", "pop_size": "--starts"}.get(name, "--n-samples")
            raise ArgError(
                flag,
                value,
                str(e)
                .split(": ", 1)[1]
                .replace("member(s)", "start(s)")
                .replace("NP", "starts")
                .replace(f"smaller {name}", f"smaller {flag}"),
            ) from None
    out = files.check_out_dir(args.out)
    _fresh_or_resume(args, out)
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
    print(
        f"design: {args.runs} run(s), {res['steps_done']} steps in {res['wall_s']:.0f} s: paper E "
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


def _pip_hint() -> str:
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
        raise _Environment(
            f"MuJoCo is not installed (a dependency of bipedjax); install it "
            f"into this environment with {_pip_hint()} install mujoco"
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

    for flag, v, lo in (
        ("--steps", args.steps, 1),
        ("--seed", args.seed, 0),
        ("--chunk", args.chunk, 1),
        ("--run", args.run, 1),
        ("--episodes", args.episodes, 1),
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
    except ValueError as e:
        flag = "--push-sizes" if str(e).startswith("push_sizes") else "--battery"
        shown = (
            " ".join(f"{v:g}" for v in args.push_sizes) if flag == "--push-sizes" else args.battery
        )
        raise ArgError(flag, shown, str(e).split(": ", 1)[-1]) from None
    out = files.check_out_dir(args.out)
    _fresh_or_resume(args, out)
    if importlib.util.find_spec("mujoco") is None:
        raise _Environment(
            f"MuJoCo is not installed; install it into this environment with "
            f"{_pip_hint()} install mujoco"
        )
    from bipedjax.study import robustness as rb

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


class _Environment(Exception):
    """An environment problem with its fix (exit status 1)."""


_COMMANDS = {
    "train": _train,
    "evaluate": _evaluate,
    "reproduce": _reproduce,
    "sweep": _sweep,
    "design": _design,
    "simulate": _simulate,
    "robustness": _robustness,
}


def _exit_now(status: int) -> None:
    """Leave at once (no interpreter shutdown): a compile thread may still run in XLA."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(status)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``bipedjax`` with ``argv`` (default ``sys.argv[1:]``); returns the exit status.

    Called without ``argv`` (the console script), an interrupt ends the process at once with
    status 130: JAX may be compiling on a background thread, and a normal interpreter
    shutdown under it aborts (SIGABRT, status 134).
    """
    standalone = argv is None
    prog = "bipedjax"
    try:
        if standalone:  # a Ctrl-C swallowed in a callback still ends the run (cli.progress);
            # SIGTERM (what SLURM and kill send) ends it the same way: checkpoint kept, lock
            # released, status 130
            signal.signal(signal.SIGINT, on_sigint)
            signal.signal(signal.SIGTERM, on_sigint)
            sys.unraisablehook = quiet_interrupts(sys.unraisablehook)
        parser = build_parser()
        args = parser.parse_args(argv)
        args.argv = [str(a) for a in (sys.argv[1:] if argv is None else argv)]
        prog = f"{parser.prog} {args.command}"
        # a write past ulimit -f: EFBIG, not a core dump (ValueError: not the main thread)
        with contextlib.suppress(AttributeError, ValueError):
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        # one device per core only where runs are sharded; the scheduler flag everywhere
        configure_cpu(None if args.command in _MULTIPROCESS else 1)
        configure_cache()
        status = _run(args, prog)
        check_interrupt()
        return status
    except KeyboardInterrupt:
        if standalone:
            with contextlib.suppress(Exception):
                signal.signal(signal.SIGINT, signal.SIG_IGN)
                signal.signal(signal.SIGTERM, signal.SIG_IGN)
        hint = "; rerun with --resume to continue" if prog.endswith(_RESUMABLE) else ""
        print(f"{prog}: interrupted{hint}", file=sys.stderr, flush=True)
        if standalone:
            _exit_now(130)
        return 130


def _cluster(args) -> distributed.Cluster | None:
    """The processes the flags (or SLURM) name (None: one process), checked."""
    flags = {k: PARAM_FLAGS[k] for k in ("coordinator", "num_processes", "process_id")}
    values = {k: getattr(args, k, None) for k in flags}
    given = [k for k, v in values.items() if v is not None]
    if given and len(given) < len(flags):
        missing = [flags[k] for k in flags if k not in given]
        raise ArgError(flags[given[0]], values[given[0]], f"needs {' and '.join(missing)} too")
    return distributed.resolve(**values)  # a ValueError: named by its flag in _guarded


def _join(args, cluster: distributed.Cluster | None) -> bool:
    """Join ``cluster`` before JAX starts; whether several processes run."""
    try:
        return distributed.initialize(cluster, prog=f"bipedjax {args.command}")
    except RuntimeError as e:
        raise _Environment(str(e).replace("coordinator=", "--coordinator ", 1)) from None


def _run(args, prog: str) -> int:
    """The command, in this process or, with --coordinator (or SLURM), in several."""
    if args.command not in _MULTIPROCESS:
        return _guarded(args, prog, _COMMANDS[args.command])

    def command(a) -> int:
        cluster = _cluster(a)
        if cluster is not None and not os.environ.get(supervisor.SUPERVISED):
            return supervisor.supervise(a.argv, prog)  # native crashes: one line, status 1
        if not _join(a, cluster):
            return _COMMANDS[a.command](a)
        if not distributed.is_main():  # lend the devices to process 0's driver calls
            return distributed.serve()
        with distributed.lead() as set_status:
            status = _guarded(a, prog, _COMMANDS[a.command])
            set_status(status)
            return status

    return _guarded(args, prog, command)


#: What to lower when a command runs out of memory (the flags it has).
_MEMORY_HINTS = {
    "train": "use fewer --runs or a smaller --pop-size",
    "reproduce": "use fewer --runs or a smaller --pop-size",
    "sweep": "use fewer runs or a smaller pop_size in --grid",
    "design": "use fewer --runs or --starts",
    "robustness": "use fewer --threads or a smaller --chunk",
}


def _guarded(args, prog: str, command) -> int:
    def fail(status: int, text: str) -> int:
        lines = text.strip().splitlines() or ["?"]
        line = lines[0] + (" (...)" if len(lines) > 1 else "")
        print(f"{prog}: error: {line}", file=sys.stderr, flush=True)
        return status

    debug = bool(os.environ.get("BIPEDJAX_DEBUG"))
    try:
        return command(args)
    except ArgError as e:
        return fail(2, str(e))
    except files.WeightsError as e:
        return fail(2, f"WEIGHTS: {e}")
    except ValueError as e:
        err = from_value_error(e, args)
        if err is None and debug:
            raise
        return fail(2, str(err or e))
    except _Environment as e:
        return fail(1, str(e))
    except OSError as e:
        if debug:
            raise
        return fail(1, os_error_message(e, getattr(args, "out", None), args.command in _RESUMABLE))
    except MemoryError:
        return fail(
            1,
            "out of memory ("
            + _MEMORY_HINTS.get(
                args.command, "a smaller n_samples in --config, or a machine with more memory"
            )
            + ")",
        )
    except Exception as e:  # noqa: BLE001 - one line, never a traceback
        if debug:
            raise
        return fail(
            1,
            f"internal error: {type(e).__name__}: {e} (BIPEDJAX_DEBUG=1 shows the "
            "traceback; please report it)",
        )
