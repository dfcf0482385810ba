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

**Where the numbers live.** :class:`RobotParams` holds the robot's physical constants, the ones
a study varies (sizes, masses, torques, gains, friction); it stays one flat frozen dataclass,
grouped by part in its comments, because its flat field names are its interface:
``RobotParams(battery_forward=...)``, ``params.replace(...)``, the :data:`MECHANICS` tables,
the sweeps' axes, and every trace's metadata (``dataclasses.asdict(params)``, read back by
``Simulation.from_trace``, in files already recorded). Nested groups would need flat aliases
for all of these and a second spelling of every name. Constants that only keep the model well
made (joint stop margins, gear armature, site sizes, the floor) are module constants below,
each with its unit. The builder is one function per part, in the order the bodies appear in
the MJCF: :func:`_add_shell`, :func:`_add_sensor_sites`, :func:`_add_lid`, :func:`_add_leg`,
:func:`_add_wheel`, :func:`_add_actuators`, :func:`_add_sensors`, then the arena
(:data:`ARENA_BUILDERS`) and the world (:func:`_add_world`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from robot.arenas import (
    ARENA_BUILDERS,
    ARENA_COLORS,
    ARENAS,
    GROUND_BIT,
    RAMP_HALF_WIDTH,
    RAMP_THICKNESS,
    WALL_BIT,
    ArenaConfig,
    _add_obstacles,
    ground_height,
    quat_z,
)

WHEEL_MODELS = ("friction", "rollers")


LEG_NAMES = ("rear", "left", "right")
#: Leg yaw on the body in degrees (rear, front-left, front-right).
LEG_YAW_DEG = (180.0, 60.0, -60.0)


@dataclass(frozen=True)
class RobotParams:
    """Every physical constant of the robot. Units in the comments.

    Origin tags, as in :mod:`neuro.weights`: **S** = from a public source; **R** =
    reconstructed here. The paper says what the robot is made of (a sphere of two
    hemispherical shells, three legs with omnidirectional wheels, a body joint, two IR sensors
    at the front, an accelerometer, potentiometers on the leg joints) and that its simulated
    robot matched the real one in "geometry, dimensions, mass distribution, motor torque, and
    sensors", but prints none of those numbers; nor does the public text of its reference 1
    (Chadil et al., "A Reconfigurable Spherical Robot", ICRA 2011: two hemispheres, three
    leg-wheels projected out of the shells, an accelerometer sensing the orientation) that was
    found. So every number below is R: chosen for a hand-held sphere whose closed shell holds
    the folded legs, and tuned until the model does what the paper describes. The sensitivity
    of the corner and avoidance results to the most consequential of them, ``ir_range``, is in
    ``docs/results.md``.
    """

    # Body shells. S: two hemispherical shells, the upper one opening (paper Fig. 1).
    shell_radius: float = 0.15  # m, outer radius of both shells. R
    shell_thickness: float = 0.004  # m. R
    lower_shell_mass: float = 0.30  # kg. R
    upper_shell_mass: float = 0.25  # kg. R
    battery_mass: float = 0.90  # kg, box low in the lower shell. R
    battery_size: tuple[float, float, float] = (0.10, 0.07, 0.03)  # m, full extents. R
    battery_height: float = -0.03  # m, centre below the sphere centre. R
    # m, centre ahead of the sphere centre: balances the folded legs and the lid hinge at the
    # rear, so that the closed sphere's centre of mass lies on its vertical axis. R
    battery_forward: float = 0.0117
    electronics_mass: float = 0.30  # kg, disc above the battery. R
    electronics_height: float = 0.0  # m. R
    lid_open_angle: float = math.radians(
        90.0
    )  # rad, body hinge travel (mechanical stop just beyond). R
    lid_torque: float = 2.0  # N*m, body hinge motor limit. R
    lid_kp: float = 8.0  # N*m/rad. R
    # Legs. S: three legs, each with a leg joint (M1, M3, M5) and a wheel (paper Fig. 2).
    fold_radius: float = 0.03  # m, horizontal distance of a folded wheel from the body axis. R
    hip_height: float = 0.04  # m, above the sphere centre. R
    hip_mass: float = 0.05  # kg per hip bracket and gear motor (on the body). R
    leg_length: float = 0.185  # m, hip axis to wheel axle. R
    leg_radius: float = 0.008  # m. R
    leg_mass: float = 0.12  # kg. R
    leg_retract_tilt: float = math.radians(31.0)  # rad, folded leg points this far inwards. R
    leg_stance_angle: float = math.radians(44.0)  # rad, joint angle of the stance. R
    leg_torque: float = 3.0  # N*m, leg joint motor limit (lifting needs ~1.5-2.8). R
    leg_kp: float = 25.0  # N*m/rad, leg position servo stiffness. R
    leg_damping: float = 0.05  # N*m*s/rad. R
    slot_width: float = 0.058  # m, width of the leg slots in the lower shell. R
    # Wheels. S: omnidirectional wheels on the leg ends (the paper's title).
    wheel_radius: float = 0.022  # m. R
    wheel_half_width: float = 0.008  # m. R
    wheel_mass: float = 0.08  # kg. R
    wheel_toe: float = math.radians(22.0)  # rad, front axles turned about the vertical. R
    hip_turn: float = math.radians(40.0)  # rad, front hip axes turned about the vertical. R
    wheel_speed_max: float = 8.0  # rad/s, wheel speed at |M| = 1 (about 0.17 m/s). R
    wheel_gain: float = 0.06  # N*m*s/rad, wheel speed loop gain at |M| = 1. R
    wheel_torque: float = 0.5  # N*m, wheel motor limit. R
    wheel_brake_gain: float = 1.0  # N*m*s/rad, wheel brake (legged mode). R
    # Omni wheel models. S: the paper simulated its omni wheels by direction-dependent
    # friction; the values are R.
    axle_friction: float = 0.005  # friction along the axle ("friction" model). R
    ground_friction: float = 1.0  # rubber on the floor. R
    roller_count: int = 10  # R
    roller_radius: float = 0.008  # m. R
    roller_mass: float = 0.003  # kg. R
    roller_damping: float = 1e-5  # N*m*s/rad. R
    roller_armature: float = 1e-6  # kg*m^2. R
    # The closed sphere on the floor: rolling resistance (m; c_rr = this / shell_radius, 0.033,
    # a hard plastic ball on a hard floor) and torsional friction (m). Without rolling
    # resistance the low centre of mass makes a tipped sphere rock for ever. R
    shell_rolling_friction: float = 0.005
    shell_torsional_friction: float = 0.005
    # Sensors. S: two IR sensors at the front (paper, Sec. 2); their angles and range are R.
    ir_yaw: float = math.radians(15.0)  # rad, each IR sensor turned outwards by this. R
    ir_height: float = -0.02  # m, below the sphere centre. R
    ir_range: float = 0.6  # m, distance at which proximity falls to 0. R
    # Simulation.
    timestep: float = 0.002  # s. R (MuJoCo's stable step for these contacts)

    def replace(self, **changes: Any) -> RobotParams:
        return dataclasses.replace(self, **changes)

    @property
    def total_mass(self) -> float:
        wheel = self.wheel_mass
        return (
            self.lower_shell_mass
            + self.upper_shell_mass
            + self.battery_mass
            + self.electronics_mass
            + 3 * (self.hip_mass + self.leg_mass + wheel)
        )

    @property
    def stance_height(self) -> float:
        """Height of the sphere centre above flat ground in the stance (m)."""
        tilt = self.leg_stance_angle - self.leg_retract_tilt
        return -self.hip_height + self.leg_length * math.cos(tilt) + self.wheel_radius


MECHANICS: dict[str, dict[str, float]] = {
    "lab": {},
    # battery_forward: the paper's legs fold further forward than the turned hips do; the
    # battery moves back to keep the closed sphere's centre of mass on its vertical axis
    # (with the lab's 0.0117 m it sits 5.7 mm ahead and the sphere rests at a 12 deg tilt).
    "paper": {
        "hip_turn": 0.0,
        "wheel_toe": 0.0,
        "wheel_brake_gain": 0.0,
        "battery_forward": -0.00401,
    },
}
"""Two mechanical designs. ``"lab"``: the tuned model (front hips turned by ``hip_turn``, front
axles toed in by ``wheel_toe``, front wheels braked while legged), which sidesteps. ``"paper"``:
the paper's robot as described (legs swinging straight up and down, no toe-in, every wheel
rolling freely at activation 0), whose legs barely move it sideways, as the paper reports of
its real robot."""


def with_mechanics(params: RobotParams, mechanics: str) -> RobotParams:
    """``params`` with the constants of one of :data:`MECHANICS` applied."""
    if mechanics not in MECHANICS:
        raise ValueError(f"mechanics must be one of {tuple(MECHANICS)}, not {mechanics!r}")
    return params.replace(**MECHANICS[mechanics])


@dataclass(frozen=True)
class Leg:
    """Geometry of one leg in the body frame."""

    name: str
    yaw: float  # rad
    hip_pos: np.ndarray  # m
    hip_axis: np.ndarray  # unit vector; positive joint angle swings the leg outwards
    sweep_radius: float  # m, reach of leg + wheel from the hip axis
    toe: float  # rad
    turn: float  # rad, hip axis turned about the vertical from tangential


SWEEP_CLEARANCE = 0.012  # m, added to leg + wheel for the reach of a swinging leg
#: A robot placed on the ground starts this far above it, so it starts out of contact.
START_CLEARANCE = 0.002  # m


def leg_layout(p: RobotParams) -> list[Leg]:
    """The three legs' geometry, rear, front-left and front-right."""
    legs = []
    for name, yaw_deg in zip(LEG_NAMES, LEG_YAW_DEG, strict=True):
        yaw = math.radians(yaw_deg)
        radial = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        tangential = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
        sign = {"rear": 0.0, "left": 1.0, "right": -1.0}[name]
        turn = sign * p.hip_turn
        axis = -(math.cos(turn) * tangential - math.sin(turn) * radial)
        # The hip sits where the folded leg puts its wheel near the body axis.
        out = math.cos(turn) * radial + math.sin(turn) * tangential
        hip = p.fold_radius * radial + p.leg_length * math.sin(p.leg_retract_tilt) * out
        legs.append(
            Leg(
                name=name,
                yaw=yaw,
                hip_pos=hip + np.array([0.0, 0.0, p.hip_height]),
                hip_axis=axis,
                sweep_radius=p.leg_length + p.wheel_radius + SWEEP_CLEARANCE,
                toe=sign * p.wheel_toe,
                turn=turn,
            )
        )
    return legs


def _quat_from_to(a: np.ndarray, b: np.ndarray) -> list[float]:
    """Quaternion rotating unit vector a onto unit vector b."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(a @ b)
    if c < -0.999999:
        ortho = np.array([1.0, 0, 0]) if abs(a[0]) < 0.9 else np.array([0, 1.0, 0])
        v = np.cross(a, ortho)
        v /= np.linalg.norm(v)
        return [0.0, *v.tolist()]
    q = np.array([1.0 + c, *v])
    quat: list[float] = (q / np.linalg.norm(q)).tolist()
    return quat


STATIC_DIR = Path(__file__).resolve().parent.parent / "static_models"
MESH_DIR = STATIC_DIR / "meshes"

COLORS = {
    "shell": [0.93, 0.55, 0.16, 1.0],
    "shell_inner": [0.25, 0.25, 0.28, 1.0],
    "leg": [0.2, 0.2, 0.22, 1.0],
    "wheel": [0.1, 0.1, 0.1, 1.0],
    "roller": [0.35, 0.35, 0.4, 1.0],
    **ARENA_COLORS,
}


# --------------------------------------------------------------------------------------------
# The robot, part by part. Each part adds its bodies, joints and geoms in the order the MJCF
# files of ``static_models/`` list them, so the built model is the same element for element.

#: Joint limits beyond the travel the motors use, so a servo target never sits on a stop.
LEG_FOLD_MARGIN = 0.05  # rad, leg joint travel below 0 (folded)
LEG_TRAVEL_PAST_STANCE = 0.6  # rad, leg joint travel beyond the stance
LID_STOP_MARGIN = 0.02  # rad, body hinge travel beyond closed and beyond open
#: Joint dynamics not in :class:`RobotParams` (they only keep the integration well behaved).
GEAR_ARMATURE = 0.002  # kg*m^2, reflected inertia of the leg and hinge gear motors
LID_DAMPING = 0.05  # N*m*s/rad, body hinge
WHEEL_JOINT_DAMPING = 1e-4  # N*m*s/rad
WHEEL_JOINT_ARMATURE = 1e-5  # kg*m^2
#: Contacts.
SHELL_SLIDING_FRICTION = 0.8  # the closed sphere sliding on the floor
GROUND_TORSIONAL_FRICTION = 0.005  # m, wheels, rollers and floor
GROUND_ROLLING_FRICTION = 0.0001  # m, wheels, rollers and floor
#: Parts' sizes that only shape the looks or sit inside the shell.
ELECTRONICS_RADIUS = 0.05  # m, the electronics disc
ELECTRONICS_HALF_THICKNESS = 0.006  # m
HIP_BRACKET_HALF_SIZE = (0.012, 0.014, 0.012)  # m, half extents of a hip bracket box
IR_INSET = 0.004  # m, IR sensors sit this far inside the outer shell surface
IR_SITE_RADIUS = 0.006  # m
IMU_SITE_RADIUS = 0.005  # m
HUB_WIDTH_FRACTION = 0.8  # roller wheel hub width, of the wheel's width
ROLLER_GAP = 0.6  # roller radii between the ends of two neighbouring rollers
MIN_ROLLER_HALF_LENGTH = 1e-4  # m
ELECTRONICS_RGBA = [0.1, 0.45, 0.2, 1.0]
BODY_SPHERE_RGBA = [0.9, 0.5, 0.2, 0.0]  # the collision proxy: invisible
IR_RGBA = [0.8, 0.1, 0.1, 1.0]
Z_AXIS = np.array([0, 0, 1.0])


def _add_shell(spec: mujoco.MjSpec, p: RobotParams) -> Any:
    """The free body "body": collision sphere, lower shell, battery and electronics."""
    R = p.shell_radius
    for name in ("shell_lower", "shell_upper"):
        spec.add_mesh(
            name=name, file=f"{name}.stl", inertia=mujoco.mjtMeshInertia.mjMESH_INERTIA_EXACT
        )
    body = spec.worldbody.add_body(name="body", pos=[0, 0, R])
    body.add_freejoint(name="root")
    # Collision proxy of the closed sphere: massless, smooth.
    body.add_geom(
        name="body_sphere",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[R, 0, 0],
        mass=0.0,
        contype=0,
        conaffinity=GROUND_BIT | WALL_BIT,
        group=3,
        rgba=BODY_SPHERE_RGBA,
        condim=6,
        friction=[SHELL_SLIDING_FRICTION, p.shell_torsional_friction, p.shell_rolling_friction],
    )
    body.add_geom(
        name="shell_lower",
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname="shell_lower",
        mass=p.lower_shell_mass,
        contype=0,
        conaffinity=0,
        rgba=COLORS["shell"],
    )
    bx, by, bz = p.battery_size
    body.add_geom(
        name="battery",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[bx / 2, by / 2, bz / 2],
        pos=[p.battery_forward, 0, p.battery_height],
        mass=p.battery_mass,
        contype=0,
        conaffinity=0,
        rgba=COLORS["shell_inner"],
    )
    body.add_geom(
        name="electronics",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[ELECTRONICS_RADIUS, ELECTRONICS_HALF_THICKNESS, 0],
        pos=[0, 0, p.electronics_height],
        mass=p.electronics_mass,
        contype=0,
        conaffinity=0,
        rgba=ELECTRONICS_RGBA,
    )
    return body


def _add_sensor_sites(body: Any, p: RobotParams) -> None:
    """The IMU site and the two IR sites, on the front of the lower shell."""
    body.add_site(name="imu", pos=[0, 0, p.electronics_height], size=[IMU_SITE_RADIUS, 0, 0])
    for side, sign in (("left", 1.0), ("right", -1.0)):
        yaw = sign * p.ir_yaw
        r = math.sqrt(p.shell_radius**2 - p.ir_height**2) - IR_INSET
        # Rangefinders measure along the site's +z axis: turn z onto the viewing direction.
        body.add_site(
            name=f"ir_{side}",
            pos=[r * math.cos(yaw), r * math.sin(yaw), p.ir_height],
            quat=_quat_from_to(Z_AXIS, np.array([math.cos(yaw), math.sin(yaw), 0.0])),
            size=[IR_SITE_RADIUS, 0, 0],
            rgba=IR_RGBA,
        )


def _add_lid(body: Any, p: RobotParams) -> None:
    """The upper shell on the body hinge (M7) at the rear of the rim."""
    R = p.shell_radius
    lid = body.add_body(name="lid", pos=[-R, 0, 0])
    lid.add_joint(
        name="body_hinge",
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=[0, -1, 0],
        range=[-LID_STOP_MARGIN, p.lid_open_angle + LID_STOP_MARGIN],
        damping=LID_DAMPING,
        armature=GEAR_ARMATURE,
    )
    lid.add_geom(
        name="shell_upper",
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname="shell_upper",
        pos=[R, 0, 0],
        mass=p.upper_shell_mass,
        contype=0,
        conaffinity=WALL_BIT,
        rgba=COLORS["shell"],
    )


def leg_joint_range(p: RobotParams) -> list[float]:
    """Travel of a leg joint and of its servo's target (rad): folded to past the stance."""
    return [-LEG_FOLD_MARGIN, p.leg_stance_angle + LEG_TRAVEL_PAST_STANCE]


def _add_leg(body: Any, leg: Leg, p: RobotParams) -> tuple[Any, np.ndarray]:
    """A hip bracket on the body and the leg on its hip joint. Returns the leg body and the
    leg end (the wheel axle) in the leg frame."""
    body.add_geom(
        name=f"hip_{leg.name}",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=list(HIP_BRACKET_HALF_SIZE),
        pos=leg.hip_pos.tolist(),
        quat=quat_z(leg.yaw),
        mass=p.hip_mass,
        contype=0,
        conaffinity=0,
        rgba=COLORS["leg"],
    )
    lb = body.add_body(
        name=f"leg_{leg.name}", pos=leg.hip_pos.tolist(), quat=quat_z(leg.yaw + leg.turn)
    )
    lb.add_joint(
        name=f"leg_{leg.name}",
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=[0, -1, 0],
        range=leg_joint_range(p),
        damping=p.leg_damping,
        armature=GEAR_ARMATURE,
    )
    # Folded leg direction in the leg frame (x radial, z up).
    tilt0 = p.leg_retract_tilt
    d0 = np.array([-math.sin(tilt0), 0.0, -math.cos(tilt0)])
    end = p.leg_length * d0
    lb.add_geom(
        name=f"leg_{leg.name}",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, 0, *end.tolist()],
        size=[p.leg_radius, 0, 0],
        mass=p.leg_mass,
        contype=0,
        conaffinity=WALL_BIT,
        rgba=COLORS["leg"],
    )
    return lb, end


