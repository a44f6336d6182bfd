"""The measured docs are what their scripts write: each page with committed raw data
(docs/data/: RESULTS.md, DESIGN.md, FEEDBACK.md, ROBUSTNESS.md, BENCHMARKS.md, the newest
fixed-cost and kernel sections of PERFORMANCE.md and the multi-process one of SCALING.md)
rendered again from it equals the page in the repository byte for byte, and every command of
scripts/regenerate_docs.sh is one its script accepts.

The full regeneration (hours on 2 cores) is not run here; this is its small version: the
renderers from the committed numbers, and every flag the script passes checked by the
benchmark's own argument parser (a shim runs each script up to its ``parse_args`` and stops).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BENCH = os.path.join(ROOT, "benchmarks")
DOCS = os.path.join(ROOT, "docs")


def _bench(name: str):
    """A module of benchmarks/ (they import their siblings, e.g. ``_common``, by name)."""
    if BENCH not in sys.path:
        sys.path.insert(0, BENCH)
    return __import__(name)


def _read(*parts: str) -> str:
    with open(os.path.join(ROOT, *parts)) as fh:
        return fh.read()


def test_results_md_is_its_committed_data_rendered(tmp_path):
    """docs/RESULTS.md from docs/data/results.json (``study.py --render-only``, no figures)."""
    doc = tmp_path / "RESULTS.md"
    subprocess.run(
        [
            sys.executable,
            os.path.join(BENCH, "study.py"),
            "--render-only",
            os.path.join(DOCS, "data", "results.json"),
            "--doc",
            str(doc),
            "--img-dir",
            "",
        ],
        check=True,
        cwd=ROOT,
        capture_output=True,
        timeout=600,
    )
    assert doc.read_text() == _read("docs", "RESULTS.md")


def test_design_md_is_its_committed_data_rendered():
    """docs/DESIGN.md from docs/data/design_targets.json (``design_targets.page``)."""
    dt = _bench("design_targets")
    payload = json.loads(_read("docs", "data", "design_targets.json"))
    assert dt.page(payload, "docs/data/design_targets.json") == _read("docs", "DESIGN.md")


def test_feedback_md_is_its_committed_data_rendered():
    """docs/FEEDBACK.md from docs/data/feedback_gains.json (``feedback_gains.render``)."""
    fg = _bench("feedback_gains")
    out = json.loads(_read("docs", "data", "feedback_gains.json"))
    assert fg.render(out) == _read("docs", "FEEDBACK.md")


def test_benchmarks_md_is_its_committed_data_rendered():
    """docs/BENCHMARKS.md from docs/data/bbob.json (``bbob.render_doc``), with the ECDF figures
    that docs/img holds; every figure the page shows is there."""
    bbob = _bench("bbob")
    summary = json.loads(_read("docs", "data", "bbob.json"))
    figs = sorted(
        int(n[len("bbob_ecdf_") : -len("D.png")])
        for n in os.listdir(os.path.join(DOCS, "img"))
        if n.startswith("bbob_ecdf_") and n.endswith("D.png")
    )
    assert figs == summary["settings"]["dims"]
    assert bbob.render_doc(summary, figs) == _read("docs", "BENCHMARKS.md")


def test_robustness_md_is_its_committed_data_rendered(tmp_path):
    """docs/ROBUSTNESS.md's generated section from docs/data/robustness.json
    (``robustness_report.write_doc``, as ``--render-only`` writes it)."""
    rr = _bench("robustness_report")
    from bipedjax.runner import files

    doc = tmp_path / "ROBUSTNESS.md"
    shutil.copyfile(os.path.join(DOCS, "ROBUSTNESS.md"), doc)
    rr.write_doc(files.read_json(os.path.join(DOCS, "data", "robustness.json")), str(doc))
    assert doc.read_text() == _read("docs", "ROBUSTNESS.md")


@pytest.mark.parametrize(
    "script, page",
    [
        ("fixed_cost", "PERFORMANCE.md"),
        ("kernel_variants", "PERFORMANCE.md"),
        ("multiprocess_overhead", "SCALING.md"),
    ],
)
def test_marked_sections_are_their_committed_data_rendered(tmp_path, script, page):
    """The newest fixed-cost and kernel sections of docs/PERFORMANCE.md and the multi-process
    section of docs/SCALING.md from docs/data/<script>.json (``<script>.write_doc``, as
    ``--render-only`` writes it); the rest of the page kept."""
    mod = _bench(script)
    doc = tmp_path / page
    shutil.copyfile(os.path.join(DOCS, page), doc)
    source = f"docs/data/{script}.json"
    data = json.loads(_read(*source.split("/")))
    mod.write_doc(data, str(doc), source)
    assert doc.read_text() == _read("docs", page)
    assert mod.render(data, source) in doc.read_text()


#: Runs ``benchmarks/X.py ARGS`` up to its argument parser: a bad flag exits 2 (argparse's
#: message), good ones exit 0 before any work (a script that parses nothing fails the test).
_SHIM = """
import argparse, os, runpy, sys
def parsed(self, *a, **k):
    ns = real(self, *a, **k)
    print("PARSED", flush=True)
    os._exit(0)
real = argparse.ArgumentParser.parse_args
argparse.ArgumentParser.parse_args = parsed
sys.argv = sys.argv[1:]
sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
runpy.run_path(sys.argv[0], run_name="__main__")
print("NOT PARSED", flush=True)
sys.exit(3)
"""


@pytest.mark.slow
def test_every_regenerate_docs_command_parses(tmp_path):
    """scripts/regenerate_docs.sh with each ``$PY benchmarks/X.py ...`` run by the shim."""
    log = tmp_path / "calls.log"
    shim = tmp_path / "py"
    shim.write_text(
        "#!/usr/bin/env bash\n"
        f'echo "$*" >> {log}\n'
        f'exec {sys.executable} -c {_shell_quote(_SHIM)} "$@"\n'
    )
    shim.chmod(0o755)
    env = dict(os.environ, PY=str(shim), SKIP_INSTALL="1", ALLOW_DIRTY="1")
    p = subprocess.run(
        ["bash", os.path.join(ROOT, "scripts", "regenerate_docs.sh")],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    calls = log.read_text().splitlines()
    scripts = {c.split()[0] for c in calls}
    listed = {f"benchmarks/{n}" for n in os.listdir(BENCH) if n.endswith(".py") and not n[0] == "_"}
    # the benchmarks no doc quotes (peers, the XLA-flag study, the study's renderer) are run
    # by hand; every other one is in the script
    by_hand = {
        "benchmarks/peers.py",
        "benchmarks/study_render.py",
        "benchmarks/xla_flags.py",
    }
    assert scripts == listed - by_hand, sorted(scripts ^ (listed - by_hand))
    assert p.stdout.count("PARSED") == len(calls) and "NOT PARSED" not in p.stdout
    assert shutil.which("git") is None or "regenerating at commit" in p.stdout


def _shell_quote(text: str) -> str:
    return "'" + text.replace("'", "'\"'\"'") + "'"
