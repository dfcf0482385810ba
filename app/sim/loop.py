"""The simulation loop: the one thread that owns the MuJoCo data and the controller.

GUI callbacks never touch the simulation. They put validated requests (see ``requests.py``)
into a queue; the loop drains it before every control period, so a request takes effect within
one period. After each batch of periods the loop publishes an immutable :class:`Snapshot`;
the scene and plot publishers read only snapshots, at their own rates.

The network is changed the same way: an edit (a weight, a bias, a synapse, a teaching preset, a
revert, a network file) builds a new controller (``app.sim.network_edits``), which the loop installs
between two periods with the neurons' outputs carried over, so the simulation goes on without a
reset. An installed controller is only stepped, never edited, so a snapshot can share it.

:class:`SimulationLoop` is the thread and the owner of the simulation; each of its other jobs
is a collaborator it composes, all on the loop thread: :class:`~app.sim.dispatch.RequestHandler`
(what each request does), :class:`~app.sim.pacing.Pacer` (running, speed, which periods are
due), :class:`~app.sim.input_feed.InputFeed` (I1..I5 and the preset scripting them),
:class:`~app.sim.live_network.LiveNetwork` (the installed network and the pending edit) and
:class:`~app.sim.rebuilds.Rebuilder` (new simulations, built on a thread of their own).
"""

from __future__ import annotations

import collections
import concurrent.futures
import logging
import queue
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from app.sim import hands, pacing
from app.sim.compare import Comparison
from app.sim.dispatch import RequestHandler
from app.sim.history import Recorder, RollingWindow, TraceSpool
from app.sim.input_feed import InputFeed
from app.sim.live_network import LiveNetwork
from app.sim.presets import Preset
from app.sim.protocols import SimulationLike
from app.sim.rebuilds import Folded, Rebuilder, hand_over
from app.sim.requests import Request, SetInput, coalesce
from app.sim.state import (
    Body,
    ControllerFactory,
    IrRays,
    Notice,
    SimSettings,
    SimulationFactory,
    Snapshot,
    damage_state,
)
from app.sim.worker import Worker
from neuro import ControllerLike

log = logging.getLogger(__name__)

# A failure within this many control periods of a reset pauses the lab instead of resetting
# again: the same failure would only repeat.
RETRY_STEPS = 25
# Rolling window of the live plots, in simulated seconds.
PLOT_WINDOW_S = 10.0
# With a trace folder, the second robot's rows (compare) are kept in this folder inside it.
SECOND_ROBOT_DIR = "second-robot"


def _is_finite_state(data: mujoco.MjData) -> bool:
    return bool(np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel)))


