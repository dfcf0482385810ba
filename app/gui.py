"""The control panel: inputs, simulation controls, presets, network switches, plots, status;
and, through ``app.editor``, the network panel and the controls that edit the network.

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

import neuro
from app import memory, pacing, viser_private, wire
from app.arena_editor import ArenaEditor
from app.compare_gui import CompareControls, status_line
from app.downloads import Downloads
from app.editor import NetworkEditor
from app.hands_gui import HandsControls
from app.keys import LabKeys, hotkey_table
from app.loop import SimulationLoop, Snapshot
from app.plots import PlotBoard, plot_data
from app.presets import PRESETS
from app.requests import (
    INPUT_NAMES,
    INPUT_RANGES,
    NETWORK_MODULES,
    POSE_RANGE_M,
    SPEED_RANGE,
    START_POSTURES,
    ControlSpec,
    InvalidRequest,
    LoadNetwork,
    Request,
    SetNetwork,
    check_upload,
    check_value,
    sanitize,
)
from app.scene import ScenePublisher
from app.switches import SWITCHED, InputSwitches
from app.timeline import Timeline
from app.timeline_gui import TimelineControls
from app.worker import Worker

log = logging.getLogger(__name__)

# Handles whose value is an event, not a setting (viser re-sends them on every press).
BUTTONS = (viser.GuiButtonHandle, viser.GuiUploadButtonHandle, viser.GuiButtonGroupHandle)

PLOT_HZ = 22.0  # >= 20 Hz with margin, under the 25 Hz control rate: each push has a new row
NOTICE_INTERVAL_S = 5.0  # at most one "not started" notice per page in this time
STATUS_HZ = 5.0  # status text, diagram and mirrored sliders: readable, not animated

# Inputs: (paper name, label, range, marks, hint). The hints explain each input in plain words.
INPUT_CONTROLS: dict[str, tuple[str, tuple[float, float], tuple[tuple[float, str], ...], str]] = {
    "I1": (
        "I1 left IR",
        (-1.0, 1.0),
        ((-1.0, "clear"), (1.0, "obstacle")),
        "Paper's input I1: the left infrared sensor. -1 = nothing ahead on the left, "
        "+1 = obstacle very close. An obstacle on the left makes the robot turn right.",
    ),
    "I2": (
        "I2 right IR",
        (-1.0, 1.0),
        ((-1.0, "clear"), (1.0, "obstacle")),
        "Paper's input I2: the right infrared sensor. -1 = nothing ahead on the right, "
        "+1 = obstacle very close. Both at +1 drive the robot backwards.",
    ),
    "I3": (
        "I3 wheels/legs",
        (0.0, 1.0),
        ((0.0, "wheels"), (1.0, "legs")),
        "Paper's input I3: 0 = drive on the omnidirectional wheels, 1 = walk with the legs "
        "(the oscillator makes the front legs step sideways).",
    ),
    "I4": (
        "I4 dormant",
        (0.0, 1.0),
        ((0.0, "open"), (1.0, "sphere")),
        "Paper's input I4: 1 = dormant (legs retract, the two shells close into a sphere), "
        "0 = transformed (shells open, legs out, ready to move).",
    ),
    "I5": (
        "I5 step direction",
        (0.0, 1.0),
        ((0.0, "right"), (1.0, "left")),
        "Paper's input I5: in legged mode, 0 = sidestep to the right, 1 = sidestep to the left "
        "(the phase switching network swaps which front leg leads).",
    ),
}
ABOUT = """
A three-legged robot whose body is a sphere of two shells. Closed (**dormant**) it can roll;
opened (**transformed**) it stands on three legs with omnidirectional wheels, and can drive
on the wheels or step sideways with the legs.

