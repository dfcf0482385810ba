"""Requests from the GUI to the simulation loop, and their validation in one place.

Every value that arrives from a browser goes through :func:`sanitize` before it reaches the
loop. A websocket client can send anything (a string for a slider, NaN, 1e300, an unknown arena
name), so numbers are clamped to their documented range, non-finite numbers and wrong types are
refused, and choices must be one of the offered options. Refusals raise
:class:`InvalidRequest` with a message that says what was wrong.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import neuro
import neuro.controller as neuro_controller

# Paper's input neurons: index in the controller's input vector, range, and meaning.
INPUT_NAMES = ("I1", "I2", "I3", "I4", "I5")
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
WEIGHT_RANGE = (-20.0, 20.0)  # a weight or bias set in the page; the paper's largest |w| is 8
BIAS = neuro_controller.BIAS  # the source of a bias in an edit: ("bias", neuron)
# A push from the page: at most this force (N; the robot weighs about 24 N, and the loop also
# keeps a push below its weight, see app.hands), at a point at most this far out (m).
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
    page renews or ends it, for a bounded time (see ``app.hands``); ``force`` None ends it."""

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
    """Run a second robot beside the first from the same start (``app.compare``), or none.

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
)
NETWORK_EDITS = (SetWeight, AddSynapse, RemoveSynapse, Revert, ApplyTeaching, LoadNetwork)
"""Requests that change the running network (applied without a reset)."""


def _finite_number(what: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InvalidRequest(f"{what}: expected a number, got {type(value).__name__} {value!r:.40}")
    x = float(value)
    if not math.isfinite(x):
        raise InvalidRequest(f"{what}: expected a finite number, got {x}")
    return x


def clamp_number(what: str, value: Any, lo: float, hi: float) -> float:
    """A finite number clamped to [lo, hi]; refuses NaN, infinities and non-numbers."""
    return min(hi, max(lo, _finite_number(what, value)))


def _bool(what: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise InvalidRequest(f"{what}: expected true/false, got {type(value).__name__}")
    return value


def _choice(what: str, value: Any, choices: Sequence[str]) -> str:
    if not isinstance(value, str) or value not in choices:
        raise InvalidRequest(f"{what}: {value!r:.40} is not one of {', '.join(choices)}")
    return value


@dataclass(frozen=True)
class ControlSpec:
    """What one GUI control accepts from a page, checked before viser or any other tab sees it.

    Kinds: "number" (finite, clamped to [lo, hi]), "bool", "choice" (one of ``choices``),
    "button" (a press: true), "upload" (a file of at most ``hi`` bytes, sent with viser's
    file-transfer messages; a value update is refused).
    """

    label: str
    kind: str
    lo: float = -math.inf
    hi: float = math.inf
    choices: tuple[str, ...] = ()


def check_value(spec: ControlSpec, value: Any) -> Any:
    """The value a control may take, or :class:`InvalidRequest` saying why not."""
    if spec.kind == "number":
        return clamp_number(spec.label, value, spec.lo, spec.hi)
    if spec.kind in ("bool", "button"):
        return _bool(spec.label, value)
    if spec.kind == "choice":
        return _choice(spec.label, value, spec.choices)
    raise InvalidRequest(f"{spec.label}: not a control a page can change")


def check_upload(spec: ControlSpec, size_bytes: Any) -> int:
    """The size of a file a page may upload to this control, or :class:`InvalidRequest`."""
    if spec.kind != "upload":
        raise InvalidRequest(f"{spec.label}: takes no file")
    if isinstance(size_bytes, bool) or not isinstance(size_bytes, int) or size_bytes < 1:
        raise InvalidRequest(f"{spec.label}: a file must have a size of at least one byte")
    if size_bytes > spec.hi:
        raise InvalidRequest(
            f"{spec.label}: {size_bytes} bytes is larger than {int(spec.hi) // 1000} kB"
        )
    return size_bytes


MAX_NETWORK_BYTES = neuro.files.MAX_BYTES  # a network file is about 10 kB
# neuro.files.loads looks up each synapse's line from the top of the file, so reading takes
# time growing with the square of the synapses (0.1 s for 180, 15 s for 2000): a page's file
# is read on a thread of the lab's, so it may have this many at most (about 0.7 s).
MAX_FILE_SYNAPSES = 500


def parse_network(filename: Any, content: Any) -> Any:
    """A network file uploaded from a page, read as ``neuro.load`` reads one.

    Raises:
        InvalidRequest: too large, not UTF-8 text, or not a valid network file; the message
            is one line naming the file (and the line, where ``neuro.files`` knows it).
    """
    name = _file_name(filename)
    if not isinstance(content, bytes | bytearray):
        raise InvalidRequest(f"{name}: no file content")
    if len(content) > MAX_NETWORK_BYTES:
        raise InvalidRequest(
            f"{name}: larger than {MAX_NETWORK_BYTES // 1000} kB, not a network file"
        )
    try:
        text = bytes(content).decode("utf-8")
    except UnicodeDecodeError:
        raise InvalidRequest(f"{name}: not a text file (not UTF-8)") from None
    if text.count("source") > MAX_FILE_SYNAPSES:  # an upper bound of the synapses
        raise InvalidRequest(
            f"{name}: more than {MAX_FILE_SYNAPSES} synapses; the lab reads networks of up to "
            f"{MAX_FILE_SYNAPSES} (the paper's has 85)"
        )
    try:
        return neuro.files.loads(text, name)
    except ValueError as exc:
        raise InvalidRequest(" ".join(str(exc).split())[:300]) from None
    except RecursionError:  # tomllib recurses into nested arrays
        raise InvalidRequest(f"{name}: not valid TOML (nested too deeply)") from None


def _file_name(filename: Any) -> str:
    """A client's file name as it may be shown and logged: its last part, printable, short."""
    text = filename if isinstance(filename, str) else ""
    text = text.replace("\\", "/").rsplit("/", 1)[-1]
    text = "".join(c for c in text if c.isprintable())[:60]
    return text or "the file"


