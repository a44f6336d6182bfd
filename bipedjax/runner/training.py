"""The runner: R runs of one algorithm on E as one compiled program, an optional Adam polish
of each run's best, the winners re-evaluated by :func:`bipedjax.rollout`, ``results.json`` out.
Errors name parameters, not flags; the format and conventions: docs/CLI.md.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import threading
import time
import zipfile
from typing import Any, Callable

import jax
import numpy as np

from bipedjax import optimizers as opt
from bipedjax.errors import NO_VALUE, ParamError
from bipedjax.memory import check_fits
from bipedjax.model import Config, fitness_fn, rollout
from bipedjax.model.loop import compile_rollout
from bipedjax.optimizers import checkpoint as ckpt
from bipedjax.optimizers.validate import params_to_dict, resolve_params
from bipedjax.runner import files, loop
from bipedjax.runner.job import job
from bipedjax.runner.fingerprint import refuse_other_settings, versions
from bipedjax.runner.machine import machine_info

__all__ = [
    "ALGO_NAMES",
    "DEFAULT_POLISH_STEPS",
    "LOWER",
    "CONFIG_SETTINGS",
    "OPTIMIZER_SETTINGS",
    "RESULTS_FORMAT",
    "UPPER",
    "TrainSpec",
    "check_resume",
    "format_e",
    "make_spec",
    "summarize",
    "train",
]

#: The search box of every weight (MODEL.md §8).
LOWER, UPPER = -20.0, 20.0
#: Optimizer settings users name (a flag, a grid key) -> (the algorithm parameters they set,
#: the algorithms that have them).
OPTIMIZER_SETTINGS = {
    "F": (("f",), ("de",)),
    "CR": (("cr",), ("de",)),
    "f_range": (("f_lo", "f_hi"), ("ede",)),
    "cr_range": (("cr_lo", "cr_hi"), ("ede",)),
    "threshold": (("threshold",), ("ede",)),
}
#: Config fields a run sets by flag (train, reproduce, design) or by grid (sweep).
CONFIG_SETTINGS = ("lam", "h_ref", "accel", "n_samples")
#: Adam steps of "<algo>+adam" when none are given (the polish's own default).
DEFAULT_POLISH_STEPS = opt.polish.DEFAULT_STEPS
#: Every algorithm name :func:`make_spec` takes (``optimizers.ALGO_NAMES``).
ALGO_NAMES = opt.ALGO_NAMES
RESULTS_FORMAT = "bipedjax.results/3"


@dataclasses.dataclass(frozen=True)
class TrainSpec:
    """A training call, validated by :func:`make_spec` (``params``: sorted (name, value) pairs
    of the algorithm's overrides; ``polish_steps``: 0 for a plain algorithm)."""

    algo: str
    runs: int
    generations: int
    pop_size: int
    seed: int
    config: Config
    chunk: int
    devices: int | None
    polish_steps: int
    polish_lr: float
    polish_max_grad_norm: float
    params: tuple[tuple[str, float], ...]

    @property
    def base_algo(self) -> str:
        """The evolutionary algorithm ("de", "ede", "shade")."""
        return self.algo.removesuffix("+adam")

    @property
    def seeds(self) -> list[int]:
        """Run r uses seed + r."""
        return [self.seed + r for r in range(self.runs)]

    def resolved_params(self):
        """The algorithm's ``Params``: its defaults with :attr:`params` applied."""
        return resolve_params(opt.ALGOS[self.base_algo], dict(self.params))

    def polish_record(self, **run: Any) -> dict[str, Any] | None:
        """The polish settings (None for a plain algorithm); with ``run``, a run's polish."""
        if not self.polish_steps:
            return None
        evaluations = {"evaluations": self.polish_steps + 1} if run else {}
        return {
            "method": "adam",
            "steps": self.polish_steps,
            **evaluations,
            "learning_rate": self.polish_lr,
            "max_grad_norm": self.polish_max_grad_norm,
            **run,
        }

    def fingerprint(self) -> dict[str, Any]:
        """What decides the numbers (not the generations, chunk or devices), in the order a
        resume mismatch is named."""
        return files.jsonable(
            {
                "algo": self.algo,
                "config": self.config.to_dict(),
                "params": params_to_dict(self.resolved_params()),
                "polish": self.polish_record(),
                "pop_size": self.pop_size,
                "dim": self.config.dim,
                "lower": LOWER,
                "upper": UPPER,
                "seeds": self.seeds,
                **versions(),
            }
        )


def _int(name: str, value: Any, minimum: int, why: str = "") -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ParamError(name, value, "must be an integer")
    if value < minimum:
        raise ParamError(name, value, f"must be >= {minimum}" + (f" ({why})" if why else ""))
    return int(value)


def _real(name: str, value: Any, positive: bool = False) -> float:
    try:
        if isinstance(value, bool):
            raise TypeError
        v = float(value)
    except (TypeError, ValueError):
        raise ParamError(name, value, "must be a number") from None
    if not math.isfinite(v) or positive and not v > 0:
        raise ParamError(
            name,
            value,
            "must be a finite number" + (" > 0" if math.isfinite(v) else ""),
            shown=str(value),
        )
    return v


def check_params(algo: str, params: dict[str, Any]) -> dict[str, float]:
    """Algorithm ``algo``'s parameters by name, as floats checked against its ranges
    (:func:`bipedjax.optimizers.validate.resolve_params`, the one check).

    Raises:
      ParamError: ``"<name>=<value>: <reason>"``, naming the first bad parameter.
    """
    algorithm = opt.ALGOS[algo]
    for k, v in params.items():  # a run's settings are finite (the library allows inf bounds)
        number = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
        if number and not math.isfinite(v):
            if k in algorithm.default_params()._fields:
                raise ParamError(k, v, "must be a finite number", shown=str(v))
    resolved = params_to_dict(resolve_params(algorithm, params))
    return {k: float(np.asarray(params[k], np.float64)) for k in params if k in resolved}


def make_spec(
    algo: str,
    *,
    runs: int = 1,
    generations: int = 2000,
    pop_size: int = 50,
    seed: int = 0,
    config: Config | None = None,
    chunk: int = 100,
    devices: int | None = None,
    polish_steps: int | None = None,
    polish_lr: float = opt.polish.DEFAULT_LEARNING_RATE,
    polish_max_grad_norm: float = opt.polish.DEFAULT_MAX_GRAD_NORM,
    params: dict[str, Any] | None = None,
) -> TrainSpec:
    """Check every argument of a training call, before anything is compiled.

    Args:
      algo: one of :data:`ALGO_NAMES`.
      runs, generations, pop_size: R >= 1, G >= 1, NP (DE/SHADE >= 4, EDE >= 6).
      seed: run r uses seed + r (all in [0, 2^32)).  config: the model (default ``Config()``).
      chunk: generations per compiled scan.  devices: JAX devices for the runs (None: all).
      polish_steps: Adam steps for "+adam" only (None: :data:`DEFAULT_POLISH_STEPS`).
      polish_lr, polish_max_grad_norm: Adam step size and gradient-clipping norm.
      params: the algorithm's parameters by name (:func:`check_params`).

    Returns:
      A :class:`TrainSpec`.

    Raises:
      ParamError: ``"<parameter>=<value>: <reason>"`` (e.g. ``"pop_size=4: must be >= 6 ..."``).
    """
    if algo not in opt.ALGO_NAMES:
        raise ParamError("algo", algo, f"must be one of {', '.join(opt.ALGO_NAMES)}")
    base = algo.removesuffix("+adam")
    algorithm = opt.ALGOS[base]
    runs = _int("runs", runs, 1)
    generations = _int("generations", generations, 1)
    pop_size = _int("pop_size", pop_size, algorithm.min_pop_size, algorithm.pop_size_reason)
    seed = _int("seed", seed, 0)
    if seed + runs - 1 >= 2**32:
        raise ParamError("seed", seed, f"seed + runs - 1 must be < 2**32 (runs = {runs})")
    chunk = _int("chunk", chunk, 1)
    devices = None if devices is None else _int("devices", devices, 1)
    if devices is not None and devices > jax.local_device_count():
        raise ParamError(
            "devices",
            devices,
            f"only {jax.local_device_count()} local {jax.default_backend()} device(s)",
        )
    if base == algo and polish_steps is not None:
        raise ParamError("polish_steps", polish_steps, f"only for <algo>+adam, not {algo}")
    steps = DEFAULT_POLISH_STEPS if polish_steps is None else polish_steps
    steps = 0 if base == algo else _int("polish_steps", steps, 1)
    polish_lr = _real("polish_lr", polish_lr, positive=True)
    polish_max_grad_norm = _real("polish_max_grad_norm", polish_max_grad_norm, positive=True)
    checked = check_params(base, dict(params or {}))
    config = Config() if config is None else config
    if not isinstance(config, Config):
        raise ParamError("config", config, "must be a bipedjax.Config")
    check_fits(config.dim, config.n_samples, runs=runs, pop_size=pop_size)  # before allocating
    return TrainSpec(
        algo,
        runs,
        generations,
        pop_size,
        seed,
        config,
        chunk,
        devices,
        steps,
        polish_lr,
        polish_max_grad_norm,
        tuple(sorted(checked.items())),
    )


def summarize(values) -> dict[str, Any]:
    """n, finite, best (min), worst (max), mean, sample variance (ddof 1, paper Table 4) of E.

    ``None`` is +inf and makes worst, mean and variance +inf; None where there are too few values.
    """
    v = np.asarray([files.as_float(x) for x in values], np.float64)
    n, fin = v.size, np.isfinite(v)
    return {
        "n": n,
        "finite": int(fin.sum()),
        "best": float(np.min(v)) if n else None,
        "worst": float(np.max(v)) if n else None,
        "mean": None if not n else float(np.mean(v)) if fin.all() else math.inf,
        "variance": None if n < 2 else float(np.var(v, ddof=1)) if fin.all() else math.inf,
    }


def _rollout_terms(w: np.ndarray, config: Config) -> np.ndarray:
    """(E, E1, E2) of one (76,) float32 vector, float32, from its rollout (docs/CLI.md)."""
    r = rollout(w, config)
    return np.array([r.E, r.E1, r.E2], np.float32)


def format_e(x: float) -> str:
    """An E for people: 4 significant digits, ``inf`` for non-finite values."""
    if not math.isfinite(x):
        return "inf"
    return f"{x:.4g}" if abs(x) < 1e5 else f"{x:.3e}"


def check_resume(spec: TrainSpec, checkpoint: str | None, results: str | None) -> int | None:
    """Check, reading only, that the files a resume would continue belong to ``spec``.

    Returns:
      The generations the checkpoint holds (None: no checkpoint, a fresh start).

    Raises:
      ValueError: ``"resume: <file> was made with <setting>=<old>, ..."``, an unreadable
        file, or more generations than asked for.
    """
    done = None
    if checkpoint is not None and os.path.exists(checkpoint):
        try:
            meta = ckpt.load_meta(checkpoint)
            done = int(meta["done"])
        except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile) as e:
            raise ParamError(
                "resume",
                NO_VALUE,
                f"cannot read the checkpoint {checkpoint} ({e}); delete it to start afresh",
            ) from None
        refuse_other_settings(checkpoint, meta.get("fingerprint"), spec.fingerprint())
        if done > spec.generations:
            raise ParamError(
                "resume",
                NO_VALUE,
                f"{checkpoint} holds {done} generations, this run asks for "
                f"generations={spec.generations}; ask for >= {done}",
            )
    if results is not None and os.path.exists(results):
        try:
            saved = files.read_json(results)
        except (OSError, ValueError) as e:
            raise ParamError("resume", NO_VALUE, f"cannot read {results} ({e})") from None
        fingerprint = saved.get("fingerprint") if isinstance(saved, dict) else None
        refuse_other_settings(results, fingerprint, spec.fingerprint())
    return done


