"""Laws with a state: does a reaction found on the robot hold pushes it was not found for?

docs/FEEDBACK.md's ceiling section found schedules of the four gait parameters after a push,
searched on the robot for the push they meet, that hold 12 of the 44 standard-battery push
cells its base gait (the standard section's best constant gait) fails; its transfer section
found each specific to its push. The NARX (MODEL.md §5) reacts at every sample to the CoP of
the sample before and keeps no state of when a push came. This script builds two laws that
do, and walks them with ``run_closed_loop(..., law=...)``: the measured CoP, filtered and
delayed as the network gets it, in the support sole's frame.

Both laws share a trigger: a calibration walk of the base gait without a push gives the CoP the
law expects at each control sample; the first sample from step 1 on whose measured CoP departs
from it by more than a threshold (cm, in x or y) triggers the law, once per walk.

1. **The reaction library** (``--sections library``, :class:`LibraryLaw`): at its trigger it
   picks, of the standard battery's 80 push cells (4 directions x 4 phases x 5 sizes) walked
   in the oracle's walk without a reaction, the one whose departure at its own trigger is
   nearest (the phase of the step the trigger came in weighed too), and plays that cell's
   schedule of the ceiling section (none where no schedule held it) from the push time it
   infers (its trigger less that cell's own delay of detection). Walked (a) in the oracle's
   walks of the 80 cells, where the library was built (in sample); (b) the same with each
   cell's own entry left out (leave one out); (c) the standard battery's 103 episodes (20
   steps, the push in step 4: the same cells in another walk); (d) :data:`TEST_PUSHES` random
   pushes of seed :data:`TEST_SEED` (a uniform direction, size in [0, 45] cm/s, phase in
   [0, 1) of step 4 of 20), none a cell of the library: held out.
2. **A linear reflex** (``--sections linear``, :class:`LinearReflex`): :data:`WAIT` samples
   after its trigger it takes the CoP's departure f (2,) cm and plays offsets of the gait
   parameters sum_j hat_j(t - t_trigger) A_j f (piecewise linear over :data:`KNOTS` knots
   Tc / :data:`KNOT_DIV` apart, then back to the base gait); the 24 entries of A (each within
   +-(hi - lo) / :data:`BOX_DIV` of its parameter per cm) are searched by bipedjax's SHADE
   through ``minimize`` (host loop) on :data:`TRAIN_PUSHES` random pushes of seed
   :data:`TRAIN_SEED` in step 2 of :data:`TRAIN_STEPS`-step walks, the oracle's loss
   averaged; A = 0 (the base gait) is member 0. Its best A then walks (c) and (d), neither of
   which it saw.

Each law is compared with the base gait walked without a reaction on the same walks (its open
loop: a law that returns the base gait). The target it is measured against is docs/DESIGN.md's:
closed loop >= open loop + 10 points on the pushes. Writes ``--out`` (JSON) and ``--doc``
(docs/REFLEX.md).

    PYTHONPATH=$PWD .venv/bin/python benchmarks/reflex_laws.py [--sections library linear]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

import bipedjax as bj
from bipedjax import optimizers as opt
from bipedjax.sim import battery as bt
from bipedjax.sim import closed_loop as cl
from bipedjax.sim.batch import success
from bipedjax.study.design import DESIGN_DOUBLE_SUPPORT

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import feedback_gains as fg  # noqa: E402
from _common import ROOT, command, git_commit, meta, render_page, utc_now, write_json  # noqa: E402

SECTIONS = ("library", "linear")
#: The library's trigger (cm of departure in x or y) and its weight of the phase mismatch (cm
#: per control sample) in the nearest-cell distance.
LIBRARY_THRESHOLD, PHASE_WEIGHT = 0.2, 0.3
#: The linear reflex's trigger (cm), the samples it waits for its feature, its knots.
LINEAR_THRESHOLD, WAIT, KNOTS, KNOT_DIV = 0.5, 3, 3, 2
#: The linear reflex's search: population, generations, training pushes, their seed and the
#: steps of their walk (the push in the oracle's step 2: 7 steps walked after it).
POP, GENERATIONS, TRAIN_PUSHES, TRAIN_SEED, TRAIN_STEPS = 12, 20, 32, 2, 10
#: The linear reflex's box: each entry of A within +-(hi - lo) / BOX_DIV of its parameter per cm.
BOX_DIV = 10.0
#: The held-out random pushes: how many, their seed, their walk's steps.
TEST_PUSHES, TEST_SEED, TEST_STEPS = 80, 1, 20
#: The pushes near a held cell: its size scaled by these at its phase, its phase plus these.
NEAR_SIZES, NEAR_PHASES = (0.9, 1.1), (0.02, 0.04)


def random_pushes(seed: int, m: int, steps: int, push_step: int) -> list[bt.Episode]:
    """``m`` pushes drawn (seeded) as :func:`bipedjax.sim.battery.random_battery` draws them,
    in step ``push_step``."""
    return list(bt.random_pushes(m, seed, steps, push_step))


class _Base:
    """A law's shared part: the base gait p0 in the box, the calibration CoP, the trigger."""

    def __init__(self, cfg, p0, lo, hi, calib: np.ndarray, threshold: float, b: int):
        self.n, self.tc = cfg.n_samples, float(cfg.t_cycle)
        self.dts = self.tc / (self.n - 1)
        self.p0, self.lo, self.hi = np.asarray(p0), np.asarray(lo), np.asarray(hi)
        self.calib, self.threshold = calib, threshold
        self.trigger = np.full(b, -1)  # the measured sample that triggered (-1: none)

    def start(self, rows, s, k, cop):
        """(m, t, dev, out): the measured sample, the time of (s, k), the departure (R, 2) and
        the base gait (R, 4); triggers the rows that depart now."""
        m = s * (self.n - 1) + k - cl.COP_DELAY
        out = np.broadcast_to(self.p0, (len(rows), 4)).copy()
        dev = cop - self.calib[min(max(m, 0), len(self.calib) - 1)]
        new = (self.trigger[rows] < 0) & (s >= 1) & (np.abs(dev).max(1) > self.threshold)
        self.trigger[rows[new]] = m
        return m, s * self.tc + k * self.dts, dev, out

    def clip(self, p):
        return np.clip(p, self.lo + 1e-3, self.hi - 1e-3)


