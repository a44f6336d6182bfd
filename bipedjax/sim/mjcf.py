"""The MuJoCo model of the robot of MODEL.md §1, and the map from the paper's angles to it.

:func:`build_mjcf` turns the kinematic model into MJCF (SI units): a free-floating trunk
and two 5-joint legs with the link lengths d0..d4, w of MODEL.md §1, each of the 10 joints
carrying one link mass m at its joint point (ankle 2m, knee m, hip 2m per leg) and the
trunk m0 at d0/2 above the waist: the 7 mass points of MODEL.md §1 (paper §4, Fig. 4-5).
:class:`SimConfig` holds the physics settings (feet, contact, servos, integration, run,
falls, output); docs/SIM.md describes every choice.

Joint order of the MuJoCo model (qpos[7:], ctrl): left hip roll, left hip pitch,
left knee, left ankle pitch, left ankle roll, then the same for the right leg.
Roll axes are +x, pitch axes +y (MuJoCo's right-hand rule; positive pitch moves
the distal link backwards). With the leg's roll r, shank pitch phi and knee
flexion kappa of MODEL.md §3 (paper eq. 4), one leg's qpos is (-r, phi - kappa, kappa, -phi, r)
from hip to ankle, which is, in the paper's angles (:func:`theta_to_qpos`):

* left support (even steps):  left  = ( th5, -th4, th3, -th2,  th1),
                               right = ( th6, -th7, th8, -th9,  th10);
* right support (odd steps, mirrored y -> -y, rolls change sign):
                               right = (-th5, -th4, th3, -th2, -th1),
                               left  = (-th6, -th7, th8, -th9, -th10).

MuJoCo is optional: it is imported only by the functions that need it
(:func:`require_mujoco`), so this module imports without it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from bipedjax.model import Config

__all__ = [
    "CM",
    "JOINT_NAMES",
    "SIDES",
    "SITE_NAMES",
    "SimConfig",
    "build_mjcf",
    "build_model",
    "pose_qpos",
    "require_mujoco",
    "theta_to_qpos",
]

#: What to tell a user without MuJoCo (the package is installed from its clone).
MUJOCO_MISSING = ("MuJoCo is not installed: run `.venv/bin/pip install mujoco` "
                  "(or `pip install -e '.[sim]'` in the clone)")

CM = 0.01  # m per cm
G_TO_KG = 1e-3

SIDES = ("left", "right")
_JOINTS = ("hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
#: MuJoCo joint (and actuator) names, in qpos[7:] / ctrl order.
JOINT_NAMES = tuple(f"{s}_{j}" for s in SIDES for j in _JOINTS)
_POINT_SITES = ("ankle", "knee", "hip")
_CORNERS = ("toe_out", "toe_in", "heel_in", "heel_out")
#: Sites recorded every physics step (positions in ``SimResult.sites``), in this order.
SITE_NAMES = (
    ("trunk", "waist")
    + tuple(f"{s}_{p}" for s in SIDES for p in _POINT_SITES + ("sole",))
    + tuple(f"{s}_{c}" for s in SIDES for c in _CORNERS)
)


# ----------------------------------------------------------------------------- config
@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Settings of the physics check (lengths in cm, like :class:`bipedjax.Config`).

    Robot and contact: ``foot_length`` x ``foot_width`` x ``foot_thickness`` box feet
    (cm; centred under the ankle, sole d1 below the ankle axes), ``friction`` the
    sliding friction coefficient of feet and floor, ``contact_timeconst`` (s) the
    MuJoCo contact stiffness time constant (solref), ``point_radius`` (cm): each point
    mass gets the inertia of a solid sphere of this radius, ``armature`` (kg m^2)
    the reflected rotor inertia of each servo.

    Servos: MuJoCo ``position`` actuators, torque = kp (target - q) - kv qdot,
    ``kp`` (N m/rad), ``kv`` (N m s/rad), clipped to +-``torque_limit`` (N m; 0 for
    none).

    Integration: ``timestep`` (s), MuJoCo's "implicitfast" integrator.

    Run: ``settle_time`` (s) at the first pose before the playback starts,
    ``hold_time`` (s) at the last target after the last step, ``after_fall`` (s)
    simulated after a fall is detected (for the pictures), then the run stops.

    Falls: the trunk mass point drops below ``fall_height_frac`` of its height at
    the start of the playback, or the trunk tilts more than ``fall_tilt_deg``.

    Output: ``fps`` and ``gif_size`` (width, height) of the animation.
    """

    foot_length: float = 10.0
    foot_width: float = 6.0
    foot_thickness: float = 1.0
    friction: float = 1.0
    contact_timeconst: float = 0.005
    point_radius: float = 1.0
    armature: float = 1e-4
    kp: float = 20.0
    kv: float = 0.3
    torque_limit: float = 2.0
    timestep: float = 0.0005
    settle_time: float = 0.5
    hold_time: float = 0.5
    after_fall: float = 0.5
    fall_height_frac: float = 0.7
    fall_tilt_deg: float = 30.0
    fps: float = 25.0
    gif_size: tuple[int, int] = (480, 360)

    def __post_init__(self) -> None:
        positive = ("foot_length", "foot_width", "foot_thickness", "friction", "contact_timeconst",
                    "point_radius", "kp", "timestep", "fps")
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"SimConfig.{name}={v!r}: allowed a finite number > 0")
        for name in ("armature", "kv", "torque_limit", "settle_time", "hold_time", "after_fall"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"SimConfig.{name}={v!r}: allowed a finite number >= 0")
        if not 0.0 < self.fall_height_frac < 1.0:
            raise ValueError(f"SimConfig.fall_height_frac={self.fall_height_frac!r}: allowed (0, 1)")
        if not 0.0 < self.fall_tilt_deg < 180.0:
            raise ValueError(f"SimConfig.fall_tilt_deg={self.fall_tilt_deg!r}: allowed (0, 180)")
        if self.contact_timeconst < 2 * self.timestep:
            raise ValueError(
                f"SimConfig.contact_timeconst={self.contact_timeconst!r}: allowed >= 2 timestep "
                f"= {2 * self.timestep} (MuJoCo's soft contacts need it)")
        size = tuple(int(v) for v in self.gif_size)
        if len(size) != 2 or min(size) < 16:
            raise ValueError(f"SimConfig.gif_size={self.gif_size!r}: allowed (width, height) >= 16")
        object.__setattr__(self, "gif_size", size)

    def replace(self, **changes: Any) -> "SimConfig":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python view for JSON (gif_size as a list)."""
        d = dataclasses.asdict(self)
        d["gif_size"] = list(self.gif_size)
        return d


# ----------------------------------------------------------------------------- model
def _f(x: float) -> str:
    return f"{x:.9g}"


def _vec(*xs: float) -> str:
    return " ".join(_f(x) for x in xs)


def build_mjcf(config: Config = Config(), sim_config: SimConfig = SimConfig()) -> str:
    """The MJCF (XML string, SI units) of the robot of MODEL.md §1 on a floor.

    Bodies: ``trunk`` (free joint; frame origin at the waist centre, the trunk mass
    m0 at (0, 0, d0/2)); per leg ``{side}_hip_roll_link`` (hip roll joint at the hip
    point (0, +-w/2, -d4), mass m there), ``{side}_thigh`` (hip pitch, mass m at the
    hip point), ``{side}_shank`` (knee pitch at d3 below the hip, mass m at the knee),
    ``{side}_ankle_link`` (ankle pitch at d2 below the knee, mass m at the ankle),
    ``{side}_foot`` (ankle roll, mass m at the ankle, box foot with its sole d1 below
    the ankle). So each of the 10 joints carries one link mass m at its joint point:
    ankle 2m, knee m, hip 2m per leg, as MODEL.md's 7 mass points. All geoms are
    massless (explicit ``inertial``): only the feet (and the trunk, for falls)
    collide with the floor; legs do not collide with each other.
    """
    c, s = config, sim_config
    m, m0 = c.link_mass * G_TO_KG, c.trunk_mass * G_TO_KG
    r = s.point_radius * CM
    i_link, i_trunk = 0.4 * m * r * r, 0.4 * m0 * r * r
    d0, d1, d2, d3, d4, w = (v * CM for v in (c.d0, c.d1, c.d2, c.d3, c.d4, c.w))
    fl, fw, ft = s.foot_length * CM, s.foot_width * CM, s.foot_thickness * CM
    grav = c.g * CM
    frange = (f'forcerange="{_vec(-s.torque_limit, s.torque_limit)}"' if s.torque_limit > 0 else "")
    link_r = 0.004

    def inertial(mass: float, inert: float, z: float = 0.0) -> str:
        return f'<inertial pos="{_vec(0, 0, z)}" mass="{_f(mass)}" diaginertia="{_vec(inert, inert, inert)}"/>'

    def ball(name: str) -> str:
        return f'<geom name="{name}_mass" class="visual" type="sphere" size="{_f(r)}" rgba=".9 .5 .1 1"/>'

    legs = []
    for side, sign in (("left", 1.0), ("right", -1.0)):
        inner = -sign  # the inner edge of each foot faces the other leg
        hw, hl = 0.5 * fw, 0.5 * fl
        corners = {
            "toe_out": (hl, -inner * hw), "toe_in": (hl, inner * hw),
            "heel_in": (-hl, inner * hw), "heel_out": (-hl, -inner * hw),
        }
        corner_sites = "\n".join(
            f'            <site name="{side}_{k}" pos="{_vec(x, y, -d1)}" size="0.002"/>'
            for k, (x, y) in corners.items()
        )
        legs.append(f"""
    <body name="{side}_hip_roll_link" pos="{_vec(0, sign * 0.5 * w, -d4)}">
      <joint name="{side}_hip_roll" axis="1 0 0"/>
      {inertial(m, i_link)}
      <site name="{side}_hip" size="0.003"/>
      <body name="{side}_thigh">
        <joint name="{side}_hip_pitch" axis="0 1 0"/>
        {inertial(m, i_link)}
        {ball(side + "_hip")}
        <geom class="visual" type="capsule" fromto="{_vec(0, 0, 0, 0, 0, -d3)}" size="{_f(link_r)}"/>
        <body name="{side}_shank" pos="{_vec(0, 0, -d3)}">
          <joint name="{side}_knee" axis="0 1 0"/>
          {inertial(m, i_link)}
          {ball(side + "_knee")}
          <site name="{side}_knee" size="0.003"/>
          <geom class="visual" type="capsule" fromto="{_vec(0, 0, 0, 0, 0, -d2)}" size="{_f(link_r)}"/>
          <body name="{side}_ankle_link" pos="{_vec(0, 0, -d2)}">
            <joint name="{side}_ankle_pitch" axis="0 1 0"/>
            {inertial(m, i_link)}
            <body name="{side}_foot">
              <joint name="{side}_ankle_roll" axis="1 0 0"/>
              {inertial(m, i_link)}
              {ball(side + "_ankle")}
              <site name="{side}_ankle" size="0.003"/>
              <site name="{side}_sole" pos="{_vec(0, 0, -d1)}" size="0.003"/>
{corner_sites}
              <geom class="visual" type="capsule" fromto="{_vec(0, 0, 0, 0, 0, -d1 + ft)}" size="{_f(link_r)}"/>
              <geom name="{side}_foot" class="foot" type="box" pos="{_vec(0, 0, -d1 + 0.5 * ft)}"
                    size="{_vec(hl, hw, 0.5 * ft)}"/>
            </body>
          </body>
        </body>
      </body>
    </body>""")
    actuators = "\n".join(f'    <position name="{j}" joint="{j}" class="servo"/>' for j in JOINT_NAMES)
    return f"""<mujoco model="bipedjax">
  <!-- built by bipedjax.sim.build_mjcf from Config {c.to_dict()} and SimConfig {s.to_dict()}; SI units -->
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="{_f(s.timestep)}" gravity="{_vec(0, 0, -grav)}" integrator="implicitfast" cone="elliptic"/>
  <size memory="4M"/>
  <visual><global offwidth="{max(640, s.gif_size[0])}" offheight="{max(480, s.gif_size[1])}"/></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256" rgb1=".82 .85 .88" rgb2=".62 .66 .7"/>
    <material name="grid" texture="grid" texrepeat="20 20" reflectance="0"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1=".75 .85 .95" rgb2="1 1 1" width="64" height="64"/>
  </asset>
  <default>
    <joint armature="{_f(s.armature)}" damping="0" limited="false"/>
    <geom contype="0" conaffinity="0" density="0"/>
    <default class="visual"><geom contype="0" conaffinity="0" group="1" rgba=".35 .45 .7 1"/></default>
    <default class="foot">
      <geom contype="0" conaffinity="1" condim="3" friction="{_vec(s.friction, 0.005, 0.0001)}"
            solref="{_vec(s.contact_timeconst, 1)}" rgba=".25 .25 .3 1"/>
    </default>
    <default class="servo"><position kp="{_f(s.kp)}" kv="{_f(s.kv)}" {frange}/></default>
  </default>
  <worldbody>
    <light name="sun" pos="0 0 2" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="1" conaffinity="0"
          condim="3" friction="{_vec(s.friction, 0.005, 0.0001)}" solref="{_vec(s.contact_timeconst, 1)}"/>
    <body name="trunk" pos="{_vec(0, 0, d1 + d2 + d3 + d4)}">
      <freejoint name="root"/>
      {inertial(m0, i_trunk, 0.5 * d0)}
      <site name="waist" pos="0 0 0" size="0.003"/>
      <site name="trunk" pos="{_vec(0, 0, 0.5 * d0)}" size="0.003"/>
      <geom name="trunk" type="box" pos="{_vec(0, 0, 0.5 * d0)}" size="{_vec(0.02, 0.5 * w, 0.5 * d0)}"
            contype="0" conaffinity="1" rgba=".55 .6 .75 .6"/>
      <geom name="trunk_mass" class="visual" type="sphere" pos="{_vec(0, 0, 0.5 * d0)}" size="{_f(1.5 * r)}"
            rgba=".9 .5 .1 1"/>
      <geom class="visual" type="capsule" fromto="{_vec(0, 0, 0, 0, 0, -d4)}" size="{_f(link_r)}"/>
      <geom class="visual" type="capsule" fromto="{_vec(0, 0.5 * w, -d4, 0, -0.5 * w, -d4)}" size="{_f(link_r)}"/>
{"".join(legs)}
    </body>
  </worldbody>
  <actuator>
{actuators}
  </actuator>
