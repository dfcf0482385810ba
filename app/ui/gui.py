"""The control panel: inputs, simulation controls, presets, network switches, plots, status;
and, through ``app.ui.network_editor``, the network panel and the controls that edit the network.

Callbacks run on viser's thread pool. They never touch the simulation: each one turns the new
value into a validated request (``requests.sanitize``) and queues it for the loop. The
:class:`PanelPublisher` thread shows the loop's snapshots: plots at PLOT_HZ, the status line,
the network diagram and the values the loop sets by itself (IR-driven inputs, presets) at
STATUS_HZ. Values written back by the publisher are marked so that their callbacks, which
viser runs synchronously in the writing thread, do not queue them again.
"""

from __future__ import annotations

import contextlib
import html
import logging
import math
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np
import viser

from app.deps import libc, viser_private
from app.scene.publisher import ScenePublisher
from app.sim import pacing
from app.sim.loop import SimulationLoop, Snapshot
from app.sim.presets import PRESETS
from app.sim.protocols import Panel
from app.sim.requests import (
    INPUT_NAMES,
    Control,
    ControlSpec,
    InvalidRequest,
    LoadNetwork,
    Request,
    check_upload,
    check_value,
    sanitize,
)
from app.sim.timeline import Timeline
from app.sim.worker import Worker
from app.ui.arena_editor import ArenaEditor
from app.ui.compare_panel import CompareControls, status_line
from app.ui.control_folders import (
    AboutFolder,
    ControllerFolder,
    DataFolder,
    ExperimentsFolder,
    InputsFolder,
    SimulationFolder,
    StartPoseFolder,
)
from app.ui.damage_panel import DamageFolder
from app.ui.downloads import Downloads
from app.ui.hands_panel import HandsControls
from app.ui.keys import LabKeys, hotkey_table
from app.ui.network_editor import NetworkEditor
from app.ui.plots import PlotBoard, plot_data
from app.ui.switches import InputSwitches
from app.ui.timeline_panel import TimelineControls
from app.web import compact

log = logging.getLogger(__name__)

_UNSENT = object()  # no page has sent a value for this control

# Handles whose value is an event, not a setting (viser re-sends them on every press).
BUTTONS = (viser.GuiButtonHandle, viser.GuiUploadButtonHandle, viser.GuiButtonGroupHandle)

PLOT_HZ = 22.0  # >= 20 Hz with margin, under the 25 Hz control rate: each push has a new row
NOTICE_INTERVAL_S = 5.0  # at most one "not started" notice per page in this time
STATUS_HZ = 5.0  # status text, diagram and mirrored sliders: readable, not animated

MODE_COLORS = {
    "dormant": "#7f7f7f",
    "transforming": "#e69f00",
    "wheeled": "#0072b2",
    "legged": "#009e73",
    "tipped": "#d55e00",
}


def sensor_label(name: str) -> str:
    """A rangefinder's model name as a reader says it: "ir_left" -> "left IR"."""
    words = name.replace("_", " ").split()
    if words and words[0].lower() == "ir":
        return " ".join([*words[1:], "IR"])
    return " ".join(words)


