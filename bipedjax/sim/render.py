"""The outputs of a physics check: robot.xml, the CoP-vs-ZMP figure (the model's ZMP of paper
eq. 5, the reference of eq. 1-2), the animation and sim.json (docs/SIM.md, "Outputs and the
rendering path"), and :func:`simulate_cli`, what ``bipedjax simulate`` runs.
"""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys
import tempfile
from typing import Any

import numpy as np

from bipedjax.errors import ParamError
from bipedjax.model import Config
from bipedjax.plots import agg_figure, save_gif
from bipedjax.sim.mjcf import _CORNERS, SIDES, SITE_NAMES, SimConfig, require_mujoco
from bipedjax.sim.replay import SimResult, Trajectory, playback, simulate

__all__ = ["save_sim_outputs", "simulate_cli"]


def _plot_cop(result: SimResult, path: pathlib.Path) -> None:
    from matplotlib.patches import Polygon

    r = result
    fig = agg_figure((9, 10))
    axes = fig.subplots(3, 1, gridspec_kw={"height_ratios": [1, 1, 1.3]})
    for ax, j, name in ((axes[0], 0, "x"), (axes[1], 1, "y")):
        ax.plot(r.time, r.ref[:, j], "k--", lw=1, label="reference ZMP")
        ax.plot(r.time, r.zmp[:, j], "C0", lw=1.2, label="model ZMP")
        ax.plot(r.time, r.zmp_exec[:, j], "C1", lw=0.8, alpha=0.8, label="ZMP of commanded motion")
        ax.plot(r.time, r.cop[:, j], "C3", lw=0.8, label="MuJoCo CoP")
        ax.plot(r.time, r.com[:, j], "C2:", lw=1, label="CoM")
        ax.set(ylabel=f"{name} (cm, world)", xlim=(0.0, r.time[-1]))
        for k in range(1, r.steps + 1):
            ax.axvline(k * r.t_cycle, color="0.8", lw=0.6)
        if r.fell:
            ax.axvline(r.fall_time, color="r", lw=1.5, label=f"fall ({r.fall_reason})")
    axes[0].legend(loc="best", fontsize=8, ncol=3)
    axes[1].set_xlabel("time (s)")
    ax = axes[2]
    for k in range(r.steps):
        i = np.searchsorted(r.time, k * r.t_cycle)
        if i >= len(r.time) or (r.fell and k * r.t_cycle > r.fall_time):
            break
        poly = r.sites[i, [SITE_NAMES.index(f"{SIDES[k % 2]}_{c}") for c in _CORNERS], :2]
        ax.add_patch(Polygon(poly, closed=True, fill=False, ec=("C1", "C4")[k % 2], lw=1))
    ax.plot(r.ref[:, 0], r.ref[:, 1], "k--", lw=1, label="reference ZMP")
    ax.plot(r.zmp[:, 0], r.zmp[:, 1], "C0", lw=1.2, label="model ZMP")
    ax.plot(r.cop[:, 0], r.cop[:, 1], ".", color="C3", ms=1, label="MuJoCo CoP")
    ax.set(xlabel="x (cm)", ylabel="y (cm)", aspect="equal", adjustable="datalim")
    ax.set_title(
        "top view: support soles at each step start (orange left, purple right)", fontsize=9
    )
    rm = ", ".join("-" if not np.isfinite(v) else f"{v:.2f}" for v in r.cop_rmse_zmp)
    fig.suptitle(
        f"CoP vs ZMP: fell={r.fell}"
        + (f" at {r.fall_time:.2f} s" if r.fell else "")
        + f", distance {r.distance:.1f} cm\nCoP RMSE vs model ZMP per step (cm): {rm}",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _frame_indices(result: SimResult, fps: float) -> np.ndarray:
    dt = result.time[1] - result.time[0] if len(result.time) > 1 else 1.0
    every = max(1, int(round(1.0 / (fps * dt))))
    return np.arange(0, len(result.time), every)


def _gif_matplotlib(
    result: SimResult, path: pathlib.Path, fps: float, size: tuple[int, int]
) -> None:
    """Stick figure of the recorded sites (side, front): no OpenGL; axes drawn once, blitted."""
    r = result
    frames_i = _frame_indices(r, fps)
    pts_all = r.sites[frames_i]
    dpi = 80
    fig = agg_figure((size[0] / dpi, size[1] / dpi), dpi)
    axes = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.6, 1]})
    top = float(np.nanmax(pts_all[..., 2])) + 2.0
    ix = SITE_NAMES.index
    styles = []  # (the site indices of a polyline, or the (T, 2) series of a ground marker; style)
    for side, col in zip(SIDES, ("C1", "C4")):
        chain = ["waist"] + [f"{side}_{p}" for p in ("hip", "knee", "ankle", "sole")]
        styles += [
            ([ix(n) for n in chain], "-o", dict(color=col, ms=3, lw=2)),
            ([ix(f"{side}_{c}") for c in _CORNERS + _CORNERS[:1]], "-", dict(color=col, lw=1.5)),
        ]
    styles += [
        ([ix("waist"), ix("trunk")], "-", dict(color="C0", lw=4)),
        (r.cop, "v", dict(color="C3", ms=6)),
        (r.zmp, "x", dict(color="k", ms=6)),
    ]
    artists = []
    for ax, a, title in ((axes[0], 0, "side (x-z), cm"), (axes[1], 1, "front (y-z), cm")):
        lo, hi = float(np.nanmin(pts_all[..., a])) - 3.0, float(np.nanmax(pts_all[..., a])) + 3.0
        ax.set(xlim=(lo, hi), ylim=(-1.0, top), aspect="equal", adjustable="box")
        ax.axhline(0.0, color="0.5", lw=1)
        ax.set_title(title, fontsize=8)
        ax.tick_params(labelsize=6)
        artists += [
            (ax, a, what, ax.plot([], [], fmt, animated=True, **kw)[0]) for what, fmt, kw in styles
        ]
    label = fig.text(0.01, 0.02, "", fontsize=7, animated=True)
    fig.text(0.99, 0.02, "v CoP   x model ZMP   (matplotlib stick figure)", fontsize=6, ha="right")
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    frames = []
    for i, pts in zip(frames_i, pts_all):
        fig.canvas.restore_region(background)
        for ax, a, what, art in artists:
            if isinstance(what, list):
                art.set_data(pts[what, a], pts[what, 2])
            else:
                v = what[i, a]
                art.set_data(([v], [0.0]) if np.isfinite(v) else ([], []))
            ax.draw_artist(art)
        label.set_text(
            f"t = {r.time[i]:5.2f} s   step {min(r.step[i], r.steps - 1) + 1}/{r.steps}"
            + ("   FALLEN" if r.fell and r.time[i] >= r.fall_time else "")
        )
        fig.draw_artist(label)
        frames.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    save_gif(frames, path, fps, colors=128, octree=True)


