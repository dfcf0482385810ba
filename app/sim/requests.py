"""Requests from the GUI to the simulation loop: one frozen dataclass per kind of change,
the ranges their values must lie in, and :func:`coalesce`, which folds a batch of them.

A page's value becomes a request only through ``app.sim.controls.sanitize``, which checks it
against these ranges; a request the loop receives is therefore always valid.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import neuro
import neuro.controller as neuro_controller

# Paper's input neurons: index in the controller's input vector, range, and meaning.
InputName = Literal["I1", "I2", "I3", "I4", "I5"]
INPUT_NAMES: tuple[InputName, ...] = ("I1", "I2", "I3", "I4", "I5")
INPUT_RANGES: dict[str, tuple[float, float]] = {
    "I1": (-1.0, 1.0),  # left IR: -1 nothing seen, +1 obstacle touching
    "I2": (-1.0, 1.0),  # right IR
    "I3": (0.0, 1.0),  # 0 wheels, 1 legs
    "I4": (0.0, 1.0),  # 0 transformed, 1 dormant
    "I5": (0.0, 1.0),  # 0 sidestep right, 1 sidestep left
}
SPEED_RANGE = (0.1, 4.0)  # simulated seconds per wall second
POSE_RANGE_M = 5.0  # start position limit (m), well beyond the arenas
NETWORK_MODULES = ("MRC", "VRN", "CPG", "PSN")
CONTROLLER_KINDS = tuple(neuro.KINDS)  # "network", "no-memory", "braitenberg"
START_POSTURES = ("transformed", "dormant")
# A weight or bias set in the page, the range a network file's numbers must lie in too (the
# paper's largest |w| is 8).
WEIGHT_RANGE = neuro.files.VALUE_RANGE
BIAS = neuro_controller.BIAS  # the source of a bias in an edit: ("bias", neuron)
# A push from the page: at most this force (N; the robot weighs about 24 N, and the loop also
# keeps a push below its weight, see app.sim.hands), at a point at most this far out (m).
MAX_PUSH_N = 15.0
PUSH_RANGE_M = POSE_RANGE_M + 1.0


class InvalidRequest(ValueError):
    """A GUI value that cannot be applied; the message says why."""


@dataclass(frozen=True)
class SetInput:
    name: str  # "I1".."I5"
    value: float


@dataclass(frozen=True)
class SetAutonomous:
    enabled: bool  # IR sensors drive I1/I2


@dataclass(frozen=True)
class SetRunning:
    running: bool


@dataclass(frozen=True)
class StepOnce:
    pass


@dataclass(frozen=True)
class Reset:
    pass


@dataclass(frozen=True)
class SetSpeed:
    speed: float


@dataclass(frozen=True)
class Rebuild:
    """Build a new simulation (arena, wheel model, mechanics or start pose changed)."""

    arena: str | None = None
    wheels: str | None = None
    mechanics: str | None = None


@dataclass(frozen=True)
class SetStart:
    posture: str
    pose: tuple[float, float, float] | None  # x (m), y (m), yaw (deg); None = arena default


@dataclass(frozen=True)
class SetNetwork:
    kind: str = "network"  # one of CONTROLLER_KINDS
    without: frozenset[str] = field(default_factory=frozenset)
    optional_synapses: bool = False


@dataclass(frozen=True)
class SetWeight:
    """Change one weight (``source -> target``) or, with ``source == "bias"``, the bias of
    ``target``, in the running network; the neurons keep their state."""

    source: str
    target: str
    value: float


@dataclass(frozen=True)
class AddSynapse:
    source: str
    target: str
    weight: float


@dataclass(frozen=True)
class RemoveSynapse:
    source: str
    target: str


@dataclass(frozen=True)
class Revert:
    """Undo one change from the paper's network (``("bias", neuron)`` for a bias), or every
    change when ``key`` is None."""

    key: tuple[str, str] | None = None


@dataclass(frozen=True)
class ApplyTeaching:
    name: str  # a key of neuro.TEACHING


@dataclass(frozen=True, eq=False)
class LoadNetwork:
    """Run this network (a ``neuro.Controller`` read from a file) from now on."""

    controller: Any
    source: str  # the file's name, for the notice


@dataclass(frozen=True, eq=False)
class Branch:
    """Go on from row ``row`` of ``trace`` (a ``robot.Trace`` with state) as a new run; the
    rows recorded after it stay recorded under the old run number.

    ``simulation``, ``settings`` and ``controller``: a simulation built for a saved run's
    model, the settings it was built from and the controller the run had (``None``: go on
    in the running simulation, with the running controller)."""

    trace: Any
    row: int
    simulation: Any = None
    settings: Any = None
    controller: Any = None


@dataclass(frozen=True)
class Push:
    """Push the robot with ``force`` (N, world frame) at ``point`` (m, world frame) until the
    page renews or ends it, for a bounded time (see ``app.sim.hands``); ``force`` None ends it."""

    point: tuple[float, float, float] | None = None
    force: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class Place:
    """Put the robot at (x, y) (m) facing ``yaw_deg`` at rest, keeping its configuration;
    a None keeps that coordinate (or the heading) as it is."""

    x: float | None = None
    y: float | None = None
    yaw_deg: float | None = None


@dataclass(frozen=True)
class SetCompare:
    """Run a second robot beside the first from the same start (``app.sim.compare``), or none.

    ``controller``: a kind of ``neuro.KINDS``, ``"file"`` (the network ``network``, read from
    the file ``source``), or None for no second robot. ``wheels``, ``mechanics``: its wheel
    model and mechanics; None: the first robot's."""

    controller: str | None = None
    wheels: str | None = None
    mechanics: str | None = None
    network: Any = field(default=None, compare=False)  # a template: copied, never stepped
    source: str = ""


