"""The COCO/BBOB experiment of benchmarks/bbob.py at a tiny size (skipped without cocoex).

The optimizers see ``f - f_opt`` of the observed ``cocoex`` problem: checked against an
independent evaluation (``cocoex.BareProblem``, unobserved) and at the known optimum; one run of
bipedjax's L-SHADE goes through COCO's logger, whose files must hold exactly the evaluations
the script counted.
"""

from __future__ import annotations

import json
import os
import re
import sys

import numpy as np
import pytest

cocoex = pytest.importorskip("cocoex")
sys.path.insert(0, os.path.join(os.path.dirname(__file__), os.pardir, "benchmarks"))
import bbob  # noqa: E402


@pytest.mark.parametrize("fid,dim,inst", [(1, 2, 1), (8, 3, 2), (15, 5, 3), (21, 2, 4)])
def test_objective_is_cocoex_minus_fopt(tmp_path, fid, dim, inst):
    bare = cocoex.BareProblem("bbob", fid, dim, inst)
    fopt, xopt = bare.best_value(), np.asarray(bare.best_parameter())
    suite = cocoex.Suite("bbob", f"instances: {inst}", f"dimensions: {dim} function_indices: {fid}")
    problem = suite[0]
    obj = bbob.Objective(problem, budget=12, fopt=fopt)
    x = np.random.default_rng(fid).uniform(-5, 5, (10, dim))
    f = obj(x)
    np.testing.assert_allclose(f, [bare(row) - fopt for row in x], rtol=1e-12, atol=1e-12)
    assert obj.best == np.min(f) and problem.evaluations == 10
    obj(x[:1])
    assert abs(obj(xopt[None])[0]) < 1e-9, "f(x_opt) - f_opt is not 0"  # the 12th: budget spent
    assert problem.final_target_hit
    with pytest.raises(bbob.OutOfBudget):
        obj(x[:1])
    assert problem.evaluations == 12
    problem.free()
    fresh = suite[0]
    short = bbob.Objective(fresh, budget=3, fopt=fopt)  # the budget alone stops it
    assert np.all(np.isfinite(short(x[:3]))) and not fresh.final_target_hit
    with pytest.raises(bbob.OutOfBudget):
        short(x[:1])
    assert fresh.evaluations == 3
    fresh.free()


def test_lshade_run_is_logged_by_cocoex(tmp_path):
    rows = bbob.experiment("lshade", 2, [3], [1], 100, str(tmp_path))  # Rastrigin, 200 evals
    assert len(rows) == 1 and rows[0]["evals"] == 200 and rows[0]["restarts"] >= 1
    info = (tmp_path / "exdata" / "lshade" / "d02" / "bbobexp_f3.info").read_text()
    assert "algId = 'L-SHADE'" in info and "DIM = 2" in info
    evals, best = re.search(r"1:(\d+)\|([-+.\deE]+)", info).groups()
    assert int(evals) == rows[0]["evals"], "COCO logged another number of evaluations"
    np.testing.assert_allclose(float(best), rows[0]["best"], rtol=0.06)  # .info: 2 digits
    dat = (tmp_path / "exdata" / "lshade" / "d02" / "data_f3" / "bbobexp_f3_DIM2.dat").read_text()
    logged = [float(line.split()[2]) for line in dat.splitlines() if line[:1].isdigit()]
    assert min(logged) == pytest.approx(rows[0]["best"], rel=1e-6)  # best f - f_opt recorded
    assert bbob.fractions(rows)[2] == np.mean(rows[0]["best"] <= bbob.TARGETS + 1e-20)


def test_units_resume_and_an_unfinished_one_is_left_out(tmp_path):
    """A finished (algorithm, dimension) unit is not run again; ``--post-only`` gathers the
    finished ones, names an unfinished one and moves its partial COCO data out of cocopp's way."""
    out = str(tmp_path)
    small = ["--functions", "1", "--instances", "1", "--budget-mult", "20", "--out", out]
    assert bbob.main(["--dims", "2", "--algos", "de,ede", "--no-post", *small]) == 0
    first = (tmp_path / "units" / "de_d02.json").read_text()
    assert bbob.main(["--dims", "2,3", "--algos", "de", "--no-post", *small]) == 0
    assert (tmp_path / "units" / "de_d02.json").read_text() == first  # skipped, not rerun
    os.makedirs(tmp_path / "exdata" / "ede" / "d03")  # as a killed unit leaves it
    args = ["--dims", "2,3", "--algos", "de,ede", "--post-only", "--no-post", *small]
    assert bbob.main(args) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["missing"] == [["ede", 3]]
    assert summary["gathered"] and "--post-only" not in summary["command"]
    assert set(summary["unit_seconds"]["de"]) == {"2", "3"}
    assert set(summary["unit_seconds"]["ede"]) == {"2"}
    assert not (tmp_path / "exdata" / "ede" / "d03").exists()
    assert (tmp_path / "partial" / "ede" / "d03").is_dir()
    doc = tmp_path / "docs" / "BENCHMARKS.md"
    os.makedirs(doc.parent)
    bbob.write_doc(str(doc), {**summary, "post_s": 0.0}, str(tmp_path / "no-ppdata"))
    rows = {line.split(" | ")[0]: line for line in doc.read_text().splitlines()}
    assert "| not run |" in rows["| EDE"] and "not run" not in rows["| DE"]
    assert "units not run** (left out of the figures and the table): EDE 3-D" in doc.read_text()
    with pytest.raises(SystemExit, match="other settings"):
        bbob.main(["--dims", "2", "--algos", "de", "--budget-mult", "30", "--out", out])
