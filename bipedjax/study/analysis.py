"""Analysis of trained gaits (never training; cm, cm^2 for E), the tools of benchmarks/study.py:
the closed loop's gain (eq. 3-6, MODEL.md §4-5), the best constant gait (eq. 9-11), E under
several ``accel`` modes and the rank test of the paper's Table 3 (docs/MODEL_NOTES.md).
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from bipedjax import optimizers as opt
from bipedjax.model import BLOCK, Config, check_weights, fitness
from bipedjax.model.narx import layout
from bipedjax.model.loop import LoopCarry, closed_loop, loop_setup, loop_step, loop_tables

__all__ = [
    "LoopGain",
    "closed_loop_gain",
    "step_jacobians",
    "ConstantGait",
    "constant_gait_weights",
    "feedback_gait_weights",
    "best_constant_gait",
    "cross_evaluate",
    "MannWhitney",
    "mann_whitney_u",
]


class LoopGain(NamedTuple):
    """Gain of the fed-back ZMP along one rollout (k = 1 .. N-1; leading batch axes "...")."""

    jacobians: np.ndarray  # (..., N-1, 2, 2): [i, j] is d zmp_i(k) / d zmp_j(k-1), cm/cm
    spectral_radius: np.ndarray  # (..., N-1) max |eigenvalue|
    norm: np.ndarray  # (..., N-1) largest singular value
    max_radius: np.ndarray  # (...) max over k (+inf where not finite)
    max_norm: np.ndarray  # (...) max over k (+inf where not finite)
    above_one: np.ndarray  # (...) how many k have norm > 1
    log10_amplification: (
        np.ndarray
    )  # (...) log10 ||J_{N-1} ... J_1|| (-inf if 0, +inf if not finite)
    log10_max_growth: (
        np.ndarray
    )  # (...) max over i <= j of log10 ||J_j ... J_i|| (> 0: a perturbation grows)


@jax.jit
def _jacobians(weights: jax.Array, config: Config, tables):
    """(jac (M, N-1, 2, 2), z_one, z_roll (M, N-1, 2)) of M networks, M a multiple of BLOCK;
    ``tables``: :func:`~bipedjax.model.loop.loop_tables` of ``config``."""
    _, (zx, zy, _, mov) = closed_loop(weights, config, keep=True, tables=tables)
    net, init, xs = loop_setup(weights, config, tables=tables)
    # The carry entering sample k: zmp(k-1), and the executed history P_{k-1}, P_{k-2}
    # (P_{-1} = P(t_0 - dt; p_0) at k = 1, MODEL.md §4), as the scan had it.
    p1 = mov[:-1]
    p2 = jnp.concatenate([init.p1[None], mov[:-2]])
    xs_k = jax.tree.map(lambda a: a[1:], xs)
    zero, one = jnp.zeros_like(init.zx), jnp.ones_like(init.zx)

    def at_k(zx_k, zy_k, p1_k, p2_k, x_k):
        def step(a, b):  # zmp(k-1) -> zmp(k), rows (M,); the history held
            _, (ox, oy, _, _) = loop_step(net, config, LoopCarry(a, b, p1_k, p2_k, zero, zero), x_k)
            return jnp.stack([ox, oy])

        # The members are independent lanes: one jvp per input gives a column for all of them.
        out, col_x = jax.jvp(step, (zx_k, zy_k), (one, zero))
        _, col_y = jax.jvp(step, (zx_k, zy_k), (zero, one))
        return out, jnp.stack([col_x, col_y], -1)  # (2, M), (2, M, 2)

    z_one, jac = jax.vmap(at_k)(zx[:-1], zy[:-1], p1, p2, xs_k)
    z_roll = jnp.stack([zx[1:], zy[1:]], -1)  # (N-1, M, 2)
    return jnp.moveaxis(jac, 2, 0), jnp.moveaxis(z_one, 2, 0), jnp.moveaxis(z_roll, 1, 0)


def step_jacobians(weights, config: Config = Config()):
    """The one-step Jacobians of the closed loop (forward-mode autodiff of
    :func:`bipedjax.model.loop.loop_step` in zmp(k-1), the rest of the carry held).

    Args:
      weights: (..., D) NARX-MLP weights.  config: the model (``accel`` picks the mode).

    Returns:
      ``(jacobians (..., N-1, 2, 2), zmp_one_step (..., N-1, 2), zmp_rollout (..., N-1, 2))``:
      ``jacobians[..., k-1, i, j]`` = d zmp_i(k) / d zmp_j(k-1) (cm/cm); the last two agree, cm.
    """
    w = np.asarray(check_weights(weights, config.dim))
    lead = w.shape[:-1]
    flat = w.reshape(-1, config.dim)
    m = flat.shape[0]  # padded to whole blocks, as the fitness (the bits do not depend on M):
    flat = np.pad(flat, ((0, (-m) % BLOCK), (0, 0)))
    outs = jax.device_get(_jacobians(jnp.asarray(flat), config, loop_tables(config)))
    return tuple(np.asarray(o[:m]).reshape(lead + o.shape[1:]) for o in outs)


def closed_loop_gain(weights, config: Config = Config()) -> LoopGain:
    """Gain of the closed loop zmp(k-1) -> p(k) (eq. 6) -> zmp(k) (eq. 3-5), MODEL.md §4-5:
    the J_k of :func:`step_jacobians`, their radius, norm and products (docs/MODEL_NOTES.md).

    Args:
      weights: (..., D) NARX-MLP weights.  config: the model (``accel`` picks the mode).

    Returns:
      :class:`LoopGain`.
    """
    jac = step_jacobians(weights, config)[0].astype(np.float64)
    ok = np.all(np.isfinite(jac), axis=(-2, -1))
    safe = np.where(ok[..., None, None], jac, 0.0)
    rad = np.where(ok, np.max(np.abs(np.linalg.eigvals(safe)), axis=-1), np.inf)
    nrm = np.where(ok, np.linalg.norm(safe, 2, axis=(-2, -1)), np.inf)
    return LoopGain(
        jac,
        rad,
        nrm,
        np.max(rad, axis=-1),
        np.max(nrm, axis=-1),
        np.sum(nrm > 1.0, axis=-1),
        *_log10_chain(safe, np.all(ok, axis=-1)),
    )


def _log10_chain(jac: np.ndarray, ok: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(log10 ||J_K ... J_1||, max_{i <= j} log10 ||J_j ... J_i||), +inf where not ``ok``."""
    lead, k_max = jac.shape[:-3], jac.shape[-3]
    m = np.zeros(lead + (k_max, 2, 2))  # m[..., i] = J_k ... J_i / scale_i, for starts i <= k
    log = np.zeros(lead + (k_max,))
    best = np.full(lead, -np.inf)
    for k in range(k_max):
        m[..., k, :, :] = np.eye(2)
        prod = jac[..., k, None, :, :] @ m[..., : k + 1, :, :]
        s = np.linalg.norm(prod, 2, axis=(-2, -1))  # renormalised: (0, -inf) where prod = 0
        pos = s > 0
        scale = np.where(pos, s, 1.0)
        m[..., : k + 1, :, :] = np.where(pos[..., None, None], prod / scale[..., None, None], 0.0)
        log[..., : k + 1] = np.where(pos, log[..., : k + 1] + np.log10(scale), -np.inf)
        best = np.maximum(best, np.max(log[..., : k + 1], axis=-1))
    return np.where(ok, log[..., 0], np.inf), np.where(ok, best, np.inf)


