"""The control panel's own folders, one small class each.

Every folder builds its controls in the GUI container it is created in, registers what each
control accepts from a page (``ctx.controls.spec``), turns a change into a request for the
loop through ``ctx.forward`` (which validates it with ``app.sim.controls.sanitize`` and queues
it), and has a ``publish(snap)`` that puts the loop's own values back into its controls
(called on the panel thread inside ``ctx.mirrored()``, so nothing is requested again), like
every panel of the page (``app.ui.context.Panel``). The folders with more to do live in their
own modules (``app.ui.switches``, ``app.ui.hands_panel``, ``app.ui.arena_editor``,
``app.ui.timeline_panel``, ``app.ui.compare_panel``, ``app.ui.network_editor``,
``app.ui.plots``).
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any

import numpy as np
import viser

import neuro
from app.sim.presets import PRESETS
from app.sim.requests import (
    INPUT_NAMES,
    INPUT_RANGES,
    NETWORK_MODULES,
    POSE_RANGE_M,
    SPEED_RANGE,
    START_POSTURES,
    SetNetwork,
)
from app.sim.state import Snapshot
from app.ui.switches import SWITCHED, InputSwitches

if TYPE_CHECKING:
    from app.ui.context import PanelContext

log = logging.getLogger(__name__)

# Inputs: (label, range, marks, hint). The hints explain each input in plain words.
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
# Controller dropdown: label shown -> kind in app.sim.requests.CONTROLLER_KINDS (both from neuro).
CONTROLLER_CHOICES = {label: kind for kind, label in neuro.KINDS.items()}
MODULE_HINTS = {
    "MRC": "Minimal recurrent controller: turns IR readings into wheel commands and remembers "
    "an obstacle for a while (hysteresis), so the robot completes its turn.",
    "VRN": "Velocity regulating network: steers the rear wheel when the robot turns.",
    "CPG": "Central pattern generator: the oscillator that makes the legs step.",
    "PSN": "Phase switching network: decides whether the legs step right or left.",
}


def _accept(ctx: PanelContext, *handles: Any) -> None:
    """Record the handles' current values as the last ones the lab applied."""
    for handle in handles:
        ctx.controls.accepted(handle, handle.value)


class AboutFolder:
    """What the lab is, and its keys."""

    def __init__(self, ctx: PanelContext, api: viser.GuiApi, keys_table: str) -> None:
        api.add_markdown(ABOUT)
        api.add_markdown("**Keyboard** (click the 3D view first):\n\n" + keys_table)

    def publish(self, snap: Snapshot) -> None:
        """Nothing here changes with the run."""


class InputsFolder:
    """The five inputs I1..I5 (sliders, and the switches for I3..I5), and whether the IR
    sensors drive I1/I2."""

    def __init__(self, ctx: PanelContext, api: viser.GuiApi, snap: Snapshot) -> None:
        self.ctx = ctx
        autonomous = snap.network.autonomous
        self.autonomous = api.add_checkbox(
            "IR sensors drive I1/I2",
            autonomous,
            hint="Autonomous mode: the two infrared sensors feed I1 and I2, so the "
            "robot avoids obstacles by itself. The I1/I2 sliders then show the live "
            "sensor values and cannot be moved.",
        )
        self.inputs: dict[str, viser.GuiSliderHandle] = {}
        for i, name in enumerate(INPUT_NAMES):
            label, (lo, hi), marks, hint = INPUT_CONTROLS[name]
            self.inputs[name] = api.add_slider(
                label,
                lo,
                hi,
                0.01,
                float(snap.network.inputs[i]),
                marks=marks,
                hint=hint,
                disabled=(autonomous and name in ("I1", "I2")) or name in SWITCHED,
                visible=name not in SWITCHED,  # the switches below, unless analog
            )
        self.switches = InputSwitches(ctx, self.inputs, snap.network.inputs)
        _accept(ctx, *self.inputs.values(), self.autonomous)
        for name in INPUT_NAMES:
            slider = self.inputs[name]
            ctx.controls.spec(slider, "number", lo=INPUT_RANGES[name][0], hi=INPUT_RANGES[name][1])
            slider.on_update(ctx.forward(name))
        ctx.controls.spec(self.autonomous, "bool")
        self.autonomous.on_update(ctx.forward("autonomous"))

    def publish(self, snap: Snapshot) -> None:
        """Inputs the loop set itself (the sensors, a running experiment) and the switches."""
        for i, name in enumerate(INPUT_NAMES):
            slider = self.inputs[name]
            driven = snap.network.autonomous and name in ("I1", "I2")
            slider.disabled = driven or not self.switches.slider_enabled(name)
            if driven or snap.preset.name is not None:
                lo, hi = INPUT_CONTROLS[name][1]
                slider.value = round(float(np.clip(snap.network.inputs[i], lo, hi)), 2)
                self.ctx.controls.accepted(slider, slider.value)
        self.switches.publish(snap.network.inputs)
        self.autonomous.value = snap.network.autonomous


