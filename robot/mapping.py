"""Motor and sensor mapping between the neural controller and the MuJoCo robot.

This module is the one place where the network's signals meet the physics; every constant of
the mapping is defined here.

Motor neurons (``neuro``'s M1..M7, each in [-1, 1]) and what they drive:

===== ============================ =======================================================
M1    rear leg joint (yaw 180)     leg target, see "Legs"
M2    rear wheel                   wheel command, see "Wheels"; -1 pushes the rear to the
                                   left, which turns the robot clockwise (a right turn)
M3    front-right leg joint (-60)  leg target
M4    front-left wheel (+60)       wheel command; -1 drives the robot forward
M5    front-left leg joint (+60)   leg target
M6    front-right wheel (-60)      wheel command; -1 drives the robot forward
M7    body hinge (lid)             +1 closed, -1 open
===== ============================ =======================================================

M6 sits on the right so that "obstacle left" (M6 = +0.96 reverses the right wheel while M4
drives the left one forward, M2 = -0.94) turns the robot right, away from the obstacle. M3
sits on the right leg and M5 on the left so that "M5 leads M3" (I5 = 0) sidesteps to the
right, as in the paper's Fig. 3 (with the front hips turned by ``hip_turn``, the sidestep runs
towards the side whose leg lags).

**Wheels.** A wheel neuron M gives a target wheel speed ``-M * s * wheel_speed_max`` (``s`` is
the wheel's sign in :data:`WHEEL_SIGN`, which makes -1 mean "forward" on each wheel) and a speed
loop whose gain is ``wheel_gain * |M|``: torque = ``wheel_gain * |M| * (target - speed)``,
limited to ``wheel_torque``. It is made of two actuators per wheel (``*_drive`` carries the
feed-forward term, ``*_damp`` the speed feedback), so the loop runs inside every physics step.
M = -1 drives forward at full wheel speed, M = +1 backwards, and M = 0 gives exactly zero
torque: the wheel rolls freely, no braking. Below :data:`WHEEL_DEADBAND` the command counts as
0. While the robot is legged (I3 = 1), the front wheels, whose neurons are then 0, are held
by a brake (speed feedback of gain ``wheel_brake_gain``) so the feet grip in their rolling
direction; the rear wheel keeps rolling freely. Until the robot stands transformed (the lid
open and the legs at the stance, :func:`transformed`) every wheel rolls freely whatever its
neuron says: a wheel driven in the air or inside the shell would roll the body by its
reaction torque (13 cm during Fig. 4a's expansion), and the expansion is to happen in place.

**Legs.** A leg neuron M sets a joint target ``leg_target(M)`` (rad; 0 = folded inside the
lower shell, ``leg_stance_angle`` = stance): ``stance - LEG_SWING * M`` for
M <= :data:`LEG_GAIT_LIMIT` (M = 0 is the stance; the CPG's +-0.9 swings the front legs
around it), then linearly down to 0 (retracted) at :data:`LEG_RETRACTED_M` and above
(dormant, M ~ 0.995). Leg targets move at most :data:`LEG_SLEW` rad/s. During an extension
the target runs at most :data:`LEG_EXTEND_LEAD` ahead of the potentiometer, so the expansion
is driven until the potentiometers read the stance and stops there, as in the paper.

**Orientation gate.** The accelerometer is low-pass filtered (time constant
:data:`TILT_FILTER_S`); its angle from the body's up axis is the sensed tilt. The expansion
from the closed sphere starts only when the body is at rest (for :data:`REST_HOLD_S`: the gyro
below :data:`REST_RATE`) within the opening tilt, as the paper's accelerometer checks at the
onset of expansion that the robot is in a proper orientation. What "upright" means follows from
the body: its centre of mass lies ``d`` below the sphere's centre (2.6 cm, 2.9 cm with
rollers), so on a slope the closed sphere rests tilted, at ``asin(R sin(slope) / d)``
(:func:`resting_tilt`): 12 deg on a 2 deg slope, 30 deg on 5 deg; it cannot rest with its axis
vertical on any slope, and its resting tilt tells the slope (:func:`slope_at_rest`). The robot
opens where it can stand: on slopes up to :data:`MAX_OPENING_SLOPE`, so from resting tilts up
to :func:`opening_tilt`; on a steeper slope it stays closed (``Simulation.note`` says why).
Once the expansion runs, it pauses whenever the sensed tilt exceeds
:data:`EXPANSION_TILT_LIMIT`: leg targets may only hold or retract, and the lid holds its angle
or closes.

**Self-righting.** Whenever the sensed tilt of an open robot exceeds :data:`TIPPED_TILT`
(mode "tipped"), its wheels brake (speed loop to zero at ``wheel_gain``) and it closes on its
own, whatever the network commands: the legs retract and the lid closes at their slew limits
(:func:`righting`, a latch held until the robot is closed). The centre of mass lies below the
sphere's centre, so the closed sphere rolls upright and comes to rest; the orientation gate
then lets the network's command (I4 = 0) open it again. The reflex needs no input: a tipped
robot has nothing else to do, and the network, which cannot sense the tilt, would keep
driving it.

**Body hinge.** M7 sets the lid target linearly: M >= :data:`LID_CLOSED_M` closed (0 rad),
M <= -:data:`LID_CLOSED_M` open (``lid_open_angle``); the target moves at most
:data:`LID_SLEW` rad/s, so the upper shell swings open in about 0.8 s instead of throwing the
body (a 20 deg rock and 4 cm of roll at the servo's full speed).

**IR sensors.** A rangefinder distance d (m; "no hit" within range reads -1) becomes a
proximity ``p = clip(1 - d / ir_range, 0, 1)`` (0 = nothing seen, 1 = touching), fed to the
MRC as ``I = 2p - 1`` (the input convention of the AMOSII tutorial controller). The simulation
adds Gaussian noise of ``robot.simulation.IR_NOISE`` to d, drawn from its seed.

**Modes** (``Simulation.mode``, from the potentiometers and the sensed tilt): "dormant" when
every leg reads below :data:`RETRACT_TOLERANCE` and the lid below :data:`LID_TOLERANCE`;
otherwise "tipped" when the sensed tilt exceeds :data:`TIPPED_TILT` or the robot is righting
itself; "wheeled" or "legged"
(by I3) when the lid is open, the rear leg is within :data:`STANCE_TOLERANCE` of the stance
and the front legs within their gait band; otherwise "transforming".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robot.model import RobotParams

#: Wheel order in the model: rear, front-left, front-right; motor neuron per wheel (0-based).
WHEEL_NEURON = (1, 3, 5)  # M2, M4, M6
#: Leg joint neuron per leg (rear, front-left, front-right).
LEG_NEURON = (0, 4, 2)  # M1 rear, M5 front-left, M3 front-right
LID_NEURON = 6  # M7
#: Positive wheel joint speed pushes the robot clockwise (along -tangential) on every leg;
#: forward is clockwise for the left wheel and counter-clockwise for the right one.
WHEEL_SIGN = np.array([1.0, 1.0, -1.0])
WHEEL_DEADBAND = 0.02
#: Leg swing per unit of leg neuron around the stance (rad). The CPG's +-0.9 gives +-18 deg.
LEG_SWING = 0.35
LEG_GAIT_LIMIT = 0.93
#: Leg neuron output from which the leg is fully retracted (the dormant M1 = M3 = M5 ~ 0.995).
LEG_RETRACTED_M = 0.98
LEG_SLEW = 3.0  # rad/s, servo target speed limit
#: Extension never runs further ahead of the potentiometer than this (rad).
LEG_EXTEND_LEAD = 0.25
#: A leg counts as "at the stance" within this angle (rad).
STANCE_TOLERANCE = 0.06
RETRACT_TOLERANCE = 0.12
#: The steepest slope the robot opens on (rad). Opening from rest on ramps of 0-15 deg in
#: 1 deg steps without this limit (``scripts/measure_fidelity.py --only slopes
#: --max-opening-slope 15``), the paper's mechanics tip over from 3 deg on "friction" wheels
#: and from 4 deg on rollers; the lab's mechanics stand on up to 3 deg ("friction") and 6 deg
#: (rollers). Every model opens and stands on 2 deg.
MAX_OPENING_SLOPE = math.radians(2.5)
#: Once the expansion has begun it pauses while the sensed tilt exceeds this (the body rocks
#: when the lid swings and the legs touch down on a slope).
EXPANSION_TILT_LIMIT = np.radians(30.0)
#: Beyond this sensed tilt an open robot is "tipped".
TIPPED_TILT = np.radians(50.0)
#: The body is at rest once the gyro has read below REST_RATE (rad/s), and the unfiltered
#: accelerometer within the opening tilt (:func:`opening_tilt`), for REST_HOLD_S.
REST_RATE = 0.15
REST_HOLD_S = 0.5
#: Time constant of the accelerometer's low-pass filter (s).
TILT_FILTER_S = 0.1
LID_CLOSED_M = 0.9
LID_SLEW = 2.0  # rad/s, hinge target speed limit
LID_TOLERANCE = 0.1  # rad
#: The wheels held by the brake while legged: the front ones (the rear one rolls freely).
FRONT_WHEELS = np.array([False, True, True])
LEG_NEURON_LIST = list(LEG_NEURON)
WHEEL_SIGN_LIST = WHEEL_SIGN.tolist()
FRONT_WHEELS_LIST = FRONT_WHEELS.tolist()
WHEEL_NEURON_LIST = list(WHEEL_NEURON)


def leg_target(m: np.ndarray, p: RobotParams) -> np.ndarray:
    """Leg joint targets (rad) for leg neuron outputs ``m``."""
    m = np.asarray(m, dtype=float)
    gait = p.leg_stance_angle - LEG_SWING * np.minimum(m, LEG_GAIT_LIMIT)
    beyond = m > LEG_GAIT_LIMIT
    if not beyond.any():
        same: np.ndarray = gait
        return same
    at_limit = p.leg_stance_angle - LEG_SWING * LEG_GAIT_LIMIT
    frac = np.minimum((m - LEG_GAIT_LIMIT) / (LEG_RETRACTED_M - LEG_GAIT_LIMIT), 1.0)
    out: np.ndarray = np.where(beyond, at_limit * (1.0 - frac), gait)
    return out


def lid_target(m7: np.ndarray | float, p: RobotParams) -> np.ndarray:
    """Body hinge target (rad) for M7."""
    frac = (LID_CLOSED_M - np.asarray(m7, dtype=float)) / (2 * LID_CLOSED_M)
    target: np.ndarray = np.minimum(np.maximum(frac, 0.0), 1.0) * p.lid_open_angle
    return target


def wheel_controls(
    m: np.ndarray, p: RobotParams, brake: np.ndarray | bool | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Controls of the ``*_drive`` and ``*_damp`` actuators for wheel neurons ``m`` (rear,
    left, right; any leading batch shape). ``brake`` (bool per wheel, or one bool for all)
    holds a wheel whose command is zero."""
    m = np.asarray(m, dtype=float)
    m = np.where(np.abs(m) < WHEEL_DEADBAND, 0.0, m)
    damp = p.wheel_gain * np.abs(m)
    drive = -damp * m * WHEEL_SIGN * p.wheel_speed_max
    if brake is not None and np.any(brake):
        damp = np.where(brake & (m == 0.0), p.wheel_brake_gain, damp)
    return drive, damp


