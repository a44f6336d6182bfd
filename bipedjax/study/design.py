"""``design``: the best gait the project finds for a robot in a wall-clock budget.

The paper's E (eq. 11) in "fd" rewards chatter, so the search minimises E + P
(``Config.objective = "walk"``, :mod:`bipedjax.model.terms`: penalties on servo speeds and
foot lift, :data:`DESIGN_TERMS`) through the closed loop (MODEL.md §4-5), the NARX's two
fed-back real-ZMP inputs held at weight 0, from starts near the best constant gait, in the
phases of :data:`PHASES` (each a fraction of the budget): multi-start Adam on the weights;
Adam on a spline of each start's gait-parameter trajectory; distillation of that trajectory
into the network; Adam on the weights again with a proximal term toward it
(:mod:`bipedjax.study.trajectory`). Each run returns, of its starts' networks at the end of
the first phase and at the end, the one of lowest paper E among those a servo can play.
The select stage (the last :data:`SELECT_FRACTION` of the budget, ``select=True``) walks each
run's servo-playable candidates, best paper E first, through the MuJoCo battery
:func:`bipedjax.sim.battery.select_battery` and keeps, per run, the one of highest battery
success, then fewest falls, then lowest paper E; ``select=False`` is the choice by paper E alone.
Before it, the physics stage (:data:`PHYSICS_FRACTION` of the budget, ``physics``) moves each
run's lowest-E servo-playable candidate in MuJoCo (:mod:`bipedjax.study.physics_search`:
output-bias offsets and a scale on the time-varying part, fitness a batched battery plus the
paper's E above a target) and adds two candidates: its best, walked first, and its safe start
(the constant gait at the candidate's mean logits with the foot lift H at mid-range), walked
second, so a run keeps the search's best only where it walks the select battery at least as
well as that constant gait. The robot
gets :data:`DESIGN_DOUBLE_SUPPORT` where its config has no double support
(``double_support="auto"``).
Every number says which E it is: the paper's (``E``) or the optimised one (``objective``).
With ``plants=K`` the network and tune phases minimise instead the mean of E + P over K
perturbed plants (:mod:`bipedjax.model.plant`: masses, servo lag, ZMP-sensor offset and
delay; drawn by :func:`~bipedjax.model.plant.sample_plants` from the first run's seed), one
(M K)-row loop, and the feedback weights are trained too (from 0, the same starts).
The method and its files: docs/CLI.md, "design"; what it reaches: docs/DESIGN.md.
"""

from __future__ import annotations

import functools
import math
import os
import time
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from bipedjax.model import Config, closed_loop, objective_terms, robust_loop, rollout, sample_plants
from bipedjax.model.loop import loop_tables
from bipedjax.model.narx import layout
from bipedjax.optimizers import checkpoint as ckpt
from bipedjax.memory import check_fits
from bipedjax.runner import files
from bipedjax.runner.fingerprint import refuse_other_settings, versions
from bipedjax.runner.job import job
from bipedjax.runner.machine import machine_info
from bipedjax.sim import battery as battery_lib
from bipedjax.sim.mjcf import SimConfig, require_mujoco
from bipedjax.study import physics_search as phys
from bipedjax.study import trajectory as traj
from bipedjax.errors import ParamError
from bipedjax.study import walk
from bipedjax.study.analysis import best_constant_gait

__all__ = [
    "DESIGN_DOUBLE_SUPPORT",
    "DESIGN_TERMS",
    "PHYSICS_FRACTION",
    "SELECT_FORMAT",
    "SELECT_FRACTION",
    "SELECT_STEPS",
    "SPEED_HEADROOM_DEG_S",
    "STATE_FILES",
    "design",
    "design_config",
    "design_terms",
    "initial_weights",
]

#: A design's state in its folder (:func:`bipedjax.runner.job.job`).
STATE_FILES = ("results.json", "checkpoint.npz")

#: The penalties design switches on (cm^2 per unit^2; limits in cm); the speed term's limit
#: is the robot's servo speed less :data:`SPEED_HEADROOM_DEG_S` (:func:`design_terms`).
DESIGN_TERMS = dict(
    speed_weight=0.01, lift_tol=0.45, lift_weight=1e4, margin_tol=0.4, margin_weight=0.0
)
#: The objective pays for joint speeds above ``Config.speed_limit`` less this, deg/s.
SPEED_HEADROOM_DEG_S = 50.0
#: Adam's learning rate on the weights: cosine from LR[0] to LR[1] over the network phase.
LR = (0.03, 5e-4)
#: The phases of a run (:mod:`bipedjax.study.trajectory`) and the fraction of the budget at
#: which each ends: Adam on the weights, Adam on spline trajectories, distillation of the
#: trajectories into the networks, Adam on the weights with the proximal term.
PHASES = (("network", 0.30), ("trajectory", 0.42), ("distil", 0.47), ("tune", 1.0))
#: Spline coefficients per gait parameter; Adam's rates of the trajectory and distil phases;
#: the tune phase's rate (cosine from TUNE_LR[0] to [1]) and its proximal weight (per unit^2
#: of the bound-scaled parameters, summed over samples; linear from MU to 0 over its first half).
KNOTS, TRAJ_LR, DISTIL_LR, TUNE_LR, MU = 40, 1e-3, 3e-3, (3e-3, 5e-4), 100.0
#: Steps per chunk of the distil phase, in units of ``chunk`` (its steps are cheap: no loop).
DISTIL_CHUNKS = 10
RESULTS_FORMAT = "bipedjax.design/1"
#: With the select stage: format 1's fields plus each run's ``selection`` and the top-level
#: ``selection``; the run's gait is the one the battery chose.
SELECT_FORMAT = "bipedjax.design/2"
#: The select stage's share of the budget: the searching phases end at (1 - this) of it.
SELECT_FRACTION = 0.3
#: Steps of each walk of the selection battery.
SELECT_STEPS = 6
#: The physics search's share of the budget (:mod:`bipedjax.study.physics_search`), before
#: the select stage's: the searching phases end at (1 - this - SELECT_FRACTION) of it.
PHYSICS_FRACTION = 0.2
#: The double-support fraction design gives a robot whose config has none
#: (``double_support="auto"``): the robot the battery discriminates on (docs/ROBUSTNESS.md).
DESIGN_DOUBLE_SUPPORT = 0.4