class SimulationFolder:
    """The clock, speed, world, model and what the 3D view shows."""

    def __init__(self, ctx: PanelContext, api: viser.GuiApi, snap: Snapshot) -> None:
        running = snap.clock.running
        self.play = api.add_button(
            "Pause" if running else "Play",
            icon=viser.Icon.PLAYER_PAUSE if running else viser.Icon.PLAYER_PLAY,
            hint="Start or stop the simulation clock.",
        )
        self.step = api.add_button(
            "Step",
            icon=viser.Icon.PLAYER_TRACK_NEXT,
            hint="Pause and advance by one control period (1/25 s).",
        )
        self.reset = api.add_button(
            "Reset",
            icon=viser.Icon.REFRESH,
            hint="Put the robot back at its start pose and restart the network. "
            "Recorded traces are kept.",
        )
        self.speed = api.add_slider(
            "Speed",
            SPEED_RANGE[0],
            SPEED_RANGE[1],
            0.05,
            1.0,
            marks=((0.1, "0.1x"), (1.0, "1x"), (2.0, "2x"), (4.0, "4x")),
            hint="Simulated seconds per real second: below 1 is slow motion.",
        )
        self._shown: tuple[str, str, str, int] | None = None  # (arena, wheels, mechanics, run)
        self._build_model(ctx, api, snap)
        self._build_view(ctx, api)
        self._connect(ctx)

    def _build_model(self, ctx: PanelContext, api: viser.GuiApi, snap: Snapshot) -> None:
        self.arena = api.add_dropdown(
            "Arena",
            ctx.arenas,
            initial_value=snap.settings.arena,
            hint="The world the robot drives in; changing it restarts the simulation.",
        )
        self.wheels = api.add_dropdown(
            "Wheel model",
            ctx.wheel_models,
            initial_value=snap.settings.wheels,
            hint="How the omnidirectional wheels are simulated; changing it rebuilds "
            "the MuJoCo model.",
        )
        self.mechanics = api.add_dropdown(
            "Mechanics",
            ctx.mechanics,
            initial_value=snap.settings.mechanics,
            hint="lab: the tuned robot model; paper: the paper's legs (straight up and "
            "down, no toe-in) and free wheels. Changing it rebuilds the model; the "
            "network and its edits stay. Try Fig. 4c (sidestep) with both.",
        )

    def _build_view(self, ctx: PanelContext, api: viser.GuiApi) -> None:
        scene = ctx.scene
        self.follow = api.add_checkbox(
            "Camera follows robot", True, hint="Keep the robot in the middle of the view."
        )
        self.show_rays = api.add_checkbox(
            "Show IR rays",
            True,
            hint="Red: the sensor sees something at that distance; grey: nothing.",
        )
        self.show_trail = api.add_checkbox("Show trail", True, hint="The path so far.")
        self.shadows = api.add_checkbox(
            "Shadows",
            scene.shadows,
            hint="Turn off if the page is slow (computers without graphics acceleration).",
        )
        self.detailed = api.add_checkbox(
            "Detailed meshes",
            scene.detailed,
            hint="The robot's meshes whole (about 28,000 triangles) instead of about 1,900: for "
            "computers with a graphics card; without one every triangle costs time.",
        )

        # What the 3D view shows is the scene thread's business, not the loop's.
        @self.follow.on_update
        def _(event: Any) -> None:
            scene.follow = bool(ctx.controls.event_value(event))

        @self.show_rays.on_update
        def _(event: Any) -> None:
            scene.show_rays = bool(ctx.controls.event_value(event))

        @self.show_trail.on_update
        def _(event: Any) -> None:
            scene.show_trail = bool(ctx.controls.event_value(event))

        @self.shadows.on_update
        def _(event: Any) -> None:
            scene.shadows = bool(ctx.controls.event_value(event))

        @self.detailed.on_update
        def _(event: Any) -> None:
            scene.detailed = bool(ctx.controls.event_value(event))

    def _connect(self, ctx: PanelContext) -> None:
        _accept(ctx, self.speed, self.arena, self.wheels, self.mechanics)
        ctx.controls.spec(self.speed, "number", lo=SPEED_RANGE[0], hi=SPEED_RANGE[1])
        ctx.controls.spec(self.arena, "choice", choices=ctx.arenas)
        ctx.controls.spec(self.wheels, "choice", choices=ctx.wheel_models)
        ctx.controls.spec(self.mechanics, "choice", choices=ctx.mechanics)
        for box in (self.follow, self.show_rays, self.show_trail, self.shadows, self.detailed):
            ctx.controls.spec(box, "bool")
        for button in (self.play, self.step, self.reset):
            ctx.controls.spec(button, "button")
        self.speed.on_update(ctx.forward("speed"))
        self.arena.on_update(ctx.forward("arena"))
        self.wheels.on_update(ctx.forward("wheels"))
        self.mechanics.on_update(ctx.forward("mechanics"))
        self.step.on_click(ctx.forward("step", lambda: None))
        self.reset.on_click(ctx.forward("reset", lambda: None))
        self.play.on_click(ctx.forward("running", lambda: not ctx.loop.latest.clock.running))

    def publish(self, snap: Snapshot) -> None:
        """The world and model the loop runs (a rebuild or a network file may change them),
        written when they or the run changed (a failed rebuild starts a new run too): written
        at every publish, the loop's value would be put back into a dropdown a page has just
        changed, before the loop applied the change, and a page choosing that value again
        would then change nothing; and Play or Pause."""
        settings = snap.settings
        shown = (settings.arena, settings.wheels, settings.mechanics, snap.clock.run)
        if shown != self._shown:
            self._shown = shown
            self.arena.value, self.wheels.value, self.mechanics.value = shown[:3]
        label = "Pause" if snap.clock.running else "Play"
        if self.play.label != label:
            self.play.label = label
            self.play.icon = (
                viser.Icon.PLAYER_PAUSE if snap.clock.running else viser.Icon.PLAYER_PLAY
            )


