"""The timeline, saved runs and the screenshot through the lab's Python API and its websocket.

The lab runs the toy simulation of ``tests.support.toy_lab`` unless a test needs the robot's own
model (saved runs carry its fingerprint).
"""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest

from app import Lab
from app.sim import replay
from app.sim.requests import SetInput
from app.sim.timeline import REPLAY_SPEED_RANGE, SEQ_BASE, replay_row, trail_rows
from app.testing.wsclient import ViserClient, wait_for


def run_for(lab: Lab, periods: int) -> None:
    start = lab.loop.latest.clock.total_steps
    assert wait_for(lambda: lab.loop.latest.clock.total_steps >= start + periods, 10.0)


# -- pure helpers --------------------------------------------------------------------------------


def test_replay_row_follows_wall_time_at_the_speed() -> None:
    assert replay_row(10, since=100.0, now=100.0, speed=1.0, dt=0.04, last=500) == 10
    assert replay_row(10, since=100.0, now=101.0, speed=1.0, dt=0.04, last=500) == 35
    assert replay_row(10, since=100.0, now=101.0, speed=10.0, dt=0.04, last=500) == 260
    assert replay_row(10, since=100.0, now=101.0, speed=0.1, dt=0.04, last=500) == 12
    assert replay_row(10, since=100.0, now=200.0, speed=1.0, dt=0.04, last=500) == 500
    assert replay_row(10, since=100.0, now=99.0, speed=1.0, dt=0.04, last=500) == 10


def test_trail_rows_keep_a_point_per_spacing_and_depend_on_the_past_only() -> None:
    x = np.linspace(0.0, 0.1, 101)  # 1 mm apart
    xy = np.column_stack([x, np.zeros_like(x)])
    kept = trail_rows(xy, spacing=0.0095)
    assert list(kept) == list(range(0, 101, 10))
    assert list(trail_rows(xy[:55], spacing=0.0095)) == [k for k in kept if k < 55]
    xy[3] = np.nan
    assert 3 not in trail_rows(xy, spacing=0.001)


# -- scrubbing -----------------------------------------------------------------------------------


def test_scrubbing_pauses_and_shows_the_past_without_touching_the_simulation(lab: Lab) -> None:
    run_for(lab, 40)
    timeline = lab.timeline
    assert timeline.seek(lab.loop.latest.clock.sim_time - 1.0) is None
    live = lab.loop.latest
    assert not live.clock.running and timeline.view == "past"
    qpos, steps = lab.loop.sim.data.qpos.copy(), live.clock.total_steps
    rec = timeline.shown.recording
    shown = lab.gui.shown()
    assert shown.view == "past" and shown.clock.seq >= SEQ_BASE
    assert shown.clock.sim_time == pytest.approx(live.clock.sim_time - 1.0, abs=0.021)
    row = timeline.row()
    # The robot where the row has it: its pose is the row's recorded state.
    assert shown.body.qpos[0] == rec.rows[row, rec.index["x_m"]]
    assert shown.network.inputs == tuple(
        rec.rows[row, rec.index[n]] for n in ("I1", "I2", "I3", "I4", "I5")
    )
    assert shown.network.activity["H11"] == rec.rows[row, rec.index["H11"]]
    for k in range(30):  # scrub back and forth
        timeline.step(-1 if k % 2 else 3)
        lab.gui.shown()
    time.sleep(0.3)
    # The live simulation is untouched: same state, not one period run.
    assert np.array_equal(lab.loop.sim.data.qpos, qpos)
    assert lab.loop.latest.clock.total_steps == steps
    # The status, plots and trail show the row.
    assert wait_for(lambda: 'data-view="past"' in lab.gui.status.content)
    assert "rewound" in lab.gui.status.content
    key, rows, index, t = lab.gui.plot_rows()
    assert t == rec.times[timeline.row()] and rows[-1, index["time_s"]] == t
    assert len(timeline.trail()[1]) >= 1
    timeline.live()
    assert wait_for(lambda: lab.loop.latest.clock.running)
    assert timeline.view == "live" and lab.gui.shown() is lab.loop.latest