def train(
    spec: TrainSpec,
    out_dir: str | os.PathLike | None = None,
    *,
    resume: bool | str = False,
    overwrite: bool = False,
    progress: Callable | None = None,
    log: Callable[[str], Any] | None = None,
    results_name: str = "results.json",
    checkpoint_name: str = "checkpoint.npz",
) -> dict[str, Any]:
    """Run ``spec.runs`` runs of ``spec.algo`` on the biped objective; return results.json.

    Args:
      spec: from :func:`make_spec`.
      out_dir: folder of the two files, a :func:`~bipedjax.runner.job.job` (None: no files,
        no resume).
      resume: continue from the checkpoint in ``out_dir``, bit-identical to one call: True
        (the folder must hold the results or the checkpoint), "auto" (continue what there
        is), False (a fresh start, refused over an earlier run's files).
      overwrite: with ``resume=False``, delete an earlier run's two files first.
      progress: called with an ``optimizers.Progress`` after every chunk (``close()`` at end).
      log: called with one-line messages (compiling, polish results, lock takeovers).
      results_name, checkpoint_name: file names in ``out_dir``.

    Returns:
      The results dict (docs/CLI.md; non-finite numbers as ``inf``, ``null`` in the file).

    Raises:
      ValueError: ``"resume: ..."``, ``"out=...: in use by ..."``, or an earlier run's
        files without ``resume`` or ``overwrite`` (:class:`~bipedjax.runner.job.EarlierRunError`).
      OSError: the files cannot be written (a full disk: ``errno.ENOSPC``).
    """
    state = (results_name, checkpoint_name)
    with job(out_dir, state, resume=resume, overwrite=overwrite, log=log) as folder:
        ck = folder and os.path.join(folder, checkpoint_name)
        results = folder and os.path.join(folder, results_name)
        say = log or (lambda s: None)
        t0 = time.perf_counter()
        config = spec.config
        fn = fitness_fn(config)
        lo, hi = np.full(config.dim, LOWER, np.float32), np.full(config.dim, UPPER, np.float32)
        params = spec.resolved_params()
        done = check_resume(spec, ck, results) if resume else None
        resuming = done is not None
        if done is None or done < spec.generations:
            what = f"continuing from generation {done}" if resuming else "starting"
            say(
                f"{spec.base_algo.upper()}: compiling ({spec.runs} run(s) x NP = {spec.pop_size}, "
                f"{config.accel}), then {what}"
            )

        def warm_up():  # once the optimizer steps (XLA releases the GIL): the winners' rollout
            with contextlib.suppress(Exception):  # the real call that follows raises it
                compile_rollout(config)

        warm = threading.Thread(target=warm_up, daemon=True)

        def report(p):
            if warm.ident is None:
                warm.start()
            return None if progress is None else progress(p)

        try:
            res = loop.run(
                spec.base_algo,
                fn,
                lo,
                hi,
                pop_size=spec.pop_size,
                generations=spec.generations,
                seeds=spec.seeds,
                params=params,
                chunk=spec.chunk,
                callback=report,
                checkpoint=ck,
                resume=resuming,
                devices=spec.devices,
                fingerprint=spec.fingerprint(),
            )
        except (ValueError, EOFError, KeyError, zipfile.BadZipFile) as e:
            if not resuming:
                raise
            raise ParamError("resume", NO_VALUE, f"cannot resume from {ck}: {e}") from None
        finally:
            if hasattr(progress, "close"):
                progress.close()
        t_opt = time.perf_counter()
        if warm.ident is not None:
            warm.join()

        best_x = np.asarray(res.best_x, np.float32)
        runs = []
        polish_s = 0.0
        if spec.polish_steps:  # its first call compiles the gradient of the loop: say so first
            say(
                f"polish: compiling Adam on the gradient ({spec.polish_steps} steps, "
                f"{config.accel}), then each run's best"
            )
        for r, seed in enumerate(spec.seeds):
            w = best_x[r].copy()
            terms = _rollout_terms(w, config)
            if spec.polish_steps:
                tp = time.perf_counter()
                p = opt.polish.adam(
                    fn,
                    w,
                    lo,
                    hi,
                    steps=spec.polish_steps,
                    learning_rate=spec.polish_lr,
                    max_grad_norm=spec.polish_max_grad_norm,
                )
                p_x = np.asarray(p.best_x, np.float32)
                p_terms = _rollout_terms(p_x, config)
                accepted = bool(p_terms[0] < terms[0])
                polish = spec.polish_record(
                    start_fitness=float(terms[0]),
                    polished_fitness=float(p_terms[0]),
                    accepted=accepted,
                    rejected_steps=int(p.rejected),
                    history=np.asarray(p.history, np.float64).tolist(),
                )
                if accepted:
                    w, terms = p_x, p_terms
                polish_s += time.perf_counter() - tp
                say(
                    f"polish run {r + 1}/{spec.runs} (seed {seed}): E "
                    f"{format_e(polish['start_fitness'])} -> {format_e(float(p_terms[0]))} "
                    f"({'accepted' if accepted else 'kept the run best'})"
                )
            runs.append(
                {
                    "seed": seed,
                    "best_fitness": float(terms[0]),
                    "best_weights": w.astype(np.float64).tolist(),
                    "history": np.asarray(res.history[r], np.float64).tolist(),
                    "evaluations": int(res.evaluations[r]),
                    "E1": float(terms[1]),
                    "E2": float(terms[2]),
                    **({"polish": polish} if spec.polish_steps else {}),
                }
            )
        wall = time.perf_counter() - t0

        e = [run["best_fitness"] for run in runs]
        best = int(np.argmin(e))
        summary = {
            **summarize(e),
            "best_run": best + 1,  # 1..R, as people (and design's results) number runs
            "best_index": best,  # into runs
            "wall_s_per_run": wall / spec.runs,
        }
        mesh = opt.make_mesh(spec.devices)
        out = {
            "format": RESULTS_FORMAT,
            "algo": spec.algo,
            "config": config.to_dict(),
            "optimizer": {
                "algo": spec.base_algo,
                "pop_size": spec.pop_size,
                "generations": spec.generations,
                "runs": spec.runs,
                "seed": spec.seed,
                "seeds": spec.seeds,
                "lower": LOWER,
                "upper": UPPER,
                "params": params_to_dict(params),
                "polish": spec.polish_record(),
            },
            "fingerprint": spec.fingerprint(),
            "runs": runs,
            "summary": summary,
            "timing": {
                "wall_s": wall,
                "optimizer_s": t_opt - t0,
                "polish_s": polish_s,
                "resumed": resuming,
                "chunk": spec.chunk,
                "devices": 1 if mesh is None else mesh.size,
                "note": "one batched program for all runs; wall_s includes compilation",
            },
            "machine": machine_info(),
        }
        if results is not None:
            files.atomic_write_json(results, out)
        return out
