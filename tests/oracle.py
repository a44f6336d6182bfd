"""An independent plain-NumPy implementation of the bipedjax model (test oracle).

This module re-implements, from ``MODEL.md`` alone, everything between a NARX weight
vector and its objective value. It shares nothing with the JAX implementation except
:class:`bipedjax.Config` (for the numbers), so it can serve as a test oracle for it, and
as the benchmark peer "what a NumPy user would write": a Python loop over the samples k,
NumPy vectorisation over the population. Speed is not the point; readability is.

Map to the paper (``paper.md``) and the contract (``MODEL.md``, which wins):

* reference ZMP, paper eq. 1-2, MODEL.md §6: :func:`periodic_cubic_spline`,
  :func:`zmp_reference_numpy`;
* gait of one step, paper eq. 3, MODEL.md §2: :func:`gait_numpy`,
  :func:`gait_kinematics_numpy`;
* inverse kinematics, paper eq. 4, MODEL.md §3 (and its forward kinematics,
  :func:`forward_kinematics_numpy`);
* ZMP, paper eq. 5, MODEL.md §1 (mass points) and §4 (accelerations "fd" / "ad"):
  :func:`zmp_numpy`;
* NARX-MLP and the closed loop, paper eq. 6-8, MODEL.md §5: :func:`rollout_numpy`;
* objective, paper eq. 9-11, MODEL.md §7: :func:`objective_terms_numpy`,
  :func:`fitness_numpy`.

Units: cm, s, g; g = 981 cm/s^2; angles in rad.

Implementation choices (all inside what MODEL.md fixes):

* Exact time derivatives ("ad" mode) are computed with a small second-order Taylor
  jet (:class:`_Jet`: value, d/dt, d^2/dt^2), i.e. the analytic chain rule written
  out once per elementary function (sin, cos, sqrt, atan2, acos, +, -, *, /). It is
  forward-mode differentiation by hand, independent of JAX's autodiff. The knees get
  their acceleration by the chain rule through the IK, exactly, not by a finite
  difference.
* The swing foot height uses ``H sin(pi (P10x/S + 1/2))`` with ``P10x/S`` replaced by
  its exact value ``-cos(pi t/Tc)/2``, which avoids a division by S.
* Double support (``Config.double_support`` = f > 0): the swing sole is a piecewise jet,
  at rest at (-S/2, -w, 0) for t <= f Tc/2 and at (S/2, -w, 0) for t >= Tc - f Tc/2, and in
  between the sole of eq. 3 on the single-support clock tau = (t - f Tc/2) / ((1 - f) Tc):
  x = -(S/2) cos(pi tau), height H sin(pi (x/S + 1/2)). The hip keeps eq. 3 on t/Tc.
* ``acos`` arguments are clipped to [-1, 1]; where clipping is active the jet's
  derivatives are set to 0 ("double where": no inf/NaN in the derivative).
* The sigmoid is evaluated as ``0.5 (1 + tanh(x/2))`` (no overflow for large |x|).
* Every function takes ``dtype`` (float64 by default; float32 is supported) and
  computes in it throughout, the configuration constants included.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from bipedjax import Config

__all__ = [
    "PeriodicCubicSpline",
    "periodic_cubic_spline",
    "zmp_reference_numpy",
    "gait_numpy",
    "gait_kinematics_numpy",
    "forward_kinematics_numpy",
    "point_masses_numpy",
    "zmp_numpy",
    "narx_numpy",
    "rollout_numpy",
    "objective_terms_numpy",
    "fitness_numpy",
]


# --------------------------------------------------------------------------- spline
class PeriodicCubicSpline:
    """A C2 periodic cubic spline (MODEL.md §6), evaluated with derivatives.

    Built by :func:`periodic_cubic_spline`. On interval i, [t_i, t_{i+1}] with
    h_i = t_{i+1} - t_i (t_K = t_0 + period, y_K = y_0, M_K = M_0),

        s(t) = M_i (t_{i+1} - t)^3 / (6 h_i) + M_{i+1} (t - t_i)^3 / (6 h_i)
               + (y_i / h_i - M_i h_i / 6) (t_{i+1} - t)
               + (y_{i+1} / h_i - M_{i+1} h_i / 6) (t - t_i),

    where M are the second derivatives at the knots.

    Attributes:
      knots: (K + 1,) knot times t_0 < ... < t_K = t_0 + period, in s.
      values: (K + 1,) knot values, values[K] = values[0].
      second: (K + 1,) second derivatives at the knots, second[K] = second[0].
      period: the period, in s.
    """

    def __init__(self, knots: np.ndarray, values: np.ndarray, second: np.ndarray, period: float):
        self.knots = knots
        self.values = values
        self.second = second
        self.period = period

    def __call__(self, t: np.ndarray, nu: int = 0) -> np.ndarray:
        """Evaluate the spline or its nu-th derivative.

        Args:
          t: times of any shape, in s (any real value: the spline is periodic).
          nu: derivative order, 0, 1 or 2.

        Returns:
          Array of the shape of ``t``: s(t), s'(t) or s''(t).
        """
        tk, y, M = self.knots, self.values, self.second
        t = np.asarray(t, dtype=tk.dtype)
        # Fold into [t_0, t_0 + period).
        u = tk[0] + np.mod(t - tk[0], self.period)
        i = np.clip(np.searchsorted(tk, u, side="right") - 1, 0, len(tk) - 2)
        h = tk[i + 1] - tk[i]
        a = tk[i + 1] - u  # distance to the right knot
        b = u - tk[i]  # distance to the left knot
        Mi, Mj, yi, yj = M[i], M[i + 1], y[i], y[i + 1]
        ci = yi / h - Mi * h / 6
        cj = yj / h - Mj * h / 6
        if nu == 0:
            return Mi * a**3 / (6 * h) + Mj * b**3 / (6 * h) + ci * a + cj * b
        if nu == 1:
            return -Mi * a**2 / (2 * h) + Mj * b**2 / (2 * h) - ci + cj
        if nu == 2:
            return Mi * a / h + Mj * b / h
        raise ValueError(f"nu={nu!r}: allowed 0, 1 or 2")


def periodic_cubic_spline(knots_t, values, period, dtype=np.float64) -> PeriodicCubicSpline:
    """Periodic C2 cubic spline through (knots_t, values) (MODEL.md §6).

    Solves the cyclic tridiagonal system for the knot second derivatives M_i,

        h_{i-1} M_{i-1} + 2 (h_{i-1} + h_i) M_i + h_i M_{i+1}
            = 6 [(y_{i+1} - y_i) / h_i - (y_i - y_{i-1}) / h_{i-1}],   indices mod K,

    densely with ``numpy.linalg.solve`` (K is tiny).

    Args:
      knots_t: (K,) strictly increasing knot times within one period, in s, K >= 2;
        knots_t[-1] < knots_t[0] + period.
      values: (K,) values at the knots (any unit).
      period: the period, in s.
      dtype: floating dtype of the computation.

    Returns:
      A callable :class:`PeriodicCubicSpline` ``s(t, nu=0)``.
    """
    tk = np.asarray(knots_t, dtype=dtype)
    y = np.asarray(values, dtype=dtype)
    period = np.dtype(dtype).type(period)
    K = tk.shape[0]
    if tk.ndim != 1 or y.shape != tk.shape or K < 2:
        raise ValueError("knots_t and values must be 1-D of the same length >= 2")
    tt = np.concatenate([tk, tk[:1] + period])
    yy = np.concatenate([y, y[:1]])
    h = np.diff(tt)
    if not np.all(h > 0):
        raise ValueError("knots_t must be strictly increasing within one period")
    slope = np.diff(yy) / h  # (K,) slope of interval i
    A = np.zeros((K, K), dtype=dtype)
    rhs = np.zeros(K, dtype=dtype)
    for i in range(K):
        hm, hp = h[i - 1], h[i]  # h_{i-1} (cyclic), h_i
        A[i, (i - 1) % K] += hm
        A[i, i] += 2 * (hm + hp)
        A[i, (i + 1) % K] += hp
        rhs[i] = 6 * (slope[i] - slope[i - 1])
    M = np.linalg.solve(A, rhs).astype(dtype)
    return PeriodicCubicSpline(tt, yy, np.concatenate([M, M[:1]]), period)


def _reference_splines(c: Config, dtype=np.float64) -> tuple[Callable, Callable]:
    """The two reference curves of MODEL.md §6 as callables x(t, nu), y(t, nu)."""
    f = np.dtype(dtype).type
    S, Tc, Td, Ts, w = f(c.step), f(c.t_cycle), f(c.t_dsp), f(c.t_ssp), f(c.w)
    tx = np.array([0, Td, Td + Ts], dtype=dtype)
    trend = S / 2 * tx / Tc - S / 4
    xk = np.array([-S / 4, c.x_leave, c.x_land], dtype=dtype) - trend
    rx = periodic_cubic_spline(tx, xk, Tc, dtype)
    ty = np.array([0, Td, Td + Ts, Tc, Tc + Td, Tc + Td + Ts], dtype=dtype)
    yk = np.array([-w / 2, c.y_leave, c.y_land, -w / 2, -w - c.y_leave, -w - c.y_land], dtype=dtype)
    ry = periodic_cubic_spline(ty, yk, 2 * Tc, dtype)

    def x_ref(t, nu=0):
        t = np.asarray(t, dtype=dtype)
        lin = {0: S / 2 * t / Tc - S / 4, 1: S / (2 * Tc) + 0 * t, 2: 0 * t}[nu]
        return lin + rx(t, nu)

    def y_ref(t, nu=0):
        return ry(t, nu)

    return x_ref, y_ref


def _sample_times(c: Config, dtype=np.float64) -> np.ndarray:
    """t_k = k Tc / (N - 1), k = 0..N-1 (MODEL.md §4), shape (N,), in s."""
    f = np.dtype(dtype).type
    return np.arange(c.n_samples, dtype=dtype) * f(c.t_cycle) / f(c.n_samples - 1)


def zmp_reference_numpy(config: Config | None = None, dtype=np.float64) -> np.ndarray:
    """The reference ZMP at the N sample times (paper eq. 1-2, MODEL.md §6).

    x(t) = S/2 t/Tc - S/4 + r(t), r the periodic (period Tc) cubic spline through the
    detrended knots at 0, Td, Td + Ts; y(t) the periodic (period 2 Tc) cubic spline
    through the six knots of the step and its mirror image y -> -w - y.

    Args:
      config: the configuration (``Config()`` if None).
      dtype: floating dtype.

    Returns:
      (N, 2) array of (x_ref, y_ref) in cm at t_k = k Tc / (N - 1).
    """
    c = Config() if config is None else config
    x_ref, y_ref = _reference_splines(c, dtype)
    t = _sample_times(c, dtype)
    return np.stack([x_ref(t), y_ref(t)], axis=-1)


# ------------------------------------------------------------------ Taylor jets
class _Jet:
    """Second-order Taylor jet in time t: value v, first dv/dt and second d2v/dt2.

    Arithmetic on jets is the analytic chain rule; plain arrays/scalars act as
    constants (zero time derivatives). All parts broadcast like NumPy arrays.
    """

    __slots__ = ("v", "d", "dd")
    __array_ufunc__ = None  # make ``ndarray (op) _Jet`` defer to the jet's operators

    def __init__(self, v, d, dd):
        self.v, self.d, self.dd = v, d, dd

    @staticmethod
    def lift(x) -> "_Jet":
        return x if isinstance(x, _Jet) else _Jet(x, 0 * x, 0 * x)

    def __add__(self, o):
        if isinstance(o, _Jet):
            return _Jet(self.v + o.v, self.d + o.d, self.dd + o.dd)
        return _Jet(self.v + o, self.d, self.dd)

    __radd__ = __add__

    def __neg__(self):
        return _Jet(-self.v, -self.d, -self.dd)

    def __sub__(self, o):
        return self + (-o)

    def __rsub__(self, o):
        return (-self) + o

    def __mul__(self, o):
        if isinstance(o, _Jet):
            return _Jet(
                self.v * o.v,
                self.d * o.v + self.v * o.d,
                self.dd * o.v + 2 * self.d * o.d + self.v * o.dd,
            )
        return _Jet(self.v * o, self.d * o, self.dd * o)

    __rmul__ = __mul__

    def __truediv__(self, o):
        if isinstance(o, _Jet):
            q = self.v / o.v
            qd = (self.d - q * o.d) / o.v
            qdd = (self.dd - 2 * qd * o.d - q * o.dd) / o.v
            return _Jet(q, qd, qdd)
        return _Jet(self.v / o, self.d / o, self.dd / o)

    def __rtruediv__(self, o):
        return _Jet.lift(o) / self


def _chain(u, f, f1, f2):
    """Jet of g(u) given g(u.v) = f, g'(u.v) = f1, g''(u.v) = f2."""
    return _Jet(f, f1 * u.d, f2 * u.d * u.d + f1 * u.dd)


