"""Preview control of the ZMP (Kajita et al., ICRA 2003): the baseline a roboticist would pick.

Kajita 2003 models the robot as a cart on a massless table of height z_c (the linear inverted
pendulum): per horizontal axis, with the CoM c, the ZMP is p = c - (z_c / g) c''. Sampled at
dt with the jerk u as input, the state x = (c, c', c'') obeys

  x_{k+1} = A x_k + B u_k,   p_k = C x_k,
  A = [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]],  B = (dt^3/6, dt^2/2, dt),  C = (1, 0, -z_c/g).

The preview servo (Katayama et al. 1985, as Kajita 2003 uses it) minimises
J = sum_i Q_e e_i^2 + dx_i' Q_x dx_i + R du_i^2 with e = p - p_ref, dx, du the increments of x
and u: with X = (e, dx), the augmented system X_{k+1} = At X_k + Bt du_k - It dp_ref(k+1),
At = [[1, C A], [0, A]], Bt = (C B, B), It = (1, 0, 0, 0), P the solution of the discrete
algebraic Riccati equation (``scipy.linalg.solve_discrete_are``) and
[G_i, G_x] = (R + Bt' P Bt)^-1 Bt' P At, the control law is Kajita's

  u_k = -G_i sum_{i<=k} e_i - G_x x_k - sum_{j=1..N_L} G_d(j) p_ref(k + j),
  G_d(1) = -G_i,  G_d(j) = (R + Bt' P Bt)^-1 Bt' X_{j-1},  X_1 = -Ac' P It,  X_j = Ac' X_{j-1},

with Ac = At - Bt [G_i, G_x]. It is run here in its incremental form
du_k = -G_i e_k - G_x dx_k - sum_j G_d(j) dp_ref(k + j) (the same law summed from k = 0, exact
from a standing start). Kajita's dynamics filter (a second preview stage driven by the ZMP
error of the multibody model, its CoM correction added) is the option ``filter_passes``.

The reference is the project's own (paper eq. 1-2, MODEL.md §6: :func:`bipedjax.model.reference.
reference`, world frame, footholds S/2 apart, y alternating 0 and -w); the CoM goes to the robot
of MODEL.md §1-3 by solving for the hips whose 7-point CoM is the preview CoM, the swing foot
from the gait of eq. 3. One steady-state step in its support sole's frame is the periodic step
that :func:`bipedjax.sim.playback` repeats. Design notes: docs/PREVIEW.md.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from bipedjax.model import kinematics as kin
from bipedjax.model.config import Config
from bipedjax.model.reference import reference
from bipedjax.model.zmp import point_masses, zmp_of_points
from bipedjax.sim.replay import Trajectory

__all__ = [
    "PreviewGains",
    "PreviewResult",
    "cart_table_run",
    "com_height",
    "hips_for_com",
    "preview_control",
    "preview_gains",
    "preview_summary",
    "preview_trajectory",
]


_reference = jax.jit(reference)  # one program each, not one per operation
_zmp_of_points = jax.jit(zmp_of_points)


class PreviewGains(NamedTuple):
    """The preview servo of one cart-table (module docstring); units cm, s.

    Fields: ``A`` (3, 3), ``B`` (3,), ``C`` (3,) the cart-table system; ``P`` (4, 4) the DARE
    solution of the augmented system ``At`` (4, 4), ``Bt`` (4,); ``Qt`` (4, 4), ``R`` ()
    the weights; ``G_i`` (), ``G_x`` (3,), ``G_d`` (N_L,) the gains; ``dt`` s, ``z_c`` cm.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    At: np.ndarray
    Bt: np.ndarray
    Qt: np.ndarray
    R: float
    P: np.ndarray
    G_i: float
    G_x: np.ndarray
    G_d: np.ndarray
    dt: float
    z_c: float


