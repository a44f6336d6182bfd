"""The robot of MODEL.md §1 (its 7 mass points, paper §4, Fig. 4-5) as MJCF, the physics settings
(:class:`SimConfig`) and the paper's angles (eq. 4, MODEL.md §3) as its joints (docs/SIM.md).
MuJoCo is imported only on use.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping

import numpy as np

from bipedjax.errors import ParamError, refuse_unknown
from bipedjax.model import Config

__all__ = [
    "CM",
    "JOINT_NAMES",
    "KGF_CM",
    "MG996R",
    "SENSORS",
    "SERVO",
    "SIDES",
    "SITE_NAMES",
    "ServoClass",
    "SimConfig",
    "build_mjcf",
    "build_model",
    "pose_qpos",
    "require_mujoco",
    "sensor_slices",
    "theta_to_qpos",
]

CM = 0.01  # m per cm

SIDES = ("left", "right")
_JOINTS = ("hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
#: MuJoCo joint (and actuator) names, in qpos[7:] / ctrl order.
JOINT_NAMES = tuple(f"{s}_{j}" for s in SIDES for j in _JOINTS)
_CORNERS = ("toe_out", "toe_in", "heel_in", "heel_out")
#: Sites recorded every physics step (positions in ``SimResult.sites``), in this order.
SITE_NAMES = (
    ("trunk", "waist")
    + tuple(f"{s}_{p}" for s in SIDES for p in ("ankle", "knee", "hip", "sole"))
    + tuple(f"{s}_{c}" for s in SIDES for c in _CORNERS)
)
#: The sensors of ``build_mjcf(..., sensors=True)``, in ``sensordata`` order: (name, width).
#: Positions in m, quaternions (w, x, y, z) of the site frames (= their bodies'); per foot a
#: ``contact`` sensor with ``reduce="netforce"``: found (number of contacts), the net force on
#: the foot in the world frame (N) and the point it acts at (m: the force-weighted centroid of
#: the contact points, i.e. that foot's centre of pressure on a flat floor).
SENSORS = (("trunk_pos", 3), ("trunk_quat", 4)) + tuple(
    (f"{s}_{k}", n)
    for s in SIDES
    for k, n in (("sole_pos", 3), ("sole_quat", 4), ("found", 1), ("force", 3), ("cop", 3))
)


def sensor_slices() -> dict[str, slice]:
    """Where each of :data:`SENSORS` lies in ``sensordata``: name -> slice."""
    out, i = {}, 0
    for name, n in SENSORS:
        out[name] = slice(i, i + n)
        i += n
    return out


def _sensor_block() -> str:
    rows = [
        '    <framepos name="trunk_pos" objtype="site" objname="trunk"/>',
        '    <framequat name="trunk_quat" objtype="site" objname="trunk"/>',
    ]
    for s in SIDES:
        rows += [
            f'    <framepos name="{s}_sole_pos" objtype="site" objname="{s}_sole"/>',
            f'    <framequat name="{s}_sole_quat" objtype="site" objname="{s}_sole"/>',
            f'    <contact name="{s}_contact" geom1="{s}_foot" geom2="floor" '
            'data="found force pos" reduce="netforce"/>',
        ]
    return "  <sensor>\n" + "\n".join(rows) + "\n  </sensor>\n"


KGF_CM = 9.80665 * CM  # N m per kgf cm


@dataclasses.dataclass(frozen=True)
class ServoClass:
    """A hobby servo's datasheet numbers: the one home of the playback's servo limits."""

    name: str
    voltage: float  # V, the datasheet's operating point used
    stall_torque: float  # N m at that voltage
    no_load_speed: float  # rad/s at that voltage
    source: str

    def to_dict(self) -> dict[str, Any]:
        """JSON view, with the limits also in the datasheet's units."""
        return {
            **dataclasses.asdict(self),
            "stall_torque_kgf_cm": self.stall_torque / KGF_CM,
            "no_load_speed_deg_s": math.degrees(self.no_load_speed),
        }


