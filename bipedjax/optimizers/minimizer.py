"""``minimize``: one run of an evolutionary algorithm (SciPy's habits), optionally Adam-polished:
the compiled driver for a JAX ``fn``, or a Python ask/tell loop around any NumPy ``fn`` that gives
the same numbers for the same fitness values (docs/OPTIMIZERS.md).
"""

from __future__ import annotations

import functools
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from . import polish
from .base import POPULATIONS, as_objective
from .driver import (
    ALGOS,
    LOG,
    TRACER_ERRORS,
    Progress,
    Result,
    as_f32,
    chunk_program,
    chunk_statics,
    chunks,
    converged,
    get_algorithm,
    make_result,
    not_traceable,
    seed_program,
)
from .validate import (
    check_bounds,
    check_callback,
    check_init,
    check_int,
    check_pop_size,
    check_tol,
    check_x0,
    resolve_params,
)

__all__ = ["ALGO_NAMES", "ask_tell_loop", "minimize", "traceable"]

#: Every algorithm name ``minimize`` and ``train`` take: the algorithms and their "+adam".
ALGO_NAMES = tuple(ALGOS) + tuple(f"{a}+adam" for a in ALGOS)
_POLISH = {
    "polish_lr": polish.DEFAULT_LEARNING_RATE,
    "polish_max_grad_norm": polish.DEFAULT_MAX_GRAD_NORM,
}


def minimize(
    fn,
    lower=None,
    upper=None,
    *,
    bounds=None,
    dim: int | None = None,
    algo: str = "ede",
    pop_size: int = 50,
    generations: int | None = None,
    maxiter: int | None = None,
    seed: int = 0,
    x0=None,
    init="random",
    tol: float = 0.0,
    atol: float = 0.0,
    callback=None,
    chunk: int = 100,
    jax_fn: bool | None = None,
    polish_steps: int = 0,
    **params,
) -> Result:
    """Minimise a batched ``fn`` over a box.

    Args:
      fn: ``(NP, D) float32 -> (NP,)``, a JAX function if ``jax_fn`` (else any NumPy function).
      lower, upper: (D,) box, ``lower < upper``; scalars broadcast to ``dim`` coordinates.
      bounds: instead, SciPy's D ``(lo, hi)`` pairs or a ``scipy.optimize.Bounds``.
      dim: D, needed only when the bounds are scalars.
      algo: "de", "ede", "shade", "lshade", or "<one of them>+adam" (Adam polish of the best
        member).
      pop_size, generations: NP, and G >= 1 (default 200; ``maxiter`` is SciPy's name for G).
      seed, x0, init, tol, atol, callback, chunk: as for the runner's ``run``, for one run (of
        ``seed``): the same numbers as its run of ``seeds=[seed]``.
      jax_fn: True runs the compiled driver; False the Python ask/tell loop (no polish);
        None (default): the driver if JAX can trace ``fn`` (tried on one row by
        ``jax.eval_shape``), else the loop, saying so in one line on stderr.
      polish_steps: Adam steps after the run (0: none, or polish.DEFAULT_STEPS for "+adam").
      **params: algorithm parameters, ``polish_lr`` (1e-2) and ``polish_max_grad_norm`` (1.0).

    Returns:
      :class:`Result` without a run axis; the polish's curve is ``polish_history``.

    Raises:
      ValueError: unknown algo or parameter, or an argument out of its range (before compute).
      TypeError: ``jax_fn`` is True but ``fn`` cannot be traced by JAX.
    """
    if jax_fn not in (None, True, False):
        raise ValueError(f"jax_fn must be None (detect), True or False, got {jax_fn!r}")
    if not isinstance(algo, str):
        raise ValueError(f"algo must be a string, one of {list(ALGO_NAMES)}, got {algo!r}")
    name = algo.removesuffix("+adam")
    if name not in ALGOS:
        raise ValueError(f"algo must be one of {list(ALGO_NAMES)}, got {algo!r}")
    if generations is not None and maxiter is not None:
        raise ValueError("give generations or maxiter (its SciPy name), not both")
    if generations is None:
        generations = 200 if maxiter is None else maxiter
    polish_steps = check_int("polish_steps", polish_steps, 0)
    lo, hi = check_bounds(lower, upper, bounds, dim)
    popts = {k: float(params.pop(k, v)) for k, v in _POLISH.items()}
    if not popts["polish_lr"] > 0 or not popts["polish_max_grad_norm"] > 0:
        raise ValueError(f"polish_lr and polish_max_grad_norm must be > 0, got {popts}")
    polish_steps = polish_steps or (polish.DEFAULT_STEPS if name != algo else 0)
    algorithm = get_algorithm(name)  # every argument checked before fn is traced
    check_pop_size(algorithm, pop_size)
    for k, v, least in (("generations", generations, 1), ("chunk", chunk, 1), ("seed", seed, 0)):
        check_int(k, v, least)
    params = resolve_params(algorithm, params)
    tol, atol = check_tol("tol", tol), check_tol("atol", atol)
    init = check_init(init, pop_size, lo, hi)
    x0 = check_x0(x0, lo, hi)
    callback = check_callback(callback)
    if jax_fn is None:
        jax_fn = traceable(fn, int(lo.shape[0]))
        if not jax_fn:
            print(
                "minimize: fn cannot be traced by JAX (it converts its input to NumPy or "
                "branches on values): running the host ask/tell loop (jax_fn=False)",
                file=sys.stderr,
                flush=True,
            )
    if not jax_fn and polish_steps:
        raise ValueError("the Adam polish needs a JAX function: jax_fn=False allows no polish")

    kw = dict(
        pop_size=pop_size,
        generations=generations,
        seed=seed,
        params=params,
        chunk=chunk,
        callback=callback,
        init=init,
        x0=x0,
        tol=tol,
        atol=atol,
    )
    res = (_compiled_run if jax_fn else ask_tell_loop)(algorithm, fn, lo, hi, **kw)
    if polish_steps == 0:
        return res
    p = polish.adam(
        fn,
        res.x,
        lo,
        hi,
        steps=polish_steps,
        learning_rate=popts["polish_lr"],
        max_grad_norm=popts["polish_max_grad_norm"],
    )
    if float(p.best_f) < float(res.fun):
        res = res._replace(x=np.asarray(p.best_x), fun=np.asarray(p.best_f))
    return res._replace(polish_history=np.asarray(p.history))


