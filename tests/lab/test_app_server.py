"""The lab server without a browser: GUI handles driven from Python, and a websocket client
that speaks viser's protocol as the web page does.

The lab runs on a free port with the toy simulation of ``tests.support.toy_lab`` and the real
neural controller; each test observes the simulation respond.
"""

from __future__ import annotations

import os
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest
import viser

from app import Lab
from app.deps import viser_private
from app.sim.rebuilds import REBUILD_INTERVAL_S
from app.sim.state import Snapshot
from app.testing.wsclient import ViserClient, wait_for
from tests.support.paths import ROOT
from tests.support.toy_lab import ToySimulation, make_lab, toy_factory


def body_angles(lab: Lab, body: str, seconds: float) -> np.ndarray:
    """Rotation angle of a body relative to the robot's shell, sampled from the snapshots."""
    model = lab.loop.sim.model
    import mujoco

    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
    angles, seen = [], -1
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        snap = lab.loop.latest
        if snap.clock.seq != seen:
            seen = snap.clock.seq
            q = np.zeros(4)
            parent = model.body_parentid[bid]
            mujoco.mju_mulQuat(q, mujoco_neg(snap.body.xquat[parent]), snap.body.xquat[bid])
            angles.append(2 * np.arctan2(np.linalg.norm(q[1:]), q[0]))
        time.sleep(0.01)
    return np.array(angles)