#: The servo class of the robot (about 0.9 kg, 30 cm, 12 cm legs): TowerPro MG996R at 4.8 V.
MG996R = ServoClass(
    name="TowerPro MG996R",
    voltage=4.8,
    stall_torque=9.4 * KGF_CM,
    no_load_speed=math.radians(60.0) / 0.17,
    source="TowerPro MG996R datasheet: stall torque 9.4 kgf cm (4.8 V), 11 kgf cm (6 V); "
    "operating speed 0.17 s/60 deg (4.8 V), 0.14 s/60 deg (6 V), no load",
)
#: The servo class the playback's defaults (``SimConfig.torque_limit``, ``servo_speed``) are.
SERVO = MG996R


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Settings of the physics check, validated; docs/SIM.md tables every field's meaning.

    The robot's geometry and masses, the foot's sole included, are the :class:`Config`'s;
    ``foot_thickness`` (the box's height above the sole) only shapes the collision box.
    """

    foot_thickness: float = 1.0  # cm, the box feet's height (their sole: Config.foot_*)
    friction: float = 1.0
    contact_timeconst: float = 0.005  # s, MuJoCo's solref
    point_radius: float = 1.0  # cm, the sphere inertia of each point mass
    armature: float = 1e-4  # kg m^2
    kp: float = 20.0  # N m/rad; servo torque = kp (target - q) - kv qdot
    kv: float = 0.3  # N m s/rad
    torque_limit: float = SERVO.stall_torque  # N m, the actuators' forcerange; 0 for none
    servo_speed: float = SERVO.no_load_speed  # rad/s, the servo targets' rate limit; 0: none
    timestep: float = 0.0005  # s, "implicitfast"
    settle_time: float = 0.5  # s
    hold_time: float = 0.5  # s
    after_fall: float = 0.5  # s
    fall_height_frac: float = 0.7  # fall: the trunk point below this x its start height
    fall_tilt_deg: float = 30.0  # fall: the trunk tilted more than this, deg
    fps: float = 25.0  # of the animation
    gif_size: tuple[int, int] = (480, 360)  # (width, height) of the animation

    def __post_init__(self) -> None:
        positive = (
            "foot_thickness",
            "friction",
            "contact_timeconst",
            "point_radius",
            "kp",
            "timestep",
            "fps",
        )
        non_negative = (
            "armature",
            "kv",
            "torque_limit",
            "servo_speed",
            "settle_time",
            "hold_time",
            "after_fall",
        )
        for name in positive + non_negative + ("fall_height_frac", "fall_tilt_deg"):
            v, strict = getattr(self, name), name not in non_negative
            ok = (
                isinstance(v, (int, float, np.integer, np.floating))
                and not isinstance(v, bool)
                and math.isfinite(v)
                and (v > 0 if strict else v >= 0)
            )
            if not ok:
                bound = "> 0" if strict else ">= 0"
                raise ValueError(f"SimConfig.{name}={v!r}: allowed a finite number {bound}")
            object.__setattr__(self, name, float(v))
        for name, hi in (("fall_height_frac", 1), ("fall_tilt_deg", 180)):
            if not 0.0 < getattr(self, name) < hi:
                raise ValueError(f"SimConfig.{name}={getattr(self, name)!r}: allowed (0, {hi})")
        if self.contact_timeconst < 2 * self.timestep:
            raise ValueError(
                f"SimConfig.contact_timeconst={self.contact_timeconst!r}: allowed >= 2 timestep "
                f"= {2 * self.timestep} (MuJoCo's soft contacts need it)"
            )
        size = self.gif_size
        if (
            not isinstance(size, (tuple, list))
            or len(size) != 2
            or not all(
                isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= 16
                for v in size
            )
        ):
            raise ValueError(
                f"SimConfig.gif_size={size!r}: allowed (width, height), integers >= 16"
            )
        object.__setattr__(self, "gif_size", tuple(int(v) for v in size))

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python view for JSON (gif_size as a list)."""
        return {**dataclasses.asdict(self), "gif_size": list(self.gif_size)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], base: "SimConfig | None" = None) -> "SimConfig":
        """``base`` (default ``SimConfig()``) with the fields of ``d``, validated.

        Raises:
          ValueError: ``"SimConfig.<name>=...: allowed ..."``; an unknown key names the nearest
            field; ``foot_length`` / ``foot_width`` say that the foot is the Config's.
        """
        names = [f.name for f in dataclasses.fields(cls)]
        for key in d:
            if key in _ROBOT_FIELDS:
                raise ValueError(
                    f"SimConfig.{key}: not a physics setting; the robot's {key} is "
                    f"Config.{key} (the robot file's top level), which the model, the figures "
                    "and MuJoCo all use"
                )
        refuse_unknown(map(str, d), names, "SimConfig")
        return dataclasses.replace(base or cls(), **dict(d))


