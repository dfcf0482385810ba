"""Pure pieces of the lab, tested without a server: pacing, validation, presets, drawing."""

from __future__ import annotations

import math
import typing
import xml.dom.minidom

import mujoco
import numpy as np
import pytest

from app.scene.poses import interpolate_poses, interpolation_alpha, quat_to_mat
from app.sim import pacing
from app.sim.controls import PARSERS, Control, Offered, is_control, sanitize
from app.sim.history import RollingWindow, TraceSpool, lab_columns, read_last
from app.sim.presets import PRESETS, inputs_at, phase_at
from app.sim.requests import (
    InvalidRequest,
    Rebuild,
    Reset,
    RunPreset,
    SetInput,
    SetNetwork,
    SetSpeed,
    SetStart,
    StepOnce,
    coalesce,
)
from app.ui.network_diagram import HEIGHT, WIDTH, activity_color, layout, network_svg, phase_svg
from tests.support.toy_lab import toy_trace

DT = 0.04


def test_steps_due_keeps_sim_time_with_wall_time() -> None:
    # Simulate the loop's bookkeeping with a perfect clock for 10 s at several speeds.
    for speed in (0.25, 1.0, 3.0):
        steps = 0
        for k in range(1, 1001):
            wall = k * 0.01
            steps += pacing.steps_due(steps * DT, wall, speed, DT)
        assert steps * DT == pytest.approx(10.0 * speed, abs=DT)


def test_steps_due_is_bounded_and_never_negative() -> None:
    assert pacing.steps_due(0.0, 100.0, 1.0, DT) == pacing.MAX_STEPS_PER_ITERATION
    assert pacing.steps_due(5.0, 1.0, 1.0, DT) == 0
    assert pacing.steps_due(0.0, 1.0, 0.0, DT) == 0
    assert pacing.steps_due(0.0, math.nan, 1.0, DT) == 0


def test_backlog_is_dropped_only_beyond_the_lag_limit() -> None:
    assert not pacing.should_drop_backlog(1.0, 1.0 + pacing.MAX_LAG_S / 2, 1.0)
    assert pacing.should_drop_backlog(1.0, 1.0 + 2 * pacing.MAX_LAG_S, 1.0)


def test_seconds_until_next_step() -> None:
    assert pacing.seconds_until_next_step(0.0, 0.0, 1.0, DT) == pytest.approx(DT)
    assert pacing.seconds_until_next_step(0.0, 0.0, 2.0, DT) == pytest.approx(DT / 2)
    assert pacing.seconds_until_next_step(0.0, 1.0, 1.0, DT) == 0.0


def test_rate_meter_measures_a_steady_rate() -> None:
    meter = pacing.RateMeter(window_s=2.0)
    meter.reset(0.0)
    for k in range(1, 301):
        meter.add(k / 30.0)
    assert meter.rate(10.0) == pytest.approx(30.0, rel=0.02)
    assert meter.rate(30.0) == 0.0  # nothing in the window any more


def test_throttle_fires_at_its_rate_without_drift() -> None:
    throttle = pacing.Throttle(30.0)
    fired = sum(throttle.due(k * 0.001) for k in range(10_000))  # 10 s polled at 1 kHz
    assert fired == pytest.approx(300, abs=1)


def test_behind_uses_the_tolerance() -> None:
    assert not pacing.is_behind(0.97, 1.0)
    assert pacing.is_behind(0.9, 1.0)
    assert pacing.is_behind(1.8, 2.0)


@pytest.mark.parametrize(
    ("control", "value", "expected"),
    [
        ("I1", 0.5, SetInput("I1", 0.5)),
        ("I1", 7, SetInput("I1", 1.0)),
        ("I3", -3.0, SetInput("I3", 0.0)),
        ("speed", 100.0, SetSpeed(4.0)),
        ("arena", "corner", Rebuild(arena="corner")),
        ("preset", "fig3", RunPreset("fig3")),
        ("start", ("dormant", 0.1, 9.0, 540.0), SetStart("dormant", (0.1, 5.0, -180.0))),
        ("start", ("transformed", None, None, None), SetStart("transformed", None)),
        ("network", ("network", ["CPG"], True), SetNetwork("network", frozenset({"CPG"}), True)),
        ("network", ("no-memory", [], False), SetNetwork("no-memory", frozenset(), False)),
    ],
)
def test_sanitize_accepts_and_clamps(control: str, value: object, expected: object) -> None:
    got = sanitize(control, value, arenas=("flat", "corner"), presets=tuple(PRESETS))
    assert got == expected


