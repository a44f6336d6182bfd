"""Tests of bipedjax.optimizers: DE, EDE (paper §3, Tables 1-2; MODEL.md §8), SHADE, L-SHADE,
polish.

In evosax's style: every algorithm in a Python ask/tell loop and inside ``lax.scan`` gives
identical results; selection never worsens a member; seeds, batches of runs, chunk sizes and
checkpoint/resume reproduce bit for bit (devices in ``test_ask_tell.py``).

Most tests share one problem at the paper's shapes (NP = 50, D = 76): Rastrigin with a NaN
region, so that compiled programs are reused across tests. XLA's float32 reductions can depend
on the batch shape (``jnp.sum`` over 76 terms differs in the last bit between a (10, 50, 76)
and a (1, 50, 76) batch), so this fn adds its D terms in a fixed order (``lax.scan``): any
difference the batch/chunk/resume tests see comes from the optimizers. The convergence tests
use D = 30.
"""

from __future__ import annotations

import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from bipedjax import optimizers as opt
from bipedjax import runner
from bipedjax.optimizers import checkpoint as ckpt
from bipedjax.optimizers.sampling import draw_distinct

D, NP, G, CHUNK = 76, 50, 21, 7
LO, HI = np.full(D, -5.12, np.float32), np.full(D, 5.12, np.float32)
NAMES = sorted(opt.ALGOS)


def rastrigin(x):
    return 10.0 * x.shape[-1] + jnp.sum(x * x - 10.0 * jnp.cos(2 * jnp.pi * x), axis=-1)


TRACES = []  # one entry per trace of nan_rastrigin, i.e. per compilation that includes it


def nan_rastrigin(x):
    """Rastrigin summed in a fixed order, NaN where x_0 > 3 (20 % of the box): NaN -> +inf."""
    TRACES.append(x.shape)
    terms = x * x - 10.0 * jnp.cos(2 * jnp.pi * x)
    total, _ = jax.lax.scan(
        lambda c, t: (c + t, None), jnp.zeros(x.shape[:-1]), jnp.moveaxis(terms, -1, 0)
    )
    return jnp.where(x[..., 0] > 3.0, jnp.nan, 10.0 * x.shape[-1] + total)


def sphere(x):
    return jnp.sum(x * x, axis=-1)


def rosenbrock(x):
    return jnp.sum(100.0 * (x[..., 1:] - x[..., :-1] ** 2) ** 2 + (1.0 - x[..., :-1]) ** 2, -1)


_JIT = {}


def jitted(algo):
    """Jitted ``(ask, tell)`` of an algorithm, made once."""
    if algo.name not in _JIT:
        _JIT[algo.name] = (jax.jit(algo.ask), jax.jit(algo.tell))
    return _JIT[algo.name]


_FN = jax.jit(nan_rastrigin)


def generation(algo, key, state, params, fn=_FN):
    """One generation by hand: jitted ask, fn, jitted tell."""
    ask, tell = jitted(algo)
    x, state = ask(key, state, params)
    return tell(x, fn(x), state, params)


def assert_trees_equal(a, b, what):
    la, lb = jax.tree.leaves(a), jax.tree.leaves(b)
    assert len(la) == len(lb), what
    for i, (x, y) in enumerate(zip(la, lb)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=f"{what}: leaf {i}")


def per_run(res, r):
    """Run r's arrays of a batched Result (drops the scalar success/message)."""
    arrays = (res.x, res.fun, res.history, res.mean_history, res.nfev, res.nit, res.state)
    return jax.tree.map(lambda a: a[r], arrays)


def run_batch(name, seeds=(3, 4, 5), chunk=CHUNK, **kw):
    return runner.run(
        name,
        nan_rastrigin,
        LO,
        HI,
        pop_size=NP,
        generations=G,
        seeds=list(seeds),
        chunk=chunk,
        **kw,
    )