def _sin(u):
    if not isinstance(u, _Jet):
        return np.sin(u)
    s, co = np.sin(u.v), np.cos(u.v)
    return _chain(u, s, co, -s)


def _cos(u):
    if not isinstance(u, _Jet):
        return np.cos(u)
    s, co = np.sin(u.v), np.cos(u.v)
    return _chain(u, co, -s, -co)


def _sqrt(u):
    if not isinstance(u, _Jet):
        return np.sqrt(u)
    r = np.sqrt(u.v)
    return _chain(u, r, 0.5 / r, -0.25 / (r * u.v))


def _acos_clipped(u):
    """acos(clip(u, -1, 1)); derivatives 0 where the clip is active (double where)."""
    if not isinstance(u, _Jet):
        return np.arccos(np.clip(u, -1, 1))
    x = np.clip(u.v, -1, 1)
    inside = np.abs(u.v) < 1
    one_m = np.where(inside, 1 - x * x, 1)  # safe 1 - x^2
    f1 = np.where(inside, -1 / np.sqrt(one_m), 0)
    f2 = np.where(inside, -x / (one_m * np.sqrt(one_m)), 0)
    return _chain(u, np.arccos(x), f1.astype(x.dtype), f2.astype(x.dtype))


def _atan2(y, x):
    """atan2 of jets: theta' = (x y' - y x') / r2, theta'' = (x y'' - y x'' - theta' r2') / r2."""
    if not isinstance(y, _Jet) and not isinstance(x, _Jet):
        return np.arctan2(y, x)
    y, x = _Jet.lift(y), _Jet.lift(x)
    r2 = x.v * x.v + y.v * y.v
    d = (x.v * y.d - y.v * x.d) / r2
    r2d = 2 * (x.v * x.d + y.v * y.d)
    dd = (x.v * y.dd - y.v * x.dd - d * r2d) / r2
    return _Jet(np.arctan2(y.v, x.v), d, dd)