class StartPoseFolder:
    """Where and how the robot starts."""

    def __init__(self, ctx: PanelContext, api: viser.GuiApi, snap: Snapshot) -> None:
        self.ctx = ctx
        self._shown: tuple[str, int] | None = None  # (posture, run) last shown
        self.posture = api.add_dropdown(
            "Start as",
            START_POSTURES,
            initial_value=snap.settings.posture,
            hint="transformed: shells open, legs out; dormant: closed sphere.",
        )
        self.custom_pose = api.add_checkbox(
            "Custom position",
            False,
            hint="Off: the arena's default start. On: the x, y and heading below.",
        )
        self.start_x = api.add_number("x (m)", 0.0, step=0.05, disabled=True)
        self.start_y = api.add_number("y (m)", 0.0, step=0.05, disabled=True)
        self.start_yaw = api.add_number("Heading (deg)", 0.0, step=5.0, disabled=True)
        self.apply_start = api.add_button(
            "Restart from start pose", hint="Rebuild the simulation at this pose."
        )
        _accept(ctx, self.posture, self.start_x, self.start_y, self.start_yaw)
        ctx.controls.spec(self.posture, "choice", choices=START_POSTURES)
        for handle in (self.start_x, self.start_y):
            ctx.controls.spec(handle, "number", lo=-POSE_RANGE_M, hi=POSE_RANGE_M)
        ctx.controls.spec(self.start_yaw, "number", lo=-180.0, hi=180.0)
        ctx.controls.spec(self.custom_pose, "bool")
        ctx.controls.spec(self.apply_start, "button")
        self.apply_start.on_click(ctx.forward("start", self.value))
        self.posture.on_update(ctx.forward("start", self.value))

        @self.custom_pose.on_update
        def _(event: Any) -> None:
            for h in (self.start_x, self.start_y, self.start_yaw):
                h.disabled = not ctx.controls.event_value(event)

    def value(self) -> tuple[Any, ...]:
        """(posture, x, y, yaw); None for the arena's default position and heading."""
        now = self.ctx.current
        if not now(self.custom_pose):
            return (now(self.posture), None, None, None)
        return (now(self.posture), now(self.start_x), now(self.start_y), now(self.start_yaw))

    def publish(self, snap: Snapshot) -> None:
        """The posture the loop starts from, written only when it changed (as the model's
        dropdowns: see ``SimulationFolder.publish``)."""
        shown = (snap.settings.posture, snap.clock.run)
        if shown != self._shown:
            self._shown = shown
            self.posture.value = shown[0]


