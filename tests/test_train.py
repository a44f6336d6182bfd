"""Tests of the runner (bipedjax.runner.training), the command line's training paths and the
faults the issue "Trust and fixed cost" lists (``bipedjax reproduce``: test_reproduce.py; the
runner's small pieces: test_runner_files.py).

Budgets are tiny (NP = 8, G = 6, chunk = 2, R = 3, the real biped fitness in "fd" mode) and
every in-process test uses the same shapes, so the compiled programs are shared. The checks
that need their own processes start together at the beginning (fixture ``background``), so
that they compile while this process works:

* ``kill``: ``bipedjax train`` killed by SIGKILL once a checkpoint exists, while the next
  checkpoint is being written; then resumed here with ``--resume``;
* ``devices``: the driver on 2 forced host devices vs 1 (``configure_cpu(devices=2)``
  before jax starts), on a test function and on the biped objective in "ad" mode;
* ``sigint``: the console script interrupted (SIGINT, as Ctrl-C) while it compiles its first
  programs, with the compilation cache off so that it really compiles.

The compilation cache of every command here is a temporary folder (``BIPEDJAX_CACHE_DIR``).
"""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
import textwrap

# conftest.py points BIPEDJAX_CACHE_DIR at a temporary folder

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import bipedjax as bj  # noqa: E402
from bipedjax import optimizers as opt  # noqa: E402
from bipedjax.runner import files as bio  # noqa: E402


from _runner_cli import (  # noqa: E402
    CHUNK,
    G,
    NP,
    R,
    SEED,
    SIZE,
    copy_of,
    numbers,
    one_error_line,
    run_cli,
    snapshot,
)
from bipedjax.runner import training as tr

TIMEOUT = 300  # s, for the background subprocesses

_CHILD = textwrap.dedent("""
    import os, sys, time
    real_replace = os.replace
    saves = [0]

    def replace(src, dst):  # the 2nd checkpoint write stalls between its temp file and rename
        if str(dst).endswith("checkpoint.npz"):
            saves[0] += 1
            if saves[0] == 2:
                time.sleep(600)
        return real_replace(src, dst)

    os.replace = replace
    from bipedjax.cli import main
    sys.exit(main(sys.argv[1:]))
""")

_WATCHER = textwrap.dedent("""
    import glob, json, os, signal, subprocess, sys, time
    import numpy as np
    out, child = sys.argv[1], sys.argv[2]
    ck = os.path.join(out, "checkpoint.npz")
    with open(os.path.join(out, "..", "child.err"), "w") as err:
        p = subprocess.Popen([sys.executable, "-c", child] + sys.argv[3:], stdout=err, stderr=err)
        seen_first, deadline = None, time.monotonic() + float(os.environ["WATCH_TIMEOUT"])
        while p.poll() is None and time.monotonic() < deadline:
            if os.path.exists(ck) and seen_first is None:
                seen_first = json.loads(str(np.load(ck)["__meta__"]))["done"]
            if seen_first is not None and glob.glob(ck + ".*.tmp"):
                time.sleep(0.2)  # well inside the stalled write
                break
            time.sleep(0.005)
        p.send_signal(signal.SIGKILL)
        rc = p.wait()
    meta = json.loads(str(np.load(ck)["__meta__"])) if os.path.exists(ck) else None
    print(json.dumps({"rc": rc, "first_done": seen_first, "done": meta and meta["done"],
                      "tmp": sorted(os.path.basename(t) for t in glob.glob(ck + ".*.tmp")),
                      "files": sorted(os.listdir(out))}))
""")

