"""The cheap objective and settings of tests/_multiprocess_driver.py (shared with the test)."""

import jax.numpy as jnp
import numpy as np


def objective(x):
    """Rastrigin, (M, D) -> (M,): cheap to compile, rows independent."""
    return jnp.sum(x * x - 10.0 * jnp.cos(2.0 * jnp.pi * x), axis=-1) + 10.0 * x.shape[-1]


SETTINGS = dict(
    lower=-5.12 * np.ones(6, np.float32),
    upper=5.12 * np.ones(6, np.float32),
    pop_size=8,
    seeds=[3, 4, 5],
    chunk=1,
)
