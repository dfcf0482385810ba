"""robot.batch: N trials stepped together give exactly what the same trials give one by one.

The reference is always the one-trial code itself: ``robot.measure.corner_trial`` (one
``robot.Simulation`` per trial), ``neuro.Controller.step`` and ``robot.mapping.commands`` on
one robot. Equality is exact (``==`` on floats), not approximate: a trial's seed and its start
come from its condition and index, and nothing else enters its arithmetic.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import neuro
from robot import batch, corner_batch, corner_trials, mapping, measure
from robot.model import RobotParams

SECONDS = 8.0  # long enough for two network trials at 60 deg to escape (trial stops early)
SPECS = [
    corner_batch.CornerSpec(kind=kind, angle=angle, index=index, seconds=SECONDS)
    for kind in neuro.KINDS
    for angle in (60.0, 90.0)
    for index in (0, 1)
]


@pytest.fixture(scope="module")
def batched() -> list[measure.CornerTrial]:
    return corner_batch.corner_trials(SPECS, threads=2, keep_columns=True)


@pytest.fixture(scope="module")
def one_by_one() -> list[measure.CornerTrial]:
    return [measure.corner_trial(s.kind, s.angle, s.index, seconds=s.seconds) for s in SPECS]


def test_batched_corner_trials_equal_the_one_by_one_trials(batched, one_by_one):
    assert [t.row() for t in batched] == [t.row() for t in one_by_one]
    assert any(t.measures.escaped for t in one_by_one)  # the early stop is exercised
    assert not all(t.measures.escaped for t in one_by_one)


def test_batched_trajectories_equal_the_traces_bitwise(batched, one_by_one):
    for b, r in zip(batched, one_by_one, strict=True):
        assert len(b.trace["x_m"]) == len(r.trace)
        for column in batch.COLUMNS:
            np.testing.assert_array_equal(b.trace[column], r.trace[column], err_msg=column)
        # The whole MuJoCo state at the end: the trace's last row keeps it.
        state = r.trace.state[-1]
        nq = len(b.trace["qpos_final"])
        np.testing.assert_array_equal(b.trace["qpos_final"], state[1 : 1 + nq])


def test_results_do_not_depend_on_threads_or_batch_size(batched):
    specs = SPECS[::3]
    again = corner_batch.corner_trials(specs, threads=1, batch_size=2)
    assert [t.row() for t in again] == [t.row() for t in batched[::3]]


def test_per_trial_weights_and_biases_equal_edited_controllers(monkeypatch):
    specs = [
        corner_batch.CornerSpec(index=0, seconds=3.0),
        corner_batch.CornerSpec(index=1, seconds=3.0, weights=((("H1", "H1"), 2.0),)),
        corner_batch.CornerSpec(
            index=2, seconds=3.0, weights=((("H1", "H2"), -6.0),), biases=(("H1", 0.3),)
        ),
        corner_batch.CornerSpec(kind="braitenberg", index=0, seconds=3.0),
    ]
    got = corner_batch.corner_trials(specs, threads=2, keep_columns=True)
    for spec, trial in zip(specs, got, strict=True):
        # corner_trial with the same edited controller (its only way in is make_controller).
        ctrl = spec.controller()
        with monkeypatch.context() as m:
            m.setattr(corner_trials.neuro, "make_controller", lambda kind, c=ctrl, **_: c)
            ref = measure.corner_trial(spec.kind, spec.angle, spec.index, seconds=spec.seconds)
        assert trial.row() == ref.row()
        np.testing.assert_array_equal(trial.trace["yaw_rad"], ref.trace["yaw_rad"])
    # The weights change the run: the trials are not the same trial three times.
    assert len({tuple(t.trace["M4"][-5:]) for t in got[:3]}) == 3


def test_a_network_file_is_a_controller_like_any_other(tmp_path):
    ctrl = neuro.Controller(weights={("H1", "H1"): 4.0})
    path = tmp_path / "net.toml"
    neuro.save(ctrl, path)
    from_file = corner_batch.CornerSpec(network=path.read_text(), index=3, seconds=2.0)
    edited = corner_batch.CornerSpec(weights=((("H1", "H1"), 4.0),), index=3, seconds=2.0)
    a, b = corner_batch.corner_trials([from_file, edited])
    assert a.row() == b.row()


def test_batch_controller_equals_the_controllers_one_by_one():
    controllers = [
        neuro.Controller(),
        neuro.make_controller("no-memory"),
        neuro.Controller(weights={("H1", "H1"): 3.0}, biases={"H2": -0.5}),
        neuro.Controller(without={"CPG"}),
        neuro.Braitenberg(),
        neuro.Braitenberg(gain=3.0, bias=0.4),
        neuro.Controller(),
    ]
    reference = [
        neuro.Controller(),
        neuro.make_controller("no-memory"),
        neuro.Controller(weights={("H1", "H1"): 3.0}, biases={"H2": -0.5}),
        neuro.Controller(without={"CPG"}),
        neuro.Braitenberg(),
        neuro.Braitenberg(gain=3.0, bias=0.4),
        neuro.Controller(),
    ]
    group = batch.BatchController(controllers)
    assert len(group.groups) == 3  # the 43-neuron networks, the one without CPG, Braitenberg
    rng = np.random.default_rng(7)
    keep = np.ones(len(controllers), dtype=bool)
    for step in range(200):
        inputs = rng.uniform(-1.5, 1.5, (int(keep.sum()), 5))  # outside the ranges too
        got = group.step(inputs)
        alive = [c for c, k in zip(reference, keep, strict=True) if k]
        want = np.array([c.step(x) for c, x in zip(alive, inputs, strict=True)])
        np.testing.assert_array_equal(got, want)
        if step in (50, 120):  # trials leave the batch
            mask = np.ones(len(alive), dtype=bool)
            mask[1] = False
            group.keep(mask)
            keep[np.flatnonzero(keep)[1]] = False


def test_mapping_commands_over_a_batch_equal_the_commands_of_each_robot():
    """The vectorised use of robot.mapping.commands (leading batch axis) against the same
    function called robot by robot, over random states that reach every branch: extension
    lead, orientation hold, closed sphere, brake."""
    p = RobotParams()
    rng = np.random.default_rng(3)
    n = 400
    motors = rng.uniform(-1.0, 1.0, (n, 7))
    motors[::5, [0, 2, 4]] = 0.995  # retracting
    motors[::7, 3] = 0.01  # inside the dead band
    prev = rng.uniform(0.0, p.leg_stance_angle, (n, 3))
    pots = prev + rng.normal(0.0, 0.2, (n, 3))
    pots[::6] = 0.05  # closed
    lid = rng.uniform(0.0, p.lid_open_angle, n)
    tilt = rng.uniform(0.0, 1.0, n)
    at_rest = rng.uniform(size=n) < 0.5
    legged = rng.uniform(size=n) < 0.3
    lid_prev = np.clip(lid + rng.normal(0.0, 0.1, n), 0.0, p.lid_open_angle)
    got = mapping.commands(motors, prev, lid_prev, pots, lid, tilt, at_rest, legged, p, 25.0)
    for i in range(n):
        one = mapping.commands(
            motors[i], prev[i], lid_prev[i], pots[i], lid[i], float(tilt[i]), bool(at_rest[i]),
            bool(legged[i]), p, 25.0,
        )  # fmt: skip
        for field in ("leg", "lid", "drive", "damp"):
            np.testing.assert_array_equal(getattr(got, field)[i], getattr(one, field))


def test_tilt_and_rest_rule_over_a_batch_equal_the_scalar_ones():
    rng = np.random.default_rng(5)
    acc = rng.normal(0.0, 6.0, (300, 3))
    tilt = mapping.tilt(acc)
    assert all(float(mapping.tilt(a)) == t for a, t in zip(acc, tilt, strict=True))
    gyro = rng.normal(0.0, 0.2, (300, 3))
    spin = np.matmul(gyro[:, None, :], gyro[:, :, None])[:, 0, 0]
    assert all(float(g @ g) == s for g, s in zip(gyro, spin, strict=True))


def test_distance_and_heading_are_the_scalar_ones():
    model = batch.compiled(corner_batch.CornerSpec().model_key)
    poses = [(0.8, 0.1, 2.9), (1.1, -0.05, -3.0), (0.9, 0.0, 3.1)]
    b = batch.Batch(model, [neuro.Controller() for _ in poses], poses, [1, 2, 3], max_steps=5)
    for _ in range(3):
        b.step()
    for i in range(3):
        q = b._views[i].qpos
        w, x, y, z = q[3], q[4], q[5], q[6]
        assert b.pose[i, 2] == math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        assert b.distance()[i] == math.hypot(float(q[0]), float(q[1]))


def test_a_diverged_trial_is_marked_and_the_others_run_on():
    model = batch.compiled(corner_batch.CornerSpec().model_key)
    poses = [(0.8, 0.1, 2.9), (1.1, -0.05, -3.0)]
    b = batch.Batch(model, [neuro.Controller() for _ in poses], poses, [1, 2], max_steps=10)
    b.step()
    b._datas[0].qvel[:] = np.nan
    b.step()
    assert b.error[0] is not None and "diverged" in b.error[0]
    assert b.error[1] is None
    gone = b.retire(np.array([True, False]))
    assert [f.trial for f in gone] == [0] and "diverged" in gone[0].error
    assert b.n == 1 and b.trial.tolist() == [1]
    b.step()
    assert b.error == [None]


def test_models_are_compiled_once_per_process():
    key = corner_batch.CornerSpec(angle=75.0).model_key
    assert batch.compiled(key) is batch.compiled(key)
    assert batch.compiled(key) is not batch.compiled(corner_batch.CornerSpec(angle=76.0).model_key)


def test_a_batch_refuses_bad_trials_and_steps_past_its_periods_and_caps_its_size():
    """Mismatched, empty or impossible trials are refused by name; a batch steps no further than
    max_steps; its size is capped by the bytes it records (1 trial of 10**9 periods, MAX_BATCH
    of 500)."""
    model = batch.compiled(corner_batch.CornerSpec().model_key)
    with pytest.raises(ValueError, match="one entry per trial"):
        batch.Batch(model, [neuro.Controller()], [(1, 0, 0), (1, 0, 0)], [1], max_steps=5)
    with pytest.raises(ValueError, match="batch holds"):
        batch.Batch(model, [], [], [], max_steps=5)
    assert batch.batch_limit(10**9) == 1
    assert batch.batch_limit(500) == batch.MAX_BATCH
    with pytest.raises(ValueError, match="seconds must be > 0"):
        corner_batch.corner_trials([corner_batch.CornerSpec(seconds=0.0)])
    with pytest.raises(ValueError, match="no weights"):
        corner_batch.corner_trials(
            [corner_batch.CornerSpec(kind="braitenberg", biases=(("H1", 1.0),))]
        )
    with pytest.raises(ValueError, match="no synapse"):
        corner_batch.corner_trials(
            [corner_batch.CornerSpec(kind="no-memory", weights=((("H1", "H1"), 1.0),))]
        )
    b = batch.Batch(model, [neuro.Controller()], [(1.0, 0.0, 3.1)], [0], max_steps=1)
    b.step()
    with pytest.raises(RuntimeError, match="control periods"):
        b.step()
    with pytest.raises(ValueError, match="shape"):
        b.retire(np.array([True, True]))


def test_the_batch_benchmark_reports_its_figures():
    """`trisphere bench` reports these (speed is measured by the benchmark, never asserted)."""
    from robot import bench

    r = bench.measure_batch(trials=3, seconds=1.0, threads=2)
    figures = r.as_dict()
    for key in ("trials", "cores", "steps_per_s", "trials_per_s", "ratio", "bare_steps_per_s"):
        assert math.isfinite(figures[key]) and figures[key] > 0, key
    assert (r.trials, r.cores) == (3, 2)
    assert "| 3 | 2 |" in bench.format_batch(r)


def test_a_dormant_start_opening_on_flat_ground_equals_simulation():
    """Another arena, start and inputs: the expansion from the closed sphere waits for rest
    and an upright tilt (the orientation gate), so the rest timer and the filter are exercised."""
    from robot import Simulation

    key = batch.ModelKey(arena="flat", wheels="rollers")
    model = batch.compiled(key)
    poses = [(0.0, 0.0, 0.3), (0.5, -0.2, -1.0)]
    b = batch.Batch(model, [neuro.Controller(), neuro.Controller()], poses, [4, 5],
                    max_steps=80, start="dormant", ir_drives_inputs=False)  # fmt: skip
    sims = [Simulation(arena="flat", wheels="rollers", start="dormant", pose=p, seed=s)
            for p, s in zip(poses, [4, 5], strict=True)]  # fmt: skip
    for k in range(80):
        if k == 10:  # open: I4 1 -> 0
            b.inputs[:, 3] = 0.0
            for sim in sims:
                sim.inputs[3] = 0.0
        b.step()
        for sim in sims:
            sim.step()
    assert all(sim.mode == "wheeled" for sim in sims)
    done = b.retire(np.array([True, True]))
    for f, sim in zip(done, sims, strict=True):
        for column in batch.COLUMNS:
            np.testing.assert_array_equal(f.columns[column], sim.trace[column], err_msg=column)
        np.testing.assert_array_equal(f.qpos, sim.data.qpos)


def test_a_robot_falling_over_on_the_ramp_on_friction_wheels_equals_simulation():
    """The ramp's own ground planes under the "friction" wheels and the self-righting latch:
    standing on the 15 deg ramp the robot falls over (tipped at 0.56 s), brakes and closes."""
    from robot import Simulation

    key = batch.ModelKey(arena="ramp", wheels="friction")
    model = batch.compiled(key)
    poses = [(-0.9, 0.0, 0.0), (-0.8, 0.1, 0.0)]  # facing down the slope, driving forward
    b = batch.Batch(model, [neuro.Controller(), neuro.Controller()], poses, [2, 3],
                    max_steps=80, ir_drives_inputs=False)  # fmt: skip
    sims = [Simulation(arena="ramp", pose=p, seed=s) for p, s in zip(poses, [2, 3], strict=True)]
    for _ in range(80):
        b.step()
        for sim in sims:
            sim.step()
    assert all("tipped" in sim.trace["mode"] for sim in sims)
    done = b.retire(np.array([True, True]))
    for f, sim in zip(done, sims, strict=True):
        for column in batch.COLUMNS:
            np.testing.assert_array_equal(f.columns[column], sim.trace[column], err_msg=column)
        np.testing.assert_array_equal(f.qpos, sim.data.qpos)


def test_two_batches_in_turn_give_the_same_trials(monkeypatch):
    """Enough trials of one model for run_corner_batch to split them into two batches that
    take turns in the threads: the same rows as one thread, one batch, and as corner_trial."""
    monkeypatch.setattr(batch, "TURNS", 2)
    specs = [
        corner_batch.CornerSpec(kind=kind, angle=60.0, index=i, seconds=3.0)
        for kind in ("network", "braitenberg")
        for i in range(5)
    ]
    turns = corner_batch.run_corner_batch(specs, threads=2)  # 10 >= 4 * 2: two batches
    one = corner_batch.run_corner_batch(specs, threads=1)
    assert [t.row() for _, t, _ in turns] == [t.row() for _, t, _ in one]
    for spec, trial, _ in (turns[0], turns[-1]):
        ref = measure.corner_trial(spec.kind, spec.angle, spec.index, seconds=spec.seconds)
        assert trial.row() == ref.row()
