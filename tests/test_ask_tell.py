"""Tests of the ask/tell protocol, the driver's new settings, and the "Trust" fixes.

Small problems (D <= 12, NP <= 16) keep this fast; fitness functions add their D terms in a
fixed order (``lax.scan``) so that any difference a test sees comes from the optimizers.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from bipedjax import optimizers as opt
from bipedjax import runner
from bipedjax.optimizers import shade

NAMES = sorted(opt.ALGOS)
D, NP = 6, 12
LO, HI = np.full(D, -5.12, np.float32), np.full(D, 5.12, np.float32)

TRACES: list = []


def ras(x):
    """Rastrigin summed in a fixed order (batch-size invariant)."""
    TRACES.append(x.shape)
    t = x * x - 10.0 * jnp.cos(2 * jnp.pi * x)
    s, _ = jax.lax.scan(lambda c, v: (c + v, None), jnp.zeros(x.shape[:-1]), jnp.moveaxis(t, -1, 0))
    return 10.0 * x.shape[-1] + s


RAS = jax.jit(ras)


def numpy_ras(x):
    """A non-JAX objective with exactly the JAX function's values (NumPy in, NumPy out)."""
    assert isinstance(x, np.ndarray) and x.dtype == np.float32
    return np.asarray(RAS(x))


def arrays(res):
    return (res.x, res.fun, res.history, res.mean_history, res.nfev, res.nit, res.state)


def assert_trees_equal(a, b, what):
    la, lb = jax.tree.leaves(a), jax.tree.leaves(b)
    assert len(la) == len(lb), what
    for i, (x, y) in enumerate(zip(la, lb)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=f"{what}: leaf {i}")


def go(name="ede", fn=ras, generations=20, seeds=(1, 2), chunk=6, **kw):
    return runner.run(
        name, fn, LO, HI, pop_size=NP, generations=generations, seeds=list(seeds), chunk=chunk, **kw
    )


# --- ask/tell in Python with a NumPy objective == the compiled driver -------------------------


# SHADE's float32 reductions over NP (its memory update) and transcendentals (tan, erf_inv)
# can round differently in the standalone ask/tell programs than inside the fused generation
# loop at some small shapes (XLA CPU's vector/remainder code); at the paper's shapes
# (NP = 50, D = 76) they agree, so SHADE is compared there.
@pytest.mark.parametrize("name, d, n", [("de", D, NP), ("ede", D, NP), ("shade", 76, 50)])
def test_numpy_ask_tell_loop_equals_compiled_driver(name, d, n):
    lo, hi = np.full(d, -5.12, np.float32), np.full(d, 5.12, np.float32)
    kw = dict(algo=name, pop_size=n, generations=9, seed=4)
    compiled = opt.minimize(ras, lo, hi, chunk=4, **kw)
    loop = opt.minimize(numpy_ras, lo, hi, jax_fn=False, **kw)
    exact = lambda r: (r.x, r.fun, r.history, r.nfev, r.nit, r.state)  # noqa: E731
    assert_trees_equal(exact(loop), exact(compiled), f"{name}: NumPy loop vs driver")
    # the reported mean is a float32 reduction XLA may order differently in the two programs
    np.testing.assert_allclose(loop.mean_history, compiled.mean_history, rtol=1e-6)
    assert loop.success and loop.nit == 9 and loop.nfev == n * 10


def test_minimize_is_the_runners_run_of_its_seed():
    """minimize drives the driver's compiled programs itself (one run, one device, no files); the
    runner's run of seeds=[seed] gives the same numbers and the same progress, bit for bit."""
    pop = np.asarray(opt.uniform_population(jax.random.PRNGKey(9), LO, HI, NP))
    for kw in (
        dict(algo="ede", generations=23, chunk=5, tol=1e-3),
        dict(algo="shade", generations=11, chunk=4, init=pop, x0=np.zeros(D, np.float32)),
    ):
        seen = {"minimize": [], "run": []}
        on = lambda who: lambda p: seen[who].append(tuple(p)[:4])  # noqa: E731
        m = opt.minimize(ras, LO, HI, pop_size=NP, seed=6, callback=on("minimize"), **kw)
        algo = kw.pop("algo")
        r = runner.run(algo, ras, LO, HI, pop_size=NP, seeds=[6], callback=on("run"), **kw)
        assert_trees_equal(arrays(m), jax.tree.map(lambda a: a[0], arrays(r)), algo)
        assert (m.message, m.success) == (r.message, r.success) and len(seen["run"]) > 1
        assert_trees_equal(seen["minimize"], seen["run"], f"{algo}: progress")