def test_play_resumes_the_live_run_and_ends_the_past_view(lab: Lab) -> None:
    run_for(lab, 20)
    assert lab.timeline.step(-5) is None
    lab.gui.ctx.submit("running", True)  # another tab presses Play
    assert wait_for(lambda: lab.loop.latest.clock.running)
    assert wait_for(lambda: lab.gui.shown().view == "live")
    assert lab.timeline.view == "live"


def test_nothing_to_rewind_right_after_a_reset(lab: Lab) -> None:
    run_for(lab, 5)
    lab.gui.ctx.submit("running", False)
    lab.gui.ctx.submit("reset", None)
    assert wait_for(lambda: lab.loop.latest.clock.run == 1 and not lab.loop.latest.clock.running)
    assert lab.timeline.step(-1) == "nothing of this run is recorded yet"
    assert lab.timeline.view == "live"


def test_a_recording_plays_at_its_speed_and_stops_at_its_end(lab: Lab) -> None:
    run_for(lab, 60)
    timeline = lab.timeline
    timeline.step(-50)
    timeline.set_speed(100.0)  # clamped
    assert timeline.speed == REPLAY_SPEED_RANGE[1]
    timeline.set_speed(2.0)
    start = timeline.row()
    timeline.play(True)
    time.sleep(0.5)
    moved = timeline.row() - start
    assert 15 <= moved <= 35  # 0.5 s at 2x = 25 periods (generous for a busy machine)
    assert "playing at 2x" in lab.gui.shown().view_note
    timeline.set_speed(10.0)
    assert wait_for(lambda: lab.gui.shown() is not None and not timeline.shown.playing, 5.0)
    assert timeline.row() == timeline.shown.recording.last


# -- branching -----------------------------------------------------------------------------------


def test_branch_from_a_row_gives_the_same_future_with_the_same_inputs(lab: Lab) -> None:
    lab.loop.submit(SetInput("I2", 1.0))  # turn: a future that changes every period
    run_for(lab, 60)
    timeline = lab.timeline
    assert timeline.step(-30) is None
    row = timeline.row()
    run = lab.loop.latest.clock.run
    assert timeline.branch() is None
    assert wait_for(
        lambda: lab.loop.latest.clock.run == run + 1 and lab.loop.latest.clock.steps >= 30, 10
    )
    lab.gui.ctx.submit("running", False)
    original = timeline.abandoned.trace
    branch = lab.loop.spool.last(1000)
    assert set(branch["run"]) == {run + 1}
    n = 25
    assert branch["time_s"][0] == pytest.approx(original["time_s"][row + 1])
    for column in ("x_m", "y_m", "yaw_rad", "H1", "H11", "M4", "ir_left_p"):
        assert np.array_equal(branch[column][:n], original[column][row + 1 : row + 1 + n]), column
    # The abandoned future is still in the traces, under the old run number.
    csv = lab.loop.spool.to_csv().splitlines()
    runs = [line.split(",", 1)[0] for line in csv[1:]]
    assert runs.count(str(run)) == len(original) and runs.count(str(run + 1)) >= 30


def test_branch_with_other_inputs_gives_another_future(lab: Lab) -> None:
    run_for(lab, 40)
    timeline = lab.timeline
    timeline.step(-20)
    row = timeline.row()
    timeline.branch()
    lab.loop.submit(SetInput("I1", 1.0))  # an obstacle on the left: the robot turns right
    run_for(lab, 20)
    original = timeline.abandoned.trace
    branch = lab.loop.spool.last(1000)
    assert not np.array_equal(branch["M6"][5:15], original["M6"][row + 6 : row + 16])


# -- through the page's websocket ----------------------------------------------------------------