def sanitize(
    control: str,
    value: Any = None,
    *,
    arenas: Sequence[str] = (),
    wheel_models: Sequence[str] = (),
    mechanics: Sequence[str] = (),
    presets: Sequence[str] = (),
    neurons: Sequence[str] = (),
    synapses: Collection[tuple[str, str]] | None = None,
) -> Request:
    """Turn a raw GUI value into a request the loop can apply, or refuse it.

    Args:
        control: which control changed: an input name ("I1".."I5"), "autonomous", "running",
            "step", "reset", "speed", "arena", "wheels", "start", "network", "preset",
            "stop_preset", "push", "place".
        value: the raw value from the GUI; its expected type depends on ``control``. For
            "start" a tuple (posture, x, y, yaw_deg) with x = y = yaw = None for the arena's
            default; for "network" a tuple (kind, removed modules, optional synapses); for
            "weight" (source, target, value) with source "bias" for a bias; for
            "add_synapse" (source, target, weight); for "remove_synapse" and "revert"
            (source, target); for "teaching" a name of ``neuro.TEACHING``; for "push"
            (point, force) in m and N, world frame, or None to end the push; for "place"
            (x, y, yaw_deg), a None keeping that coordinate or the heading.
        arenas, wheel_models, mechanics, presets: the choices currently offered.
        neurons: the running network's neurons, inputs first (what an edit may name).
        synapses: its synapses ``(source, target)``, if known: a synapse to add must not
            exist, one to change or remove must.

    Raises:
        InvalidRequest: the value has the wrong type, is not finite, or is not offered.
    """
    if control in INPUT_RANGES:
        lo, hi = INPUT_RANGES[control]
        return SetInput(control, clamp_number(control, value, lo, hi))
    if control == "autonomous":
        return SetAutonomous(_bool(control, value))
    if control == "running":
        return SetRunning(_bool(control, value))
    if control == "step":
        return StepOnce()
    if control == "reset":
        return Reset()
    if control == "stop_preset":
        return StopPreset()
    if control == "speed":
        return SetSpeed(clamp_number(control, value, *SPEED_RANGE))
    if control == "arena":
        return Rebuild(arena=_choice(control, value, arenas))
    if control == "wheels":
        return Rebuild(wheels=_choice(control, value, wheel_models))
    if control == "mechanics":
        return Rebuild(mechanics=_choice(control, value, mechanics))
    if control == "preset":
        return RunPreset(_choice(control, value, presets))
    if control == "revert_all":
        return Revert(None)
    if control == "teaching":
        return ApplyTeaching(_choice("teaching preset", value, tuple(neuro.TEACHING)))
    if control in ("weight", "add_synapse", "remove_synapse", "revert"):
        return _network_edit(control, value, tuple(neurons), synapses)
    if control == "start":
        return _start(value)
    if control == "push":
        return _push(value)
    if control == "place":
        return _place(value)
    if control == "compare":
        return _compare(value, tuple(wheel_models), tuple(mechanics))
    if control == "network":
        return _network(value)
    raise InvalidRequest(f"unknown control {control!r:.40}")


def _start(value: Any) -> SetStart:
    """(posture, x, y, yaw_deg) as a start pose; x = y = yaw = None: the arena's default."""
    if not isinstance(value, tuple | list) or len(value) != 4:
        raise InvalidRequest("start: expected (posture, x, y, yaw)")
    posture = _choice("start posture", value[0], START_POSTURES)
    if all(v is None for v in value[1:]):
        return SetStart(posture, None)
    x = clamp_number("start x", value[1], -POSE_RANGE_M, POSE_RANGE_M)
    y = clamp_number("start y", value[2], -POSE_RANGE_M, POSE_RANGE_M)
    yaw = _finite_number("start yaw", value[3])
    yaw = (yaw + 180.0) % 360.0 - 180.0
    return SetStart(posture, (x, y, yaw))