def test_documented_ask_tell_loop():
    """The loop of docs/OPTIMIZERS.md, by hand, equals runner.run with the same seed."""
    algo = opt.get_algorithm("ede")
    params = algo.default_params()
    ask, tell, init = jax.jit(algo.ask), jax.jit(algo.tell), jax.jit(algo.init)
    draw = jax.jit(opt.uniform_population, static_argnums=3)  # jitted, as in the driver
    k_init, k_loop = jax.random.split(jax.random.PRNGKey(7))
    x = np.asarray(draw(k_init, LO, HI, NP))
    state = init(k_init, x, numpy_ras(x), LO, HI, params)
    for g in range(10):
        x, state = ask(jax.random.fold_in(k_loop, g), state, params)
        state = tell(x, numpy_ras(np.asarray(x)), state, params)
    ref = go("ede", generations=10, seeds=(7,))
    assert_trees_equal(state, jax.tree.map(lambda a: a[0], ref.state), "documented loop")


def test_non_jax_objective_runs_the_host_loop_unless_jax_fn_true(capsys):
    def np_sphere(x):
        return np.sum(np.asarray(x) ** 2, axis=-1)

    with pytest.raises(TypeError, match="jax_fn=False"):
        opt.minimize(np_sphere, LO, HI, algo="de", pop_size=NP, generations=3, jax_fn=True)
    res = opt.minimize(np_sphere, LO, HI, algo="de", pop_size=NP, generations=60, jax_fn=False)
    assert res.fun < 1.0 and res.nit == 60
    assert capsys.readouterr().err == ""
    detected = opt.minimize(np_sphere, LO, HI, algo="de", pop_size=NP, generations=60)
    assert "host ask/tell loop" in capsys.readouterr().err
    np.testing.assert_array_equal(detected.history, res.history)  # the same loop
    for jax_fn in (False, None):
        with pytest.raises(ValueError, match="polish"):
            opt.minimize(np_sphere, LO, HI, algo="de+adam", jax_fn=jax_fn)


# --- objectives as jit arguments -------------------------------------------------------------


def scaled_sphere(x, scale):
    TRACES.append(("scaled", x.shape))
    s, _ = jax.lax.scan(
        lambda c, v: (c + v, None), jnp.zeros(x.shape[:-1]), jnp.moveaxis(x * x, -1, 0)
    )
    return scale * s


def test_partial_objective_leaf_is_traced_data():
    """A Partial's array leaf changes value: same program (no re-trace), the right numbers."""
    fn2 = jax.tree_util.Partial(scaled_sphere, scale=jnp.float32(2.0))
    fn3 = jax.tree_util.Partial(scaled_sphere, scale=jnp.float32(3.0))
    a = go("de", fn2, generations=8, chunk=8)
    n = len(TRACES)
    b = go("de", fn3, generations=8, chunk=8)
    assert len(TRACES) == n, "a new leaf value re-traced the objective"
    pop = b.state.population
    direct = jax.jit(lambda f, x: f(x))(fn3, pop.reshape(-1, D)).reshape(pop.shape[:2])
    np.testing.assert_array_equal(b.state.fitness, direct)
    np.testing.assert_allclose(b.state.fitness, 1.5 * a.state.fitness, rtol=1e-6)
    np.testing.assert_array_equal(a.state.population, b.state.population)  # same ranks
    p = opt.polish.adam(fn2, a.x[0], LO, HI, steps=3)
    n = len(TRACES)
    opt.polish.adam(fn3, a.x[0], LO, HI, steps=3)
    assert len(TRACES) == n, "polish re-traced for a new leaf value"
    assert float(p.best_f) <= float(a.fun[0])


def test_leftover_chunk_does_not_recompile():
    """generations=25, chunk=10: the last 5 generations run in the 10-program, masked; the
    program that starts the runs is that chunk program (its first step), not one of its own."""
    fn = jax.tree_util.Partial(scaled_sphere, scale=jnp.float32(1.0))
    n = len(TRACES)
    res = go("ede", fn, generations=25, chunk=10, seeds=(5,))
    traces = [t for t in TRACES[n:]]
    assert len(traces) == 1, traces  # the one chunk program, which also starts the runs
    assert res.history.shape == (1, 26) and int(res.nit[0]) == 25
    whole = go("ede", fn, generations=25, chunk=25, seeds=(5,))
    assert_trees_equal(arrays(res), arrays(whole), "masked last chunk vs one chunk")