@pytest.mark.parametrize(
    ("control", "value", "message"),
    [
        ("I1", math.nan, "finite"),
        ("I2", math.inf, "finite"),
        ("I3", "1", "number"),
        ("I4", True, "number"),
        ("speed", None, "number"),
        ("autonomous", 1, "true/false"),
        ("arena", "moon", "not one of"),
        ("preset", "fig9", "not one of"),
        ("network", ("network", ["XYZ"], False), "not one of"),
        ("network", ("no_recurrence", [], False), "not one of"),
        ("network", ("neural", [], False), "not one of"),
        ("start", ("dormant", math.nan, 0, 0), "finite"),
        ("teleport", 1.0, "unknown control"),
    ],
)
def test_sanitize_refuses_with_a_clear_message(control: str, value: object, message: str) -> None:
    with pytest.raises(InvalidRequest, match=message):
        sanitize(control, value, arenas=("flat", "corner"), presets=tuple(PRESETS))


def test_every_control_has_one_parser() -> None:
    assert set(PARSERS) == set(typing.get_args(Control))
    assert all(is_control(name) for name in typing.get_args(Control))
    assert not is_control("teleport") and not is_control(None)


def test_a_parser_takes_the_offered_choices() -> None:
    assert PARSERS["arena"]("corner", Offered(arenas=("flat", "corner"))) == Rebuild(arena="corner")
    assert PARSERS["step"](None, Offered()) == StepOnce()
    with pytest.raises(InvalidRequest, match="arena: 'corner' is not one of flat"):
        PARSERS["arena"]("corner", Offered(arenas=("flat",)))


def test_fig3_schedule_follows_the_paper() -> None:
    fig3 = PRESETS["fig3"]
    assert inputs_at(fig3, 1.0) == {"I1": -1, "I2": -1, "I3": 0, "I4": 0, "I5": 0}
    assert inputs_at(fig3, 10.0)["I3"] == 1 and inputs_at(fig3, 10.0)["I5"] == 0
    assert inputs_at(fig3, 16.0)["I5"] == 1
    assert inputs_at(fig3, 25.0)["I3"] == 0
    assert phase_at(fig3, 0.0) == 0 and phase_at(fig3, 29.0) == len(fig3.phases) - 1
    for preset in PRESETS.values():
        starts = [p.start_s for p in preset.phases]
        assert starts == sorted(starts) and starts[0] == 0.0 and starts[-1] < preset.duration_s
        assert set(inputs_at(preset, 0.0)) >= {"I3", "I4", "I5"}


def test_fig4a_starts_dormant_and_opens() -> None:
    fig4a = PRESETS["fig4a"]
    assert fig4a.posture == "dormant"
    assert inputs_at(fig4a, 0.5)["I4"] == 1 and inputs_at(fig4a, 3.0)["I4"] == 0


