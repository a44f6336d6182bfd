"""The generation loop of R runs at once: ``vmap(ask)``, ONE call ``fn(x.reshape(R * NP, D))``,
``vmap(tell)``, compiled in chunks, the runs axis sharded over devices and processes. Keys,
chunks, histories, devices and processes: docs/OPTIMIZERS.md.
"""

from __future__ import annotations

import concurrent.futures
import functools
import hashlib
import itertools
import json
import logging
import os
import pathlib
import threading
import time
from typing import Any, Callable, NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from . import checkpoint as ckpt
from . import de, distributed, ede, lshade, shade
from .base import POPULATIONS, Algorithm, as_objective
from .validate import (
    check_box,
    check_init,
    check_int,
    check_pop_size,
    check_seeds,
    check_tol,
    check_x0,
    params_to_dict,
    resolve_params,
)

__all__ = [
    "ALGOS",
    "History",
    "Progress",
    "Result",
    "converged",
    "get_algorithm",
    "init_batch",
    "init_run",
    "make_mesh",
    "make_result",
    "run",
    "run_chunk",
    "run_chunk_batch",
]

ALGOS: dict[str, Algorithm] = {
    a.name: a for a in (de.ALGORITHM, ede.ALGORITHM, shade.ALGORITHM, lshade.ALGORITHM)
}


class History(NamedTuple):
    """Per-generation record of one chunk (a leading R axis when batched)."""

    best_f: jax.Array  # (n_gen,) best fitness after each generation
    mean_f: jax.Array  # (n_gen,) mean population fitness after each generation (+inf if any is)


class Progress(NamedTuple):
    """What :func:`run` passes to ``callback`` after each chunk (return True to stop)."""

    generation: int  # generations done
    generations: int  # generations asked for
    best_f: np.ndarray  # (R,) best fitness per run
    mean_f: np.ndarray  # (R,) mean population fitness per run
    evals_per_s: float  # evaluations/s in the last chunk, all runs (1st chunk: incl. compile)
    elapsed_s: float  # wall time of the driver so far


class Result(NamedTuple):
    """Outcome of :func:`run` (leading R axis) or ``minimize`` (no run axis), SciPy's names."""

    x: np.ndarray  # (R, D) best point per run
    fun: np.ndarray  # (R,) its fitness
    history: np.ndarray  # (R, G' + 1) best fitness after initialisation and each generation
    mean_history: np.ndarray  # (R, G' + 1) mean population fitness, likewise (+inf if any is)
    nfev: np.ndarray  # (R,) int32 fitness evaluations per run (polish not counted)
    nit: np.ndarray  # (R,) int32 generations per run (< G where a tolerance stopped it)
    success: bool  # False only when a callback stopped the run
    message: str  # why the run ended
    state: Any = None  # final algorithm state (numpy leaves, leading R axis)
    polish_history: np.ndarray | None = None  # (K,) minimize: best f after each Adam step

    best_x = property(lambda self: self.x, doc="Alias of ``x``.")
    best_f = property(lambda self: self.fun, doc="Alias of ``fun``.")
    evaluations = property(lambda self: self.nfev, doc="Alias of ``nfev``.")


class _Control(NamedTuple):
    """Traced settings of a chunk program."""

    n_active: jax.Array  # () int32, scan steps that run a generation (the rest are skipped)
    tol: jax.Array  # () float32, SciPy's relative tolerance
    atol: jax.Array  # () float32, its absolute tolerance
    start: jax.Array  # () bool, step 0 evaluates the states' population and runs init on it


def _control(n_active: int, tol: float = 0.0, atol: float = 0.0, start: bool = False) -> _Control:
    return _Control(jnp.int32(n_active), jnp.float32(tol), jnp.float32(atol), jnp.bool_(start))


def _call(fn, x: jax.Array) -> jax.Array:
    """``fn`` on the flat ``(R, NP, D)`` population: one call of ``(R NP, D)``, back to (R, NP)."""
    r, n, d = x.shape
    f = jnp.asarray(fn(x.reshape(r * n, d)))
    if f.shape != (r * n,):
        raise ValueError(f"fn must map (M, D) = {(r * n, d)} to (M,), got shape {f.shape}")
    return f.reshape(r, n)


