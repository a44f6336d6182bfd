"""Does feedback of the measured CoP help a gait hold pushes? A sweep of hand-built feedback laws.

The NARX's two fed-back inputs (x_real(k-1), y_real(k-1), paper eq. 6) are the only way the
network can react to the robot. ``design`` holds their weights at 0 (trained in the model they
destabilised its loop: docs/DESIGN.md), so its gaits' closed loop is their open loop. This
script asks the question directly, without training: it builds constant gaits p with a linear
feedback law p(k) = p + K e(k), e = (x_real(k-1) - x_ref(k), y_real(k-1) - y_ref(k))
(:func:`bipedjax.study.analysis.feedback_gait_weights`), and walks them on the robot with the
network online (:func:`bipedjax.sim.closed_loop.run_closed_loop`: the measured CoP, filtered
and delayed, in place of the model's ZMP).

1. **Screen**: for each base gait (the zero weights' mid-range gait; the best constant gait
   with its foot lift H at mid-range, the point design's physics search starts from and its
   chosen gaits sit at), every single entry of K (S, H, h, n on e_x and e_y) at each of
   ``--gains``, on a screening battery of pushes (20 and 30 cm/s, each direction, at a
   quarter and three quarters of step 4 of ``--screen-steps``) and the undisturbed walk.
2. **Confirm**: each base's best K of the screen (most successes, then fewest falls; K = 0
   when nothing beats it), and the best entries combined, on the standard battery's 80 pushes
   (:func:`bipedjax.sim.battery.standard_battery`), closed loop and open loop (the same network,
   its model trajectory replayed), against the issue's goal: closed >= open + 10 points.

3. **Constant gaits** (``--sections grid``): every constant gait of a 3^4 grid of the box,
   open loop on the same screen (one batched rollout), to say how much of the screen any gait
   of that family holds without feedback.
4. **The grid's best on the standard battery** (``--sections standard``, after ``grid``):
   the :data:`STANDARD_TOP` best of the grid (most successes, then fewest falls) and the
   mid-range gait (the zero weights'), open loop on the whole standard battery (its 103
   episodes, one batched rollout), by push size and disturbance class: how far the best gait
   of the family the network's outputs span gets towards docs/DESIGN.md's battery target.
5. **A search of the whole law** (``--sections search``, after ``standard``): all eight
   entries of K at once, in [-b, b]^8 cm per cm for each b of :data:`SEARCH_BOUNDS`, about the
   grid's best gait of the standard battery, by bipedjax's own SHADE through ``minimize`` on a
   NumPy objective (the host ask/tell loop): the mean of the physics search's episode loss
   (:func:`bipedjax.study.physics_search.episode_loss`) over the screen, closed loop; K = 0 is
   member 0. Its best K then walks the standard battery's 80 pushes closed and open loop,
   against its base gait without feedback.
6. **The feedback's lever** (``--sections authority``, after ``standard``, no walks): how far
   one cm of each gait parameter moves the centre of mass over the support ankle, and the
   swing sole, at each phase of the step (forward-mode derivatives of the model's eq. 3 gait
   and mass points, MODEL.md §1-2, at the standard section's best gait): what a law K e can
   move for each cm of CoP deviation, and where in the step it can move nothing.
7. **The rigid robot's bound** (``--sections tipping``, after ``standard``): the push each
   direction and phase of the standard battery takes before the support sole tips by 2°, for
   the robot as a rigid body in its pose (:mod:`bipedjax.study.tipping`), for the standard
   section's best gait and the largest over a :data:`TIP_GRID`^4 grid of constant gaits, beside
   that gait walked in MuJoCo at every push size of :data:`TIP_SIZES`: which of the battery's
   pushes any gait of this family holds without a reaction, and what that leaves of
   docs/DESIGN.md's battery target.
8. **The reaction's ceiling** (``--sections oracle``, after ``tipping``): for each push of
   :data:`ORACLE_SIZES` (and of 20 cm/s where the tipping section's walks rotate the base
   gait's sole), at phases :data:`ORACLE_PHASES` of the step, in each direction, SHADE
   searches a schedule of offsets of all four
   gait parameters after the push (piecewise linear, :data:`ORACLE_KNOTS` knots Tc /
   :data:`ORACLE_KNOT_DIV` apart from the push's start, then back to the base gait), walked on
   the robot (``run_closed_loop(..., gait_params=...)``). A feedback law's outputs in one
   walk are one such schedule, so a push that no schedule found holds is one that the
   feedback of the NARX holds only through a schedule this search missed.
9. **The ceiling over the battery's pushes** (``--sections ceiling``, after ``oracle``): the
   base gait walked without a reaction in the oracle's walk of every push cell of the
   standard battery (4 directions x ``PUSH_PHASES`` x ``PUSH_SIZES``, 80), and the oracle's
   search on each cell it fails that item 8 did not search: how many of the pushes a
   reaction through the gait parameters was found to hold, against docs/DESIGN.md's
   closed-loop target (+10 points of the 80 pushes: 8 of them).
10. **Does a reaction serve other pushes** (``--sections transfer``, after ``ceiling``): each
    schedule found that holds its push, played at its push's time on the pushes of the same
    size and phase in all four directions and on the walk without a push. A law that only
    has to notice *when* a push came needs one schedule for several directions; one that must
    also tell the direction, and not react without a push, needs more from the measured CoP.

Every network's paper E (eq. 11, cm², the model with design's double support) is reported
beside its walks. Writes ``--out`` (JSON) and ``--doc`` (docs/FEEDBACK.md).

    PYTHONPATH=$PWD .venv/bin/python benchmarks/feedback_gains.py [--quick]
        [--sections laws grid] [--merge]
"""

from __future__ import annotations

import argparse
import datetime
import itertools
import json
import math
import os
import sys
import time

import numpy as np

import bipedjax as bj
from bipedjax.sim import battery as bt
from bipedjax.sim import closed_loop as cl
from bipedjax.sim.batch import DISTANCE_FRACTION, run_episodes, run_gaits, success
from bipedjax import optimizers as opt
from bipedjax.study import analysis as an
from bipedjax.study.physics_search import episode_loss
from bipedjax.study.design import DESIGN_DOUBLE_SUPPORT

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import DESIGN_BASELINES, git_commit, meta, render_page, write_json  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUTPUTS = ("S", "H", "h", "n")
#: The entries of K swept: (output, deviation axis 0 = x / 1 = y).
ENTRIES = ((0, 0), (3, 1), (2, 0), (2, 1), (1, 0), (1, 1))
SECTIONS = (
    "laws",
    "grid",
    "standard",
    "search",
    "authority",
    "tipping",
    "oracle",
    "ceiling",
    "transfer",
)
#: How many of the grid's best gaits the standard section walks (beside the mid-range gait).
STANDARD_TOP = 4
#: The constant-gait grid's points per parameter, as fractions of [lo, hi].
GRID_FRACTIONS = (0.1, 0.5, 0.9)
SCREEN_PUSHES = ((20.0, 0.25), (20.0, 0.75), (30.0, 0.25), (30.0, 0.75))
#: Fraction of the box a base gait's parameter is kept inside its bounds (the feedback's slope
#: needs the output sigmoid's slope: zero at a bound).
INSET = 0.05
#: The searches' boxes of each entry of K, cm per cm (the screen's gains: 0.2 and 0.5).
SEARCH_BOUNDS = (1.0, 0.25)
#: The search's population and generations: (1 + 20) x 10 closed-loop screens.
SEARCH_POP, SEARCH_GENERATIONS = 10, 20


