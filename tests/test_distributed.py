"""Several JAX processes on loopback: the same numbers as one process, and kill -9 + resume.

Each multi-process check starts 2 local CPU processes (gloo collectives, a free port on
127.0.0.1, a timeout, both processes' output captured and shown on failure) and compares
with the same work done in this (one-process, one-device) test process, bit for bit:

* ``bipedjax sweep`` over a tiny grid (the biped at N = 8): the same sweep.csv, sweep.md and
  per-setting results (each setting is a ``bipedjax train``);
* the driver, run SPMD by both processes with a cheap objective: killed with SIGKILL mid-run
  (process 1, then process 0), relaunched with resume, it ends where one process ends.

Skipped where the installed jaxlib has no gloo.
"""

import json
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from bipedjax import runner
from bipedjax.cli import main
from bipedjax.optimizers import checkpoint as ckpt
from bipedjax.runner import distributed as dist
from bipedjax.study import sweep as sw

HERE = os.path.dirname(os.path.abspath(__file__))
needs_gloo = pytest.mark.skipif(
    not dist.gloo_available(), reason="the installed jaxlib has no gloo CPU collectives"
)

GRID = """
algo = "de"
F = [0.5, 0.7]
CR = 0.88
pop_size = 6
n_samples = 8
runs = 3
generations = 2
"""


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env() -> dict:
    env = dict(os.environ, BIPEDJAX_CPU_DEVICES="1", JAX_PLATFORMS="cpu")
    # one device per process (an in-process main() may have added a device count here)
    env["XLA_FLAGS"] = " ".join(
        f
        for f in env.get("XLA_FLAGS", "").split()
        if not f.startswith("--xla_force_host_platform_device_count")
    )
    env["PYTHONPATH"] = os.pathsep.join([HERE, env.get("PYTHONPATH", "")]).strip(os.pathsep)
    return env


def _start(argvs: list[list[str]], logs: list[str]) -> list[subprocess.Popen]:
    procs = []
    for argv, log in zip(argvs, logs):
        with open(log, "wb") as fh:
            procs.append(subprocess.Popen(argv, stdout=fh, stderr=subprocess.STDOUT, env=_env()))
    return procs


def _output(logs: list[str]) -> str:
    text = []
    for i, log in enumerate(logs):
        with open(log, errors="replace") as fh:
            lines = [ln for ln in fh.read().splitlines() if not ln.startswith(("I0", "W0"))]
        text.append(f"--- process {i}:\n" + "\n".join(lines[-30:]))
    return "\n".join(text)


def _wait(procs, logs, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    try:
        for p in procs:
            p.wait(timeout=max(1.0, deadline - time.monotonic()))
    except subprocess.TimeoutExpired:
        for p in procs:
            p.kill()
        pytest.fail(f"processes timed out after {timeout_s} s\n{_output(logs)}")
    codes = [p.returncode for p in procs]
    assert codes == [0] * len(procs), f"exit codes {codes}\n{_output(logs)}"


def _await_checkpoint(path, procs, logs, done: int, timeout_s: float = 120) -> None:
    """Wait until ``path`` holds ``done`` generations, every process still running (else kill
    them all and fail)."""
    deadline = time.monotonic() + timeout_s
    try:
        while not (path.exists() and ckpt.load_meta(path)["done"] >= done):
            assert time.monotonic() < deadline, f"no checkpoint\n{_output(logs)}"
            assert all(p.poll() is None for p in procs), f"a process ended\n{_output(logs)}"
            time.sleep(0.1)
    except BaseException:
        for p in procs:
            p.kill()
        raise


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "bipedjax.cli", *args]


def _procs_flags(port: int, i: int) -> list[str]:
    return ["--coordinator", f"127.0.0.1:{port}", "--num-processes", "2", "--process-id", str(i)]


