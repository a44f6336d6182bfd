"""Physics in the loop: a search whose fitness is a MuJoCo battery, for ``design``.

The kinematic model's E (eq. 11) rewards tracking the reference ZMP; it does not see a
support foot that rotates about its edge, a slip, or a push. This stage moves each run's
network in a low-dimensional subspace (:func:`subspace_weights`): the four output biases
(constant offsets of the logits of S, H, h, n, eq. 5-6's output layer) and a scale on the
hidden-to-output weights (the network's time-varying part), so

    w(x) = w_base with W_out -> x[4] W_out and b_out -> b_out + x[:4],

which holds the run's candidate (x = (0, 0, 0, 0, 1)) and the zero weights
(x = (-b_out, 0)) in one family. A separable evolution strategy (mean and one step size per
coordinate, rank-weighted recombination of the better half, the best point ever kept) per
run, all runs' populations walked through :func:`search_battery` as ONE batched
``mujoco.rollout`` over (candidates x episodes) (:func:`bipedjax.sim.batch.run_gaits`).
The fitness (:func:`fitness`) is continuous: per episode the failure (1), a fall (0.5), the
distance shortfall below 90 % of the commanded, the support sole's tilt and the CoP's margin
to the soles' hull (:func:`episode_loss`), averaged, plus :data:`UNPLAYABLE` for a gait a
servo cannot play (design's rule, :func:`playable`), plus :data:`E_WEIGHT` times the paper's
E above a target (E_target, by default :data:`E_TARGET_FRACTION` of the best constant
gait's, the target of docs/DESIGN.md) in units of E_target. The first generation walks
five deterministic points (:func:`starts`: the candidate, the zero weights, the constant gait
at the candidate's mean logits, it and the candidate with the foot lift H at mid-range), so a
run never ends worse, by this fitness, than the best of them; the measured reasons for these
(H and the time-varying part decide the battery, docs/DESIGN.md) are in docs/DESIGN.md.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable, Sequence

import numpy as np

from bipedjax.errors import ParamError
from bipedjax.model import Config, objective_terms, rollout
from bipedjax.model.narx import layout
from bipedjax.sim.battery import Battery, Episode, DIRECTIONS
from bipedjax.sim.batch import FOOT_ROTATION_DEG, DISTANCE_FRACTION, run_gaits
from bipedjax.sim.mjcf import SimConfig
from bipedjax.study.walk import walk_card

__all__ = [
    "DIM",
    "E_TARGET_FRACTION",
    "E_WEIGHT",
    "POPULATION",
    "SEARCH_PUSH",
    "SEARCH_STEPS",
    "START_ORDER",
    "UNPLAYABLE",
    "best_weights",
    "episode_loss",
    "fitness",
    "output_center",
    "physics_search",
    "playable",
    "safe_start_weights",
    "search_battery",
    "settings",
    "starts",
    "subspace_weights",
]

#: Coordinates of the subspace: four output-bias offsets (logits) and the W_out scale.
DIM = 5
#: Steps of each walk of the search battery.
SEARCH_STEPS = 3
#: Candidates per run and generation (the first generation: the two starts and draws).
POPULATION = 5
#: The order in which generation 0 walks :func:`starts` (its rounds): the constant gait at the
#: candidate's mean with H at mid-range, the candidate with H at mid-range, the candidate, the
#: constant gait at its mean, the zero weights.
START_ORDER = (3, 4, 0, 2, 1)
#: The first generation's spread: logits of the biases, and the W_out scale.
SIGMA0 = (0.6, 0.6, 0.6, 0.6, 0.3)
#: The penalty on paper E above its target, per unit of E_target.
E_WEIGHT = 1.0
#: Added to the fitness of a gait a servo cannot play (:func:`playable`): more than any
#: battery's loss, so a playable point always ranks first.
UNPLAYABLE = 3.0
#: E_target as a fraction of the best constant gait's paper E.
E_TARGET_FRACTION = 0.8


#: The search battery's push per direction: (size cm/s, phase of the step).
SEARCH_PUSH = (30.0, 0.5)


def search_battery(steps: int = SEARCH_STEPS) -> Battery:
    """The search's battery, 8 walks of ``steps`` steps: the undisturbed walk; per direction
    the push of :data:`SEARCH_PUSH` in step min(4, steps // 2); the heaviest trunk (x1.6), the
    least friction (0.3) and the longest servo delay (2 samples) of the standard battery.
    Nothing is drawn."""
    ps = min(4, steps // 2)
    size, phase = SEARCH_PUSH
    eps = [Episode("nominal", steps)]
    eps += [
        Episode("push", steps, push_direction=d, push_size=size, push_phase=phase, push_step=ps)
        for d in DIRECTIONS
    ]
    eps += [
        Episode("trunk_mass", steps, trunk_mass_scale=1.6),
        Episode("friction", steps, friction=0.3),
        Episode("delay", steps, delay_samples=2),
    ]
    return Battery("search", 0, tuple(eps))


def settings(fraction: float) -> dict[str, Any]:
    """The stage's settings as design's fingerprint and results record them."""
    return {
        "fraction": fraction,
        "battery": search_battery().to_dict(),
        "population": POPULATION,
        "sigma0": list(SIGMA0),
        "e_weight": E_WEIGHT,
        "e_target_fraction": E_TARGET_FRACTION,
        "subspace": "output biases + W_out scale",
    }


def episode_loss(m: dict) -> float:
    """One walk's loss in [0, 2.35]: 1 - success, + 0.5 a fall, + 0.5 min(1, shortfall / 0.3)
    (shortfall = max(0, 0.9 - distance ratio)), + 0.25 min(1, support tilt / 2 deg),
    + 0.1 min(1, max(0, 0.5 - CoP margin cm) / 0.5) (a missing ratio or margin counts as worst).
    """
    ratio = m.get("distance_ratio")
    short = 1.0 if ratio is None else min(1.0, max(0.0, DISTANCE_FRACTION - ratio) / 0.3)
    tilt = m.get("max_support_tilt_deg")
    tilt = 1.0 if tilt is None else min(1.0, tilt / FOOT_ROTATION_DEG)
    marg = m.get("min_cop_margin_cm")
    marg = 1.0 if marg is None else min(1.0, max(0.0, 0.5 - marg) / 0.5)
    return float(not m["success"]) + 0.5 * float(m["fell"]) + 0.5 * short + 0.25 * tilt + 0.1 * marg


def subspace_weights(
    base: np.ndarray, x: np.ndarray, config: Config, center: np.ndarray | None = None
) -> np.ndarray:
    """Weights (..., D) of the subspace points x (..., 5) around base (..., D) (module
    docstring): W_out (hidden-to-output, 4q) times x[4], the output biases b_out plus
    (1 - x[4]) center + x[:4]; ``center`` (..., 4) the mean over the step of W_out h(k) of the
    base (:func:`output_center`; None: 0), so that x[4] scales the time-varying part of the
    logits about their mean."""
    lay = layout(config.hidden)
    base = np.asarray(base, np.float32)
    x = np.asarray(x, np.float32)
    shape = np.broadcast_shapes(base.shape, x.shape[:-1] + base.shape[-1:])
    w = np.array(np.broadcast_to(base, shape))
    c = np.zeros(4, np.float32) if center is None else np.asarray(center, np.float32)
    w[..., lay.w] *= x[..., 4:5]
    w[..., lay.b_o] += (1.0 - x[..., 4:5]) * c + x[..., :4]
    return w


def output_center(base: np.ndarray, config: Config) -> np.ndarray:
    """(4,) the mean over the step of W_out h(k), the logits' time-varying part, of the
    network ``base`` (D,): the mean logit of its gait parameters (clipped 1e-4 inside the
    bounds) less its output biases."""
    p = np.asarray(
        rollout(np.asarray(base, np.float32), config.replace(objective="paper")).params, np.float64
    )
    lo, hi = np.asarray(config.lo), np.asarray(config.hi)
    frac = np.clip((p - lo) / (hi - lo), 1e-4, 1.0 - 1e-4)
    logit = np.log(frac / (1.0 - frac)).mean(0)
    out = logit - np.asarray(base, np.float64)[layout(config.hidden).b_o]
    return np.where(np.isfinite(out), out, 0.0).astype(np.float32)


def starts(base: np.ndarray, center: np.ndarray, config: Config) -> np.ndarray:
    """(5, 5) the first generation's deterministic points of a run: the base (its candidate);
    the zero weights; the constant gait at the base's mean logits (x[4] = 0); that gait with
    H at mid-range; the base with its mean H moved to mid-range (H: the foot lift)."""
    mid = -(
        np.asarray(base, np.float64)[layout(config.hidden).b_o] + center
    )  # offsets to logit 0 (mid-range)
    x = np.zeros((5, DIM))
    x[0, 4] = 1.0
    x[1, :4] = mid
    x[3, 1] = mid[1]
    x[4, 1], x[4, 4] = mid[1], 1.0
    return x


def playable(card: dict, config: Config) -> bool:
    """A walk card's gait a servo can play (design's rule): joint speeds within
    ``config.speed_limit``, the lift RMSE within ``config.lift_tol``."""
    v = card["max_joint_speed_deg_s"]
    return bool(
        v is not None and v <= config.speed_limit and card["lift_rmse_cm"] <= config.lift_tol
    )


def fitness(ms: list[dict] | None, e: float, e_target: float) -> float:
    """A candidate's fitness (lower is better) from its walks ``ms`` (None: not playable,
    inf) and paper E: the mean :func:`episode_loss` + E_WEIGHT max(0, e / e_target - 1)."""
    if ms is None or not math.isfinite(e):
        return math.inf
    return float(np.mean([episode_loss(m) for m in ms])) + E_WEIGHT * max(0.0, e / e_target - 1.0)


def _evaluate(
    w: np.ndarray,
    config: Config,
    eps: Sequence[Episode],
    sim_config: SimConfig,
    e_target: float,
    nthread: int | None,
    stats: dict | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(C, D) weights -> fitness (C,), successes (C,), paper E (C,); one batched rollout."""
    paper = config.replace(objective="paper")
    e = np.asarray(objective_terms(w, paper), np.float64)[:, 0]
    trajs = [rollout(x, paper) for x in w]
    walks = run_gaits(trajs, paper, eps, sim_config, nthread=nthread, stats=stats)
    ok = [playable(walk_card(x, paper, simulate=False, roll=t), paper) for x, t in zip(w, trajs)]
    f = np.array(
        [
            fitness(ms, float(ek), e_target) + (0.0 if good else UNPLAYABLE)
            for ms, ek, good in zip(walks, e, ok)
        ]
    )
    succ = np.array([-1 if ms is None else sum(bool(m["success"]) for m in ms) for ms in walks])
    return f, succ, e


