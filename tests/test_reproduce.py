"""``bipedjax reproduce`` (bipedjax.study.reproduce) at the runner tests' tiny size: every file
it writes, its EDE equal to ``bipedjax train``'s, and what ``--resume`` reuses or refuses."""

from __future__ import annotations

import os

import numpy as np
import pytest

import bipedjax as bj
from bipedjax.runner import files as bio
from bipedjax.sim.mjcf import theta_to_qpos
from bipedjax.study import reproduce as rp
from bipedjax.study import walk

from _runner_cli import (
    R,
    SEED,
    SIZE,
    copy_of,
    numbers,
    one_error_line,
    run_cli,
    snapshot,
)


#: ``bipedjax reproduce`` at the runner tests' size, quiet; and with its messages.
REPRODUCE = ["reproduce", *SIZE]
LOUD = [a for a in REPRODUCE if a != "--quiet"]


@pytest.fixture(scope="module")
def ede3(tmp_path_factory):
    """``bipedjax train --algo ede`` R = 3, as test_train.py's."""
    out = tmp_path_factory.mktemp("ede3")
    assert run_cli("train", "--algo", "ede", *SIZE, "--out", out) == 0
    return out, bio.read_json(out / "results.json")


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """``bipedjax reproduce`` at the same tiny size (DE and EDE, seeds 5, 6, 7)."""
    out = tmp_path_factory.mktemp("study")
    assert (
        run_cli(
            *REPRODUCE,
            "--out",
            out,
        )
        == 0
    )
    return out


def _is_png(p):
    return p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_reproduce_writes_every_file(study, ede3):
    files = sorted(os.listdir(study))
    for name in rp.FILES:
        assert name in files, name
    assert not [f for f in files if f.startswith(".")], "staging or lock files left"
    for name in ("fig6_convergence.png", "fig7_zmp.png", "fig8_joints.png", "fig9_gait.png"):
        assert _is_png(study / name), name
    assert (study / "gait.gif").read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    t, joints, meta = walk.read_gait_csv(study / "best_gait_joints.csv")
    n = bj.Config().n_samples
    # rest to rest: a start step, 20 walking steps of N - 1 rows, a stop step of N rows
    assert joints.shape == (21 * (n - 1) + n, 10) and meta["walk_steps"] == 20
    assert meta["rate_hz"] == pytest.approx(1 / bj.Config().dt)
    t3 = (study / "table3.csv").read_text().splitlines()
    assert t3[0] == "run,DE,EDE" and len(t3) == R + 2 and t3[-1].startswith("average,")
    summary = bio.read_json(study / "summary.json")
    de = bio.read_json(study / "results_de.json")
    ede = bio.read_json(study / "results_ede.json")
    assert numbers(ede) == numbers(ede3[1]), "reproduce's EDE differs from bipedjax train"
    assert summary["algos"]["DE"]["per_run"] == [r["best_fitness"] for r in de["runs"]]
    best = min(r["best_fitness"] for r in de["runs"] + ede["runs"])
    assert summary["best"]["E"] == best
    assert summary["best"]["run"] == summary["best"]["index"] + 1
    best_res = de if summary["best"]["algo"] == "DE" else ede
    theta = bj.rollout(
        np.asarray(best_res["runs"][summary["best"]["index"]]["best_weights"], np.float32)
    ).theta
    first = next(seg for seg in meta["steps"] if seg["kind"] == "walk")  # after the start
    assert first["support"] == "left" and first["first_row"] == n - 1
    rows = slice(first["first_row"], first["last_row"] + 1)  # the step's samples 0..N-2
    assert np.allclose(np.degrees(theta_to_qpos(theta, "left"))[: n - 1], joints[rows], atol=1e-4)
    second = [seg for seg in meta["steps"] if seg["kind"] == "walk"][1]  # mirrored
    assert second["support"] == "right" and second["first_row"] == 2 * (n - 1)
    rows = slice(second["first_row"], second["last_row"] + 1)
    assert np.allclose(np.degrees(theta_to_qpos(theta, "right"))[: n - 1], joints[rows], atol=1e-4)
    # the best gait's verdict (MuJoCo played it: the test environment has MuJoCo)
    b = summary["best"]
    card = summary["walk"][f"{b['algo']} best (run {b['run']})"]
    assert walk.sim_result(card) is not None and summary["verdict"] == card["verdict"]
    assert summary["verdict"].startswith(("playable", "not playable"))
    assert (
        f"- {b['algo']} best (run {b['run']}): {summary['verdict']}"
        in (study / "walk.md").read_text()
    )
    others = [c for k, c in summary["walk"].items() if c is not card]
    assert all(
        c["sim"] == {"skipped": "only the best gait over both algorithms is played"} for c in others
    )
    t4 = (study / "table4.md").read_text()
    for number in (
        "343.809",
        "680.712",
        "441.516",
        "1.241e+04",
        "17909.2",
        "332.134",
        "390.073",
        "342.037",
        "18479.6",
    ):
        assert number in t4, number
    assert "reconstruction" in t4
    for part in (
        "| Median (cm^2) |",
        "| best constant gait (no network) |",
        "Mann-Whitney",
        "Walk card",
    ):
        assert part in t4, part
    t = summary["algos"]["EDE"]["timing"]
    assert t["compile_s"] >= 0 and t["stepping_s_per_run"] > 0, t
    assert len((study / "table3.md").read_text().splitlines()) > R + 4


def test_reproduce_resume_reuses_and_numbers_runs_as_table3(study, tmp_path, capsys):
    """A finished study resumed: nothing retrained; the console's best run is Table 3's row."""
    names = ["results_de.json", "results_ede.json", "checkpoint_de.npz", "checkpoint_ede.npz"]
    d = copy_of(study, tmp_path / "copy", names)
    assert (
        run_cli(
            *LOUD,
            "--out",
            d,
            "--resume",
        )
        == 0
    )
    cap = capsys.readouterr()
    err = cap.err
    assert "DE: " in err and "is complete, not rerun" in err
    summary = bio.read_json(d / "summary.json")
    b = summary["best"]
    assert f"best gait ({b['algo']} run {b['run']}): {summary['verdict']}\n" in cap.out
    assert f"best gait: {b['algo']} run {b['run']} (seed {b['seed']};" in err, err
    rows = {
        row.split(",")[0]: row.split(",") for row in (d / "table3.csv").read_text().splitlines()
    }
    col = 1 if b["algo"] == "DE" else 2
    assert float(rows[str(b["run"])][col]) == pytest.approx(b["E"], rel=1e-12)
    assert b["seed"] == SEED + b["run"] - 1


def test_reproduce_resume_with_other_settings_changes_nothing(study, tmp_path, capsys):
    names = [
        "results_de.json",
        "results_ede.json",
        "checkpoint_de.npz",
        "checkpoint_ede.npz",
        "summary.json",
    ]
    d = copy_of(study, tmp_path / "copy", names)
    before = snapshot(d)
    assert (
        run_cli(
            *REPRODUCE,
            "--out",
            d,
            "--resume",
            "--accel",
            "ad",
        )
        == 2
    )
    line = one_error_line(capsys, "reproduce")
    assert (
        "checkpoint_de.npz was made with config.accel='fd', this run has config.accel='ad'" in line
    ), line
    assert snapshot(d) == before
