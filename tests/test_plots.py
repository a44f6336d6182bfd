"""Tests of bipedjax.plots: every output is a valid, non-empty, small file with the right
content, plots survive +inf histories, and the caller's matplotlib state is left alone."""

import os
import subprocess
import sys

import matplotlib
import numpy as np
import pytest
from PIL import Image

import bipedjax as bj
from bipedjax import plots

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
GIF_MAGICS = (b"GIF87a", b"GIF89a")


@pytest.fixture(scope="module")
def cfg():
    return bj.Config(accel="ad")


@pytest.fixture(scope="module")
def ro(cfg):
    return bj.rollout(np.zeros(76, np.float32), cfg)


def _check_png(path, max_bytes=300_000):
    assert os.path.isfile(path)
    size = os.path.getsize(path)
    assert 1000 < size < max_bytes, size
    with open(path, "rb") as f:
        assert f.read(8) == PNG_MAGIC
    with Image.open(path) as im:
        im.verify()
    with Image.open(path) as im:
        assert im.format == "PNG"
        w, h = im.size
        assert w >= 300 and h >= 200
        # Not a blank canvas: some pixels are far from white.
        a = np.asarray(im.convert("L"))
        assert (a < 128).mean() > 0.002


def test_plot_zmp(ro, cfg, tmp_path):
    p = tmp_path / "zmp.png"
    fig = plots.plot_zmp(ro, cfg, p, title="t")
    _check_png(p)
    assert len(fig.axes) == 2
    ax = fig.axes[0]
    # Support foot + two swing-foot outlines, the config's 10 x 6 cm, swing feet at y = -w.
    rects = [r for r in ax.patches]
    assert len(rects) == 3
    S = float(np.mean(np.asarray(ro.params)[:, 0]))
    centres = sorted((r.get_x() + r.get_width() / 2, r.get_y() + r.get_height() / 2) for r in rects)
    np.testing.assert_allclose(centres, [(-S / 2, -cfg.w), (0.0, 0.0), (S / 2, -cfg.w)], atol=1e-9)
    assert all(np.isclose(r.get_width(), 10.0) and np.isclose(r.get_height(), 6.0) for r in rects)
    # The real ZMP curve drawn is the rollout's.
    real = [ln for ln in ax.lines if ln.get_label() == "real ZMP"][0]
    np.testing.assert_allclose(real.get_xydata(), np.asarray(ro.zmp), rtol=1e-6)


def test_plot_zmp_config_foot_and_exploded_loop(ro, cfg):
    big = ro._replace(zmp=np.asarray(ro.zmp) * 1e4)
    big = big._replace(zmp=np.where(np.arange(len(ro.times))[:, None] == 5, np.inf, big.zmp))
    fig = plots.plot_zmp(big, cfg.replace(foot_length=8.0, foot_width=4.0))
    ax = fig.axes[0]
    assert all(
        np.isclose(r.get_width(), 8.0) and np.isclose(r.get_height(), 4.0) for r in ax.patches
    )
    # View held near the feet, with a note.
    assert ax.get_xlim()[1] < 100
    assert any("leaves the view" in t.get_text() for t in ax.texts)
    fig.canvas.draw()


def test_plot_joints(ro, tmp_path):
    p = tmp_path / "joints.png"
    fig = plots.plot_joints(ro, p)
    _check_png(p)
    assert len(fig.axes) == 10
    titles = [ax.get_title() for ax in fig.axes]
    for j in range(1, 11):
        assert any(f"theta_{{{j}}}" in t for t in titles), j
    deg = np.degrees(np.asarray(ro.theta))
    for j, ax in enumerate(fig.axes):
        np.testing.assert_allclose(ax.lines[0].get_ydata(), deg[:, j], rtol=1e-6, atol=1e-9)


def test_plot_gait_and_params(ro, cfg, tmp_path):
    p = tmp_path / "gait.png"
    fig = plots.plot_gait(ro, cfg, p, snapshots=5)
    _check_png(p)
    side = fig.axes[0]
    # The support sole stays on the ground, and the flat feet are at ankle z - d1.
    ys = np.concatenate([ln.get_ydata() for ln in side.lines])
    assert np.nanmin(ys) == pytest.approx(0.0, abs=1e-5)
    q = tmp_path / "params.png"
    fig = plots.plot_params(ro, q, config=cfg)
    _check_png(q)
    assert len(fig.axes) == 4
    np.testing.assert_allclose(
        fig.axes[2].lines[0].get_ydata(), np.asarray(ro.params)[:, 2], rtol=1e-6
    )


