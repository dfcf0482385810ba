"""Every control a page can change, declared once: its widget (label, kind, range or choices,
step, default, hint) and the parser that turns its value into a typed request of
:mod:`app.sim.requests`.

A :class:`Field` is one widget of the page. The page's builder (``app.ui.widgets``) makes the
viser handle from it and registers its :class:`~app.sim.value_checks.ControlSpec`
(:meth:`Field.spec`) for the gate, so the range a slider shows, the range the gate clamps to
and the range the parser clamps to are the same numbers. A :class:`ControlDecl` is one control
of :data:`Control`: its name, its parser and the fields whose values make its request (one for
a slider such as *Speed*; several for the start pose). :data:`PARSERS` and :func:`sanitize` are
derived from :data:`DECLARATIONS`. Adding a control means one declaration here, its request in
:mod:`app.sim.requests` and its effect in ``RequestHandler.apply`` (:mod:`app.sim.dispatch`).

Every value from a browser goes through :func:`sanitize` (or, for the gate, through
``check_value`` against its field's spec) before it reaches the loop; refusals raise
:class:`~app.sim.requests.InvalidRequest` with a message that says what was wrong. Widgets
that change only what this page shows (the camera, the plots, the timeline) are fields of
their panel's module in ``app.ui``, built the same way; they have no parser.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from types import MappingProxyType
from typing import Any, Literal, TypeGuard

import numpy as np

import neuro
from app.sim import parsers
from app.sim.parsers import Offered, Parser
from app.sim.requests import (
    INPUT_NAMES,
    INPUT_RANGES,
    LEARNING_RATE_RANGE,
    NETWORK_MODULES,
    POSE_RANGE_M,
    SPEED_RANGE,
    START_POSTURES,
    WEIGHT_RANGE,
    ApplyTeaching,
    InputName,
    InvalidRequest,
    Rebuild,
    Request,
    Reset,
    ResetLearning,
    Revert,
    RunPreset,
    SetAutonomous,
    SetInput,
    SetLearning,
    SetRunning,
    SetSpeed,
    SetStart,
    StepOnce,
    StopPreset,
)
from app.sim.value_checks import (
    MAX_NETWORK_BYTES,
    ControlSpec,
    boolean,
    check_upload,
    check_value,
    choice,
    clamp_number,
    finite_number,
    parse_network,
)
from robot import damage

__all__ = [
    "DECLARATIONS",
    "DECLS",
    "MAX_NETWORK_BYTES",
    "PARSERS",
    "Control",
    "ControlDecl",
    "ControlSpec",
    "Field",
    "Offered",
    "Parser",
    "Widget",
    "check_upload",
    "check_value",
    "clamp_number",
    "is_control",
    "parse_network",
    "sanitize",
]

Widget = Literal[
    "slider", "number", "checkbox", "dropdown", "buttons", "button", "command", "upload"
]
"""A field's kind of widget: viser's ``add_slider``, ``add_number``, ``add_checkbox``,
``add_dropdown``, ``add_button_group``, ``add_button``, ``add_command``,
``add_upload_button``."""

_GATE_KIND: dict[str, str] = {
    "slider": "number",
    "number": "number",
    "checkbox": "bool",
    "dropdown": "choice",
    "buttons": "choice",
    "button": "button",
    "command": "button",
    "upload": "upload",
}


@dataclass(frozen=True)
class Field:
    """One widget of the page, as the page shows it and as the gate checks it.

    ``lo``/``hi``: a slider's or number's range (shown, and clamped to by the gate and the
    parser); an upload's largest file in bytes. ``choices``: a dropdown's or button group's
    options, or () when they are known only at run time (``offered`` says which: they are given
    when the widget is built, and again when they change). ``live_range``: a slider whose ends
    and step follow the run (the timeline's recorded time and period), within ``lo``..``hi``.
    ``default``: the value it starts at unless the run says otherwise. ``label`` of a field
    built once per item (a preset's button, a hotkey) is the item's, given when it is built.
    """

    label: str
    widget: Widget
    lo: float = -math.inf
    hi: float = math.inf
    step: float | None = None
    default: Any = None
    choices: tuple[str, ...] = ()
    offered: str = ""
    marks: tuple[tuple[float, str], ...] | None = None
    hint: str | None = None
    live_range: bool = False

    @property
    def kind(self) -> str:
        """What the gate checks a value as (a :class:`ControlSpec` kind)."""
        return _GATE_KIND[self.widget]

    def spec(self, label: str | None = None, choices: Sequence[str] | None = None) -> ControlSpec:
        """What this widget accepts from a page; ``label`` and ``choices`` those it was
        built with, when they are known only then."""
        return ControlSpec(
            self.label if label is None else label,
            self.kind,
            self.lo,
            self.hi,
            self.choices if choices is None else tuple(choices),
        )

    def clamp(self, what: str, value: Any) -> float:
        """``value`` as a finite number in this field's range (for its parser)."""
        return clamp_number(what, value, self.lo, self.hi)


@dataclass(frozen=True)
class ControlDecl:
    """One control a page can change: its name (a :data:`Control`), its parser, and the
    fields whose values make its request (none for a scene gesture, the push and the place)."""

    name: Control
    parse: Parser
    fields: tuple[Field, ...] = ()


# -- the fields of the requests --------------------------------------------------------------

# The inputs: label, marks and hint; the range is INPUT_RANGES'. The hints explain each input.
_INPUT_TEXT: dict[InputName, tuple[str, tuple[tuple[float, str], ...], str]] = {
    "I1": (
        "I1 left IR",
        ((-1.0, "clear"), (1.0, "obstacle")),
        "Paper's input I1: the left infrared sensor. -1 = nothing ahead on the left, "
        "+1 = obstacle very close. An obstacle on the left makes the robot turn right.",
    ),
    "I2": (
        "I2 right IR",
        ((-1.0, "clear"), (1.0, "obstacle")),
        "Paper's input I2: the right infrared sensor. -1 = nothing ahead on the right, "
        "+1 = obstacle very close. Both at +1 drive the robot backwards.",
    ),
    "I3": (
        "I3 wheels/legs",
        ((0.0, "wheels"), (1.0, "legs")),
        "Paper's input I3: 0 = drive on the omnidirectional wheels, 1 = walk with the legs "
        "(the oscillator makes the front legs step sideways).",
    ),
    "I4": (
        "I4 dormant",
        ((0.0, "open"), (1.0, "sphere")),
        "Paper's input I4: 1 = dormant (legs retract, the two shells close into a sphere), "
        "0 = transformed (shells open, legs out, ready to move).",
    ),
    "I5": (
        "I5 step direction",
        ((0.0, "right"), (1.0, "left")),
        "Paper's input I5: in legged mode, 0 = sidestep to the right, 1 = sidestep to the left "
        "(the phase switching network swaps which front leg leads).",
    ),
}
INPUTS: dict[InputName, Field] = {
    name: Field(
        label, "slider", *INPUT_RANGES[name], step=0.01, default=0.0, marks=marks, hint=hint
    )
    for name, (label, marks, hint) in _INPUT_TEXT.items()
}
AUTONOMOUS = Field(
    "IR sensors drive I1/I2",
    "checkbox",
    default=False,
    hint="Autonomous mode: the two infrared sensors feed I1 and I2, so the "
    "robot avoids obstacles by itself. The I1/I2 sliders then show the live "
    "sensor values and cannot be moved.",
)
PLAY = Field("Play", "button", hint="Start or stop the simulation clock.")  # "Pause" when running
STEP = Field("Step", "button", hint="Pause and advance by one control period (1/25 s).")
RESET = Field(
    "Reset",
    "button",
    hint="Put the robot back at its start pose and restart the network. Recorded traces are kept.",
)
SPEED = Field(
    "Speed",
    "slider",
    *SPEED_RANGE,
    step=0.05,
    default=1.0,
    marks=((0.1, "0.1x"), (1.0, "1x"), (2.0, "2x"), (4.0, "4x")),
    hint="Simulated seconds per real second: below 1 is slow motion.",
)
ARENA = Field(
    "Arena",
    "dropdown",
    offered="the lab's arenas",
    hint="The world the robot drives in; changing it restarts the simulation.",
)
WHEELS = Field(
    "Wheel model",
    "dropdown",
    offered="the lab's wheel models",
    hint="How the omnidirectional wheels are simulated; changing it rebuilds the MuJoCo model.",
)
MECHANICS = Field(
    "Mechanics",
    "dropdown",
    offered="the lab's mechanics",
    hint="lab: the tuned robot model; paper: the paper's legs (straight up and "
    "down, no toe-in) and free wheels. Changing it rebuilds the model; the "
    "network and its edits stay. Try Fig. 4c (sidestep) with both.",
)
START_POSTURE = Field(
    "Start as",
    "dropdown",
    choices=START_POSTURES,
    hint="transformed: shells open, legs out; dormant: closed sphere.",
)
START_CUSTOM = Field(
    "Custom position",
    "checkbox",
    default=False,
    hint="Off: the arena's default start. On: the x, y and heading below.",
)
START_X = Field("x (m)", "number", -POSE_RANGE_M, POSE_RANGE_M, step=0.05, default=0.0)
START_Y = Field("y (m)", "number", -POSE_RANGE_M, POSE_RANGE_M, step=0.05, default=0.0)
START_YAW = Field("Heading (deg)", "number", -180.0, 180.0, step=5.0, default=0.0)
START_APPLY = Field(
    "Restart from start pose", "button", hint="Rebuild the simulation at this pose."
)
# Controller dropdown: label shown -> kind in app.sim.requests.CONTROLLER_KINDS (both from neuro).
CONTROLLER_CHOICES = {label: kind for kind, label in neuro.KINDS.items()}
CONTROLLER = Field(
    "Controller",
    "dropdown",
    choices=tuple(CONTROLLER_CHOICES),
    hint=f"{neuro.KINDS['network']}: the paper's. {neuro.KINDS['no-memory']}: the "
    "same network with the MRC's recurrent synapses removed, so it has no memory. "
    f"{neuro.KINDS['braitenberg']}: the sensors wired straight to the wheels (the "
    "paper's comparison). Try them in the corner.",
)
MODULE_HINTS = {
    "MRC": "Minimal recurrent controller: turns IR readings into wheel commands and remembers "
    "an obstacle for a while (hysteresis), so the robot completes its turn.",
    "VRN": "Velocity regulating network: steers the rear wheel when the robot turns.",
    "CPG": "Central pattern generator: the oscillator that makes the legs step.",
    "PSN": "Phase switching network: decides whether the legs step right or left.",
}
REMOVE_MODULE: dict[str, Field] = {
    m: Field(f"Remove {m}", "checkbox", default=False, hint=MODULE_HINTS[m])
    for m in NETWORK_MODULES
}
OPTIONAL_SYNAPSES = Field(
    "Optional synapses",
    "checkbox",
    default=False,
    hint="The paper's dashed 'additional synapses' (here the oscillator also "
    "swings the rear leg in legged mode).",
)
PRESET = Field("", "button")  # one per preset: its title and description
STOP_PRESET = Field(
    "Stop experiment", "button", hint="Stop the scripted inputs; the robot keeps going."
)
TEACHING = Field("", "button")  # one per named edit of neuro.TEACHING
ELEMENT = Field(
    "Neuron or synapse",
    "dropdown",
    offered="the running network's neurons and synapses",
    hint="Type to search, e.g. 'H1' or 'I1 → H1'. A neuron's entry changes its "
    "bias, a synapse's its weight. The diagram marks the one chosen.",
)
WEIGHT = Field(
    "Bias",  # "Weight" while a synapse is chosen
    "slider",
    *WEIGHT_RANGE,
    step=0.01,
    default=0.0,
    marks=tuple((float(x), f"{x:g}") for x in np.linspace(*WEIGHT_RANGE, 5)),
    hint="Drag or type a value: it applies at the next control period and the "
    "robot goes on (no reset), in every open page. The paper's weights lie in "
    "-8..8.",
)
REVERT_ONE = Field(
    "Back to the paper's value",
    "button",
    hint="Undo the change of this neuron or synapse (an added synapse goes).",
)
REVERT_CHANGE = Field("", "button")  # one per change from the paper's network
REMOVE_SYNAPSE = Field(
    "Remove this synapse",
    "button",
    hint="Delete the synapse; 'Changes from the paper' can bring it back.",
)
ADD_SOURCE = Field("From", "dropdown", offered="the running network's neurons")
ADD_TARGET = Field("To", "dropdown", offered="the running network's neurons but its inputs")
ADD_WEIGHT = Field("Weight", "number", *WEIGHT_RANGE, step=0.01, default=0.5)
ADD_SYNAPSE = Field(
    "Add synapse",
    "button",
    hint="A new synapse between two neurons of the network (an input cannot be its "
    "target); it is tagged 'user' and drawn dashed.",
)
REVERT_ALL = Field(
    "Revert all",
    "button",
    hint="Back to the paper's network (with the modules and options chosen above); "
    "the robot goes on.",
)
COMPARE_WHAT = Field(
    "Compare with",
    "dropdown",
    default="off",
    offered="off, the controllers, and the network file read last",
    hint="A second robot in the same arena, from the same start, shown as an orange "
    "ghost: another controller, or the same one with other wheels or mechanics. "
    "The two never touch; the inputs drive both, and in autonomous mode each "
    "uses its own IR sensors. Changing it starts both robots again.",
)
COMPARE_WHEELS = Field("Its wheel model", "dropdown", offered="same, or a wheel model")
COMPARE_MECHANICS = Field("Its mechanics", "dropdown", offered="same, or a mechanics")
DAMAGE_PART = Field(
    "Part",
    "dropdown",
    choices=damage.PARTS,
    default="M4",
    hint="A motor (M1..M7, named after its motor neuron) or an IR sensor.",
)
DAMAGE_KIND = Field(
    "Kind",
    "dropdown",
    choices=damage.KINDS,
    default="dead",
    hint="dead: no torque (an IR sensor reads nothing); jammed: the joint locks; "
    "weak: the torque fraction below is left; stuck: an IR sensor keeps its reading.",
)
DAMAGE_AMOUNT = Field(
    "Torque left",
    "slider",
    0.0,
    0.95,
    step=0.05,
    default=0.3,
    hint="For a weak motor: the fraction left.",
)
BREAK = Field("Break", "button")
REPAIR_PART = Field("Repair part", "button")
REPAIR_ALL = Field("Repair all", "button")
LEARNING = Field(
    "Learning",
    "checkbox",
    default=False,
    hint="ICO + reward-modulated learning on the synapses D4 -> M2 and D6 -> M2: "
    "after a front wheel fails, the rear wheel learns to steer against the turn.",
)
LEARNING_RATE = Field("Learning rate", "slider", *LEARNING_RATE_RANGE, step=0.1, default=1.0)
RESET_LEARNING = Field("Reset learned weights", "button")


# -- the parsers of the controls of one field, and of the start pose and learning ---------------


def _input(name: InputName, value: Any, offered: Offered) -> SetInput:
    """An input neuron's value, clamped to its slider's range."""
    return SetInput(name, INPUTS[name].clamp(name, value))


def _speed(value: Any, offered: Offered) -> SetSpeed:
    return SetSpeed(SPEED.clamp("speed", value))


def _start(value: Any, offered: Offered) -> SetStart:
    """(posture, x, y, yaw_deg) as a start pose; x = y = yaw = None: the arena's default."""
    if not isinstance(value, tuple | list) or len(value) != 4:
        raise InvalidRequest("start: expected (posture, x, y, yaw)")
    posture = choice("start posture", value[0], START_POSTURE.choices)
    if all(v is None for v in value[1:]):
        return SetStart(posture, None)
    x = START_X.clamp("start x", value[1])
    y = START_Y.clamp("start y", value[2])
    yaw = finite_number("start yaw", value[3])
    yaw = (yaw + 180.0) % 360.0 - 180.0
    return SetStart(posture, (x, y, yaw))


def _learning(value: Any, offered: Offered) -> SetLearning:
    """``[on, rate]``."""
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise InvalidRequest("learning: expected [on, rate]")
    rate = LEARNING_RATE.clamp("learning rate", value[1])
    return SetLearning(boolean("learning", value[0]), rate)


def _event(request: Request) -> Parser:
    """The parser of a button whose press is the request itself."""
    return lambda value, offered: request


DECLARATIONS: tuple[ControlDecl, ...] = (
    *(ControlDecl(n, partial(_input, n), (INPUTS[n],)) for n in INPUT_NAMES),
    ControlDecl("autonomous", lambda v, o: SetAutonomous(boolean("autonomous", v)), (AUTONOMOUS,)),
    ControlDecl("running", lambda v, o: SetRunning(boolean("running", v)), (PLAY,)),
    ControlDecl("step", _event(StepOnce()), (STEP,)),
    ControlDecl("reset", _event(Reset()), (RESET,)),
    ControlDecl("speed", _speed, (SPEED,)),
    ControlDecl("arena", lambda v, o: Rebuild(arena=choice("arena", v, o.arenas)), (ARENA,)),
    ControlDecl(
        "wheels", lambda v, o: Rebuild(wheels=choice("wheels", v, o.wheel_models)), (WHEELS,)
    ),
    ControlDecl(
        "mechanics",
        lambda v, o: Rebuild(mechanics=choice("mechanics", v, o.mechanics)),
        (MECHANICS,),
    ),
    ControlDecl(
        "start", _start, (START_POSTURE, START_CUSTOM, START_X, START_Y, START_YAW, START_APPLY)
    ),
    ControlDecl(
        "network",
        parsers.network,
        (CONTROLLER, *REMOVE_MODULE.values(), OPTIONAL_SYNAPSES),
    ),
    ControlDecl("preset", lambda v, o: RunPreset(choice("preset", v, o.presets)), (PRESET,)),
    ControlDecl("stop_preset", _event(StopPreset()), (STOP_PRESET,)),
    ControlDecl(
        "teaching",
        lambda v, o: ApplyTeaching(choice("teaching preset", v, tuple(neuro.TEACHING))),
        (TEACHING,),
    ),
    ControlDecl(
        "weight", partial(parsers.set_weight, limits=(WEIGHT.lo, WEIGHT.hi)), (ELEMENT, WEIGHT)
    ),
    ControlDecl(
        "add_synapse",
        partial(parsers.add_synapse, limits=(ADD_WEIGHT.lo, ADD_WEIGHT.hi)),
        (ADD_SOURCE, ADD_TARGET, ADD_WEIGHT, ADD_SYNAPSE),
    ),
    ControlDecl("remove_synapse", parsers.remove_synapse, (REMOVE_SYNAPSE,)),
    ControlDecl("revert", parsers.revert, (REVERT_ONE, REVERT_CHANGE)),
    ControlDecl("revert_all", _event(Revert(None)), (REVERT_ALL,)),
    ControlDecl("push", parsers.push),  # a drag of the robot in the 3D view
    ControlDecl("place", parsers.place),  # clicks on the floor in the 3D view
    ControlDecl("compare", parsers.compare, (COMPARE_WHAT, COMPARE_WHEELS, COMPARE_MECHANICS)),
    ControlDecl(
        "damage",
        partial(parsers.damage, limits=(DAMAGE_AMOUNT.lo, DAMAGE_AMOUNT.hi)),
        (DAMAGE_PART, DAMAGE_KIND, DAMAGE_AMOUNT, BREAK),
    ),
    ControlDecl("repair", parsers.repair, (REPAIR_PART, REPAIR_ALL)),
    ControlDecl("learning", _learning, (LEARNING, LEARNING_RATE)),
    ControlDecl("reset_learning", _event(ResetLearning()), (RESET_LEARNING,)),
)
"""Every control a page can change, one declaration each (a test checks that no name and no
field is declared twice)."""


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
"""Every control a page can change, by the name :func:`sanitize` takes: the names of
:data:`DECLARATIONS`, spelt out for the type checker (a test checks that the two agree)."""

DECLS: Mapping[Control, ControlDecl] = MappingProxyType({d.name: d for d in DECLARATIONS})
"""The declaration of each control, by name."""

PARSERS: Mapping[Control, Parser] = MappingProxyType({d.name: d.parse for d in DECLARATIONS})
"""The parser of each control, read-only, from :data:`DECLARATIONS`."""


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