@dataclass(frozen=True)
class Commands:
    """Actuator controls of one control period (leading batch shape allowed)."""

    leg: np.ndarray  # (..., 3) leg joint targets, rad (rear, left, right)
    lid: np.ndarray | float  # (...,) body hinge target, rad
    drive: np.ndarray  # (..., 3) wheel feed-forward controls
    damp: np.ndarray  # (..., 3) wheel speed-loop gains


def transformed(pots: np.ndarray, lid: np.ndarray | float, p: RobotParams) -> np.ndarray:
    """Whether the robot stands transformed: the lid open and the rear leg at the stance, the
    front legs within their gait band (``pots``: ``(..., 3)`` rear, left, right)."""
    pots = np.asarray(pots, dtype=float)
    off = np.abs(pots - p.leg_stance_angle)
    band = LEG_SWING * LEG_GAIT_LIMIT + STANCE_TOLERANCE
    standing: np.ndarray = (
        (np.asarray(lid) > p.lid_open_angle - LID_TOLERANCE)
        & (off[..., 0] < STANCE_TOLERANCE)
        & (off[..., 1] < band)
        & (off[..., 2] < band)
    )
    return standing


def _transformed_one(pots: list[float], lid: float, p: RobotParams) -> bool:
    """:func:`transformed` for one robot, in plain floats."""
    stance = p.leg_stance_angle
    band = LEG_SWING * LEG_GAIT_LIMIT + STANCE_TOLERANCE
    return (
        lid > p.lid_open_angle - LID_TOLERANCE
        and abs(pots[0] - stance) < STANCE_TOLERANCE
        and abs(pots[1] - stance) < band
        and abs(pots[2] - stance) < band
    )