_DEVICES = textwrap.dedent("""
    import json, os, sys
    from bipedjax.xla_setup import configure_cpu
    configure_cpu(devices=2)  # the command line's XLA flags, on 2 host devices
    import jax, jax.numpy as jnp, numpy as np
    import bipedjax as bj
    from bipedjax import runner
    from bipedjax.runner import loop
    assert jax.local_device_count() == 2, jax.devices()
    spread = []  # devices holding each chunk's output states
    real = loop.chunks

    def spied(program, *a, **k):  # each chunk's call, recording where its output states live
        def call(*args):
            out = program(*args)
            spread.append(len(out[0].population.sharding.device_set))
            return out

        return real(call, *a, **k)

    loop.chunks = spied

    def fn(x):  # Rastrigin summed in a fixed order: batch-size invariant arithmetic
        t = x * x - 10.0 * jnp.cos(2 * jnp.pi * x)
        s, _ = jax.lax.scan(lambda c, v: (c + v, None), jnp.zeros(x.shape[:-1]),
                            jnp.moveaxis(t, -1, 0))
        return s

    lo, hi = np.full(12, -5.12, np.float32), np.full(12, 5.12, np.float32)
    kw = dict(pop_size=8, generations=4, seeds=[3, 4, 5], chunk=2)  # R = 3: padded to 4
    two = runner.run("ede", fn, lo, hi, devices=2, **kw)
    one = runner.run("ede", fn, lo, hi, devices=1, **kw)
    same = all(np.array_equal(a, b) for a, b in zip(jax.tree.leaves(two), jax.tree.leaves(one)))

    class Stop(Exception):
        pass

    def stop(p):
        if p.generation == 2:
            raise Stop

    ck = sys.argv[1]
    try:  # a checkpoint of a 2-device run resumes on 1 device
        runner.run("ede", fn, lo, hi, devices=2, checkpoint=ck, callback=stop, **kw)
    except Stop:
        pass
    resumed = runner.run("ede", fn, lo, hi, devices=1, checkpoint=ck, resume=True, **kw)
    same_resumed = all(np.array_equal(a, b)
                       for a, b in zip(jax.tree.leaves(resumed), jax.tree.leaves(one)))
    # the biped objective ("ad": the mode whose bits the XLA flags can move): the config
    # travels as data, so 2 devices, 1 device and the public fitness agree bit for bit
    cfg = bj.Config(accel="ad")
    lo, hi = np.full(76, -20, np.float32), np.full(76, 20, np.float32)
    kw = dict(pop_size=8, generations=3, seeds=[3, 4, 5], chunk=3)
    b_two = runner.run("ede", bj.fitness_fn(cfg), lo, hi, devices=2, **kw)
    b_one = runner.run("ede", bj.fitness_fn(cfg), lo, hi, devices=1, **kw)
    same_biped = all(np.array_equal(a, b)
                     for a, b in zip(jax.tree.leaves(b_two), jax.tree.leaves(b_one)))
    public = np.asarray(bj.fitness(b_one.state.population, cfg))
    same_public = np.array_equal(public, b_one.state.fitness)
    print(json.dumps({"same": same, "same_resumed": same_resumed, "spread": spread,
                      "shape": list(two.history.shape), "same_biped": same_biped,
                      "same_public": bool(same_public), "flags": os.environ["XLA_FLAGS"]}))
""")


_SIGINT = textwrap.dedent("""
    import json, os, signal, subprocess, sys, time
    out, cmd = sys.argv[1], sys.argv[2:]
    env = dict(os.environ, BIPEDJAX_CACHE_DIR="0")  # really compile
    p = subprocess.Popen(cmd + ["--out", out], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, env=env)
    first = p.stderr.readline()  # "EDE: compiling ...", printed just before the compile
    time.sleep(1.5)
    p.send_signal(signal.SIGINT)
    stdout, err = p.communicate()
    print(json.dumps({"rc": p.returncode, "err": first + err, "stdout": stdout,
                      "files": sorted(os.listdir(out))}))
""")


def _console() -> list[str]:
    script = os.path.join(os.path.dirname(sys.executable), "bipedjax")
    return [script] if os.path.exists(script) else [sys.executable, "-m", "bipedjax.cli"]


def _py_env(**extra):
    env = dict(os.environ)
    env.pop("XLA_FLAGS", None)
    env.update(extra)
    return env


