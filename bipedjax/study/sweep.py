"""A parameter sweep: algorithms x optimizer parameters x config values x seeds, one table.

A grid (TOML or JSON, keys :data:`GRID_KEYS`; docs/CLI.md, "sweep", has an example) gives
each key one value or a list; the sweep is their cross product, every optimizer parameter
crossed only with the algorithms that have it. :func:`plan` checks every setting before
anything is compiled; :func:`sweep` runs each as one :func:`bipedjax.runner.train` into
``out/runs/<setting>/`` (settings differing only in traced values share a program:
:func:`programs`) and writes ``out/sweep.csv``, ``sweep.md`` and ``sweep.json``: per setting
the median, best, worst and IQR of the runs' E and the walk card of its best gait
(:func:`bipedjax.study.walk.walk_card`, ``simulate=False``). Resumable; with several JAX
processes (:mod:`bipedjax.runner.distributed`) every process runs it, SPMD, process 0 in
``out`` and the others in copies of it (docs/SCALING.md), bit-identically.
"""

from __future__ import annotations

import itertools
import math
import os
import time
from typing import Any, Callable, NamedTuple

import numpy as np

from bipedjax.model import Config
from bipedjax.runner import files
from bipedjax.runner.config_file import read_table
from bipedjax.runner.job import job
from bipedjax.runner.training import (
    ALGO_NAMES,
    CONFIG_SETTINGS as CONFIG_KEYS,
    OPTIMIZER_SETTINGS as OPT_KEYS,
    TrainSpec,
    check_params,
    check_resume,
    format_e,
    make_spec,
    summarize,
    train,
)
from bipedjax.study._common import best_weights, complete, csv_text, energies

__all__ = [
    "GRID_KEYS",
    "STATE_FILES",
    "Setting",
    "load_grid",
    "plan",
    "programs",
    "sweep",
    "table",
]

#: The sweep's state in its folder (:func:`bipedjax.runner.job.job`): the table and the
#: settings' trainings.
STATE_FILES = ("sweep.json", "runs")

#: Keys that take one value (not a list).
SCALAR_KEYS = ("runs", "seed", "generations", "polish_steps")
#: Every key of a grid.
GRID_KEYS = ("algo", *OPT_KEYS, "pop_size", *CONFIG_KEYS, *SCALAR_KEYS)
_PAIRS = ("f_range", "cr_range")
_REQUIRED = ("algo", "runs", "generations")
_COLUMNS = ("algo", *OPT_KEYS, "pop_size", *CONFIG_KEYS)


class Setting(NamedTuple):
    """One point of the grid."""

    name: str  # folder name under out/runs, e.g. "de_F0.5_CR0.88_NP50"
    values: dict  # its grid values (only the keys that apply to its algorithm)
    spec: TrainSpec


def load_grid(path: str | os.PathLike) -> dict[str, Any]:
    """The grid in a ``.toml`` or ``.json`` file, as a dict (not yet checked: :func:`plan`).

    Raises:
      ValueError: ``"<path>: ..."`` for a missing or unreadable file or bad TOML/JSON.
    """
    grid = read_table(os.fspath(path))
    if not isinstance(grid, dict):
        raise ValueError(f"{os.fspath(path)}: must be a table of grid keys")
    return grid


def _axis(key: str, value: Any) -> list:
    """The values of one grid key (a scalar or a one-pair range is one value)."""
    if key in _PAIRS and not (
        isinstance(value, list) and value and all(isinstance(v, list) for v in value)
    ):
        return [value]
    return value if isinstance(value, list) else [value]


def _name_part(v: Any) -> str:
    """A grid value in a folder name: ``%g`` where that is exact (today's names), else every
    digit (``repr``), so that distinct values never share a folder."""
    if isinstance(v, (list, tuple)):
        return "-".join(_name_part(x) for x in v)
    if isinstance(v, float):
        short = f"{v:g}"
        return short if float(short) == v else repr(v)
    return str(v)


