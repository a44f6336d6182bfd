"""The generation loop: ``lax.scan`` in chunks, R independent runs as one program, a driver.

Keys (made from seeds only here, at the edge): run r of a batch uses
``jax.random.PRNGKey(seeds[r])``, split once into ``(init_key, loop_key)``; generation g (0-based)
steps with ``fold_in(loop_key, g)``, g read from the state. So everything a run does derives
from its own key and its own state: a batch of R runs reproduces, bit for bit, the single runs
with the same seeds; chunk boundaries and checkpoint/resume cannot change results either.

The batched programs are ``jax.vmap`` over a leading run axis R of the state and keys, with
params and bounds shared (traced, so changing them never recompiles).

Compilation: a fresh :func:`run` compiles the first chunk's program on a second thread while
the init program compiles and runs (both land in jit's cache), once per program
(docs/PERFORMANCE.md).

Histories have G + 1 columns: column 0 after initialisation (the best, and the mean, of the
uniform initial population; that mean is taken on the host), column g after generation g.
Checkpoints keep all columns.

Devices: :func:`run` spreads the run axis over ``devices`` local JAX devices (default: all).
The runs axis of the state and keys is placed with ``NamedSharding(Mesh(devices, ("runs",)),
PartitionSpec("runs"))`` and every program is a ``jax.shard_map`` of the vmapped program over
that mesh, so each device steps its own block of runs with no communication. When R is not a
multiple of the device count the batch is padded with copies of the last run (same seed, so
the same work); the copies' results are dropped and never reach a checkpoint, so checkpoints
do not depend on the device count and a run may resume on another number of devices. Each
device runs the same vmapped program as one device does, on ceil(R / n) runs instead of R,
so results are bit-identical to one device whenever ``fn`` does not depend on the batch
size (the optimizers' own arithmetic does not; tested with ``devices=2`` vs ``1``).
"""

from __future__ import annotations

import functools
import os
import threading
import time
from typing import Any, Callable, NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from jax.sharding import Mesh, NamedSharding, PartitionSpec

from . import checkpoint as ckpt
from . import de, ede, shade
from .base import Algorithm, join_fn, split_fn
from .validate import check_box, check_int, check_pop_size, params_to_dict, resolve_params

ALGOS: dict[str, Algorithm] = {a.name: a for a in (de.ALGORITHM, ede.ALGORITHM, shade.ALGORITHM)}


class History(NamedTuple):
    """Per-generation record of one chunk (a leading R axis when batched)."""

    best_f: jax.Array  # (n_gen,) best fitness after each generation
    mean_f: jax.Array  # (n_gen,) mean population fitness after each generation (+inf if any is)


class Progress(NamedTuple):
    """What :func:`run` passes to ``callback`` after each chunk."""

    generation: int  # generations done
    generations: int  # generations asked for
    best_f: np.ndarray  # (R,) best fitness per run
    mean_f: np.ndarray  # (R,) mean population fitness per run
    evals_per_s: float  # evaluations/s in the last chunk, all runs (1st chunk: incl. compile)
    elapsed_s: float  # wall time of the driver so far


class Result(NamedTuple):
    """Outcome of :func:`run` (leading R axis) or ``minimize`` (no run axis)."""

    best_x: np.ndarray  # (R, D) best point per run
    best_f: np.ndarray  # (R,) its fitness
    history: np.ndarray  # (R, G + 1) best fitness after initialisation and each generation
    mean_history: np.ndarray  # (R, G + 1) mean population fitness, likewise (+inf if any is)
    evaluations: np.ndarray  # (R,) fitness evaluations per run (polish not counted)
    state: Any = None  # final algorithm state (numpy leaves, leading R axis)
    polish_history: np.ndarray | None = None  # (K,) minimize: best f after each Adam step


def _init_one(algo, fn, lower, upper, pop_size, key, params):
    k_init, k_loop = jax.random.split(key)
    return algo.init(k_init, fn, lower, upper, pop_size, params), k_loop


