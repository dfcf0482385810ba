"""The vectorised motor mapping that Simulation.step drives the actuators through, against a
slow, obvious reference written from robot/mapping.py's docstring, one leg and one wheel at a
time."""

import copy
import math

import numpy as np
import pytest

import robot
from robot import mapping

P = robot.RobotParams()
HZ = 25.0


def reference(motors, prev, lid_prev, pots, lid_angle, tilt, at_rest, legged, righting=False):
    """The mapping, spelled out with scalars and ifs."""
    step_max = mapping.LEG_SLEW / HZ
    lid_step = mapping.LID_SLEW / HZ
    if righting:  # close at the slew limits, whatever the neurons say; brake every wheel
        legs = [v - min(v, step_max) if v > 0 else v for v in prev]
        lid = lid_prev - min(lid_prev, lid_step) if lid_prev > 0 else lid_prev
        return legs, lid, [0.0] * 3, [P.wheel_gain] * 3
    legs = []
    for k, neuron in enumerate(mapping.LEG_NEURON):
        m = motors[neuron]
        if m <= mapping.LEG_GAIT_LIMIT:
            cmd = P.leg_stance_angle - mapping.LEG_SWING * m
        else:
            at_limit = P.leg_stance_angle - mapping.LEG_SWING * mapping.LEG_GAIT_LIMIT
            frac = (m - mapping.LEG_GAIT_LIMIT) / (mapping.LEG_RETRACTED_M - mapping.LEG_GAIT_LIMIT)
            cmd = at_limit * (1.0 - min(1.0, frac))
        delta = cmd - prev[k]
        if delta > step_max:
            delta = step_max
        if delta < -step_max:
            delta = -step_max
        new = prev[k] + delta
        if new > prev[k] and new > pots[k] + mapping.LEG_EXTEND_LEAD:
            new = pots[k] + mapping.LEG_EXTEND_LEAD
        legs.append(new)
    m7 = motors[mapping.LID_NEURON]
    if m7 >= mapping.LID_CLOSED_M:
        lid = 0.0
    elif m7 <= -mapping.LID_CLOSED_M:
        lid = P.lid_open_angle
    else:
        lid = (mapping.LID_CLOSED_M - m7) / (2 * mapping.LID_CLOSED_M) * P.lid_open_angle
    lid = min(max(lid, lid_prev - lid_step), lid_prev + lid_step)
    closed = all(p < mapping.RETRACT_TOLERANCE for p in pots)
    if tilt > mapping.EXPANSION_TILT_LIMIT or (closed and not at_rest):
        # Nothing extends or opens: legs hold or retract, the lid holds or closes.
        legs = [min(n, o) for n, o in zip(legs, prev, strict=True)]
        lid = 0.0 if closed else min(lid, max(lid_angle, 0.0))
    standing = (
        lid_angle > P.lid_open_angle - mapping.LID_TOLERANCE
        and abs(pots[0] - P.leg_stance_angle) < mapping.STANCE_TOLERANCE
        and all(
            abs(pots[k] - P.leg_stance_angle)
            < mapping.LEG_SWING * mapping.LEG_GAIT_LIMIT + mapping.STANCE_TOLERANCE
            for k in (1, 2)
        )
    )
    drive, damp = [], []
    for k, neuron in enumerate(mapping.WHEEL_NEURON):
        m = motors[neuron]
        if abs(m) < mapping.WHEEL_DEADBAND:
            m = 0.0
        gain = P.wheel_gain * abs(m)
        front = k > 0
        if legged and front and m == 0.0:
            gain = P.wheel_brake_gain
        if not standing:  # free wheels until the robot stands transformed
            gain = 0.0
        target = -m * mapping.WHEEL_SIGN[k] * P.wheel_speed_max
        drive.append(gain * target)
        damp.append(gain)
    return legs, lid, drive, damp


