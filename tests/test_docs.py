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


def test_ceiling_counts_only_the_cells_the_base_gait_fails():
    """``feedback_gains.ceiling_summary``: a held search counts only in a cell the base gait
    fails in the screen (E: searched by the oracle section, held by the screen's walk, so not a
    reaction's gain), and a screen that disagrees with the oracle's walk is counted."""
    fg = _bench("feedback_gains")

    def row(d, held, zero_ok):
        return dict(direction=d, phase=0.25, size=30.0, held=held, zero=dict(success=zero_ok))

    def base(d, ok):
        return dict(direction=d, phase=0.25, size=30.0, success=ok)

    orc = {"rows": [row("A", 5, False), row("B", 0, False), row("E", 2, False)]}
    ceil = {
        "base": [base("A", False), base("B", False), base("C", True), base("D", False)]
        + [base("E", True)],
        "rows": [row("D", 3, False)],
    }
    sm = fg.ceiling_summary(ceil, orc)
    assert sm["cells"] == 5
    assert [b["direction"] for b in sm["failed"]] == ["A", "B", "D"]
    assert [r["direction"] for r in sm["searched"]] == ["A", "B", "D"]
    assert [r["direction"] for r in sm["held"]] == ["A", "D"]
    assert (sm["agree"], sm["both"]) == (2, 3)


def test_transfer_counts_other_directions_the_base_gait_fails():
    """``feedback_gains._transfer_lines``: a schedule "serves" another push only in another
    direction, held with it and failed by the base gait; its own push and pushes the base gait
    holds anyway do not count, and pushes it makes fail are counted apart."""
    fg = _bench("feedback_gains")

    def walk(d, ok, base_ok):
        return dict(direction=d, success=ok, base_success=base_ok, fell=False, tilt=1.0)

    def row(d, walks, calm=True):
        return dict(
            direction=d, phase=0.0, size=20.0, walks=walks, nominal=dict(success=calm, tilt=1.0)
        )

    rows = [  # "own": its own push only; "left": holds forward too; "back": breaks right
        row("right", [walk("right", True, False), walk("left", True, True)]),
        row("left", [walk("left", True, False), walk("forward", True, False)]),
        row("back", [walk("back", True, False), walk("right", False, True)], calm=False),
    ]
    text = "\n".join(fg._transfer_lines({"rows": rows, "seconds": 1.0}, "now"))
    assert "3 of the 3 schedules hold their own push again" in text
    assert "1 of the 3 holds a push of another direction" in text
    assert "1 walk fails a push of another direction that the base gait holds" in text
    assert "2 of the 3 keep the walk without a push held" in text
    assert "| left 20 cm/s at 0 | yes | forward | - | yes, 1.00 |" in text
    assert "| back 20 cm/s at 0 | yes | - | right | no, 1.00 |" in text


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
    data = files.read_json(os.path.join(DOCS, "data", "robustness.json"))
    rr.write_doc(data, str(doc))
    assert doc.read_text() == _read("docs", "ROBUSTNESS.md")
    # the committed data are the summaries (the per-episode measures stay under --out)
    gaits = [g for res in data["robots"].values() for g in res["gaits"].values()]
    assert gaits and all("episodes" not in g and "summary" in g for g in gaits)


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


def test_preview_md_is_its_committed_data_rendered():
    """docs/PREVIEW.md from docs/data/preview_card.json (``preview_card.page``, as
    ``--render-only`` writes it)."""
    pc = _bench("preview_card")
    payload = json.loads(_read("docs", "data", "preview_card.json"))
    assert pc.page(payload, "docs/data/preview_card.json") == _read("docs", "PREVIEW.md")


def test_model_notes_double_support_section_is_its_committed_data_rendered(tmp_path):
    """docs/MODEL_NOTES.md's section "Measured: the best constant gait per f" from
    docs/data/double_support.json, both robots' entries (``double_support.write_doc``, as
    ``--render-only`` writes it); the rest of the page kept."""
    ds = _bench("double_support")
    doc = tmp_path / "MODEL_NOTES.md"
    shutil.copyfile(os.path.join(DOCS, "MODEL_NOTES.md"), doc)
    source = "docs/data/double_support.json"
    data = json.loads(_read(*source.split("/")))
    assert set(data["robots"]) == {ds.DEFAULT, "examples/long_legs.toml"}
    ds.write_doc(data, str(doc), source)
    assert doc.read_text() == _read("docs", "MODEL_NOTES.md")
    assert ds.render(data, source) in doc.read_text()