def single_run(algo, seed, n_gen=G, params=None):
    params = algo.default_params() if params is None else params
    s, k = opt.init_run(algo, nan_rastrigin, LO, HI, NP, jax.random.PRNGKey(seed), params)
    return opt.run_chunk(algo, nan_rastrigin, LO, HI, NP, s, k, params, n_gen)


# --- loop vs scan, selection, reproducibility ------------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_python_ask_tell_loop_equals_scan(name):
    algo = opt.ALGOS[name]
    p = algo.default_params()
    s0, key = opt.init_run(algo, nan_rastrigin, LO, HI, NP, jax.random.PRNGKey(3), p)
    s = s0
    for _ in range(G):
        s = generation(algo, jax.random.fold_in(key, s.generation), s, p)
    s_scan, _, hist = opt.run_chunk(algo, nan_rastrigin, LO, HI, NP, s0, key, p, G)
    assert_trees_equal(s, s_scan, f"{name} loop vs scan")
    assert int(s_scan.generation) == G and s_scan.generation.dtype == jnp.int32
    assert int(s_scan.evaluations) == NP * (G + 1)
    assert hist.best_f.shape == (G,) and hist.mean_f.shape == (G,)


@pytest.mark.parametrize("name", NAMES)
def test_selection_never_worsens_and_stays_in_box(name):
    algo = opt.ALGOS[name]
    p = algo.default_params()
    ask, tell = jitted(algo)
    s, key = opt.init_run(algo, nan_rastrigin, LO, HI, NP, jax.random.PRNGKey(11), p)
    assert not np.any(np.isnan(s.fitness))
    for _ in range(G):
        x, asked = ask(jax.random.fold_in(key, s.generation), s, p)
        assert np.all(x >= LO) and np.all(x <= HI), "a trial left the box"
        assert_trees_equal(asked.population, s.population, "ask changed the population")
        new = tell(x, _FN(x), asked, p)
        assert np.all(new.fitness <= s.fitness), "a member got worse"
        assert new.best_f <= s.best_f, "best_f increased"
        assert not np.any(np.isnan(new.fitness)), "NaN fitness kept"
        assert new.best_f == np.min(new.fitness)
        np.testing.assert_array_equal(new.best_x, new.population[np.argmin(new.fitness)])
        assert np.all(new.population >= LO) and np.all(new.population <= HI), "left the box"
        s = new


@pytest.mark.parametrize("name", NAMES)
def test_same_seed_identical_different_seed_differs(name):
    a, b = run_batch(name), run_batch(name)
    assert_trees_equal(a, b, f"{name} same seeds")
    c = run_batch(name, seeds=(6, 7, 8))
    assert not np.array_equal(a.state.population, c.state.population)
    assert not np.array_equal(a.history, c.history)
    assert np.all(np.diff(a.history, axis=1) <= 0), "history best is not monotone"


# --- batching, chunking, checkpoints ---------------------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_batch_of_runs_equals_single_runs(name):
    """R = 3 runs as one vmapped program == each run alone (unbatched, and R = 1 driver)."""
    algo = opt.ALGOS[name]
    batch = run_batch(name, seeds=(3, 4, 5))
    assert batch.history.shape == batch.mean_history.shape == (3, G + 1)
    p = algo.default_params()
    for r in range(3):
        s, _, hist = single_run(algo, 3 + r)
        assert_trees_equal(jax.tree.map(lambda a: a[r], batch.state), s, f"{name} run {r}")
        s0, _ = opt.init_run(algo, nan_rastrigin, LO, HI, NP, jax.random.PRNGKey(3 + r), p)
        assert batch.history[r, 0] == s0.best_f, "history[0] is not the initial best"
        np.testing.assert_array_equal(batch.history[r, 1:], hist.best_f)
        np.testing.assert_array_equal(batch.mean_history[r, 1:], hist.mean_f)


@pytest.mark.parametrize("name", NAMES)
def test_chunk_size_does_not_change_results(name):
    """chunk = 7 (three scans, R = 3) vs chunk = 50 (one scan of 21, R = 1 driver)."""
    batch, one = run_batch(name, chunk=7), run_batch(name, seeds=(4,), chunk=50)
    assert_trees_equal(per_run(batch, 1), per_run(one, 0), f"{name} chunks")