def mujoco_neg(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def test_lab_runs_in_real_time_and_publishes(lab: Lab) -> None:
    time.sleep(2.5)
    snap = lab.loop.latest
    assert snap.clock.running and snap.mode == "wheeled"
    assert snap.clock.sim_time == pytest.approx(2.5, abs=0.3)
    rates = lab.rates()
    assert rates["rtf"] == pytest.approx(1.0, abs=0.1)
    assert rates["scene_hz"] >= 28.0
    assert rates["plot_hz"] >= 10.0
    assert lab.address == f"http://127.0.0.1:{lab.port}"
    assert lab.url == f"{lab.address}/?token={lab.token}" and len(lab.token) >= 32


def test_setting_i3_makes_the_legs_oscillate(lab: Lab) -> None:
    still = body_angles(lab, "leg", 1.5)
    lab.gui.inputs["I3"].value = 1.0
    assert wait_for(lambda: lab.loop.latest.mode == "legged")
    time.sleep(1.0)
    swinging = body_angles(lab, "leg", 2.5)
    assert np.ptp(swinging) > 5 * max(np.ptp(still), 1e-3)
    _, rows = lab.loop.plot_window.arrays()
    m3 = rows[-60:, lab.loop.plot_window.index["M3"]]
    assert max(m3) > 0.5 and min(m3) < -0.5  # the CPG drives the leg motor both ways


def test_setting_i4_makes_the_robot_dormant(lab: Lab) -> None:
    lab.gui.inputs["I4"].value = 1.0
    assert wait_for(lambda: lab.loop.latest.mode == "dormant")
    assert wait_for(
        lambda: lab.loop.latest.network.activity.get("M7", 0) > 0.9
    )  # body joint closes


def test_autonomous_mode_shows_sensor_values_in_disabled_sliders(lab: Lab) -> None:
    lab.gui.input_folder.autonomous.value = True
    assert wait_for(lambda: lab.loop.latest.network.autonomous)
    assert wait_for(lambda: lab.gui.inputs["I1"].disabled and lab.gui.inputs["I2"].disabled)
    # The toy's IR sees nothing on the flat floor: I = 2p - 1 = -1.
    assert wait_for(lambda: lab.gui.inputs["I1"].value == -1.0)
    lab.gui.inputs["I1"].value = 0.7  # a request to move a driven slider changes nothing
    time.sleep(0.3)
    assert lab.loop.latest.network.inputs[0] == -1.0
    lab.gui.input_folder.autonomous.value = False
    assert wait_for(lambda: not lab.gui.inputs["I1"].disabled)
    # Manual control resumes from the sensor values the sliders showed.
    assert lab.loop.latest.network.inputs[:2] == (-1.0, -1.0)


def test_preset_runs_its_schedule() -> None:
    lab = make_lab()
    try:
        lab.gui.simulation.speed.value = 4.0
        lab.gui.ctx.submit("preset", "fig3")
        assert wait_for(lambda: lab.loop.latest.preset.name == "fig3")
        seen: dict[str, Snapshot] = {}
        deadline = time.monotonic() + 12.0
        while time.monotonic() < deadline and lab.loop.latest.preset.name == "fig3":
            snap = lab.loop.latest
            seen.setdefault(snap.preset.phase, snap)
            time.sleep(0.05)
        assert list(seen) == [
            "wheels forward",
            "legs, sidestep right",
            "legs, sidestep left",
            "back to wheels",
        ]
        assert seen["legs, sidestep left"].network.inputs[2:] == (1.0, 0.0, 1.0)
        assert seen["legs, sidestep left"].mode == "legged"
        # The sliders follow the schedule.
        assert wait_for(lambda: lab.loop.latest.preset.name is None, 6.0)
        assert lab.gui.inputs["I3"].value == 0.0
    finally:
        lab.stop()


def test_moving_an_input_by_hand_stops_a_preset(lab: Lab) -> None:
    lab.gui.ctx.submit("preset", "fig4c")
    assert wait_for(lambda: lab.loop.latest.preset.name == "fig4c")
    time.sleep(0.5)
    lab.loop.submit(__import__("app.sim.requests", fromlist=["SetInput"]).SetInput("I3", 0.0))
    assert wait_for(lambda: lab.loop.latest.preset.name is None)
    assert wait_for(lambda: lab.loop.latest.mode == "wheeled")


def test_pause_step_reset_and_speed(lab: Lab) -> None:
    lab.gui.ctx.submit("running", False)
    assert wait_for(lambda: not lab.loop.latest.clock.running)
    t = lab.loop.latest.clock.sim_time
    time.sleep(0.3)
    assert lab.loop.latest.clock.sim_time == t
    lab.gui.ctx.submit("step", None)
    assert wait_for(lambda: lab.loop.latest.clock.sim_time == pytest.approx(t + 0.04))
    assert wait_for(lambda: lab.gui.simulation.play.label == "Play")
    lab.gui.ctx.submit("reset", None)
    assert wait_for(lambda: lab.loop.latest.clock.sim_time == 0.0)
    lab.gui.ctx.submit("speed", 2.0)
    lab.gui.ctx.submit("running", True)
    time.sleep(2.5)
    assert lab.loop.latest.clock.rtf == pytest.approx(2.0, abs=0.15)


def test_network_switches_replace_the_controller(lab: Lab) -> None:
    lab.gui.controller.remove["CPG"].value = True
    assert wait_for(lambda: "CPG" in lab.loop.latest.network.controller_name)
    assert "H11" not in lab.loop.latest.network.activity
    assert "CPG" not in lab.loop.latest.network.groups
    # The dropdown offers neuro.KINDS by their labels, and the status names each once.
    labels = ("network", "network without MRC memory", "Braitenberg")
    assert lab.gui.controller.kind.options == labels
    lab.gui.controller.kind.value = "Braitenberg"
    assert wait_for(lambda: lab.loop.latest.network.controller_name == "Braitenberg")
    assert lab.loop.latest.settings.network.kind == "braitenberg"
    lab.gui.controller.remove["CPG"].value = False
    lab.gui.controller.kind.value = "network without MRC memory"
    assert wait_for(lambda: lab.loop.latest.network.controller_name == "network without MRC memory")
    assert wait_for(lambda: "Controller:</b> network without MRC memory;" in lab.gui.status.content)
    assert lab.gui.status.content.count("MRC") == 1
    mrc = {(s, t) for s, t, _ in lab.loop.latest.network.connections if {s, t} <= {"H1", "H2"}}
    assert not mrc
    assert "H11" in lab.loop.latest.network.activity


def test_arena_change_rebuilds_model_and_scene(lab: Lab) -> None:
    ngeom = lab.loop.sim.model.ngeom
    generation = lab.loop.latest.clock.generation
    lab.gui.simulation.arena.value = "corner"
    assert wait_for(lambda: lab.loop.latest.clock.generation > generation)
    assert lab.loop.sim.model.ngeom == ngeom + 2
    assert wait_for(lambda: lab.scene._generation == lab.loop.latest.clock.generation)


def test_divergence_resets_to_a_safe_state_and_keeps_traces() -> None:
    sims: list[ToySimulation] = []

    def factory(settings, controller):
        sim = toy_factory(settings, controller)
        if not sims:
            sim.diverge_at = 1.0
        sims.append(sim)
        return sim

    lab = make_lab(make_simulation=factory)
    try:
        assert wait_for(lambda: lab.loop.latest.clock.run == 1, 4.0)
        rows = len(lab.loop.spool)
        assert rows >= 20  # the second before the divergence is still in the log
        diverged = lab.loop.spool.to_csv().splitlines()[1 : rows + 1]
        assert all("nan" not in line.lower().split(",")[3] for line in diverged)  # x_m
        assert wait_for(lambda: lab.loop.latest.clock.sim_time > 0.3)
        assert np.all(np.isfinite(lab.loop.latest.body.xpos))
        assert any("diverged" in body for _, body in lab.loop.notices)
    finally:
        lab.stop()


def test_share_tunnel_is_refused_on_the_server(lab: Lab) -> None:
    assert lab.server.request_share_url() is None
    assert viser_private.share_tunnel(lab.server) is None


def test_csv_download_is_the_simulation_s_trace(lab: Lab, tmp_path) -> None:
    import robot
    from app.sim.history import lab_columns

    time.sleep(0.5)
    lab.gui.ctx.submit("reset", None)
    assert wait_for(lambda: lab.loop.latest.clock.run == 1 and lab.loop.latest.clock.steps > 10)
    path = tmp_path / "download.csv"
    path.write_text(lab.loop.spool.to_csv())
    trace = robot.Trace.load(path)
    assert trace.columns == lab_columns()  # the trace schema over every lab neuron
    assert len(trace) > 20 and set(trace["run"]) == {0, 1}  # the lab's run counter
    assert np.all(np.diff(trace["time_s"][trace["run"] == 1]) > 0)
    # What the toy simulation recorded, and NaN where it has nothing (no legs, lid, wheels).
    assert np.isfinite(trace.values("x_m", "I1", "H1", "M7", "ir_left_p")).all()
    assert np.isnan(trace["leg_M5_rad"]).all()
    # The plots are fed the same rows; the simulation keeps at most the period in progress.
    _, window = lab.loop.plot_window.arrays()
    assert lab.loop.plot_window.columns == trace.columns
    assert window[-1, trace.index["time_s"]] >= trace["time_s"][-1]
    assert len(lab.loop.sim.trace) <= 1


def test_the_lab_s_seed_reaches_its_simulations_and_equal_seeds_give_equal_runs() -> None:
    """``Lab(seed=)`` (``serve --seed``) seeds every simulation the lab builds: two
    simulations from the lab's settings with the seed run alike, another seed's IR noise
    differs."""
    import robot
    from app.server import Lab, default_controller, default_simulation

    with pytest.raises(ValueError, match="seed"):
        Lab(port=0, seed=-1)
    settings = Lab(port=0, arena="corner", seed=7)._settings
    assert settings.seed == 7
    runs = []
    for s in (settings, settings, replace(settings, seed=8)):
        sim = default_simulation(s, default_controller(s.network))
        assert isinstance(sim, robot.Simulation) and sim.seed == s.seed
        sim.ir_drives_inputs = True
        sim.run(2.0)
        runs.append(sim.trace.state.copy())
    assert np.array_equal(runs[0], runs[1]) and not np.array_equal(runs[0], runs[2])


def test_stop_leaves_no_threads_and_frees_the_port() -> None:
    before = set(threading.enumerate())
    lab = make_lab()
    port = lab.port
    time.sleep(0.5)
    lab.stop()  # how quickly: test_stop_is_quick_with_pages_connected
    assert wait_for(lambda: not (set(threading.enumerate()) - before), 3.0), (
        set(threading.enumerate()) - before
    )
    with socket.socket() as s:
        s.bind(("127.0.0.1", port))


# -- as a browser would: the websocket protocol (app.testing.wsclient) -----------------------------


def test_websocket_gui_change_drives_the_robot_and_syncs_other_tabs(lab: Lab) -> None:
    first, second = ViserClient(lab.url), ViserClient(lab.url)
    try:
        label = lab.gui.switches.boxes["I3"].label
        uuid = first.find_gui(label)
        assert second.find_gui(label) == uuid
        time.sleep(0.3)
        first.set_value(uuid, True)
        assert wait_for(lambda: lab.loop.latest.mode == "legged")
        assert wait_for(lambda: {"value": True} in second.updates_for(uuid))
        # A tab that goes away disturbs nothing.
        first.close()
        time.sleep(0.5)
        assert lab.loop.alive and lab.loop.latest.mode == "legged"
        second.set_value(uuid, False)
        assert wait_for(lambda: lab.loop.latest.mode == "wheeled")
    finally:
        second.close()


@pytest.mark.timing
def test_a_slow_simulation_is_reported_as_behind() -> None:
    class Slow(ToySimulation):
        def step(self):  # 60 ms of wall time per 40 ms control period
            time.sleep(0.06)
            return super().step()

    lab = make_lab(make_simulation=lambda s, c: Slow(s.arena, c, s.posture, s.pose))
    try:
        assert wait_for(lambda: lab.loop.latest.clock.behind, 6.0)
        assert 0.3 < lab.loop.latest.clock.rtf < 0.85  # 40 ms simulated per 60+ ms of wall time
        assert wait_for(lambda: "cannot keep up" in lab.gui.status.content)
    finally:
        lab.stop()


def test_csv_download_from_the_page(lab: Lab) -> None:
    client = ViserClient(lab.url)
    try:
        uuid = client.find_gui("Download traces (CSV)")
        time.sleep(0.5)
        client.set_value(uuid, True)  # a button press, as the page sends it

        def transfers() -> list[dict]:
            with client._lock:
                return [m for m in client.messages if m.get("type", "").startswith("FileTransfer")]

        assert wait_for(lambda: any(m["type"] == "FileTransferStartDownload" for m in transfers()))
        start = next(m for m in transfers() if m["type"] == "FileTransferStartDownload")
        assert start["filename"] == "trisphere_traces.csv"
        assert start["mime_type"] == "text/csv"
        assert start["size_bytes"] > 1000
    finally:
        client.close()


@pytest.mark.timing
def test_stop_is_quick_with_pages_connected() -> None:
    lab = make_lab()
    clients = [ViserClient(lab.url) for _ in range(3)]
    time.sleep(0.5)
    t0 = time.monotonic()
    lab.stop()
    assert time.monotonic() - t0 < 2.0
    for c in clients:
        c.close()


def test_a_simulation_that_keeps_failing_pauses_the_lab() -> None:
    class Broken(ToySimulation):
        def step(self):
            raise RuntimeError("broken model")

    lab = make_lab(make_simulation=lambda s, c: Broken(s.arena, c, s.posture, s.pose))
    try:
        assert wait_for(lambda: not lab.loop.latest.clock.running, 3.0)
        runs = lab.loop.latest.clock.run
        time.sleep(0.5)
        assert lab.loop.latest.clock.run == runs  # not resetting over and over
        assert any("paused" in body for _, body in lab.loop.notices)
        assert lab.loop.alive
    finally:
        lab.stop()


@pytest.mark.timing
def test_many_pages_coming_and_going_while_others_spam_sliders(lab: Lab) -> None:
    spammers = [ViserClient(lab.url) for _ in range(5)]
    uuids = [spammers[0].find_gui(lab.gui.inputs[name].label) for name in ("I1", "I2")]
    stop = threading.Event()
    errors: list[BaseException] = []

    def spam(client: ViserClient, k: int) -> None:
        rng = np.random.default_rng(k)
        try:
            while not stop.is_set():
                client.set_value(uuids[k % 2], float(rng.uniform(-1, 1)))
                time.sleep(0.01)
        except BaseException as exc:  # reported by the assertion below
            errors.append(exc)

    def churn() -> None:
        try:
            for _ in range(20):
                c = ViserClient(lab.url)
                time.sleep(0.05)
                c.close()
        except BaseException as exc:
            errors.append(exc)

    t_sim, t_wall = lab.loop.latest.clock.sim_time, time.monotonic()
    threads = [threading.Thread(target=spam, args=(c, k)) for k, c in enumerate(spammers)]
    threads.append(threading.Thread(target=churn))
    for t in threads:
        t.start()
    threads[-1].join(30.0)
    stop.set()
    for t in threads:
        t.join(5.0)
    rtf = (lab.loop.latest.clock.sim_time - t_sim) / (time.monotonic() - t_wall)
    for c in spammers:
        c.close()
    assert not errors
    assert lab.loop.alive
    assert rtf == pytest.approx(1.0, abs=0.15)
    # The lab still answers a new page.
    late = ViserClient(lab.url)
    try:
        uuid = late.find_gui(lab.gui.switches.boxes["I3"].label)
        late.set_value(uuid, True)
        assert wait_for(lambda: lab.loop.latest.mode == "legged")
    finally:
        late.close()


@pytest.mark.timing
def test_serve_prints_its_url_and_stops_on_sigterm() -> None:
    import re
    import signal
    import subprocess
    import sys
    import urllib.error
    import urllib.request

    root = ROOT
    # serve, telling when it freezes the started lab out of the garbage collector.
    script = (
        "import gc, app.server as s\n"
        "freeze = s.freeze_long_lived\n"
        "s.freeze_long_lived = lambda: (freeze(), print('frozen', gc.get_freeze_count()))\n"
        "s.serve(port=0)\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", script],
        cwd=root,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        url = None
        deadline = time.monotonic() + 60.0
        assert proc.stdout is not None
        frozen = 0
        while time.monotonic() < deadline and url is None:
            line = proc.stdout.readline()
            if line.startswith("frozen "):
                frozen = int(line.split()[1])
            match = re.search(
                r"Trisphere lab running at (http://127\.0\.0\.1:(\d+)/\?token=[\w-]{32,})", line
            )
            if match:
                url, port = match.group(1), int(match.group(2))
        assert url is not None, "serve() did not print its URL"
        assert frozen > 100_000  # the started lab's objects (about 180,000), before the URL
        # A browser keeps the cookie the page's redirect sets (the token leaves the address).
        browser = urllib.request.build_opener(urllib.request.HTTPCookieProcessor())
        with browser.open(url, timeout=10) as response:
            assert response.status == 200 and "token" not in response.url
        with pytest.raises(urllib.error.HTTPError) as refused:
            urllib.request.urlopen(url.split("?")[0], timeout=10)
        assert refused.value.code == 403
        refused.value.close()  # its open response would hold the connection through the stop
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=10.0) == 0
        assert time.monotonic() - t0 < 5.0
        with socket.socket() as s:
            # As a restarted server binds (asyncio sets SO_REUSEADDR): connections the server
            # closed may linger in TIME_WAIT, but nothing may listen on the port any more.
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            s.bind(("127.0.0.1", port))
            s.listen()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_only_the_page_is_served(lab: Lab) -> None:
    import http.client

    def get(path: str) -> int:
        conn = http.client.HTTPConnection("127.0.0.1", lab.port, timeout=5)
        try:
            conn.request("GET", f"{path}?token={lab.token}")
            response = conn.getresponse()
            response.read()
            return response.status
        finally:
            conn.close()

    assert get("/") == 302  # to the page without the token (tests/lab/test_app_gate.py)
    for path in (
        "/../../etc/passwd",
        "/%2e%2e/%2e%2e/etc/passwd",
        "/app/server.py",
        "/assets/../../../../pyproject.toml",
    ):
        assert get(path) == 404, path


