"""The page's widgets, built from their declarations: one :class:`app.sim.controls.Field`
makes the viser handle (label, range, step, default, choices, marks, hint) and registers what
the gate lets a page send it (:meth:`app.ui.context.ControlRegistry.declare`), so that the two
can never disagree. No panel calls viser's ``add_slider``, ``add_button``, ... itself (a test
checks that); panels build through ``PanelContext.add`` and ``PanelContext.control``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Protocol

from app.sim.controls import Field

_DECLARED = object()  # the field's own default

COMMAND = Field("", "command")
"""A hotkey of the page's command palette (``app.ui.keys``, ``app.ui.timeline_panel``): its
label, key and modifier are the item's."""


class Registry(Protocol):
    """Where a built handle's spec goes (``app.ui.context.ControlRegistry``)."""

    def declare(self, handle: Any, field: Field, choices: Sequence[str] = ()) -> None: ...


def _bound(x: float) -> float | None:
    return x if math.isfinite(x) else None


def build(
    api: Any,
    field: Field,
    registry: Registry,
    *,
    label: str | None = None,
    hint: str | None = None,
    value: Any = _DECLARED,
    choices: Sequence[str] | None = None,
    shown: tuple[float, float, float] | None = None,
    **extra: Any,
) -> Any:
    """The viser handle of ``field``, added to ``api``'s current container, its spec
    registered with ``registry``.

    Args:
        label, hint: an item's (a preset's button, a hotkey) or a label that follows the run
            (Play / Pause); by default the field's.
        value: its first value, when the run says it (the snapshot's input, arena, ...).
        choices: the options of a field whose choices are known only at run time (and only
            then: a field with declared choices takes no others).
        shown: a ``live_range`` slider's ends and step now, within its declared range.
        extra: how it looks, not what it takes (``icon``, ``color``, ``order``, ``disabled``,
            ``visible``, ``mime_type``, a command's ``hotkey`` and ``modifier``).
    """
    if bool(field.offered) != (choices is not None):
        raise ValueError(f"{field.label}: choices are given at build time iff they are offered")
    if (shown is not None) != field.live_range:
        raise ValueError(f"{field.label}: a slider's range follows the run iff it is live_range")
    lo, hi, step = (field.lo, field.hi, field.step) if shown is None else shown
    if not field.lo <= lo <= hi <= field.hi:
        raise ValueError(f"{field.label}: {lo}..{hi} is outside {field.lo}..{field.hi}")
    text = field.label if label is None else label
    tip = field.hint if hint is None else hint
    options = field.choices if choices is None else tuple(choices)
    initial = field.default if value is _DECLARED else value
    widget = field.widget
    handle: Any
    if widget == "slider":
        handle = api.add_slider(text, lo, hi, step, initial, marks=field.marks, hint=tip, **extra)
    elif widget == "number":
        handle = api.add_number(
            text,
            initial,
            min=_bound(field.lo),
            max=_bound(field.hi),
            step=field.step,
            hint=tip,
            **extra,
        )
    elif widget == "checkbox":
        handle = api.add_checkbox(text, initial, hint=tip, **extra)
    elif widget == "dropdown":
        handle = api.add_dropdown(text, options, initial_value=initial, hint=tip, **extra)
    elif widget == "buttons":
        handle = api.add_button_group(text, options, hint=tip, **extra)
    elif widget == "button":
        handle = api.add_button(text, hint=tip, **extra)
    elif widget == "upload":
        handle = api.add_upload_button(text, hint=tip, **extra)
    elif widget == "command":
        handle = api.add_command(text, **extra)
    else:
        raise ValueError(f"{field.label}: no widget {widget!r}")
    registry.declare(handle, field, choices=options)
    return handle
