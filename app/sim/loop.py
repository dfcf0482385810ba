"""The simulation loop: the one thread that owns the MuJoCo data and the controller.

GUI callbacks never touch the simulation. They put validated requests (see ``requests.py``)
into a queue; the loop drains it before every control period, so a request takes effect within
one period. After each batch of periods the loop publishes an immutable :class:`Snapshot`;
the scene and plot publishers read only snapshots, at their own rates.

The network is changed the same way: an edit (a weight, a bias, a synapse, a teaching preset, a
revert, a network file) builds a new controller (``app.sim.network_edits``), which the loop installs
between two periods with the neurons' outputs carried over, so the simulation goes on without a
reset. An installed controller is only stepped, never edited, so a snapshot can share it.
"""

from __future__ import annotations

import collections
import concurrent.futures
import logging
import math
import queue
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

import neuro
from app.sim import hands, pacing
from app.sim import network_edits as net
from app.sim.compare import Comparison
from app.sim.history import RollingWindow, TraceSpool
from app.sim.presets import PRESETS, Preset, inputs_at, phase_at
from app.sim.protocols import SimulationLike
from app.sim.requests import (
    INPUT_NAMES,
    NETWORK_EDITS,
    AddSynapse,
    ApplyTeaching,
    Branch,
    LoadNetwork,
    Place,
    Push,
    Rebuild,
    RemoveSynapse,
    Repair,
    Request,
    Reset,
    ResetLearning,
    Revert,
    RunPreset,
    SetArena,
    SetAutonomous,
    SetCompare,
    SetDamage,
    SetInput,
    SetLearning,
    SetNetwork,
    SetRunning,
    SetSpeed,
    SetStart,
    SetWeight,
    StepOnce,
    StopPreset,
    coalesce,
)
from app.sim.state import (
    NO_PRESET,
    Body,
    Clock,
    ControllerFactory,
    IrRays,
    NetworkState,
    PresetState,
    SimSettings,
    SimulationFactory,
    Snapshot,
    damage_state,
)
from app.sim.worker import Worker
from neuro import ControllerLike
from robot.sensors import ir_rays

log = logging.getLogger(__name__)

