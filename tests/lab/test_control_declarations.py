"""Each control of the page is declared once (``app.sim.controls``, or a panel's own fields),
and that one declaration is what the page shows, what the gate checks and what the parser
clamps to.

The lab runs the toy simulation of ``tests.support.toy_lab``.
"""

from __future__ import annotations

import ast
import math
import typing
from pathlib import Path

import pytest

from app import Lab
from app.deps import viser_private
from app.sim import controls as decl
from app.sim.controls import DECLARATIONS, DECLS, PARSERS, Control, Field, Offered, sanitize
from app.sim.requests import (
    AddSynapse,
    InvalidRequest,
    SetDamage,
    SetLearning,
    SetStart,
    SetWeight,
)
from app.testing.wsclient import wait_for
from app.ui import widgets

APP = Path(__file__).resolve().parents[2] / "app"
# viser's GuiApi methods that make a control a page could change.
ADDERS = {
    "add_slider",
    "add_number",
    "add_checkbox",
    "add_dropdown",
    "add_button_group",
    "add_button",
    "add_command",
    "add_upload_button",
    "add_text",
    "add_multi_slider",
    "add_vector2",
    "add_vector3",
    "add_rgb",
    "add_rgba",
}


def test_every_control_has_one_declaration_and_no_field_is_declared_twice() -> None:
    names = [d.name for d in DECLARATIONS]
    assert len(names) == len(set(names))
    assert set(names) == set(typing.get_args(Control)) == set(DECLS) == set(PARSERS)
    fields = [id(f) for d in DECLARATIONS for f in d.fields]
    assert len(fields) == len(set(fields))
    # Every field a panel module declares is a field of at most one request control.
    assert all(isinstance(f, Field) for d in DECLARATIONS for f in d.fields)


def test_no_module_adds_a_widget_but_the_builder_of_declarations() -> None:
    """A widget made with viser's ``add_*`` outside ``app.ui.widgets`` would carry a range or
    choices of its own, a second declaration beside the one the gate checks."""
    found = []
    for path in sorted(APP.rglob("*.py")):
        if path == Path(widgets.__file__).resolve():
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and node.func.attr in ADDERS
            ):
                found.append(f"{path.relative_to(APP.parent)}:{node.lineno} {node.func.attr}")
    assert found == []


@pytest.mark.parametrize("name", ["I1", "I2", "I3", "I4", "I5", "speed"])
def test_the_parser_of_a_slider_clamps_to_the_slider_s_range(name: Control) -> None:
    (field,) = DECLS[name].fields
    assert math.isfinite(field.lo) and math.isfinite(field.hi) and field.lo < field.hi
    high, low = sanitize(name, 1e9), sanitize(name, -1e9)
    assert getattr(high, "value", getattr(high, "speed", None)) == field.hi
    assert getattr(low, "value", getattr(low, "speed", None)) == field.lo


def test_the_compound_parsers_clamp_to_their_fields_ranges() -> None:
    start = sanitize("start", ("transformed", 1e9, -1e9, 0.0))
    assert start == SetStart("transformed", (decl.START_X.hi, decl.START_Y.lo, 0.0))
    learning = sanitize("learning", [True, 1e9])
    assert learning == SetLearning(True, decl.LEARNING_RATE.hi)
    offered = Offered(neurons=("I1", "H1"), synapses=frozenset({("I1", "H1")}))
    weight = PARSERS["weight"](("I1", "H1", -1e9), offered)
    assert weight == SetWeight("I1", "H1", decl.WEIGHT.lo)
    added = PARSERS["add_synapse"](("I1", "H2", 1e9), Offered(neurons=("I1", "H1", "H2")))
    assert added == AddSynapse("I1", "H2", decl.ADD_WEIGHT.hi)
    weak = sanitize("damage", ["M4", "weak", 0.99])
    assert weak == SetDamage("M4", "weak", decl.DAMAGE_AMOUNT.hi)
    assert sanitize("damage", ["M4", "weak", -1.0]) == SetDamage(
        "M4", "weak", decl.DAMAGE_AMOUNT.lo
    )