def _select(cond, a, b):
    """The jet a where cond, else b (each part chosen, so a jet at rest has zero derivatives)."""
    a, b = _Jet.lift(a), _Jet.lift(b)
    return _Jet(np.where(cond, a.v, b.v), np.where(cond, a.d, b.d), np.where(cond, a.dd, b.dd))


def _swing_sole(tj, c_, S, H, k, f):
    """The swing sole's (x, height) jets: eq. 3 for f = 0; with double support f > 0 at rest
    on its lift-off and landing points outside the single support (module docstring)."""
    if f == 0:
        x = c_ * (-S / 2)
        return x, _sin((c_ * (-0.5) + 0.5) * np.pi) * H  # H sin(pi (P10x/S + 1/2))
    Tc = k["t_cycle"]
    t0, t1 = f * Tc / 2, Tc - f * Tc / 2
    tau = (tj - t0) / (t1 - t0)
    x = _cos(tau * np.pi) * (-S / 2)
    z = _sin((x / S + 0.5) * np.pi) * H
    rest_x = np.where(tj.v <= t0, -S / 2, S / 2)
    rest = (tj.v <= t0) | (tj.v >= t1)
    zero = 0 * (S + tj.v)
    return _select(rest, rest_x + zero, x), _select(rest, zero, z)


