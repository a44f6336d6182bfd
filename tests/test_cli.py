"""Tests of the ``bipedjax`` command line without training: help, argument errors (status 2,
one line naming the argument, nothing written), bad weights and results files, ``--config``
files, ``evaluate`` on the paper's weights, ``simulate`` without MuJoCo, the XLA settings and
the compilation-cache folder. Training, resume, locks and faults are in ``test_train.py``.

The command line turns on JAX's persistent compilation cache; these tests point it at a
temporary folder (``BIPEDJAX_CACHE_DIR``), never the user's.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import os
import subprocess
import sys

# conftest.py points BIPEDJAX_CACHE_DIR at a temporary folder

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import bipedjax as bj  # noqa: E402
from bipedjax import cli  # noqa: E402
from bipedjax import xla_setup  # noqa: E402
from bipedjax.cli import errors  # noqa: E402
from bipedjax.runner import config_file, files  # noqa: E402

COMMANDS = ("train", "evaluate", "reproduce", "simulate")
TRAIN = ["train", "--algo", "ede", "--runs", "2", "--generations", "3", "--pop-size", "8"]
DE = ["train", "--algo", "de", "--runs", "1", "--generations", "2"]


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
        for flag in (
            "--algo",
            "--runs",
            "--generations",
            "--pop-size",
            "--seed",
            "--accel",
            "--chunk",
            "--devices",
            "--polish-steps",
            "--threshold",
            "--out",
            "--resume",
            "--quiet",
            "--config",
            "--lam",
            "--h-ref",
            "--F",
            "--CR",
            "--f-range",
            "--cr-range",
        ):
            assert flag in out, flag


@pytest.mark.slow
def test_console_script_entry_point():
    """The installed ``bipedjax`` script (pyproject: bipedjax.cli:main), else ``-m``."""
    script = os.path.join(os.path.dirname(sys.executable), "bipedjax")
    for cmd in ([script] if os.path.exists(script) else []) + [
        [sys.executable, "-m", "bipedjax.cli"]
    ]:
        cmd = cmd if isinstance(cmd, list) else [cmd]
        out = subprocess.run(cmd + ["train", "--help"], capture_output=True, text=True, timeout=120)
        assert out.returncode == 0 and "usage: bipedjax train" in out.stdout
        bad = subprocess.run(
            cmd + ["train", "--algo", "nope"], capture_output=True, text=True, timeout=120
        )
        assert bad.returncode == 2 and "argument --algo" in bad.stderr


@pytest.mark.slow
def test_python_dash_m_and_version():
    """``python -m bipedjax`` is the console script; ``--version`` prints the package's version
    (without importing JAX: it answers before the commands load)."""
    out = subprocess.run(
        [sys.executable, "-m", "bipedjax", "--version"], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0 and out.stdout.strip() == f"bipedjax {bj.__version__}"
    code = (
        "import sys; from bipedjax import cli; cli.main(['--version']); print('jax' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.stdout.split() == ["bipedjax", bj.__version__, "False"]
    out = subprocess.run(
        [sys.executable, "-m", "bipedjax", "train", "--algo", "nope"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2 and "argument --algo" in out.stderr
    with pytest.raises(SystemExit) as e:  # the parser knows the flag too (with other flags)
        importlib.import_module("bipedjax.cli.app").build_parser().parse_args(["--version"])
    assert e.value.code == 0


@pytest.mark.slow
@pytest.mark.parametrize("delay_s", [0.6, 1.0])  # Python is up by then; JAX imports for ~1-2 s
def test_ctrl_c_while_jax_is_imported_exits_130(delay_s, tmp_path):
    """SIGINT soon after the console script starts (while it imports JAX, on this machine
    about 1.5 s, or just after): status 130, one line, no traceback, no results."""
    import signal
    import time

    script = os.path.join(os.path.dirname(sys.executable), "bipedjax")
    cmd = [script] if os.path.exists(script) else [sys.executable, "-m", "bipedjax.cli"]
    out = tmp_path / "out"
    p = subprocess.Popen(
        cmd
        + ["train", "--algo", "ede", "--runs", "1", "--generations", "100000", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(delay_s)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "Traceback" not in err and "terminate called" not in err, err
    assert err.strip().splitlines()[-1].startswith("bipedjax"), err
    assert "interrupted" in err.strip().splitlines()[-1], err
    # during the import nothing is written; a Ctrl-C that lands later (a fast, warm start) may
    # leave a checkpoint to resume from, but never results, temporary files or the lock
    left = sorted(os.listdir(out)) if out.exists() else []
    assert set(left) <= {"checkpoint.npz"}, left


_SWALLOWED = """
import gc, os, signal, sys
from bipedjax.cli import progress
signal.signal(signal.SIGINT, progress.on_sigint)
if sys.argv[1] == "quiet":
    sys.unraisablehook = progress.quiet_interrupts(sys.unraisablehook)
