"""Requests from the GUI to the simulation loop, and their validation in one place.

Every value that arrives from a browser goes through :func:`sanitize` before it reaches the
loop. A websocket client can send anything (a string for a slider, NaN, 1e300, an unknown arena
name), so numbers are clamped to their documented range, non-finite numbers and wrong types are
refused, and choices must be one of the offered options. Refusals raise
:class:`InvalidRequest` with a message that says what was wrong.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import neuro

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
    """Build a new simulation (arena, wheel model or start pose changed)."""

    arena: str | None = None
    wheels: str | None = None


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
    | RunPreset
    | StopPreset
)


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
    "button" (a press: true).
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


def sanitize(
    control: str,
    value: Any = None,
    *,
    arenas: Sequence[str] = (),
    wheel_models: Sequence[str] = (),
    presets: Sequence[str] = (),
) -> Request:
    """Turn a raw GUI value into a request the loop can apply, or refuse it.

    Args:
        control: which control changed: an input name ("I1".."I5"), "autonomous", "running",
            "step", "reset", "speed", "arena", "wheels", "start", "network", "preset",
            "stop_preset".
        value: the raw value from the GUI; its expected type depends on ``control``. For
            "start" a tuple (posture, x, y, yaw_deg) with x = y = yaw = None for the arena's
            default; for "network" a tuple (kind, removed modules, optional synapses).
        arenas, wheel_models, presets: the choices currently offered.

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
    if control == "preset":
        return RunPreset(_choice(control, value, presets))
    if control == "start":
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
    if control == "network":
        if not isinstance(value, tuple | list) or len(value) != 3:
            raise InvalidRequest("network: expected (kind, removed modules, optional synapses)")
        kind = _choice("controller", value[0], CONTROLLER_KINDS)
        removed = value[1]
        if not isinstance(removed, list | tuple | set | frozenset):
            raise InvalidRequest("network: removed modules must be a collection")
        for m in removed:
            _choice("removed module", m, NETWORK_MODULES)
        return SetNetwork(kind, frozenset(removed), _bool("optional synapses", value[2]))
    raise InvalidRequest(f"unknown control {control!r:.40}")


REBUILDS = (Rebuild, SetStart, RunPreset)  # requests that build a new simulation


def _key(request: Request) -> tuple[Any, ...]:
    if isinstance(request, SetInput):
        return (SetInput, request.name)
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