def test_animate_gait(ro, cfg, tmp_path):
    p = tmp_path / "gait.gif"
    out = plots.animate_gait(ro, cfg, p, fps=10, frames=12)
    assert out == str(p)
    size = os.path.getsize(p)
    assert 1000 < size < 2_000_000
    with open(p, "rb") as f:
        assert f.read(6) in GIF_MAGICS
    with Image.open(p) as im:
        assert im.format == "GIF"
        assert im.n_frames == 12


def test_plot_convergence_inf_and_wall(tmp_path):
    G = 30
    de = np.array([np.geomspace(1e4, 500, G + 1), np.geomspace(2e4, 300, G + 1)])
    ede = de * 0.8
    ede[0, :5] = np.inf  # an exploded start
    other = np.full((1, G + 1), np.inf)  # nothing finite at all
    p = tmp_path / "conv.png"
    fig = plots.plot_convergence({"DE": de, "EDE": ede, "CMA-ES": other}, p)
    _check_png(p)
    ax = fig.axes[0]
    assert ax.get_yscale() == "log"
    lines = {ln.get_gid(): ln for ln in ax.lines if ln.get_gid()}
    assert not any(np.isinf(ln.get_ydata()).any() for ln in ax.lines)
    # Mean over the finite runs: first 5 points from run 1 only.
    m = lines["EDE/mean"].get_ydata()
    np.testing.assert_allclose(m[:5], ede[1, :5])
    np.testing.assert_allclose(m[5:], ede[:, 5:].mean(axis=0))
    np.testing.assert_allclose(lines["DE/mean"].get_ydata(), de.mean(axis=0))
    # Colours: DE blue, EDE red, others neither; runs dashed, means solid.
    to_rgb = matplotlib.colors.to_rgb
    assert to_rgb(lines["DE/mean"].get_color()) == to_rgb("tab:blue")
    assert to_rgb(lines["EDE/mean"].get_color()) == to_rgb("tab:red")
    assert to_rgb(lines["CMA-ES/mean"].get_color()) not in (to_rgb("tab:blue"), to_rgb("tab:red"))
    assert lines["DE/run0"].get_linestyle() == "--" and lines["DE/mean"].get_linestyle() == "-"
    assert lines["DE/mean"].get_linewidth() > lines["DE/run0"].get_linewidth()

    fig = plots.plot_convergence(
        {"DE": de, "EDE": ede}, wall_times={"DE": [10.0, 20.0], "EDE": [30.0, 30.0]}, x="wall"
    )
    lines = {ln.get_gid(): ln for ln in fig.axes[0].lines if ln.get_gid()}
    assert lines["DE/run1"].get_xdata()[-1] == pytest.approx(20.0)
    assert lines["DE/mean"].get_xdata()[-1] == pytest.approx(15.0)
    assert "wall" in fig.axes[0].get_xlabel()
    with pytest.raises(ValueError):
        plots.plot_convergence({"DE": de}, x="wall")
    with pytest.raises(ValueError):
        plots.plot_convergence({"DE": de}, x="seconds")


def test_save_all(ro, cfg, tmp_path):
    out = plots.save_all(ro, cfg, tmp_path / "sub", prefix="best_")
    expected = {"fig7_zmp.png", "fig8_joints.png", "fig9_gait.png", "gait.gif", "params.png"}
    assert set(out) == expected
    for name, path in out.items():
        assert os.path.basename(path) == "best_" + name
        if name.endswith(".png"):
            _check_png(path)
    with Image.open(out["gait.gif"]) as im:
        assert im.n_frames > 1
    assert os.path.getsize(out["gait.gif"]) < 2_000_000


def test_no_global_matplotlib_state_change(ro, cfg, tmp_path):
    import matplotlib.pyplot as plt

    original = matplotlib.get_backend()
    plt.switch_backend("svg")  # a caller on some other (non-Agg) backend
    try:
        before_figs = plt.get_fignums()
        plots.plot_joints(ro, tmp_path / "a.png")
        plots.plot_convergence({"DE": np.ones((2, 3))})
        plots.animate_gait(ro, cfg, tmp_path / "a.gif", frames=3)
        assert matplotlib.get_backend() == "svg"
        assert plt.get_fignums() == before_figs
    finally:
        plt.switch_backend(original)


@pytest.mark.slow
def test_import_does_not_load_matplotlib():
    code = (
        "import sys, bipedjax, bipedjax.plots; "
        "bad = [m for m in sys.modules if m.startswith('matplotlib')]; "
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
