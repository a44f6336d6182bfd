"""Play one step of the walking pattern back in MuJoCo, step after step, and measure it.

Position servos play the joint angles of a :class:`bipedjax.Rollout` (or of
:func:`open_loop_rollout`) on the robot of :mod:`bipedjax.sim.mjcf`, odd steps mirrored; the
CoP of the foot contacts is compared with the model's ZMP (paper eq. 5, MODEL.md §4) and the
reference ZMP (eq. 1-2, MODEL.md §6), and falls are detected (docs/SIM.md). Results in cm, N.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from bipedjax.errors import ParamError
from bipedjax.model import Config, gait, rollout, sample_times, zmp_of_points, zmp_reference
from bipedjax.sim.mjcf import (
    CM,
    SIDES,
    SITE_NAMES,
    SimConfig,
    build_mjcf,
    pose_qpos,
    require_mujoco,
    theta_to_qpos,
)

__all__ = [
    "SimResult",
    "Trajectory",
    "executed_zmp",
    "fall_test",
    "initial_qpos",
    "nominal_distance",
    "nominal_footholds",
    "open_loop_rollout",
    "playback",
    "rate_limit",
    "rate_step",
    "servo_targets",
    "simulate",
]


class Trajectory(NamedTuple):
    """One step as :func:`playback` needs it (a :class:`bipedjax.Rollout` is one)."""

    zmp: Any  # (N, 2) model ZMP, cm
    reference: Any  # (N, 2) reference ZMP, cm
    params: Any  # (N, 4) gait parameters (S, H, h, n), cm
    theta: Any  # (N, 10) joint angles, rad
    points: Any  # (N, 7, 3) mass points, cm
    times: Any  # (N,) s; all in the frame of the support sole (MODEL.md §1)


def open_loop_rollout(p, config: Config = Config()) -> Trajectory:
    """One step of the gait of eq. 3-4 with constant p, its ZMP of eq. 5 exact (forward-mode AD).

    Args:
      p: (4,) gait parameters (S, H, h, n), cm; may lie outside Config.lo/hi.
      config: the model configuration.

    Returns:
      A :class:`Trajectory` of N samples (``params`` (N, 4) all p).

    Raises:
      ValueError: p is not 4 numbers, or the legs leave their reach.
    """
    pp = np.asarray(p, np.float32)
    if pp.shape != (4,):
        raise ValueError(f"open_loop_rollout: p must be (S, H, h, n), got shape {pp.shape}")
    theta, pts, z, t = jax.device_get(_open_loop(jnp.asarray(pp), config))
    if not np.all(np.isfinite(theta)):
        raise ValueError(f"open_loop_rollout: p={tuple(pp.tolist())} leaves the legs' reach")
    ref = np.asarray(zmp_reference(config))
    return Trajectory(z, ref, np.broadcast_to(pp, (config.n_samples, 4)), theta, pts, t)


@jax.jit
def _open_loop(p: jax.Array, config: Config):
    """theta (N, 10), points (N, 7, 3), ZMP (N, 2) and times (N,) of the constant gait p (4,)."""
    t = sample_times(config)
    rows = jnp.broadcast_to(p, t.shape + (4,))
    pts_of = lambda tt: gait(tt, rows, config)[1]  # noqa: E731
    one = jnp.ones_like(t)
    first = lambda tt: jax.jvp(pts_of, (tt,), (one,))  # noqa: E731
    (pts, _), (_, acc) = jax.jvp(first, (t,), (one,))
    theta = gait(t, rows, config)[0]
    return theta, pts, zmp_of_points(pts, acc, config), t


@dataclasses.dataclass
class SimResult:
    """Outcome of :func:`playback` / :func:`simulate` in cm and N (docs/SIM.md, "Measurements").

    Time series have T samples, one per physics step of the playback.
    """

    fell: bool
    fall_time: float | None  # s since the playback started
    fall_reason: str | None  # "height" / "tilt"
    distance: float  # trunk x at the end of the playback (or at the fall) minus at its start
    distance_nominal: float  # the same for the model's trunk point on the nominal footholds
    cop_rmse_zmp: np.ndarray  # (steps,) RMS |CoP - model ZMP|
    cop_rmse_ref: np.ndarray  # (steps,) vs the reference ZMP
    cop_rmse_zmp_single: np.ndarray  # (steps,) vs the model ZMP, only the support foot touching
    cop_rmse_exec: np.ndarray  # (steps,) vs the ZMP of the commanded motion (executed_zmp)
    steps: int  # asked for
    steps_completed: int  # finished before a fall
    time: np.ndarray  # (T,) s
    step: np.ndarray  # (T,) index of the step (``steps`` during the final hold)
    cop: np.ndarray  # (T, 2), NaN when no foot touches
    zmp: np.ndarray  # (T, 2) model ZMP in the world
    ref: np.ndarray  # (T, 2) reference ZMP in the world
    zmp_exec: np.ndarray  # (T, 2) executed_zmp in the world
    normal_force: np.ndarray  # (T,) total foot normal force
    contact: np.ndarray  # (T, 2) bool, left/right foot touching
    com: np.ndarray  # (T, 3)
    trunk: np.ndarray  # (T, 3) the trunk mass point
    tilt: np.ndarray  # (T,) deg
    sites: np.ndarray  # (T, len(SITE_NAMES), 3)
    qpos: np.ndarray  # (T, 17) MuJoCo's (SI)
    target: np.ndarray  # (T, 10) servo targets, rad (rate-limited: SimConfig.servo_speed)
    torque: np.ndarray  # (T, 10) actuator torques (MuJoCo's actuator_force), N m
    anchors: np.ndarray  # (steps, 3) (x, y cm, yaw rad) of the support sole at each step start
    nominal_anchors: np.ndarray  # (steps, 3) where the model puts it (S/2 ahead, w aside)
    target_jump: np.ndarray  # (steps,) rad, largest servo-target jump entering each step
    t_cycle: float
    xml: str  # the MJCF used
    config: dict
    sim_config: dict

    def summary(self) -> dict[str, Any]:
        """The JSON-able numbers (NaN -> None)."""

        def num(x):
            return None if x is None or not math.isfinite(x) else float(x)

        valid = ~np.isnan(self.cop[:, 0])
        before = self.time < (self.fall_time if self.fell else np.inf)
        alone = np.all(self.contact == (self.step[:, None] % 2 == np.arange(2)), axis=1)
        single = alone & (self.step < self.steps)  # only the support foot touches
        track = np.abs(self.qpos[:, 7:] - self.target)[before]
        rmse = {
            "cop_rmse_zmp": self.cop_rmse_zmp,
            "cop_rmse_ref": self.cop_rmse_ref,
            "cop_rmse_zmp_single_support": self.cop_rmse_zmp_single,
            "cop_rmse_zmp_executed": self.cop_rmse_exec,
        }
        return {
            "fell": bool(self.fell),
            "fall_time": num(self.fall_time),
            "fall_reason": self.fall_reason,
            **{k: num(getattr(self, k)) for k in ("distance", "distance_nominal")},
            "steps": int(self.steps),
            "steps_completed": int(self.steps_completed),
            **{k: [num(v) for v in a] for k, a in rmse.items()},
            **{
                f"{k}_mean": num(np.nanmean(a)) if np.isfinite(a).any() else None
                for k, a in rmse.items()
            },
            "contact_fraction": num(valid[before].mean()) if before.any() else None,
            "single_support_fraction": num(single[before].mean()) if before.any() else None,
            "max_tracking_error_rad": num(track.max()) if track.size else None,
            "max_target_jump_rad": num(np.max(self.target_jump)),
            "max_torque_nm": num(np.abs(self.torque[before]).max()) if before.any() else None,
            "torque_limit_nm": num(self.sim_config.get("torque_limit")),
            "max_target_speed_rad_s": (
                num(np.abs(np.diff(self.target, axis=0)).max() / (self.time[1] - self.time[0]))
                if len(self.time) > 1
                else None
            ),
            "servo_speed_rad_s": num(self.sim_config.get("servo_speed")),
            "max_tilt_deg": num(np.max(self.tilt[before])) if before.any() else None,
            **{
                k: [[num(v) for v in a] for a in getattr(self, k)]
                for k in ("anchors", "nominal_anchors")
            },
            "units": {"length": "cm", "time": "s", "force": "N", "angle": "rad (tilt: deg)"},
        }


def _interp_rows(t: np.ndarray, tk: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation of values (N, K) sampled at tk (N,) at times t (T,)."""
    return np.stack([np.interp(t, tk, values[:, j]) for j in range(values.shape[1])], axis=-1)


