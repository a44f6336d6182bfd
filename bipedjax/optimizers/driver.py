"""The compiled programs of R runs at once: ``vmap(ask)``, ONE call ``fn(x.reshape(R * NP, D))``,
``vmap(tell)``, a chunk of generations in one ``while_loop``, the runs axis sharded over devices
and processes; :func:`chunks`, the run's chunks one after the other. ``minimize`` drives them for
one run; the runner's ``run`` (:mod:`bipedjax.runner.loop`) for R runs with checkpoints, resume
and several processes. Keys, chunks, histories, devices and processes: docs/OPTIMIZERS.md.
"""

from __future__ import annotations

import functools
import itertools
import logging
import time
from typing import Any, Callable, Iterator, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, PartitionSpec

from . import de, ede, lshade, shade
from .base import POPULATIONS, Algorithm, as_objective
from .validate import check_int

__all__ = [
    "ALGOS",
    "LOG",
    "REPLICATED",
    "RUNS",
    "TRACER_ERRORS",
    "Chunk",
    "Control",
    "History",
    "Progress",
    "Result",
    "as_f32",
    "chunk_program",
    "chunk_statics",
    "chunks",
    "control",
    "converged",
    "get_algorithm",
    "init_batch",
    "init_run",
    "make_mesh",
    "make_result",
    "not_traceable",
    "run_chunk",
    "run_chunk_batch",
    "seed_program",
]

#: ``logging.getLogger("bipedjax.optimizers")``: one INFO line when a run starts compiling
#: (``logging.basicConfig(level=logging.INFO)`` shows it; docs/OPTIMIZERS.md).
LOG = logging.getLogger("bipedjax.optimizers")

ALGOS: dict[str, Algorithm] = {
    a.name: a for a in (de.ALGORITHM, ede.ALGORITHM, shade.ALGORITHM, lshade.ALGORITHM)
}


class History(NamedTuple):
    """Per-generation record of one chunk (a leading R axis when batched)."""

    best_f: jax.Array  # (n_gen,) best fitness after each generation
    mean_f: jax.Array  # (n_gen,) mean population fitness after each generation (+inf if any is)


class Result(NamedTuple):
    """Outcome of ``runner.run`` (leading R axis) or ``minimize`` (no run axis), SciPy's names."""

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


class Progress(NamedTuple):
    """What ``minimize`` and ``run`` pass to ``callback`` after each chunk (return True to stop)."""

    generation: int  # generations done
    generations: int  # generations asked for
    best_f: np.ndarray  # (R,) best fitness per run
    mean_f: np.ndarray  # (R,) mean population fitness per run
    evals_per_s: float  # evaluations/s in the last chunk, all runs (1st chunk: incl. compile)
    elapsed_s: float  # wall time of the driver so far


class Control(NamedTuple):
    """Traced settings of a chunk program."""

    n_active: jax.Array  # () int32, scan steps that run a generation (the rest are skipped)
    tol: jax.Array  # () float32, SciPy's relative tolerance
    atol: jax.Array  # () float32, its absolute tolerance
    start: jax.Array  # () bool, step 0 evaluates the states' population and runs init on it


def control(n_active: int, tol: float = 0.0, atol: float = 0.0, start: bool = False) -> Control:
    """A chunk call's traced :class:`Control` (changing it never recompiles the program)."""
    return Control(jnp.int32(n_active), jnp.float32(tol), jnp.float32(atol), jnp.bool_(start))


def _generation(algo: Algorithm, fn, keys, params, init_keys, ctl: Control, stopping: bool, carry):
    """One generation of R runs, the while body of :func:`_chunk`: vmapped ask, ONE call of fn
    over all runs (the flat ``(R NP, D)`` population), vmapped tell; its History entries.

    ``carry``: (states, best, mean, i). At step 0 with ``ctl.start``, the same call of fn
    evaluates the states' own population instead and the result is ``init``'s state of it
    (``init_keys`` (R, 2); a ``lax.cond`` between init and tell, so neither runs in vain), so
    that a run's first chunk program also starts it (fn is compiled once, not twice). With
    ``stopping``, runs that have converged keep their state.
    """
    states, best, mean, i = carry
    start = ctl.start & (i == 0)
    gen_keys = jax.vmap(jax.random.fold_in)(keys, states.generation)
    x, asked = jax.vmap(algo.ask, in_axes=(0, 0, None))(gen_keys, states, params)
    x = jnp.where(start, states.population, x)
    r, n, d = x.shape
    f = jnp.asarray(fn(x.reshape(r * n, d)))
    if f.shape != (r * n,):
        raise ValueError(f"fn must map (M, D) = {(r * n, d)} to (M,), got shape {f.shape}")
    f = f.reshape(r, n)
    init = jax.vmap(algo.init, in_axes=(0, 0, 0, 0, 0, None))
    new = jax.lax.cond(
        start,
        lambda: init(init_keys, x, f, states.lower, states.upper, params),
        lambda: jax.vmap(algo.tell, in_axes=(0, 0, 0, None))(x, f, asked, params),
    )
    if stopping:
        done = converged(states.fitness, ctl.tol, ctl.atol) & ~start  # (R,)
        new = jax.tree.map(
            lambda a, b: jnp.where(jnp.reshape(done, done.shape + (1,) * (a.ndim - 1)), b, a),
            new,
            states,
        )
    mean = mean.at[:, i].set(jnp.mean(new.fitness, axis=-1))
    return new, best.at[:, i].set(new.best_f), mean, i + 1


