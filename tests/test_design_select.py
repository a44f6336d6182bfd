"""design's select stage: the battery's choice, its budget, its checkpoint, and --no-select."""

import json

import numpy as np
import pytest

import bipedjax as bj
from bipedjax.sim import battery as bl
from bipedjax.sim import batch
from bipedjax.study import design as d

C = bj.Config(n_samples=40, trunk_mass=250.0)  # as test_design: one compile
START = [9.0, 1.0, 3.0, 2.5]


class Clock:
    """A fake perf_counter: each call advances `tick` s; `add` charges more (a walk)."""

    def __init__(self, tick=0.01):
        self.t, self.tick = 0.0, tick

    def perf_counter(self):
        self.t += self.tick
        return self.t


def _measures(n, fell):
    """n episodes' measures as batch.finish's, with the fields summarize reads."""
    m = {"success": not fell, "fell": fell, "foot_rotated": False, "distance_ratio": 1.0,
         "drift_cm": 0.0, "final_yaw_deg": 0.0, "min_clearance_cm": 1.0, "max_slip_cm": 0.0,
         "max_trunk_tilt_deg": 1.0}
    return [dict(m) for _ in range(n)]


def test_select_battery_is_the_documented_subset():
    b = bl.battery("select", steps=6)
    assert b == bl.select_battery(0, 6) and b.name == "select" and 12 <= len(b.episodes) <= 16
    pushes = [e for e in b.episodes if e.kind == "push"]
    assert {(e.push_direction, e.push_size, e.push_phase) for e in pushes} == {
        (dr, s, ph) for dr in bl.DIRECTIONS for s, ph in bl.SELECT_PUSHES}
    assert all(e.steps == 6 and e.push_step < 6 for e in b.episodes)
    assert {e.kind for e in b.episodes} >= {"nominal", "trunk_mass", "friction"}


def test_walk_candidates_stops_when_the_budget_left_does_not_cover_a_round(monkeypatch):
    """Each walk costs 1 fake s: after the first round (always walked) the budget left
    covers 2 more of round 2's 3, none of round 3; a second call walks only what is left."""
    clock = Clock(tick=0.0)
    monkeypatch.setattr(d, "time", clock)
    calls = []

    def fake(trajs, config, eps, sim_config, nthread=None):
        calls.extend(trajs)
        clock.t += 1.0 * len(trajs)
        return [_measures(len(eps), fell=False) for _ in trajs]

    monkeypatch.setattr(batch, "run_gaits", fake)
    todo = [[(r, k) for r in range(3)] for k in range(3)]
    rolls = [[(r, k) for k in range(3)] for r in range(3)]  # stand-ins: fake sees them
    bat = bl.select_battery(0, 2)
    done, saved = {}, []
    obj = np.zeros((3, 3, 3))
    # 3 s spent when the stage starts, budget 8: round 1 (3 walks) -> 6 s, 2 left: 2 of round 2
    stage = d._walk_candidates(todo, rolls, C, bat, None, 1, done, lambda x: saved.append(dict(x)),
                               None, 8.0, 3.0, 0.0, 0, obj, lambda s: None)
    assert calls == [(0, 0), (1, 0), (2, 0), (0, 1), (1, 1)]
    assert set(done) == {"0:0", "1:0", "2:0", "0:1", "1:1"} and stage["walked"] == 5
    assert stage["note"] and "covers 2 more" in stage["note"] and len(saved) == 2
    assert stage["s_per_candidate"] == pytest.approx(1.0)
    assert 3.0 + clock.t <= 8.0  # the stage ended inside the budget
    calls.clear()
    clock.t = 0.0
    stage = d._walk_candidates(todo, rolls, C, bat, None, 1, done, lambda x: None, None, 100.0,
                               3.0, 0.0, 0, obj, lambda s: None)
    assert calls == [(2, 1), (0, 2), (1, 2), (2, 2)] and stage["note"] is None


@pytest.fixture()
def fake_clock(monkeypatch):
    clock = Clock()
    monkeypatch.setattr(d, "time", clock)
    return clock