def flat_law(p0, lo, hi):
    """The open loop of these laws: the base gait at every sample."""
    p = np.clip(np.asarray(p0), np.asarray(lo) + 1e-3, np.asarray(hi) - 1e-3)
    return lambda rows, s, k, cop: np.broadcast_to(p, (len(rows), 4))


class LibraryLaw(_Base):
    """The reaction library (module docstring, item 1). ``library``: dicts of ``cell``
    (direction, phase, size), ``sig`` (2,) cm the departure at its trigger, ``phase`` the
    trigger's sample in its step, ``lat`` s from the push to the trigger, ``x`` (knots, 4) the
    schedule's offsets or None; ``own``: per walk, a cell left out of its choice, or None."""

    def __init__(self, cfg, p0, lo, hi, calib, library, b, own=None):
        super().__init__(cfg, p0, lo, hi, calib, LIBRARY_THRESHOLD, b)
        self.library, self.own = library, own
        self.pick: list[dict | None] = [None] * b
        kk = fg.ORACLE_KNOTS
        self.knots = np.arange(kk + 1) * self.tc / fg.ORACLE_KNOT_DIV

    def _choose(self, r: int, dev: np.ndarray, ph: int) -> dict:
        best, bd = None, np.inf
        for e in self.library:
            if self.own is not None and e["cell"] == self.own[r]:
                continue
            dph = abs(ph - e["phase"])
            dist = np.linalg.norm(dev - e["sig"]) + PHASE_WEIGHT * min(dph, self.n - 1 - dph)
            if dist < bd:
                best, bd = e, dist
        return best

    def __call__(self, rows, s, k, cop):
        m, t, dev, out = self.start(rows, s, k, cop)
        for j, r in enumerate(rows):
            md = self.trigger[r]
            if md < 0:
                continue
            if self.pick[r] is None:
                self.pick[r] = self._choose(r, dev[j], md % (self.n - 1))
            e = self.pick[r]
            if e["x"] is None:
                continue
            tau = t - (md * self.dts - e["lat"])
            for q in range(4):
                vals = np.append(e["x"][:, q], 0.0)
                out[j, q] += np.interp(tau, self.knots, vals, left=0.0, right=0.0)
        return self.clip(out)