def _generation(algo: Algorithm, fn, states, keys, params, init_keys=None, start=None):
    """One generation of R runs: vmapped ask, ONE call of fn over all runs, vmapped tell.

    With ``init_keys`` (R, 2) and a traced bool ``start``: when ``start``, the same call of fn
    evaluates the states' own population instead and the result is ``init``'s state of it (a
    ``lax.cond`` between init and tell, so neither runs in vain), so that a run's first chunk
    program also starts it (fn is compiled once, not twice).
    """
    gen_keys = jax.vmap(jax.random.fold_in)(keys, states.generation)
    x, asked = jax.vmap(algo.ask, in_axes=(0, 0, None))(gen_keys, states, params)
    if init_keys is not None:
        x = jnp.where(start, states.population, x)
    f = _call(fn, x)
    tell = jax.vmap(algo.tell, in_axes=(0, 0, 0, None))
    if init_keys is None:
        return tell(x, f, asked, params)
    init = jax.vmap(algo.init, in_axes=(0, 0, 0, 0, 0, None))
    return jax.lax.cond(
        start,
        lambda: init(init_keys, x, f, states.lower, states.upper, params),
        lambda: tell(x, f, asked, params),
    )


def converged(fitness: jax.Array, tol, atol) -> jax.Array:
    """SciPy's stopping rule ``std(f) <= atol + tol |mean(f)|`` on the last axis of fitness f."""
    return jnp.std(fitness, axis=-1) <= atol + tol * jnp.abs(jnp.mean(fitness, axis=-1))


def _chunk(
    algo: Algorithm, states, keys, init_keys, fn, params, ctl: _Control, n_gen: int, stopping: bool
):
    """``ctl.n_active <= n_gen`` generations in a while_loop; History (R, n_gen), NaN past it.

    With ``ctl.start``, step 0 is the runs' start instead (:func:`_generation`, ``init_keys``):
    its History entry is that of the initial population, as :func:`run` reports it.
    """

    def body(carry):
        s, best, mean, i = carry
        start = ctl.start & (i == 0)
        new = _generation(algo, fn, s, keys, params, init_keys, start)
        if stopping:  # runs that have converged keep their state
            done = converged(s.fitness, ctl.tol, ctl.atol) & ~start  # (R,)
            new = jax.tree.map(
                lambda a, b: jnp.where(jnp.reshape(done, done.shape + (1,) * (a.ndim - 1)), b, a),
                new,
                s,
            )
        mean = mean.at[:, i].set(jnp.mean(new.fitness, axis=-1))
        return new, best.at[:, i].set(new.best_f), mean, i + 1

    hist = jnp.full((*states.best_f.shape, n_gen), jnp.nan, jnp.float32)
    states, best, mean, _ = jax.lax.while_loop(
        lambda c: c[3] < ctl.n_active, body, (states, hist, hist, jnp.int32(0))
    )
    return states, keys, History(best, mean)


def _seed(algo: Algorithm, keys, population, x0, lower, upper, params, pop_size: int, mode: str):
    """R runs' states with the population drawn (or given) but not yet evaluated (fitness 0,
    ``init`` on it), and the init and loop keys: a chunk program with ``start`` evaluates the
    population and starts the runs (:func:`_generation`)."""
    split = jax.vmap(jax.random.split)(keys)  # (R, 2, 2)
    k_init, k_loop = split[:, 0], split[:, 1]
    if mode != "array":  # else the given (R, NP, D)
        draw = POPULATIONS[mode]
        population = jax.vmap(lambda k: draw(k, lower, upper, pop_size))(k_init)
    if x0 is not None:  # SciPy's x0 replaces member 0
        population = population.at[:, 0].set(x0)
    f = jnp.zeros(population.shape[:2], jnp.float32)
    init = jax.vmap(algo.init, in_axes=(0, 0, 0, None, None, None))
    return init(k_init, population, f, lower, upper, params), k_init, k_loop


#: ``logging.getLogger("bipedjax.optimizers")``: one INFO line when a run starts compiling
#: (``logging.basicConfig(level=logging.INFO)`` shows it; docs/OPTIMIZERS.md).
LOG = logging.getLogger("bipedjax.optimizers")

_RUNS = PartitionSpec("runs")
_REP = PartitionSpec()


def _on_mesh(local, mesh: Mesh | None, n_split: int, *args):
    """``local(*args)``, or its ``shard_map`` over ``mesh`` (the first ``n_split`` args split)."""
    if mesh is None:
        return local(*args)
    specs = (_RUNS,) * n_split + (_REP,) * (len(args) - n_split)
    return jax.shard_map(local, mesh=mesh, in_specs=specs, out_specs=_RUNS, check_vma=False)(*args)


