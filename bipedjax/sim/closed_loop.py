"""The network online on the simulated robot: the NARX fed the measured CoP (docs/SIM.md).

The open loop (:func:`bipedjax.sim.batch.run_episodes`) replays the joint angles the model
computed with its own ZMP (paper eq. 5) as x_real(k-1), y_real(k-1). Here, at every control
sample t_k = k Tc / (N - 1) of every step, the regressor of eq. 6 (MODEL.md §5) gets the CoP
*measured* on the robot instead: the contact-force-weighted point of the two feet's contact
sensors, in the support sole's frame (y mirrored on odd steps, as the playback mirrors),
low-pass filtered as a foot sensor would be (first order, time constant ``tau``) and delayed
by ``delay`` control samples. The network's p(k) (eq. 6) goes through the WPG (eq. 3-4,
:func:`bipedjax.gait`) to the ten angles theta(k) and, through the one target function
:func:`bipedjax.sim.replay.servo_targets` (linear between theta(k-1) and theta(k), odd
steps mirrored), to the servo targets. Episodes run together in segments of one control
sample through :meth:`bipedjax.sim.batch.BatchSim.advance`; the measures are the open
loop's (:func:`bipedjax.sim.batch.measure_segment`, step by step).

Causality: the targets over [t_{k-1}, t_k) move from theta(k-1) to theta(k), and p(k) needs
the filtered CoP of t_{k-delay}; ``delay >= 1`` makes it known at t_{k-1}. Before the
playback start (k - delay < 0 of step 0) the regressor has the model's initial value
x_real(-1) = x_ref(0) (MODEL.md §5), so p(0) and the first pose are the open loop's; at a
step boundary the network's state (the last measured CoPs, each in the frame of the sole it
was measured on) carries over. A network whose feedback weights (the first two rows of V)
are zero computes the same p(k) whatever it measures: its closed loop is its open loop.

``gait_params`` replaces the network's outputs by a schedule given in advance (an oracle's,
benchmarks/feedback_gains.py): the same WPG, IK, servo targets and measures.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from bipedjax.errors import ParamError
from bipedjax.model import Config, gait, rollout, sample_times, zmp_reference
from bipedjax.model.loop import check_weights, param_bounds
from bipedjax.model.narx import fold, layout, narx, unpack
from bipedjax.sim.batch import (
    BatchSim,
    _Layout,
    _new_acc,
    episode_model,
    finish,
    initial_states,
    measure_segment,
    push_controls,
)
from bipedjax.sim.battery import Episode
from bipedjax.sim.mjcf import CM, SIDES, SimConfig, build_model, require_mujoco
from bipedjax.sim.replay import (
    initial_qpos,
    nominal_distance,
    nominal_footholds,
    rate_step,
    servo_targets,
)

__all__ = [
    "COP_DELAY",
    "COP_TAU",
    "MODES",
    "feedback_weights",
    "has_feedback",
    "measured_cop",
    "network_gait",
    "open_loop_trajectory",
    "run_closed_loop",
]

#: Time constant (s) of the first-order low-pass filter of the measured CoP (a foot sensor's).
COP_TAU = 0.01
#: Delay (control samples Tc / (N - 1)) between the measured CoP and the network's input.
COP_DELAY = 1
#: The playback modes: replay the model's angles, or the network online.
MODES = ("open", "closed")


def feedback_weights(weights, config: Config) -> np.ndarray:
    """(2, q) the network's feedback weights: the rows of V for x_real(k-1), y_real(k-1)."""
    w = np.asarray(weights, np.float64).reshape(-1)
    return w[layout(config.hidden).feedback].reshape(2, config.hidden)


def has_feedback(weights, config: Config) -> bool:
    """True if any feedback weight is not zero (then the closed loop differs from the open)."""
    return bool(np.any(feedback_weights(weights, config) != 0))


@jax.jit
def _network_gait(w, zx, zy, rk, tk, config):
    """p (B, 4) and theta (B, 10) of the NARX at one sample for B regressors (zx, zy (B,))."""
    net = fold(
        unpack(jnp.broadcast_to(w, zx.shape + w.shape), config.hidden), *param_bounds(config)
    )
    p = narx(net, (zx, zy, rk[0] + 0.0 * zx, rk[1] + 0.0 * zx)).T
    theta = gait(jnp.broadcast_to(tk, zx.shape), p, config)[0]
    return p, theta