@pytest.mark.slow
@needs_gloo
def test_sweep_two_processes_is_bit_identical_to_one(tmp_path):
    grid = tmp_path / "grid.toml"
    grid.write_text(GRID)
    one, two = tmp_path / "one", tmp_path / "two"
    assert main(["sweep", "--grid", str(grid), "--out", str(one), "--chunk", "1", "--quiet"]) == 0
    port = _port()
    logs = [str(tmp_path / f"p{i}.log") for i in range(2)]
    # process 1 gets its own --out: only process 0 writes, so it stays empty
    outs = [two, tmp_path / "two-p1"]
    procs = _start(
        [
            _cli(
                "sweep",
                "--grid",
                str(grid),
                "--out",
                str(outs[i]),
                "--chunk",
                "1",
                "--quiet",
                *_procs_flags(port, i),
            )
            for i in range(2)
        ],
        logs,
    )
    _wait(procs, logs, 240)
    for name in ("sweep.csv", "sweep.md"):
        assert (one / name).read_text() == (two / name).read_text(), name
    assert not outs[1].exists()
    rows = json.loads((one / "sweep.json").read_text())["rows"]
    assert len(rows) == 2
    for s in sw.plan(sw.load_grid(grid)):
        a, b = (json.loads((d / "runs" / s.name / "results.json").read_text()) for d in (one, two))
        assert a["runs"] == b["runs"], s.name  # every weight, history and E
        assert a["fingerprint"] == b["fingerprint"]
        assert b["timing"]["devices"] == 2


def _driver(n: int, port: int, out, generations: int, sleep_s: float) -> list[list[str]]:
    return [
        [
            sys.executable,
            os.path.join(HERE, "_multiprocess_driver.py"),
            str(n),
            str(i),
            str(port),
            str(out),
            str(generations),
            str(sleep_s),
        ]
        for i in range(n)
    ]


@pytest.mark.slow
@needs_gloo
def test_driver_kill_9_and_resume_across_processes(tmp_path):
    from tests_objective import SETTINGS, objective

    generations = 30
    want = runner.run("de", objective, **SETTINGS, generations=generations)
    out = tmp_path / "run"
    out.mkdir()
    logs = [str(tmp_path / f"p{i}.log") for i in range(2)]
    procs = _start(_driver(2, _port(), out, generations, 0.3), logs)
    path = out / "checkpoint.npz"
    _await_checkpoint(path, procs, logs, 3)
    procs[1].send_signal(signal.SIGKILL)
    procs[1].wait()
    procs[0].send_signal(signal.SIGKILL)
    procs[0].wait()
    done = ckpt.load_meta(path)["done"]
    assert 3 <= done < generations and not (out / "result.npz").exists()

    procs = _start(_driver(2, _port(), out, generations, 0.0), logs)
    _wait(procs, logs, 120)
    got = np.load(out / "result.npz")
    np.testing.assert_array_equal(got["x"], want.x)
    np.testing.assert_array_equal(got["fun"], want.fun)
    np.testing.assert_array_equal(got["history"], want.history)
    np.testing.assert_array_equal(got["nfev"], want.nfev)


#: The documented bound on a survivor's end (docs/CLI.md: the runtime's heartbeat timeout).
HEARTBEAT_BOUND_S = dist.HEARTBEAT_TIMEOUT_S

TRAIN = ["train", "--algo", "de", "--runs", "3", "--pop-size", "6", "--n-samples", "8"]
TRAIN += ["--chunk", "1", "--quiet"]