def commands(
    motors: np.ndarray,
    leg_previous: np.ndarray,
    lid_previous: np.ndarray | float,
    pots: np.ndarray,
    lid_angle: np.ndarray | float,
    tilt: np.ndarray | float,
    at_rest: np.ndarray | bool,
    legged: np.ndarray | bool,
    p: RobotParams,
    control_hz: float,
    righting: np.ndarray | bool = False,
) -> Commands:
    """The whole mapping of one control period: motor neurons M1..M7 (``(..., 7)``) to the
    actuators, given the previous leg and lid targets, the potentiometers (``(..., 3)``), the
    lid's angle, the sensed tilt (rad, :func:`tilt`), whether the body is at rest
    (:data:`REST_RATE`), whether the robot is legged (I3 > 0.5) and whether it is righting
    itself (:func:`righting`), as described in the module docstring (slew limits, extension
    lead, orientation gate, free wheels until transformed, brake, self-righting). One robot
    (``motors`` of shape ``(7,)``) takes :func:`_commands_one`, the same mapping in plain
    floats; the results are the same either way."""
    mo = np.asarray(motors, dtype=float)
    if mo.ndim == 1:
        return _commands_one(
            mo, leg_previous, float(lid_previous), pots, float(lid_angle), float(tilt),
            bool(at_rest), bool(legged), p, control_hz, bool(righting),
        )  # fmt: skip
    prev = np.asarray(leg_previous, dtype=float)
    pots = np.asarray(pots, dtype=float)
    step_max = LEG_SLEW / control_hz
    cmd = leg_target(mo[..., LEG_NEURON_LIST], p)
    new = prev + np.minimum(np.maximum(cmd - prev, -step_max), step_max)
    up = new > prev
    if up.any():
        new = np.where(up, np.minimum(new, pots + LEG_EXTEND_LEAD), new)
    lid_prev = np.asarray(lid_previous, dtype=float)
    lid_step = LID_SLEW / control_hz
    lid = lid_target(mo[..., LID_NEURON], p)
    lid = lid_prev + np.minimum(np.maximum(lid - lid_prev, -lid_step), lid_step)
    closed = pots.max(axis=-1) < RETRACT_TOLERANCE
    hold = (np.asarray(tilt) > EXPANSION_TILT_LIMIT) | (closed & ~np.asarray(at_rest))
    if hold.any():
        # No extension and no opening: the legs keep their targets or retract, the lid stays
        # where it is or closes (a closed sphere stays closed).
        new = np.where(hold[..., None], np.minimum(new, prev), new)
        lid_hold = np.where(closed, 0.0, np.asarray(lid_angle, dtype=float))
        lid = np.where(hold, np.minimum(lid, np.maximum(lid_hold, 0.0)), lid)
    brake = np.asarray(legged)[..., None] & FRONT_WHEELS
    drive, damp = wheel_controls(mo[..., WHEEL_NEURON_LIST], p, brake)
    standing = transformed(pots, lid_angle, p)
    if not standing.all():
        drive = np.where(standing[..., None], drive, 0.0)
        damp = np.where(standing[..., None], damp, 0.0)
    right = np.asarray(righting)
    if right.any():
        # Close: the legs retract and the lid closes at their slew limits; the wheels brake.
        folded = prev + np.maximum(-prev, -step_max)
        new = np.where(right[..., None], np.minimum(folded, prev), new)
        lid = np.where(right, lid_prev + np.maximum(-lid_prev, -lid_step), lid)
        drive = np.where(right[..., None], 0.0, drive)
        damp = np.where(right[..., None], p.wheel_gain, damp)
    return Commands(new, lid, drive, damp)


