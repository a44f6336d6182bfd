"""Closed-loop NARX rollout of one step and the objective (paper eq. 5-11, MODEL.md §4-7).

The loop is sequential in the sample index k (``lax.scan``):
phi(k) -> p(k) -> gait -> mass points -> ZMP(k) -> phi(k + 1), with the real ZMP of
k = -1 taken as the reference ZMP of k = 0.

In ``"fd"`` mode the executed positions P_k = P(t_k; p_k) are differenced,
a_k = (P_k - 2 P_{k-1} + P_{k-2}) / dt^2, with the history P_{-1} = P(t_0 - dt; p_0),
P_{-2} = P(t_0 - 2 dt; p_0) taken from this step's own formulas at t < 0. In
``"ad"`` mode a_k = d^2/dt^2 P(t; p_k) at t_k exactly (nested forward-mode autodiff).

Objective (eq. 9-11): E1 = sum_k |zmp_ref(k) - zmp_real(k)|^2,
E2 = sum_k (H(k) - H_ref)^2, E = lam E1 + (1 - lam) E2 in cm^2; non-finite E -> +inf.

Everything here works on one weight vector; :mod:`bipedjax.fitness` batches it.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from bipedjax import kinematics as kin
from bipedjax.config import Config
from bipedjax.narx import narx_step, unpack, weight_dim
from bipedjax.reference import reference_from_arrays, sample_times
from bipedjax.zmp import point_masses, second_time_derivative, zmp

__all__ = ["Rollout", "positions", "gait", "gait_arrays", "rollout", "rollout_arrays", "objective_arrays"]


class Rollout(NamedTuple):
    """Result of one closed-loop step (MODEL.md §9).

    Fields (N = n_samples): ``zmp`` (N, 2) real ZMP, cm; ``reference`` (N, 2)
    reference ZMP, cm; ``params`` (N, 4) gait parameters (S, H, h, n), cm;
    ``theta`` (N, 10) joint angles, rad; ``points`` (N, 7, 3) mass points, cm;
    ``times`` (N,) sample times, s.
    """

    zmp: jax.Array
    reference: jax.Array
    params: jax.Array
    theta: jax.Array
    points: jax.Array
    times: jax.Array


def positions(t: jax.Array, p: jax.Array, c: dict) -> jax.Array:
    """The 7 mass points (7, 3) in cm at time t for gait parameters p (4,).

    Uses the trigonometry-free knee of :func:`bipedjax.kinematics.knee_point`.
    """
    a_s, q_s, a_w, q_w = kin.joint_positions(kin.gait_phase(t, c), p, c)
    k_s = kin.knee_point(a_s, q_s, c["d2"], c["d3"])
    k_w = kin.knee_point(a_w, q_w, c["d2"], c["d3"])
    return kin.mass_points(a_s, k_s, q_s, a_w, k_w, q_w, c)


def gait_arrays(t: jax.Array, p: jax.Array, c: dict) -> tuple[jax.Array, jax.Array]:
    """:func:`gait` on the traced config arrays."""
    a_s, q_s, a_w, q_w = kin.joint_positions(kin.gait_phase(t, c), p, c)
    ik_s = kin.leg_ik(a_s, q_s, c["d2"], c["d3"])
    ik_w = kin.leg_ik(a_w, q_w, c["d2"], c["d3"])
    pts = kin.mass_points(a_s, ik_s.knee, q_s, a_w, ik_w.knee, q_w, c)
    return kin.joint_angles(ik_s, ik_w), pts


def gait(t, p, config: Config = Config()) -> tuple[jax.Array, jax.Array]:
    """The walking-pattern generator for one sample (eq. 3-4, MODEL.md §2-3).

    Args:
      t: () time within the step, s (0 <= t <= Tc; the formulas extend beyond).
      p: (4,) gait parameters (S, H, h, n), cm.
      config: the model configuration.

    Returns:
      (theta, points): (10,) joint angles theta1..theta10 in rad, and (7, 3) mass
      points in cm (MODEL.md §1 order).
    """
    c = {k: jnp.asarray(v) for k, v in config.arrays().items()}
    return gait_arrays(jnp.asarray(t, jnp.float32), jnp.asarray(p, jnp.float32), c)


def _loop(weights: jax.Array, c: dict, static: tuple[int, int, str], keep: bool):
    """The closed loop; returns (E1, E2, per-sample outputs or None)."""
    n, hidden, accel = static
    nw = unpack(weights, hidden)
    lo, hi = c["lo"], c["hi"]
    t = sample_times(c, n)
    dt = c["t_cycle"] / (n - 1)
    ref = reference_from_arrays(t, c)
    masses, g = point_masses(c), c["g"]
    p0 = narx_step(nw, jnp.concatenate([ref[0], ref[0]]), lo, hi)
    init = (ref[0], positions(-dt, p0, c), positions(-2.0 * dt, p0, c), jnp.zeros(()), jnp.zeros(()))

    def body(carry, xs):
        z_prev, p1, p2, e1, e2 = carry
        tk, rk = xs
        p = narx_step(nw, jnp.concatenate([z_prev, rk]), lo, hi)
        if accel == "fd":
            pts = positions(tk, p, c)
            acc = (pts - 2.0 * p1 + p2) / (dt * dt)
        else:
            pts, acc = second_time_derivative(lambda tt: positions(tt, p, c), tk)
        z = zmp(pts, acc, masses, g)
        err = rk - z
        e1 = e1 + jnp.sum(err * err)
        e2 = e2 + (p[1] - c["h_ref"]) ** 2
        out = (z, p, pts) if keep else None
        return (z, pts, p1, e1, e2), out

    (_, _, _, e1, e2), out = jax.lax.scan(body, init, (t, ref))
    return e1, e2, out, ref, t


def objective_arrays(weights: jax.Array, c: dict, static: tuple[int, int, str]) -> jax.Array:
    """(3,) [E, E1, E2] of one weight vector (D,); E is +inf where non-finite."""
    e1, e2, _, _, _ = _loop(weights, c, static, keep=False)
    e = c["lam"] * e1 + (1.0 - c["lam"]) * e2
    e = jnp.where(jnp.isfinite(e), e, jnp.inf)
    return jnp.stack([e, e1, e2])


def rollout_arrays(weights: jax.Array, c: dict, static: tuple[int, int, str]) -> Rollout:
    """:func:`rollout` on the traced config arrays."""
    _, _, (z, params, pts), ref, t = _loop(weights, c, static, keep=True)
    theta, _ = jax.vmap(gait_arrays, in_axes=(0, 0, None))(t, params, c)
    return Rollout(z, ref, params, theta, pts, t)


_rollout_jit = jax.jit(rollout_arrays, static_argnums=2)


def rollout(weights, config: Config = Config()) -> Rollout:
    """Run the closed loop of one step for one weight vector (MODEL.md §5).

    Args:
      weights: (D,) NARX-MLP weights (D = 76 for q = 8), Table 5 layout.
      config: the model configuration.

    Returns:
      A :class:`Rollout` of N samples.
    """
    w = _check_weights(weights, config.hidden)
    if w.ndim != 1:
        raise ValueError(f"rollout: weights must have shape ({config.dim},), got {w.shape}")
    return _rollout_jit(w, config.arrays(), config.static)


def _check_weights(weights, hidden: int) -> jax.Array:
    w = jnp.asarray(weights, dtype=jnp.float32)
    dim = weight_dim(hidden)
    if w.ndim == 0 or w.shape[-1] != dim:
        raise ValueError(
            f"weights: last axis must have length D = {dim} (hidden = {hidden}), "
            f"got shape {tuple(w.shape)}"
        )
    return w