class _Crash(Exception):
    pass


@pytest.mark.parametrize("name", NAMES)
def test_checkpoint_resume_is_bit_identical(name, tmp_path):
    path = tmp_path / "run.npz"
    seen = []

    def crash_after_two_chunks(info):
        seen.append(info)
        if info.generation == 2 * CHUNK:
            raise _Crash

    with pytest.raises(_Crash):
        run_batch(name, checkpoint=path, callback=crash_after_two_chunks)
    assert [i.generation for i in seen] == [CHUNK, 2 * CHUNK]
    assert seen[-1].best_f.shape == (3,) and seen[-1].evals_per_s > 0
    assert ckpt.load_meta(path)["done"] == 2 * CHUNK
    resumed = run_batch(name, checkpoint=path, resume=True)
    straight = run_batch(name)
    assert_trees_equal(resumed, straight, f"{name} resume")
    assert sorted(os.listdir(tmp_path)) == ["run.npz"], "temporary files left behind"
    again = run_batch(name, checkpoint=path, resume=True)  # finished: nothing left to run
    assert_trees_equal(again, straight, f"{name} resume of a finished run")
    with pytest.raises(
        ValueError,
        match=r"refusing to resume .*checkpoint has seeds=\[3, 4, 5\], "
        r"this run has \[3, 4, 6\]",
    ):
        run_batch(name, seeds=(3, 4, 6), checkpoint=path, resume=True)
    first = opt.ALGOS[name].param_ranges[0][0]
    with pytest.raises(ValueError, match="params"):
        run_batch(name, checkpoint=path, resume=True, params={first: 0.55})


# --- the distinct-index sampler --------------------------------------------------------------


def test_draw_distinct_excludes_and_is_distinct():
    n, m = 9, 9
    best = 4
    rows = np.arange(m)
    exclude = jnp.stack([jnp.arange(m), jnp.full(m, best)], axis=1)  # row 4: i == best
    u = jax.random.uniform(jax.random.PRNGKey(0), (400, m, 4))
    draws = np.asarray(jax.jit(jax.vmap(lambda u: draw_distinct(u, n, exclude)))(u))  # (400,m,4)
    assert draws.dtype == np.int32
    for t in range(4):
        assert np.all(draws[..., t] != rows[None, :]), "drew i"
        assert np.all(draws[..., t] != best), "drew best"
        for u in range(t):
            assert np.all(draws[..., t] != draws[..., u]), "repeated index"
    assert np.all((draws >= 0) & (draws < n))


def test_draw_distinct_is_uniform():
    """Each position, and each ordered pair, uniform over the allowed values (chi-square)."""
    n = 7
    exclude = jnp.stack([jnp.arange(n), jnp.full(n, 2)], axis=1)
    u = jax.random.uniform(jax.random.PRNGKey(1), (3000, n, 3))
    draws = np.asarray(jax.jit(jax.vmap(lambda u: draw_distinct(u, jnp.int32(n), exclude)))(u))
    for i in range(n):
        allowed = sorted(set(range(n)) - {i, 2})
        for t in range(3):
            counts = np.array([np.sum(draws[:, i, t] == v) for v in allowed])
            assert stats.chisquare(counts).pvalue > 1e-4, (i, t, counts)
        pairs = [(a, b) for a in allowed for b in allowed if a != b]
        counts = np.array([np.sum((draws[:, i, 0] == a) & (draws[:, i, 1] == b)) for a, b in pairs])
        assert stats.chisquare(counts).pvalue > 1e-4, (i, counts)


# --- EDE's global/local switch ---------------------------------------------------------------


