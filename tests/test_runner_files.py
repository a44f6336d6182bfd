"""The runner's small pieces: the progress bar, results files (JSON without NaN, atomic
writes), loading weights from every format, and the runner speaking in parameters."""

from __future__ import annotations

import io as _stdio
import os

import numpy as np
import pytest

import bipedjax as bj
from bipedjax import optimizers as opt
from bipedjax.cli.progress import ProgressBar
from bipedjax.runner import files as bio
from bipedjax.runner import training as tr


class _Stream(_stdio.StringIO):
    def __init__(self, tty):
        super().__init__()
        self._tty = tty

    def isatty(self):
        return self._tty


def _progress(gen, best):
    return opt.Progress(
        gen, 4, np.asarray(best, np.float32), np.asarray(best, np.float32), 1234.0, 1.5
    )


def test_progress_bar_tty_plain_and_quiet():
    tty = _Stream(True)
    bar = ProgressBar("EDE", stream=tty)
    bar(_progress(2, [3.0, np.inf]))
    bar(_progress(4, [2.0, 1.0]))
    text = tty.getvalue()
    assert text.count("\r") == 2 and text.endswith("\n") and text.count("\n") == 1
    assert "gen 2/4" in text and "best E 3" in text and "1,234 evals/s" in text
    plain = _Stream(False)
    bar = ProgressBar("DE", stream=plain)
    bar(_progress(2, [3.0]))
    bar(_progress(4, [1.0]))
    assert "\r" not in plain.getvalue() and len(plain.getvalue().splitlines()) == 2
    quiet = _Stream(True)
    bar = ProgressBar("DE", stream=quiet, quiet=True)
    bar(_progress(2, [3.0]))
    bar.message("x")
    assert quiet.getvalue() == ""


def test_json_non_finite_is_null_and_atomic_write(tmp_path):
    obj = {"a": np.float32(np.inf), "b": [1.5, float("nan")], "c": np.arange(2)}
    path = bio.atomic_write_json(tmp_path / "x.json", obj)
    assert bio.read_json(path) == {"a": None, "b": [1.5, None], "c": [0, 1]}
    assert bio.as_float(None) == float("inf")
    assert sorted(os.listdir(tmp_path)) == ["x.json"]
    s = tr.summarize([1.0, None, 3.0])
    assert s["best"] == 1.0 and s["worst"] == float("inf") and s["finite"] == 2


def test_load_weights_picks_the_best_run(tmp_path):
    runs = [
        {"seed": 0, "best_fitness": None, "best_weights": [0.0] * 76},
        {"seed": 1, "best_fitness": 5.0, "best_weights": [1.0] * 76},
    ]
    bio.atomic_write_json(tmp_path / "r.json", {"runs": runs, "config": bj.Config().to_dict()})
    w, info = bio.load_weights(str(tmp_path / "r.json"))
    assert w.dtype == np.float32 and np.all(w == 1.0) and info["run"] == 1
    w, info = bio.load_weights("paper")
    np.testing.assert_array_equal(w, np.asarray(bj.PAPER_WEIGHTS, np.float32))
    with pytest.raises(bio.WeightsError, match="76"):
        bio.load_weights(np.zeros(75))


def test_load_weights_file_formats_round_trip(tmp_path):
    """A .npy (also of shape (1, D)), a JSON list and a JSON object with "weights" or
    "best_weights" give back the same float32 weights; dim=None takes any length."""
    w = np.linspace(-3.0, 3.0, 76).astype(np.float32)
    np.save(tmp_path / "a.npy", w)
    np.save(tmp_path / "b.npy", w[None])
    bio.atomic_write_json(tmp_path / "c.json", w.tolist())
    bio.atomic_write_json(tmp_path / "d.json", {"weights": w.tolist()})
    bio.atomic_write_json(tmp_path / "e.json", {"best_weights": w.tolist()})
    for name in ("a.npy", "b.npy", "c.json", "d.json", "e.json"):
        got, info = bio.load_weights(str(tmp_path / name))
        assert got.dtype == np.float32 and info["source"] == str(tmp_path / name)
        np.testing.assert_array_equal(got, w, err_msg=name)
    got, _ = bio.load_weights(np.zeros(40), dim=None)
    assert got.shape == (40,)


def test_make_spec_names_parameters_not_flags():
    """The runner speaks in parameters; the command line maps them to flags."""
    with pytest.raises(ValueError, match=r"^pop_size=4: must be >= 6"):
        tr.make_spec("ede", pop_size=4)
    with pytest.raises(ValueError, match=r"^f=3: must lie in \[0, 2\] for DE"):
        tr.make_spec("de", params={"f": 3})
    with pytest.raises(ValueError, match=r"^threshold=0.001: not a parameter of DE"):
        tr.make_spec("de", params={"threshold": 1e-3})
    with pytest.raises(ValueError, match=r"^cr_lo=0.9: must be <= cr_hi = 0.8"):
        tr.make_spec("ede", params={"cr_lo": 0.9, "cr_hi": 0.8})
