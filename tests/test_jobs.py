"""The job runner as a hostile but fair user tries it (issue #20, "What the job runner must get
right"): no data mixed or lost, sizes refused before allocation, signals, small things.

Each test names the defect it guards against; most need no compute (the refusal comes first).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
import threading
import time

import jax
import numpy as np
import pytest

import bipedjax as bj
from bipedjax import cli, memory
from bipedjax import optimizers as opt
from bipedjax.optimizers import checkpoint as ckpt
from bipedjax.cli import app
from bipedjax.runner import files
from bipedjax.study import sweep as sw

TINY = ["--runs", "1", "--generations", "2", "--pop-size", "8", "--chunk", "1", "--quiet"]
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run_cli(*argv) -> int:
    try:
        return cli.main([str(a) for a in argv])
    except SystemExit as e:  # argparse
        return int(e.code or 0)


def error_line(capsys, prog: str) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"bipedjax {prog}: error: "), err
    assert "Traceback" not in err
    return lines[0]


def snapshot(folder) -> dict:
    return {
        n: open(os.path.join(folder, n), "rb").read()
        for n in sorted(os.listdir(folder))
        if os.path.isfile(os.path.join(folder, n))
    }


# --------------------------------------------------------------------------- data mixed or lost
@pytest.mark.parametrize(
    "command, names",
    [
        (["train", "--algo", "de", *TINY], ["results.json"]),
        (["train", "--algo", "ede", *TINY], ["checkpoint.npz"]),
        (["reproduce", *TINY], ["results_ede.json"]),
        (["design", "--runs", "1", "--budget-s", "1", "--quiet"], ["results.json"]),
    ],
)
def test_a_fresh_start_over_an_earlier_run_is_refused(tmp_path, capsys, command, names):
    """A fresh job into a folder holding another run's files: status 2, nothing touched."""
    for n in names:
        (tmp_path / n).write_text('{"format": "bipedjax.results/2", "runs": []}')
    before = snapshot(tmp_path)
    assert run_cli(*command, "--out", tmp_path) == 2
    line = error_line(capsys, command[0])
    assert f"--out {tmp_path}: holds {names[0]}" in line and "--overwrite" in line, line
    assert snapshot(tmp_path) == before


def test_overwrite_deletes_the_earlier_run_first(tmp_path, capsys):
    old = tmp_path / "results.json"
    old.write_text('{"format": "bipedjax.results/2", "algo": "de", "runs": []}')
    (tmp_path / "checkpoint.npz").write_bytes(b"not a checkpoint of this run")
    assert run_cli("train", "--algo", "ede", *TINY, "--out", tmp_path, "--overwrite") == 0
    res = files.read_json(old)
    assert res["algo"] == "ede" and len(res["runs"]) == 1
    assert (
        run_cli("train", "--algo", "ede", *TINY, "--out", tmp_path, "--overwrite", "--resume") == 2
    )
    assert "not both" in error_line(capsys, "train")


@pytest.mark.parametrize(
    "command",
    [["train", "--algo", "de", *TINY], ["reproduce", *TINY], ["design", "--runs", "1", "--quiet"]],
)
def test_resume_with_nothing_to_resume_says_so(tmp_path, capsys, command):
    (tmp_path / "notes.txt").write_text("mine")
    assert run_cli(*command, "--out", tmp_path / "new", "--resume") == 2
    assert "holds nothing to resume" in error_line(capsys, command[0])
    assert run_cli(*command, "--out", tmp_path, "--resume") == 2
    assert "holds nothing to resume" in error_line(capsys, command[0])
    assert not (tmp_path / "new").exists() and os.listdir(tmp_path) == ["notes.txt"]