def _parts(j, shape, dtype):
    """(value, d/dt, d2/dt2) of a jet or constant, each broadcast to ``shape``."""
    j = _Jet.lift(np.asarray(j, dtype=dtype) if not isinstance(j, _Jet) else j)
    return tuple(np.broadcast_to(np.asarray(a, dtype=dtype), shape) for a in (j.v, j.d, j.dd))


# ------------------------------------------------------------------ gait and IK
def _consts(c: Config, dtype):
    """The robot constants of MODEL.md §1 as scalars of ``dtype``."""
    f = np.dtype(dtype).type
    return {k: f(getattr(c, k)) for k in ("d0", "d1", "d2", "d3", "d4", "w", "t_cycle")}


def _leg_ik(ankle, hip, k):
    """IK of one leg (MODEL.md §3) on jets: returns roll, phi, kappa, knee (3-tuple).

    ``ankle`` and ``hip`` are 3-tuples of jets/constants in cm; ``k`` the constants.
    """
    x, y, z = (hip[i] - ankle[i] for i in range(3))
    d2, d3 = k["d2"], k["d3"]
    roll = _atan2(y, z)
    rho = _sqrt(y * y + z * z)
    l = _sqrt(x * x + rho * rho)
    beta = _atan2(x, rho)
    alpha = _acos_clipped((d2 * d2 + l * l - d3 * d3) / (2 * d2 * l))
    gamma = _acos_clipped((d3 * d3 + l * l - d2 * d2) / (2 * d3 * l))
    phi = beta + alpha  # shank pitch from the vertical
    kappa = alpha + gamma  # knee flexion (knee points forward)
    cphi = _cos(phi)
    knee = (
        ankle[0] + d2 * _sin(phi),
        ankle[1] + d2 * cphi * _sin(roll),
        ankle[2] + d2 * cphi * _cos(roll),
    )
    return roll, phi, kappa, knee


