"""Play one step of the walking pattern back in MuJoCo, step after step, and measure it.

The ten joint angles of a :class:`bipedjax.Rollout` (or of :func:`open_loop_rollout`, a
constant gait) are played back by position servos on the robot of :mod:`bipedjax.sim.mjcf`,
each step the mirror image of the one before (:func:`playback`). The centre of pressure
(CoP) of the foot contact forces is compared with the model's ZMP (paper eq. 5, MODEL.md §4)
and the reference ZMP (eq. 1-2, MODEL.md §6), and falls are detected. docs/SIM.md describes
every choice.

Units: the model works in cm, g, s; MuJoCo is given SI (m, kg, s, N, N m; gravity from
``Config.g``). Every length and position in a :class:`SimResult` is back in cm; forces are
in N. MuJoCo is imported only when a playback runs.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from bipedjax.model import Config, gait, rollout, sample_times, zmp_of_points, zmp_reference
from bipedjax.sim.mjcf import (_CORNERS, CM, SIDES, SITE_NAMES, SimConfig, build_mjcf, pose_qpos,
                               require_mujoco, theta_to_qpos)

__all__ = ["SimResult", "Trajectory", "executed_zmp", "open_loop_rollout", "playback", "simulate"]


# ----------------------------------------------------------------------------- trajectories
class Trajectory(NamedTuple):
    """What :func:`playback` needs of one step (a :class:`bipedjax.Rollout` is one).

    ``theta`` (N, 10) rad, ``points`` (N, 7, 3) cm, ``zmp`` (N, 2) cm model ZMP,
    ``reference`` (N, 2) cm, ``params`` (N, 4), ``times`` (N,) s, all in the frame
    of the support sole (MODEL.md §1).
    """

    zmp: Any
    reference: Any
    params: Any
    theta: Any
    points: Any
    times: Any


def open_loop_rollout(p, config: Config = Config()) -> Trajectory:
    """One step with constant gait parameters p = (S, H, h, n) (no NARX, no bounds).

    The gait is the model's :func:`bipedjax.gait` (eq. 3-4) at the N sample times, and the
    ZMP that of eq. 5 (:func:`bipedjax.model.zmp_of_points`) with the exact accelerations
    d^2/dt^2 of the mass points, by nested forward-mode autodiff of the gait (constant p:
    "ad" and the executed motion agree, MODEL.md §4). p may lie outside Config.lo/hi (to
    build bad gaits, e.g. n < 0: the hip sways away from the support foot), but the legs
    must stay within reach.

    Args:
      p: (4,) gait parameters (S, H, h, n), cm.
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
    n = config.n_samples
    return Trajectory(z, np.asarray(zmp_reference(config)), np.broadcast_to(pp, (n, 4)), theta, pts, t)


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


