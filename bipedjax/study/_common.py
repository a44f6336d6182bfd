"""What :mod:`~bipedjax.study.reproduce` and :mod:`~bipedjax.study.sweep` share: results, CSV."""

from __future__ import annotations

import csv
import io
import os

import numpy as np

from bipedjax.runner import files
from bipedjax.runner.training import TrainSpec

__all__ = ["best_weights", "complete", "csv_text", "energies"]


def energies(res: dict) -> list[float]:
    """E (cm^2) of every run of a results dict, ``null`` as +inf."""
    return [files.as_float(r["best_fitness"]) for r in res["runs"]]


def best_weights(res: dict, dim: int) -> tuple[int, np.ndarray]:
    """(0-based index, (dim,) float32 weights) of the run of lowest E (the first on ties)."""
    i = int(np.argmin(energies(res)))
    return i, files.check_weights(res["runs"][i]["best_weights"], dim, "best_weights")


def complete(path: str, spec: TrainSpec, resume: bool) -> dict | None:
    """The results file ``path`` if ``resume`` and it holds ``spec.generations``, else None
    (its fingerprint is checked before, by :func:`bipedjax.runner.training.check_resume`)."""
    if not (resume and os.path.exists(path)):
        return None
    saved = files.read_json(path)
    return saved if saved.get("optimizer", {}).get("generations") == spec.generations else None


def csv_text(rows: list[list]) -> str:
    """``rows`` as CSV text, ``\\n`` line ends."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(rows)
    return buf.getvalue()
