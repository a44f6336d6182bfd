"""The laws with a state of benchmarks/reflex_laws.py, fed synthetic CoP streams (no physics):
the trigger fires once, only from step 1 on and past its threshold; the linear reflex plays
sum_j hat_j(t - t_trigger) A_j f with f the departure WAIT samples after the trigger; the
library picks the nearest cell (phase weighed), leaves a walk's own cell out when told, and
plays that cell's schedule from the push time it infers; the counts against the open loop."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

import bipedjax as bj
from bipedjax.sim.battery import Episode

BENCH = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks")
if BENCH not in sys.path:
    sys.path.insert(0, BENCH)
rl = pytest.importorskip("reflex_laws")

CFG = bj.Config()
N, TC = CFG.n_samples, float(CFG.t_cycle)
DTS = TC / (N - 1)
LO, HI = np.asarray(CFG.lo, np.float64), np.asarray(CFG.hi, np.float64)
P0 = 0.5 * (LO + HI)


def _walk(law, dev_of, steps=3):
    """Feed ``law`` every sample of ``steps`` steps in time order (as run_closed_loop calls it:
    from step 0's second sample on), with the CoP calib + dev_of(m) (B, 2) at the measured
    sample m; return {(s, k): out (B, 4)}."""
    outs = {}
    for s in range(steps):
        for k in range(1 if s == 0 else 0, N):
            m = s * (N - 1) + k - 1
            dev = dev_of(m)
            rows = np.arange(len(dev))
            outs[s, k] = law(rows, s, k, law.calib[m] + dev)
    return outs


def test_linear_reflex_plays_its_formula():
    calib = np.random.default_rng(0).normal(size=(3 * (N - 1) + 1, 2))
    a = np.random.default_rng(1).normal(scale=0.3, size=(1, rl.KNOTS, 4, 2))
    law = rl.LinearReflex(CFG, P0, LO, HI, calib, a, np.zeros(3, int))
    m0, early = N + 20, 30  # row 1 departs in step 1; row 2 only in step 0 (no trigger)

    def dev_of(m):
        d = np.zeros((3, 2))
        if m >= m0:
            d[1] = (0.6 + 0.01 * (m - m0), -0.3)
        if early <= m < N - 10:
            d[2] = (2.0, 2.0)
        return d

    outs = _walk(law, dev_of)
    assert list(law.trigger) == [-1, m0, -1]
    f = np.array([0.6 + 0.01 * rl.WAIT, -0.3])
    np.testing.assert_allclose(law.f[1], f)
    width = TC / rl.KNOT_DIV
    for (s, k), out in outs.items():
        np.testing.assert_allclose(out[[0, 2]], np.broadcast_to(P0, (2, 4)))
        m = s * (N - 1) + k - 1
        want = P0.copy()
        if m >= m0 + rl.WAIT:
            tau = s * TC + k * DTS - m0 * DTS
            hat = np.maximum(0.0, 1.0 - np.abs(tau - np.arange(rl.KNOTS) * width) / width)
            want += np.einsum("j,jqa,a->q", hat, a[0], f)
        np.testing.assert_allclose(out[1], np.clip(want, LO + 1e-3, HI - 1e-3), atol=1e-12)
    assert np.abs(outs[2, 0][1] - P0).max() > 1e-3  # it did react


def _entry(cell, sig, phase, lat, x):
    return dict(cell=cell, sig=np.asarray(sig, float), phase=phase, lat=lat, x=x)


def test_library_picks_the_nearest_cell_and_plays_its_schedule():
    kk = rl.fg.ORACLE_KNOTS
    xa = np.random.default_rng(2).normal(scale=0.5, size=(kk, 4))
    lib = [
        _entry(("forward", 0.25, 20.0), (1.0, 0.1), 50, 0.004, xa),
        _entry(("back", 0.25, 20.0), (-1.0, 0.1), 50, 0.004, None),  # no reaction found
        _entry(("forward", 0.75, 20.0), (0.9, 0.0), 150, 0.004, None),  # other phase
    ]
    calib = np.zeros((3 * (N - 1) + 1, 2))
    m0 = (N - 1) + 52  # step 1, two samples after the entries' phase 50

    def dev_of(m):
        return np.tile([[0.9, 0.0]], (2, 1)) if m >= m0 else np.zeros((2, 2))

    law = rl.LibraryLaw(CFG, P0, LO, HI, calib, lib, 2, own=[None, ("forward", 0.25, 20.0)])
    outs = _walk(law, dev_of)
    # row 0: forward at 0.25 (forward at 0.75 is nearer in CoP, 98 samples away in phase)
    assert law.pick[0]["cell"] == ("forward", 0.25, 20.0)
    # row 1 leaves that cell out: back at 0.25 (0.3 x 0 samples + 1.9 cm) is nearer than
    # forward at 0.75 (0.3 x 98 samples)
    assert law.pick[1]["cell"] == ("back", 0.25, 20.0)
    knots = np.arange(kk + 1) * TC / rl.fg.ORACLE_KNOT_DIV
    push = m0 * DTS - 0.004
    for (s, k), out in outs.items():
        t = s * TC + k * DTS
        want = P0.copy()
        if s * (N - 1) + k - 1 >= m0:
            want += [np.interp(t - push, knots, np.append(xa[:, q], 0.0)) for q in range(4)]
        np.testing.assert_allclose(out[0], np.clip(want, LO + 1e-3, HI - 1e-3), atol=1e-12)
        np.testing.assert_allclose(out[1], P0)  # its pick has no reaction


def _m(ok: bool) -> dict:
    return dict(fell=not ok, foot_rotated=False, distance_ratio=1.0)


def test_compare_counts_pushes_and_the_other_walks_apart():
    class Law:
        trigger = np.array([5, -1, 7, 3, -1])

    eps = [Episode("push", 2, push_direction="left", push_size=5.0, push_step=1)] * 3 + [
        Episode("nominal", 2)
    ] * 2
    opened = [_m(v) for v in (True, False, True, True, False)]
    closed = [_m(v) for v in (False, True, True, False, False)]
    r = rl.compare(opened, closed, eps, Law())
    assert (r["pushes"], r["open_pushes"], r["closed_pushes"]) == (3, 2, 2)
    assert (r["gained"], r["lost"], r["other_changed"]) == (1, 1, 1)
    assert (r["fired_pushes"], r["fired_without_push"]) == (2, 1)
    assert rl._row("x", r) == "| x | 3 | 2 | 2 | 1 | 1 | +0.0 | 1 of 2, 1 |"
