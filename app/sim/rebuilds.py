"""New simulations for new settings (arena, wheels, mechanics, start pose, preset, compare).

Building a MuJoCo model takes long enough to stall real time, so :class:`Rebuilder` builds it
on a thread of its own while the running simulation goes on, and the loop swaps the new one in
between two periods (:func:`hand_over`: the network, the damage and, where only the arena
changed, the robot's state go with it). The requests that ask for a rebuild wait their turn and
fold into one build: a page that changes the arena 100 times a second gets the latest one, not
a queue of 100 builds.
"""

from __future__ import annotations

import concurrent.futures
import math
from collections.abc import Callable, Sequence
from dataclasses import replace

from app.sim import hands
from app.sim.presets import PRESETS, Preset
from app.sim.protocols import SimulationLike
from app.sim.requests import Rebuild, Request, RunPreset, SetArena, SetCompare, SetStart
from app.sim.state import ControllerFactory, Notice, SimSettings, SimulationFactory

# New simulations are built at most this often (see the module docstring).
REBUILD_INTERVAL_S = 1.0

# What a run of rebuild requests amounts to: the settings to build, the preset to start on the
# new simulation and the I4 its start posture asks for (None: leave I4 as it is).
Folded = tuple[SimSettings, Preset | None, float | None]


def fold(settings: SimSettings, requests: Sequence[Request]) -> Folded:
    """The settings, preset and I4 that ``requests``, applied to ``settings``, amount to."""
    preset: Preset | None = None
    i4: float | None = None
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
                settings = replace(settings, arena=preset.arena, posture=preset.posture, pose=None)
                i4 = None
            case SetCompare():
                settings = replace(settings, compare=request if request.controller else None)
    return settings, preset, i4


class Rebuilder:
    """The rebuild requests waiting their turn and the one build in progress (loop thread;
    the build itself runs on thread ``trisphere-build``)."""

    def __init__(
        self,
        make_simulation: SimulationFactory,
        make_controller: ControllerFactory,
        prepare_second: Callable[[SimSettings], None],
    ) -> None:
        """``prepare_second``: builds the second robot (compare) for the settings, on the same
        thread as the first."""
        self._make_simulation = make_simulation
        self._make_controller = make_controller
        self._prepare_second = prepare_second
        self._waiting: list[Request] = []
        self._folded: Folded | None = None
        self._building: concurrent.futures.Future[SimulationLike] | None = None
        self._executor = concurrent.futures.ThreadPoolExecutor(1, "trisphere-build")
        self._last = -math.inf  # wall time the last build began

    def construct(self, settings: SimSettings) -> SimulationLike:
        """A new simulation and controller for the settings (on any thread: touches no state)."""
        sim = self._make_simulation(settings, self._make_controller(settings.network))
        self._prepare_second(settings)
        return sim

    def wait(self, request: Request) -> None:
        """Queue a rebuild request for the next build."""
        self._waiting.append(request)

    @property
    def busy(self) -> bool:
        """A new simulation is waiting for its turn or being built."""
        return self._building is not None or bool(self._waiting)

    @property
    def building(self) -> bool:
        return self._building is not None

    def start_if_due(self, settings: SimSettings, now: float) -> bool:
        """Fold the waiting requests into one build on ``settings`` and start it, unless none
        waits or the last build began less than REBUILD_INTERVAL_S ago."""
        if not self._waiting or now - self._last < REBUILD_INTERVAL_S:
            return False
        self._folded = fold(settings, self._waiting)
        self._waiting = []
        self._last = now
        self._building = self._executor.submit(self.construct, self._folded[0])
        return True

    def finished(self) -> tuple[concurrent.futures.Future[SimulationLike], Folded] | None:
        """The build that has finished (its future: ``result()`` raises what the build
        raised) and what it was folded from, once; None while it runs or none does."""
        building = self._building
        if building is None or not building.done():
            return None
        self._building = None
        assert self._folded is not None  # folded when the build began
        return building, self._folded

    def shutdown(self) -> None:
        self._executor.shutdown(wait=False, cancel_futures=True)


def hand_over(old: SimulationLike, new: SimulationLike, *, keep_robot: bool) -> Notice | None:
    """Make ``new`` (a rebuilt world) go on from ``old``: it runs the same controller (with its
    edits) and the same robot, broken where it was; with ``keep_robot`` (only the arena
    changed) the robot stands where it stood, its neurons as they were. A robot the new arena
    would put inside a wall or an obstacle goes back to its start (the notice says so); where
    its start is blocked too, ValueError, and the arena is left as it was."""
    outputs = dict(old.controller.activity)
    new.controller = old.controller
    if hasattr(new, "take_damage"):  # the same robot, broken where it was
        new.take_damage(old)
    # A simulation that cannot take the robot's state (``take_state`` says so: another robot)
    # starts at its start pose.
    if keep_robot and new.take_state(old):
        new.controller.set_state([outputs.get(n, 0.0) for n in new.controller.neurons])
    depth = hands.penetration_m(new.model, new.data)
    if depth > hands.PLACE_TOLERANCE_M:  # MuJoCo would throw the robot out
        blocked = hands.start_depth(new)
        if blocked is not None:
            raise ValueError(
                f"the new arena puts an obstacle {depth * 1000:.0f} mm into the robot and "
                f"{blocked * 1000:.0f} mm into its start; the arena is left as it was"
            )
        new.reset()
        return (
            "Robot moved to the start",
            f"the new arena put a wall or an obstacle {depth * 1000:.0f} mm into the robot "
            "where it stood",
        )
    return None