def test_the_job_rule_is_the_librarys(tmp_path):
    """The fresh-or-resume rule lives in bipedjax.runner.job, so a library call gets it as the
    command line does: refusals before the folder is made or touched, overwrite deleting
    only the job's state files, "auto" for a job inside another."""
    from bipedjax.errors import ParamError
    from bipedjax.runner import job

    state = ("results.json", "checkpoint.npz", "runs")
    d = tmp_path / "d"
    with pytest.raises(job.NothingToResumeError, match="holds nothing to resume") as err:
        with job.job(d, state, resume=True):
            pass
    assert err.value.name == "resume" and not d.exists()
    with job.job(d, state, resume="auto") as out:  # nothing there: it starts
        assert out == str(d) and os.path.exists(os.path.join(out, files.LOCK_NAME))
        (d / "results.json").write_text("{}")
        (d / "runs").mkdir()
        (d / "runs" / "x.json").write_text("{}")
        (d / "notes.txt").write_text("mine")
        with job.job(d, ("results_x.json",)):  # a job inside: the same lock, its own files
            pass
    before = snapshot(d)
    with pytest.raises(job.EarlierRunError, match="holds results.json, runs of an earlier") as e:
        with job.job(d, state):
            pass
    assert e.value.name == "out" and e.value.found == ["results.json", "runs"]
    assert snapshot(d) == before and not os.path.exists(d / files.LOCK_NAME)
    with pytest.raises(ParamError, match="not both"):
        job.check(d, state, resume=True, overwrite=True)
    for bad in (1, 0.0, "yes", None):
        with pytest.raises(ParamError, match="allowed False, True or 'auto'"):
            job.check(d, state, resume=bad)
    assert job.check(d, state, resume=True) == str(d) and snapshot(d) == before
    with job.job(d, state, overwrite=True):
        assert sorted(os.listdir(d)) == [files.LOCK_NAME, "notes.txt"]
    assert os.listdir(d) == ["notes.txt"]


def test_a_library_train_over_an_earlier_run_is_refused_before_compute(tmp_path, monkeypatch):
    """train(spec, folder) into a folder holding another run's results used to replace them."""
    from bipedjax import runner
    from bipedjax.runner import job, loop

    spec = runner.make_spec("de", runs=1, generations=2, pop_size=8, chunk=1)
    (tmp_path / "results.json").write_text('{"format": "bipedjax.results/3", "runs": []}')
    before = snapshot(tmp_path)

    def no_compute(*a, **k):
        raise AssertionError("the optimizer ran")

    monkeypatch.setattr(loop, "run", no_compute)  # the run training.train calls
    with pytest.raises(job.EarlierRunError):
        runner.train(spec, tmp_path)
    assert snapshot(tmp_path) == before
    with pytest.raises(job.NothingToResumeError):
        runner.train(spec, tmp_path / "empty", resume=True)
    assert not (tmp_path / "empty").exists()
    monkeypatch.undo()
    res = runner.train(spec, tmp_path, overwrite=True)
    assert res["algo"] == "de" and files.read_json(tmp_path / "results.json")["runs"]


def test_sweep_folder_names_are_exact_and_never_shared(monkeypatch):
    """%g made F = 0.1234567 / 0.1234568 / 0.1234569 one folder (two settings lost)."""
    grid = {"algo": "de", "F": [0.1234567, 0.1234568, 0.1234569, 0.5], "runs": 1, "generations": 1}
    names = [s.name for s in sw.plan(grid)]
    assert len(set(names)) == 4, names
    assert names[-1] == "de_F0.5", "a value %g writes exactly keeps its name"
    assert [float(n.split("_F")[1]) for n in names] == grid["F"]
    same = sw.plan({**grid, "F": [0.5, 0.5]})  # one setting given twice: one folder
    assert [s.name for s in same] == ["de_F0.5"]
    monkeypatch.setattr(sw, "_name_part", lambda v: "x")  # names that would collide: refused
    with pytest.raises(ValueError, match="share the folder name 'de_Fx'"):
        sw.plan(grid)


def test_a_symlinked_lock_is_refused_and_its_target_kept(tmp_path):
    target = tmp_path / "precious.txt"
    target.write_text("keep me")
    out = tmp_path / "out"
    out.mkdir()
    os.symlink(target, out / files.LOCK_NAME)
    with pytest.raises(files.OutDirError, match="symbolic link"):
        with files.locked(out):
            pass
    assert target.read_text() == "keep me" and os.path.islink(out / files.LOCK_NAME)


