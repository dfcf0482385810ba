"""Locomotion behaviours of the closed loop (network + mapping + physics), for both omni
wheel models. Thresholds are the issue's floors; measured values are in the README."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import robot
from robot.geometry import interpenetrations, max_part_radius

WHEELS = robot.WHEEL_MODELS
P = robot.RobotParams()
FORWARD = [-1.0, -1.0, 0.0, 0.0, 0.0]
BACKWARD = [1.0, 1.0, 0.0, 0.0, 0.0]


def body_frame_motion(sim: robot.Simulation, seconds: float) -> tuple[float, float, float]:
    """Mean forward and leftward speed (m/s), each step measured along the heading it started
    with, and the mean yaw rate (deg/s) over ``seconds``."""
    fwd = lat = turned = 0.0
    x0, y0, yaw0 = sim.pose
    for _ in range(round(seconds * sim.control_hz)):
        sim.step()
        x, y, yaw = sim.pose
        c, s = math.cos(yaw0), math.sin(yaw0)
        fwd += (x - x0) * c + (y - y0) * s
        lat += -(x - x0) * s + (y - y0) * c
        turned += math.remainder(yaw - yaw0, 2 * math.pi)
        x0, y0, yaw0 = x, y, yaw
    return fwd / seconds, lat / seconds, math.degrees(turned) / seconds


def settled(wheels: str, inputs, **kw) -> robot.Simulation:
    sim = robot.Simulation(arena="flat", wheels=wheels, **kw)
    sim.inputs = list(inputs)
    sim.run(1.0)
    return sim


@pytest.mark.parametrize("wheels", WHEELS)
def test_forward_is_fast_and_straight_over_two_metres(wheels):
    sim = settled(wheels, FORWARD)
    x0, y0, yaw0 = sim.pose
    t0 = sim.time
    while math.hypot(sim.pose[0] - x0, sim.pose[1] - y0) < 2.0:
        sim.step()
        assert sim.time - t0 < 20.0, "did not cover 2 m in 20 s"
    x, y, yaw = sim.pose
    speed = 2.0 / (sim.time - t0)
    assert speed >= 0.1
    assert abs(math.degrees(math.remainder(yaw - yaw0, 2 * math.pi))) <= 5.0
    assert math.cos(math.atan2(y - y0, x - x0) - yaw0) > 0.99  # along the heading
    assert sim.mode == "wheeled"


@pytest.mark.parametrize("wheels", WHEELS)
def test_backward_is_mostly_straight(wheels):
    sim = settled(wheels, BACKWARD)
    x0, y0, yaw0 = sim.pose
    fwd, lat, rate = body_frame_motion(sim, 4.0)
    assert fwd < -0.1  # m/s, backwards
    moved = math.hypot(sim.pose[0] - x0, sim.pose[1] - y0)
    turned = abs(math.degrees(math.remainder(sim.pose[2] - yaw0, 2 * math.pi)))
    assert moved > 0.4
    assert turned <= 30.0 * moved / 0.5


@pytest.mark.parametrize("wheels", WHEELS)
@pytest.mark.parametrize(
    ("inputs", "sign"),
    [([-1.0, 1.0, 0, 0, 0], +1), ([1.0, -1.0, 0, 0, 0], -1)],
    ids=["right-high-turns-left", "left-high-turns-right"],
)
def test_turning_away_from_the_high_input(wheels, inputs, sign):
    sim = settled(wheels, inputs)
    _, _, rate = body_frame_motion(sim, 2.0)
    assert sign * rate >= 30.0


@pytest.mark.parametrize("wheels", WHEELS)
@pytest.mark.parametrize(("i5", "sign"), [(0.0, -1), (1.0, +1)], ids=["I5=0-right", "I5=1-left"])
def test_sidestep_direction_follows_i5(wheels, i5, sign):
    sim = settled(wheels, [-1.0, -1.0, 1.0, 0.0, i5])
    assert sim.mode == "legged"
    fwd, lat, rate = body_frame_motion(sim, 8.0)
    assert sign * lat >= 0.01
    assert abs(lat) > abs(fwd)
    assert abs(rate) < 20.0  # deg/s: a sidestep, not a turn


@pytest.mark.parametrize("wheels", WHEELS)
def test_sidestep_switches_direction_on_the_fly(wheels):
    sim = settled(wheels, [-1.0, -1.0, 1.0, 0.0, 0.0])
    _, right, _ = body_frame_motion(sim, 6.0)
    sim.inputs[4] = 1.0
    sim.run(1.0)
    _, left, _ = body_frame_motion(sim, 6.0)
    assert right < -0.01 and left > 0.01


@pytest.mark.parametrize("wheels", WHEELS)
def test_transformation_opens_lifts_and_closes_without_collisions(wheels):
    sim = robot.Simulation(arena="flat", wheels=wheels, start="dormant")
    sim.inputs = [-1.0, -1.0, 0.0, 1.0, 0.0]
    sim.run(0.5)
    assert sim.mode == "dormant"
    clashes: set[str] = set()
    sim.inputs = [0.0, 0.0, 0.0, 0.0, 0.0]  # expansion with the other inputs at 0, as in Fig. 4a
    t0 = sim.time
    while sim.mode != "wheeled":
        sim.step()
        clashes |= set(interpenetrations(sim.model, sim.data, P))
        assert sim.time - t0 <= 3.0, f"still {sim.mode} after 3 s"
    t_open = sim.time - t0
    sim.run(0.5)
    assert sim.data.qpos[2] > P.shell_radius + 0.004  # body on its wheels
    legs = sim.sensors["leg_angles"]
    assert np.allclose(legs, P.leg_stance_angle, atol=0.06)  # stopped at the stance
    assert sim.sensors["lid_angle"] == pytest.approx(P.lid_open_angle, abs=0.1)
    sim.inputs[3] = 1.0
    t0 = sim.time
    while sim.mode != "dormant":
        sim.step()
        clashes |= set(interpenetrations(sim.model, sim.data, P))
        assert sim.time - t0 <= 3.0, f"still {sim.mode} after 3 s"
    sim.run(0.5)
    assert clashes == set()
    assert max_part_radius(sim.model, sim.data, P) < P.shell_radius
    assert abs(sim.sensors["lid_angle"]) < 0.05
    assert sim.data.qpos[2] == pytest.approx(P.shell_radius, abs=0.004)  # resting on the shell
    assert t_open < 3.0


def test_expansion_waits_for_an_upright_body():
    sim = robot.Simulation(arena="flat", start="dormant")
    # Lay the closed sphere on its side (rolled 90 deg about x) and hold it there.
    sim.data.qpos[3:7] = [math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0]
    mujoco.mj_forward(sim.model, sim.data)
    sim.inputs[3] = 0.0
    for _ in range(10):
        sim.data.qvel[:] = 0.0
        sim.step()
    assert np.all(sim.sensors["leg_angles"] < 0.05)
    assert sim.sensors["lid_angle"] < 0.05
    # Upright again: the expansion runs.
    sim.data.qpos[3:7] = [1.0, 0.0, 0.0, 0.0]
    mujoco.mj_forward(sim.model, sim.data)
    sim.run(1.5)
    assert sim.mode == "wheeled"


@pytest.mark.parametrize("wheels", WHEELS)
def test_closed_sphere_rolls_down_the_ramp_and_on(wheels):
    sim = robot.Simulation(arena="ramp", wheels=wheels, start="dormant")
    x0 = sim.pose[0]
    assert x0 < -0.5  # on the slope
    sim.run(4.0)
    x = sim.pose[0]
    assert x > 1.0  # past the foot of the ramp (x = 0) and on across the flat
    assert np.linalg.norm(sim.data.qvel[:2]) > 0.3
    assert sim.mode == "dormant"


@pytest.mark.parametrize("wheels", WHEELS)
def test_closed_sphere_keeps_rolling_after_a_push(wheels):
    sim = robot.Simulation(arena="flat", wheels=wheels, start="dormant")
    sim.run(0.5)
    v = 1.2  # m/s
    sim.data.qvel[0] = v
    sim.data.qvel[4] = v / P.shell_radius  # rolling without slipping about +y
    sim.run(3.0)
    assert sim.pose[0] > 1.5
    sim.run(1.0)
    assert np.linalg.norm(sim.data.qvel[:2]) > 0.1


@pytest.mark.parametrize("wheels", WHEELS)
def test_stable_at_ten_times_the_wheel_speed(wheels):
    params = P.replace(wheel_speed_max=10 * P.wheel_speed_max)
    sim = robot.Simulation(arena="room", wheels=wheels, params=params)
    sim.inputs = FORWARD
    sim.run(0.8)
    speed = np.linalg.norm(sim.data.qvel[:2])
    assert speed > 1.0  # m/s, it really drives fast (and hits the wall 2 m ahead soon)
    sim.run(1.0)
    sim.inputs = [1.0, -1.0, 0.0, 0.0, 0.0]
    sim.run(1.0)
    sim.inputs = BACKWARD
    sim.run(1.0)
    sim.ir_drives_inputs = True  # roam and hit walls at speed
    sim.run(15.0)
    assert np.isfinite(sim.data.qpos).all() and np.isfinite(sim.data.qvel).all()
