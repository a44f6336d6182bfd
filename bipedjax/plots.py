"""Figures of the study: analogues of the paper's Figs. 6-9 (§4.1-4.2) and a GIF.

Each figure is a :class:`matplotlib.figure.Figure` on its own Agg canvas, saved to ``path`` if
given (docs/ARCHITECTURE.md, "Figures"). Geometry (MODEL.md §1-2): cm and s, the support
(left) sole centre at the origin, x forward, y left, z up; the robot, its feet included
(``foot_length`` x ``foot_width``), is the figure's Config. The joint CSV is
:func:`bipedjax.study.walk.write_gait_csv`.
"""

from __future__ import annotations

import itertools
import os
import re
from typing import Any, Mapping

import numpy as np

__all__ = [
    "agg_figure",
    "plot_convergence",
    "plot_zmp",
    "plot_joints",
    "plot_gait",
    "animate_gait",
    "plot_params",
    "save_all",
    "save_gif",
]

_DPI = 100
_PARAM_LABELS = ("S (step length)", "H (foot lift)", "h (hip lowering)", "n (hip sway)")
_A_S, _K_S, _Q_S, _A_W, _K_W, _Q_W, _TRUNK = range(7)  # mass points (MODEL.md §1)


def agg_figure(figsize: tuple[float, float], dpi: int = _DPI, layout: str | None = None):
    """A Figure on its own Agg canvas (no pyplot, no global backend change)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=dpi, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def _made_path(path: str | os.PathLike) -> str:
    """``path`` as a str, its parent folders made."""
    path = os.fspath(path)
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    return path


def _finish(fig, path: str | os.PathLike | None):
    """Save ``fig`` to ``path`` (if given; parent folders are made) and return it."""
    if path is not None:
        fig.savefig(_made_path(path), dpi=_DPI)
    return fig


def _field(rollout: Any, name: str) -> np.ndarray:
    """A Rollout field as a float64 NumPy array."""
    if not hasattr(rollout, name):
        raise ValueError(f"rollout: missing field {name!r}")
    return np.asarray(getattr(rollout, name), dtype=np.float64)


def _finite(a: np.ndarray) -> np.ndarray:
    """Copy of ``a`` with non-finite entries replaced by NaN (matplotlib leaves gaps)."""
    a = np.asarray(a, dtype=np.float64)
    return np.where(np.isfinite(a), a, np.nan)


def _style(
    ax, title: str = "", xlabel: str = "", ylabel: str = "", size: int = 8, grid: float = 0.3
) -> None:
    """Title (``size`` + 1 pt), axis labels (``size``), ticks (``size`` - 1), a light grid."""
    ax.set_title(title, fontsize=size + 1)
    ax.set_xlabel(xlabel, fontsize=size)
    ax.set_ylabel(ylabel, fontsize=size)
    ax.tick_params(labelsize=size - 1)
    ax.grid(True, alpha=grid)


def save_gif(
    frames: list[np.ndarray], path, fps: float, colors: int = 255, octree: bool = False
) -> None:
    """RGB frames (H, W, 3) -> a looping GIF, every frame on the first frame's palette."""
    from PIL import Image

    method = Image.Quantize.FASTOCTREE if octree else None
    first = Image.fromarray(frames[0]).quantize(colors=colors, method=method)
    rest = [
        Image.fromarray(f).quantize(palette=first, dither=Image.Dither.NONE) for f in frames[1:]
    ]
    first.save(path, save_all=True, append_images=rest, duration=round(1000 / fps), loop=0)


