"""Autonomous obstacle avoidance with the IR sensors driving I1 and I2.

Corner trials: the robot starts 0.6-1.2 m from the vertex of a 90 deg corner, near its
bisector (+-0.1 m), facing the vertex within +-20 deg, with I3 = I4 = I5 = 0. It **escapes**
when its distance from the vertex reaches the starting distance plus 0.5 m (it has turned
away and driven off) within 20 s; otherwise it is stuck or still turning there.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import neuro
import robot

TRIALS = 20
TRIAL_SECONDS = 20.0
ESCAPE_MARGIN = 0.5  # m beyond the starting distance
SUCCESS_RATE = 0.9


def corner_start(index: int) -> tuple[float, float, float]:
    rng = np.random.default_rng(1000 + index)
    dist = rng.uniform(0.6, 1.2)
    offset = rng.uniform(-0.1, 0.1)
    heading = math.pi + math.radians(rng.uniform(-20.0, 20.0))
    return dist, offset, heading


def corner_trial(wheels: str, controller, index: int) -> tuple[bool, float, int]:
    """(escaped, time taken in s, wall contacts) of one seeded corner trial."""
    x, y, yaw = corner_start(index)
    sim = robot.Simulation(
        arena="corner",
        wheels=wheels,
        controller=controller,
        pose=(x, y, yaw),
        seed=index,
        record=False,
    )
    sim.ir_drives_inputs = True
    goal = math.hypot(x, y) + ESCAPE_MARGIN
    for _ in range(round(TRIAL_SECONDS * sim.control_hz)):
        sim.step()
        px, py, _ = sim.pose
        if math.hypot(px, py) >= goal:
            return True, sim.time, sim.wall_contacts
    return False, sim.time, sim.wall_contacts


def test_corner_starts_are_spread():
    starts = np.array([corner_start(i) for i in range(TRIALS)])
    assert starts[:, 0].min() >= 0.6 and starts[:, 0].max() <= 1.2
    assert np.ptp(starts[:, 0]) > 0.4
    assert np.all(np.abs(np.degrees(starts[:, 2] - math.pi)) <= 20.0)


@pytest.mark.parametrize("wheels", robot.WHEEL_MODELS)
def test_mrc_escapes_the_corner(wheels):
    results = [corner_trial(wheels, neuro.Controller(), i) for i in range(TRIALS)]
    escaped = sum(r[0] for r in results)
    assert escaped >= SUCCESS_RATE * TRIALS, f"{escaped}/{TRIALS} escaped"
    # One large turn, as in the paper: no trial needs long.
    assert max(r[1] for r in results if r[0]) < 15.0


def test_braitenberg_baseline_does_no_better_in_the_corner():
    """The paper's claim: without memory the robot turns back and forth or gets stuck."""
    mrc = sum(corner_trial("friction", neuro.Controller(), i)[0] for i in range(TRIALS))
    brait = sum(corner_trial("friction", neuro.Braitenberg(), i)[0] for i in range(TRIALS))
    assert brait <= mrc
    assert brait < SUCCESS_RATE * TRIALS


@pytest.mark.parametrize("wheels", robot.WHEEL_MODELS)
def test_roams_the_room_for_a_minute_without_getting_stuck(wheels):
    sim = robot.Simulation(arena="room", wheels=wheels, seed=3)
    sim.ir_drives_inputs = True
    sim.run(60.0)
    pose = sim.trace.pose
    window = round(5.0 * sim.control_hz)
    moved = np.linalg.norm(pose[window:, :2] - pose[:-window, :2], axis=1)
    assert moved.min() > 0.1  # m in every 5 s window
    cells = {(int(x // 0.5), int(y // 0.5)) for x, y in pose[:, :2]}
    assert len(cells) >= 10  # it explores, rather than circling in one place
    half = robot.ArenaConfig().room_half_size
    assert np.abs(pose[:, :2]).max() < half