def _axle(leg: Leg, p: RobotParams) -> np.ndarray:
    """The wheel axle in the leg frame: horizontal in the stance, radial turned by the toe
    angle. At joint angle 0 the leg frame is the stance frame rotated back by the stance angle
    about the hip axis."""
    qs = p.leg_stance_angle
    axle_stance = np.array([math.cos(leg.toe - leg.turn), math.sin(leg.toe - leg.turn), 0.0])
    rot = np.array([[math.cos(qs), 0, -math.sin(qs)], [0, 1, 0], [math.sin(qs), 0, math.cos(qs)]])
    axle: np.ndarray = rot.T @ axle_stance
    axle /= np.linalg.norm(axle)
    return axle


def _add_wheel(lb: Any, leg: Leg, end: np.ndarray, p: RobotParams, wheels: str) -> None:
    """The omni wheel on its axle joint at the leg end, in one of :data:`WHEEL_MODELS`."""
    wb = lb.add_body(
        name=f"wheel_{leg.name}", pos=end.tolist(), quat=_quat_from_to(Z_AXIS, _axle(leg, p))
    )
    # The motor's torque limit applies to the sum of its two actuators (see _add_actuators).
    wb.add_joint(
        name=f"wheel_{leg.name}",
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=[0, 0, 1],
        damping=WHEEL_JOINT_DAMPING,
        armature=WHEEL_JOINT_ARMATURE,
        actfrclimited=True,
        actfrcrange=[-p.wheel_torque, p.wheel_torque],
    )
    if wheels == "friction":
        _add_friction_wheel(wb, leg, p)
    else:
        _add_roller_wheel(wb, leg, p)