@jax.jit
def _gait_rows(p, tk, config):
    """theta (B, 10) of the gait p (B, 4) at the time tk."""
    return gait(jnp.broadcast_to(tk, p.shape[:1]), p, config)[0]


def network_gait(weights, zx, zy, k: int, config: Config = Config()):
    """The network's p(k) and joint angles theta(k) for B measured CoPs of sample k.

    Args:
      weights: (D,) the network.  zx, zy: (B,) the regressor's x_real(k-1), y_real(k-1), cm.
      k: the sample, 0 <= k < N.  config: the model.

    Returns:
      (p (B, 4) cm, theta (B, 10) rad) as float64 NumPy arrays.
    """
    return _NetworkGait(weights, config)(zx, zy, k)


class _NetworkGait:
    """:func:`network_gait` with the weights, the reference and the times prepared once."""

    def __init__(self, weights, config: Config):
        self.w = jnp.asarray(check_weights(weights, config.dim))
        self.ref = np.asarray(zmp_reference(config), np.float32)
        self.tk = np.asarray(sample_times(config), np.float32)
        self.config = config

    def __call__(self, zx, zy, k: int):
        p, theta = _network_gait(
            self.w,
            np.asarray(zx, np.float32),
            np.asarray(zy, np.float32),
            self.ref[k],
            self.tk[k],
            self.config,
        )
        return np.asarray(p, np.float64), np.asarray(theta, np.float64)


def open_loop_trajectory(weights, config: Config = Config(), batch: int = 1):
    """The network's open loop through :func:`network_gait`: the model's rollout with theta
    recomputed sample by sample as the closed loop computes it (B = ``batch`` rows, row 0).

    The model's own angles (``bipedjax.rollout(weights).theta``) are the same function of the
    same p(k) (bit for bit), evaluated by another XLA program: they agree to float32 rounding.
    With zero feedback weights this is the trajectory whose playback the closed loop repeats
    exactly (tests/test_closed_loop.py)."""
    r = rollout(weights, config)
    z = np.asarray(r.zmp)
    ref = np.asarray(zmp_reference(config))
    prev = np.concatenate([ref[:1], z[:-1]])  # x_real(k-1): x_ref(0) at k = 0
    net = _NetworkGait(weights, config)
    theta = np.stack(
        [
            net(np.full(batch, prev[k, 0]), np.full(batch, prev[k, 1]), k)[1][0]
            for k in range(config.n_samples)
        ]
    )
    return r._replace(theta=theta)


def measured_cop(sens: np.ndarray, lay: _Layout, step: int) -> tuple[np.ndarray, np.ndarray]:
    """The CoP of both feet's contact forces in the support sole's frame of ``step``, cm.

    Args:
      sens: (..., nsensordata) sensors (``build_mjcf(..., sensors=True)``).
      lay: the layout.  step: the walking step (odd: right support, y mirrored).

    Returns:
      ``(cop (..., 2) cm, in the sole frame x forward, y to the swing side mirrored to the
      model's, touching (...,) bool)``; the cop is NaN where no foot touches.
    """
    s = lay.s
    f = {
        side: np.abs(sens[..., s[f"{side}_force"]][..., 2])
        * (sens[..., s[f"{side}_found"]][..., 0] > 0)
        for side in SIDES
    }
    total = f["left"] + f["right"]
    cop = sum(f[side][..., None] * sens[..., s[f"{side}_cop"]] for side in SIDES)
    cop = cop / np.where(total > 0, total, 1.0)[..., None]
    sup = SIDES[step % 2]
    pos, q = sens[..., s[f"{sup}_sole_pos"]], sens[..., s[f"{sup}_sole_quat"]]
    w, x, y, z = (q[..., i] for i in range(4))
    ax = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)], -1)
    ay = np.stack([2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)], -1)
    d = cop - pos
    lx, ly = np.sum(d * ax, -1) / CM, np.sum(d * ay, -1) / CM
    ly = -ly if step % 2 else ly
    out = np.stack([lx, ly], -1)
    ok = total > 0
    return np.where(ok[..., None], out, np.nan), ok