class LinearReflex(_Base):
    """The linear reflex (module docstring, item 2). ``a`` (G, KNOTS, 4, 2) cm per cm, one
    reflex per group; ``group`` (B,) each walk's."""

    def __init__(self, cfg, p0, lo, hi, calib, a, group):
        super().__init__(cfg, p0, lo, hi, calib, LINEAR_THRESHOLD, len(group))
        self.a, self.group = np.asarray(a, np.float64), np.asarray(group)
        self.f = np.full((len(group), 2), np.nan)

    def __call__(self, rows, s, k, cop):
        m, t, dev, out = self.start(rows, s, k, cop)
        md = self.trigger[rows]
        grab = (md >= 0) & (m == md + WAIT)
        self.f[rows[grab]] = dev[grab]
        act = (md >= 0) & np.isfinite(self.f[rows, 0])
        if np.any(act):
            r = rows[act]
            tau = t - self.trigger[r] * self.dts
            width = self.tc / KNOT_DIV
            hat = np.maximum(0.0, 1.0 - np.abs(tau[:, None] - np.arange(KNOTS) * width) / width)
            out[act] += np.einsum("rj,rjqa,ra->rq", hat, self.a[self.group[r]], self.f[r])
        return self.clip(out)


def bound(cfg) -> np.ndarray:
    """(KNOTS * 8,) the linear reflex's box: +-(hi - lo) / BOX_DIV per cm, A's entries flat."""
    span = np.asarray(cfg.hi, np.float64) - np.asarray(cfg.lo, np.float64)
    return np.broadcast_to((span / BOX_DIV)[None, :, None], (KNOTS, 4, 2)).reshape(-1).copy()


def calibration(cfg, w0, p0, lo, hi, steps: int, threads) -> np.ndarray:
    """The base gait's measured CoP at every control sample of a walk without a push."""
    ep = bt.Episode("nominal", steps)
    out = cl.run_closed_loop(w0, cfg, [ep], record=True, law=flat_law(p0, lo, hi), nthread=threads)
    return out[0]["cop"]


def compare(opened: list[dict], closed: list[dict], eps, law) -> dict:
    """The counts of a law's walks against the open loop's on the same episodes."""
    so = [bool(success(m)) for m in opened]
    sc = [bool(success(m)) for m in closed]
    push = [e.kind == "push" for e in eps]
    fired = [bool(t >= 0) for t in law.trigger]
    return dict(
        walks=len(eps),
        pushes=sum(push),
        open=so,
        closed=sc,
        push=push,
        open_pushes=sum(o for o, p in zip(so, push) if p),
        closed_pushes=sum(c for c, p in zip(sc, push) if p),
        gained=sum(c and not o for o, c, p in zip(so, sc, push) if p),
        lost=sum(o and not c for o, c, p in zip(so, sc, push) if p),
        other_changed=sum(o != c for o, c, p in zip(so, sc, push) if not p),
        fired_without_push=sum(f for f, p in zip(fired, push) if not p),
        fired_pushes=sum(f for f, p in zip(fired, push) if p),
        **(
            {"picks": [None if c is None else list(c["cell"]) for c in law.pick]}
            if hasattr(law, "pick")
            else {}
        ),
    )