@functools.partial(jax.jit, static_argnames=("algo", "pop_size", "mode", "mesh"))
def _seed_batch(algo, keys, lower, upper, params, population, x0, pop_size, mode, mesh=None):
    local = functools.partial(_seed, algo, pop_size=pop_size, mode=mode)
    return _on_mesh(local, mesh, 3, keys, population, x0, lower, upper, params)


_RAISED = "raised"  # shared instead of a stop where process 0's callback raised


@functools.partial(jax.jit, static_argnames=("algo", "n_gen", "stopping", "mesh"))
def _run_chunk_batch(algo, fn, states, keys, params, ctl, n_gen, stopping, mesh=None, starts=None):
    """The chunk program; ``starts``: the runs' init keys where ``ctl.start`` may be set."""
    local = functools.partial(_chunk, algo, n_gen=n_gen, stopping=stopping)
    return _on_mesh(local, mesh, 3, states, keys, starts, fn, params, ctl)


def _f32(tree):
    return jax.tree.map(lambda v: jnp.asarray(v, jnp.float32), tree)


def init_batch(algo: Algorithm, fn, lower, upper, pop_size: int, keys: jax.Array, params):
    """Start R runs from their seed keys: uniform populations, one call of ``fn``, ``init``.

    Args:
      algo, fn, lower, upper, pop_size, params: as for :func:`run` (NP static).
      keys: (R, 2) uint32, ``jax.random.PRNGKey(seed)`` per run.

    Returns:
      ``(states, loop_keys)`` with a leading R axis; loop_keys go to :func:`run_chunk_batch`.
    """
    lo, hi, params = _f32((lower, upper, params))
    states, starts, loop_keys = _seed_batch(
        algo, keys, lo, hi, params, None, None, pop_size=pop_size, mode="random"
    )
    states, loop_keys, _ = _run_chunk_batch(  # run's start: one step of its chunk program
        algo,
        as_objective(fn),
        states,
        loop_keys,
        params,
        _control(1, start=True),
        1,
        False,
        starts=starts,
    )
    return states, loop_keys


def init_run(algo: Algorithm, fn, lower, upper, pop_size: int, key: jax.Array, params):
    """:func:`init_batch` for one run (key (2,)): ``(state, loop_key)`` without a run axis."""
    out = init_batch(algo, fn, lower, upper, pop_size, jnp.asarray(key)[None], params)
    return jax.tree.map(lambda a: a[0], out)


def run_chunk_batch(
    algo: Algorithm, fn, lower, upper, pop_size: int, states, keys, params, n_gen: int
):
    """Run ``n_gen`` (static) generations of R runs as one compiled loop.

    Args:
      algo, fn, pop_size, params, n_gen: as for :func:`run` (NP as in ``states``).
      lower, upper: (D,) box, written into the states (it may change between chunks).
      states, keys: the runs' states and loop keys (R, 2), as :func:`init_batch` returns them.

    Returns:
      ``(states, keys, History)``, History fields of shape (R, n_gen).
    """
    if states.population.shape[-2] != pop_size:
        raise ValueError(f"pop_size {pop_size} != state population {states.population.shape}")
    lo, hi, params = _f32((lower, upper, params))
    states = states._replace(
        lower=jnp.broadcast_to(lo, states.lower.shape),
        upper=jnp.broadcast_to(hi, states.upper.shape),
    )
    return _run_chunk_batch(  # run's program (it may start runs), never starting here
        algo,
        as_objective(fn),
        states,
        keys,
        params,
        _control(n_gen),
        int(n_gen),
        False,
        starts=keys,
    )


def run_chunk(algo: Algorithm, fn, lower, upper, pop_size: int, state, key, params, n_gen: int):
    """:func:`run_chunk_batch` for one run (no run axis); History fields (n_gen,)."""
    batch = jax.tree.map(lambda a: jnp.asarray(a)[None], (state, key))
    out = run_chunk_batch(algo, fn, lower, upper, pop_size, *batch, params, n_gen)
    return jax.tree.map(lambda a: a[0], out)


def get_algorithm(algo) -> Algorithm:
    """An :class:`Algorithm` from itself or its name in :data:`ALGOS`."""
    if isinstance(algo, Algorithm):
        return algo
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {sorted(ALGOS)}, got {algo!r}")
    return ALGOS[algo]