def test_ede_delta_switch():
    """threshold inf -> always local (best/x); zero -> always global (rand/x).

    (With NaN regions some members are +inf, so delta is +inf: only threshold = inf is local.)
    """
    local = run_batch("ede", params={"threshold": np.inf})
    glob = run_batch("ede", params={"threshold": 0.0})
    np.testing.assert_array_equal(local.state.global_steps, 0)
    np.testing.assert_array_equal(glob.state.global_steps, G)
    assert np.all(glob.state.delta > 0)
    # Behaviour: with F = 0 and CR = 1 a trial is its base vector, so one local step copies
    # the best member everywhere, and one global step only reshuffles members (rand/1 base).
    algo = opt.ALGOS["ede"]
    s, key = opt.init_run(
        algo, nan_rastrigin, LO, HI, NP, jax.random.PRNGKey(5), algo.default_params()
    )
    for thr, is_local in ((np.inf, True), (0.0, False)):
        p = opt.ede.Params(*(jnp.float32(v) for v in (0.0, 0.0, 1.0, 1.0, 0.3, thr)))
        new = generation(algo, key, s, p)
        if is_local:
            np.testing.assert_array_equal(new.population, np.broadcast_to(s.best_x, (NP, D)))
        else:
            old = {tuple(r) for r in np.asarray(s.population)}
            assert {tuple(r) for r in np.asarray(new.population)} <= old
            assert len({tuple(r) for r in np.asarray(new.population)}) > 1


def test_ede_delta_definition():
    f = jnp.array([2.0, 4.0, 6.0])
    np.testing.assert_allclose(opt.ede.tolerance_index(f), abs(4.0 / 2.0 - 1.0))


# --- L-SHADE's population size reduction -----------------------------------------------------

LS = opt.ALGOS["lshade"]
LS_D, LS_NP, LS_BUDGET = 3, 16, 400  # the schedule spans 400 evaluations: NP 16 -> 4
LS_LO, LS_HI = np.full(LS_D, -5.0, np.float32), np.full(LS_D, 5.0, np.float32)
LS_P = LS.default_params()._replace(max_evals_per_dim=jnp.float32(LS_BUDGET / LS_D))


def ls_sphere(x):
    """Shifted L1 "sphere", its D terms added in a fixed order (as nan_rastrigin: batch-invariant).

    No products: XLA may contract a product and a sum into one fused multiply-add, and on an
    AVX-512 host the squared sphere jitted alone and evaluated op by op differed in the last bit,
    so the loop and the scan would compare the objective's rounding besides the optimizer's.
    """
    t = jnp.abs(x - 0.5)
    return t[..., 0] + t[..., 1] + t[..., 2]


LS_FN = jax.jit(ls_sphere)


def lshade_loop(seed, n_gen):
    """States of an L-SHADE run by hand (jitted ask, fn, jitted tell), the initial one first."""
    s, key = opt.init_run(LS, ls_sphere, LS_LO, LS_HI, LS_NP, jax.random.PRNGKey(seed), LS_P)
    states = [s]
    for _ in range(n_gen):
        states.append(generation(LS, jax.random.fold_in(key, s.generation), s, LS_P, LS_FN))
        s = states[-1]
    return states, key


def numpy_schedule(n_init, n_min, max_nfe, n_gen):
    """Eq. 10 by hand (float64): active sizes after 0..n_gen generations, and evaluations."""
    sizes, evals = [n_init], [n_init]
    for _ in range(n_gen):
        evals.append(evals[-1] + sizes[-1])
        target = int(np.round(n_init + (n_min - n_init) * min(evals[-1] / max_nfe, 1.0)))
        sizes.append(min(max(target, n_min), sizes[-1]))
    return sizes, evals