def design_terms(config: Config, **terms: float) -> dict[str, float]:
    """The objective's terms for ``config``'s robot: ``speed_limit`` = its ``speed_limit``
    less :data:`SPEED_HEADROOM_DEG_S` (at least 0), then :data:`DESIGN_TERMS`, overridden by
    ``terms``."""
    return {
        "speed_limit": max(config.speed_limit - SPEED_HEADROOM_DEG_S, 0.0),
        **DESIGN_TERMS,
        **terms,
    }


def design_config(config: Config, **terms: float) -> Config:
    """``config`` with the walk objective and :func:`design_terms`."""
    return config.replace(objective="walk", **design_terms(config, **terms))


def _feedback_mask(config: Config) -> np.ndarray:
    """(D,) 0 on the weights of the two fed-back real-ZMP inputs (V rows 0, 1), else 1."""
    m = np.ones(config.dim, np.float32)
    m[layout(config.hidden).feedback] = 0.0
    return m


def initial_weights(key: jax.Array, n: int, config: Config, p0, scale: float = 1.0) -> jax.Array:
    """(n, D) starts: output biases at the logits of p0 (+ N(0, 0.2)), reference-input weights
    and hidden biases N(0, 0.5 scale), hidden-to-output weights N(0, 0.3 scale), feedback
    weights 0."""
    q, lay = config.hidden, layout(config.hidden)
    lo, hi = np.asarray(config.lo), np.asarray(config.hi)
    frac = np.clip((np.asarray(p0, np.float64) - lo) / (hi - lo), 0.05, 0.95)
    k_v, k_b, k_w, k_o = jax.random.split(key, 4)
    w = jnp.zeros((n, config.dim), jnp.float32)
    w = w.at[:, lay.reference].set(0.5 * scale * jax.random.normal(k_v, (n, 2 * q)))
    w = w.at[:, lay.b_h].set(0.5 * scale * jax.random.normal(k_b, (n, q)))
    w = w.at[:, lay.w].set(0.3 * scale * jax.random.normal(k_w, (n, 4 * q)))
    bias = np.log(frac / (1.0 - frac)).astype(np.float32)
    return w.at[:, lay.b_o].set(bias + 0.2 * jax.random.normal(k_o, (n, 4)))


@functools.partial(jax.jit, static_argnames="n_steps")
def _steps(w, state, lr, mu, target, mask, config, n_steps: int, plants=None, tables=None):
    """``n_steps`` Adam steps on sum(E + P + mu |u - target|^2) of the population w (M, D),
    u its gait parameters in bound units as the loop produced them (target (N, 4, M),
    :func:`bipedjax.study.trajectory.unit_error`); with ``plants`` (a Plant of rows (K,)),
    each term the mean over the K plants (u the executed parameters); ``tables``: the config's
    :func:`~bipedjax.model.loop.loop_tables` (None: computed inside the program)."""

    def loss(x):
        if plants is None:
            terms, (_, _, p_k, _) = closed_loop(x, config, keep=True, tables=tables)
            return jnp.sum(terms[:, 0] + mu * traj.unit_error(p_k, target, config))
        terms, (_, _, p_k, _) = robust_loop(x, config, plants, keep=True, tables=tables)
        k = terms.shape[1]
        err = traj.unit_error(p_k, jnp.repeat(target, k, axis=2), config)
        return jnp.sum(terms[:, :, 0] + mu * err.reshape(terms.shape[:2])) / k

    return traj.adam_steps(loss, w, state, lr, n_steps, mask)


