"""The walk card: what a gait (weights + Config) is worth on the robot, from its rollout.

Beside the paper's ``E``, ``E1``, ``E2`` (eq. 9-11, cm^2): ``zmp_rmse_cm`` (RMS of
|zmp_ref - zmp_real|); the ZMP's and the reference's signed margins to the support region's
edge (cm, negative outside: the support sole, or in double support the hull of both soles,
:func:`bipedjax.model.terms.support_margin`; without it the reference leaves the foot at the
step's ends, MODEL.md §7b)
and ``margin_gap_cm`` = max_k (reference margin - ZMP margin); ``lift_rmse_cm`` (RMS of
H - h_ref); the largest joint speed and acceleration (deg/s, deg/s^2) of the two-step
trajectory the robot plays (:func:`bipedjax.model.terms.servo_speeds`, the jump into the
mirrored next step included); ``total_variation_cm`` of each NARX output; and ``sim``, the
MuJoCo playback (:func:`bipedjax.sim.simulate`) where MuJoCo is installed. The foot is the
config's ``foot_length`` x ``foot_width`` sole under the ankle (docs/CLI.md, "Walk cards").
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
from typing import Any, Mapping

import jax
import numpy as np

from bipedjax.model import PARAM_NAMES, Config, rollout, sample_times
from bipedjax.model.terms import mirror_angles, servo_speeds, support_margin
from bipedjax.runner.files import as_float, atomic_write_text
from bipedjax.sim.mjcf import JOINT_NAMES, SimConfig, theta_to_qpos

__all__ = ["walk_card", "walk_markdown", "write_walk", "write_gait_csv", "SERVO_SPEED_DEG_S"]

#: A hobby servo of this robot's class: about 0.17 s per 60 degrees.
SERVO_SPEED_DEG_S = 350.0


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


def walk_card(weights, config: Config = Config(), *, simulate: bool | str = "auto",
              sim_config: SimConfig = SimConfig(), steps: int = 6, roll=None) -> dict[str, Any]:
    """The walk card of one gait (see the module docstring for every field).

    Args:
      weights: (D,) NARX-MLP weights.
      config: the model configuration the gait runs in.
      simulate: True (MuJoCo required), False, or "auto" (where MuJoCo is installed).
      sim_config: the physics of the simulation (its foot should be the config's).
      steps: steps of the MuJoCo playback.
      roll: ``rollout(weights, config)`` if the caller has it (else it is computed).

    Returns:
      A JSON-able dict; per-sample arrays under ``"samples"``.
    """
    roll = rollout(weights, config) if roll is None else roll
    zmp, ref, params, theta = (np.asarray(a, np.float64)
                               for a in (roll.zmp, roll.reference, roll.params, roll.theta))
    finite = bool(np.all(np.isfinite(zmp)) and np.all(np.isfinite(theta)))
    L, W = config.foot_length, config.foot_width
    m_zmp, m_ref, speed, accel, mirrored = (np.asarray(a, np.float64) for a in _card_arrays(
        roll.zmp, roll.reference, roll.theta, roll.params[:, 0], config))
    tv = np.sum(np.abs(np.diff(params, axis=0)), axis=0)
    card: dict[str, Any] = {
        "E": _num(roll.E), "E1": _num(roll.E1), "E2": _num(roll.E2), "finite": finite,
        "zmp_rmse_cm": _num(np.sqrt(np.mean(np.sum((ref - zmp) ** 2, -1)))),
        "min_margin_cm": _num(m_zmp.min()), "min_margin_reference_cm": _num(m_ref.min()),
        "margin_gap_cm": _num(np.max(m_ref - m_zmp)),
        "lift_rmse_cm": _num(np.sqrt(np.mean((params[:, 1] - config.h_ref) ** 2))),
        "max_joint_speed_deg_s": _num(np.abs(speed).max()),
        "max_joint_accel_deg_s2": _num(np.abs(accel).max()),
        "fastest_joint": _PAPER_JOINTS[int(np.argmax(np.abs(speed).max(0)))] if finite else None,
        "boundary_jump_deg": _num(np.degrees(np.abs(mirrored - theta[-1]).max())),
        "total_variation_cm": {k: _num(v) for k, v in zip(PARAM_NAMES, tv)},
        "servo_speed_limit_deg_s": SERVO_SPEED_DEG_S, "foot_cm": [L, W], "accel": config.accel,
        "double_support": config.double_support,
        "samples": {"margin_cm": m_zmp.tolist(), "margin_reference_cm": m_ref.tolist()},
    }
    card["sim"] = _simulate(weights, config, sim_config, steps, simulate) if finite else None
    return card


def _simulate(weights, config, sim_config, steps, simulate) -> dict[str, Any] | None:
    if simulate is False or (simulate == "auto" and importlib.util.find_spec("mujoco") is None):
        return None
    from bipedjax import sim

    s = sim.simulate(weights, config, steps=steps, sim_config=sim_config).summary()
    nominal = s["distance_nominal"]
    return {"steps": s["steps"], "fell": s["fell"], "fall_time_s": s["fall_time"],
            "steps_completed": s["steps_completed"], "distance_cm": s["distance"],
            "distance_nominal_cm": nominal,
            "distance_ratio": None if not nominal or s["distance"] is None else s["distance"] / nominal,
            "cop_rmse_single_support_cm": s["cop_rmse_zmp_single_support_mean"]}


_COLUMNS = (  # (card key, walk.md heading, format)
    ("E", "E (cm^2)", "{:.1f}"), ("zmp_rmse_cm", "ZMP RMSE (cm)", "{:.2f}"),
    ("min_margin_cm", "min margin (cm)", "{:.2f}"), ("margin_gap_cm", "margin gap (cm)", "{:.2f}"),
    ("lift_rmse_cm", "lift RMSE (cm)", "{:.2f}"),
    ("max_joint_speed_deg_s", "max joint speed (deg/s)", "{:.0f}"),
    ("max_joint_accel_deg_s2", "max joint accel (deg/s^2)", "{:.0f}"))


def _fmt(v, f) -> str:
    return "—" if v is None else f.format(v)


def walk_markdown(cards: Mapping[str, Mapping[str, Any]]) -> str:
    """A Markdown table, one row per named card."""
    head = ["gait"] + [c[1] for c in _COLUMNS] + ["TV of S (cm)", "MuJoCo: fell", "distance / nominal"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, c in cards.items():
        s = c.get("sim")
        row = [name] + [_fmt(c.get(k), f) for k, _, f in _COLUMNS]
        row.append(_fmt((c.get("total_variation_cm") or {}).get("S"), "{:.1f}"))
        row += (["—", "—"] if s is None else
                ["yes" if s["fell"] else "no", _fmt(s["distance_ratio"], "{:.2f}")])
        lines.append("| " + " | ".join(row) + " |")
    lines += ["", f"Joint speeds by finite differences over dt = Tc/(N-1) of two mirrored steps "
              f"(a servo of this class: about {SERVO_SPEED_DEG_S:.0f} deg/s). Margin: signed "
              "distance of the ZMP to the support region's edge (the support foot, or in double "
              "support the hull of both feet; negative = outside); gap: the "
              "most the ZMP's margin is below the reference's own at the same sample."]
    return "\n".join(lines) + "\n"


def write_walk(cards: Mapping[str, Mapping[str, Any]], out_dir: str | os.PathLike) -> dict[str, str]:
    """Write ``walk.json`` (every card, per-sample margins included) and ``walk.md``."""
    paths = {name: os.path.join(os.fspath(out_dir), name) for name in ("walk.json", "walk.md")}
    atomic_write_text(paths["walk.json"], json.dumps(dict(cards), indent=1, sort_keys=True))
    atomic_write_text(paths["walk.md"], walk_markdown(cards))
    return paths


def write_gait_csv(roll, path: str | os.PathLike) -> str:
    """Two mirrored steps of servo angles as CSV, as the robot plays them (:mod:`bipedjax.sim`).

    Step 1 with the left leg supporting (samples 0..N-2 at t_k), step 2 mirrored (samples
    0..N-1 at Tc + t_k): the next step's first pose replaces the last one at t = Tc. Header
    ``t_s``, then ``<joint>_deg`` for each of :data:`bipedjax.sim.JOINT_NAMES`: the MuJoCo
    model's joint angles in degrees (zero offsets and servo directions are the user's).

    Args:
      roll: a :class:`bipedjax.Rollout` (``times`` (N,) s, ``theta`` (N, 10) rad).
      path: the CSV file (its absolute path is returned).
    """
    t, th = np.asarray(roll.times, np.float64), np.asarray(roll.theta, np.float64)
    t = np.concatenate([t[:-1], t[-1] + t])
    q = np.concatenate([theta_to_qpos(th, "left")[:-1], theta_to_qpos(th, "right")])
    header = ",".join(["t_s"] + [f"{n}_deg" for n in JOINT_NAMES])
    rows = [header] + [",".join([f"{ti:.6f}"] + [f"{v:.4f}" for v in np.degrees(qi)])
                       for ti, qi in zip(t, q)]
    return atomic_write_text(os.fspath(path), "\n".join(rows) + "\n")


def run_cards(runs, config: Config, *, simulate: bool | str = "auto") -> dict[str, dict[str, Any]]:
    """Walk cards of the best gait of each run of a results file (``runs[i]["best_weights"]``).

    Only the run of lowest ``best_fitness`` is simulated (MuJoCo is the slow part); the
    others get ``sim: None``. Runs are named 1..R, as the command line numbers them.
    """
    best = int(np.argmin([as_float(r.get("best_fitness")) for r in runs])) if runs else -1
    return {f"run {i + 1}": walk_card(np.asarray(r["best_weights"], np.float32), config,
                                      simulate=simulate if i == best else False)
            for i, r in enumerate(runs)}