def _compiled_run(
    algo, fn, lo, hi, *, pop_size, generations, seed, params, chunk, callback, init, x0, tol, atol
) -> Result:
    """One run of the driver's compiled programs on one device, checked arguments (no files)."""
    mode, population = (init, None) if isinstance(init, str) else ("array", init)
    statics = chunk_statics(chunk, generations, tol, atol)
    fn, (t_lo, t_hi, t_params) = as_objective(fn), as_f32((lo, hi, params))
    t0, keys = time.perf_counter(), jnp.asarray(jax.random.PRNGKey(seed))[None]
    program = chunk_program(algo, **statics)
    LOG.info("%s: compiling NP = %d, D = %d", algo.name, pop_size, lo.shape[0])
    try:
        states, starts, keys = seed_program(
            algo, keys, t_lo, t_hi, t_params, population, x0, pop_size=pop_size, mode=mode
        )
        history, stopped = [np.zeros((1, 0), np.float32)] * 2, False
        steps = chunks(
            program,
            fn,
            states,
            keys,
            t_params,
            history,
            0,
            starts=starts,
            generations=generations,
            n_gen=statics["n_gen"],
            tol=tol,
            atol=atol,
        )
        for c in steps:
            stopped = callback is not None and bool(callback(c.progress(generations, pop_size, t0)))
            if stopped:
                break
    except TRACER_ERRORS as err:
        raise not_traceable(err, "minimize(jax_fn=True)") from err
    state = jax.tree.map(lambda a: np.asarray(a)[0], c.states)
    return make_result(state, c.best[0], c.mean[0], stopped, c.done, generations)


def traceable(fn, dim: int) -> bool:
    """Whether JAX can trace ``fn`` on a ``(1, dim)`` float32 row (``jax.eval_shape``: nothing
    is computed). A tracer error, or any error where a NumPy row works, means it cannot; an
    error on the NumPy row too is ``fn``'s own and is raised."""
    try:
        jax.eval_shape(fn, jax.ShapeDtypeStruct((1, dim), jnp.float32))
        return True
    except TRACER_ERRORS:
        return False
    except Exception:  # noqa: BLE001 - e.g. a SciPy function refusing a tracer: try NumPy
        fn(np.zeros((1, dim), np.float32))  # raises fn's own error
        return False