def test_the_timeline_slider_buttons_and_hotkeys_work_from_a_page(lab: Lab) -> None:
    run_for(lab, 40)
    client = ViserClient(lab.url)
    try:
        slider = client.find_gui("Time (s)")
        time.sleep(0.3)
        t = lab.loop.latest.clock.sim_time - 1.2
        client.set_value(slider, t)
        assert wait_for(lambda: lab.timeline.view == "past")
        assert lab.gui.shown().clock.sim_time == pytest.approx(t, abs=0.021)
        commands = registered_commands(client)
        hotkeys = {(c["hotkey"], c["modifier"]): label for label, c in commands.items()}
        assert hotkeys[("J", None)] == "Timeline: back one period"
        assert hotkeys[("L", None)] == "Timeline: forward one period"
        assert hotkeys[("J", "shift")] == "Timeline: back one second"
        assert hotkeys[("K", None)].startswith("Timeline: play")
        assert hotkeys[("B", None)] == "Timeline: resume from here"
        assert hotkeys[("G", None)] == "Timeline: back to live"
        assert hotkeys[("P", None)].startswith("Screenshot")
        row = lab.timeline.row()
        client.send(
            {"type": "CommandTriggerMessage", "uuid": commands["Timeline: back one period"]["uuid"]}
        )
        assert wait_for(lambda: lab.timeline.row() == row - 1)
        client.send(
            {
                "type": "CommandTriggerMessage",
                "uuid": commands["Timeline: forward one second"]["uuid"],
            }
        )
        assert wait_for(lambda: lab.timeline.row() == row + 24)
        # Values a page would never send change nothing and raise nothing.
        for bad in (float("nan"), "10", None, [1, 2], 1e300):
            client.set_value(slider, bad)
        client.send({"type": "CommandTriggerMessage", "uuid": "no-such-command"})
        client.send({"type": "CommandTriggerMessage", "uuid": 5})
        time.sleep(0.3)
        assert lab.timeline.view == "past" and lab.loop.alive
        run = lab.loop.latest.clock.run
        client.set_value(client.find_gui("Resume from here"), True)
        assert wait_for(
            lambda: lab.loop.latest.clock.run == run + 1 and lab.loop.latest.clock.running
        )
        assert lab.timeline.view == "live"
    finally:
        client.close()


def registered_commands(client: ViserClient) -> dict[str, dict]:
    with client._lock:
        messages = [m for m in client.messages if m.get("type") == "RegisterCommandMessage"]
    return {m["props"]["label"]: {**m["props"], "uuid": m["uuid"]} for m in messages}


def test_a_render_the_lab_did_not_ask_for_is_dropped(lab: Lab) -> None:
    client = ViserClient(lab.url)
    try:
        time.sleep(0.3)
        client.send(
            {"type": "GetRenderResponseMessage", "payload": b"x" * 100_000, "render_uuid": "u"}
        )
        assert wait_for(lambda: lab.gate.counts.get("render the lab did not ask for", 0) == 1)
        assert lab.loop.alive and lab.server.get_clients()
    finally:
        client.close()


# -- saved runs ----------------------------------------------------------------------------------


def saved_run(tmp_path, lab: Lab, seconds: int = 40) -> tuple:
    run_for(lab, seconds)
    trace = lab.loop.spool.last(10_000)
    path = tmp_path / "run.parquet"
    size, chunks = replay.parquet_source(trace)
    data = b"".join(chunks)
    assert len(data) == size
    path.write_bytes(data)
    return trace, path