A small neural network drives its seven motors (M1..M7) from five inputs (I1..I5): two
infrared sensors and three switches. Move the inputs below, or let the sensors drive I1/I2,
and watch the network in the *Plots* panel and the *Network* panel; change its weights in the
*Network* tab. *Paper experiments* replays the
experiments of Manoonpong et al., "Neural Control of a Three-Legged Reconfigurable Robot
With Omnidirectional Wheels".
"""
# Controller dropdown: label shown -> kind in app.requests.CONTROLLER_KINDS (both from neuro).
CONTROLLER_CHOICES = {label: kind for kind, label in neuro.KINDS.items()}
MODULE_HINTS = {
    "MRC": "Minimal recurrent controller: turns IR readings into wheel commands and remembers "
    "an obstacle for a while (hysteresis), so the robot completes its turn.",
    "VRN": "Velocity regulating network: steers the rear wheel when the robot turns.",
    "CPG": "Central pattern generator: the oscillator that makes the legs step.",
    "PSN": "Phase switching network: decides whether the legs step right or left.",
}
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
        self._specs: dict[str, tuple[Any, ControlSpec]] = {}  # uuid -> (handle, what it takes)
        self.downloads = Downloads()
        self._told: dict[int, float] = {}  # client id -> when it was last notified
        # Scene gestures the page may make, by (gesture, owner): node names (copy on write).
        self._gestures: dict[tuple[str, str], frozenset[str]] = {}
        snap = loop.latest
        self._mirrored_network: SetNetwork | None = None  # shown by the first push
        self._plotted: tuple[Any, ...] | None = None  # what the plots show (sent once)
        gui = server.gui

        self.status = gui.add_html(status_html(snap), order=0)
        tabs = gui.add_tab_group(order=1)

        with tabs.add_tab("Controls", viser.Icon.ADJUSTMENTS):
            with gui.add_folder("About this lab", expand_by_default=False):
                self._build_about(gui)
            with gui.add_folder("Inputs: what the network is told"):
                self._build_inputs(gui, snap)
            with gui.add_folder("Simulation"):
                self._build_simulation(gui, snap)
            self.hands = HandsControls(self)
            self.arena_editor = ArenaEditor(self)
            with gui.add_folder("Start pose", expand_by_default=False):
                self._build_start_pose(gui, snap)
            with gui.add_folder("Paper experiments"):
                self._build_experiments(gui)
            with gui.add_folder("Data"):
                self._build_data(gui)

        with tabs.add_tab("Network", viser.Icon.TOPOLOGY_STAR_3):
            self._build_network_tab(gui, snap)

        self.timeline_controls = TimelineControls(self, self.timeline, order=0.5)
        self.plot_board = PlotBoard(self, dict(snap.network.groups))
        self.plots = self.plot_board.plots  # (chart, series) of every plot; the board's list
        self.keys = LabKeys(self)
        self.compare = CompareControls(self, order=0.6)
        self._connect()

    # -- building --------------------------------------------------------------------------

    def _build_about(self, gui: viser.GuiApi) -> None:
        """The folder that says what the lab is and lists its keys."""
        gui.add_markdown(ABOUT)
        gui.add_markdown("**Keyboard** (click the 3D view first):\n\n" + hotkey_table())

    def _build_inputs(self, gui: viser.GuiApi, snap: Snapshot) -> None:
        """The five inputs I1..I5 (sliders, and the switches for I3..I5)."""
        self.autonomous = gui.add_checkbox(
            "IR sensors drive I1/I2",
            snap.network.autonomous,
            hint="Autonomous mode: the two infrared sensors feed I1 and I2, so the "
            "robot avoids obstacles by itself. The I1/I2 sliders then show the live "
            "sensor values and cannot be moved.",
        )
        self.inputs: dict[str, viser.GuiSliderHandle] = {}
        for i, name in enumerate(INPUT_NAMES):
            label, (lo, hi), marks, hint = INPUT_CONTROLS[name]
            self.inputs[name] = gui.add_slider(
                label,
                lo,
                hi,
                0.01,
                float(snap.network.inputs[i]),
                marks=marks,
                hint=hint,
                disabled=(snap.network.autonomous and name in ("I1", "I2")) or name in SWITCHED,
                visible=name not in SWITCHED,  # the switches below, unless analog
            )
        self.switches = InputSwitches(self, snap.network.inputs)

    def _build_simulation(self, gui: viser.GuiApi, snap: Snapshot) -> None:
        """The clock, speed, world, model and what the 3D view shows."""
        self.play = gui.add_button(
            "Pause" if snap.clock.running else "Play",
            icon=viser.Icon.PLAYER_PAUSE if snap.clock.running else viser.Icon.PLAYER_PLAY,
            hint="Start or stop the simulation clock.",
        )
        self.step = gui.add_button(
            "Step",
            icon=viser.Icon.PLAYER_TRACK_NEXT,
            hint="Pause and advance by one control period (1/25 s).",
        )
        self.reset = gui.add_button(
            "Reset",
            icon=viser.Icon.REFRESH,
            hint="Put the robot back at its start pose and restart the network. "
            "Recorded traces are kept.",
        )
        self.speed = gui.add_slider(
            "Speed",
            SPEED_RANGE[0],
            SPEED_RANGE[1],
            0.05,
            1.0,
            marks=((0.1, "0.1x"), (1.0, "1x"), (2.0, "2x"), (4.0, "4x")),
            hint="Simulated seconds per real second: below 1 is slow motion.",
        )
        self.arena = gui.add_dropdown(
            "Arena",
            self.arenas,
            initial_value=snap.settings.arena,
            hint="The world the robot drives in; changing it restarts the simulation.",
        )
        self.wheels = gui.add_dropdown(
            "Wheel model",
            self.wheel_models,
            initial_value=snap.settings.wheels,
            hint="How the omnidirectional wheels are simulated; changing it rebuilds "
            "the MuJoCo model.",
        )
        self.mechanics_choice = gui.add_dropdown(
            "Mechanics",
            self.mechanics,
            initial_value=snap.settings.mechanics,
            hint="lab: the tuned robot model; paper: the paper's legs (straight up and "
            "down, no toe-in) and free wheels. Changing it rebuilds the model; the "
            "network and its edits stay. Try Fig. 4c (sidestep) with both.",
        )
        self.follow = gui.add_checkbox(
            "Camera follows robot",
            True,
            hint="Keep the robot in the middle of the view.",
        )
        self.show_rays = gui.add_checkbox(
            "Show IR rays",
            True,
            hint="Red: the sensor sees something at that distance; grey: nothing.",
        )
        self.show_trail = gui.add_checkbox("Show trail", True, hint="The path so far.")
        self.shadows = gui.add_checkbox(
            "Shadows",
            self.scene.shadows,
            hint="Turn off if the page is slow (computers without graphics acceleration).",
        )

    def _build_start_pose(self, gui: viser.GuiApi, snap: Snapshot) -> None:
        """Where and how the robot starts."""
        self.posture = gui.add_dropdown(
            "Start as",
            START_POSTURES,
            initial_value=snap.settings.posture,
            hint="transformed: shells open, legs out; dormant: closed sphere.",
        )
        self.custom_pose = gui.add_checkbox(
            "Custom position",
            False,
            hint="Off: the arena's default start. On: the x, y and heading below.",
        )
        self.start_x = gui.add_number("x (m)", 0.0, step=0.05, disabled=True)
        self.start_y = gui.add_number("y (m)", 0.0, step=0.05, disabled=True)
        self.start_yaw = gui.add_number("Heading (deg)", 0.0, step=5.0, disabled=True)
        self.apply_start = gui.add_button(
            "Restart from start pose", hint="Rebuild the simulation at this pose."
        )

    def _build_experiments(self, gui: viser.GuiApi) -> None:
        """One button per scripted paper experiment, and Stop."""
        self.presets: dict[str, viser.GuiButtonHandle] = {}
        for name, preset in PRESETS.items():
            self.presets[name] = gui.add_button(preset.title, hint=preset.description)
        self.stop_preset = gui.add_button(
            "Stop experiment", hint="Stop the scripted inputs; the robot keeps going."
        )

    def _build_data(self, gui: viser.GuiApi) -> None:
        """The traces download."""
        self.download = gui.add_button(
            "Download traces (CSV)",
            icon=viser.Icon.DOWNLOAD,
            hint="The last hour, one row per control period: time, mode, "
            "pose, inputs, every neuron, IR readings, leg and lid angles, wheel speeds "
            "and wall contacts.",
        )

    def _build_network_tab(self, gui: viser.GuiApi, snap: Snapshot) -> None:
        """Which controller, which modules removed, the optional synapses, the editor."""
        self.controller_kind = gui.add_dropdown(
            "Controller",
            tuple(CONTROLLER_CHOICES),
            initial_value=neuro.KINDS[snap.settings.network.kind],
            hint=f"{neuro.KINDS['network']}: the paper's. {neuro.KINDS['no-memory']}: the "
            "same network with the MRC's recurrent synapses removed, so it has no memory. "
            f"{neuro.KINDS['braitenberg']}: the sensors wired straight to the wheels (the "
            "paper's comparison). Try them in the corner.",
        )
        self.remove: dict[str, viser.GuiCheckboxHandle] = {}
        for module in NETWORK_MODULES:
            self.remove[module] = gui.add_checkbox(
                f"Remove {module}", False, hint=MODULE_HINTS[module]
            )
        self.optional = gui.add_checkbox(
            "Optional synapses",
            False,
            hint="The paper's dashed 'additional synapses' (here the oscillator also "
            "swings the rear leg in legged mode).",
        )
        self.editor = NetworkEditor(self, snap)

    def _connect(self) -> None:
        for handle in (
            *self.inputs.values(),
            *self.remove.values(),
            self.autonomous,
            self.speed,
            self.arena,
            self.wheels,
            self.mechanics_choice,
            self.posture,
            self.controller_kind,
            self.optional,
            self.start_x,
            self.start_y,
            self.start_yaw,
        ):
            self._accepted[viser_private.handle_uuid(handle)] = handle.value
        for name, slider in self.inputs.items():
            slider.on_update(self.forward(name, lambda h=slider: h.value))
        self.autonomous.on_update(self.forward("autonomous", lambda: self.autonomous.value))
        self.speed.on_update(self.forward("speed", lambda: self.speed.value))
        self.arena.on_update(self.forward("arena", lambda: self.arena.value))
        self.wheels.on_update(self.forward("wheels", lambda: self.wheels.value))
        self.mechanics_choice.on_update(
            self.forward("mechanics", lambda: self.mechanics_choice.value)
        )
        self.step.on_click(self.forward("step", lambda: None))
        self.reset.on_click(self.forward("reset", lambda: None))
        self.stop_preset.on_click(self.forward("stop_preset", lambda: None))
        for name, button in self.presets.items():
            button.on_click(self.forward("preset", lambda n=name: n))
        self.play.on_click(self.forward("running", lambda: not self.loop.latest.clock.running))
        self.apply_start.on_click(self.forward("start", self._start_value))
        self.posture.on_update(self.forward("start", self._start_value))
        network = self.forward("network", self._network_value)
        self.controller_kind.on_update(network)
        self.optional.on_update(network)
        for box in self.remove.values():
            box.on_update(network)
        self.download.on_click(self._send_csv)
        self._describe_controls()

        @self.custom_pose.on_update
        def _(_: Any) -> None:
            for h in (self.start_x, self.start_y, self.start_yaw):
                h.disabled = not self.custom_pose.value

        @self.follow.on_update
        def _(_: Any) -> None:
            self.scene.follow = bool(self.follow.value)

        @self.show_rays.on_update
        def _(_: Any) -> None:
            self.scene.show_rays = bool(self.show_rays.value)

        @self.show_trail.on_update
        def _(_: Any) -> None:
            self.scene.show_trail = bool(self.show_trail.value)

        @self.shadows.on_update
        def _(_: Any) -> None:
            self.scene.shadows = bool(self.shadows.value)

    def spec(self, handle: Any, kind: str, **kw: Any) -> None:
        """Register what a control accepts from a page (see :meth:`check_update`); a control
        without a spec cannot be changed from a page at all."""
        self._specs[viser_private.handle_uuid(handle)] = (
            handle,
            ControlSpec(handle.label, kind, **kw),
        )

    def forget(self, handle: Any) -> None:
        """A control that is removed takes nothing from a page any more."""
        self._specs.pop(viser_private.handle_uuid(handle), None)
        self._accepted.pop(viser_private.handle_uuid(handle), None)

    def _describe_controls(self) -> None:
        """What every control accepts from a page (see :meth:`check_update`)."""
        spec = self.spec

        for name, slider in self.inputs.items():
            spec(slider, "number", lo=INPUT_RANGES[name][0], hi=INPUT_RANGES[name][1])
        spec(self.speed, "number", lo=SPEED_RANGE[0], hi=SPEED_RANGE[1])
        spec(self.arena, "choice", choices=self.arenas)
        spec(self.wheels, "choice", choices=self.wheel_models)
        spec(self.mechanics_choice, "choice", choices=self.mechanics)
        spec(self.posture, "choice", choices=START_POSTURES)
        spec(self.controller_kind, "choice", choices=tuple(CONTROLLER_CHOICES))
        for handle in (self.start_x, self.start_y):
            spec(handle, "number", lo=-POSE_RANGE_M, hi=POSE_RANGE_M)
        spec(self.start_yaw, "number", lo=-180.0, hi=180.0)
        spec(self.autonomous, "bool")
        for box in (*self.remove.values(), self.optional):
            spec(box, "bool")
        for box in (self.custom_pose, self.follow, self.show_rays, self.show_trail, self.shadows):
            spec(box, "bool")
        buttons = (self.play, self.step, self.reset, self.apply_start, self.stop_preset)
        for button in (*buttons, *self.presets.values(), self.download):
            spec(button, "button")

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
        return check_value(spec, value)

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

    def _start_value(self) -> tuple[Any, ...]:
        if not self.custom_pose.value:
            return (self.posture.value, None, None, None)
        return (self.posture.value, self.start_x.value, self.start_y.value, self.start_yaw.value)

    def _network_value(self) -> tuple[Any, ...]:
        kind = CONTROLLER_CHOICES.get(self.controller_kind.value, self.controller_kind.value)
        removed = tuple(m for m, box in self.remove.items() if box.value)
        return (kind, removed, bool(self.optional.value))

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

    def forward(self, control: str, value: Callable[[], Any]) -> Callable[[Any], None]:
        """A callback that validates the control's value and queues it for the loop.

        A refused value is put back to the last accepted one and a clamped value is shown
        clamped, so that no page keeps displaying a value the lab did not apply.
        """

        def callback(event: Any) -> None:
            if getattr(self._local, "mirroring", False):
                return  # the publisher showing the loop's own value; nothing to request
            target = getattr(event, "target", None)
            request = self.submit(control, value(), client=getattr(event, "client", None))
            if target is None or isinstance(target, BUTTONS):
                return
            key = viser_private.handle_uuid(target)
            if request is None:
                self.show(target, self._accepted.get(key, target.value))
                return
            shown = getattr(request, "value", getattr(request, "speed", None))
            if isinstance(shown, float) and shown != target.value:
                self.show(target, shown)
            self._accepted[key] = target.value

        return callback

    def show(self, handle: Any, value: Any) -> None:
        """Set a control's value without requesting anything from the loop."""
        with self.mirrored():
            handle.value = value

    def submit(
        self, control: str, value: Any, client: viser.ClientHandle | None = None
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

    def _send_csv(self, event: Any) -> None:
        """Stream the traces to the page that asked. A page gets one download at a time;
        pressing again while one is in flight does nothing (the first one arrives)."""
        client = getattr(event, "client", None)
        targets = [client] if client is not None else list(self.server.get_clients().values())
        for target in targets:
            refused = self.downloads.start(
                target, "trisphere_traces.csv", self.loop.spool.stream_csv
            )
            if refused is not None:
                log.debug("download to client %d not started: %s", target.client_id, refused)
                self.tell_once(target, "Download not started", refused)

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
                wire.send_plot(handle, wire.decimated(window, now, self.loop.dt))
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
            for i, name in enumerate(INPUT_NAMES):
                slider = self.inputs[name]
                driven = snap.network.autonomous and name in ("I1", "I2")
                slider.disabled = driven or not self.switches.slider_enabled(name)
                if driven or snap.preset.name is not None:
                    lo, hi = INPUT_CONTROLS[name][1]
                    slider.value = round(float(np.clip(snap.network.inputs[i], lo, hi)), 2)
                    self._accepted[viser_private.handle_uuid(slider)] = slider.value
            self.switches.publish(snap.network.inputs)
            self.autonomous.value = snap.network.autonomous
            self.arena.value = snap.settings.arena
            self.wheels.value = snap.settings.wheels
            self.mechanics_choice.value = snap.settings.mechanics
            self.posture.value = snap.settings.posture
            self._mirror_network(snap.settings.network)
            label = "Pause" if snap.clock.running else "Play"
            if self.play.label != label:
                self.play.label = label
                self.play.icon = (
                    viser.Icon.PLAYER_PAUSE if snap.clock.running else viser.Icon.PLAYER_PLAY
                )

    def _mirror_network(self, network: SetNetwork) -> None:
        """The controller switches as the running network has them (a file may set them),
        written only when the loop's network settings changed: a page switching two boxes in
        a row must not see the first one put back before the loop has applied it."""
        if network == self._mirrored_network:
            return
        self._mirrored_network = network
        label = neuro.KINDS.get(network.kind)
        if label is not None and self.controller_kind.value != label:
            self.controller_kind.value = label
        for module, box in self.remove.items():
            box.value = module in network.without
        self.optional.value = network.optional_synapses
        shown: tuple[Any, ...] = (self.controller_kind, *self.remove.values(), self.optional)
        for handle in shown:
            self._accepted[viser_private.handle_uuid(handle)] = handle.value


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
        trim = pacing.Throttle(1.0 / memory.TRIM_INTERVAL_S)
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
                    memory.release_free_memory()
                self.gui.keys.poll()
            except Exception:
                log.exception("panel update failed")
            wait = min(plots.wait_time(time.perf_counter()), status.wait_time(time.perf_counter()))
            wait = min(wait, self.gui.keys.wait_time())  # an arrow key's obstacle lifts on time
            self._stop.wait(max(wait, 0.001))