# ----------------------------------------------------------------------------- result
@dataclasses.dataclass
class SimResult:
    """Outcome of :func:`playback` / :func:`simulate`. Lengths in cm, forces in N.

    Summary: ``fell`` (bool), ``fall_time`` (s since the playback started, or None),
    ``fall_reason`` ("height" / "tilt" / None), ``distance`` (cm: trunk x at the end
    of the playback, or at the fall, minus trunk x at its start), ``distance_nominal``
    (cm: the same for the model's trunk point on the nominal footholds, all steps),
    ``cop_rmse_zmp`` and ``cop_rmse_ref`` ((steps,) cm: RMS of |CoP - ZMP| over each
    step's physics samples with foot contact, before any fall; NaN for a step not
    reached), ``cop_rmse_zmp_single`` ((steps,) cm: the same vs the model ZMP over the
    samples where only that step's support foot touches the floor),
    ``cop_rmse_exec`` ((steps,) cm: vs the ZMP of the commanded motion,
    :func:`executed_zmp`), ``steps`` the steps asked for, ``steps_completed`` those
    finished before a fall.

    Time series (T samples, one per physics step from the start of the playback;
    the settling before it is not recorded): ``time`` (T,) s; ``step`` (T,) index of
    the step (``steps`` during the final hold); ``cop`` (T, 2) (NaN when no foot
    touches); ``zmp`` and ``ref`` (T, 2) the model and reference ZMP in the world,
    placed on the actual support sole of each step (``anchors``); ``zmp_exec`` (T, 2)
    the same for :func:`executed_zmp`; ``normal_force`` (T,) total foot normal force;
    ``contact`` (T, 2) bool, left/right foot touching;
    ``com`` (T, 3); ``trunk`` (T, 3) the trunk mass point; ``tilt`` (T,) deg;
    ``sites`` (T, len(SITE_NAMES), 3); ``qpos`` (T, 17) (SI, MuJoCo's);
    ``target`` (T, 10) the servo targets, rad.

    Per step: ``anchors`` (steps, 3) (x, y cm, yaw rad) of the support sole at the
    step's start, as measured; ``nominal_anchors`` (steps, 3) where the model puts it
    (each landing at the mirrored swing-sole end point, x = S/2 ahead, w aside);
    ``target_jump`` (steps,) rad, the largest jump of the servo targets entering each
    step (0 for step 0: the mismatch of the model's last and first samples).
    ``xml``: the MJCF used.
    """

    fell: bool
    fall_time: float | None
    fall_reason: str | None
    distance: float
    distance_nominal: float
    cop_rmse_zmp: np.ndarray
    cop_rmse_ref: np.ndarray
    cop_rmse_zmp_single: np.ndarray
    cop_rmse_exec: np.ndarray
    steps: int
    steps_completed: int
    time: np.ndarray
    step: np.ndarray
    cop: np.ndarray
    zmp: np.ndarray
    ref: np.ndarray
    zmp_exec: np.ndarray
    normal_force: np.ndarray
    contact: np.ndarray
    com: np.ndarray
    trunk: np.ndarray
    tilt: np.ndarray
    sites: np.ndarray
    qpos: np.ndarray
    target: np.ndarray
    anchors: np.ndarray
    nominal_anchors: np.ndarray
    target_jump: np.ndarray
    t_cycle: float
    xml: str
    config: dict
    sim_config: dict

    def summary(self) -> dict[str, Any]:
        """The JSON-able numbers (NaN -> None)."""
        def num(x):
            x = float(x)
            return x if math.isfinite(x) else None

        valid = ~np.isnan(self.cop[:, 0])
        before = self.time < (self.fall_time if self.fell else np.inf)
        sup = self.step % 2
        rows = np.arange(len(sup))
        single = self.contact[rows, sup] & ~self.contact[rows, 1 - sup] & (self.step < self.steps)

        def mean(v):
            return num(np.nanmean(v)) if np.any(np.isfinite(v)) else None
        track = np.abs(self.qpos[:, 7:] - self.target)[before]
        return {
            "fell": bool(self.fell),
            "fall_time": None if self.fall_time is None else float(self.fall_time),
            "fall_reason": self.fall_reason,
            "distance": num(self.distance),
            "distance_nominal": num(self.distance_nominal),
            "steps": int(self.steps),
            "steps_completed": int(self.steps_completed),
            "cop_rmse_zmp": [num(v) for v in self.cop_rmse_zmp],
            "cop_rmse_ref": [num(v) for v in self.cop_rmse_ref],
            "cop_rmse_zmp_single_support": [num(v) for v in self.cop_rmse_zmp_single],
            "cop_rmse_zmp_executed": [num(v) for v in self.cop_rmse_exec],
            "cop_rmse_zmp_mean": mean(self.cop_rmse_zmp),
            "cop_rmse_ref_mean": mean(self.cop_rmse_ref),
            "cop_rmse_zmp_single_support_mean": mean(self.cop_rmse_zmp_single),
            "cop_rmse_zmp_executed_mean": mean(self.cop_rmse_exec),
            "contact_fraction": num(valid[before].mean()) if before.any() else None,
            "single_support_fraction": num(single[before].mean()) if before.any() else None,
            "max_tracking_error_rad": num(track.max()) if track.size else None,
            "max_target_jump_rad": num(np.max(self.target_jump)),
            "max_tilt_deg": num(np.max(self.tilt[before])) if before.any() else None,
            "anchors": [[num(v) for v in a] for a in self.anchors],
            "nominal_anchors": [[num(v) for v in a] for a in self.nominal_anchors],
            "units": {"length": "cm", "time": "s", "force": "N", "angle": "rad (tilt: deg)"},
        }


