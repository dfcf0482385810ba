"""The control panel: inputs, simulation controls, presets, network switches, plots, status;
and, through ``app.ui.network_editor``, the network panel and the controls that edit the network.

Callbacks run on viser's thread pool. They never touch the simulation: each one turns the new
value into a validated request (``app.sim.controls.sanitize``) and queues it for the loop. The
:class:`PanelPublisher` thread shows the loop's snapshots: plots at PLOT_HZ, the status line,
the network diagram and the values the loop sets by itself (IR-driven inputs, presets) at
STATUS_HZ. Values written back by the publisher are marked so that their callbacks, which
viser runs synchronously in the writing thread, do not queue them again.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import viser

from app.deps import libc
from app.scene.publisher import ScenePublisher
from app.sim import pacing
from app.sim.loop import SimulationLoop
from app.sim.state import Snapshot
from app.sim.timeline import Timeline
from app.sim.worker import Worker
from app.ui.arena_editor import ArenaEditor
from app.ui.compare_panel import CompareControls
from app.ui.context import ControlRegistry, Panel, PanelContext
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
from app.ui.hands_panel import HandsControls
from app.ui.keys import LabKeys, hotkey_table
from app.ui.network_editor import NetworkEditor
from app.ui.plots import PlotBoard, plot_data
from app.ui.status import status_html
from app.ui.switches import InputSwitches
from app.ui.timeline_panel import TimelineControls
from app.web import compact

log = logging.getLogger(__name__)


PLOT_HZ = 22.0  # >= 20 Hz with margin, under the 25 Hz control rate: each push has a new row
STATUS_HZ = 5.0  # status text, diagram and mirrored sliders: readable, not animated
# After a rebuild or a page leaving, freed memory goes back to the OS this much later (by then
# the scene has adopted the new model, and viser has dropped the page's state).
TRIM_DELAY_S = 2.0


class LabGui:
    """Builds the control panel and turns every change into a request for the loop."""

    def __init__(
        self,
        server: viser.ViserServer,
        loop: SimulationLoop,
        scene: ScenePublisher,
        controls: ControlRegistry,
        *,
        arenas: Sequence[str],
        wheel_models: Sequence[str],
        mechanics: Sequence[str] = ("lab",),
        timeline: Timeline | None = None,
        expect_render: Callable[[viser.ViserServer, int], bool] | None = None,
    ) -> None:
        self.server = server
        self.loop = loop
        self.scene = scene
        self.controls = controls
        self.timeline = timeline if timeline is not None else Timeline(loop)
        ctx = PanelContext(
            server,
            loop,
            scene,
            controls,
            arenas=arenas,
            wheel_models=wheel_models,
            mechanics=mechanics,
            expect_render=expect_render,
        )
        self.ctx = ctx
        self.downloads = ctx.downloads
        snap = loop.latest
        self._plotted: tuple[Any, ...] | None = None  # what the plots show (sent once)
        gui = server.gui

        self.status = gui.add_html(status_html(snap), order=0)
        tabs = gui.add_tab_group(order=1)

        with tabs.add_tab("Controls", viser.Icon.ADJUSTMENTS):
            with gui.add_folder("About this lab", expand_by_default=False):
                self.about = AboutFolder(ctx, gui, hotkey_table())
            with gui.add_folder("Inputs: what the network is told"):
                self.input_folder = InputsFolder(ctx, gui, snap)
            with gui.add_folder("Simulation"):
                self.simulation = SimulationFolder(ctx, gui, snap)
            self.hands = HandsControls(ctx)
            self.arena_editor = ArenaEditor(ctx)
            with gui.add_folder("Start pose", expand_by_default=False):
                self.start_pose = StartPoseFolder(ctx, gui, snap)
            with gui.add_folder("Paper experiments"):
                self.experiments = ExperimentsFolder(ctx, gui)
            with gui.add_folder("Data"):
                self.data = DataFolder(ctx, gui)
            with gui.add_folder("Damage", expand_by_default=False):
                self.damage = DamageFolder(ctx, gui, snap)

        with tabs.add_tab("Network", viser.Icon.TOPOLOGY_STAR_3):
            self.controller = ControllerFolder(ctx, gui, snap)
            self.editor = NetworkEditor(ctx, snap, self.plot_rows)

        self.timeline_controls = TimelineControls(ctx, self.timeline, order=0.5)
        self.plot_board = PlotBoard(ctx, dict(snap.network.groups))
        self.plots = self.plot_board.plots  # (chart, series) of every plot; the board's list
        self.keys = LabKeys(ctx, self.input_folder.switches)
        self.compare = CompareControls(ctx, order=0.6)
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
        with self.ctx.mirrored():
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
        self._trim_at = math.inf

    def trim_soon(self) -> None:
        """Give freed memory back to the OS :data:`TRIM_DELAY_S` from now rather than at the
        next periodic trim: a rebuilt model or a page that left frees megabytes at once (the
        last model's, the page's buffers). A burst of them trims once, after the last. Any
        thread may call it."""
        self._trim_at = time.perf_counter() + TRIM_DELAY_S

    def _main(self) -> None:
        plots, status = pacing.Throttle(self.plot_hz), pacing.Throttle(self.status_hz)
        trim = pacing.Throttle(1.0 / libc.TRIM_INTERVAL_S)
        generation = self.gui.loop.latest.clock.generation
        while not self._stop.is_set():
            now = time.perf_counter()
            try:
                if self.gui.plot_board.apply():
                    self.gui._plotted = None  # plots added, removed or changed: send all
                if plots.due(now) and self.gui.push_plots():
                    self.plot_updates.add(now)
                if status.due(now):
                    self.gui.push_status()
                    built = self.gui.loop.latest.clock.generation
                    if built != generation:
                        generation = built
                        self.trim_soon()
                if trim.due(now) or now >= self._trim_at:
                    self._trim_at = math.inf
                    libc.release_free_memory()
                self.gui.keys.poll()
            except Exception:
                log.exception("panel update failed")
            wait = min(plots.wait_time(time.perf_counter()), status.wait_time(time.perf_counter()))
            wait = min(wait, self.gui.keys.wait_time())  # an arrow key's obstacle lifts on time
            self._stop.wait(max(wait, 0.001))