def _fmt(v: Any) -> str:
    if isinstance(v, (list, tuple)):
        return "-".join(_fmt(x) for x in v)
    return f"{v:g}" if isinstance(v, float) else str(v)


def plan(
    grid: dict[str, Any], *, source: str = "grid", chunk: int = 100, devices: int | None = None
) -> list[Setting]:
    """Every setting of ``grid``, each checked as :func:`~bipedjax.runner.make_spec` checks.

    Args:
      grid: keys of :data:`GRID_KEYS` (see the module docstring).
      source: what error messages call the grid (its file name).
      chunk, devices: as for :func:`~bipedjax.runner.make_spec` (results do not depend on them).

    Raises:
      ValueError: ``"<source>: <key> = <value>: <reason>; ..."`` naming every unknown key,
        empty list, missing key and out-of-range value, before anything is compiled.
    """

    def fail():
        return ValueError(f"{source}: " + "; ".join(_grid_words(e) for e in errors))

    errors = []
    unknown = [k for k in grid if k not in GRID_KEYS]
    if unknown:
        errors.append(
            f"unknown key(s) {', '.join(repr(k) for k in unknown)} (allowed: "
            f"{', '.join(GRID_KEYS)})"
        )
    errors += [f"{k}: missing" for k in _REQUIRED if k not in grid]
    errors += [
        f"{k} = {grid[k]!r}: one value, not a list"
        for k in SCALAR_KEYS
        if isinstance(grid.get(k), list)
    ]
    axes = {k: _axis(k, v) for k, v in grid.items() if k in GRID_KEYS and k not in SCALAR_KEYS}
    errors += [f"{k} = []: an empty list" for k, v in axes.items() if not v]
    algos = axes.get("algo", [])
    errors += [
        f"algo = {a!r}: must be one of {', '.join(ALGO_NAMES)}"
        for a in algos
        if a not in ALGO_NAMES
    ]
    bases = {a.removesuffix("+adam") for a in algos if a in ALGO_NAMES}
    for k, (_, owners) in OPT_KEYS.items():
        if k in axes and bases and not bases & set(owners):
            errors.append(
                f"{k}: only for {'/'.join(o.upper() for o in owners)}, not "
                f"{', '.join(sorted(algos))}"
            )
    errors += [
        f"{k} = {v!r}: must be a [lo, hi] pair"
        for k in _PAIRS
        for v in axes.get(k, [])
        if not (isinstance(v, list) and len(v) == 2)
    ]
    if len(errors) > bool(unknown):  # an unknown key alone does not stop the value checks
        raise fail()
    for k, vals in axes.items():  # each value on its own, so that every bad one is named
        for v in vals:
            try:
                if k in CONFIG_KEYS:
                    Config().replace(**{k: v})
                elif k in OPT_KEYS:
                    names, owners = OPT_KEYS[k]
                    check_params(owners[0], dict(zip(names, v if isinstance(v, list) else [v])))
            except ValueError as e:
                errors.append(str(e).removeprefix("Config."))
    if errors:
        raise fail()

    scalars = {k: grid[k] for k in SCALAR_KEYS if k in grid}
    settings: dict[str, Setting] = {}  # by name: the first of equal names
    for algo in algos:
        base = algo.removesuffix("+adam")
        keys = [k for k in _COLUMNS if k in axes and (k not in OPT_KEYS or base in OPT_KEYS[k][1])]
        lists = [[algo] if k == "algo" else axes[k] for k in keys]
        for combo in itertools.product(*lists):
            values = dict(zip(keys, combo))
            try:
                spec = _spec(values, scalars, chunk, devices)
            except ValueError as e:
                msg = str(e).removeprefix("Config.")
                if msg not in errors:
                    errors.append(msg)
                continue
            name = "_".join(
                [algo.replace("+", "-")]
                + [f"{_SHORT.get(k, k)}{_name_part(v)}" for k, v in values.items() if k != "algo"]
            )
            other = settings.setdefault(name, Setting(name, values, spec))
            if other.spec.fingerprint() != spec.fingerprint():  # never two settings, one folder
                errors.append(
                    f"settings {other.values} and {values} share the folder name "
                    f"{name!r}; give values that differ in their name"
                )
    if errors:
        raise fail()
    return list(settings.values())