def executed_zmp(points, times, config: Config = Config()) -> np.ndarray:
    """The ZMP of eq. 5 of the commanded motion: central-difference accelerations (docs/SIM.md).

    Args:
      points, times: (N, 7, 3) mass points (MODEL.md §1 order), cm, and (N,) their times, s.
      config: the model configuration (masses, g).

    Returns:
      (N, 2) ZMP (x, y), cm, in the frame of the support sole.
    """
    pts = np.asarray(points, np.float64)
    t = np.asarray(times, np.float64)
    acc = np.gradient(np.gradient(pts, t, axis=0), t, axis=0)
    return np.asarray(zmp_of_points(pts, acc, config), np.float64)


def _to_world(local: np.ndarray, anchor: np.ndarray, k: int) -> np.ndarray:
    """(T, 2) model-frame points of step k -> world, its support sole at anchor (x, y, yaw)."""
    cz, sz = math.cos(anchor[2]), math.sin(anchor[2])
    x, y = local[:, 0], (1.0 if k % 2 == 0 else -1.0) * local[:, 1]  # odd steps mirrored
    return np.stack([anchor[0] + cz * x - sz * y, anchor[1] + sz * x + cz * y], axis=-1)


def rate_step(prev: np.ndarray, x: np.ndarray, max_step) -> np.ndarray:
    """One sample of the servo's rate limiter: x, or prev moved by at most max_step toward it
    (x itself, bit for bit, where it is within reach)."""
    d = x - prev
    return np.where(np.abs(d) <= max_step, x, prev + np.clip(d, -max_step, max_step))


