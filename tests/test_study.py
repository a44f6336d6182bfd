"""benchmarks/study.py --quick end to end: the raw JSON's schema, pairing by design, the ablations'
common random numbers, and that study_render.py rebuilds the markdown from the JSON alone."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "benchmarks"))

import study  # noqa: E402
import study_render  # noqa: E402


pytestmark = pytest.mark.slow  # the quick study runs benchmarks/study.py in a subprocess


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    cmd = [
        sys.executable,
        os.path.join(ROOT, "benchmarks", "study.py"),
        "--quick",
        "--doc",
        str(out / "RESULTS.md"),
        "--img-dir",
        str(out / "img"),
        "--json",
        str(out / "results.json"),
        "--cache-dir",
        "",
        "--bench-json",
        "",
    ]
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    subprocess.run(cmd, check=True, cwd=ROOT, env=env, capture_output=True, timeout=900)
    with open(out / "results.json") as fh:
        raw = json.load(fh)
    return out, raw


def test_schema(quick):
    _, raw = quick
    assert raw["schema"] == study.SCHEMA
    for k in ("args", "machine", "model", "seeding", "modes", "cross", "cards"):
        assert k in raw
    a = raw["args"]
    assert a["seeds"] == 3 and a["ablations"] and a["modes"] == ["fd"]
    m = raw["modes"]["fd"]
    assert set(m["variants"]) == {"de", "ede", "de+adam", "ede+adam"}
    assert set(m["ablations"]) == set(study.ABLATIONS)
    g0, g1 = a["generations"], a["budgets"][0]
    assert set(m["budgets"]) == {str(g0), str(g1)}
    for name, v in {**{k: m["variants"][k] for k in ("de", "ede")}, **m["ablations"]}.items():
        assert v["seeds"] == study.paired_seeds(3), name
        assert len(v["best_f"]) == 3 and np.shape(v["best_x"]) == (3, study.D)
        assert np.shape(v["history"]) == (3, len(v["grid"])) and v["grid"][-1] == g0
        assert v["evaluations"] == [study.NP * (g0 + 1)] * 3
        h = np.asarray(v["history"], float)
        assert np.all(np.diff(h, axis=1) <= 0)  # best-so-far
        np.testing.assert_array_equal(h[:, -1], v["best_f"])
        lh = m["long_histories"][name]
        assert lh["grid"][-1] == g1 and np.shape(lh["history"]) == (3, len(lh["grid"]))
        np.testing.assert_array_equal(
            np.asarray(lh["history"])[:, -1], m["budgets"][str(g1)][name]["best_f"]
        )


def test_runs_pair_by_design(quick):
    """Run r of every algorithm and ablation starts from the same initial population."""
    _, raw = quick
    m = raw["modes"]["fd"]
    first = [
        np.asarray(v["history"])[:, 0]
        for v in [m["variants"]["de"], m["variants"]["ede"], *m["ablations"].values()]
    ]
    for f in first[1:]:
        np.testing.assert_array_equal(f, first[0])


def test_ablations_share_random_numbers(quick):
    """Where neither EDE nor an ablation ever searched locally, the threshold and the switch made
    no difference: the runs are bit-identical (common random numbers)."""
    _, raw = quick
    m = raw["modes"]["fd"]
    for g, b in m["budgets"].items():
        ede = b["ede"]
        for name in ("ede: no threshold switch (global only)", "ede: threshold 1e-3 (paper §3)"):
            ab = b[name]
            for r in range(3):
                if ede["local_generations"][r] == 0 and (
                    ab["local_generations"][r] == 0 or "global only" in name
                ):
                    assert ab["best_f"][r] == ede["best_f"][r], (g, name, r)
        glob = b["ede: no threshold switch (global only)"]["local_generations"]
        assert glob == [0, 0, 0]


def test_render_reproduces_the_markdown(quick, tmp_path):
    out, raw = quick
    doc = (out / "RESULTS.md").read_text()
    assert study_render.render(raw, None, img_dir=None, bench_json="") == doc
    assert "**This is a partial study**" in doc and "3 seeds (paired runs)" in doc
    study.main(
        [
            "--render-only",
            str(out / "results.json"),
            "--doc",
            str(tmp_path / "R.md"),
            "--img-dir",
            "",
            "--bench-json",
            "",
        ]
    )
    assert (tmp_path / "R.md").read_text() == doc
    assert {p.name for p in (out / "img").iterdir()} >= {"anytime_fd.png", "ecdf_fd.png"}


def test_race_table_renders_with_its_family(quick):
    """The equal-wall-clock section (not in the quick preset) from a race entry of the schema
    study.race writes: Mann-Whitney against EDE, Holm over the contenders."""
    _, raw = quick
    raw = json.loads(json.dumps(raw))
    card = next(c["card"] for c in raw["cards"] if "card" in c)
    v = raw["modes"]["fd"]["variants"]
    raw["args"]["race_seconds"] = 5.0
    raw["race"] = {
        n: {
            "best_x": v[n]["best_x"],
            "best_f": v[n]["best_f"],
            "generations": [40] * 3,
            "pop_size": 50,
            "wall_s": 5.0,
            "compile_s": 1.0,
            "evaluations_per_run": 2050,
            "cards": [card] * 3,
            "best_card": card,
        }
        for n in ("de", "ede")
    }
    doc = study_render.render(raw, None, img_dir=None, bench_json="")
    assert "## Equal wall clock" in doc
    t = study_render.analyse(study_render.load(raw))["race"]
    assert [(x["a"], x["b"], x["test"]) for x in t] == [("de", "ede", "Mann-Whitney U")]
    assert t[0]["p_holm"] == t[0]["p_two_sided"]  # a family of one