def test_runs_converged_at_their_start_run_no_generation():
    """A tolerance every run meets at its start: no generation runs (the chunk program that
    started them ran frozen), one history column, ``nit`` 0, one population's evaluations;
    a tolerance met later stops each run where it is met, the same with any chunk size."""
    fn = jax.tree_util.Partial(scaled_sphere, scale=jnp.float32(1.0))
    res = go("de", fn, generations=40, chunk=10, seeds=(1, 2), tol=1e9)
    assert res.history.shape == (2, 1) and res.mean_history.shape == (2, 1)
    assert np.all(res.nit == 0) and np.all(res.nfev == NP) and res.message.startswith("converged")
    later = go("de", fn, generations=200, chunk=7, seeds=(1, 2), tol=0.05)
    assert np.all((later.nit > 0) & (later.nit < 200)), later.nit
    whole = go("de", fn, generations=200, chunk=200, seeds=(1, 2), tol=0.05)
    np.testing.assert_array_equal(later.nit, whole.nit)
    np.testing.assert_array_equal(later.x, whole.x)


# --- sanitize and selection ------------------------------------------------------------------


def test_sanitize_maps_every_non_finite_to_inf():
    f = opt.sanitize(jnp.array([1.0, jnp.nan, -jnp.inf, jnp.inf, -2.0]))
    np.testing.assert_array_equal(f, [1.0, np.inf, np.inf, np.inf, -2.0])
    assert f.dtype == jnp.float32


@pytest.mark.parametrize("name", NAMES)
def test_minus_inf_never_wins_selection(name):
    def fn(x):  # -inf where x_0 > 2: a broken objective must not look like the optimum
        return jnp.where(x[:, 0] > 2.0, -jnp.inf, jnp.sum(x * x, -1))

    res = go(name, fn, generations=10, chunk=10)
    assert np.all(np.isfinite(res.fun)) and np.all(res.state.population[..., 0] <= 2.0)


# --- SHADE's memory (Trust issue 1) ----------------------------------------------------------


def test_shade_weights_all_zero_gains_are_equal():
    success = jnp.array([True, False, True, True])
    w = shade._weights(jnp.zeros(4), success)
    np.testing.assert_array_equal(w, np.array([1, 0, 1, 1], np.float32) / 3)
    w = shade._weights(jnp.array([2.0, 5.0, 0.0, 6.0]), success)
    np.testing.assert_allclose(w, [0.25, 0.0, 0.0, 0.75], rtol=1e-6)


def test_shade_memory_stays_finite_when_gains_flush_to_zero():
    """10-D sphere in [-20, 20]^10, 2000 generations: successes whose float32 gain is 0."""
    lo, hi = np.full(10, -20.0, np.float32), np.full(10, 20.0, np.float32)
    res = runner.run(
        "shade",
        lambda x: jnp.sum(x * x, -1),
        lo,
        hi,
        pop_size=50,
        generations=2000,
        seeds=[0],
        chunk=1000,
    )
    assert res.fun[0] == 0.0
    assert np.all(np.isfinite(res.state.m_f)) and np.all(np.isfinite(res.state.m_cr))
    assert np.all(res.state.m_f > 0)


# --- checkpoints (Trust issues 3 and 4) ------------------------------------------------------


class _Stop(Exception):
    pass


@pytest.mark.parametrize("name", NAMES)
def test_resume_with_more_generations_is_bit_identical(name, tmp_path):
    path = tmp_path / "ck.npz"
    straight = go(name, generations=20)
    go(name, generations=8, checkpoint=path)  # a finished run of 8
    more = go(name, generations=20, checkpoint=path, resume=True)
    assert_trees_equal(arrays(more), arrays(straight), f"{name}: finished 8 -> 20")

    def stop(p):
        if p.generation == 6:
            raise _Stop

    with pytest.raises(_Stop):  # a partial run of 6 of 14 generations, continued to 20
        go(name, generations=14, checkpoint=path, callback=stop)
    more = go(name, generations=20, checkpoint=path, resume=True)
    assert_trees_equal(arrays(more), arrays(straight), f"{name}: partial 6 -> 20")
    with pytest.raises(
        ValueError,
        match=r"checkpoint has done 20 generations, this run asks "
        r"for generations=10",
    ):
        go(name, generations=10, checkpoint=path, resume=True)