class PreviewResult(NamedTuple):
    """What :func:`preview_control` computed, for tests and figures (cm, s; world frame =
    the sole of step 0's support foot, x forward, y left; T samples of the whole walk).

    Fields: ``trajectory`` the periodic :class:`~bipedjax.sim.Trajectory` (support-sole frame);
    ``times`` (T,) s (0 = the first step's start; negative while standing); ``reference``
    (T, 2) the reference ZMP; ``com`` (T, 3, 2) the cart-table state (c, c', c'') of x and y;
    ``jerk`` (T, 2); ``zmp_cart`` (T, 2) the cart-table ZMP C x; ``step_index`` (T,) the step
    of each sample (-1 standing, ``steps`` after the walk); ``step`` the step taken as the
    periodic one; ``gains`` :class:`PreviewGains`; ``params`` (S, H, h) cm; ``com_step``
    (N, 2) the CoM of the chosen step (filter included) in its support-sole frame;
    ``zmp_multibody`` (N, 2) the ZMP of eq. 5 of the robot's motion there.
    """

    trajectory: Trajectory
    times: np.ndarray
    reference: np.ndarray
    com: np.ndarray
    jerk: np.ndarray
    zmp_cart: np.ndarray
    step_index: np.ndarray
    step: int
    gains: PreviewGains
    params: tuple
    com_step: np.ndarray
    zmp_multibody: np.ndarray


