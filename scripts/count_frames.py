"""The frames a flag's value passes from the command line to the arithmetic (issue #20).

Runs ``bipedjax train --lam 0.5`` (one run, two generations, NP 8, no files kept) under a
profile hook and records the package's own frames (``bipedjax/``; JAX's and the standard
library's are not counted) on two stacks:

* the main thread's when :func:`bipedjax.runner.loop.run` is entered: the flag is parsed in
  ``cli.app.main``, becomes ``Config.lam`` in the command and a leaf of the objective, which
  the host loop hands to the compile thread;
* the main thread's where that hand-off happens (the first ``ThreadPoolExecutor.submit``
  below ``run``): the frames inside ``run`` that start the compile;
* the compile thread's when :func:`bipedjax.model.loop.closed_loop` is entered (traced): the
  function whose body multiplies E1 and E2 by ``config.lam`` (eq. 11).

The count is main + compile (the convention of issue #20's "about 20 frames"), and with the
hand-off frames. Usage: ``python scripts/count_frames.py [--markdown]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading

#: Where each stack is read: (module path under the package, function name).
MAIN_END = ("bipedjax/runner/loop.py", "run")
ARITHMETIC = ("bipedjax/model/loop.py", "closed_loop")
#: The standard library's call that hands the compile to its thread.
HANDOFF = ("concurrent/futures/thread.py", "submit")


def _own(frame) -> list[tuple[str, str, str]]:
    """The package's frames under ``frame``, outermost first: (thread, module, function)."""
    rows = []
    while frame is not None:
        path = frame.f_code.co_filename.replace(os.sep, "/")
        if "/bipedjax/" in path:
            module = "bipedjax/" + path.rsplit("/bipedjax/", 1)[1]
            rows.append((threading.current_thread().name, module, frame.f_code.co_name))
        frame = frame.f_back
    return rows[::-1]


def flag_frames(argv: list[str] | None = None) -> dict[str, list[tuple[str, str, str]]]:
    """The stacks of the module docstring, of ``bipedjax`` run with ``argv``.

    Args:
      argv: the command (default: ``train --lam 0.5`` at its smallest, into a temporary
        folder).

    Returns:
      ``{"main": [...], "handoff": [...], "compile": [...]}``, each a list of (thread, module,
      function), outermost first; a stack not reached is empty.
    """
    import jax

    from bipedjax.cli.app import main

    jax.clear_caches()  # traced afresh: an earlier identical program would skip the trace
    got: dict[str, list] = {"main": [], "handoff": [], "compile": []}

    def hook(frame, event, arg):
        if event != "call":
            return
        where = (frame.f_code.co_filename.replace(os.sep, "/"), frame.f_code.co_name)
        for key, (module, name) in (
            ("main", MAIN_END),
            ("handoff", HANDOFF),
            ("compile", ARITHMETIC),
        ):
            if not got[key] and where[1] == name and where[0].endswith(module):
                own = _own(frame)
                if key != "handoff" or any(
                    m == MAIN_END[0] and f == MAIN_END[1] for _, m, f in own
                ):
                    got[key] = own

    with tempfile.TemporaryDirectory() as out:
        args = argv or [
            "train", "--algo", "de", "--lam", "0.5", "--runs", "1", "--generations", "2",
            "--pop-size", "8", "--out", out, "--quiet",
        ]  # fmt: skip
        sys.setprofile(hook)
        threading.setprofile(hook)
        try:
            main(args)
        finally:
            sys.setprofile(None)
            threading.setprofile(None)
    return got


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--markdown", action="store_true", help="a Markdown table")
    args = ap.parse_args()
    got = flag_frames()
    rows = [(k, *r) for k in ("main", "compile") for r in got[k]]
    if args.markdown:
        print("| # | thread | module | function |\n|---|---|---|---|")
        for i, (_, thread, module, name) in enumerate(rows, 1):
            print(f"| {i} | {thread} | `{module}` | `{name}` |")
    else:
        for i, (_, thread, module, name) in enumerate(rows, 1):
            print(f"{i:3d} {thread:18s} {module}:{name}")
    handoff = got["handoff"][len(got["main"]) :]
    print(f"{len(got['main'])} + {len(got['compile'])} = {len(rows)} frames", end="")
    print(
        f"; with the hand-off ({', '.join(f for _, _, f in handoff)}): {len(rows) + len(handoff)}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