def constant_gait_weights(p, config: Config = Config()) -> np.ndarray:
    """Weights (..., D) whose NARX outputs the constant gait p (..., 4), strictly inside the box
    [lo, hi] (cm), at every sample: V = 0, b_h = 0, W = 0, b_o = logit((p - lo) / (hi - lo))."""
    lo, hi = np.asarray(config.lo, np.float64), np.asarray(config.hi, np.float64)
    p = np.asarray(p, np.float64)
    frac = (p - lo) / (hi - lo)
    if not np.all((frac > 0) & (frac < 1)):
        raise ValueError(f"constant_gait_weights: p must lie strictly inside [{lo}, {hi}], got {p}")
    return _bias_weights(frac, config.dim)


def feedback_gait_weights(
    p, gains, config: Config = Config(), input_gain: float = 1.0
) -> np.ndarray:
    """Weights (D,) of the constant gait p with a linear feedback of the fed-back ZMP.

    The NARX (eq. 6) is built so that p(k) = p where the regressor's deviation
    e = (x_real(k-1) - x_ref(k), y_real(k-1) - y_ref(k)) is 0, with
    dp/de = ``gains`` there: hidden node 0 reads e_x (v = +a on x_real, -a on x_ref), node 1
    reads e_y; the others are unused (V = 0, W = 0); b_h = 0 and the output biases are
    shifted so that e = 0 gives p. Away from e = 0 the two sigmoids saturate the feedback.

    Args:
      p: (4,) the gait (S, H, h, n), cm, strictly inside [lo, hi].
      gains: (4, 2) dp_o / de_j at e = 0, cm per cm (row o: S, H, h, n; column j: x, y).
      config: the model (its bounds and hidden size, >= 2).  input_gain: a, the hidden
        nodes' weight on e (> 0; larger saturates sooner).

    Returns:
      (D,) float32 weights (Table 5 layout).
    """
    q = config.hidden
    gains = np.asarray(gains, np.float64)
    if q < 2 or gains.shape != (4, 2) or not np.all(np.isfinite(gains)):
        raise ValueError(
            f"feedback_gait_weights: gains must be a finite (4, 2) array and hidden >= 2, "
            f"got shape {gains.shape}, hidden {q}"
        )
    if not (np.isfinite(input_gain) and input_gain > 0):
        raise ValueError(f"feedback_gait_weights: input_gain must be > 0, got {input_gain}")
    w = constant_gait_weights(p, config).astype(np.float64)
    lo, hi = np.asarray(config.lo, np.float64), np.asarray(config.hi, np.float64)
    u = (np.asarray(p, np.float64) - lo) / (hi - lo)
    v = np.zeros((4, q))
    v[0, 0], v[2, 0], v[1, 1], v[3, 1] = input_gain, -input_gain, input_gain, -input_gain
    # dp_o/de_j = span_o u_o (1 - u_o) W[j, o] a / 4 (both sigmoids' slopes at the centre)
    out = 4.0 * gains.T / (input_gain * ((hi - lo) * u * (1.0 - u))[None, :])  # (2, 4)
    big_w = np.zeros((q, 4))
    big_w[:2] = out
    lay = layout(q)
    w[lay.v] = v.ravel()
    w[lay.w] = big_w.ravel()
    w[lay.b_o] -= 0.5 * out.sum(0)  # sigmoid(0) = 1/2 of each feedback node
    return w.astype(np.float32)


