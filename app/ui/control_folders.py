"""The control panel's own folders, one small class each.

Every folder builds its controls in the GUI container it is created in, each from its one
declaration (a field of ``app.sim.controls``, or of the folder's own module for what only the
page uses) with ``ctx.add`` or ``ctx.control``, which also registers what the control accepts
from a page; turns a change into a request for the loop through ``ctx.forward`` (which
validates it with ``app.sim.controls.sanitize`` and queues it); and has a ``publish(snap)``
that puts the loop's own values back into its controls (called on the panel thread inside
``ctx.mirrored()``, so nothing is requested again), like every panel of the page
(``app.ui.context.Panel``). The folders with more to do live in their own modules
(``app.ui.switches``, ``app.ui.hands_panel``, ``app.ui.arena_editor``,
``app.ui.timeline_panel``, ``app.ui.compare_panel``, ``app.ui.network_editor``,
``app.ui.plots``).
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any

import numpy as np
import viser

import neuro
from app.sim import controls as decl
from app.sim.controls import CONTROLLER_CHOICES, Field
from app.sim.presets import PRESETS
from app.sim.requests import INPUT_NAMES, SetNetwork
from app.sim.state import Snapshot
from app.ui.switches import SWITCHED, InputSwitches

if TYPE_CHECKING:
    from app.ui.context import PanelContext

log = logging.getLogger(__name__)

# What the 3D view shows: the scene thread's business, not the loop's.
FOLLOW = Field(
    "Camera follows robot",
    "checkbox",
    default=True,
    hint="Keep the robot in the middle of the view.",
)
SHOW_RAYS = Field(
    "Show IR rays",
    "checkbox",
    default=True,
    hint="Red: the sensor sees something at that distance; grey: nothing.",
)
SHOW_TRAIL = Field("Show trail", "checkbox", default=True, hint="The path so far.")
SHADOWS = Field(
    "Shadows",
    "checkbox",
    hint="Turn off if the page is slow (computers without graphics acceleration).",
)
DETAILED = Field(
    "Detailed meshes",
    "checkbox",
    hint="The robot's meshes whole (about 28,000 triangles) instead of about 1,900: for "
    "computers with a graphics card; without one every triangle costs time.",
)
DOWNLOAD_TRACES = Field(
    "Download traces (CSV)",
    "button",
    hint="The last hour, one row per control period: time, mode, "
    "pose, inputs, every neuron, IR readings, leg and lid angles, wheel speeds "
    "and wall contacts.",
)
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
        self.autonomous = ctx.control(api, "autonomous", value=autonomous)
        self.inputs: dict[str, viser.GuiSliderHandle] = {}
        for i, name in enumerate(INPUT_NAMES):
            self.inputs[name] = ctx.control(
                api,
                name,
                value=float(snap.network.inputs[i]),
                disabled=(autonomous and name in ("I1", "I2")) or name in SWITCHED,
                visible=name not in SWITCHED,  # the switches below, unless analog
            )
        self.switches = InputSwitches(ctx, self.inputs, snap.network.inputs)
        _accept(ctx, *self.inputs.values(), self.autonomous)

    def publish(self, snap: Snapshot) -> None:
        """Inputs the loop set itself (the sensors, a running experiment) and the switches."""
        for i, name in enumerate(INPUT_NAMES):
            slider = self.inputs[name]
            driven = snap.network.autonomous and name in ("I1", "I2")
            slider.disabled = driven or not self.switches.slider_enabled(name)
            if driven or snap.preset.name is not None:
                field = decl.INPUTS[name]
                slider.value = round(float(np.clip(snap.network.inputs[i], field.lo, field.hi)), 2)
                self.ctx.controls.accepted(slider, slider.value)
        self.switches.publish(snap.network.inputs)
        self.autonomous.value = snap.network.autonomous


class SimulationFolder:
    """The clock, speed, world, model and what the 3D view shows."""

    def __init__(self, ctx: PanelContext, api: viser.GuiApi, snap: Snapshot) -> None:
        running = snap.clock.running
        self.play = ctx.add(
            api,
            decl.PLAY,
            label="Pause" if running else "Play",
            icon=viser.Icon.PLAYER_PAUSE if running else viser.Icon.PLAYER_PLAY,
        )
        self.step = ctx.add(api, decl.STEP, icon=viser.Icon.PLAYER_TRACK_NEXT)
        self.reset = ctx.add(api, decl.RESET, icon=viser.Icon.REFRESH)
        self.speed = ctx.control(api, "speed")
        self._shown: tuple[str, str, str, int] | None = None  # (arena, wheels, mechanics, run)
        self._build_model(ctx, api, snap)
        self._build_view(ctx, api)
        self._connect(ctx)

    def _build_model(self, ctx: PanelContext, api: viser.GuiApi, snap: Snapshot) -> None:
        settings = snap.settings
        self.arena = ctx.control(api, "arena", choices=ctx.arenas, value=settings.arena)
        self.wheels = ctx.control(api, "wheels", choices=ctx.wheel_models, value=settings.wheels)
        self.mechanics = ctx.control(
            api, "mechanics", choices=ctx.mechanics, value=settings.mechanics
        )

    def _build_view(self, ctx: PanelContext, api: viser.GuiApi) -> None:
        scene = ctx.scene
        self.follow = ctx.add(api, FOLLOW)
        self.show_rays = ctx.add(api, SHOW_RAYS)
        self.show_trail = ctx.add(api, SHOW_TRAIL)
        self.shadows = ctx.add(api, SHADOWS, value=scene.shadows)
        self.detailed = ctx.add(api, DETAILED, value=scene.detailed)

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
        self.posture = ctx.add(api, decl.START_POSTURE, value=snap.settings.posture)
        self.custom_pose = ctx.add(api, decl.START_CUSTOM)
        self.start_x = ctx.add(api, decl.START_X, disabled=True)
        self.start_y = ctx.add(api, decl.START_Y, disabled=True)
        self.start_yaw = ctx.add(api, decl.START_YAW, disabled=True)
        self.apply_start = ctx.add(api, decl.START_APPLY)
        _accept(ctx, self.posture, self.start_x, self.start_y, self.start_yaw)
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
            self.presets[name] = ctx.add(
                api, decl.PRESET, label=preset.title, hint=preset.description
            )
        self.stop_preset = ctx.add(api, decl.STOP_PRESET)
        for name, button in self.presets.items():
            button.on_click(ctx.forward("preset", lambda n=name: n))
        self.stop_preset.on_click(ctx.forward("stop_preset", lambda: None))

    def publish(self, snap: Snapshot) -> None:
        """The buttons do not change; the status line names the running experiment."""


class DataFolder:
    """The traces download."""

    def __init__(self, ctx: PanelContext, api: viser.GuiApi) -> None:
        self.ctx = ctx
        self.download = ctx.add(api, DOWNLOAD_TRACES, icon=viser.Icon.DOWNLOAD)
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
        self.kind = ctx.add(api, decl.CONTROLLER, value=neuro.KINDS[snap.settings.network.kind])
        self.remove: dict[str, viser.GuiCheckboxHandle] = {
            module: ctx.add(api, field) for module, field in decl.REMOVE_MODULE.items()
        }
        self.optional = ctx.add(api, decl.OPTIONAL_SYNAPSES)
        self._shown: SetNetwork | None = None  # written by the first show
        _accept(ctx, self.kind, *self.remove.values(), self.optional)
        network = ctx.forward("network", self.value)
        for box in (*self.remove.values(), self.optional):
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
