"""bipedjax: a NARX-MLP walking-pattern generator for a ten-joint biped, in JAX.

Public names (MODEL.md §9): :class:`Config`, :func:`zmp_reference`, :func:`gait`,
:func:`rollout` / :class:`Rollout`, :func:`fitness`, :data:`PAPER_WEIGHTS`; also
:func:`objective_terms` ([E, E1, E2]) and :func:`fitness_fn` (the objective the optimizers
take). The parts: :mod:`bipedjax.model`, :mod:`bipedjax.optimizers`, :mod:`bipedjax.sim`,
:mod:`bipedjax.study`, :mod:`bipedjax.runner` and the command line :mod:`bipedjax.cli`
(docs/ARCHITECTURE.md).
"""

from bipedjax.model import (PAPER_WEIGHTS, Config, Rollout, fitness, fitness_fn, gait,
                            objective_terms, rollout, zmp_reference)

__all__ = [
    "Config",
    "PAPER_WEIGHTS",
    "Rollout",
    "fitness",
    "fitness_fn",
    "gait",
    "objective_terms",
    "rollout",
    "zmp_reference",
]
__version__ = "0.2.0"
