"""``run``: R runs of the optimizers' compiled chunk program (:mod:`bipedjax.optimizers.driver`)
as one resumable job: the first chunk compiled ahead of time on a thread while the populations
are drawn, a checkpoint after each chunk and a resume that checks it is this run's, the callback,
and the stop or raise of process 0 shared with the other processes (:mod:`.distributed`);
docs/OPTIMIZERS.md.
"""

from __future__ import annotations

import concurrent.futures
import hashlib
import json
import os
import pathlib
import time
from typing import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import NamedSharding

from bipedjax.optimizers import checkpoint as ckpt
from bipedjax.optimizers.base import as_objective
from bipedjax.optimizers.driver import (
    LOG,
    REPLICATED,
    RUNS,
    TRACER_ERRORS,
    Progress,
    Result,
    as_f32,
    chunk_program,
    chunk_statics,
    chunks,
    control,
    get_algorithm,
    make_mesh,
    make_result,
    not_traceable,
    seed_program,
)
from bipedjax.optimizers.validate import (
    check_box,
    check_callback,
    check_init,
    check_int,
    check_pop_size,
    check_seeds,
    check_tol,
    check_x0,
    params_to_dict,
    resolve_params,
)
from bipedjax.runner import distributed

__all__ = ["run"]

#: The name of the compile thread (its executor's prefix).
COMPILE_THREAD = "bipedjax-compile"
_RAISED = "raised"  # shared instead of a stop where process 0's callback raised


def _digest(a) -> str | None:
    """A short content hash of an array setting, for checkpoint metadata."""
    if a is None:
        return None
    a = np.ascontiguousarray(a, np.float32)
    return f"sha256:{hashlib.sha256(a.tobytes() + str(a.shape).encode()).hexdigest()[:16]}"


def _resume(source, path, meta: dict, generations: int, like, lo, hi):
    """Checkpoint ``source`` (file ``path`` or its bytes) if it is this run's; ``(tree, done)``."""
    refuse = f"refusing to resume {os.fspath(path)}:"
    saved = ckpt.load_meta(source)
    for k, v in meta.items():
        old, v = saved.get(k), json.loads(json.dumps(v))  # as it reads back (tuples: lists)
        if old != v:
            if isinstance(old, dict) and isinstance(v, dict):  # name the first differing entry
                sub = next(j for j in sorted(set(old) | set(v), key=str) if old.get(j) != v.get(j))
                k, old, v = f"{k}[{sub!r}]", old.get(sub), v.get(sub)
            raise ValueError(f"{refuse} checkpoint has {k}={old!r}, this run has {v!r}")
    done = int(saved["done"])
    if done > generations:
        raise ValueError(
            f"{refuse} checkpoint has done {done} generations, this run asks for "
            f"generations={generations}"
        )
    hist = jax.ShapeDtypeStruct((len(meta["seeds"]), done + 1), jnp.float32)
    tree = ckpt.load(source, (*like, hist, hist))
    pop, fit = np.asarray(tree[0].population), np.asarray(tree[0].fitness)
    for bad, what in (
        (~np.isfinite(pop), " holds non-finite values"),
        ((pop < lo) | (pop > hi), " lies outside the box [lower, upper]"),
        (
            np.isnan(fit) | (fit == -np.inf),
            "'s fitness holds NaN or -inf (only +inf may be non-finite)",
        ),
    ):
        if np.any(bad):
            raise ValueError(f"{refuse} its population{what}")
    return tree, done


def _placement(mesh, n_runs: int):
    """``(pad, replicate)`` for host trees on ``mesh``: ``pad`` places a leading run axis split
    over the mesh, copies of the last run filling it; ``replicate`` places a tree whole on every
    device. Every process places its own shards of the same host arrays. Without a mesh, or
    with nothing to pad, ``pad`` leaves a tree as it is (and without a mesh ``replicate``)."""
    if mesh is None:
        return (lambda tree: tree), (lambda tree: tree)
    n_pad = (-n_runs) % mesh.size

    def put(spec):
        return lambda a: jax.make_array_from_callback(
            np.shape(a), NamedSharding(mesh, spec), lambda i: np.asarray(a)[i]
        )

    def pad(tree):
        grow = lambda a: put(RUNS)(np.concatenate([a, np.repeat(a[-1:], n_pad, 0)]))  # noqa: E731
        return jax.tree.map(grow, tree) if n_pad else tree

    return pad, lambda tree: jax.tree.map(put(REPLICATED), tree)


