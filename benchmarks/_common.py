"""What every benchmark script shares: the machine description, a timer, the JSON writer."""

from __future__ import annotations

import json
import os
import platform
import shlex
import subprocess
import time
from importlib.metadata import PackageNotFoundError, version

import numpy as np

from bipedjax.runner.machine import machine_info


#: The repository the benchmarks belong to.
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


#: docs/DESIGN.md's baselines, beside which every design run is judged.
DESIGN_BASELINES = ("zero weights", "best constant gait", "preview control")


def git_commit(rev: str = "HEAD") -> str:
    """The short hash of ``rev`` in this repository ("" outside a git checkout)."""
    return subprocess.run(
        ["git", "-C", ROOT, "rev-parse", "--short", rev], capture_output=True, text=True
    ).stdout.strip()


def tree_state(*paths: str) -> dict:
    """``commit`` (short HEAD) and ``dirty`` (uncommitted changes to tracked files under
    ``paths`` of the repository, default all of it), for a results file's stamp."""
    status = subprocess.run(
        ["git", "-C", ROOT, "status", "--porcelain", "--untracked-files=no", "--", *paths],
        capture_output=True,
        text=True,
    ).stdout.strip()
    return {"commit": git_commit(), "dirty": bool(status)}


def run_fields(argv: list[str], started: str, loadavg_start: float) -> dict:
    """A run's stamp fields for :func:`meta`: its arguments, start time (:func:`utc_now`), the
    load average at the start, and :func:`tree_state` of bipedjax/ (commit, dirty)."""
    return dict(
        argv=list(argv), started=started, loadavg_start=loadavg_start, **tree_state("bipedjax")
    )


def tree_label(m: dict) -> str:
    """``commit X``, with `` with uncommitted changes to bipedjax/`` where ``m['dirty']``."""
    return f"commit {m['commit']}" + (
        " with uncommitted changes to bipedjax/" if m.get("dirty") else ""
    )


def stamp(m: dict) -> str:
    """:func:`tree_label`, the machine, and the load average at the start and the end, from a
    results file's meta."""
    tree = tree_label(m)
    load = (
        f"load average {m['loadavg_start']:.2f} at the start, "
        if "loadavg_start" in m
        else "load average "
    )
    return (
        f"{tree}, {m.get('cpu_model') or m['machine']}, {m['cpus']} CPUs, device {m['device']}, "
        f"jax {m['jax']} ({load}{m['loadavg_end'][0]:.2f} at the end)"
    )


def command_line(script: str, argv: list[str]) -> str:
    """``python benchmarks/SCRIPT ARGS`` as a shell would take it."""
    return " ".join(["python", f"benchmarks/{script}", *map(shlex.quote, argv)])


def command(script: str, argv: list[str]) -> str:
    """:func:`command_line` in backquotes (Markdown code)."""
    return f"`{command_line(script, argv)}`"


def utc_now() -> str:
    """The time now, UTC, to the minute: ``2026-12-24 08:30 UTC``."""
    return time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())


def meta(**extra) -> dict:
    """Machine, versions and load average, plus the script's own settings."""
    out = dict(
        machine_info(),
        numpy=np.__version__,
        python=platform.python_version(),
        machine=platform.machine(),
        loadavg_end=list(os.getloadavg()),
        xla_flags=os.environ.get("XLA_FLAGS", ""),
    )
    for pkg in ("scipy", "evosax"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            pass
    out.update(extra)
    return out


def median_time(fn, repeats: int) -> tuple[float, list[float]]:
    """Median wall time of ``repeats`` calls of ``fn()`` (s), and all the times."""
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)), [float(t) for t in ts]


def write_json(path: str, payload: dict) -> None:
    """Write ``payload`` to ``path`` (parent folders made) and say so."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as fh:
        json.dump(payload, fh, indent=2)
    print(f"wrote {path}")


def write_section(doc: str, begin: str, end: str, text: str) -> None:
    """Replace what lies between the markers ``begin`` and ``end`` of the page ``doc`` by
    ``text``, exactly (the rest of the page kept as it is)."""
    with open(doc) as fh:
        page = fh.read()
    if begin not in page or end not in page:
        raise SystemExit(f"{doc}: no {begin!r} ... {end!r} markers")
    head, rest = page.split(begin, 1)
    _, tail = rest.split(end, 1)
    with open(doc, "w") as fh:
        fh.write(head + begin + text + end + tail)
    print(f"wrote {doc}")


def render_page(data_path: str, doc: str, render) -> None:
    """Write the page ``doc`` as ``render`` makes it from the JSON file ``data_path`` (a
    script's ``--render-only``: no measurement)."""
    with open(data_path) as fh:
        text = render(json.load(fh))
    with open(doc, "w") as fh:
        fh.write(text)
    print(f"wrote {doc}")