def test_lshade_active_size_follows_the_linear_schedule():
    n_gen = 60
    states, _ = lshade_loop(0, n_gen)
    sizes, evals = numpy_schedule(LS_NP, 4, LS_BUDGET, n_gen)
    assert sizes[-1] == 4 and sizes[5] < LS_NP, "the test's budget does not exercise LPSR"
    assert [int(s.n_active) for s in states] == sizes
    assert [int(s.evaluations) for s in states] == evals, "inactive members were counted"
    assert opt.lshade.generations_for(LS_BUDGET, LS_NP) == next(
        g for g, e in enumerate(evals) if e >= LS_BUDGET
    )
    for old, new in zip(states, states[1:]):
        n = int(new.n_active)
        assert np.all(np.isinf(new.fitness[n:])) and np.all(np.isfinite(new.fitness[:n]))
        # each member only improves, then the worst are removed: the k-th best never worsens
        assert np.all(np.sort(new.fitness)[:n] <= np.sort(old.fitness)[:n]), "a member got worse"
        assert new.best_f == np.min(new.fitness) <= old.best_f
        assert int(new.archive_size) <= round(2.6 * n)
        assert np.all(new.population >= LS_LO) and np.all(new.population <= LS_HI)


def test_lshade_never_draws_inactive_members_or_archive_rows():
    """Garbage in the inactive rows and in the archive beyond its size changes no trial of an
    active member; the inactive rows' trials are their members (nothing new to evaluate)."""
    states, key = lshade_loop(1, 25)
    s = states[-1]
    n, a = int(s.n_active), int(s.archive_size)
    assert 4 < n < LS_NP and 0 < a < s.archive.shape[0]
    ask = jitted(LS)[0]
    k = jax.random.fold_in(key, s.generation)
    x, _ = ask(k, s, LS_P)
    junk = s._replace(population=s.population.at[n:].set(4.9), archive=s.archive.at[a:].set(-4.9))
    x_junk, _ = ask(k, junk, LS_P)
    np.testing.assert_array_equal(x[:n], x_junk[:n])
    np.testing.assert_array_equal(x[n:], s.population[n:])


def test_lshade_reduction_loop_equals_scan_and_reproduces():
    """Each generation of the compiled scan is the hand loop's (jitted ask, fn, tell): the
    bookkeeping exactly, the floats to float32 rounding (at NP = 16, D = 3, XLA's fusion
    emitters on an AVX-512 host round a coordinate of the trials 1 ulp apart in the two
    programs: docs/OPTIMIZERS.md); over 30 generations in chunks of 7, on 1 or 2 runs, the
    driver is the scan bit for bit, and seeds reproduce."""
    n_gen = 30
    states, key = lshade_loop(2, n_gen)
    exact = ("generation", "evaluations", "n_active", "k", "archive_size")
    for g in range(n_gen):
        step, _, _ = opt.run_chunk(LS, ls_sphere, LS_LO, LS_HI, LS_NP, states[g], key, LS_P, 1)
        for name in step._fields:
            want, got = np.asarray(getattr(states[g + 1], name)), np.asarray(getattr(step, name))
            if name in exact:
                np.testing.assert_array_equal(got, want, err_msg=f"generation {g + 1}: {name}")
            else:
                np.testing.assert_allclose(
                    got, want, rtol=2e-6, atol=1e-6, err_msg=f"generation {g + 1}: {name}"
                )
    s_scan, _, hist = opt.run_chunk(LS, ls_sphere, LS_LO, LS_HI, LS_NP, states[0], key, LS_P, n_gen)
    np.testing.assert_array_equal(s_scan.n_active, states[-1].n_active)
    np.testing.assert_allclose(hist.best_f, [s.best_f for s in states[1:]], rtol=1e-4, atol=1e-6)
    kw = dict(pop_size=LS_NP, generations=n_gen, params=LS_P, chunk=7)
    one = runner.run("lshade", ls_sphere, LS_LO, LS_HI, seeds=[2], **kw)  # 5 chunks, R = 1
    assert_trees_equal(jax.tree.map(lambda v: v[0], one.state), s_scan, "lshade driver vs scan")
    # (bit-identity across batch sizes is the parametrised test's, at NP = 50, D = 76: at other
    # shapes XLA's float32 reductions may round differently for R = 1 and R = 2, in SHADE too)
    a = runner.run("lshade", ls_sphere, LS_LO, LS_HI, seeds=[2, 5], **kw)
    b = runner.run("lshade", ls_sphere, LS_LO, LS_HI, seeds=[2, 5], **kw)
    assert_trees_equal(a, b, "lshade same seeds")
    assert not np.array_equal(a.state.population[0], a.state.population[1])