# --------------------------------------------------------------------------- sizes
@pytest.mark.parametrize(
    "argv, flag",
    [
        (["train", "--algo", "de", "--runs", 10**8, "--generations", 1], "--runs"),
        (
            ["train", "--algo", "de", "--runs", 1, "--generations", 1, "--pop-size", 10**7],
            "--pop-size",
        ),
        (
            ["train", "--algo", "de", "--runs", 1, "--generations", 1, "--n-samples", 10**9],
            "--n-samples",
        ),
        (["reproduce", "--runs", 10**8], "--runs"),
        (["evaluate", "paper", "--n-samples", 10**9], "--n-samples"),
        (["simulate", "paper", "--n-samples", 10**9], "--n-samples"),
        (["design", "--runs", 10**7, "--starts", 100], "--runs"),
        (["design", "--runs", 1, "--starts", 10**8], "--starts"),
    ],
)
def test_sizes_beyond_the_memory_are_refused_before_allocating(tmp_path, capsys, argv, flag):
    """--runs 10^8, --pop-size 10^7, n_samples 10^9 grew to 24 GB and were killed (137)."""
    assert run_cli(*argv, "--out", tmp_path / "o") == 2
    line = error_line(capsys, argv[0])
    assert f"error: {flag} " in line and "GB" in line and "available" in line, line
    assert not (tmp_path / "o").exists()


def test_a_config_file_with_a_huge_n_samples_is_refused(tmp_path, capsys):
    robot = tmp_path / "robot.toml"
    robot.write_text("n_samples = 1000000000\n")
    assert run_cli("evaluate", "paper", "--config", robot, "--out", tmp_path / "o") == 2
    line = error_line(capsys, "evaluate")
    assert "--config" in line and "n_samples" in line and "memory" in line, line


def test_check_fits_names_the_size_to_lower():
    """The estimate is 4 (members (8 D + 8 N) + 64 N) bytes; the size named is the one whose
    default lowers it most."""
    assert memory.estimate_bytes(3, 76, 202) == 4 * (3 * (8 * 76 + 8 * 202) + 64 * 202)
    have = memory.estimate_bytes(500, 76, 202)
    assert memory.check_fits(76, 202, runs=10, pop_size=50, available=have) > 0
    for kw, name in (
        (dict(runs=10**4, pop_size=50), "runs"),
        (dict(runs=2, pop_size=10**5), "pop_size"),
        (dict(runs=1, pop_size=50, n_samples=10**6), "n_samples"),
    ):
        n = kw.pop("n_samples", 202)
        with pytest.raises(ValueError, match=f"^{name}="):
            memory.check_fits(76, n, **kw, available=have)


@pytest.mark.parametrize(
    "command, hint", [("train", "--runs"), ("design", "--starts"), ("simulate", "n_samples")]
)
def test_out_of_memory_names_only_the_commands_flags(monkeypatch, tmp_path, capsys, command, hint):
    def oom(args):
        raise MemoryError

    monkeypatch.setitem(app.COMMANDS, command, oom)
    argv = {
        "train": ["train", "--algo", "de", *TINY],
        "design": ["design"],
        "simulate": ["simulate", "paper"],
    }[command]
    assert run_cli(*argv, "--out", tmp_path) == 1
    line = error_line(capsys, command)
    assert "out of memory" in line and hint in line, line
    if command != "train":
        assert "--pop-size" not in line and "--runs or a smaller" not in line


@pytest.mark.parametrize("field", ["g", "d0", "speed_limit"])
def test_floats_that_overflow_float32_are_refused(field):
    """g = 1e300 was accepted: every E NaN."""
    with pytest.raises(
        ValueError,
        match=rf"^Config\.{field}=1e\+300: allowed a real number "
        "float32 holds",
    ):
        bj.Config(**{field: 1e300})
    assert float(np.float32(bj.Config(g=3e38).g)) == pytest.approx(3e38)  # the edge holds