def library(cfg, fb: dict, tests: dict, threads) -> dict:
    """The reaction library (module docstring, item 1) and its four measurements."""
    p0, w0, lo, hi = fg._oracle_setup(cfg, fb["standard"])
    held = {
        (r["direction"], r["phase"], r["size"]): np.asarray(r["best"]["x"], np.float64)
        for r in fg.ceiling_summary(fb["ceiling"], fb["oracle"])["held"]
    }
    n, tc = cfg.n_samples, float(cfg.t_cycle)
    dts = tc / (n - 1)
    cells = [(d, ph, v) for v in bt.PUSH_SIZES for ph in bt.PUSH_PHASES for d in bt.DIRECTIONS]
    t0 = time.perf_counter()
    eps = [fg._oracle_episode(*c) for c in cells]
    c6 = calibration(cfg, w0, p0, lo, hi, fg.ORACLE_STEPS, threads)
    flat = flat_law(p0, lo, hi)
    base = cl.run_closed_loop(w0, cfg, eps, record=True, law=flat, nthread=threads)
    lib = []
    for c, m in zip(cells, base):
        dev = m["cop"] - c6
        over = np.flatnonzero(np.abs(dev[n - 1 :]).max(1) > LIBRARY_THRESHOLD)
        if not len(over):
            continue
        md = int(over[0]) + n - 1
        push = (fg.ORACLE_PUSH_STEP + c[1]) * tc
        lib.append(
            dict(cell=c, sig=dev[md], phase=md % (n - 1), lat=md * dts - push, x=held.get(c))
        )
    out = dict(entries=len(lib), reactions=sum(e["x"] is not None for e in lib), cells=len(cells))
    for name, own in (("in_sample", None), ("leave_one_out", cells)):
        law = LibraryLaw(cfg, p0, lo, hi, c6, lib, len(eps), own)
        ms = cl.run_closed_loop(w0, cfg, eps, law=law, nthread=threads)
        out[name] = dict(
            compare(base, ms, eps, law),
            right_cell=sum(p is not None and p["cell"] == c for p, c in zip(law.pick, cells)),
        )
        print(
            f"library {name}: {out[name]['closed_pushes']} of 80 (open {out[name]['open_pushes']})",
            flush=True,
        )
    out.update(
        walk_tests(
            "library", lambda c, m: LibraryLaw(cfg, p0, lo, hi, c, lib, m), tests, cfg, w0, threads
        )
    )
    out["near_home"] = [  # the held cell each near push is near (near_pushes' order)
        [r["direction"], r["phase"], r["size"]]
        for r in fg.ceiling_summary(fb["ceiling"], fb["oracle"])["held"]
        for _ in range(len(NEAR_SIZES) + len(NEAR_PHASES))
    ]
    out["seconds"] = time.perf_counter() - t0
    return out


