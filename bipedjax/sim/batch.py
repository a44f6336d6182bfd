"""Many disturbed walks of one gait at once, through MuJoCo's batched C rollout.

Each :class:`~bipedjax.sim.battery.Episode` gets its own ``MjModel`` (masses, servo gains,
friction, gravity rotated for a floor tilt: :func:`episode_model`) and its own servo targets
(:func:`bipedjax.sim.replay.servo_targets` at t - delay, the one implementation that
:func:`~bipedjax.sim.replay.playback` also uses) with the push as ``xfrc_applied`` on the
trunk. :class:`BatchSim` steps all episodes together with ``mujoco.rollout`` (a persistent
pool of threads), one segment at a time from the state the last one ended in; the open loop
runs segments of one walking step (the settling and the final hold are segments too) and
drops the episodes that fell. The measures (:func:`measure_segment`, :func:`finish`) are
computed from the MJCF's sensors (``build_mjcf(..., sensors=True)``) step by step, so no
whole trajectory is kept (docs/ROBUSTNESS.md).
"""

from __future__ import annotations

import copy
import math
import os
import time
from typing import Any, Callable, Sequence

import numpy as np

from bipedjax.model import Config
from bipedjax.sim.battery import DIRECTIONS, Episode
from bipedjax.sim.mjcf import CM, SIDES, SimConfig, build_model, require_mujoco, sensor_slices
from bipedjax.sim.replay import (
    Trajectory,
    fall_test,
    initial_qpos,
    nominal_distance,
    nominal_footholds,
    rate_limit,
    servo_targets,
)

__all__ = [
    "BatchSim",
    "FOOT_ROTATION_DEG",
    "MARGIN_EVERY",
    "episode_model",
    "hull_margin",
    "initial_states",
    "measure_segment",
    "push_controls",
    "run_episodes",
    "run_gaits",
    "success",
]

#: A support sole tilted more than this (deg) has rotated about an edge: its CoP reached it.
FOOT_ROTATION_DEG = 2.0
#: The CoP's margin to the soles' hull is evaluated every this many physics steps.
MARGIN_EVERY = 10
#: A CoP closer than this to the hull's edge (cm) is "at the edge" (``edge_fraction``).
EDGE_CM = 0.1
#: Success: no fall, no foot rotation and at least this fraction of the commanded distance.
DISTANCE_FRACTION = 0.9
_LINK_BODIES = tuple(
    f"{s}_{b}" for s in SIDES for b in ("hip_roll_link", "thigh", "shank", "ankle_link", "foot")
)


def episode_model(base, episode: Episode, sim_config: SimConfig = SimConfig()):
    """A copy of ``base`` (the MJCF of ``build_model(config, sim_config, sensors=True)``) with
    the episode's model mismatch: trunk and link masses (and their inertias) scaled, servo
    stiffness kp scaled, the friction of feet and floor, gravity rotated by the floor tilt
    (pitch > 0: the floor rises ahead; roll > 0: it rises to the left)."""
    mujoco = require_mujoco()
    m = copy.copy(base)
    e = episode
    bodies = [("trunk", e.trunk_mass_scale)] + list(zip(_LINK_BODIES, e.link_mass_scale))
    for name, scale in bodies:
        i = m.body(name).id
        m.body_mass[i] *= scale
        m.body_inertia[i] *= scale
    m.actuator_gainprm[:, 0] *= e.kp_scale
    m.actuator_biasprm[:, 1] *= e.kp_scale
    if e.friction is not None:
        for g in ("floor", "left_foot", "right_foot"):
            m.geom_friction[m.geom(g).id, 0] = e.friction
    pitch, roll = (math.radians(v) for v in e.tilt_deg)
    g = float(np.linalg.norm(base.opt.gravity))
    gx, gy = -g * math.sin(pitch), -g * math.sin(roll)
    m.opt.gravity[:] = (gx, gy, -math.sqrt(max(g * g - gx * gx - gy * gy, 0.0)))
    mujoco.mj_setConst(m, mujoco.MjData(m))  # subtree masses etc. of the changed masses
    return m


