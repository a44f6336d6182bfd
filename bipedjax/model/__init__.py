"""The model (MODEL.md §1-7): configuration, reference ZMP, gait and inverse kinematics,
ZMP, NARX-MLP, and the closed loop with its objective, each equation written once."""

from bipedjax.model.config import FLOAT_FIELDS, PARAM_NAMES, STATIC_FIELDS, Config
from bipedjax.model.narx import PAPER_WEIGHTS, weight_dim
from bipedjax.model.reference import sample_times, zmp_reference
from bipedjax.model.loop import (
    BLOCK,
    Rollout,
    check_weights,
    closed_loop,
    fitness,
    fitness_fn,
    gait,
    objective_terms,
    plant_objective_terms,
    robust_fitness,
    robust_loop,
    rollout,
)
from bipedjax.model.plant import Plant, sample_plants
from bipedjax.model.zmp import zmp_of_points

__all__ = [
    "BLOCK",
    "Config",
    "FLOAT_FIELDS",
    "PAPER_WEIGHTS",
    "PARAM_NAMES",
    "Rollout",
    "STATIC_FIELDS",
    "Plant",
    "check_weights",
    "closed_loop",
    "fitness",
    "fitness_fn",
    "gait",
    "objective_terms",
    "plant_objective_terms",
    "robust_fitness",
    "robust_loop",
    "rollout",
    "sample_plants",
    "sample_times",
    "weight_dim",
    "zmp_of_points",
    "zmp_reference",
]