def rate_limit(theta, tk, speed: float) -> np.ndarray:
    """One step's angles (N, 10) rad at tk (N,) s, each moving at most ``speed`` rad/s from
    sample to sample (causal, from theta[0]; 0: unchanged): what a servo of that no-load
    speed can follow. The linear interpolation of :func:`servo_targets` keeps the limit."""
    th = np.array(theta, np.float64)
    if speed <= 0:
        return th
    dtk = np.diff(np.asarray(tk, np.float64))
    for k in range(1, th.shape[0]):
        th[k] = rate_step(th[k - 1], th[k], speed * dtk[k - 1])
    return th


def servo_targets(t, theta, tk, tc: float, steps: int):
    """The servo targets of the playback at times t: one step's angles, odd steps mirrored.

    The one implementation of the targets, for :func:`playback` and :mod:`bipedjax.sim.batch`
    (docs/SIM.md, "Playback and mirroring"): step k = floor(t / Tc) plays ``theta``
    interpolated linearly at t - k Tc, mirrored for odd k; from ``steps`` Tc on (the final
    hold) the last pose of the last step; before 0 the first pose.

    Args:
      t: (T,) times since the playback start, s.
      theta: (N, 10) one step's paper angles, rad, sampled at tk (N,) s.
      tc: the step duration Tc, s.  steps: number of steps played, >= 1.

    Returns:
      ``(target (T, 10) rad in JOINT_NAMES order, k_step (T,) int in [0, steps],
      t_local (T,) s in [0, Tc])``.
    """
    t = np.maximum(np.asarray(t, np.float64), 0.0)
    k_step = np.minimum(np.floor(t / tc + 1e-9).astype(int), steps)
    t_local = np.clip(t - k_step * tc, 0.0, tc)
    theta_t = _interp_rows(t_local, tk, theta)
    theta_t[k_step == steps] = theta[-1]  # the final hold: the last pose, last step's side
    right = (np.minimum(k_step, steps - 1) % 2 == 1)[:, None]
    return np.where(right, theta_to_qpos(theta_t, "right"), theta_to_qpos(theta_t)), k_step, t_local


def initial_qpos(model, theta, points, config: Config) -> np.ndarray:
    """(17,) qpos of the first pose theta[0] (left support, trunk upright, left sole at the
    origin), lowered until the lowest sole corner touches the floor (docs/SIM.md)."""
    mujoco = require_mujoco()
    data = mujoco.MjData(model)
    data.qpos[:] = pose_qpos(theta[0], points[0], config, "left")
    mujoco.mj_kinematics(model, data)
    corners = [model.site(n).id for n in SITE_NAMES[-8:]]  # the last 8 sites: the sole corners
    data.qpos[2] -= min(data.site_xpos[corners, 2])
    return data.qpos.copy()


def nominal_footholds(params, config: Config, steps: int, anchor0) -> np.ndarray:
    """(steps, 3) where the model puts the support sole of each step (x, y cm, yaw rad): the
    swing sole of step k lands at (S/2, -w) of its frame (S of the last sample), y mirrored."""
    nominal = np.tile(np.asarray(anchor0, np.float64), (steps, 1))
    land = np.array([[0.5 * float(params[-1, 0]), -config.w]])  # swing sole at t = Tc
    for k in range(1, steps):
        nominal[k, :2] = _to_world(land, nominal[k - 1], k - 1)[0]
    return nominal