def converged(fitness: jax.Array, tol, atol) -> jax.Array:
    """SciPy's stopping rule ``std(f) <= atol + tol |mean(f)|`` on the last axis of fitness f."""
    return jnp.std(fitness, axis=-1) <= atol + tol * jnp.abs(jnp.mean(fitness, axis=-1))


def _chunk(
    algo: Algorithm, fn, states, keys, params, ctl: Control, starts, *, n_gen: int, stopping: bool
):
    """``ctl.n_active <= n_gen`` generations of R runs in a while_loop, the body of
    :func:`chunk_program`: their states, keys and History (R, n_gen), NaN past it.

    With ``ctl.start``, step 0 is the runs' start instead (:func:`_generation`; ``starts``: the
    runs' init keys): its History entry is that of the initial population, as :func:`run`
    reports it.
    """
    body = functools.partial(_generation, algo, fn, keys, params, starts, ctl, stopping)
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


#: The runs axis split over the mesh ``("runs",)``; everything else replicated.
RUNS = PartitionSpec("runs")
REPLICATED = PartitionSpec()


def _on_mesh(local, mesh: Mesh | None, split: tuple[bool, ...]):
    """``local``, or its ``shard_map`` over ``mesh`` (the args where ``split`` is True split by
    runs, the others replicated)."""
    if mesh is None:
        return local
    specs = tuple(RUNS if s else REPLICATED for s in split)
    return jax.shard_map(local, mesh=mesh, in_specs=specs, out_specs=RUNS, check_vma=False)


@functools.partial(jax.jit, static_argnames=("algo", "pop_size", "mode", "mesh"))
def seed_program(algo, keys, lower, upper, params, population, x0, pop_size, mode, mesh=None):
    """:func:`_seed` compiled (on ``mesh``: split by runs): the (R, 2) seed keys' states before
    their first evaluation, their init keys and their loop keys."""
    local = functools.partial(_seed, algo, pop_size=pop_size, mode=mode)
    split = (True, True, True, False, False, False)
    return _on_mesh(local, mesh, split)(keys, population, x0, lower, upper, params)


def chunk_program(algo: Algorithm, n_gen: int, stopping: bool, mesh: Mesh | None = None):
    """:func:`_chunk` compiled (on ``mesh``: split by runs), the program every chunk of a run
    calls: ``program(fn, states, keys, params, ctl, starts)``, ``starts`` the runs' init keys
    where ``ctl.start`` may be set. One per static setting (cached, as ``jax.jit`` caches its
    static arguments), so a later run of the same shapes finds it compiled."""
    return _chunk_program(algo, int(n_gen), bool(stopping), mesh)


@functools.cache
def _chunk_program(algo: Algorithm, n_gen: int, stopping: bool, mesh: Mesh | None):
    local = functools.partial(_chunk, algo, n_gen=n_gen, stopping=stopping)
    return jax.jit(_on_mesh(local, mesh, (False, True, True, False, False, True)))


def chunk_statics(chunk: int, generations: int, tol: float, atol: float) -> dict:
    """The static settings of a run's :func:`chunk_program`: ``n_gen``, one more step than a
    chunk's generations (a fresh run's first chunk also starts it), and ``stopping`` (a
    tolerance is set, so converged runs keep their state)."""
    return dict(n_gen=min(chunk, generations) + 1, stopping=tol > 0 or atol > 0)


class Chunk(NamedTuple):
    """What :func:`chunks` yields after each chunk of a run."""

    states: Any  # the runs' states after it (padded runs included, where they are placed)
    keys: jax.Array  # their loop keys
    best: np.ndarray  # (R, done + 1) best fitness after the start and each generation so far
    mean: np.ndarray  # (R, done + 1) mean population fitness, likewise
    done: int  # generations done
    evaluated: int  # generations it evaluated (a fresh run's first chunk: its start too)
    seconds: float  # its wall time, s

    def progress(self, generations: int, pop_size: int, t_start: float) -> Progress:
        """The callback's :class:`Progress` after this chunk (``t_start``: perf_counter, s)."""
        n_runs = self.best.shape[0]
        return Progress(
            self.done,
            generations,
            self.best[:, -1],
            self.mean[:, -1],
            self.evaluated * pop_size * n_runs / max(self.seconds, 1e-12),
            time.perf_counter() - t_start,
        )