def _commands_one(
    motors: np.ndarray,
    leg_previous: np.ndarray,
    lid_previous: float,
    pots: np.ndarray,
    lid_angle: float,
    tilt: float,
    at_rest: bool,
    legged: bool,
    p: RobotParams,
    control_hz: float,
    righting: bool = False,
) -> Commands:
    """:func:`commands` for one robot, in plain floats: numpy's per-call cost on 3-element
    arrays would be most of the control loop's overhead. The tests hold it equal to the
    vectorised form over random states that reach every branch."""
    m = motors.tolist()
    prev = [float(v) for v in leg_previous]
    pot = [float(v) for v in pots]
    step_max = LEG_SLEW / control_hz
    closed = max(pot) < RETRACT_TOLERANCE
    if righting:
        # Close: the legs retract and the lid closes at their slew limits; the wheels brake.
        lid_prev = float(lid_previous)
        legs = [min(v + max(-v, -step_max), v) for v in prev]
        lid = lid_prev + max(-lid_prev, -LID_SLEW / control_hz)
        return Commands(np.array(legs), np.float64(lid), np.zeros(3), np.full(3, p.wheel_gain))
    hold = bool(tilt > EXPANSION_TILT_LIMIT) or (closed and not at_rest)
    stance = p.leg_stance_angle
    at_limit = stance - LEG_SWING * LEG_GAIT_LIMIT
    legs = []
    for k, neuron in enumerate(LEG_NEURON):
        mk = m[neuron]
        if mk <= LEG_GAIT_LIMIT:
            cmd = stance - LEG_SWING * mk
        else:
            cmd = at_limit * (
                1.0 - min((mk - LEG_GAIT_LIMIT) / (LEG_RETRACTED_M - LEG_GAIT_LIMIT), 1.0)
            )
        new = prev[k] + min(max(cmd - prev[k], -step_max), step_max)
        if new > prev[k]:
            new = min(new, pot[k] + LEG_EXTEND_LEAD)
            if hold:
                new = min(new, prev[k])
        legs.append(new)
    lid_prev = float(lid_previous)
    lid_step = LID_SLEW / control_hz
    frac = (LID_CLOSED_M - m[LID_NEURON]) / (2 * LID_CLOSED_M)
    lid = min(max(frac, 0.0), 1.0) * p.lid_open_angle
    lid = lid_prev + min(max(lid - lid_prev, -lid_step), lid_step)
    if hold:
        lid = min(lid, max(0.0 if closed else float(lid_angle), 0.0))
    standing = _transformed_one(pot, float(lid_angle), p)
    drive, damp = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
    if standing:
        for k, neuron in enumerate(WHEEL_NEURON):
            mk = m[neuron]
            if abs(mk) < WHEEL_DEADBAND:
                mk = 0.0
            gain = p.wheel_gain * abs(mk)
            drive[k] = -gain * mk * WHEEL_SIGN_LIST[k] * p.wheel_speed_max
            damp[k] = p.wheel_brake_gain if legged and FRONT_WHEELS_LIST[k] and mk == 0.0 else gain
    return Commands(np.array(legs), np.float64(lid), np.array(drive), np.array(damp))


