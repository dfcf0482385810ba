"""Switches for the paper's three binary inputs, I3 (wheels | legs), I4 (transformed | dormant)
and I5 (step right | step left), and the "analog inputs" option that shows the 0..1 sliders
of the sliders (``lab.gui.inputs``) instead, for intermediate values.

A switch is a checkbox whose label names what "on" means and whose hint names "off". Its
callback runs on viser's thread pool and queues a validated ``SetInput`` of 0 or 1, like every
other control; :meth:`InputSwitches.publish`, on the panel thread, shows the values the loop
set by itself (a preset, the Python API, a hotkey). The sliders stay the inputs' controls for
the Python API (``lab.gui.inputs["I3"].value = 1.0``): with the analog option off they are
hidden and disabled, so a page cannot move them, and the switches are the ones it can use.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from typing import Any, cast

import viser

from app.sim.controls import Control, Field
from app.sim.requests import INPUT_NAMES, SetInput
from app.ui.context import PanelContext

SWITCHED = ("I3", "I4", "I5")
# input -> (label: what "on" means, hint). On is 1, off is 0, as in the paper.
SWITCHES: dict[str, tuple[str, str]] = {
    "I3": (
        "I3 legs (off: wheels)",
        "Paper's input I3. On (1): walk with the legs, the oscillator steps the front legs "
        "sideways. Off (0): drive on the omnidirectional wheels. Hotkey 3.",
    ),
    "I4": (
        "I4 dormant (off: open)",
        "Paper's input I4. On (1): dormant, the legs retract and the two shells close into a "
        "sphere. Off (0): transformed, shells open and legs out, ready to move. Hotkey 4.",
    ),
    "I5": (
        "I5 step left (off: right)",
        "Paper's input I5, used in legged mode. On (1): sidestep to the left. Off (0): "
        "sidestep to the right (the phase switching network swaps which leg leads). Hotkey 5.",
    ),
}
SWITCH_FIELDS = {
    name: Field(label, "checkbox", default=False, hint=hint)
    for name, (label, hint) in SWITCHES.items()
}
ANALOG_LABEL = "Analog inputs (0..1 sliders)"
ANALOG = Field(
    ANALOG_LABEL,
    "checkbox",
    default=False,
    hint="Show I3, I4 and I5 as sliders from 0 to 1 instead of switches, for values "
    "in between (the network's neurons are continuous).",
)


class InputSwitches:
    """The I3/I4/I5 switches and the analog option, built in the current GUI container.

    Args:
        ctx: the panels' context (``submit``, ``show``, the control registry).
        sliders: the sliders of I1..I5 by name, which the switches set too.
        inputs: I1..I5 as the loop has them now.
    """

    def __init__(
        self,
        ctx: PanelContext,
        sliders: Mapping[str, viser.GuiSliderHandle],
        inputs: tuple[float, ...],
    ) -> None:
        self.ctx = ctx
        self.sliders = sliders
        api = ctx.server.gui
        self._lock = threading.Lock()  # a hotkey's read-modify-write of one switch
        self._loop_values = {n: float(inputs[INPUT_NAMES.index(n)]) for n in SWITCHED}
        self.boxes: dict[str, viser.GuiCheckboxHandle] = {}
        for name in SWITCHED:
            on = self._loop_values[name] >= 0.5
            self.boxes[name] = ctx.add(api, SWITCH_FIELDS[name], value=on)
        self.analog = ctx.add(api, ANALOG)
        for name, box in self.boxes.items():
            box.on_update(lambda event, n=name: self._switched(n, event))
        self.analog.on_update(self._analog_changed)

    # -- callbacks (viser's thread pool) ---------------------------------------------------

    def _switched(self, name: str, event: Any) -> None:
        if self.ctx.mirroring:
            return
        on = self.ctx.controls.event_value(event)
        self.set(name, 1.0 if on else 0.0, client=getattr(event, "client", None))

    def set(self, name: str, value: float, client: viser.ClientHandle | None = None) -> bool:
        """Queue ``value`` for input ``name`` and show it on its switch and slider; False if
        refused (the switch is put back)."""
        ctx = self.ctx
        request = ctx.submit(cast(Control, name), value, client=client)
        box, slider = self.boxes[name], self.sliders[name]
        if not isinstance(request, SetInput):
            ctx.show(box, slider.value >= 0.5)
            return False
        ctx.show(box, request.value >= 0.5)
        ctx.show(slider, request.value)
        ctx.controls.accepted(slider, request.value)
        return True

    def toggle(self, name: str, client: viser.ClientHandle | None = None) -> bool:
        """Flip input ``name`` between 0 and 1 (a value in between counts as its nearer end)."""
        with self._lock:
            current = float(self.sliders[name].value)
            return self.set(name, 0.0 if current >= 0.5 else 1.0, client=client)

    def _analog_changed(self, event: Any) -> None:
        if self.ctx.mirroring:
            return
        self.show_analog(bool(self.ctx.controls.event_value(event)))

    def show_analog(self, analog: bool) -> None:
        """Sliders (analog) or switches for I3..I5; the hidden ones take nothing from a page."""
        ctx = self.ctx
        live = ctx.loop.latest.network.inputs
        with ctx.mirrored():
            for name in SWITCHED:
                value = float(live[INPUT_NAMES.index(name)])
                slider, box = self.sliders[name], self.boxes[name]
                if analog:
                    slider.value = round(value, 2)
                    ctx.controls.accepted(slider, slider.value)
                else:
                    box.value = value >= 0.5
                slider.visible, slider.disabled = analog, not analog
                box.visible, box.disabled = not analog, analog

    def slider_enabled(self, name: str) -> bool:
        """Whether a page may move input ``name``'s slider (I1/I2 always, I3..I5 in analog
        mode)."""
        return name not in SWITCHED or bool(self.analog.value)

    # -- publishing (panel thread) ---------------------------------------------------------

    def publish(self, inputs: tuple[float, ...]) -> None:
        """Show an input the loop changed by itself on its switch (and on its hidden slider).

        A switch is written only when the loop's value changed since the last call: a page
        that flips a switch twice in a row must not see the first flip put back before the
        loop has applied the second.
        """
        ctx = self.ctx
        analog = bool(self.analog.value)
        with ctx.mirrored():
            for name in SWITCHED:
                value = float(inputs[INPUT_NAMES.index(name)])
                if value == self._loop_values[name]:
                    continue
                self._loop_values[name] = value
                self.boxes[name].value = value >= 0.5
                if not analog:
                    slider = self.sliders[name]
                    slider.value = round(value, 2)
                    ctx.controls.accepted(slider, slider.value)
