"""Physics check in MuJoCo: play the optimised gait back on a simulated robot.

The kinematic model of MODEL.md (§1-4; paper eq. 3-5) becomes a MuJoCo model, its joint
trajectories are played back by position servos step after step, and the centre of pressure
of the foot contacts is compared with the model's ZMP. docs/SIM.md describes every choice.

* :mod:`~bipedjax.sim.mjcf`: :class:`SimConfig`, :func:`build_mjcf`, :func:`build_model`,
  the angle map :func:`theta_to_qpos` and :func:`pose_qpos`;
* :mod:`~bipedjax.sim.playback`: :class:`Trajectory`, :func:`open_loop_rollout`,
  :func:`executed_zmp`, :func:`playback`, :class:`SimResult`, :func:`simulate`;
* :mod:`~bipedjax.sim.render`: :func:`save_sim_outputs` (figure, GIF, sim.json);
* :mod:`~bipedjax.sim.command`: :func:`load_weights`, :func:`simulate_cli`.

MuJoCo is optional: ``import bipedjax.sim`` works without it, and a function that needs it
raises ImportError saying how to install it. matplotlib and PIL are imported only to draw.
"""

from bipedjax.sim.mjcf import (CM, JOINT_NAMES, SIDES, SITE_NAMES, SimConfig, build_mjcf,
                               build_model, pose_qpos, require_mujoco, theta_to_qpos)
from bipedjax.sim.playback import (SimResult, Trajectory, executed_zmp, open_loop_rollout,
                                   playback, simulate)
from bipedjax.sim.render import save_sim_outputs
from bipedjax.sim.command import load_weights, simulate_cli

__all__ = [
    "CM",
    "JOINT_NAMES",
    "SIDES",
    "SITE_NAMES",
    "SimConfig",
    "SimResult",
    "Trajectory",
    "build_mjcf",
    "build_model",
    "executed_zmp",
    "load_weights",
    "open_loop_rollout",
    "playback",
    "pose_qpos",
    "require_mujoco",
    "save_sim_outputs",
    "simulate",
    "simulate_cli",
    "theta_to_qpos",
]