def status_html(snap: Snapshot) -> str:
    """The status line: mode, time, real-time factor, IR readings, warnings."""
    color = MODE_COLORS.get(snap.mode, "#444")
    state = "running" if snap.clock.running else "paused"
    if snap.view != "live":  # a recorded row: "replay of FILE", "rewound 3.2 s into run 1"
        state = html.escape(snap.view_note or snap.view)
    ir = " · ".join(
        f"{html.escape(sensor_label(n))} {d:.2f} m"
        if d >= 0
        else f"{html.escape(sensor_label(n))} clear"
        for n, d in zip(snap.ir.names, snap.ir.distance, strict=True)
    )
    inputs = " ".join(
        f"{n}={v:+.2f}" for n, v in zip(INPUT_NAMES, snap.network.inputs, strict=False)
    )
    lines = [
        f'<div id="lab-status" data-mode="{html.escape(snap.mode)}" '
        f'data-periods="{snap.clock.total_steps}" data-clock="{snap.clock.wall_time:.4f}" '
        f'data-late="{snap.clock.late_s:.4f}" data-view="{html.escape(snap.view)}" '
        f'data-time="{snap.clock.sim_time:.4f}" '
        f'style="font-family:sans-serif;font-size:0.85em;line-height:1.5">'
        f'<b>Mode:</b> <span id="lab-mode" style="background:{color};color:white;'
        f'padding:1px 6px;border-radius:4px">{html.escape(snap.mode)}</span> '
        f"&nbsp;<b>t</b> = {snap.clock.sim_time:.2f} s ({state})"
        f"&nbsp; <b>real-time factor</b> {snap.clock.rtf:.2f} (target {snap.clock.speed:.2f})",
        f"<br/><b>IR:</b> {ir or 'no sensors'}",
        f"<br/><b>Inputs:</b> <code>{inputs}</code>"
        + (" (I1/I2 from IR)" if snap.network.autonomous else ""),
        f"<br/><b>Controller:</b> {html.escape(snap.network.controller_name)}; arena "
        f"{html.escape(snap.settings.arena)}, wheels {html.escape(snap.settings.wheels)}, "
        f"mechanics {html.escape(snap.settings.mechanics)}",
    ]
    if snap.note:
        lines.append(f'<br/><b>Robot:</b> <span id="lab-note">{html.escape(snap.note)}</span>')
    if snap.preset.name:
        lines.append(
            f"<br/><b>Preset</b> {html.escape(PRESETS[snap.preset.name].title)}: "
            f"{html.escape(snap.preset.phase)} ({snap.preset.elapsed:.1f} / "
            f"{PRESETS[snap.preset.name].duration_s:.0f} s)"
        )
    if snap.clock.behind:
        lines.append(
            '<br/><span id="lab-warning" style="color:#b00;font-weight:bold">'
            "&#9888; The simulation cannot keep up with real time at this speed "
            f"(running at {snap.clock.rtf:.2f}x instead of {snap.clock.speed:.2f}x).</span>"
        )
    lines.append(status_line(snap))  # the second robot, if any
    lines.append("</div>")
    return "".join(lines)


