"""What the lab sends: the scene and plot rates, their bytes per simulated second, and that the
cuts (float32 plots on every second period, rounded poses, the trail in chunks) lose nothing a
page shows. The robot lab runs with its threads stopped; the test steps the simulation and
calls the publishers on a simulated clock, and counts every message viser is handed."""

from __future__ import annotations

import time
import zlib
from collections.abc import Iterator
from typing import Any

import msgspec
import numpy as np
import pytest

from app.deps import mjviser_private, viser_private
from app.scene.publisher import SCENE_HZ
from app.scene.trail import TrailDrawing
from app.server import Lab
from app.sim import pacing
from app.ui.gui import PLOT_HZ
from app.web import compact
from app.web.gate import limits

BUDGET_BYTES_PER_S = 300e3  # to each page, with the default plots


class Recorder:
    """Every message queued to viser, serialised as viser's producer does, and an estimate of
    its bytes on the wire: deflate with the gate's settings over the stream, flushed after
    each publisher call as permessage-deflate flushes after each websocket message."""

    def __init__(self) -> None:
        self.messages: list[Any] = []
        self.raw = 0
        self.wire = 0
        self._deflate = zlib.compressobj(
            limits.DEFLATE_LEVEL, zlib.DEFLATED, -limits.DEFLATE_WINDOW_BITS, 8
        )
        self._pending: list[bytes] = []

    def __call__(self, message: Any) -> None:
        self.messages.append(message)
        buffers: list[memoryview] = []
        packet = msgspec.msgpack.encode(message.as_serializable_dict(buffers))
        self._pending.append(packet + b"".join(bytes(b) for b in buffers))

    def flush(self) -> None:
        data = b"".join(self._pending)
        self._pending.clear()
        self.raw += len(data)
        if data:
            out = self._deflate.compress(data) + self._deflate.flush(zlib.Z_SYNC_FLUSH)
            self.wire += len(out) - 4  # permessage-deflate drops the flush's 00 00 ff ff

    def last(self, kind: str, key: str) -> dict[str, Any]:
        """The newest value of ``key`` sent by messages of type ``kind``, by target."""
        out: dict[str, Any] = {}
        for m in self.messages:
            if type(m).__name__ == kind and key in getattr(m, "updates", {}):
                target = getattr(m, "name", None) or getattr(m, "uuid", None)
                out[target] = m.updates[key]
        return out


@pytest.fixture(scope="module")
def driven() -> Iterator[tuple[Lab, Recorder, dict[str, float]]]:
    """The robot lab driving forward for 20 simulated seconds (10 s recorded) on a simulated
    clock; returns the lab, what it sent in the last 10 s, and the counts."""
    lab = Lab(port=0, arena="flat").start()
    assert lab.loop and lab.scene and lab.panel and lab.gui and lab.server
    for worker in (lab.panel, lab.scene, lab.loop):
        worker.stop()
    rec = Recorder()
    loop, scene, gui = lab.loop, lab.scene, lab.gui
    now, t_end, record_from = 1000.0, 20.0, 10.0
    scene_throttle, plot_throttle = pacing.Throttle(SCENE_HZ), pacing.Throttle(PLOT_HZ)
    counts = {"frames": 0, "plots": 0, "scene_ticks": 0, "plot_ticks": 0}
    next_step = now
    t0 = loop.latest.clock.sim_time
    tick = 1e-3  # the simulated clock's resolution, s
    recording = False
    while loop.latest.clock.sim_time - t0 < t_end:
        now += tick
        if not recording and loop.latest.clock.sim_time - t0 >= record_from:
            recording = True
            viser_private.websock_server(lab.server).queue_message = rec  # type: ignore[method-assign]
        if now >= next_step:
            loop._step_once()
            loop._publish(now)
            next_step += loop.dt
        if scene_throttle.due(now):
            counts["scene_ticks"] += recording
            counts["frames"] += scene.update(now) and recording
            rec.flush()
        if plot_throttle.due(now):
            counts["plot_ticks"] += recording
            counts["plots"] += gui.push_plots() and recording
            rec.flush()
    counts["sim_s"] = t_end - record_from
    try:
        yield lab, rec, counts
    finally:
        lab.stop()


def test_scene_and_plots_are_pushed_at_their_rates_per_simulated_second(driven) -> None:
    _, _, counts = driven
    # Every tick of the scene's 62 Hz clock has a new interpolated pose to show, and every
    # tick of the plots' 22 Hz clock a new row: no frame is skipped for want of news.
    assert counts["frames"] / counts["sim_s"] >= 60.0
    assert counts["frames"] == counts["scene_ticks"]
    assert counts["plots"] / counts["sim_s"] >= 20.0
    assert counts["plots"] == counts["plot_ticks"]


