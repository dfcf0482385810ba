"""The three-legged spherical robot as an ``MjSpec``, built from named constants.

Layout (body frame: x forward, y left, z up, origin at the sphere centre):

* **Body.** Two hemispherical shells of radius ``shell_radius``. The lower shell carries the
  battery (low, to keep the centre of mass down), the electronics, the three leg hips and the
  two IR sensors; it has one slot per leg. The upper shell is a lid on the body hinge (M7) at
  the rear of the rim; it swings backwards by ``lid_open_angle`` to open the body. A primitive
  sphere of the shell radius does the body's collisions, so the closed robot rolls like a ball
  (a faceted mesh sphere does not); the shell meshes are for looks, and the opened lid also
  collides with walls.
* **Legs.** Three identical legs, 120 deg apart: the rear leg (M1 joint, M2 wheel) at yaw 180 deg,
  the front-left leg (M5 joint, M4 wheel) at +60 deg and the front-right leg (M3 joint, M6
  wheel) at -60 deg (see :mod:`robot.mapping` for why). Each hip is a hinge; on the rear leg
  its axis is tangential, on the front legs it is turned by ``hip_turn`` about the vertical
  (mirrored left/right), which makes the front legs' swing push partly along the braked
  wheels' rolling direction: that is what lets the legs sidestep. Joint angle 0 is the leg
  folded inside the lower shell, wheel near the body axis (``fold_radius``);
  ``leg_stance_angle`` is the stance; positive is outwards. Each leg swings out through its
  slot in the lower shell, below the rim, so legs and lid never meet.
* **Wheels.** An omnidirectional wheel on each leg end, axle along the leg's radial direction
  (turned by ``wheel_toe`` about the vertical on the front legs), so the drive direction is
  tangential, as on a three-wheeled "kiwi" base. Two wheel models: ``"friction"`` (one capsule
  per wheel along the axle, with direction-dependent friction against the ground through an
  explicit contact pair: low along the axle, where the rollers roll, high along the rolling
  direction) and ``"rollers"`` (explicit passive rollers on hinges around the rim).
* **Sensors.** Two rangefinders at +-15 deg yaw on the front of the lower shell, an accelerometer
  and a gyro beside it, a potentiometer (joint position sensor) on every leg joint and the body
  hinge, and the wheel speeds.

Units: SI (m, kg, s, rad, N, N*m) throughout.

**Where the numbers live.** The robot's physical constants are :class:`RobotParams`
(:mod:`robot.params`); constants that only keep the model well made sit beside the parts they
shape, each with its unit. The builder is one function per part, in the order the bodies appear
in the MJCF: the shell, the sensor sites, the lid and the legs (:mod:`robot.parts`), the wheels
(:mod:`robot.wheels`), then here the actuators and the sensors, the arena
(:data:`ARENA_BUILDERS`) and the world (:func:`_add_world`).
"""

from __future__ import annotations

from pathlib import Path

import mujoco

from robot.arenas import ARENA_BUILDERS, ARENAS, GROUND_BIT, ArenaConfig, _add_obstacles
from robot.params import (
    LEG_NAMES,
    LEG_YAW_DEG,
    MECHANICS,
    SWEEP_CLEARANCE,
    Leg,
    RobotParams,
    leg_layout,
    with_mechanics,
)
from robot.parts import (
    COLORS,
    GROUND_ROLLING_FRICTION,
    GROUND_TORSIONAL_FRICTION,
    _add_leg,
    _add_lid,
    _add_sensor_sites,
    _add_shell,
    leg_joint_range,
)
from robot.wheels import (
    SHAPED_GROUND_ARENAS,
    WHEEL_MODELS,
    WheelGrounds,
    _add_wheel,
    _add_wheel_pairs,
    ground_plane,
    wheel_grounds,
)