# A failure within this many control periods of a reset pauses the lab instead of resetting
# again: the same failure would only repeat.
RETRY_STEPS = 25
# Rolling window of the live plots, in simulated seconds.
PLOT_WINDOW_S = 10.0
# New simulations (arena, wheels, start pose, preset) are built at most this often: a page
# that changes the arena 100 times a second gets the latest one, not a queue of 100 builds.
REBUILD_INTERVAL_S = 1.0
RESET_INTERVAL_S = 0.2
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
        self.events: queue.Queue[tuple[str, str]] = queue.Queue()  # (title, body) for the page
        self.notices: collections.deque[tuple[str, str]] = collections.deque(maxlen=50)

        self._inputs = {"I1": -1.0, "I2": -1.0, "I3": 0.0, "I4": 0.0, "I5": 0.0}
        if settings.posture == "dormant":
            self._inputs["I4"] = 1.0
        self._autonomous = False
        self._running = True
        self._speed = 1.0
        self._preset: Preset | None = None
        self._preset_t0 = 0.0
        self._preset_phase = ""
        self._generation = 0
        self._seq = 0
        self._run = 0
        self._recovered_run = -1  # run that began with a recovery from a failure
        self._steps = 0
        self._total_steps = 0
        self._last_step_request = -math.inf  # wall time of the last StepOnce applied
        self._last_reset = -math.inf
        # Model rebuilds: requests waiting for their turn, the build in progress (on a thread
        # of its own, so the running simulation keeps real time meanwhile) and when the last
        # one began.
        self._pending_rebuilds: list[Request] = []
        self._folded: tuple[SimSettings, Preset | None, float | None] | None = None
        self._building: concurrent.futures.Future | None = None
        self._builder = concurrent.futures.ThreadPoolExecutor(1, "trisphere-build")
        self._last_rebuild = -math.inf
        # The network: its version (one per installed controller), since when it runs, and an
        # edit built from this period's requests, installed once they are all applied.
        self._network_version = 0
        self._network_since = 0.0
        self._edited: Any = None
        self.hands = hands.Hands(self.dt)  # a push in progress (loop thread only)
        self._rtf = pacing.RateMeter()
        self._behind_since: float | None = None
        self._anchor_wall = self._pace_start = time.perf_counter()
        self._anchor_steps = 0

        # Every row the simulation records goes to the spool (disk) and, in the same columns,
        # to the plots' rolling window; sim.trace itself is cleared after each period.
        self.spool = TraceSpool(directory=trace_dir)
        self.plot_window = RollingWindow(
            self.spool.columns, capacity=max(2, round(plot_window_s * control_hz))
        )
        self.compare = Comparison(
            make_simulation,
            make_controller,
            divergence_errors=divergence_errors,
            plot_rows=self.plot_window.capacity,
            trace_dir=None if trace_dir is None else str(Path(trace_dir) / SECOND_ROBOT_DIR),
        )
        self.sim = self._build(settings, network, since=0.0)  # the first network, from t = 0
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

    def start(self) -> None:
        self._anchor(time.perf_counter())
        super().start()

    def stop(self, timeout: float = 2.0) -> None:
        super().stop(timeout)
        self._builder.shutdown(wait=False, cancel_futures=True)
        self.spool.close()
        self.compare.close()

    # -- loop thread ---------------------------------------------------------------------

    def _main(self) -> None:
        while not self._stop.is_set():
            now = time.perf_counter()
            wait = 0.05
            if self._running:
                wait = pacing.seconds_until_next_step(
                    self._steps_since_anchor * self.dt,
                    now - self._anchor_wall,
                    self._speed,
                    self.dt,
                )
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
            if self._edited is not None:
                try:
                    self._install(self._edited)
                except Exception:
                    log.exception("installing the edited network failed")
                self._edited = None
            try:
                self._rebuild_when_due()
                self._advance()
            except Exception:
                log.exception("simulation loop error")
                self._recover("The simulation raised an error and was reset.")

    def _respond(self) -> None:
        """Run the next control period now if pacing allows (``pacing.may_step_early``): an
        input then reaches the motor neurons within milliseconds, not up to a period later."""
        now = time.perf_counter()
        sim_elapsed = self._steps_since_anchor * self.dt
        if not self._running or self._building is not None or self._pending_rebuilds:
            return
        if not pacing.may_step_early(sim_elapsed, now - self._anchor_wall, self._speed):
            return
        try:
            if self._step_once():
                self._publish(time.perf_counter())
        except Exception:
            log.exception("simulation loop error")
            self._recover("The simulation raised an error and was reset.")

    @property
    def _steps_since_anchor(self) -> int:
        return self._total_steps - self._anchor_steps

    def _anchor(self, now: float, *, dropping_backlog: bool = False) -> None:
        """Restart pacing from now. A user action (start, resume, speed, reset) also restarts
        the grace period of the "cannot keep real time" warning; dropping a backlog does not."""
        self._anchor_wall = now
        self._anchor_steps = self._total_steps
        if not dropping_backlog:
            self._pace_start = now

    def _advance(self) -> None:
        now = time.perf_counter()
        if not self._running:
            self._rtf.reset(now)
            self._behind_since = None
            return
        sim_elapsed = self._steps_since_anchor * self.dt
        wall_elapsed = now - self._anchor_wall
        n = pacing.steps_due(sim_elapsed, wall_elapsed, self._speed, self.dt)
        for _ in range(n):
            if not self._step_once():
                return
        if n:
            now = time.perf_counter()
            if pacing.should_drop_backlog(
                self._steps_since_anchor * self.dt, now - self._anchor_wall, self._speed
            ):
                self._anchor(now, dropping_backlog=True)
            self._publish(now)

    def _step_once(self) -> bool:
        """One control period; False if the simulation diverged and was reset."""
        sim = self.sim
        if self._preset is not None:
            t = sim.time - self._preset_t0
            if t >= self._preset.duration_s:
                self._notify(("Preset finished", self._preset.title))
                self._preset = None
            else:
                self._inputs.update(inputs_at(self._preset, t))
                self._preset_phase = self._preset.phases[phase_at(self._preset, t)].label
        sim.ir_drives_inputs = self._autonomous
        sim.inputs = np.array([self._inputs[n] for n in INPUT_NAMES])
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
        self._total_steps += 1
        problem = self.compare.step(self._inputs, self._autonomous)
        if problem:
            self._notify(("Second robot reset", problem))
        now = time.perf_counter()
        self._rtf.add(now, self.dt)
        self._record()
        return True

    def _record(self) -> None:
        """Hand the rows the simulation recorded this period (``sim.trace``, numbered with the
        lab's run) to the spool and the plots, and clear them from the simulation."""
        trace = self.sim.trace
        if not len(trace):
            return
        trace["run"][:] = self._run
        failed = self.spool.error
        self.plot_window.append(self.spool.write(trace))
        trace.clear()
        if self.spool.error and not failed:
            self._notify(
                (
                    "Recording stopped",
                    f"The traces could not be written ({self.spool.error}); the simulation "
                    "goes on, and the download holds the rows recorded until now.",
                )
            )

    def _activity(self) -> dict[str, float]:
        return {str(k): float(v) for k, v in self.sim.controller.activity.items()}

    def _fed_inputs(self) -> tuple[float, ...]:
        """The inputs the controller actually received (IR values in autonomous mode)."""
        return tuple(float(v) for v in self.sim.inputs)

    def _recover(self, message: str) -> None:
        """Reset to a safe state after a divergence; traces are kept.

        A simulation that fails again within RETRY_STEPS of its reset is not retried in a
        tight loop: the lab pauses and says so, and the user can change settings or reset.
        """
        log.warning("%s (t = %.2f s)", message, self.sim.time)
        self._preset = None
        self.sim.trace.clear()  # the failed period's row is not recorded
        repeated = self._run == self._recovered_run and self._steps < RETRY_STEPS
        try:
            self.sim = self._build(self.settings, self.sim.controller)
        except Exception:
            log.exception("rebuilding the simulation failed")
        if repeated:
            self._running = False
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
        self._network_since = float(self.sim.time)
        now = time.perf_counter()
        self._pace_start = now
        self._rtf.reset(now)
        self._behind_since = None
        self.plot_window.clear()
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

    def _construct(self, settings: SimSettings) -> SimulationLike:
        """A new simulation and controller for the settings (on any thread: touches no state)."""
        sim = self._make_simulation(settings, self._make_controller(settings.network))
        self.compare.prepare(settings)  # the second robot, built on the same thread
        return sim

    def _build(
        self, settings: SimSettings, controller: Any = None, *, since: float | None = None
    ) -> SimulationLike:
        """A new simulation; with ``controller``, driven by it (restarted) instead of a new one:
        a rebuilt world keeps the network and its edits. ``since``: see :meth:`_adopt`."""
        sim = self._construct(settings)
        if controller is not None:
            sim.controller = controller
        return self._adopt(sim, settings, since=since)

    def _adopt(
        self, sim: SimulationLike, settings: SimSettings, *, since: float | None = None
    ) -> SimulationLike:
        """``sim`` becomes the next generation; its network runs ``since`` that time (None:
        the time of the simulation it replaces, ``self.sim``)."""
        self._generation += 1
        self._describe(sim.controller, self.sim.time if since is None else since)
        return sim

    def _rebuild_when_due(self) -> None:
        """Fold the waiting rebuild requests into one new simulation, build it on the builder
        thread, and swap it in once it is ready (at most one build per REBUILD_INTERVAL_S)."""
        building = self._building
        if building is not None:
            if not building.done():
                return
            self._building = None
            assert self._folded is not None  # folded when the build began
            settings, preset, i4 = self._folded
            try:
                sim = building.result()
                # The new world runs the network that runs now, with its edits (it may have
                # been changed while the model was being built).
                settings = replace(settings, network=self.settings.network)
                old_config = self.settings.arena_config
                old = self.sim
                same = replace(settings, arena_config=old_config) == self.settings
                keep = preset is None and same
                outputs = dict(old.controller.activity)
                sim.controller = self.sim.controller
                if hasattr(sim, "take_damage"):  # the same robot, broken where it was
                    sim.take_damage(old)
                if keep:  # only the arena changed: the robot goes on where it is
                    self._keep_robot(old, sim, outputs)
                depth = hands.penetration_m(sim.model, sim.data)
                if depth > hands.PLACE_TOLERANCE_M:  # MuJoCo would throw it out
                    blocked = self._start_depth(sim)
                    if blocked is not None:
                        raise ValueError(
                            f"the new arena puts an obstacle {depth * 1000:.0f} mm into the "
                            f"robot and {blocked * 1000:.0f} mm into its start; the arena "
                            "is left as it was"
                        )
                    sim.reset()
                    self._notify((
                        "Robot moved to the start",
                        f"the new arena put a wall or an obstacle {depth * 1000:.0f} mm "
                        "into the robot where it stood",
                    ))  # fmt: skip
                self.sim = self._adopt(sim, settings)
                self.settings = settings
            except Exception as exc:  # e.g. an arena the robot package does not offer after all
                log.warning("could not build the simulation for %s: %s", settings, exc)
                self._notify(("Could not rebuild", str(exc)))
            else:
                if i4 is not None:
                    self._inputs["I4"] = i4
                if preset is not None:
                    self._begin_preset(preset)
            self._after_reset()
            return
        now = time.perf_counter()
        if not self._pending_rebuilds or now - self._last_rebuild < REBUILD_INTERVAL_S:
            return
        self._folded = self._fold(self._pending_rebuilds)
        self._pending_rebuilds = []
        self._last_rebuild = now
        self._preset = None
        self._building = self._builder.submit(self._construct, self._folded[0])

    def _fold(self, requests: Sequence[Request]) -> tuple[SimSettings, Preset | None, float | None]:
        """The settings, preset and I4 that a run of rebuild requests amounts to."""
        settings, preset, i4 = self.settings, None, None
        for request in requests:
            match request:
                case Rebuild(arena, wheels, mechanics):
                    settings = replace(
                        settings,
                        arena=arena or settings.arena,
                        wheels=wheels or settings.wheels,
                        mechanics=mechanics or settings.mechanics,
                    )
                    preset = None
                case SetStart(posture, pose):
                    settings = replace(settings, posture=posture, pose=pose)
                    i4 = 1.0 if posture == "dormant" else 0.0
                    preset = None
                case SetArena(config, arena):
                    settings = replace(settings, arena_config=config, arena=arena or settings.arena)
                case RunPreset(name):
                    preset = PRESETS[name]
                    settings = replace(
                        settings, arena=preset.arena, posture=preset.posture, pose=None
                    )
                    i4 = None
                case SetCompare():
                    settings = replace(settings, compare=request if request.controller else None)
        return settings, preset, i4

    def _keep_robot(
        self, old: SimulationLike, new: SimulationLike, outputs: dict[str, float]
    ) -> None:
        """Put the robot of ``new`` (a rebuilt arena) where it is in ``old``, its controller's
        neurons as they were (``outputs``); a simulation that cannot (``take_state`` says so:
        another robot) starts at its start pose."""
        if not new.take_state(old):
            return
        new.controller.set_state([outputs.get(n, 0.0) for n in new.controller.neurons])

    def _describe(self, controller: ControllerLike, since: float) -> None:
        """Cache the controller's name and static structure for the status, diagram, plots;
        a new network version begins here, running since simulated time ``since``."""
        groups = {str(k): tuple(v) for k, v in controller.groups.items()}
        connections = tuple((str(s), str(t), float(w)) for s, t, w in controller.connections)
        self._network = (controller.name, groups, connections)
        self._network_version += 1
        self._view = net.make_view(controller, self._network_version)
        self._network_since = float(since)

    def _install(self, controller: ControllerLike, *, keep_state: bool = True) -> None:
        """Drive the simulation with ``controller`` from the next period on. With
        ``keep_state`` its neurons take the outputs of the running network's (same names),
        so the robot goes on as it was, only with the new weights; the simulation begins a
        new trace segment whose metadata names the new network."""
        old = self.sim.controller
        self.sim.controller = controller  # restarts it (and the trace segment)
        if keep_state:
            net.carry_state(old, controller)
        self._describe(controller, self.sim.time)
        self._publish(time.perf_counter())

    def _edit(self, request: Request) -> None:
        """Fold one network edit into the network installed after this period's requests; a
        refused edit changes nothing and says why on every page."""
        base = self._edited if self._edited is not None else self.sim.controller
        if isinstance(request, LoadNetwork):
            self._load(request)
            return
        if not net.editable(base):
            self._notify(("Edit refused", f"The {self._network[0]} controller has no weights."))
            return
        try:
            match request:
                case SetWeight(source, target, value) if source == net.BIAS:
                    new = net.edited(base, biases={target: value})
                case SetWeight(source, target, value):
                    new = net.edited(base, weights={(source, target): value})
                case AddSynapse(source, target, weight):
                    new = net.edited(base, extra_synapses=[(source, target, weight)])
                case RemoveSynapse(source, target):
                    new = net.edited(base, remove_synapses=[(source, target)])
                case Revert(key):
                    new = net.reverted(base, None if key is None else [key])
                case ApplyTeaching(name):
                    new = net.edited(base, **neuro.TEACHING[name])
                case _:
                    return
        except ValueError as exc:
            self._notify(("Edit refused", str(exc)))
            return
        self._edited = new

    def _load(self, request: LoadNetwork) -> None:
        """Run a network read from a file from now on (restarted: its neurons may differ)."""
        self._edited = None
        controller = request.controller
        kind, without, optional = net.structure(controller)
        self.settings = replace(
            self.settings,
            network=SetNetwork(kind, without, optional),
        )
        self._install(controller, keep_state=False)
        count = len(self._view.changes)
        self._notify(
            (
                "Network loaded",
                f"{request.source}: {controller.name}"
                + (
                    f" ({count} change{'s' if count != 1 else ''} from the paper's)"
                    if count
                    else ""
                ),
            )
        )

    def _apply(self, request: Request) -> None:
        log.debug("applying %s", request)
        now = time.perf_counter()
        match request:
            case SetInput(name, value):
                if self._preset is not None:
                    self._notify(("Preset stopped", "An input was changed by hand."))
                    self._preset = None
                if not (self._autonomous and name in ("I1", "I2")):
                    self._inputs[name] = value
            case SetAutonomous(enabled):
                if self._autonomous and not enabled:
                    # Hand control back where the sensors left it, which is also what the
                    # I1/I2 sliders show at that moment.
                    fed = self._latest.network.inputs
                    self._inputs["I1"], self._inputs["I2"] = float(fed[0]), float(fed[1])
                self._autonomous = enabled
                self._publish(now)
            case SetRunning(running):
                if running and not self._running:
                    self._anchor(now)
                    self._rtf.reset(now)
                self._running = running
                self._publish(now)
            case StepOnce():
                self._running = False
                if now - self._last_step_request >= self.dt and self._step_once():
                    self._last_step_request = now
                    self._publish(now)
            case SetSpeed(speed):
                self._speed = speed
                self._anchor(now)
                self._rtf.reset(now)
            case Reset():
                # A reset costs a few milliseconds; a page pressing Reset 200 times a second
                # gets one per RESET_INTERVAL_S (the robot was just put back anyway).
                if now - self._last_reset >= RESET_INTERVAL_S:
                    self._last_reset = now
                    self._preset = None
                    if self._reset_sim():
                        self._after_reset()
            case Rebuild() | SetStart() | RunPreset() | SetCompare() | SetArena():
                self._pending_rebuilds.append(request)
            case SetNetwork():
                self.settings = replace(self.settings, network=request)
                controller = self._make_controller(request)
                old = self._edited if self._edited is not None else self.sim.controller
                self._edited = None
                if net.editable(old) and net.editable(controller) and net.changes(old):
                    # The edits go on in the new structure, where they still apply.
                    controller, skipped = net.carried(old, controller)
                    if skipped:
                        self._notify(
                            (
                                "Some edits do not apply",
                                f"{controller.name} has no place for: "
                                + "; ".join(skipped[:5])
                                + (" ..." if len(skipped) > 5 else ""),
                            )
                        )
                self._install(controller, keep_state=False)
            case _ if isinstance(request, NETWORK_EDITS):
                self._edit(request)
            case StopPreset():
                self._preset = None
                self._publish(now)
            case Branch():
                self._branch(request)
            case Push():
                self.hands.request(request, float(self.sim.time), now)
            case Place():
                self._place(request)
            case SetDamage() | Repair() | SetLearning() | ResetLearning():
                self._damage(request)
                self._publish(now)

    def _damage(self, request: Request) -> None:
        """Break or repair a part, or switch learning, on the running robot."""
        sim: Any = self.sim
        if not hasattr(sim, "damage"):
            self._notify(("No damage here", "this simulation has no damage model"))
            return
        try:
            match request:
                case SetDamage(part, kind, amount):
                    sim.damage(part, kind, amount)
                case Repair(part):
                    sim.repair(part)
                case SetLearning(on, rate):
                    sim.set_learning(on, rate)
                case ResetLearning():
                    sim.reset_learning()
        except ValueError as exc:
            self._notify(("Cannot apply that", str(exc)))

    def _place(self, request: Place) -> None:
        """Put the robot where the page clicked, at rest, in its configuration."""
        try:
            hands.place(self.sim, request)
        except ValueError as exc:
            self._notify(("Cannot place the robot", str(exc)))
            return
        self.hands.end()
        self._publish(time.perf_counter())

    def _branch(self, request: Branch) -> None:
        """Go on from a recorded row as a new run (``sim.restore``): the rows recorded after
        it keep their run number, so the abandoned future stays in the traces as its own run."""
        sim, settings = self.sim, self.settings
        if request.simulation is not None:
            sim, settings = request.simulation, request.settings
            if request.controller is not None:
                sim.controller = request.controller
        try:
            sim.restore(request.trace, request.row)
        except (ValueError, AttributeError) as exc:
            self._notify(("Cannot resume from there", str(exc)))
            return
        sim.trace.clear()  # the rows up to the branch are recorded already (or in the file)
        if sim is not self.sim:
            self.sim = self._adopt(sim, settings)
            self.settings = settings
        self._inputs = dict(zip(INPUT_NAMES, (float(v) for v in sim.inputs), strict=True))
        self._autonomous = bool(sim.ir_drives_inputs)
        self._preset = None
        self._running = True
        self._after_reset(placed=True)
        end = request.row + 1  # the plots show the rows up to the branch
        rows = request.trace.copy(max(0, end - self.plot_window.capacity), end)
        self.plot_window.append(self.spool.rows(rows))
        self._anchor(time.perf_counter())

    def _start_depth(self, sim: SimulationLike) -> float | None:
        """How deep (m) the robot would be inside an obstacle at its start pose
        (``hands.depth_at``), or None where it would be free."""
        start = getattr(sim, "start_pose", None)
        if start is None:
            return None
        depth = hands.depth_at(sim, *(float(v) for v in start))
        return depth if depth > hands.PLACE_TOLERANCE_M else None

    def _reset_sim(self) -> bool:
        """Back to the start pose with the controller restarted (rebuilt if reset fails);
        refused, the robot left where it is, while an obstacle stands on the start pose.
        ``sim.reset`` restarts the controller itself (and warms it up, as a new simulation
        does), so a reset robot is a fresh one."""
        blocked = self._start_depth(self.sim)
        if blocked is not None:
            self._notify((
                "Reset refused",
                f"an obstacle stands {blocked * 1000:.0f} mm into the robot at its start "
                "pose; move the obstacle or choose another start",
            ))  # fmt: skip
            return False
        try:
            self.sim.reset()
        except Exception:
            log.exception("reset failed; rebuilding")
            self.sim = self._build(self.settings)
        return True

    def _begin_preset(self, preset: Preset) -> None:
        """Start a preset's scripted inputs on the simulation just built for it."""
        self._autonomous = preset.autonomous
        self._inputs.update(inputs_at(preset, 0.0))
        self._preset = preset
        self._preset_t0 = self.sim.time
        self._preset_phase = preset.phases[0].label
        self._running = True
        self._notify(("Preset started", preset.title))

    def _notify(self, notice: tuple[str, str]) -> None:
        """Tell every page (title, body); also kept in ``notices``."""
        self.notices.append(notice)
        self.events.put(notice)

    def _publish(self, now: float) -> None:
        self._latest = self._snapshot(now)

    def _snapshot(self, now: float) -> Snapshot:
        sim = self.sim
        names, origin, end, dist = ir_rays(sim.model, sim.data)
        activity = self._activity()
        rtf = self._rtf.rate(now) if self._running else 0.0
        behind = self._running and pacing.is_behind(rtf, self._speed)
        young = now - self._pace_start < pacing.BEHIND_GRACE_S
        if behind and not young:
            if self._behind_since is None:
                self._behind_since = now
        else:
            self._behind_since = None
        since = self._behind_since
        lagging = since is not None and now - since >= pacing.BEHIND_GRACE_S
        preset = self._preset
        elapsed = sim.time - self._preset_t0 if preset else 0.0
        self._seq += 1
        return Snapshot(
            clock=Clock(
                seq=self._seq,
                generation=self._generation,
                wall_time=now,
                sim_time=float(sim.time),
                running=self._running,
                speed=self._speed,
                dt=self.dt,
                steps=self._steps,
                total_steps=self._total_steps,
                late_s=(
                    now - self._anchor_wall - self._steps_since_anchor * self.dt / self._speed
                    if self._running
                    else 0.0
                ),
                run=self._run,
                rtf=rtf,
                behind=lagging,
            ),
            body=Body(
                model=sim.model,
                qpos=sim.data.qpos.copy(),
                xpos=sim.data.xpos.copy(),
                xquat=sim.data.xquat.copy(),
                push=self.hands.shown(),
            ),
            ir=IrRays(names=names, origin=origin, end=end, distance=dist),
            network=NetworkState(
                inputs=self._fed_inputs(),
                activity=activity,
                autonomous=self._autonomous,
                controller_name=self._network[0],
                groups=self._network[1],
                connections=self._network[2],
                view=self._view,
                since=self._network_since,
            ),
            preset=(
                PresetState(name=preset.name, phase=self._preset_phase, elapsed=elapsed)
                if preset
                else NO_PRESET
            ),
            mode=str(sim.mode),
            note=str(sim.note),
            settings=self.settings,
            compare=self.compare.view(),
            damage=damage_state(sim),
            rebuilding=self._building is not None or bool(self._pending_rebuilds),
        )
