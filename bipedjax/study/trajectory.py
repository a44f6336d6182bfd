"""design's way out of the networks' local minima: search the gait itself, then distil it.

Multi-start Adam on the network's weights settles in a few local minima of E + P (MODEL.md
§5 with :mod:`bipedjax.model.terms`), while the gait-parameter trajectory p(t) those
networks produce can still descend: the outputs of the network (eq. 6-8) sit at their
bounds over most of the step, where the sigmoid's gradient vanishes. So design lifts the
search into the trajectory (docs/DESIGN.md, "the method"):

1. the network's p(t) along the reference (feedback weights are 0 in design) is fitted by a
   clamped cubic B-spline per parameter (:func:`bspline_basis`, K coefficients), and Adam
   minimises E + P of the closed loop driven by that trajectory
   (:func:`bipedjax.model.closed_loop` with ``params``), the spline clipped to the bounds;
2. the network is fitted to the trajectory found (least squares on the outputs scaled to
   [0, 1], :func:`distil_steps`);
3. Adam on the network's E + P resumes with a proximal term ``mu |u(w) - u*|^2`` that holds
   it near the distilled trajectory while ``mu`` decays to 0 (``design``'s ``_steps``).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import optax

from bipedjax.model import Config, closed_loop, zmp_reference
from bipedjax.model.loop import param_bounds
from bipedjax.model.narx import fold, narx, unpack

__all__ = [
    "rate_adam",
    "adam_steps",
    "bspline_basis",
    "distil_steps",
    "fit_error",
    "network_params",
    "spline_fit",
    "spline_params",
    "spline_units",
    "to_units",
    "trajectory_steps",
    "unit_error",
]


def bspline_basis(n: int, k: int) -> np.ndarray:
    """(n, k) clamped cubic B-spline basis on n equally spaced points of [0, 1].

    Knots: 0 and 1 four times each, k - 4 equally spaced inner knots (Cox-de Boor recursion);
    every row sums to 1, so a constant trajectory is a constant coefficient vector.
    """
    if k < 4:
        raise ValueError(f"k={k}: a cubic B-spline needs at least 4 coefficients")
    s = np.linspace(0.0, 1.0, n)
    t = np.concatenate([np.zeros(3), np.linspace(0.0, 1.0, k - 2), np.ones(3)])
    # degree 0: the half-open knot span holding s (the last span closed at s = 1)
    b = np.array([(t[i] <= s) & (s < t[i + 1]) for i in range(len(t) - 1)], np.float64).T
    b[s == 1.0, k - 1] = 1.0
    b[s == 1.0, k:] = 0.0
    for deg in range(1, 4):
        nxt = np.zeros((n, len(t) - 1 - deg))
        for i in range(nxt.shape[1]):
            d1, d2 = t[i + deg] - t[i], t[i + deg + 1] - t[i + 1]
            if d1 > 0:
                nxt[:, i] += (s - t[i]) / d1 * b[:, i]
            if d2 > 0:
                nxt[:, i] += (t[i + deg + 1] - s) / d2 * b[:, i + 1]
        b = nxt
    return b


def network_params(w: jax.Array, config: Config) -> jax.Array:
    """(N, 4, M) gait parameters of feedback-free networks w (M, D) along the reference.

    With the two fed-back inputs' weights at 0 (design's networks) this is the closed loop's
    p(k) (another program, so equal up to float32 rounding); otherwise it is the network's
    output with a feedback of 0.
    """
    net = fold(unpack(w, config.hidden), *param_bounds(config))
    zero = jnp.zeros_like(w[:, 0])
    return jax.vmap(lambda r: narx(net, (zero, zero, r[0] + zero, r[1] + zero)))(
        zmp_reference(config)
    )


def spline_units(coef: jax.Array, basis: jax.Array) -> jax.Array:
    """(N, 4, M) splines of coefficients coef (M, K, 4) on the (N, K) basis, clipped to [0, 1]
    (the gait parameters in bound units: 0 at ``config.lo``, 1 at ``config.hi``)."""
    return jnp.clip(jnp.einsum("nk,mkj->njm", basis, coef), 0.0, 1.0)


def spline_params(coef: jax.Array, basis: jax.Array, config: Config) -> jax.Array:
    """(N, 4, M) gait parameters (cm) of :func:`spline_units`."""
    lo, span = param_bounds(config)
    return lo + span * spline_units(coef, basis)


def to_units(params: jax.Array, config: Config) -> jax.Array:
    """Gait parameters (4, ...) cm in bound units (the inverse of :func:`spline_params`)."""
    lo, span = param_bounds(config)
    return (params - lo) / span


def spline_fit(params: jax.Array, basis: np.ndarray, config: Config) -> jax.Array:
    """Least-squares coefficients (M, K, 4) of trajectories (N, 4, M), in bound units."""
    pinv = jnp.asarray(np.linalg.pinv(basis), jnp.float32)
    return jnp.einsum("kn,njm->mkj", pinv, to_units(params, config))


def unit_error(params: jax.Array, target: jax.Array, config: Config) -> jax.Array:
    """(M,) sum over samples and parameters of (u - u*)^2 for trajectories params (N, 4, M),
    u the parameters in bound units, target u* (N, 4, M)."""
    return jnp.sum((to_units(params, config) - target) ** 2, axis=(0, 1))


def fit_error(w: jax.Array, target: jax.Array, config: Config) -> jax.Array:
    """(M,) :func:`unit_error` of the feedback-free networks w (M, D) (:func:`network_params`)."""
    return unit_error(network_params(w, config), target, config)


def rate_adam() -> optax.GradientTransformation:
    """Adam whose learning rate lives in its state, so each call of :func:`adam_steps` sets it."""
    return optax.inject_hyperparams(optax.adam)(learning_rate=0.0)


def adam_steps(loss, x: jax.Array, state, lr, n_steps: int, mask=None):
    """``n_steps`` steps of :func:`rate_adam` (state ``state``, rate ``lr``) on ``loss(x)``, one
    ``lax.scan`` (trace it inside a ``jit``); ``mask`` multiplies the gradient (0 freezes an
    entry) and a non-finite gradient entry counts as 0. Returns ``(x, state)``."""
    opt = rate_adam()
    state = state._replace(hyperparams={**state.hyperparams, "learning_rate": lr})

    def body(carry, _):
        x, st = carry
        g = jax.grad(loss)(x)
        g = g if mask is None else g * mask
        up, st = opt.update(jnp.where(jnp.isfinite(g), g, 0.0), st)
        return (optax.apply_updates(x, up), st), None

    (x, state), _ = jax.lax.scan(body, (x, state), None, length=n_steps)
    return x, state


@functools.partial(jax.jit, static_argnames="n_steps")
def trajectory_steps(coef, state, basis, lr, config: Config, n_steps: int, tables=None):
    """``n_steps`` Adam steps on sum(E + P) of the loop driven by the splines coef (M, K, 4);
    ``tables``: the config's :func:`~bipedjax.model.loop.loop_tables` (None: computed inside)."""

    def loss(c):
        e = closed_loop(None, config, params=spline_params(c, basis, config), tables=tables)[0]
        return jnp.sum(e[:, 0])

    return adam_steps(loss, coef, state, lr, n_steps)


@functools.partial(jax.jit, static_argnames="n_steps")
def distil_steps(w, state, target, lr, mask, config: Config, n_steps: int):
    """``n_steps`` Adam steps fitting networks w (M, D) to the trajectories ``target``
    (N, 4, M) in bound units (:func:`fit_error`); ``mask`` (D,) freezes weights at 0."""
    return adam_steps(lambda x: jnp.sum(fit_error(x, target, config)), w, state, lr, n_steps, mask)