class LabGui:
    """Builds the control panel and turns every change into a request for the loop."""

    def __init__(
        self,
        server: viser.ViserServer,
        loop: SimulationLoop,
        scene: ScenePublisher,
        *,
        arenas: Sequence[str],
        wheel_models: Sequence[str],
        mechanics: Sequence[str] = ("lab",),
        timeline: Timeline | None = None,
    ) -> None:
        self.server = server
        self.loop = loop
        self.scene = scene
        self.timeline = timeline if timeline is not None else Timeline(loop)
        self.gate: Any = None  # the gate in front of the server (the screenshot asks it)
        self.arenas = tuple(arenas)
        self.wheel_models = tuple(wheel_models)
        self.mechanics = tuple(mechanics)
        self._local = threading.local()
        self._accepted: dict[str, Any] = {}  # last value applied, by control uuid
        self._sent: dict[str, Any] = {}  # last value a page sent, by control uuid (event loop)
        self._forwarding = threading.RLock()  # page values reach the loop in the order read
        self._specs: dict[str, tuple[Any, ControlSpec]] = {}  # uuid -> (handle, what it takes)
        self.downloads = Downloads()
        self._told: dict[int, float] = {}  # client id -> when it was last notified
        # Scene gestures the page may make, by (gesture, owner): node names (copy on write).
        self._gestures: dict[tuple[str, str], frozenset[str]] = {}
        snap = loop.latest
        self._plotted: tuple[Any, ...] | None = None  # what the plots show (sent once)
        gui = server.gui

        self.status = gui.add_html(status_html(snap), order=0)
        tabs = gui.add_tab_group(order=1)

        with tabs.add_tab("Controls", viser.Icon.ADJUSTMENTS):
            with gui.add_folder("About this lab", expand_by_default=False):
                self.about = AboutFolder(self, gui, hotkey_table())
            with gui.add_folder("Inputs: what the network is told"):
                self.input_folder = InputsFolder(self, gui, snap)
            with gui.add_folder("Simulation"):
                self.simulation = SimulationFolder(self, gui, snap)
            self.hands = HandsControls(self)
            self.arena_editor = ArenaEditor(self)
            with gui.add_folder("Start pose", expand_by_default=False):
                self.start_pose = StartPoseFolder(self, gui, snap)
            with gui.add_folder("Paper experiments"):
                self.experiments = ExperimentsFolder(self, gui)
            with gui.add_folder("Data"):
                self.data = DataFolder(self, gui)
            with gui.add_folder("Damage", expand_by_default=False):
                self.damage = DamageFolder(self, gui, snap)

        with tabs.add_tab("Network", viser.Icon.TOPOLOGY_STAR_3):
            self.controller = ControllerFolder(self, gui, snap)
            self.editor = NetworkEditor(self, snap)

        self.timeline_controls = TimelineControls(self, self.timeline, order=0.5)
        self.plot_board = PlotBoard(self, dict(snap.network.groups))
        self.plots = self.plot_board.plots  # (chart, series) of every plot; the board's list
        self.keys = LabKeys(self)
        self.compare = CompareControls(self, order=0.6)
        # Published by the panel thread in this order, inside mirrored() (see _mirror).
        self._folders: tuple[Panel, ...] = (
            self.about,
            self.input_folder,
            self.simulation,
            self.start_pose,
            self.experiments,
            self.data,
            self.damage,
            self.controller,
        )

    @property
    def inputs(self) -> dict[str, viser.GuiSliderHandle]:
        """The sliders of I1..I5 by name (``lab.gui.inputs["I3"].value = 1.0`` from a script)."""
        return self.input_folder.inputs

    @property
    def switches(self) -> InputSwitches:
        """The switches of I3..I5 (``app.ui.switches``)."""
        return self.input_folder.switches

    def spec(self, handle: Any, kind: str, **kw: Any) -> None:
        """Register what a control accepts from a page (see :meth:`check_update`); a control
        without a spec cannot be changed from a page at all."""
        self._specs[viser_private.handle_uuid(handle)] = (
            handle,
            ControlSpec(handle.label, kind, **kw),
        )

    def accepted(self, handle: Any, value: Any) -> None:
        """Record ``value`` as the last one the lab applied to a control: a refused value
        from a page is put back to it (see :meth:`forward`)."""
        self._accepted[viser_private.handle_uuid(handle)] = value

    def forget(self, handle: Any) -> None:
        """A control that is removed takes nothing from a page any more."""
        self._specs.pop(viser_private.handle_uuid(handle), None)
        self._accepted.pop(viser_private.handle_uuid(handle), None)
        self._sent.pop(viser_private.handle_uuid(handle), None)

    def event_value(self, event: Any) -> Any:
        """The value a GUI change carries.

        viser 1.1.1's ``GuiEvent`` names the control, not the value, and runs the callback on
        its thread pool some time after the page's value was applied; by then the panel
        thread may have written the loop's own (older) value into the handle. A page's change
        therefore carries the value that page sent (recorded by :meth:`check_update` on the
        event loop, in the order the pages sent them); a change made from Python carries the
        handle's value, which this very thread has just set.
        """
        target = event.target
        if getattr(event, "client", None) is not None:
            sent = self._sent.get(viser_private.handle_uuid(target), _UNSENT)
            if sent is not _UNSENT:
                return sent
        return target.value

    def current(self, handle: Any) -> Any:
        """A control's value as the callback running in this thread sees it: the event's value
        for the control that changed (:meth:`event_value`), the handle's for the others."""
        event = getattr(self._local, "event", None)
        if event is not None and event.target is handle:
            return self.event_value(event)
        return handle.value

    def check_update(self, uuid: str, value: Any) -> Any:
        """The value a page may set on a control, checked before viser applies it or shows it
        to any other tab (the gate calls this for every GUI update a client sends).

        Raises:
            InvalidRequest: no such control, it is disabled, or the value is not acceptable.
        """
        entry = self._specs.get(uuid)
        if entry is None:
            raise InvalidRequest(f"no control {uuid!r:.40}")
        handle, spec = entry
        if handle.disabled:
            raise InvalidRequest(f"{spec.label}: disabled")
        checked = check_value(spec, value)
        self._sent[uuid] = checked
        return checked

    def check_upload(self, uuid: str, size_bytes: int) -> int:
        """The size of a file a page may send to an upload control (the gate calls this for
        every upload a client begins).

        Raises:
            InvalidRequest: no such control, it is disabled, it takes no file, or the file is
                too large for it.
        """
        entry = self._specs.get(uuid)
        if entry is None:
            raise InvalidRequest(f"no control {uuid!r:.40}")
        handle, spec = entry
        if handle.disabled:
            raise InvalidRequest(f"{spec.label}: disabled")
        return check_upload(spec, size_bytes)

    def offer(self, gesture: str, owner: str, names: Sequence[str]) -> None:
        """The scene nodes ``owner`` takes ``gesture`` ("drag", "click", "gizmo") on from a
        page, replacing those it offered before (see :meth:`check_gesture`)."""
        gestures = dict(self._gestures)
        gestures[(gesture, owner)] = frozenset(names)
        self._gestures = gestures

    def check_gesture(self, gesture: str, name: str) -> bool:
        """Whether a page may make ``gesture`` on the scene node ``name`` (the gate asks)."""
        return any(g == gesture and name in names for (g, _), names in self._gestures.items())

    @property
    def mirroring(self) -> bool:
        """Whether this thread is showing the loop's own values (see :meth:`mirrored`)."""
        return bool(getattr(self._local, "mirroring", False))

    @contextlib.contextmanager
    def mirrored(self) -> Iterator[None]:
        """Set controls to values the loop already has: their callbacks request nothing."""
        before = self.mirroring
        self._local.mirroring = True
        try:
            yield
        finally:
            self._local.mirroring = before

    def forward(
        self, control: Control, value: Callable[[], Any] | None = None
    ) -> Callable[[Any], None]:
        """A callback that validates the control's value and queues it for the loop.

        ``value``: what to request (read with :meth:`current`); by default the event's value
        (:meth:`event_value`). Callbacks run at once on viser's threads, so reading the value
        and queuing it happen under one lock: the value read last is the one queued last, and
        the page's last choice is the one the lab ends on.

        A refused value is put back to the last accepted one and a clamped value is shown
        clamped, so that no page keeps displaying a value the lab did not apply.
        """

        def callback(event: Any) -> None:
            if getattr(self._local, "mirroring", False):
                return  # the publisher showing the loop's own value; nothing to request
            target = getattr(event, "target", None)
            with self._forwarding:
                self._local.event = event
                try:
                    wanted = value() if value is not None else self.event_value(event)
                finally:
                    self._local.event = None
                request = self.submit(control, wanted, client=getattr(event, "client", None))
            if target is None or isinstance(target, BUTTONS):
                return
            key = viser_private.handle_uuid(target)
            if request is None:
                self.show(target, self._accepted.get(key, target.value))
                return
            mine = self.event_value(event)
            shown = getattr(request, "value", getattr(request, "speed", None))
            if isinstance(shown, float) and shown != mine:
                self.show(target, shown)
                mine = shown
            self._accepted[key] = mine

        return callback

    def show(self, handle: Any, value: Any) -> None:
        """Set a control's value without requesting anything from the loop."""
        with self.mirrored():
            handle.value = value

    def submit(
        self, control: Control, value: Any, client: viser.ClientHandle | None = None
    ) -> Request | None:
        """Validate a GUI value and queue it; refusals are logged and shown to the sender.

        Returns the queued request, or None if the value was refused.
        """
        view = self.loop.latest.network.view
        try:
            request = sanitize(
                control,
                value,
                arenas=self.arenas,
                wheel_models=self.wheel_models,
                mechanics=self.mechanics,
                presets=tuple(PRESETS),
                neurons=view.names,
                synapses={(s.source, s.target) for s in view.synapses},
            )
        except InvalidRequest as exc:
            log.warning("refused GUI value: %s", exc)
            if client is not None:
                client.add_notification(
                    "Value refused", str(exc), auto_close_seconds=5.0, color="red"
                )
            return None
        self.loop.submit(request)
        return request

    def queue_network(self, controller: Any, source: str) -> None:
        """Run a network read from a file (validated already) from the next period on."""
        self.loop.submit(LoadNetwork(controller, source))

    def tell_once(self, client: viser.ClientHandle, title: str, body: str) -> None:
        """A notification to one page, at most one per NOTICE_INTERVAL_S (a page pressing a
        button 200 times a second must not queue 200 notifications)."""
        now = time.monotonic()
        last = self._told.get(client.client_id, -math.inf)
        if now - last < NOTICE_INTERVAL_S:
            return
        self._told[client.client_id] = now
        while len(self._told) > 64:  # forget the oldest pages
            self._told.pop(next(iter(self._told)))
        client.add_notification(title, body, auto_close_seconds=5.0, color="yellow")

    # -- publishing ------------------------------------------------------------------------

    def shown(self) -> Snapshot:
        """The snapshot the page shows: the live one, or a recorded row (the timeline)."""
        return self.timeline.snapshot() or self.loop.latest

    def plot_rows(self) -> tuple[Any, np.ndarray, dict[str, int], float]:
        """(key, rows oldest first, their column index, the time they end at) of the plots:
        the rolling window, or the window ending at the recorded row shown; the key changes
        whenever the rows do."""
        window = self.loop.plot_window
        try:
            return self.timeline.plot_rows(window.capacity)
        except LookupError:
            count, data = window.arrays()
            return ("live", count), data, window.index, self.loop.latest.clock.sim_time

    def push_plots(self) -> bool:
        """Send the rolling window to every plot; False if nothing new."""
        key, data, index, now = self.plot_rows()
        key = (key, self.compare.plot_key(self.timeline.view == "live"))
        if key == self._plotted:
            return False
        self._plotted = key
        cols = tuple(index)
        with self.server.atomic():
            for handle, names in self.plots:
                window = plot_data(data, cols, names, now, dt=self.loop.dt)
                window = self.compare.extend(handle, names, window, self.loop.dt)
                compact.send_plot(handle, compact.decimated(window, now, self.loop.dt))
        return True

    def push_status(self) -> None:
        live = self.loop.latest
        snap = self.shown()
        self.status.content = status_html(snap)
        self._mirror(live)
        self.timeline_controls.publish(live)
        self.compare.publish(live)
        self.editor.publish(snap)
        self.hands.publish(live)
        self.arena_editor.publish(live)
        while True:
            try:
                title, body = self.loop.events.get_nowait()
            except Exception:
                break
            for client in self.server.get_clients().values():
                client.add_notification(title, body, auto_close_seconds=6.0)

    def _mirror(self, snap: Snapshot) -> None:
        """Show values the loop set by itself (sensors, presets, rebuilds, a network file) in
        the controls."""
        with self.mirrored():
            for folder in self._folders:
                folder.publish(snap)


