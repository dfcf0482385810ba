"""The transformation respects orientation: it starts only upright and at rest, it never
reports an open mode while the body is tilted, a tipped robot says so and recovers by closing."""

import math

import mujoco
import pytest

import robot
from robot import mapping, measure

LIMIT_DEG = math.degrees(mapping.UPRIGHT_TOLERANCE)
OPEN = measure.OPEN_MODES


true_tilt_deg = measure.true_tilt_deg
speed = measure.body_speed


@pytest.mark.parametrize("release_at", [0.3, 1.0, 2.0])
def test_rolling_down_a_10_deg_ramp_it_opens_only_upright_at_rest(release_at):
    o = measure.ramp_opening(10.0, release_at)
    # Measured (scripts/measure_robot.py): worst 0.32 deg (the hinge at its slew limit, the
    # wheels free until the robot stands); the sphere rolls out onto the floor and opens at
    # 14.8 s.
    assert o.worst_tilt_deg < 1.0
    assert o.speed_at_start is not None and o.speed_at_start < 0.05
    assert o.wheeled_at is not None and o.final_mode == "wheeled"


def test_resting_tilted_on_an_8_deg_ramp_it_stays_closed():
    # The low centre of mass makes the sphere rest on the slope at a tilt of about 53 deg;
    # there is no upright rest on that ramp, so it must not open.
    cfg = robot.ArenaConfig(ramp_angle_deg=8.0)
    sim = robot.Simulation(arena="ramp", start="dormant", arena_config=cfg)
    o = measure.open_while_rolling(sim, 0.3, 20.0)
    assert o.wheeled_at is None and o.speed_at_start is None
    assert sim.mode == "dormant" and true_tilt_deg(sim) > LIMIT_DEG
    assert speed(sim) < 0.01


@pytest.mark.parametrize("release_after", [0.04, 0.5, 1.0])
def test_pushed_on_the_floor_it_opens_after_it_stops_rolling(release_after):
    o, t0 = measure.pushed_opening("friction", release_after)
    # Measured (scripts/measure_robot.py): worst 0.32 deg, expansion from rest, wheeled 11.2 s
    # after the push.
    assert o.worst_tilt_deg < 1.0
    assert o.speed_at_start is not None and o.speed_at_start < 0.05
    assert o.wheeled_at is not None and o.wheeled_at - t0 < 14.0


@pytest.mark.parametrize("roll_deg", [60, 90, 120])
def test_a_tipped_robot_reports_it_and_recovers_by_closing(sim, roll_deg):
    a = math.radians(roll_deg)
    sim.data.qpos[2] = 0.2
    sim.data.qpos[3:7] = [math.cos(a / 2), math.sin(a / 2), 0.0, 0.0]
    mujoco.mj_forward(sim.model, sim.data)
    sim.run(3.0)
    assert sim.mode == "tipped" and true_tilt_deg(sim) > 90
    assert sim.trace["mode"][-1] == "tipped"
    assert math.degrees(sim.trace["tilt_rad"][-1]) > math.degrees(mapping.TIPPED_TILT)
    sim.inputs[3] = 1.0  # close: the sphere rolls upright on its low centre of mass
    sim.run(2.0)
    assert sim.mode == "dormant"
    sim.inputs[3] = 0.0
    t0 = sim.time
    while sim.mode != "wheeled" and sim.time - t0 < 9.4:
        sim.step()
    # Measured: wheeled again 5.9-6.6 s after I4 = 0, standing within 0.3 deg of upright.
    assert sim.mode == "wheeled"
    assert true_tilt_deg(sim) < 4.0


def test_standing_upright_the_sensed_tilt_is_small(settled):
    assert math.degrees(settled.trace["tilt_rad"][-1]) < 2.0
    assert set(settled.trace["mode"][5:]) == {"wheeled"}


def test_standing_on_the_15_deg_ramp_it_falls_over_and_reports_tipped():
    sim = robot.Simulation(arena="ramp")  # transformed, on the slope
    sim.run(3.0)
    assert true_tilt_deg(sim) > math.degrees(mapping.TIPPED_TILT) + 20  # measured: 83 deg
    assert sim.mode == "tipped"
    modes = sim.trace["mode"]
    tilts = [math.degrees(t) for t in sim.trace["tilt_rad"]]
    limit = math.degrees(mapping.TIPPED_TILT)
    assert all(t < limit for t, m in zip(tilts, modes, strict=True) if m in OPEN)
