"""The robot's body parts as ``MjSpec`` elements, and the colours and constants they share.

The free body with its collision sphere, lower shell, battery and electronics
(:func:`_add_shell`), the IMU and IR sites (:func:`_add_sensor_sites`), the upper shell on the
body hinge (:func:`_add_lid`) and each leg on its hip joint (:func:`_add_leg`). Each part adds
its bodies, joints and geoms in the order the MJCF files of ``static_models/`` list them, so the
built model is the same element for element. The wheels on the leg ends are
:mod:`robot.wheels`; :mod:`robot.model` puts the parts together.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np

from robot.arenas import ARENA_COLORS, GROUND_BIT, WALL_BIT, quat_z
from robot.params import Leg, RobotParams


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


COLORS = {
    "shell": [0.93, 0.55, 0.16, 1.0],
    "shell_inner": [0.25, 0.25, 0.28, 1.0],
    "leg": [0.2, 0.2, 0.22, 1.0],
    "wheel": [0.1, 0.1, 0.1, 1.0],
    "roller": [0.35, 0.35, 0.4, 1.0],
    **ARENA_COLORS,
}


#: Joint limits beyond the travel the motors use, so a servo target never sits on a stop.
LEG_FOLD_MARGIN = 0.05  # rad, leg joint travel below 0 (folded)
LEG_TRAVEL_PAST_STANCE = 0.6  # rad, leg joint travel beyond the stance
LID_STOP_MARGIN = 0.02  # rad, body hinge travel beyond closed and beyond open
#: Joint dynamics not in :class:`RobotParams` (they only keep the integration well behaved).
GEAR_ARMATURE = 0.002  # kg*m^2, reflected inertia of the leg and hinge gear motors
LID_DAMPING = 0.05  # N*m*s/rad, body hinge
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