def linear(cfg, fb: dict, tests: dict, threads, pop: int, generations: int, m: int) -> dict:
    """The linear reflex (module docstring, item 2): its search on ``m`` training pushes and
    its two held-out walks."""
    p0, w0, lo, hi = fg._oracle_setup(cfg, fb["standard"])
    box = bound(cfg)
    train = random_pushes(TRAIN_SEED, m, TRAIN_STEPS, fg.ORACLE_PUSH_STEP)
    c_train = calibration(cfg, w0, p0, lo, hi, TRAIN_STEPS, threads)
    trace = []
    t0 = time.perf_counter()

    def loss(xs):
        xs = np.asarray(xs, np.float64)
        group = np.repeat(np.arange(len(xs)), len(train))
        a = (xs * box).reshape(-1, KNOTS, 4, 2)
        law = LinearReflex(cfg, p0, lo, hi, c_train, a, group)
        ms = cl.run_closed_loop(w0, cfg, train * len(xs), law=law, nthread=threads)
        ls = np.array([fg._oracle_loss(m) for m in ms]).reshape(len(xs), -1).mean(1)
        ok = np.array([success(m) for m in ms]).reshape(len(xs), -1).sum(1)
        trace.extend(dict(x=x.tolist(), loss=float(v), held=int(h)) for x, v, h in zip(xs, ls, ok))
        print(
            f"linear: generation of {len(xs)}, best loss {ls.min():.3f}, most held "
            f"{ok.max()} of {len(train)} ({time.perf_counter() - t0:.0f} s)",
            flush=True,
        )
        return ls.astype(np.float32)

    opt.minimize(
        loss,
        -np.ones(box.size),
        np.ones(box.size),
        algo="shade",
        pop_size=pop,
        generations=generations,
        seed=0,
        x0=np.zeros(box.size),
        jax_fn=False,
    )
    best = min(trace, key=lambda t: t["loss"])
    a = (np.asarray(best["x"]) * box).reshape(1, KNOTS, 4, 2)
    out = dict(
        train=dict(
            pushes=len(train),
            seed=TRAIN_SEED,
            steps=TRAIN_STEPS,
            box_div=BOX_DIV,
            pop=pop,
            generations=generations,
            walks=len(trace) * len(train),
            zero=dict(loss=trace[0]["loss"], held=trace[0]["held"]),
            best=dict(loss=best["loss"], held=best["held"]),
            seconds=time.perf_counter() - t0,
        ),
        a=a[0].tolist(),
    )
    law = lambda c, m: LinearReflex(cfg, p0, lo, hi, c, a, np.zeros(m, int))  # noqa: E731
    out.update(walk_tests("linear", law, tests, cfg, w0, threads))
    return out


def walk_tests(what: str, make_law, tests: dict, cfg, w0, threads) -> dict:
    """Each of :func:`held_out`'s walks with the law ``make_law(calibration, walks)``: name ->
    :func:`compare`'s counts."""
    out = {}
    for name, (eps, calib, opened) in tests.items():
        law = make_law(calib, len(eps))
        ms = cl.run_closed_loop(w0, cfg, eps, law=law, nthread=threads)
        out[name] = r = compare(opened, ms, eps, law)
        print(
            f"{what} {name}: pushes {r['closed_pushes']} (open {r['open_pushes']}) of "
            f"{r['pushes']}",
            flush=True,
        )
    return out


def held_out(cfg, fb: dict, threads, quick: bool = False) -> dict:
    """The walks (c) and (d) of the module docstring: name -> (episodes, calibration CoP, the
    open loop's measures); ``quick``: every 10th of them."""
    p0, w0, lo, hi = fg._oracle_setup(cfg, fb["standard"])
    sets = {
        "standard": list(bt.standard_battery(0).episodes),
        "random": random_pushes(TEST_SEED, TEST_PUSHES, TEST_STEPS, bt.PUSH_STEP),
        "near": near_pushes(fb),
    }
    if quick:
        sets = {k: v[::10] for k, v in sets.items()}
    out = {}
    for name, eps in sets.items():
        calib = calibration(cfg, w0, p0, lo, hi, max(e.steps for e in eps), threads)
        opened = cl.run_closed_loop(w0, cfg, eps, law=flat_law(p0, lo, hi), nthread=threads)
        out[name] = (eps, calib, opened)
    return out


def near_pushes(fb: dict) -> list[bt.Episode]:
    """Pushes near each cell a reaction of the ceiling holds: its size x NEAR_SIZES at its
    phase, and its phase + NEAR_PHASES at its size, in the battery's walk (step 4 of 20)."""
    out = []
    for r in fg.ceiling_summary(fb["ceiling"], fb["oracle"])["held"]:
        d, ph, v = r["direction"], r["phase"], r["size"]
        near = [(v * f, ph) for f in NEAR_SIZES] + [(v, ph + dp) for dp in NEAR_PHASES]
        out += [
            bt.Episode(
                "push",
                TEST_STEPS,
                push_direction=d,
                push_step=bt.PUSH_STEP,
                push_size=float(size),
                push_phase=float(phase),
            )
            for size, phase in near
        ]
    return out


