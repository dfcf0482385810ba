"""The omni wheels: their two models on the leg ends, and their contact with the ground.

``"friction"``: one capsule per wheel along the axle, with direction-dependent friction against
the ground through an explicit contact pair (low along the axle, where the rollers roll, high
along the rolling direction); where the ground is not all the floor plane each such wheel rolls
on a plane of its own (:class:`WheelGrounds`). ``"rollers"``: explicit passive rollers on hinges
around the rim.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np

from robot.arenas import (
    GROUND_BIT,
    RAMP_HALF_WIDTH,
    RAMP_THICKNESS,
    WALL_BIT,
    ArenaConfig,
    ground_height,
)
from robot.params import LEG_NAMES, Leg, RobotParams
from robot.parts import (
    COLORS,
    GROUND_ROLLING_FRICTION,
    GROUND_TORSIONAL_FRICTION,
    Z_AXIS,
    _quat_from_to,
)

WHEEL_MODELS = ("friction", "rollers")
WHEEL_JOINT_DAMPING = 1e-4  # N*m*s/rad
WHEEL_JOINT_ARMATURE = 1e-5  # kg*m^2
HUB_WIDTH_FRACTION = 0.8  # roller wheel hub width, of the wheel's width
ROLLER_GAP = 0.6  # roller radii between the ends of two neighbouring rollers
MIN_ROLLER_HALF_LENGTH = 1e-4  # m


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
    # The motor's torque limit applies to the sum of its two actuators (robot.model._add_actuators).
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
