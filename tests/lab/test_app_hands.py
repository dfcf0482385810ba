"""Hands on the robot: a drag pushes it through ``xfrc_applied`` (bounded), a click on the
floor places it and a second one turns it; a page's nonsense is refused without a traceback.

The push's physics is measured on ``robot.Simulation`` stepped here, with no wall clock; the
page's side on the toy lab through the raw websocket client, sending what a page sends.
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np
import pytest

from app import Lab
from app.sim import hands
from app.sim.controls import sanitize
from app.sim.requests import MAX_PUSH_N, InvalidRequest, Place, Push
from app.testing.wsclient import ViserClient, wait_for
from tests.support.toy_lab import ToySimulation, asyncio_errors

# -- the bounds, without a simulation ------------------------------------------------------


def test_a_page_push_is_scaled_to_the_cap_and_nonsense_is_refused() -> None:
    push = sanitize("push", ((0.0, 0.0, 0.1), (1e300, 0.0, 0.0)))
    assert isinstance(push, Push)
    assert push.force is not None
    assert np.linalg.norm(push.force) == pytest.approx(MAX_PUSH_N)
    assert push.force[0] == pytest.approx(MAX_PUSH_N)
    assert sanitize("push", None) == Push()
    for bad in (
        ((0, 0, 0), (math.nan, 0, 0)),
        ((0, 0, math.inf), (1, 0, 0)),
        ((0, 0), (1, 0, 0)),
        "push",
        ((0, 0, 0), ("1", 0, 0)),
    ):
        with pytest.raises(InvalidRequest):
            sanitize("push", bad)


def test_place_takes_x_and_y_together_and_wraps_the_heading() -> None:
    assert sanitize("place", (1.0, 2.0, None)) == Place(1.0, 2.0, None)
    assert sanitize("place", (None, None, 270.0)) == Place(None, None, -90.0)
    assert sanitize("place", (99.0, -99.0, None)) == Place(5.0, -5.0, None)
    for bad in ((1.0, None, None), (None, None, None), (math.nan, 0.0, None), (0, 0)):
        with pytest.raises(InvalidRequest):
            sanitize("place", bad)


def test_a_push_stays_below_the_weight_and_stops_along_a_fast_motion() -> None:
    weight = 24.5
    f = hands.bounded_force(np.array([0.0, 0.0, 100.0]), np.zeros(3), weight)
    assert f[2] == pytest.approx(hands.PUSH_WEIGHT_FRACTION * weight)
    assert f[2] < weight  # it can never lift the robot
    fast = np.array([2.0 * hands.PUSH_MAX_SPEED_M_S, 0.0, 0.0])
    f = hands.bounded_force(np.array([5.0, 3.0, 0.0]), fast, weight)
    assert f == pytest.approx([0.0, 3.0, 0.0])  # nothing more along the motion
    f = hands.bounded_force(np.array([-5.0, 3.0, 0.0]), fast, weight)
    assert f == pytest.approx([-5.0, 3.0, 0.0])  # braking it is allowed
    wrench = hands.push_wrench(np.array([10.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]), np.zeros(3))
    assert wrench[5] == pytest.approx(hands.PUSH_ARM_M)  # the lever arm is limited


def test_a_push_ends_when_not_renewed_and_after_its_longest_time() -> None:
    sim = ToySimulation()
    h = hands.Hands()
    body = hands.free_body(sim.model)
    h.request(Push((0.0, 0.0, 0.1), (0.0, 5.0, 0.0)), sim.time, now=0.0)
    h.before_step(sim, now=0.1)
    assert sim.data.xfrc_applied[body, 1] == pytest.approx(5.0)
    assert h.shown() is not None
    h.before_step(sim, now=0.1 + hands.PUSH_HOLD_S + 0.01)  # the page went quiet
    assert sim.data.xfrc_applied[body, 1] == 0.0
    assert h.shown() is None
    # Renewed without pause, it still ends PUSH_MAX_S (simulated) after it began.
    h.request(Push((0.0, 0.0, 0.1), (0.0, 5.0, 0.0)), sim.time, now=1.0)
    t0, pushed = sim.time, 0.0
    for k in range(200):
        h.request(Push((0.0, 0.0, 0.1), (0.0, 5.0, 0.0)), sim.time, now=1.0 + 0.01 * k)
        h.before_step(sim, now=1.0 + 0.01 * k)
        if h.shown() is not None:  # the push is on (its force may be spent: see the budget)
            pushed = sim.time - t0 + 0.04
        sim.step()
    assert hands.PUSH_MAX_S - 0.05 <= pushed <= hands.PUSH_MAX_S + 0.05


# -- the push's physics on the robot (simulated time only) ---------------------------------


def _pushed(sim, h: hands.Hands, force: tuple[float, float, float], seconds: float) -> None:
    """Push at the body's centre of mass for ``seconds``, renewed every period."""
    now = 0.0
    for _ in range(round(seconds * sim.control_hz)):
        now += 1.0 / sim.control_hz
        h.request(Push(tuple(sim.data.xipos[1]), force), sim.time, now)
        h.before_step(sim, now)
        sim.step()
    h.end()
    h.before_step(sim, now)


