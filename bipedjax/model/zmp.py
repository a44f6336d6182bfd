"""Zero-moment point of the point-mass biped (paper eq. 5, MODEL.md §4).

x_zmp = (sum m_i (az_i + g) x_i - sum m_i ax_i z_i) / sum m_i (az_i + g), y likewise,
over the 7 mass points of MODEL.md §1, each an (x, y, z) triple of rows or scalars.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["point_masses", "zmp", "zmp_of_points"]


def point_masses(config) -> tuple:
    """The 7 masses (MODEL.md §1) in point order, grams (they cancel to a common factor)."""
    m, m0 = config.link_mass, config.trunk_mass
    return (2 * m, m, 2 * m, 2 * m, m, 2 * m, m0)


def zmp(points, accels, config, masses=None):
    """The ZMP of eq. 5.

    Args:
      points, accels: 7 (x, y, z) triples of positions (cm) and accelerations (cm/s^2).
      config: the :class:`~bipedjax.Config` (masses and g).
      masses: None (``point_masses(config)``), or 7 masses (scalars or rows), g: a plant's
        (:mod:`bipedjax.model.plant`).

    Returns:
      (x, y) rows of the ZMP on the ground, cm.
    """
    g = config.g
    den = nx = ny = 0.0
    for (x, y, z), (a_x, a_y, a_z), mi in zip(
        points, accels, point_masses(config) if masses is None else masses
    ):
        fz = mi * (a_z + g)
        mz = mi * z
        den = den + fz
        nx = nx + (fz * x - mz * a_x)
        ny = ny + (fz * y - mz * a_y)
    inv = 1.0 / den
    return nx * inv, ny * inv


def zmp_of_points(points: jax.Array, acc: jax.Array, config) -> jax.Array:
    """:func:`zmp` for stacked arrays.

    Args:
      points, acc: (..., 7, 3) mass points (MODEL.md §1 order), cm, and accelerations, cm/s^2.
      config: the :class:`~bipedjax.Config`.

    Returns:
      (..., 2) the ZMP (x, y), cm.
    """
    pts = [tuple(points[..., i, j] for j in range(3)) for i in range(7)]
    acs = [tuple(acc[..., i, j] for j in range(3)) for i in range(7)]
    return jnp.stack(zmp(pts, acs, config), -1)