def _gait_jets(t, p, c: Config, dtype):
    """Gait of one step (MODEL.md §2-3) on jets; broadcasts t (...) against p (..., 4).

    Returns:
      theta: list of 10 jets (paper order), points: list of 7 3-tuples (MODEL.md §1).
    """
    k = _consts(c, dtype)
    t = np.asarray(t, dtype=dtype)
    p = np.asarray(p, dtype=dtype)
    S, H, h, n = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    d1, d2, d3, d4, d0, w = k["d1"], k["d2"], k["d3"], k["d4"], k["d0"], k["w"]
    tj = _Jet(t, np.ones_like(t), np.zeros_like(t))
    phase = tj * (np.pi / k["t_cycle"])
    c_, s_ = _cos(phase), _sin(phase)
    # support side
    ankle_s = (0 * d1, 0 * d1, d1)
    hip_s = (c_ * (-S / 4), s_ * n, d1 + d2 + d3 - h)
    # swing side
    hip_w = (hip_s[0], hip_s[1] - w, hip_s[2])
    foot_x, lift = _swing_sole(tj, c_, S, H, k, np.dtype(dtype).type(c.double_support))
    ankle_w = (foot_x, -w, lift + d1)
    roll_s, phi_s, kap_s, knee_s = _leg_ik(ankle_s, hip_s, k)
    roll_w, phi_w, kap_w, knee_w = _leg_ik(ankle_w, hip_w, k)
    theta = [
        roll_s,
        phi_s,
        kap_s,
        kap_s - phi_s,
        -roll_s,
        -roll_w,
        kap_w - phi_w,
        kap_w,
        phi_w,
        roll_w,
    ]
    trunk = (hip_s[0], hip_s[1] - w / 2, hip_s[2] + (d4 + d0 / 2))
    points = [ankle_s, knee_s, hip_s, ankle_w, knee_w, hip_w, trunk]
    return theta, points


def gait_kinematics_numpy(t, p, config: Config | None = None, dtype=np.float64) -> dict:
    """Angles, mass points and their exact time derivatives, batched.

    Args:
      t: time(s) within the step, in s, shape (...) broadcastable against p[..., 0].
      p: gait parameters (S, H, h, n) in cm, shape (..., 4), held fixed in t.
      config: the configuration (``Config()`` if None).
      dtype: floating dtype.

    Returns:
      dict with ``theta`` (B, 10) rad, ``points`` (B, 7, 3) cm, ``velocity``
      (B, 7, 3) cm/s, ``acceleration`` (B, 7, 3) cm/s^2 (the "ad" accelerations of
      MODEL.md §4), and ``theta_dot``/``theta_ddot`` (B, 10); B the broadcast shape.
    """
    c = Config() if config is None else config
    theta, points = _gait_jets(t, p, c, dtype)
    B = np.broadcast_shapes(np.shape(t), np.shape(p)[:-1])
    th = [_parts(a, B, dtype) for a in theta]
    pts = [[_parts(a, B, dtype) for a in pt] for pt in points]
    out = {}
    for j, name in enumerate(("points", "velocity", "acceleration")):
        out[name] = np.stack([np.stack([a[j] for a in pt], -1) for pt in pts], -2)
    for j, name in enumerate(("theta", "theta_dot", "theta_ddot")):
        out[name] = np.stack([a[j] for a in th], -1)
    return out


def gait_numpy(t, p, config: Config | None = None, dtype=np.float64):
    """The gait of one sample (paper eq. 3-4, MODEL.md §2-3).

    Args:
      t: scalar time within the step, in s (0 <= t <= Tc; t < 0 is allowed and uses
        the same formulas, as the "fd" history of MODEL.md §4 does).
      p: (4,) gait parameters (S, H, h, n) in cm.
      config: the configuration (``Config()`` if None).
      dtype: floating dtype.

    Returns:
      theta: (10,) joint angles theta1..theta10 in rad, in the table order of
        MODEL.md §3.
      points: (7, 3) mass points in cm, in the order of MODEL.md §1: support ankle
        joint, support knee, support hip joint, swing ankle joint, swing knee, swing
        hip joint, trunk.
    """
    kin = gait_kinematics_numpy(t, p, config, dtype)
    return kin["theta"], kin["points"]