class SimulationLoop(Worker):
    """Owns one simulation and its controller and runs them in real time on a thread."""

    thread_name = "trisphere-sim"

    def __init__(
        self,
        make_simulation: SimulationFactory,
        make_controller: ControllerFactory,
        settings: SimSettings,
        *,
        control_hz: float = 25.0,
        plot_window_s: float = PLOT_WINDOW_S,
        divergence_errors: tuple[type[BaseException], ...] = (),
        trace_dir: str | None = None,
        network: Any = None,
    ) -> None:
        """``network``: the controller to start with (a network file); ``settings.network``
        should then describe its structure. Default: ``make_controller(settings.network)``."""
        super().__init__()
        self._make_simulation = make_simulation
        self._make_controller = make_controller
        self.settings = settings
        self.dt = 1.0 / control_hz
        self._divergence_errors = divergence_errors
        self._queue: queue.Queue[Request] = queue.Queue()
        self.events: queue.Queue[Notice] = queue.Queue()  # (title, body) for the page
        self.notices: collections.deque[Notice] = collections.deque(maxlen=50)

        # Its collaborators, one job each (loop thread only; a test may drive them while the
        # thread is stopped).
        self.inputs = InputFeed(settings.posture)
        self.pacer = pacing.Pacer(self.dt)
        self.network = LiveNetwork()
        self.hands = hands.Hands(self.dt)  # a push in progress (loop thread only)
        self._generation = 0  # one per simulation adopted
        self._seq = 0  # one per snapshot
        self._run = 0  # one per reset (the trace's run column)
        self._recovered_run = -1  # run that began with a recovery from a failure
        self._steps = 0  # control periods of this run

        # Every recorded row goes to the spool and the plots; sim.trace is cleared each period.
        self.recorder = Recorder(trace_dir, max(2, round(plot_window_s * control_hz)))
        self.compare = Comparison(
            make_simulation,
            make_controller,
            divergence_errors=divergence_errors,
            plot_rows=self.recorder.window.capacity,
            trace_dir=None if trace_dir is None else str(Path(trace_dir) / SECOND_ROBOT_DIR),
        )
        self.rebuilds = Rebuilder(make_simulation, make_controller, self.compare.prepare)
        self.requests = RequestHandler(
            self,
            pacer=self.pacer,
            inputs=self.inputs,
            network=self.network,
            rebuilds=self.rebuilds,
            hands=self.hands,
            recorder=self.recorder,
        )
        self.sim: SimulationLike
        self._build(settings, network, since=0.0)  # the first network, from t = 0
        self._start_compare()
        self._latest = self._snapshot(time.perf_counter())

    # -- public, thread-safe -------------------------------------------------------------

    def submit(self, request: Request) -> None:
        """Queue a request; the loop applies it before its next control period."""
        self._queue.put(request)

    @property
    def make_simulation(self) -> SimulationFactory:
        """The lab's simulation factory (safe on any thread: it touches no loop state)."""
        return self._make_simulation

    @property
    def make_controller(self) -> ControllerFactory:
        return self._make_controller

    @property
    def latest(self) -> Snapshot:
        """The most recent snapshot (replaced atomically, never mutated)."""
        return self._latest

    @property
    def spool(self) -> TraceSpool:
        """Every recorded row, on disk (the download, rewinding); readers take copies."""
        return self.recorder.spool

    @property
    def plot_window(self) -> RollingWindow:
        """The newest rows, in the spool's columns, for the live plots."""
        return self.recorder.window

    def start(self) -> None:
        self.pacer.anchor(time.perf_counter())
        super().start()

    def stop(self, timeout: float = 2.0) -> None:
        super().stop(timeout)
        self.rebuilds.shutdown()
        self.recorder.close()
        self.compare.close()

    # -- loop thread ---------------------------------------------------------------------

    def _main(self) -> None:
        while not self._stop.is_set():
            wait = self.pacer.wait(time.perf_counter())
            batch: list[Request] = []
            try:
                batch.append(self._queue.get(timeout=min(max(wait, 0.0), 0.05)))
                while True:
                    batch.append(self._queue.get_nowait())
            except queue.Empty:
                pass
            for request in coalesce(batch):
                try:
                    self._apply(request)
                except Exception:  # a request that fails must not kill the loop
                    log.exception("request failed")
            if any(isinstance(r, SetInput) for r in batch):
                self._respond()
            edited = self.network.take_edit()
            if edited is not None:
                try:
                    self._install(edited)
                except Exception:
                    log.exception("installing the edited network failed")
            try:
                self._rebuild_when_due()
                self._advance()
            except Exception:
                log.exception("simulation loop error")
                self._recover("The simulation raised an error and was reset.")

    def _apply(self, request: Request) -> None:
        """Apply one request now (``RequestHandler.apply``)."""
        self.requests.apply(request)

    def _respond(self) -> None:
        """Run the next control period now if pacing allows (``pacing.may_step_early``): an
        input then reaches the motor neurons within milliseconds, not up to a period later."""
        if self.rebuilds.busy or not self.pacer.may_step_early(time.perf_counter()):
            return
        try:
            if self._step_once():
                self._publish(time.perf_counter())
        except Exception:
            log.exception("simulation loop error")
            self._recover("The simulation raised an error and was reset.")

    def _advance(self) -> None:
        """Run the periods that are due, then publish."""
        n = self.pacer.due(time.perf_counter())
        for _ in range(n):
            if not self._step_once():
                return
        if n:
            now = time.perf_counter()
            self.pacer.drop_backlog_if_far_behind(now)
            self._publish(now)

    def _step_once(self) -> bool:
        """One control period; False if the simulation diverged and was reset."""
        sim = self.sim
        self._notify(self.inputs.play(sim.time))
        self.inputs.feed(sim)
        self.hands.before_step(sim, time.perf_counter())
        try:
            sim.step()
        except self._divergence_errors:
            self._recover("The simulation diverged and was reset to a safe state.")
            return False
        if not _is_finite_state(sim.data):
            self._recover("The simulation diverged and was reset to a safe state.")
            return False
        self._steps += 1
        self.pacer.count()
        problem = self.compare.step(self.inputs.values, self.inputs.autonomous)
        if problem:
            self._notify(("Second robot reset", problem))
        self.pacer.measure(time.perf_counter())
        self._notify(self.recorder.record(sim.trace, self._run))
        return True

    def _recover(self, message: str) -> None:
        """Reset to a safe state after a divergence; traces are kept.

        A simulation that fails again within RETRY_STEPS of its reset is not retried in a
        tight loop: the lab pauses and says so, and the user can change settings or reset.
        """
        log.warning("%s (t = %.2f s)", message, self.sim.time)
        self.inputs.stop_preset()
        self.sim.trace.clear()  # the failed period's row is not recorded
        repeated = self._run == self._recovered_run and self._steps < RETRY_STEPS
        try:
            self._build(self.settings, self.sim.controller)
        except Exception:
            log.exception("rebuilding the simulation failed")
        if repeated:
            self.pacer.running = False
            message += " It failed again right after a reset, so the lab is paused."
        self._after_reset()
        self._recovered_run = self._run
        self._notify(("Simulation reset", message))

    def _after_reset(self, *, placed: bool = False) -> None:
        # The clock is not re-anchored: pacing counts every period since the lab started, so a
        # new run continues in step with wall time instead of losing the part of a period
        # that had passed (which adds up when a page rebuilds the model twice a second).
        self._run += 1
        self._steps = 0
        self.hands.clear()
        self.network.since = float(self.sim.time)
        now = time.perf_counter()
        self.pacer.new_run(now)
        self.recorder.window.clear()
        self._start_compare(placed)
        self._publish(now)

    def _start_compare(self, placed: bool = False) -> None:
        """The second robot starts again with the new run: from the same start or, after a
        branch (``placed``), where the first robot is now."""
        first = self.sim if placed else None
        problem = self.compare.start(self.settings, self._run, first=first)
        if problem:
            self.settings = replace(self.settings, compare=None)
            self._notify(("Compare stopped", problem))

    def _build(
        self, settings: SimSettings, controller: Any = None, *, since: float | None = None
    ) -> None:
        """Adopt a new simulation for ``settings``; with ``controller``, driven by it
        (restarted) instead of a new one: a rebuilt world keeps the network and its edits.
        ``since``: see :meth:`_adopt`."""
        sim = self.rebuilds.construct(settings)
        if controller is not None:
            sim.controller = controller
        self._adopt(sim, settings, since=since)

    def _adopt(
        self, sim: SimulationLike, settings: SimSettings, *, since: float | None = None
    ) -> None:
        """``sim``, built from ``settings``, becomes the next generation; its network runs
        ``since`` that time (None: the time of the simulation it replaces)."""
        self._generation += 1
        self.network.describe(sim.controller, self.sim.time if since is None else since)
        self.sim = sim
        self.settings = settings

    def _rebuild_when_due(self) -> None:
        """Swap in the new simulation once its build has finished, or start the next build
        when one is due (``Rebuilder.start_if_due``)."""
        if self.rebuilds.building:
            finished = self.rebuilds.finished()
            if finished is not None:
                self._swap_in(*finished)
            return
        if self.rebuilds.start_if_due(self.settings, time.perf_counter()):
            self.inputs.stop_preset()

    def _swap_in(self, build: concurrent.futures.Future[SimulationLike], folded: Folded) -> None:
        """Adopt a finished build (``hand_over``: it goes on from the running simulation) and
        begin a new run; a build that failed leaves the running simulation as it was."""
        settings, preset, i4 = folded
        try:
            sim = build.result()
            # The new world runs the network that runs now, with its edits (it may have
            # been changed while the model was being built).
            settings = replace(settings, network=self.settings.network)
            same = replace(settings, arena_config=self.settings.arena_config) == self.settings
            self._notify(hand_over(self.sim, sim, keep_robot=preset is None and same))
            self._adopt(sim, settings)
        except Exception as exc:  # e.g. an arena the robot package does not offer after all
            log.warning("could not build the simulation for %s: %s", settings, exc)
            self._notify(("Could not rebuild", str(exc)))
        else:
            if i4 is not None:
                self.inputs.values["I4"] = i4
            if preset is not None:
                self._begin_preset(preset)
        self._after_reset()

    def _install(self, controller: ControllerLike, *, keep_state: bool = True) -> None:
        """Drive the simulation with ``controller`` from the next period on
        (``LiveNetwork.install``), and show it."""
        self.network.install(self.sim, controller, keep_state=keep_state)
        self._publish(time.perf_counter())

    def _begin_preset(self, preset: Preset) -> None:
        """Start a preset's scripted inputs on the simulation just built for it."""
        self.inputs.begin(preset, self.sim.time)
        self.pacer.running = True
        self._notify(("Preset started", preset.title))

    def _notify(self, notice: Notice | None) -> None:
        """Tell every page (title, body); also kept in ``notices``. None: nothing to tell."""
        if notice is None:
            return
        self.notices.append(notice)
        self.events.put(notice)

    def _publish(self, now: float) -> None:
        self._latest = self._snapshot(now)

    def _snapshot(self, now: float) -> Snapshot:
        sim = self.sim
        self._seq += 1
        return Snapshot(
            clock=self.pacer.clock(
                now,
                seq=self._seq,
                generation=self._generation,
                sim_time=float(sim.time),
                steps=self._steps,
                run=self._run,
            ),
            body=Body.of(sim.model, sim.data, self.hands.shown()),
            ir=IrRays.of(sim.model, sim.data),
            network=self.network.state(sim, self.inputs.autonomous),
            preset=self.inputs.preset_state(sim.time),
            mode=str(sim.mode),
            note=str(sim.note),
            settings=self.settings,
            compare=self.compare.view(),
            damage=damage_state(sim),
            rebuilding=self.rebuilds.busy,
        )