def _add_friction_wheel(wb: Any, leg: Leg, p: RobotParams) -> None:
    """A capsule along the axle for the contact pair, and a cylinder to look at."""
    wb.add_geom(
        name=f"wheel_{leg.name}",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        size=[p.wheel_radius, p.wheel_half_width, 0],
        mass=p.wheel_mass,
        contype=0,
        conaffinity=WALL_BIT,
        rgba=COLORS["wheel"],
        group=3,
    )
    wb.add_geom(
        name=f"wheel_{leg.name}_visual",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[p.wheel_radius, p.wheel_half_width, 0],
        mass=0.0,
        contype=0,
        conaffinity=0,
        rgba=COLORS["wheel"],
    )


def _add_roller_wheel(wb: Any, leg: Leg, p: RobotParams) -> None:
    """A hub and ``roller_count`` passive rollers on hinges around its rim."""
    hub_r = p.wheel_radius - 2 * p.roller_radius
    wb.add_geom(
        name=f"wheel_{leg.name}_hub",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[hub_r, p.wheel_half_width * HUB_WIDTH_FRACTION, 0],
        mass=p.wheel_mass,
        contype=0,
        conaffinity=0,
        rgba=COLORS["wheel"],
    )
    rc = p.wheel_radius - p.roller_radius
    half = math.pi / p.roller_count
    roller_half_len = max(
        rc * math.tan(half) - p.roller_radius * ROLLER_GAP, MIN_ROLLER_HALF_LENGTH
    )
    for i in range(p.roller_count):
        psi = 2 * half * i
        centre = [rc * math.cos(psi), rc * math.sin(psi), 0.0]
        tangent = np.array([-math.sin(psi), math.cos(psi), 0.0])
        rb = wb.add_body(
            name=f"roller_{leg.name}_{i}", pos=centre, quat=_quat_from_to(Z_AXIS, tangent)
        )
        rb.add_joint(
            name=f"roller_{leg.name}_{i}",
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0, 0, 1],
            damping=p.roller_damping,
            armature=p.roller_armature,
        )
        rb.add_geom(
            name=f"roller_{leg.name}_{i}",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[p.roller_radius, roller_half_len, 0],
            mass=p.roller_mass,
            contype=0,
            conaffinity=GROUND_BIT | WALL_BIT,
            friction=[p.ground_friction, GROUND_TORSIONAL_FRICTION, GROUND_ROLLING_FRICTION],
            rgba=COLORS["roller"],
        )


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