COMPARE_OFF = "off"
COMPARE_SAME = "same"  # the second robot's wheels or mechanics: as the first one's


@dataclass(frozen=True, eq=False)
class SetArena:
    """Rebuild the arena with ``config`` (a ``robot.ArenaConfig``, valid already) and, when
    ``arena`` is given, that arena; the robot keeps its state where it can."""

    config: Any
    arena: str | None = None


@dataclass(frozen=True)
class RunPreset:
    name: str


@dataclass(frozen=True)
class StopPreset:
    pass


@dataclass(frozen=True)
class SetDamage:
    """Break ``part`` (robot.damage.PARTS) as ``kind``; ``amount`` the torque left (weak)."""

    part: str
    kind: str
    amount: float | None = None


@dataclass(frozen=True)
class Repair:
    """Repair ``part``, or every part (None)."""

    part: str | None = None


@dataclass(frozen=True)
class SetLearning:
    """Learning after damage on or off, at ``rate`` (neuro.learning)."""

    on: bool
    rate: float = 1.0


@dataclass(frozen=True)
class ResetLearning:
    """Forget the learned weights."""


LEARNING_RATE_RANGE = (0.0, 5.0)


Request = (
    SetInput
    | SetAutonomous
    | SetRunning
    | StepOnce
    | Reset
    | SetSpeed
    | Rebuild
    | SetStart
    | SetNetwork
    | SetWeight
    | AddSynapse
    | RemoveSynapse
    | Revert
    | ApplyTeaching
    | LoadNetwork
    | Branch
    | SetCompare
    | RunPreset
    | StopPreset
    | Push
    | Place
    | SetArena
    | SetDamage
    | Repair
    | SetLearning
    | ResetLearning
)
NETWORK_EDITS = (SetWeight, AddSynapse, RemoveSynapse, Revert, ApplyTeaching, LoadNetwork)
"""Requests that change the running network (applied without a reset)."""


REBUILDS = (Rebuild, SetStart, RunPreset, SetCompare)  # requests that build a new simulation


def _key(request: Request) -> tuple[Any, ...]:
    if isinstance(request, SetInput):
        return (SetInput, request.name)
    if isinstance(request, SetWeight | AddSynapse | RemoveSynapse):
        return (type(request), request.source, request.target)  # the last value of each wins
    if isinstance(request, Revert):
        return (Revert, request.key)
    if isinstance(request, ApplyTeaching):
        return (ApplyTeaching, request.name)
    if isinstance(request, SetDamage | Repair):  # each part's last damage or repair
        return (SetDamage, getattr(request, "part", None))
    if isinstance(request, Place):  # a new position and a new heading in one period: both
        return (Place, request.x is None, request.yaw_deg is None)
    return (type(request),)


def coalesce(requests: Sequence[Request]) -> list[Request]:
    """The requests of one control period with only the latest of each control kept.

    A page sends a slider's value up to 20 times a second and a flooding client far more;
    only the last value of each control matters for the next period, so the loop applies each
    control once (a button press counts once). Requests keep the order of their last arrival.
    Model rebuilds (:data:`REBUILDS`) are all kept: the loop folds them into one new
    simulation and builds it at most every ``REBUILD_INTERVAL_S``.
    """
    last = {_key(r): i for i, r in enumerate(requests) if not isinstance(r, REBUILDS)}
    return [r for i, r in enumerate(requests) if isinstance(r, REBUILDS) or last[_key(r)] == i]
