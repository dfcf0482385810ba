"""The transformation respects orientation: it starts only upright and at rest, it never
reports an open mode while the body is tilted, a tipped robot says so, stops its wheels and
rights itself by closing."""

import math

import pytest

import robot
from robot import mapping, measure

LIMIT_DEG = math.degrees(mapping.EXPANSION_TILT_LIMIT)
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
def test_a_tipped_robot_brakes_closes_on_its_own_and_stands_again(roll_deg):
    r = measure.righting_trial(roll_deg, 0.0)
    # Measured (scripts/measure_fidelity.py): "tipped" 0.12-0.24 s after the tip, wheels at 0.0
    # rad/s from 0.5 s later (7.7 rad/s before the brake), closed after 0.9-1.1 s, standing
    # again after 8.8-9.6 s, within 0.3 deg of upright.
    assert r.tipped_after is not None and r.tipped_after < 0.5
    assert r.wheel_speed < 0.5
    assert r.closed_after is not None and r.closed_after < 2.0
    assert r.stood_after is not None and r.stood_after < 14.0
    assert r.final_tilt_deg < 4.0


def test_standing_upright_the_sensed_tilt_is_small(settled):
    assert math.degrees(settled.trace["tilt_rad"][-1]) < 2.0
    assert set(settled.trace["mode"][5:]) == {"wheeled"}


def test_standing_on_the_15_deg_ramp_it_falls_over_reports_tipped_and_closes():
    sim = robot.Simulation(arena="ramp")  # transformed, on its wheels across the slope
    sim.run(3.0)
    modes = sim.trace["mode"]
    tilts = [math.degrees(t) for t in sim.trace["tilt_rad"]]
    limit = math.degrees(mapping.TIPPED_TILT)
    assert max(tilts) > limit + 20  # measured: 179 deg (tipped at 0.56 s, closed at 1.44 s)
    assert "tipped" in modes and sim.mode == "dormant"  # it closed on its own
    assert all(t < limit for t, m in zip(tilts, modes, strict=True) if m in OPEN)
