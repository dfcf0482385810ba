"""What a page may send to each control, checked in one place: every value from a browser
goes through :func:`sanitize` (or, for the gate, :func:`check_value` against the control's
:class:`ControlSpec`) before it reaches the loop.

A websocket client can send anything (a string for a slider, NaN, 1e300, an unknown arena
name), so numbers are clamped to their documented range, non-finite numbers and wrong types are
refused, and choices must be one of the offered options. Refusals raise
:class:`~app.sim.requests.InvalidRequest` with a message that says what was wrong. Each
control has one parser (:data:`PARSERS`), which turns its value into a typed request of
:mod:`app.sim.requests`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from types import MappingProxyType
from typing import Any, Literal, TypeAlias, TypeGuard

import numpy as np

import neuro
from app.sim.requests import (
    BIAS,
    COMPARE_OFF,
    COMPARE_SAME,
    CONTROLLER_KINDS,
    INPUT_RANGES,
    LEARNING_RATE_RANGE,
    MAX_PUSH_N,
    NETWORK_MODULES,
    POSE_RANGE_M,
    PUSH_RANGE_M,
    SPEED_RANGE,
    START_POSTURES,
    WEIGHT_RANGE,
    AddSynapse,
    ApplyTeaching,
    InputName,
    InvalidRequest,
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


def parse_network(filename: Any, content: Any) -> Any:
    """A network file uploaded from a page, read as ``neuro.load`` reads one (its neurons,
    synapses and numbers bounded by ``neuro.files``).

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


@dataclass(frozen=True)
class Offered:
    """The choices a page is offered right now, against which a control's value is checked.

    ``neurons``: the running network's neurons, inputs first (what an edit may name);
    ``synapses``: its synapses ``(source, target)``, if known (a synapse to add must not
    exist, one to change or remove must); None: not checked.
    """

    arenas: tuple[str, ...] = ()
    wheel_models: tuple[str, ...] = ()
    mechanics: tuple[str, ...] = ()
    presets: tuple[str, ...] = ()
    neurons: tuple[str, ...] = ()
    synapses: frozenset[tuple[str, str]] | None = None

    @property
    def targets(self) -> tuple[str, ...]:
        """The neurons a synapse may end at, or that have a bias: every one but the inputs
        (I1..I5 and the proprioceptive P1..P7)."""
        inputs = (*neuro.INPUTS, *neuro.weights.PROPRIO)
        return tuple(n for n in self.neurons if n not in inputs)


Control = Literal[
    InputName,
    "autonomous",
    "running",
    "step",
    "reset",
    "speed",
    "arena",
    "wheels",
    "mechanics",
    "start",
    "network",
    "preset",
    "stop_preset",
    "teaching",
    "weight",
    "add_synapse",
    "remove_synapse",
    "revert",
    "revert_all",
    "push",
    "place",
    "compare",
    "damage",
    "repair",
    "learning",
    "reset_learning",
]
"""Every control a page can change, by the name :func:`sanitize` takes."""


