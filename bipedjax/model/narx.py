"""The NARX-MLP (paper eq. 6-8, MODEL.md §5) and the paper's Table 5 weights.

p(k) = lo + (hi - lo) sigmoid(sigmoid(phi V + b_h) W + b_o), the gait parameters (S, H, h, n),
with phi(k) = [x_real(k-1), y_real(k-1), x_ref(k), y_ref(k)] (cm) and q hidden nodes. The
D = (4 + 1) q + (q + 1) 4 weights are laid out as Table 5: V (4 x q), b_h (q,), W (q x 4),
b_o (4,), each row-major. Written on rows, the sigmoids as tanh with their 1/2 factors folded
into the weights once per call (:func:`fold`): docs/PERFORMANCE.md.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "Net",
    "Folded",
    "Layout",
    "layout",
    "unpack",
    "fold",
    "narx",
    "sigmoid",
    "PAPER_WEIGHTS",
    "weight_dim",
]


class Net(NamedTuple):
    """Unpacked weights of M networks, population on the minor axis."""

    v: jax.Array  # (4, q, M) input -> hidden
    b_h: jax.Array  # (q, M) hidden biases
    w: jax.Array  # (q, 4, M) hidden -> output
    b_o: jax.Array  # (4, M) output biases


class Folded(NamedTuple):
    """A :class:`Net` and the output bounds rewritten for tanh (:func:`fold`), rows (M,)."""

    v: jax.Array  # (4, q, M) V / 2
    b_h: jax.Array  # (q, M) b_h / 2
    w: jax.Array  # (q, 4, M) W / 4
    b_o: jax.Array  # (4, M) b_o / 2 + sum_j W_j / 4
    mid: jax.Array  # (4, 1) lo + (hi - lo) / 2, cm
    half: jax.Array  # (4, 1) (hi - lo) / 2, cm


def weight_dim(hidden: int) -> int:
    """D = (4 + 1) q + (q + 1) 4 (paper eq. 8)."""
    return 5 * hidden + 4 * (hidden + 1)


class Layout(NamedTuple):
    """Where each block of eq. 6 sits in a (D,) weight vector (Table 5 layout), as slices."""

    v: slice  # V (4 x q), row-major: the rows of x_real(k-1), y_real(k-1), x_ref(k), y_ref(k)
    feedback: slice  # V's first two rows: the fed-back real ZMP's weights (2 q)
    reference: slice  # V's last two rows: the reference's weights (2 q)
    b_h: slice  # hidden biases (q,)
    w: slice  # W (q x 4), row-major: hidden -> output
    b_o: slice  # output biases (4,): the logits of (S, H, h, n) when W = 0


def layout(hidden: int) -> Layout:
    """The :class:`Layout` of a network of ``hidden`` = q nodes (D = :func:`weight_dim`)."""
    q = hidden
    return Layout(
        slice(0, 4 * q),
        slice(0, 2 * q),
        slice(2 * q, 4 * q),
        slice(4 * q, 5 * q),
        slice(5 * q, 9 * q),
        slice(9 * q, 9 * q + 4),
    )


def unpack(weights: jax.Array, hidden: int) -> Net:
    """Split (M, D) weight vectors (Table 5 layout) into a :class:`Net` of rows."""
    q, lay = hidden, layout(hidden)
    wr = weights.T  # (D, M)
    return Net(
        wr[lay.v].reshape(4, q, -1),
        wr[lay.b_h],
        wr[lay.w].reshape(q, 4, -1),
        wr[lay.b_o],
    )


def sigmoid(x):
    """1 / (1 + exp(-x)), written as (1 + tanh(x/2))/2."""
    return 0.5 + 0.5 * jnp.tanh(0.5 * x)


def fold(net: Net, lo: jax.Array, span: jax.Array) -> Folded:
    """The weights of eq. 6 for tanh: sigmoid(x) = (1 + tanh(x/2))/2, the 1/2s folded in.

    With hid = tanh(phi V/2 + b_h/2), sigmoid(sigmoid(a) W + b_o) is
    (1 + tanh(hid W/4 + b_o/2 + sum_j W_j/4))/2, so p = mid + half tanh(...).

    Args:
      net: the unpacked weights.  lo, span: (4, 1) lower output bounds and hi - lo, cm.

    Returns:
      The :class:`Folded` weights (computed once per call, outside the closed loop's scan).
    """
    w_sum = net.w[0]
    for j in range(1, net.w.shape[0]):  # added in order, not a reduction: the same bits
        w_sum = w_sum + net.w[j]  # for any batch (a vmap's reduce may reorder)
    return Folded(
        0.5 * net.v,
        0.5 * net.b_h,
        0.25 * net.w,
        0.5 * net.b_o + 0.25 * w_sum,
        lo + 0.5 * span,
        0.5 * span,
    )


def narx(net: Folded, phi) -> jax.Array:
    """One NARX-MLP evaluation (eq. 6) for M networks.

    Args:
      net: the :func:`fold`-ed weights.  phi: the regressor, 4 rows (M,) or scalars, cm:
        the real ZMP (x, y) of k - 1 and the reference (x, y) of k.

    Returns:
      (4, M) gait parameters (S, H, h, n), cm.
    """
    # summed from b_h in input order: with phi[2] v[2] + phi[3] v[3] + b_h grouped, a vmap
    # over runs differed from single runs in the last bits (tests/test_fitness.py)
    v = net.v
    hid = jnp.tanh(net.b_h + phi[0] * v[0] + phi[1] * v[1] + phi[2] * v[2] + phi[3] * v[3])
    out = net.b_o
    for j in range(net.w.shape[0]):  # unrolled multiply-adds over (4, M) rows
        out = out + hid[j] * net.w[j]
    return net.mid + net.half * jnp.tanh(out)


# Table 5 of the paper: v_ij (rows i = inputs 1..4, columns j = hidden 1..8), b_h,
# w_ij (rows i = hidden 1..8, columns j = outputs 1..4), b_0.
_V = [
    [8.073, -9.295, 9.129, 9.684, 10.676, -7.413, -6.026, -9.142],
    [-1.254, 1.697, -2.411, -1.501, -5.090, 0.216, 1.359, -0.251],
    [-13.915, 13.436, -11.240, -13.652, -12.959, 13.956, 10.256, 13.697],
    [11.843, -10.579, 12.652, 11.077, 13.143, -13.565, -12.417, -9.112],
]
_BH = [-8.803, 16.067, -5.757, -0.286, 11.228, -13.738, 13.197, -17.288]
_W = [
    [-12.489, 2.308, -6.216, -14.537],
    [12.470, -1.260, -11.558, 7.235],
    [-12.302, -12.488, -7.976, -9.887],
    [-14.280, 9.119, 0.915, -13.703],
    [-12.544, 1.818, -12.071, -9.930],
    [13.465, -6.578, -3.327, -0.474],
    [10.497, 10.251, 13.682, 10.835],
    [12.987, 4.780, -8.028, -4.887],
]
_BO = [13.843, 3.568, -7.441, -12.884]

#: The paper's published weights (Table 5) as a (76,) float32 array.
PAPER_WEIGHTS = np.concatenate([np.ravel(_V), _BH, np.ravel(_W), _BO]).astype(np.float32)
PAPER_WEIGHTS.setflags(write=False)