def test_resume_refusals_name_the_setting(tmp_path):
    path = tmp_path / "ck.npz"
    go("de", generations=6, checkpoint=path, fingerprint={"model": "ad", "code": "abc"})
    with pytest.raises(
        ValueError,
        match=r"^refusing to resume .*: checkpoint has algo='de', "
        r"this run has 'ede'$",
    ) as err:
        go(
            "ede",
            generations=6,
            checkpoint=path,
            resume=True,
            fingerprint={"model": "ad", "code": "abc"},
        )
    assert "resume=False" not in str(err.value)
    with pytest.raises(
        ValueError,
        match=r"checkpoint has fingerprint\['code'\]='abc', this "
        r"run has 'abd'$",
    ):
        go(
            "de",
            generations=6,
            checkpoint=path,
            resume=True,
            fingerprint={"model": "ad", "code": "abd"},
        )
    ok = go(
        "de",
        generations=6,
        checkpoint=path,
        resume=True,
        fingerprint={"code": "abc", "model": "ad"},
    )
    assert ok.nit.tolist() == [6, 6]
    with pytest.raises(
        ValueError,
        match=r"fingerprint=\{'code': 'abc', 'model': 'ad'\}, this run "
        r"has None",
    ):
        go("de", generations=6, checkpoint=path, resume=True)


@pytest.mark.parametrize(
    "damage, match",
    [
        (lambda pop, fit: pop.__setitem__((0, 3, 1), np.nan), "non-finite"),
        (lambda pop, fit: pop.__setitem__((1, 0, 0), 6.0), "outside the box"),
        (lambda pop, fit: fit.__setitem__((0, 2), -np.inf), "NaN or -inf"),
        (lambda pop, fit: fit.__setitem__((1, 5), np.nan), "NaN or -inf"),
    ],
)
def test_resume_refuses_corrupt_state(tmp_path, damage, match):
    path = tmp_path / "ck.npz"
    go("de", generations=6, checkpoint=path)
    with np.load(path) as z:
        data = dict(z)
    pop, fit = data["leaf_000"], data["leaf_001"]  # State.population, State.fitness
    damage(pop, fit)
    np.savez(path, **data)
    with pytest.raises(ValueError, match=match):
        go("de", generations=9, checkpoint=path, resume=True)


# --- SciPy's habits: x0, init, tol, callback, bounds, result names ---------------------------


def test_x0_replaces_member_zero_and_init_array():
    x0 = np.zeros(D, np.float32)  # the optimum
    res = opt.minimize(ras, LO, HI, algo="ede", pop_size=NP, generations=1, x0=x0)
    assert res.history[0] == 0.0 and res.fun == 0.0
    pop = np.asarray(opt.uniform_population(jax.random.PRNGKey(9), LO, HI, NP))
    res = runner.run("de", ras, LO, HI, pop_size=NP, generations=1, seeds=[0, 1], init=pop)
    np.testing.assert_array_equal(res.history[:, 0], np.min(np.asarray(RAS(pop))))
    per_run = np.stack([pop, pop[::-1]])
    both = runner.run("de", ras, LO, HI, pop_size=NP, generations=3, seeds=[0, 0], init=per_run)
    one = runner.run("de", ras, LO, HI, pop_size=NP, generations=3, seeds=[0], init=pop[::-1])
    assert_trees_equal(
        jax.tree.map(lambda a: a[1], arrays(both)),
        jax.tree.map(lambda a: a[0], arrays(one)),
        "per-run init",
    )
    rand = opt.minimize(ras, LO, HI, algo="de", pop_size=NP, generations=3, init="random")
    dflt = opt.minimize(ras, LO, HI, algo="de", pop_size=NP, generations=3)
    assert_trees_equal(arrays(rand), arrays(dflt), "init='random' is the default")


def test_lhs_init_has_one_member_per_stratum():
    pop = np.asarray(opt.lhs_population(jax.random.PRNGKey(0), LO, HI, NP))
    strata = np.floor((pop - LO) / (HI - LO) * NP).astype(int)
    for j in range(D):
        assert sorted(strata[:, j]) == list(range(NP))
    res = opt.minimize(ras, LO, HI, algo="de", pop_size=NP, generations=5, init="lhs")
    assert res.nit == 5