def resting_tilt(slope: float, com_depth: float, radius: float) -> float:
    """The tilt (rad) at which the closed sphere rests on a ``slope`` (rad): its centre of
    mass, ``com_depth`` below the centre, sits above the contact point, so
    ``com_depth * sin(tilt) = radius * sin(slope)``; pi/2 where no rest exists (the sphere
    rolls down every slope steeper than ``asin(com_depth / radius)``)."""
    s = radius * math.sin(slope) / com_depth
    return math.asin(s) if s < 1.0 else math.pi / 2


def slope_at_rest(tilt: float, com_depth: float, radius: float) -> float:
    """The slope (rad) on which the closed sphere rests at ``tilt`` (rad): the inverse of
    :func:`resting_tilt`, how the robot tells the slope it lies on from its accelerometer."""
    return math.asin(min(1.0, com_depth * math.sin(min(tilt, math.pi / 2)) / radius))


def opening_tilt(com_depth: float, radius: float) -> float:
    """The largest resting tilt (rad) from which the closed sphere opens: its resting tilt on
    :data:`MAX_OPENING_SLOPE` (14.5 deg for the "friction" robot, 12.9 deg with rollers,
    whose centre of mass lies lower). "Upright" for a sphere whose centre of mass is below its
    centre is this: on a slope it can never rest with its axis vertical."""
    return resting_tilt(MAX_OPENING_SLOPE, com_depth, radius)


