"""The batched fitness: against the NumPy oracle, the single rollout, and its own
batching (MODEL.md §4-7, §9)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import bipedjax as bj
from conftest import stable_weights
from oracle import objective_terms_numpy, rollout_numpy


def _compiles(fn):
    """The XLA compilations that ``fn()`` triggers (messages of jax.log_compiles)."""
    import logging

    records = []
    handler = logging.Handler()
    handler.emit = records.append
    logger = logging.getLogger("jax")
    logger.addHandler(handler)
    try:
        with jax.log_compiles():
            fn()
    finally:
        logger.removeHandler(handler)
    return [r.getMessage() for r in records if "Compiling" in r.getMessage()]


@pytest.mark.parametrize("accel", ["fd", "ad"])
def test_jax_fitness_equals_numpy_on_stable_weights(accel):
    c = bj.Config(accel=accel)
    w = stable_weights(6, seed=3)
    e, e1, e2 = (np.asarray(v) for v in np.moveaxis(np.asarray(bj.objective_terms(w, c)), -1, 0))
    ne, ne1, ne2 = objective_terms_numpy(w.astype(np.float64), c)
    np.testing.assert_allclose(e1, ne1, rtol=2e-4, err_msg="E1")
    np.testing.assert_allclose(e2, ne2, rtol=2e-4, err_msg="E2")
    np.testing.assert_allclose(e, ne, rtol=2e-4, err_msg="E")


def test_jax_fitness_equals_numpy_on_random_weights_ad():
    c = bj.Config(accel="ad")
    w = np.random.default_rng(7).uniform(-20, 20, (8, 76)).astype(np.float32)
    e = np.asarray(bj.fitness(w, c))
    ne = objective_terms_numpy(w.astype(np.float64), c)[0]
    # The loop is stable in "ad" but has transients where float32 round-off grows
    # (one member of these eight moves by 0.3% between float32 and float64; the
    # NumPy oracle in float32 moves the same way), so: typical agreement to 1e-5,
    # every member to 1e-2.
    rel = np.abs(e - ne) / np.abs(ne)
    assert np.median(rel) < 1e-5, rel
    np.testing.assert_allclose(e, ne, rtol=1e-2, err_msg="E (ad, random weights)")


@pytest.mark.parametrize("accel", ["fd", "ad"])
def test_rollout_equals_numpy_rollout(accel):
    c = bj.Config(accel=accel)
    w = stable_weights(1, seed=5)[0]
    r = bj.rollout(w, c)
    nr = rollout_numpy(w.astype(np.float64), c)
    np.testing.assert_allclose(r.reference, nr["reference"], atol=2e-5, err_msg="reference")
    np.testing.assert_allclose(r.params, nr["params"], atol=2e-5, err_msg="params")
    np.testing.assert_allclose(r.theta, nr["theta"], atol=2e-4, err_msg="theta")
    np.testing.assert_allclose(r.points, nr["points"], atol=1e-4, err_msg="points")
    np.testing.assert_allclose(
        r.zmp, nr["zmp"], atol=2e-2 if accel == "fd" else 2e-4, err_msg="zmp"
    )


@pytest.mark.parametrize("accel", ["fd", "ad"])
def test_double_support_equals_numpy_oracle(accel):
    """With double support the JAX model and the oracle (its own piecewise swing sole) agree:
    stable weights' E and rollout in both modes, random weights' E in "ad"."""
    c = bj.Config(accel=accel, double_support=0.35)
    w = stable_weights(4, seed=13)
    e = np.asarray(bj.objective_terms(w, c))
    ne = np.stack(objective_terms_numpy(w.astype(np.float64), c), -1)
    np.testing.assert_allclose(e, ne, rtol=2e-4, err_msg="E, E1, E2")
    r, nr = bj.rollout(w[0], c), rollout_numpy(w[0].astype(np.float64), c)
    np.testing.assert_allclose(r.points, nr["points"], atol=1e-4, err_msg="points")
    np.testing.assert_allclose(r.theta, nr["theta"], atol=2e-4, err_msg="theta")
    np.testing.assert_allclose(
        r.zmp, nr["zmp"], atol=2e-2 if accel == "fd" else 2e-4, err_msg="zmp"
    )
    if accel == "ad":
        wr = np.random.default_rng(8).uniform(-20, 20, (8, 76)).astype(np.float32)
        ne = objective_terms_numpy(wr.astype(np.float64), c)[0]
        rel = np.abs(np.asarray(bj.fitness(wr, c)) / ne - 1)
        assert np.median(rel) < 1e-5 and rel.max() < 1e-2, rel


@pytest.mark.parametrize("accel", ["fd", "ad"])
def test_fitness_is_rollout_energy_bit_for_bit(accel):
    """One kernel: rollout is the population kernel at M = 1, so fitness(w) == rollout(w).E
    exactly, also for chaotic "fd" weights; its E1, E2 are those of its own trajectories."""
    c = bj.Config(accel=accel)
    w = np.concatenate(
        [
            stable_weights(3, seed=11),
            np.random.default_rng(4).uniform(-20, 20, (3, 76)).astype(np.float32),
        ]
    )
    terms = np.asarray(bj.objective_terms(w, c))
    for i in range(len(w)):
        r = bj.rollout(w[i], c)
        got = np.array([r.E, r.E1, r.E2], np.float32)
        np.testing.assert_array_equal(got, terms[i], err_msg=f"member {i}")
    r = bj.rollout(w[0], c)
    e1 = float(((r.reference - r.zmp) ** 2).sum())
    e2 = float(((r.params[:, 1] - c.h_ref) ** 2).sum())
    np.testing.assert_allclose(terms[0, 1:], [e1, e2], rtol=1e-4, err_msg="rollout terms")
    np.testing.assert_allclose(terms[0, 0], c.lam * e1 + (1 - c.lam) * e2, rtol=1e-4)
    # the joint angles are those of gait() at the rollout's own parameters
    theta, points = bj.gait(r.times, r.params, c)
    np.testing.assert_allclose(theta, r.theta, atol=1e-6, err_msg="theta")
    np.testing.assert_allclose(points, r.points, atol=1e-5, err_msg="points")


def test_any_leading_batch_shape_and_jit_vmap_consistency():
    c = bj.Config(accel="ad")
    w = stable_weights(12, seed=1).reshape(3, 4, 76)
    full = np.asarray(bj.fitness(w, c))
    assert full.shape == (3, 4)
    single = np.array([[float(bj.fitness(w[i, j], c)) for j in range(4)] for i in range(3)])
    np.testing.assert_array_equal(full, single)
    jitted = np.asarray(jax.jit(lambda x: bj.fitness(x, c))(w))
    np.testing.assert_array_equal(jitted, full)
    vm = np.asarray(jax.vmap(lambda x: bj.fitness(x, c))(w))
    np.testing.assert_array_equal(vm, full)


@pytest.mark.parametrize("accel", ["fd", "ad"])
def test_member_result_does_not_depend_on_batch_size(accel):
    """A member's float32 E is bit-identical in batches of 1, 3, 17, 50 and 64."""
    c = bj.Config(accel=accel)
    w = np.random.default_rng(2).uniform(-20, 20, (64, 76)).astype(np.float32)
    full = np.asarray(bj.fitness(w, c))
    for m in (1, 3, 17, 50):
        np.testing.assert_array_equal(
            np.asarray(bj.fitness(w[:m], c)), full[:m], err_msg=f"batch {m}"
        )
    np.testing.assert_array_equal(
        np.asarray(bj.fitness(w[::-1], c))[::-1], full, err_msg="reversed"
    )