def _check(tau: float, delay: int) -> None:
    if not (
        isinstance(tau, (int, float))
        and not isinstance(tau, bool)
        and math.isfinite(tau)
        and tau >= 0
    ):
        raise ParamError("tau", tau, "allowed a finite number >= 0 (s)")
    if isinstance(delay, bool) or not isinstance(delay, (int, np.integer)) or not 1 <= delay <= 50:
        raise ValueError(f"delay={delay!r}: allowed an integer in [1, 50] (control samples)")


def run_closed_loop(
    weights,
    config: Config,
    episodes: Sequence[Episode],
    sim_config: SimConfig = SimConfig(),
    *,
    tau: float = COP_TAU,
    delay: int = COP_DELAY,
    nthread: int | None = None,
    progress: Callable[[int, int], Any] | None = None,
    record: bool = False,
    stats: dict | None = None,
    gait_params: np.ndarray | None = None,
    law: Callable[[np.ndarray, int, int, np.ndarray], np.ndarray] | None = None,
) -> list[dict[str, Any]]:
    """Walk every episode with the network online (module docstring) and measure.

    Args:
      weights: (D,) the network.  config, sim_config: the robot and step; the physics.
      episodes: the walks (their servo delay shifts the targets; pushes as in the open loop).
      tau: the CoP filter's time constant, s (0: none).  delay: control samples, >= 1.
      nthread, progress, stats: as :func:`bipedjax.sim.batch.run_episodes` (progress counts
        steps).
      record: also return ``"sensordata"``, ``"state"``, ``"control"`` (servo targets),
        ``"time"`` of each episode as the open loop records them, ``"cop"`` (steps (N - 1) + 1, 2)
        the filtered measured CoP at the control samples (cm, support sole frames), and
        ``"params"`` (steps, N, 4) the network's outputs.
      gait_params: None, or (B, steps, N, 4) cm: the gait parameters (S, H, h, n) of every
        sample of every step of each episode, played through the WPG in place of the network's
        outputs from the first step's second sample on (a schedule fixed in advance, as an
        oracle that knows the episode would play it: the measured CoP is not read). The
        network still gives the first pose and the nominal distance.
      law: None, or a feedback law with a state of its own in place of the network's outputs
        from the first step's second sample on: ``law(rows, s, k, cop) -> (R, 4)`` cm, the gait
        parameters (S, H, h, n) of sample k of step s for the episodes ``rows`` (R,) still
        walking, given ``cop`` (R, 2) cm, the filtered CoP measured ``delay`` samples before
        (support sole frame: what the network's x_real(k-1), y_real(k-1) get). It is called
        once per sample, in time order. Not with ``gait_params``.

    Returns:
      One dict of measures per episode (:func:`bipedjax.sim.batch.finish`), in order.

    Raises:
      ValueError: a bad tau or delay, or the model's trajectory leaves the legs' reach.
    """
    _check(tau, delay)
    mujoco = require_mujoco()
    episodes = list(episodes)
    if not episodes:
        return []
    if gait_params is not None and law is not None:
        raise ValueError("gait_params and law: give one of them, not both")
    if gait_params is not None:
        gait_params = np.asarray(gait_params, np.float32)
        want = (len(episodes), max(e.steps for e in episodes), config.n_samples, 4)
        if gait_params.shape != want or not np.all(np.isfinite(gait_params)):
            raise ParamError(
                "gait_params",
                gait_params.shape,
                f"allowed a finite array of shape {want} (episodes, steps, samples, "
                "(S, H, h, n)), cm",
                shown=f"shape {gait_params.shape}",
            )
    w = np.asarray(check_weights(weights, config.dim))
    traj = rollout(w, config)
    theta0, points = np.asarray(traj.theta, np.float64), np.asarray(traj.points, np.float64)
    if not (np.all(np.isfinite(theta0)) and np.all(np.isfinite(points))):
        raise ValueError(
            "gait: its trajectory has non-finite angles or points (the legs cannot "
            "reach them in this config)"
        )
    n, tc = config.n_samples, float(config.t_cycle)
    tk = np.asarray(sample_times(config), np.float64)
    ref = np.asarray(zmp_reference(config), np.float64)
    b = len(episodes)
    base = build_model(config, sim_config, sensors=True)
    lay = _Layout(base, sim_config)
    dt = float(base.opt.timestep)
    spec = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
    cspec = int(mujoco.mjtState.mjSTATE_CTRL) | int(mujoco.mjtState.mjSTATE_XFRC_APPLIED)
    models = [episode_model(base, e, sim_config) for e in episodes]
    steps = np.array([e.steps for e in episodes])
    n_steps = int(steps.max())
    # p(0) of step 0 from x_real(-1) = x_ref(0): the first pose (the open loop's p(0))
    net = _NetworkGait(w, config)
    p_first, th_first = net(np.full(b, ref[0, 0]), np.full(b, ref[0, 1]), 0)
    states = initial_states(models, initial_qpos(base, th_first[:1], points, config), spec)
    n_settle = int(round(sim_config.settle_time / dt))
    n_hold = int(round(sim_config.hold_time / dt))
    bounds = [int(round(k * tc / dt)) for k in range(n_steps + 1)]
    # physics samples of each control interval j of a step: np.interp's own choice of j
    n_step = bounds[1] - bounds[0]
    tloc = np.clip(np.arange(n_step) * dt, 0.0, tc)
    jint = np.clip(np.searchsorted(tk, tloc, side="right") - 1, 0, n - 2)
    cuts = np.flatnonzero(np.diff(jint)) + 1
    runs = list(
        zip(
            np.concatenate([[0], cuts]),
            np.concatenate([cuts, [n_step]]),
            jint[np.concatenate([[0], cuts])],
        )
    )
    # the theta of every step of every episode (filled as the walk goes), the CoP history
    theta = np.zeros((b, n_steps, n, 10))
    params = np.zeros((b, n_steps, n, 4))
    hist = np.full((b, n_steps * (n - 1) + 1, 2), np.nan)  # filtered CoP at control samples
    filt = np.full((b, 2), np.nan)
    alpha = 1.0 - math.exp(-dt / tau) if tau > 0 else 1.0
    delays = np.array([e.delay_samples for e in episodes]) * config.dt

    def regressor(rows: np.ndarray, s: int, k: int) -> tuple[np.ndarray, np.ndarray]:
        m = s * (n - 1) + k - delay  # the control sample measured
        if m < 0:
            return np.full(len(rows), ref[0, 0]), np.full(len(rows), ref[0, 1])
        z = hist[rows, m]
        return z[:, 0], z[:, 1]

    def net_sample(rows: np.ndarray, s: int, k: int) -> None:
        if gait_params is not None or law is not None:
            if law is None:
                p = gait_params[:, s, k]
            else:
                zx, zy = regressor(rows, s, k)
                p = np.broadcast_to(np.asarray(p_first, np.float32)[:1], (b, 4)).copy()
                got = np.asarray(law(rows, s, k, np.stack([zx, zy], axis=1)), np.float32)
                if got.shape != (len(rows), 4) or not np.all(np.isfinite(got)):
                    raise ParamError(
                        "law",
                        got.shape,
                        f"allowed a finite array of shape ({len(rows)}, 4) (the walking "
                        "episodes, (S, H, h, n)), cm",
                        shown=f"step {s}, sample {k}: shape {got.shape}",
                    )
                p[rows] = got
            th = np.asarray(_gait_rows(p, np.float32(tk[k]), config), np.float64)[rows]
            if not np.all(np.isfinite(th)):
                raise ValueError(
                    f"{'gait_params' if law is None else 'law'}: step {s}, sample {k} has a "
                    "gait the legs cannot reach (non-finite joint angles)"
                )
        else:
            zx, zy = regressor(rows, s, k)
            full_x, full_y = np.full(b, ref[0, 0]), np.full(b, ref[0, 1])  # one jit: B rows
            full_x[rows], full_y[rows] = zx, zy
            p, th = net(full_x, full_y, k)
            th = th[rows]
        if k > 0 and sim_config.servo_speed > 0:  # the playback's rate limiter, sample by sample
            th = rate_step(theta[rows, s, k - 1], th, sim_config.servo_speed * (tk[k] - tk[k - 1]))
        params[rows, s, k], theta[rows, s, k] = p[rows], th

    def targets(i: int, i0: int, i1: int) -> np.ndarray:
        t = np.arange(i0, i1) * dt - delays[i]
        kk = np.minimum(np.floor(np.maximum(t, 0.0) / tc + 1e-9).astype(int), steps[i])
        out = np.empty((i1 - i0, lay.nu))
        for s in np.unique(kk):
            sel = kk == s
            out[sel] = servo_targets(t[sel], theta[i, min(s, steps[i] - 1)], tk, tc, int(steps[i]))[
                0
            ]
        return out

    rec = (
        [{"sensordata": [], "state": [], "time": [], "control": []} for _ in episodes]
        if record
        else None
    )
    acc = _new_acc(b)
    acc["steps_total"] = steps
    nominal = {}
    for k in set(steps.tolist()):
        feet = nominal_footholds(np.asarray(traj.params), config, k, (0.0, 0.0, 0.0))
        nominal[k] = nominal_distance(points, feet)
    alive = np.ones(b, bool)
    t_start, t_roll, n_phys = time.perf_counter(), 0.0, 0

    def run(bs, members, i0, i1, s):
        nonlocal t_roll, n_phys
        ctrl = np.stack(
            [push_controls(config, episodes[i], lay, models[i], i0, i1, dt) for i in members]
        )
        for j, i in enumerate(members):
            ctrl[j, :, : lay.nu] = targets(i, i0, i1)
        t1 = time.perf_counter()
        st, sens = bs.advance(members, ctrl, cspec)
        t_roll += time.perf_counter() - t1
        n_phys += len(members) * (i1 - i0)
        if record:
            for j, i in enumerate(members):
                rec[i]["sensordata"].append(sens[j])
                rec[i]["state"].append(st[j])
                rec[i]["time"].append(np.arange(i0, i1) * dt)
                rec[i]["control"].append(ctrl[j, :, : lay.nu])
        return st, sens

    with BatchSim(models, np.stack(states), nthread) as bs:
        all_rows = np.arange(b)
        theta[:, 0, 0], params[:, 0, 0] = th_first, p_first
        _, sens = run(bs, list(all_rows), -n_settle, 0, 0)
        cop, ok = measured_cop(sens[:, -1], lay, 0)  # the filter starts at the settled stance
        filt[ok] = cop[ok]
        hist[:, 0] = filt
        for s in range(n_steps + 1):
            hold = np.flatnonzero(alive & (steps == s))
            if len(hold):
                members = [int(i) for i in hold]
                _, sens = run(bs, members, bounds[s], bounds[s] + n_hold, s)
                measure_segment(
                    acc,
                    hold,
                    sens,
                    np.arange(bounds[s], bounds[s] + n_hold) * dt,
                    s,
                    lay,
                    sim_config,
                )
            rows = np.flatnonzero(alive & (steps > s))
            if not len(rows):
                break
            members = [int(i) for i in rows]
            if s > 0:
                net_sample(rows, s, 0)
            seg = []
            for a0, a1, j in runs:
                net_sample(rows, s, int(j) + 1)
                i0, i1 = bounds[s] + int(a0), bounds[s] + int(a1)
                _, sens = run(bs, members, i0, i1, s)
                seg.append(sens)
                cop, ok = measured_cop(sens, lay, s)
                for r in range(cop.shape[1]):  # the first-order filter, physics step by step
                    first = np.isnan(filt[rows, 0]) & ok[:, r]
                    filt[rows[first]] = cop[first, r]
                    upd = ok[:, r] & ~first
                    filt[rows[upd]] += alpha * (cop[upd, r] - filt[rows[upd]])
                # the filtered CoP at the interval's end t_{j+1} (the state the segment ends in
                # is measured by the next segment's first sensor row: use the last one here)
                hist[rows, s * (n - 1) + int(j) + 1] = filt[rows]
            sens = np.concatenate(seg, axis=1)
            measure_segment(
                acc, rows, sens, np.arange(bounds[s], bounds[s + 1]) * dt, s, lay, sim_config
            )
            alive &= ~acc["fell"]
            if progress is not None:
                progress(s + 1, n_steps)
    out = [finish(acc, i, nominal[e.steps]) for i, e in enumerate(episodes)]
    if stats is not None:
        for k, v in (
            ("physics_steps", n_phys),
            ("rollout_s", t_roll),
            ("host_s", time.perf_counter() - t_start - t_roll),
        ):
            stats[k] = stats.get(k, 0) + v
    if record:
        for i, (o, r) in enumerate(zip(out, rec)):
            o.update({k: np.concatenate(v) for k, v in r.items()})
            o["cop"] = hist[i, : steps[i] * (n - 1) + 1]
            o["params"] = params[i, : steps[i]]
    return out