__all__ = [
    "COLORS",
    "LEG_NAMES",
    "LEG_YAW_DEG",
    "MECHANICS",
    "MESH_DIR",
    "SHAPED_GROUND_ARENAS",
    "START_CLEARANCE",
    "STATIC_DIR",
    "SWEEP_CLEARANCE",
    "WHEEL_MODELS",
    "Leg",
    "RobotParams",
    "WheelGrounds",
    "build_spec",
    "closed_com_depth",
    "ground_plane",
    "leg_joint_range",
    "leg_layout",
    "wheel_grounds",
    "with_mechanics",
]

STATIC_DIR = Path(__file__).resolve().parent.parent / "static_models"
MESH_DIR = STATIC_DIR / "meshes"
#: A robot placed on the ground starts this far above it, so it starts out of contact.
START_CLEARANCE = 0.002  # m


def _add_actuators(spec: mujoco.MjSpec, legs: list[Leg], p: RobotParams) -> None:
    """Leg servos, the body hinge servo, and two actuators per wheel motor. Their order is not
    M1..M7: see :mod:`robot.mapping`."""
    for leg in legs:
        a = spec.add_actuator(
            name=f"leg_{leg.name}", target=f"leg_{leg.name}", trntype=mujoco.mjtTrn.mjTRN_JOINT
        )
        a.set_to_position(kp=p.leg_kp, dampratio=1.0)
        a.forcelimited = True
        a.forcerange = [-p.leg_torque, p.leg_torque]
        a.ctrlrange = leg_joint_range(p)
        a.ctrllimited = True
    a = spec.add_actuator(name="body_hinge", target="body_hinge", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    a.set_to_position(kp=p.lid_kp, dampratio=1.0)
    a.forcelimited = True
    a.forcerange = [-p.lid_torque, p.lid_torque]
    for leg in legs:
        # Wheel torque = drive - gain * speed * damp, with drive = gain*|M|*target speed and
        # damp = |M|: a speed loop whose gain scales with |M|, so M = 0 gives zero torque.
        a = spec.add_actuator(
            name=f"wheel_{leg.name}_drive",
            target=f"wheel_{leg.name}",
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
        )
        a.set_to_motor()
        a = spec.add_actuator(
            name=f"wheel_{leg.name}_damp",
            target=f"wheel_{leg.name}",
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
        )
        a.gaintype = mujoco.mjtGain.mjGAIN_AFFINE
        a.gainprm[0:3] = [0.0, 0.0, -1.0]
        a.biastype = mujoco.mjtBias.mjBIAS_NONE
        a.ctrllimited = True
        a.ctrlrange = [0.0, max(p.wheel_brake_gain, p.wheel_gain)]


def _add_sensors(spec: mujoco.MjSpec, legs: list[Leg]) -> None:
    """IR rangefinders, accelerometer, gyro, joint potentiometers and wheel speeds."""
    for side in ("left", "right"):
        s = spec.add_sensor(
            name=f"ir_{side}",
            type=mujoco.mjtSensor.mjSENS_RANGEFINDER,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"ir_{side}",
        )
        s.intprm[0] = 1 << int(mujoco.mjtRayDataField.mjRAYDATA_DIST)
    for name, kind in (
        ("accelerometer", mujoco.mjtSensor.mjSENS_ACCELEROMETER),
        ("gyro", mujoco.mjtSensor.mjSENS_GYRO),
    ):
        spec.add_sensor(name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="imu")
    joints = [(f"pot_{leg.name}", f"leg_{leg.name}") for leg in legs]
    for name, joint in [*joints, ("pot_body_hinge", "body_hinge")]:
        spec.add_sensor(
            name=name,
            type=mujoco.mjtSensor.mjSENS_JOINTPOS,
            objtype=mujoco.mjtObj.mjOBJ_JOINT,
            objname=joint,
        )
    for leg in legs:
        spec.add_sensor(
            name=f"wheel_speed_{leg.name}",
            type=mujoco.mjtSensor.mjSENS_JOINTVEL,
            objtype=mujoco.mjtObj.mjOBJ_JOINT,
            objname=f"wheel_{leg.name}",
        )


def _add_robot(spec: mujoco.MjSpec, p: RobotParams, wheels: str) -> None:
    """Add the robot (free body "body" and its children) to ``spec``."""
    if wheels not in WHEEL_MODELS:
        raise ValueError(f"wheels must be one of {WHEEL_MODELS}, not {wheels!r}")
    body = _add_shell(spec, p)
    _add_sensor_sites(body, p)
    _add_lid(body, p)
    legs = leg_layout(p)
    for leg in legs:
        lb, end = _add_leg(body, leg, p)
        _add_wheel(lb, leg, end, p, wheels)
    _add_actuators(spec, legs, p)
    _add_sensors(spec, legs)


#: The world every arena shares.
FLOOR_HALF_SIZE = 10.0  # m, the floor plane drawn (it collides everywhere)
OFFSCREEN_SIZE = (1280, 720)  # px, the largest frame robot.render draws
FLOOR_CHECKER_RGB = ([0.86, 0.86, 0.84], [0.78, 0.78, 0.76])
FLOOR_CHECKER_PX = 256  # texture side
FLOOR_CHECKER_REPEAT = 8  # checker tiles along each side of the floor
SUN_HEIGHT = 4.0  # m
SUN_DIFFUSE = [0.7, 0.7, 0.7]


def _add_world(spec: mujoco.MjSpec, params: RobotParams, name: str, meshdir: str) -> None:
    """Solver options, the floor with its checker texture, and the light."""
    spec.modelname = name
    spec.meshdir = meshdir
    spec.compiler.degree = False
    spec.option.timestep = params.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    spec.visual.global_.offwidth, spec.visual.global_.offheight = OFFSCREEN_SIZE
    rgb1, rgb2 = FLOOR_CHECKER_RGB
    spec.add_texture(
        name="grid",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        width=FLOOR_CHECKER_PX,
        height=FLOOR_CHECKER_PX,
        rgb1=rgb1,
        rgb2=rgb2,
    )
    repeat = FLOOR_CHECKER_REPEAT
    spec.add_material(name="grid", texrepeat=[repeat, repeat], textures=["", "grid"])
    spec.worldbody.add_light(
        name="sun", pos=[0, 0, SUN_HEIGHT], dir=[0, 0, -1], castshadow=False, diffuse=SUN_DIFFUSE
    )
    spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[FLOOR_HALF_SIZE, FLOOR_HALF_SIZE, 0.1],
        contype=GROUND_BIT,
        conaffinity=0,
        material="grid",
        friction=[params.ground_friction, GROUND_TORSIONAL_FRICTION, GROUND_ROLLING_FRICTION],
    )


def closed_com_depth(model: mujoco.MjModel) -> float:
    """How far (m) the closed robot's centre of mass lies below the sphere's centre: at the
    model's reference pose, legs folded, lid closed, body upright."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    body = model.body("body").id
    return float(data.xpos[body][2] - data.subtree_com[body][2])


def build_spec(
    params: RobotParams = RobotParams(),
    wheels: str = "friction",
    arena: str = "flat",
    arena_config: ArenaConfig = ArenaConfig(),
    meshdir: str | Path | None = None,
) -> tuple[mujoco.MjSpec, tuple[float, float, float]]:
    """Build the robot in an arena. Returns the spec and the arena's default start pose."""
    if arena not in ARENA_BUILDERS:
        raise ValueError(f"arena must be one of {ARENAS}, not {arena!r}")
    spec = mujoco.MjSpec()
    _add_world(
        spec, params, f"trisphere_{wheels}_{arena}", str(MESH_DIR if meshdir is None else meshdir)
    )
    _add_robot(spec, params, wheels)
    start = ARENA_BUILDERS[arena](spec, arena_config)
    _add_obstacles(spec, arena_config)
    if wheels == "friction":
        _add_wheel_pairs(spec, params, arena)
    return spec, start