def test_nonfinite_fitness_is_inf_and_fd_explodes_for_paper_weights():
    """MODEL.md §7: a non-finite E counts as +inf; a weight of +inf, -inf or NaN too
    (before, +inf in a saturated bias gave a finite E and NaN gave +inf)."""
    c = bj.Config()
    w = np.zeros((4, 76), np.float32)
    w[1, 0] = np.nan
    w[2, 75] = np.inf
    w[3, 40] = -np.inf
    e = np.asarray(bj.fitness(w, c))
    assert np.isfinite(e[0]) and np.all(e[1:] == np.inf), e
    walk = c.replace(objective="walk", speed_weight=0.01, lift_weight=10.0)
    e = np.asarray(bj.fitness(w, walk))  # design's objective: the same rule
    assert np.isfinite(e[0]) and np.all(e[1:] == np.inf), e
    e_ad = float(bj.fitness(bj.PAPER_WEIGHTS, c.replace(accel="ad")))
    e_fd = float(bj.fitness(bj.PAPER_WEIGHTS, c))
    assert 2.2e3 < e_ad < 2.45e3  # MODEL.md §7b: about 2.3e3
    assert e_fd > 1e5  # and explodes in "fd"


def test_bad_weight_shapes_are_refused():
    c = bj.Config()
    with pytest.raises(ValueError, match="D = 76"):
        bj.fitness(np.zeros(75), c)
    with pytest.raises(ValueError, match="D = 76"):
        bj.fitness(np.float32(1.0), c)
    with pytest.raises(ValueError, match=r"\(76,\)"):
        bj.rollout(np.zeros((2, 76)), c)
    with pytest.raises(ValueError, match="real numbers"):
        bj.fitness(np.zeros(76, np.complex64), c)
    with pytest.raises(ValueError, match="real numbers"):
        bj.fitness(np.zeros(76, bool), c)