def _chunk_one(algo, fn, lower, upper, state, key, params, n_gen):
    def body(s, _):
        s = algo.step(jax.random.fold_in(key, s.generation), s, fn, lower, upper, params)
        return s, History(s.best_f, jnp.mean(s.fitness))

    state, hist = jax.lax.scan(body, state, None, length=n_gen)
    return state, key, hist


# The compiled programs take the objective as (spec, fn_data) = split_fn(fn): the spec is
# static, the array leaves (bipedjax.fitness_fn's config) are traced arguments.
@functools.partial(jax.jit, static_argnames=("algo", "spec", "pop_size"))
def _init_run(algo, spec, fn_data, lower, upper, pop_size, key, params):
    return _init_one(algo, join_fn(spec, fn_data), lower, upper, pop_size, key, params)


@functools.partial(jax.jit, static_argnames=("algo", "spec", "pop_size"))
def _init_batch(algo, spec, fn_data, lower, upper, pop_size, keys, params):
    fn = join_fn(spec, fn_data)
    return jax.vmap(lambda k: _init_one(algo, fn, lower, upper, pop_size, k, params))(keys)


@functools.partial(jax.jit, static_argnames=("algo", "spec", "pop_size", "n_gen"))
def _run_chunk(algo, spec, fn_data, lower, upper, pop_size, state, key, params, n_gen):
    return _chunk_one(algo, join_fn(spec, fn_data), lower, upper, state, key, params, n_gen)


@functools.partial(jax.jit, static_argnames=("algo", "spec", "pop_size", "n_gen"))
def _run_chunk_batch(algo, spec, fn_data, lower, upper, pop_size, states, keys, params, n_gen):
    fn = join_fn(spec, fn_data)
    one = lambda s, k: _chunk_one(algo, fn, lower, upper, s, k, params, n_gen)  # noqa: E731
    return jax.vmap(one)(states, keys)


_RUNS = PartitionSpec("runs")
_REP = PartitionSpec()


@functools.partial(jax.jit, static_argnames=("algo", "spec", "pop_size", "mesh"))
def _init_sharded(algo, spec, fn_data, lower, upper, pop_size, keys, params, mesh):
    def local(keys, fn_data, lower, upper, params):
        fn = join_fn(spec, fn_data)
        return jax.vmap(lambda k: _init_one(algo, fn, lower, upper, pop_size, k, params))(keys)

    return jax.shard_map(local, mesh=mesh, in_specs=(_RUNS, _REP, _REP, _REP, _REP),
                         out_specs=_RUNS, check_vma=False)(keys, fn_data, lower, upper, params)


@functools.partial(jax.jit, static_argnames=("algo", "spec", "pop_size", "n_gen", "mesh"))
def _run_chunk_sharded(algo, spec, fn_data, lower, upper, pop_size, states, keys, params, n_gen,
                       mesh):
    def local(states, keys, fn_data, lower, upper, params):
        fn = join_fn(spec, fn_data)
        one = lambda s, k: _chunk_one(algo, fn, lower, upper, s, k, params, n_gen)  # noqa: E731
        return jax.vmap(one)(states, keys)

    return jax.shard_map(local, mesh=mesh, in_specs=(_RUNS, _RUNS, _REP, _REP, _REP, _REP),
                         out_specs=_RUNS, check_vma=False)(states, keys, fn_data, lower, upper,
                                                           params)


def _traced_args(lower, upper, params):
    f32 = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
    return f32(lower), f32(upper), jax.tree.map(f32, params)


def init_run(algo: Algorithm, fn, lower, upper, pop_size: int, key: jax.Array, params):
    """Start one run from its seed key.

    Args:
      algo: an :class:`Algorithm` (static).
      fn: ``(NP, D) -> (NP,)`` objective (static; array leaves of a pytree callable are
        traced, see :func:`bipedjax.optimizers.base.split_fn`).
      lower, upper: (D,) box.
      pop_size: NP (static).
      key: ``jax.random.PRNGKey(seed)``, (2,) uint32.
      params: the algorithm's ``Params``.

    Returns:
      ``(state, loop_key)``: the initial state and the key :func:`run_chunk` takes.
    """
    lower, upper, params = _traced_args(lower, upper, params)
    return _init_run(algo, *split_fn(fn), lower, upper, pop_size, key, params)


