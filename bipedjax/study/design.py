"""``design``: the best gait the project finds for a robot in a wall-clock budget.

The paper's E (eq. 11) in "fd" rewards chatter, so the search minimises E + P
(``Config.objective = "walk"``, :mod:`bipedjax.model.terms`: penalties on servo speeds and
foot lift, :data:`DESIGN_TERMS`) by multi-start Adam through the closed loop (MODEL.md §4-5)
with the NARX's two fed-back real-ZMP inputs held at weight 0, the starts near the best
constant gait, the learning rate cosine-decayed over the budget; each run returns its start
of lowest paper E among those a servo can play. Every number says which E it is: the paper's
(``E``) or the optimised one (``objective``). The method and its files: docs/CLI.md,
"design"; what it reaches: docs/DESIGN.md.
"""

from __future__ import annotations

import contextlib
import functools
import math
import os
import time
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax

from bipedjax.model import Config, objective_terms, rollout
from bipedjax.optimizers import checkpoint as ckpt
from bipedjax.runner import files
from bipedjax.runner.fingerprint import first_difference, versions
from bipedjax.runner.machine import machine_info
from bipedjax.study import walk
from bipedjax.study.analysis import best_constant_gait

__all__ = ["DESIGN_TERMS", "design", "design_config", "initial_weights"]

#: The penalties design switches on (cm^2 per unit^2; limits in deg/s and cm).
DESIGN_TERMS = dict(speed_limit=300.0, speed_weight=0.01, lift_tol=0.45, lift_weight=1e4,
                    margin_tol=0.4, margin_weight=0.0)
#: Adam's learning rate: cosine from LR[0] to LR[1] over the budget.
LR = (0.03, 5e-4)
RESULTS_FORMAT = "bipedjax.design/1"


def design_config(config: Config, **terms: float) -> Config:
    """``config`` with the walk objective: :data:`DESIGN_TERMS` overridden by ``terms``."""
    return config.replace(objective="walk", **{**DESIGN_TERMS, **terms})


def _feedback_mask(config: Config) -> np.ndarray:
    """(D,) 0 on the weights of the two fed-back real-ZMP inputs (V rows 0, 1), else 1."""
    m = np.ones(config.dim, np.float32)
    m[: 2 * config.hidden] = 0.0
    return m


def initial_weights(key: jax.Array, n: int, config: Config, p0, scale: float = 1.0) -> jax.Array:
    """(n, D) starts: output biases at the logits of p0 (+ N(0, 0.2)), reference-input weights
    and hidden biases N(0, 0.5 scale), hidden-to-output weights N(0, 0.3 scale), feedback
    weights 0."""
    q = config.hidden
    lo, hi = np.asarray(config.lo), np.asarray(config.hi)
    frac = np.clip((np.asarray(p0, np.float64) - lo) / (hi - lo), 0.05, 0.95)
    k_v, k_b, k_w, k_o = jax.random.split(key, 4)
    w = jnp.zeros((n, config.dim), jnp.float32)
    w = w.at[:, 2 * q:4 * q].set(0.5 * scale * jax.random.normal(k_v, (n, 2 * q)))
    w = w.at[:, 4 * q:5 * q].set(0.5 * scale * jax.random.normal(k_b, (n, q)))
    w = w.at[:, 5 * q:9 * q].set(0.3 * scale * jax.random.normal(k_w, (n, 4 * q)))
    bias = np.log(frac / (1.0 - frac)).astype(np.float32)
    return w.at[:, 9 * q:].set(bias + 0.2 * jax.random.normal(k_o, (n, 4)))


def _adam():
    return optax.inject_hyperparams(optax.adam)(learning_rate=LR[0])


@functools.partial(jax.jit, static_argnames="n_steps")
def _steps(w, state, lr, mask, config, n_steps: int):
    """``n_steps`` Adam steps on sum(E + P) of the population w (M, D)."""
    opt = _adam()
    state.hyperparams["learning_rate"] = lr

    def loss(x):
        return jnp.sum(objective_terms(x, config)[:, 0])

    def body(carry, _):
        x, st = carry
        g = jax.grad(loss)(x) * mask
        g = jnp.where(jnp.isfinite(g), g, 0.0)
        up, st = opt.update(g, st)
        return (optax.apply_updates(x, up), st), None

    (w, state), _ = jax.lax.scan(body, (w, state), None, length=n_steps)
    return w, state