#: Config fields the MJCF takes from the Config (refused in a SimConfig dict).
_ROBOT_FIELDS = (
    "d0",
    "d1",
    "d2",
    "d3",
    "d4",
    "w",
    "link_mass",
    "trunk_mass",
    "g",
    "foot_length",
    "foot_width",
)


def _vec(*xs: float) -> str:
    return " ".join(f"{x:.9g}" for x in xs)


def build_mjcf(
    config: Config = Config(), sim_config: SimConfig = SimConfig(), *, sensors: bool = False
) -> str:
    """The MJCF of the robot of MODEL.md §1 on a floor (docs/SIM.md, "What is modelled").

    Args:
      config, sim_config: the robot (geometry, masses, g, the feet's sole); the physics
        settings (servos, contact, integration, the feet's thickness).
      sensors: add the sensors of :data:`SENSORS` (the batched runs of
        :mod:`bipedjax.sim.batch` read them; they do not change the dynamics).

    Returns:
      The XML string, SI units.
    """
    c, s = config, sim_config
    m, m0 = c.link_mass * 1e-3, c.trunk_mass * 1e-3  # g -> kg
    r = s.point_radius * CM
    i_link, i_trunk = 0.4 * m * r * r, 0.4 * m0 * r * r
    d0, d1, d2, d3, d4, w = (v * CM for v in (c.d0, c.d1, c.d2, c.d3, c.d4, c.w))
    hl, hw, ft = 0.5 * (c.foot_length * CM), 0.5 * (c.foot_width * CM), s.foot_thickness * CM
    grav = c.g * CM
    frange = f'forcerange="{_vec(-s.torque_limit, s.torque_limit)}"' if s.torque_limit > 0 else ""

    def inertial(mass: float, inert: float, z: float = 0.0) -> str:
        return (
            f'<inertial pos="{_vec(0, 0, z)}" mass="{mass:.9g}" '
            f'diaginertia="{_vec(inert, inert, inert)}"/>'
        )

    def ball(name: str) -> str:
        return (
            f'<geom name="{name}_mass" class="visual" type="sphere" size="{r:.9g}" '
            'rgba=".9 .5 .1 1"/>'
        )

    def capsule(*fromto: float) -> str:  # a link, drawn only
        return f'<geom class="visual" type="capsule" fromto="{_vec(*fromto)}" size="0.004"/>'

    legs = []
    for side, sign in (("left", 1.0), ("right", -1.0)):
        inner = -sign  # the inner edge of each foot faces the other leg
        corner_sites = "\n".join(
            f'            <site name="{side}_{k}" pos="{_vec(sx * hl, sy * inner * hw, -d1)}" size="0.002"/>'
            for k, (sx, sy) in zip(_CORNERS, ((1, -1), (1, 1), (-1, 1), (-1, -1)))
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
        {capsule(0, 0, 0, 0, 0, -d3)}
        <body name="{side}_shank" pos="{_vec(0, 0, -d3)}">
          <joint name="{side}_knee" axis="0 1 0"/>
          {inertial(m, i_link)}
          {ball(side + "_knee")}
          <site name="{side}_knee" size="0.003"/>
          {capsule(0, 0, 0, 0, 0, -d2)}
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
              {capsule(0, 0, 0, 0, 0, -d1 + ft)}
              <geom name="{side}_foot" class="foot" type="box" pos="{_vec(0, 0, -d1 + 0.5 * ft)}"
                    size="{_vec(hl, hw, 0.5 * ft)}"/>
            </body>
          </body>
        </body>
      </body>
    </body>""")
    actuators = "\n".join(
        f'    <position name="{j}" joint="{j}" class="servo"/>' for j in JOINT_NAMES
    )
    return f"""<mujoco model="bipedjax">
  <!-- built by bipedjax.sim.build_mjcf from Config {c.to_dict()} and SimConfig {s.to_dict()}; SI units -->
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="{s.timestep:.9g}" gravity="{_vec(0, 0, -grav)}" integrator="implicitfast" cone="elliptic"/>
  <size memory="4M"/>
  <visual><global offwidth="{max(640, s.gif_size[0])}" offheight="{max(480, s.gif_size[1])}"/></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256" rgb1=".82 .85 .88" rgb2=".62 .66 .7"/>
    <material name="grid" texture="grid" texrepeat="20 20" reflectance="0"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1=".75 .85 .95" rgb2="1 1 1" width="64" height="64"/>
  </asset>
  <default>
    <joint armature="{s.armature:.9g}" damping="0" limited="false"/>
    <geom contype="0" conaffinity="0" density="0"/>
    <default class="visual"><geom contype="0" conaffinity="0" group="1" rgba=".35 .45 .7 1"/></default>
    <default class="foot">
      <geom contype="0" conaffinity="1" condim="3" friction="{_vec(s.friction, 0.005, 0.0001)}"
            solref="{_vec(s.contact_timeconst, 1)}" rgba=".25 .25 .3 1"/>
    </default>
    <default class="servo"><position kp="{s.kp:.9g}" kv="{s.kv:.9g}" {frange}/></default>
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
      <geom name="trunk_mass" class="visual" type="sphere" pos="{_vec(0, 0, 0.5 * d0)}" size="{1.5 * r:.9g}"
            rgba=".9 .5 .1 1"/>
      {capsule(0, 0, 0, 0, 0, -d4)}
      {capsule(0, 0.5 * w, -d4, 0, -0.5 * w, -d4)}
{"".join(legs)}
    </body>
  </worldbody>
  <actuator>
{actuators}
  </actuator>
{_sensor_block() if sensors else ""}</mujoco>
"""


def build_model(
    config: Config = Config(), sim_config: SimConfig = SimConfig(), *, sensors: bool = False
):
    """The compiled ``mujoco.MjModel`` of :func:`build_mjcf` (``sensors`` as there).

    Raises:
      ImportError: MuJoCo is not installed (:func:`require_mujoco`).
    """
    return require_mujoco().MjModel.from_xml_string(build_mjcf(config, sim_config, sensors=sensors))


def require_mujoco():
    """The ``mujoco`` module, imported on first use.

    Raises:
      ImportError: MuJoCo is not installed; the message says how to install it.
    """
    try:
        import mujoco
    except ImportError as e:
        raise ImportError(
            "MuJoCo is not installed (a dependency of bipedjax): run "
            "`.venv/bin/pip install mujoco`, or `pip install -e .` again in the "
            "clone"
        ) from e
    return mujoco


# support -> (paper angle index, sign) of each joint of JOINT_NAMES (docs/SIM.md's table)
_ANGLE_MAP = {
    "left": (
        np.array([4, 3, 2, 1, 0, 5, 6, 7, 8, 9]),
        np.array([1, -1, 1, -1, 1, 1, -1, 1, -1, 1.0]),
    ),
    "right": (
        np.array([5, 6, 7, 8, 9, 4, 3, 2, 1, 0]),
        np.array([-1, -1, 1, -1, -1, -1, -1, 1, -1, -1.0]),
    ),
}


def theta_to_qpos(theta, support: str = "left") -> np.ndarray:
    """The paper's ten angles theta1..theta10 -> the MuJoCo joint angles (docs/SIM.md's table).

    Args:
      theta: (..., 10) angles in rad, MODEL.md §3 order.
      support: "left" (the model's frame) or "right" (its mirror image, y -> -y).

    Returns:
      (..., 10) qpos of :data:`JOINT_NAMES`, rad.
    """
    if support not in _ANGLE_MAP:
        raise ParamError("support", support, "allowed 'left' or 'right'")
    idx, sign = _ANGLE_MAP[support]
    return np.asarray(theta, dtype=np.float64)[..., idx] * sign


def pose_qpos(theta, points, config: Config = Config(), support: str = "left") -> np.ndarray:
    """Full qpos placing the robot at one model pose, trunk upright at the model's waist.

    Args:
      theta: (10,) paper angles, rad.  points: (7, 3) the model's mass points, cm.
      config: the model configuration (d4).
      support: as for :func:`theta_to_qpos` (the support sole's frame, y mirrored for "right").

    Returns:
      (17,) qpos (SI).
    """
    pts = np.asarray(points, dtype=np.float64)
    waist = 0.5 * (pts[2] + pts[5]) + np.array([0.0, 0.0, config.d4])
    mirror = np.array([1.0, 1.0 if support == "left" else -1.0, 1.0])
    return np.concatenate(
        [
            waist * mirror * CM,
            [1.0, 0.0, 0.0, 0.0],  # the identity quaternion
            theta_to_qpos(theta, support),
        ]
    )
