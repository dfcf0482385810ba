"""Damage, proprioception, the damage detector and the learner (robot.damage, neuro.damage_detector,
neuro.learning). Thresholds sit near the values measured with these seeds (about 70 % margin)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from neuro import learning
from robot import Simulation, Trace
from robot import damage as dmg
from robot import trace as tr

STRAIGHT = [-1.0, -1.0, 0.0, 0.0, 0.0]
LEGS = [-1.0, -1.0, 1.0, 0.0, 0.0]


def first_detection(sim: Simulation, part: str, seconds: float) -> float | None:
    t0 = sim.time
    for _ in range(round(seconds * sim.control_hz)):
        sim.step()
        if sim.detector[part] > 0.5:
            return sim.time - t0
    return None


@pytest.mark.parametrize(
    ("part", "kind", "amount", "message"),
    [
        ("M8", "dead", None, "M1, M2"),
        ("M4", "broken", None, "dead, jammed, weak, stuck"),
        ("M4", "stuck", None, "dead, jammed, weak"),
        ("IR1", "jammed", None, "dead, stuck"),
        ("M3", "weak", None, "amount"),
        ("M3", "weak", 1.5, "[0, 1)"),
        ("M3", "weak", "x", "[0, 1)"),
        ("M3", "dead", 0.5, "only a weak motor"),
    ],
)
def test_a_bad_damage_is_one_line_naming_the_valid_ones(part, kind, amount, message):
    sim = Simulation(record=False)
    with pytest.raises(ValueError) as info:
        sim.damage(part, kind, amount)
    text = str(info.value)
    assert "\n" not in text and message in text
    assert sim.damages == {}
    with pytest.raises(ValueError, match="IR2"):
        sim.repair("M9")


def test_a_damaged_then_repaired_robot_is_the_healthy_one():
    healthy, repaired = Simulation(seed=3), Simulation(seed=3)
    for kind, amount in (("dead", None), ("jammed", None), ("weak", 0.2)):
        for part in ("M1", "M4", "M7"):
            repaired.damage(part, kind, amount)
    repaired.damage("IR1", "stuck")
    repaired.repair()
    assert repaired.damages == {}
    for name in ("jnt_actfrcrange", "actuator_forcerange", "dof_frictionloss"):
        assert np.array_equal(getattr(repaired.model, name), getattr(healthy.model, name))
    healthy.run(2.0)
    repaired.run(2.0)
    a, b = (
        healthy.trace.values(*healthy.trace.columns),
        repaired.trace.values(*healthy.trace.columns),
    )
    assert np.array_equal(a, b, equal_nan=True)
    # Repaired after running damaged: the model is the healthy one again.
    repaired.damage("M6", "jammed")
    repaired.run(0.5)
    repaired.repair("M6")
    for name in ("jnt_actfrcrange", "actuator_forcerange", "dof_frictionloss"):
        assert np.array_equal(getattr(repaired.model, name), getattr(healthy.model, name))


def test_damage_is_in_the_trace_and_a_restore_keeps_it(tmp_path):
    sim = Simulation(seed=1)
    sim.run(1.0)
    sim.damage("M4", "jammed")
    sim.damage("M5", "weak", 0.4)
    sim.run(1.0)
    row = len(sim.trace) - 1
    sim.run(1.0)
    assert sim.trace["damage_M4"][row] == 1.0 and sim.trace["damage_M4"][0] == 0.0
    assert sim.trace["damage_M6"].max() == 0.0
    events = sim.trace.meta["damage"]
    assert [(e["part"], e["kind"], e["amount"]) for e in events] == [
        ("M4", "jammed", None),
        ("M5", "weak", 0.4),
    ]
    path = tmp_path / "run.parquet"
    sim.trace.to_parquet(path)
    saved = Trace.load(path)
    later = saved.values("x_m", "yaw_rad", "wheel_M4_rad_s", "detect_M4")[row + 1 :]

    other = Simulation.from_trace(saved)
    assert other.damages == {}
    other.restore(saved, row)
    assert other.damages == {"M4": ("jammed", None), "M5": ("weak", 0.4)}
    other.run(1.0)
    again = other.trace.values("x_m", "yaw_rad", "wheel_M4_rad_s", "detect_M4")[row + 1 :]
    assert np.array_equal(again, later)
    # A row before the damage is the healthy robot.
    other.restore(saved, 5)
    assert other.damages == {}
    assert np.array_equal(other.model.dof_frictionloss, Simulation(seed=1).model.dof_frictionloss)


def test_an_older_trace_without_damage_columns_still_loads(tmp_path):
    sim = Simulation(seed=0)
    sim.run(0.4)
    text = sim.trace.to_csv()
    header, *rows = text.splitlines()
    cols = header.split(",")
    keep = [i for i, c in enumerate(cols) if c not in tr.ADDED]
    old = "\n".join(",".join(line.split(",")[i] for i in keep) for line in [header, *rows])
    path = tmp_path / "old.csv"
    path.write_text(old + "\n")
    back = Trace.load(path)
    assert back.columns == sim.trace.columns
    assert (back["damage_M4"] == 0).all() and np.isnan(back["detect_M4"]).all()


@pytest.mark.parametrize(
    ("part", "kind", "inputs", "measured"),
    [
        ("M4", "jammed", STRAIGHT, 0.04),
        ("M6", "jammed", STRAIGHT, 0.04),
        ("M4", "dead", STRAIGHT, 0.48),
        ("M6", "dead", STRAIGHT, 0.48),
        ("M2", "dead", [1.0, -1.0, 0.0, 0.0, 0.0], 0.24),
        ("M1", "dead", STRAIGHT, 0.28),
        ("M3", "dead", LEGS, 0.20),
        ("M5", "jammed", LEGS, 0.16),
    ],
)
def test_the_detector_finds_a_broken_motor_fast(part, kind, inputs, measured):
    sim = Simulation(seed=0)
    sim.inputs = inputs
    sim.run(2.0)
    assert max(sim.detector.values()) == 0.0
    sim.damage(part, kind)
    latency = first_detection(sim, part, 2.0)
    assert latency is not None and latency <= measured / 0.7
    assert sim.trace["detect_" + part][-1] > 0.5


def test_a_dead_front_wheel_is_found_within_a_second_and_a_weak_one_not_at_all():
    """A dead friction wheel keeps rolling with the body (6.8 rad/s against 7.6 commanded), so
    its speed says little; its speed loop asks for torque that its current sensor does not
    see (measured 0.48 s). A wheel at 30 % torque is never asked for more than it has left."""
    sim = Simulation(seed=0)
    sim.inputs = STRAIGHT
    sim.run(2.0)
    sim.damage("M4", "dead")
    latency = first_detection(sim, "M4", 4.0)
    assert latency is not None and latency <= 0.48 / 0.7
    assert max(v for k, v in sim.detector.items() if k != "M4") < 0.5
    sim.run(3.0)  # it stays detected
    assert sim.trace["detect_M4"][-75:].min() > 0.5
    weak = Simulation(seed=0)
    weak.run(2.0)
    weak.damage("M4", "weak", 0.3)
    assert first_detection(weak, "M4", 3.0) is None


def test_a_wheel_held_back_by_an_obstacle_is_no_damage():
    """In the obstacle arena the robot brushes obstacles that hold a wheel back while the other
    keeps its speed: the wheels' speeds disagree with their commands (the speed comparison
    once raised alarms here), but each healthy motor gives the torque it is asked."""
    sim = Simulation(arena="obstacles", seed=1000)
    sim.ir_drives_inputs = True
    sim.run(30.0)
    assert sim.wall_contacts >= 3
    speed = np.abs(sim.trace.values("wheel_M4_rad_s", "wheel_M6_rad_s"))
    command = np.abs(sim.trace.values("M4", "M6"))
    change = np.abs(np.diff(command, axis=0)) < 0.01
    steady = np.zeros_like(change)
    steady[2:] = change[2:] & change[1:-1] & change[:-2]  # the last three periods
    # A front wheel more than 1 rad/s (ten times its sensor's noise) below a steady command:
    # measured 16 periods.
    held = (command[1:] * sim.params.wheel_speed_max - speed[1:] > 1.0) & steady
    assert held.sum() >= 11
    assert np.nanmax(sim.trace.values(*tr.DETECT)) < 0.5


def test_no_false_alarm_over_a_schedule_of_normal_behaviours():
    """Straight, turning both ways, backing up, legged sidestepping both ways, then wheels,
    three times over (63 s); and random inputs changed every 2 s (60 s)."""
    schedule = [STRAIGHT, [1, -1, 0, 0, 0], [-1, 1, 0, 0, 0], [1, 1, 0, 0, 0], LEGS,
                [-1, -1, 1, 0, 1], STRAIGHT]  # fmt: skip
    sim = Simulation(seed=1)
    for _ in range(3):
        for inputs in schedule:
            sim.inputs = inputs
            sim.run(3.0)
    rng = np.random.default_rng(5)
    for _ in range(30):
        sim.inputs = [rng.uniform(-1, 1), rng.uniform(-1, 1), float(rng.random() < 0.3),
                      float(rng.random() < 0.15), float(rng.random() < 0.5)]  # fmt: skip
        sim.run(2.0)
    detect = sim.trace.values(*tr.DETECT)
    assert np.nanmax(detect) < 0.5


def test_a_stuck_ir_sensor_is_found_and_a_dead_one_is_not():
    sim = Simulation(arena="corner", seed=2)
    sim.ir_drives_inputs = True
    for _ in range(400):
        sim.step()
        if sim.trace["ir_left_m"][-1] == sim.trace["ir_left_m"][-1]:  # sees something
            break
    sim.damage("IR1", "stuck")
    assert first_detection(sim, "IR1", 1.0) is not None
    dead = Simulation(arena="corner", seed=2)
    dead.ir_drives_inputs = True
    dead.damage("IR2", "dead")
    assert first_detection(dead, "IR2", 6.0) is None
    assert np.isnan(dead.trace["ir_right_m"]).all()


def test_learning_recovers_straight_wheeling_after_a_front_wheel_dies(tmp_path):
    """Measured (seed 0): 17.9 deg/m of heading drift damaged, 1.2 deg/m after 15 s of
    learning, with learning off again (the learned synapse D4 -> M2 alone)."""

    def drift(sim: Simulation, seconds: float) -> float:
        x0, y0, yaw0 = sim.pose
        sim.run(seconds)
        x, y, yaw = sim.pose
        return math.degrees(math.remainder(yaw - yaw0, math.tau)) / math.hypot(x - x0, y - y0)

    damaged = Simulation(seed=0)
    damaged.run(1.5)
    damaged.damage("M4", "dead")
    damaged.run(15.0)
    before = drift(damaged, 10.0)
    learner = Simulation(seed=0)
    learner.run(1.5)
    learner.damage("M4", "dead")
    learner.set_learning(True)
    learner.run(15.0)
    learner.set_learning(False)
    after = drift(learner, 10.0)
    assert before > 17.9 * 0.7 and abs(after) < 1.2 / 0.7
    weights = learner.learning.weights
    assert weights["D4 -> M2"] < -0.5 and weights["D6 -> M2"] == 0.0
    # The weights are in the trace too, one column per learned synapse, changing while learning.
    assert tuple(f"learned_{s}_{t}" for s, t in learning.SYNAPSES) == tr.LEARNED
    column = learner.trace["learned_D4_M2"]
    assert column[0] == 0.0 and column[-1] == weights["D4 -> M2"] and len(set(column)) > 10
    path = tmp_path / "learned.parquet"
    learner.trace.to_parquet(path)
    assert Trace.load(path).meta["learning"]["weights"] == weights
    with pytest.raises(ValueError, match="learning rate"):
        learner.set_learning(True, rate=-1)
    learner.reset_learning()
    assert set(learner.learning.weights.values()) == {0.0}


def _reference_learn(state, detect, yaw_rate, straight, noise, rate):
    """The learning rules written out for one synapse at a time in plain floats."""
    w_ico, w_rl, elig, yaw, reflex, baseline = state
    yaw = learning.YAW_FILTER * yaw + (1 - learning.YAW_FILTER) * yaw_rate
    excess = abs(yaw) - learning.REFLEX_THRESHOLD
    new_reflex = (-learning.REFLEX_GAIN * excess * (1 if yaw > 0 else -1)) if excess > 0 else 0.0
    if not straight:
        new_reflex = 0.0
        return [w_ico, w_rl, [e * learning.ELIGIBILITY for e in elig], yaw, new_reflex, baseline]
    reward = -abs(yaw)
    w_ico, w_rl, elig = list(w_ico), list(w_rl), list(elig)
    for k, (source, _) in enumerate(learning.SYNAPSES):
        u = detect[source]
        grow = abs(new_reflex) - abs(reflex)
        if grow > 0:
            w_ico[k] += learning.MU * rate * u * grow * (1 if new_reflex > 0 else -1)
        elig[k] = learning.ELIGIBILITY * elig[k] + noise[k] * u
        w_rl[k] += learning.ETA * rate * (reward - baseline) * elig[k]
        lim = learning.WEIGHT_LIMIT
        w_ico[k], w_rl[k] = min(lim, max(-lim, w_ico[k])), min(lim, max(-lim, w_rl[k]))
    baseline = learning.BASELINE * baseline + (1 - learning.BASELINE) * reward
    return [w_ico, w_rl, elig, yaw, new_reflex, baseline]


def test_the_learning_rules_match_a_scalar_reference():
    rng = np.random.default_rng(7)
    lrn = learning.Learner(seed=4, rate=0.7)
    lrn.on = True
    n = learning.N
    state = [[0.0] * n, [0.0] * n, [0.0] * n, 0.0, 0.0, 0.0]
    for i in range(400):
        detect = {"D4": float(rng.random()), "D6": float(rng.random())}
        lrn.contribution(detect, i)
        noise = lrn._noise.tolist()
        yaw_rate = float(rng.normal(0.0, 0.1))
        straight = bool(rng.random() < 0.8)
        lrn.learn(detect, yaw_rate, straight)
        state = _reference_learn(state, detect, yaw_rate, straight, noise, 0.7)
        assert lrn.w_ico.tolist() == pytest.approx(state[0], abs=1e-12)
        assert lrn.w_rl.tolist() == pytest.approx(state[1], abs=1e-12)
    assert np.abs(lrn.w_ico).max() > 0.01 and np.abs(lrn.w_rl).max() > 0.01
    # ICO alone (neuro.learning.ico_update): dw = mu * u_p * d(u_r), positive growth only.
    assert learning.ico_update(0.0, 1.0, -0.3, -0.1, 0.5) == pytest.approx(-0.1)
    assert learning.ico_update(0.2, 1.0, -0.1, -0.3, 0.5) == 0.2
    assert learning.reward_update(0.0, 0.5, -0.1, -0.3, 2.0) == pytest.approx(0.2)


def test_proprioception_is_noisy_seeded_and_in_motor_units():
    sim = Simulation(seed=0)
    sim.run(2.0)
    body = sim.body
    a, b = body.proprioception(7), body.proprioception(7)
    assert np.array_equal(a["wheel_speeds"], b["wheel_speeds"])
    diff = a["wheel_speeds"] - sim.sensors["wheel_speeds"]
    assert 0.0 < np.abs(diff).max() < 5 * dmg.WHEEL_NOISE
    p = body.inputs(8)
    assert p[3] == pytest.approx(-0.96, abs=0.1) and p[5] == pytest.approx(-0.96, abs=0.1)
    assert abs(p[0]) < 0.1  # the rear leg at its stance: M1 = 0


def test_a_recorded_row_shows_its_damage_for_replay():
    from app.sim.state import recorded_damage_state

    sim = Simulation(seed=0)
    sim.run(1.0)
    sim.damage("M6", "jammed")
    sim.run(1.0)
    trace = sim.trace
    index = trace.index
    before = recorded_damage_state(trace, trace._data[10], index, 10)
    after = recorded_damage_state(trace, trace._data[len(trace) - 1], index, len(trace) - 1)
    assert before.damages == {} and after.damages == {"M6": ("jammed", None)}
    assert after.detector["M6"] > 0.5 and before.detector["M6"] == 0.0
    assert set(after.weights) == {"D4 -> M2", "D6 -> M2"}


def test_the_network_diagram_draws_the_detector_neurons_and_the_learned_synapses():
    from types import SimpleNamespace

    from app.sim.state import damage_state
    from app.ui.network_diagram import layout, network_svg
    from app.ui.network_panel import with_detector

    sim = Simulation(seed=0)
    sim.run(1.0)
    sim.damage("M4", "jammed")
    sim.run(1.0)
    ctrl = sim.controller
    network = SimpleNamespace(groups=ctrl.groups, connections=ctrl.connections,
                              activity=ctrl.activity)  # fmt: skip
    snap = SimpleNamespace(damage=damage_state(sim), network=network)
    groups, connections, activity = with_detector(snap)
    assert groups["detector"][:7] == ("D1", "D2", "D3", "D4", "D5", "D6", "D7")
    assert ("D4", "M2", 0.0) in connections and activity["D4"] > 0.5
    svg = network_svg(groups, connections, activity, layout(groups, connections))
    assert 'data-neuron="D4"' in svg and 'data-synapse="D4&gt;M2"' in svg
    assert "damage detector" in svg
    healthy = SimpleNamespace(damage=None, network=network)
    assert with_detector(healthy)[0] is network.groups


def test_proprioception_is_an_input_a_network_may_use_and_the_paper_network_does_not():
    """P1..P7 become inputs of a network with a synapse from one of them; the paper's network
    has none, so it is the network it was. The network sees the reading the detector saw."""
    import neuro
    from neuro import files

    paper = neuro.Controller()
    assert paper.proprioception == () and not set(paper.neurons) & set(neuro.weights.PROPRIO)
    ctrl = neuro.Controller(extra_synapses=[("P4", "H1", 0.5)])
    assert ctrl.proprioception == ("P4",) and "proprioception" in ctrl.groups
    back = files.loads(files.dumps(ctrl))
    assert back.proprioception == ("P4",) and back.weight("P4", "H1") == 0.5
    for bad in ([("H1", "P4", 1.0)], [("P8", "H1", 1.0)]):
        with pytest.raises(ValueError):
            neuro.Controller(extra_synapses=bad)
    with pytest.raises(ValueError, match="finite"):
        ctrl.set_proprioception([math.nan])
    sim = Simulation(seed=0, controller=ctrl)
    sim.inputs = STRAIGHT
    sim.run(1.0)
    reading = sim.body.readings(("P4",), sim.closed_loop.noise_index)[0]
    sim.step()
    assert sim.trace["P4"][-1] == pytest.approx(reading)
    assert sim.trace["P4"][-1] < -0.8  # the left wheel driven forward, in M4's units
    ctrl.edit(remove_synapses=["P4>H1"])
    assert ctrl.proprioception == () and "proprioception" not in ctrl.groups


def test_a_batch_refuses_a_network_with_proprioceptive_inputs():
    from neuro import Controller
    from robot.batch import BatchController

    with pytest.raises(ValueError, match="P2") as info:
        BatchController([Controller(extra_synapses=[("P2", "H1", 0.3)])])
    assert "\n" not in str(info.value)
    assert BatchController([Controller()]).n == 1