def nominal_distance(points, nominal) -> float:
    """cm the model's trunk point advances in x over the steps on the footholds ``nominal``."""
    steps = len(nominal)
    end = _to_world(np.asarray(points)[-1:, 6, :2], nominal[steps - 1], steps - 1)[0]
    start = _to_world(np.asarray(points)[:1, 6, :2], nominal[0], 0)[0]
    return float(end[0] - start[0])


def fall_test(trunk_z, trunk_z0, r22, sim_config: SimConfig):
    """Fall reason of samples: "height" (the trunk point below ``fall_height_frac`` x its
    start height trunk_z0), else "tilt" (its z axis more than ``fall_tilt_deg`` from vertical:
    r22 = that axis' z component, below the cosine), else None. Scalars, or arrays (then an
    array of codes: 0 none, 1 height, 2 tilt)."""
    cos_max = math.cos(math.radians(sim_config.fall_tilt_deg))
    if np.ndim(trunk_z) == 0 and np.ndim(trunk_z0) == 0 and np.ndim(r22) == 0:  # per step
        low = float(trunk_z) < sim_config.fall_height_frac * float(trunk_z0)
        return "height" if low else "tilt" if float(r22) < cos_max else None
    low = np.asarray(trunk_z) < sim_config.fall_height_frac * np.asarray(trunk_z0)
    return np.where(low, 1, np.where(np.asarray(r22) < cos_max, 2, 0))