def design(config: Config = Config(), *, runs: int = 10, budget_s: float = 300.0, seed: int = 0,
           starts: int = 8, chunk: int = 50, init_scale: float = 1.0, start=None,
           out_dir: str | os.PathLike | None = None, resume: bool = False, simulate: bool | str = "auto",
           progress: Callable[[dict], Any] | None = None,
           log: Callable[[str], Any] | None = None, **terms: float) -> dict[str, Any]:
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
      out_dir: where results.json, walk.json/.md, best_gait_joints.csv, figures and the
        checkpoint go (locked while written); None: nothing is written.
      resume: continue from ``out_dir``'s checkpoint (same fingerprint) with the budget left.
      simulate: the MuJoCo check of the walk cards (True, False, "auto").
      progress: called after every chunk with a dict (elapsed_s, budget_s, steps,
        best_objective (runs,), best_E (runs,)).
      log: one-line messages.
      **terms: overrides of :data:`DESIGN_TERMS`.

    Returns:
      The results dict (also written to ``out_dir/results.json``).
    """
    for name, v, lo in (("runs", runs, 1), ("starts", starts, 1), ("chunk", chunk, 1), ("seed", seed, 0)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
            raise ValueError(f"{name}={v!r}: must be an integer >= {lo}")
    if not (isinstance(budget_s, (int, float)) and math.isfinite(budget_s) and budget_s > 0):
        raise ValueError(f"budget_s={budget_s!r}: must be a number of seconds > 0")
    unknown = sorted(set(terms) - set(DESIGN_TERMS))
    if unknown:
        raise ValueError(f"{unknown[0]}: unknown design term; allowed: {', '.join(DESIGN_TERMS)}")
    cfg = design_config(config, **terms)  # validates the terms
    paper = config.replace(objective="paper")
    with contextlib.nullcontext() if out_dir is None else files.locked(out_dir, log=log) as out:
        return _design(cfg, paper, runs, budget_s, seed, starts, chunk, init_scale, start, out,
                       resume, simulate, progress, log)


def _design(cfg, paper, runs, budget_s, seed, starts, chunk, init_scale, start, out, resume,
            simulate, progress, log):
    say = log or (lambda s: None)
    t0 = time.perf_counter()
    fp = files.jsonable({"command": "design", "config": cfg.to_dict(), "runs": runs,
                         "seeds": list(range(seed, seed + runs)), "starts": starts,
                         "init_scale": float(init_scale), "budget_s": float(budget_s), "lr": list(LR),
                         **versions()})
    ck = None if out is None else os.path.join(out, "checkpoint.npz")
    mask = jnp.asarray(_feedback_mask(cfg))
    n = runs * starts
    like = jax.ShapeDtypeStruct((n, cfg.dim), jnp.float32)
    state_like = jax.eval_shape(_adam().init, like)
    if resume and ck is not None and os.path.exists(ck):
        meta = ckpt.load_meta(ck)
        diff = first_difference(meta.get("fingerprint"), fp)
        if diff is not None:
            raise ValueError(f"resume: {ck} was made with {diff[0]}={diff[1]!r}, this run has "
                             f"{diff[0]}={diff[2]!r}; refusing to mix them")
        w, state = ckpt.load(ck, (like, state_like))
        w, state = jnp.asarray(w), jax.tree.map(jnp.asarray, state)
        steps, spent = int(meta["steps"]), float(meta["elapsed_s"])
        p0 = np.asarray(meta["p0"])
        say(f"design: resuming at step {steps}, {spent:.0f} s of {budget_s:.0f} s spent")
    else:
        if start is None:
            const = best_constant_gait(paper)
            p0 = np.array(const.p, np.float64)
            p0[1] = np.clip(paper.h_ref, paper.lo[1], paper.hi[1])
            near = f"the best constant gait p = {np.round(p0, 3).tolist()} (its E {const.energy:.1f} cm^2)"
        else:
            p0 = np.asarray(start, np.float64)
            if p0.shape != (4,) or not np.all((p0 > paper.lo) & (p0 < paper.hi)):
                raise ValueError(f"start={start!r}: must be 4 numbers (S, H, h, n) strictly inside "
                                 f"lo = {list(paper.lo)}, hi = {list(paper.hi)}")
            near = f"p = {p0.tolist()}"
        keys = [jax.random.PRNGKey(s) for s in range(seed, seed + runs)]
        w = jnp.concatenate([initial_weights(k, starts, cfg, p0, init_scale) for k in keys])
        state = _adam().init(w)
        steps, spent = 0, 0.0
        say(f"design: {runs} run(s) x {starts} starts, {budget_s:.0f} s; start near {near}; compiling")
    while True:  # at least one chunk; stop at the one that crosses the budget
        frac = min((spent + time.perf_counter() - t0) / budget_s, 1.0)
        lr = LR[1] + 0.5 * (LR[0] - LR[1]) * (1.0 + math.cos(math.pi * frac))
        w, state = _steps(w, state, jnp.float32(lr), mask, cfg, chunk)
        w.block_until_ready()
        steps += chunk
        elapsed = spent + time.perf_counter() - t0
        if ck is not None:
            ckpt.save(ck, jax.device_get((w, state)), {"fingerprint": fp, "steps": steps,
                                                       "elapsed_s": elapsed, "p0": p0.tolist()})
        if progress is not None:
            e = np.asarray(objective_terms(w, cfg))[:, 0].reshape(runs, starts)
            progress({"elapsed_s": elapsed, "budget_s": budget_s, "steps": steps,
                      "best_objective": e.min(1)})
        if time.perf_counter() - t0 >= budget_s - spent:
            break
    return _finish(np.asarray(w), cfg, paper, runs, starts, steps, budget_s, spent, t0, fp, out,
                   simulate, p0, say)


def _finish(w, cfg, paper, runs, starts, steps, budget_s, spent, t0, fp, out, simulate, p0, say):
    obj = np.asarray(objective_terms(w, cfg), np.float64)
    pap = np.asarray(objective_terms(w, paper), np.float64)
    out_runs, cards, best = [], {}, []
    for r in range(runs):
        sl = slice(r * starts, (r + 1) * starts)
        rows = [walk.walk_card(x, paper, simulate=False) for x in w[sl]]
        ok = np.array([c["max_joint_speed_deg_s"] is not None
                       and c["max_joint_speed_deg_s"] <= walk.SERVO_SPEED_DEG_S
                       and c["lift_rmse_cm"] <= 0.5 for c in rows])
        score = np.where(ok, pap[sl, 0], np.inf) if ok.any() else obj[sl, 0]
        i = int(np.argmin(score))
        j = r * starts + i
        best.append(w[j])
        card = cards[f"run {r + 1}"] = walk.walk_card(w[j], paper, simulate=simulate)
        out_runs.append({
            "run": r + 1, "seed": fp["seeds"][r], "start": i, "feasible_starts": int(ok.sum()),
            "best_fitness": float(pap[j, 0]), "E1": float(pap[j, 1]), "E2": float(pap[j, 2]),
            "objective": float(obj[j, 0]), "best_weights": w[j].tolist(),
            "walk": {k: v for k, v in card.items() if k != "samples"},
        })
    order = np.argsort([o["best_fitness"] for o in out_runs])
    results = files.jsonable({
        "format": RESULTS_FORMAT, "command": "design", "fingerprint": fp,
        "config": paper.to_dict(), "objective_config": cfg.to_dict(),
        "method": {"search": "multi-start Adam on E + P, feedback weights held at 0",
                   "starts": starts, "init_scale": fp["init_scale"], "lr": list(LR),
                   "terms": {k: getattr(cfg, k) for k in DESIGN_TERMS},
                   "start_near": np.round(p0, 6).tolist()},
        "budget_s": budget_s, "wall_s": spent + time.perf_counter() - t0, "steps_done": steps,
        "evaluations_per_start": steps,
        "E_meaning": {"best_fitness": "the paper's E (eq. 11), cm^2",
                      "objective": "E + P, the design objective, cm^2"},
        "runs": out_runs, "best_run": int(order[0]) + 1, "machine": machine_info(),
    })
    if out is not None:
        _write(out, results, cards, best[int(order[0])], paper, say)
    return results


def _write(out, results, cards, w_best, paper, say):
    from bipedjax import plots

    files.atomic_write_json(os.path.join(out, "results.json"), results)
    walk.write_walk(cards, out)
    roll = rollout(w_best, paper)
    walk.write_gait_csv(roll, os.path.join(out, "best_gait_joints.csv"))
    plots.save_all(roll, paper, out, joints_csv=False)
    best = cards[f"run {results['best_run']}"]
    if best.get("sim") is not None:
        say(f"design: MuJoCo check of the best gait: fell={best['sim']['fell']}, "
            f"distance {best['sim']['distance_cm']:.1f} of {best['sim']['distance_nominal_cm']:.1f} cm")
    say(f"design: wrote {out}/results.json, walk.json, walk.md, best_gait_joints.csv and figures")