def design(
    config: Config = Config(),
    *,
    runs: int = 10,
    budget_s: float = 300.0,
    seed: int = 0,
    starts: int = 8,
    chunk: int = 50,
    init_scale: float = 1.0,
    start=None,
    phases=None,
    plants: int = 0,
    out_dir: str | os.PathLike | None = None,
    resume: bool | str = False,
    overwrite: bool = False,
    simulate: bool | str = "auto",
    progress: Callable[[dict], Any] | None = None,
    log: Callable[[str], Any] | None = None,
    sim_config: SimConfig | None = None,
    select: bool | str = "auto",
    select_battery=None,
    nthread: int | None = None,
    physics: bool | str = "auto",
    double_support: float | str = "auto",
    **terms: float,
) -> dict[str, Any]:
    """Search the best walkable gait of ``config``'s robot (module docstring).

    Args:
      config: the robot and step (``objective`` is set to "walk" for the search).
      runs: independent runs (seeds ``seed .. seed + runs - 1``).
      budget_s: wall-clock seconds for the whole search, all runs together (compile included).
      seed: the first run's seed.
      starts: starts per run.
      chunk: Adam steps per compiled call (the budget is checked between chunks).
      init_scale: multiplies the spread of the starts' hidden weights.
      start: (4,) gait (S, H, h, n) the starts are centred on; None: the best constant gait
        of ``config`` (:func:`bipedjax.study.analysis.best_constant_gait`) with H = h_ref.
      phases: None (:data:`PHASES`), or 4 non-decreasing fractions of the search's budget
        (``budget_s``, or its first 1 - :data:`SELECT_FRACTION` with the select stage) at
        which the phases end, the last 1 (e.g. ``(1, 1, 1, 1)``: the network phase alone).
      plants: 0 (the planner's robot, feedback weights held at 0), or K >= 1: the network
        and tune phases minimise the mean E + P over K perturbed plants, feedback trained
        (module docstring).
      out_dir: where results.json, walk.json/.md, best_gait_joints.csv, figures and the
        checkpoint go (locked while written); None: nothing is written.
      resume: continue from ``out_dir``'s checkpoint (same fingerprint) with the budget left
        (True, "auto", False: as for :func:`bipedjax.runner.job.job` over
        :data:`STATE_FILES`). ``budget_s`` is not in the fingerprint: a resume may give
        another budget, at least the time already spent (or the budget it had, which it may
        have overspent); each stage then goes on to its share of the new budget, a stage that
        has ended reopening only while no later one has begun (:func:`_reopen`).
      overwrite: with ``resume=False``, delete an earlier design's :data:`STATE_FILES` first.
      simulate: the MuJoCo check of the walk cards (True, False, "auto").
      sim_config: its physics (default ``SimConfig()``; the robot is ``config``).
      progress: called after every chunk with a dict: elapsed_s, budget_s, steps (Adam
        steps of all phases), phase (its name) and best_objective (runs,), the lowest E + P
        of each run's networks; in the select stage, phase "select" and also walked (the
        candidates walked so far), candidates, success (runs,) the best battery success rate
        of each run so far (None where none was walked).
      select: the select stage (module docstring): True, False (today's choice by paper E,
        the whole budget searching) or "auto" (True where MuJoCo is installed).
      select_battery: its :class:`~bipedjax.sim.battery.Battery` (default: ``select``, seed 0,
        :data:`SELECT_STEPS` steps).
      nthread: threads of the MuJoCo stages' rollouts (default: the CPU count).
      physics: the physics search stage before the select stage (module docstring,
        :mod:`bipedjax.study.physics_search`; needs ``select``): True, False or "auto" (True
        where ``select`` is on).
      double_support: the double-support fraction of the robot design searches, checks and
        writes: a number in [0, 0.9], or "auto": ``config``'s own where it is not 0, else
        :data:`DESIGN_DOUBLE_SUPPORT` (``Config()``'s default stays 0, MODEL.md).
      log: one-line messages.
      **terms: overrides of :func:`design_terms` (``speed_limit`` and :data:`DESIGN_TERMS`).

    Returns:
      The results dict (also written to ``out_dir/results.json``).
    """
    for name, v, lo in (
        ("runs", runs, 1),
        ("starts", starts, 1),
        ("chunk", chunk, 1),
        ("seed", seed, 0),
        ("plants", plants, 0),
    ):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
            raise ParamError(name, v, f"must be an integer >= {lo}")
    if not (isinstance(budget_s, (int, float)) and math.isfinite(budget_s) and budget_s > 0):
        raise ParamError("budget_s", budget_s, "must be a number of seconds > 0")
    # runs x starts networks at once: refused before anything is allocated
    check_fits(
        config.dim, config.n_samples, runs=runs, pop_size=starts, names={"pop_size": "starts"}
    )
    allowed = list(design_terms(config))
    unknown = sorted(set(terms) - set(allowed))
    if unknown:
        raise ValueError(f"{unknown[0]}: unknown design term; allowed: {', '.join(allowed)}")
    ends = tuple(end for _, end in PHASES) if phases is None else phases
    if (
        not isinstance(ends, (tuple, list))
        or len(ends) != len(PHASES)
        or not all(isinstance(e, (int, float)) and 0.0 <= e <= 1.0 for e in ends)
        or list(ends) != sorted(ends)
        or ends[-1] != 1.0
    ):
        raise ParamError(
            "phases",
            phases,
            f"must be {len(PHASES)} non-decreasing fractions in [0, 1], the last 1",
        )
    if select not in (True, False, "auto"):
        raise ParamError("select", select, "allowed True, False or 'auto'")
    if physics not in (True, False, "auto"):
        raise ParamError("physics", physics, "allowed True, False or 'auto'")
    if double_support == "auto":
        config = (
            config
            if config.double_support > 0
            else config.replace(double_support=DESIGN_DOUBLE_SUPPORT)
        )
    elif (
        isinstance(double_support, bool)
        or not isinstance(double_support, (int, float))
        or not 0.0 <= double_support <= 0.9
    ):
        raise ParamError("double_support", double_support, "allowed 'auto' or a number in [0, 0.9]")
    else:
        config = config.replace(double_support=float(double_support))
    if select == "auto":
        try:
            require_mujoco()
            select = True
        except Exception:  # noqa: BLE001 - no MuJoCo: today's choice by paper E
            select = False
    bat = None
    if select:
        bat = select_battery or battery_lib.select_battery(0, SELECT_STEPS)
        if not isinstance(bat, battery_lib.Battery) or not bat.episodes:
            raise ValueError(f"select_battery={bat!r:.60}: allowed a non-empty Battery")
    if physics is True and not select:
        raise ValueError(
            "physics=True: needs the select stage (select True or 'auto' with MuJoCo installed)"
        )
    physics = bool(select) if physics == "auto" else physics
    cfg = design_config(config, **terms)  # validates the terms
    paper = config.replace(objective="paper")
    with job(out_dir, STATE_FILES, resume=resume, overwrite=overwrite, log=log) as out:
        return _design(
            cfg,
            paper,
            runs,
            budget_s,
            seed,
            starts,
            chunk,
            init_scale,
            start,
            tuple(float(e) for e in ends),
            out,
            resume,
            (simulate, sim_config or SimConfig()),
            progress,
            log,
            (bat, nthread, physics),
            plants,
        )


class _Search(NamedTuple):
    """What a design carries from chunk to chunk (and checkpoints); M = runs x starts."""

    w: jax.Array  # (M, D) the networks
    w_state: Any  # Adam's state of w
    coef: jax.Array  # (M, KNOTS, 4) spline coefficients (trajectory phase)
    coef_state: Any  # Adam's state of coef
    target: jax.Array  # (N, 4, M) distilled trajectories in bound units (distil, tune)
    kept: jax.Array  # (M, D) the networks at the end of the network phase


def _cosine(lr, g):
    return lr[1] + 0.5 * (lr[0] - lr[1]) * (1.0 + math.cos(math.pi * min(max(g, 0.0), 1.0)))


def _enter(name: str, s: _Search, basis, cfg) -> _Search:
    """The search as the phase ``name`` starts it."""
    if name == "trajectory":
        coef = traj.spline_fit(traj.network_params(s.w, cfg), np.asarray(basis), cfg)
        return s._replace(coef=coef, coef_state=traj.rate_adam().init(coef), kept=s.w)
    if name == "distil":
        return s._replace(
            target=traj.spline_units(s.coef, basis), w_state=traj.rate_adam().init(s.w)
        )
    return s._replace(w_state=traj.rate_adam().init(s.w))  # "tune"