def physics_search(
    bases: np.ndarray,
    config: Config,
    *,
    e_target: float,
    budget_s: float,
    seed: int = 0,
    battery: Battery | None = None,
    sim_config: SimConfig = SimConfig(),
    nthread: int | None = None,
    population: int = POPULATION,
    max_generations: int | None = None,
    state: dict | None = None,
    save: Callable[[dict], Any] | None = None,
    progress: Callable[[dict], Any] | None = None,
) -> dict[str, Any]:
    """The search of the module docstring, per run, for ``budget_s`` wall seconds.

    Generation 0 walks the deterministic :func:`starts` in rounds, one point of every run a
    round (in :data:`START_ORDER`), each later generation ``population`` draws a run; a round
    or generation starts only where the time per candidate measured so far says it fits in
    the budget left (the first round always runs).

    Args:
      bases: (R, D) each run's base network (its candidate of lowest paper E a servo plays).
      config: the robot (paper E is measured with ``objective = "paper"``).
      e_target: paper E above which the fitness pays (cm^2).
      budget_s: wall seconds of this call.
      seed: of the draws (generation g uses the seed (seed, g)).
      battery: the walks (default :func:`search_battery`).
      sim_config, nthread: the physics and the rollout's threads.
      population: draws per run in each generation after the first (>= 2).
      max_generations: a cap on the generations after the first (None: the budget alone).
      state: a previous call's return (resume: it goes on from there).
      save: called with the state after every round (a checkpoint).
      progress: called after every round with round, generation, evaluations, best (R,)
        fitness, best_success (R,).

    Returns:
      The state: ``centers`` (R, 4) (:func:`output_center`), ``mean`` (R, 5), ``sigma``
      (R, 5), ``best_x`` (R, 5), ``best_f`` (R,), ``best_success`` (R,), ``best_E`` (R,),
      ``rounds`` (start rounds done), ``generations`` (after the first), ``evaluations``,
      ``wall_s``, ``s_per_candidate``, ``episodes``, ``history`` (per round the best fitness
      of each run), ``evaluated`` (per round its points x (R, n, 5), fitness f, paper E and
      successes (R, n) each); JSON-able.
    """
    if isinstance(population, bool) or not isinstance(population, int) or population < 2:
        raise ParamError("population", population, "allowed an integer >= 2")
    bases = np.asarray(bases, np.float32)
    runs = bases.shape[0]
    eps = list((battery or search_battery()).episodes)
    centers = (
        np.asarray(state["centers"], np.float32)
        if state is not None
        else np.stack([output_center(b, config) for b in bases])
    )
    if state is None:
        one = np.tile([0.0, 0.0, 0.0, 0.0, 1.0], (runs, 1))
        state = {
            "centers": centers.tolist(),
            "mean": one.tolist(),
            "sigma": np.tile(SIGMA0, (runs, 1)).tolist(),
            "best_x": one.tolist(),
            "best_f": [math.inf] * runs,
            "best_success": [-1] * runs,
            "best_E": [math.nan] * runs,
            "rounds": 0,
            "generations": 0,
            "evaluations": 0,
            "wall_s": 0.0,
            "s_per_candidate": None,
            "episodes": len(eps),
            "history": [],
            "evaluated": [],
        }
    pts = np.stack([starts(bases[r], centers[r], config) for r in range(runs)])[:, START_ORDER]
    t0 = time.perf_counter()
    spent0 = float(state["wall_s"])
    while True:
        first_gen = state["rounds"] < len(START_ORDER)
        if (
            not first_gen
            and max_generations is not None
            and state["generations"] >= max_generations
        ):
            break
        if first_gen:
            x = pts[:, state["rounds"] : state["rounds"] + 1]
        else:
            rng = np.random.default_rng([seed, int(state["generations"]) + 1])
            mean, sigma = np.asarray(state["mean"]), np.asarray(state["sigma"])
            x = mean[:, None, :] + sigma[:, None, :] * rng.standard_normal((runs, population, DIM))
        per = state["s_per_candidate"]
        left = budget_s - (time.perf_counter() - t0)
        if state["evaluations"] and (per is None or per * x.shape[0] * x.shape[1] > left):
            break
        w = subspace_weights(bases[:, None, :], x, config, centers[:, None, :])
        t1 = time.perf_counter()
        f, succ, e = _evaluate(
            w.reshape(-1, w.shape[-1]), config, eps, sim_config, e_target, nthread
        )
        f, succ, e = (a.reshape(x.shape[:2]) for a in (f, succ, e))
        n_before = state["evaluations"]
        state["evaluations"] += int(f.size)
        took = time.perf_counter() - t1
        state["s_per_candidate"] = ((per or 0.0) * n_before + took) / state["evaluations"]
        for r in range(runs):
            k = int(np.argmin(f[r]))
            if f[r, k] < state["best_f"][r]:
                state["best_x"][r] = x[r, k].tolist()
                state["best_f"][r] = float(f[r, k])
                state["best_success"][r] = int(succ[r, k])
                state["best_E"][r] = float(e[r, k])
        state["evaluated"].append(
            {"x": x.tolist(), "f": f.tolist(), "E": e.tolist(), "success": succ.tolist()}
        )
        if first_gen:
            state["rounds"] += 1
            if state["rounds"] == len(START_ORDER):  # the ES starts from the starts' best half
                xs = np.concatenate([np.asarray(v["x"]) for v in state["evaluated"]], 1)
                fs = np.concatenate([np.asarray(v["f"]) for v in state["evaluated"]], 1)
                _update(state, xs, fs)
        else:
            _update(state, x, f)
            state["generations"] += 1
        state["history"].append([float(v) for v in state["best_f"]])
        state["wall_s"] = spent0 + time.perf_counter() - t0
        if save is not None:
            save(state)
        if progress is not None:
            progress(
                {
                    "round": len(state["history"]),
                    "generation": state["generations"],
                    "evaluations": state["evaluations"],
                    "best": list(state["best_f"]),
                    "best_success": list(state["best_success"]),
                }
            )
    return state


