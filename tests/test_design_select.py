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
    m = {
        "success": not fell,
        "fell": fell,
        "foot_rotated": False,
        "distance_ratio": 1.0,
        "drift_cm": 0.0,
        "final_yaw_deg": 0.0,
        "min_clearance_cm": 1.0,
        "max_slip_cm": 0.0,
        "max_trunk_tilt_deg": 1.0,
    }
    return [dict(m) for _ in range(n)]


def test_select_battery_is_the_documented_subset():
    b = bl.battery("select", steps=6)
    assert b == bl.select_battery(0, 6) and b.name == "select" and 12 <= len(b.episodes) <= 16
    pushes = [e for e in b.episodes if e.kind == "push"]
    assert {(e.push_direction, e.push_size, e.push_phase) for e in pushes} == {
        (dr, s, ph) for dr in bl.DIRECTIONS for s, ph in bl.SELECT_PUSHES
    }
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
    stage = d._walk_candidates(
        todo,
        rolls,
        C,
        bat,
        None,
        1,
        done,
        lambda x: saved.append(dict(x)),
        None,
        8.0,
        3.0,
        0.0,
        0,
        obj,
        lambda s: None,
    )
    assert calls == [(0, 0), (1, 0), (2, 0), (0, 1), (1, 1)]
    assert set(done) == {"0:0", "1:0", "2:0", "0:1", "1:1"} and stage["walked"] == 5
    assert stage["note"] and "covers 2 more" in stage["note"] and len(saved) == 2
    assert stage["s_per_candidate"] == pytest.approx(1.0)
    assert 3.0 + clock.t <= 8.0  # the stage ended inside the budget
    calls.clear()
    clock.t = 0.0
    stage = d._walk_candidates(
        todo,
        rolls,
        C,
        bat,
        None,
        1,
        done,
        lambda x: None,
        None,
        100.0,
        3.0,
        0.0,
        0,
        obj,
        lambda s: None,
    )
    assert calls == [(2, 1), (0, 2), (1, 2), (2, 2)] and stage["note"] is None


@pytest.fixture()
def fake_clock(monkeypatch):
    clock = Clock()
    monkeypatch.setattr(d, "time", clock)
    return clock


def test_select_prefers_the_candidate_that_walks_and_resumes_after_a_kill(
    tmp_path, monkeypatch, fake_clock
):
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
    kw = dict(
        runs=2,
        budget_s=0.5,
        starts=2,
        out_dir=out,
        simulate=False,
        start=START,
        phases=(1.0, 1.0, 1.0, 1.0),
        select=True,
        select_battery=bl.select_battery(0, 2),
        physics=False,
    )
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
    kw = dict(
        runs=2, budget_s=0.5, starts=2, simulate=False, start=START, phases=(1.0, 1.0, 1.0, 1.0)
    )
    res = d.design(C, select=False, out_dir=tmp_path / "a", **kw)
    assert res["format"] == d.RESULTS_FORMAT and "selection" not in res
    assert "select" not in res["fingerprint"]
    assert all("selection" not in r for r in res["runs"])
    assert set(res["E_meaning"]) == {"best_fitness", "objective"}
    fake_clock.t = 0.0
    monkeypatch.setattr(
        batch,
        "run_gaits",
        lambda trajs, config, eps, *a, **k: [_measures(len(eps), False) for _ in trajs],
    )
    with_sel = d.design(C, select=True, select_battery=bl.select_battery(0, 2), physics=False, **kw)
    assert with_sel["steps_done"] < res["steps_done"], "the search leaves the stage its share"
    with pytest.raises(ValueError, match="select="):
        d.design(C, select="yes", **kw)


# ---- the physics search stage (bipedjax.study.physics_search) and the batched rollout ----

from bipedjax.study import physics_search as ps  # noqa: E402