def test_lshade_converges_on_sphere_d5():
    """L-SHADE 2014 reports error 0 (< 1e-8) on CEC 2014 F1-F3 at 10^4 D evaluations; on the
    shifted sphere, D = 5, NP_init = 18 D, 5 10^4 evaluations, we ask < 1e-8."""
    d, budget = 5, 50_000
    shift = np.linspace(-2.0, 3.0, d).astype(np.float32)
    gens = opt.lshade.generations_for(budget, 18 * d)
    res = opt.minimize(
        lambda x: jnp.sum((x - shift) ** 2, -1),
        -5.0,
        5.0,
        dim=d,
        algo="lshade",
        pop_size=18 * d,
        generations=gens,
        seed=0,
    )
    assert budget <= res.nfev < budget + 18 * d and int(res.state.n_active) == 4
    assert res.fun < 1e-8, res.fun


# --- convergence at D = 30 -------------------------------------------------------------------

D30 = 30


@pytest.mark.parametrize(
    "algo, fn, bound, generations, params, threshold",
    [
        # JADE (Zhang & Sanderson 2009) compares with DE/rand/1/bin (F=0.5, CR=0.9) on the
        # D=30 sphere and reports errors of order 1e-13 after 1500 generations of NP=100
        # (150k evals; number quoted from memory); we give 50k evals (NP=50, 1000 gen;
        # ~1e-11 observed) and ask < 1e-6.
        ("de", sphere, 100.0, 1000, {"f": 0.5, "cr": 0.9}, 1e-6),
        # SHADE (Tanabe & Fukunaga 2013) reports error 0 (< 1e-8) on CEC2013 F1 (sphere, D=30)
        # at 300k evals; we give 25k evals (~1e-17 observed) and ask < 1e-8.
        ("shade", sphere, 100.0, 500, {}, 1e-8),
        # SHADE 2013 reports error 0 on CEC2013 F11 (shifted Rastrigin, D=30) at 300k evals;
        # we give 50k (~1e-4 observed) and ask < 1.
        ("shade", rastrigin, 5.12, 1000, {}, 1.0),
        # Rosenbrock, D=30: JADE/SHADE-type methods reach errors of order 1 or below only at
        # ~300k evals; at 50k we observe 5-10 and ask < 30 (start ~1e7).
        ("shade", rosenbrock, 30.0, 1000, {}, 30.0),
        # EDE has no published benchmark numbers; an independent NumPy re-implementation of
        # MODEL.md §8 gives ~2e-4 on the sphere at 50k evals (this code: ~1e-4); ask < 1e-2.
        ("ede", sphere, 100.0, 1000, {}, 1e-2),
    ],
)
def test_converges_on_standard_functions(algo, fn, bound, generations, params, threshold):
    lo, hi = np.full(D30, -bound, np.float32), np.full(D30, bound, np.float32)
    res = opt.minimize(
        fn, lo, hi, algo=algo, pop_size=50, generations=generations, seed=0, **params
    )
    assert res.best_x.shape == (D30,) and res.history.shape == (generations + 1,)
    assert res.evaluations == 50 * (generations + 1)
    assert res.best_f < threshold, f"{algo} on {fn.__name__}: {res.best_f}"
    np.testing.assert_allclose(
        fn(jnp.asarray(res.best_x)[None])[0], res.best_f, rtol=1e-5, atol=1e-30
    )


# --- polish ----------------------------------------------------------------------------------

SHIFT = np.linspace(-1.0, 1.5, 5).astype(np.float32)
LO5, HI5 = np.full(5, -4.0, np.float32), np.full(5, 4.0, np.float32)