def plot_convergence(
    histories: Mapping[str, Any],
    path: str | os.PathLike | None = None,
    wall_times: Mapping[str, Any] | None = None,
    x: str = "generation",
    *,
    title: str | None = None,
):
    """Fig. 6 analogue: best-so-far E of every run and their mean, per algorithm, log y.

    Args:
      histories: name -> (R, G+1) (or (G+1,)) best E after generation 0..G of each run, cm^2.
      path: where to save the PNG; None to only return the figure.
      wall_times: name -> (R,) wall-clock seconds of each run; needed for x="wall".
      x: "generation" or "wall" (generation g of a run drawn at wall * (g+1)/(G+1), s).
      title: optional axes title.

    Returns:
      The matplotlib Figure.

    Raises:
      ValueError: an unknown ``x``, empty ``histories``, missing or misshaped wall times.
    """
    if x not in ("generation", "wall"):
        raise ValueError(f"plot_convergence: x must be 'generation' or 'wall', got {x!r}")
    if not histories:
        raise ValueError("plot_convergence: histories is empty")
    from matplotlib.lines import Line2D

    others = itertools.cycle(
        [
            "tab:green",
            "tab:orange",
            "tab:purple",
            "tab:brown",
            "tab:pink",
            "tab:gray",
            "tab:olive",
            "tab:cyan",
        ]
    )
    fixed = {"DE": "tab:blue", "EDE": "tab:red"}
    fig = agg_figure((6.4, 4.2), layout="tight")
    ax = fig.add_subplot(1, 1, 1)
    for name, hist in histories.items():
        h = _finite(hist)
        h = h[None, :] if h.ndim == 1 else h
        if h.ndim != 2 or h.shape[1] < 1:
            raise ValueError(
                f"plot_convergence: histories[{name!r}] must be (R, G+1), got {h.shape}"
            )
        h[h <= 0] = np.nan
        runs, npts = h.shape
        base = re.split(r"[\s_\-(/:,.]+", str(name).strip().upper())[0]  # 'EDE (1e-3)' -> 'EDE'
        color = fixed[base] if base in fixed else next(others)
        x_mean = np.arange(npts, dtype=np.float64)
        xs = np.broadcast_to(x_mean, h.shape)
        if x == "wall":
            if wall_times is None or name not in wall_times:
                raise ValueError(f"plot_convergence: x='wall' needs wall_times[{name!r}]")
            wt = np.atleast_1d(np.asarray(wall_times[name], dtype=np.float64))
            if wt.shape != (runs,):
                raise ValueError(
                    f"plot_convergence: wall_times[{name!r}] must have shape ({runs},), "
                    f"got {wt.shape}"
                )
            frac = np.arange(1, npts + 1) / npts
            xs = wt[:, None] * frac[None, :]
            x_mean = float(np.mean(wt)) * frac
        for r in range(runs):
            ax.plot(xs[r], h[r], ls="--", lw=0.7, color=color, alpha=0.6, gid=f"{name}/run{r}")
        count = np.isfinite(h).sum(axis=0)  # the mean is NaN where no run is finite
        mean = np.divide(np.nansum(h, axis=0), count, out=np.full(npts, np.nan), where=count > 0)
        finite = mean[np.isfinite(mean)]
        label = f"{name}: mean of {runs} run{'s' if runs != 1 else ''}" + (
            f" (final {finite[-1]:.4g})" if finite.size else " (no finite values)"
        )
        ax.plot(x_mean, mean, ls="-", lw=2.2, color=color, label=label, gid=f"{name}/mean")
    ax.set_yscale("log")
    _style(
        ax,
        title or "Convergence of E (cf. paper Fig. 6)",
        "generation" if x == "generation" else "wall-clock time (s)",
        "best E (cm$^2$)",
        9,
    )
    ax.grid(True, which="minor", alpha=0.3)
    runs_proxy = Line2D([], [], ls="--", lw=0.7, color="k", label="single runs")
    ax.legend(handles=ax.get_legend_handles_labels()[0] + [runs_proxy], fontsize=8)
    return _finish(fig, path)