def test_a_saved_run_replays_its_recorded_poses(lab: Lab, tmp_path) -> None:
    trace, path = saved_run(tmp_path, lab)
    loaded = replay.read_run(path)
    assert loaded.meta["model"] == trace.meta["model"]
    assert np.array_equal(loaded.state, trace.state)
    lab.open_run(loaded, "run.parquet")
    assert lab.timeline.view == "replay" and not lab.loop.latest.clock.running
    rec = lab.timeline.shown.recording
    nq = lab.loop.sim.model.nq
    for row in (0, 7, len(rec) // 2, rec.last):
        lab.timeline.seek(float(rec.times[row]))
        snap = lab.gui.shown()
        assert snap.view == "replay" and snap.clock.sim_time == trace["time_s"][row]
        assert np.array_equal(snap.body.qpos, trace.state[row, 1 : 1 + nq])  # after the time
        assert snap.body.qpos[0] == trace["x_m"][row] and snap.body.qpos[1] == trace["y_m"][row]
    assert wait_for(lambda: "replay of run.parquet" in lab.gui.status.content)


def test_branch_from_a_saved_run_goes_on_as_the_recorded_run(lab: Lab, tmp_path) -> None:
    trace, path = saved_run(tmp_path, lab, seconds=60)
    lab.open_run(replay.read_run(path), "run.parquet")
    generation = lab.loop.latest.clock.generation
    row = 20
    lab.timeline.seek(float(trace["time_s"][row]))
    assert lab.timeline.branch() is None
    assert wait_for(
        lambda: lab.loop.latest.clock.generation > generation and lab.loop.latest.clock.steps > 25
    )
    lab.gui.ctx.submit("running", False)
    branch = lab.loop.spool.last(1000)
    for column in ("x_m", "y_m", "H11", "M4"):
        assert np.array_equal(branch[column][:20], trace[column][row + 1 : row + 21]), column


@pytest.mark.parametrize("kind", ["corrupt", "csv", "newer", "other model", "empty"])
def test_a_bad_saved_run_is_one_line_and_changes_nothing(lab: Lab, tmp_path, kind) -> None:
    import pyarrow.parquet as pq

    trace, path = saved_run(tmp_path, lab, seconds=10)
    if kind == "corrupt":
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])  # a download cut short
    elif kind == "csv":
        trace.to_csv(path)
    elif kind in ("newer", "other model"):
        table = pq.read_table(path)
        import json

        meta = json.loads(table.schema.metadata[b"trisphere"])
        if kind == "newer":
            meta["format"] = 99
        else:
            meta["model"]["fingerprint"] = "0123456789abcdef"
        pq.write_table(
            table.replace_schema_metadata(
                {**table.schema.metadata, b"trisphere": json.dumps(meta)}
            ),
            path,
        )
    else:
        path.write_bytes(b"")
    before = lab.loop.latest
    with pytest.raises(replay.ReplayError) as info:
        lab.open_run(replay.read_run(path, "run.parquet"), "run.parquet")
    message = str(info.value)
    assert "\n" not in message and message.startswith("run.parquet") and len(message) < 400
    assert {"corrupt": "not a", "csv": "no simulation state", "newer": "newer",
            "other model": "another model", "empty": "not a"}[kind] in message  # fmt: skip
    assert (
        lab.timeline.view == "live" and lab.loop.latest.clock.generation == before.clock.generation
    )


def test_a_bad_upload_is_a_notice_and_a_good_one_replays(lab: Lab, tmp_path) -> None:
    trace, path = saved_run(tmp_path, lab, seconds=10)
    client = ViserClient(lab.url)
    try:
        button = client.find_gui("Open a saved run (Parquet)")
        time.sleep(0.3)
        client.upload(button, "broken.parquet", b"PAR1 not really")
        assert wait_for(lambda: any("broken.parquet" in n for n in notices(client)))
        assert lab.timeline.view == "live" and lab.loop.latest.clock.running
        client.upload(button, "run.parquet", path.read_bytes())
        assert wait_for(lambda: lab.timeline.view == "replay", 10.0)
        assert lab.gui.shown().view_note.startswith("replay of run.parquet")
    finally:
        client.close()


def notices(client: ViserClient) -> list[str]:
    with client._lock:
        return [
            f"{m.get('props', {}).get('title')}: {m.get('props', {}).get('body')}"
            for m in client.messages
            if m.get("type") == "NotificationShowMessage"
        ]


def test_the_run_downloads_as_parquet_from_the_page(lab: Lab) -> None:
    run_for(lab, 20)
    client = ViserClient(lab.url)
    try:
        client.set_value(client.find_gui("Download run (Parquet)"), True)

        def started() -> list[dict]:
            with client._lock:
                return [m for m in client.messages if m.get("type") == "FileTransferStartDownload"]

        assert wait_for(lambda: bool(started()), 10.0)
        assert started()[0]["filename"] == "trisphere_run0.parquet"
        assert started()[0]["size_bytes"] > 1000
    finally:
        client.close()


# -- the command line ----------------------------------------------------------------------------