@pytest.mark.timing
def test_an_arena_flood_builds_only_the_latest_choice(lab: Lab) -> None:
    """100 arena changes per second used to queue 100 model builds a second (the simulation
    froze for 23 s); now the latest choice is built at most every REBUILD_INTERVAL_S, on a
    thread of its own, while the running simulation keeps real time."""
    client = ViserClient(lab.url, keep=False)
    try:
        arena = client.find_gui("Arena")
        time.sleep(0.5)
        generation, steps0, wall0 = (
            lab.loop._generation,
            lab.loop.latest.clock.total_steps,
            time.monotonic(),
        )
        end = wall0 + 3.0
        k = 0
        while time.monotonic() < end:
            client.set_value(arena, ("corner", "flat")[k % 2])
            k += 1
            time.sleep(0.01)
        client.set_value(arena, "corner")
        assert wait_for(lambda: lab.loop.latest.settings.arena == "corner", 3.0)
        elapsed = time.monotonic() - wall0
        builds = lab.loop._generation - generation
        assert k >= 200
        assert 2 <= builds <= elapsed / REBUILD_INTERVAL_S + 2
        simulated = (lab.loop.latest.clock.total_steps - steps0) * lab.loop.dt
        # Measured 1.009 with 7 builds in 3.3 s: a new run continues the lab's clock.
        assert simulated / elapsed == pytest.approx(1.0, abs=0.05)
    finally:
        client.close()