def chunks(
    program: Callable,
    fn,
    states,
    keys,
    params,
    history: tuple[np.ndarray, np.ndarray],
    done: int,
    *,
    starts,
    generations: int,
    n_gen: int,
    tol: float,
    atol: float,
    host: Callable = jax.device_get,
) -> Iterator[Chunk]:
    """A run's chunks of ``program`` until ``generations`` are done or every run has converged.

    Args:
      program: ``(fn, states, keys, params, ctl, starts) -> (states, keys, History)``, the
        :func:`chunk_program` of ``n_gen`` steps (or its compiled form).
      fn, states, keys, params, starts: its traced arguments (a fresh run: ``seed_program``'s).
      history: the (R, done + 1) best and mean so far; (R, 0) for a fresh run, whose first
        chunk also starts the runs.
      done: generations done; ``generations``: G; ``n_gen``: one more than a chunk's generations.
      tol, atol: the stopping rule of :func:`converged` (both 0: never).
      host: the arrays to the host (several processes: their gather).

    Yields:
      :class:`Chunk` after each chunk; the caller may stop by leaving the loop.
    """
    best, mean = history
    n_runs, fresh, stopping = best.shape[0], best.shape[1] == 0, tol > 0 or atol > 0
    while done < generations and (
        fresh
        or not stopping
        or not bool(np.all(host(converged(states.fitness, np.float32(tol), np.float32(atol)))))
    ):
        n = min(n_gen - 1, generations - done)  # generations in this chunk
        t0 = time.perf_counter()
        ctl = control(n + fresh, tol, atol, fresh)
        states, keys, h = program(fn, states, keys, params, ctl, starts)
        h = jax.tree.map(lambda a: np.asarray(a)[:n_runs, : n + fresh], host(h))
        seconds = time.perf_counter() - t0
        best, mean = (np.concatenate(a, axis=1) for a in zip((best, mean), h))
        if fresh and stopping and not np.any(host(states.generation)):
            best, mean, n = best[:, :1], mean[:, :1], 0  # all converged at start
        done += n
        yield Chunk(states, keys, best, mean, done, n + fresh, seconds)
        fresh = False


#: What tracing a function JAX cannot trace raises.
TRACER_ERRORS = (
    jax.errors.TracerArrayConversionError,
    jax.errors.ConcretizationTypeError,
    jax.errors.TracerBoolConversionError,
    jax.errors.TracerIntegerConversionError,
)


def not_traceable(err: Exception, who: str) -> TypeError:
    """The TypeError for a tracer error ``err`` of ``fn`` in ``who`` ("run()", ...)."""
    return TypeError(
        "fn could not be traced by JAX (it converts its input to NumPy or "
        f"branches on values: {type(err).__name__}); {who} needs a JAX function. "
        "For a NumPy objective use minimize(..., jax_fn=False), or the ask/tell "
        "loop in docs/OPTIMIZERS.md"
    )


def as_f32(tree):
    """Every leaf of ``tree`` as a float32 array (the programs' traced box and parameters)."""
    return jax.tree.map(lambda v: jnp.asarray(v, jnp.float32), tree)


def init_batch(algo: Algorithm, fn, lower, upper, pop_size: int, keys: jax.Array, params):
    """Start R runs from their seed keys: uniform populations, one call of ``fn``, ``init``.

    Args:
      algo, fn, lower, upper, pop_size, params: as for ``runner.run`` (NP static).
      keys: (R, 2) uint32, ``jax.random.PRNGKey(seed)`` per run.

    Returns:
      ``(states, loop_keys)`` with a leading R axis; loop_keys go to :func:`run_chunk_batch`.
    """
    lo, hi, params = as_f32((lower, upper, params))
    states, starts, loop_keys = seed_program(
        algo, keys, lo, hi, params, None, None, pop_size=pop_size, mode="random"
    )
    start = chunk_program(algo, n_gen=1, stopping=False)  # run's start: one step of it
    states, loop_keys, _ = start(
        as_objective(fn), states, loop_keys, params, control(1, start=True), starts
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
      algo, fn, pop_size, params, n_gen: as for ``runner.run`` (NP as in ``states``).
      lower, upper: (D,) box, written into the states (it may change between chunks).
      states, keys: the runs' states and loop keys (R, 2), as :func:`init_batch` returns them.

    Returns:
      ``(states, keys, History)``, History fields of shape (R, n_gen).
    """
    if states.population.shape[-2] != pop_size:
        raise ValueError(f"pop_size {pop_size} != state population {states.population.shape}")
    lo, hi, params = as_f32((lower, upper, params))
    states = states._replace(
        lower=jnp.broadcast_to(lo, states.lower.shape),
        upper=jnp.broadcast_to(hi, states.upper.shape),
    )
    program = chunk_program(algo, n_gen, stopping=False)  # never starting here
    return program(as_objective(fn), states, keys, params, control(n_gen), keys)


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