def test_bytes_per_simulated_second_are_within_the_budget(driven) -> None:
    _, rec, counts = driven
    per_s = rec.wire / counts["sim_s"]
    # 16 kB/s with the two default plots (the bench measures the real wire: ~40 kB/s, as the
    # scene's msgpack part is zstd-compressed first); 300 is the budget
    assert per_s <= 40e3 < BUDGET_BYTES_PER_S
    # before compression 205 kB/s (the plots were ~1.3 MB/s alone as float64 on every period)
    assert rec.raw / counts["sim_s"] <= 260e3


def test_the_pose_sent_is_the_simulations(driven) -> None:
    lab, rec, _ = driven
    scene = lab.scene
    assert scene is not None and scene._scene is not None
    snap = lab.loop.latest  # type: ignore[union-attr]
    # The last frame showed the latest snapshot at alpha 1 at the latest by now: push it.
    scene.update(snap.clock.wall_time + 10 * snap.clock.dt)
    positions = rec.last("SceneNodeUpdateMessage", "batched_positions")
    wxyzs = rec.last("SceneNodeUpdateMessage", "batched_wxyzs")
    offset = -snap.body.xpos[scene._body] if scene.follow else np.zeros(3)
    checked = 0
    for group in mjviser_private.mesh_groups(scene._scene):
        name = group.handle.name
        if group.mocap_ids is not None or not group.handle.visible:
            continue  # a hidden group (collision geoms) is not updated, nor shown
        # what the page has: the newest update sent, or (one that did not change while
        # recorded, e.g. a lid's orientation) the one before, which the handle keeps
        ids = np.asarray(group.body_ids)
        sent = np.asarray(positions.get(name, group.handle.batched_positions)).reshape(-1, 3)
        np.testing.assert_allclose(sent, snap.body.xpos[ids] + offset, atol=2e-4)
        q = np.asarray(wxyzs.get(name, group.handle.batched_wxyzs)).reshape(-1, 4)
        truth = snap.body.xquat[ids] / np.linalg.norm(snap.body.xquat[ids], axis=1, keepdims=True)
        assert np.all(np.abs(np.sum(q * truth, axis=1)) > 1 - 1e-6)  # same rotation
        checked += len(ids)
    # the robot's bodies were all compared; with the camera on the robot, the bodies that do
    # not move relative to it (all but the wheels, when it drives straight) sent nothing new
    assert checked >= 5 and 1 <= len(positions) < checked and wxyzs


def test_the_plots_sent_are_the_window_at_every_second_period(driven) -> None:
    lab, rec, _ = driven
    gui = lab.gui
    assert gui is not None
    sent = rec.last("GuiUpdateMessage", "data")
    key, rows, index, now = gui.plot_rows()
    from app.ui.gui import plot_data

    assert gui.plots  # the default plots
    for handle, names in gui.plots:
        arrays = sent[viser_private.handle_uuid(handle)]
        assert all(a.dtype == np.float32 for a in arrays)
        full = plot_data(rows, tuple(index), names, now, dt=lab.loop.dt)  # type: ignore[union-attr]
        x_full = full[0]
        # every point sent is the full-resolution window's value at its time
        slots = np.round((arrays[0] - x_full[0]) / lab.loop.dt).astype(int)  # type: ignore[union-attr]
        assert np.all(np.diff(slots) >= 1) and np.all(np.diff(slots) <= 2)
        assert slots[-1] == len(x_full) - 1 and slots[0] <= 1  # the whole window, to now
        for y_sent, y_full in zip(arrays[1:], full[1:], strict=True):
            np.testing.assert_allclose(y_sent, y_full[slots], rtol=1e-6, atol=1e-6)
        # handle.data reads back what the page shows
        for a, b in zip(handle.data, arrays, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-6, equal_nan=True)


def test_decimated_points_keep_their_values_as_the_window_slides() -> None:
    dt = 0.04
    series = np.sin(np.arange(400) * 0.3)

    def window(end: int) -> tuple[np.ndarray, ...]:
        ago = -dt * np.arange(249, -1, -1)
        return ago, series[end - 249 : end + 1]

    a = compact.decimated(window(300), 300 * dt, dt)
    b = compact.decimated(window(301), 301 * dt, dt)
    c = compact.decimated(window(302), 302 * dt, dt)
    assert a[1][-1] == series[300] and b[1][-1] == series[301]  # the newest is always there
    # the same periods carry the same values in the next windows: all but the newest
    assert np.array_equal(a[1][1:], c[1][:-1])
    assert len(a[0]) == 125 and len(b[0]) == 126
    whole = window(300)
    assert compact.decimated(whole, 300 * dt, dt, every=1) is whole