def test_every_widget_shows_the_range_and_choices_the_gate_checks(lab: Lab) -> None:
    """Each handle a page can change was built from one field: its range (or, for a slider
    that follows the recording, its ends within the declared range), step and choices are the
    field's, and the gate's spec is the field's too."""
    gui = lab.gui
    registry = gui.ctx.controls
    # An edit of the network, so that the per-change undo buttons exist too.
    lab.loop.submit(SetWeight("H1", "H1", 1.5))
    assert wait_for(
        lambda: any(f is decl.REVERT_CHANGE for _, f, _ in registry.declared()), timeout=10
    )
    built: set[int] = set()
    for handle, field, spec in registry.declared():
        built.add(id(field))
        # The label is the handle's when it was declared (the weight slider's follows the
        # chosen element); all else is the field's.
        assert spec == field.spec(spec.label, spec.choices), field.label
        if field.choices:
            assert spec.choices == field.choices, field.label
        if field.widget in ("slider", "number"):
            shown = (handle.min, handle.max)
            if field.live_range:
                assert field.lo <= shown[0] <= shown[1] <= field.hi, field.label
            else:
                declared = tuple(x if math.isfinite(x) else None for x in (field.lo, field.hi))
                assert shown == declared, field.label
                assert handle.step == field.step, field.label
        if field.widget in ("dropdown", "buttons"):
            assert tuple(handle.options) == spec.choices, field.label
    every = {id(f) for d in DECLARATIONS for f in d.fields}
    assert every <= built  # every field of a request is on the page


def test_the_obstacle_dropdown_takes_the_arena_s_obstacles_and_nothing_else(lab: Lab) -> None:
    from robot.arenas import ArenaConfig, Obstacle

    editor = lab.gui.arena_editor
    assert editor is not None
    uuid = viser_private.handle_uuid(editor.selected)
    check = lab.gui.ctx.controls.check_update
    box = Obstacle("box", (0.8, 0.0), (0.3, 0.3, 0.3))
    editor.config = ArenaConfig(obstacles=(box,))
    editor._refresh_choices()
    label = editor.selected.options[1]
    assert check(uuid, label) == label
    with pytest.raises(InvalidRequest):
        check(uuid, "obstacle 7")


class _Api:
    """Records the ``add_slider`` and ``add_dropdown`` calls the builder makes."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, tuple, dict]] = []

    def add_slider(self, *args: object, **kw: object) -> object:
        self.calls.append(("add_slider", args, kw))
        return object()

    def add_dropdown(self, *args: object, **kw: object) -> object:
        self.calls.append(("add_dropdown", args, kw))
        return object()


class _Registry:
    def __init__(self) -> None:
        self.declared: list[tuple[Field, tuple[str, ...]]] = []

    def declare(self, handle: object, field: Field, choices: typing.Sequence[str] = ()) -> None:
        self.declared.append((field, tuple(choices)))


def test_the_builder_takes_range_and_choices_from_the_declaration_only() -> None:
    api, registry = _Api(), _Registry()
    widgets.build(api, decl.SPEED, registry)
    ((_, args, kw),) = api.calls
    assert args == ("Speed", decl.SPEED.lo, decl.SPEED.hi, decl.SPEED.step, decl.SPEED.default)
    assert kw["hint"] == decl.SPEED.hint and registry.declared == [(decl.SPEED, ())]
    with pytest.raises(ValueError):  # declared choices take no others
        widgets.build(api, decl.START_POSTURE, registry, choices=("upside down",))
    with pytest.raises(ValueError):  # run-time choices must be given
        widgets.build(api, decl.ARENA, registry)
    with pytest.raises(ValueError):  # only a live_range slider's ends follow the run
        widgets.build(api, decl.SPEED, registry, shown=(0.0, 100.0, 1.0))
    widgets.build(api, decl.ARENA, registry, choices=("flat", "corner"))
    assert registry.declared[-1] == (decl.ARENA, ("flat", "corner"))
