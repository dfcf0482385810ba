"""Locomotion behaviours of the closed loop (network + mapping + physics), for both omni
wheel models. The measurements are :mod:`robot.measure`'s procedures (tabulated in docs/
by ``scripts/measure_robot.py``); speeds, distances and turn rates must reach about 70 % of what
they measured, and errors (heading changes, yaw while sidestepping, times) stay within the
measured value / 0.7 (friction / rollers): forward 0.168 / 0.160 m/s turning 0.0 / 0.3 deg over
2 m; backward 0.138 / 0.161 m/s, 0.55 / 0.64 m in 4 s, 0.005 / 0.23 deg per 0.5 m; turning 59 /
57 deg/s; sidestepping 0.089 / 0.097-0.102 m/s (8 s) at 21-24 times the forward drift and 1.1-1.4
deg/s of yaw, 0.086-0.098 m/s when switched on the fly; opening 1.44 / 0.84 s, closing 0.44 s."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import robot
from robot import measure
from robot.geometry import interpenetrations, max_part_radius

WHEELS = robot.WHEEL_MODELS
P = robot.RobotParams()
FORWARD = list(measure.FORWARD)
BACKWARD = list(measure.BACKWARD)


@pytest.mark.parametrize("wheels", WHEELS)
def test_forward_is_fast_and_straight_over_two_metres(wheels):
    r = measure.forward(wheels, distance=2.0, timeout=20.0)
    assert r.reached, "did not cover 2 m in 20 s"
    assert r.speed >= 0.11
    assert abs(r.heading_change_deg) <= 0.5
    assert r.alignment > 0.9999  # along the heading (cos 0.8 deg)
    assert r.mode == "wheeled"


@pytest.mark.parametrize("wheels", WHEELS)
def test_backward_is_mostly_straight(wheels):
    r = measure.backward(wheels, seconds=4.0)
    assert r.velocity < -0.096  # m/s, backwards
    assert r.distance > 0.385
    assert r.heading_change_per_half_metre <= 0.35  # deg


@pytest.mark.parametrize("wheels", WHEELS)
@pytest.mark.parametrize(
    ("side", "sign"),
    [("left", +1), ("right", -1)],
    ids=["right-high-turns-left", "left-high-turns-right"],
)
def test_turning_away_from_the_high_input(wheels, side, sign):
    rate = measure.turn_rate(wheels, side, seconds=2.0)
    assert sign * rate >= 40.0


@pytest.mark.parametrize("wheels", WHEELS)
@pytest.mark.parametrize(("i5", "sign"), [(0.0, -1), (1.0, +1)], ids=["I5=0-right", "I5=1-left"])
def test_sidestep_direction_follows_i5(wheels, i5, sign):
    r = measure.sidestep(wheels, i5, settle=1.0, seconds=8.0)
    assert r.mode == "legged"
    assert sign * r.lateral >= 0.062  # m/s
    assert abs(r.lateral) > 14.5 * abs(r.forward)
    assert abs(r.yaw_rate) < 2.0  # deg/s: a sidestep, not a turn


@pytest.mark.parametrize("wheels", WHEELS)
def test_sidestep_switches_direction_on_the_fly(wheels):
    sim = measure.settled(wheels, [-1.0, -1.0, 1.0, 0.0, 0.0])
    _, right, _ = measure.body_frame_motion(sim, 6.0)
    sim.inputs[4] = 1.0
    sim.run(1.0)
    _, left, _ = measure.body_frame_motion(sim, 6.0)
    assert right < -0.06 and left > 0.06


@pytest.mark.parametrize("wheels", WHEELS)
def test_transformation_opens_lifts_and_closes_without_collisions(wheels):
    clashes: set[str] = set()

    def dormant(sim):
        assert sim.mode == "dormant"

    def each_step(sim):
        clashes.update(interpenetrations(sim.model, sim.data, P))

    def opened(sim):
        assert sim.data.qpos[2] > P.shell_radius + 0.004  # body on its wheels
        legs = sim.sensors["leg_angles"]
        assert np.allclose(legs, P.leg_stance_angle, atol=0.06)  # stopped at the stance
        assert sim.sensors["lid_angle"] == pytest.approx(P.lid_open_angle, abs=0.1)

    # The expansion runs with the other inputs at 0, as in Fig. 4a.
    r = measure.transformation(
        wheels, timeout=3.0, hold=0.5, each_step=each_step, opened=opened, dormant=dormant
    )
    t_open = r.open_seconds
    assert t_open <= 3.0, f"still {r.mode} after 3 s"
    assert r.close_seconds <= 3.0, f"still {r.mode} after 3 s"
    # Measured 1.44 s (friction; 0.5 s of it waiting for the settling sphere to rest) and
    # 0.84 s (rollers) to open, the hinge at its slew limit; 0.44 s to close.
    assert t_open < {"friction": 2.06, "rollers": 1.2}[wheels] and r.close_seconds < 0.63
    sim = r.sim
    assert clashes == set()
    assert max_part_radius(sim.model, sim.data, P) < P.shell_radius
    assert abs(sim.sensors["lid_angle"]) < 0.05
    assert sim.data.qpos[2] == pytest.approx(P.shell_radius, abs=0.004)  # resting on the shell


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
    # Upright again: once the sphere has stopped rocking, the expansion runs (measured: wheeled
    # 2.1 s later).
    sim.data.qpos[3:7] = [1.0, 0.0, 0.0, 0.0]
    mujoco.mj_forward(sim.model, sim.data)
    assert measure.time_until_mode(sim, "wheeled", 3.0) <= 3.0


@pytest.mark.parametrize("wheels", WHEELS)
def test_closed_sphere_rolls_down_the_ramp_and_on(wheels):
    sim = robot.Simulation(arena="ramp", wheels=wheels, start="dormant")
    x0 = sim.pose[0]
    assert x0 < -0.5  # on the slope
    sim.run(4.0)
    x = sim.pose[0]
    # Past the foot of the ramp (x = 0) and on across the flat: measured 3.45 / 3.34 m, still
    # rolling at 0.93 / 0.69 m/s.
    assert x > 2.3
    assert np.linalg.norm(sim.data.qvel[:2]) > 0.48
    assert sim.mode == "dormant"


@pytest.mark.parametrize("wheels", WHEELS)
def test_closed_sphere_rolls_on_after_a_push_and_comes_to_rest_upright(wheels):
    sim = robot.Simulation(arena="flat", wheels=wheels, start="dormant")
    sim.run(0.5)
    v = 1.2  # m/s
    sim.data.qvel[0] = v
    sim.data.qvel[4] = v / P.shell_radius  # rolling without slipping about +y
    x0, travel = sim.pose[0], 0.0
    for _ in range(round(12.0 * sim.control_hz)):
        sim.step()
        travel = max(travel, sim.pose[0] - x0)
    # Measured: it rolls 1.2 m (friction) or 0.39 m (rollers) before the low centre of mass
    # and the rolling resistance stop it; it rocks to rest, tilted 0.34 / 0.46 deg, within 12 s.
    assert travel > 0.27
    assert np.linalg.norm(sim.data.qvel[:2]) < 0.01
    zz = sim.data.xmat[sim.model.body("body").id][8]
    assert zz > math.cos(math.radians(0.7))


@pytest.mark.parametrize("wheels", WHEELS)
def test_stable_at_ten_times_the_wheel_speed(wheels):
    params = P.replace(wheel_speed_max=10 * P.wheel_speed_max)
    sim = robot.Simulation(arena="room", wheels=wheels, params=params, ir_drives_inputs=False)
    sim.inputs = FORWARD
    sim.run(0.8)
    speed = np.linalg.norm(sim.data.qvel[:2])
    assert speed > 1.1  # m/s (measured 1.69 / 1.59), it really drives fast into the wall ahead
    sim.run(1.0)
    sim.inputs = [1.0, -1.0, 0.0, 0.0, 0.0]
    sim.run(1.0)
    sim.inputs = BACKWARD
    sim.run(1.0)
    sim.ir_drives_inputs = True  # roam and hit walls at speed
    sim.run(15.0)
    assert np.isfinite(sim.data.qpos).all() and np.isfinite(sim.data.qvel).all()