def test_open_in_browser_keeps_the_token_off_the_command_line(monkeypatch) -> None:
    import os
    import stat

    from app import server

    opened: list[str] = []
    monkeypatch.setattr(server.webbrowser, "open", opened.append)
    path = server.open_in_browser("http://127.0.0.1:8080/?token=secret")
    try:
        assert opened == [f"file://{path}"] and "secret" not in opened[0]
        assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
        with open(path) as f:
            assert "url=http://127.0.0.1:8080/?token=secret" in f.read()
    finally:
        os.unlink(path)


def test_a_controller_chosen_while_a_model_builds_is_kept() -> None:
    from app.sim.requests import Rebuild, SetNetwork

    def slow(settings, controller):
        time.sleep(0.3)  # a model that takes a while to build, on the builder thread
        return toy_factory(settings, controller)

    lab = make_lab(make_simulation=slow)
    try:
        lab.loop.submit(Rebuild(arena="corner"))
        time.sleep(0.1)
        lab.loop.submit(SetNetwork("braitenberg"))
        assert wait_for(lambda: lab.loop.latest.settings.arena == "corner", 3.0)
        assert lab.loop.latest.settings.network.kind == "braitenberg"
        assert "Braitenberg" in lab.loop.latest.network.controller_name
    finally:
        lab.stop()