class BatchSim:
    """B episodes stepped together by ``mujoco.rollout``, segment by segment.

    Each :meth:`advance` runs the chosen episodes for the control rows given, from the state
    each ended its last segment in, on ``nthread`` threads; between segments the caller is
    free to look at the sensors and choose the next controls (the closed loop of a later issue
    steps one control sample at a time). The constraint solver's warm start restarts from
    zero at each segment (the rollout has no warm-start output), a change at the solver's
    tolerance.
    """

    def __init__(self, models: Sequence, states: np.ndarray, nthread: int | None = None):
        mujoco = require_mujoco()
        from mujoco import rollout as _rollout

        self.models = list(models)
        self.state = np.array(states, np.float64)  # (B, nstate) FULLPHYSICS
        self.nthread = max(1, int(nthread or os.cpu_count() or 1))
        self.datas = [mujoco.MjData(self.models[0]) for _ in range(self.nthread)]
        self.pool = _rollout.Rollout(nthread=self.nthread)
        self.nv = self.models[0].nv

    def close(self) -> None:
        """Shut the thread pool down."""
        self.pool.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def advance(
        self, idx: Sequence[int], control: np.ndarray, control_spec: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """Run episodes ``idx`` (len b) for control (b, n, ncontrol) of ``control_spec``.

        Returns:
          ``(states (b, n, nstate), sensordata (b, n, nsensordata))``: the state after each
          physics step and the sensors of the step (computed from the state before it).
        """
        idx = list(idx)
        state, sens = self.pool.rollout(
            [self.models[i] for i in idx],
            self.datas,
            self.state[idx],
            np.ascontiguousarray(control, np.float64),
            control_spec=control_spec,
            initial_warmstart=np.zeros((len(idx), self.nv)),
        )
        self.state[idx] = state[:, -1]
        return state, sens


def _quat_axes(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The x, y, z axes (..., 3) of the frames of quaternions q (..., 4) (w, x, y, z)."""
    w, x, y, z = (q[..., i] for i in range(4))
    ax = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)], -1)
    ay = np.stack([2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)], -1)
    az = np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], -1)
    return ax, ay, az


def _zz(q: np.ndarray) -> np.ndarray:
    """The z component of the z axis of the frames of quaternions q (..., 4): cos(tilt)."""
    return 1.0 - 2.0 * (q[..., 1] ** 2 + q[..., 2] ** 2)


def _tilt_deg(zz: np.ndarray) -> np.ndarray:
    """Tilt (deg) of a frame from the z component of its z axis."""
    return np.degrees(np.arccos(np.clip(zz, -1.0, 1.0)))


def _lowest_corner(lay, pos: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Height (m) of the lowest sole corner from the sole site's pos (..., 3), quat (..., 4)."""
    w, x, y, z = (q[..., i] for i in range(4))
    xz, yz = 2 * (x * z - w * y), 2 * (y * z + w * x)  # z components of the x and y axes
    return pos[..., 2] - np.abs(lay.hl * xz) - np.abs(lay.hw * yz)


_PAIRS = np.triu_indices(8, 1)


def hull_margin(points: np.ndarray, valid: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Signed distance of q to the edge of the convex hull of the valid points (> 0 inside).

    Args:
      points: (M, K, 2) points; valid: (M, K) bool; q: (M, 2) the query points (any unit).

    Returns:
      (M,) the distance to the nearest hull edge line (exact inside; outside, minus the
      largest distance beyond an edge line, exact except beyond a corner); NaN where fewer
      than 3 points are valid.
    """
    k = points.shape[1]
    i, j = np.triu_indices(k, 1)
    a, b = points[:, i], points[:, j]  # (M, P, 2)
    e = b - a
    length = np.hypot(e[..., 0], e[..., 1])
    d = points[:, None, :, :] - a[:, :, None, :]  # (M, P, K, 2)
    cross = e[..., 0, None] * d[..., 1] - e[..., 1, None] * d[..., 0]
    tol = 1e-9 * np.max(length) ** 2 if length.size else 0.0
    vk = valid[:, None, :]
    left = np.all((cross >= -tol) | ~vk, axis=2)
    right = np.all((cross <= tol) | ~vk, axis=2)
    edge = valid[:, i] & valid[:, j] & (length > 0) & (left ^ right)
    cq = e[..., 0] * (q[:, None, 1] - a[..., 1]) - e[..., 1] * (q[:, None, 0] - a[..., 0])
    dist = np.where(left, cq, -cq) / np.where(length > 0, length, 1.0)
    out = np.min(np.where(edge, dist, np.inf), axis=1)
    return np.where(valid.sum(1) >= 3, out, np.nan)


class _Layout:
    """Indices of the model and constants of the measures."""

    def __init__(self, model, sim_config: SimConfig):
        self.s = sensor_slices()
        geom = model.geom("left_foot")
        self.hl, self.hw = float(geom.size[0]), float(geom.size[1])
        self.trunk = model.body("trunk").id
        self.nbody, self.nu = model.nbody, model.nu
        self.corners = np.array(
            [[sx * self.hl, sy * self.hw] for sx, sy in ((1, 1), (1, -1), (-1, -1), (-1, 1))]
        )


def _corners(lay: _Layout, pos: np.ndarray, quat: np.ndarray):
    """(..., 4, 3) sole corners in the world from the sole site's pos (..., 3), quat (..., 4)."""
    ax, ay, _ = _quat_axes(quat)
    c = lay.corners
    return pos[..., None, :] + c[:, 0, None] * ax[..., None, :] + c[:, 1, None] * ay[..., None, :]


def _new_acc(n: int) -> dict[str, np.ndarray]:
    f = lambda v: np.full(n, v, np.float64)  # noqa: E731
    return {
        "fell": np.zeros(n, bool),
        "fall_time": f(np.nan),
        "fall_step": np.full(n, -1),
        "fall_code": np.zeros(n, int),
        "fall_axis": np.zeros((n, 2)),
        "z0": f(np.nan),
        "x0": f(np.nan),
        "y0": f(np.nan),
        "x_end": f(np.nan),
        "y_end": f(np.nan),
        "yaw_end": f(np.nan),
        "max_tilt": f(0.0),
        "max_sole_tilt": f(0.0),
        "rotation_time": f(np.nan),
        "rotation_step": np.full(n, -1),
        "min_margin": f(np.inf),
        "min_clear": f(np.inf),
        "sum_clear": f(0.0),
        "n_clear": np.zeros(n, int),
        "max_slip": f(0.0),
        "steps_done": np.zeros(n, int),
        "n_margin": np.zeros(n, int),
        "n_edge": np.zeros(n, int),
    }


def measure_segment(
    acc: dict,
    idx: np.ndarray,
    sens: np.ndarray,
    t: np.ndarray,
    step: int,
    lay: _Layout,
    sim_config: SimConfig,
) -> None:
    """Update the accumulators ``acc`` of episodes ``idx`` with one segment's sensors.

    Args:
      acc: the running measures (:func:`_new_acc`), updated in place.
      idx: (b,) episode indices; sens: (b, n, nsensordata) their sensors; t: (n,) s since the
        playback start; step: the walking step of the segment (``steps`` or more: the hold).
      lay, sim_config: the layout; the fall thresholds.
    """
    s = lay.s
    tp, tq = sens[..., s["trunk_pos"]], sens[..., s["trunk_quat"]]
    first_seen = np.isnan(acc["z0"][idx])  # this segment starts the playback
    for k, j in (("x0", 0), ("y0", 1), ("z0", 2)):
        acc[k][idx[first_seen]] = tp[first_seen, 0, j]
    zz = _zz(tq)
    code = fall_test(tp[..., 2], acc["z0"][idx, None], zz, sim_config)
    hit = code > 0
    first = np.where(hit.any(1), np.argmax(hit, 1), sens.shape[1])  # (b,) first fall sample
    before = np.arange(sens.shape[1])[None, :] < first[:, None]  # (b, n)
    fell = first < sens.shape[1]
    rows = np.arange(len(idx))
    new = idx[fell]
    acc["fell"][new] = True
    acc["fall_time"][new] = t[first[fell]]
    acc["fall_step"][new] = step
    acc["fall_code"][new] = code[rows[fell], first[fell]]
    acc["fall_axis"][new] = _quat_axes(tq[rows[fell], first[fell]])[2][:, :2]
    tilt = np.where(before, _tilt_deg(zz), 0.0)
    acc["max_tilt"][idx] = np.maximum(acc["max_tilt"][idx], tilt.max(1))
    # the last sample before any fall
    last = np.where(fell, np.maximum(first - 1, 0), sens.shape[1] - 1)
    walking = step < acc["steps_total"][idx]  # else the final hold: only falls and tilt
    if not walking.any():
        return
    acc["x_end"][idx] = np.where(walking, tp[rows, last, 0], acc["x_end"][idx])
    acc["y_end"][idx] = np.where(walking, tp[rows, last, 1], acc["y_end"][idx])
    sup, swi = SIDES[step % 2], SIDES[(step + 1) % 2]
    sq, sp = sens[..., s[f"{sup}_sole_quat"]], sens[..., s[f"{sup}_sole_pos"]]
    sax = _quat_axes(sq[rows, last])[0]
    yaw = np.arctan2(sax[:, 1], sax[:, 0])
    acc["yaw_end"][idx] = np.where(walking, yaw, acc["yaw_end"][idx])
    f_sup, f_all = (
        np.abs(sens[..., s[f"{side}_force"]][..., 2]) * (sens[..., s[f"{side}_found"]][..., 0] > 0)
        for side in (sup, swi)
    )
    f_all = f_all + f_sup
    loaded = before & (f_sup > 0) & (f_sup >= 0.5 * f_all)  # the foot the robot stands on
    sole_tilt = np.where(loaded, _tilt_deg(_zz(sq)), 0.0)
    acc["max_sole_tilt"][idx] = np.where(
        walking, np.maximum(acc["max_sole_tilt"][idx], sole_tilt.max(1)), acc["max_sole_tilt"][idx]
    )
    rot = sole_tilt > FOOT_ROTATION_DEG
    new_rot = walking & rot.any(1) & np.isnan(acc["rotation_time"][idx])
    acc["rotation_time"][idx[new_rot]] = t[np.argmax(rot[new_rot], 1)]
    acc["rotation_step"][idx[new_rot]] = step
    # the swing sole's clearance: its lowest corner's peak height in this step
    low = _lowest_corner(lay, sens[..., s[f"{swi}_sole_pos"]], sens[..., s[f"{swi}_sole_quat"]])
    clear = np.where(before, low, -np.inf).max(1) / CM
    done = walking & ~fell
    acc["min_clear"][idx] = np.where(
        done, np.minimum(acc["min_clear"][idx], clear), acc["min_clear"][idx]
    )
    acc["sum_clear"][idx] += np.where(done, clear, 0.0)
    acc["n_clear"][idx] += done
    slip = np.hypot(*(sp[rows, last, :2] - sp[:, 0, :2]).T) / CM
    acc["max_slip"][idx] = np.where(
        walking, np.maximum(acc["max_slip"][idx], slip), acc["max_slip"][idx]
    )
    acc["steps_done"][idx] += done
    # the CoP of both feet and its margin to the hull of the touching soles, every MARGIN_EVERY
    sub = slice(0, None, MARGIN_EVERY)
    f = {
        side: (
            np.abs(sens[:, sub, s[f"{side}_force"]][..., 2])
            * (sens[:, sub, s[f"{side}_found"]][..., 0] > 0)
        )
        for side in SIDES
    }
    total = f["left"] + f["right"]
    cop = sum(f[side][..., None] * sens[:, sub, s[f"{side}_cop"]][..., :2] for side in SIDES)
    cop = cop / np.where(total > 0, total, 1.0)[..., None]
    pts = np.concatenate(
        [
            _corners(
                lay, sens[:, sub, s[f"{side}_sole_pos"]], sens[:, sub, s[f"{side}_sole_quat"]]
            )[..., :2]
            for side in SIDES
        ],
        axis=-2,
    )  # (b, m, 8, 2)
    valid = np.repeat(np.stack([f[side] > 0 for side in SIDES], -1), 4, axis=-1)
    b, m = total.shape
    marg = (
        hull_margin(
            pts.reshape(b * m, 8, 2), valid.reshape(b * m, 8), cop.reshape(b * m, 2)
        ).reshape(b, m)
        / CM
    )
    use = before[:, sub] & (total > 0)
    ok = use & np.isfinite(marg)
    acc["n_margin"][idx] += np.where(walking, ok.sum(1), 0)
    acc["n_edge"][idx] += np.where(walking, (ok & (marg < EDGE_CM)).sum(1), 0)
    marg = np.where(ok, marg, np.inf).min(1)
    acc["min_margin"][idx] = np.where(
        walking, np.minimum(acc["min_margin"][idx], marg), acc["min_margin"][idx]
    )


def success(m: dict) -> bool:
    """An episode's success: no fall, distance >= 90 % of the commanded, no foot rotation."""
    ratio = m.get("distance_ratio")
    return bool(
        not m["fell"] and not m["foot_rotated"] and ratio is not None and ratio >= DISTANCE_FRACTION
    )


def _direction(axis: np.ndarray) -> str:
    """Where the trunk's z axis leans: forward / back / left / right."""
    x, y = float(axis[0]), float(axis[1])
    if abs(x) >= abs(y):
        return "forward" if x > 0 else "back"
    return "left" if y > 0 else "right"


def _num(x) -> float | None:
    return None if x is None or not math.isfinite(float(x)) else float(x)


def finish(acc: dict, i: int, distance_nominal: float) -> dict[str, Any]:
    """The measures of episode i (docs/ROBUSTNESS.md, "Measures"), JSON-able, cm/deg/s."""
    fell = bool(acc["fell"][i])
    dist = (acc["x_end"][i] - acc["x0"][i]) / CM
    rot_t = acc["rotation_time"][i]
    why = None
    if fell:
        reason = {1: "height", 2: "tilt"}[int(acc["fall_code"][i])]
        d = _direction(acc["fall_axis"][i])
        why = f"{reason}: fell {d} in step {int(acc['fall_step'][i])}"
        if math.isfinite(rot_t) and rot_t <= acc["fall_time"][i]:
            why += (
                f", after the support foot rotated (CoP at an edge) in step "
                f"{int(acc['rotation_step'][i])} at {rot_t:.2f} s"
            )
    m = {
        "fell": fell,
        "fall_time_s": _num(acc["fall_time"][i]) if fell else None,
        "fall_step": int(acc["fall_step"][i]) if fell else None,
        "fall_reason": {1: "height", 2: "tilt"}[int(acc["fall_code"][i])] if fell else None,
        "fall_direction": _direction(acc["fall_axis"][i]) if fell else None,
        "why": why,
        "steps_completed": int(acc["steps_done"][i]),
        "distance_cm": _num(dist),
        "distance_nominal_cm": _num(distance_nominal),
        "distance_ratio": _num(dist / distance_nominal) if distance_nominal else None,
        "drift_cm": _num((acc["y_end"][i] - acc["y0"][i]) / CM),
        "final_yaw_deg": _num(math.degrees(acc["yaw_end"][i])),
        "foot_rotated": bool(math.isfinite(rot_t)),
        "foot_rotation_time_s": _num(rot_t),
        "max_support_tilt_deg": _num(acc["max_sole_tilt"][i]),
        "min_cop_margin_cm": _num(acc["min_margin"][i]),
        "edge_fraction": (
            _num(acc["n_edge"][i] / acc["n_margin"][i]) if acc["n_margin"][i] else None
        ),
        "min_clearance_cm": _num(acc["min_clear"][i]),
        "mean_clearance_cm": (
            _num(acc["sum_clear"][i] / acc["n_clear"][i]) if acc["n_clear"][i] else None
        ),
        "max_slip_cm": _num(acc["max_slip"][i]),
        "max_trunk_tilt_deg": _num(acc["max_tilt"][i]),
    }
    m["success"] = success(m)
    return m


def _controls(
    traj, config: Config, episode: Episode, lay: _Layout, model, i0: int, i1: int, dt: float
) -> np.ndarray:
    """(i1 - i0, nu + 6 nbody) controls of physics samples i0..i1-1 of the playback (negative:
    the settling): the servo targets at t - delay, the push as the trunk's xfrc_applied."""
    e = episode
    t = np.arange(i0, i1) * dt
    delay = e.delay_samples * config.dt
    theta, tk = np.asarray(traj.theta, np.float64), np.asarray(traj.times, np.float64)
    target = servo_targets(t - delay, theta, tk, float(config.t_cycle), e.steps)[0]
    out = push_controls(config, e, lay, model, i0, i1, dt)
    out[:, : lay.nu] = target
    return out


def push_controls(
    config: Config, episode: Episode, lay: _Layout, model, i0: int, i1: int, dt: float
) -> np.ndarray:
    """(i1 - i0, nu + 6 nbody) controls of physics samples i0..i1-1, zero but for the push
    (the trunk's xfrc_applied); the caller fills the servo targets ``[:, :nu]``."""
    e = episode
    out = np.zeros((i1 - i0, lay.nu + 6 * lay.nbody))
    if e.kind == "push" and e.push_size > 0:
        n = max(1, int(round(e.push_duration / dt)))
        j0 = int(round((e.push_step + e.push_phase) * config.t_cycle / dt))
        on = (np.arange(i0, i1) >= j0) & (np.arange(i0, i1) < j0 + n)
        mass = float(model.body_subtreemass[lay.trunk])
        force = mass * e.push_size * CM / (n * dt)  # N: the impulse M dv over n steps
        ux, uy = DIRECTIONS[e.push_direction]
        col = lay.nu + 6 * lay.trunk
        out[on, col], out[on, col + 1] = force * ux, force * uy
    return out


def initial_states(models: Sequence, q0: np.ndarray, spec: int) -> list[np.ndarray]:
    """Each model's full physics state (``spec``) at rest in the pose qpos ``q0`` (17,)."""
    mujoco = require_mujoco()
    states = []
    for m in models:
        d = mujoco.MjData(m)
        d.qpos[:] = q0
        st = np.zeros(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, st, spec)
        states.append(st)
    return states


def run_episodes(
    traj,
    config: Config,
    episodes: Sequence[Episode],
    sim_config: SimConfig = SimConfig(),
    *,
    nthread: int | None = None,
    progress: Callable[[int, int], Any] | None = None,
    record: bool = False,
    stats: dict | None = None,
) -> list[dict[str, Any]]:
    """Walk every episode with the gait ``traj`` (one step, odd steps mirrored) and measure.

    Args:
      traj: a :class:`bipedjax.Rollout` or :class:`bipedjax.sim.Trajectory` of one step.
      config, sim_config: the robot and step; the physics (its settle and hold times).
      episodes: the walks; any number (their memory is one walking step's sensors at a time).
      nthread: threads of the rollout (default: the CPU count).
      progress: called with (segments done, segments in all) after each segment.
      record: also return each episode's whole sensor series and states (tests, short runs).
      stats: a dict that gets ``physics_steps`` (simulated, all episodes), ``rollout_s``
        (wall time inside ``mujoco.rollout``) and ``host_s`` (the rest), added to its values.

    Returns:
      One dict of measures per episode (:func:`finish`), in order; with ``record``, each
      has ``"sensordata"`` (T, nsensordata), ``"state"`` (T, nstate) and ``"control"``
      (T, nu, the servo targets) of the settling and the playback, and ``"time"`` (T,) s
      since the playback start.

    Raises:
      ValueError: a trajectory with non-finite angles (the legs cannot reach).
    """
    _check_finite(traj)
    return run_gaits(
        [traj],
        config,
        episodes,
        sim_config,
        nthread=nthread,
        progress=progress,
        record=record,
        stats=stats,
    )[0]


def _check_finite(traj) -> None:
    theta, points = np.asarray(traj.theta, np.float64), np.asarray(traj.points, np.float64)
    if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(points))):
        raise ValueError(
            "gait: its trajectory has non-finite angles or points (the legs cannot "
            "reach them in this config)"
        )


def run_gaits(
    trajs: Sequence,
    config: Config,
    episodes: Sequence[Episode],
    sim_config: SimConfig = SimConfig(),
    *,
    nthread: int | None = None,
    progress: Callable[[int, int], Any] | None = None,
    record: bool = False,
    stats: dict | None = None,
) -> list[list[dict] | None]:
    """Walk every episode with every gait of ``trajs``: C x E walks in one batched rollout.

    Each walk's numbers are those :func:`run_episodes` gives that gait alone (an episode's
    numbers do not depend on its batch). Args as :func:`run_episodes`, ``trajs`` (C,) gaits.

    Returns:
      (C,) per gait the list of its E episodes' measures, or None for a gait whose trajectory
      has non-finite angles or points (it cannot be played).
    """
    mujoco = require_mujoco()
    episodes = list(episodes)
    ok = []
    for tr in trajs:
        try:
            _check_finite(tr)
            ok.append(True)
        except ValueError:
            ok.append(False)
    out: list[list[dict] | None] = [None if not f else [] for f in ok]
    gaits = [i for i, f in enumerate(ok) if f]
    if not episodes or not gaits:
        return out
    # what the servos can follow (the playback's limiter); theta[0], the first pose, is kept
    limited = {}
    for c in gaits:
        tr = trajs[c]
        theta = np.asarray(tr.theta, np.float64)
        limited[c] = Trajectory(
            tr.zmp,
            tr.reference,
            tr.params,
            rate_limit(theta, tr.times, sim_config.servo_speed),
            np.asarray(tr.points, np.float64),
            tr.times,
        )
    base = build_model(config, sim_config, sensors=True)
    lay = _Layout(base, sim_config)
    dt = float(base.opt.timestep)
    tc = float(config.t_cycle)
    spec = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
    cspec = int(mujoco.mjtState.mjSTATE_CTRL) | int(mujoco.mjtState.mjSTATE_XFRC_APPLIED)
    ep_models = [episode_model(base, e, sim_config) for e in episodes]
    jobs = [(c, j) for c in gaits for j in range(len(episodes))]  # (gait, episode) per walk
    models = [ep_models[j] for _, j in jobs]
    states = []
    for c in gaits:
        q0 = initial_qpos(base, np.asarray(trajs[c].theta, np.float64), limited[c].points, config)
        states += initial_states(ep_models, q0, spec)
    n_settle = int(round(sim_config.settle_time / dt))
    n_hold = int(round(sim_config.hold_time / dt))
    steps = np.array([episodes[j].steps for _, j in jobs])
    bounds = {k: int(round(k * tc / dt)) for k in range(int(steps.max()) + 1)}

    def segment(e: Episode, g: int) -> tuple[int, int]:  # physics samples of segment g
        if g == 0:
            return -n_settle, 0
        if g <= e.steps:
            return bounds[g - 1], bounds[g]
        return bounds[e.steps], bounds[e.steps] + n_hold

    acc = _new_acc(len(jobs))
    acc["steps_total"] = steps
    nominal = {}
    for c in gaits:
        for k in set(steps.tolist()):
            feet = nominal_footholds(np.asarray(limited[c].params), config, k, (0.0, 0.0, 0.0))
            nominal[c, k] = nominal_distance(limited[c].points, feet)
    rec = (
        [{"sensordata": [], "state": [], "time": [], "control": []} for _ in jobs]
        if record
        else None
    )
    total = int(steps.max()) + 2
    alive = np.ones(len(jobs), bool)
    t_start, t_roll, n_phys = time.perf_counter(), 0.0, 0
    with BatchSim(models, np.stack(states), nthread) as bs:
        for g in range(total):
            active = np.flatnonzero(alive & (g <= steps + 1))
            groups: dict[tuple[int, int], list[int]] = {}
            for i in active:
                groups.setdefault(segment(episodes[jobs[i][1]], g), []).append(int(i))
            for (i0, i1), members in sorted(groups.items()):
                ctrl = np.stack(
                    [
                        _controls(
                            limited[jobs[i][0]],
                            config,
                            episodes[jobs[i][1]],
                            lay,
                            models[i],
                            i0,
                            i1,
                            dt,
                        )
                        for i in members
                    ]
                )
                t1 = time.perf_counter()
                st, sens = bs.advance(members, ctrl, cspec)
                t_roll += time.perf_counter() - t1
                n_phys += len(members) * (i1 - i0)
                t = np.arange(i0, i1) * dt
                if record:
                    for j, i in enumerate(members):
                        rec[i]["sensordata"].append(sens[j])
                        rec[i]["state"].append(st[j])
                        rec[i]["time"].append(t)
                        rec[i]["control"].append(ctrl[j, :, : lay.nu])
                if g == 0:
                    continue
                idx = np.array(members)
                measure_segment(acc, idx, sens, t, g - 1, lay, sim_config)
            alive &= ~acc["fell"]
            if progress is not None:
                progress(g + 1, total)
    for i, (c, j) in enumerate(jobs):
        m = finish(acc, i, nominal[c, episodes[j].steps])
        if record:
            m.update({k: np.concatenate(v) for k, v in rec[i].items()})
        out[c].append(m)
    if stats is not None:
        for k, v in (
            ("physics_steps", n_phys),
            ("rollout_s", t_roll),
            ("host_s", time.perf_counter() - t_start - t_roll),
        ):
            stats[k] = stats.get(k, 0) + v
    return out
