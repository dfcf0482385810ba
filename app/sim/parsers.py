"""The parsers of the controls whose value is more than one number, switch or choice: a
network choice, a push, a placing, an edit of the network, the second robot, a damage.

Each takes a raw value from a page and the choices offered now (:class:`Offered`) and returns
its typed request of :mod:`app.sim.requests`, or raises
:class:`~app.sim.requests.InvalidRequest`. :mod:`app.sim.controls` declares which control
uses which.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeAlias

import numpy as np

import neuro
from app.sim.requests import (
    BIAS,
    COMPARE_OFF,
    COMPARE_SAME,
    CONTROLLER_KINDS,
    MAX_PUSH_N,
    NETWORK_MODULES,
    POSE_RANGE_M,
    PUSH_RANGE_M,
    AddSynapse,
    InvalidRequest,
    Place,
    Push,
    RemoveSynapse,
    Repair,
    Request,
    Revert,
    SetCompare,
    SetDamage,
    SetNetwork,
    SetWeight,
)
from app.sim.value_checks import boolean, choice, clamp_number, finite_number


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


Parser: TypeAlias = Callable[[Any, Offered], Request]
"""Turns a raw value of one control into its request, or raises :class:`InvalidRequest`."""


def network(value: Any, offered: Offered) -> SetNetwork:
    """(kind, removed modules, optional synapses) as a network choice."""
    if not isinstance(value, tuple | list) or len(value) != 3:
        raise InvalidRequest("network: expected (kind, removed modules, optional synapses)")
    kind = choice("controller", value[0], CONTROLLER_KINDS)
    removed = value[1]
    if not isinstance(removed, list | tuple | set | frozenset):
        raise InvalidRequest("network: removed modules must be a collection")
    for m in removed:
        choice("removed module", m, NETWORK_MODULES)
    return SetNetwork(kind, frozenset(removed), boolean("optional synapses", value[2]))


def _vector(what: str, value: Any, limit: float) -> tuple[float, float, float]:
    if not isinstance(value, tuple | list) or len(value) != 3:
        raise InvalidRequest(f"{what}: expected three numbers")
    x, y, z = (clamp_number(what, v, -limit, limit) for v in value)
    return (x, y, z)


def push(value: Any, offered: Offered) -> Push:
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


def place(value: Any, offered: Offered) -> Place:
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
        yaw = (finite_number("place heading", yaw) + 180.0) % 360.0 - 180.0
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
        choice("neuron", value[1], offered.targets)
    else:
        choice("source neuron", value[0], offered.neurons)
        choice("target neuron", value[1], offered.targets)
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


def _weight_value(source: str, value: Any, limits: tuple[float, float]) -> float:
    return clamp_number("weight" if source != BIAS else "bias", value, *limits)


def set_weight(value: Any, offered: Offered, *, limits: tuple[float, float]) -> SetWeight:
    """(source, target, value), source "bias" for the bias of ``target``; the value clamped
    to ``limits``."""
    source, target, w = _edit("weight", value, offered, size=3, bias=True)
    _check_synapse(source, target, offered, exists=True)
    return SetWeight(source, target, _weight_value(source, w, limits))


def add_synapse(value: Any, offered: Offered, *, limits: tuple[float, float]) -> AddSynapse:
    """(source, target, weight) of a synapse not in the running network, the weight clamped
    to ``limits``."""
    source, target, w = _edit("add_synapse", value, offered, size=3, bias=False)
    _check_synapse(source, target, offered, exists=False)
    return AddSynapse(source, target, _weight_value(source, w, limits))


def remove_synapse(value: Any, offered: Offered) -> RemoveSynapse:
    """(source, target) of a synapse of the running network."""
    source, target = _edit("remove_synapse", value, offered, size=2, bias=False)
    _check_synapse(source, target, offered, exists=True)
    return RemoveSynapse(source, target)


def revert(value: Any, offered: Offered) -> Revert:
    """(source, target) of a changed synapse, or ("bias", neuron), back to the paper's."""
    source, target = _edit("revert", value, offered, size=2, bias=True)
    return Revert((source, target))


def compare(value: Any, offered: Offered) -> SetCompare:
    """``value``: (what, wheels, mechanics, network, source) with what "off", a kind of
    CONTROLLER_KINDS or "file" (then ``network`` is a controller already read from the file
    ``source``), wheels and mechanics "same" or one offered."""
    if not isinstance(value, tuple | list) or len(value) != 5:
        raise InvalidRequest("compare: expected (controller, wheels, mechanics, network, source)")
    what = choice("compare with", value[0], (COMPARE_OFF, *CONTROLLER_KINDS, "file"))
    if what == COMPARE_OFF:
        return SetCompare()
    wheels = choice("second robot's wheels", value[1], (COMPARE_SAME, *offered.wheel_models))
    mech = choice("second robot's mechanics", value[2], (COMPARE_SAME, *offered.mechanics))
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


def damage(value: Any, offered: Offered, *, limits: tuple[float, float]) -> SetDamage:
    """``[part, kind]`` or ``[part, kind, amount]``, the amount clamped to ``limits`` (the
    torque left of a weak motor), then checked by ``robot.damage.check``."""
    from robot import damage

    if not isinstance(value, list | tuple) or len(value) not in (2, 3):
        raise InvalidRequest("damage: expected [part, kind] or [part, kind, amount]")
    amount = value[2] if len(value) == 3 else None
    if amount is not None:
        amount = clamp_number("damage amount", amount, *limits)
    try:
        part, kind, checked = damage.check(value[0], value[1], amount)
    except ValueError as exc:
        raise InvalidRequest(f"damage: {exc}") from None
    return SetDamage(part, kind, checked)


def repair(value: Any, offered: Offered) -> Repair:
    from robot import damage

    if value is None or value == "all":
        return Repair(None)
    return Repair(choice("repair", value, damage.PARTS))