def test_replay_of_a_bad_file_is_one_line_and_exit_2(tmp_path) -> None:
    bad = tmp_path / "bad.parquet"
    bad.write_bytes(b"PAR1 this is not a parquet file")
    for path in (bad, tmp_path / "missing.parquet"):
        done = subprocess.run(
            [sys.executable, "-m", "app.cli", "replay", str(path), "--port", "0"],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert done.returncode == 2, done.stderr
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("trisphere: error: "), done.stderr
        assert path.name in lines[0]


@pytest.mark.timing
def test_resuming_after_a_scrub_runs_in_real_time_without_a_burst(lab: Lab) -> None:
    run_for(lab, 50)
    timeline = lab.timeline
    t0 = time.perf_counter()
    timeline.step(-25)
    timeline.snapshot()
    opened = time.perf_counter() - t0
    for _ in range(50):
        timeline.step(-1)
        lab.gui.shown()
    time.sleep(1.0)  # paused a second: a loop that counted it would catch up 25 periods
    steps = lab.loop.latest.clock.total_steps
    timeline.live()
    time.sleep(1.0)
    ran = lab.loop.latest.clock.total_steps - steps
    assert 20 <= ran <= 27, ran  # 25 periods in a second, not 50
    assert opened < 0.5


# -- the robot's own saved runs ------------------------------------------------------------------


@pytest.fixture(scope="module")
def robot_run(tmp_path_factory):
    """Four seconds of the robot in the corner, autonomous, saved as Parquet."""
    import robot

    sim = robot.Simulation(arena="corner")
    sim.ir_drives_inputs = True
    sim.run(4.0)
    path = tmp_path_factory.mktemp("runs") / "corner.parquet"
    sim.trace.to_parquet(path)
    return sim.trace.copy(), path


def test_a_run_s_own_network_is_read_with_the_bounds_of_every_network_file(
    robot_run, tmp_path
) -> None:
    """The network a run's metadata carries (``network_toml``) goes through neuro.files' one
    reader: more neurons than a network file may have is one line, for the lab and for
    ``robot.Simulation.from_trace`` alike."""
    import json

    import pyarrow.parquet as pq

    import neuro
    import robot
    from app import server
    from app.sim.state import SimSettings

    _, path = robot_run
    table = pq.read_table(path)
    meta = json.loads(table.schema.metadata[b"trisphere"])
    extra = "".join(f"X{i} = {{ bias = 0.1 }}\n" for i in range(neuro.files.MAX_NEURONS))
    meta["controller"]["network_toml"] += extra
    bomb = tmp_path / "bomb.parquet"
    pq.write_table(
        table.replace_schema_metadata({**table.schema.metadata, b"trisphere": json.dumps(meta)}),
        bomb,
    )
    trace = replay.read_run(bomb)
    with pytest.raises(replay.ReplayError) as info:
        replay.simulation_for(
            trace, "bomb.parquet", SimSettings(), server.default_simulation,
            server.default_controller,
        )  # fmt: skip
    assert "\n" not in str(info.value) and "at most" in str(info.value)
    with pytest.raises(ValueError, match="at most"):
        robot.Simulation.from_trace(trace)


@pytest.mark.parametrize("pose", [["x", 0, 0], [float("nan"), 0, 0], [1e300, 0, 0], 5])
def test_a_run_s_start_pose_is_checked_like_a_page_s(robot_run, tmp_path, pose) -> None:
    """The start pose in a run's metadata becomes the lab's start: a text once raised a
    ValueError past the page's handler, NaN and 1e300 were taken as they were."""
    import json

    import pyarrow.parquet as pq

    from app import server
    from app.sim.state import SimSettings

    _, path = robot_run
    table = pq.read_table(path)
    meta = json.loads(table.schema.metadata[b"trisphere"])
    meta["start_pose"] = pose
    bad = tmp_path / "pose.parquet"
    pq.write_table(
        table.replace_schema_metadata({**table.schema.metadata, b"trisphere": json.dumps(meta)}),
        bad,
    )
    with pytest.raises(replay.ReplayError) as info:
        replay.simulation_for(
            replay.read_run(bad), "pose.parquet", SimSettings(), server.default_simulation,
            server.default_controller,
        )  # fmt: skip
    message = str(info.value)
    assert "\n" not in message and message.startswith("pose.parquet: ") and "start" in message


def test_a_robot_run_replays_its_poses_bitwise_and_resumes_its_future(robot_run) -> None:
    import mujoco

    import robot
    from app.server import default_controller, default_simulation
    from app.sim.state import SimSettings

    trace, path = robot_run
    loaded = replay.read_run(path)
    sim, settings, controller = replay.simulation_for(
        loaded, path.name, SimSettings(), default_simulation, default_controller
    )
    assert settings.arena == "corner" and sim.fingerprint == trace.meta["model"]["fingerprint"]
    base = make_base_snapshot(sim)
    rec = replay.prepare(loaded, path.name, base, default_simulation, default_controller)
    k = mujoco.mj_stateSize(sim.model, mujoco.mjtState.mjSTATE_INTEGRATION)
    for row in (0, 33, 99):
        snap = rec.snapshot(row, SEQ_BASE, "", 1.0)
        assert np.array_equal(snap.body.qpos, trace.state[row, 1 : 1 + sim.model.nq])
        assert (snap.body.qpos[0], snap.body.qpos[1]) == (trace["x_m"][row], trace["y_m"][row])
        assert snap.mode == trace["mode"][row]
    # Resumed from row 40 with the recorded inputs, the run goes on as it was recorded.
    resumed = rec.simulation
    resumed.restore(loaded, 40)
    resumed.run(1.0)
    assert np.array_equal(resumed.trace.state[41:66, :k], trace.state[41:66, :k])
    assert np.array_equal(resumed.trace["x_m"][41:66], trace["x_m"][41:66])
    assert isinstance(resumed, robot.Simulation)


def make_base_snapshot(sim):
    from app.sim.loop import SimulationLoop
    from app.sim.state import SimSettings

    loop = SimulationLoop(lambda s, c: sim, lambda n: sim.controller, SimSettings())
    try:
        return loop.latest
    finally:
        loop.spool.close()


def test_replay_serves_a_good_file_and_prints_its_url(robot_run) -> None:
    _, path = robot_run
    process = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "replay", str(path), "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        # Our two lines, in this order, whatever a library may print around them.
        lines = iter(process.stdout.readline, "")
        first = next((line for line in lines if line.startswith("Trisphere lab running ")), "")
        second = next((line for line in lines if line.startswith("Replaying ")), "")
        assert first.startswith("Trisphere lab running at http://127.0.0.1:"), first
        assert second.startswith("Replaying corner.parquet (100 rows)"), second
    finally:
        process.terminate()
        process.wait(timeout=20)
    assert process.returncode == 0, process.stderr.read()


def test_a_screenshot_is_asked_of_the_page_once_and_sent_back_as_png(lab: Lab) -> None:
    import io

    import imageio.v3 as iio

    client = ViserClient(lab.url)
    try:
        button = client.find_gui("Screenshot (PNG)")
        time.sleep(0.3)
        for _ in range(20):  # a page pressing the button again and again
            client.set_value(button, True)

        def requests() -> list[dict]:
            with client._lock:
                return [m for m in client.messages if m.get("type") == "GetRenderRequestMessage"]

        assert wait_for(lambda: bool(requests()))
        time.sleep(0.5)
        (request,) = requests()  # one render at a time per page
        assert (request["width"], request["height"]) == (640, 480)  # the page's view
        image = np.zeros((request["height"], request["width"], 3), dtype=np.uint8)
        image[100:200, 100:300] = (230, 120, 30)
        jpeg = iio.imwrite("<bytes>", image, extension=".jpeg")
        client.send(
            {
                "type": "GetRenderResponseMessage",
                "payload": jpeg,
                "render_uuid": request["render_uuid"],
            }
        )

        def downloads() -> list[dict]:
            with client._lock:
                return [m for m in client.messages if m.get("type", "").startswith("FileTransfer")]

        assert wait_for(lambda: any(m["type"] == "FileTransferStartDownload" for m in downloads()))
        start = next(m for m in downloads() if m["type"] == "FileTransferStartDownload")
        assert start["filename"] == "trisphere_view.png"
        assert wait_for(lambda: any(m["type"] == "FileTransferPart" for m in downloads()))
        data = b"".join(m["content"] for m in downloads() if m["type"] == "FileTransferPart")
        png = iio.imread(io.BytesIO(data), extension=".png")
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and png.shape == image.shape
        assert np.abs(png[150, 200].astype(int) - (230, 120, 30)).max() < 12  # JPEG's error
        # A second render the lab did not ask for is dropped.
        client.send({"type": "GetRenderResponseMessage", "payload": jpeg, "render_uuid": "again"})
        assert wait_for(lambda: lab.gate.counts.get("render the lab did not ask for", 0) == 1)
    finally:
        client.close()