def screen_battery(steps: int) -> list[bt.Episode]:
    """The screening walks: :data:`SCREEN_PUSHES` in each direction in step min(4, steps // 2),
    and the undisturbed walk; ``steps`` steps each."""
    ps = min(bt.PUSH_STEP, steps // 2)
    eps = [
        bt.Episode("push", steps, push_direction=d, push_size=s, push_phase=ph, push_step=ps)
        for d in bt.DIRECTIONS
        for s, ph in SCREEN_PUSHES
    ]
    return eps + [bt.Episode("nominal", steps)]


def score(measures: list[dict]) -> dict:
    ok = [success(m) for m in measures]
    return {
        "success": int(sum(ok)),
        "episodes": len(ok),
        "fell": int(sum(m["fell"] for m in measures)),
        "foot_rotated": int(sum(m["foot_rotated"] for m in measures)),
        "pattern": "".join("1" if o else "0" for o in ok),
    }


def k_label(k: np.ndarray) -> str:
    parts = [
        f"{OUTPUTS[o]} <- {k[o, j]:+g} e_{'xy'[j]}"
        for o in range(4)
        for j in range(2)
        if k[o, j] != 0
    ]
    return ", ".join(parts) or "K = 0"


def constant_grid(cfg, eps, threads) -> dict:
    """Every constant gait of a :data:`GRID_FRACTIONS`^4 grid of the box, open loop on the
    screen, all gaits x walks in one batched rollout (:func:`bipedjax.sim.batch.run_gaits`)."""
    lo, hi = np.asarray(cfg.lo, np.float64), np.asarray(cfg.hi, np.float64)
    fr = np.array(list(itertools.product(GRID_FRACTIONS, repeat=4)))
    ps = lo + fr * (hi - lo)
    t0 = time.perf_counter()
    trajs = [bj.rollout(an.constant_gait_weights(p, cfg), cfg) for p in ps]
    res = run_gaits(trajs, cfg, eps, nthread=threads)
    rows = [
        dict(
            score(r), p=p.tolist(), paper_e=float(bj.fitness(an.constant_gait_weights(p, cfg), cfg))
        )
        for p, r in zip(ps, res)
        if r is not None
    ]
    print(f"grid: {len(rows)} constant gaits, best {max(r['success'] for r in rows)}/{len(eps)}")
    return {"fractions": list(GRID_FRACTIONS), "rows": rows, "seconds": time.perf_counter() - t0}


def _is_mid(p) -> bool:
    return bool(np.allclose(p, np.add(LO_HI[0], LO_HI[1]) / 2))


def standard_best(standard: dict) -> dict:
    """The standard section's best gait: most successes, then fewest falls."""
    return max(standard["gaits"], key=lambda x: (x["success"], -x["fell"]))


def grid_on_standard(cfg, grid: dict, threads) -> dict:
    """The grid's :data:`STANDARD_TOP` best gaits and its mid-range one, open loop on the
    standard battery (seed 0, 20 steps), all gaits x episodes in one batched rollout."""
    rows = sorted(grid["rows"], key=lambda r: (-r["success"], r["fell"]))
    picks = rows[:STANDARD_TOP] + [r for r in rows[STANDARD_TOP:] if _is_mid(r["p"])]
    eps = list(bt.standard_battery(0).episodes)
    t0 = time.perf_counter()
    ps = [np.asarray(r["p"], np.float64) for r in picks]
    res = run_gaits(
        [bj.rollout(an.constant_gait_weights(p, cfg), cfg) for p in ps], cfg, eps, nthread=threads
    )
    out = []
    for p, r, ms in zip(ps, picks, res):
        ok = [success(m) for m in ms]
        by: dict[str, list[int]] = {}
        for o, e in zip(ok, eps):
            key = f"push {e.push_size:g}" if e.kind == "push" else e.group
            by.setdefault(key, [0, 0])
            by[key][0] += int(o)
            by[key][1] += 1
        out.append(
            dict(
                score(ms),
                p=p.tolist(),
                screen_success=r["success"],
                paper_e=r["paper_e"],
                by=by,
            )
        )
    print(f"standard: {len(out)} gaits, best {max(x['success'] for x in out)}/{len(eps)}")
    return {"gaits": out, "episodes": len(eps), "seconds": time.perf_counter() - t0}


#: Phases of the step (t / Tc) the lever table names: the screen's pushes are at 0.25, 0.75.
AUTHORITY_PHASES = (0.0, 0.25, 0.5, 0.75, 1.0)


def authority(cfg, standard: dict) -> dict:
    """d(centre of mass x, y over the support ankle, swing sole x, y) / d(S, H, h, n) over one
    step at the standard section's best gait (docstring, item 6), cm per cm."""
    import jax
    import jax.numpy as jnp

    from bipedjax.model import kinematics as kin
    from bipedjax.model import sample_times
    from bipedjax.model.zmp import point_masses

    best = standard_best(standard)
    masses = jnp.asarray(point_masses(cfg), jnp.float32)
    t = np.asarray(sample_times(cfg))

    def measures(p, tk):  # (4,) gait, () time -> (3,): CoM x, y; swing sole x
        ph = kin.phase(tk, cfg)
        points = kin.mass_points(kin.moving_coordinates(ph, p, cfg), cfg)
        xy = jnp.stack([jnp.stack([jnp.asarray(c, jnp.float32) for c in pt[:2]]) for pt in points])
        com = masses @ xy / jnp.sum(masses)
        _, _, _, ax, _ = kin.gait_positions(ph, p, cfg)
        return jnp.stack([com[0], com[1], ax])

    jac = jax.vmap(jax.jacfwd(measures), in_axes=(None, 0))
    d = np.asarray(jac(jnp.asarray(best["p"], jnp.float32), jnp.asarray(t, jnp.float32)))
    frac = t / cfg.t_cycle  # (N,) phase; d: (N, 3 measures, 4 parameters)
    at = [int(np.argmin(np.abs(frac - f))) for f in AUTHORITY_PHASES]
    rows = []
    for i, what in enumerate(("CoM x", "CoM y", "swing sole x")):
        for j, name in enumerate(OUTPUTS):
            col = np.abs(d[:, i, j])
            if col.max() < 1e-6:
                continue
            rows.append(
                dict(
                    measure=what,
                    parameter=name,
                    max=float(col.max()),
                    at_phases=[float(d[k, i, j]) for k in at],
                    below_tenth=float(np.mean(col < 0.1 * col.max())),
                )
            )
    return dict(p=best["p"], phases=list(AUTHORITY_PHASES), rows=rows, samples=len(t))


#: The tipping section's push sizes walked (cm/s) and its grid of constant gaits (fractions of
#: the box, INSET inside its bounds).
TIP_SIZES = tuple(float(v) for v in np.arange(2.5, 47.5, 2.5))
TIP_GRID = (0.05, 0.275, 0.5, 0.725, 0.95)


def _tip_rows(cfg, p) -> list[dict]:
    """The rigid robot's bound (:func:`bipedjax.study.tipping.tip_bound`) of the constant gait
    p for each push direction and phase of the standard battery, at the push's midpoint."""
    from bipedjax.sim.batch import FOOT_ROTATION_DEG
    from bipedjax.study import tipping as tp

    r = bj.rollout(an.constant_gait_weights(p, cfg), cfg)
    pts, zmp, t = np.asarray(r.points), np.asarray(r.zmp), np.asarray(r.times)
    n, rows = len(t), []
    for ph in bt.PUSH_PHASES:
        k = int(round((ph + 0.5 * bt.PUSH_DURATION / cfg.t_cycle) * (n - 1)))
        for name, u in bt.DIRECTIONS.items():
            ext = tp.support_extent(t[k], float(p[0]), u, cfg)
            kw = dict(duration=bt.PUSH_DURATION, angle_deg=FOOT_ROTATION_DEG)
            b = tp.tip_bound(pts[k], zmp[k], ext, u, cfg, **kw)
            # the same pose with its ZMP at the far edge: what any ZMP there could allow
            far = tp.support_extent(t[k], float(p[0]), (-u[0], -u[1]), cfg)
            anyz = tp.tip_bound(pts[k], -far * np.asarray(u), ext, u, cfg, **kw)
            rows.append(
                dict(
                    direction=name,
                    phase=ph,
                    extent=ext,
                    margin=b.margin,
                    height=b.height,
                    onset=b.onset,
                    limit=b.limit,
                    limit_any_zmp=anyz.limit,
                )
            )
    return rows


def tipping(cfg, standard: dict, threads) -> dict:
    """The rigid robot's push bound against the walks (docstring, item 7)."""
    best = standard_best(standard)
    p = np.asarray(best["p"], np.float64)
    rows = _tip_rows(cfg, p)
    lo, hi = np.asarray(cfg.lo, np.float64), np.asarray(cfg.hi, np.float64)
    box = [lo + np.asarray(f) * (hi - lo) for f in itertools.product(TIP_GRID, repeat=4)]
    box_rows = [_tip_rows(cfg, q) for q in box]
    for i, row in enumerate(rows):
        lims = [br[i]["limit"] for br in box_rows]
        j = int(np.argmax(lims))
        row["box_limit"], row["box_limit_p"] = lims[j], box[j].tolist()
        row["box_limit_any_zmp"] = max(br[i]["limit_any_zmp"] for br in box_rows)
    eps = [
        bt.Episode("push", 20, push_direction=d, push_size=s, push_phase=ph)
        for ph in bt.PUSH_PHASES
        for d in bt.DIRECTIONS
        for s in TIP_SIZES
    ]
    t0 = time.perf_counter()
    gait = bj.rollout(an.constant_gait_weights(p, cfg), cfg)
    (ms,) = run_gaits([gait], cfg, eps, nthread=threads)
    seconds = time.perf_counter() - t0
    walks = {}
    for e, m in zip(eps, ms):
        walks.setdefault(f"{e.push_direction} {e.push_phase:g}", []).append(
            dict(
                size=e.push_size,
                rotated=bool(m["foot_rotated"]),
                fell=bool(m["fell"]),
                success=bool(success(m)),
                tilt=m["max_support_tilt_deg"],
            )
        )
    for row in rows:
        w = walks[f"{row['direction']} {row['phase']:g}"]
        rot = [x["size"] for x in w if x["rotated"] or x["fell"]]
        row["first_rotated"] = min(rot) if rot else None
        row["largest_held"] = max([x["size"] for x in w if x["success"]], default=None)
        row["walks"] = w
    print(f"tipping: {len(eps)} walks in {seconds:.0f} s, {len(box)} gaits' bounds")
    std = list(bt.standard_battery(0).episodes)
    sizes = [e.push_size for e in std if e.kind == "push"]
    # the standard pushes above the largest this gait holds, walked by every gait of the grid
    top = max([x["size"] for w in walks.values() for x in w if x["success"]], default=0.0)
    big = [e for e in std if e.kind == "push" and e.push_size > top]
    fr = np.array(list(itertools.product(GRID_FRACTIONS, repeat=4)))
    ps = lo + fr * (hi - lo)
    t0 = time.perf_counter()
    res = run_gaits(
        [bj.rollout(an.constant_gait_weights(q, cfg), cfg) for q in ps], cfg, big, nthread=threads
    )
    held = [
        dict(p=q.tolist(), held=int(sum(success(m) for m in ms)))
        for q, ms in zip(ps, res)
        if ms is not None
    ]
    big_s = time.perf_counter() - t0
    print(f"tipping: {len(held)} gaits x {len(big)} pushes above {top:g} cm/s in {big_s:.0f} s")
    target = None
    path = os.path.join(ROOT, "docs", "data", "design_targets.json")
    if os.path.exists(path):  # docs/DESIGN.md's battery target: the best baseline + 15 points
        with open(path) as fh:
            bat = json.load(fh)["battery"]
        base = {k: bat[k]["summary"]["success_rate"] for k in DESIGN_BASELINES if k in bat}
        name = max(base, key=base.get)
        target = dict(baseline=name, rate=base[name], target=base[name] + 0.15)
    return dict(
        p=p.tolist(),
        grid=list(TIP_GRID),
        gaits=len(box),
        rows=rows,
        seconds=seconds,
        standard_episodes=len(std),
        standard_push_sizes=sizes,
        design_target=target,
        grid_big=dict(above=top, pushes=len(big), gaits=held, seconds=big_s),
    )


#: The oracle's walks: steps, the push's step, its knots (Tc / ORACLE_KNOT_DIV apart from the
#: push's start, the last back at 0), SHADE's population and generations per push.
ORACLE_STEPS, ORACLE_PUSH_STEP, ORACLE_KNOTS, ORACLE_KNOT_DIV = 6, 2, 6, 4
ORACLE_POP, ORACLE_GENERATIONS = 16, 30
ORACLE_PHASES = (0.25, 0.75)
#: The oracle's push sizes in every direction at those phases (cm/s; the standard battery's
#: two largest, beyond the tipping section's flat-footed bound).
ORACLE_SIZES = (30.0, 45.0)


def _oracle_loss(m: dict) -> float:
    """A walk's loss for the oracle: failure, fall, distance shortfall, and the support sole's
    largest tilt (deg / 10, at most 3: it keeps a slope beyond the 2° of a rotated foot)."""
    tilt = m["max_support_tilt_deg"]
    tilt = 30.0 if tilt is None else min(float(tilt), 30.0)
    r = m.get("distance_ratio")
    short = 1.0 if r is None else min(1.0, max(0.0, DISTANCE_FRACTION - r) / 0.3)
    return float(not success(m)) + 0.5 * float(m["fell"]) + 0.5 * short + 0.1 * tilt


def _oracle_setup(cfg, standard: dict):
    """The oracle's base gait: p0 (4,) cm, its constant network w0 (D,), the box lo, hi (4,)."""
    p0 = np.asarray(standard_best(standard)["p"], np.float64)
    lo, hi = np.asarray(cfg.lo, np.float64), np.asarray(cfg.hi, np.float64)
    return p0, an.feedback_gait_weights(p0, np.zeros((4, 2)), cfg), lo, hi


def _oracle_episode(direction: str, phase: float, size: float) -> bt.Episode:
    """The oracle's walk of one push: :data:`ORACLE_STEPS` steps, the push in step
    :data:`ORACLE_PUSH_STEP`."""
    return bt.Episode(
        "push",
        ORACLE_STEPS,
        push_direction=direction,
        push_size=size,
        push_phase=phase,
        push_step=ORACLE_PUSH_STEP,
    )


def _schedule(cfg, p0, lo, hi, ph: float, x) -> np.ndarray:
    """The oracle's gait schedules: offsets x (NP, 4 kk) at the knots of a push at phase ``ph``
    of step :data:`ORACLE_PUSH_STEP` -> (NP, steps, N, 4) gait parameters, p clipped to the
    box."""
    from bipedjax.model import sample_times

    n, tc, kk = cfg.n_samples, float(cfg.t_cycle), ORACLE_KNOTS
    tglob = np.arange(ORACLE_STEPS)[:, None] * tc + np.asarray(sample_times(cfg))[None, :]
    knots = (ORACLE_PUSH_STEP + ph) * tc + np.arange(kk + 1) * tc / ORACLE_KNOT_DIV
    x = np.asarray(x, np.float64).reshape(-1, kk, 4)
    out = np.broadcast_to(p0, (len(x), ORACLE_STEPS, n, 4)).copy()
    for i in range(len(x)):
        for j in range(4):
            vals = np.append(x[i, :, j], 0.0)
            out[i, :, :, j] += np.interp(tglob, knots, vals, left=0.0, right=0.0)
    return np.clip(out, lo + 1e-3, hi - 1e-3)


def _oracle_push(cfg, p0, w0, lo, hi, d: str, ph: float, size: float, threads) -> dict:
    """One push's search (docstring, item 8): SHADE over the knots' offsets, walked on the
    robot; the row of the oracle's table."""
    kk = ORACLE_KNOTS
    ep = _oracle_episode(d, ph, size)
    trace = []

    def loss(xs):
        sched = _schedule(cfg, p0, lo, hi, ph, xs)
        ms = cl.run_closed_loop(w0, cfg, [ep] * len(xs), gait_params=sched, nthread=threads)
        for x, m in zip(np.asarray(xs), ms):
            trace.append(
                dict(
                    loss=_oracle_loss(m),
                    success=bool(success(m)),
                    fell=bool(m["fell"]),
                    tilt=m["max_support_tilt_deg"],
                    x=np.asarray(x, np.float64).reshape(kk, 4).tolist(),
                )
            )
        return np.asarray([t["loss"] for t in trace[-len(ms) :]], np.float32)

    t0 = time.perf_counter()
    span = np.tile(hi - lo, kk)
    opt.minimize(
        loss,
        -span,
        span,
        algo="shade",
        pop_size=ORACLE_POP,
        generations=ORACLE_GENERATIONS,
        seed=0,
        x0=np.zeros(4 * kk),
        jax_fn=False,
    )
    top = min(trace, key=lambda t: t["loss"])
    zero = trace[0]  # x0: the base gait without a reaction
    row = dict(
        direction=d,
        phase=ph,
        size=size,
        walks=len(trace),
        held=int(sum(t["success"] for t in trace)),
        zero={k: zero[k] for k in ("success", "fell", "tilt", "loss")},
        best=top,
        least_tilt=min(t["tilt"] for t in trace if t["tilt"] is not None),
        seconds=time.perf_counter() - t0,
    )
    print(
        f"oracle {d} {size:g} cm/s at {ph:g}: tilt {zero['tilt']} -> {top['tilt']} "
        f"deg, {row['held']} of {len(trace)} walks held, {row['seconds']:.0f} s",
        flush=True,
    )
    return row


def oracle(cfg, standard: dict, tip: dict, threads) -> dict:
    """The reaction's ceiling (docstring, item 8): per push, a schedule of gait-parameter
    offsets after it, searched on the robot, that knows the push in advance."""
    p0, w0, lo, hi = _oracle_setup(cfg, standard)
    first = {(r["direction"], r["phase"]): r["first_rotated"] for r in tip["rows"]}
    cases = [(d, ph, v) for v in ORACLE_SIZES for ph in ORACLE_PHASES for d in bt.DIRECTIONS]
    cases += [  # 20 cm/s where the walks of the tipping section rotate the base gait's sole
        (d, ph, 20.0)
        for ph in ORACLE_PHASES
        for d in bt.DIRECTIONS
        if first.get((d, ph)) is not None and first[(d, ph)] <= 20.0
    ]
    rows = [_oracle_push(cfg, p0, w0, lo, hi, d, ph, v, threads) for d, ph, v in cases]
    return dict(p=p0.tolist(), rows=rows)


def ceiling(cfg, standard: dict, orc: dict, threads) -> dict:
    """The reaction's ceiling over the standard battery's pushes (docstring, item 9): the base
    gait walked without a reaction in the oracle's walk of every push cell, and the oracle's
    search on each cell it fails that the oracle section did not search."""
    p0, w0, lo, hi = _oracle_setup(cfg, standard)
    cells = [(d, ph, v) for v in bt.PUSH_SIZES for ph in bt.PUSH_PHASES for d in bt.DIRECTIONS]
    t0 = time.perf_counter()
    still = _schedule(cfg, p0, lo, hi, 0.0, np.zeros((len(cells), 4 * ORACLE_KNOTS)))
    ms = cl.run_closed_loop(  # as the searches' member 0 walks it: the schedule without offsets
        w0, cfg, [_oracle_episode(*c) for c in cells], gait_params=still, nthread=threads
    )
    base = [
        dict(
            direction=d,
            phase=ph,
            size=v,
            success=bool(success(m)),
            fell=bool(m["fell"]),
            tilt=m["max_support_tilt_deg"],
        )
        for (d, ph, v), m in zip(cells, ms)
    ]
    screen_s = time.perf_counter() - t0
    searched = {(r["direction"], r["phase"], r["size"]) for r in orc["rows"]}
    rows = [
        _oracle_push(cfg, p0, w0, lo, hi, b["direction"], b["phase"], b["size"], threads)
        for b in base
        if not b["success"] and (b["direction"], b["phase"], b["size"]) not in searched
    ]
    return dict(p=p0.tolist(), base=base, screen_seconds=screen_s, rows=rows)


def _walk_row(m: dict) -> dict:
    return dict(success=bool(success(m)), fell=bool(m["fell"]), tilt=m["max_support_tilt_deg"])


def transfer(cfg, standard: dict, orc: dict, ceil: dict, threads) -> dict:
    """Does a reaction found for one push serve others (docstring, item 10)? Each held
    schedule of the ceiling, played at its push's time on the pushes of its size and phase in
    all four directions, and on the walk without a push."""
    p0, w0, lo, hi = _oracle_setup(cfg, standard)
    base = {(b["direction"], b["phase"], b["size"]): b["success"] for b in ceil["base"]}
    rows = []
    t0 = time.perf_counter()
    for r in ceiling_summary(ceil, orc)["held"]:
        ph, size = r["phase"], r["size"]
        eps = [_oracle_episode(d, ph, size) for d in bt.DIRECTIONS]
        eps.append(bt.Episode("nominal", ORACLE_STEPS))
        x = np.asarray(r["best"]["x"], np.float64).reshape(1, -1)
        sched = np.repeat(_schedule(cfg, p0, lo, hi, ph, x), len(eps), axis=0)
        ms = cl.run_closed_loop(w0, cfg, eps, gait_params=sched, nthread=threads)
        walks = [
            dict(_walk_row(m), direction=d, base_success=base[(d, ph, size)])
            for d, m in zip(bt.DIRECTIONS, ms)
        ]
        rows.append(
            dict(
                direction=r["direction"],
                phase=ph,
                size=size,
                walks=walks,
                nominal=_walk_row(ms[-1]),
            )
        )
        print(
            f"transfer {r['direction']} {size:g} cm/s at {ph:g}: "
            + ", ".join(f"{w['direction']} {'held' if w['success'] else 'not'}" for w in walks)
            + f"; no push {'held' if rows[-1]['nominal']['success'] else 'not'}",
            flush=True,
        )
    return dict(rows=rows, seconds=time.perf_counter() - t0)


def search_law(cfg, standard: dict, eps, threads, bound: float) -> dict:
    """SHADE over the eight entries of K in [-bound, bound] (docstring, item 5) about the
    standard section's best gait; its best K and K = 0 on the standard battery's pushes."""
    best = standard_best(standard)
    lo, hi = np.asarray(cfg.lo, np.float64), np.asarray(cfg.hi, np.float64)
    p = np.clip(np.asarray(best["p"], np.float64), lo + INSET * (hi - lo), hi - INSET * (hi - lo))
    trace = []

    def loss(ks: np.ndarray) -> np.ndarray:  # (NP, 8) -> (NP,)
        out = []
        for k in np.asarray(ks, np.float64):
            w = an.feedback_gait_weights(p, k.reshape(4, 2), cfg)
            ms = cl.run_closed_loop(w, cfg, eps, nthread=threads)
            out.append(float(np.mean([episode_loss(m) for m in ms])))
            trace.append(dict(score(ms), gains=k.reshape(4, 2).tolist(), loss=out[-1]))
        return np.asarray(out, np.float32)

    t0 = time.perf_counter()
    res = opt.minimize(
        loss,
        np.full(8, -bound),
        np.full(8, bound),
        algo="shade",
        pop_size=SEARCH_POP,
        generations=SEARCH_GENERATIONS,
        seed=0,
        x0=np.zeros(8),
        jax_fn=False,
    )
    k = np.asarray(res.x, np.float64).reshape(4, 2)
    found = min(trace, key=lambda r: r["loss"])
    others = [r for r in trace if np.any(np.asarray(r["gains"]) != 0)]
    runner_up = min(others, key=lambda r: r["loss"])
    losses = np.array([r["loss"] for r in trace])
    print(f"search: best loss {found['loss']:.3f}, {found['success']}/{found['episodes']}")
    pushes = [e for e in bt.standard_battery(0).episodes if e.kind == "push"]
    w = an.feedback_gait_weights(p, k, cfg)
    w0 = an.feedback_gait_weights(p, np.zeros((4, 2)), cfg)
    conf = {
        "closed": score(cl.run_closed_loop(w, cfg, pushes, nthread=threads)),
        "open": score(run_episodes(bj.rollout(w, cfg), cfg, pushes, nthread=threads)),
        "base": score(run_episodes(bj.rollout(w0, cfg), cfg, pushes, nthread=threads)),
    }
    print(
        f"search: standard pushes closed {conf['closed']['success']}/{len(pushes)}, open "
        f"{conf['open']['success']}/{len(pushes)}, base {conf['base']['success']}/{len(pushes)}"
    )
    return {
        "p": p.tolist(),
        "bound": bound,
        "pop_size": SEARCH_POP,
        "generations": SEARCH_GENERATIONS,
        "gains": k.tolist(),
        "label": k_label(np.round(k, 3)),
        "loss": float(res.fun),
        "zero_loss": trace[0]["loss"],
        "zero_screen": {x: trace[0][x] for x in ("success", "episodes", "fell", "foot_rotated")},
        "found_screen": {x: found[x] for x in ("success", "episodes", "fell", "foot_rotated")},
        "evaluations": len(trace),
        "best_nonzero": {
            x: runner_up[x] for x in ("success", "episodes", "fell", "foot_rotated", "loss")
        }
        | {"label": k_label(np.round(np.asarray(runner_up["gains"]), 3))},
        "below_zero_loss": int(np.sum(losses < trace[0]["loss"])),
        "median_loss": float(np.median(losses)),
        "max_screen_success": int(max(r["success"] for r in trace)),
        "paper_e": float(bj.fitness(w, cfg)),
        "base_paper_e": float(bj.fitness(w0, cfg)),
        "standard_pushes": conf,
        "seconds": time.perf_counter() - t0,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--gains", type=float, nargs="+", default=[-0.5, -0.2, 0.2, 0.5])
    ap.add_argument("--screen-steps", type=int, default=8)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--quick", action="store_true", help="2 gains, 4 steps, no confirmation")
    ap.add_argument("--out", default="docs/data/feedback_gains.json")
    ap.add_argument("--doc", default=os.path.join(ROOT, "docs", "FEEDBACK.md"))
    ap.add_argument(
        "--sections",
        nargs="+",
        default=list(SECTIONS),
        choices=SECTIONS,
        help="laws: the feedback laws (screen and confirmation); grid: constant gaits over the "
        "box; standard: the grid's best on the standard battery (needs grid in --out or run)",
    )
    ap.add_argument("--merge", action="store_true", help="keep --out's other sections")
    ap.add_argument(
        "--render-only", action="store_true", help="only write --doc from --out's JSON (no walks)"
    )
    args = ap.parse_args()
    if args.render_only:
        render_page(args.out, args.doc, render)
        return
    if args.quick:
        args.gains, args.screen_steps = [-0.5, 0.5], 4
    cfg = bj.Config(double_support=DESIGN_DOUBLE_SUPPORT)
    lo, hi = np.asarray(cfg.lo, np.float64), np.asarray(cfg.hi, np.float64)
    t_all = time.perf_counter()
    cg = an.best_constant_gait(cfg)
    cg_h = cg.p.copy()
    cg_h[1] = 0.5 * (lo[1] + hi[1])
    # a parameter at its bound has no slope left (the sigmoid's): move it INSET inside
    cg_h = np.clip(cg_h, lo + INSET * (hi - lo), hi - INSET * (hi - lo))
    bases = {
        "zero weights (mid-range gait)": 0.5 * (lo + hi),
        "constant gait, H at mid-range": cg_h,
    }
    eps = screen_battery(args.screen_steps)
    out = {"bases": {}, "screen_episodes": [e.to_dict() for e in eps]}
    if args.merge and os.path.exists(args.out):
        with open(args.out) as fh:
            out = json.load(fh)
    sections = {  # each section: the section it reads, and what computes it
        "grid": (None, lambda: constant_grid(cfg, eps, args.threads)),
        "standard": ("grid", lambda: grid_on_standard(cfg, out["grid"], args.threads)),
        "search": (
            "standard",
            lambda: [search_law(cfg, out["standard"], eps, args.threads, b) for b in SEARCH_BOUNDS],
        ),
        "authority": ("standard", lambda: authority(cfg, out["standard"])),
        "tipping": ("standard", lambda: tipping(cfg, out["standard"], args.threads)),
        "oracle": (
            "tipping",
            lambda: oracle(cfg, out["standard"], out["tipping"], args.threads),
        ),
        "ceiling": (
            "oracle",
            lambda: ceiling(cfg, out["standard"], out["oracle"], args.threads),
        ),
        "transfer": (
            "ceiling",
            lambda: transfer(cfg, out["standard"], out["oracle"], out["ceiling"], args.threads),
        ),
    }
    for name, (need, compute) in sections.items():
        if name not in args.sections:
            continue
        if need is not None and need not in out:
            sys.exit(f"--sections {name} needs {need}: run it with {need}, or --merge a file")
        out[name] = compute()
    if "laws" not in args.sections:
        bases = {}

    def walk(w, episodes, mode):
        if mode == "closed":
            return cl.run_closed_loop(w, cfg, episodes, nthread=args.threads)
        return run_episodes(bj.rollout(w, cfg), cfg, episodes, nthread=args.threads)

    for name, p in bases.items():
        rows = []
        for entry in [None] + [(o, j, g) for (o, j) in ENTRIES for g in args.gains]:
            k = np.zeros((4, 2))
            if entry is not None:
                k[entry[0], entry[1]] = entry[2]
            w = an.feedback_gait_weights(p, k, cfg)
            t0 = time.perf_counter()
            s = score(walk(w, eps, "closed"))
            row = dict(
                s,
                gains=k.tolist(),
                label=k_label(k),
                paper_e=float(bj.fitness(w, cfg)),
                seconds=time.perf_counter() - t0,
            )
            rows.append(row)
            print(
                f"[{name}] {row['label']}: {s['success']}/{s['episodes']} (fell {s['fell']}), "
                f"E {row['paper_e']:.1f}",
                flush=True,
            )
        base0 = rows[0]
        better = [
            r for r in rows[1:] if (r["success"], -r["fell"]) > (base0["success"], -base0["fell"])
        ]
        best = max(rows, key=lambda r: (r["success"], -r["fell"], r is base0))
        out["bases"][name] = {"p": p.tolist(), "screen": rows}
        if args.quick:
            continue
        # the best single entries of each improving (output, axis), combined
        comb = np.zeros((4, 2))
        for o, j in ENTRIES:
            cand = [r for r in better if np.asarray(r["gains"])[o, j] != 0]
            if cand:
                comb[o, j] = np.asarray(
                    max(cand, key=lambda r: (r["success"], -r["fell"]))["gains"]
                )[o, j]
        picks = {"screen's best": np.asarray(best["gains"])}
        if np.count_nonzero(comb) > 1:
            picks["improving entries combined"] = comb
        pushes = [e for e in bt.standard_battery(0).episodes if e.kind == "push"]
        w0 = an.feedback_gait_weights(p, np.zeros((4, 2)), cfg)
        t0 = time.perf_counter()
        out["bases"][name]["standard_pushes_base"] = dict(
            score(walk(w0, pushes, "open")), seconds=time.perf_counter() - t0
        )
        conf = []
        for why, k in picks.items():
            w = an.feedback_gait_weights(p, k, cfg)
            res = {
                "why": why,
                "gains": k.tolist(),
                "label": k_label(k),
                "paper_e": float(bj.fitness(w, cfg)),
            }
            for mode in ("closed", "open"):
                t0 = time.perf_counter()
                res[mode] = dict(score(walk(w, pushes, mode)), seconds=time.perf_counter() - t0)
            conf.append(res)
            print(
                f"[{name}] standard pushes, {res['label']}: closed {res['closed']['success']}/80, "
                f"open {res['open']['success']}/80",
                flush=True,
            )
        out["bases"][name]["confirm"] = conf
    runs = out.setdefault("runs", {})
    if "laws" not in runs and "meta" in out:  # a file of before the sections
        runs["laws"] = f"{out['meta']['date']} at commit {out['meta']['commit']}"
    runs.update({sec: date_commit() for sec in args.sections})
    out["meta"] = meta(
        args=vars(args),
        seconds=time.perf_counter() - t_all,
        commit=git_commit(),
        date=datetime.date.today().isoformat(),
    )
    write_json(args.out, out)
    if args.doc:
        with open(args.doc, "w") as fh:
            fh.write(render(out))
        print(f"wrote {args.doc}")


def date_commit() -> str:
    return f"{datetime.date.today().isoformat()} at commit {git_commit()}"


def render(out: dict) -> str:
    m = out["meta"]
    a = m["args"]
    lines = [
        "# Feedback of the measured CoP: does it help a gait hold pushes?",
        "",
        "Written by `benchmarks/feedback_gains.py` (run "
        + "; ".join(f"{k} {v}" for k, v in out.get("runs", {}).items())
        + f"; the last of them ({', '.join(a['sections'])}) on "
        f"{m.get('cpu_model', '?')}, {m.get('cpus', '?')} CPUs, "
        f"load average at its end {m['loadavg_end'][0]:.2f}, "
        f"{m['seconds'] / 60:.0f} min; raw numbers in `{a['out']}`); do not edit by hand.",
        "",
        "The question behind the closed-loop target of docs/DESIGN.md: can the NARX's fed-back "
        "inputs, fed the CoP measured on the robot, make a gait hold pushes it does not hold "
        "open loop? No training here: each network is a constant gait p with a linear feedback "
        "law p(k) = p + K e(k), e = (x_real(k-1) - x_ref(k), y_real(k-1) - y_ref(k)) "
        "(`bipedjax.study.analysis.feedback_gait_weights`: two hidden nodes, the slope K at "
        "e = 0, saturating away from it), walked with the network online "
        "(`bipedjax.sim.closed_loop.run_closed_loop`, CoP filter "
        f"{cl.COP_TAU} s, delay {cl.COP_DELAY} sample). The default robot with design's double "
        f"support {DESIGN_DOUBLE_SUPPORT}. Success as the battery's: no fall, no support-foot "
        "rotation, >= 90 % of the commanded distance. Paper E (eq. 11, cm²) is the model's, "
        "with the same feedback acting on the model's own ZMP.",
        "",
        f"**Screen** ({out['screen_episodes'][0]['steps']} steps: pushes of "
        + ", ".join(f"{s:g} cm/s at phase {ph:g}" for s, ph in SCREEN_PUSHES)
        + " of step 4 in each direction, then the undisturbed walk; "
        f"{len(out['screen_episodes'])} walks, closed loop):",
        "",
    ]
    conf = [
        (name, c, b["standard_pushes_base"])
        for name, b in out["bases"].items()
        for c in b.get("confirm", [])
    ]
    screens = [b["screen"] for b in out["bases"].values()]
    laws = sum(len(r) - 1 for r in screens)
    more = sum(x["foot_rotated"] > r[0]["foot_rotated"] for r in screens for x in r[1:])
    fewer = sum(x["foot_rotated"] < r[0]["foot_rotated"] for r in screens for x in r[1:])
    sn = [
        x["paper_e"] for r in screens for x in r[1:] if np.any(np.asarray(x["gains"])[[0, 3]] != 0)
    ]
    sn_e = min(sn) if sn else float("nan")
    base_e = [r[0]["paper_e"] for r in screens]
    if conf:
        name, c, b0 = max(conf, key=lambda t: t[1]["closed"]["success"] - t[1]["open"]["success"])
        gain = 100 * (c["closed"]["success"] - c["open"]["success"]) / 80
        vs_base = 100 * (c["closed"]["success"] - b0["success"]) / 80
        best0 = max(100 * (t[1]["closed"]["success"] - t[2]["success"]) / 80 for t in conf)
        lines[-2:-2] = [
            f"**Result**: the largest closed-loop gain over the same network's open loop on the "
            f"standard battery's 80 pushes is {gain:+.1f} points ({name}, {c['label']}); over "
            f"the base gait without feedback, at most {best0:+.1f} points. "
            + (
                "So the +10 points over the open loop come from the open loop failing, not "
                "from the closed loop holding more: that network's open loop replays a model "
                f"trajectory whose loop the law destabilises (its paper E {c['paper_e']:.3g} "
                f"cm²), while on the robot it holds {vs_base:+.1f} "
                "points against its base gait without feedback. Feedback that "
                "makes a gait hold more pushes than the same gait without it (+10 points) is "
                + ("reached. " if best0 >= 10 else "not reached by any law tried here. ")
                if gain >= 10
                else "The goal of +10 points is not reached by any law tried here. "
            )
            + "In "
            f"the screens, {more} of {laws} laws rotate the support foot in more walks than "
            f"their base gait and {fewer} in fewer; the laws that move S or n give the model's "
            f"own loop a paper E of at least {sn_e:.3g} cm² (the base gaits': "
            f"{', '.join(f'{e:.4g}' for e in base_e)})." + _search_result(out),
            "",
        ]
    for name, b in out["bases"].items():
        p = ", ".join(f"{v:.2f}" for v in b["p"])
        lines += [
            f"### {name}: p = ({p}) cm",
            "",
            "| K | success | fell | foot rotated | paper E |",
            "|---|---|---|---|---|",
        ]
        for r in b["screen"]:
            lines.append(
                f"| {r['label']} | {r['success']}/{r['episodes']} | {r['fell']} | "
                f"{r['foot_rotated']} | {r['paper_e']:.4g} |"
            )
        lines.append("")
        if b.get("confirm"):
            b0 = b["standard_pushes_base"]
            lines += [
                "On the standard battery's 80 pushes (20 steps, seed 0); the base gait itself "
                f"(K = 0, closed = open) holds {b0['success']}/80 (fell {b0['fell']}). 'Open "
                "loop' replays the network's model trajectory, in which K acts on the model's own "
                "ZMP (its E in the last column):",
                "",
                "| K | why | closed loop | open loop | closed - open | closed - base | paper E |",
                "|---|---|---|---|---|---|---|",
            ]
            for c in b["confirm"]:
                d = 100 * (c["closed"]["success"] - c["open"]["success"]) / 80
                d0 = 100 * (c["closed"]["success"] - b0["success"]) / 80
                lines.append(
                    f"| {c['label']} | {c['why']} | {c['closed']['success']}/80 "
                    f"(fell {c['closed']['fell']}) | {c['open']['success']}/80 "
                    f"(fell {c['open']['fell']}) | {d:+.1f} points | {d0:+.1f} points | "
                    f"{c['paper_e']:.4g} |"
                )
            lines.append("")
    g = out.get("grid")
    if g:
        rows = sorted(g["rows"], key=lambda r: (-r["success"], r["fell"]))
        n = len(out["screen_episodes"])
        zero = next((r for r in rows if _is_mid(r["p"])), None)
        lines += [
            "## Constant gaits over the box, open loop",
            "",
            f"Every constant gait (S, H, h, n) of a {len(g['fractions'])}^4 grid at "
            f"{', '.join(f'{100 * f:g} %' for f in g['fractions'])} of each parameter's range, "
            f"on the same screen, open loop ({len(rows)} gaits, {g['seconds'] / 60:.0f} min, run "
            f"{out.get('runs', {}).get('grid', '?')}). The best hold "
            f"{rows[0]['success']}/{n} walks"
            + (
                f" (the grid's mid-range gait, the zero weights': {zero['success']}/{n})"
                if zero
                else ""
            )
            + f"; the support foot rotates in {min(r['foot_rotated'] for r in rows)} or more of "
            f"the {n} walks for every gait. The ten best:",
            "",
            "| p = (S, H, h, n) cm | success | fell | foot rotated | paper E |",
            "|---|---|---|---|---|",
        ]
        for r in rows[:10]:
            p = ", ".join(f"{v:.2f}" for v in r["p"])
            lines.append(
                f"| ({p}) | {r['success']}/{n} | {r['fell']} | {r['foot_rotated']} | "
                f"{r['paper_e']:.4g} |"
            )
        lines.append("")
    st = out.get("standard")
    if st:
        gaits, n = st["gaits"], st["episodes"]
        best = max(gaits, key=lambda x: (x["success"], -x["fell"]))
        mid = next((x for x in gaits if _is_mid(x["p"])), None)
        keys = list(dict.fromkeys(k for x in gaits for k in x["by"]))
        pushes = [k for k in keys if k.startswith("push ")]
        lines += [
            "## The grid's best on the standard battery, open loop",
            "",
            f"The grid's {len(gaits) - (mid is not None)} best gaits and its mid-range gait (the "
            f"zero weights') on the whole standard battery ({n} episodes, seed 0, 20 steps; "
            f"{st['seconds'] / 60:.1f} min, run {out.get('runs', {}).get('standard', '?')}). "
            f"The best holds {best['success']}/{n} = {100 * best['success'] / n:.0f} %"
            + (
                f", the mid-range gait {mid['success']}/{n} = {100 * mid['success'] / n:.0f} %"
                if mid
                else ""
            )
            + ". docs/DESIGN.md's battery target is the best baseline + 15 points. The small "
            "pushes and the other classes are held; the larger pushes are where every gait of "
            "this family fails open loop, mostly by a rotating support foot: at most "
            + ", ".join(
                f"{max(x['by'][k][0] for x in gaits)}/{gaits[0]['by'][k][1]} at "
                f"{k.removeprefix('push ')} cm/s"
                for k in pushes
                if max(x["by"][k][0] / x["by"][k][1] for x in gaits) < 0.5
            )
            + ".",
            "",
            "| p = (S, H, h, n) cm | standard success | fell | foot rotated | "
            + " | ".join(pushes)
            + " | other classes | paper E |",
            "|---|---|---|---|" + "---|" * len(pushes) + "---|---|",
        ]
        for x in sorted(gaits, key=lambda x: (-x["success"], x["fell"])):
            p = ", ".join(f"{v:.2f}" for v in x["p"])
            other = [x["by"][k] for k in keys if k not in pushes]
            lines.append(
                f"| ({p}){' (mid-range)' if _is_mid(x['p']) else ''} | "
                f"{x['success']}/{n} ({100 * x['success'] / n:.0f} %) | {x['fell']} | "
                f"{x['foot_rotated']} | "
                + " | ".join(f"{x['by'][k][0]}/{x['by'][k][1]}" for k in pushes)
                + f" | {sum(a for a, _ in other)}/{sum(b for _, b in other)} | "
                f"{x['paper_e']:.4g} |"
            )
        lines.append("")
    searches = out.get("search") or []
    if searches:
        sr0 = searches[0]
        p = ", ".join(f"{v:.2f}" for v in sr0["p"])
        z = sr0["zero_screen"]
        lines += [
            "## All eight entries of K at once: a search on the robot",
            "",
            f"SHADE (bipedjax's own, `minimize` on a NumPy objective: the host ask/tell loop), "
            f"NP {sr0['pop_size']}, {sr0['generations']} generations, over K in [-b, b]^8 cm per "
            f"cm about the standard section's best gait p = ({p}) cm (run "
            f"{out.get('runs', {}).get('search', '?')}); K = 0 is member 0 (screen: "
            f"{z['success']}/{z['episodes']}, fell {z['fell']}, foot rotated {z['foot_rotated']}, "
            f"loss {sr0['zero_loss']:.3f}). The loss is the mean over the screen's walks, "
            "closed loop, of the physics search's episode loss "
            "(`bipedjax.study.physics_search.episode_loss`: failure, fall, distance shortfall, "
            "support-sole tilt, CoP margin). The best K of each search then walks the standard "
            "battery's 80 pushes (20 steps, seed 0), closed and open loop, beside the base gait "
            "without feedback.",
            "",
            "| b | networks walked | min | loss below K = 0's | median loss | best screen "
            "success | best K (loss) | best K other than 0: screen, loss | standard pushes: "
            "closed / open / base | closed - open | closed - base | paper E |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for sr in searches:
            c = sr["standard_pushes"]
            n = c["closed"]["episodes"]
            d_base = 100 * (c["closed"]["success"] - c["base"]["success"]) / n
            nz = sr["best_nonzero"]
            nz_text = (
                "the same"
                if nz["label"] == sr["label"]
                else f"{nz['label']}: {nz['success']}/{nz['episodes']}, {nz['loss']:.3f}"
            )
            d_open = 100 * (c["closed"]["success"] - c["open"]["success"]) / n
            lines.append(
                f"| {sr['bound']:g} | {sr['evaluations']} | {sr['seconds'] / 60:.0f} | "
                f"{sr['below_zero_loss']} | {sr['median_loss']:.3f} | "
                f"{sr['max_screen_success']}/{z['episodes']} | "
                f"{sr['label']} ({sr['loss']:.3f}) | {nz_text} | "
                f"{c['closed']['success']}/{n} / {c['open']['success']}/{n} / "
                f"{c['base']['success']}/{n} | {d_open:+.1f} points | {d_base:+.1f} points | "
                f"{sr['paper_e']:.4g} |"
            )
        lines.append("")
    au = out.get("authority")
    if au:
        pg = ", ".join(f"{v:.2f}" for v in au["p"])
        lines += [
            "## The feedback's lever: what one cm of a gait parameter moves",
            "",
            "A law p(k) = p + K e(k) moves the robot only through the gait of eq. 3, which keeps "
            "the trunk upright and both soles flat: a parameter moves the hips and the swing "
            "sole, and with them the centre of mass over the support ankle. The derivatives of "
            "the model's centre of mass (the 7 mass points of MODEL.md §1, design's double "
            f"support) and swing sole with respect to each parameter, at p = ({pg}) cm (the "
            "standard section's best gait), over the step's "
            f"{au['samples']} samples (forward mode, no walks; run "
            f"{out.get('runs', {}).get('authority', '?')}). Only the entries that move "
            "something are listed; h moves the hips only vertically and H only the swing "
            "sole's height, so they move the centre of mass horizontally only through the "
            "knees and the swing leg." + _lever_reading(au),
            "",
            "| measure | per cm of | largest over the step | "
            + " | ".join(f"at t/Tc = {f:g}" for f in au["phases"])
            + " | share of the step below a tenth of its largest |",
            "|---|---|---|" + "---|" * len(au["phases"]) + "---|",
        ]
        for r in au["rows"]:
            lines.append(
                f"| {r['measure']} | {r['parameter']} | {r['max']:.3f} | "
                + " | ".join(f"{v:+.3f}" for v in r["at_phases"])
                + f" | {100 * r['below_tenth']:.0f} % |"
            )
        lines.append("")
    tip = out.get("tipping")
    if tip:
        lines += _tipping_lines(tip, out.get("runs", {}).get("tipping", "?"))
    orc = out.get("oracle")
    if orc:
        lines += _oracle_lines(orc, out.get("runs", {}).get("oracle", "?"))
    if orc and out.get("ceiling"):
        lines += _ceiling_lines(out["ceiling"], orc, out.get("runs", {}).get("ceiling", "?"))
    if out.get("ceiling") and out.get("transfer"):
        lines += _transfer_lines(out["transfer"], out.get("runs", {}).get("transfer", "?"))
    return "\n".join(lines) + "\n"


def ceiling_summary(ceil: dict, orc: dict) -> dict:
    """What the ceiling section found: the push cells the base gait fails without a reaction
    (``failed``), the searched rows of those cells (the oracle section's and the ceiling's),
    those a schedule found holds (``held``), and how the screen's walks agree with the oracle
    section's walks without a reaction (``agree`` of ``both``)."""
    key = lambda r: (r["direction"], r["phase"], r["size"])  # noqa: E731
    zero = {key(r): r["zero"]["success"] for r in orc["rows"]}
    failed = [b for b in ceil["base"] if not b["success"]]
    rows = {key(r): r for r in orc["rows"] + ceil["rows"]}
    searched = [rows[key(b)] for b in failed if key(b) in rows]
    both = [b for b in ceil["base"] if key(b) in zero]
    return dict(
        cells=len(ceil["base"]),
        failed=failed,
        searched=searched,
        held=[r for r in searched if r["held"]],
        agree=sum(1 for b in both if zero[key(b)] == b["success"]),
        both=len(both),
    )


def _ceiling_lines(ceil: dict, orc: dict, run: str) -> list[str]:
    """The ceiling section: the oracle's search over every push cell the base gait fails."""
    sm = ceiling_summary(ceil, orc)
    n, held, failed = sm["cells"], sm["held"], sm["failed"]
    need = math.ceil(0.10 * n)
    walks = sum(r["walks"] for r in ceil["rows"])
    minutes = (ceil["screen_seconds"] + sum(r["seconds"] for r in ceil["rows"])) / 60
    pg = ", ".join(f"{v:.2f}" for v in ceil["p"])
    names = ", ".join(f"{r['direction']} {r['size']:g} cm/s at {r['phase']:g}" for r in held)
    if len(held) < need:
        verdict = (
            f"the schedules found hold {len(held)} of them, {100 * len(held) / n:.1f} points "
            f"of the {n} pushes, against the {need} pushes (+10 points) the closed-loop target "
            "asks of a feedback law over its own open loop. A law's outputs in a walk are one "
            "such schedule, so a feedback law gains more than that over this gait only through "
            "schedules these searches missed, found from the measured CoP rather than from "
            "the push"
        )
    else:
        verdict = (
            f"the schedules found hold {len(held)} of them, {100 * len(held) / n:.1f} points "
            f"of the {n} pushes, at least the {need} pushes (+10 points) the closed-loop target "
            "asks of a feedback law over its own open loop. So the robot's physics does not "
            "rule that target out for this gait, in these walks: a reaction through the gait "
            "parameters exists. What is missing is a law that finds it from the measured CoP, "
            "without knowing the push (the linear laws above and a NARX fitted to the oracle's "
            "schedules do not)"
        )
    by_size = {}
    for b in failed:
        by_size.setdefault(b["size"], [0, 0])[0] += 1
    for r in held:
        by_size[r["size"]][1] += 1
    text = [
        "## The ceiling over the battery's pushes: every push the base gait fails",
        "",
        f"The oracle's base gait p = ({pg}) cm, walked without a reaction in the oracle's walk "
        f"({ORACLE_STEPS} steps, the push in step {ORACLE_PUSH_STEP}: the standard battery "
        "walks 20 steps with the push in step 4) of each of the standard battery's "
        f"{n} push cells (4 directions x phases "
        + ", ".join(f"{v:g}" for v in bt.PUSH_PHASES)
        + " x "
        + ", ".join(f"{v:g}" for v in bt.PUSH_SIZES)
        + f" cm/s), fails {len(failed)} of them. These walks agree with the oracle section's "
        f"walks without a reaction in {sm['agree']} of the {sm['both']} cells both walked. The "
        f"oracle section searched {len(sm['searched']) - len(ceil['rows'])} of the "
        f"{len(failed)}; this section searches the other {len(ceil['rows'])} with the same "
        f"search ({walks} walks, {minutes:.0f} min; run {run}).",
        "",
        f"**Reading**: of the {len(failed)} pushes the base gait fails, {verdict}."
        + (f" Held: {names}." if held else ""),
        "",
        "| cm/s | pushes failed without a reaction (of "
        f"{4 * len(bt.PUSH_PHASES)}) | held by a schedule found |",
        "|---|---|---|",
    ]
    for size in sorted(by_size):
        text.append(f"| {size:g} | {by_size[size][0]} | {by_size[size][1]} |")
    return text + ["", "The cells this section searched:", ""] + _search_table(ceil["rows"])


def gained(r: dict) -> list[str]:
    """The transfer row ``r``'s other directions whose push its schedule holds and the base
    gait fails."""
    return [
        w["direction"]
        for w in r["walks"]
        if w["direction"] != r["direction"] and w["success"] and not w["base_success"]
    ]


def _transfer_lines(tr: dict, run: str) -> list[str]:
    """The transfer section: each held schedule on the other directions' pushes and no push."""
    rows = tr["rows"]

    def broke(r):  # the other directions' pushes the base gait holds that it fails
        return [w["direction"] for w in r["walks"] if w["base_success"] and not w["success"]]

    own = sum(
        1 for r in rows for w in r["walks"] if w["direction"] == r["direction"] and w["success"]
    )
    serve = [r for r in rows if gained(r)]
    nb = sum(len(broke(r)) for r in rows)
    calm = [r for r in rows if r["nominal"]["success"]]
    text = [
        "## Does a reaction found for one push serve others?",
        "",
        "Each schedule of the two sections above that holds its push, played at that push's "
        f"time (step {ORACLE_PUSH_STEP}, the same phase) on the pushes of the same size and "
        "phase in all four directions, and on the walk without a push "
        f"({sum(len(r['walks']) + 1 for r in rows)} walks, {tr['seconds']:.0f} s; run {run}).",
        "",
        f"**Reading**: replayed, {own} of the {len(rows)} schedules hold their own push again. "
        f"{len(serve)} of the {len(rows)} {'holds' if len(serve) == 1 else 'hold'} a push of "
        "another direction that the base gait "
        f"fails; {nb} {'walk fails' if nb == 1 else 'walks fail'} a push of another direction "
        "that the base gait holds; "
        f"{len(calm)} of the {len(rows)} keep the walk without a push held. "
        + (
            "No reaction found here holds a push of another direction that the base gait "
            "fails, so a feedback law must tell from the measured CoP which way a push came"
            if not serve
            else "Reactions that hold pushes of other directions too: "
            + ", ".join(f"{r['direction']} {r['size']:g} cm/s at {r['phase']:g}" for r in serve)
        )
        + (
            "; and a law must not react without a push, where "
            f"{len(rows) - len(calm)} of the schedules "
            + ("fails" if len(rows) - len(calm) == 1 else "fail")
            + " the walk."
            if len(calm) < len(rows)
            else "."
        )
        + " The NARX reacts at each sample to the CoP of the sample before (MODEL.md §5) and "
        "keeps no state of when a push came.",
        "",
        "| schedule found for | held again | other directions held (base gait fails them) | "
        "other directions failed (base gait holds them) | no push: held, tilt ° |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        again = next(w for w in r["walks"] if w["direction"] == r["direction"])
        text.append(
            f"| {r['direction']} {r['size']:g} cm/s at {r['phase']:g} | "
            f"{'yes' if again['success'] else 'no'} | {', '.join(gained(r)) or '-'} | "
            f"{', '.join(broke(r)) or '-'} | {'yes' if r['nominal']['success'] else 'no'}, "
            f"{_deg(r['nominal']['tilt'])} |"
        )
    return text + [""]


def _deg(v) -> str:
    return "-" if v is None else f"{v:.2f}"


def _oracle_lines(orc: dict, run: str) -> list[str]:
    """The oracle section: the reaction's ceiling, per push."""
    rows = orc["rows"]
    pg = ", ".join(f"{v:.2f}" for v in orc["p"])
    walks = sum(r["walks"] for r in rows)
    minutes = sum(r["seconds"] for r in rows) / 60
    held = [r for r in rows if r["held"]]
    by = {}
    for r in rows:
        by.setdefault(r["size"], []).append(r)
    reading = "; ".join(
        f"of the {len(v)} pushes of {k:g} cm/s, {sum(1 for r in v if r['held'])} held by a "
        f"schedule found, the least tilt found {min(r['least_tilt'] for r in v):.2f}-"
        f"{max(r['least_tilt'] for r in v):.2f}° (without a reaction "
        f"{min(r['zero']['tilt'] for r in v):.2f}-{max(r['zero']['tilt'] for r in v):.2f}°)"
        for k, v in sorted(by.items(), reverse=True)
    )
    text = [
        "## The reaction's ceiling: a schedule that knows the push",
        "",
        "A feedback law acts on the robot only through the gait parameters it outputs; in one "
        "walk its outputs are one schedule p(t). Here, for each push, SHADE (bipedjax's own, "
        f"`minimize` on a NumPy objective; NP {ORACLE_POP}, {ORACLE_GENERATIONS} generations, "
        "the schedule without a reaction as member 0) searches offsets of all four parameters "
        f"after the push, piecewise linear between {ORACLE_KNOTS} knots Tc/{ORACLE_KNOT_DIV} "
        "apart from the push's start and back to the base gait at the next, each offset "
        "within the box's width and p clipped to the box, walked on the robot "
        "(`run_closed_loop(..., gait_params=...)`, which plays the schedule through the WPG "
        "and IK in place of the network's outputs). The schedule knows the push in advance "
        "and needs no sensor, so it can do what any feedback of the measured CoP can, and "
        f"more. Base gait p = ({pg}) cm (the standard section's best), walks of "
        f"{ORACLE_STEPS} steps with the push in step {ORACLE_PUSH_STEP}; the loss is "
        "failure, fall, distance shortfall and the support sole's largest tilt "
        f"({walks} walks, {minutes:.0f} min; run {run}).",
        "",
        f"**Reading**: {reading}. "
        + (
            "No schedule found holds any of these pushes: within this search, no reaction "
            "through the gait parameters, with or without the measured CoP, makes them held."
            if not held
            else f"{len(held)} of the {len(rows)} pushes are held by a schedule found ("
            + ", ".join(f"{r['direction']} {r['size']:g} cm/s at {r['phase']:g}" for r in held)
            + "): there a reaction through the gait parameters holds what the base gait does "
            "not, beyond the tipping section's flat-footed bound. A feedback law of the NARX "
            "would have to produce such a schedule from what it measures: its p(k) is a "
            "function of x_real(k-1), y_real(k-1), x_ref(k), y_ref(k) alone (MODEL.md §5, no "
            "other state), so of the CoP and the step's phase, not of the time since the push. "
            "A NARX fitted by hand to the schedules of the 20 and 30 cm/s pushes (the same "
            "schedules, found before the 45 cm/s ones were added) held none of the pushes: "
            "[log/DESIGN.md](log/DESIGN.md#a-narx-fitted-to-the-oracles-schedules-2026-12-24)."
        ),
        "",
    ]
    return text + _search_table(rows)


def _search_table(rows: list[dict]) -> list[str]:
    """The oracle's searches, a row each: the push, the walk without a reaction, the best."""
    text = [
        "| push | at t/Tc | cm/s | without a reaction: tilt °, fell | best schedule found: "
        "tilt °, fell, held | walks held of walked |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        z, b = r["zero"], r["best"]
        text.append(
            f"| {r['direction']} | {r['phase']:g} | {r['size']:g} | {_deg(z['tilt'])}, "
            f"{'yes' if z['fell'] else 'no'} | {_deg(b['tilt'])}, "
            f"{'yes' if b['fell'] else 'no'}, {'yes' if b['success'] else 'no'} | "
            f"{r['held']}/{r['walks']} |"
        )
    return text + [""]


def _tipping_lines(tip: dict, run: str) -> list[str]:
    """The tipping section: the rigid robot's bound against the walks, and what it leaves of
    docs/DESIGN.md's battery target."""
    rows = tip["rows"]
    pg = ", ".join(f"{v:.2f}" for v in tip["p"])
    held = [r["largest_held"] or 0.0 for r in rows]
    box_top = max(rows, key=lambda r: r["box_limit"])
    rel = [
        r["first_rotated"] / r["limit"] - 1 for r in rows if r["first_rotated"] and r["limit"] > 0
    ]
    near = sum(abs(x) <= 0.25 for x in rel)
    above = [
        r
        for r in rows
        if r["first_rotated"] and r["limit"] > 0 and r["first_rotated"] > 1.5 * r["limit"]
    ]
    top = max(held)
    lost = [v for v in tip["standard_push_sizes"] if v > top]
    n_std = tip["standard_episodes"]
    big = tip["grid_big"]
    most = max(big["gaits"], key=lambda g: g["held"])
    ceiling = (n_std - len(lost) + most["held"]) / n_std
    sizes = sorted(set(lost))
    box_any = max(r["box_limit_any_zmp"] for r in rows)
    text = [
        "## How large a push the robot takes flat-footed: the rigid robot's bound",
        "",
        "The battery's push is a force on the trunk for "
        f"{bt.PUSH_DURATION:g} s; an episode fails when the support sole tilts by more than "
        "2° (`sim.batch.FOOT_ROTATION_DEG`). With the servos holding the pose the robot is a "
        "rigid body on its support region; `bipedjax.study.tipping.tip_bound` gives the push "
        "at which it starts to pivot about the edge (onset: the push's moment about the edge "
        "exceeds the ground's, from the nominal ZMP's distance d to that edge) and the push that "
        "tips it by 2° (the rigid inverted pendulum on the edge, closed form; "
        "tests/test_tipping.py checks it against an integration exact in the angle). A gait "
        "acts only through eq. 3's joint angles, which keep the soles flat; this is what the "
        "pose and its ZMP at the push allow before any reaction. Below, the bound of the "
        f"standard section's best gait p = ({pg}) cm at each push direction and phase of the "
        "standard battery (the pose and ZMP at the push's midpoint), the same bound with the "
        "ZMP at the far edge of the support region (what any ZMP could allow in that pose), "
        f"the largest bound over a {len(tip['grid'])}^4 grid of constant gaits in the box "
        f"({tip['gaits']} gaits, fractions "
        + ", ".join(f"{v:g}" for v in tip["grid"])
        + "), and that gait walked in MuJoCo (20 steps, push in step 4, open loop) at every "
        f"push size from {min(TIP_SIZES):g} to {max(TIP_SIZES):g} cm/s in steps of "
        f"{TIP_SIZES[1] - TIP_SIZES[0]:g} ({len(rows) * len(TIP_SIZES)} walks, "
        f"{tip['seconds']:.0f} s; run {run}).",
        "",
        "**Reading**: the walks' first push that rotates the sole (or fells the robot) is "
        "within ±25 % of the rigid bound in "
        f"{near} of {len(rel)} cells; it is more than 1.5 x the bound in {len(above)} ("
        + ", ".join(f"{r['direction']} at phase {r['phase']:g}" for r in above)
        + ": in single support a push toward the swing sole, which is "
        f"{tip['p'][1]:g} cm above the floor at most and catches the robot). The largest push "
        "this gait holds in any cell is "
        f"{top:g} cm/s; the largest rigid bound of any gait of the grid in any cell is "
        f"{box_top['box_limit']:.1f} cm/s ({box_top['direction']} at phase "
        f"{box_top['phase']:g}). So the standard battery's {len(lost)} pushes of "
        + " and ".join(f"{v:g}" for v in sizes)
        + " cm/s are beyond what this gait holds flat-footed in every direction and phase"
        + (
            ", and beyond the rigid bound of every constant gait of the grid"
            if sizes and box_top["box_limit"] < min(sizes)
            else ""
        ),
    ]
    pm = ", ".join(f"{v:.2f}" for v in most["p"])
    text[-1] += (
        f" (with the ZMP anywhere in the support region, the grid's largest bound is "
        f"{box_any:.1f} cm/s). Walked in MuJoCo, every constant gait of the "
        f"{len(GRID_FRACTIONS)}^4 grid of the section above ({len(big['gaits'])} gaits) holds "
        f"at most {most['held']} of those {big['pushes']} pushes (p = ({pm}) cm; "
        f"{len(big['gaits']) * big['pushes']} walks, {big['seconds']:.0f} s)"
    )
    t = tip.get("design_target")
    if t:
        top_n, need = n_std - len(lost) + most["held"], math.ceil(t["target"] * n_std - 1e-9)
        text[-1] += (
            f". A gait of the grid then reaches at most {top_n}/{n_std} = "
            f"{100 * ceiling:.1f} % of the standard battery; docs/DESIGN.md's target, "
            f"{100 * t['target']:.1f} % ({t['baseline']} {100 * t['rate']:.1f} % + 15 points), "
            f"needs {need} of {n_std}"
            + (
                ": out of the grid's reach without holding pushes of "
                + " and ".join(f"{v:g}" for v in sizes)
                + " cm/s flat-footed, by a ZMP far from the pushed edge at the push (the "
                "any-ZMP column) or by a reaction within the push's tenth of a second."
                if top_n < need
                else f": a gait of the grid reaches it only if it loses at most "
                f"{top_n - need} of the battery's other {n_std - len(lost)} episodes and holds "
                f"as many of the large pushes as the grid's best ({most['held']})."
            )
        )
    else:
        text[-1] += "."
    text += [
        "",
        "| push | at t/Tc | d cm | onset cm/s | 2° bound cm/s | any ZMP cm/s | grid's largest "
        "bound cm/s | walks: first rotated or fell, cm/s | walks: largest held cm/s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        fr = "-" if r["first_rotated"] is None else f"{r['first_rotated']:g}"
        lh = "-" if r["largest_held"] is None else f"{r['largest_held']:g}"
        text.append(
            f"| {r['direction']} | {r['phase']:g} | {r['margin']:.2f} | {r['onset']:.1f} | "
            f"{r['limit']:.1f} | {r['limit_any_zmp']:.1f} | {r['box_limit']:.1f} | {fr} | {lh} |"
        )
    return text + [""]


def _lever_reading(au: dict) -> str:
    """The lever paragraph's reading: the largest CoM shift a law of each search box makes per
    cm of CoP deviation, and where in the step the two main levers vanish."""
    row = {(r["measure"], r["parameter"]): r for r in au["rows"]}
    sx, ny = row[("CoM x", "S")], row[("CoM y", "n")]
    box = ", ".join(
        f"±{b:g}: {b * sx['max']:.3f} cm forward or back and {b * ny['max']:.3f} cm sideways"
        for b in SEARCH_BOUNDS
    )
    return (
        " The levers are S for the centre of mass's x and n for its y. So one entry of K in "
        "a search box moves the centre of mass, per cm of CoP deviation, by at most "
        f"({box}); S's lever is {abs(sx['at_phases'][2]):.3f} at mid-step and n's "
        f"{abs(ny['at_phases'][0]):.3f} at the step's ends "
        f"(below a tenth of their largest in {100 * sx['below_tenth']:.0f} % and "
        f"{100 * ny['below_tenth']:.0f} % of the step). These are levers on positions; a fast "
        "change of p also moves the ZMP through the hips' acceleration, the model's loop gain "
        "(docs/DESIGN.md), which is where the larger laws' model loops go unstable (their "
        "paper E above)."
    )


def _search_result(out: dict) -> str:
    """The Result paragraph's sentence on the searches of the whole law (or "")."""
    searches = out.get("search") or []
    if not searches:
        return ""
    walked = sum(sr["evaluations"] for sr in searches)
    below = sum(sr["below_zero_loss"] for sr in searches)
    gains = [
        100
        * (sr["standard_pushes"]["closed"]["success"] - sr["standard_pushes"]["base"]["success"])
        / sr["standard_pushes"]["closed"]["episodes"]
        for sr in searches
    ]
    return (
        f" The searches of all eight entries of K at once on the robot (last section; "
        f"{walked} networks walked, boxes "
        + ", ".join(f"±{sr['bound']:g}" for sr in searches)
        + f") find {below} laws whose screen loss is below K = 0's; their best, on the 80 "
        f"pushes, {max(gains):+.1f} points against the base gait."
    )


#: The default robot's bounds of (S, H, h, n) (for naming the mid-range gait in the grid).
LO_HI = (bj.Config().lo, bj.Config().hi)


if __name__ == "__main__":
    main()
