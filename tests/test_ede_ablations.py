"""EDE's ablation variants (bipedjax.optimizers.ede.variant): invariants against the default."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from bipedjax import optimizers as opt
from bipedjax import runner
from bipedjax.optimizers import ede

NP, D = 12, 5


def _state(params, seed=0):
    k = jax.random.PRNGKey(seed)
    pop = jax.random.uniform(k, (NP, D), minval=-3.0, maxval=3.0)
    fit = jnp.sum(pop**2, axis=1) + 1.0
    lo, hi = jnp.full(D, -3.0), jnp.full(D, 3.0)
    return ede.init(k, pop, fit, lo, hi, params)


def _params(**kw):
    return opt.validate.resolve_params(ede.ALGORITHM, kw)


def test_defaults_are_the_algorithm_itself():
    assert ede.variant() is ede.ALGORITHM
    assert ede.variant(False) is ede.variant(local_search=False)  # cached: one program
    with pytest.raises(ValueError, match="switch_draw"):
        ede.variant(switch_draw="coordinate")


@pytest.mark.parametrize("seed", range(4))
def test_switch_per_generation_picks_one_form_for_all(seed):
    key = jax.random.PRNGKey(100 + seed)
    alg = ede.variant(switch_draw="generation")
    one = ede.ask(key, _state(_params(switch=0.0)), _params(switch=0.0))[0]
    two = ede.ask(key, _state(_params(switch=1.0)), _params(switch=1.0))[0]
    assert not np.array_equal(one, two)
    for sw, ref in ((0.0, one), (1.0, two)):  # a constant decision: the default's trials
        x = alg.ask(key, _state(_params(switch=sw)), _params(switch=sw))[0]
        np.testing.assert_array_equal(x, ref)
    p = _params(switch=0.5)
    x = np.asarray(alg.ask(key, _state(p), p)[0])
    d = np.asarray(ede.ask(key, _state(p), p)[0])
    rows_one = np.all(x == np.asarray(one), axis=1)
    rows_two = np.all(x == np.asarray(two), axis=1)
    assert rows_one.all() or rows_two.all()  # every member the same form
    u = jax.random.uniform(key, (NP, 8 + D + 1))[0, 2]  # the first member's draw decides
    assert rows_two.all() == bool(u <= 0.5)
    assert np.array_equal(x[0], d[0])  # member 0 as in the default


def test_global_only_never_searches_locally():
    key = jax.random.PRNGKey(7)
    glob = ede.variant(local_search=False)
    p_inf = _params(threshold=np.inf)  # the default: local (best/x) search
    p_0 = _params(threshold=0.0)  # the default: global (delta > 0)
    s = _state(p_inf)
    assert float(s.delta) > 0
    x_glob = glob.ask(key, s, p_inf)[0]
    np.testing.assert_array_equal(x_glob, ede.ask(key, s, p_0)[0])
    assert not np.array_equal(x_glob, ede.ask(key, s, p_inf)[0])
    f = jnp.sum(x_glob**2, axis=1) + 1.0
    assert int(glob.tell(x_glob, f, s, p_inf).global_steps) == 1
    assert int(ede.tell(x_glob, f, s, p_inf).global_steps) == 0
    assert int(ede.local_generations(ede.tell(x_glob, f, s, p_inf))) == 1


def test_variants_run_through_the_driver():
    fn = lambda x: jnp.sum(x**2, axis=1)  # noqa: E731
    lo, hi = np.full(D, -3.0, np.float32), np.full(D, 3.0, np.float32)
    kw = dict(pop_size=NP, generations=30, seeds=[0, 1], chunk=10)
    base = runner.run("ede", fn, lo, hi, **kw)
    same = runner.run(ede.variant(), fn, lo, hi, **kw)
    np.testing.assert_array_equal(base.history, same.history)
    g = runner.run(ede.variant(local_search=False), fn, lo, hi, params={"threshold": np.inf}, **kw)
    np.testing.assert_array_equal(g.state.global_steps, [30, 30])
    loc = runner.run("ede", fn, lo, hi, params={"threshold": np.inf}, **kw)
    np.testing.assert_array_equal(ede.local_generations(loc.state), [30, 30])
