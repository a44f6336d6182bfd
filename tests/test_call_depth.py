"""How deep a flag's value travels: ``scripts/count_frames.py`` on ``train --lam`` (issue #20).

The issue's target: at most 8 of the package's frames from the flag to the arithmetic
(docs/ARCHITECTURE.md, "From a flag to the arithmetic"), counted as the 20 it was measured
against (the main thread to the host loop, then the compile thread); the frame inside the
host loop that starts the compile is counted apart. The test also checks that the count
measures the path it names: the stacks start where the flag is parsed and end where
``config.lam`` is multiplied, on the compile thread.
"""

from __future__ import annotations

import inspect
import os
import runpy

from bipedjax.model import loop as model_loop

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_lam_reaches_the_loop_in_at_most_eight_frames():
    count = runpy.run_path(os.path.join(ROOT, "scripts", "count_frames.py"))
    got = count["flag_frames"]()
    main, compile_ = got["main"], got["compile"]
    assert main and compile_, got  # both stacks reached
    assert main[0][1:] == ("bipedjax/cli/app.py", "main"), main
    assert main[-1][1:] == ("bipedjax/runner/loop.py", "run"), main
    assert compile_[-1][1:] == ("bipedjax/model/loop.py", "closed_loop"), compile_
    assert {t.rsplit("_", 1)[0] for t, _, _ in compile_} == {"bipedjax-compile"}  # its thread
    assert len(main) + len(compile_) <= 8, [f"{m}:{f}" for _, m, f in main + compile_]
    handoff = got["handoff"]  # the frame in run that starts the compile: 1 more
    assert handoff[: len(main)] == main and len(handoff) - len(main) <= 1, handoff
    # the arithmetic is where the count ends: closed_loop's own body weighs E1 and E2
    assert "config.lam * e1" in inspect.getsource(model_loop.closed_loop)