def shifted_sphere(x):
    return jnp.sum((x - SHIFT) ** 2, axis=-1)


def test_polish_reduces_smooth_function():
    x0 = jnp.zeros(5)
    f0 = float(shifted_sphere(x0[None])[0])
    res = opt.polish.adam(shifted_sphere, x0, LO5, HI5, steps=100, learning_rate=0.1)
    assert float(res.best_f) < 1e-3 * f0
    assert np.all(np.diff(res.history) <= 0)
    assert int(res.rejected) == 0


def test_polish_guard_keeps_finite_and_never_worse():
    def fn(x):  # the optimum (SHIFT) lies in the NaN region x_4 > 0.5
        return jnp.where(x[..., 4] > 0.5, jnp.nan, shifted_sphere(x))

    x0 = jnp.zeros(5)
    f0 = float(fn(x0[None])[0])
    res = opt.polish.adam(fn, x0, LO5, HI5, steps=100, learning_rate=0.2)
    assert int(res.rejected) > 0
    assert np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.best_x))
    assert float(res.best_f) <= f0 and np.isfinite(float(res.best_f))
    assert float(fn(res.best_x[None])[0]) == float(res.best_f)
    # from the optimum itself nothing better exists: best stays exactly x0
    at_opt = opt.polish.adam(shifted_sphere, SHIFT, LO5, HI5, steps=100, learning_rate=0.5)
    np.testing.assert_array_equal(at_opt.best_x, SHIFT)
    assert float(at_opt.best_f) == 0.0


def test_minimize_with_adam_polish():
    res = opt.minimize(
        shifted_sphere, LO5, HI5, algo="de+adam", pop_size=8, generations=5, seed=1, polish_lr=0.05
    )
    assert res.polish_history.shape == (100,)
    assert res.best_f <= res.history[-1]
    assert res.best_f < 1e-3 < res.history[-1]


# --- argument checks and compilation ---------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"algo": "cmaes"}, "algo"),
        ({"algo": "ede", "pop_size": 5}, "pop_size.*>= 6"),
        ({"algo": "de", "pop_size": 3}, "pop_size.*>= 4"),
        ({"generations": 0}, "generations.*>= 1"),
        ({"F": 0.5}, "F=0.5: not a parameter of"),
        ({"algo": "de", "cr": 1.5}, r"cr=1.5: must lie in \[0, 1\] for DE"),
        ({"f_lo": 0.9, "f_hi": 0.5}, "f_lo=0.9: must be <= f_hi = 0.5"),
        ({"polish_steps": -1}, "polish_steps"),
        ({"lower": HI5, "upper": LO5}, "lower must be < upper"),
        ({"lower": LO5[:3]}, "shape"),
        ({"seed": -1}, "seed"),
        ({"tol": -1.0}, r"tol=-1.0: must be a finite number >= 0"),
        ({"atol": np.nan}, r"atol=nan: must be a finite number >= 0"),
        ({"init": "sobol"}, "init must be one of"),
        ({"init": np.zeros((9, 5))}, r"init must be .* shape \(10, 5\)"),
        ({"init": np.full((10, 5), 9.0)}, "init must lie inside the box"),
        ({"x0": np.zeros(4)}, r"x0 must have shape \(5,\)"),
        ({"x0": np.full(5, np.nan)}, "x0 must be finite"),
        ({"chunk": 0}, "chunk"),
        ({"generations": 3, "maxiter": 3}, "maxiter"),
        ({"lower": -1.0, "upper": 1.0}, "dim="),
    ],
)
def test_minimize_rejects_bad_arguments(kwargs, match):
    calls = []

    def fn(x):
        calls.append(1)
        return sphere(x)

    kw = {"lower": LO5, "upper": HI5, "pop_size": 10, "generations": 3, **kwargs}
    with pytest.raises(ValueError, match=match):
        opt.minimize(fn, kw.pop("lower"), kw.pop("upper"), **kw)
    assert not calls, "fn was traced before the arguments were checked"