def test_float_overflow_named_on_the_command_line(tmp_path, capsys):
    robot = tmp_path / "robot.toml"
    robot.write_text("g = 1e300\n")
    assert run_cli("evaluate", "paper", "--config", robot, "--out", tmp_path / "o") == 2
    assert "g=1e+300" in error_line(capsys, "evaluate")
    assert run_cli("evaluate", "paper", "--h-ref", "1e300", "--out", tmp_path / "o") == 2
    assert "error: --h-ref 1e+300: allowed a real number float32 holds" in error_line(
        capsys, "evaluate"
    )


# --------------------------------------------------------------------------- small things
def _results(tmp_path, fitness, fmt="bipedjax.results/2"):
    runs = [
        {"best_fitness": f, "best_weights": [float(i)] * 76, "seed": i}
        for i, f in enumerate(fitness)
    ]
    path = tmp_path / "results.json"
    path.write_text(json.dumps({"format": fmt, "runs": runs}))  # json writes NaN as NaN
    return path


def test_a_nan_best_fitness_is_never_the_best(tmp_path):
    w, info = files.load_weights(_results(tmp_path, [math.nan, 5.0, math.nan]))
    assert info["run"] == 1 and np.all(w == 1.0)
    w, info = files.load_weights(_results(tmp_path, [None, math.nan, 7.0]))
    assert info["run"] == 2


def test_unknown_results_formats_are_refused(tmp_path, capsys):
    path = _results(tmp_path, [1.0], fmt="bipedjax.results/99")
    with pytest.raises(files.WeightsError, match="format 'bipedjax.results/99' is not one"):
        files.load_weights(path)
    assert run_cli("evaluate", path, "--no-figures", "--out", tmp_path / "o") == 2
    assert "bipedjax.results/99" in error_line(capsys, "evaluate")
    for fmt in files.RESULTS_FORMATS:
        assert files.load_weights(_results(tmp_path, [1.0], fmt=fmt))[1]["run"] == 0


def test_minimize_raising_in_init_joins_its_compile_thread():
    """The compile thread outlived a raising minimize and aborted the interpreter at exit."""

    def boom(x):
        raise RuntimeError("boom in init")

    def fn(x):  # traced slowly by the compile thread; raises when init runs (not traces) it
        if threading.current_thread().name.startswith("bipedjax-compile"):
            time.sleep(1.0)
        return jax.pure_callback(boom, jax.ShapeDtypeStruct(x.shape[:1], x.dtype), x)

    with pytest.raises(Exception, match="boom in init"):
        opt.minimize(
            fn,
            -np.ones(3),
            np.ones(3),
            algo="de",
            pop_size=8,
            generations=2,
            seed=12345,
            jax_fn=True,
        )
    assert not [t for t in threading.enumerate() if t.name.startswith("bipedjax-compile")]
    for _ in range(2):  # JAX keeps the callback's error in its runtime token: drop it here
        try:
            jax.effects_barrier()
        except Exception:  # noqa: BLE001 - the error raised above, once more
            pass


@pytest.mark.slow
def test_minimize_runs_a_plain_numpy_function_without_extra_arguments(capsys):
    """SciPy's users expect any Python function to work: sphere, D = 5, below 1e-6."""

    def sphere(x):
        return np.sum(np.asarray(x) ** 2, axis=1)

    res = opt.minimize(sphere, -5 * np.ones(5), 5 * np.ones(5))
    assert float(res.fun) < 1e-6 and res.x.shape == (5,)
    assert float(res.fun) == float(sphere(np.asarray(res.x)[None])[0])
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "host ask/tell loop" in err[0]
    assert opt.minimize(lambda x: (x * x).sum(-1), -np.ones(2), np.ones(2), generations=2).nit == 2
    assert capsys.readouterr().err == "", "a JAX function runs compiled, silently"