def _render_worker(npz_path: str) -> None:
    """Subprocess entry: render a GIF with mujoco.Renderer (MUJOCO_GL set by the caller)."""
    mujoco = require_mujoco()
    z = np.load(npz_path)
    model = mujoco.MjModel.from_xml_string(str(z["xml"]))
    data = mujoco.MjData(model)
    renderer = mujoco.Renderer(model, height=int(z["size"][1]), width=int(z["size"][0]))
    cam = mujoco.MjvCamera()
    cam.distance, cam.azimuth, cam.elevation = 0.75, 135.0, -15.0
    frames = []
    for q in z["qpos"]:
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        cam.lookat[:] = (q[0], q[1], 0.12)
        renderer.update_scene(data, camera=cam)
        frames.append(renderer.render())
    renderer.close()
    save_gif(frames, pathlib.Path(str(z["out"])), float(z["fps"]), colors=128, octree=True)


def _gif_mujoco(result: SimResult, path: pathlib.Path, fps: float, size, backend: str):
    """Render with mujoco.Renderer under MUJOCO_GL=backend in a subprocess: None, or why not."""
    with tempfile.TemporaryDirectory() as tmp:
        npz = os.path.join(tmp, "frames.npz")
        np.savez(
            npz,
            xml=np.array(result.xml),
            qpos=result.qpos[_frame_indices(result, fps)],
            size=np.array(size),
            fps=np.array(fps),
            out=np.array(str(path)),
        )
        env = dict(os.environ, MUJOCO_GL=backend)
        root = str(pathlib.Path(__file__).resolve().parents[2])  # importable without install
        env["PYTHONPATH"] = os.pathsep.join(filter(None, (root, env.get("PYTHONPATH"))))
        if backend in ("osmesa", "egl"):
            env.setdefault("PYOPENGL_PLATFORM", backend)
        code = f"from bipedjax.sim.render import _render_worker; _render_worker({npz!r})"
        try:
            proc = subprocess.run(
                [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300.0
            )
        except subprocess.TimeoutExpired:
            return f"{backend}: timed out"
        if proc.returncode != 0 or not path.exists():
            tail = (proc.stderr or proc.stdout).strip().splitlines()
            return f"{backend}: {tail[-1] if tail else 'exit ' + str(proc.returncode)}"
    return None


def save_sim_outputs(result: SimResult, out_dir, render: str = "auto") -> dict[str, Any]:
    """Write ``sim.json``, ``cop_zmp.png``, ``sim.gif`` and ``robot.xml`` to out_dir (created).

    Args:
      result, out_dir: a :class:`SimResult`; the folder.
      render: "auto" (offscreen mujoco.Renderer, else the matplotlib stick figure), "mujoco"
        (raises RuntimeError instead of falling back), "matplotlib", or "none" (no GIF).

    Returns:
      The dict written to sim.json (with "files", "render" and "render_notes").
    """
    if render not in ("auto", "mujoco", "matplotlib", "none"):
        raise ParamError("render", render, "allowed 'auto', 'mujoco', 'matplotlib' or 'none'")
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fps = float(result.sim_config["fps"])
    size = tuple(result.sim_config["gif_size"])
    files = {"json": "sim.json", "figure": "cop_zmp.png", "xml": "robot.xml"}
    (out / "robot.xml").write_text(result.xml)
    _plot_cop(result, out / "cop_zmp.png")
    gif = out / "sim.gif"
    used, notes = None, []
    if render in ("auto", "mujoco"):
        try:
            require_mujoco()
            backends = (
                [os.environ["MUJOCO_GL"]] if os.environ.get("MUJOCO_GL") else ["egl", "osmesa"]
            )
        except ImportError as e:
            backends, notes = [], [str(e)]
        for backend in backends:
            why = _gif_mujoco(result, gif, fps, size, backend)
            if why is None:
                used = f"mujoco.Renderer (MUJOCO_GL={backend})"
                break
            notes.append(why)
        if used is None and render == "mujoco":
            raise RuntimeError(
                "save_sim_outputs(render='mujoco'): offscreen rendering failed: " + "; ".join(notes)
            )
    if render != "none":
        files["gif"] = "sim.gif"
        if used is None:
            _gif_matplotlib(result, gif, fps, size)
            fallback = " (fallback: offscreen OpenGL unavailable)" if notes else ""
            used = "matplotlib stick figure" + fallback
    summary = {
        "format": "bipedjax.sim/1",
        **result.summary(),
        "render": used or "none",
        "render_notes": notes,
        "files": files,
        "config": result.config,
        "sim_config": result.sim_config,
    }
    (out / "sim.json").write_text(json.dumps(summary, indent=2))
    return summary


def _closed_cli(
    weights, steps: int, out_dir, config: Config, sim_config: SimConfig
) -> dict[str, Any]:
    """The closed loop of ``simulate --mode closed|both``: one nominal walk with the network
    online (:func:`bipedjax.sim.closed_loop.run_closed_loop`), written to sim_closed.json."""
    from bipedjax.runner.files import atomic_write_json, jsonable
    from bipedjax.sim import closed_loop
    from bipedjax.sim.battery import Episode

    m = closed_loop.run_closed_loop(
        weights, config, [Episode(steps=steps)], sim_config, record=True
    )[0]
    keep = {
        k: v
        for k, v in m.items()
        if k not in ("sensordata", "state", "control", "time", "cop", "params")
    }
    out = {
        "mode": "closed",
        "steps": steps,
        **keep,
        "cop_tau_s": closed_loop.COP_TAU,
        "cop_delay": closed_loop.COP_DELAY,
        "measured_cop_cm": np.asarray(m["cop"]).tolist(),
        "params": np.asarray(m["params"]).tolist(),
        "units": {"length": "cm", "time": "s"},
    }
    os.makedirs(out_dir, exist_ok=True)
    atomic_write_json(os.path.join(out_dir, "sim_closed.json"), jsonable(out))
    print(
        f"sim (closed loop): fell={m['fell']}, distance {m['distance_cm']:.2f} cm, steps "
        f"{m['steps_completed']}/{steps}; wrote {out_dir}/sim_closed.json"
    )
    return out


def simulate_cli(
    weights,
    steps: int = 6,
    out_dir="results/sim",
    config: Config = Config(),
    sim_config: SimConfig = SimConfig(),
    render: str = "auto",
    mode: str = "open",
) -> dict[str, Any]:
    """What ``bipedjax simulate`` calls: simulate, write the outputs, print one line.

    Args:
      weights: (D,) weights (paper eq. 8; ``bipedjax.runner.load_weights`` reads files), or a
        :class:`~bipedjax.sim.Trajectory` to play back as it is.
      steps: steps to walk.  out_dir: output folder.  config / sim_config: settings.
      render: see :func:`save_sim_outputs`.
      mode: "open" (the playback, sim.json and the pictures), "closed" (the network online:
        sim_closed.json only), "both". A trajectory has no network: open only.

    Returns:
      The sim.json dict (closed: the sim_closed.json dict).
    """
    if mode not in ("open", "closed", "both"):
        raise ParamError("mode", mode, "allowed open, closed, both")
    if isinstance(weights, Trajectory) and mode != "open":
        raise ParamError("mode", mode, "a trajectory has no network to run online; allowed open")
    if mode != "open":
        w = np.asarray(weights, dtype=np.float64)
        if w.shape != (config.dim,):
            raise ValueError(f"weights: need shape ({config.dim},), got {w.shape}")
        closed = _closed_cli(w.astype(np.float32), steps, out_dir, config, sim_config)
        if mode == "closed":
            return closed
    if isinstance(weights, Trajectory):  # a trajectory of its own (the preview baseline)
        result = playback(weights, config, steps, sim_config)
    else:
        w = np.asarray(weights, dtype=np.float64)
        if w.shape != (config.dim,):
            raise ValueError(f"weights: need shape ({config.dim},), got {w.shape}")
        result = simulate(w, config, steps, sim_config)
    summary = save_sim_outputs(result, out_dir, render=render)
    rm = summary["cop_rmse_zmp_mean"]
    fell = f" at {summary['fall_time']:.3f} s ({summary['fall_reason']})" if summary["fell"] else ""
    print(
        f"sim: fell={summary['fell']}{fell}, distance {summary['distance']:.2f} cm, steps "
        f"{summary['steps_completed']}/{steps}, CoP RMSE vs ZMP "
        f"{'n/a' if rm is None else f'{rm:.3f} cm'}; render: {summary['render']}; "
        f"wrote {out_dir}"
    )
    return summary