@pytest.fixture(scope="module")
def background(tmp_path_factory):
    """Start the subprocess checks (module docstring); yields {name: (Popen, folder)}."""
    base = tmp_path_factory.mktemp("background")
    procs = {}
    kill_out = base / "kill" / "out"
    kill_out.mkdir(parents=True)
    procs["kill"] = (
        subprocess.Popen(
            [
                sys.executable,
                "-c",
                _WATCHER,
                str(kill_out),
                _CHILD,
                "train",
                "--algo",
                "ede",
                *SIZE,
                "--out",
                str(kill_out),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=_py_env(WATCH_TIMEOUT=str(TIMEOUT - 30)),
        ),
        kill_out,
    )
    dev_out = base / "devices"
    dev_out.mkdir()
    procs["devices"] = (
        subprocess.Popen(
            [sys.executable, "-c", _DEVICES, str(dev_out / "ck.npz")],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=_py_env(JAX_PLATFORMS="cpu"),
        ),
        dev_out,
    )
    sig_out = base / "sigint"
    sig_out.mkdir()
    procs["sigint"] = (
        subprocess.Popen(
            [
                sys.executable,
                "-c",
                _SIGINT,
                str(sig_out),
                *_console(),
                "train",
                "--algo",
                "ede",
                "--runs",
                str(R),
                "--generations",
                "100000",
                "--pop-size",
                str(NP),
                "--chunk",
                "50",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=_py_env(),
        ),
        sig_out,
    )
    yield procs
    for p, _ in procs.values():
        if p.poll() is None:
            p.kill()
            p.wait()


def _finish(proc) -> str:
    try:
        out, err = proc.communicate(timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f"subprocess timed out; stderr:\n{err[-3000:]}")
    assert proc.returncode == 0, f"rc {proc.returncode}; stderr:\n{err[-3000:]}"
    return out


@pytest.fixture(scope="module")
def ede3(background, tmp_path_factory):
    """``bipedjax train --algo ede`` R = 3, uninterrupted (starts ``background`` first)."""
    out = tmp_path_factory.mktemp("ede3")
    assert run_cli("train", "--algo", "ede", *SIZE, "--out", out) == 0
    return out, bio.read_json(out / "results.json")


#: What `bipedjax train` leaves in its folder (walk cards of every run's best gait included).
TRAIN_FILES = ["checkpoint.npz", "results.json", "walk.json", "walk.md"]


# --------------------------------------------------------------------------- results.json
def test_results_schema_and_public_fitness(ede3):
    out, res = ede3
    assert sorted(os.listdir(out)) == TRAIN_FILES, "lock or temp left"
    cards = json.loads((out / "walk.json").read_text())
    assert [cards[f"run {i + 1}"]["E"] for i in range(len(res["runs"]))] == [
        r["best_fitness"] for r in res["runs"]
    ], "a walk card per run, of its best gait"
    for key in ("algo", "config", "optimizer", "fingerprint", "runs", "summary", "machine"):
        assert key in res, key
    assert res["algo"] == "ede"
    assert bj.Config.from_dict(res["config"]) == bj.Config()
    o = res["optimizer"]
    assert (o["pop_size"], o["generations"], o["seeds"]) == (NP, G, [SEED, SEED + 1, SEED + 2])
    assert o["params"]["threshold"] == pytest.approx(1e-4) and o["polish"] is None
    fp = res["fingerprint"]
    assert fp["config"] == res["config"] and fp["seeds"] == o["seeds"] and fp["dim"] == 76
    assert fp["code"].startswith("sha256:") and fp["bipedjax"] == bj.__version__
    assert {"jax", "device", "cpus"} <= set(res["machine"])
    assert len(res["runs"]) == R
    for r, run in enumerate(res["runs"]):
        assert run["seed"] == SEED + r
        w = np.asarray(run["best_weights"], np.float64)
        assert w.shape == (76,) and np.array_equal(w, w.astype(np.float32))
        w32 = w.astype(np.float32)
        assert run["best_fitness"] == float(bj.fitness(w32)), "best_fitness != public fitness"
        e, e1, e2 = np.asarray(bj.objective_terms(w32, bj.Config()))
        assert (run["E1"], run["E2"]) == (float(e1), float(e2))
        h = np.asarray([bio.as_float(v) for v in run["history"]])
        assert h.shape == (G + 1,), "history must hold G + 1 entries"
        assert np.all(np.diff(h) <= 0), "history is not non-increasing"
        # the optimizer saw the same number the public function gives (batch invariance)
        assert h[-1] == run["best_fitness"]
        assert run["evaluations"] == NP * (G + 1)
        assert "polish" not in run
    s = res["summary"]
    e = [run["best_fitness"] for run in res["runs"]]
    assert (s["best"], s["worst"]) == (min(e), max(e))
    assert s["mean"] == pytest.approx(np.mean(e)) and s["variance"] == pytest.approx(
        np.var(e, ddof=1)
    )
    assert s["wall_s_per_run"] > 0
    # runs numbered 1..R as people (and design) number them; best_index into runs
    assert e[s["best_index"]] == min(e) and s["best_run"] == s["best_index"] + 1
    text = (out / "results.json").read_text()
    assert "Infinity" not in text and "NaN" not in text


def test_same_command_twice_is_identical(ede3, tmp_path):
    out, res = ede3
    assert run_cli("train", "--algo", "ede", *SIZE, "--out", tmp_path) == 0
    again = bio.read_json(tmp_path / "results.json")
    assert numbers(again) == numbers(res)
    for key in ("algo", "config", "optimizer", "fingerprint"):
        assert again[key] == res[key]


def test_batch_run_r_equals_single_run_with_seed_s_plus_r(ede3, tmp_path):
    """Run r of a batch of 3 == ``--runs 1 --seed s+r``, bit for bit (fd, real fitness)."""
    _, res = ede3
    single = ["--generations", G, "--pop-size", NP, "--chunk", CHUNK, "--quiet"]
    for r in range(R):
        d = tmp_path / str(r)
        assert (
            run_cli("train", "--algo", "ede", "--runs", 1, "--seed", SEED + r, *single, "--out", d)
            == 0
        )
        (one,) = numbers(bio.read_json(d / "results.json"))
        assert one == numbers(res)[r], f"run {r} of the batch differs from its single run"


def test_evaluate_results_file_and_npy_give_the_best_run(ede3, tmp_path, capsys):
    out, res = ede3
    best = min(res["runs"], key=lambda run: run["best_fitness"])
    np.save(tmp_path / "w.npy", np.asarray(best["best_weights"], np.float32))
    for src in (out / "results.json", tmp_path / "w.npy"):
        ev = tmp_path / ("ev_" + src.suffix[1:])
        assert run_cli("evaluate", src, "--no-figures", "--out", ev) == 0
        data = bio.read_json(ev / "evaluate.json")
        assert data["E"] == best["best_fitness"] and data["E1"] == best["E1"]
        text = capsys.readouterr().out
        assert f"{best['best_fitness']:.6g}" in text
        if src.suffix == ".json":  # runs are numbered 1..R for people, as in Table 3
            assert f"(run {res['summary']['best_run']}, seed {best['seed']})" in text


# --------------------------------------------------------------------------- resume checks
MISMATCH = [
    (["--accel", "ad"], "config.accel='fd', this run has config.accel='ad'"),
    (["--n-samples", "100"], "config.n_samples=202, this run has config.n_samples=100"),
    (["--lam", "0.8"], "config.lam=0.9, this run has config.lam=0.8"),
    (["--threshold", "1e-3"], "params.threshold="),
    (["--f-range", "0.4", "1"], "params.f_lo=0.3"),
    (["--seed", str(SEED + 1)], "seeds=[5, 6, 7], this run has seeds=[6, 7, 8]"),
    (["--pop-size", "10"], "pop_size=8, this run has pop_size=10"),
    (["--config", "{d}/step.toml"], "config.step=9.9, this run has config.step=10.0"),
]


@pytest.mark.parametrize("extra, needle", MISMATCH, ids=[m[0][0] for m in MISMATCH])
@pytest.mark.parametrize("what", ["checkpoint", "results"])
def test_resume_with_any_other_setting_is_refused(ede3, tmp_path, capsys, extra, needle, what):
    """``--resume`` after a change of any setting: status 2, one line naming the first
    differing setting and both values, and nothing on disk changes (checkpoint alone, or
    results.json alone)."""
    out, _ = ede3
    name = "checkpoint.npz" if what == "checkpoint" else "results.json"
    d = copy_of(out, tmp_path / "copy", [name])
    (tmp_path / "step.toml").write_text("step = 10.0\n")
    before = snapshot(d)
    argv = [
        "train",
        "--algo",
        "ede",
        "--runs",
        R,
        "--generations",
        G,
        "--chunk",
        CHUNK,
        "--quiet",
        "--out",
        d,
        "--resume",
        *[a.format(d=tmp_path) for a in extra],
    ]
    for flag, value in (("--pop-size", NP), ("--seed", SEED)):
        if flag not in extra:
            argv += [flag, value]
    assert run_cli(*argv) == 2
    line = one_error_line(capsys, "train")
    assert line.startswith(f"bipedjax train: error: --resume: {d / name} was made with "), line
    assert needle in line, line
    assert snapshot(d) == before, "the refused resume changed the folder"


def test_resume_after_a_code_change_is_refused(ede3, tmp_path, capsys, monkeypatch):
    out, _ = ede3
    d = copy_of(out, tmp_path / "copy", ["checkpoint.npz", "results.json"])
    before = snapshot(d)
    real = tr.versions
    monkeypatch.setattr(tr, "versions", lambda: dict(real(), code="sha256:0123456789abcdef"))
    assert run_cli("train", "--algo", "ede", *SIZE, "--out", d, "--resume") == 2
    line = one_error_line(capsys, "train")
    assert "was made with code='sha256:" in line and "'sha256:0123456789abcdef'" in line
    assert snapshot(d) == before


def test_resume_of_an_old_or_broken_checkpoint_is_refused(ede3, tmp_path, capsys):
    out, _ = ede3
    d = tmp_path / "old"
    d.mkdir()
    meta = opt.checkpoint.load_meta(out / "checkpoint.npz")
    with np.load(out / "checkpoint.npz") as z:
        leaves = [z[k] for k in sorted(k for k in z.files if k.startswith("leaf_"))]
    meta.pop("fingerprint")
    opt.checkpoint.save(d / "checkpoint.npz", leaves, meta)
    assert run_cli("train", "--algo", "ede", *SIZE, "--out", d, "--resume") == 2
    assert "was made with fingerprint=" in one_error_line(capsys, "train")
    (d / "checkpoint.npz").write_bytes(b"not a zip file")
    before = snapshot(d)
    assert run_cli("train", "--algo", "ede", *SIZE, "--out", d, "--resume") == 2
    assert "cannot read the checkpoint" in one_error_line(capsys, "train")
    assert snapshot(d) == before


def test_resume_with_fewer_generations_is_refused(ede3, tmp_path, capsys):
    out, _ = ede3
    d = copy_of(out, tmp_path / "copy", ["checkpoint.npz"])
    argv = [a if a != str(G) else "4" for a in SIZE]
    assert run_cli("train", "--algo", "ede", *argv, "--out", d, "--resume") == 2
    assert f"holds {G} generations, this run asks for generations=4" in one_error_line(
        capsys, "train"
    )


def test_resume_to_more_generations_equals_the_longer_run(ede3, tmp_path):
    """G = 4, finished; then ``--resume --generations 6``: bit-identical to G = 6 at once."""
    out, res = ede3
    short = [a if a != str(G) else "4" for a in SIZE]
    assert run_cli("train", "--algo", "ede", *short, "--out", tmp_path) == 0
    assert len(bio.read_json(tmp_path / "results.json")["runs"][0]["history"]) == 5
    assert run_cli("train", "--algo", "ede", *SIZE, "--out", tmp_path, "--resume") == 0
    longer = bio.read_json(tmp_path / "results.json")
    assert longer["timing"]["resumed"] is True
    assert numbers(longer) == numbers(res), "extended run differs from the uninterrupted one"
    assert longer["fingerprint"] == res["fingerprint"]


# --------------------------------------------------------------------------- kill / resume
@pytest.mark.slow
def test_killed_run_resumes_to_the_uninterrupted_result(background, ede3):
    proc, out = background["kill"]
    info = json.loads(_finish(proc))
    assert info["rc"] == -9, info
    assert info["first_done"] == CHUNK, "the first checkpoint is after the first chunk"
    assert info["done"] == CHUNK and info["tmp"], f"not killed during the 2nd write: {info}"
    assert "results.json" not in info["files"]
    assert bio.LOCK_NAME in info["files"], "the killed writer's lock should be left behind"
    assert run_cli("train", "--algo", "ede", *SIZE, "--out", out, "--resume") == 0
    resumed = bio.read_json(out / "results.json")
    assert resumed["timing"]["resumed"] is True
    assert numbers(resumed) == numbers(ede3[1]), "resumed run differs from the uninterrupted one"
    assert sorted(os.listdir(out)) == TRAIN_FILES, "leftovers not removed"
    # resuming a finished run redoes only the deterministic tail
    assert run_cli("train", "--algo", "ede", *SIZE, "--out", out, "--resume") == 0
    assert numbers(bio.read_json(out / "results.json")) == numbers(ede3[1])
    # the child used the (temporary) persistent compilation cache
    assert os.listdir(os.environ["BIPEDJAX_CACHE_DIR"]), "nothing was cached"


@pytest.mark.slow
def test_ctrl_c_during_the_first_compile_exits_130(background):
    """SIGINT while the console script compiles (a background compile thread runs): status
    130 and one line, not SIGABRT/SIGSEGV; the lock is released."""
    proc, _ = background["sigint"]
    text = _finish(proc)
    info = json.loads(text.strip().splitlines()[-1] if text.strip() else "{}")
    assert info, f"no report from the watcher: {text!r}"
    err = info["err"]
    assert info["rc"] == 130, info
    assert "compiling" in err.splitlines()[0], err
    assert err.strip().splitlines()[-1] == (
        "bipedjax train: interrupted; rerun with --resume to continue"
    ), err
    assert "Traceback" not in err and "terminate called" not in err
    assert bio.LOCK_NAME not in info["files"] and not [
        f for f in info["files"] if f.endswith(".tmp")
    ]


# --------------------------------------------------------------------------- faults
def test_full_disk_while_checkpointing_exits_1_with_the_fix(ede3, tmp_path, capsys, monkeypatch):
    """ENOSPC in the middle of a checkpoint write: status 1, one line with the errno's text
    and what to do; no temporary file, no lock, no results; then the run works."""
    real = np.savez

    def full(fh, *a, **k):
        fh.write(b"PK\x03\x04 partial")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(np, "savez", full)
    assert run_cli("train", "--algo", "ede", *SIZE, "--out", tmp_path) == 1
    line = one_error_line(capsys, "train")
    assert "No space left on device" in line and "free some space" in line, line
    assert "--resume" in line
    assert os.listdir(tmp_path) == [], os.listdir(tmp_path)
    monkeypatch.setattr(np, "savez", real)
    # nothing was written, so there is nothing to resume (status 2, docs/CLI.md): a fresh run
    assert run_cli("train", "--algo", "ede", *SIZE, "--out", tmp_path, "--resume") == 2
    assert "holds nothing to resume" in one_error_line(capsys, "train")
    assert run_cli("train", "--algo", "ede", *SIZE, "--out", tmp_path) == 0
    assert numbers(bio.read_json(tmp_path / "results.json")) == numbers(ede3[1])


_HOLDER = textwrap.dedent("""
    import os, sys
    from bipedjax.runner import files
    held = files.locked(sys.argv[1])  # keep a reference: a collected generator would release it
    held.__enter__()
    print("locked", flush=True)
    sys.stdin.read()  # hold the lock until stdin closes,
    os._exit(0)  # then die without releasing it (as a killed process would)
""")


@pytest.mark.slow
def test_one_writer_per_folder_and_stale_locks(ede3, tmp_path, capsys):
    """A live writer's folder: status 2, one line naming its PID; once it is dead, its lock
    is taken over (with a message) and the leftovers of dead writers are removed."""
    out = tmp_path / "out"
    holder = subprocess.Popen(
        [sys.executable, "-c", _HOLDER, str(out)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        before = snapshot(out)
        assert run_cli("train", "--algo", "ede", *SIZE, "--out", out) == 2
        line = one_error_line(capsys, "train")
        assert f"--out {out}: in use by process {holder.pid} on host " in line, line
        assert run_cli("evaluate", "paper", "--no-figures", "--out", out) == 2
        assert f"in use by process {holder.pid}" in one_error_line(capsys, "evaluate")
        assert snapshot(out) == before
    finally:
        holder.stdin.close()
        holder.wait(60)
    assert bio.LOCK_NAME in os.listdir(out), "the dead holder's lock should still be there"
    (out / ".staging-abc123").mkdir()
    (out / ".staging-abc123" / "table3.md").write_text("half")
    (out / ".results.json.k2j3.tmp").write_text("half")
    (out / "checkpoint.npz.x9y8.tmp").write_text("half")
    argv = [a for a in SIZE if a != "--quiet"]
    assert run_cli("train", "--algo", "ede", *argv, "--out", out) == 0
    err = capsys.readouterr().err
    assert f"took over the lock of process {holder.pid}" in err, err
    assert "removed 3 leftover(s)" in err, err
    assert sorted(os.listdir(out)) == TRAIN_FILES
    assert numbers(bio.read_json(out / "results.json")) == numbers(ede3[1])


# --------------------------------------------------------------------------- +adam
def test_adam_polish_is_never_worse_and_recorded(tmp_path):
    """de+adam vs plain DE (same seeds): the DE stage is the same run, bit for bit, and the
    polish never makes the reported E worse."""
    assert run_cli("train", "--algo", "de", *SIZE, "--out", tmp_path / "de") == 0
    assert run_cli("train", "--algo", "de+adam", *SIZE, "--polish-steps", 5, "--out", tmp_path) == 0
    polished = bio.read_json(tmp_path / "results.json")
    plain = bio.read_json(tmp_path / "de" / "results.json")
    assert polished["algo"] == "de+adam" and polished["optimizer"]["polish"]["steps"] == 5
    assert polished["fingerprint"]["polish"]["steps"] == 5
    for a, b in zip(polished["runs"], plain["runs"]):
        assert a["seed"] == b["seed"] and a["history"] == b["history"], "same DE run expected"
        p = a["polish"]
        assert p["start_fitness"] == b["best_fitness"]
        assert a["best_fitness"] <= b["best_fitness"], "polish made the result worse"
        assert p["steps"] == 5 and p["evaluations"] == 6 and len(p["history"]) == 5
        assert p["accepted"] == (a["best_fitness"] < b["best_fitness"])
        if not p["accepted"]:
            assert a["best_weights"] == b["best_weights"]
        w = np.asarray(a["best_weights"], np.float32)
        assert a["best_fitness"] == float(bj.fitness(w))


def test_optimizer_flags_reach_the_optimizer(tmp_path):
    """--F/--CR set DE's parameters (recorded, and in the fingerprint)."""
    assert (
        run_cli(
            "train",
            "--algo",
            "de",
            "--runs",
            1,
            "--generations",
            2,
            "--pop-size",
            NP,
            "--chunk",
            CHUNK,
            "--quiet",
            "--F",
            "0.5",
            "--cr",
            "0.7",
            "--out",
            tmp_path,
        )
        == 0
    )
    res = bio.read_json(tmp_path / "results.json")
    assert res["optimizer"]["params"] == pytest.approx({"f": 0.5, "cr": 0.7})
    assert res["fingerprint"]["params"] == res["optimizer"]["params"]


# --------------------------------------------------------------------------- devices
@pytest.mark.slow
def test_two_devices_bit_identical_to_one(background):
    proc, _ = background["devices"]
    info = json.loads(_finish(proc).strip().splitlines()[-1])
    assert set(info["spread"]) == {1, 2}, "the devices=2 runs were not spread over 2 devices"
    assert info["same"], "devices=2 differs from devices=1"
    assert info["same_resumed"], "a 2-device checkpoint resumed on 1 device differs"
    assert info["shape"] == [3, 5]
    from bipedjax import xla_setup

    if xla_setup._jaxlib_minor() in xla_setup._TESTED_JAXLIB:
        assert "small_while_loop" in info["flags"], info["flags"]
    assert info["same_biped"], "biped fitness: devices=2 differs from devices=1"
    assert info["same_public"], "the optimizer's fitness differs from bipedjax.fitness"


def test_make_mesh_rejects_bad_device_counts():
    assert opt.make_mesh(1) is None
    for bad in (0, 10_000):
        with pytest.raises(ValueError, match="devices"):
            opt.make_mesh(bad)
