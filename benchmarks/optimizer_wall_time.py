"""Optimizer wall time against its peers, side by side in one process (MODEL.md §8 problem).

The problem is the paper's: NP = 50, D = 76, weights in [-20, 20]^76, the biped objective E
(``--accel``, default "fd"). Peers, each given the same generation budget G
(50 + 50 G evaluations):

* ``scipy+numpy``: ``scipy.optimize.differential_evolution`` on the package's NumPy fitness
  (:func:`fitness_numpy` of tests/oracle.py, float64): strategy rand1bin, mutation 0.38,
  recombination 0.88, vectorized=True, updating="deferred", polish=False, tol=0, atol=0,
  init = a (50, 76) uniform array, bounds [-20, 20] (what a SciPy user would write);
* ``scipy+jax``: the same SciPy call driving bipedjax's jitted JAX fitness (the fair peer:
  the difference is the optimizer loop);
* ``evosax_de``: evosax's DifferentialEvolution (elitism off = rand/1, F 0.38, CR 0.88,
  trials clipped to the box) on the JAX fitness, ask / clip / evaluate / tell inside a jitted
  ``lax.scan`` (the evosax way);
* ``evosax_cma``: evosax's ``CMA_ES`` (population 50, step size 5, mean at a uniform point;
  trials clipped to the box for evaluation, a quadratic penalty outside it:
  ``benchmarks/peers.py``), ask / evaluate / tell in a jitted ``lax.scan``;
* ``mutax_de``: ``mutax.differential_evolution`` (SciPy's interface in JAX), rand1bin,
  mutation 0.38, recombination 0.88, deferred, vectorized, no polish, tol 0; its population
  is ``popsize * D``, at least 76 members, so it does 76 evaluations per generation, not 50
  (compare its time per evaluation); it has no callback, so in the race its generation
  count is set from its fixed-budget speed (``benchmarks/peers.py``);
* ``bipedjax de / ede / shade``: ``bipedjax.runner.run``, one run;
* ``bipedjax ede xR``: R runs batched in one program (``--batch-runs``), time per run;
* ``fitness only``: no optimizer, the 1 + G fitness calls alone in a jitted scan (each on a
  shifted, clipped copy of one population). Every peer's time is also given in units of
  it: how much an optimizer costs beyond its fitness calls. It is a reference, not a
  strict floor: XLA compiles each program whole, and an optimizer's program can come in
  slightly under it.

Two comparisons:

1. fixed budget: wall time of G generations, compile excluded (each JAX program is compiled
   and run once first; compile time = first call - median), median of ``--repeats`` with the
   peers interleaved in every repeat, so machine load hits all of them alike
   (``scipy+numpy``: ``--numpy-repeats``); ratios to bipedjax EDE;
2. equal wall clock: every peer runs for ``--race-seconds`` (compiled programs warm) and the
   best E reached is recorded (median over ``--race-seeds``), also the best E when the
   compile time is charged against the budget.

Targets (the issue): bipedjax EDE >= 50x faster than scipy+numpy, >= 2.5x faster than
scipy+jax, no slower than evosax_de. Prints tables; writes JSON (default
``results/bench/optimizer_wall_time.json``).

    python benchmarks/optimizer_wall_time.py [--quick] [--accel fd] [--generations 200]
        [--repeats 5] [--numpy-repeats 3] [--race-seconds 10] [--race-seeds 3] [--out PATH]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from bipedjax.xla_setup import configure_cpu
import bipedjax as bj
from bipedjax import optimizers as opt
from bipedjax import runner

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir, "tests"))
from oracle import fitness_numpy  # noqa: E402  (the NumPy oracle, tests/oracle.py)
from _common import meta, write_json  # noqa: E402
import peers as outside  # noqa: E402  (evosax CMA-ES, mutax DE)

NP, D, BOUND = 50, 76, 20.0
F, CR = 0.38, 0.88
TARGETS = {"scipy+numpy": 50.0, "scipy+jax": 2.5, "evosax_de": 1.0}  # min time ratio peer / EDE
REF = "bipedjax ede"


class Peer:
    """One optimizer set-up: ``fixed(G, seed) -> best_f`` and ``race(seconds, seed) -> trace``."""

    name = ""
    jax_program = True  # compiled: warm up before timing

    def warmup(self, generations):
        self.fixed(generations, 0)

    def fixed(self, generations: int, seed: int) -> float:
        raise NotImplementedError

    def race(self, seconds: float, seed: int) -> list[tuple[float, float]]:
        raise NotImplementedError


# ----------------------------------------------------------------------------- SciPy
class ScipyPeer(Peer):
    def __init__(self, name, func, jax_program):
        self.name, self.func, self.jax_program = name, func, jax_program

    def _solve(self, maxiter, seed, callback=None):
        from scipy.optimize import differential_evolution

        rng = np.random.default_rng(seed)
        init = rng.uniform(-BOUND, BOUND, (NP, D))
        return differential_evolution(
            self.func,
            [(-BOUND, BOUND)] * D,
            strategy="rand1bin",
            maxiter=maxiter,
            mutation=F,
            recombination=CR,
            init=init,
            polish=False,
            tol=0,
            atol=0,
            vectorized=True,
            updating="deferred",
            rng=rng,
            callback=callback,
        )

    def warmup(self, generations):
        if self.jax_program:
            self._solve(1, 0)

    def fixed(self, generations, seed):
        res = self._solve(generations, seed)
        assert res.nit == generations, (res.nit, res.message)
        return float(res.fun)

    def race(self, seconds, seed):
        trace, t0 = [], time.perf_counter()

        def cb(intermediate_result):
            t = time.perf_counter() - t0
            trace.append((t, float(intermediate_result.fun)))
            if t >= seconds:
                raise StopIteration

        self._solve(10**7, seed, cb)
        return trace


# ----------------------------------------------------------------------------- evosax
class EvosaxPeer(Peer):
    name = "evosax_de"

    def __init__(self, fn, chunk):
        from evosax.algorithms import DifferentialEvolution

        es = DifferentialEvolution(population_size=NP, solution=jnp.zeros(D))
        params = es.default_params.replace(
            elitism=False,
            crossover_rate=CR,
            differential_weight=F,
            differential_weight_min=F,
            differential_weight_max=F,
        )
        lo, hi = jnp.full(D, -BOUND), jnp.full(D, BOUND)
        self.chunk = chunk

        @jax.jit
        def init(key):
            k_pop, k_init = jax.random.split(key)
            pop = jax.random.uniform(k_pop, (NP, D), minval=lo, maxval=hi)
            return es.init(k_init, pop, fn(pop), params)

        @jax.jit
        def loop(state, key):
            def body(s, k):
                k_ask, k_tell = jax.random.split(k)
                x, s = es.ask(k_ask, s, params)
                x = jnp.clip(x, lo, hi)
                s, _ = es.tell(k_tell, x, fn(x), s, params)
                return s, None

            s, _ = jax.lax.scan(body, state, jax.random.split(key, chunk))
            return s

        self._init, self._loop = init, loop

    def _start(self, seed):
        key = jax.random.PRNGKey(seed)
        return self._init(key), jax.random.fold_in(key, 1)

    def fixed(self, generations, seed):
        assert generations % self.chunk == 0
        state, key = self._start(seed)
        for i in range(generations // self.chunk):
            state = self._loop(state, jax.random.fold_in(key, i))
        return float(state.best_fitness)

    def race(self, seconds, seed):
        trace, t0 = [], time.perf_counter()
        state, key = self._start(seed)
        i = 0
        while True:
            state = self._loop(state, jax.random.fold_in(key, i))
            best = float(state.best_fitness)
            i += 1
            t = time.perf_counter() - t0
            trace.append((t, best))
            if t >= seconds:
                return trace


class CmaPeer(Peer):
    name = "evosax_cma"

    def __init__(self, fn, chunk):
        self.fn, self.chunk = fn, chunk
        self.lo, self.hi = np.full(D, -BOUND, np.float32), np.full(D, BOUND, np.float32)

    def warmup(self, generations):  # twice: the second call still compiled a program once
        self.fixed(generations, 0)
        self.fixed(generations, 0)

    def fixed(self, generations, seed):
        r = outside.cma_es(
            self.fn,
            self.lo,
            self.hi,
            seeds=[seed],
            pop_size=NP,
            generations=generations,
            chunk=self.chunk,
        )
        return float(r["best_f"][0])

    def race(self, seconds, seed):
        return outside.cma_es(
            self.fn, self.lo, self.hi, seeds=[seed], pop_size=NP, budget_s=seconds, chunk=self.chunk
        )["trace"]


class MutaxPeer(Peer):
    name = "mutax_de"
    evals_per_generation = D  # popsize * D with popsize = 1

    def __init__(self, fn):
        self.fn = fn
        self.lo, self.hi = np.full(D, -BOUND, np.float32), np.full(D, BOUND, np.float32)
        self.per_gen_s = None  # set from the fixed-budget median before the race

    def warmup(self, generations):
        self.fixed(generations, 0)

    def fixed(self, generations, seed):
        r = outside.mutax_de(self.fn, self.lo, self.hi, seeds=[seed], generations=generations)
        return float(r["best_f"][0])

    def race(self, seconds, seed):
        r = outside.mutax_de(
            self.fn,
            self.lo,
            self.hi,
            seeds=[seed],
            budget_s=0.97 * seconds,
            per_gen_s=self.per_gen_s,
        )
        self.race_generations = int(r["generations"][0])
        return [(min(r["wall_s"], seconds), float(r["best_f"][0]))]


# ----------------------------------------------------------------------------- bipedjax
class BipedjaxPeer(Peer):
    def __init__(self, algo, fn, chunk, runs=1):
        self.algo, self.fn, self.chunk, self.runs = algo, fn, chunk, runs
        self.name = f"bipedjax {algo}" + (f" x{runs}" if runs > 1 else "")
        self.lo, self.hi = np.full(D, -BOUND, np.float32), np.full(D, BOUND, np.float32)

    def _seeds(self, seed):
        return [seed * 1000 + r for r in range(self.runs)]

    def fixed(self, generations, seed):
        res = runner.run(
            self.algo,
            self.fn,
            self.lo,
            self.hi,
            pop_size=NP,
            generations=generations,
            seeds=self._seeds(seed),
            chunk=self.chunk,
        )
        return float(np.median(res.best_f))

    def race(self, seconds, seed):
        # The same compiled programs as runner.run (batched over R = 1 runs), chunk by chunk.
        algo = opt.get_algorithm(self.algo)
        params = algo.default_params()
        keys = jnp.stack([jax.random.PRNGKey(s) for s in self._seeds(seed)])
        trace, t0 = [], time.perf_counter()
        states, loop_keys = opt.init_batch(algo, self.fn, self.lo, self.hi, NP, keys, params)
        while True:
            states, loop_keys, _ = opt.run_chunk_batch(
                algo, self.fn, self.lo, self.hi, NP, states, loop_keys, params, self.chunk
            )
            best = float(np.median(np.asarray(states.best_f)))
            t = time.perf_counter() - t0
            trace.append((t, best))
            if t >= seconds:
                return trace


class FitnessOnly(Peer):
    """Not an optimizer: 1 + G fitness calls of NP members in one jitted scan (the reference)."""

    name = "fitness only"

    def __init__(self, fn, chunk):
        self.chunk = chunk

        @jax.jit
        def loop(x0, best):
            def body(b, k):
                x = jnp.clip(x0 + 1e-3 * k, -BOUND, BOUND)  # a new population every call
                return jnp.minimum(b, jnp.min(fn(x))), None

            b, _ = jax.lax.scan(body, best, jnp.arange(chunk, dtype=jnp.float32))
            return b

        self._loop = loop
        self._x0 = jax.random.uniform(jax.random.PRNGKey(0), (NP, D), minval=-BOUND, maxval=BOUND)

    def fixed(self, generations, seed):
        b = jnp.float32(jnp.inf)
        for i in range((generations + 1 + self.chunk - 1) // self.chunk):
            b = self._loop(self._x0 + 1e-2 * i, b)
        return float(b)


def _best_at(trace, seconds, offset=0.0):
    ok = [b for t, b in trace if t + offset <= seconds]
    return min(ok) if ok else float("inf")


def main(argv=None):
    configure_cpu(devices=1)  # single runs against single-threaded peers
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--accel", default="fd", choices=["fd", "ad"])
    ap.add_argument("--generations", type=int, default=200)
    ap.add_argument(
        "--chunk", type=int, default=50, help="generations per compiled call (JAX peers)"
    )
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--numpy-repeats", type=int, default=3)
    ap.add_argument("--race-seconds", type=float, default=10.0)
    ap.add_argument("--race-seeds", type=int, default=3)
    ap.add_argument("--batch-runs", type=int, default=10)
    ap.add_argument("--skip", nargs="*", default=[], help="peer names to leave out")
    ap.add_argument(
        "--quick",
        action="store_true",
        help="smoke run: G=20, 2 repeats, 1 numpy repeat, 2 s race, 1 seed",
    )
    ap.add_argument("--out", default="results/bench/optimizer_wall_time.json")
    args = ap.parse_args(argv)
    if args.quick:
        args.generations, args.chunk, args.repeats, args.numpy_repeats = 20, 10, 2, 1
        args.race_seconds, args.race_seeds, args.batch_runs = 2.0, 1, 4
    if args.generations % args.chunk:
        ap.error("--generations must be a multiple of --chunk")
    cfg = bj.Config(accel=args.accel)
    fn = bj.fitness_fn(cfg)  # one object: every JAX peer compiles it once
    jfit = jax.jit(fn)

    def numpy_func(x):  # scipy vectorized: x (D, S) -> (S,)
        return fitness_numpy(x.T, cfg)

    def jax_func(x):
        return np.asarray(jfit(np.ascontiguousarray(x.T, dtype=np.float32)), dtype=np.float64)

    peers = [
        ScipyPeer("scipy+numpy", numpy_func, False),
        ScipyPeer("scipy+jax", jax_func, True),
        EvosaxPeer(fn, args.chunk),
        CmaPeer(fn, args.chunk),
        MutaxPeer(fn),
    ]
    peers += [BipedjaxPeer(a, fn, args.chunk) for a in ("de", "ede", "shade")]
    if args.batch_runs > 1:
        peers.append(BipedjaxPeer("ede", fn, args.chunk, runs=args.batch_runs))
    peers.append(FitnessOnly(fn, args.chunk))
    peers = [p for p in peers if p.name not in args.skip]
    g = args.generations
    print(
        f"device: {jax.devices()[0].device_kind} ({jax.default_backend()}), {os.cpu_count()} cpus, "
        f"load {os.getloadavg()[0]:.2f}; NP={NP}, D={D}, G={g}, accel={args.accel}",
        flush=True,
    )

    # -------------------------------------------------------------- compile / warm-up
    first = {}
    for p in peers:
        t0 = time.perf_counter()
        p.warmup(g)
        first[p.name] = time.perf_counter() - t0 if p.jax_program else 0.0
        print(f"  warm-up {p.name}: {first[p.name]:.2f} s", flush=True)

    # -------------------------------------------------------------- fixed budget
    times = {p.name: [] for p in peers}
    best = {p.name: [] for p in peers}
    for rep in range(args.repeats):
        for p in peers:
            if p.name == "scipy+numpy" and rep >= args.numpy_repeats:
                continue
            t0 = time.perf_counter()
            b = p.fixed(g, rep + 1)
            times[p.name].append(time.perf_counter() - t0)
            best[p.name].append(b)
        print(f"  repeat {rep + 1}/{args.repeats} done", flush=True)

    rows = []
    for p in peers:
        runs = getattr(p, "runs", 1)
        med = float(np.median(times[p.name])) / runs
        # compile = first call minus one run (for scipy+jax the warm-up is 1 generation).
        if p.name == "scipy+jax":
            comp = first[p.name]
        else:
            comp = max(first[p.name] - med * runs, 0.0) if p.jax_program else 0.0
        npop = getattr(p, "evals_per_generation", NP)
        rows.append(
            {
                "peer": p.name,
                "runs_per_call": runs,
                "generations": g,
                "evaluations": npop + npop * g,
                "median_s_per_run": med,
                "ms_per_generation": 1e3 * med / g,
                "compile_s": comp,
                "us_per_evaluation": 1e6 * med / (npop + npop * g),
                "median_best_f": float(np.median(best[p.name])),
                "best_f": best[p.name],
                "times_s": times[p.name],
            }
        )
    ref = next(r for r in rows if r["peer"] == REF)
    for r in rows:
        r["time_ratio_to_ede"] = r["median_s_per_run"] / ref["median_s_per_run"]
        r["evaluation_time_ratio_to_ede"] = r["us_per_evaluation"] / ref["us_per_evaluation"]
        if r["peer"] == "mutax_de":
            next(p for p in peers if p.name == "mutax_de").per_gen_s = r["median_s_per_run"] / g

    # -------------------------------------------------------------- equal wall clock
    race_rows = []
    if args.race_seconds > 0:
        for p in peers:  # the race's own programs (chunk loops) compiled before any is timed
            if getattr(p, "runs", 1) == 1 and not isinstance(p, FitnessOnly) and p.jax_program:
                for _ in range(2 if isinstance(p, CmaPeer) else 1):
                    p.race(0.0, 0)
        for p in peers:
            if getattr(p, "runs", 1) > 1 or isinstance(p, FitnessOnly):
                continue
            traces = [p.race(args.race_seconds, 100 + s) for s in range(args.race_seeds)]
            comp = next(r["compile_s"] for r in rows if r["peer"] == p.name)
            warm = [_best_at(tr, args.race_seconds) for tr in traces]
            cold = [_best_at(tr, args.race_seconds, comp) for tr in traces]
            if p.name == "mutax_de":  # the same count for every seed (set from its speed)
                gens = [p.race_generations] * len(traces)
            else:
                gens = [
                    len(tr) * (1 if p.name.startswith("scipy") else args.chunk) for tr in traces
                ]
            race_rows.append(
                {
                    "peer": p.name,
                    "seconds": args.race_seconds,
                    "median_best_f": float(np.median(warm)),
                    "best_f": warm,
                    "median_best_f_incl_compile": float(np.median(cold)),
                    "best_f_incl_compile": cold,
                    "generations": gens,
                    "traces": [[list(x) for x in tr] for tr in traces],
                }
            )
            print(f"  race {p.name}: median best {np.median(warm):.4g}", flush=True)
        order = sorted(race_rows, key=lambda r: r["median_best_f"])
        for i, r in enumerate(order):
            r["rank"] = i + 1

    # -------------------------------------------------------------- report
    print(
        f"\nFixed budget: G = {g} generations, {NP + NP * g} evaluations per run; "
        f"median of {args.repeats} repeats (scipy+numpy: {args.numpy_repeats}); compile excluded"
    )
    print(
        f"{'peer':18} {'s/run':>9} {'ms/gen':>8} {'us/eval':>8} {'compile s':>9} {'peer/EDE':>9} "
        f"{'per eval':>9} {'median best E':>14}"
    )
    for r in rows:
        print(
            f"{r['peer']:18} {r['median_s_per_run']:9.3f} {r['ms_per_generation']:8.2f} "
            f"{r['us_per_evaluation']:8.2f} {r['compile_s']:9.2f} {r['time_ratio_to_ede']:9.2f} "
            f"{r['evaluation_time_ratio_to_ede']:9.2f} {r['median_best_f']:14.5g}"
        )
    targets = []
    for peer, need in TARGETS.items():
        r = next((x for x in rows if x["peer"] == peer), None)
        if r is None:
            continue
        speedup = r["time_ratio_to_ede"]
        targets.append(
            {"peer": peer, "speedup_of_ede": speedup, "target": need, "met": speedup >= need}
        )
        print(
            f"target: EDE >= {need:g}x faster than {peer}: measured {speedup:.2f}x -> "
            f"{'met' if speedup >= need else 'NOT met'}"
        )
    floor = next((x for x in rows if x["peer"] == "fitness only"), None)
    units = {}
    if floor is not None:
        for peer in ("scipy+jax", "evosax_de", "evosax_cma", REF):
            r = next((x for x in rows if x["peer"] == peer), None)
            if r is not None:
                units[peer] = r["median_s_per_run"] / floor["median_s_per_run"]
        print(
            "in units of the bare fitness calls ('fitness only'): "
            + ", ".join(f"{k} {v:.2f}" for k, v in units.items())
        )
    if race_rows:
        print(
            f"\nEqual wall clock: {args.race_seconds:g} s per run (programs compiled), "
            f"median over {args.race_seeds} seeds"
        )
        print(
            f"{'peer':18} {'rank':>4} {'generations':>12} {'best E':>12} "
            f"{'best E incl. compile':>21}"
        )
        for r in sorted(race_rows, key=lambda r: r["rank"]):
            print(
                f"{r['peer']:18} {r['rank']:4d} {int(np.median(r['generations'])):12d} "
                f"{r['median_best_f']:12.5g} {r['median_best_f_incl_compile']:21.5g}"
            )
    run_meta = meta(args=vars(args), config=cfg.to_dict(), device_kind=jax.devices()[0].device_kind)
    write_json(
        args.out,
        {
            "meta": run_meta,
            "fixed": rows,
            "targets": targets,
            "in_fitness_units": units,
            "race": race_rows,
        },
    )
    return rows, race_rows


if __name__ == "__main__":
    main()