def make_mesh(devices: int | None = None) -> Mesh | None:
    """The 1-D mesh ``("runs",)`` over the first ``devices`` local devices (None: all) of every
    process, in process order; None for a single device (the plain programs).

    Raises:
      ValueError: ``devices`` is not an integer in [1, number of local devices].
    """
    avail = jax.local_devices()
    n = len(avail) if devices is None else check_int("devices", devices, 1)
    if n > len(avail):
        raise ValueError(
            f"devices must be an integer in [1, {len(avail)}] (the local "
            f"{avail[0].platform} devices), got {n}"
        )
    devs = sorted(jax.devices(), key=lambda d: (d.process_index, d.id))
    devs = [d for _, g in itertools.groupby(devs, lambda d: d.process_index) for d in list(g)[:n]]
    return None if len(devs) == 1 else Mesh(np.array(devs), ("runs",))


def _compile_in_background(lower: Callable) -> concurrent.futures.Future:
    """``lower().compile()`` on a daemon thread: a Future of the compiled program (or its error).

    XLA compiles without the GIL, so the caller's own work (drawing the populations) goes on
    meanwhile; a repeated call finds JAX's trace, lowering and compilation caches (ms).
    """
    future: concurrent.futures.Future = concurrent.futures.Future()

    def work():
        try:
            future.set_result(lower().compile())
        except BaseException as err:  # noqa: BLE001 - delivered to the caller by .result()
            future.set_exception(err)

    threading.Thread(target=work, name="bipedjax-compile", daemon=True).start()
    return future