def test_run_gaits_is_each_gaits_run_episodes_bit_for_bit():
    """C gaits x E episodes in one rollout give each gait's own run_episodes, bit for bit; a
    gait the legs cannot reach comes back as None, the others unchanged."""
    cfg = C.replace(double_support=0.4)
    w = np.zeros((2, cfg.dim), np.float32)
    w[1, -4:] = [0.8, 0.5, -0.5, 0.3]
    trajs = [bj.rollout(x, cfg) for x in w]
    eps = [
        bl.Episode("nominal", 1),
        bl.Episode("push", 1, push_direction="left", push_size=30.0, push_phase=0.5, push_step=0),
    ]
    both = batch.run_gaits(trajs, cfg, eps, nthread=2)
    alone = [batch.run_episodes(t, cfg, eps, nthread=1) for t in trajs]
    assert both == alone
    assert both[0] != both[1], "two different gaits: the case tests nothing"
    bad = trajs[0]._replace(theta=np.full_like(np.asarray(trajs[0].theta), np.nan))
    mixed = batch.run_gaits([bad, trajs[1]], cfg, eps, nthread=1)
    assert mixed[0] is None and mixed[1] == alone[1]


def test_the_subspace_holds_the_candidate_the_zero_weights_and_constant_gaits():
    cfg = C.replace(double_support=0.4)
    rng = np.random.default_rng(3)
    base = (0.5 * rng.standard_normal(cfg.dim)).astype(np.float32)
    base[: 2 * cfg.hidden] = 0.0
    center = ps.output_center(base, cfg)
    pts = ps.starts(base, center, cfg)
    assert np.array_equal(ps.subspace_weights(base, pts[0], cfg, center), base)
    zero = bj.rollout(ps.subspace_weights(base, pts[1], cfg, center), cfg).params
    mid = (np.asarray(cfg.lo) + np.asarray(cfg.hi)) / 2
    np.testing.assert_allclose(np.asarray(zero), np.broadcast_to(mid, zero.shape), atol=1e-4)
    for k in (2, 3):  # the constant gaits: parameters that do not move over the step
        p = np.asarray(bj.rollout(ps.subspace_weights(base, pts[k], cfg, center), cfg).params)
        np.testing.assert_allclose(p, np.broadcast_to(p[0], p.shape), atol=1e-4)
    p3 = np.asarray(bj.rollout(ps.subspace_weights(base, pts[3], cfg, center), cfg).params)
    assert abs(p3[0, 1] - mid[1]) < 1e-4, "start 3: the foot lift H at mid-range"
    pb = np.asarray(bj.rollout(base, cfg).params)
    assert np.std(pb, 0).max() > 1e-3, "the base varies over the step: the case tests nothing"
    # the select stage's safe start is that point 3, from the search's state alone
    state = {"centers": [center.tolist()]}
    safe = ps.safe_start_weights(base[None], state, cfg)[0]
    assert np.array_equal(safe, ps.subspace_weights(base, pts[3], cfg, center))


def test_episode_loss_orders_success_failure_and_fall():
    ok = {
        "success": True,
        "fell": False,
        "distance_ratio": 0.95,
        "max_support_tilt_deg": 0.5,
        "min_cop_margin_cm": 1.0,
    }
    short = dict(ok, success=False, distance_ratio=0.8)
    fall = dict(short, fell=True, distance_ratio=0.3)
    assert ps.episode_loss(ok) < ps.episode_loss(short) < ps.episode_loss(fall)
    assert ps.episode_loss(dict(ok, max_support_tilt_deg=1.5)) > ps.episode_loss(ok)
    assert ps.fitness(None, 1.0, 1.0) == np.inf
    assert ps.fitness([ok], 2.0, 1.0) == pytest.approx(ps.episode_loss(ok) + ps.E_WEIGHT)


def _fake_gaits(trajs, config, eps, sim_config=None, nthread=None, stats=None):
    """Walks that succeed where the gait's mean foot lift H is in (1.1, 1.45) cm (a stand-in
    for the physics; a servo-playable lift)."""
    out = []
    for t in trajs:
        h = float(np.mean(np.asarray(t.params)[:, 1]))
        out.append(_measures(len(eps), fell=h < 0.6))
        for m in out[-1]:
            m.update(
                success=1.1 < h < 1.45,
                max_support_tilt_deg=abs(1.25 - h),
                min_cop_margin_cm=0.2,
                distance_ratio=min(1.0, h),
            )
    return out