def test_the_lab_s_threads_wake_viser_s_event_loop_only_from_that_loop(lab: Lab, monkeypatch):
    """asyncio.Event.set belongs to the event loop's thread: set from the scene thread while the
    loop adds a waiter, it fails with "deque mutated during iteration" and loses the update.
    Every set of a message buffer's event must run on the buffer's own loop."""
    import asyncio

    sets: list[tuple[object, object]] = []
    real_set = asyncio.Event.set

    def spy(event: asyncio.Event) -> None:
        sets.append((event, asyncio._get_running_loop()))
        real_set(event)

    with ViserClient(lab.url) as client:
        client.find_gui("Speed")
        monkeypatch.setattr(asyncio.Event, "set", spy)
        for i in range(20):  # this (main) thread writes too, as a script does
            lab.gui.status.content = f"<b>{i}</b>"
            time.sleep(0.02)
        monkeypatch.undo()
        buffers = [viser_private.websock_server(lab.server).get_message_buffer()]
        for handle in lab.server.get_clients().values():
            buffers.append(viser_private.client_connection(handle).get_message_buffer())
    owner = {}
    for buffer in buffers:
        owner[id(buffer.message_event)] = owner[id(buffer.flush_event)] = buffer.event_loop
    woken = [(e, running) for e, running in sets if id(e) in owner]
    assert len(woken) > 20  # the scene thread and this one queued messages all along
    off_loop = [running for e, running in woken if running is not owner[id(e)]]
    assert not off_loop, f"{len(off_loop)} of {len(woken)} sets ran outside the event loop"