def plot_zmp(
    rollout: Any, config: Any, path: str | os.PathLike | None = None, title: str | None = None
):
    """Fig. 7 analogue: real vs reference ZMP over one step, in the ground plane and over time.

    Args:
      rollout: a :class:`bipedjax.Rollout` (``zmp``, ``reference``, ``params``, ``times``).
      config: its :class:`bipedjax.Config` (``w``, the soles ``foot_length`` x ``foot_width``;
        ``step`` if no S is finite).
      path: where to save the PNG; None to only return the figure.
      title: optional figure title.

    Returns:
      The matplotlib Figure.
    """
    from matplotlib.patches import Rectangle

    zmp, ref = (_finite(_field(rollout, name)) for name in ("zmp", "reference"))
    t = _field(rollout, "times")
    s = _finite(_field(rollout, "params")[:, 0])
    S = float(np.nanmean(s)) if np.any(np.isfinite(s)) else float(config.step)
    w = float(config.w)
    fl, fw = float(config.foot_length), float(config.foot_width)

    fig = agg_figure((10.0, 5.0), layout="constrained")
    ax = fig.add_subplot(1, 2, 1)
    for cx, cy, kw in (
        (0.0, 0.0, dict(fill=True, fc="0.92", ec="k", lw=1.2, label="support foot")),
        (
            -0.5 * S,
            -w,
            dict(
                fill=False,
                ec="tab:green",
                ls="--",
                lw=1.0,
                label=f"swing foot, t = 0 (x = -S/2, S = {S:.2f})",
            ),
        ),
        (
            0.5 * S,
            -w,
            dict(
                fill=False, ec="tab:purple", ls="--", lw=1.0, label="swing foot, t = Tc (x = +S/2)"
            ),
        ),
    ):
        ax.add_patch(Rectangle((cx - 0.5 * fl, cy - 0.5 * fw), fl, fw, **kw))
    ax.plot([0.0], [0.0], "+", color="k", ms=7)
    ax.plot(ref[:, 0], ref[:, 1], "--", color="tab:blue", lw=1.6, label="reference ZMP")
    ax.plot(zmp[:, 0], zmp[:, 1], "-", color="tab:red", lw=1.6, label="real ZMP")
    for a, c in ((ref, "tab:blue"), (zmp, "tab:red")):
        good = np.flatnonzero(np.all(np.isfinite(a), axis=1))
        if good.size:
            ax.plot(*a[good[0]], "o", ms=5, mfc="white", mec=c)
            ax.plot(*a[good[-1]], "s", ms=5, mfc=c, mec=c)
    ax.plot([], [], "o", ms=5, mfc="white", mec="k", ls="none", label="t = 0")
    ax.plot([], [], "s", ms=5, mfc="k", mec="k", ls="none", label="t = Tc")

    # View: the feet and the reference, widened to the real ZMP unless it is far off.
    seen = np.array(
        [
            [-0.5 * S - 0.5 * fl, -w - 0.5 * fw],
            [0.5 * S + 0.5 * fl, 0.5 * fw],
            [-0.5 * fl, 0.5 * fw],
            [0.5 * fl, 0.5 * fw],
            *ref,
        ]
    )
    lo, hi = np.nanmin(seen, axis=0), np.nanmax(seen, axis=0)
    span = hi - lo
    note = None
    if np.isfinite(zmp).any():
        zlo, zhi = np.nanmin(zmp, axis=0), np.nanmax(zmp, axis=0)
        if np.any((zlo < lo - 4.0 * span) | (zhi > hi + 4.0 * span)):
            note = (
                f"real ZMP leaves the view: x in [{zlo[0]:.3g}, {zhi[0]:.3g}], "
                f"y in [{zlo[1]:.3g}, {zhi[1]:.3g}] cm"
            )
        else:
            lo, hi = np.minimum(lo, zlo), np.maximum(hi, zhi)
    if not np.all(np.isfinite(zmp)):
        bad = int(np.sum(~np.all(np.isfinite(zmp), axis=1)))
        note = (note + "; " if note else "") + f"{bad} non-finite samples"
    pad = 0.06 * (hi - lo).max()
    ax.set(xlim=(lo[0] - pad, hi[0] + pad), ylim=(lo[1] - pad, hi[1] + pad), aspect="equal")
    if note:
        ax.text(
            0.02,
            0.98,
            note,
            transform=ax.transAxes,
            fontsize=7,
            color="tab:red",
            va="top",
            wrap=True,
            bbox=dict(fc="white", ec="tab:red", alpha=0.9, boxstyle="round,pad=0.3"),
        )
    _style(ax, "ZMP in the ground plane", "x (cm)", "y (cm)", 9)

    ax2 = fig.add_subplot(1, 2, 2)
    for j, (coord, color) in enumerate((("x", "tab:blue"), ("y", "tab:orange"))):
        ax2.plot(t, ref[:, j], "--", color=color, lw=1.4, label=f"{coord} reference")
        ax2.plot(t, zmp[:, j], "-", color=color, lw=1.4, label=f"{coord} real")
    if note:
        both = np.concatenate([ref.ravel(), [lo[0], lo[1], hi[0], hi[1]]])
        ax2.set_ylim(np.nanmin(both) - pad, np.nanmax(both) + pad)
    _style(ax2, "ZMP coordinates over the step", "t (s)", "ZMP (cm)", 9)
    ax2.legend(fontsize=7, ncol=2)
    fig.legend(
        *ax.get_legend_handles_labels(),
        loc="outside lower center",
        ncol=4,
        fontsize=7,
        frameon=False,
    )
    fig.suptitle(title or "Real vs reference ZMP (cf. paper Fig. 7)", fontsize=11)
    return _finish(fig, path)