def _body_velocity(sim) -> tuple[float, float]:
    """(forward, left) speed in the robot's frame, m/s."""
    yaw = sim.pose[2]
    vx, vy = float(sim.data.qvel[0]), float(sim.data.qvel[1])
    return vx * math.cos(yaw) + vy * math.sin(yaw), -vx * math.sin(yaw) + vy * math.cos(yaw)


def test_a_wheeled_robot_pushed_sideways_keeps_driving_forward() -> None:
    import robot

    sim = robot.Simulation(arena="flat")
    h = hands.Hands()
    sim.run(2.0)
    forward_before, _ = _body_velocity(sim)
    y0 = sim.pose[1]
    _pushed(sim, h, (0.0, 8.0, 0.0), 0.2)
    assert not sim.data.xfrc_applied.any()  # the push has ended
    _, left = _body_velocity(sim)
    assert left > 0.4  # measured 0.57 m/s sideways right after the push
    sim.run(1.0)
    assert sim.pose[1] - y0 > 0.3  # measured 0.54 m
    sim.run(2.0)
    forward_after, _ = _body_velocity(sim)
    assert forward_before == pytest.approx(0.168, abs=0.01)
    assert forward_after == pytest.approx(forward_before, abs=0.01)  # measured 0.165 / 0.168
    assert sim.mode == "wheeled"


def test_a_pushed_closed_sphere_rolls_and_settles() -> None:
    import robot

    sim = robot.Simulation(arena="flat", start="dormant")
    h = hands.Hands()
    sim.run(2.0)
    x0 = sim.pose[0]
    _pushed(sim, h, (15.0, 0.0, 0.0), 0.5)
    travelled = []
    for _ in range(10):
        sim.run(1.0)
        travelled.append(sim.pose[0] - x0)
    speed = float(np.linalg.norm(sim.data.qvel[:2]))
    assert max(travelled) > 2.0  # measured 3.0 m: it rolls over, several turns
    assert speed < 0.06  # measured 0.046 m/s ten seconds later, and slowing
    assert abs(travelled[-1] - travelled[-2]) < 0.1  # measured 0.04 m in the last second
    assert sim.mode == "dormant"


# -- through the page --------------------------------------------------------------------


def _drag(name: str, phase: str, start, end) -> dict:
    return {
        "type": "SceneNodeDragMessage",
        "phase": phase,
        "name": name,
        "instance_index": 0,
        "start_position": tuple(float(v) for v in start),
        "start_screen_pos": (0.5, 0.5),
        "end_position": tuple(float(v) for v in end),
        "end_screen_pos": (0.6, 0.5),
        "button": "left",
        "modifier": None,
        "owner": "",
    }


def _robot_node(lab: Lab) -> str:
    names = lab.controls._gestures[("drag", "robot")]
    assert names
    return sorted(names)[0]


def _page_position(lab: Lab, world) -> np.ndarray:
    return np.asarray(world, float) + np.asarray(lab.scene.overlay.position, float)