_SHORT = {
    "pop_size": "NP",
    "n_samples": "N",
    "h_ref": "href",
    "f_range": "Frange",
    "cr_range": "CRrange",
    "threshold": "thr",
}
_RUNNER_TO_GRID = {
    "f": "F",
    "cr": "CR",
    "f_lo": "f_range",
    "f_hi": "f_range",
    "cr_lo": "cr_range",
    "cr_hi": "cr_range",
}


def _grid_words(msg: str) -> str:
    """A runner message ``"f=2.5: ..."`` in the grid's words, ``"F = 2.5: ..."``."""
    name, sep, rest = msg.partition("=")
    if sep and name.isidentifier():
        return f"{_RUNNER_TO_GRID.get(name, name)} = {rest}"
    return msg


def _spec(values: dict, scalars: dict, chunk: int, devices: int | None) -> TrainSpec:
    params = {
        n: x
        for k, (names, _) in OPT_KEYS.items()
        if k in values
        for n, x in zip(names, values[k] if isinstance(values[k], list) else [values[k]])
    }
    config = Config().replace(**{k: values[k] for k in CONFIG_KEYS if k in values})
    return make_spec(
        values["algo"],
        runs=scalars.get("runs", 1),
        generations=scalars.get("generations", 1),
        pop_size=values.get("pop_size", 50),
        seed=scalars.get("seed", 0),
        config=config,
        chunk=chunk,
        devices=devices,
        polish_steps=scalars.get("polish_steps") if values["algo"].endswith("+adam") else None,
        params=params,
    )


def programs(settings: list[Setting]) -> int:
    """How many distinct chunk programs the settings compile (algorithm, NP, static config)."""
    return len(
        {
            (
                s.spec.base_algo,
                s.spec.pop_size,
                s.spec.runs,
                s.spec.config.accel,
                s.spec.config.n_samples,
                s.spec.config.hidden,
            )
            for s in settings
        }
    )


def _quantile(v: np.ndarray, q: float) -> float:
    x = float(np.quantile(v, q)) if v.size else math.nan
    return math.inf if math.isnan(x) and v.size else x


def _row(setting: Setting, res: dict, card: dict) -> dict[str, Any]:
    e = np.asarray(energies(res), np.float64)
    s = summarize(e)
    iqr = _quantile(e, 0.75) - _quantile(e, 0.25)
    return {
        "setting": setting.name,
        **{k: setting.values.get(k) for k in _COLUMNS},
        "runs": setting.spec.runs,
        "median": _quantile(e, 0.5),
        "best": s["best"],
        "worst": s["worst"],
        "iqr": iqr if not math.isnan(iqr) else math.inf,
        "best_seed": res["runs"][int(np.argmin(e))]["seed"],
        **{k: card.get(k) for k in ("max_joint_speed_deg_s", "lift_rmse_cm", "margin_gap_cm")},
    }


_HEADS = {
    "pop_size": "NP",
    "n_samples": "N",
    "median": "median E",
    "best": "best E",
    "worst": "worst E",
    "iqr": "IQR E",
    "max_joint_speed_deg_s": "max joint speed (deg/s)",
    "lift_rmse_cm": "lift RMSE (cm)",
    "margin_gap_cm": "margin gap (cm)",
}


def _cell(v: Any) -> str:
    if v is None:
        return "-"
    return format_e(v) if isinstance(v, float) else _fmt(v)