def test_second_call_does_not_recompile():
    c = bj.Config(accel="ad", n_samples=40)
    w = stable_weights(7, seed=4)
    bj.fitness(w, c).block_until_ready()

    def again():
        bj.fitness(w + 1.0, c).block_until_ready()
        # a different mass is data, not a new program
        bj.fitness(w, c.replace(link_mass=50.0)).block_until_ready()

    compiled = _compiles(again)
    assert not compiled, compiled


@pytest.mark.parametrize("accel", ["fd", "ad"])
def test_gradients_finite_at_the_bounds_corners(accel):
    """Saturated output biases drive every parameter to a corner of the bounds box."""
    c = bj.Config(accel=accel, n_samples=40)
    grad = jax.grad(lambda x: bj.fitness(x, c))
    for corner in range(16):
        w = np.zeros(76, np.float32)
        signs = [1.0 if corner >> i & 1 else -1.0 for i in range(4)]
        w[72:76] = 30.0 * np.array(signs)
        g = np.asarray(grad(jnp.asarray(w)))
        assert np.all(np.isfinite(g)), f"corner {signs}"
    # and an interior point has a non-zero gradient
    g = np.asarray(grad(jnp.asarray(stable_weights(1)[0])))
    assert np.all(np.isfinite(g)) and np.abs(g).max() > 0


def test_runs_axis_vmap_is_bit_identical_to_single_runs():
    """R independent populations under vmap (how the optimizers batch runs) give each
    member exactly its single-population value, in "fd" with chaotic random weights."""
    c = bj.Config()
    w = np.random.default_rng(9).uniform(-20, 20, (3, 50, 76)).astype(np.float32)
    f = jax.jit(jax.vmap(lambda x: bj.fitness(x, c)))
    single = np.stack([np.asarray(jax.jit(lambda x: bj.fitness(x, c))(w[r])) for r in range(3)])
    for r_count in (1, 2, 3):
        np.testing.assert_array_equal(
            np.asarray(f(w[:r_count])), single[:r_count], err_msg=f"R = {r_count}"
        )


def test_fitness_and_fitness_fn_share_one_compiled_kernel():
    """fitness and fitness_fn call the E kernel alike, so one program serves both (called in
    two ways, jit cached two entries and compiled it twice)."""
    from bipedjax.model import loop

    c = bj.Config(n_samples=12)
    w = jnp.asarray(stable_weights(2, seed=3))
    e = bj.fitness(w, c)
    size = loop._fitness_kernel._cache_size()
    np.testing.assert_array_equal(bj.fitness_fn(c)(w), e)
    assert loop._fitness_kernel._cache_size() == size


def test_fitness_fn_is_differentiable_like_fitness():
    c = bj.Config(accel="ad", n_samples=40)
    w = jnp.asarray(stable_weights(1, seed=8))
    g1 = jax.grad(lambda x: bj.fitness_fn(c)(x).sum())(w)
    g2 = jax.grad(lambda x: bj.fitness(x, c).sum())(w)
    np.testing.assert_array_equal(g1, g2)


def test_optimizer_sees_public_fitness_bit_for_bit_in_ad():
    """fitness_fn passes the config to the optimizer's compiled program as data, so every
    member's E there is exactly bipedjax.fitness's ("ad": where a baked-in constant config
    moved the last bits under the command line's XLA flags)."""
    from bipedjax import runner

    c = bj.Config(accel="ad", n_samples=40)
    lo, hi = np.full(76, -20, np.float32), np.full(76, 20, np.float32)
    res = runner.run(
        "ede",
        bj.fitness_fn(c),
        lo,
        hi,
        pop_size=16,
        generations=3,
        seeds=[0, 1],
        chunk=3,
        devices=1,
    )
    public = np.asarray(bj.fitness(res.state.population, c))
    np.testing.assert_array_equal(public, res.state.fitness)


