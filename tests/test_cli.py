"""Tests of the ``bipedjax`` command line: help, argument errors (status 2, one line naming
the argument, nothing written), ``evaluate`` on the paper's weights, ``simulate`` without
MuJoCo. Training and the study are tested in ``test_train.py``."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys

import numpy as np
import pytest

from bipedjax import cli
from bipedjax import io as bio

COMMANDS = ("train", "evaluate", "reproduce", "simulate")
TRAIN = ["train", "--algo", "ede", "--runs", "2", "--generations", "3", "--pop-size", "8"]


def run_cli(*argv) -> int:
    try:
        return cli.main([str(a) for a in argv])
    except SystemExit as e:
        return int(e.code or 0)


@pytest.mark.parametrize("command", (None,) + COMMANDS)
def test_help(command, capsys):
    argv = ["--help"] if command is None else [command, "--help"]
    assert run_cli(*argv) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: bipedjax" + ("" if command is None else f" {command}"))
    if command == "train":
        for flag in ("--algo", "--runs", "--generations", "--pop-size", "--seed", "--accel",
                     "--chunk", "--devices", "--polish-steps", "--threshold", "--out",
                     "--resume", "--quiet"):
            assert flag in out, flag


def test_console_script_entry_point():
    """The installed ``bipedjax`` script (pyproject: bipedjax.cli:main), else ``-m``."""
    script = os.path.join(os.path.dirname(sys.executable), "bipedjax")
    cmd = [script] if os.path.exists(script) else [sys.executable, "-m", "bipedjax.cli"]
    out = subprocess.run(cmd + ["train", "--help"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and "usage: bipedjax train" in out.stdout
    bad = subprocess.run(cmd + ["train", "--algo", "nope"], capture_output=True, text=True,
                         timeout=120)
    assert bad.returncode == 2 and "argument --algo" in bad.stderr


@pytest.fixture
def files(tmp_path):
    """A file (for 'an --out under a file') and bad weight files."""
    (tmp_path / "a_file").write_text("x")
    np.save(tmp_path / "short.npy", np.zeros(75))
    nan = np.zeros(76)
    nan[7] = np.nan
    np.save(tmp_path / "nan.npy", nan)
    bio.atomic_write_json(tmp_path / "bad.json", {"runs": [{"best_fitness": 1.0,
                                                            "best_weights": [0.0] * 10}]})
    return tmp_path


BAD = [
    (["train", "--algo", "cmaes", "--runs", "2", "--generations", "3"], "argument --algo"),
    (TRAIN[:-2] + ["--pop-size", "4"],
     "--pop-size 4: must be >= 6 (rand/2 needs 5 distinct members besides i)"),
    (["train", "--algo", "de", "--runs", "2", "--generations", "3", "--pop-size", "3"],
     "--pop-size 3: must be >= 4"),
    (["train", "--algo", "de+adam", "--runs", "2", "--generations", "3", "--pop-size", "3"],
     "--pop-size 3"),
    (TRAIN[:6] + ["0"], "--generations 0: must be >= 1"),
    (TRAIN[:4] + ["0"] + TRAIN[5:], "--runs 0: must be >= 1"),
    (TRAIN[:4] + ["two"] + TRAIN[5:], "argument --runs: invalid int value"),
    (TRAIN + ["--seed", "-1"], "--seed -1"),
    (TRAIN + ["--chunk", "0"], "--chunk 0"),
    (TRAIN + ["--devices", "0"], "--devices 0"),
    (TRAIN + ["--devices", "100000"], "--devices 100000"),
    (TRAIN + ["--polish-steps", "5"], "--polish-steps 5: only for <algo>+adam"),
    (["train", "--algo", "ede+adam", "--runs", "1", "--generations", "2", "--polish-steps", "0"],
     "--polish-steps 0"),
    (["train", "--algo", "de", "--runs", "1", "--generations", "2", "--threshold", "1e-3"],
     "--threshold 0.001: only EDE"),
    (TRAIN + ["--threshold", "-1"], "--threshold -1"),
    (TRAIN + ["--accel", "xy"], "argument --accel"),
    (TRAIN + ["--n-samples", "4"], "--n-samples 4"),
    (TRAIN + ["--polish-lr", "0"], "--polish-lr 0"),
    (["evaluate", "{d}/short.npy"], "WEIGHTS"),
    (["evaluate", "{d}/nan.npy"], "non-finite"),
    (["evaluate", "{d}/bad.json"], "need 76 numbers"),
    (["evaluate", "{d}/missing.npy"], "WEIGHTS"),
    (["evaluate", "paper", "--out", "{d}/a_file"], "--out"),
    (["reproduce", "--pop-size", "5"], "--pop-size 5"),
    (["reproduce", "--runs", "0"], "--runs 0"),
    (["reproduce", "--generations", "0"], "--generations 0"),
    (["simulate", "paper", "--steps", "0"], "--steps 0"),
    (["simulate", "{d}/short.npy"], "WEIGHTS"),
]


@pytest.mark.parametrize("argv, needle", BAD, ids=[" ".join(a[:1] + [n]) for a, n in BAD])
def test_bad_arguments_exit_2_naming_the_argument(argv, needle, files, capsys):
    argv = [a.format(d=files) for a in argv]
    if "--out" not in argv:
        argv += ["--out", str(files / "out")]
    before = sorted(os.listdir(files))
    assert run_cli(*argv) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1, cap.err
    assert lines[0].startswith(f"bipedjax {argv[0]}: error: "), lines[0]
    assert needle in lines[0], lines[0]
    assert sorted(os.listdir(files)) == before, "something was written"


def test_unwritable_out_is_refused_before_compute(files, capsys):
    """--out below a regular file: cannot be made (works as root, unlike chmod)."""
    assert run_cli(*TRAIN, "--out", files / "a_file" / "sub") == 2
    err = capsys.readouterr().err
    assert "--out" in err and "not a folder" in err
    assert run_cli(*TRAIN, "--out", files / "a_file") == 2
    assert sorted(os.listdir(files)) == ["a_file", "bad.json", "nan.npy", "short.npy"]


def test_evaluate_paper_weights_in_ad(tmp_path, capsys):
    out = tmp_path / "ev"
    assert run_cli("evaluate", "paper", "--accel", "ad", "--no-figures", "--out", out) == 0
    text = capsys.readouterr().out
    data = bio.read_json(out / "evaluate.json")
    assert data["E"] == pytest.approx(2318.45, abs=0.5), data  # MODEL.md §7b: about 2.3e3
    assert data["E1"] > 0 and data["E2"] > 0
    assert data["config"]["accel"] == "ad" and data["weights"]["source"] == "paper"
    assert "E  = 2318" in text and "E1 = " in text and "E2 = " in text
    assert sorted(os.listdir(out)) == ["evaluate.json"]


def test_simulate_without_mujoco_says_so(tmp_path, capsys, monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "mujoco" else real(name, *a))
    assert run_cli("simulate", "paper", "--out", tmp_path / "sim") == 1
    err = capsys.readouterr().err
    assert "MuJoCo is not installed" in err and "bipedjax[sim]" in err
    assert not (tmp_path / "sim").exists()


def test_configure_cpu_respects_user_flags(monkeypatch):
    from bipedjax import xla_setup

    monkeypatch.setattr(xla_setup, "_jaxlib_minor", lambda: (0, 10))
    monkeypatch.setenv("XLA_FLAGS", "--xla_dump_to=/tmp/x")
    monkeypatch.setenv("BIPEDJAX_CPU_DEVICES", "3")
    loops = f"--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold={2**40}"
    flags = xla_setup.configure_cpu()
    assert flags == ("--xla_dump_to=/tmp/x --xla_cpu_enable_concurrency_optimized_scheduler=false "
                     f"{loops} --xla_force_host_platform_device_count=3")
    assert xla_setup.configure_cpu() == flags  # already set: unchanged
    monkeypatch.setenv("XLA_FLAGS", "--xla_force_host_platform_device_count=5")
    monkeypatch.setenv("BIPEDJAX_CPU_DEVICES", "0")
    assert xla_setup.configure_cpu() == (
        "--xla_force_host_platform_device_count=5 --xla_cpu_enable_concurrency_optimized_scheduler=false "
        f"{loops}")
    # the user's own backend options are kept, not replaced; each flag can be turned off
    monkeypatch.setenv("XLA_FLAGS", "--xla_backend_extra_options=foo=1")
    assert xla_setup.configure_cpu() == (
        "--xla_backend_extra_options=foo=1 --xla_cpu_enable_concurrency_optimized_scheduler=false")
    monkeypatch.setenv("XLA_FLAGS", "")
    assert xla_setup.configure_cpu(scheduler=False) == loops
    monkeypatch.setenv("XLA_FLAGS", "")
    assert xla_setup.configure_cpu(fuse_loops=False) == (
        "--xla_cpu_enable_concurrency_optimized_scheduler=false")
    # an untested jaxlib gets neither flag (an unknown XLA flag aborts at start-up)
    monkeypatch.setattr(xla_setup, "_jaxlib_minor", lambda: (9, 9))
    monkeypatch.setenv("XLA_FLAGS", "")
    assert xla_setup.configure_cpu(devices=1) == ""