#: The sections of docs/PERFORMANCE.md written by the scripts that had none before issue 22's
#: log (docs/log/): (script, its committed JSON).
_NEW_SECTIONS = [
    ("fitness_throughput", "docs/data/fitness_throughput.json"),
    ("optimizer_bookkeeping", "docs/data/optimizer_bookkeeping.json"),
    ("robustness_speed", "docs/data/robustness_speed.json"),
    ("kernel_variants", "docs/data/kernel_layouts.json"),  # --section layouts
]


@pytest.mark.parametrize("script, source", _NEW_SECTIONS)
def test_new_sections_are_their_committed_data_rendered(tmp_path, script, source):
    """The fitness-throughput, bookkeeping, robustness-battery and carry-layout sections of
    docs/PERFORMANCE.md from their docs/data/ JSON, by ``benchmarks/<script>.py --render-only``
    on a copy of the page: the copy equals the page byte for byte."""
    doc = tmp_path / "PERFORMANCE.md"
    shutil.copyfile(os.path.join(DOCS, "PERFORMANCE.md"), doc)
    subprocess.run(
        [
            sys.executable,
            os.path.join(BENCH, f"{script}.py"),
            "--render-only",
            "--out",
            source,
            "--doc",
            str(doc),
        ],
        check=True,
        cwd=ROOT,
        capture_output=True,
        timeout=300,
    )
    assert doc.read_text() == _read("docs", "PERFORMANCE.md")
    data = json.loads(_read(*source.split("/")))
    assert _bench(script).render(data, source) in doc.read_text()


def test_every_marked_section_is_checked():
    """Every ``<!-- X writes from here -->`` section of docs/PERFORMANCE.md and docs/SCALING.md
    is one the tests above render again (a new script-written section needs its test)."""
    import re

    want = {
        "PERFORMANCE.md": {
            "fitness_throughput.py",
            "optimizer_bookkeeping.py",
            "kernel_variants.py --section layouts",
            "kernel_variants.py",
            "fixed_cost.py",
            "robustness_speed.py",
        },
        "SCALING.md": {"multiprocess_overhead.py"},
    }
    for page, names in want.items():
        text = _read("docs", page)
        begins = re.findall(r"<!-- (.+?) writes from here; do not edit by hand -->", text)
        ends = re.findall(r"<!-- (.+?) writes up to here -->", text)
        assert sorted(begins) == sorted(ends) == sorted(names), page


def _slugs(markdown: str) -> set[str]:
    """The anchors GitHub gives the headings of a page (lower case, punctuation but ``-`` and
    ``_`` dropped, spaces as ``-``, ``-1``, ``-2`` ... for repeats; code fences skipped)."""
    import re

    seen: dict[str, int] = {}
    out = set()
    fence = False
    for line in markdown.splitlines():
        if line.startswith("```"):
            fence = not fence
        m = None if fence else re.match(r"#{1,6} (.+)", line)
        if not m:
            continue
        slug = re.sub(r"[^\w\- ]", "", m.group(1).strip().lower()).replace(" ", "-")
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        out.add(slug if n == 0 else f"{slug}-{n}")
    return out


def test_relative_links_of_the_docs_resolve():
    """Every relative link of README.md and of docs/ (the logs too) names a file that exists
    and, with ``#anchor``, a heading of it (GitHub's anchors)."""
    import re

    pages = [os.path.join(ROOT, "README.md")] + [
        os.path.join(d, n) for d, _, ns in os.walk(DOCS) for n in ns if n.endswith(".md")
    ]
    checked = 0
    for page in pages:
        with open(page) as fh:
            text = re.sub(r"```.*?```", "", fh.read(), flags=re.S)  # code is not links
        for target in re.findall(r"\]\(([^)\s]+)\)", text):
            if re.match(r"[a-z]+:", target):
                continue
            path, _, anchor = target.partition("#")
            dest = os.path.normpath(os.path.join(os.path.dirname(page), path)) if path else page
            assert os.path.exists(dest), f"{page}: {target}"
            if anchor and dest.endswith(".md"):
                with open(dest) as fh:
                    assert anchor in _slugs(fh.read()), f"{page}: {target}"
            checked += 1
    assert checked > 20