def _network(value: Any) -> SetNetwork:
    """(kind, removed modules, optional synapses) as a network choice."""
    if not isinstance(value, tuple | list) or len(value) != 3:
        raise InvalidRequest("network: expected (kind, removed modules, optional synapses)")
    kind = _choice("controller", value[0], CONTROLLER_KINDS)
    removed = value[1]
    if not isinstance(removed, list | tuple | set | frozenset):
        raise InvalidRequest("network: removed modules must be a collection")
    for m in removed:
        _choice("removed module", m, NETWORK_MODULES)
    return SetNetwork(kind, frozenset(removed), _bool("optional synapses", value[2]))


def _vector(what: str, value: Any, limit: float) -> tuple[float, float, float]:
    if not isinstance(value, tuple | list) or len(value) != 3:
        raise InvalidRequest(f"{what}: expected three numbers")
    x, y, z = (clamp_number(what, v, -limit, limit) for v in value)
    return (x, y, z)


def _push(value: Any) -> Push:
    """``None`` (end the push) or (point, force); a larger force is scaled to MAX_PUSH_N."""
    if value is None:
        return Push()
    if not isinstance(value, tuple | list) or len(value) != 2:
        raise InvalidRequest("push: expected (point, force)")
    point = _vector("push point", value[0], PUSH_RANGE_M)
    # Clamped first so that squaring a huge component cannot overflow.
    force = np.array(_vector("push force", value[1], 1e6))
    size = float(np.linalg.norm(force))
    if size > MAX_PUSH_N:
        force *= MAX_PUSH_N / size
    fx, fy, fz = (float(v) for v in force)
    return Push(point, (fx, fy, fz))


def _place(value: Any) -> Place:
    """(x, y, yaw_deg), each None to keep it; x and y clamped to the start pose range."""
    if not isinstance(value, tuple | list) or len(value) != 3:
        raise InvalidRequest("place: expected (x, y, heading)")
    x, y, yaw = value
    if (x is None) != (y is None):
        raise InvalidRequest("place: x and y go together")
    if x is not None:
        x = clamp_number("place x", x, -POSE_RANGE_M, POSE_RANGE_M)
        y = clamp_number("place y", y, -POSE_RANGE_M, POSE_RANGE_M)
    if yaw is not None:
        yaw = (_finite_number("place heading", yaw) + 180.0) % 360.0 - 180.0
    if x is None and yaw is None:
        raise InvalidRequest("place: nothing to change")
    return Place(x, y, yaw)


def _network_edit(
    control: str,
    value: Any,
    neurons: tuple[str, ...],
    synapses: Collection[tuple[str, str]] | None,
) -> Request:
    size = 2 if control in ("remove_synapse", "revert") else 3
    if not isinstance(value, tuple | list) or len(value) != size:
        fields = "(source, target)" if size == 2 else "(source, target, value)"
        raise InvalidRequest(f"{control}: expected {fields}")
    source, target = value[0], value[1]
    inputs = tuple(neuro.INPUTS)
    if control in ("weight", "revert") and source == BIAS:
        _choice("neuron", target, tuple(n for n in neurons if n not in inputs))
    else:
        _choice("source neuron", source, neurons)
        _choice("target neuron", target, tuple(n for n in neurons if n not in inputs))
    if synapses is not None and source != BIAS and control != "revert":
        exists = (source, target) in synapses
        if control == "add_synapse" and exists:
            raise InvalidRequest(f"synapse {source} -> {target} exists already; change its weight")
        if control != "add_synapse" and not exists:
            raise InvalidRequest(f"no synapse {source} -> {target} in the running network")
    if control == "remove_synapse":
        return RemoveSynapse(source, target)
    if control == "revert":
        return Revert((source, target))
    w = clamp_number("weight" if source != BIAS else "bias", value[2], *WEIGHT_RANGE)
    if control == "weight":
        return SetWeight(source, target, w)
    return AddSynapse(source, target, w)


def _compare(value: Any, wheel_models: tuple[str, ...], mechanics: tuple[str, ...]) -> SetCompare:
    """``value``: (what, wheels, mechanics, network, source) with what "off", a kind of
    CONTROLLER_KINDS or "file" (then ``network`` is a controller already read from the file
    ``source``), wheels and mechanics "same" or one offered."""
    if not isinstance(value, tuple | list) or len(value) != 5:
        raise InvalidRequest("compare: expected (controller, wheels, mechanics, network, source)")
    what = _choice("compare with", value[0], (COMPARE_OFF, *CONTROLLER_KINDS, "file"))
    if what == COMPARE_OFF:
        return SetCompare()
    wheels = _choice("second robot's wheels", value[1], (COMPARE_SAME, *wheel_models))
    mech = _choice("second robot's mechanics", value[2], (COMPARE_SAME, *mechanics))
    network, source = value[3], value[4]
    if what == "file" and (network is None or not isinstance(source, str)):
        raise InvalidRequest("compare: no network file read for the second robot")
    return SetCompare(
        what,
        None if wheels == COMPARE_SAME else wheels,
        None if mech == COMPARE_SAME else mech,
        network if what == "file" else None,
        source if what == "file" else "",
    )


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