def _train_two(tmp_path, outs, *extra: str, per_process=((), ())) -> tuple[list, list[str]]:
    """``bipedjax train`` in 2 processes, process i in ``outs[i]``: (processes, logs), ended."""
    port = _port()
    logs = [str(tmp_path / f"t{i}.log") for i in range(2)]
    argvs = [
        _cli(*TRAIN, *extra, *per_process[i], "--out", str(outs[i]), *_procs_flags(port, i))
        for i in range(2)
    ]
    procs = _start(argvs, logs)
    deadline = time.monotonic() + 240
    for p in procs:
        try:
            p.wait(timeout=max(1.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            for q in procs:
                q.kill()
            pytest.fail(f"processes timed out\n{_output(logs)}")
    return procs, logs


def _long_train_two(tmp_path, outs) -> tuple[list, list[str]]:
    """A train far too long to end, in 2 processes, once process 0's checkpoint holds 2
    generations: (processes, logs), still running."""
    port = _port()
    logs = [str(tmp_path / f"{os.path.basename(outs[0])}-{i}.log") for i in range(2)]
    argvs = [
        _cli(*TRAIN, "--generations", "100000", "--out", str(outs[i]), *_procs_flags(port, i))
        for i in range(2)
    ]
    procs = _start(argvs, logs)
    _await_checkpoint(outs[0] / "checkpoint.npz", procs, logs, 2)
    return procs, logs


def _errors(log: str) -> list[str]:
    with open(log, errors="replace") as fh:
        return [ln for ln in fh.read().splitlines() if ": error: " in ln]


@pytest.mark.slow
@needs_gloo
def test_processes_stop_together_and_resume_from_process_0s_folder_alone(tmp_path):
    """SPMD: every process runs the command; the others work in a copy of process 0's --out.
    Ctrl-C (or SIGTERM) to process 0 stops both at a chunk's end (status 130, one line); a
    resume needs only process 0's folder; the others' own --out is never touched."""
    outs = [tmp_path / "two", tmp_path / "p1-first"]
    procs, logs = _long_train_two(tmp_path, outs)
    path = outs[0] / "checkpoint.npz"
    try:
        procs[0].send_signal(signal.SIGINT)
        codes = [p.wait(timeout=60) for p in procs]
    finally:
        for p in procs:
            p.kill()
    assert codes == [130, 130], _output(logs)
    assert _errors(logs[1]) == [] and "interrupted" in _output(logs[:1]), _output(logs)
    done = int(ckpt.load_meta(path)["done"])

    outs[1] = tmp_path / "p1-second"  # process 1 has nothing to resume from but process 0's
    more = str(done + 2)
    procs, logs = _train_two(tmp_path, outs, "--generations", more, "--resume")
    assert [p.returncode for p in procs] == [0, 0], _output(logs)
    one = tmp_path / "one"
    assert main([*TRAIN, "--generations", more, "--out", str(one)]) == 0
    a, b = (json.loads((d / "results.json").read_text()) for d in (one, outs[0]))
    assert a["runs"] == b["runs"]  # every weight, history and E, bit for bit
    assert b["timing"]["resumed"] is True and b["timing"]["devices"] == 2
    assert not (tmp_path / "p1-first").exists() and not (tmp_path / "p1-second").exists()


@pytest.mark.slow
@needs_gloo
def test_a_killed_peer_ends_the_other_with_one_line(tmp_path):
    """kill -9 of process 1 mid-run: process 0 ends at its next collective, status 1, one line
    (it used to wait for the runtime's heartbeat and abort natively, a second line)."""
    outs = [tmp_path / "k0", tmp_path / "k1"]
    procs, logs = _long_train_two(tmp_path, outs)
    path = outs[0] / "checkpoint.npz"
    try:
        procs[1].send_signal(signal.SIGKILL)  # its command, a child, dies with it
        t0 = time.monotonic()
        code = procs[0].wait(timeout=60)
        waited = time.monotonic() - t0
    finally:
        for p in procs:
            p.kill()
    assert code == 1, _output(logs)
    (line,) = _errors(logs[0])
    assert "another process of this command ended or cannot be reached" in line, line
    assert waited < HEARTBEAT_BOUND_S, waited
    assert ckpt.load_meta(path)["done"] >= 2  # process 0's checkpoint stays for --resume


#: sitecustomize.py bodies that fill one process's disk: before the job's gate (the copy of
#: process 0's folder) and after its last collective (results.json).
_DISK_FULL = {
    "copy": (
        "def unpack_folder(data, path):\n"
        "    raise OSError(errno.ENOSPC, 'No space left on device')\n"
        "files.unpack_folder = unpack_folder\n"
    ),
    "results": (
        "_write = files.atomic_write_json\n"
        "def atomic_write_json(path, obj):\n"
        "    if str(path).endswith('results.json'):\n"
        "        raise OSError(errno.ENOSPC, 'No space left on device')\n"
        "    return _write(path, obj)\n"
        "files.atomic_write_json = atomic_write_json\n"
    ),
}


@pytest.mark.slow
@needs_gloo
@pytest.mark.parametrize("who, when", [(1, "copy"), (1, "results"), (0, "results")])
def test_a_process_failing_alone_ends_both(tmp_path, who, when):
    """One process's disk is full (injected by a ``sitecustomize``): before the job's gate, or
    after the run's last collective. Both processes end with status 1 and one line each: the
    failing one says why; the other that its peer ended, not the runtime's shutdown barrier
    (process 0 waited there for the heartbeat to time out, or deadlocked)."""
    inject = tmp_path / "inject"
    inject.mkdir()
    preamble = "import errno\nfrom bipedjax.runner import files\n"
    (inject / "sitecustomize.py").write_text(preamble + _DISK_FULL[when])
    port = _port()
    logs = [str(tmp_path / f"f{i}.log") for i in range(2)]
    procs = []
    for i in range(2):
        env = _env()
        if i == who:
            env["PYTHONPATH"] = os.pathsep.join([str(inject), env["PYTHONPATH"]])
        argv = _cli(*TRAIN, "--generations", "2", "--out", str(tmp_path / f"o{i}"))
        with open(logs[i], "wb") as fh:
            procs.append(
                subprocess.Popen(
                    argv + _procs_flags(port, i), stdout=fh, stderr=subprocess.STDOUT, env=env
                )
            )
    try:
        codes = [p.wait(timeout=HEARTBEAT_BOUND_S + 60) for p in procs]
    finally:
        for p in procs:
            p.kill()
    assert codes == [1, 1], _output(logs)
    lines = [_errors(log) for log in logs]
    assert [len(x) for x in lines] == [1, 1], _output(logs)
    failing, other = lines[who][0], lines[1 - who][0]
    assert "No space left on device" in failing or "disk is full" in failing, failing
    if who == 1:
        assert failing.startswith("bipedjax train: error: process 1: "), failing
    # process 1 hears of process 0 from the collective or the runtime, whichever comes first
    assert "another process of this command ended or cannot be reached" in other, other
    if when == "results" and who == 1:  # process 0's folder is whole
        assert (tmp_path / "o0" / "results.json").is_file()


@pytest.mark.slow
@needs_gloo
def test_processes_refuse_together(tmp_path):
    """Process 0's refusal (an earlier run in its --out) ends every process with status 2 and
    one line, process 0's; processes started with other flags are refused by every process."""
    out0 = tmp_path / "earlier"
    assert main([*TRAIN, "--generations", "1", "--out", str(out0)]) == 0
    before = (out0 / "results.json").read_bytes()
    procs, logs = _train_two(tmp_path, [out0, tmp_path / "p1"], "--generations", "2")
    assert [p.returncode for p in procs] == [2, 2], _output(logs)
    (line,) = _errors(logs[0])
    assert "--out" in line and "--overwrite" in line, line
    assert _errors(logs[1]) == [], _output(logs)
    assert (out0 / "results.json").read_bytes() == before and not (tmp_path / "p1").exists()

    odd = ((), ("--seed", "5"))
    procs, logs = _train_two(
        tmp_path, [tmp_path / "a", tmp_path / "b"], "--generations", "2", per_process=odd
    )
    assert [p.returncode for p in procs] == [2, 2], _output(logs)
    (line0,), (line1,) = _errors(logs[0]), _errors(logs[1])
    assert "process(es) 1 were started with other flags than process 0" in line0, line0
    assert "here seed=5, process 0: 0" in line1, line1
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


# --- no processes started: the settings and the grid, checked before any compute --------------
def test_resolve_names_the_bad_setting():
    assert dist.resolve(None, None, None, environ={}) is None
    assert dist.resolve("127.0.0.1:1234", 1, 0) is None
    c = dist.resolve("127.0.0.1:1234", 2, 1)
    assert c == {"coordinator_address": "127.0.0.1:1234", "num_processes": 2, "process_id": 1}
    for args, name in (
        (("localhost", 2, 0), "coordinator"),
        (("h:0", 2, 0), "coordinator"),
        (("h:1", 0, 0), "num_processes"),
        (("h:1", 2, 2), "process_id"),
        (("h:1", 2, None), "process_id"),
    ):
        with pytest.raises(ValueError, match=f"^{name}="):
            dist.resolve(*args)


def test_slurm_variables_as_jax_reads_them():
    env = {
        "SLURM_JOB_ID": "7",
        "SLURM_STEP_NODELIST": "n[1-2]",
        "SLURM_NTASKS": "2",
        "SLURM_PROCID": "1",
        "SLURM_LOCALID": "0",
    }
    assert dist.cluster_from_env(env) == {}  # jax.distributed.initialize() reads them itself
    assert dist.cluster_from_env(dict(env, SLURM_NTASKS="1")) is None
    assert (
        dist.cluster_from_env({k: v for k, v in env.items() if k != "SLURM_STEP_NODELIST"}) is None
    )  # an sbatch shell outside srun: one process


@pytest.mark.parametrize(
    "flags, says",
    [
        (
            ["--coordinator", "127.0.0.1:5", "--num-processes", "2"],
            "--coordinator 127.0.0.1:5: needs --process-id too",
        ),
        (
            ["--coordinator", "nohost", "--num-processes", "2", "--process-id", "0"],
            "--coordinator nohost: must be HOST:PORT",
        ),
        (
            ["--coordinator", "h:5", "--num-processes", "2", "--process-id", "3"],
            "--process-id 3: must lie in [0, 1]",
        ),
    ],
)
def test_cli_process_flags_exit_2(tmp_path, capsys, flags, says):
    argv = [
        "train",
        "--algo",
        "de",
        "--runs",
        "1",
        "--generations",
        "1",
        "--out",
        str(tmp_path / "o"),
        *flags,
    ]
    assert main(argv) == 2
    assert says in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_grid_errors_name_every_bad_key(tmp_path, capsys):
    grid = tmp_path / "g.toml"
    grid.write_text(
        'algo = ["de", "ede"]\nF = [0.5, 2.5]\nthreshold = -1\nbogus = 1\n'
        "lam = 3\nruns = 2\ngenerations = 1\n"
    )
    assert main(["sweep", "--grid", str(grid), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    for part in ("'bogus'", "F = 2.5", "threshold = -1", "lam = 3"):
        assert part in err, (part, err)
    assert not (tmp_path / "o").exists()
    with pytest.raises(ValueError, match="F: only for DE, not ede"):
        sw.plan({"algo": "ede", "F": 0.5, "runs": 1, "generations": 1})


def test_grid_settings_share_programs():
    settings = sw.plan(
        {
            "algo": ["de", "ede"],
            "F": [0.38, 0.5, 0.7],
            "CR": [0.5, 0.88],
            "threshold": [1e-4, 1e-3],
            "lam": [0.8, 0.9],
            "runs": 5,
            "generations": 10,
        }
    )
    assert len(settings) == 6 * 2 + 2 * 2
    assert sw.programs(settings) == 2  # F, CR, threshold and lam are traced data
    assert len({s.name for s in settings}) == len(settings)