def random_cases(rng, n):
    for _ in range(n):
        motors = rng.uniform(-1, 1, 7)
        # Hit the special values too: dead band, dormant legs, closed lid.
        motors[rng.random(7) < 0.15] = 0.0
        motors[rng.random(7) < 0.1] = rng.choice([0.995, 0.95, 0.01, -0.01, 0.93])
        pots = rng.uniform(-0.02, 1.2, 3) * (rng.random() < 0.6)
        if rng.random() < 0.4:  # standing transformed: the wheels are driven
            pots = P.leg_stance_angle + rng.uniform(-0.04, 0.04, 3)
        prev = pots + rng.uniform(-0.3, 0.3, 3)
        lid_angle = rng.uniform(-0.02, 1.6)
        if rng.random() < 0.5:
            lid_angle = P.lid_open_angle - rng.uniform(0, 0.09)
        lid_prev = float(np.clip(lid_angle + rng.uniform(-0.2, 0.2), 0.0, P.lid_open_angle))
        tilt = rng.uniform(0, math.pi)
        at_rest = bool(rng.random() < 0.5)
        legged, righting = rng.random() < 0.5, rng.random() < 0.2
        yield motors, prev, lid_prev, pots, lid_angle, tilt, at_rest, legged, righting


def test_vectorised_mapping_equals_the_reference_one_period_at_a_time():
    rng = np.random.default_rng(0)
    gated = driven = slewed = righted = 0
    for case in random_cases(rng, 3000):
        got = mapping.commands(*case[:8], P, HZ, case[8])
        legs, lid, drive, damp = reference(*case)
        np.testing.assert_allclose(got.leg, legs, rtol=0, atol=1e-12)
        assert float(got.lid) == pytest.approx(lid, abs=1e-12)
        np.testing.assert_allclose(got.drive, drive, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.damp, damp, rtol=0, atol=1e-12)
        motors, prev, lid_prev, pots, lid_angle, tilt, at_rest, legged, righting = case
        gated += not righting and (
            tilt > mapping.EXPANSION_TILT_LIMIT or (max(pots) < 0.12 and not at_rest)
        )
        driven += bool(np.any(got.damp > 0)) and not righting
        slewed += abs(float(got.lid) - lid_prev) == pytest.approx(mapping.LID_SLEW / HZ)
        righted += righting and float(got.lid) < lid_prev
    # Every branch was exercised: the orientation gate, driven wheels, the hinge's slew limit,
    # self-righting closing the lid.
    assert gated > 1000 and driven > 300 and slewed > 300 and righted > 300


def test_vectorised_mapping_over_a_batch_equals_each_row():
    rng = np.random.default_rng(1)
    cases = list(random_cases(rng, 200))
    batch = [np.array([c[i] for c in cases]) for i in range(9)]
    got = mapping.commands(*batch[:8], P, HZ, batch[8])
    for k, case in enumerate(cases):
        one = mapping.commands(*case[:8], P, HZ, case[8])
        np.testing.assert_array_equal(got.leg[k], one.leg)
        np.testing.assert_array_equal(got.drive[k], one.drive)
        np.testing.assert_array_equal(got.damp[k], one.damp)
        assert got.lid[k] == one.lid


@pytest.mark.parametrize("inputs", [[-1, -1, 1, 0, 0], [1, -1, 0, 0, 0], [0, 0, 0, 1, 0]])
def test_the_simulation_drives_its_actuators_through_the_mapping(sim, inputs):
    sim.inputs = inputs
    sim.run(1.0)
    sd = sim.data.sensordata
    a, loop = sim.addresses, sim.closed_loop
    prev, pots, lid = loop.leg_targets, sd[a.s_pot].copy(), float(sd[a.i_lid])
    lid_prev = float(sim.data.ctrl[a.a_lid])
    at_rest = loop.rest_s >= mapping.REST_HOLD_S
    motors = copy.deepcopy(sim.controller).step(sim.inputs.copy())
    tilt = loop.tilt
    sim.step()
    want = reference(motors, prev, lid_prev, pots, lid, tilt, at_rest, inputs[2] > 0.5)
    ctrl = sim.data.ctrl
    np.testing.assert_allclose(ctrl[a.a_leg], want[0], atol=1e-12)
    assert ctrl[a.a_lid] == pytest.approx(want[1], abs=1e-12)
    np.testing.assert_allclose(ctrl[a.a_drive], want[2], atol=1e-12)
    np.testing.assert_allclose(ctrl[a.a_damp], want[3], atol=1e-12)