def _bias_weights(u, dim):
    """(..., D) float32 weights: V = 0, b_h = 0, W = 0, output biases logit(u), u (..., 4)."""
    b = np.asarray(np.log(u) - np.log1p(-u), np.float32)
    w = np.zeros(b.shape[:-1] + (dim,), np.float32)
    w[..., dim - 4 :] = b
    return w


class ConstantGait(NamedTuple):
    """The best constant gait found by :func:`best_constant_gait`."""

    p: np.ndarray  # (4,) (S, H, h, n), cm, inside [lo, hi]
    energy: float  # its E, cm^2
    weights: np.ndarray  # (D,) weights realising it (V = 0, W = 0)
    centre_energy: float  # E of the box centre (lo + hi) / 2
    evaluations: int  # objective evaluations used (grid + DE)


_EPS = 1e-6  # fractions of the box searched: [_EPS, 1 - _EPS] (a bound needs an infinite bias)


def best_constant_gait(
    config: Config = Config(),
    *,
    grid: int = 7,
    generations: int = 150,
    pop_size: int = 16,
    seed: int = 0,
) -> ConstantGait:
    """The best constant gait p in the box [lo, hi], E by :func:`bipedjax.fitness` (eq. 11): a
    ``grid^4`` grid of the box fractions, then DE on them (docs/MODEL_NOTES.md).

    Args:
      config: the model configuration.
      grid: points per parameter of the grid (odd, >= 1).
      generations, pop_size, seed: of the DE (0: grid only; >= 4; its PRNGKey).

    Returns:
      :class:`ConstantGait` (``energy <= centre_energy``).
    """
    for name, v, bad, want in (
        ("grid", grid, grid < 1 or grid % 2 == 0, "an odd integer >= 1"),
        ("pop_size", pop_size, pop_size < 4, ">= 4"),
        ("generations", generations, generations < 0, ">= 0"),
    ):
        if bad:
            raise ValueError(f"best_constant_gait: {name} must be {want}, got {v}")
    lo, hi = np.asarray(config.lo, np.float64), np.asarray(config.hi, np.float64)

    def weights(u):  # (M, 4) box fractions, clipped to [_EPS, 1 - _EPS] -> (M, D)
        return _bias_weights(np.clip(np.asarray(u, np.float64), _EPS, 1.0 - _EPS), config.dim)

    def energy(u):  # (M, 4) fractions -> (M,) E, in calls of pop_size members (one compiled shape)
        w = weights(u)
        pad = np.concatenate([w, np.repeat(w[:1], (-len(w)) % pop_size, 0)])
        out = [np.asarray(fitness(c, config)) for c in np.split(pad, len(pad) // pop_size)]
        return np.concatenate(out)[: len(w)].astype(np.float64)

    axis = np.linspace(0.0, 1.0, grid)
    axis[grid // 2] = 0.5
    u_grid = np.stack(np.meshgrid(*[axis] * 4, indexing="ij"), -1).reshape(-1, 4)
    e_grid = energy(u_grid)
    centre = float(e_grid[np.all(u_grid == 0.5, axis=1)][0])
    cands, evals = [u_grid[np.argmin(e_grid)]], len(u_grid)
    if generations > 0:
        res = opt.minimize(
            energy,
            np.zeros(4),
            np.ones(4),
            algo="de",
            pop_size=pop_size,
            generations=generations,
            seed=seed,
            jax_fn=False,
        )
        cands.append(np.asarray(res.x, np.float64))
        evals += int(res.nfev)
    e_cands = energy(np.stack(cands))
    j = int(np.argmin(e_cands))  # ties keep the grid's point
    w = weights(cands[j][None])[0]
    p = lo + (hi - lo) / (1.0 + np.exp(-w[-4:].astype(np.float64)))
    return ConstantGait(p, float(e_cands[j]), w, centre, evals)


def cross_evaluate(weights, modes: Sequence[str] = ("fd", "ad"), config: Config = Config()) -> dict:
    """E of weights (..., D) under each ``accel`` mode: ``{mode: (...) E}`` (cm^2, +inf if not
    finite)."""
    return {m: np.asarray(fitness(weights, config.replace(accel=m))) for m in modes}


class MannWhitney(NamedTuple):
    """Result of :func:`mann_whitney_u`."""

    statistic: float  # U1, the U statistic of x (scipy's convention)
    pvalue: float
    method: str  # "exact" or "asymptotic": the one used


def mann_whitney_u(
    x, y, *, alternative: str = "two-sided", method: str = "auto", use_continuity: bool = True
) -> MannWhitney:
    """The Mann-Whitney U test of two independent samples (``scipy.stats.mannwhitneyu``).

    Args:
      x, y: 1-D samples; +inf is allowed (an exploded loop; they tie), NaN is refused.
      alternative: "two-sided", "less" (x tends smaller than y) or "greater".
      method: "exact", "asymptotic" or "auto" (exact if a sample has <= 8 members, no ties).
      use_continuity: the 1/2 continuity correction of the asymptotic method.

    Returns:
      :class:`MannWhitney` (statistic U1, p-value, the method used).

    Raises:
      ValueError: an empty sample, NaN, or an unknown alternative or method (scipy's check).
      ImportError: scipy is not installed (a test/bench extra).
    """
    x, y = (np.asarray(v, np.float64).ravel() for v in (x, y))
    if x.size == 0 or y.size == 0 or np.isnan(x).any() or np.isnan(y).any():
        raise ValueError("mann_whitney_u: x and y must be non-empty and free of NaN")
    try:
        from scipy import stats
    except ImportError as e:
        raise ImportError(
            "mann_whitney_u needs scipy: run `.venv/bin/pip install scipy` "
            "(or `pip install -e '.[test]'` in the clone)"
        ) from e
    if method == "auto":
        ties = np.unique(np.concatenate([x, y])).size < x.size + y.size
        method = "asymptotic" if (x.size > 8 and y.size > 8) or ties else "exact"
    r = stats.mannwhitneyu(
        x, y, alternative=alternative, method=method, use_continuity=use_continuity
    )
    return MannWhitney(float(r.statistic), float(r.pvalue), method)