def forward_kinematics_numpy(
    theta, ankle_s, ankle_w, config: Config | None = None, dtype=np.float64
) -> dict:
    """Forward kinematics from the ankles and the ten angles (MODEL.md §3).

    From the angle definitions alone: for a leg with ankle roll r, shank pitch phi and
    knee flexion kappa, the leg plane is tilted by r about x, the shank points at
    pitch phi and the thigh at pitch phi - kappa (= -theta4 for the support leg, the
    hip pitch with the trunk upright; -theta7 for the swing leg):

        K = A + d2 (sin phi, cos phi sin r, cos phi cos r)
        Q = K + d3 (sin(phi - kappa), cos(phi - kappa) sin r, cos(phi - kappa) cos r)

    Support leg: r = theta1, phi = theta2, kappa = theta3. Swing leg: r = theta10,
    phi = theta9, kappa = theta8.

    Args:
      theta: (..., 10) joint angles in rad.
      ankle_s: (..., 3) support ankle joint, cm.
      ankle_w: (..., 3) swing ankle joint, cm.
      config: the configuration (``Config()`` if None).
      dtype: floating dtype.

    Returns:
      dict of (..., 3) arrays in cm: ``support_knee``, ``support_hip``,
      ``swing_knee``, ``swing_hip``.
    """
    c = Config() if config is None else config
    k = _consts(c, dtype)
    theta = np.asarray(theta, dtype=dtype)

    def leg(A, r, phi, kappa):
        A = np.asarray(A, dtype=dtype)
        sr, cr = np.sin(r), np.cos(r)
        shank = np.stack([np.sin(phi), np.cos(phi) * sr, np.cos(phi) * cr], -1)
        tp = phi - kappa
        thigh = np.stack([np.sin(tp), np.cos(tp) * sr, np.cos(tp) * cr], -1)
        K = A + k["d2"] * shank
        return K, K + k["d3"] * thigh

    ks, qs = leg(ankle_s, theta[..., 0], theta[..., 1], theta[..., 2])
    kw, qw = leg(ankle_w, theta[..., 9], theta[..., 8], theta[..., 7])
    return {"support_knee": ks, "support_hip": qs, "swing_knee": kw, "swing_hip": qw}


# ------------------------------------------------------------------------- ZMP
def point_masses_numpy(config: Config | None = None, dtype=np.float64) -> np.ndarray:
    """Masses of the 7 mass points (MODEL.md §1): (2m, m, 2m, 2m, m, 2m, m0), in g."""
    c = Config() if config is None else config
    m, m0 = c.link_mass, c.trunk_mass
    return np.array([2 * m, m, 2 * m, 2 * m, m, 2 * m, m0], dtype=dtype)


def zmp_numpy(points, accel, config: Config | None = None, dtype=np.float64) -> np.ndarray:
    """ZMP of point masses (paper eq. 5, MODEL.md §4).

        x_zmp = (sum m_i (az_i + g) x_i - sum m_i ax_i z_i) / sum m_i (az_i + g), y likewise.

    Args:
      points: (..., 7, 3) mass point positions in cm.
      accel: (..., 7, 3) their accelerations in cm/s^2.
      config: the configuration (``Config()`` if None).
      dtype: floating dtype.

    Returns:
      (..., 2) ZMP (x, y) in cm.
    """
    c = Config() if config is None else config
    P = np.asarray(points, dtype=dtype)
    a = np.asarray(accel, dtype=dtype)
    m = point_masses_numpy(c, dtype)
    g = np.dtype(dtype).type(c.g)
    f = m * (a[..., 2] + g)  # (..., 7) vertical forces
    den = f.sum(-1)
    x = ((f * P[..., 0]).sum(-1) - (m * a[..., 0] * P[..., 2]).sum(-1)) / den
    y = ((f * P[..., 1]).sum(-1) - (m * a[..., 1] * P[..., 2]).sum(-1)) / den
    return np.stack([x, y], -1)


def _zmp_masses(points, accel, m, g, dtype):
    """:func:`zmp_numpy` with masses m (NP, 7) per member."""
    g = np.dtype(dtype).type(g)
    f = m * (accel[..., 2] + g)
    den = f.sum(-1)
    x = ((f * points[..., 0]).sum(-1) - (m * accel[..., 0] * points[..., 2]).sum(-1)) / den
    y = ((f * points[..., 1]).sum(-1) - (m * accel[..., 1] * points[..., 2]).sum(-1)) / den
    return np.stack([x, y], -1)