def test_physics_search_keeps_the_best_it_walked_and_resumes_to_the_same_end(monkeypatch):
    cfg = C.replace(double_support=0.4)
    monkeypatch.setattr(ps, "run_gaits", _fake_gaits)
    rng = np.random.default_rng(0)
    bases = (0.3 * rng.standard_normal((2, cfg.dim))).astype(np.float32)
    bases[:, : 2 * cfg.hidden] = 0.0
    bases[:, -4:] = [0.0, -2.0, 0.0, 0.0]  # low H: the base itself fails
    kw = dict(e_target=1e9, budget_s=1e6, seed=1, population=2, max_generations=2)
    full = ps.physics_search(bases, cfg, **kw)
    assert full["rounds"] == len(ps.START_ORDER) and full["generations"] == 2
    allf = np.concatenate([np.asarray(r["f"]) for r in full["evaluated"]], 1)
    np.testing.assert_allclose(full["best_f"], allf.min(1))
    hist = np.asarray(full["history"])
    assert np.all(np.diff(hist, axis=0) <= 0), "the best never gets worse"
    first = np.asarray(full["evaluated"][ps.START_ORDER.index(0)]["f"])[:, 0]  # the base
    assert np.all(np.asarray(full["best_f"]) < first), "the search beat its start"
    best = ps.best_weights(bases, full, cfg)
    h = [float(np.mean(np.asarray(bj.rollout(w, cfg).params)[:, 1])) for w in best]
    assert all(1.1 < x < 1.45 for x in h), "the best weights are the point that was walked"
    saved = []

    def stop(st):
        saved.append(json.loads(json.dumps(st)))
        if len(saved) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        ps.physics_search(bases, cfg, save=stop, **kw)
    again = ps.physics_search(bases, cfg, state=saved[-1], **kw)
    for k in (
        "best_x",
        "best_f",
        "mean",
        "sigma",
        "rounds",
        "generations",
        "evaluations",
        "history",
    ):
        assert again[k] == full[k], k


def test_physics_search_stops_a_round_the_budget_does_not_cover(monkeypatch):
    clock = Clock(tick=0.0)
    monkeypatch.setattr(ps, "time", clock)

    def costly(trajs, *a, **k):
        clock.t += 1.0 * len(trajs)
        return _fake_gaits(trajs, *a, **k)

    monkeypatch.setattr(ps, "run_gaits", costly)
    cfg = C.replace(double_support=0.4)
    bases = np.zeros((2, cfg.dim), np.float32)
    st = ps.physics_search(bases, cfg, e_target=1e9, budget_s=3.5)
    assert st["rounds"] == 1 and st["evaluations"] == 2 and clock.t <= 3.5
    st = ps.physics_search(bases, cfg, e_target=1e9, budget_s=4.5, state=None)
    assert st["rounds"] == 2


def _design_with_fake_physics(out, monkeypatch, fake_clock):
    """A 2-run design with the physics and select stages, walks by :func:`_fake_gaits` (each
    costing 0.02 fake seconds a gait, so the stages end in the budget)."""

    def fake(trajs, config, eps, sim_config=None, nthread=None, stats=None):
        fake_clock.t += 0.02 * len(trajs)
        return _fake_gaits(trajs, config, eps)

    monkeypatch.setattr(batch, "run_gaits", fake)
    monkeypatch.setattr(ps, "run_gaits", fake)
    monkeypatch.setattr(ps, "time", fake_clock)
    return d.design(
        C,
        runs=2,
        budget_s=2.0,
        starts=2,
        simulate=False,
        start=START,
        phases=(1.0, 1.0, 1.0, 1.0),
        select=True,
        select_battery=bl.select_battery(0, 2),
        physics=True,
        out_dir=out,
    )