</mujoco>
"""


def build_model(config: Config = Config(), sim_config: SimConfig = SimConfig()):
    """The compiled ``mujoco.MjModel`` of :func:`build_mjcf`.

    Raises:
      ImportError: MuJoCo is not installed (:func:`require_mujoco`).
    """
    mujoco = require_mujoco()
    return mujoco.MjModel.from_xml_string(build_mjcf(config, sim_config))


def require_mujoco():
    """The ``mujoco`` module, imported on first use.

    Raises:
      ImportError: MuJoCo is not installed; the message says how to install it.
    """
    try:
        import mujoco
    except ImportError as e:
        raise ImportError(MUJOCO_MISSING) from e
    return mujoco


# ----------------------------------------------------------------------------- angle mapping
_LEFT_SUPPORT = (np.array([4, 3, 2, 1, 0, 5, 6, 7, 8, 9]), np.array([1, -1, 1, -1, 1, 1, -1, 1, -1, 1.0]))
_RIGHT_SUPPORT = (np.array([5, 6, 7, 8, 9, 4, 3, 2, 1, 0]), np.array([-1, -1, 1, -1, -1, -1, -1, 1, -1, -1.0]))


def theta_to_qpos(theta, support: str = "left") -> np.ndarray:
    """The paper's ten angles theta1..theta10 -> the MuJoCo joint angles.

    Args:
      theta: (..., 10) angles in rad (MODEL.md §3 order; theta1..5 the support leg
        from ankle roll up to hip roll, theta6..10 the swing leg from hip roll down).
      support: "left" (the model's frame: left leg supports, the swing foot at
        y = -w) or "right" (the mirror image, y -> -y: the right leg supports).

    Returns:
      (..., 10) qpos of :data:`JOINT_NAMES` (left hip roll .. left ankle roll,
      right hip roll .. right ankle roll), rad.
    """
    theta = np.asarray(theta, dtype=np.float64)
    if support == "left":
        idx, sign = _LEFT_SUPPORT
    elif support == "right":
        idx, sign = _RIGHT_SUPPORT
    else:
        raise ValueError(f"support={support!r}: allowed 'left' or 'right'")
    return theta[..., idx] * sign


def pose_qpos(theta, points, config: Config = Config(), support: str = "left",
              origin=(0.0, 0.0, 0.0), yaw: float = 0.0) -> np.ndarray:
    """Full qpos (17,) placing the robot at one model pose (trunk upright).

    The trunk (free joint, at the waist centre) is put where the model's points say,
    in the frame of the support sole: model point P -> origin + Rz(yaw) (Px, +-Py, Pz)
    (y mirrored for ``support="right"``), origin in cm.

    Args:
      theta: (10,) paper angles, rad.  points: (7, 3) the model's mass points, cm.
    """
    pts = np.asarray(points, dtype=np.float64)
    mirror = 1.0 if support == "left" else -1.0
    waist = 0.5 * (pts[2] + pts[5]) + np.array([0.0, 0.0, config.d4])
    local = np.array([waist[0], mirror * waist[1], waist[2]])
    cz, sz = math.cos(yaw), math.sin(yaw)
    world = np.asarray(origin, dtype=np.float64) + np.array(
        [cz * local[0] - sz * local[1], sz * local[0] + cz * local[1], local[2]])
    q = np.zeros(17)
    q[0:3] = world * CM
    q[3:7] = (math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw))
    q[7:] = theta_to_qpos(theta, support)
    return q
