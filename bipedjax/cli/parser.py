"""The argument parser of the ``bipedjax`` command line: every subcommand and its flags
(docs/CLI.md). Parsing only: :mod:`bipedjax.cli.commands` runs them."""

from __future__ import annotations

import argparse
import difflib

from bipedjax import __version__
from bipedjax.optimizers.polish import DEFAULT_LEARNING_RATE
from bipedjax.runner.training import (
    ALGO_NAMES,
)

__all__ = ["build_parser"]


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (no usage block) and exit status 2, and, in a
    command's parser, an unknown ``--flag`` refused first, with the nearest flag named."""

    #: False for the top-level parser, whose arguments include its commands' flags.
    leaf = True

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")

    def parse_known_args(self, args=None, namespace=None):  # type: ignore[override]
        if self.leaf and args is not None:
            self._refuse_unknown_flags(list(args))
        return super().parse_known_args(args, namespace)

    def _refuse_unknown_flags(self, args: list[str]) -> None:
        """``--lamm 1``: "unrecognized argument --lamm; did you mean --lam?" before argparse
        would complain of the required flags it then misses. Unique prefixes pass (argparse
        reads them as the flag); ``--`` ends the flags."""
        flags = [s for a in self._actions for s in a.option_strings if s.startswith("--")]
        for token in args:
            if token == "--":
                return
            if not token.startswith("--"):
                continue
            name = token.split("=", 1)[0]
            if name in flags or any(f.startswith(name) for f in flags):
                continue  # a flag, or a prefix argparse reads (or calls ambiguous)
            near = difflib.get_close_matches(name, flags, n=1)
            hint = f"did you mean {near[0]}?" if near else f"see {self.prog} --help"
            self.error(f"unrecognized argument {name}; {hint}")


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
    parser.leaf = False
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
    t.add_argument(
        "--polish-lr",
        type=float,
        default=DEFAULT_LEARNING_RATE,
        help=f"Adam step size ({DEFAULT_LEARNING_RATE:g})",
    )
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
        "servo-playable candidate of lowest paper E (default: the last 30 %% of "
        "the budget walks the candidates through the MuJoCo 'select' battery)",
    )
    d.add_argument(
        "--no-physics",
        action="store_true",
        help="no physics search before the select stage (default: 20 %% of the budget "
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
        "continue an interrupted or finished design in DIR with the budget left "
        "(every setting but --budget-s must be the same, checked; a larger --budget-s "
        "gives it more time; a smaller one at least the time spent)",
    )