def make_result(state, history, mean_history, stopped: bool, done: int, generations: int) -> Result:
    """The :class:`Result` of a final state (numpy leaves), its histories and why it ended."""
    early = np.any(state.generation < generations)  # a tolerance froze a run
    message = (
        f"stopped by callback after {done} generations"
        if stopped
        else "converged: std(f) <= atol + tol * |mean(f)|"
        if early
        else f"completed {generations} generations"
    )
    return Result(
        x=state.best_x,
        fun=state.best_f,
        history=np.asarray(history, np.float32),
        mean_history=np.asarray(mean_history, np.float32),
        nfev=state.evaluations,
        nit=state.generation,
        success=not stopped,
        message=message,
        state=state,
    )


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
      algo_name: a name in :data:`ALGOS` ("de", "ede", "shade", "lshade") or an :class:`Algorithm`.
      fn: JAX objective ``(M, D) float32 -> (M,)``, one call per generation on all runs' trials.
      lower, upper: (D,) box, ``lower < upper``.
      pop_size, generations: NP, and G >= 1 generations per run.
      seeds: run r uses ``jax.random.PRNGKey(seeds[r])``.
      params: None (paper defaults), a dict of overrides, or a ``Params``.
      chunk: generations per compiled loop call (results do not depend on it).
      callback: called with a :class:`Progress` after each chunk; True stops the run.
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
    if callback is not None and not callable(callback):
        raise ValueError("callback must be callable or None")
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
    n_pad = 0 if mesh is None else (-n_runs) % mesh.size
    stopping = tol > 0 or atol > 0
    n_gen = min(chunk, generations) + 1  # a fresh run's first chunk also starts it
    t_start = time.perf_counter()

    place, traced = jnp.asarray, (fn, *_f32((lo, hi, params)))
    if mesh is not None:  # every process places its own shards of the same host arrays
        put = lambda spec: (
            lambda a: jax.make_array_from_callback(  # noqa: E731
                np.shape(a), NamedSharding(mesh, spec), lambda i: np.asarray(a)[i]
            )
        )
        place, traced = put(_RUNS), jax.tree.map(put(_REP), traced)
    t_fn, t_lo, t_hi, t_params = traced
    statics = dict(n_gen=n_gen, stopping=stopping, mesh=mesh)
    pad = (
        lambda tree: jax.tree.map(  # noqa: E731 - copies of the last run fill the mesh
            lambda a: place(np.concatenate([a, np.repeat(a[-1:], n_pad, 0)]) if n_pad else a), tree
        )
    )
    keys = pad(np.stack([np.asarray(jax.random.PRNGKey(s)) for s in seeds]))
    t_pop, t_x0 = pad(population), pad(x0)
    seed = lambda k: _seed_batch(  # noqa: E731 - the states before their first evaluation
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

    def lower():
        LOG.info(
            "%s: compiling %d run(s) x NP = %d, D = %d (%d generations a chunk)",
            algo.name,
            n_runs,
            pop_size,
            lo.shape[0],
            n_gen - 1,
        )
        return _run_chunk_batch.lower(
            algo, t_fn, *like, t_params, _control(n_gen, tol, atol), **statics, starts=like[1]
        )

    try:
        # the states (padded runs) and keys the chunk program takes
        like = jax.eval_shape(seed, keys)
        like = (like[0], like[2])
        if mesh is not None:
            like = jax.tree.map(
                lambda a: jax.ShapeDtypeStruct(
                    a.shape, a.dtype, sharding=NamedSharding(mesh, _RUNS)
                ),
                like,
            )
        if source is not None:
            saved = jax.tree.map(
                lambda a: jax.ShapeDtypeStruct((n_runs, *a.shape[1:]), a.dtype), like
            )
            (states, loop_keys, best_h, mean_h), done = _resume(
                source, checkpoint, meta, generations, saved, lo, hi
            )
            states, loop_keys = pad((states, loop_keys))
            starts, fresh = loop_keys, False  # a stand-in: no run starts
        else:  # the first chunk evaluates the population and starts the runs (ctl.start)
            compiling = _compile_in_background(lower)
            try:
                states, starts, loop_keys = seed(keys)
            finally:  # also when the seed raises: a compile thread left running aborts at exit
                compiling.exception()
            done, fresh = 0, True
            best_h = mean_h = np.zeros((n_runs, 0), np.float32)

        stopped = False
        while (
            not stopped
            and done < generations
            and (
                fresh
                or not stopping
                or not bool(
                    np.all(host(converged(states.fitness, np.float32(tol), np.float32(atol))))
                )
            )
        ):
            n = min(n_gen - 1, generations - done)  # generations in this chunk
            t0 = time.perf_counter()
            if compiling is None:  # a resumed run: nothing to overlap
                compiling = _compile_in_background(lower)
            states, loop_keys, h = compiling.result()(
                t_fn,
                states,
                loop_keys,
                t_params,
                _control(n + fresh, tol, atol, fresh),
                starts=starts,
            )
            h = jax.tree.map(lambda a: np.asarray(a)[:n_runs, : n + fresh], host(h))
            dt = time.perf_counter() - t0
            best_h, mean_h = (np.concatenate(a, axis=1) for a in zip((best_h, mean_h), h))
            if fresh and stopping and not np.any(host(states.generation)):
                best_h, mean_h, n = best_h[:, :1], mean_h[:, :1], 0  # all converged at start
            done += n
            if checkpoint is not None:  # a gather: every process
                now = jax.tree.map(lambda a: np.asarray(a)[:n_runs], host((states, loop_keys)))
                if saving:
                    ckpt.save(
                        checkpoint,
                        (*now, best_h, mean_h),
                        dict(meta, done=done, generations=generations),
                    )
            try:
                stopped = callback is not None and bool(
                    callback(
                        Progress(
                            done,
                            generations,
                            h.best_f[:, -1],
                            h.mean_f[:, -1],
                            (n + fresh) * pop_size * n_runs / max(dt, 1e-12),
                            time.perf_counter() - t_start,
                        )
                    )
                )
            except BaseException:  # process 0's raise (Ctrl-C) ends the others' runs too
                distributed.share_json(_RAISED if main else None)
                raise
            stopped = distributed.share_json(stopped if main else None)  # process 0's
            if stopped == _RAISED:
                raise KeyboardInterrupt("process 0's callback raised")
            stopped = bool(stopped)
            fresh = False
    except (
        jax.errors.TracerArrayConversionError,
        jax.errors.ConcretizationTypeError,
        jax.errors.TracerBoolConversionError,
        jax.errors.TracerIntegerConversionError,
    ) as err:
        raise TypeError(
            "fn could not be traced by JAX (it converts its input to NumPy or "
            f"branches on values: {type(err).__name__}); run() needs a JAX function. "
            "For a NumPy objective use minimize(..., jax_fn=False), or the ask/tell "
            "loop in docs/OPTIMIZERS.md"
        ) from err

    states = jax.tree.map(lambda a: np.asarray(a)[:n_runs], host(states))
    return make_result(states, best_h, mean_h, stopped, done, generations)