# ------------------------------------------------------------------------ NARX
def _sigmoid(x):
    return 0.5 * (1 + np.tanh(0.5 * x))


def _unpack(weights: np.ndarray, q: int):
    """Split (NP, D) weights into V (NP,4,q), b_h (NP,q), W (NP,q,4), b_o (NP,4)."""
    NP = weights.shape[0]
    V = weights[:, 0 : 4 * q].reshape(NP, 4, q)
    bh = weights[:, 4 * q : 5 * q]
    W = weights[:, 5 * q : 9 * q].reshape(NP, q, 4)
    bo = weights[:, 9 * q : 9 * q + 4]
    return V, bh, W, bo


def narx_numpy(phi, weights, config: Config | None = None, dtype=np.float64) -> np.ndarray:
    """NARX-MLP map (paper eq. 6-8, MODEL.md §5).

        hidden = sigmoid(phi @ V + b_h);  p = lo + (hi - lo) sigmoid(hidden @ W + b_o)

    Args:
      phi: (NP, 4) inputs [x_real(k-1), y_real(k-1), x_ref(k), y_ref(k)] in cm.
      weights: (NP, D) weight vectors, D = 9 q + 4 (Table 5 layout).
      config: the configuration (``Config()`` if None).
      dtype: floating dtype.

    Returns:
      (NP, 4) gait parameters (S, H, h, n) in cm.
    """
    c = Config() if config is None else config
    V, bh, W, bo = _unpack(np.asarray(weights, dtype=dtype), c.hidden)
    lo = np.asarray(c.lo, dtype=dtype)
    hi = np.asarray(c.hi, dtype=dtype)
    hidden = _sigmoid(np.einsum("ni,niq->nq", phi, V) + bh)
    return lo + (hi - lo) * _sigmoid(np.einsum("nq,nqo->no", hidden, W) + bo)


def _as_population(weights, config: Config, dtype):
    w = np.asarray(weights, dtype=dtype)
    single = w.ndim == 1
    if single:
        w = w[None]
    if w.ndim != 2 or w.shape[1] != config.dim:
        raise ValueError(
            f"weights of shape {np.shape(weights)}: expected (NP, {config.dim}) "
            f"or ({config.dim},) for hidden={config.hidden}"
        )
    return w, single


def _plant_numpy(plant, NP, dtype):
    """A plant (anything with the six fields of bipedjax's Plant, or None: nominal) as a dict
    of (NP,) arrays."""
    names = ("trunk_scale", "link_scale", "lag", "offset_x", "offset_y", "delay")
    nominal = (1.0, 1.0, 1.0, 0.0, 0.0, 0.0)
    vals = nominal if plant is None else tuple(getattr(plant, n) for n in names)
    return {n: np.broadcast_to(np.asarray(v, dtype), (NP,)) for n, v in zip(names, vals)}