def test_select_prefers_the_candidate_that_walks_and_resumes_after_a_kill(tmp_path, monkeypatch,
                                                                          fake_clock):
    """The first walk of each run is its candidate of lowest paper E: make it fall; the run
    then keeps another, and says why. Killed during the stage, a resume walks the others only."""
    seen, calls = [], []

    def fake(trajs, config, eps, sim_config, nthread=None):
        fake_clock.tick = 0.0  # the stage's budget: test_walk_candidates_stops_when_...
        if len(calls) >= 2:
            raise KeyboardInterrupt  # killed after the first round
        calls.extend(np.asarray(t.params).tobytes() for t in trajs)
        return [_measures(len(eps), fell=True) for _ in trajs]

    monkeypatch.setattr(batch, "run_gaits", fake)
    out = tmp_path / "d"
    kw = dict(runs=2, budget_s=0.5, starts=2, out_dir=out, simulate=False, start=START,
              phases=(1.0, 1.0, 1.0, 1.0), select=True, select_battery=bl.select_battery(0, 2),
              physics=False)
    with pytest.raises(KeyboardInterrupt):
        d.design(C, progress=seen.append, **kw)
    first = list(calls[:2])
    assert [p["phase"] for p in seen].count("select") == 1 and seen[-1]["walked"] == 2
    calls.clear()
    calls.extend([b"", b""])  # the resumed walks are calls 3.. (the third no longer raises)

    def resumed(trajs, config, eps, sim_config, nthread=None):
        calls.extend(np.asarray(t.params).tobytes() for t in trajs)
        return [_measures(len(eps), fell=False) for _ in trajs]

    monkeypatch.setattr(batch, "run_gaits", resumed)
    res = d.design(C, resume=True, **kw)
    walked_again = calls[2:]
    assert not set(walked_again) & set(first), "a walked candidate was walked again"
    saved = json.loads((out / "results.json").read_text())
    assert saved["format"] == d.SELECT_FORMAT and saved["steps_done"] == res["steps_done"]
    assert "selection.table[].success_rate" in saved["E_meaning"]
    assert saved["fingerprint"]["select"]["battery"]["name"] == "select"
    n_two = 0
    for r in saved["runs"]:
        sel = r["selection"]
        es = [row["E"] for row in sel["table"]]
        assert es == sorted(es) and all(row["walked"] for row in sel["table"])
        assert sel["table"][0]["falls"] == sel["table"][0]["episodes"]  # the faller
        best = max(row["success_rate"] for row in sel["table"])
        chosen = [row for row in sel["table"] if row["candidate"] == sel["chosen"]][0]
        assert chosen["success_rate"] == best and r["best_fitness"] == chosen["E"]
        assert r["walk"]["robustness"]["success_rate"] == chosen["success_rate"]
        if len(sel["table"]) > 1:
            n_two += 1
            assert sel["chosen"] != sel["table"][0]["candidate"] and "walked worse" in sel["why"]
    assert n_two >= 1, "no run had two servo-playable candidates: the case tests nothing"
    assert len(walked_again) == sum(len(r["selection"]["table"]) for r in saved["runs"]) - 2


def test_no_select_is_todays_design(tmp_path, monkeypatch, fake_clock):
    """select=False: no MuJoCo walk, format 1, no selection fields, the fingerprint of
    today's design (its checkpoints resume), the whole budget searching."""
    def never(*a, **k):
        raise AssertionError("run_episodes called with select=False")

    monkeypatch.setattr(batch, "run_episodes", never)
    monkeypatch.setattr(batch, "run_gaits", never)
    kw = dict(runs=2, budget_s=0.5, starts=2, simulate=False, start=START,
              phases=(1.0, 1.0, 1.0, 1.0))
    res = d.design(C, select=False, out_dir=tmp_path / "a", **kw)
    assert res["format"] == d.RESULTS_FORMAT and "selection" not in res
    assert "select" not in res["fingerprint"]
    assert all("selection" not in r for r in res["runs"])
    assert set(res["E_meaning"]) == {"best_fitness", "objective"}
    fake_clock.t = 0.0
    monkeypatch.setattr(batch, "run_gaits",
                        lambda trajs, config, eps, *a, **k: [_measures(len(eps), False)
                                                             for _ in trajs])
    with_sel = d.design(C, select=True, select_battery=bl.select_battery(0, 2), physics=False,
                        **kw)
    assert with_sel["steps_done"] < res["steps_done"], "the search leaves the stage its share"
    with pytest.raises(ValueError, match="select="):
        d.design(C, select="yes", **kw)