TESTS = {
    "in_sample": "the oracle's walks of the 80 cells (the library's own)",
    "leave_one_out": "the same, each cell's own entry left out",
    "standard": "the standard battery (20 steps, push in step 4)",
    "near": "pushes near the cells a reaction holds (size x0.9, x1.1; phase +0.02, +0.04)",
    "random": f"random pushes (seed {TEST_SEED}, step 4 of {TEST_STEPS}), held out",
}


def _row(what: str, r: dict) -> str:
    net = r["gained"] - r["lost"]
    return (
        f"| {what} | {r['pushes']} | {r['open_pushes']} | {r['closed_pushes']} | "
        f"{r['gained']} | {r['lost']} | {100 * net / r['pushes']:+.1f} | "
        + (
            f"{r['fired_without_push']} of {r['walks'] - r['pushes']}, {r['other_changed']}"
            if r["walks"] > r["pushes"]
            else "-"
        )
        + " |"
    )


def render(out: dict) -> str:
    """docs/REFLEX.md from the JSON."""
    m = out["meta"]
    text = [
        "# Laws with a state: a reaction found on the robot, on pushes it was not found for",
        "",
        f"Written by {command('reflex_laws.py', m['argv'])} (started {m['started']}, commit "
        f"{m['commit']}; {m.get('cpu_model') or m['machine']}, {m['cpus']} CPUs, jax "
        f"{m['jax']}); raw numbers in `docs/data/reflex_laws.json`; do not edit by hand. "
        "The method is the script's docstring. The robot is the default one with design's "
        f"double support; the base gait p = {out['p']} cm is docs/FEEDBACK.md's standard "
        "section's best constant gait, the one its ceiling section searched reactions for. "
        + (
            "Sections measured: "
            + "; ".join(f"{k} {v}" for k, v in out["runs"].items())
            + " (the header's run is the last). "
            if out.get("runs")
            else ""
        )
        + "Open loop: the base gait without a reaction on the same walks. Success: "
        "`sim.batch.success`. The target these are read against: docs/DESIGN.md's closed "
        "loop >= open loop + 10 points on the pushes.",
        "",
        "| law, walked on | pushes | open loop held | law held | gained | lost | net, points "
        "of the pushes | without a push: triggered, outcome changed |",
        "|---|---|---|---|---|---|---|---|",
    ]
    lib, lin = out.get("library"), out.get("linear")
    if lib:
        for k, what in TESTS.items():
            if k in lib:
                text.append(_row(f"library: {what}", lib[k]))
    if lin:
        for k in ("standard", "random"):
            if k in lin:
                text.append(_row(f"linear reflex: {TESTS[k]}", lin[k]))
    text.append("")
    if lib:
        ins, loo = lib["in_sample"], lib["leave_one_out"]
        st, rd = lib.get("standard"), lib.get("random")
        text += [
            f"**The library** ({lib['entries']} cells of {lib['cells']}, {lib['reactions']} with "
            f"a reaction; {lib['seconds']:.0f} s). In the walks it was built from, its trigger "
            f"picks the right cell in {ins['right_cell']} of {ins['pushes']} and it holds "
            f"{ins['gained']} of the pushes its reactions were found for ({ins['lost']} lost), "
            "the reaction starting at the trigger, not at the push. With each cell's own entry "
            f"left out it gains {loo['gained']} and loses {loo['lost']}."
            + (
                f" On the standard battery, whose push cells the library holds, it gains "
                f"{st['gained']} and loses {st['lost']}: "
                f"{100 * (st['gained'] - st['lost']) / st['pushes']:+.1f} points; on the "
                f"random pushes it was not built for, {rd['gained']} gained, {rd['lost']} "
                f"lost: {100 * (rd['gained'] - rd['lost']) / rd['pushes']:+.1f} points. "
                + (
                    f"On the {lib['near']['pushes']} pushes near the cells its reactions hold, "
                    f"{lib['near']['gained']} gained and {lib['near']['lost']} lost of the "
                    f"{lib['near']['pushes'] - lib['near']['open_pushes']} the open loop fails. "
                    + _near_picks(lib)
                    if "near" in lib
                    else ""
                )
                + "Its "
                f"trigger fires in {st['fired_without_push']} of the battery's "
                f"{st['walks'] - st['pushes']} walks without a push too (a heavier trunk, "
                "softer servos, friction or a tilted floor move the CoP off the calibration "
                f"walk's as well), changing the outcome of {st['other_changed']} of them."
                if st and rd
                else ""
            ),
            "",
        ]
    if lin:
        tr = lin["train"]
        text += [
            f"**The linear reflex**: its search walked {tr['walks']} training walks "
            f"({tr['pushes']} pushes of seed {tr['seed']} in step 2 of {tr['steps']}, A's "
            f"entries within (hi - lo) / {tr['box_div']:g} per cm, SHADE NP {tr['pop']}, "
            f"{tr['generations']} generation{'s' if tr['generations'] != 1 else ''}, "
            f"{tr['seconds']:.0f} s); the base gait holds "
            f"{tr['zero']['held']} of them (loss {tr['zero']['loss']:.3f}), the best A "
            f"{tr['best']['held']} (loss {tr['best']['loss']:.3f}).",
            "",
        ]
    text += ["**Reading**: " + reading(out), ""]
    return "\n".join(text)