def righting(previous: bool, tilt: float, pots: list[float], lid: float) -> bool:
    """The self-righting latch of one robot: set when the sensed tilt (rad) exceeds
    :data:`TIPPED_TILT` while the robot is open, held until it is closed
    (:data:`RETRACT_TOLERANCE`, :data:`LID_TOLERANCE`)."""
    closed = max(pots) < RETRACT_TOLERANCE and lid < LID_TOLERANCE
    return (previous or tilt > TIPPED_TILT) and not closed


def righting_batch(
    previous: np.ndarray, tilt: np.ndarray, pots: np.ndarray, lid: np.ndarray
) -> np.ndarray:
    """:func:`righting` for ``(N,)`` robots (``pots``: ``(N, 3)``)."""
    closed = (np.asarray(pots).max(axis=-1) < RETRACT_TOLERANCE) & (np.asarray(lid) < LID_TOLERANCE)
    latched: np.ndarray = (np.asarray(previous) | (np.asarray(tilt) > TIPPED_TILT)) & ~closed
    return latched


def tilt_one(x: float, y: float, z: float) -> float:
    """:func:`tilt` of one reading given as plain floats (the control loop's, which has them
    as floats already)."""
    n = math.sqrt(x * x + y * y + z * z)
    cos = min(1.0, max(-1.0, z / n)) if n > 0.0 else 1.0
    return math.acos(cos)


def tilt(accel: np.ndarray) -> np.ndarray:
    """Angle (rad) between the body's up axis and the (filtered) accelerometer reading, which
    at rest points up, against gravity; ``(..., 3)`` readings in the body frame.

    The C library's ``acos`` on each reading, for one reading or many: numpy's ``arccos``
    takes other SIMD kernels on other CPUs (see :mod:`neuro.arithmetic`)."""
    a = np.asarray(accel, dtype=float)
    if a.ndim == 1:  # one reading: plain floats, a tenth of numpy's cost on 3 elements
        one: np.ndarray = np.array(tilt_one(*a.tolist()))
        return one
    norm = np.sqrt((a * a).sum(axis=-1))
    cos = np.where(norm > 0.0, a[..., 2] / np.where(norm > 0.0, norm, 1.0), 1.0)
    cos = np.clip(cos, -1.0, 1.0)
    angle = np.array([math.acos(c) for c in cos.ravel().tolist()]).reshape(cos.shape)
    return angle


def mode(
    pots: list[float],
    lid: float,
    legged: bool,
    tilt: float,
    p: RobotParams,
    righting: bool = False,
) -> str:
    """The robot's mode from its potentiometers (rear, left, right leg; lid), the sensed tilt
    (rad), I3 and the self-righting latch (see "Modes" in the module docstring)."""
    if max(pots) < RETRACT_TOLERANCE and lid < LID_TOLERANCE:
        return "dormant"
    if tilt > TIPPED_TILT or righting:
        return "tipped"
    if _transformed_one(pots, lid, p):
        return "legged" if legged else "wheeled"
    return "transforming"


def proximity(distance: np.ndarray, p: RobotParams) -> np.ndarray:
    """IR proximity in [0, 1] from rangefinder distances (m; negative = no hit)."""
    d = np.asarray(distance, dtype=float)
    prox = np.clip(1.0 - d / p.ir_range, 0.0, 1.0)
    return np.where(d < 0.0, 0.0, prox)


def ir_input(prox: np.ndarray) -> np.ndarray:
    """The MRC's input convention: I = 2p - 1."""
    inputs: np.ndarray = 2.0 * np.asarray(prox) - 1.0
    return inputs