def rollout_numpy(weights, config: Config | None = None, dtype=np.float64, plant=None) -> dict:
    """Closed-loop rollout of one step for a population (MODEL.md §4-5).

    A Python loop over the samples k = 0..N-1, vectorised over the population:
    phi(k) -> p(k) (NARX) -> gait -> positions/accelerations -> ZMP(k) -> phi(k+1).
    The real ZMP of k = -1 is the reference of k = 0.

    Accelerations (``config.accel``):
      * ``"fd"``: P_k = P(t_k; p_k), a_k = (P_k - 2 P_{k-1} + P_{k-2}) / dt^2, with
        the history P_{-1} = P(t_0 - dt; p_0), P_{-2} = P(t_0 - 2 dt; p_0) evaluated by
        this step's own formulas at t < 0;
      * ``"ad"``: a_k = d^2/dt^2 P(t; p_k) at t_k, exact (Taylor jets).

    Args:
      weights: (NP, D) or (D,) NARX weights (D = config.dim, Table 5 layout).
      config: the configuration (``Config()`` if None).
      dtype: floating dtype.

    Returns:
      dict with ``zmp`` (NP, N, 2) cm, ``reference`` (N, 2) cm, ``params`` (NP, N, 4)
      (S, H, h, n) cm, ``theta`` (NP, N, 10) rad, ``points`` (NP, N, 7, 3) cm,
      ``accel`` (NP, N, 7, 3) cm/s^2. For (D,) input the NP axis is dropped.
    """
    c = Config() if config is None else config
    w, single = _as_population(weights, c, dtype)
    NP, N = w.shape[0], c.n_samples
    ref = zmp_reference_numpy(c, dtype)
    t = _sample_times(c, dtype)
    dt = np.dtype(dtype).type(c.t_cycle) / np.dtype(dtype).type(N - 1)
    zmp = np.empty((NP, N, 2), dtype)
    params = np.empty((NP, N, 4), dtype)
    theta = np.empty((NP, N, 10), dtype)
    points = np.empty((NP, N, 7, 3), dtype)
    accel = np.empty((NP, N, 7, 3), dtype)
    pd = _plant_numpy(plant, NP, dtype)
    masses = point_masses_numpy(c, dtype)[None] * np.where(
        np.arange(7) == 6, pd["trunk_scale"][:, None], pd["link_scale"][:, None]
    )
    delay = np.rint(np.clip(pd["delay"], 0, 2)).astype(int)
    offset = np.stack([pd["offset_x"], pd["offset_y"]], -1)
    lag = pd["lag"][:, None]
    history = [np.broadcast_to(ref[0], (NP, 2))] * 3  # real ZMP of k-1, k-2, k-3
    phi0 = np.concatenate([np.broadcast_to(ref[0], (NP, 2))] * 2, axis=-1)
    executed = p_star = narx_numpy(phi0, w, c, dtype)
    tz = np.zeros(NP, dtype)  # broadcast helper for the times
    with np.errstate(all="ignore"):  # unstable "fd" loops overflow
        for k in range(N):
            sensed = np.stack(history, 1)[np.arange(NP), delay] + offset
            phi = np.concatenate([sensed, np.broadcast_to(ref[k], (NP, 2))], axis=-1)
            p = narx_numpy(phi, w, c, dtype)
            executed = p = lag * p + (1 - lag) * executed
            kin = gait_kinematics_numpy(tz + t[k], p, c, dtype)
            P = kin["points"]
            if c.accel == "ad":
                a = kin["acceleration"]
            else:
                if k == 0:
                    P_m1 = gait_kinematics_numpy(tz + (t[0] - dt), p_star, c, dtype)["points"]
                    P_m2 = gait_kinematics_numpy(tz + (t[0] - 2 * dt), p_star, c, dtype)["points"]
                a = (P - 2 * P_m1 + P_m2) / (dt * dt)
                P_m2, P_m1 = P_m1, P
            z = _zmp_masses(P, a, masses, c.g, dtype)
            zmp[:, k], params[:, k], theta[:, k] = z, p, kin["theta"]
            points[:, k], accel[:, k] = P, a
            history = [z] + history[:2]
    out = {
        "zmp": zmp,
        "reference": ref,
        "params": params,
        "theta": theta,
        "points": points,
        "accel": accel,
    }
    if single:
        out = {key: (v if key == "reference" else v[0]) for key, v in out.items()}
    return out


# ------------------------------------------------------------------- objective
def objective_terms_numpy(weights, config: Config | None = None, dtype=np.float64, plant=None):
    """E, E1, E2 of paper eq. 9-11 (MODEL.md §7).

        E1 = sum_k |zmp_ref(k) - zmp_real(k)|^2,  E2 = sum_k (H(k) - H_ref)^2,
        E = lam E1 + (1 - lam) E2;  non-finite E -> +inf.

    Args:
      weights: (NP, D) or (D,) NARX weights.
      config: the configuration (``Config()`` if None).
      dtype: floating dtype.

    Returns:
      (E, E1, E2), each (NP,) in cm^2, or 0-d arrays for (D,) input.
    """
    c = Config() if config is None else config
    w, single = _as_population(weights, c, dtype)
    r = rollout_numpy(w, c, dtype, plant)
    f = np.dtype(dtype).type
    with np.errstate(all="ignore"):
        e1 = ((r["zmp"] - r["reference"]) ** 2).sum(axis=(-1, -2))
        e2 = ((r["params"][..., 1] - f(c.h_ref)) ** 2).sum(axis=-1)
        lam = f(c.lam)
        e = lam * e1 + (1 - lam) * e2
    e = np.where(np.isfinite(e), e, np.inf).astype(dtype)
    if single:
        return e[0], e1[0], e2[0]
    return e, e1, e2


def fitness_numpy(weights, config: Config | None = None, dtype=np.float64):
    """Objective E (MODEL.md §7) of each weight vector; non-finite -> +inf.

    Args:
      weights: (NP, D) or (D,) NARX weights.
      config: the configuration (``Config()`` if None).
      dtype: floating dtype.

    Returns:
      (NP,) or 0-d array of E in cm^2.
    """
    return objective_terms_numpy(weights, config, dtype)[0]