# --------------------------------------------------------------------------------------------
# Arenas. Each builder adds static geoms to the world and returns the default start pose.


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


#: Arenas whose ground is not all the floor plane. In them each "friction" wheel rolls on a
#: plane of its own, a mocap body that :class:`WheelGrounds` lays on the ground beneath the
#: wheel every control period, so that its contact stays capsule-against-plane, the one contact
#: whose first friction direction is the capsule's axis (the axle).
SHAPED_GROUND_ARENAS = ("ramp",)
#: A wheel whose lowest point is more than this below the ramp's surface is beside the ramp,
#: not on it: it keeps the floor (the friction wheels do not touch the ramp's side faces).
RAMP_CATCH_DEPTH = RAMP_THICKNESS  # m
GROUND_PLANE_RGBA = [0.0, 0.0, 0.0, 0.0]


def ground_plane(
    arena: str, x: float, y: float, z: float, cfg: ArenaConfig = ArenaConfig()
) -> tuple[float, float]:
    """The plane a "friction" wheel at (x, y) whose lowest point is at height ``z`` rolls on:
    its height under (x, y) (m) and its slope (rad, descending towards +x; 0 for the floor)."""
    if arena == "ramp":
        h = ground_height(arena, x, y, cfg)
        if h > 0.0 and z > h - RAMP_CATCH_DEPTH:
            return h, math.radians(cfg.ramp_angle_deg)
    return 0.0, 0.0