def test_quat_to_mat_matches_mujoco() -> None:
    rng = np.random.default_rng(0)
    quats = rng.normal(size=(20, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    for q, m in zip(quats, quat_to_mat(quats), strict=True):
        ref = np.zeros(9)
        mujoco.mju_quat2Mat(ref, q)
        np.testing.assert_allclose(m.ravel(), ref, atol=1e-12)


def test_interpolation_is_between_and_at_the_ends() -> None:
    p0, p1 = np.zeros((2, 3)), np.ones((2, 3))
    q0 = np.tile([1.0, 0, 0, 0], (2, 1))
    q1 = np.tile([math.cos(0.1), 0, 0, math.sin(0.1)], (2, 1))
    pos, quat = interpolate_poses(p0, q0, p1, -q1, 0.5)  # -q1 is the same rotation as q1
    np.testing.assert_allclose(pos, 0.5)
    angle = 2 * math.atan2(np.linalg.norm(quat[0, 1:]), quat[0, 0])
    assert angle == pytest.approx(0.1, abs=1e-3)
    np.testing.assert_allclose(interpolate_poses(p0, q0, p1, q1, 1.0)[1], q1)
    assert interpolation_alpha(1.0, 1.0, DT, 1.0) == 0.0
    assert interpolation_alpha(1.02, 1.0, DT, 1.0) == pytest.approx(0.5)
    assert interpolation_alpha(2.0, 1.0, DT, 1.0) == 1.0


def test_rolling_window_keeps_the_last_rows_in_order() -> None:
    window = RollingWindow(("time_s", "a"), capacity=5)
    for k in range(12):
        window.append(np.array([[k * DT, k]]))
    window.append(np.array([[12 * DT, 12], [13 * DT, 13]]))  # two periods at once
    count, data = window.arrays()
    assert count == 14
    np.testing.assert_allclose(data[:, 1], [9, 10, 11, 12, 13])
    np.testing.assert_allclose(data[:, 0], np.arange(9, 14) * DT)
    window.append(np.arange(16.0).reshape(8, 2))  # more rows than it holds: the newest
    np.testing.assert_allclose(window.arrays()[1][:, 1], [7, 9, 11, 13, 15])


def test_the_spool_writes_the_trace_schema_over_every_lab_neuron(tmp_path) -> None:
    import robot

    spool = TraceSpool(part_rows=3, csv_parts=2, state_parts=1)
    try:
        for k in range(8):  # one row per period, as the loop hands them over
            spool.write(toy_trace(k + 1).copy(k, k + 1))
        text = spool.to_csv()
        lines = text.strip().splitlines()
        assert lines[0] == ",".join(lab_columns())
        assert {"H1", "H38", "ir_left_m", "leg_M5_rad", "wall_contacts"} <= set(lab_columns())
        # The two newest parts: rows 3..5 and 6..7; older parts are gone from disk.
        assert [round(float(line.split(",")[1]) / DT) for line in lines[1:]] == [3, 4, 5, 6, 7]
        cells = dict(zip(lab_columns(), lines[-1].split(","), strict=True))
        got = (cells["run"], cells["mode"], cells["x_m"], cells["M1"])
        assert got == ("4", "wheeled", "7", "-7")
        assert cells["H1"] == "NaN"  # a neuron this controller lacks
        # The two newest CSV parts; the state (and segment index) of the newest only.
        assert len(list(spool.directory.iterdir())) == 2 + 2
        assert len(spool) == 8
        # The download is a trace file: robot.Trace reads it back with the same columns.
        path = tmp_path / "download.csv"
        path.write_text(text)
        loaded = robot.Trace.load(path)
        assert loaded.columns == lab_columns()
        np.testing.assert_array_equal(loaded["x_m"], [3, 4, 5, 6, 7])
    finally:
        spool.close()
    assert not spool.directory.exists()


def test_the_spool_in_a_named_folder_keeps_every_part(tmp_path) -> None:
    spool = TraceSpool(part_rows=2, directory=tmp_path)
    spool.write(toy_trace(5))
    spool.close()
    parts = sorted(tmp_path.glob("*.csv"))
    assert len(parts) == 3 and len(list(tmp_path.iterdir())) == 9
    rows = [line for p in parts for line in p.read_text().splitlines()[1:]]
    assert [r.split(",")[3] for r in rows] == ["0", "1", "2", "3", "4"]
    # Each part's state file holds its rows: the source trace's row and its state, float64.
    width = len(toy_trace(0).columns) + 3
    sizes = [p.with_suffix(".state").stat().st_size for p in parts]
    assert sizes == [2 * width * 8, 2 * width * 8, 1 * width * 8]


def test_diagram_draws_every_neuron_inside_the_picture() -> None:
    import neuro

    for ctrl in (neuro.Controller(), neuro.Controller(optional_synapses=True), neuro.Braitenberg()):
        pos = layout(ctrl.groups, ctrl.connections)
        assert set(pos) == set(ctrl.activity)
        for x, y in pos.values():
            assert 0 < x < WIDTH and 0 < y < HEIGHT
        svg = network_svg(ctrl.groups, ctrl.connections, ctrl.activity, pos)
        xml.dom.minidom.parseString(svg)  # well-formed
        assert svg.count("data-neuron=") == len(ctrl.activity)
    # Neurons do not sit on top of each other.
    pos = layout(neuro.Controller().groups, neuro.Controller().connections)
    pts = np.array(list(pos.values()))
    dists = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(len(pts)) * 1e3
    assert dists.min() > 10.0


def test_activity_is_blue_at_minus_1_white_at_0_red_at_1_and_grey_when_nan() -> None:
    assert activity_color(-1.0) == "#2166ac"
    assert activity_color(1.0) == "#b2182b"
    assert activity_color(0.0) == "#f7f7f7"
    assert activity_color(math.nan) == "#bbbbbb"


def test_phase_plot_is_well_formed() -> None:
    t = np.linspace(0, 6, 75)
    svg = phase_svg(np.sin(t), np.cos(t))
    xml.dom.minidom.parseString(svg)
    assert "<polyline" in svg


def test_plot_data_always_spans_the_window() -> None:
    from app.ui.plots import plot_data

    cols = ("time_s", "I1", "H1")
    empty = plot_data(np.zeros((0, 3)), cols, ("I1", "H1", "H99"), 5.0, span_s=1.0)
    assert len(empty) == 4 and all(len(a) == 25 for a in empty)
    assert empty[0][-1] == 0.0 and empty[0][0] == pytest.approx(-0.96)
    assert np.all(np.isnan(empty[1]))
    window = np.array([[0.0, -1.0, 0.5], [0.04, -1.0, 0.6], [0.08, -0.9, 0.7]])
    t, i1, h1, h99 = plot_data(window, cols, ("I1", "H1", "H99"), 0.04, span_s=0.4)
    assert len(t) == 10 and t[-1] == 0.0  # the window's last row is the newest
    np.testing.assert_allclose(np.diff(t), DT)
    np.testing.assert_allclose(h1[-3:], [0.5, 0.6, 0.7])
    assert np.all(np.isnan(h1[:-3])) and np.all(np.isnan(h99))
    np.testing.assert_allclose(i1[-3:], [-1.0, -1.0, -0.9])
    # The x values are the same in every update, whatever the time.
    later = plot_data(window + [[100.0, 0, 0]], cols, ("I1",), 100.08, span_s=0.4)
    np.testing.assert_array_equal(later[0], t)


def test_sensor_labels_read_naturally() -> None:
    from app.ui.status import sensor_label

    assert sensor_label("ir_left") == "left IR"
    assert sensor_label("IR right") == "right IR"
    assert sensor_label("sonar") == "sonar"


def test_the_memoryless_network_has_no_hysteresis() -> None:
    from app.server import default_controller
    from app.sim.requests import SetNetwork

    full = default_controller(SetNetwork("network"))
    flat = default_controller(SetNetwork("no-memory"))
    assert (full.name, flat.name) == ("network", "network without MRC memory")
    removed = set(full.connections) - set(flat.connections)
    assert {(s, t) for s, t, _ in removed} == {
        ("H1", "H1"),
        ("H2", "H2"),
        ("H1", "H2"),
        ("H2", "H1"),
    }
    # After an obstacle on the left fades to a weak reading, the full MRC keeps turning
    # (H1 stays on) and the memoryless one follows the input.
    for ctrl in (full, flat):
        for i1 in (1.0,) * 10 + (-0.5,) * 10:
            ctrl.step([i1, -1.0, 0.0, 0.0, 0.0])
    assert full.activity["H1"] > 0.9
    assert flat.activity["H1"] == pytest.approx(math.tanh(7.0 * -0.5), abs=0.05)


def test_coalesce_keeps_the_latest_value_of_each_control() -> None:
    flood = [SetInput("I1", i / 1000) for i in range(1000)] + [SetInput("I2", 0.5)]
    flood += [SetSpeed(2.0), StepOnce(), SetInput("I1", -0.25), StepOnce(), Reset(), SetSpeed(3.0)]
    assert coalesce(flood) == [
        SetInput("I2", 0.5),
        SetInput("I1", -0.25),
        StepOnce(),
        Reset(),
        SetSpeed(3.0),
    ]
    # Rebuilds are all kept, in order: the loop folds them into one new simulation.
    rebuilds = [Rebuild(arena="corner"), SetStart("dormant", None), Rebuild(wheels="rollers")]
    assert coalesce([*rebuilds, SetInput("I3", 1.0)]) == [*rebuilds, SetInput("I3", 1.0)]


def test_trace_stream_reads_the_rows_recorded_when_asked(tmp_path) -> None:
    spool = TraceSpool(
        columns=("run", "time_s", "mode", "x_m"), part_rows=100, directory=tmp_path, csv_parts=2
    )
    trace = toy_trace(300)
    spool.write(trace.copy(0, 250))
    size, chunks = spool.stream_csv(chunk_bytes=1000)
    spool.write(trace.copy(250, 300))  # written after the request: not part of this download
    data = b"".join(chunks)
    assert len(data) == size
    lines = data.decode().splitlines()
    assert lines[0] == "run,time_s,mode,x_m"
    assert len(lines) == 1 + 150  # the two newest parts: rows 100..249
    assert lines[1] == "4,4,wheeled,100" and lines[-1] == "4,9.96,wheeled,249"
    spool.close()


def test_the_newest_rows_come_back_with_their_state(tmp_path) -> None:
    spool = TraceSpool(part_rows=40, directory=tmp_path)
    first, second = toy_trace(100), toy_trace(30, neurons=("H1", *toy_trace(0).neurons))
    spool.write(first.copy(0, 50))  # another trace object than `first`: a segment of its own
    spool.write(first)  # rows 50..149 of the spool, in the parts of rows 40..79, 80..119, 120..
    last = spool.last(70)
    assert len(last) == 70 and last.neurons == first.neurons and last.meta == {"what": "toy"}
    np.testing.assert_array_equal(last["x_m"], np.arange(30, 100))
    np.testing.assert_array_equal(last.state, np.repeat(np.arange(30, 100), 3).reshape(70, 3))
    assert len(spool.last(1000)) == 100  # not more than the segment has
    spool.write(second)
    assert spool.last(10).neurons == second.neurons and len(spool.last(50)) == 30
    spool.close()
    again = read_last(tmp_path, 50)  # the same from the folder, after the lab is gone
    assert len(again) == 30 and again.neurons == second.neurons
    np.testing.assert_array_equal(again["M1"], -np.arange(30))
    with pytest.raises(ValueError, match="no trace parts"):
        read_last(tmp_path / "nothing", 5)


def test_a_simulation_restored_from_the_spool_runs_on_as_recorded(tmp_path) -> None:
    import robot

    sim = robot.Simulation(arena="corner", seed=3)
    sim.ir_drives_inputs = True
    spool = TraceSpool(part_rows=40, directory=tmp_path)
    rows = []
    for _ in range(100):  # as the lab's loop does it
        sim.step()
        rows.append(spool.write(sim.trace))
        sim.trace.clear()
    reference = np.vstack(rows)
    pose = [spool.index[c] for c in ("x_m", "y_m", "z_m", "yaw_rad", "roll_rad", "pitch_rad")]
    last = spool.last(70)  # rows 30..99, from three parts
    spool.close()
    np.testing.assert_array_equal(last["time_s"], reference[30:, spool.index["time_s"]])
    fresh = robot.Simulation(arena="corner", seed=3)
    fresh.restore(last, 9)  # row 39
    for _ in range(60):
        fresh.step()
    replayed = fresh.trace.values("x_m", "y_m", "z_m", "yaw_rad", "roll_rad", "pitch_rad")
    assert np.abs(replayed[-60:] - reference[40:, pose]).max() <= 1e-9
    # The robot drove up to the wall and turned meanwhile, so the match means something.
    assert np.ptp(reference[40:, spool.index["x_m"]]) > 0.1
    with pytest.raises(ValueError, match="another model"):
        robot.Simulation(arena="flat", seed=3).restore(last, 9)


def test_a_failed_write_stops_recording_with_one_warning(tmp_path, caplog) -> None:
    spool = TraceSpool(part_rows=2, directory=tmp_path)
    spool.write(toy_trace(2))
    # The next part's state file is the full device: its first write fails (ENOSPC).
    nxt = spool._parts[-1].name.replace("-0000.csv", "-0001.state")
    (tmp_path / nxt).symlink_to("/dev/full")
    with caplog.at_level("WARNING", logger="app.sim.history"):
        for k in range(5):
            rows = spool.write(toy_trace(7).copy(2 + k, 3 + k))
    assert spool.error is not None and str(tmp_path) in spool.error  # ours: where it failed
    assert rows[0, spool.index["x_m"]] == 6  # the rows still come back (for the plots)
    assert len([r for r in caplog.records if "recording stopped" in r.getMessage()]) == 1
    assert len(spool) == 2
    lines = spool.to_csv().splitlines()
    assert len(lines) == 1 + 2  # what was recorded stays downloadable
    spool.close()


def test_a_killed_lab_loses_no_trace_row(tmp_path) -> None:
    """SIGKILL gives no chance to flush: every row must already be with the OS."""
    import os
    import signal
    import subprocess
    import sys
    import time

    script = (
        "import sys, time\n"
        "from tests.support.toy_lab import toy_trace\n"
        "from app.sim.history import TraceSpool\n"
        f"spool = TraceSpool(directory={str(tmp_path)!r})\n"
        "trace = toy_trace(1)\n"
        "for k in range(100000):\n"
        "    spool.write(trace)\n"
        "    print(k, flush=True)\n"
        "    time.sleep(0.004)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    last = -1
    deadline = time.monotonic() + 30
    while last < 200 and time.monotonic() < deadline:
        last = int(proc.stdout.readline())
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    rows = sum(len(p.read_text().splitlines()) - 1 for p in tmp_path.glob("trace-*.csv"))
    assert rows >= last + 1  # every row written before the last one reported
    # The state of each of them too (whole float64 records).
    record = 8 * (len(toy_trace(0).columns) + 3)
    states = sum(p.stat().st_size for p in tmp_path.glob("trace-*.state"))
    assert states % record == 0 and states // record >= last + 1