def test_design_with_physics_chooses_by_the_battery(tmp_path, monkeypatch, fake_clock):
    """physics=True: each run gets the physics search's candidate, walked first, then its safe
    start (the constant gait with H at mid-range); the chosen
    gait has the highest battery success of all the walked ones; results and E_meaning say so."""

    res = _design_with_fake_physics(tmp_path / "p", monkeypatch, fake_clock)
    assert res["config"]["double_support"] == d.DESIGN_DOUBLE_SUPPORT
    assert res["fingerprint"]["physics"]["fraction"] == d.PHYSICS_FRACTION
    assert "physics.best_E" in res["E_meaning"] and res["physics"]["evaluations"] >= 2
    for r in res["runs"]:
        sel = r["selection"]
        assert sel["table"][0]["from_phase"] == "physics"
        # its safe start second (unless it is the same gait as the search's best)
        assert sel["table"][1]["from_phase"] in ("physics start", "final", "network")
        if sel["table"][1]["from_phase"] == "physics start":
            assert sel["table"][1]["walked"], "walked in the second round"
        walked = [t for t in sel["table"] if t["walked"]]
        assert len(walked) >= 2, "fewer than two walked: the case tests nothing"
        chosen = [t for t in walked if t["candidate"] == sel["chosen"]][0]
        assert chosen["success_rate"] == max(t["success_rate"] for t in walked)
        assert r["physics"]["best_f"] <= min(
            np.asarray(x["f"])[r["run"] - 1].min() for x in res["physics"]["evaluated"]
        )
    with pytest.raises(ValueError, match="physics="):
        d.design(C, physics="yes")
    with pytest.raises(ValueError, match="double_support="):
        d.design(C, double_support=2.0)


def test_select_keeps_the_safe_start_where_the_search_best_walks_worse(
    tmp_path, monkeypatch, fake_clock
):
    """The physics search's best (here forced to the run's network, whose foot lift fails the
    fake physics) is walked first, its safe start (H at mid-range, which walks) second: the run
    keeps the safe start, and says why."""

    monkeypatch.setattr(ps, "best_weights", lambda bases, state, config: np.asarray(bases))
    res = _design_with_fake_physics(tmp_path / "s", monkeypatch, fake_clock)
    cases = 0
    for r in res["runs"]:
        table = r["selection"]["table"]
        assert table[0]["from_phase"] == "physics" and table[1]["from_phase"] == "physics start"
        assert table[0]["walked"] and table[1]["walked"]
        if table[1]["success_rate"] > table[0]["success_rate"]:
            cases += 1
            assert r["from_phase"] == "physics start"
            assert r["selection"]["chosen"] == table[1]["candidate"]
            assert r["selection"]["why"].startswith("highest battery success")
    assert cases >= 1, "the search's best walked as well as the safe start: nothing tested"


def test_design_killed_in_the_physics_stage_resumes_its_rounds(tmp_path, monkeypatch, fake_clock):
    """A design killed after the physics stage's second round resumes with those rounds done:
    no point is walked twice, and the end is the uninterrupted design's."""
    walked = []

    def fake(trajs, config, eps, sim_config=None, nthread=None, stats=None):
        fake_clock.t += 0.02 * len(trajs)
        if len(eps) == len(ps.search_battery().episodes):
            walked.extend(np.asarray(t.params).tobytes() for t in trajs)
        return _fake_gaits(trajs, config, eps)

    monkeypatch.setattr(batch, "run_gaits", fake)
    monkeypatch.setattr(ps, "run_gaits", fake)
    monkeypatch.setattr(ps, "time", fake_clock)
    kw = dict(
        runs=2,
        budget_s=2.0,
        starts=2,
        simulate=False,
        start=START,
        phases=(1.0, 1.0, 1.0, 1.0),
        select=True,
        select_battery=bl.select_battery(0, 2),
        physics=True,
    )
    rounds = []
    real = ps.physics_search

    def killed(*a, save=None, **k):
        def stop(st):
            save(st)
            rounds.append(st["rounds"])
            if st["rounds"] == 2:
                raise KeyboardInterrupt

        return real(*a, save=stop, **k)

    monkeypatch.setattr(ps, "physics_search", killed)
    with pytest.raises(KeyboardInterrupt):
        d.design(C, out_dir=tmp_path / "k", **kw)
    first = list(walked)
    assert rounds == [1, 2] and len(first) == 4
    monkeypatch.setattr(ps, "physics_search", real)
    res = d.design(C, out_dir=tmp_path / "k", resume=True, **kw)
    again = walked[len(first) :]
    assert not set(again) & set(first), "a walked point was walked again"
    assert res["physics"]["rounds"] >= 3
    assert len(first) + len(again) == res["physics"]["evaluations"], (
        "the rounds before the kill count in the resumed stage"
    )
    assert len(res["physics"]["evaluated"]) == len(res["physics"]["history"])