def init_batch(algo: Algorithm, fn, lower, upper, pop_size: int, keys: jax.Array, params):
    """:func:`init_run` for R runs at once; keys (R, 2) -> (states, loop_keys), leading R."""
    lower, upper, params = _traced_args(lower, upper, params)
    return _init_batch(algo, *split_fn(fn), lower, upper, pop_size, keys, params)


def run_chunk(algo: Algorithm, fn, lower, upper, pop_size: int, state, key, params, n_gen: int):
    """Run ``n_gen`` generations of one run as one ``lax.scan`` (jit; n_gen static).

    Args:
      algo: an :class:`Algorithm` (static).
      fn: ``(NP, D) -> (NP,)`` objective (as in :func:`init_run`).
      lower, upper: (D,) box.
      pop_size: NP (static; must match ``state.population``).
      state: the run's state.
      key: its loop key (from :func:`init_run`); generation g steps with ``fold_in(key, g)``.
      params: the algorithm's ``Params`` (traced).
      n_gen: generations in this chunk (static).

    Returns:
      ``(state, key, History)``, History fields of shape (n_gen,).
    """
    if state.population.shape[-2] != pop_size:
        raise ValueError(f"pop_size {pop_size} != state population {state.population.shape}")
    lower, upper, params = _traced_args(lower, upper, params)
    return _run_chunk(algo, *split_fn(fn), lower, upper, pop_size, state, key, params, n_gen)


def run_chunk_batch(algo: Algorithm, fn, lower, upper, pop_size: int, states, keys, params,
                    n_gen: int):
    """:func:`run_chunk` for R runs as one vmapped program; leading R axis on states/keys."""
    if states.population.shape[-2] != pop_size:
        raise ValueError(f"pop_size {pop_size} != state population {states.population.shape}")
    lower, upper, params = _traced_args(lower, upper, params)
    return _run_chunk_batch(algo, *split_fn(fn), lower, upper, pop_size, states, keys, params,
                            n_gen)


def get_algorithm(algo) -> Algorithm:
    """An :class:`Algorithm` from itself or its name in :data:`ALGOS`."""
    if isinstance(algo, Algorithm):
        return algo
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {sorted(ALGOS)}, got {algo!r}")
    return ALGOS[algo]


def _check_seeds(seeds) -> list[int]:
    seeds = list(seeds) if isinstance(seeds, (list, tuple, range, np.ndarray)) else None
    if not seeds:
        raise ValueError("seeds must be a non-empty list of integers in [0, 2**32)")
    out = [check_int(f"seeds[{i}]", s, 0) for i, s in enumerate(seeds)]
    if max(out) >= 2**32:
        raise ValueError(f"seeds must be integers in [0, 2**32), got {max(out)}")
    return out


