"""bipedjax: a NARX-MLP walking-pattern generator for a ten-joint biped, in JAX.

The names of ``__all__`` (MODEL.md §9; :func:`objective_terms` gives [E, E1, E2],
:func:`fitness_fn` the optimizers' objective) and the parts load on first use (PEP 562), so
``import bipedjax.cli`` starts without JAX (docs/ARCHITECTURE.md). Importing the package sets
XLA's CPU flags for the closed loop where the user set none and JAX's backend has not started
(:func:`bipedjax.xla_setup.configure_import`; ``BIPEDJAX_XLA_FLAGS=0`` keeps XLA's defaults).
"""

import importlib

from bipedjax.errors import ParamError
from bipedjax.xla_setup import configure_import

configure_import()  # XLA's CPU flags for the closed loop, if nobody set any (docs/PERFORMANCE.md)

__all__ = [
    "Config",
    "PAPER_WEIGHTS",
    "ParamError",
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
