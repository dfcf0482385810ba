"""What each request does: :meth:`RequestHandler.apply`, one branch per request type.

The loop thread calls it for every request it drains from its queue (``app.sim.loop``), so a
request runs between two control periods and nothing else touches the simulation meanwhile.
Most requests change one collaborator of the loop (the pacer, the inputs, the live network,
the rebuilder, the hands); what only the loop can do with the simulation it owns (step it,
reset it, install a controller, adopt another simulation, publish) is asked of it through
:class:`LoopHost`, which lists exactly that.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import replace
from typing import Any, Protocol

from app.sim.hands import Hands, place, start_depth
from app.sim.history import Recorder
from app.sim.input_feed import InputFeed
from app.sim.live_network import LiveNetwork
from app.sim.pacing import Pacer
from app.sim.protocols import SimulationLike
from app.sim.rebuilds import Rebuilder
from app.sim.requests import (
    NETWORK_EDITS,
    Branch,
    LoadNetwork,
    Place,
    Push,
    Rebuild,
    Repair,
    Request,
    Reset,
    ResetLearning,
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
    StepOnce,
    StopPreset,
)
from app.sim.state import ControllerFactory, Notice, SimSettings, Snapshot

log = logging.getLogger(__name__)

# A reset costs a few milliseconds; a page pressing Reset 200 times a second gets one per
# RESET_INTERVAL_S (the robot was just put back anyway).
RESET_INTERVAL_S = 0.2


class LoopHost(Protocol):
    """What a request may ask of the loop that owns the simulation (``SimulationLoop``); the
    underscored members run on the loop thread only, as every request does."""

    sim: SimulationLike
    settings: SimSettings

    @property
    def latest(self) -> Snapshot: ...

    @property
    def make_controller(self) -> ControllerFactory: ...

    def _notify(self, notice: Notice | None) -> None:
        """Tell every page (None: nothing to tell)."""

    def _publish(self, now: float) -> None:
        """Publish a snapshot now, so pages see the request's effect without a period."""

    def _step_once(self) -> bool:
        """Run one control period (False: it diverged, and the loop recovered)."""

    def _build(self, settings: SimSettings) -> None:
        """Replace the simulation with a new one for ``settings``."""

    def _install(self, controller: Any, *, keep_state: bool = True) -> None:
        """Drive the simulation with ``controller`` from the next period on."""

    def _adopt(self, sim: SimulationLike, settings: SimSettings) -> None:
        """Run ``sim``, built from ``settings``, from now on."""

    def _after_reset(self, *, placed: bool = False) -> None:
        """Begin a new run (``placed``: the second robot starts where the first one is)."""


