"""Measured properties of the neural controller against the paper's claims."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import neuro
from neuro import analysis, weights
from neuro.network import Network, Synapse

HZ = neuro.CONTROL_HZ
FREE, LEFT, RIGHT, BOTH = (-1, -1), (1, -1), (-1, 1), (1, 1)


def run(ctrl, inputs, steps):
    """Step ``ctrl`` with fixed inputs; returns (motors (steps, 7), outputs (steps, n))."""
    motors, outputs = [], []
    for _ in range(steps):
        motors.append(ctrl.step(inputs))
        outputs.append(ctrl.output.copy())
    return np.array(motors), np.array(outputs)


def settle(ctrl, inputs, steps=60):
    return run(ctrl, inputs, steps)[0][-1]


def legged(i5):
    return [-1, -1, 1, 0, i5]


def test_importing_neuro_pulls_in_neither_mujoco_nor_viser():
    code = "import sys, neuro; print(sorted(m for m in ('mujoco', 'viser') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_cpg_frequency_is_0_8_hz_at_control_rate():
    ctrl = neuro.Controller()
    _, out = run(ctrl, legged(0), 600)
    c1 = out[100:, ctrl.network.index["H11"]]
    assert analysis.frequency(c1, HZ) == pytest.approx(0.8, rel=0.05)
    assert analysis.amplitude(c1) > 0.8


@pytest.mark.parametrize(("i5", "expected_m5_lead"), [(0, 90.0), (1, -90.0)])
def test_front_legs_are_90_degrees_apart_and_i5_picks_the_leader(i5, expected_m5_lead):
    ctrl = neuro.Controller()
    motors, out = run(ctrl, legged(i5), 600)
    f = analysis.frequency(out[100:, ctrl.network.index["H11"]], HZ)
    lead = analysis.phase_lead_deg(motors[100:, 4], motors[100:, 2], HZ, f)  # M5 vs M3
    assert lead == pytest.approx(expected_m5_lead, abs=10)


@pytest.mark.parametrize(("before", "after"), [(0, 1), (1, 0)])
def test_phase_lead_flips_within_two_cycles_of_an_i5_switch(before, after):
    ctrl = neuro.Controller()
    motors_before, out = run(ctrl, legged(before), 400)
    f = analysis.frequency(out[100:, ctrl.network.index["H11"]], HZ)
    motors_after, _ = run(ctrl, legged(after), 200)
    cycle = int(round(HZ / f))
    # The second full cycle after the switch must already show the flipped lead.
    window = motors_after[cycle : 2 * cycle]
    lead = analysis.phase_lead_deg(window[:, 4], window[:, 2], HZ, f)
    assert lead == pytest.approx(90.0 if after == 0 else -90.0, abs=10)
    old = analysis.phase_lead_deg(motors_before[-cycle:, 4], motors_before[-cycle:, 2], HZ, f)
    assert np.sign(old) == -np.sign(lead)


def vrn_network() -> Network:
    """The VRN module alone, its two inputs driven directly."""
    feed = (Synapse("x", "H4", 1.0, "R"), Synapse("y", "H5", 1.0, "R"))
    return Network(weights.VRN_NEURONS, weights.VRN_SYNAPSES + feed, ("x", "y"))


def vrn(x, y):
    net = vrn_network()
    for _ in range(4):  # input -> H4/H5 -> hidden -> output: three steps deep
        net.step([x, y])
    return net.value("H10")


@pytest.mark.parametrize(("x", "y"), [(1, 1), (1, -1), (-1, 1), (-1, -1)])
def test_vrn_multiplies_at_the_corners(x, y):
    out = vrn(x, y)
    assert np.sign(out) == np.sign(x * y)
    assert abs(out) > 0.5


@pytest.mark.parametrize(("x", "y"), [(0, 1), (0, -1), (1, 0), (-1, 0), (0, 0), (0.5, 0), (0, 0.3)])
def test_vrn_is_silent_when_either_input_is_zero(x, y):
    assert abs(vrn(x, y)) < 0.05


def test_vrn_approximates_a_product_over_the_square():
    grid = np.linspace(-1, 1, 9)
    outs = np.array([[vrn(x, y) for y in grid] for x in grid])
    prod = np.outer(grid, grid)
    gain = float(np.sum(outs * prod) / np.sum(prod * prod))
    assert gain == pytest.approx(0.83, abs=0.05)
    assert np.sqrt(np.mean((outs - gain * prod) ** 2)) < 0.05


def sweep(ctrl, steps_per_leg=400):
    """Sweep I1 slowly -1 -> 1 -> -1 with I2 = -1 and hold it at -1; returns levels and H1."""
    up = np.linspace(-1, 1, steps_per_leg)
    levels = np.concatenate([up, up[::-1], np.full(50, -1.0)])
    h1 = []
    for level in levels:
        ctrl.step([level, -1, 0, 0, 0])
        h1.append(ctrl.activity.get("H1", ctrl.activity["M6"]))
    return levels, np.array(h1)


def test_mrc_hysteresis_switches_on_and_off_at_levels_at_least_0_5_apart():
    levels, h1 = sweep(neuro.Controller())
    on, off = analysis.switch_levels(levels, h1)
    assert np.isfinite(on) and np.isfinite(off)
    assert on - off >= 0.5


def test_braitenberg_has_no_hysteresis():
    levels, m6 = sweep(neuro.Braitenberg())
    on, off = analysis.switch_levels(levels, m6)
    assert abs(on - off) < 0.05


def test_wheel_pattern_free_path_drives_forward_with_rear_wheel_idle():
    m = settle(neuro.Controller(), [*FREE, 0, 0, 0])
    assert m[3] <= -0.9 and m[5] <= -0.9
    assert abs(m[1]) <= 0.1


def test_obstacle_left_reverses_right_wheel_and_rear_wheel_turns_right():
    m = settle(neuro.Controller(), [*LEFT, 0, 0, 0])
    assert m[5] >= 0.9 and m[3] <= -0.9
    assert m[1] < -0.8


def test_obstacle_right_is_the_mirror():
    m = settle(neuro.Controller(), [*RIGHT, 0, 0, 0])
    assert m[3] >= 0.9 and m[5] <= -0.9
    assert m[1] > 0.8


def test_both_sides_blocked_backs_up_straight():
    m = settle(neuro.Controller(), [*BOTH, 0, 0, 0])
    assert m[3] >= 0.9 and m[5] >= 0.9
    assert abs(m[1]) <= 0.1


def test_mrc_memory_keeps_turning_after_the_stimulus_fades():
    ctrl = neuro.Controller()
    settle(ctrl, [*FREE, 0, 0, 0])
    settle(ctrl, [0.5, -1, 0, 0, 0], 10)  # an obstacle on the left, seen for 0.4 s
    faded = settle(ctrl, [-0.8, -1, 0, 0, 0], 50)  # stimulus faded, not gone
    assert faded[5] > 0.9  # still turning right
    brait = neuro.Braitenberg()
    settle(brait, [0.5, -1, 0, 0, 0], 10)
    assert settle(brait, [-0.8, -1, 0, 0, 0], 1)[5] < -0.9  # forgets at once


def test_legged_mode_silences_wheels_and_swings_front_legs():
    motors, _ = run(neuro.Controller(), legged(0), 300)
    tail = motors[100:]
    assert np.abs(tail[:, [1, 3, 5]]).max() < 0.05
    assert analysis.amplitude(tail[:, 2]) >= 0.5
    assert analysis.amplitude(tail[:, 4]) >= 0.5
    assert analysis.amplitude(tail[:, 0]) < 0.05  # rear leg holds the stance


def test_dormant_input_retracts_legs_closes_body_and_stops_wheels():
    for i3 in (0, 1):
        m = settle(neuro.Controller(), [-1, -1, i3, 1, 0])
        assert min(m[0], m[2], m[4]) > 0.9  # legs retracted
        assert m[6] > 0.9  # body closed
        assert np.abs(m[[1, 3, 5]]).max() < 0.05


def test_transformed_wheeled_mode_holds_legs_at_stance_with_body_open():
    m = settle(neuro.Controller(), [*FREE, 0, 0, 0])
    assert np.abs(m[[0, 2, 4]]).max() < 0.05
    assert m[6] < -0.9


def test_without_mrc_wheels_stop_but_legs_and_transformation_still_work():
    ctrl = neuro.Controller(without={"MRC"})
    assert np.abs(settle(ctrl, [*LEFT, 0, 0, 0])[[1, 3, 5]]).max() < 0.05
    motors, _ = run(ctrl, legged(0), 300)
    assert analysis.amplitude(motors[100:, 2]) >= 0.5
    assert settle(ctrl, [-1, -1, 0, 1, 0])[6] > 0.9


def test_without_vrn_rear_wheel_idles_but_front_wheels_still_steer():
    ctrl = neuro.Controller(without={"VRN"})
    m = settle(ctrl, [*LEFT, 0, 0, 0])
    assert abs(m[1]) < 0.05
    assert m[5] >= 0.9 and m[3] <= -0.9


@pytest.mark.parametrize("module", ["CPG", "PSN"])
def test_without_cpg_or_psn_legs_stand_still_and_wheels_still_work(module):
    ctrl = neuro.Controller(without={module})
    motors, _ = run(ctrl, legged(0), 300)
    assert analysis.amplitude(motors[100:, 2]) < 0.05
    assert analysis.amplitude(motors[100:, 4]) < 0.05
    ctrl.reset()
    m = settle(ctrl, [*RIGHT, 0, 0, 0])
    assert m[3] >= 0.9 and m[1] > 0.8


def test_removing_every_module_still_runs_and_keeps_the_posture_control():
    ctrl = neuro.Controller(without=set(neuro.MODULES))
    m = settle(ctrl, [-1, -1, 0, 1, 0])
    assert np.all(np.isfinite(m)) and m[6] > 0.9 and m[0] > 0.9


def test_optional_synapses_bring_the_rear_leg_into_the_gait():
    motors, _ = run(neuro.Controller(optional_synapses=True), legged(0), 300)
    assert analysis.amplitude(motors[100:, 0]) >= 0.3
    wheeled = settle(neuro.Controller(optional_synapses=True), [*FREE, 0, 0, 0])
    assert abs(wheeled[0]) < 0.05


def test_unknown_module_and_bad_inputs_are_refused():
    with pytest.raises(ValueError, match="unknown module"):
        neuro.Controller(without={"XYZ"})
    ctrl = neuro.Controller()
    with pytest.raises(ValueError, match="5 inputs"):
        ctrl.step([0, 0, 0])
    with pytest.raises(ValueError, match="finite"):
        ctrl.step([np.nan, 0, 0, 0, 0])


@pytest.mark.parametrize("ctrl", [neuro.Controller(), neuro.Braitenberg()], ids=["mrc", "brait"])
def test_a_step_gives_7_outputs_within_1_and_names_inputs_motors_and_synapse_ends(ctrl):
    """One step gives M1..M7 within [-1, 1]; the activity lists I1..I5 first and every motor; every
    synapse joins two known neurons."""
    m = ctrl.step([-1, -1, 0, 0, 0])
    assert m.shape == (7,) and np.all(np.abs(m) <= 1)
    act = ctrl.activity
    assert [f"I{i}" for i in range(1, 6)] == list(act)[:5]
    assert all(f"M{i}" in act for i in range(1, 8))
    names = set(ctrl.neurons)
    assert all(s in names and t in names for s, t, _ in ctrl.connections)


def test_reset_makes_runs_repeatable():
    ctrl = neuro.Controller()
    a, _ = run(ctrl, legged(0), 100)
    ctrl.reset()
    b, _ = run(ctrl, legged(0), 100)
    np.testing.assert_array_equal(a, b)


def test_every_number_has_a_source_tag():
    for neurons, synapses in weights.MODULE_TABLE.values():
        assert all(n.origin in ("S", "R") for n in neurons)
        assert all(s.origin in ("S", "R") for s in synapses)
    names = [n.name for ns, _ in weights.MODULE_TABLE.values() for n in ns]
    assert len(names) == len(set(names))
    hidden = sorted(int(n[1:]) for n in names if n.startswith("H"))
    assert hidden == list(range(1, len(hidden) + 1))


def test_without_mrc_memory_the_hysteresis_is_gone_and_the_rest_unchanged():
    ctrl = neuro.Controller(mrc_memory=False)
    levels, h1 = sweep(ctrl)
    on, off = analysis.switch_levels(levels, h1)
    assert abs(on - off) < 0.05
    assert not any(s == t and s in ("H1", "H2") for s, t, _ in ctrl.connections)
    full = {(s, t) for s, t, _ in neuro.Controller().connections}
    assert full - {(s, t) for s, t, _ in ctrl.connections} == {
        ("H1", "H1"),
        ("H2", "H2"),
        ("H1", "H2"),
        ("H2", "H1"),
    }


CONTROLLERS = {
    "mrc": neuro.Controller,
    "no-recurrence": lambda: neuro.Controller(mrc_memory=False),
    "brait": neuro.Braitenberg,
}


@pytest.mark.parametrize("make", CONTROLLERS.values(), ids=CONTROLLERS.keys())
@pytest.mark.parametrize(
    ("huge", "clamped"),
    [
        ([1e308] * 5, [1, 1, 1, 1, 1]),
        ([-1e308] * 5, [-1, -1, 0, 0, 0]),
        ([7.0, -3.0, 2.0, -0.5, 9.0], [1, -1, 1, 0, 1]),
    ],
    ids=["max", "min", "mixed"],
)
def test_out_of_range_inputs_act_as_their_clamped_values(make, huge, clamped):
    a, b = make(), make()
    with np.errstate(all="raise"):  # no overflow anywhere on the way
        for _ in range(5):
            np.testing.assert_array_equal(a.step(huge), b.step(clamped))
    assert [a.activity[name] for name in weights.INPUTS] == [float(v) for v in clamped]


@pytest.mark.parametrize("make", CONTROLLERS.values(), ids=CONTROLLERS.keys())
def test_in_range_inputs_reach_the_network_unchanged(make):
    ctrl = make()
    inputs = [0.5, -0.25, 0.2, 0.0, 1.0]
    ctrl.step(inputs)
    assert [ctrl.activity[name] for name in weights.INPUTS] == inputs


def test_after_huge_inputs_the_network_returns_to_its_normal_pattern():
    hit, fresh = neuro.Controller(), neuro.Controller()
    for _ in range(3):
        motors = hit.step([1e308, -1e308, 1e308, -1e308, 1e308])
        assert np.all(np.isfinite(motors))
    # Wheels on a free path: the same settled drive as a controller that never saw them.
    np.testing.assert_allclose(
        settle(hit, [*FREE, 0, 0, 0]), settle(fresh, [*FREE, 0, 0, 0]), atol=1e-5
    )
    # Legs: the same gait (the CPG's phase may differ).
    a, out_a = run(hit, legged(0), 400)
    b, _ = run(fresh, legged(0), 400)
    assert np.all(np.isfinite(out_a))
    for motor in (2, 4):  # M3, M5
        assert analysis.frequency(a[100:, motor], HZ) == pytest.approx(
            analysis.frequency(b[100:, motor], HZ), rel=0.01
        )
        assert analysis.amplitude(a[100:, motor]) == pytest.approx(
            analysis.amplitude(b[100:, motor]), rel=0.01
        )


@pytest.mark.parametrize("make", CONTROLLERS.values(), ids=CONTROLLERS.keys())
@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("position", range(5))
def test_non_finite_input_is_refused_by_name_and_leaves_the_state(make, value, position):
    ctrl = make()
    ctrl.step([-1, -1, 1, 0, 0])
    before = ctrl.output.copy()
    inputs = [-1.0, -1.0, 1.0, 0.0, 0.0]
    inputs[position] = value
    with pytest.raises(ValueError, match=rf"input I{position + 1} must be a finite number"):
        ctrl.step(inputs)
    np.testing.assert_array_equal(ctrl.output, before)
    assert np.all(np.isfinite(ctrl.step([-1, -1, 1, 0, 0])))


@pytest.mark.parametrize("make", CONTROLLERS.values(), ids=CONTROLLERS.keys())
@pytest.mark.parametrize(
    "inputs",
    [[], [0, 0, 0, 0], [0, 0, 0, 0, 0, 0], [[0, 0, 0, 0, 0]], 0.0],
    ids=["none", "four", "six", "nested", "scalar"],
)
def test_wrong_number_of_inputs_is_refused(make, inputs):
    with pytest.raises(ValueError, match="expected 5 inputs I1..I5"):
        make().step(inputs)


@pytest.mark.parametrize("make", CONTROLLERS.values(), ids=CONTROLLERS.keys())
@pytest.mark.parametrize("first", ["a", 1 + 2j, 10**400], ids=["text", "complex", "huge-int"])
def test_inputs_that_are_not_float_numbers_are_refused(make, first):
    with pytest.raises(ValueError, match="expected 5 finite numbers I1..I5"):
        make().step([first, 0, 0, 0, 0])


def test_clamping_leaves_the_callers_inputs_alone():
    inputs = np.array([5.0, -5.0, 2.0, -1.0, 3.0])
    neuro.Controller().step(inputs)
    np.testing.assert_array_equal(inputs, [5.0, -5.0, 2.0, -1.0, 3.0])


@pytest.mark.parametrize("kind", list(neuro.KINDS))
def test_every_controller_kind_satisfies_the_controller_protocol(kind):
    ctrl = neuro.make_controller(kind)
    assert isinstance(ctrl, neuro.ControllerLike)
    assert ctrl.kind == kind and ctrl.neurons[:5] == neuro.INPUTS
    assert len(ctrl.output) == len(ctrl.neurons) and set(ctrl.activity) == set(ctrl.neurons)
    assert np.asarray(ctrl.step([-1, -1, 0, 0, 0])).shape == (7,)
    assert not isinstance(object(), neuro.ControllerLike)