def cb(phase, info):
    if phase == "start":
        gc.callbacks.remove(cb)
        os.kill(os.getpid(), signal.SIGINT)  # handled while this callback runs
        for _ in range(1000):
            pass
gc.callbacks.append(cb)
gc.collect()
print("survived", progress.INTERRUPTED.is_set())
try:
    progress.check_interrupt()
except KeyboardInterrupt:
    print("interrupted")
"""


@pytest.mark.slow
@pytest.mark.parametrize("hook", ["quiet", "default"])
def test_a_ctrl_c_swallowed_in_a_callback_still_interrupts(hook):
    """A KeyboardInterrupt raised inside a gc callback (as in JAX's) is swallowed by Python;
    the CLI's handler keeps it in a flag that the next check raises again, and its unraisable
    hook keeps the "Exception ignored ... Traceback" report off stderr."""
    out = subprocess.run(
        [sys.executable, "-c", _SWALLOWED, hook], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["survived", "True", "interrupted"], out.stdout
    assert ("Traceback" in out.stderr) == (hook == "default"), out.stderr


@pytest.mark.slow
def test_layout_runner_knows_no_cli():
    """The runner and the study import nothing of the command line; bipedjax.io is gone."""
    code = (
        "import sys, bipedjax.runner, bipedjax.study.reproduce; "
        "print(sorted(m for m in sys.modules if m.startswith('bipedjax.cli')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
    assert importlib.util.find_spec("bipedjax.io") is None
    assert callable(cli.main) and callable(importlib.import_module("bipedjax.cli.app").main)


def test_no_module_is_shadowed_by_its_packages_attribute():
    """``bipedjax.runner.train`` is one thing: no package exports a name equal to one of its
    submodules' that is not that submodule (the function ``train`` hid runner/train.py)."""
    import pkgutil
    import types

    import bipedjax

    packages = [bipedjax] + [
        importlib.import_module(m.name)
        for m in pkgutil.walk_packages(bipedjax.__path__, "bipedjax.")
        if m.ispkg
    ]
    shadowed = []
    for pkg in packages:
        for sub in pkgutil.iter_modules(pkg.__path__):
            if sub.name == "__main__":  # running it is its import
                continue
            importlib.import_module(f"{pkg.__name__}.{sub.name}")
            attr = getattr(pkg, sub.name)
            if not isinstance(attr, types.ModuleType):
                shadowed.append(f"{pkg.__name__}.{sub.name}")
    assert len(packages) >= 7 and shadowed == []


@pytest.fixture
def files_dir(tmp_path):
    """A file (for 'an --out under a file'), bad weight files and bad config files."""
    d = tmp_path
    (d / "a_file").write_text("x")
    np.save(d / "short.npy", np.zeros(75))
    nan = np.zeros(76)
    nan[7] = np.nan
    np.save(d / "nan.npy", nan)
    np.save(d / "complex.npy", np.zeros(76, np.complex64) + 1j)
    np.save(d / "bool.npy", np.ones(76, bool))
    files.atomic_write_json(d / "bools.json", [True] * 76)
    files.atomic_write_json(d / "strings.json", ["1.0"] * 76)
    w = [0.0] * 76
    files.atomic_write_json(
        d / "bad.json", {"runs": [{"best_fitness": 1.0, "best_weights": w[:10]}]}
    )
    files.atomic_write_json(d / "abc.json", {"runs": [{"best_fitness": "abc", "best_weights": w}]})
    files.atomic_write_json(d / "ints.json", {"runs": [1, 2]})
    files.atomic_write_json(
        d / "accel.json",
        {"runs": [{"best_fitness": 1.0, "best_weights": w}], "config": {"accel": "xy"}},
    )
    files.atomic_write_json(
        d / "cfgkey.json",
        {"runs": [{"best_fitness": 1.0, "best_weights": w}], "config": {"nope": 1}},
    )
    (d / "unknown.toml").write_text("lam = 0.8\nstride = 3\n")
    (d / "type.toml").write_text('d1 = "abc"\n')
    (d / "range.toml").write_text("lam = 2.0\n")
    (d / "int.json").write_text('{"n_samples": 202.5}')
    (d / "reach.toml").write_text("hi = [12.0, 2.5, 4.0, 9.0]\n")
    (d / "syntax.toml").write_text("lam = = 1\n")
    (d / "cfg.yaml").write_text("lam: 1\n")
    (d / "list.json").write_text("[1, 2]")
    (d / "ok.toml").write_text("lam = 0.8\n")
    return d


BAD = [
    (["train", "--algo", "cmaes", "--runs", "2", "--generations", "3"], "argument --algo"),
    (
        TRAIN[:-2] + ["--pop-size", "4"],
        "--pop-size 4: must be >= 6 (rand/2 needs 5 distinct members besides i)",
    ),
    (
        ["train", "--algo", "de", "--runs", "2", "--generations", "3", "--pop-size", "3"],
        "--pop-size 3: must be >= 4",
    ),
    (
        ["train", "--algo", "de+adam", "--runs", "2", "--generations", "3", "--pop-size", "3"],
        "--pop-size 3",
    ),
    (TRAIN[:6] + ["0"], "--generations 0: must be >= 1"),
    (TRAIN[:4] + ["0"] + TRAIN[5:], "--runs 0: must be >= 1"),
    (TRAIN[:4] + ["two"] + TRAIN[5:], "argument --runs: invalid int value"),
    (TRAIN + ["--seed", "-1"], "--seed -1"),
    (TRAIN + ["--chunk", "0"], "--chunk 0"),
    (TRAIN + ["--devices", "0"], "--devices 0"),
    (TRAIN + ["--devices", "100000"], "--devices 100000"),
    (TRAIN + ["--polish-steps", "5"], "--polish-steps 5: only for <algo>+adam"),
    (
        ["train", "--algo", "ede+adam", "--runs", "1", "--generations", "2", "--polish-steps", "0"],
        "--polish-steps 0",
    ),
    (DE + ["--threshold", "1e-3"], "--threshold 0.001: only for EDE, not de"),
    (TRAIN + ["--threshold", "-1"], "--threshold -1"),
    (TRAIN + ["--threshold", "nan"], "--threshold nan: must be a finite number"),
    (TRAIN + ["--accel", "xy"], "argument --accel"),
    (TRAIN + ["--n-samples", "4"], "--n-samples 4: allowed an integer >= 8"),
    (TRAIN + ["--polish-lr", "0"], "--polish-lr 0"),
    (TRAIN + ["--lam", "2"], "--lam 2.0: allowed [0, 1]"),
    # an unknown flag first, before the required ones it leaves out, with the nearest flag
    (["train", "--lamm", "2"], "unrecognized argument --lamm; did you mean --lam?"),
    (TRAIN + ["--lam=2", "--zzzzz"], "unrecognized argument --zzzzz; see bipedjax train --help"),
    (["design", "--budgt-s", "3"], "unrecognized argument --budgt-s; did you mean --budget-s?"),
    (TRAIN + ["--h-ref", "-1"], "--h-ref -1.0: allowed >= 0"),
    (DE + ["--F", "3"], "--F 3.0: must lie in [0, 2] for DE"),
    (DE + ["--cr", "1.5"], "--CR 1.5: must lie in [0, 1] for DE"),
    (TRAIN + ["--F", "0.5"], "--F 0.5: only for DE, not ede"),
    (DE + ["--f-range", "0.3", "1"], "--f-range 0.3 1: only for EDE, not de"),
    (TRAIN + ["--f-range", "0.9", "0.3"], "--f-range 0.9 0.3: f_lo must be <= f_hi"),
    (TRAIN + ["--cr-range", "0", "2"], "--cr-range 0 2: cr_hi must lie in [0, 1] for EDE"),
    (TRAIN + ["--f-range", "0.5"], "argument --f-range: expected 2 arguments"),
    (TRAIN + ["--config", "{d}/unknown.toml"], "--config {d}/unknown.toml: unknown field 'stride'"),
    (
        TRAIN + ["--config", "{d}/type.toml"],
        "--config {d}/type.toml: Config.d1='abc': allowed a finite real number",
    ),
    (TRAIN + ["--config", "{d}/range.toml"], "--config {d}/range.toml: Config.lam=2.0: allowed"),
    (TRAIN + ["--config", "{d}/int.json"], "Config.n_samples=202.5: allowed an integer"),
    (TRAIN + ["--config", "{d}/reach.toml"], "beyond the reach"),
    (TRAIN + ["--config", "{d}/syntax.toml"], "--config {d}/syntax.toml: not valid TOML"),
    (TRAIN + ["--config", "{d}/cfg.yaml"], "use a .toml or a .json file"),
    (TRAIN + ["--config", "{d}/list.json"], "must be a table of Config fields"),
    (TRAIN + ["--config", "{d}/missing.toml"], "--config {d}/missing.toml: cannot read"),
    (TRAIN + ["--config", "{d}/ok.toml", "--lam", "-1"], "--lam -1.0: allowed [0, 1]"),
    (TRAIN + ["--out", ""], "--out '': an empty folder name"),
    (["evaluate", "{d}/short.npy"], "WEIGHTS"),
    (["evaluate", "{d}/nan.npy"], "non-finite"),
    (["evaluate", "{d}/complex.npy"], "must be real numbers, got complex64"),
    (["evaluate", "{d}/bool.npy"], "must be real numbers, got bool"),
    (["evaluate", "{d}/bools.json"], "entry 0 is True, not a number"),
    (["evaluate", "{d}/strings.json"], "entry 0 is '1.0', not a number"),
    (["evaluate", "{d}/bad.json"], "need 76 numbers"),
    (["evaluate", "{d}/abc.json"], "runs[0].best_fitness is 'abc', not a number or null"),
    (["evaluate", "{d}/ints.json"], "runs[0] is 1, not an object"),
    (["evaluate", "{d}/accel.json"], "its field config.accel='xy': allowed 'fd' or 'ad'"),
    (["evaluate", "{d}/cfgkey.json"], "its field config: unknown field 'nope'"),
    (["evaluate", "{d}/missing.npy"], "WEIGHTS"),
    (["evaluate", "paper", "--out", "{d}/a_file"], "--out"),
    (["evaluate", "paper", "--out", ""], "--out '': an empty folder name"),
    (["evaluate", "paper", "--config", "{d}/range.toml"], "--config"),
    (["reproduce", "--pop-size", "5"], "--pop-size 5"),
    (["reproduce", "--runs", "0"], "--runs 0"),
    (["reproduce", "--generations", "0"], "--generations 0"),
    (["reproduce", "--F", "9"], "--F 9.0: must lie in [0, 2] for DE"),
    (["reproduce", "--config", "{d}/unknown.toml"], "unknown field 'stride'"),
    (["simulate", "paper", "--steps", "0"], "--steps 0"),
    (["simulate", "{d}/short.npy"], "WEIGHTS"),
]


@pytest.mark.parametrize("argv, needle", BAD, ids=[" ".join(a[:1] + [n]) for a, n in BAD])
def test_bad_arguments_exit_2_naming_the_argument(argv, needle, files_dir, capsys):
    argv = [a.format(d=files_dir) for a in argv]
    needle = needle.format(d=files_dir)
    if "--out" not in argv:
        argv += ["--out", str(files_dir / "out")]
    before = sorted(os.listdir(files_dir))
    assert run_cli(*argv) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1, cap.err
    assert lines[0].startswith(f"bipedjax {argv[0]}: error: "), lines[0]
    assert needle in lines[0], lines[0]
    assert "Traceback" not in cap.err
    if "accel.json" in argv[1:2]:
        assert "--accel" not in lines[0], "a results file's field reported as a flag"
    assert sorted(os.listdir(files_dir)) == before, "something was written"


def test_unwritable_out_is_refused_before_compute(files_dir, capsys):
    """--out below a regular file: cannot be made (works as root, unlike chmod)."""
    before = sorted(os.listdir(files_dir))
    assert run_cli(*TRAIN, "--out", files_dir / "a_file" / "sub") == 2
    err = capsys.readouterr().err
    assert "--out" in err and "not a folder" in err
    assert run_cli(*TRAIN, "--out", files_dir / "a_file") == 2
    assert sorted(os.listdir(files_dir)) == before


def test_evaluate_paper_weights_with_a_config_file(tmp_path, capsys):
    """--config sets accel = "ad" (a TOML file); a flag overrides a file value."""
    (tmp_path / "ad.toml").write_text('# the quasi-static mode\naccel = "ad"\nlam = 0.5\n')
    out = tmp_path / "ev"
    assert (
        run_cli(
            "evaluate",
            "paper",
            "--config",
            tmp_path / "ad.toml",
            "--lam",
            "0.9",
            "--no-figures",
            "--out",
            out,
        )
        == 0
    )
    text = capsys.readouterr().out
    data = files.read_json(out / "evaluate.json")
    assert data["E"] == pytest.approx(2318.45, abs=0.5), data  # MODEL.md §7b: about 2.3e3
    assert data["E1"] > 0 and data["E2"] > 0
    assert data["config"]["accel"] == "ad" and data["config"]["lam"] == 0.9
    assert data["weights"]["source"] == "paper"
    assert "E  = 2318" in text and "E1 = " in text and "E2 = " in text
    assert sorted(os.listdir(out)) == ["evaluate.json"], "lock or staging files left"


def test_evaluate_a_network_of_another_size(tmp_path, capsys):
    """D follows the config's hidden (9 q + 4): a q = 4 results file evaluates to its own E,
    and 76 weights under a q = 4 config are refused naming WEIGHTS and D = 40."""
    (tmp_path / "q4.toml").write_text("hidden = 4\nn_samples = 40\n")
    out = tmp_path / "t"
    assert (
        run_cli(
            "train",
            "--algo",
            "de",
            "--runs",
            "1",
            "--generations",
            "2",
            "--pop-size",
            "6",
            "--config",
            tmp_path / "q4.toml",
            "--out",
            out,
            "--quiet",
        )
        == 0
    )
    run = files.read_json(out / "results.json")["runs"][0]
    assert len(run["best_weights"]) == 40
    assert run_cli("evaluate", out / "results.json", "--no-figures", "--out", tmp_path / "e") == 0
    assert files.read_json(tmp_path / "e" / "evaluate.json")["E"] == run["best_fitness"]
    capsys.readouterr()
    assert (
        run_cli(
            "evaluate",
            "paper",
            "--config",
            tmp_path / "q4.toml",
            "--no-figures",
            "--out",
            tmp_path / "p",
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "WEIGHTS" in err and "need 40 numbers" in err and not (tmp_path / "p").exists()


def test_load_config_file_fields_and_precedence(tmp_path):
    base = bj.Config(accel="ad")
    (tmp_path / "c.toml").write_text("step = 10.5\nlo = [6, 0, 2, 0]\nn_samples = 101\n")
    c = config_file.load_config(tmp_path / "c.toml", base=base, lam=0.7)
    assert (c.step, c.lo, c.n_samples, c.accel, c.lam) == (
        10.5,
        (6.0, 0.0, 2.0, 0.0),
        101,
        "ad",
        0.7,
    )
    (tmp_path / "c.json").write_text(json.dumps({"h_ref": 1.5, "hidden": 6}))
    c = config_file.load_config(tmp_path / "c.json")
    assert (c.h_ref, c.hidden, c.dim) == (1.5, 6, 5 * 6 + 7 * 4)
    # a file bipedjax wrote: its config entry
    files.atomic_write_json(
        tmp_path / "results.json",
        {"format": "bipedjax.results/2", "config": bj.Config(lam=0.6).to_dict(), "runs": []},
    )
    assert config_file.load_config(tmp_path / "results.json") == bj.Config(lam=0.6)
    with pytest.raises(ValueError, match=r"c2.toml: Config.t_dsp=0.95: allowed"):
        (tmp_path / "c2.toml").write_text("t_dsp = 0.95\n")
        config_file.load_config(tmp_path / "c2.toml")


def test_runner_errors_map_to_flags():
    from bipedjax.errors import NO_VALUE, ParamError

    class Args:
        pop_size, f_range, out = 4, [0.9, 0.3], ""

    e = errors.from_value_error(ParamError("pop_size", 4, "must be >= 6 (x)"), Args())
    assert str(e) == "--pop-size 4: must be >= 6 (x)"
    e = errors.from_value_error(
        ParamError("f_lo", 0.9, "must be <= f_hi = 0.3 for EDE", shown="0.9"), Args()
    )
    assert str(e) == "--f-range 0.9 0.3: f_lo must be <= f_hi = 0.3 for EDE"
    assert str(errors.from_value_error(ParamError("out", "", "empty"), Args())) == "--out '': empty"
    # nothing parses messages: a plain ValueError, or a setting of another owner, names no flag
    assert errors.from_value_error(ValueError("pop_size=4: must be >= 6"), Args()) is None
    assert errors.from_value_error(ParamError("pop_size", 4, "x", owner="plant"), Args()) is None
    assert errors.from_value_error(ParamError("weights", 1, "bad"), Args()) is None
    assert (
        str(
            errors.from_value_error(
                ParamError("resume", NO_VALUE, "x.npz was made with a=1"), Args()
            )
        )
        == "--resume: x.npz was made with a=1"
    )
    # the layers below raise it, with the message the library user reads
    with pytest.raises(ParamError, match=r"^Config.lam=2.0: allowed \[0, 1\]$") as info:
        bj.Config(lam=2.0)
    assert (info.value.name, info.value.value, info.value.owner) == ("lam", 2.0, "Config")
    assert errors.PARAM_FLAGS["lam"] == "--lam" and errors.PARAM_FLAGS["cr_lo"] == "--cr-range"
    # it crosses processes whole (multi-process runs pickle errors)
    import pickle

    back = pickle.loads(pickle.dumps(files.OutDirError("/x", "in use")))
    assert type(back) is files.OutDirError and (back.name, str(back)) == ("out", "out=/x: in use")


def test_simulate_without_mujoco_says_how_to_install(tmp_path, capsys, monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "mujoco" else real(name, *a)
    )
    assert run_cli("simulate", "paper", "--out", tmp_path / "sim") == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "MuJoCo is not installed" in err and "pip install mujoco" in err
    assert "bipedjax[sim]" not in err, "bipedjax is not on PyPI: that install cannot work"
    assert os.path.basename(os.path.dirname(sys.executable)) in err  # this environment's pip
    assert not (tmp_path / "sim").exists()


def test_cache_dir_env_and_platform_default():
    home = os.path.expanduser("~")
    assert xla_setup.cache_dir({"BIPEDJAX_CACHE_DIR": "0"}) is None
    assert xla_setup.cache_dir({"BIPEDJAX_CACHE_DIR": "off"}) is None
    assert xla_setup.cache_dir({"BIPEDJAX_CACHE_DIR": "/x/y"}) == "/x/y"
    if sys.platform.startswith("linux"):
        assert xla_setup.cache_dir({"XDG_CACHE_HOME": "/c"}) == "/c/bipedjax/jax"
        assert xla_setup.cache_dir({}) == os.path.join(home, ".cache", "bipedjax", "jax")
    # the tests themselves run with a temporary cache, never the user's
    assert xla_setup.cache_dir() == os.environ["BIPEDJAX_CACHE_DIR"] != xla_setup.cache_dir({})


def test_configure_cache_sets_jax(tmp_path, monkeypatch):
    import jax

    keys = (
        "jax_compilation_cache_dir",
        "jax_persistent_cache_min_compile_time_secs",
        "jax_persistent_cache_min_entry_size_bytes",
    )
    old = {k: getattr(jax.config, k) for k in keys}
    try:
        assert xla_setup.configure_cache(str(tmp_path / "c")) == str(tmp_path / "c")
        assert jax.config.jax_compilation_cache_dir == str(tmp_path / "c")
        assert jax.config.jax_persistent_cache_min_compile_time_secs == 0
        assert jax.config.jax_persistent_cache_min_entry_size_bytes == 0
        (tmp_path / "file").write_text("x")
        assert xla_setup.configure_cache(str(tmp_path / "file" / "c")) is None  # cannot be made
        monkeypatch.setenv("BIPEDJAX_CACHE_DIR", "0")
        assert xla_setup.configure_cache() is None
    finally:
        for k, v in old.items():
            jax.config.update(k, v)


def test_configure_cpu_respects_user_flags(monkeypatch):
    monkeypatch.setattr(xla_setup, "_jaxlib_minor", lambda: (0, 10))
    monkeypatch.setenv("XLA_FLAGS", "--xla_dump_to=/tmp/x")
    monkeypatch.setenv("BIPEDJAX_CPU_DEVICES", "3")
    loops = f"--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold={2**40}"
    flags = xla_setup.configure_cpu()
    assert flags == (
        "--xla_dump_to=/tmp/x --xla_cpu_enable_concurrency_optimized_scheduler=false "
        f"{loops} --xla_force_host_platform_device_count=3"
    )
    assert xla_setup.configure_cpu() == flags  # already set: unchanged
    monkeypatch.setenv("XLA_FLAGS", "--xla_force_host_platform_device_count=5")
    monkeypatch.setenv("BIPEDJAX_CPU_DEVICES", "0")
    assert xla_setup.configure_cpu() == (
        "--xla_force_host_platform_device_count=5 "
        "--xla_cpu_enable_concurrency_optimized_scheduler=false "
        f"{loops}"
    )
    # the user's own backend options are kept, not replaced; each flag can be turned off
    monkeypatch.setenv("XLA_FLAGS", "--xla_backend_extra_options=foo=1")
    assert xla_setup.configure_cpu() == (
        "--xla_backend_extra_options=foo=1 --xla_cpu_enable_concurrency_optimized_scheduler=false"
    )
    monkeypatch.setenv("XLA_FLAGS", "")
    assert xla_setup.configure_cpu(scheduler=False) == loops
    monkeypatch.setenv("XLA_FLAGS", "")
    assert xla_setup.configure_cpu(fuse_loops=False) == (
        "--xla_cpu_enable_concurrency_optimized_scheduler=false"
    )
    # an untested jaxlib gets neither flag (an unknown XLA flag aborts at start-up)
    monkeypatch.setattr(xla_setup, "_jaxlib_minor", lambda: (9, 9))
    monkeypatch.setenv("XLA_FLAGS", "")
    assert xla_setup.configure_cpu(devices=1) == ""