def _page(lab: Lab) -> viser.ClientHandle:
    assert wait_for(lambda: len(lab.server.get_clients()) == 1)
    return next(iter(lab.server.get_clients().values()))


LAST = ("friction", "lab")  # the page's last choice of wheels and mechanics


def _model(loop: object) -> tuple[str, str]:
    settings = loop.latest.settings
    return settings.wheels, settings.mechanics


def _stays(condition: Callable[[], bool], hold_s: float, timeout_s: float) -> bool:
    """Whether ``condition`` becomes true and then holds for ``hold_s`` within ``timeout_s``
    (a hold longer than the loop's REBUILD_INTERVAL_S outlasts a rebuild still on its way)."""
    end, since = time.monotonic() + timeout_s, None
    while time.monotonic() < end:
        now = time.monotonic()
        if not condition():
            since = None
        elif since is None:
            since = now
        elif now - since >= hold_s:
            return True
        time.sleep(0.02)
    return False


def _settled_model(loop: object) -> tuple[str, str] | None:
    """The wheels and mechanics the lab runs once no rebuild waits or is being built (None
    until then: a snapshot taken mid-rebuild shows the model that is being replaced)."""
    snap = loop.latest
    return None if snap.rebuilding else (snap.settings.wheels, snap.settings.mechanics)