def plot_joints(rollout: Any, path: str | os.PathLike | None = None):
    """Fig. 8 analogue: the ten joint angles over the step, degrees, in MODEL.md §3's order.

    Args:
      rollout: a :class:`bipedjax.Rollout` (``theta`` (N, 10) rad and ``times``).
      path: where to save the PNG; None to only return the figure.

    Returns:
      The matplotlib Figure.
    """
    th = np.degrees(_finite(_field(rollout, "theta")))
    t = _field(rollout, "times")
    if th.ndim != 2 or th.shape[1] != 10:
        raise ValueError(f"plot_joints: theta must be (N, 10), got {th.shape}")
    leg = ("ankle roll", "ankle pitch", "knee", "hip pitch", "hip roll")
    names = [f"support {j}" for j in leg] + [f"swing {j}" for j in leg[::-1]]
    fig = agg_figure((12.0, 4.8))
    fig.subplots_adjust(left=0.05, right=0.99, bottom=0.1, top=0.87, wspace=0.3, hspace=0.3)
    for j, ax in enumerate(fig.subplots(2, 5, sharex=True).ravel()):
        ax.plot(t, th[:, j], "-", color="tab:red", lw=1.5)
        _style(
            ax,
            f"$\\theta_{{{j + 1}}}$  ({names[j]})",
            "t (s)" if j >= 5 else "",
            "angle (deg)" if j % 5 == 0 else "",
        )
    fig.suptitle("Joint angles over one step (cf. paper Fig. 8)", fontsize=11)
    return _finish(fig, path)


def _frame_lines(p: np.ndarray, config: Any, color, sc, lw: float) -> list:
    """Stick figure of one frame's (7, 3) points p (swing leg in sc): ``(view, x, y, style)``
    per line, view 0 the side (x-z) and 1 the front (y-z), in a fixed order."""
    mid = 0.5 * (p[_Q_S] + p[_Q_W])
    waist = mid + np.array([0.0, 0.0, float(config.d4)])
    trunk = np.stack([mid, waist, waist + np.array([0.0, 0.0, float(config.d0)])])
    legs = [
        np.stack([p[a] - np.array([0.0, 0.0, float(config.d1)]), p[a], p[k], p[q]])
        for a, k, q in ((_A_S, _K_S, _Q_S), (_A_W, _K_W, _Q_W))
    ]  # sole, ankle, knee, hip
    lines = []
    for i in (0, 1):
        for seg, c, wgt in (
            (legs[0], color, 1.0),
            (legs[1], sc, 0.75),
            (p[[_Q_S, _Q_W]], color, 0.75),
            (trunk, color, 1.4),
        ):
            style = dict(ls="-", color=c, lw=lw * wgt, solid_capstyle="round")
            lines.append((i, seg[:, i], seg[:, 2], style))
        for leg, c, mfc in ((legs[0], color, color), (legs[1], sc, "white")):
            lines.append(
                (i, leg[1:, i], leg[1:, 2], dict(ls="", marker="o", color=c, ms=2.5, mfc=mfc))
            )
        half = 0.5 * float((config.foot_length, config.foot_width)[i])
        for leg, c in ((legs[0], color), (legs[1], sc)):  # flat feet at sole height
            style = dict(ls="-", color=c, lw=lw * 1.6, solid_capstyle="butt")
            lines.append((i, [leg[0, i] - half, leg[0, i] + half], leg[[0, 0], 2], style))
        lines.append(
            (i, p[[_TRUNK], i], p[[_TRUNK], 2], dict(ls="", marker="s", color=color, ms=4))
        )
    return lines


def _draw_frame(axes, p: np.ndarray, config: Any, color, sc, lw: float) -> list:
    """:func:`_frame_lines` drawn on ``axes`` (side, front): the Line2D artists, in order."""
    return [
        axes[i].plot(x, y, **style)[0] for i, x, y, style in _frame_lines(p, config, color, sc, lw)
    ]