def _advance(
    name: str, s: _Search, g: float, basis, mask, cfg, chunk: int, plants=None
) -> tuple[_Search, int]:
    """One chunk of phase ``name``, ``g`` in [0, 1] the fraction of the phase spent; (s, steps);
    ``plants`` None or the Plant rows (K,) of the network and tune phases."""
    if name == "network":
        w, st = _steps(
            s.w,
            s.w_state,
            jnp.float32(_cosine(LR, g)),
            jnp.float32(0.0),
            s.target,
            mask,
            cfg,
            chunk,
            plants,
            loop_tables(cfg),
        )
        return s._replace(w=w, w_state=st), chunk
    if name == "trajectory":
        c, st = traj.trajectory_steps(
            s.coef, s.coef_state, basis, jnp.float32(TRAJ_LR), cfg, chunk, loop_tables(cfg)
        )
        return s._replace(coef=c, coef_state=st), chunk
    if name == "distil":
        n = chunk * DISTIL_CHUNKS
        w, st = traj.distil_steps(s.w, s.w_state, s.target, jnp.float32(DISTIL_LR), mask, cfg, n)
        return s._replace(w=w, w_state=st), n
    mu = MU * max(0.0, 1.0 - 2.0 * g)
    w, st = _steps(
        s.w,
        s.w_state,
        jnp.float32(_cosine(TUNE_LR, g)),
        jnp.float32(mu),
        s.target,
        mask,
        cfg,
        chunk,
        plants,
        loop_tables(cfg),
    )
    return s._replace(w=w, w_state=st), chunk


def _design(
    cfg,
    paper,
    runs,
    budget_s,
    seed,
    starts,
    chunk,
    init_scale,
    start,
    ends,
    out,
    resume,
    simulate,
    progress,
    log,
    sel,
    plants=0,
):
    say = log or (lambda s: None)
    t0 = time.perf_counter()
    bat, nthread, physics = sel
    fp = files.jsonable(
        {
            "command": "design",
            "config": cfg.to_dict(),
            "runs": runs,
            "seeds": list(range(seed, seed + runs)),
            "starts": starts,
            "init_scale": float(init_scale),
            "lr": list(LR),
            "phases": list(ends),
            "knots": KNOTS,
            "rates": [TRAJ_LR, DISTIL_LR, *TUNE_LR],
            "mu": MU,
            **versions(),
            **({"robust_plants": plants} if plants else {}),
        }
    )
    if bat is not None:  # absent without the stage: a --no-select fingerprint is today's
        fp["select"] = files.jsonable(
            {
                "battery": bat.to_dict(),
                "fraction": SELECT_FRACTION,
                "sim_config": simulate[1].to_dict(),
            }
        )
    if physics:
        fp["physics"] = files.jsonable(phys.settings(PHYSICS_FRACTION))
    # the searching phases' budget: all of it, or all but the MuJoCo stages' shares
    search_budget = budget_s * (
        1.0 - (SELECT_FRACTION if bat is not None else 0.0) - (PHYSICS_FRACTION if physics else 0.0)
    )
    ck = None if out is None else os.path.join(out, "checkpoint.npz")
    mask = jnp.asarray(np.ones(cfg.dim, np.float32) if plants else _feedback_mask(cfg))
    plant_set = sample_plants(seed, plants) if plants else None
    basis = jnp.asarray(traj.bspline_basis(cfg.n_samples, KNOTS), jnp.float32)
    n = runs * starts
    w_like = jax.ShapeDtypeStruct((n, cfg.dim), jnp.float32)
    c_like = jax.ShapeDtypeStruct((n, KNOTS, 4), jnp.float32)
    like = _Search(
        w_like,
        jax.eval_shape(traj.rate_adam().init, w_like),
        c_like,
        jax.eval_shape(traj.rate_adam().init, c_like),
        jax.ShapeDtypeStruct((cfg.n_samples, 4, n), jnp.float32),
        w_like,
    )
    searched, selected, physics_state = False, {}, None
    finished = None if out is None else os.path.join(out, "results.json")
    if resume and finished is not None and os.path.exists(finished):  # nothing to run or write
        saved = files.read_json(finished)
        if (
            isinstance(saved, dict)
            and _without_budget(saved.get("fingerprint")) == fp
            and saved.get("budget_s") == float(budget_s)
        ):
            say(f"design: {finished} is finished with these settings; nothing to run")
            return saved
    if resume and ck is not None and os.path.exists(ck):
        meta = ckpt.load_meta(ck)
        saved_fp = meta.get("fingerprint")
        refuse_other_settings(ck, _without_budget(saved_fp), fp, "refusing to mix them")
        search = jax.tree.map(jnp.asarray, _Search(*ckpt.load(ck, tuple(like))))
        steps, spent = int(meta["steps"]), float(meta["elapsed_s"])
        old_budget = float(meta.get("budget_s", (saved_fp or {}).get("budget_s", budget_s)))
        least = min(old_budget, spent)  # its own budget always resumes (it may be overspent)
        if budget_s < least:
            raise ParamError(
                "budget_s",
                budget_s,
                f"must be >= {least:.1f}: {ck} has spent {spent:.1f} s of its budget of "
                f"{old_budget:.1f} s (a resumed design's budget can grow, not shrink below the "
                "time spent)",
            )
        phase, in_phase, log_ = int(meta["phase"]), int(meta["phase_chunks"]), meta["phase_log"]
        p0 = np.asarray(meta["p0"])
        searched, selected = bool(meta.get("searched", False)), dict(meta.get("selected", {}))
        physics_state = meta.get("physics")
        if budget_s != old_budget:
            searched, physics_state = _reopen(
                budget_s, spent, searched, physics_state, selected, search_budget
            )
            say(f"design: the budget changes from {old_budget:.0f} s to {budget_s:.0f} s")
        where = (
            f"the select stage, {len(selected)} candidate(s) walked"
            if searched
            else f"step {steps} ({PHASES[phase][0]} phase)"
        )
        say(f"design: resuming at {where}, {spent:.0f} s of {budget_s:.0f} s spent")
    else:
        if start is None:
            const = best_constant_gait(paper)
            p0 = np.array(const.p, np.float64)
            p0[1] = np.clip(paper.h_ref, paper.lo[1], paper.hi[1])
            near = (
                f"the best constant gait p = {np.round(p0, 3).tolist()} "
                f"(its E {const.energy:.1f} cm^2)"
            )
        else:
            p0 = np.asarray(start, np.float64)
            if p0.shape != (4,) or not np.all((p0 > paper.lo) & (p0 < paper.hi)):
                raise ParamError(
                    "start",
                    start,
                    "must be 4 numbers (S, H, h, n) strictly inside "
                    f"lo = {list(paper.lo)}, hi = {list(paper.hi)}",
                )
            near = f"p = {p0.tolist()}"
        keys = [jax.random.PRNGKey(s) for s in range(seed, seed + runs)]
        w = jnp.concatenate([initial_weights(k, starts, cfg, p0, init_scale) for k in keys])
        coef = jnp.zeros(c_like.shape, jnp.float32)
        search = _Search(
            w,
            traj.rate_adam().init(w),
            coef,
            traj.rate_adam().init(coef),
            jnp.zeros(like.target.shape, jnp.float32),
            w,
        )
        steps, spent, phase, in_phase = 0, 0.0, 0, 0
        log_ = [{"phase": PHASES[0][0], "from_step": 0, "from_s": 0.0}]
        say(
            f"design: {runs} run(s) x {starts} starts, {budget_s:.0f} s; start near {near}; "
            "compiling"
        )

    def save_search(elapsed: float, **later) -> None:
        """Checkpoint the search where it is, ``elapsed`` s spent (``later``: the stages after
        it, once it has ended)."""
        if ck is not None:
            meta = {
                "fingerprint": fp,
                "steps": steps,
                "elapsed_s": elapsed,
                "budget_s": float(budget_s),
                "p0": p0.tolist(),
                "phase": phase,
                "phase_chunks": in_phase,
                "phase_log": log_,
            }
            ckpt.save(ck, tuple(jax.device_get(search)), {**meta, **later})

    while not searched:  # >= one chunk per phase reached; stop at the chunk crossing the budget
        frac = min((spent + time.perf_counter() - t0) / search_budget, 1.0)
        if in_phase and phase + 1 < len(PHASES) and frac >= ends[phase]:
            phase, in_phase = phase + 1, 0
            search = _enter(PHASES[phase][0], search, basis, cfg)
            log_.append(
                {"phase": PHASES[phase][0], "from_step": steps, "from_s": frac * search_budget}
            )
        begin = ends[phase - 1] if phase else 0.0
        g = (frac - begin) / max(ends[phase] - begin, 1e-9)
        search, done = _advance(PHASES[phase][0], search, g, basis, mask, cfg, chunk, plant_set)
        jax.block_until_ready(search)
        steps, in_phase = steps + done, in_phase + 1
        elapsed = spent + time.perf_counter() - t0
        save_search(elapsed)
        if progress is not None:
            e = np.asarray(objective_terms(search.w, cfg))[:, 0].reshape(runs, starts)
            progress(
                {
                    "elapsed_s": elapsed,
                    "budget_s": budget_s,
                    "steps": steps,
                    "phase": PHASES[phase][0],
                    "best_objective": e.min(1),
                }
            )
        if time.perf_counter() - t0 >= search_budget - spent:
            break

    held = {"physics": physics_state}

    def checkpoint_selection(done: dict, physics_now: dict | None = None) -> None:
        """Checkpoint the search as it ended, the physics stage's state, the walked ones."""
        if physics_now is not None:
            held["physics"] = physics_now
        save_search(
            spent + time.perf_counter() - t0,
            searched=True,
            selected=done,
            physics=held["physics"],
        )

    # each start's candidates: its network now and, once the phases after it ran, at the end
    # of the network phase
    kept = [search.kept] if len(log_) > 1 else []
    cand = np.concatenate(
        [np.asarray(x).reshape(runs, starts, -1) for x in [search.w, *kept]], axis=1
    )
    sel = None
    if bat is not None:
        checkpoint_selection(selected)
        sel = (bat, nthread, selected, checkpoint_selection, progress, (held if physics else None))
    return _finish(
        cand,
        cfg,
        paper,
        runs,
        starts,
        steps,
        budget_s,
        spent,
        t0,
        fp,
        out,
        simulate,
        p0,
        log_,
        say,
        sel,
    )