def test_a_page_s_change_is_the_value_it_sent_not_what_the_panel_wrote_since(lab: Lab) -> None:
    """viser runs a callback on its thread pool after it applied the page's value; if the panel
    thread shows the loop's older value in between, the callback must still queue the page's."""
    import neuro

    gui = lab.gui
    kind = gui.controller.kind
    with ViserClient(lab.url) as client:
        client.find_gui("Speed")
        page = _page(lab)
        lab.panel.stop()  # this test plays the panel thread's part itself
        before = kind.value
        chosen = neuro.KINDS["braitenberg"]
        assert before != chosen
        # The page's choice passes the gate and viser applies it; before the callback runs,
        # the panel thread puts the loop's (older) choice back into the dropdown.
        assert gui.controls.check_update(viser_private.handle_uuid(kind), chosen) == chosen
        gui.ctx.show(kind, before)
        gui.ctx.forward("network", gui.controller.value)(viser.GuiEvent(page, page.client_id, kind))
        assert wait_for(lambda: lab.loop.latest.settings.network.kind == "braitenberg", 3.0)


@pytest.mark.timing
def test_alternating_wheels_and_mechanics_ends_on_the_last_choice() -> None:
    """A page flips the wheel model and the mechanics 50 times a second and stops on
    friction/lab; with the panel mirroring the loop's settings into the dropdowns 1000 times a
    second (the widest window for the race), every trial ends on the page's last choice."""
    for trial in range(4):
        lab = make_lab(
            wheel_models=("friction", "rollers"),
            mechanics_models=("lab", "paper"),
            status_hz=1000.0,
        )
        try:
            with ViserClient(lab.url, keep=False) as client:
                wheels, mechanics = client.find_gui("Wheel model"), client.find_gui("Mechanics")
                time.sleep(0.3)
                end, k = time.monotonic() + 2.0, 0
                while time.monotonic() < end:
                    client.set_value(wheels, ("rollers", "friction")[k % 2])
                    client.set_value(mechanics, ("paper", "lab")[k % 2])
                    k += 1
                    time.sleep(0.02)
                client.set_value(wheels, "friction")
                client.set_value(mechanics, "lab")

                ran = lab.loop
                hold = REBUILD_INTERVAL_S + 0.5
                settled = _stays(lambda r=ran: _settled_model(r) == LAST, hold, 10.0)
                assert settled, (trial, _model(ran))
                assert lab.gui.simulation.wheels.value == "friction"
        finally:
            lab.stop()


@pytest.mark.timing
def test_a_lab_on_a_fresh_machine_runs_in_real_time_from_its_start(tmp_path) -> None:
    """On a fresh machine numba has no cache and compiles the period's kernels (about 12 s):
    the lab does that while it starts, not with its clock running (it showed t = 0 for 10 s)."""
    import subprocess
    import sys

    script = (
        "import time\n"
        "from app import Lab\n"
        "lab = Lab(port=0).start()\n"
        "time.sleep(2.0)\n"
        "print(lab.loop.latest.clock.sim_time)\n"
        "lab.stop()\n"
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}  # an empty cache: nothing compiled
    out = subprocess.run([sys.executable, "-c", script], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=600, check=True)  # fmt: skip
    assert float(out.stdout.split()[-1]) == pytest.approx(2.0, abs=0.3)
    assert any(tmp_path.rglob("*.nbi"))  # it did compile, into the empty cache
