"""Lines of the package (``bipedjax/``, ``wc -l`` of its .py files), split by the issue that
asked for them.

Issue #10 (the redesign) counts the package "for the same features" as before issues #9, #11
and #12 added theirs. This script takes the features those issues added out of the count:
whole modules that exist only for them, and top-level functions and classes (or methods) of
shared modules that serve only them. Anything mixed into shared code (an argparse line of a
later command, a branch inside a shared function) stays in the count, so the "issue #10
features" line is an upper bound. The attribution below is a reading of the issues' texts;
change it there, not in the numbers.

It also counts issue #20's "machinery": optimizers/ without the four algorithm modules,
runner/ and cli/.

Usage: ``python scripts/count_lines.py [--markdown]``
"""

from __future__ import annotations

import argparse
import ast
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "bipedjax"

#: The algorithms, which issue #20's "machinery" leaves out of optimizers/.
ALGORITHM_FILES = tuple(f"optimizers/{a}.py" for a in ("de", "ede", "shade", "lshade"))

#: Modules that exist only for a later issue.
LATER_FILES = {
    "study/design.py": 9,  # `bipedjax design`
    "study/trajectory.py": 9,  # design's spline-trajectory phase
    "study/walk.py": 9,  # the walk card, the servo CSV
    "model/terms.py": 9,  # servo-speed / lift / margin penalties of the design objective
    "runner/config_file.py": 9,  # a robot described in a TOML/JSON file
    "runner/fingerprint.py": 11,  # resume that checks what it resumes
    "runner/distributed.py": 12,  # jax.distributed
    "study/sweep.py": 12,  # `bipedjax sweep`
}

#: (module, top-level name or Class.method) -> the issue it serves alone.
LATER_DEFS = {
    # issue 9: gaits that walk
    ("cli/commands.py", "_design"): 9,
    ("cli/parser.py", "_add_design"): 9,
    ("study/reproduce.py", "_card"): 9,
    # issue 11: trust and fixed cost
    ("cli/app.py", "_exit_now"): 11,  # Ctrl-C while a compile thread runs: 130
    ("cli/__init__.py", "_interrupted_at_start"): 11,
    ("cli/progress.py", "on_sigint"): 11,
    ("cli/progress.py", "check_interrupt"): 11,
    ("cli/progress.py", "quiet_interrupts"): 11,
    ("cli/errors.py", "os_error_message"): 11,  # a full disk: one line, exit 1
    ("cli/commands.py", "EnvironmentFailure"): 11,  # environment problems: exit 1 with the fix
    ("cli/commands.py", "pip_hint"): 11,
    ("cli/parser.py", "_add_optimizer_args"): 11,  # the CLI sets F, CR, EDE's ranges, threshold
    ("cli/commands.py", "_opt_params"): 11,
    ("runner/files.py", "locked"): 11,  # one writer per output folder
    ("runner/files.py", "_read_owner"): 11,
    ("runner/files.py", "_owner_text"): 11,
    ("runner/files.py", "remove_leftovers"): 11,
    ("runner/files.py", "_number_list"): 11,  # booleans / strings refused as weights
    ("runner/training.py", "check_resume"): 11,
    ("runner/training.py", "TrainSpec.fingerprint"): 11,
    ("optimizers/checkpoint.py", "remove_stale_temporaries"): 11,  # temp files of dead writers
    ("optimizers/driver.py", "converged"): 11,  # SciPy's tol/atol stop
    ("optimizers/driver.py", "Control"): 11,  # tol/atol and a leftover chunk as data
    ("optimizers/driver.py", "control"): 11,
    ("runner/loop.py", "_digest"): 11,  # an initial population / x0 in the checkpoint
    ("optimizers/validate.py", "check_tol"): 11,
    ("optimizers/validate.py", "check_x0"): 11,
    ("optimizers/validate.py", "check_init"): 11,
    ("optimizers/validate.py", "_check_points"): 11,
    ("optimizers/validate.py", "check_bounds"): 11,  # SciPy-style bounds
    ("optimizers/base.py", "lhs_population"): 11,  # SciPy's "latinhypercube" init
    ("study/reproduce.py", "_preload"): 11,  # imports while the first chunk compiles
    ("xla_setup.py", "cache_dir"): 11,  # the persistent compilation cache
    ("xla_setup.py", "configure_cache"): 11,
    # issue 12: several processes, sweeps
    ("cli/commands.py", "_sweep"): 12,
    ("cli/parser.py", "_add_sweep"): 12,
    ("cli/parser.py", "_add_process_args"): 12,
    ("cli/app.py", "_join"): 12,
    ("cli/app.py", "_command"): 12,  # was _run: this process or several
}


def _defs(path: pathlib.Path) -> dict[str, tuple[int, int]]:
    """Line spans (first, last, 1-based, decorators included) of top-level defs and methods."""
    spans = {}
    for node in ast.parse(path.read_text()).body:
        kids = [node] + (list(node.body) if isinstance(node, ast.ClassDef) else [])
        for n in kids:
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                name = n.name if n is node else f"{node.name}.{n.name}"
                first = min([n.lineno] + [d.lineno for d in n.decorator_list])
                spans[name] = (first, n.end_lineno)
    return spans


def count() -> dict:
    """Lines per module and per issue; raises if an attribution names nothing."""
    modules = {
        str(p.relative_to(PACKAGE)): len(p.read_text().splitlines())
        for p in sorted(PACKAGE.rglob("*.py"))
    }
    later = {9: 0, 11: 0, 12: 0}
    missing = [f for f in LATER_FILES if f not in modules]
    for f, issue in LATER_FILES.items():
        later[issue] += modules.get(f, 0)
    for (f, name), issue in LATER_DEFS.items():
        span = _defs(PACKAGE / f).get(name) if f in modules else None
        if span is None:
            missing.append(f"{f}:{name}")
            continue
        later[issue] += span[1] - span[0] + 1
    if missing:
        raise SystemExit(f"count_lines: attributed but not found: {', '.join(missing)}")
    total = sum(modules.values())
    machinery = sum(
        n
        for f, n in modules.items()
        if f.split("/")[0] in ("optimizers", "runner", "cli") and f not in ALGORITHM_FILES
    )
    return {
        "modules": modules,
        "total": total,
        "machinery": machinery,
        "later": later,
        "same_features": total - sum(later.values()),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--markdown", action="store_true", help="a Markdown table")
    args = ap.parse_args(argv)
    c = count()
    rows = [("bipedjax/ (all .py files)", c["total"])]
    rows += [(f"features of issue #{i}", -n) for i, n in c["later"].items()]
    rows += [("issue #10's count: the features before #9, #11, #12", c["same_features"])]
    rows += [
        ("issue #20's machinery: optimizers/ but the algorithms, runner/, cli/", c["machinery"])
    ]
    if args.markdown:
        print("| part | lines |\n|---|---|")
        print("\n".join(f"| {k} | {v:,} |" for k, v in rows))
    else:
        width = max(len(k) for k, _ in rows)
        print("\n".join(f"{k:<{width}}  {v:>7,}" for k, v in rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