def _near_picks(lib: dict) -> str:
    """What the library picked for the pushes near its held cells (or "" without picks)."""
    near, home = lib["near"], lib.get("near_home")
    if "picks" not in near or not home:
        return ""
    per = len(NEAR_SIZES) + len(NEAR_PHASES)
    size_i = [i for i in range(len(home)) if i % per < len(NEAR_SIZES)]
    phase_i = [i for i in range(len(home)) if i % per >= len(NEAR_SIZES)]
    right = lambda idx: sum(near["picks"][i] == home[i] for i in idx)  # noqa: E731
    small = sum(
        near["picks"][i] is not None and near["picks"][i][2] == min(bt.PUSH_SIZES) for i in phase_i
    )
    return (
        f"For the size neighbours it picked the cell they are near in {right(size_i)} of "
        f"{len(size_i)}, for the phase neighbours in {right(phase_i)} of {len(phase_i)}; "
        f"{small} of these picked a cell of {min(bt.PUSH_SIZES):g} cm/s (the departure at the "
        "trigger is about the threshold whatever the push's size, and a push later in the "
        "step triggers later, as a smaller one does). "
    )


def reading(out: dict) -> str:
    """What the laws' counts say against the target (also docs/DESIGN.md's sentence)."""
    parts = []
    lib, lin = out.get("library"), out.get("linear")
    if lib and "standard" in lib and "random" in lib:
        st, rd = lib["standard"], lib["random"]
        pts = lambda r: 100 * (r["gained"] - r["lost"]) / r["pushes"]  # noqa: E731
        parts.append(
            f"a law that tells from the measured CoP when a push came and which cell it was "
            f"plays the ceiling's reactions on the standard battery for {pts(st):+.1f} points "
            "of its pushes over the open loop, "
            + ("at least" if pts(st) >= 10 else "below")
            + " the +10 of the target, but these are the very cells its reactions were "
            f"searched for (in sample); on random pushes it was not built for it gets "
            f"{pts(rd):+.1f} points"
            + (
                f", and of the {lib['near']['pushes'] - lib['near']['open_pushes']} pushes near "
                "those cells (a tenth larger or smaller, or 0.02-0.04 of a step later) that "
                f"the open loop fails it holds {lib['near']['gained']}"
                f" ({lib['near']['lost']} lost)"
                if "near" in lib
                else ""
            )
        )
    if lin and "standard" in lin and "random" in lin:
        st, rd = lin["standard"], lin["random"]
        parts.append(
            f"a linear reflex trained on other random pushes gets "
            f"{100 * (st['gained'] - st['lost']) / st['pushes']:+.1f} points on the standard "
            f"battery and {100 * (rd['gained'] - rd['lost']) / rd['pushes']:+.1f} on the "
            "held-out random pushes"
        )
    if not parts:
        return "no section measured."
    return (
        "; ".join(parts)
        + ". A reaction found on the robot for a push holds that push; no law tried here "
        "holds pushes drawn at random, which it was not built for, by +10 points."
        if all(
            100 * (r["random"]["gained"] - r["random"]["lost"]) / r["random"]["pushes"] < 10
            for r in (lib, lin)
            if r and "random" in r
        )
        else "; ".join(parts) + "."
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sections", nargs="+", default=list(SECTIONS), choices=SECTIONS)
    ap.add_argument("--pop", type=int, default=POP)
    ap.add_argument("--generations", type=int, default=GENERATIONS)
    ap.add_argument("--train-pushes", type=int, default=TRAIN_PUSHES)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument(
        "--quick",
        action="store_true",
        help="a smoke run: every 10th test walk, 4 training "
        "pushes, NP 4, 1 generation (writes nothing unless --out and --doc are given)",
    )
    ap.add_argument("--feedback", default=os.path.join(ROOT, "docs", "data", "feedback_gains.json"))
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "data", "reflex_laws.json"))
    ap.add_argument("--doc", default=os.path.join(ROOT, "docs", "REFLEX.md"))
    ap.add_argument("--merge", action="store_true", help="keep --out's other sections")
    ap.add_argument("--render-only", action="store_true", help="only write --doc from --out")
    args = ap.parse_args()
    if args.render_only:
        render_page(args.out, args.doc, render)
        return
    if args.quick:
        args.pop, args.generations, args.train_pushes = 4, 1, 4
        if args.out == ap.get_default("out") or args.doc == ap.get_default("doc"):
            sys.exit("--quick: give --out and --doc (a smoke run does not write docs/)")
    started, load0 = utc_now(), os.getloadavg()[0]
    with open(args.feedback) as fh:
        fb = json.load(fh)
    for need in ("standard", "oracle", "ceiling"):
        if need not in fb:
            sys.exit(f"{args.feedback}: no {need} section (benchmarks/feedback_gains.py)")
    cfg = bj.Config(double_support=DESIGN_DOUBLE_SUPPORT)
    out = {}
    if args.merge and os.path.exists(args.out):
        with open(args.out) as fh:
            out = json.load(fh)
    t0 = time.perf_counter()
    tests = held_out(cfg, fb, args.threads, args.quick)
    out["p"] = fg._oracle_setup(cfg, fb["standard"])[0].tolist()
    if "library" in args.sections:
        out["library"] = library(cfg, fb, tests, args.threads)
    if "linear" in args.sections:
        out["linear"] = linear(
            cfg, fb, tests, args.threads, args.pop, args.generations, args.train_pushes
        )
    runs = out.setdefault("runs", {})
    if "meta" in out:  # a file of before the per-section stamps
        for sec in SECTIONS:
            if sec in out and sec not in runs:
                runs[sec] = f"{out['meta']['started'][:10]} at commit {out['meta']['commit']}"
    runs.update({sec: f"{utc_now()[:10]} at commit {git_commit()}" for sec in args.sections})
    out["meta"] = meta(
        argv=sys.argv[1:],
        started=started,
        loadavg_start=load0,
        commit=git_commit(),
        seconds=time.perf_counter() - t0,
    )
    write_json(args.out, out)
    with open(args.doc, "w") as fh:
        fh.write(render(out))
    print(f"wrote {args.doc}")


if __name__ == "__main__":
    main()
