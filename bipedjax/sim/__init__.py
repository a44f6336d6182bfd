"""Physics check in MuJoCo: play the optimised gait back on a simulated robot (docs/SIM.md).

The model of MODEL.md §1-4 (paper eq. 3-5) as MuJoCo MJCF (:mod:`~bipedjax.sim.mjcf`), the
servo playback and CoP-vs-ZMP measurement (:mod:`~bipedjax.sim.replay`), the outputs
(:mod:`~bipedjax.sim.render`); the robustness battery's episodes (:mod:`~bipedjax.sim.battery`)
and their batched rollout (:mod:`~bipedjax.sim.batch`, docs/ROBUSTNESS.md), the network online
(:mod:`~bipedjax.sim.closed_loop`). MuJoCo is
optional: a function that needs it says how to install it.
"""

from bipedjax.sim.mjcf import (
    CM,
    JOINT_NAMES,
    SERVO,
    SIDES,
    SITE_NAMES,
    ServoClass,
    SimConfig,
    build_mjcf,
    build_model,
    pose_qpos,
    require_mujoco,
    theta_to_qpos,
)
from bipedjax.sim.replay import (
    SimResult,
    Trajectory,
    executed_zmp,
    open_loop_rollout,
    playback,
    simulate,
)
from bipedjax.sim.render import save_sim_outputs, simulate_cli

__all__ = [
    "CM",
    "JOINT_NAMES",
    "SERVO",
    "SIDES",
    "ServoClass",
    "SITE_NAMES",
    "SimConfig",
    "SimResult",
    "Trajectory",
    "build_mjcf",
    "build_model",
    "executed_zmp",
    "open_loop_rollout",
    "playback",
    "pose_qpos",
    "require_mujoco",
    "save_sim_outputs",
    "simulate",
    "simulate_cli",
    "theta_to_qpos",
]
