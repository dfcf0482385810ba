"""The robot's physical constants, its two mechanical designs, and the leg layout they give.

:class:`RobotParams` holds the constants a study varies (sizes, masses, torques, gains,
friction); it stays one flat frozen dataclass, grouped by part in its comments, because its flat
field names are its interface: ``RobotParams(battery_forward=...)``, ``params.replace(...)``, the
:data:`MECHANICS` tables, the sweeps' axes, and every trace's metadata
(``dataclasses.asdict(params)``, read back by ``Simulation.from_trace``, in files already
recorded). Nested groups would need flat aliases for all of these and a second spelling of every
name. Constants that only keep the model well made (joint stop margins, gear armature, site
sizes, the floor) live beside the parts they shape (:mod:`robot.parts`, :mod:`robot.wheels`,
:mod:`robot.model`), each with its unit.

Units: SI (m, kg, s, rad, N, N*m) throughout.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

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
