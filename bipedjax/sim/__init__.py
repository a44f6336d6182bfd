"""Physics check in MuJoCo: play the optimised gait back on a simulated robot (docs/SIM.md).

The kinematic model of MODEL.md §1-4 (paper eq. 3-5) becomes a MuJoCo model
(:mod:`~bipedjax.sim.mjcf`), its joint trajectories are played back by position servos step
after step and the centre of pressure of the foot contacts is compared with the model's ZMP
(:mod:`~bipedjax.sim.playback`); :mod:`~bipedjax.sim.render` writes the figure, the GIF and
sim.json, and holds what ``bipedjax simulate`` runs.

MuJoCo is optional: ``import bipedjax.sim`` works without it, and a function that needs it
raises ImportError saying how to install it. matplotlib and PIL are imported only to draw.
"""

from bipedjax.sim.mjcf import (CM, JOINT_NAMES, SIDES, SITE_NAMES, SimConfig, build_mjcf,
                               build_model, pose_qpos, require_mujoco, theta_to_qpos)
from bipedjax.sim.playback import (SimResult, Trajectory, executed_zmp, open_loop_rollout,
                                   playback, simulate)
from bipedjax.sim.render import save_sim_outputs, simulate_cli

__all__ = ["CM", "JOINT_NAMES", "SIDES", "SITE_NAMES", "SimConfig", "SimResult", "Trajectory",
           "build_mjcf", "build_model", "executed_zmp", "open_loop_rollout",
           "playback", "pose_qpos", "require_mujoco", "save_sim_outputs", "simulate",
           "simulate_cli", "theta_to_qpos"]
