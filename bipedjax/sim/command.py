"""What the ``bipedjax simulate`` command runs: load weights, simulate, write the outputs.

:func:`load_weights` reads a (D,) weight vector (paper eq. 8, Table 5 layout) from the
paper's Table 5, zeros, or a results file; :func:`simulate_cli` rolls it out, plays it back
in MuJoCo (:func:`bipedjax.sim.simulate`) and writes :func:`bipedjax.sim.save_sim_outputs`.
"""

from __future__ import annotations

import json
import os
import pathlib
from typing import Any

import numpy as np

from bipedjax.model import PAPER_WEIGHTS, Config
from bipedjax.sim.mjcf import SimConfig
from bipedjax.sim.playback import simulate
from bipedjax.sim.render import save_sim_outputs

__all__ = ["load_weights", "simulate_cli"]


def load_weights(source, config: Config = Config()) -> np.ndarray:
    """(D,) weights from an array, "paper", "zeros", or a file (.npy, .npz, .json, .txt/.csv).

    .npz: the array under one of "weights", "best_weights", "best_x", "best", "x" (or the
    only (..., D) array); .json: a list, or a dict with one of those keys. A (P, D) array
    (a population) gives its first row.

    Args:
      source: "paper" (or "table5"; :data:`bipedjax.PAPER_WEIGHTS`), "zeros", a path, or
        an array.
      config: the model configuration (its D).

    Returns:
      (D,) float64 weights.

    Raises:
      ValueError: an unknown source, a file without weights, or the wrong shape.
    """
    keys = ("weights", "best_weights", "best_x", "best", "x")
    name = source.lower() if isinstance(source, str) else None
    p = pathlib.Path(source) if isinstance(source, (str, os.PathLike)) else None
    if name in ("paper", "table5"):
        w = np.asarray(PAPER_WEIGHTS)
    elif name in ("zero", "zeros"):
        w = np.zeros(config.dim)
    elif p is None:
        w = np.asarray(source)
    elif not p.exists():
        raise ValueError(f"weights: {source!r} is neither 'paper', 'zeros' nor an existing file")
    elif p.suffix == ".npy":
        w = np.load(p)
    elif p.suffix == ".npz":
        with np.load(p, allow_pickle=False) as z:
            key = next((k for k in keys if k in z.files), None)
            if key is None:
                cands = [k for k in z.files if z[k].ndim >= 1 and z[k].shape[-1] == config.dim]
                if len(cands) != 1:
                    raise ValueError(f"weights: {p} has no array named one of {keys}")
                key = cands[0]
            w = z[key]
    elif p.suffix == ".json":
        obj = json.loads(p.read_text())
        if isinstance(obj, dict):
            key = next((k for k in keys if k in obj), None)
            if key is None:
                raise ValueError(f"weights: {p} has no key among {keys}")
            obj = obj[key]
        w = np.asarray(obj, dtype=np.float64)
    else:
        w = np.loadtxt(p, delimiter="," if p.suffix == ".csv" else None)
    w = np.asarray(w, dtype=np.float64)
    if w.ndim == 2:
        w = w[0]
    if w.shape != (config.dim,):
        raise ValueError(f"weights: need shape ({config.dim},), got {w.shape}")
    return w


def simulate_cli(weights_source, steps: int = 6, out_dir="results/sim", config: Config = Config(),
                 sim_config: SimConfig = SimConfig(), render: str = "auto") -> dict[str, Any]:
    """What ``bipedjax simulate`` calls: load, simulate, write the outputs, print one line.

    Args:
      weights_source: see :func:`load_weights` ("paper", "zeros", a file or an array).
      steps: steps to walk.  out_dir: output folder.  config / sim_config: settings.
      render: see :func:`save_sim_outputs`.

    Returns:
      The sim.json dict.
    """
    w = load_weights(weights_source, config)
    summary = save_sim_outputs(simulate(w, config, steps, sim_config), out_dir, render=render)
    rm = summary["cop_rmse_zmp_mean"]
    print(f"sim: fell={summary['fell']}"
          + (f" at {summary['fall_time']:.3f} s ({summary['fall_reason']})" if summary["fell"] else "")
          + f", distance {summary['distance']:.2f} cm, steps {summary['steps_completed']}/{steps}, "
          + f"CoP RMSE vs ZMP {'n/a' if rm is None else f'{rm:.3f} cm'}; render: {summary['render']}; "
          + f"wrote {out_dir}")
    return summary