def test_a_drag_on_the_robot_pushes_it_and_shows_the_arrow(lab: Lab) -> None:
    node = _robot_node(lab)
    y0 = float(lab.loop.latest.body.qpos[1])
    forces = []
    with ViserClient(lab.url) as client:
        for phase in ("start",) + ("update",) * 10:
            start = _page_position(lab, lab.loop.latest.body.xpos[1])
            client.send(_drag(node, phase, start, start + (0.0, 0.05, 0.0)))
            time.sleep(0.05)
            if lab.loop.latest.body.push is not None:
                forces.append(lab.loop.latest.body.push[1])
        assert lab.gui.hands._arrow is not None and lab.gui.hands._arrow.visible
        client.send(_drag(node, "end", start, start))
        assert wait_for(lambda: lab.loop.latest.body.push is None, 2.0)
    assert len(forces) >= 5
    # 0.05 m of drag at 40 N/m, along the drag (the toy ball stays below 1 m/s).
    assert np.median([f[1] for f in forces]) == pytest.approx(2.0, abs=0.1)
    assert float(lab.loop.latest.body.qpos[1]) - y0 > 0.05  # measured ~0.2 m on the toy ball
    assert wait_for(lambda: not lab.gui.hands._arrow.visible, 2.0)


def test_a_click_on_the_floor_places_the_robot_and_a_second_turns_it(lab: Lab) -> None:
    with ViserClient(lab.url) as client:
        client.set_value(client.find_gui("Place by clicking the floor"), True)
        assert wait_for(lambda: lab.gui.hands.place.value, 2.0)

        def click(world_xy) -> None:
            target = _page_position(lab, (*world_xy, 0.0))
            client.send(
                {
                    "type": "ScenePointerMessage",
                    "event_type": "click",
                    "ray_origin": tuple((target + (0.3, 0.0, 2.0)).tolist()),
                    "ray_direction": tuple(
                        (np.array([-0.3, 0.0, -2.0]) / math.hypot(0.3, 2.0)).tolist()
                    ),
                    "screen_pos": ((0.5, 0.5),),
                    "modifier": None,
                }
            )

        lab.loop.submit(sanitize("running", False))
        time.sleep(0.2)
        joints = lab.loop.latest.body.qpos[7:].copy()
        click((0.6, -0.4))
        assert wait_for(lambda: abs(lab.loop.latest.body.qpos[0] - 0.6) < 0.01, 2.0)
        assert lab.loop.latest.body.qpos[1] == pytest.approx(-0.4, abs=0.01)
        assert lab.loop.latest.body.qpos[7:] == pytest.approx(joints, abs=1e-9)  # kept
        click((0.6, 0.6))  # due north of it: heading +90 deg

        def yaw() -> float:
            w, x, y, z = lab.loop.latest.body.qpos[3:7]
            return math.degrees(math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))

        assert wait_for(lambda: abs(yaw() - 90.0) < 0.5, 2.0)
        assert lab.loop.latest.body.qpos[0] == pytest.approx(0.6, abs=0.01)


def test_a_page_that_places_with_place_off_is_ignored(lab: Lab) -> None:
    x0 = float(lab.loop.latest.body.qpos[0])
    lab.loop.submit(sanitize("running", False))
    with ViserClient(lab.url) as client:
        client.send(
            {
                "type": "ScenePointerMessage",
                "event_type": "click",
                "ray_origin": (0.5, 0.5, 2.0),
                "ray_direction": (0.0, 0.0, -1.0),
                "screen_pos": ((0.5, 0.5),),
                "modifier": None,
            }
        )
        time.sleep(0.3)
    assert float(lab.loop.latest.body.qpos[0]) == pytest.approx(x0, abs=1e-3)