def test_logs_say_what_they_are():
    """Every page of docs/log/ opens with the notebook's header: where it came from, that it is
    not regenerated, and a link back to its page."""
    logs = sorted(n for n in os.listdir(os.path.join(DOCS, "log")) if n.endswith(".md"))
    assert {"PERFORMANCE.md", "SCALING.md", "DESIGN.md", "ROBUSTNESS.md", "SIM.md"} <= set(logs)
    for page in logs:
        text = _read("docs", "log", page)
        assert text.startswith("# Lab notebook"), page
        assert f"docs/{page}" in " ".join(text.split()[:40]), page
        assert "Not regenerated" in text or "Not\nregenerated" in text, page
        assert "(../" in text, page


def test_count_lines_attributes_only_code_that_exists():
    """scripts/count_lines.py (docs/ARCHITECTURE.md, "Size") names functions by issue; a rename
    left one dangling (``cli/app.py:_run``) and the script refused to count. Its totals are
    the modules' line counts: the package, and issue #20's machinery (optimizers/ without
    the four algorithms, runner/, cli/)."""
    import runpy

    count = runpy.run_path(os.path.join(ROOT, "scripts", "count_lines.py"))["count"]()
    lines = {}
    for folder, _, names in os.walk(os.path.join(ROOT, "bipedjax")):
        for n in names:
            if n.endswith(".py"):
                path = os.path.join(folder, n)
                with open(path) as fh:
                    lines[os.path.relpath(path, os.path.join(ROOT, "bipedjax"))] = len(
                        fh.read().splitlines()
                    )
    assert count["total"] == sum(lines.values())
    algorithms = {f"optimizers{os.sep}{a}.py" for a in ("de", "ede", "shade", "lshade")}
    parts = (f"optimizers{os.sep}", f"runner{os.sep}", f"cli{os.sep}")
    machinery = sum(n for f, n in lines.items() if f.startswith(parts) and f not in algorithms)
    assert count["machinery"] == machinery
    assert 0 < count["same_features"] < count["total"]


def test_reflex_md_is_its_committed_data_rendered():
    """docs/REFLEX.md from docs/data/reflex_laws.json (``reflex_laws.render``)."""
    rl = _bench("reflex_laws")
    out = json.loads(_read("docs", "data", "reflex_laws.json"))
    assert rl.render(out) == _read("docs", "REFLEX.md")


def test_reflex_reading_holds_the_in_sample_gain_apart():
    """``reflex_laws.reading``: a gain of +10 points on the standard battery is called in sample
    and does not make the held-out verdict; only a held-out gain of +10 points drops it."""
    rl = _bench("reflex_laws")

    def counts(gained, lost, pushes=80):
        return dict(gained=gained, lost=lost, pushes=pushes)

    out = {"library": dict(standard=counts(9, 0), random=counts(1, 2))}
    text = rl.reading(out)
    assert "+11.2 points" in text and "at least the +10" in text and "in sample" in text
    assert "-1.2 points" in text
    assert "no law tried here holds pushes drawn at random, which it was not built for, by +10" in (
        text
    )
    out["library"]["random"] = counts(9, 0)
    assert "no law tried" not in rl.reading(out)


def test_reflex_near_picks_are_counted_by_neighbour_kind():
    """``reflex_laws._near_picks``: the size neighbours and the phase neighbours of a held cell
    are told apart by their place in ``near_pushes``' order; a pick counts when it is that
    cell, and the phase neighbours' picks of the smallest push size are counted."""
    rl = _bench("reflex_laws")
    home = [["back", 0.25, 20.0]] * 4 + [["right", 0.5, 30.0]] * 4
    picks = [
        ["back", 0.25, 20.0],  # size x0.9: right
        ["back", 0.25, 30.0],  # size x1.1: wrong
        ["back", 0.25, 5.0],  # phase +0.02: wrong, smallest size
        ["back", 0.25, 20.0],  # phase +0.04: right
        ["right", 0.5, 30.0],
        ["right", 0.5, 30.0],
        ["right", 0.5, 5.0],
        None,
    ]
    text = rl._near_picks({"near": {"picks": picks}, "near_home": home})
    assert "near in 3 of 4, for the phase neighbours in 1 of 4; 2 of these picked a cell of 5" in (
        text
    )
