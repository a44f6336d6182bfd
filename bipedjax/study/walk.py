"""The walk card: what a gait (weights + Config) is worth on the robot, from its rollout.

Beside the paper's ``E``, ``E1``, ``E2`` (eq. 9-11, cm^2): ``zmp_rmse_cm`` (RMS of
|zmp_ref - zmp_real|); the ZMP's and the reference's signed margins to the support region's
edge (cm, negative outside: the support sole, or in double support the hull of both soles,
:func:`bipedjax.model.terms.support_margin`; without it the reference leaves the foot at the
step's ends, MODEL.md §7b)
and ``margin_gap_cm`` = max_k (reference margin - ZMP margin); ``lift_rmse_cm`` (RMS of
H - h_ref); the largest joint speed and acceleration (deg/s, deg/s^2) of the two-step
trajectory the robot plays (:func:`bipedjax.model.terms.servo_speeds`, the jump into the
mirrored next step included); ``total_variation_cm`` of each NARX output;
``max_foot_lift_cm``, the swing sole's highest point above the floor; ``sim``, the MuJoCo
playback (:func:`bipedjax.sim.playback` of the step), or ``{"skipped": "<why>"}``; and
``verdict`` (:func:`verdict`), whether a servo robot can play the gait. :func:`trajectory_card`
is the card of any one-step trajectory (the preview baseline); :func:`add_robustness` puts a
battery's summary on a card. The foot is the config's
``foot_length`` x ``foot_width`` sole under the ankle, the servo speed its ``speed_limit``
(docs/CLI.md, "Walk cards"). :func:`write_gait_csv` writes the joint CSV of every command.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any, Mapping

import jax
import numpy as np

from bipedjax.errors import ParamError
from bipedjax.model import PARAM_NAMES, Config, gait, rollout, sample_times
from bipedjax.model.terms import mirror_angles, servo_speeds, support_margin
from bipedjax.runner.files import as_float, atomic_write_text
from bipedjax.sim.mjcf import JOINT_NAMES, SERVO, SIDES, SimConfig, theta_to_qpos

__all__ = [
    "walk_card",
    "trajectory_card",
    "add_robustness",
    "walk_markdown",
    "write_walk",
    "write_gait_csv",
    "read_gait_csv",
    "gait_csv_meta_path",
    "verdict",
    "sim_result",
    "JOINTS_FORMAT",
    "DISTANCE_RATIO_MIN",
    "NO_LIFT_CM",
]

#: A MuJoCo playback that covers less than this fraction of the nominal distance fails.
DISTANCE_RATIO_MIN = 0.5
#: A swing sole that never rises this high (cm) "never lifts".
NO_LIFT_CM = 0.05
#: The ``format`` of the joint CSV's sidecar JSON (:func:`write_gait_csv`).
JOINTS_FORMAT = "bipedjax.joints/2"

#: The paper's joint names (MODEL.md §3 order), support leg first.
_PAPER_JOINTS = tuple(f"theta{i}" for i in range(1, 11))


def _num(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


@jax.jit
def _card_arrays(zmp, ref, theta, S, config):
    """The card's per-sample arrays, one compiled program: margins (N,) of the ZMP and the
    reference in the support region (cm), joint speeds and accelerations (N-1, 10), the
    mirrored first pose (10,)."""
    t = sample_times(config)
    m_zmp = support_margin(zmp[:, 0], zmp[:, 1], t, S, config)
    m_ref = support_margin(ref[:, 0], ref[:, 1], t, S, config)
    return (m_zmp, m_ref, *servo_speeds(theta, config.dt), mirror_angles(theta[0]))


def walk_card(
    weights,
    config: Config = Config(),
    *,
    simulate: bool | str = "auto",
    sim_config: SimConfig = SimConfig(),
    steps: int = 6,
    roll=None,
    why_not: str = "not asked",
    mode: str = "open",
) -> dict[str, Any]:
    """The walk card of one gait (see the module docstring for every field).

    Args:
      weights: (D,) NARX-MLP weights.
      config: the robot and the model configuration the gait runs in.
      simulate: True (MuJoCo required: its errors propagate), False, or "auto" (a playback
        that cannot run, MuJoCo missing or failing, is ``{"skipped": "<why>"}``).
      sim_config: the physics of the simulation (the robot itself is ``config``).
      steps: steps of the MuJoCo playback.
      roll: ``rollout(weights, config)`` if the caller has it (else it is computed).
      why_not: the ``skipped`` reason when ``simulate`` is False.
      mode: "open" (the playback of the model's angles, :func:`bipedjax.sim.playback`) or
        "closed" (the network online, fed the measured CoP:
        :func:`bipedjax.sim.closed_loop.run_closed_loop`, one nominal walk of ``steps``).

    Returns:
      A JSON-able dict; per-sample arrays under ``"samples"``.
    """
    if mode not in ("open", "closed"):
        raise ParamError("mode", mode, "allowed open, closed")
    roll = rollout(weights, config) if roll is None else roll
    return trajectory_card(
        roll,
        config,
        simulate=simulate,
        sim_config=sim_config,
        steps=steps,
        why_not=why_not,
        _closed=weights if mode == "closed" else None,
    )


def trajectory_card(
    traj,
    config: Config = Config(),
    *,
    simulate: bool | str = "auto",
    sim_config: SimConfig = SimConfig(),
    steps: int = 6,
    why_not: str = "not asked",
    _closed=None,
) -> dict[str, Any]:
    """The walk card of any one-step trajectory (:func:`walk_card` without the network).

    Args:
      traj: a :class:`bipedjax.Rollout` or :class:`bipedjax.sim.Trajectory` (e.g. the
        preview-control gait); without ``E``/``E1``/``E2`` they are eq. 9-11 of its ZMP and
        its ``params``' H.
      config, simulate, sim_config, steps, why_not: as for :func:`walk_card`; the MuJoCo part
        plays ``traj`` back (:func:`bipedjax.sim.playback`).

    Returns:
      A JSON-able dict; per-sample arrays under ``"samples"``.
    """
    roll = traj
    zmp, ref, params, theta = (
        np.asarray(a, np.float64) for a in (roll.zmp, roll.reference, roll.params, roll.theta)
    )
    finite = bool(np.all(np.isfinite(zmp)) and np.all(np.isfinite(theta)))
    if hasattr(roll, "E"):
        e, e1, e2 = roll.E, roll.E1, roll.E2
    else:  # eq. 9-11 of the trajectory itself
        e1 = float(np.sum((ref - zmp) ** 2))
        e2 = float(np.sum((params[:, 1] - config.h_ref) ** 2))
        e = config.lam * e1 + (1.0 - config.lam) * e2
    L, W = config.foot_length, config.foot_width
    m_zmp, m_ref, speed, accel, mirrored = (
        np.asarray(a, np.float64)
        for a in _card_arrays(roll.zmp, roll.reference, roll.theta, roll.params[:, 0], config)
    )
    tv = np.sum(np.abs(np.diff(params, axis=0)), axis=0)
    card: dict[str, Any] = {
        "E": _num(e),
        "E1": _num(e1),
        "E2": _num(e2),
        "finite": finite,
        "zmp_rmse_cm": _num(np.sqrt(np.mean(np.sum((ref - zmp) ** 2, -1)))),
        "min_margin_cm": _num(m_zmp.min()),
        "min_margin_reference_cm": _num(m_ref.min()),
        "margin_gap_cm": _num(np.max(m_ref - m_zmp)),
        "lift_rmse_cm": _num(np.sqrt(np.mean((params[:, 1] - config.h_ref) ** 2))),
        "max_joint_speed_deg_s": _num(np.abs(speed).max()),
        "max_joint_accel_deg_s2": _num(np.abs(accel).max()),
        "fastest_joint": _PAPER_JOINTS[int(np.argmax(np.abs(speed).max(0)))] if finite else None,
        "boundary_jump_deg": _num(np.degrees(np.abs(mirrored - theta[-1]).max())),
        "total_variation_cm": {k: _num(v) for k, v in zip(PARAM_NAMES, tv)},
        "max_foot_lift_cm": _num(np.max(np.asarray(roll.points, np.float64)[:, 3, 2]) - config.d1),
        "servo_speed_limit_deg_s": config.speed_limit,
        "foot_cm": [L, W],
        "accel": config.accel,
        "criteria": {
            "speed_limit_deg_s": config.speed_limit,
            "h_ref_cm": config.h_ref,
            "lift_tol_cm": config.lift_tol,
            "margin_tol_cm": config.margin_tol,
            "distance_ratio_min": DISTANCE_RATIO_MIN,
            "no_lift_cm": NO_LIFT_CM,
        },
        "double_support": config.double_support,
        "samples": {"margin_cm": m_zmp.tolist(), "margin_reference_cm": m_ref.tolist()},
    }
    card["sim"] = (
        _simulate(roll, config, sim_config, steps, simulate, why_not, _closed)
        if finite
        else {"skipped": "the rollout is not finite"}
    )
    card["verdict"] = verdict(card)
    return card


def _simulate(traj, config, sim_config, steps, simulate, why_not, closed=None) -> dict[str, Any]:
    """The card's ``sim``: the playback's summary, or ``{"skipped": why}``; ``closed``: the
    weights to run online (the closed loop's measures of one nominal walk)."""
    if simulate is False:
        return {"skipped": why_not}
    if simulate not in (True, "auto"):
        raise ParamError("simulate", simulate, "allowed True, False or 'auto'")
    from bipedjax import sim

    servo = {
        "servo_class": SERVO.to_dict(),
        "torque_limit_nm": sim_config.torque_limit,
        "servo_speed_limit_deg_s": math.degrees(sim_config.servo_speed),
    }
    if closed is not None:
        try:
            sim.require_mujoco()
            from bipedjax.sim import battery, closed_loop

            m = closed_loop.run_closed_loop(
                closed, config, [battery.Episode(steps=steps)], sim_config
            )[0]
        except Exception as e:  # noqa: BLE001 - as the open loop's
            if simulate is True:
                raise
            return {
                "skipped": str(e)
                if isinstance(e, ImportError)
                else f"the closed loop failed: {type(e).__name__}: {e}"
            }
        return {
            "mode": "closed",
            "steps": steps,
            "fell": m["fell"],
            "fall_time_s": m["fall_time_s"],
            "steps_completed": m["steps_completed"],
            "distance_cm": m["distance_cm"],
            "distance_nominal_cm": m["distance_nominal_cm"],
            "distance_ratio": m["distance_ratio"],
            "cop_rmse_single_support_cm": None,
            "cop_tau_s": closed_loop.COP_TAU,
            "cop_delay": closed_loop.COP_DELAY,
            **servo,
        }
    try:
        sim.require_mujoco()
        s = sim.playback(traj, config, steps=steps, sim_config=sim_config).summary()
    except Exception as e:  # noqa: BLE001 - "auto": the card says why, the caller goes on
        if simulate is True:
            raise
        return {
            "skipped": str(e)
            if isinstance(e, ImportError)
            else f"the playback failed: {type(e).__name__}: {e}"
        }
    nominal = s["distance_nominal"]
    return {
        "steps": s["steps"],
        "fell": s["fell"],
        "fall_time_s": s["fall_time"],
        "steps_completed": s["steps_completed"],
        "distance_cm": s["distance"],
        "distance_nominal_cm": nominal,
        "distance_ratio": None if not nominal or s["distance"] is None else s["distance"] / nominal,
        "cop_rmse_single_support_cm": s["cop_rmse_zmp_single_support_mean"],
        "mode": "open",
        "max_torque_nm": s["max_torque_nm"],
        "max_target_speed_deg_s": (
            None
            if s["max_target_speed_rad_s"] is None
            else math.degrees(s["max_target_speed_rad_s"])
        ),
        **servo,
    }


def add_robustness(card: dict[str, Any], summary: Mapping[str, Any]) -> dict[str, Any]:
    """Put a robustness battery's summary (:func:`bipedjax.study.robustness.summarize`) on the
    card, under ``"robustness"``: success and fall rates, the push envelope (cm/s)."""
    card["robustness"] = {
        k: summary.get(k) for k in ("episodes", "success_rate", "fall_rate", "push_envelope_cm_s")
    }
    return card


def sim_result(card: Mapping[str, Any]) -> dict[str, Any] | None:
    """The card's MuJoCo playback summary, or None where it was skipped (or absent)."""
    s = card.get("sim")
    return s if isinstance(s, Mapping) and "fell" in s else None


def verdict(card: Mapping[str, Any]) -> str:
    """One line: can a servo robot play the gait of ``card``?

    "playable" when every check holds: the fastest joint within the servo speed
    (``criteria.speed_limit_deg_s``, the Config's ``speed_limit``); the swing sole rising to
    ``h_ref - lift_tol`` and the lift RMSE within ``lift_tol``; the ZMP no further outside the
    support foot than the reference itself, plus ``margin_tol``; and, where MuJoCo ran, no
    fall and at least :data:`DISTANCE_RATIO_MIN` of the nominal distance. Otherwise "not
    playable: " and the failed checks, e.g. ``"not playable: 7,484 deg/s > 350, the foot
    never lifts, falls at 1.7 s in MuJoCo"``. A playback that did not run is named with why.
    """
    crit = card.get("criteria") or {}
    sim = card.get("sim")
    ran = sim_result(card)
    why = (sim or {}).get("skipped", "no playback in the card") if ran is None else None
    if not card.get("finite", True) or card.get("max_joint_speed_deg_s") is None:
        return "not playable: the closed loop explodes (the rollout is not finite)"
    bad, good = [], []

    def check(ok: bool, fail: str, passed: str) -> None:
        (good if ok else bad).append(passed if ok else fail)

    v, limit = (
        card["max_joint_speed_deg_s"],
        crit.get("speed_limit_deg_s", card.get("servo_speed_limit_deg_s")),
    )
    if limit is not None:
        check(v <= limit, f"{v:,.0f} deg/s > {limit:,.0f}", f"{v:,.0f} deg/s <= {limit:,.0f}")
    peak, rmse = card.get("max_foot_lift_cm"), card.get("lift_rmse_cm")
    tol, h_ref = crit.get("lift_tol_cm"), crit.get("h_ref_cm")
    if None not in (peak, rmse, tol, h_ref):
        if peak < h_ref - tol:
            check(
                False,
                "the foot never lifts"
                if peak < crit.get("no_lift_cm", NO_LIFT_CM)
                else f"the foot lifts only {peak:.2f} cm (H_ref {h_ref:g})",
                "",
            )
        else:
            check(
                rmse <= tol,
                f"lift RMSE {rmse:.2f} cm > {tol:g}",
                f"foot lift {peak:.2f} cm (RMSE {rmse:.2f})",
            )
    m, m_ref, mtol = (
        card.get("min_margin_cm"),
        card.get("min_margin_reference_cm"),
        crit.get("margin_tol_cm"),
    )
    if None not in (m, m_ref, mtol):
        check(
            m >= min(m_ref, 0.0) - mtol,
            f"the ZMP leaves the foot by {-m:.2f} cm",
            f"ZMP margin {m:+.2f} cm",
        )
    if ran is not None:
        ratio, rmin = ran.get("distance_ratio"), crit.get("distance_ratio_min", DISTANCE_RATIO_MIN)
        if ran["fell"]:
            check(False, f"falls at {ran['fall_time_s']:.1f} s in MuJoCo", "")
        else:
            check(
                ratio is not None and ratio >= rmin,
                f"walks {0.0 if ratio is None else ratio:.0%} of the nominal distance in MuJoCo",
                f"walks {ran['steps']} steps in MuJoCo ({ratio:.0%} of the nominal distance)",
            )
    if bad:
        tail = "" if why is None else f" (MuJoCo not run: {why})"
        return "not playable: " + ", ".join(bad) + tail
    head = "playable" if why is None else f"playable in the model (MuJoCo not run: {why})"
    return head + ": " + ", ".join(good)


_COLUMNS = (  # (card key, walk.md heading, format)
    ("E", "E (cm^2)", "{:.1f}"),
    ("zmp_rmse_cm", "ZMP RMSE (cm)", "{:.2f}"),
    ("min_margin_cm", "min margin (cm)", "{:.2f}"),
    ("margin_gap_cm", "margin gap (cm)", "{:.2f}"),
    ("lift_rmse_cm", "lift RMSE (cm)", "{:.2f}"),
    ("max_joint_speed_deg_s", "max joint speed (deg/s)", "{:.0f}"),
    ("max_joint_accel_deg_s2", "max joint accel (deg/s^2)", "{:.0f}"),
)


def _fmt(v, f) -> str:
    return "—" if v is None else f.format(v)


def walk_markdown(cards: Mapping[str, Mapping[str, Any]]) -> str:
    """A Markdown table, one row per named card."""
    head = (
        ["gait"] + [c[1] for c in _COLUMNS] + ["TV of S (cm)", "MuJoCo: fell", "distance / nominal"]
    )
    robust = any(c.get("robustness") for c in cards.values())
    head += ["battery: success (fell)"] if robust else []
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, c in cards.items():
        s = sim_result(c)
        row = [name] + [_fmt(c.get(k), f) for k, _, f in _COLUMNS]
        row.append(_fmt((c.get("total_variation_cm") or {}).get("S"), "{:.1f}"))
        row += (
            ["—", "—"]
            if s is None
            else ["yes" if s["fell"] else "no", _fmt(s["distance_ratio"], "{:.2f}")]
        )
        if robust:
            r = c.get("robustness") or {}
            row.append(
                "—"
                if r.get("success_rate") is None
                else f"{100 * r['success_rate']:.0f} % ({100 * r['fall_rate']:.0f} %)"
            )
        lines.append("| " + " | ".join(row) + " |")
    limits = sorted({c.get("servo_speed_limit_deg_s") for c in cards.values()} - {None})
    lines += [
        "",
        "Joint speeds by finite differences over dt = Tc/(N-1) of two mirrored steps "
        f"(the servo speed: {', '.join(f'{v:g}' for v in limits) or '—'} deg/s, "
        "Config.speed_limit). Margin: signed distance of the ZMP to the support region's "
        "edge (the support foot, or in double support the hull of both feet; negative = "
        "outside); gap: the most the ZMP's margin is below the reference's own at the "
        "same sample.",
        "",
        "Verdicts (`bipedjax.study.walk.verdict`):",
        "",
    ]
    lines += [f"- {name}: {c.get('verdict') or verdict(c)}" for name, c in cards.items()]
    return "\n".join(lines) + "\n"


def write_walk(
    cards: Mapping[str, Mapping[str, Any]], out_dir: str | os.PathLike
) -> dict[str, str]:
    """Write ``walk.json`` (every card, per-sample margins included) and ``walk.md``."""
    paths = {name: os.path.join(os.fspath(out_dir), name) for name in ("walk.json", "walk.md")}
    atomic_write_text(paths["walk.json"], json.dumps(dict(cards), indent=1, sort_keys=True))
    atomic_write_text(paths["walk.md"], walk_markdown(cards))
    return paths


def gait_csv_meta_path(path: str | os.PathLike) -> str:
    """The sidecar JSON of the joint CSV at ``path``: the same name, ``.json``."""
    return os.path.splitext(os.fspath(path))[0] + ".json"


#: The start and stop steps stand this far (cm) below the legs' full reach (docs/CLI.md).
STAND_MARGIN_CM = 0.5


def _blend(tk: np.ndarray, tc: float) -> np.ndarray:
    """(N,) a smooth 0 -> 1 over one step, zero speed at both ends: (1 - cos(pi t / Tc)) / 2."""
    return 0.5 - 0.5 * np.cos(np.pi * np.clip(tk / tc, 0.0, 1.0))


def _stance(p, t: float, b: np.ndarray, config: Config, side: str) -> np.ndarray:
    """(N, 10) qpos rows: the WPG's pose at t (0 or Tc: both feet on the floor, no sway) with
    the hip lowering moved from the standing one (``STAND_MARGIN_CM`` below the legs' reach,
    or h if less) to p's h by the blend b (N,); the model's own IK (:func:`bipedjax.gait`)."""
    p = np.asarray(p, np.float64)
    reach = config.d2 + config.d3
    h_min = reach - math.sqrt(max(reach * reach - (0.25 * p[0]) ** 2, 0.0))
    h_stand = min(float(p[2]), h_min + STAND_MARGIN_CM)
    rows = np.tile(p, (b.shape[0], 1))
    rows[:, 2] = h_stand + b * (p[2] - h_stand)
    theta = np.asarray(gait(np.full(b.shape[0], t), rows, config)[0], np.float64)
    return theta_to_qpos(theta, side)


def write_gait_csv(
    roll,
    path: str | os.PathLike,
    config: Config,
    *,
    steps: int = 20,
    sim_config: SimConfig = SimConfig(),
) -> str:
    """The joint CSV of every command: a walk from rest to rest, servo angles as the robot
    plays them (:mod:`bipedjax.sim`), and its sidecar JSON (:func:`gait_csv_meta_path`).

    Columns: ``t_s``, then ``<joint>_deg`` for each of :data:`bipedjax.sim.JOINT_NAMES`, in
    MuJoCo's qpos order, the angles of the MuJoCo model in degrees (0 = straight legs, feet
    flat; axes and signs as docs/SIM.md). Rows every ``config.dt`` s (the control rate):

    1. a start step (one Tc, from standing): the gait's first pose (left support; both feet
       flat on the floor where the first step has them, no sway: the trunk between them)
       with its hip lowering h blended smoothly, ``(1 - cos(pi t / Tc)) / 2``, from standing
       tall (:data:`STAND_MARGIN_CM` below the legs' full reach) to the gait's, through the
       model's IK;
    2. ``steps`` walking steps (samples 0..N-2 of the step, left support first, odd steps
       mirrored: the next step's first pose replaces the last one);
    3. a stop step (one Tc, samples 0..N-1): the last step's last pose, its hip lowering
       blended back to standing tall.

    The sidecar (``format`` :data:`JOINTS_FORMAT`) has the columns, the rate, the segments'
    rows, the servo class and limits the rows were checked against (the fastest joint speed
    against ``config.speed_limit``, the verdict's, and against the servo class's no-load
    speed ``sim_config.servo_speed``), docs/CLI.md, "The joint CSV".

    Args:
      roll: a :class:`bipedjax.Rollout` (``times`` (N,) s, ``theta`` (N, 10) rad).
      path: the CSV file (its absolute path is returned).
      config: the configuration of ``roll`` (the sample interval, the servo speed).
      steps: walking steps between the start and the stop, >= 1.
      sim_config: the servos' limits (``servo_speed``, ``torque_limit``).

    Raises:
      ValueError: steps < 1.
    """
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ParamError("steps", steps, "allowed an integer >= 1")
    steps = int(steps)
    tk, th = np.asarray(roll.times, np.float64), np.asarray(roll.theta, np.float64)
    n, tc = tk.shape[0], float(tk[-1])
    b = _blend(tk, tc)
    params = np.asarray(roll.params, np.float64)
    first, last = theta_to_qpos(th[0], "left"), theta_to_qpos(th[-1], SIDES[(steps - 1) % 2])
    # the WPG's crouch from standing tall, as a change of the gait's own first (last) pose:
    # the start ends in theta[0], the stop begins at theta[-1], whatever made the trajectory
    one = np.ones(1)
    side = SIDES[(steps - 1) % 2]
    start = (
        first
        + (
            _stance(params[0], 0.0, b, config, "left")
            - _stance(params[0], 0.0, one, config, "left")
        )[:-1]
    )
    stop = last + (
        _stance(params[-1], float(tk[-1]), 1.0 - b, config, side)
        - _stance(params[-1], float(tk[-1]), one, config, side)
    )
    walk_q = [theta_to_qpos(th, SIDES[k % 2])[:-1] for k in range(steps)]
    q = np.degrees(np.concatenate([start] + walk_q + [stop]))
    t = np.concatenate([k * tc + tk[:-1] for k in range(steps + 1)] + [(steps + 1) * tc + tk])
    columns = ["t_s"] + [f"{name}_deg" for name in JOINT_NAMES]
    rows = [",".join(columns)] + [
        ",".join([f"{ti:.6f}"] + [f"{v:.4f}" for v in qi]) for ti, qi in zip(t, q)
    ]
    path = atomic_write_text(os.fspath(path), "\n".join(rows) + "\n")
    speed = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    finite = bool(np.all(np.isfinite(speed)))
    fastest = float(speed.max()) if finite else None
    servo_deg_s = math.degrees(sim_config.servo_speed)
    segs = [{"kind": "start", "support": "both", "t0_s": 0.0, "first_row": 0, "last_row": n - 2}]
    for k in range(steps):
        r0 = (k + 1) * (n - 1)
        segs.append(
            {
                "kind": "walk",
                "support": SIDES[k % 2],
                "t0_s": float(t[r0]),
                "first_row": r0,
                "last_row": r0 + n - 2,
            }
        )
    r0 = (steps + 1) * (n - 1)
    segs.append(
        {
            "kind": "stop",
            "support": "both",
            "t0_s": float(t[r0]),
            "first_row": r0,
            "last_row": r0 + n - 1,
        }
    )
    atomic_write_text(
        gait_csv_meta_path(path),
        json.dumps(
            {
                "format": JOINTS_FORMAT,
                "csv": os.path.basename(path),
                "columns": columns,
                "joints": list(JOINT_NAMES),
                "units": {"time": "s", "angles": "deg"},
                "dt_s": config.dt,
                "rate_hz": 1.0 / config.dt,
                "rows": int(t.shape[0]),
                "walk_steps": steps,
                "rest_to_rest": True,
                "zero_pose": "straight legs, feet flat, trunk upright (MuJoCo qpos 0)",
                "axes": "roll joints about +x (forward), pitch joints and the knee about +y "
                "(left), "
                "right-hand rule: docs/SIM.md",
                "start_stop": "one Tc each: the first (last) pose, both feet on the floor, its hip "
                "lowering h blended from (to) standing tall "
                f"({STAND_MARGIN_CM:g} cm below the legs' reach), (1 - cos(pi t / Tc)) / 2",
                "steps": segs,
                "servo_speed_limit_deg_s": config.speed_limit,
                "servo_class": SERVO.to_dict(),
                "servo_limits": {"speed_deg_s": servo_deg_s, "torque_nm": sim_config.torque_limit},
                "max_joint_speed_deg_s": fastest,
                "fastest_joint": JOINT_NAMES[int(np.argmax(speed.max(0)))] if finite else None,
                "within_speed_limit": finite and fastest <= config.speed_limit,
                "within_servo_speed": finite and fastest <= servo_deg_s,
            },
            indent=1,
        ),
    )
    return path


def read_gait_csv(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """A joint CSV of :func:`write_gait_csv`: ``(t (T,) s, angles (T, 10) deg, sidecar dict)``.

    Raises:
      ValueError: ``"<path>: ..."`` when the header is not :func:`write_gait_csv`'s.
    """
    path = os.fspath(path)
    with open(path) as fh:
        header = fh.readline().strip().split(",")
    want = ["t_s"] + [f"{name}_deg" for name in JOINT_NAMES]
    if header != want:
        raise ValueError(
            f"{path}: header {header[:3]}...: not a bipedjax joint CSV ({', '.join(want[:3])}, ...)"
        )
    a = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    with open(gait_csv_meta_path(path)) as fh:
        meta = json.load(fh)
    return a[:, 0], a[:, 1:], meta


def run_cards(runs, config: Config, *, simulate: bool | str = "auto") -> dict[str, dict[str, Any]]:
    """Walk cards of the best gait of each run of a results file (``runs[i]["best_weights"]``).

    Only the run of lowest ``best_fitness`` is simulated (MuJoCo is the slow part); the
    others' ``sim`` says so. Runs are named 1..R, as the command line numbers them.
    """
    best = int(np.argmin([as_float(r.get("best_fitness")) for r in runs])) if runs else -1
    why = "not asked" if simulate is False else f"only the best run (run {best + 1}) is played"
    return {
        f"run {i + 1}": walk_card(
            np.asarray(r["best_weights"], np.float32),
            config,
            simulate=simulate if i == best else False,
            why_not=why,
        )
        for i, r in enumerate(runs)
    }