def test_gestures_a_page_would_never_send_are_refused_without_a_traceback(
    lab: Lab, caplog: pytest.LogCaptureFixture, capfd: pytest.CaptureFixture[str]
) -> None:
    caplog.set_level(logging.WARNING)
    node = _robot_node(lab)
    before = dict(lab.gate.counts)
    with ViserClient(lab.url) as client:
        client.send(_drag(node, "start", (0, 0, 0), (math.nan, 0, 0)))
        client.send(_drag(node, "update", (0, 0, 0), (1e300, 0, 0)))
        client.send(_drag("/not/a/node", "start", (0, 0, 0), (0, 1, 0)))
        client.send({**_drag(node, "start", (0, 0, 0), (0, 1, 0)), "phase": "fling"})
        client.send({**_drag(node, "start", (0, 0, 0), (0, 1, 0)), "update_cb": 1})
        client.send(
            {
                "type": "ScenePointerMessage",
                "event_type": "click",
                "ray_origin": None,
                "ray_direction": None,
                "screen_pos": ((0.5, 0.5),),
                "modifier": None,
            }
        )
        client.send(
            {
                "type": "TransformControlsUpdateMessage",
                "name": "/lab/x",
                "wxyz": (1, 0, 0, 0),
                "position": (0, 0, 0),
                "owner": "",
            }  # fmt: skip
        )
        assert wait_for(lambda: sum(lab.gate.counts.values()) - sum(before.values()) >= 7, 3.0)
        time.sleep(0.3)
    assert lab.loop.latest.body.push is None
    assert lab.loop.alive
    out, err = capfd.readouterr()
    assert "Traceback" not in out + err + caplog.text
    assert not asyncio_errors(caplog)


# -- no page can launch the robot ------------------------------------------------------------


def test_placing_the_robot_inside_a_pillar_is_refused_and_it_stays_put() -> None:
    """In the room arena, a place onto the pillar at (0.9, 0.8) used to put the robot inside
    it: MuJoCo pushed it out and threw it 0.6 m up and 1.1 m across, tipped."""
    import robot

    sim = robot.Simulation(arena="room")
    sim.run(1.0)
    before = sim.data.qpos.copy()
    with pytest.raises(ValueError, match="inside") as refused:
        hands.place(sim, Place(0.9, 0.8, None))
    assert "\n" not in str(refused.value)
    assert sim.data.qpos == pytest.approx(before)  # where it was
    z = []
    for _ in range(round(1.0 * sim.control_hz)):
        sim.step()
        z.append(float(sim.data.qpos[2]))
    assert max(z) - before[2] < 0.01  # not thrown
    assert np.linalg.norm(sim.data.qpos[:2] - before[:2]) < 0.3  # driving on (~0.17 m/s)
    assert sim.mode == "wheeled"
    # A free spot beside it is taken.
    assert hands.place(sim, Place(0.5, 0.5, None))[:2] == (0.5, 0.5)
    assert hands.penetration_m(sim.model, sim.data) < hands.PLACE_TOLERANCE_M


@pytest.mark.parametrize(
    "height, directions",
    [
        (0.1, [(1.0, 0.0, 0.0)]),  # forwards, high on the robot
        (0.1, [(0.0, 1.0, 0.0), (0.0, -1.0, 0.0)]),  # sideways, back and forth
        (0.2, [(0.7, 0.7, 0.0)]),  # diagonally, at the top
    ],
)
def test_full_force_drags_restarted_every_two_seconds_do_not_tip_the_robot(
    height: float, directions: list[tuple[float, float, float]]
) -> None:
    """A page restarting a drag at the largest force as soon as the last one ends: each push
    may give the robot at most PUSH_ENERGY_J (refilled at PUSH_ENERGY_PER_S) and lets go of
    a robot that leans. Before these bounds a forward push high on the robot tipped it
    within 1.3 s, and back-and-forth sideways pushes left it tipped."""
    import robot

    sim = robot.Simulation(arena="flat")
    sim.run(1.0)
    h = hands.Hands()  # one period of neuro.CONTROL_HZ, as the robot runs
    z0, now, modes, rise = float(sim.data.qpos[2]), 0.0, [], 0.0
    for cycle in range(6):
        force = MAX_PUSH_N * np.array(directions[cycle % len(directions)])
        for _ in range(round(hands.PUSH_MAX_S * sim.control_hz) + 1):
            now += 1.0 / sim.control_hz
            point = tuple(sim.data.xipos[1] + (0.0, 0.0, height))
            h.request(Push(point, tuple(force)), sim.time, now)
            h.before_step(sim, now)
            sim.step()
            modes.append(sim.mode)
            rise = max(rise, float(sim.data.qpos[2]) - z0)
        h.request(Push(None, None), sim.time, now)  # the drag ends; the next begins at once
    assert "tipped" not in modes
    assert rise < 0.05, rise  # never thrown up
    assert sim.mode == "wheeled"
