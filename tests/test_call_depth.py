"""How deep a flag's value travels: ``scripts/count_frames.py`` on ``train --lam`` (issue #20).

The issue's target is at most 8 of the package's frames from the flag to the arithmetic; the
path is 10 today (docs/ARCHITECTURE.md, "From a flag to the arithmetic"). This test keeps it
from growing and checks that the count measures the path it names: the stacks start where
the flag is parsed and end where ``config.lam`` is multiplied.
"""

from __future__ import annotations

import inspect
import os
import runpy

from bipedjax.model import loop as model_loop

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_lam_reaches_the_loop_in_at_most_ten_frames():
    count = runpy.run_path(os.path.join(ROOT, "scripts", "count_frames.py"))
    got = count["flag_frames"]()
    main, compile_ = got["main"], got["compile"]
    assert main and compile_, got  # both stacks reached
    assert main[0][1:] == ("bipedjax/cli/app.py", "main"), main
    assert main[-1][1:] == ("bipedjax/runner/loop.py", "run"), main
    assert compile_[-1][1:] == ("bipedjax/model/loop.py", "closed_loop"), compile_
    assert {t for t, _, _ in compile_} == {"bipedjax-compile"}  # traced on the compile thread
    assert len(main) + len(compile_) <= 10, [f"{m}:{f}" for _, m, f in main + compile_]
    # the arithmetic is where the count ends: closed_loop's own body weighs E1 and E2
    assert "config.lam * e1" in inspect.getsource(model_loop.closed_loop)