def _gait_axes(fig, points: np.ndarray, config: Any):
    """The side and front axes with limits covering all frames and a ground line."""
    fl, fw = float(config.foot_length), float(config.foot_width)
    allp = points.reshape(-1, 3)
    top = float(np.nanmax(allp[:, 2])) + float(config.d0) * 0.55 + 0.5
    xlo = min(float(np.nanmin(allp[:, 0])) - 0.5 * fl, -0.5 * fl) - 1.0
    xhi = max(float(np.nanmax(allp[:, 0])) + 0.5 * fl, 0.5 * fl) + 1.0
    ylo = float(np.nanmin(allp[:, 1])) - 0.5 * fw - 1.0
    yhi = max(float(np.nanmax(allp[:, 1])), 0.0) + 0.5 * fw + 1.0
    gs = fig.add_gridspec(1, 2, width_ratios=[xhi - xlo, yhi - ylo])
    ax_side = fig.add_subplot(gs[0, 0])
    ax_front = fig.add_subplot(gs[0, 1], sharey=ax_side)
    for ax, a, b, *labels in (
        (ax_side, xlo, xhi, "side view (x-z)", "x (cm), forward", "z (cm)"),
        (ax_front, ylo, yhi, "front view (y-z), seen from ahead", "y (cm), robot's left"),
    ):
        ax.axhspan(-1.0, 0.0, color="0.85", zorder=0)
        ax.axhline(0.0, color="0.4", lw=0.8, zorder=0)
        ax.set(xlim=(a, b), ylim=(-1.0, top), aspect="equal", adjustable="box")
        _style(ax, *labels, grid=0.25)
    return ax_side, ax_front


def plot_gait(rollout: Any, config: Any, path: str | os.PathLike | None = None, snapshots: int = 8):
    """Fig. 9 analogue: stick-figure snapshots of the step, side (x-z) and front (y-z) views.

    Args:
      rollout, config: a :class:`bipedjax.Rollout` (``points`` (N, 7, 3) cm) and its Config.
      path: where to save the PNG; None to only return the figure.
      snapshots: how many evenly spaced samples to draw (>= 1; t = 0 and Tc included).

    Returns:
      The matplotlib Figure.
    """
    import matplotlib as mpl

    if snapshots < 1:
        raise ValueError(f"plot_gait: snapshots must be >= 1, got {snapshots}")
    pts = _finite(_field(rollout, "points"))
    t = _field(rollout, "times")
    idx = np.unique(np.linspace(0, len(t) - 1, snapshots).round().astype(int))
    fig = agg_figure((8.0, 4.8), layout="constrained")
    ax_side, ax_front = _gait_axes(fig, pts, config)
    cmap = mpl.colormaps["viridis_r"]
    for j, k in enumerate(idx):
        color = cmap(0.15 + 0.85 * j / max(len(idx) - 1, 1))
        _draw_frame((ax_side, ax_front), pts[k], config, color, color, lw=1.4)
    sm = mpl.cm.ScalarMappable(
        norm=mpl.colors.Normalize(t[idx[0]], t[idx[-1]]),
        cmap=mpl.colors.ListedColormap(cmap(np.linspace(0.15, 1.0, 256))),
    )
    cb = fig.colorbar(sm, ax=[ax_side, ax_front], fraction=0.025, pad=0.02)
    cb.set_label("t (s)", fontsize=8)
    cb.ax.tick_params(labelsize=7)
    fig.suptitle(f"Gait of one step, {len(idx)} snapshots (cf. paper Fig. 9)", fontsize=11)
    return _finish(fig, path)