def preview_gains(
    z_c: float, g: float, dt: float, horizon: float = 1.6, q_e: float = 1.0, r: float = 1e-6
) -> PreviewGains:
    """The preview servo's gains for a cart-table of height z_c (module docstring).

    Args:
      z_c: the table (CoM) height, cm, > 0.  g: gravity, cm/s^2.  dt: sample interval, s.
      horizon: the preview time N_L dt, s.  q_e, r: the weights Q_e of the ZMP error and R of
        the jerk increment (Kajita 2003: 1 and 1e-6; Q_x = 0). Their ratio alone sets the
        gains, and it is the same in cm as in m (e and u scale alike).

    Returns:
      A :class:`PreviewGains` with N_L = round(horizon / dt) preview gains.

    Raises:
      ValueError: a non-positive argument.
    """
    for name, v in (
        ("z_c", z_c),
        ("g", g),
        ("dt", dt),
        ("horizon", horizon),
        ("q_e", q_e),
        ("r", r),
    ):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"preview_gains: {name}={v!r}: allowed a finite number > 0")
    from scipy.linalg import solve_discrete_are  # scipy: the baseline's only user

    A = np.array([[1.0, dt, dt * dt / 2.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    B = np.array([dt**3 / 6.0, dt * dt / 2.0, dt])
    C = np.array([1.0, 0.0, -z_c / g])
    At = np.zeros((4, 4))
    At[0, 0], At[0, 1:], At[1:, 1:] = 1.0, C @ A, A
    Bt = np.concatenate([[C @ B], B])
    Qt = np.zeros((4, 4))
    Qt[0, 0] = q_e
    P = solve_discrete_are(At, Bt[:, None], Qt, np.array([[r]]))
    inv = 1.0 / (r + Bt @ P @ Bt)
    K = inv * (Bt @ P @ At)
    Ac = At - np.outer(Bt, K)
    n_l = max(1, int(round(horizon / dt)))
    G_d = np.empty(n_l)
    G_d[0] = -K[0]
    X = -Ac.T @ P @ np.array([1.0, 0.0, 0.0, 0.0])
    for j in range(1, n_l):
        G_d[j] = inv * (Bt @ X)
        X = Ac.T @ X
    return PreviewGains(
        A, B, C, At, Bt, Qt, float(r), P, float(K[0]), K[1:], G_d, float(dt), float(z_c)
    )


def cart_table_run(ref: np.ndarray, gains: PreviewGains, x0: np.ndarray | None = None):
    """The preview servo on the cart-table, over a reference known N_L samples ahead.

    Args:
      ref: (T, ...) reference ZMP per sample, cm (any trailing axes: the axes are independent);
        beyond the end it is held at ref[-1].
      gains: from :func:`preview_gains`.
      x0: (3, ...) the state (c, c', c'') at sample 0 and before (at rest); default
        (ref[0], 0, 0), a standing start.

    Returns:
      (x (T, 3, ...) states, u (T, ...) jerks, cm/s^3, p (T, ...) the cart-table ZMP C x, cm).
    """
    ref = np.asarray(ref, np.float64)
    t_n, n_l = ref.shape[0], gains.G_d.shape[0]
    tail = ref.shape[1:]
    if x0 is None:
        x0 = np.stack([ref[0], np.zeros(tail), np.zeros(tail)])
    x = np.asarray(x0, np.float64).reshape((3,) + tail)
    padded = np.concatenate([ref, np.broadcast_to(ref[-1], (n_l + 1,) + tail)])
    dref = np.diff(padded, axis=0)  # dref[k] = ref[k + 1] - ref[k]
    A, B, C = gains.A, gains.B, gains.C
    G_x, G_d = gains.G_x, gains.G_d
    xs, us, ps = np.empty((t_n, 3) + tail), np.empty((t_n,) + tail), np.empty((t_n,) + tail)
    dx, u = np.zeros_like(x), np.zeros(tail)
    for k in range(t_n):
        p = np.tensordot(C, x, 1)
        e = p - ref[k]
        du = -gains.G_i * e - np.tensordot(G_x, dx, 1) - np.tensordot(G_d, dref[k : k + n_l], 1)
        u = u + du
        xs[k], us[k], ps[k] = x, u, p
        x_next = np.tensordot(A, x, 1) + np.multiply.outer(B, u)
        dx, x = x_next - x, x_next
    return xs, us, ps


def com_height(config: Config, h: float) -> float:
    """The 7-point CoM height (MODEL.md §1) of the nominal pose: hips at d1 + d2 + d3 - h right
    above the ankles, both soles on the ground, knees forward (eq. 4): the table height z_c, cm."""
    d1, d2, d3 = config.d1, config.d2, config.d3
    z = d2 + d3 - h
    along = 0.5 * (d2 * d2 - d3 * d3 + z * z) / z  # knee height above the ankle (law of cosines)
    zs = (d1, d1 + along, d1 + z, d1, d1 + along, d1 + z, d1 + z + config.d4 + 0.5 * config.d0)
    m = point_masses(config)
    return float(sum(mi * zi for mi, zi in zip(m, zs)) / sum(m))


def _points(hx, hy, hz, ax, az, config):
    """The 11 moving coordinates of :func:`bipedjax.model.kinematics.moving_coordinates` for
    given hips (hx, hy, hz) and swing ankle (ax, -w, az), rows of equal shape, cm."""
    d1, d2, d3 = config.d1, config.d2, config.d3
    sx, sy, sz = kin.knee_offset(hx, hy, hz - d1, d2, d3)
    wx, wy, wz = kin.knee_offset(hx - ax, hy, hz - az, d2, d3)
    return jnp.stack([hx, hy, hz, ax, az, sx, sy, sz + d1, wx + ax, wy - config.w, wz + az])


def _com_xy(hx, hy, hz, ax, az, config):
    """(x, y) rows of the 7-point CoM, cm."""
    pts = kin.mass_points(_points(hx, hy, hz, ax, az, config), config)
    m = point_masses(config)
    total = sum(m)
    return tuple(sum(mi * p[j] for mi, p in zip(m, pts)) / total for j in (0, 1))


@functools.partial(jax.jit, static_argnames="iterations")
def hips_for_com(cx, cy, hz, ax, az, config: Config, iterations: int = 8):
    """The hips whose 7-point CoM (MODEL.md §1) is (cx, cy): Newton on (hx, hy) per sample.

    Args:
      cx, cy: (M,) CoM targets, cm, in the support sole's frame.  hz: () or (M,) hip height.
      ax, az: (M,) swing ankle x and z (its y is -w).  config: the :class:`Config`.
      iterations: Newton steps (the CoM is smooth and nearly linear in the hips).

    Returns:
      (hx, hy) (M,) support hip, cm (the swing hip is at hy - w).
    """
    hz = jnp.broadcast_to(hz, cx.shape)
    f = lambda a, b: _com_xy(a, b, hz, ax, az, config)  # noqa: E731
    one, zero = jnp.ones_like(cx), jnp.zeros_like(cx)

    def newton(_, hxy):
        hx, hy = hxy
        (fx, fy), (fxa, fya) = jax.jvp(f, (hx, hy), (one, zero))
        _, (fxb, fyb) = jax.jvp(f, (hx, hy), (zero, one))
        rx, ry = fx - cx, fy - cy
        det = fxa * fyb - fxb * fya
        return hx - (fyb * rx - fxb * ry) / det, hy - (fxa * ry - fya * rx) / det

    guess = (cx, cy + 0.5 * config.w)
    return jax.lax.fori_loop(0, iterations, newton, guess)


@jax.jit
def _robot(hx, hy, hz, ax, az, config: Config):
    """theta (M, 10) (MODEL.md §3 order) and points (M, 7, 3) of given hips and swing ankle."""
    hz = jnp.broadcast_to(hz, hx.shape)
    d1, d2, d3 = config.d1, config.d2, config.d3
    rs, ps, ks = kin.leg_angles(hx, hy, hz - d1, d2, d3)
    rw, pw, kw = kin.leg_angles(hx - ax, hy, hz - az, d2, d3)
    theta = jnp.stack([rs, ps, ks, ks - ps, -rs, -rw, kw - pw, kw, pw, rw], -1)
    pts = kin.stack_points(kin.mass_points(_points(hx, hy, hz, ax, az, config), config), hx.shape)
    return theta, pts


def _to_step(xy: np.ndarray, step: int, s: float, w: float) -> np.ndarray:
    """(..., 2) world points -> the frame of step ``step``'s support sole (odd steps mirrored)."""
    x = xy[..., 0] - step * 0.5 * s
    y = xy[..., 1] if step % 2 == 0 else -w - xy[..., 1]
    return np.stack([x, y], -1)


@jax.jit
def _step_jax(t, cx, cy, p, config: Config):
    """theta, points, hx, hy of :func:`_step_motion` (one program)."""
    rows = jnp.broadcast_to(p[:, None], (4,) + t.shape)
    _, _, hz, ax, az = kin.gait_positions(kin.phase(t, config), rows, config)
    hx, hy = hips_for_com(cx, cy, hz, ax, az, config)
    return (*_robot(hx, hy, hz, ax, az, config), hx, hy)


def _step_motion(com_local, t_local, p, config):
    """IK of one step: hips for the CoM, swing ankle of eq. 3 (MODEL.md §2). Returns
    (theta (M, 10), points (M, 7, 3), hips (M, 2)), float32 as the model's."""
    f32 = lambda a: jnp.asarray(a, jnp.float32)  # noqa: E731
    theta, pts, hx, hy = jax.device_get(
        _step_jax(f32(t_local), f32(com_local[:, 0]), f32(com_local[:, 1]), f32(p), config)
    )
    return theta, pts, np.stack([hx, hy], -1)


def _zmp_fd(points: np.ndarray, dt: float, config: Config) -> np.ndarray:
    """Eq. 5 with central second differences of (M + 2, 7, 3) points: (M, 2) ZMP, cm."""
    pts = np.asarray(points, np.float64)
    acc = (pts[2:] - 2.0 * pts[1:-1] + pts[:-2]) / (dt * dt)
    return np.asarray(_zmp_of_points(pts[1:-1], acc, config), np.float64)


def preview_control(
    config: Config = Config(),
    *,
    steps: int = 10,
    step: int | None = None,
    h: float | None = None,
    lift: float | None = None,
    horizon: float = 1.6,
    q_e: float = 1.0,
    r: float = 1e-6,
    stand: float = 1.0,
    filter_passes: int = 1,
    z_c: float | None = None,
) -> PreviewResult:
    """Preview control of the project's reference ZMP, taken to the robot (module docstring).

    Args:
      config: the model (robot, reference, Tc, N); the preview samples at ``config.dt``.
      steps: steps of the walk, >= 3.  step: the steady-state step returned (default
        steps // 2).
      h: hip lowering, cm (default the middle of ``config.lo/hi``'s h bounds).
      lift: foot lift H, cm (default ``config.h_ref``); the step length S is ``config.step``.
      horizon, q_e, r: of :func:`preview_gains` (Kajita 2003: 1.6 s, 1, 1e-6).
      stand: seconds of standing (reference held at its first value) before the walk, >= 0.
      filter_passes: passes of Kajita's dynamics filter (1: Kajita's two stages; 0: the
        cart-table CoM alone).
      z_c: the table height, cm (default :func:`com_height` at h).

    Returns:
      A :class:`PreviewResult`.

    Raises:
      ValueError: an option out of range, or a pose that leaves the legs' reach.
    """
    if int(steps) != steps or steps < 3:
        raise ValueError(f"preview_control: steps={steps!r}: allowed an integer >= 3")
    step = steps // 2 if step is None else step
    if int(step) != step or not 1 <= step <= steps - 2:
        raise ValueError(f"preview_control: step={step!r}: allowed an integer in [1, {steps - 2}]")
    if not (np.isfinite(stand) and stand >= 0):
        raise ValueError(f"preview_control: stand={stand!r}: allowed a finite number >= 0")
    if int(filter_passes) != filter_passes or filter_passes < 0:
        raise ValueError(
            f"preview_control: filter_passes={filter_passes!r}: allowed an integer >= 0"
        )
    h = 0.5 * (config.lo[2] + config.hi[2]) if h is None else float(h)
    lift = config.h_ref if lift is None else float(lift)
    if not 0.0 <= h < config.d2 + config.d3 - abs(config.d2 - config.d3):
        raise ValueError(f"preview_control: h={h!r}: allowed [0, d2 + d3 - |d2 - d3|)")
    if not lift >= 0.0:
        raise ValueError(f"preview_control: lift={lift!r}: allowed >= 0")
    s, w, tc, dt, n = config.step, config.w, config.t_cycle, config.dt, config.n_samples
    z_c = com_height(config, h) if z_c is None else float(z_c)
    gains = preview_gains(z_c, config.g, dt, horizon, q_e, r)

    n_stand = int(round(stand / dt))
    n_walk = steps * (n - 1) + 1
    n_after = gains.G_d.shape[0] + 1
    k = np.arange(-n_stand, n_walk + n_after)
    times = k * dt
    ref = np.asarray(
        _reference(jnp.asarray(np.clip(times, 0.0, steps * tc), jnp.float32), config), np.float64
    )
    step_index = np.where(k < 0, -1, np.minimum(k // (n - 1), steps))
    com, jerk, zmp_cart = cart_table_run(ref, gains)

    i0 = n_stand + step * (n - 1)  # sample 0 of the chosen step; one sample more each side
    sel = slice(i0 - 1, i0 + n + 1)
    t_local = (np.arange(-1, n + 1) * dt).astype(np.float64)
    p = (s, lift, h, 0.0)
    c_loc = _to_step(com[sel, 0, :], step, s, w)
    for _ in range(filter_passes):  # Kajita's dynamics filter on the whole walk's error
        theta, pts, _ = _step_motion(c_loc, t_local, p, config)
        err = _to_step(ref[sel][1:-1], step, s, w) - _zmp_fd(pts, dt, config)
        # this periodic step's error p_ref - p_multibody, repeated (mirrored) over the walk,
        # is the second preview stage's reference; its CoM is the correction
        err_w = _periodic_error(err, step_index, k, n, steps)
        dcom = cart_table_run(err_w, gains, np.zeros((3, 2)))[0][:, 0, :]
        c_loc = c_loc + dcom[sel] * _mirror(step)
    theta, pts, hips = _step_motion(c_loc, t_local, p, config)
    _check_reach(pts, c_loc, config, h)
    z_mb = _zmp_fd(pts, dt, config)
    in_step = slice(1, n + 1)
    ref_loc = _to_step(ref[sel][in_step], step, s, w)
    params = np.tile(np.array([s, lift, h, 0.0], np.float32), (n, 1))
    params[:, 3] = hips[in_step, 1]
    traj = Trajectory(
        z_mb.astype(np.float32),
        ref_loc.astype(np.float32),
        params,
        theta[in_step],
        pts[in_step],
        np.asarray(t_local[in_step], np.float32),
    )
    return PreviewResult(
        traj,
        times,
        ref,
        com,
        jerk,
        zmp_cart,
        step_index,
        int(step),
        gains,
        (s, lift, h),
        c_loc[in_step],
        z_mb,
    )


def _check_reach(pts: np.ndarray, com: np.ndarray, config: Config, h: float) -> None:
    """ValueError if a leg is longer than d2 + d3 or the hips missed the CoM (cm)."""
    legs = np.concatenate(
        [
            np.linalg.norm(pts[:, 2] - pts[:, 0], axis=-1),
            np.linalg.norm(pts[:, 5] - pts[:, 3], axis=-1),
        ]
    )
    m = np.asarray(point_masses(config))
    miss = np.abs(np.einsum("i,kij->kj", m, pts[..., :2]) / m.sum() - com).max()
    if not (
        np.all(np.isfinite(pts))
        and legs.max() < (config.d2 + config.d3) * (1 - 1e-6)
        and miss < 1e-3
    ):
        raise ValueError(
            f"preview_control: h={h}: the preview CoM leaves the legs' reach "
            f"(|hip - ankle| up to {legs.max():.4f} cm, d2 + d3 = "
            f"{config.d2 + config.d3}); allowed: a larger h"
        )


def _mirror(step: int) -> np.ndarray:
    """(2,) the sign of a world displacement in step ``step``'s frame."""
    return np.array([1.0, 1.0 if step % 2 == 0 else -1.0])


def _periodic_error(err, step_index, k, n, steps):
    """(T, 2) world-frame displacement series: the step's ZMP error (N, 2, support-sole frame)
    repeated over every step of the walk (mirrored on odd steps), 0 standing and after."""
    out = np.zeros((k.size, 2))
    for j in range(steps):
        idx = np.flatnonzero(step_index == j)
        local = err[np.clip(k[idx] - j * (n - 1), 0, n - 1)]
        out[idx] = local * _mirror(j)
    return out


def preview_trajectory(config: Config = Config(), **options) -> Trajectory:
    """The preview-control gait as one periodic step: :func:`preview_control`'s trajectory.

    Args:
      config: the model configuration.  **options: those of :func:`preview_control`.

    Returns:
      A :class:`~bipedjax.sim.Trajectory` in the support sole's frame (MODEL.md §1): ``zmp``
      the ZMP of eq. 5 of the robot's motion (central differences), ``reference`` the
      reference ZMP, ``params`` (S, H, h, hip y) per sample (the fourth column is the support
      hip's lateral position, the n sin(pi t/Tc) of eq. 3), ``theta``, ``points``, ``times``.
    """
    return preview_control(config, **options).trajectory


def _rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(np.asarray(e, np.float64) ** 2, -1))))


def preview_summary(result: PreviewResult, config: Config = Config()) -> dict:
    """The numbers of a :func:`preview_control` result (JSON-able; cm, s).

    ``cart_rmse_cm``: RMS |p_cart - p_ref| over the steady steps 1..steps-2 of the walk
    (``cart_rmse_walk_cm``: over all its steps, the start from standing included);
    ``multibody_rmse_cm``: RMS |ZMP of eq. 5 - p_ref| over the periodic step;
    ``periodic_jump_com_cm`` / ``periodic_jump_points_cm``: the largest difference between
    the step's first sample and its last, mirrored into the next step's frame; the gains' size.
    """
    steps = int(result.step_index.max())
    walk = (result.step_index >= 0) & (result.step_index < steps)
    steady = (result.step_index >= 1) & (result.step_index <= steps - 2)
    e = result.zmp_cart - result.reference
    traj = result.trajectory
    s, w = config.step, config.w
    c0, c1 = result.com_step[0], _to_step(result.com_step[-1], 1, s, w)
    pts = np.asarray(traj.points, np.float64)
    last = pts[-1][[3, 4, 5, 0, 1, 2, 6]]  # the other leg supports next: relabel, mirror
    last = np.concatenate([_to_step(last[:, :2], 1, s, w), last[:, 2:]], -1)
    g = result.gains
    return {
        "cart_rmse_cm": _rms(e[steady]),
        "cart_rmse_walk_cm": _rms(e[walk]),
        "cart_max_error_cm": float(np.abs(e[steady]).max()),
        "multibody_rmse_cm": _rms(np.asarray(traj.zmp) - np.asarray(traj.reference)),
        "periodic_jump_com_cm": float(np.abs(c1 - c0).max()),
        "periodic_jump_points_cm": float(np.abs(last - pts[0]).max()),
        "z_c_cm": g.z_c,
        "dt_s": g.dt,
        "preview_samples": int(g.G_d.shape[0]),
        "G_i": g.G_i,
        "G_x": g.G_x.tolist(),
        "S_H_h_cm": list(result.params),
        "hip_y_range_cm": [float(np.min(traj.params[:, 3])), float(np.max(traj.params[:, 3]))],
        "steps": steps,
        "step": result.step,
    }