# ----------------------------------------------------------------------------- playback
def _interp_rows(t: np.ndarray, tk: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation of values (N, K) sampled at tk (N,) at times t (T,)."""
    return np.stack([np.interp(t, tk, values[:, j]) for j in range(values.shape[1])], axis=-1)


def _yaw(xmat: np.ndarray) -> float:
    return math.atan2(xmat[3], xmat[0])


def executed_zmp(points, times, config: Config = Config()) -> np.ndarray:
    """The ZMP of eq. 5 for the commanded motion itself.

    The accelerations are central differences (``np.gradient`` twice) of the mass
    points over the sample times: what the played-back positions imply, including the
    sample-to-sample changes of the gait parameters that the "ad" mode leaves out
    (MODEL.md §4). Equals the model ZMP for constant parameters (to O(dt^2)). Eq. 5 is the
    model's own :func:`bipedjax.model.zmp_of_points`.

    Args:
      points: (N, 7, 3) mass points (MODEL.md §1 order), cm.
      times: (N,) their sample times, s.
      config: the model configuration (masses, g).

    Returns:
      (N, 2) ZMP (x, y), cm, in the frame of the support sole.
    """
    pts = np.asarray(points, np.float64)
    t = np.asarray(times, np.float64)
    acc = np.gradient(np.gradient(pts, t, axis=0), t, axis=0)
    return np.asarray(zmp_of_points(pts, acc, config), np.float64)


def _to_world(local: np.ndarray, anchor: np.ndarray, mirror: float) -> np.ndarray:
    """(T, 2) model-frame points -> world, for a support sole at anchor (x, y, yaw)."""
    cz, sz = math.cos(anchor[2]), math.sin(anchor[2])
    x, y = local[:, 0], mirror * local[:, 1]
    return np.stack([anchor[0] + cz * x - sz * y, anchor[1] + sz * x + cz * y], axis=-1)


def playback(traj, config: Config = Config(), steps: int = 6, sim_config: SimConfig = SimConfig()) -> SimResult:
    """Play one step's joint trajectories back for ``steps`` steps in MuJoCo.

    Step k (k = 0, 1, ...) plays ``traj.theta`` over [k Tc, (k+1) Tc), linearly
    interpolated from the N model samples to the physics time step; even steps with
    the left leg supporting, odd steps mirrored (right leg supporting, y -> -y about
    the new support foot, which is where the swing foot landed). The robot starts
    at rest in the first pose on the floor (both feet flat: the swing foot has not
    lifted at t = 0), is settled there for ``settle_time`` with the servos holding
    that pose, and after the last step holds the last target for ``hold_time``.

    Args:
      traj: a :class:`bipedjax.Rollout` or :class:`Trajectory` of one step.
      config: the model configuration (geometry, masses, Tc).
      steps: number of steps to walk, >= 1.
      sim_config: the physics settings.

    Returns:
      A :class:`SimResult`.

    Raises:
      ValueError: ``steps`` < 1, or a non-finite trajectory.
      ImportError: MuJoCo is not installed.
    """
    if int(steps) != steps or steps < 1:
        raise ValueError(f"steps={steps!r}: allowed an integer >= 1")
    steps = int(steps)
    mujoco = require_mujoco()
    s = sim_config
    theta = np.asarray(traj.theta, np.float64)
    points = np.asarray(traj.points, np.float64)
    tk = np.asarray(traj.times, np.float64)
    z_model = np.asarray(traj.zmp, np.float64)
    z_ref = np.asarray(traj.reference, np.float64)
    params = np.asarray(traj.params, np.float64)
    if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(points))):
        raise ValueError("playback: the trajectory has non-finite angles or points")
    tc = float(config.t_cycle)

    xml = build_mjcf(config, s)
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    dt = model.opt.timestep
    site_ids = np.array([model.site(n).id for n in SITE_NAMES])
    trunk_site = model.site("trunk").id
    sole_site = {side: model.site(f"{side}_sole").id for side in SIDES}
    foot_body = {side: model.body(f"{side}_foot").id for side in SIDES}
    trunk_body = model.body("trunk").id
    foot_geom = {model.geom("left_foot").id: 0, model.geom("right_foot").id: 1}

    # Servo targets on the physics time grid.
    n_play = int(round(steps * tc / dt))
    n_hold = int(round(s.hold_time / dt))
    t_play = np.arange(n_play + n_hold) * dt
    k_step = np.minimum(np.floor(t_play / tc + 1e-9).astype(int), steps)
    t_local = np.clip(t_play - k_step * tc, 0.0, tc)
    theta_t = _interp_rows(t_local, tk, theta)
    target = np.empty((t_play.size, 10))
    for k in range(steps):
        sel = k_step == k
        target[sel] = theta_to_qpos(theta_t[sel], "left" if k % 2 == 0 else "right")
    last = theta_to_qpos(theta[-1], "left" if (steps - 1) % 2 == 0 else "right")
    target[k_step == steps] = last
    jumps = [0.0]
    for k in range(1, steps):
        prev = theta_to_qpos(theta[-1], "left" if (k - 1) % 2 == 0 else "right")
        jumps.append(float(np.max(np.abs(theta_to_qpos(theta[0], "left" if k % 2 == 0 else "right") - prev))))

    # First pose, feet flat on the floor, at rest; settle.
    data.qpos[:] = pose_qpos(theta[0], points[0], config, "left")
    mujoco.mj_kinematics(model, data)
    lowest = min(data.site_xpos[model.site(f"{sd}_{cn}").id, 2] for sd in SIDES for cn in _CORNERS)
    data.qpos[2] -= lowest
    data.qvel[:] = 0.0
    data.ctrl[:] = target[0]
    for _ in range(int(round(s.settle_time / dt))):
        mujoco.mj_step(model, data)

    nt = t_play.size
    rec = {
        "cop": np.full((nt, 2), np.nan), "normal_force": np.zeros(nt), "contact": np.zeros((nt, 2), bool),
        "com": np.zeros((nt, 3)), "trunk": np.zeros((nt, 3)), "tilt": np.zeros(nt),
        "sites": np.zeros((nt, len(site_ids), 3)), "qpos": np.zeros((nt, model.nq)),
    }
    anchors = np.full((steps, 3), np.nan)
    f6 = np.zeros(6)
    z0 = None
    fell, fall_time, fall_reason, end = False, None, None, nt
    cos_tilt = math.cos(math.radians(s.fall_tilt_deg))
    for i in range(nt):
        if i < n_play and (i == 0 or k_step[i] != k_step[i - 1]):
            side = SIDES[k_step[i] % 2]
            mujoco.mj_kinematics(model, data)
            p = data.site_xpos[sole_site[side]]
            anchors[k_step[i]] = (p[0] / CM, p[1] / CM, _yaw(data.xmat[foot_body[side]]))
        data.ctrl[:] = target[i]
        mujoco.mj_step(model, data)  # forces, contacts, sites below are those of time t_play[i]
        fz, mx, my = 0.0, 0.0, 0.0
        for j in range(data.ncon):
            con = data.contact[j]
            foot = foot_geom.get(con.geom1, foot_geom.get(con.geom2))
            if foot is None:
                continue
            mujoco.mj_contactForce(model, data, j, f6)
            fn = f6[0]
            if fn > 0:
                fz += fn
                mx += fn * con.pos[0]
                my += fn * con.pos[1]
                rec["contact"][i, foot] = True
        if fz > 1e-6:
            rec["cop"][i] = (mx / fz / CM, my / fz / CM)
        rec["normal_force"][i] = fz
        rec["com"][i] = data.subtree_com[trunk_body] / CM
        rec["trunk"][i] = data.site_xpos[trunk_site] / CM
        r22 = data.xmat[trunk_body][8]
        rec["tilt"][i] = math.degrees(math.acos(max(-1.0, min(1.0, r22))))
        rec["sites"][i] = data.site_xpos[site_ids] / CM
        rec["qpos"][i] = data.qpos  # state after this step; close enough for pictures
        if z0 is None:
            z0 = rec["trunk"][i, 2]
        if not fell:
            if rec["trunk"][i, 2] < s.fall_height_frac * z0:
                fell, fall_reason = True, "height"
            elif r22 < cos_tilt:
                fell, fall_reason = True, "tilt"
            if fell:
                fall_time = float(t_play[i])
                end = min(nt, i + 1 + int(round(s.after_fall / dt)))
        if i + 1 >= end:
            break
    nt = min(end, nt)
    rec = {k: v[:nt] for k, v in rec.items()}
    t_rec, k_rec, target = t_play[:nt], k_step[:nt], target[:nt]

    # Model and reference ZMP in the world, per step, on the measured support sole.
    z_exec = executed_zmp(points, tk, config)
    zmp_w = np.full((nt, 2), np.nan)
    ref_w = np.full((nt, 2), np.nan)
    exe_w = np.full((nt, 2), np.nan)
    for k in range(steps):
        sel = k_rec == k
        if not sel.any() or np.isnan(anchors[k, 0]):
            continue
        mirror = 1.0 if k % 2 == 0 else -1.0
        tl = t_local[:nt][sel]
        zmp_w[sel] = _to_world(_interp_rows(tl, tk, z_model), anchors[k], mirror)
        ref_w[sel] = _to_world(_interp_rows(tl, tk, z_ref), anchors[k], mirror)
        exe_w[sel] = _to_world(_interp_rows(tl, tk, z_exec), anchors[k], mirror)
    nominal = np.zeros((steps, 3))
    nominal[0] = anchors[0]
    land = np.array([[0.5 * params[-1, 0], -config.w]])  # swing sole at t = Tc, model frame
    for k in range(1, steps):
        xy = _to_world(land, nominal[k - 1], 1.0 if (k - 1) % 2 == 0 else -1.0)[0]
        nominal[k] = (xy[0], xy[1], nominal[0, 2])

    t_stop = fall_time if fell else np.inf
    if fell:  # steps begun after the fall have no meaningful support sole
        anchors[np.arange(steps) * tc > fall_time] = np.nan
    rm_z, rm_r, rm_1, rm_e = (np.full(steps, np.nan) for _ in range(4))
    err_z = np.sum((rec["cop"] - zmp_w) ** 2, axis=1)
    err_r = np.sum((rec["cop"] - ref_w) ** 2, axis=1)
    err_e = np.sum((rec["cop"] - exe_w) ** 2, axis=1)
    sup = k_rec % 2
    rows = np.arange(nt)
    single = rec["contact"][rows, sup] & ~rec["contact"][rows, 1 - sup]
    for k in range(steps):
        sel = (k_rec == k) & (t_rec < t_stop) & ~np.isnan(rec["cop"][:, 0]) & ~np.isnan(zmp_w[:, 0])
        if sel.any():
            rm_z[k] = math.sqrt(np.mean(err_z[sel]))
            rm_r[k] = math.sqrt(np.mean(err_r[sel]))
            rm_e[k] = math.sqrt(np.mean(err_e[sel]))
        if (sel & single).any():
            rm_1[k] = math.sqrt(np.mean(err_z[sel & single]))
    i_end = int(np.searchsorted(t_rec, fall_time)) if fell else min(n_play, nt) - 1
    i_end = min(i_end, nt - 1)
    distance = float(rec["trunk"][i_end, 0] - rec["trunk"][0, 0])
    last = steps - 1
    trunk_end = _to_world(points[-1:, 6, :2], nominal[last], 1.0 if last % 2 == 0 else -1.0)[0]
    trunk_start = _to_world(points[:1, 6, :2], nominal[0], 1.0)[0]
    distance_nominal = float(trunk_end[0] - trunk_start[0])
    completed = int(min(steps, math.floor((fall_time if fell else steps * tc) / tc + 1e-9)))
    return SimResult(
        fell=fell, fall_time=fall_time, fall_reason=fall_reason, distance=distance,
        distance_nominal=distance_nominal,
        cop_rmse_zmp=rm_z, cop_rmse_ref=rm_r, cop_rmse_zmp_single=rm_1, cop_rmse_exec=rm_e,
        steps=steps, steps_completed=completed,
        time=t_rec, step=k_rec, zmp=zmp_w, ref=ref_w, zmp_exec=exe_w, target=target,
        anchors=anchors, nominal_anchors=nominal, target_jump=np.asarray(jumps),
        t_cycle=tc, xml=xml, config=config.to_dict(), sim_config=s.to_dict(), **rec,
    )


def simulate(weights, config: Config = Config(), steps: int = 6, sim_config: SimConfig = SimConfig()) -> SimResult:
    """Roll the NARX-MLP out for one step (:func:`bipedjax.rollout`) and play it back.

    Args:
      weights: (D,) NARX-MLP weights (Table 5 layout; D = 76 for q = 8).
      config: the model configuration (``accel`` chooses the rollout's ZMP mode).
      steps: number of steps to walk.
      sim_config: the physics settings.

    Returns:
      A :class:`SimResult`.

    Raises:
      ImportError: MuJoCo is not installed (checked before the rollout).
    """
    require_mujoco()
    return playback(rollout(weights, config), config, steps, sim_config)