def _walk_candidates(
    todo,
    rolls,
    paper,
    bat,
    sim_config,
    nthread,
    done,
    save,
    progress,
    budget_s,
    spent,
    t0,
    steps,
    obj,
    say,
    prior=None,
):
    """The select stage: walk ``todo`` (rounds of (run, candidate) pairs, each run's next best
    by paper E) through ``bat``, round by round, while the budget's estimate allows (the first
    round always, unless ``prior``, an estimate of the seconds per candidate from an earlier
    stage, says it does not fit: then as many of it as fit); fills ``done`` {"r:i": measures}
    and checkpoints it after every round. Returns the stage's record (time per candidate,
    walked, skipped)."""
    from bipedjax.sim import batch
    from bipedjax.study.robustness import summarize

    eps = list(bat.episodes)
    n_all = sum(map(len, todo))
    note, t_stage = None, time.perf_counter()
    for k, rnd in enumerate(todo):
        rnd = [(r, i) for r, i in rnd if f"{r}:{i}" not in done]
        if not rnd:
            continue
        per = _per_candidate(done) or prior
        left = budget_s - (spent + time.perf_counter() - t0)
        if (k > 0 or prior is not None) and per is not None and per * len(rnd) > left:
            fit = max(int(left // per), 0) if per > 0 else len(rnd)
            note = (
                f"the budget left ({max(left, 0.0):.2f} s) covers {fit} more candidate(s) at "
                f"{per:.2f} s each; the others were not walked (each run's best by paper E "
                "first)"
            )
            rnd = rnd[:fit]
        t1 = time.perf_counter()  # the round's candidates x episodes: one batched rollout
        walks = (
            batch.run_gaits([rolls[r][i] for r, i in rnd], paper, eps, sim_config, nthread=nthread)
            if rnd
            else []
        )
        each = (time.perf_counter() - t1) / max(len(rnd), 1)
        for (r, i), ms in zip(rnd, walks):
            if ms is None:  # non-finite trajectory: it cannot walk
                ms = [{"success": False, "fell": True, "foot_rotated": False} for _ in eps]
            done[f"{r}:{i}"] = files.jsonable(
                {
                    "success": int(sum(bool(m["success"]) for m in ms)),
                    "fell": int(sum(bool(m["fell"]) for m in ms)),
                    "episodes": len(ms),
                    "walk_s": each,
                    "summary": summarize(eps, ms) if all("drift_cm" in m for m in ms) else None,
                }
            )
        save(done)
        if progress is not None and rnd:
            rate = lambda r: [
                done[x]["success"] / done[x]["episodes"]  # noqa: E731
                for x in done
                if x.split(":")[0] == str(r)
            ]
            progress(
                {
                    "elapsed_s": spent + time.perf_counter() - t0,
                    "budget_s": budget_s,
                    "steps": steps,
                    "phase": "select",
                    "best_objective": obj[:, :, 0].min(1),
                    "walked": len(done),
                    "candidates": n_all,
                    "success": [max(rate(r), default=None) for r in range(len(rolls))],
                }
            )
        if note is not None:
            break
    if note is not None:
        say(f"design: select: {note}")
    return {
        "s_per_candidate": _per_candidate(done),
        "walked": len(done),
        "candidates": n_all,
        "stage_s": time.perf_counter() - t_stage,
        "note": note,
    }


def _distinct(idx: list[int], w: np.ndarray) -> list[int]:
    """``idx`` without the candidates whose weights equal an earlier one's (the same gait)."""
    out: list[int] = []
    for i in idx:
        if not any(np.array_equal(w[i], w[j]) for j in out):
            out.append(i)
    return out


def _per_candidate(done: dict) -> float | None:
    """Mean wall seconds of the battery per walked candidate (None before the first)."""
    return float(np.mean([m["walk_s"] for m in done.values()])) if done else None


def _finish(
    cand,
    cfg,
    paper,
    runs,
    starts,
    steps,
    budget_s,
    spent,
    t0,
    fp,
    out,
    simulate,
    p0,
    phase_log,
    say,
    sel=None,
):
    """Results: per run, the candidate (of cand (runs, starts or 2 starts, D)) of lowest paper E
    among those a servo can play (else of lowest E + P), with its walk card; ``simulate`` is
    (walk_card's simulate, the SimConfig). With ``sel`` (the battery, nthread, the walked
    candidates, their checkpoint, progress), the feasible ones are walked through the battery
    and the choice is by success, falls, then paper E (module docstring)."""
    simulate, sim_config = simulate
    flat = cand.reshape(-1, cand.shape[-1])
    obj = np.asarray(objective_terms(flat, cfg), np.float64).reshape(runs, -1, 3)
    pap = np.asarray(objective_terms(flat, paper), np.float64).reshape(runs, -1, 3)
    rolls, oks, firsts = [], [], []
    for r in range(runs):
        rolls.append([rollout(x, paper) for x in cand[r]])
        rows = [walk.walk_card(x, paper, simulate=False, roll=o) for x, o in zip(cand[r], rolls[r])]
        ok = np.array([_servo_ok(c, paper) for c in rows])
        score = np.where(ok, pap[r, :, 0], np.inf) if ok.any() else obj[r, :, 0]
        oks.append(ok)
        firsts.append(int(np.argmin(score)))
    stage, phys_rec, phys_idx = None, None, None
    if sel is not None and sel[5] is not None:  # the physics search: two more candidates a run
        phys_idx = cand.shape[1]  # its best; phys_idx + 1: its safe start
        cand, phys_rec = _physics_stage(
            cand,
            firsts,
            cfg,
            paper,
            sel,
            sim_config,
            budget_s,
            spent,
            t0,
            steps,
            obj,
            say,
            fp["seeds"][0],
        )
        new = cand[:, phys_idx:].reshape(-1, cand.shape[2])  # (runs x 2, D)
        o2 = np.asarray(objective_terms(new, cfg), np.float64).reshape(runs, 2, -1)
        p2 = np.asarray(objective_terms(new, paper), np.float64).reshape(runs, 2, -1)
        obj, pap = np.concatenate([obj, o2], 1), np.concatenate([pap, p2], 1)
        for r in range(runs):
            for x in cand[r, phys_idx:]:
                rolls[r].append(rollout(x, paper))
                card = walk.walk_card(x, paper, simulate=False, roll=rolls[r][-1])
                oks[r] = np.append(oks[r], _servo_ok(card, paper))
    if sel is not None:
        bat, nthread, done, save, progress = sel[:5]
        # rounds: each run's physics-search best and then its safe start (where a servo can
        # play them), then its feasible candidates by paper E (the fallback alone where none is)
        first = [] if phys_idx is None else [phys_idx, phys_idx + 1]
        order = [
            _distinct(
                [j for j in first if oks[r][j]]
                + [
                    int(i)
                    for i in np.argsort(pap[r, :, 0], kind="stable")
                    if oks[r][i] and i not in first
                ]
                or [firsts[r]],
                cand[r],
            )
            for r in range(runs)
        ]
        todo = [
            [(r, order[r][k]) for r in range(runs) if k < len(order[r])]
            for k in range(max(map(len, order)))
        ]
        t_sel = spent + time.perf_counter() - t0
        say(
            f"design: select: {sum(map(len, order))} candidate(s) of {runs} run(s) through the "
            f"'{bat.name}' battery ({len(bat.episodes)} episodes), {budget_s - t_sel:.0f} s left"
        )
        prior = None
        if phys_rec is not None and phys_rec["state"].get("s_per_candidate"):
            prior = phys_rec["state"]["s_per_candidate"] * (
                _physics_steps(bat, paper, sim_config)
                / _physics_steps(phys.search_battery(), paper, sim_config)
            )
        stage = _walk_candidates(
            todo,
            rolls,
            paper,
            bat,
            sim_config,
            nthread,
            done,
            save,
            progress,
            budget_s,
            spent,
            t0,
            steps,
            obj,
            say,
            prior,
        )
        stage["started_s"] = t_sel
    out_runs, cards, best, keys = [], {}, [], []
    for r in range(runs):
        i = firsts[r]
        choice = None
        if sel is not None:
            walked = [j for j in order[r] if f"{r}:{j}" in done]

            def key(j, r=r):  # highest success rate, fewest falls, lowest paper E
                m = done[f"{r}:{j}"]
                return (-m["success"] / m["episodes"], m["fell"], pap[r, j, 0])

            if walked:
                i = min(walked, key=key)
            elif phys_idx is not None and oks[r][phys_idx]:  # none walked: the physics search's
                i = phys_idx
            choice = _selection_table(
                r, i, order[r], walked, done, pap, obj, starts, oks[r], phys_idx
            )
        best.append(rolls[r][i])  # the run's chosen gait, for the files
        card = cards[f"run {r + 1}"] = walk.walk_card(
            cand[r, i], paper, simulate=simulate, sim_config=sim_config, roll=rolls[r][i]
        )
        m = None if choice is None else done.get(f"{r}:{i}")
        if m is not None and m.get("summary") is not None:
            walk.add_robustness(card, m["summary"])
        row = {
            "run": r + 1,
            "seed": fp["seeds"][r],
            **_origin(i, starts, phys_idx),
            "feasible_starts": int(oks[r][:starts].sum()),
            "best_fitness": float(pap[r, i, 0]),
            "E1": float(pap[r, i, 1]),
            "E2": float(pap[r, i, 2]),
            "objective": float(obj[r, i, 0]),
            "best_weights": cand[r, i].tolist(),
            "walk": {k: v for k, v in card.items() if k != "samples"},
        }
        if phys_rec is not None:
            row["physics"] = {
                k: phys_rec["state"][k][r]
                for k in ("best_x", "best_f", "best_success", "best_E", "centers")
            }
            row["physics"]["base_candidate"] = int(firsts[r])
        if choice is not None:
            row["selection"] = choice
            keys.append(
                (-choice["success_rate"] if m else 0.0, m["fell"] if m else 0, float(pap[r, i, 0]))
            )
        else:
            keys.append((float(pap[r, i, 0]),))
        out_runs.append(row)
    order_runs = (
        np.argsort([o["best_fitness"] for o in out_runs])
        if sel is None
        else sorted(range(runs), key=lambda r: keys[r])
    )
    e_meaning = {
        "best_fitness": "the paper's E (eq. 11), cm^2",
        "objective": "E + P, the design objective, cm^2",
    }
    extra = {}
    if sel is not None:
        e_meaning.update(
            {
                "selection.table[].E": "the paper's E (eq. 11) of the candidate, cm^2",
                "selection.table[].objective": "E + P of the candidate, cm^2",
                "selection.table[].success_rate": "fraction of the selection battery's MuJoCo "
                "episodes walked with success (no fall, no foot "
                "rotation, >= 90 % of the distance); not an E",
            }
        )
        if phys_rec is not None:
            e_meaning["physics.best_E"] = "the paper's E (eq. 11) of the physics search's best"
            e_meaning["physics.best_f"] = (
                "the physics search's fitness: mean episode loss on "
                "its battery + E_WEIGHT max(0, E / E_target - 1); "
                "not an E"
            )
            extra["physics"] = {k: v for k, v in phys_rec.items() if k != "state"}
            extra["physics"].update(
                {
                    k: phys_rec["state"][k]
                    for k in (
                        "rounds",
                        "generations",
                        "evaluations",
                        "wall_s",
                        "s_per_candidate",
                        "history",
                        "evaluated",
                    )
                }
            )
        extra["selection"] = {
            "battery": bat.to_dict(),
            "fraction": SELECT_FRACTION,
            "search_budget_s": budget_s * (1.0 - SELECT_FRACTION),
            "rule": "per run, of its walked servo-playable candidates (the physics search's "
            "first where it ran): highest battery success rate, then fewest falls, "
            "then lowest paper E; best_run by the same key",
            **stage,
            "wall_s_end": spent + time.perf_counter() - t0,
        }
    results = files.jsonable(
        {
            "format": RESULTS_FORMAT if sel is None else SELECT_FORMAT,
            "command": "design",
            "fingerprint": fp,
            "config": paper.to_dict(),
            "objective_config": cfg.to_dict(),
            "method": {
                "search": (
                    "multi-start Adam on E + P with the feedback weights held at 0, "
                    if not fp.get("robust_plants")
                    else f"multi-start Adam on the mean E + P over {fp['robust_plants']} "
                    "perturbed plants (bipedjax.model.plant), feedback weights "
                    "trained, "
                )
                + "a spline-trajectory phase distilled back into the networks, "
                "then Adam with a decaying proximal term (bipedjax.study.trajectory)",
                "starts": starts,
                "init_scale": fp["init_scale"],
                "lr": list(LR),
                "phases": [[name, end] for (name, _), end in zip(PHASES, fp["phases"])],
                "knots": KNOTS,
                "rates": {"trajectory": TRAJ_LR, "distil": DISTIL_LR, "tune": list(TUNE_LR)},
                "mu": MU,
                "terms": {k: getattr(cfg, k) for k in design_terms(cfg)},
                "start_near": np.round(p0, 6).tolist(),
            },
            "budget_s": float(budget_s),
            "wall_s": spent + time.perf_counter() - t0,
            "steps_done": steps,
            "phase_log": phase_log,
            "E_meaning": e_meaning,
            "runs": out_runs,
            "best_run": int(order_runs[0]) + 1,  # 1..R
            "best_index": int(order_runs[0]),  # into runs
            **extra,
            "sim_config": sim_config.to_dict(),
            "machine": machine_info(),
        }
    )
    if out is not None:
        _write(out, results, cards, best[int(order_runs[0])], paper, say)
    return results


def _without_budget(fingerprint: Any) -> Any:
    """A saved fingerprint without ``budget_s`` (earlier versions kept the budget in it; it
    is now the checkpoint's and results' own field, as it may grow on resume)."""
    if not isinstance(fingerprint, dict):
        return fingerprint
    return {k: v for k, v in fingerprint.items() if k != "budget_s"}


def _reopen(
    budget_s: float,
    spent: float,
    searched: bool,
    physics_state: dict | None,
    selected: dict,
    search_budget: float,
) -> tuple[bool, dict | None]:
    """What a resume with another budget continues: (searched, physics_state) as it goes on.

    A stage that has ended reopens for the new budget's share of it, unless a later stage
    has begun (its work rests on what the earlier one chose): the kinematic search while
    the physics search has not started and no candidate was walked, and the time spent is
    below the search's share; the physics search while no candidate was walked and the time
    spent is below the stages' share before the select stage. The select stage always goes
    on with the budget left.
    """
    if not selected and searched and physics_state is None and spent < search_budget:
        searched = False
    if (
        not selected
        and physics_state is not None
        and physics_state.get("done")
        and spent < budget_s * (1.0 - SELECT_FRACTION)
    ):
        physics_state = {**physics_state, "done": False}
    return searched, physics_state


def _physics_steps(bat, config: Config, sim_config: SimConfig) -> float:
    """Simulated seconds of a battery's walks (settling, steps, hold): its cost's measure."""
    return float(
        sum(
            e.steps * config.t_cycle + sim_config.settle_time + sim_config.hold_time
            for e in bat.episodes
        )
    )


_servo_ok = phys.playable  # a walk card's gait a servo can play


def _origin(j: int, starts: int, phys_idx: int | None) -> dict[str, Any]:
    """Where candidate j comes from: its start and phase ("physics": the physics search's
    best, "physics start": its safe start; start None)."""
    if phys_idx is not None and j == phys_idx:
        return {"start": None, "from_phase": "physics"}
    if phys_idx is not None and j == phys_idx + 1:
        return {"start": None, "from_phase": "physics start"}
    return {"start": int(j % starts), "from_phase": "final" if j < starts else PHASES[0][0]}


def _physics_stage(
    cand, firsts, cfg, paper, sel, sim_config, budget_s, spent, t0, steps, obj, say, seed
):
    """The physics search (:mod:`bipedjax.study.physics_search`) from each run's candidate
    ``firsts[r]`` until the select stage's share of the budget; resumable from ``sel``'s
    held state. Returns (cand with the search's best and its safe start appended
    (runs, C + 2, D), record)."""
    bat, nthread, done, save, progress, held = sel
    runs = cand.shape[0]
    bases = np.stack([cand[r, firsts[r]] for r in range(runs)])
    state = held.get("physics")
    e_const = best_constant_gait(paper).energy
    e_target = phys.E_TARGET_FRACTION * e_const
    t_in = spent + time.perf_counter() - t0
    left = budget_s * (1.0 - SELECT_FRACTION) - t_in
    if state is None or not state.get("done"):
        say(
            f"design: physics: {runs} run(s) x {phys.POPULATION} candidates a generation "
            f"through the '{phys.search_battery().name}' battery, {max(left, 0.0):.0f} s; paper "
            f"E target {e_target:.1f} cm^2"
        )

        def report(p):
            if progress is not None:
                progress(
                    {
                        **p,
                        "elapsed_s": spent + time.perf_counter() - t0,
                        "budget_s": budget_s,
                        "steps": steps,
                        "phase": "physics",
                        "best_objective": obj[:, :, 0].min(1),
                    }
                )

        state = phys.physics_search(
            bases,
            paper,
            e_target=e_target,
            budget_s=max(left, 0.0),
            seed=int(seed),
            sim_config=sim_config,
            nthread=nthread,
            state=state,
            save=lambda st: save(done, st),
            progress=report,
        )
        state["done"] = True
        save(done, state)
    best = phys.best_weights(bases, state, paper)
    safe = phys.safe_start_weights(bases, state, paper)
    rec = {
        "battery": phys.search_battery().to_dict(),
        "e_target": e_target,
        "e_constant_gait": e_const,
        **phys.settings(PHYSICS_FRACTION),
        "started_s": t_in,
        "state": state,
    }
    return np.concatenate([cand, best[:, None], safe[:, None]], axis=1), rec


def _selection_table(r, chosen, order, walked, done, pap, obj, starts, ok, phys_idx=None):
    """Run r's selection: a row per candidate (in walking order), the chosen one and why."""
    table = []
    for j in order:
        m = done.get(f"{r}:{j}")
        table.append(
            {
                "candidate": int(j),
                **_origin(j, starts, phys_idx),
                "servo_playable": bool(ok[j]),
                "E": float(pap[r, j, 0]),
                "objective": float(obj[r, j, 0]),
                "walked": m is not None,
                "success": None if m is None else m["success"],
                "falls": None if m is None else m["fell"],
                "episodes": None if m is None else m["episodes"],
                "success_rate": None if m is None else m["success"] / m["episodes"],
            }
        )
    m = done.get(f"{r}:{chosen}")
    lowest = min(order, key=lambda j: pap[r, j, 0]) if order else chosen
    if m is None:
        why = (
            "no candidate was walked: the physics search's best"
            if phys_idx is not None and chosen == phys_idx
            else "no candidate was walked: the lowest paper E a servo can play"
        )
    else:
        why = (
            f"highest battery success ({m['success']}/{m['episodes']}), then fewest falls "
            f"({m['fell']}), then lowest paper E, of {len(walked)} walked of {len(order)} "
            "candidate(s)"
        )
        why += (
            "; it is also the lowest paper E"
            if chosen == lowest
            else f"; the lowest paper E (candidate {lowest}, E {pap[r, lowest, 0]:.2f}) "
            "walked worse"
            if f"{r}:{lowest}" in done
            else ""
        )
    return {
        "table": table,
        "chosen": int(chosen),
        "why": why,
        "success_rate": None if m is None else m["success"] / m["episodes"],
        "falls": None if m is None else m["fell"],
    }


def _write(out, results, cards, roll, paper, say):
    from bipedjax import plots

    files.atomic_write_json(os.path.join(out, "results.json"), results)
    walk.write_walk(cards, out)
    walk.write_gait_csv(roll, os.path.join(out, "best_gait_joints.csv"), paper)
    plots.save_all(roll, paper, out)
    best = cards[f"run {results['best_run']}"]
    played = walk.sim_result(best)
    if played is not None:
        say(
            f"design: MuJoCo check of the best gait: fell={played['fell']}, "
            f"distance {played['distance_cm']:.1f} of {played['distance_nominal_cm']:.1f} cm"
        )
    say(
        f"design: wrote {out}/results.json, walk.json, walk.md, best_gait_joints.csv/.json and "
        "figures"
    )