def test_the_trail_sends_only_its_newest_chunk(driven) -> None:
    lab, _, _ = driven
    trail = TrailDrawing(lab.server, "/test_trail", (0, 0, 255), chunk=8)  # type: ignore[arg-type]
    points = np.cumsum(np.ones((40, 3), np.float32) * 0.01, axis=0)
    trail.show(points[:20])
    assert trail.pushes == 3  # chunks 0, 1, 2
    before = trail.pushes
    trail.show(points[:21])
    assert trail.pushes == before + 1  # only the open chunk again
    np.testing.assert_allclose(trail.points(), points[:21])
    # the front dropped: a chunk goes once all of it is gone, and nothing else is resent
    before = trail.pushes
    trail.show(points[17:22], first=17)
    assert trail.pushes == before + 1
    np.testing.assert_allclose(trail.points(), points[17:22])
    trail.show(points[:5], key="another run")
    np.testing.assert_allclose(trail.points(), points[:5])
    trail.clear()
    assert len(trail.points()) == 0


def test_a_small_frame_that_inflates_beyond_the_byte_budget_is_cut(
    lab: Lab, caplog: pytest.LogCaptureFixture
) -> None:
    """The page's messages may be compressed (permessage-deflate is negotiated both ways):
    frames of a few hundred bytes each that inflate to more than the byte bucket can ever hold
    (BYTE_BURST) cut the client, as the same bytes uncompressed would. Each frame stays under
    the largest frame websockets accepts, so the cut is the gate's, whenever it is sent: the
    bucket refills at MAX_BYTES_PER_S, far below what the frames carry."""
    import logging

    import websockets

    from app.testing.wsclient import ViserClient, wait_for

    caplog.set_level(logging.WARNING, logger="app.web.gate")
    with ViserClient(lab.url) as page:
        page.find_gui("Speed", timeout=10)
        assert page.ws.protocol.extensions  # deflate was negotiated
        blob = "x" * (limits.MAX_FRAME_BYTES - 1000)
        for _ in range(limits.BYTE_BURST // len(blob) + 2):
            if not page._thread.is_alive():
                break
            try:
                page.send({"type": "GuiUpdateMessage", "uuid": "none", "updates": {"value": blob}})
            except websockets.exceptions.ConnectionClosed:  # the server has cut it
                break
        assert wait_for(lambda: not page._thread.is_alive(), 5.0)  # disconnected
    assert "kB a second, decompressed" in caplog.text  # cut by what it inflated to


def test_an_early_period_is_allowed_only_while_not_ahead_of_the_clock() -> None:
    dt = 0.04
    assert pacing.may_step_early(0.0, 0.0, 1.0)  # a period just ran on time
    assert pacing.may_step_early(10 * dt, 10 * dt + 0.039, 1.0)  # the next is due in 1 ms
    assert not pacing.may_step_early(11 * dt, 10 * dt + 0.001, 1.0)  # already one ahead
    assert not pacing.may_step_early(0.0, 1.0, 0.0)  # paused speed
    # an early period leaves the next ones at their times: none is due until the clock passes
    assert pacing.steps_due(11 * dt, 10 * dt + 0.001, 1.0, dt) == 0
    assert pacing.steps_due(11 * dt, 11 * dt + 0.001, 1.0, dt) == 0
    assert pacing.steps_due(11 * dt, 12 * dt + 0.001, 1.0, dt) == 1


def test_an_input_reaches_the_trace_in_the_period_it_arrives_before() -> None:
    """A SetInput runs the next period at once (the loop's thread is not started: the test
    calls its steps), and only one: the clock has to catch up before another may run."""
    from app.server import default_controller
    from app.sim.loop import SimulationLoop
    from app.sim.requests import SetInput
    from app.sim.state import SimSettings
    from tests.support.toy_lab import toy_factory

    loop = SimulationLoop(toy_factory, default_controller, SimSettings())
    try:
        loop.pacer.speed = 1e-3  # the clock barely moves: only an early period can run
        loop.pacer.anchor(time.perf_counter())
        steps = loop.latest.clock.total_steps
        loop._apply(SetInput("I4", 1.0))
        loop._respond()
        assert loop.latest.clock.total_steps == steps + 1
        count, rows = loop.plot_window.arrays()
        assert rows[-1, loop.plot_window.index["I4"]] == 1.0  # the newest row has the input
        loop._respond()  # a period ahead now: no second early period
        assert loop.latest.clock.total_steps == steps + 1
    finally:
        loop.spool.close()