def animate_gait(
    rollout: Any, config: Any, path: str | os.PathLike, fps: int = 20, *, frames: int = 40
):
    """Animated GIF of the step (side and front views) with the real and reference ZMP.

    Args:
      rollout, config: a :class:`bipedjax.Rollout` and its :class:`bipedjax.Config`.
      path: the .gif to write (parent folders are made).
      fps: frames per second of the GIF (slow motion when frames / fps > Tc).
      frames: number of evenly spaced samples drawn (>= 2; capped at N; t = 0 and Tc included).

    Returns:
      The path written (str).
    """
    if frames < 2:
        raise ValueError(f"animate_gait: frames must be >= 2, got {frames}")
    if fps <= 0:
        raise ValueError(f"animate_gait: fps must be > 0, got {fps}")
    path = _made_path(path)
    pts, zmp, ref = (_finite(_field(rollout, name)) for name in ("points", "zmp", "reference"))
    t = _field(rollout, "times")
    idx = np.unique(np.linspace(0, len(t) - 1, min(frames, len(t))).round().astype(int))

    fig = agg_figure((7.0, 4.4), dpi=80)
    ax_side, ax_front = _gait_axes(fig, pts, config)
    fig.suptitle(
        "black: support (left) leg, orange: swing leg\n"
        "red dot: real ZMP, blue ring: reference ZMP (on the ground)",
        fontsize=9,
        y=0.955,
    )
    clock = fig.text(0.5, 0.985, "", ha="center", va="top", fontsize=9)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.1, top=0.83, wspace=0.12)
    # the axes, ticks and labels are drawn once; each frame moves the same artists to its
    # sample and draws only them onto that background
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    axes = (ax_side, ax_front)
    arts = _draw_frame(axes, pts[idx[0]], config, "k", "tab:orange", lw=1.6)
    for ax in axes:
        arts += ax.plot([0.0], [0.0], "o", ms=7, mfc="none", mec="tab:blue", mew=1.5)
        arts += ax.plot([0.0], [0.0], "o", ms=4, color="tab:red")
    images = []
    for k in idx:
        fig.canvas.restore_region(background)
        lines = [(i, x, y) for i, x, y, _ in _frame_lines(pts[k], config, "k", "k", 1.0)]
        for i in (0, 1):
            lines += [(i, [ref[k, i]], [0.0]), (i, [zmp[k, i]], [0.0])]
        for a, (_, x, y) in zip(arts, lines, strict=True):
            a.set_data(x, y)
        clock.set_text(f"t = {t[k]:.3f} s")
        for a in arts + [clock]:
            fig.draw_artist(a)
        images.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    save_gif(images, path, fps)
    return path


def plot_params(rollout: Any, path: str | os.PathLike | None = None, *, config: Any):
    """The four gait parameters (NARX outputs) S, H, h, n over the step.

    Args:
      rollout: a :class:`bipedjax.Rollout` (``params`` (N, 4) cm, ``times``).
      path: where to save the PNG; None to only return the figure.
      config: its :class:`bipedjax.Config`: the bounds lo/hi (dotted) and H_ref (dashed).

    Returns:
      The matplotlib Figure.
    """
    p = _finite(_field(rollout, "params"))
    t = _field(rollout, "times")
    fig = agg_figure((9.0, 4.6), layout="tight")
    for j, ax in enumerate(fig.subplots(2, 2, sharex=True).ravel()):
        ax.plot(t, p[:, j], "-", color="tab:purple", lw=1.6)
        for b in (config.lo[j], config.hi[j]):
            ax.axhline(b, color="0.5", ls=":", lw=1.0)
        if j == 1:
            ax.axhline(config.h_ref, color="tab:green", ls="--", lw=1.0, label="H_ref")
            ax.legend(fontsize=7)
        _style(ax, _PARAM_LABELS[j], "t (s)" if j >= 2 else "", "cm")
    fig.suptitle("Gait parameters (NARX outputs) over the step", fontsize=11)
    return _finish(fig, path)


def save_all(
    rollout: Any, config: Any, out_dir: str | os.PathLike, prefix: str = ""
) -> dict[str, str]:
    """Write every per-rollout figure into ``out_dir`` (made if missing).

    Args:
      rollout, config: a :class:`bipedjax.Rollout` and its :class:`bipedjax.Config`.
      out_dir: the folder.  prefix: prepended to every file name.

    Returns:
      Un-prefixed file name (``fig7_zmp.png``, ``fig8_joints.png``, ``fig9_gait.png``,
      ``gait.gif``, ``params.png``) -> the path written.
    """
    writers = {  # each writer makes out_dir
        "fig7_zmp.png": lambda p: plot_zmp(rollout, config, p),
        "fig8_joints.png": lambda p: plot_joints(rollout, p),
        "fig9_gait.png": lambda p: plot_gait(rollout, config, p),
        "gait.gif": lambda p: animate_gait(rollout, config, p),
        "params.png": lambda p: plot_params(rollout, p, config=config),
    }
    out = {name: os.path.join(out_dir, f"{prefix}{name}") for name in writers}
    for name, path in out.items():
        writers[name](path)
    return out