def test_config_is_a_pytree_whose_floats_are_leaves():
    """Static fields in the structure, every float a leaf: a float-only change gives an
    equal structure, so the optimizer's compiled programs are reused, and the results
    follow the new values."""
    from bipedjax import runner

    a, b = bj.Config(n_samples=40), bj.Config(n_samples=40, lam=0.5, h_ref=1.5)
    assert jax.tree.structure(a) == jax.tree.structure(b)
    assert jax.tree.structure(a) != jax.tree.structure(bj.Config(n_samples=41))
    assert len(jax.tree.leaves(a)) == 28 + 8  # 28 floats, lo and hi four each
    fa, fb = bj.fitness_fn(a), bj.fitness_fn(b)
    assert jax.tree.structure(fa) == jax.tree.structure(fb)
    lo, hi = np.full(76, -20, np.float32), np.full(76, 20, np.float32)
    kw = dict(pop_size=8, generations=2, seeds=[0], chunk=2, devices=1)
    ra = runner.run("de", fa, lo, hi, **kw)
    out = {}
    compiled = _compiles(lambda: out.setdefault("rb", runner.run("de", fb, lo, hi, **kw)))
    assert not compiled, compiled
    rb = out["rb"]
    np.testing.assert_array_equal(rb.state.fitness, np.asarray(bj.fitness(rb.state.population, b)))
    assert not np.array_equal(ra.state.fitness, rb.state.fitness)


def test_gradient_with_respect_to_the_config():
    """E = lam E1 + (1 - lam) E2 (eq. 11), so dE/dlam = E1 - E2 exactly; the gradient
    reaches every float of the config."""
    c = bj.Config(n_samples=20)
    w = jnp.asarray(stable_weights(1, seed=3))
    dc = jax.grad(lambda cfg: bj.fitness(w, cfg)[0])(c)
    e, e1, e2 = np.asarray(bj.objective_terms(w[0], c))
    np.testing.assert_allclose(float(dc.lam), e1 - e2, rtol=1e-5)
    assert np.isfinite(float(dc.h_ref)) and float(dc.h_ref) != 0.0
    dfn = jax.grad(lambda f: f(w)[0])(bj.fitness_fn(c))
    assert float(dfn.keywords["config"].lam) == float(dc.lam)


def test_vmap_over_configs():
    """A batch of configs (leaves with a leading axis) under vmap: each row is that
    config's fitness."""
    cs = [bj.Config(n_samples=40, lam=v) for v in (0.2, 0.9)]
    w = stable_weights(6, seed=5)
    stacked = jax.tree.map(lambda *v: jnp.stack([jnp.float32(x) for x in v]), *cs)
    out = jax.vmap(lambda cfg: bj.fitness(w, cfg))(stacked)
    for i, c in enumerate(cs):
        np.testing.assert_allclose(np.asarray(out[i]), np.asarray(bj.fitness(w, c)), rtol=1e-6)


_NO_FLAGS = """
import sys
import numpy as np
import bipedjax as bj
w = np.random.default_rng(11).uniform(-20, 20, (50, 76)).astype(np.float32)
w[:25] *= 0.1
np.save(sys.argv[1], np.asarray(bj.objective_terms(w, bj.Config(accel="fd"))))
"""


@pytest.mark.slow
def test_xla_flags_change_no_bit_in_fd(tmp_path):
    """The suite runs under configure_cpu's XLA flags; a process with XLA's defaults gives
    the same "fd" terms bit for bit (docs/PERFORMANCE.md: the flags are speed only)."""
    import os
    import subprocess
    import sys

    from bipedjax import xla_setup

    if xla_setup._jaxlib_minor() not in xla_setup._TESTED_JAXLIB:
        pytest.skip("configure_cpu adds no flags on this jaxlib")
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    env["BIPEDJAX_XLA_FLAGS"] = "0"  # XLA's own defaults, not those import bipedjax sets
    out = tmp_path / "terms.npy"
    subprocess.run([sys.executable, "-c", _NO_FLAGS, str(out)], env=env, check=True, timeout=300)
    assert "small_while_loop" in os.environ.get("XLA_FLAGS", ""), (
        "the suite should run with the flags"
    )
    w = np.random.default_rng(11).uniform(-20, 20, (50, 76)).astype(np.float32)
    w[:25] *= 0.1
    here = np.asarray(bj.objective_terms(w, bj.Config(accel="fd")))
    np.testing.assert_array_equal(np.load(out), here)


_IMPORT = """
import os, sys
{pre}
import bipedjax
print(os.environ.get("XLA_FLAGS", ""))
"""