Parser: TypeAlias = Callable[[Any, Offered], Request]
"""Turns a raw value of one control into its request, or raises :class:`InvalidRequest`."""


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
        control: which control changed, a :data:`Control`; any other name is refused (the
            name comes from the page's wiring). Its parser in :data:`PARSERS` says what value
            it takes.
        value: the raw value from the GUI; its expected type depends on ``control``.
        arenas, wheel_models, mechanics, presets, neurons, synapses: the choices offered
            now (see :class:`Offered`).

    Raises:
        InvalidRequest: an unknown control, or a value of the wrong type, not finite, or not
            offered.
    """
    if not is_control(control):
        raise InvalidRequest(f"unknown control {control!r:.40}")
    offered = Offered(
        tuple(arenas),
        tuple(wheel_models),
        tuple(mechanics),
        tuple(presets),
        tuple(neurons),
        None if synapses is None else frozenset(synapses),
    )
    return PARSERS[control](value, offered)


def is_control(name: object) -> TypeGuard[Control]:
    """Whether ``name`` is a control of :data:`Control` (one :data:`PARSERS` has)."""
    return isinstance(name, str) and name in PARSERS


def _input(name: str, value: Any, offered: Offered) -> SetInput:
    """An input neuron's value, clamped to its range of INPUT_RANGES."""
    return SetInput(name, clamp_number(name, value, *INPUT_RANGES[name]))


def _autonomous(value: Any, offered: Offered) -> SetAutonomous:
    return SetAutonomous(_bool("autonomous", value))


def _running(value: Any, offered: Offered) -> SetRunning:
    return SetRunning(_bool("running", value))


def _step(value: Any, offered: Offered) -> StepOnce:
    return StepOnce()


def _reset(value: Any, offered: Offered) -> Reset:
    return Reset()


def _stop_preset(value: Any, offered: Offered) -> StopPreset:
    return StopPreset()


def _speed(value: Any, offered: Offered) -> SetSpeed:
    return SetSpeed(clamp_number("speed", value, *SPEED_RANGE))


def _arena(value: Any, offered: Offered) -> Rebuild:
    return Rebuild(arena=_choice("arena", value, offered.arenas))


def _wheels(value: Any, offered: Offered) -> Rebuild:
    return Rebuild(wheels=_choice("wheels", value, offered.wheel_models))


def _mechanics(value: Any, offered: Offered) -> Rebuild:
    return Rebuild(mechanics=_choice("mechanics", value, offered.mechanics))


def _preset(value: Any, offered: Offered) -> RunPreset:
    return RunPreset(_choice("preset", value, offered.presets))


def _teaching(value: Any, offered: Offered) -> ApplyTeaching:
    """A name of ``neuro.TEACHING``."""
    return ApplyTeaching(_choice("teaching preset", value, tuple(neuro.TEACHING)))


def _revert_all(value: Any, offered: Offered) -> Revert:
    return Revert(None)


def _start(value: Any, offered: Offered) -> SetStart:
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


def _network(value: Any, offered: Offered) -> SetNetwork:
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


def _push(value: Any, offered: Offered) -> Push:
    """``None`` (end the push) or (point, force) in m and N, world frame; a larger force is
    scaled to MAX_PUSH_N."""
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


def _place(value: Any, offered: Offered) -> Place:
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


def _edit(control: str, value: Any, offered: Offered, *, size: int, bias: bool) -> tuple[Any, ...]:
    """A network edit's value, (source, target) (``size`` 2) or (source, target, value)
    (``size`` 3), with its neurons offered; ``bias``: the source may be "bias" (then the
    target is the neuron whose bias it is)."""
    if not isinstance(value, tuple | list) or len(value) != size:
        fields = "(source, target)" if size == 2 else "(source, target, value)"
        raise InvalidRequest(f"{control}: expected {fields}")
    if bias and value[0] == BIAS:
        _choice("neuron", value[1], offered.targets)
    else:
        _choice("source neuron", value[0], offered.neurons)
        _choice("target neuron", value[1], offered.targets)
    return tuple(value)


def _check_synapse(source: str, target: str, offered: Offered, *, exists: bool) -> None:
    """Refuse an edit of a synapse that is not in the running network (``exists``), or the
    addition of one that is; a bias, or synapses not known, pass."""
    if offered.synapses is None or source == BIAS:
        return
    if exists and (source, target) not in offered.synapses:
        raise InvalidRequest(f"no synapse {source} -> {target} in the running network")
    if not exists and (source, target) in offered.synapses:
        raise InvalidRequest(f"synapse {source} -> {target} exists already; change its weight")


def _weight_value(source: str, value: Any) -> float:
    return clamp_number("weight" if source != BIAS else "bias", value, *WEIGHT_RANGE)


def _set_weight(value: Any, offered: Offered) -> SetWeight:
    """(source, target, value), source "bias" for the bias of ``target``."""
    source, target, w = _edit("weight", value, offered, size=3, bias=True)
    _check_synapse(source, target, offered, exists=True)
    return SetWeight(source, target, _weight_value(source, w))


def _add_synapse(value: Any, offered: Offered) -> AddSynapse:
    """(source, target, weight) of a synapse not in the running network."""
    source, target, w = _edit("add_synapse", value, offered, size=3, bias=False)
    _check_synapse(source, target, offered, exists=False)
    return AddSynapse(source, target, _weight_value(source, w))


def _remove_synapse(value: Any, offered: Offered) -> RemoveSynapse:
    """(source, target) of a synapse of the running network."""
    source, target = _edit("remove_synapse", value, offered, size=2, bias=False)
    _check_synapse(source, target, offered, exists=True)
    return RemoveSynapse(source, target)


def _revert(value: Any, offered: Offered) -> Revert:
    """(source, target) of a changed synapse, or ("bias", neuron), back to the paper's."""
    source, target = _edit("revert", value, offered, size=2, bias=True)
    return Revert((source, target))


def _compare(value: Any, offered: Offered) -> SetCompare:
    """``value``: (what, wheels, mechanics, network, source) with what "off", a kind of
    CONTROLLER_KINDS or "file" (then ``network`` is a controller already read from the file
    ``source``), wheels and mechanics "same" or one offered."""
    if not isinstance(value, tuple | list) or len(value) != 5:
        raise InvalidRequest("compare: expected (controller, wheels, mechanics, network, source)")
    what = _choice("compare with", value[0], (COMPARE_OFF, *CONTROLLER_KINDS, "file"))
    if what == COMPARE_OFF:
        return SetCompare()
    wheels = _choice("second robot's wheels", value[1], (COMPARE_SAME, *offered.wheel_models))
    mech = _choice("second robot's mechanics", value[2], (COMPARE_SAME, *offered.mechanics))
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


def _damage(value: Any, offered: Offered) -> SetDamage:
    """``[part, kind]`` or ``[part, kind, amount]``, checked by ``robot.damage.check``."""
    from robot import damage

    if not isinstance(value, list | tuple) or len(value) not in (2, 3):
        raise InvalidRequest("damage: expected [part, kind] or [part, kind, amount]")
    amount = value[2] if len(value) == 3 else None
    if amount is not None:
        amount = _finite_number("damage amount", amount)
    try:
        part, kind, checked = damage.check(value[0], value[1], amount)
    except ValueError as exc:
        raise InvalidRequest(f"damage: {exc}") from None
    return SetDamage(part, kind, checked)


def _repair(value: Any, offered: Offered) -> Repair:
    from robot import damage

    if value is None or value == "all":
        return Repair(None)
    return Repair(_choice("repair", value, damage.PARTS))


def _learning(value: Any, offered: Offered) -> SetLearning:
    """``[on, rate]``."""
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise InvalidRequest("learning: expected [on, rate]")
    lo, hi = LEARNING_RATE_RANGE
    return SetLearning(_bool("learning", value[0]), clamp_number("learning rate", value[1], lo, hi))


def _reset_learning(value: Any, offered: Offered) -> ResetLearning:
    return ResetLearning()


_PARSERS: dict[Control, Parser] = {
    "I1": partial(_input, "I1"),
    "I2": partial(_input, "I2"),
    "I3": partial(_input, "I3"),
    "I4": partial(_input, "I4"),
    "I5": partial(_input, "I5"),
    "autonomous": _autonomous,
    "running": _running,
    "step": _step,
    "reset": _reset,
    "speed": _speed,
    "arena": _arena,
    "wheels": _wheels,
    "mechanics": _mechanics,
    "start": _start,
    "network": _network,
    "preset": _preset,
    "stop_preset": _stop_preset,
    "teaching": _teaching,
    "weight": _set_weight,
    "add_synapse": _add_synapse,
    "remove_synapse": _remove_synapse,
    "revert": _revert,
    "revert_all": _revert_all,
    "push": _push,
    "place": _place,
    "compare": _compare,
    "damage": _damage,
    "repair": _repair,
    "learning": _learning,
    "reset_learning": _reset_learning,
}


PARSERS: Mapping[Control, Parser] = MappingProxyType(_PARSERS)
"""The parser of each control, read-only; it has every name of :data:`Control` (a test
checks that the two name the same controls)."""
