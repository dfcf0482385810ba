"""Slopes: the closed sphere opens only where it can stand (ramps of 0-15 deg, both wheel
models, both mechanics), says why when it stays closed, and the "friction" omni wheels keep
their direction-dependent friction on the ramp as on the floor."""

import math

import pytest

import robot
from robot import mapping, measure

MAX_SLOPE_DEG = math.degrees(mapping.MAX_OPENING_SLOPE)
MODELS = [(w, m) for w in robot.WHEEL_MODELS for m in robot.MECHANICS]


@pytest.mark.parametrize("slope", range(16))
@pytest.mark.parametrize(("wheels", "mechanics"), MODELS)
def test_on_a_ramp_the_closed_sphere_opens_only_where_it_can_stand(wheels, mechanics, slope):
    o = measure.slope_opening(float(slope), wheels, mechanics)
    # Measured (scripts/measure_fidelity.py): 0-2 deg open and stand 3.3-4.5 s after the drop
    # on every model; 3-8 deg (9 deg with rollers) rest closed, 15-52 deg tilted; from 9-10 deg
    # the sphere rolls down onto the floor and is still rocking at the end.
    assert not o.tipped
    assert o.onset_slope_deg is None or o.onset_slope_deg <= MAX_SLOPE_DEG
    if slope <= MAX_SLOPE_DEG:
        assert o.stood_at is not None and o.final_mode in measure.OPEN_MODES
    elif o.on_ramp:
        assert o.final_mode == "dormant" and o.note.startswith("stays closed")
    else:
        assert o.final_mode == "dormant"


def test_the_resting_tilt_tells_the_slope():
    # asin(R sin(slope) / d): the closed sphere's centre of mass lies d below its centre.
    sim = robot.Simulation(start="dormant", record=False)
    assert sim.com_depth == pytest.approx(0.0261, abs=5e-4)
    r = sim.params.shell_radius
    for deg in (1.0, 3.0, 5.0, 8.0):
        tilt = mapping.resting_tilt(math.radians(deg), sim.com_depth, r)
        assert math.degrees(mapping.slope_at_rest(tilt, sim.com_depth, r)) == pytest.approx(deg)
    assert math.degrees(mapping.resting_tilt(math.radians(5.0), sim.com_depth, r)) == (
        pytest.approx(30.1, abs=0.1)
    )
    assert math.degrees(sim.opening_tilt) == pytest.approx(14.5, abs=0.1)


def test_resting_closed_on_a_5_deg_ramp_the_note_names_the_slope():
    o = measure.slope_opening(5.0, "friction", "lab")
    assert o.final_mode == "dormant" and o.on_ramp
    assert "about 5.0 deg" in o.note and f"up to {MAX_SLOPE_DEG:.1f} deg" in o.note


@pytest.mark.parametrize("mechanics", list(robot.MECHANICS))
def test_standing_on_free_wheels_across_a_10_deg_ramp_the_friction_wheels_roll_like_rollers(
    mechanics,
):
    """Free omni wheels roll down a slope whatever the robot's heading; the "friction" wheels
    did not (they had equal friction in every direction on the ramp: 0.027-0.033 m in 0.6 s
    against 0.27-0.31 m for rollers)."""
    slid = {w: measure.free_wheel_slide(w, mechanics) for w in robot.WHEEL_MODELS}
    # Measured (scripts/measure_fidelity.py): friction 0.28 m, rollers 0.22-0.24 m (0.31 m
    # without any loss).
    assert slid["friction"] > 0.2
    assert slid["friction"] > 0.7 * slid["rollers"]


def test_the_labs_status_line_says_why_the_robot_stays_closed():
    from app.sim.loop import SimulationLoop
    from app.sim.state import SimSettings
    from app.ui.status import status_html

    sim = robot.Simulation(
        arena="ramp", start="dormant", arena_config=robot.ArenaConfig(ramp_angle_deg=5.0)
    )
    sim.run(measure.SLOPE_SETTLE_S)
    sim.inputs[3] = 0.0  # asked to open
    sim.run(2.0)
    loop = SimulationLoop(lambda s, c: sim, lambda n: sim.controller, SimSettings())
    try:
        snap = loop.latest
    finally:
        loop.spool.close()
    assert snap.mode == "dormant" and snap.note == sim.note
    assert '<span id="lab-note">stays closed: it rests' in status_html(snap)
