"""Opening and righting, measured: the closed sphere opening while it rolls or on a slope,
free wheels sliding down a ramp, and standing up again after a tip."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

import neuro
from robot.arenas import ArenaConfig, ground_height
from robot.locomotion import SETTLE_SECONDS
from robot.simulation import Simulation

OPEN_MODES = ("wheeled", "legged")


def true_tilt_deg(sim: Simulation) -> float:
    """The body's real tilt (deg), from the simulator, not from the robot's sensors."""
    zz = float(sim.data.xmat[sim.model.body("body").id][8])
    return math.degrees(math.acos(max(-1.0, min(1.0, zz))))


def body_speed(sim: Simulation) -> float:
    """Horizontal speed of the body (m/s)."""
    return math.hypot(float(sim.data.qvel[0]), float(sim.data.qvel[1]))


@dataclass(frozen=True)
class Opening:
    """What :func:`open_while_rolling` saw."""

    worst_tilt_deg: float  # the largest true tilt while an open mode was reported
    speed_at_start: float | None  # body speed (m/s) when the lid's target first left 0
    wheeled_at: float | None  # simulated time of the first "wheeled" (None: never)
    final_mode: str  # the mode at the end


def open_while_rolling(sim: Simulation, release_at: float, seconds: float) -> Opening:
    """Hold I4 = 1, set it to 0 at ``release_at`` s and run to ``seconds``."""
    sim.inputs = [-1, -1, 0, 1, 0]
    worst, began, wheeled = 0.0, None, None
    while sim.time < seconds:
        if sim.time >= release_at:
            sim.inputs[3] = 0.0
        before = body_speed(sim)
        sim.step()
        mode = sim.mode
        if began is None and sim.data.actuator("body_hinge").ctrl[0] > 0.0:
            began = before
        if mode in OPEN_MODES:
            worst = max(worst, true_tilt_deg(sim))
            if wheeled is None:
                wheeled = sim.time
    return Opening(worst, began, wheeled, sim.mode)


def pushed_opening(wheels: str = "friction", release_after: float = 0.5) -> tuple[Opening, float]:
    """The closed sphere pushed at 1.2 m/s on flat ground, I4 = 0 ``release_after`` s after
    the push: what :func:`open_while_rolling` saw, and the simulated time of the push."""
    sim = Simulation(start="dormant", wheels=wheels)
    sim.inputs = [-1, -1, 0, 1, 0]
    sim.run(0.5)
    sim.data.qvel[0] = 1.2
    sim.data.qvel[4] = 1.2 / sim.params.shell_radius
    t0 = sim.time
    return open_while_rolling(sim, t0 + release_after, t0 + 16.0), t0


def ramp_opening(
    angle_deg: float = 10.0, release_at: float = 1.0, wheels: str = "friction"
) -> Opening:
    """The closed sphere rolling down a ramp, I4 = 0 at ``release_at`` s, for 25 s."""
    cfg = ArenaConfig(ramp_angle_deg=angle_deg)
    sim = Simulation(arena="ramp", start="dormant", arena_config=cfg, wheels=wheels)
    return open_while_rolling(sim, release_at, 25.0)


SLOPE_SETTLE_S = 2.5
"""Seconds the closed sphere lies on the slope (I4 = 1) before I4 = 0 asks it to open."""
SLOPE_SECONDS = 5.0
"""Seconds after I4 = 0 in :func:`slope_opening`."""


@dataclass(frozen=True)
class SlopeOpening:
    """What :func:`slope_opening` saw (angles in degrees, times in s)."""

    slope_deg: float
    rest_tilt_deg: float  # the body's true tilt when I4 went to 0
    onset_slope_deg: float | None  # the ground's slope under the body as the lid began to open
    stood_at: float | None  # first "wheeled" or "legged" (None: never)
    tipped: bool  # "tipped" was reported in some period
    final_mode: str
    on_ramp: bool  # the body ended over the ramp (not rolled down onto the floor)
    note: str  # Simulation.note at the end


def slope_opening(
    slope_deg: float,
    wheels: str = "friction",
    mechanics: str = "lab",
    settle: float = SLOPE_SETTLE_S,
    seconds: float = SLOPE_SECONDS,
) -> SlopeOpening:
    """The closed sphere dropped at the ramp arena's start on a ramp of ``slope_deg``, left
    to come to rest with I4 = 1 for ``settle`` s, then asked to open (I4 = 0) for ``seconds``
    (stopping half a second after it stands)."""
    cfg = ArenaConfig(ramp_angle_deg=slope_deg)
    sim = Simulation(
        arena="ramp", start="dormant", arena_config=cfg, wheels=wheels, mechanics=mechanics,
        record=False,
    )  # fmt: skip
    sim.run(settle)
    rest = true_tilt_deg(sim)
    sim.inputs[3] = 0.0
    onset: float | None = None
    stood: float | None = None
    tipped = False
    end = sim.time + seconds
    while sim.time < end and (stood is None or sim.time < stood + 0.5):
        sim.step()
        if onset is None and sim.data.actuator("body_hinge").ctrl[0] > 0.0:
            x, y, _ = sim.pose
            onset = slope_deg if ground_height("ramp", x, y, cfg) > 0.0 else 0.0
        mode = sim.mode
        tipped = tipped or mode == "tipped"
        if stood is None and mode in OPEN_MODES:
            stood = sim.time
    x, y, _ = sim.pose
    on_ramp = ground_height("ramp", x, y, cfg) > 0.0
    return SlopeOpening(slope_deg, rest, onset, stood, tipped, sim.mode, on_ramp, sim.note)


def free_wheel_slide(
    wheels: str = "friction",
    mechanics: str = "lab",
    slope_deg: float = 10.0,
    seconds: float = 0.6,
) -> float:
    """How far (m) the robot, standing on free wheels (every wheel neuron 0: a Braitenberg
    baseline with I1 = I2 = 0 and no bias) across a ramp of ``slope_deg``, rolls in
    ``seconds`` from rest."""
    sim = Simulation(
        arena="ramp", arena_config=ArenaConfig(ramp_angle_deg=slope_deg), wheels=wheels,
        mechanics=mechanics, controller=neuro.Braitenberg(gain=1.0, bias=0.0),
        pose=(-0.9, 0.0, math.pi / 2), record=False,
    )  # fmt: skip
    sim.inputs = [0.0, 0.0, 0.0, 0.0, 0.0]
    start = sim.pose
    sim.run(seconds)
    if sim.mode != "wheeled" or float(np.abs(sim.motors[[1, 3, 5]]).max()) != 0.0:
        raise RuntimeError(f"the robot did not stand on free wheels ({sim.mode})")
    return math.hypot(sim.pose[0] - start[0], sim.pose[1] - start[1])


RIGHTING_SECONDS = 20.0
"""Seconds :func:`righting_trial` waits for the robot to stand again after a tip."""


@dataclass(frozen=True)
class RightingTrial:
    """What :func:`righting_trial` saw (times in s after the tip)."""

    tip_deg: float
    axis_deg: float
    tipped_after: float | None  # first "tipped" (None: never reported)
    wheel_speed: float  # largest wheel speed (rad/s) from 0.5 s after "tipped" until closed
    closed_after: float | None  # first "dormant"
    stood_after: float | None  # first open mode after "dormant" (None: not within the run)
    final_tilt_deg: float


def righting_trial(
    tip_deg: float,
    axis_deg: float = 0.0,
    wheels: str = "friction",
    mechanics: str = "lab",
    seconds: float = RIGHTING_SECONDS,
) -> RightingTrial:
    """The robot standing and driving forward (I1 = I2 = -1) on the flat floor, tipped by
    ``tip_deg`` about the horizontal axis at ``axis_deg`` from its heading and dropped from
    5 cm above its stance; then run until it stands again or ``seconds`` pass."""
    sim = Simulation(wheels=wheels, mechanics=mechanics, record=False)
    sim.run(SETTLE_SECONDS)
    a, u = math.radians(tip_deg), math.radians(axis_deg)
    sim.data.qpos[2] += 0.05
    half = math.sin(a / 2)
    sim.data.qpos[3:7] = [math.cos(a / 2), half * math.cos(u), half * math.sin(u), 0.0]
    sim.data.qvel[:] = 0.0
    mujoco.mj_forward(sim.model, sim.data)
    t0 = sim.time
    tipped = closed = stood = None
    wheel = 0.0
    while sim.time - t0 < seconds and stood is None:
        sim.step()
        mode, t = sim.mode, sim.time - t0
        if tipped is None and mode == "tipped":
            tipped = t
        if tipped is not None and closed is None and t > tipped + 0.5:
            wheel = max(wheel, float(np.abs(sim.sensors["wheel_speeds"]).max()))
        if closed is None and mode == "dormant":
            closed = t
        if closed is not None and mode in OPEN_MODES:
            stood = t
    return RightingTrial(tip_deg, axis_deg, tipped, wheel, closed, stood, true_tilt_deg(sim))