def test_tol_stops_early_independent_of_chunk():
    kw = dict(algo="de", pop_size=NP, generations=400, tol=1e-3, atol=1e-6)
    a = opt.minimize(lambda x: jnp.sum(x * x, -1), LO, HI, chunk=7, **kw)
    b = opt.minimize(lambda x: jnp.sum(x * x, -1), LO, HI, chunk=400, **kw)
    assert a.success and a.message.startswith("converged") and a.nit < 400
    assert_trees_equal(a.x, b.x, "tol result vs chunk")
    assert a.nit == b.nit and a.nfev == NP * (a.nit + 1)
    f = a.state.fitness
    assert np.std(f) <= 1e-6 + 1e-3 * abs(np.mean(f)) * 1.0001
    c = opt.minimize(lambda x: np.sum(x * x, -1), LO, HI, chunk=5, jax_fn=False, **kw)
    assert c.nit == a.nit and c.fun == a.fun


def test_callback_returning_true_stops():
    seen = []
    res = go(
        "ede",
        generations=30,
        chunk=4,
        callback=lambda p: seen.append(p.generation) or p.generation >= 8,
    )
    assert seen == [4, 8] and not res.success and "callback" in res.message
    assert res.history.shape == (2, 9) and res.nit.tolist() == [8, 8]
    m = opt.minimize(
        numpy_ras,
        LO,
        HI,
        algo="de",
        pop_size=NP,
        generations=30,
        chunk=5,
        jax_fn=False,
        callback=lambda p: p.generation >= 10,
    )
    assert m.nit == 10 and not m.success


def test_bounds_forms_and_result_names():
    kw = dict(algo="de", pop_size=NP, generations=4)
    a = opt.minimize(ras, LO, HI, **kw)
    b = opt.minimize(ras, bounds=[(-5.12, 5.12)] * D, **kw)
    c = opt.minimize(ras, -5.12, 5.12, dim=D, **kw)
    for other in (b, c):
        assert_trees_equal(arrays(a), arrays(other), "bounds forms")
    assert a.best_x is a.x and a.best_f is a.fun and a.evaluations is a.nfev
    assert a.x.shape == (D,) and a.fun.shape == () and a.nfev == NP * 5 and a.nit == 4
    d = opt.minimize(ras, LO, HI, maxiter=4, **{k: v for k, v in kw.items() if k != "generations"})
    assert_trees_equal(arrays(a), arrays(d), "maxiter alias")


# --- devices ---------------------------------------------------------------------------------

_DEVICES = textwrap.dedent("""
    import json
    from bipedjax.xla_setup import configure_cpu
    configure_cpu(devices=2)
    import jax, jax.numpy as jnp, numpy as np
    from bipedjax import optimizers as opt, runner
    assert jax.local_device_count() == 2

    def ras(x):
        t = x * x - 10.0 * jnp.cos(2 * jnp.pi * x)
        s, _ = jax.lax.scan(lambda c, v: (c + v, None), jnp.zeros(x.shape[:-1]),
                            jnp.moveaxis(t, -1, 0))
        return 10.0 * x.shape[-1] + s

    lo, hi = np.full(6, -5.12, np.float32), np.full(6, 5.12, np.float32)
    pop = np.asarray(opt.uniform_population(jax.random.PRNGKey(9), lo, hi, 12))
    out = {}
    cases = {
        "de": {},
        "ede": {"init": "lhs", "x0": np.zeros(6)},
        "shade": {"init": pop, "tol": 0.05},
    }
    for name, extra in cases.items():  # R = 3 runs: padded to 4 on 2 devices
        kw = dict(pop_size=12, generations=11, seeds=[3, 4, 5], chunk=4, **extra)
        two = runner.run(name, ras, lo, hi, devices=2, **kw)
        one = runner.run(name, ras, lo, hi, devices=1, **kw)
        same = all(np.array_equal(a, b) for a, b in zip(jax.tree.leaves(two),
                                                         jax.tree.leaves(one)))
        out[f"{name}{sorted(extra)}"] = same
    print(json.dumps(out))
""")


@pytest.mark.slow
def test_two_devices_equal_one_device():
    proc = subprocess.run(
        [sys.executable, "-c", _DEVICES], capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert all(out.values()), out