def _stop(callback, progress: Progress, main: bool) -> bool:
    """Whether to stop after a chunk: process 0's callback decides, for every process (each
    calls its own); a raise in process 0's (Ctrl-C) raises in every process."""
    try:
        stop = callback is not None and bool(callback(progress))
    except BaseException:  # process 0's raise ends the others' runs too
        distributed.share_json(_RAISED if main else None)
        raise
    stop = distributed.share_json(stop if main else None)  # process 0's
    if stop == _RAISED:
        raise KeyboardInterrupt("process 0's callback raised")
    return bool(stop)


def run(
    algo_name,
    fn: Callable,
    lower,
    upper,
    *,
    pop_size: int,
    generations: int,
    seeds: Sequence[int],
    params=None,
    chunk: int = 100,
    callback: Callable | None = None,
    checkpoint: str | os.PathLike | None = None,
    resume: bool = False,
    devices: int | None = None,
    init="random",
    x0=None,
    tol: float = 0.0,
    atol: float = 0.0,
    fingerprint: dict | None = None,
) -> Result:
    """Run ``len(seeds)`` independent minimisations of ``fn`` as one compiled program.

    Args:
      algo_name: a name in ``optimizers.ALGOS`` ("de", "ede", "shade", "lshade") or an
        ``Algorithm``.
      fn: JAX objective ``(M, D) float32 -> (M,)``, one call per generation on all runs' trials.
      lower, upper: (D,) box, ``lower < upper``.
      pop_size, generations: NP, and G >= 1 generations per run.
      seeds: run r uses ``jax.random.PRNGKey(seeds[r])``.
      params: None (paper defaults), a dict of overrides, or a ``Params``.
      chunk: generations per compiled loop call (results do not depend on it).
      callback: called with an ``optimizers.Progress`` after each chunk; True stops the run.
      checkpoint: ``.npz`` path (state, keys, histories, settings), written after each chunk.
      resume: continue from ``checkpoint`` if it exists (its settings must match this call's).
      devices: local JAX devices to spread the runs over (None: all; results do not change).
      init: "random", "lhs", or the initial population (NP, D) or (R, NP, D) inside the box.
      x0: None or a (D,) / (R, D) point replacing member 0 (as SciPy does).
      tol, atol: a run freezes once ``std(f) <= atol + tol |mean(f)|``; both 0: never.
      fingerprint: a JSON-able dict stored in the checkpoint and compared on resume.

    Returns:
      :class:`Result` with a leading run axis R = len(seeds).

    Raises:
      ValueError: an argument out of its range (before any compute), or a foreign checkpoint.
      TypeError: ``fn`` cannot be traced by JAX.
    """
    algo = get_algorithm(algo_name)
    lo, hi = check_box(lower, upper)
    pop_size = check_pop_size(algo, pop_size)
    generations = check_int("generations", generations, 1)
    chunk = check_int("chunk", chunk, 1)
    seeds = check_seeds(seeds)
    params = resolve_params(algo, params)
    tol, atol = check_tol("tol", tol), check_tol("atol", atol)
    n_runs = len(seeds)
    init = check_init(init, pop_size, lo, hi, n_runs=n_runs)  # a mode name or (R, NP, D)
    mode, population = (init, None) if isinstance(init, str) else ("array", init)
    x0 = check_x0(x0, lo, hi, n_runs=n_runs)
    if fingerprint is not None and not isinstance(fingerprint, dict):
        raise ValueError(f"fingerprint must be a dict or None, got {type(fingerprint).__name__}")
    try:
        fingerprint = json.loads(json.dumps(fingerprint))
    except (TypeError, ValueError) as err:
        raise ValueError(f"fingerprint must be JSON-serialisable: {err}") from None
    callback = check_callback(callback)
    fn = as_objective(fn)
    mesh = make_mesh(devices)
    main = jax.process_index() == 0
    host = distributed.gather
    meta = dict(
        format=3,
        algo=algo.name,
        pop_size=pop_size,
        dim=int(lo.shape[0]),
        seeds=seeds,
        params=params_to_dict(params),
        lower=lo.tolist(),
        upper=hi.tolist(),
        init=mode if population is None else _digest(population),
        x0=_digest(x0),
        tol=tol,
        atol=atol,
        fingerprint=fingerprint,
    )
    statics = dict(chunk_statics(chunk, generations, tol, atol), mesh=mesh)
    n_gen, t_start = statics["n_gen"], time.perf_counter()
    pad, replicate = _placement(mesh, n_runs)
    t_fn, t_lo, t_hi, t_params = replicate((fn, *as_f32((lo, hi, params))))
    keys = pad(np.stack([np.asarray(jax.random.PRNGKey(s)) for s in seeds]))
    t_pop, t_x0 = pad(population), pad(x0)
    seed = lambda k: seed_program(  # noqa: E731 - the states before their first evaluation
        algo, k, t_lo, t_hi, t_params, t_pop, t_x0, pop_size=pop_size, mode=mode, mesh=mesh
    )

    saving = checkpoint is not None and main  # process 0 keeps the checkpoint for all
    if saving:
        ckpt.remove_stale_temporaries(checkpoint)
    source = checkpoint if resume and saving and os.path.exists(checkpoint) else None
    if jax.process_count() > 1:  # process 0's checkpoint, whatever the others' folders hold
        data = distributed.share_bytes(source and pathlib.Path(source).read_bytes())
        source = source if main else data or None
    compiling = None  # the chunk program (ahead of time), compiled while the seed runs

    def compile_chunk() -> concurrent.futures.Future:  # of the compiled chunk program
        LOG.info(
            "%s: compiling %d run(s) x NP = %d, D = %d (%d generations a chunk)",
            algo.name,
            n_runs,
            pop_size,
            lo.shape[0],
            n_gen - 1,
        )
        # on a thread of its own (XLA compiles without the GIL, so the seed runs meanwhile):
        # the standard library's worker, which the interpreter joins at exit
        pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix=COMPILE_THREAD)
        lowered = pool.submit(
            chunk_program(algo, **statics).lower,
            *(t_fn, *like, t_params, control(n_gen, tol, atol), like[1]),
        )
        compiled = pool.submit(lambda: lowered.result().compile())
        pool.shutdown(wait=False)  # the worker ends once both are done
        return compiled

    def program(*args):  # the compiled chunk program (a resumed run: compiled now)
        nonlocal compiling
        if compiling is None:
            compiling = compile_chunk()
        return compiling.result()(*args)

    stopped = False
    try:
        # the states (padded runs) and keys the chunk program takes
        like = jax.eval_shape(seed, keys)
        like = (like[0], like[2])
        if mesh is not None:
            like = jax.tree.map(
                lambda a: jax.ShapeDtypeStruct(
                    a.shape, a.dtype, sharding=NamedSharding(mesh, RUNS)
                ),
                like,
            )
        if source is not None:
            saved = jax.tree.map(
                lambda a: jax.ShapeDtypeStruct((n_runs, *a.shape[1:]), a.dtype), like
            )
            (states, loop_keys, *history), done = _resume(
                source, checkpoint, meta, generations, saved, lo, hi
            )
            states, loop_keys = pad((states, loop_keys))
            starts = loop_keys  # a stand-in: no run starts
        else:  # the first chunk evaluates the population and starts the runs (ctl.start)
            compiling = compile_chunk()
            try:
                states, starts, loop_keys = seed(keys)
            finally:  # also when the seed raises: no compile left running behind the caller
                compiling.exception()
            done, history = 0, [np.zeros((n_runs, 0), np.float32)] * 2

        best, mean = history
        steps = chunks(
            program,
            t_fn,
            states,
            loop_keys,
            t_params,
            history,
            done,
            starts=starts,
            generations=generations,
            n_gen=n_gen,
            tol=tol,
            atol=atol,
            host=host,
        )
        for c in steps:
            states, done, best, mean = c.states, c.done, c.best, c.mean
            if checkpoint is not None:  # a gather: every process
                now = jax.tree.map(lambda a: np.asarray(a)[:n_runs], host((c.states, c.keys)))
                if saving:
                    ckpt.save(
                        checkpoint,
                        (*now, c.best, c.mean),
                        dict(meta, done=done, generations=generations),
                    )
            stopped = _stop(callback, c.progress(generations, pop_size, t_start), main)
            if stopped:
                break
    except TRACER_ERRORS as err:
        raise not_traceable(err, "run()") from err

    states = jax.tree.map(lambda a: np.asarray(a)[:n_runs], host(states))
    return make_result(states, best, mean, stopped, done, generations)