class WheelGrounds:
    """Lays each "friction" wheel's own ground plane (see :data:`SHAPED_GROUND_ARENAS`)
    beneath it: :meth:`place` before every ``mj_step`` call, in :class:`robot.Simulation` and
    in :class:`robot.batch.Batch` alike, from the kinematics of the state about to be
    integrated (so a restored state lays them where the original run did)."""

    def __init__(self, model: mujoco.MjModel, arena: str, cfg: ArenaConfig, p: RobotParams):
        self.arena, self.cfg = arena, cfg
        self.wheel_radius = p.wheel_radius
        self.geoms = [model.geom(f"wheel_{n}").id for n in LEG_NAMES]
        self.mocap = [int(model.body_mocapid[model.body(f"ground_{n}").id]) for n in LEG_NAMES]

    def place(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        mujoco.mj_kinematics(model, data)
        for g, k in zip(self.geoms, self.mocap, strict=True):
            x, y, z = data.geom_xpos[g].tolist()
            h, slope = ground_plane(self.arena, x, y, z - self.wheel_radius, self.cfg)
            data.mocap_pos[k] = (x, y, h)
            data.mocap_quat[k] = (math.cos(slope / 2), 0.0, math.sin(slope / 2), 0.0)


def wheel_grounds(
    model: mujoco.MjModel, arena: str, wheels: str, cfg: ArenaConfig, p: RobotParams
) -> WheelGrounds | None:
    """The :class:`WheelGrounds` of a model, or None where the wheels touch the floor plane."""
    if wheels == "friction" and arena in SHAPED_GROUND_ARENAS:
        return WheelGrounds(model, arena, cfg, p)
    return None


def _add_wheel_pairs(spec: mujoco.MjSpec, params: RobotParams, arena: str) -> None:
    """Wheel-ground contacts of the "friction" wheels, through explicit pairs.

    friction[0] acts along the capsule axis (the axle, where the rollers roll) for
    capsule-plane contacts only; against a box the first tangent is not the axle. On the
    floor plane the pair is with the floor; in :data:`SHAPED_GROUND_ARENAS` it is with each
    wheel's own ground plane (:class:`WheelGrounds`).
    """
    spin_roll = [GROUND_TORSIONAL_FRICTION, GROUND_ROLLING_FRICTION, GROUND_ROLLING_FRICTION]
    friction = [params.axle_friction, params.ground_friction, *spin_roll]
    shaped = arena in SHAPED_GROUND_ARENAS
    for name in LEG_NAMES:
        ground = "floor"
        if shaped:
            ground = f"ground_{name}"
            body = spec.worldbody.add_body(name=ground, mocap=True)
            body.add_geom(
                name=ground,
                type=mujoco.mjtGeom.mjGEOM_PLANE,
                size=[RAMP_HALF_WIDTH, RAMP_HALF_WIDTH, 0.1],
                contype=0,
                conaffinity=0,
                group=3,
                rgba=GROUND_PLANE_RGBA,
            )
        spec.add_pair(
            name=f"ground_wheel_{name}" if shaped else f"floor_wheel_{name}",
            geomname1=ground,
            geomname2=f"wheel_{name}",
            condim=3,
            friction=friction,
        )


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
