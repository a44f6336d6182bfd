"""Outside optimizers on the biped problem, for the benchmarks: evosax CMA-ES and mutax DE.

Both return the same record, so ``optimizer_wall_time.py`` (one run, fixed budget and
race) and ``study.py`` (10 runs at equal wall clock) call them alike:
``{"best_x": (R, D), "best_f": (R,), "generations": (R,), "pop_size": int, "wall_s": float,
"trace": [(seconds, median best E over the runs), ...]}``.

* :func:`cma_es`: evosax ``CMA_ES`` (population ``pop_size``, default 50 as the DEs), R runs
  vmapped in one jitted ``lax.scan`` of ``chunk`` generations; run r starts its mean at a
  uniform point of the box (``PRNGKey(seed_r)``) with step size ``std_init``; the trials
  are clipped to the box for evaluation and told with ``E(clip(x)) + |x - clip(x)|^2`` (a
  quadratic penalty, so the distribution is not pulled outside); the reported best is
  ``clip(best_solution)``, re-evaluated (its E is at most the penalised value).
* :func:`mutax_de`: ``mutax.differential_evolution`` (SciPy's interface in JAX), rand1bin,
  mutation 0.38, recombination 0.88, ``updating="deferred"``, ``vectorized=True``,
  ``polish=False``, ``tol=0``; its population is ``popsize * D``, so the smallest is
  ``D = 76`` members (not 50). One run per call (runs in sequence); it has no callback,
  so for a time budget the generation count is set from a probe of its speed
  (``per_gen_s``) and the time actually taken is reported.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

CMA_STD_INIT = 5.0  # an eighth of the box width [-20, 20]


def cma_es(
    fn,
    lo,
    hi,
    *,
    seeds,
    pop_size=50,
    generations=None,
    budget_s=None,
    chunk=50,
    std_init=CMA_STD_INIT,
    _cache={},
):  # noqa: B006 - compiled programs per set-up
    """R = len(seeds) CMA-ES runs for ``generations`` (a multiple of ``chunk``) or until
    ``budget_s`` seconds have passed (checked after every chunk)."""
    from evosax.algorithms import CMA_ES

    lo, hi = jnp.asarray(lo, jnp.float32), jnp.asarray(hi, jnp.float32)
    d = lo.shape[0]
    key_c = (id(fn), pop_size, d, chunk, float(std_init))
    if key_c not in _cache:
        es = CMA_ES(population_size=pop_size, solution=jnp.zeros(d))
        params = es.default_params.replace(std_init=jnp.float32(std_init))

        def init_one(key):
            k_mean, k_init = jax.random.split(key)
            mean = jax.random.uniform(k_mean, (d,), minval=lo, maxval=hi)
            return es.init(k_init, mean, params)

        @jax.jit
        def loop(states, keys):  # states: R runs; keys (R, 2)
            def body(s, g):
                ks = jax.vmap(lambda k: jax.random.fold_in(k, g))(keys)
                k_ask, k_tell = jax.vmap(jax.random.split, out_axes=1)(ks)
                x, s = jax.vmap(es.ask, in_axes=(0, 0, None))(k_ask, s, params)
                r = x.shape[0]
                xc = jnp.clip(x, lo, hi)
                f = fn(xc.reshape(r * pop_size, d)).reshape(r, pop_size)
                f = jnp.where(jnp.isfinite(f), f, jnp.inf) + jnp.sum((x - xc) ** 2, -1)
                s, _ = jax.vmap(es.tell, in_axes=(0, 0, 0, 0, None))(k_tell, x, f, s, params)
                return s, None

            s, _ = jax.lax.scan(body, states, s_gens(states))
            return s

        def s_gens(states):
            return states.generation_counter[0] + jnp.arange(chunk)

        @jax.jit
        def init(keys):  # weak types stripped: the state out of init has the loop's types,
            # so the loop compiles once (evosax's init leaves best_fitness, std weakly typed)
            return jax.tree.map(
                lambda a: jax.lax.convert_element_type(a, a.dtype), jax.vmap(init_one)(keys)
            )

        _cache[key_c] = (init, loop, jax.jit(lambda x: fn(x)))
    init, loop, evaluate = _cache[key_c]
    keys = jnp.stack([jax.random.PRNGKey(s) for s in seeds])
    t0 = time.perf_counter()
    states = init(keys)
    trace, done = [], 0
    while True:
        states = loop(states, keys)
        done += chunk
        t = time.perf_counter() - t0
        trace.append((t, float(np.median(np.asarray(states.best_fitness)))))
        if (generations is not None and done >= generations) or (
            budget_s is not None and t >= budget_s
        ):
            break
    wall = time.perf_counter() - t0
    best_x = np.asarray(jnp.clip(states.best_solution, lo, hi), np.float32)
    best_f = np.asarray(evaluate(jnp.asarray(best_x)), np.float64)  # jitted, not eager
    return {
        "best_x": best_x,
        "best_f": best_f,
        "generations": np.full(len(seeds), done),
        "pop_size": pop_size,
        "wall_s": wall,
        "trace": trace,
    }


_COLUMNS = {}  # fn id -> its column-wise wrapper: mutax compiles once per function object


def mutax_de(
    fn,
    lo,
    hi,
    *,
    seeds,
    generations=None,
    budget_s=None,
    per_gen_s=None,
    mutation=0.38,
    recombination=0.88,
):
    """R = len(seeds) mutax DE runs, one after another: ``generations`` each, or the
    generations that ``per_gen_s`` says fit in ``budget_s / R`` seconds each."""
    import mutax

    lo, hi = np.asarray(lo, np.float32), np.asarray(hi, np.float32)
    d = lo.shape[0]
    bounds = jnp.stack([jnp.asarray(lo), jnp.asarray(hi)], 1)

    if id(fn) not in _COLUMNS:

        def f_cols(x):  # vectorized=True: x (D, S) -> (S,)
            return fn(x.T)

        _COLUMNS[id(fn)] = (fn, f_cols)
    f_cols = _COLUMNS[id(fn)][1]

    if generations is None:
        generations = max(int(budget_s / len(seeds) / per_gen_s), 1)
    xs, fs, gens, trace = [], [], [], []
    t0 = time.perf_counter()
    for s in seeds:
        r = mutax.differential_evolution(
            f_cols,
            bounds,
            key=jax.random.key(s),
            strategy="rand1bin",
            maxiter=generations,
            popsize=1,
            tol=0.0,
            atol=0.0,
            mutation=mutation,
            recombination=recombination,
            polish=False,
            updating="deferred",
            vectorized=True,
        )
        xs.append(np.asarray(r.x, np.float32))
        fs.append(float(r.fun))
        gens.append(int(r.nfev) // d - 1)  # nfev = D (init) + D per generation
    wall = time.perf_counter() - t0
    trace.append((wall, float(np.median(fs))))
    return {
        "best_x": np.stack(xs),
        "best_f": np.asarray(fs, np.float64),
        "generations": np.asarray(gens),
        "pop_size": d,
        "wall_s": wall,
        "trace": trace,
    }
