"""Generic box-constrained minimisers of batched functions ``fn((M, D)) -> (M,)``.

DE (rand/1/bin, the paper's baseline), EDE (paper §3, Tables 1-2, MODEL.md §8), SHADE
(Tanabe & Fukunaga, CEC 2013) and an Adam polish; they know nothing about bipeds. Each
algorithm module has ``Params``, ``default_params()``, ``State``, evosax's pure ask/tell
protocol (``init``, ``ask``, ``tell``, the PRNG key first) and ``ALGORITHM`` (registered in
:data:`ALGOS`); the drivers (:func:`run`, :func:`minimize`) evaluate the objective between ask
and tell (docs/OPTIMIZERS.md).
"""

from . import de, ede, polish, shade
from .base import Algorithm, State, as_objective, lhs_population, sanitize, uniform_population
from .driver import (ALGOS, History, Progress, Result, converged, get_algorithm, init_batch,
                     init_run, make_mesh, run, run_chunk, run_chunk_batch)
from .minimize import ask_tell_loop, minimize
from .sampling import draw_distinct

__all__ = ["ALGOS", "Algorithm", "History", "Progress", "Result", "State", "as_objective",
           "ask_tell_loop", "converged", "de", "draw_distinct", "ede", "get_algorithm",
           "init_batch", "init_run", "lhs_population", "make_mesh", "minimize", "polish",
           "run", "run_chunk", "run_chunk_batch", "sanitize", "shade", "uniform_population"]