@pytest.mark.parametrize("name", NAMES)
def test_new_params_do_not_recompile(name):
    """F/CR/threshold/... and the bounds are traced data: changing them never re-traces fn."""
    algo = opt.ALGOS[name]
    p = algo.default_params()
    ask, tell = jitted(algo)
    s, k = opt.init_run(algo, nan_rastrigin, LO, HI, NP, jax.random.PRNGKey(0), p)
    opt.run_chunk(algo, nan_rastrigin, LO, HI, NP, s, k, p, G)  # compiled here or earlier
    ask(k, s, p)
    n_traces = len(TRACES)
    n_ask = ask._cache_size()
    for field, (lo, hi) in zip(p._fields, ((lo, hi) for _, lo, hi in algo.param_ranges)):
        v = min(hi, lo + 0.25)
        opt.run_chunk(algo, nan_rastrigin, LO, HI, NP, s, k, p._replace(**{field: v}), G)
        # a raw jax.jit of ask needs float32 arrays (a Python float is weakly typed: retrace)
        ask(k, s, p._replace(**{field: jnp.float32(v)}))
    opt.run_chunk(algo, nan_rastrigin, LO - 1.0, HI + 1.0, NP, s, k, p, G)  # new bounds
    ask(k, s._replace(lower=s.lower - 1.0), p)
    assert len(TRACES) == n_traces, f"{name}: new params or bounds re-traced fn"
    assert ask._cache_size() == n_ask, f"{name}: new params or bounds recompiled ask"


def test_the_compiled_chunk_program_is_the_runs_own():
    """The chunk program compiled ahead of time on a thread belongs to its run's NP and D: runs
    of other shapes in any order give the same numbers as each run alone in a fresh order."""

    def sphere(x):
        return jnp.sum(x * x, axis=-1)

    def once(n, d):
        lo, hi = np.full(d, -2.0, np.float32), np.full(d, 2.0, np.float32)
        r = runner.run(
            "de", sphere, lo, hi, pop_size=n, generations=3, seeds=[0], chunk=2, devices=1
        )
        assert r.x.shape == (1, d) and r.state.population.shape == (1, n, d)
        return r.fun.tolist(), r.history.tolist()

    shapes = ((6, 3), (8, 3), (8, 4), (6, 3))
    forward = [once(n, d) for n, d in shapes]
    backward = [once(n, d) for n, d in reversed(shapes)][::-1]
    assert forward == backward
    assert forward[0] == forward[3] and forward[0] != forward[1]


def test_a_run_says_when_it_compiles(caplog):
    """The runner's run is silent by default; its logger says when a compile starts."""
    import logging

    lo, hi = -np.ones(3, np.float32), np.ones(3, np.float32)
    with caplog.at_level(logging.INFO, logger="bipedjax.optimizers"):
        runner.run("de", sphere, lo, hi, pop_size=8, generations=3, seeds=[0], chunk=2)
    lines = [r.getMessage() for r in caplog.records if r.name == "bipedjax.optimizers"]
    assert lines == ["de: compiling 1 run(s) x NP = 8, D = 3 (2 generations a chunk)"], lines


def test_the_optimizers_import_no_other_part_of_bipedjax():
    """docs/ARCHITECTURE.md: the optimizers minimise any fn, so they import neither the model nor
    the runner whose host loop drives their programs (nor sim, study, plots, the CLI); only
    bipedjax.errors and bipedjax.memory, which every part may import."""
    import ast
    import pathlib

    allowed = ("bipedjax.optimizers", "bipedjax.errors", "bipedjax.memory")
    found = []
    for path in sorted(pathlib.Path(opt.__file__).parent.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level > 1:
                names = ["bipedjax." + ".".join(filter(None, [node.module]))]
            else:
                continue
            found += [(path.name, n) for n in names if n.split(".")[0] == "bipedjax"]
    bad = [(f, n) for f, n in found if not n.startswith(allowed)]
    assert found and not bad, bad  # found: validate.py imports bipedjax.errors