class ExperimentsFolder:
    """One button per scripted paper experiment, and Stop."""

    def __init__(self, ctx: PanelContext, api: viser.GuiApi) -> None:
        self.presets: dict[str, viser.GuiButtonHandle] = {}
        for name, preset in PRESETS.items():
            self.presets[name] = api.add_button(preset.title, hint=preset.description)
        self.stop_preset = api.add_button(
            "Stop experiment", hint="Stop the scripted inputs; the robot keeps going."
        )
        for name, button in self.presets.items():
            ctx.controls.spec(button, "button")
            button.on_click(ctx.forward("preset", lambda n=name: n))
        ctx.controls.spec(self.stop_preset, "button")
        self.stop_preset.on_click(ctx.forward("stop_preset", lambda: None))

    def publish(self, snap: Snapshot) -> None:
        """The buttons do not change; the status line names the running experiment."""


class DataFolder:
    """The traces download."""

    def __init__(self, ctx: PanelContext, api: viser.GuiApi) -> None:
        self.ctx = ctx
        self.download = api.add_button(
            "Download traces (CSV)",
            icon=viser.Icon.DOWNLOAD,
            hint="The last hour, one row per control period: time, mode, "
            "pose, inputs, every neuron, IR readings, leg and lid angles, wheel speeds "
            "and wall contacts.",
        )
        ctx.controls.spec(self.download, "button")
        self.download.on_click(self._send_csv)

    def _send_csv(self, event: Any) -> None:
        """Stream the traces to the page that asked. A page gets one download at a time;
        pressing again while one is in flight does nothing (the first one arrives)."""
        ctx = self.ctx
        client = getattr(event, "client", None)
        targets = [client] if client is not None else list(ctx.server.get_clients().values())
        for target in targets:
            refused = ctx.downloads.start(target, "trisphere_traces.csv", ctx.loop.spool.stream_csv)
            if refused is not None:
                log.debug("download to client %d not started: %s", target.client_id, refused)
                ctx.tell_once(target, "Download not started", refused)

    def publish(self, snap: Snapshot) -> None:
        """Nothing here changes with the run."""


class ControllerFolder:
    """Which controller runs, which modules are removed, and the optional synapses (the top of
    the Network tab; the editor below it is ``app.ui.network_editor``)."""

    def __init__(self, ctx: PanelContext, api: viser.GuiApi, snap: Snapshot) -> None:
        self.ctx = ctx
        self.kind = api.add_dropdown(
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
            self.remove[module] = api.add_checkbox(
                f"Remove {module}", False, hint=MODULE_HINTS[module]
            )
        self.optional = api.add_checkbox(
            "Optional synapses",
            False,
            hint="The paper's dashed 'additional synapses' (here the oscillator also "
            "swings the rear leg in legged mode).",
        )
        self._shown: SetNetwork | None = None  # written by the first show
        _accept(ctx, self.kind, *self.remove.values(), self.optional)
        ctx.controls.spec(self.kind, "choice", choices=tuple(CONTROLLER_CHOICES))
        network = ctx.forward("network", self.value)
        for box in (*self.remove.values(), self.optional):
            ctx.controls.spec(box, "bool")
            box.on_update(network)
        self.kind.on_update(network)

    def value(self) -> tuple[Any, ...]:
        """(kind, removed modules, optional synapses), as ``app.sim.requests`` takes it."""
        now = self.ctx.current
        label = now(self.kind)
        kind = CONTROLLER_CHOICES.get(label, label)
        removed = tuple(m for m, box in self.remove.items() if now(box))
        return (kind, removed, bool(now(self.optional)))

    def publish(self, snap: Snapshot) -> None:
        """The switches as the running network has them (a file may set them), written only
        when the loop's network settings changed: a page switching two boxes in a row must
        not see the first one put back before the loop has applied it."""
        network = snap.settings.network
        if network == self._shown:
            return
        self._shown = network
        label = neuro.KINDS.get(network.kind)
        if label is not None and self.kind.value != label:
            self.kind.value = label
        for module, box in self.remove.items():
            box.value = module in network.without
        self.optional.value = network.optional_synapses
        _accept(self.ctx, self.kind, *self.remove.values(), self.optional)