class RequestHandler:
    """Applies requests to the loop and its collaborators (loop thread only), and keeps the
    rate limits of the requests a page could send in a flood (StepOnce, Reset)."""

    def __init__(
        self,
        loop: LoopHost,
        *,
        pacer: Pacer,
        inputs: InputFeed,
        network: LiveNetwork,
        rebuilds: Rebuilder,
        hands: Hands,
        recorder: Recorder,
    ) -> None:
        self._loop = loop
        self._pacer = pacer
        self._inputs = inputs
        self._network = network
        self._rebuilds = rebuilds
        self._hands = hands
        self._recorder = recorder
        self._last_step_request = -math.inf  # wall time of the last StepOnce applied
        self._last_reset = -math.inf

    def apply(self, request: Request) -> None:
        """Do what ``request`` asks, now (between two control periods)."""
        log.debug("applying %s", request)
        loop, pacer, inputs = self._loop, self._pacer, self._inputs
        now = time.perf_counter()
        match request:
            case SetInput(name, value):
                loop._notify(inputs.set(name, value))
            case SetAutonomous(enabled):
                inputs.set_autonomous(enabled, loop.latest.network.inputs)
                loop._publish(now)
            case SetRunning(running):
                pacer.set_running(running, now)
                loop._publish(now)
            case StepOnce():
                pacer.running = False
                if now - self._last_step_request >= pacer.dt and loop._step_once():
                    self._last_step_request = now
                    loop._publish(now)
            case SetSpeed(speed):
                pacer.set_speed(speed, now)
            case Reset():
                if now - self._last_reset >= RESET_INTERVAL_S:
                    self._last_reset = now
                    inputs.stop_preset()
                    self._reset()
            case Rebuild() | SetStart() | RunPreset() | SetCompare() | SetArena():
                self._rebuilds.wait(request)
            case SetNetwork():
                loop.settings = replace(loop.settings, network=request)
                controller, notice = self._network.switched(
                    request, loop.sim.controller, loop.make_controller
                )
                loop._notify(notice)
                loop._install(controller, keep_state=False)
            case LoadNetwork():
                controller, structure = self._network.loaded(request)
                loop.settings = replace(loop.settings, network=structure)
                loop._install(controller, keep_state=False)
                loop._notify(self._network.loaded_notice(request))
            case _ if isinstance(request, NETWORK_EDITS):
                loop._notify(self._network.edit(request, loop.sim.controller))
            case StopPreset():
                inputs.stop_preset()
                loop._publish(now)
            case Branch():
                self._branch(request)
            case Push():
                self._hands.request(request, float(loop.sim.time), now)
            case Place():
                self._place(request)
            case SetDamage() | Repair() | SetLearning() | ResetLearning():
                loop._notify(self._damage(request))
                loop._publish(now)

    def _reset(self) -> None:
        """Back to the start pose as a new run, the controller restarted (rebuilt if reset
        fails); refused, the robot left where it is, while an obstacle stands on the start
        pose. ``sim.reset`` restarts the controller itself (and warms it up, as a new
        simulation does), so a reset robot is a fresh one."""
        loop = self._loop
        blocked = start_depth(loop.sim)
        if blocked is not None:
            loop._notify((
                "Reset refused",
                f"an obstacle stands {blocked * 1000:.0f} mm into the robot at its start "
                "pose; move the obstacle or choose another start",
            ))  # fmt: skip
            return
        try:
            loop.sim.reset()
        except Exception:
            log.exception("reset failed; rebuilding")
            loop._build(loop.settings)
        loop._after_reset()

    def _damage(self, request: Request) -> Notice | None:
        """Break or repair a part, or switch learning, on the running robot."""
        sim: Any = self._loop.sim
        if not hasattr(sim, "damage"):
            return ("No damage here", "this simulation has no damage model")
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
            return ("Cannot apply that", str(exc))
        return None

    def _place(self, request: Place) -> None:
        """Put the robot where the page clicked, at rest, in its configuration."""
        try:
            place(self._loop.sim, request)
        except ValueError as exc:
            self._loop._notify(("Cannot place the robot", str(exc)))
            return
        self._hands.end()
        self._loop._publish(time.perf_counter())

    def _branch(self, request: Branch) -> None:
        """Go on from a recorded row as a new run (``sim.restore``): the rows recorded after
        it keep their run number, so the abandoned future stays in the traces as its own run."""
        loop = self._loop
        sim, settings = loop.sim, loop.settings
        if request.simulation is not None:
            sim, settings = request.simulation, request.settings
            if request.controller is not None:
                sim.controller = request.controller
        try:
            sim.restore(request.trace, request.row)
        except (ValueError, AttributeError) as exc:
            loop._notify(("Cannot resume from there", str(exc)))
            return
        sim.trace.clear()  # the rows up to the branch are recorded already (or in the file)
        if sim is not loop.sim:
            loop._adopt(sim, settings)
        self._inputs.take_from(sim)
        self._pacer.running = True
        loop._after_reset(placed=True)
        self._recorder.show_up_to(request.trace, request.row + 1)  # up to the branch
        self._pacer.anchor(time.perf_counter())
