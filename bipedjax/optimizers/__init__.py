"""Box-constrained minimisers of batched ``fn((M, D)) -> (M,)``: DE, EDE (paper §3, MODEL.md §8),
SHADE, L-SHADE and an Adam polish, in evosax's ask/tell shape; their compiled programs of R runs
(:mod:`.driver`) and :func:`minimize`, one run. R runs with checkpoints, resume and several
processes are the runner's :func:`bipedjax.runner.run` (docs/OPTIMIZERS.md)."""

from . import de, ede, lshade, polish, shade
from .base import Algorithm, State, as_objective, lhs_population, sanitize, uniform_population
from .driver import (
    ALGOS,
    History,
    Progress,
    Result,
    converged,
    get_algorithm,
    init_batch,
    init_run,
    make_mesh,
    run_chunk,
    run_chunk_batch,
)
from .minimizer import ALGO_NAMES, ask_tell_loop, minimize
from .sampling import draw_distinct

__all__ = [
    "ALGOS",
    "ALGO_NAMES",
    "Algorithm",
    "History",
    "Progress",
    "Result",
    "State",
    "as_objective",
    "ask_tell_loop",
    "converged",
    "de",
    "draw_distinct",
    "ede",
    "get_algorithm",
    "init_batch",
    "init_run",
    "lhs_population",
    "lshade",
    "make_mesh",
    "minimize",
    "polish",
    "run_chunk",
    "run_chunk_batch",
    "sanitize",
    "shade",
    "uniform_population",
]
