"""bipedjax: a NARX-MLP walking-pattern generator for a ten-joint biped, in JAX.

Public names (MODEL.md §9): :class:`Config`, :func:`zmp_reference`, :func:`gait`,
:func:`rollout` / :class:`Rollout`, :func:`fitness`, :data:`PAPER_WEIGHTS`; also
:func:`objective_terms` ([E, E1, E2]) and :func:`fitness_fn` (the objective the optimizers
take). They and the parts (docs/ARCHITECTURE.md) are loaded on first use (PEP 562), so
``import bipedjax.cli`` starts without JAX and can answer a Ctrl-C during its import.
"""

import importlib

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

_PARTS = ("model", "optimizers", "sim", "study", "runner", "cli", "plots", "xla_setup")


def __getattr__(name: str):
    if name in __all__:
        value = getattr(importlib.import_module("bipedjax.model"), name)
    elif name in _PARTS:
        value = importlib.import_module(f"bipedjax.{name}")
    else:
        raise AttributeError(f"module 'bipedjax' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted({*globals(), *__all__, *_PARTS})