@pytest.mark.slow
@pytest.mark.parametrize("case", ["plain", "opt-out", "user-flags", "backend-started"])
def test_import_sets_the_cpu_flags_only_where_nobody_chose(case):
    """import bipedjax adds configure_cpu's one-device flags where XLA_FLAGS is empty and
    JAX's backend has not started; BIPEDJAX_XLA_FLAGS=0 or the user's own flags keep them out."""
    import os
    import subprocess
    import sys

    from bipedjax import xla_setup

    if xla_setup._jaxlib_minor() not in xla_setup._TESTED_JAXLIB:
        pytest.skip("configure_cpu adds no flags on this jaxlib")
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "BIPEDJAX_XLA_FLAGS")}
    pre = ""
    if case == "opt-out":
        env["BIPEDJAX_XLA_FLAGS"] = "0"
    elif case == "user-flags":
        env["XLA_FLAGS"] = "--xla_cpu_enable_fast_math=false"
    elif case == "backend-started":
        pre = "import jax; jax.numpy.zeros(1).block_until_ready()"
    out = subprocess.run(
        [sys.executable, "-c", _IMPORT.format(pre=pre)],
        env=env,
        check=True,
        capture_output=True,
        text=True,
        timeout=120,
    ).stdout.strip()
    if case == "plain":
        assert out == xla_setup._SCHEDULER_FLAG + " " + xla_setup._LOOP_FLAG, out
    elif case == "user-flags":
        assert out == "--xla_cpu_enable_fast_math=false", out
    else:
        assert out == "", out


def test_fitness_under_a_callers_jit_with_a_closed_over_config_and_two_shapes():
    """``jax.jit(lambda w: fitness(w, cfg))`` called with two population sizes: the config's
    time tables are cached as concrete arrays, not as the first trace's values (which leaked
    into the second trace), and both calls equal the eager fitness."""
    from bipedjax.model import loop

    cfg = bj.Config(n_samples=59)
    loop._TABLES.pop((hash(cfg), cfg), None)  # this config first seen inside the jit
    f = jax.jit(lambda w: bj.fitness(w, cfg))
    rng = np.random.default_rng(5)
    for n in (3, 5):
        w = (0.3 * rng.standard_normal((n, cfg.dim))).astype(np.float32)
        got = np.asarray(f(w))
        assert got.shape == (n,)
        np.testing.assert_array_equal(got, np.asarray(bj.fitness(w, cfg)))


def test_tables_kept_on_disk_read_back_bit_identical_and_refuse_what_is_not_theirs(tmp_path):
    """keep_tables_in: the first lookup of a config writes its tables; a fresh process (the
    memory cache emptied) reads them back equal to the computed ones bit for bit, and the
    fitness on them is the same; another config gets its own file; a damaged file, or one of
    another key, is computed again, not trusted."""
    from bipedjax.model import loop

    cfg, other = bj.Config(n_samples=61), bj.Config(n_samples=61, step=5.5)
    w = (0.3 * np.random.default_rng(2).standard_normal((4, cfg.dim))).astype(np.float32)
    computed = jax.tree.leaves(loop._tables(cfg))
    e_ref = np.asarray(bj.fitness(w, cfg, tables=loop._tables(cfg)))

    def fresh(c):
        loop._TABLES.pop((hash(c), c), None)
        return loop.loop_tables(c)

    try:
        loop.keep_tables_in(tmp_path)
        fresh(cfg)
        (path,) = tmp_path.glob("tables-*.npz")
        for _ in range(2):  # from the file
            got = jax.tree.leaves(fresh(cfg))
            for a, b in zip(got, computed, strict=True):
                np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
                assert a.dtype == b.dtype
        loop._TABLES.pop((hash(cfg), cfg), None)
        np.testing.assert_array_equal(np.asarray(bj.fitness(w, cfg)), e_ref)
        fresh(other)
        assert len(list(tmp_path.glob("tables-*.npz"))) == 2
        # another key's tables under this name: recomputed (and the file rewritten)
        other_path = next(p for p in tmp_path.glob("tables-*.npz") if p != path)
        path.write_bytes(other_path.read_bytes())
        for a, b in zip(jax.tree.leaves(fresh(cfg)), computed, strict=True):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
        whole = path.read_bytes()
        for damaged in (b"not an npz", whole[: len(whole) // 2]):  # garbage, cut short
            path.write_bytes(damaged)
            for a, b in zip(jax.tree.leaves(fresh(cfg)), computed, strict=True):
                np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
        with np.load(path) as z:  # rewritten with its own key
            assert str(z["key"]) == loop._tables_key(cfg)
    finally:
        loop.keep_tables_in(None)
        loop._TABLES.pop((hash(cfg), cfg), None)
