"""The lab with the real robot model: the simulation responds to the GUI as the paper says.

The lab runs on a free port with ``robot.Simulation`` and ``neuro.Controller``; inputs are
set through the GUI handles, as a callback from the page would.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import pytest

from app import Lab
from app.testing.wsclient import wait_for


@pytest.fixture
def lab() -> Iterator[Lab]:
    lab = Lab(port=0, environment_map=False).start()
    try:
        yield lab
    finally:
        lab.stop()


def joint_series(lab: Lab, joint: str, seconds: float) -> np.ndarray:
    """A joint's angle in every published snapshot for ``seconds`` of wall time."""
    adr = int(lab.loop.latest.body.model.joint(joint).qposadr[0])
    values, seen = [], -1
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        snap = lab.loop.latest
        if snap.clock.seq != seen:
            seen = snap.clock.seq
            values.append(snap.body.qpos[adr])
        time.sleep(0.01)
    return np.array(values)


def test_the_lab_offers_the_robot_package_choices(lab: Lab) -> None:
    import robot

    assert lab.arenas == tuple(robot.ARENAS)
    assert lab.wheel_models == tuple(robot.WHEEL_MODELS)
    assert lab.gui.simulation.arena.options == tuple(robot.ARENAS)
    names = lab.loop.latest.ir.names
    assert len(names) == 2 and len(lab.loop.latest.ir.distance) == 2


def test_i3_makes_the_front_legs_oscillate(lab: Lab) -> None:
    before = joint_series(lab, "leg_left", 1.5)
    lab.gui.inputs["I3"].value = 1.0
    time.sleep(1.5)
    left = joint_series(lab, "leg_left", 2.6)  # two CPG periods at 0.79 Hz
    assert np.ptp(left) > 0.15
    assert np.ptp(left) > 5 * np.ptp(before)
    # Crossing the mean about twice per period: an oscillation, not a drift.
    crossings = np.count_nonzero(np.diff(np.sign(left - left.mean())) != 0)
    assert 3 <= crossings <= 8


def test_i4_closes_the_body(lab: Lab) -> None:
    hinge = joint_series(lab, "body_hinge", 0.5)
    assert hinge.mean() > 0.5  # transformed: the shells stand open
    lab.gui.inputs["I4"].value = 1.0
    assert wait_for(lambda: lab.loop.latest.mode == "dormant", 10.0)
    closed = joint_series(lab, "body_hinge", 0.5)
    assert closed.mean() < 0.2 * hinge.mean()


def test_fig4a_preset_transforms_from_dormant(lab: Lab) -> None:
    lab.gui.ctx.submit("preset", "fig4a")
    assert wait_for(lambda: lab.loop.latest.preset.name == "fig4a")
    assert wait_for(lambda: lab.loop.latest.mode == "dormant", 3.0)
    modes = set()
    deadline = time.monotonic() + 9.0
    while time.monotonic() < deadline and lab.loop.latest.preset.name == "fig4a":
        modes.add(lab.loop.latest.mode)
        time.sleep(0.05)
    assert "transforming" in modes
    assert wait_for(lambda: lab.loop.latest.mode in ("wheeled", "legged"), 4.0), modes


def test_wheel_model_rebuilds_live(lab: Lab) -> None:
    ngeom = lab.loop.latest.body.model.ngeom
    lab.gui.simulation.wheels.value = "rollers"
    assert wait_for(lambda: lab.loop.latest.settings.wheels == "rollers")
    assert lab.loop.latest.body.model.ngeom > ngeom  # the rollers are modelled as bodies
    assert wait_for(lambda: lab.scene._generation == lab.loop.latest.clock.generation)
    t = lab.loop.latest.clock.sim_time
    assert wait_for(lambda: lab.loop.latest.clock.sim_time > t + 0.5)


def test_start_pose_is_applied(lab: Lab) -> None:
    lab.gui.start_pose.custom_pose.value = True
    lab.gui.start_pose.start_x.value = 0.5
    lab.gui.start_pose.start_y.value = -0.25
    lab.gui.start_pose.start_yaw.value = 90.0
    lab.gui.ctx.submit("start", lab.gui.start_pose.value())
    assert wait_for(lambda: lab.loop.latest.settings.pose == (0.5, -0.25, 90.0))
    x, y, _ = lab.loop.latest.body.xpos[lab.scene._body]
    assert (x, y) == pytest.approx((0.5, -0.25), abs=0.05)