# --------------------------------------------------------------------------- signals
_TERM = textwrap.dedent("""
    import os, signal, subprocess, sys, time
    out = sys.argv[1]
    p = subprocess.Popen([sys.executable, "-m", "bipedjax", *sys.argv[2:], "--out", out],
                         stderr=subprocess.PIPE, text=True)
    ck = os.path.join(out, "checkpoint.npz")
    while not os.path.exists(ck) and p.poll() is None:
        time.sleep(0.05)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    print(p.returncode)
    print(sorted(os.listdir(out)))
    print(err.strip().splitlines()[-1] if err.strip() else "")
""")


@pytest.mark.slow
def test_sigterm_is_an_interrupt(tmp_path):
    """SIGTERM (what SLURM sends) exited 143 with a stale lock: now as Ctrl-C."""
    out = tmp_path / "o"
    argv = [
        "train",
        "--algo",
        "de",
        "--runs",
        "1",
        "--generations",
        "100000",
        "--pop-size",
        "8",
        "--chunk",
        "1",
        "--quiet",
    ]
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    done = subprocess.run(
        [sys.executable, "-c", _TERM, str(out), *argv],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    rc, listing, last = done.stdout.strip().splitlines()
    assert rc == "130", done.stdout + done.stderr
    assert "checkpoint.npz" in listing and files.LOCK_NAME not in listing, listing
    assert last == "bipedjax train: interrupted; rerun with --resume to continue", last
    done = int(ckpt.load_meta(str(out / "checkpoint.npz"))["done"])
    more = [a if a != "100000" else str(done + 2) for a in argv]
    assert run_cli(*more, "--out", out, "--resume") == 0
    assert len(files.read_json(out / "results.json")["runs"][0]["history"]) == done + 3


# --------------------------------------------------------------------------- several processes
def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _procs(port: int, ids, n: int = 2, tmp=None) -> list[subprocess.Popen]:
    env = dict(
        os.environ,
        BIPEDJAX_CPU_DEVICES="1",
        JAX_PLATFORMS="cpu",
        BIPEDJAX_JOIN_TIMEOUT_S="8",
        PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""),
    )
    env["XLA_FLAGS"] = " ".join(
        f
        for f in env.get("XLA_FLAGS", "").split()
        if not f.startswith("--xla_force_host_platform_device_count")
    )
    return [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "bipedjax",
                "train",
                "--algo",
                "de",
                *TINY,
                "--out",
                str(tmp / f"o{k}"),
                "--coordinator",
                f"127.0.0.1:{port}",
                "--num-processes",
                str(n),
                "--process-id",
                str(i),
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        for k, i in enumerate(ids)
    ]


def _lines(p: subprocess.Popen) -> list[str]:
    try:
        _, err = p.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        p.kill()
        pytest.fail("a process hung")
    return [ln for ln in err.splitlines() if ln.strip()]


@pytest.mark.slow
@pytest.mark.skipif(
    not __import__("bipedjax.runner.distributed", fromlist=["x"]).gloo_available(),
    reason="jaxlib without gloo",
)
def test_multiprocess_failures_are_one_line(tmp_path):
    """A port in use segfaulted (139); a missing peer or a duplicate id hung 300 s and aborted
    (134) with a C++ stack: now one line each, status 1, within BIPEDJAX_JOIN_TIMEOUT_S."""
    import socket

    port = _free_port()
    with socket.socket() as held:  # the coordinator's port, taken
        held.bind(("127.0.0.1", port))
        held.listen()
        (p,) = _procs(port, [0], tmp=tmp_path)
        lines = _lines(p)
    assert p.returncode == 1 and lines == [
        f"bipedjax train: error: --coordinator 127.0.0.1:{port}: port {port} is in use on this "
        "host (Address already in use); give another free port"
    ], lines
    (p,) = _procs(_free_port(), [0], tmp=tmp_path)  # process 1 never comes
    lines = _lines(p)
    assert p.returncode == 1 and len(lines) == 1 and "did not all join" in lines[0], lines
    ps = _procs(_free_port(), [0, 1, 1], tmp=tmp_path)  # two processes 1
    for p in ps:
        lines = _lines(p)
        assert p.returncode == 1 and len(lines) == 1, lines
        assert lines[0].startswith("bipedjax train: error: ") and " @ " not in lines[0], lines