def table(rows: list[dict[str, Any]]) -> tuple[str, str]:
    """The sweep table as (CSV, Markdown); the CSV keeps every digit (``repr``)."""
    cols = (
        [
            c
            for c in rows[0]
            if c in ("setting", "runs") or c not in _COLUMNS or any(r[c] is not None for r in rows)
        ]
        if rows
        else []
    )
    csv_rows = [cols] + [
        [
            "" if r[c] is None else repr(r[c]) if isinstance(r[c], float) else _fmt(r[c])
            for c in cols
        ]
        for r in rows
    ]
    md = [
        "# Sweep: E (cm^2) over the runs of each setting",
        "",
        "| " + " | ".join(_HEADS.get(c, c) for c in cols) + " |",
        "|" + "|".join("---" if c in ("setting", "algo", "accel") else "---:" for c in cols) + "|",
    ]
    md += ["| " + " | ".join(_cell(r[c]) for c in cols) + " |" for r in rows]
    md += [
        "",
        "E of a run: its best gait's E by the public objective. IQR: the 75th minus the "
        "25th percentile (linear interpolation). The last three columns are the walk card "
        "(bipedjax.study.walk) of the setting's best gait, without the MuJoCo check.",
        "",
    ]
    return csv_text(csv_rows), "\n".join(md)


def sweep(
    settings: list[Setting],
    out: str | os.PathLike,
    *,
    resume: bool | str = False,
    overwrite: bool = False,
    progress: Callable[[str], Any] | None = None,
    log: Callable[[str], Any] | None = None,
) -> dict[str, Any]:
    """Train every setting of :func:`plan` into ``out`` and write the table (module docstring).

    Args:
      settings: from :func:`plan`.
      out: the output folder (made if missing, locked while the sweep writes it).
      resume: reuse finished settings, continue unfinished ones from their checkpoints (True,
        "auto", False: as for :func:`bipedjax.runner.job.job` over :data:`STATE_FILES`).
      overwrite: with ``resume=False``, delete an earlier sweep's :data:`STATE_FILES` first.
      progress: ``setting name -> callable(Progress)`` factory for each training's progress.
      log: called with one-line messages.

    Returns:
      The sweep.json dict (``rows`` as in the table).

    Raises:
      ValueError: ``"resume: ..."`` for files of other settings (before anything runs), or
        ``"out=...: in use by ..."``.
    """
    from bipedjax.study.walk import walk_card

    say = log or (lambda s: None)
    t0 = time.perf_counter()
    with job(out, STATE_FILES, resume=resume, overwrite=overwrite, log=say) as out:
        where = {s.name: os.path.join(out, "runs", s.name) for s in settings}
        if resume:  # every setting's files, before anything runs
            for s in settings:
                check_resume(
                    s.spec,
                    os.path.join(where[s.name], "checkpoint.npz"),
                    os.path.join(where[s.name], "results.json"),
                )
        order = sorted(
            settings,
            key=lambda s: (
                s.spec.base_algo,
                s.spec.pop_size,
                s.spec.config.accel,
                s.spec.config.n_samples,
            ),
        )
        results: dict[str, dict] = {}
        for i, s in enumerate(order):
            results[s.name] = complete(os.path.join(where[s.name], "results.json"), s.spec, resume)
            if results[s.name] is not None:
                say(f"[{i + 1}/{len(order)}] {s.name}: complete, not rerun")
                continue
            say(f"[{i + 1}/{len(order)}] {s.name}")
            bar = progress(s.name) if progress is not None else None
            results[s.name] = files.jsonable(
                train(
                    s.spec,
                    where[s.name],
                    resume="auto" if resume else False,
                    progress=bar,
                    log=say,
                )
            )
        rows = []
        for s in settings:  # the grid's order
            _, w = best_weights(results[s.name], s.spec.config.dim)
            rows.append(_row(s, results[s.name], walk_card(w, s.spec.config, simulate=False)))
        csv_out, md_out = table(rows)
        files.atomic_write_text(os.path.join(out, "sweep.csv"), csv_out)
        files.atomic_write_text(os.path.join(out, "sweep.md"), md_out)
        summary = {
            "format": "bipedjax.sweep/1",
            "settings": len(settings),
            "programs": programs(settings),
            "rows": files.jsonable(rows),
            "results": {s.name: os.path.join("runs", s.name, "results.json") for s in settings},
            "wall_s": time.perf_counter() - t0,
        }
        files.atomic_write_json(os.path.join(out, "sweep.json"), summary)
    return summary