def _update(state: dict, x: np.ndarray, f: np.ndarray) -> None:
    """The ES step of every run from its points x (R, n, 5) and fitness f (R, n): the mean to
    the rank-weighted better half (finite ones), the step sizes halfway to their spread about
    the old mean, floored at a tenth of SIGMA0."""
    for r in range(x.shape[0]):
        mean, sigma = np.asarray(state["mean"][r]), np.asarray(state["sigma"][r])
        order = [i for i in np.argsort(f[r], kind="stable") if math.isfinite(f[r, i])]
        top = order[: max(1, len(f[r]) // 2)]
        if not top:
            continue
        wts = np.log(len(top) + 0.5) - np.log(np.arange(1, len(top) + 1))
        wts /= wts.sum()
        spread = np.sqrt(wts @ (x[r, top] - mean) ** 2)
        state["sigma"][r] = np.maximum(
            0.5 * sigma + 0.5 * spread, 0.1 * np.asarray(SIGMA0)
        ).tolist()
        state["mean"][r] = (wts @ x[r, top]).tolist()


def best_weights(bases: np.ndarray, state: dict, config: Config) -> np.ndarray:
    """(R, D) the best point of each run (:func:`physics_search`'s state) as weights."""
    return subspace_weights(
        np.asarray(bases, np.float32),
        np.asarray(state["best_x"]),
        config,
        np.asarray(state["centers"]),
    )


def safe_start_weights(bases: np.ndarray, state: dict, config: Config) -> np.ndarray:
    """(R, D) each run's safe start as weights: the constant gait at the base's mean logits
    with the foot lift H at mid-range (:func:`starts`' point 3, the first of
    :data:`START_ORDER`), the start that held the search battery best in docs/DESIGN.md."""
    bases = np.asarray(bases, np.float32)
    centers = np.asarray(state["centers"])
    x = np.stack([starts(b, c, config)[START_ORDER[0]] for b, c in zip(bases, centers)])
    return subspace_weights(bases, x, config, centers)
