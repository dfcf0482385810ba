"""Autonomous obstacle avoidance with the IR sensors driving I1 and I2.

Corner trials and their escape criterion are :mod:`robot.measure`'s: the robot starts
0.6-1.2 m from the vertex of a 90 deg corner, near its bisector (+-0.1 m), facing the vertex
within +-20 deg, with I3 = I4 = I5 = 0. It **escapes** when its distance from the vertex reaches
the starting distance plus 0.5 m (it has turned away and driven off) within 20 s; otherwise it
is stuck or still turning there.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import neuro
import robot
from robot import measure
from robot.measure import corner_start

TRIALS = 20
SUCCESS_RATE = 0.9


def test_corner_starts_are_spread():
    starts = np.array([corner_start(i) for i in range(TRIALS)])
    assert starts[:, 0].min() >= 0.6 and starts[:, 0].max() <= 1.2
    assert np.ptp(starts[:, 0]) > 0.4
    assert np.all(np.abs(np.degrees(starts[:, 2] - math.pi)) <= 20.0)


@pytest.mark.parametrize("wheels", robot.WHEEL_MODELS)
def test_mrc_escapes_the_corner(wheels):
    results = measure.corner(wheels, neuro.Controller, n=TRIALS).trials
    escaped = sum(r[0] for r in results)
    assert escaped >= SUCCESS_RATE * TRIALS, f"{escaped}/{TRIALS} escaped"
    # One large turn, as in the paper: no trial needs long.
    assert max(r[1] for r in results if r[0]) < 15.0


def test_braitenberg_baseline_does_no_better_in_the_corner():
    """The paper's claim: without memory the robot turns back and forth or gets stuck."""
    mrc = measure.corner("friction", neuro.Controller, n=TRIALS).escapes
    brait = measure.corner("friction", neuro.Braitenberg, n=TRIALS).escapes
    assert brait <= mrc
    assert brait < SUCCESS_RATE * TRIALS


@pytest.mark.parametrize("wheels", robot.WHEEL_MODELS)
def test_roams_the_room_for_a_minute_without_getting_stuck(wheels):
    r = measure.roam(wheels, seconds=60.0, window=5.0, seed=3, cell=0.5)
    assert r.least_travel > 0.1  # m in every 5 s window
    assert r.cells >= 10  # it explores, rather than circling in one place
    half = robot.ArenaConfig().room_half_size
    assert r.extent < half
