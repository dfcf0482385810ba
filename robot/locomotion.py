"""Driving, turning, sidestepping, transforming and roaming, measured: each procedure builds a
:class:`robot.Simulation` on open ground, holds the inputs and returns what it saw."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from robot.metrics import (
    _heading_change_deg,
    body_frame_displacement,
)
from robot.simulation import Simulation

#: I1..I5 for driving forward on wheels (both IR inputs clear).
FORWARD = (-1.0, -1.0, 0.0, 0.0, 0.0)
#: I1..I5 for driving backward on wheels (both IR inputs at "obstacle").
BACKWARD = (1.0, 1.0, 0.0, 0.0, 0.0)
#: I1..I5 for turning: I2 (right IR) high turns left, I1 (left IR) high turns right.
TURN = {"left": (-1.0, 1.0, 0.0, 0.0, 0.0), "right": (1.0, -1.0, 0.0, 0.0, 0.0)}
#: Seconds the inputs are held before a measurement starts.
SETTLE_SECONDS = 1.0


# --------------------------------------------------------------------------- helpers


def body_frame_motion(sim: Simulation, seconds: float) -> tuple[float, float, float]:
    """Run ``sim`` for ``seconds`` and return its mean forward and leftward speed (m/s) and mean
    yaw rate (deg/s), from :func:`body_frame_displacement` of the poses it passed through."""
    steps = round(seconds * sim.control_hz)
    if steps < 1:
        raise ValueError(f"seconds must span at least one control period, got {seconds!r}")
    poses = [sim.pose]
    for _ in range(steps):
        sim.step()
        poses.append(sim.pose)
    fwd, left, turned = body_frame_displacement(np.array(poses))
    span = steps / sim.control_hz
    return fwd / span, left / span, turned / span


def settled(
    wheels: str, inputs: Sequence[float], seconds: float = SETTLE_SECONDS, **kw: Any
) -> Simulation:
    """A transformed robot on flat ground that has held ``inputs`` for ``seconds``."""
    sim = Simulation(arena="flat", wheels=wheels, **kw)
    sim.inputs = list(inputs)
    sim.run(seconds)
    return sim


def time_until_mode(
    sim: Simulation,
    mode: str,
    timeout: float,
    each_step: Callable[[Simulation], None] | None = None,
) -> float:
    """Step until ``sim.mode == mode`` and return the seconds taken; ``math.inf`` once more
    than ``timeout`` seconds have passed without it. ``each_step(sim)`` runs after every
    control period."""
    t0 = sim.time
    while sim.mode != mode:
        sim.step()
        if each_step is not None:
            each_step(sim)
        if sim.time - t0 > timeout:
            return math.inf if sim.mode != mode else sim.time - t0
    return sim.time - t0


# --------------------------------------------------------------------------- wheels
@dataclass(frozen=True)
class Forward:
    """Driving ``distance`` m forward on wheels (:data:`FORWARD`)."""

    reached: bool  # covered the distance within the timeout
    seconds: float  # time taken
    speed: float  # m/s, distance / seconds
    heading_change_deg: float  # signed yaw change over the run
    alignment: float  # cos of the angle between the path and the starting heading
    mode: str  # at the end


def forward(wheels: str, distance: float = 2.0, timeout: float = 20.0) -> Forward:
    """Hold :data:`FORWARD` for :data:`SETTLE_SECONDS`, then time the next ``distance`` m
    (straight-line distance from where the timing started)."""
    sim = settled(wheels, FORWARD)
    x0, y0, yaw0 = sim.pose
    t0 = sim.time
    reached = True
    while math.hypot(sim.pose[0] - x0, sim.pose[1] - y0) < distance:
        sim.step()
        if sim.time - t0 >= timeout and math.hypot(sim.pose[0] - x0, sim.pose[1] - y0) < distance:
            reached = False
            break
    x, y, yaw = sim.pose
    seconds = sim.time - t0
    return Forward(
        reached=reached,
        seconds=seconds,
        speed=distance / seconds,
        heading_change_deg=_heading_change_deg(yaw0, yaw),
        alignment=math.cos(math.atan2(y - y0, x - x0) - yaw0),
        mode=sim.mode,
    )


@dataclass(frozen=True)
class Backward:
    """Driving backward on wheels (:data:`BACKWARD`) for a fixed time."""

    velocity: float  # m/s along the heading (body frame), negative when going backwards
    distance: float  # m, straight line from start to end
    heading_change_deg: float  # absolute yaw change over the run

    @property
    def speed(self) -> float:
        """Backward speed, m/s (positive when going backwards)."""
        return -self.velocity

    @property
    def heading_change_per_half_metre(self) -> float:
        """Absolute yaw change per 0.5 m travelled, deg."""
        return self.heading_change_deg * 0.5 / self.distance


def backward(wheels: str, seconds: float = 4.0) -> Backward:
    """Hold :data:`BACKWARD` for :data:`SETTLE_SECONDS`, then measure ``seconds`` more."""
    sim = settled(wheels, BACKWARD)
    x0, y0, yaw0 = sim.pose
    fwd, _, _ = body_frame_motion(sim, seconds)
    x, y, yaw = sim.pose
    return Backward(
        velocity=fwd,
        distance=math.hypot(x - x0, y - y0),
        heading_change_deg=abs(_heading_change_deg(yaw0, yaw)),
    )


def turn_rate(wheels: str, side: str, seconds: float = 2.0) -> float:
    """Mean yaw rate (deg/s, left positive) over ``seconds`` after :data:`SETTLE_SECONDS` of
    ``TURN[side]``: ``"left"`` is I2 high, ``"right"`` is I1 high."""
    sim = settled(wheels, TURN[side])
    _, _, rate = body_frame_motion(sim, seconds)
    return rate


# --------------------------------------------------------------------------- legs
@dataclass(frozen=True)
class Sidestep:
    """Walking on the legs (I3 = 1) with sidestep direction I5."""

    lateral: float  # m/s, leftward positive (body frame)
    forward: float  # m/s (body frame)
    yaw_rate: float  # deg/s, left positive
    mode: str  # after settling, before the measurement


def sidestep(wheels: str, i5: float, settle: float = 2.0, seconds: float = 12.0) -> Sidestep:
    """Hold I1 = I2 = -1, I3 = 1, I4 = 0 and ``i5`` for ``settle`` s, then measure the body
    frame motion over ``seconds``."""
    sim = settled(wheels, [-1.0, -1.0, 1.0, 0.0, i5], seconds=settle)
    mode = sim.mode
    fwd, lat, rate = body_frame_motion(sim, seconds)
    return Sidestep(lateral=lat, forward=fwd, yaw_rate=rate, mode=mode)


# --------------------------------------------------------------------------- transformation
@dataclass(frozen=True)
class Transformation:
    """Times of one expansion from the closed sphere and the closing that follows."""

    open_seconds: float  # I4 1 -> 0 until "wheeled"; inf if not within the timeout
    close_seconds: float  # I4 0 -> 1 until "dormant"; inf if not reached (or never opened)
    mode: str  # at the end (the mode it was stuck in, after a timeout)
    sim: Simulation  # the simulation at the end, ``hold`` s after closing


def transformation(
    wheels: str,
    timeout: float = 3.0,
    hold: float = 0.5,
    each_step: Callable[[Simulation], None] | None = None,
    opened: Callable[[Simulation], None] | None = None,
    dormant: Callable[[Simulation], None] | None = None,
) -> Transformation:
    """Start dormant with I4 = 1 for ``hold`` s, set all inputs to 0 (the expansion of Fig. 4a)
    and time it until "wheeled"; hold ``hold`` s, set I4 = 1 and time it until "dormant"; hold
    ``hold`` s. ``dormant(sim)`` runs before the expansion, ``opened(sim)`` after the hold in
    the open posture and ``each_step(sim)`` after every control period of either phase."""
    sim = Simulation(arena="flat", wheels=wheels, start="dormant")
    sim.inputs = [-1.0, -1.0, 0.0, 1.0, 0.0]
    sim.run(hold)
    if dormant is not None:
        dormant(sim)
    sim.inputs = [0.0, 0.0, 0.0, 0.0, 0.0]
    t_open = time_until_mode(sim, "wheeled", timeout, each_step)
    if math.isinf(t_open):
        return Transformation(t_open, math.inf, sim.mode, sim)
    sim.run(hold)
    if opened is not None:
        opened(sim)
    sim.inputs[3] = 1.0
    t_close = time_until_mode(sim, "dormant", timeout, each_step)
    mode = sim.mode
    if not math.isinf(t_close):
        sim.run(hold)
        mode = sim.mode
    return Transformation(t_open, t_close, mode, sim)


# --------------------------------------------------------------------------- roaming
@dataclass(frozen=True)
class Roam:
    """Autonomous roaming in the room arena."""

    least_travel: float  # m, smallest displacement over any ``window`` s
    cells: int  # 0.5 m x 0.5 m floor cells visited
    extent: float  # m, largest |x| or |y| reached (walls at ArenaConfig.room_half_size)


def roam(
    wheels: str, seconds: float = 60.0, window: float = 5.0, seed: int = 3, cell: float = 0.5
) -> Roam:
    """Let the IR sensors drive I1 and I2 in the room for ``seconds`` and measure how little
    the robot moved in any ``window`` and how much of the floor it covered."""
    if not 0 < window < seconds:
        raise ValueError(f"window must be in (0, seconds), got {window!r} of {seconds!r}")
    sim = Simulation(arena="room", wheels=wheels, seed=seed)
    sim.ir_drives_inputs = True
    sim.run(seconds)
    xy = sim.trace.values("x_m", "y_m")
    k = round(window * sim.control_hz)
    moved = np.linalg.norm(xy[k:] - xy[:-k], axis=1)
    cells = {(int(x // cell), int(y // cell)) for x, y in xy}
    return Roam(
        least_travel=float(moved.min()),
        cells=len(cells),
        extent=float(np.abs(xy).max()),
    )