def make_mesh(devices: int | None = None) -> Mesh | None:
    """The 1-D mesh ``("runs",)`` over the first ``devices`` local devices (None: all).

    Returns None for a single device (the plain vmapped programs are used).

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
    return None if n == 1 else Mesh(np.array(avail[:n]), ("runs",))


_COMPILED: set = set()  # programs _compile_in_background has compiled (their cache keys)


def _compile_in_background(key, lower: Callable) -> threading.Thread:
    """Start ``lower().compile()`` on a daemon thread and record ``key``; the thread, to join.

    An error there is dropped: the real call compiles again and raises it.
    """

    def work():
        try:
            lower().compile()
        except Exception:  # noqa: BLE001 - reported by the real call
            return
        if len(_COMPILED) > 256:  # keys hold the objective; do not grow without bound
            _COMPILED.clear()
        _COMPILED.add(key)

    thread = threading.Thread(target=work, name="bipedjax-compile", daemon=True)
    thread.start()
    return thread


def _pad_runs(tree, n_pad: int):
    """Append ``n_pad`` copies of the last run along the leading axis (host arrays)."""
    if n_pad == 0:
        return tree
    return jax.tree.map(lambda a: np.concatenate([a, np.repeat(a[-1:], n_pad, 0)]), tree)


def _resume(path, meta, like):
    saved = ckpt.load_meta(path)
    for k, v in meta.items():
        if saved.get(k) != v:
            raise ValueError(
                f"checkpoint {path} has {k}={saved.get(k)!r} but this run has {k}={v!r}; "
                "refusing to resume (delete it or pass resume=False)"
            )
    done = int(saved["done"])
    r = len(meta["seeds"])
    hist = jax.ShapeDtypeStruct((r, done + 1), jnp.float32)
    return ckpt.load(path, (*like, hist, hist)), done


def run(algo_name, fn: Callable, lower, upper, *, pop_size: int, generations: int,
        seeds: Sequence[int], params=None, chunk: int = 100, callback: Callable | None = None,
        checkpoint: str | os.PathLike | None = None, resume: bool = False,
        devices: int | None = None) -> Result:
    """Run ``len(seeds)`` independent minimisations of ``fn`` as one batched program.

    Args:
      algo_name: a name in :data:`ALGOS` ("de", "ede", "shade") or an :class:`Algorithm`.
      fn: objective ``(NP, D) float32 -> (NP,) float32`` (vmapped over runs; static, except
        the array leaves of a pytree callable such as :func:`bipedjax.fitness_fn`'s, which
        are traced arguments).
      lower, upper: (D,) box, ``lower < upper``.
      pop_size: NP.
      generations: G >= 1, generations per run.
      seeds: run r uses ``jax.random.PRNGKey(seeds[r])``.
      params: None (paper defaults), a dict of overrides, or a ``Params``.
      chunk: generations per compiled ``lax.scan`` call (results do not depend on it).
      callback: called with a :class:`Progress` after each chunk.
      checkpoint: path of an ``.npz`` (re)written atomically after each chunk: state, loop
        keys and history of all runs, plus JSON metadata. Temporary files a killed writer
        left beside it are removed first.
      resume: continue from ``checkpoint`` if it exists (its metadata must match this call:
        algo, pop_size, D, seeds, generations, params, bounds); otherwise start afresh.
      devices: number of local JAX devices the runs are spread over (None: all of them).
        Results do not depend on it (see the module docstring; R is padded to a multiple).

    Returns:
      :class:`Result` with a leading run axis R = len(seeds); ``history`` and
      ``mean_history`` have G + 1 columns (after initialisation, then each generation).
    """
    algo = get_algorithm(algo_name)
    lo, hi = check_box(lower, upper)
    pop_size = check_pop_size(algo, pop_size)
    generations = check_int("generations", generations, 1)
    chunk = check_int("chunk", chunk, 1)
    seeds = _check_seeds(seeds)
    params = resolve_params(algo, params)
    mesh = make_mesh(devices)
    meta = dict(format=2, algo=algo.name, pop_size=pop_size, dim=int(lo.shape[0]), seeds=seeds,
                generations=generations, params=params_to_dict(params), lower=lo.tolist(),
                upper=hi.tolist())
    n_runs = len(seeds)
    n_dev = 1 if mesh is None else mesh.size
    n_pad = (-n_runs) % n_dev
    lo, hi = jnp.asarray(lo), jnp.asarray(hi)
    t_start = time.perf_counter()

    spec, fn_data = split_fn(fn)
    traced = (fn_data, *_traced_args(lo, hi, params))
    if mesh is None:
        place = jnp.asarray
        chunk_program = _run_chunk_batch
        t_data, t_lo, t_hi, t_params = traced
        chunk_args = lambda s, k, n: (  # noqa: E731
            algo, spec, t_data, t_lo, t_hi, pop_size, s, k, t_params, n)
        init = lambda k: _init_batch(algo, spec, t_data, t_lo, t_hi, pop_size, k, t_params)  # noqa: E731
        abstract = lambda tree: tree  # noqa: E731
    else:
        runs_sharding = NamedSharding(mesh, _RUNS)
        place = functools.partial(jax.device_put, device=runs_sharding)
        chunk_program = _run_chunk_sharded
        t_data, t_lo, t_hi, t_params = jax.device_put(traced, NamedSharding(mesh, _REP))
        chunk_args = lambda s, k, n: (  # noqa: E731
            algo, spec, t_data, t_lo, t_hi, pop_size, s, k, t_params, n, mesh)
        init = lambda k: _init_sharded(algo, spec, t_data, t_lo, t_hi, pop_size, k, t_params,  # noqa: E731
                                       mesh)
        abstract = lambda tree: jax.tree.map(  # noqa: E731
            lambda a: jax.ShapeDtypeStruct(a.shape, a.dtype, sharding=runs_sharding), tree)
    step = lambda s, k, n: chunk_program(*chunk_args(s, k, n))  # noqa: E731

    if checkpoint is not None:
        ckpt.remove_stale_temporaries(checkpoint)
    seed_keys = np.stack([np.asarray(jax.random.PRNGKey(s)) for s in seeds])
    if resume and checkpoint is not None and os.path.exists(checkpoint):
        like = jax.eval_shape(lambda k: init_batch(algo, fn, lo, hi, pop_size, k, params),
                              jnp.asarray(seed_keys))
        (states, loop_keys, best_h, mean_h), done = _resume(checkpoint, meta, like)
        states, loop_keys = jax.tree.map(place, _pad_runs((states, loop_keys), n_pad))
    else:
        keys = place(_pad_runs(seed_keys, n_pad))
        # compile the first chunk's program on another thread while init compiles and runs
        # (jit's cache is shared, so the first step call finds it compiled)
        n_first = min(chunk, generations)
        program = (chunk_program, algo, spec, pop_size, n_first, mesh, keys.shape, lo.shape,
                   tuple((a.shape, a.dtype) for a in jax.tree.leaves(t_data)))
        compiling = None
        if program not in _COMPILED:  # (eval_shape and lowering cost ms per call)
            like = abstract(jax.eval_shape(init, keys))
            compiling = _compile_in_background(
                program, lambda: chunk_program.lower(*chunk_args(*like, n_first)))
        states, loop_keys = init(keys)
        done = 0
        first = jax.device_get(states.fitness)[:n_runs]
        best_h = np.asarray(jax.device_get(states.best_f))[:n_runs, None]
        mean_h = np.mean(first, axis=1, dtype=np.float32)[:, None]
        if compiling is not None:
            compiling.join()

    while done < generations:
        n = min(chunk, generations - done)
        t0 = time.perf_counter()
        states, loop_keys, h = step(states, loop_keys, n)
        h = jax.tree.map(lambda a: np.asarray(a)[:n_runs], jax.device_get(h))
        dt = time.perf_counter() - t0
        best_h = np.concatenate([best_h, h.best_f], axis=1)
        mean_h = np.concatenate([mean_h, h.mean_f], axis=1)
        done += n
        if checkpoint is not None:
            host = jax.tree.map(lambda a: np.asarray(a)[:n_runs],
                                jax.device_get((states, loop_keys)))
            ckpt.save(checkpoint, (*host, best_h, mean_h), dict(meta, done=done))
        if callback is not None:
            callback(Progress(done, generations, h.best_f[:, -1], h.mean_f[:, -1],
                              n * pop_size * n_runs / max(dt, 1e-12),
                              time.perf_counter() - t_start))

    states = jax.tree.map(lambda a: np.asarray(a)[:n_runs], jax.device_get(states))
    return Result(best_x=states.best_x, best_f=states.best_f, history=best_h,
                  mean_history=mean_h, evaluations=states.evaluations, state=states)
