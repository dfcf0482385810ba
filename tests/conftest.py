"""Fixtures shared by the lab's tests."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from test_app_fixtures import make_lab

import robot
from app import Lab


@pytest.fixture
def lab() -> Iterator[Lab]:
    """A lab running the toy simulation on a free port, stopped after the test."""
    lab = make_lab()
    try:
        yield lab
    finally:
        lab.stop()


@pytest.fixture
def sim() -> robot.Simulation:
    """A fresh simulation: the default robot, transformed, on flat ground, at rest at t = 0."""
    return robot.Simulation()


@pytest.fixture
def settled(sim: robot.Simulation) -> robot.Simulation:
    """The default robot after 1 s with the default inputs: standing on its wheels."""
    sim.run(1.0)
    return sim