def playback(
    traj, config: Config = Config(), steps: int = 6, sim_config: SimConfig = SimConfig()
) -> SimResult:
    """Play one step's joint trajectories back for ``steps`` steps in MuJoCo (docs/SIM.md).

    Args:
      traj: a :class:`bipedjax.Rollout` or :class:`Trajectory` of one step.
      config, sim_config: the model configuration (geometry, masses, Tc); the physics.
      steps: number of steps to walk, >= 1; odd steps mirrored (the right leg supports).

    Returns:
      A :class:`SimResult`.

    Raises:
      ValueError: ``steps`` < 1, or a non-finite trajectory.
      ImportError: MuJoCo is not installed.
    """
    if int(steps) != steps or steps < 1:
        raise ParamError("steps", steps, "allowed an integer >= 1")
    steps = int(steps)
    mujoco = require_mujoco()
    s = sim_config
    theta, points, tk, z_model, z_ref, params = (
        np.asarray(a, np.float64)
        for a in (traj.theta, traj.points, traj.times, traj.zmp, traj.reference, traj.params)
    )
    if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(points))):
        raise ValueError("playback: the trajectory has non-finite angles or points")
    tc = float(config.t_cycle)

    xml = build_mjcf(config, s)
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    dt = model.opt.timestep
    site_ids = np.array([model.site(n).id for n in SITE_NAMES])
    trunk_body = model.body("trunk").id
    foot_geom = {model.geom("left_foot").id: 0, model.geom("right_foot").id: 1}

    # Servo targets on the physics time grid.
    n_play = int(round(steps * tc / dt))
    n_hold = int(round(s.hold_time / dt))
    t_play = np.arange(n_play + n_hold) * dt
    limited = rate_limit(theta, tk, s.servo_speed)  # what the servos can follow
    target, k_step, t_local = servo_targets(t_play, limited, tk, tc, steps)
    jumps = [0.0] + [
        float(
            np.max(
                np.abs(
                    theta_to_qpos(theta[0], SIDES[k % 2])
                    - theta_to_qpos(theta[-1], SIDES[(k - 1) % 2])
                )
            )
        )
        for k in range(1, steps)
    ]

    # First pose, feet flat on the floor (the last 8 sites are the sole corners), at rest; settle.
    data.qpos[:] = initial_qpos(model, theta, points, config)
    data.ctrl[:] = target[0]
    for _ in range(int(round(s.settle_time / dt))):
        mujoco.mj_step(model, data)

    rows, f6 = [], np.zeros(6)
    anchors = np.full((steps, 3), np.nan)
    fall_time, fall_reason, nt, i_end = None, None, t_play.size, n_play - 1
    for i in range(t_play.size):
        if i < n_play and (i == 0 or k_step[i] != k_step[i - 1]):
            side = SIDES[k_step[i] % 2]
            mujoco.mj_kinematics(model, data)
            p = data.site_xpos[model.site(f"{side}_sole").id]
            xmat = data.xmat[model.body(f"{side}_foot").id]
            anchors[k_step[i]] = (p[0] / CM, p[1] / CM, math.atan2(xmat[3], xmat[0]))
        data.ctrl[:] = target[i]
        mujoco.mj_step(model, data)  # forces, contacts, sites below are those of time t_play[i]
        fz, moment, contact = 0.0, np.zeros(2), np.zeros(2, bool)
        for j in range(data.ncon):
            con = data.contact[j]
            foot = foot_geom.get(con.geom1, foot_geom.get(con.geom2))
            if foot is None:
                continue
            mujoco.mj_contactForce(model, data, j, f6)
            if f6[0] > 0:
                fz += f6[0]
                moment += f6[0] * con.pos[:2]
                contact[foot] = True
        sites = data.site_xpos[site_ids] / CM  # SITE_NAMES[0]: the trunk mass point
        r22 = data.xmat[trunk_body][8]
        rows.append(
            dict(
                cop=moment / fz / CM if fz > 1e-6 else np.full(2, np.nan),
                normal_force=fz,
                contact=contact,
                com=data.subtree_com[trunk_body] / CM,
                trunk=sites[0],
                sites=sites,
                tilt=math.degrees(math.acos(max(-1.0, min(1.0, r22)))),
                qpos=data.qpos.copy(),  # the state after this step; close enough for pictures
                torque=data.actuator_force.copy(),
            )
        )
        if fall_reason is None:
            fall_reason = fall_test(sites[0, 2], rows[0]["trunk"][2], r22, s)
            if fall_reason:
                fall_time, i_end = float(t_play[i]), i
                nt = min(nt, i + 1 + int(round(s.after_fall / dt)))
        if i + 1 >= nt:
            break
    fell = fall_reason is not None
    rec = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    t_rec, k_rec, target, t_local = t_play[:nt], k_step[:nt], target[:nt], t_local[:nt]

    def world(z):  # model-frame ZMP (N, 2) -> (T, 2) world, on each step's measured sole
        out = np.full((nt, 2), np.nan)
        for k in np.flatnonzero(~np.isnan(anchors[:, 0])):
            sel = k_rec == k
            out[sel] = _to_world(_interp_rows(t_local[sel], tk, z), anchors[k], k)
        return out

    zmp_w, ref_w, exe_w = (world(z) for z in (z_model, z_ref, executed_zmp(points, tk, config)))
    nominal = nominal_footholds(params, config, steps, anchors[0])

    if fell:  # steps begun after the fall have no meaningful support sole
        anchors[np.arange(steps) * tc > fall_time] = np.nan
    ok = (t_rec < (fall_time if fell else np.inf)) & ~np.isnan(rec["cop"][:, 0])
    ok &= ~np.isnan(zmp_w[:, 0])
    single = np.all(rec["contact"] == (k_rec[:, None] % 2 == np.arange(2)), axis=1)

    def rmse(zw, use=True):  # per step: RMS |CoP - zw| over the samples ok (and use)
        err = np.sum((rec["cop"] - zw) ** 2, axis=1)
        sels = [(k_rec == k) & ok & use for k in range(steps)]
        return np.array([math.sqrt(np.mean(err[u])) if u.any() else np.nan for u in sels])

    completed = int(min(steps, math.floor((fall_time if fell else steps * tc) / tc + 1e-9)))
    return SimResult(
        fell=fell,
        fall_time=fall_time,
        fall_reason=fall_reason,
        distance=float(rec["trunk"][i_end, 0] - rec["trunk"][0, 0]),
        distance_nominal=nominal_distance(points, nominal),
        cop_rmse_zmp=rmse(zmp_w),
        cop_rmse_ref=rmse(ref_w),
        cop_rmse_zmp_single=rmse(zmp_w, single),
        cop_rmse_exec=rmse(exe_w),
        steps=steps,
        steps_completed=completed,
        time=t_rec,
        step=k_rec,
        zmp=zmp_w,
        ref=ref_w,
        zmp_exec=exe_w,
        target=target,
        anchors=anchors,
        nominal_anchors=nominal,
        target_jump=np.asarray(jumps),
        t_cycle=tc,
        xml=xml,
        config=config.to_dict(),
        sim_config=s.to_dict(),
        **rec,
    )


def simulate(
    weights, config: Config = Config(), steps: int = 6, sim_config: SimConfig = SimConfig()
) -> SimResult:
    """Roll the NARX-MLP out for one step (:func:`bipedjax.rollout`) and play it back.

    Args:
      weights: (D,) NARX-MLP weights (Table 5 layout; D = 76 for q = 8).
      config, steps, sim_config: as for :func:`playback` (``config.accel``: the ZMP mode).

    Returns:
      A :class:`SimResult`.

    Raises:
      ImportError: MuJoCo is not installed (checked before the rollout).
    """
    require_mujoco()
    return playback(rollout(weights, config), config, steps, sim_config)