class PanelPublisher(Worker):
    """Thread that refreshes plots at PLOT_HZ and the status and diagram at STATUS_HZ."""

    thread_name = "trisphere-panel"

    def __init__(self, gui: LabGui, *, plot_hz: float = PLOT_HZ, status_hz: float = STATUS_HZ):
        super().__init__()
        self.gui = gui
        self.plot_hz = plot_hz
        self.status_hz = status_hz
        self.plot_updates = pacing.RateMeter()

    def _main(self) -> None:
        plots, status = pacing.Throttle(self.plot_hz), pacing.Throttle(self.status_hz)
        trim = pacing.Throttle(1.0 / libc.TRIM_INTERVAL_S)
        while not self._stop.is_set():
            now = time.perf_counter()
            try:
                if self.gui.plot_board.apply():
                    self.gui._plotted = None  # plots added, removed or changed: send all
                if plots.due(now) and self.gui.push_plots():
                    self.plot_updates.add(now)
                if status.due(now):
                    self.gui.push_status()
                if trim.due(now):
                    libc.release_free_memory()
                self.gui.keys.poll()
            except Exception:
                log.exception("panel update failed")
            wait = min(plots.wait_time(time.perf_counter()), status.wait_time(time.perf_counter()))
            wait = min(wait, self.gui.keys.wait_time())  # an arrow key's obstacle lifts on time
            self._stop.wait(max(wait, 0.001))