@jax.jit
def _mean(fitness):
    return jnp.mean(fitness[None], axis=-1)[0]  # as the driver's per-generation mean


def _numpy_fitness(fn, x: jax.Array) -> np.ndarray:
    f = np.asarray(fn(np.asarray(x)), np.float32)
    if f.shape != x.shape[:1]:
        raise ValueError(f"fn must map (NP, D) = {x.shape} to (NP,), got shape {f.shape}")
    return f


def ask_tell_loop(
    algo,
    fn,
    lower,
    upper,
    *,
    pop_size: int,
    generations: int,
    seed: int = 0,
    params=None,
    init="random",
    x0=None,
    tol: float = 0.0,
    atol: float = 0.0,
    callback=None,
    chunk: int = 100,
) -> Result:
    """One run as a Python loop of jitted ``ask``, NumPy ``fn``, jitted ``tell`` (driver's keys).

    Args:
      algo, fn, lower, upper, ...: as for :func:`minimize` (fn maps a NumPy (NP, D) to (NP,)).

    Returns:
      :class:`Result` without a run axis.
    """
    algo = get_algorithm(algo)
    lo, hi = check_bounds(lower, upper)
    pop_size = check_pop_size(algo, pop_size)
    generations = check_int("generations", generations, 1)
    chunk = check_int("chunk", chunk, 1)
    seed = check_int("seed", seed, 0)
    params = resolve_params(algo, params)
    tol, atol = check_tol("tol", tol), check_tol("atol", atol)
    init = check_init(init, pop_size, lo, hi)
    x0 = check_x0(x0, lo, hi)
    stopping = tol > 0 or atol > 0
    ask, tell, start = _jitted(algo)
    t_start = time.perf_counter()

    k_init, k_loop = jax.random.split(jax.random.PRNGKey(seed))
    pop = np.array(_DRAW[init](k_init, lo, hi, pop_size) if isinstance(init, str) else init[0])
    if x0 is not None:
        pop[0] = x0[0]
    state = start(k_init, pop, _numpy_fitness(fn, pop), lo, hi, params)
    tol32, atol32 = np.float32(tol), np.float32(atol)
    best_h = [np.float32(state.best_f)]
    mean_h = [np.mean(np.asarray(state.fitness), dtype=np.float32)]
    done = stopping and bool(converged(state.fitness, tol32, atol32))
    g, stopped, t0 = int(state.generation), False, time.perf_counter()
    while not stopped and g < generations and not done:
        x, state = ask(k_loop, state, params)  # one dispatch each way per generation
        state, stats = tell(x, _numpy_fitness(fn, x), state, params, tol32, atol32)
        best_f, mean_f, conv = jax.device_get(stats)
        done = stopping and bool(conv)
        best_h.append(np.float32(best_f))
        mean_h.append(np.float32(mean_f))
        g += 1
        if callback is not None and (g % chunk == 0 or g == generations):
            n = (g - 1) % chunk + 1
            dt, t0 = time.perf_counter() - t0, time.perf_counter()
            stopped = bool(
                callback(
                    Progress(
                        g,
                        generations,
                        np.asarray([best_h[-1]]),
                        np.asarray([mean_h[-1]]),
                        n * pop_size / max(dt, 1e-12),
                        time.perf_counter() - t_start,
                    )
                )
            )
    state = jax.tree.map(np.asarray, state)
    return make_result(state, best_h, mean_h, stopped, int(state.generation), generations)


_DRAW = {mode: jax.jit(draw, static_argnums=3) for mode, draw in POPULATIONS.items()}


@functools.cache
def _jitted(algo):
    """Jitted ``(ask, tell, init)`` of an algorithm, made once: ``ask(k_loop, state, params)``
    draws with ``fold_in(k_loop, generation)`` (the driver's keys); ``tell(x, f, state, params,
    tol, atol)`` also returns ``(best_f, mean f, converged)`` of the new state, so a generation
    is two dispatches and one small transfer."""

    def ask(k_loop, state, params):
        return algo.ask(jax.random.fold_in(k_loop, state.generation), state, params)

    def tell(x, f, state, params, tol, atol):
        state = algo.tell(x, f, state, params)
        return state, (state.best_f, _mean(state.fitness), converged(state.fitness, tol, atol))

    return jax.jit(ask), jax.jit(tell), jax.jit(algo.init)
