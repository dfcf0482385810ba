"""The Damage folder: break and repair parts of the running robot, watch the neural damage
detector, and let the robot learn around a failed part (``robot.damage``, ``neuro.learning``).

Every control turns into a request for the loop (``app.sim.requests.SetDamage``, ``Repair``,
``SetLearning``, ``ResetLearning``); the folder shows what the loop reports in its snapshot.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any

import viser

from app.sim.requests import LEARNING_RATE_RANGE
from app.sim.state import Snapshot

if TYPE_CHECKING:
    from app.ui.context import PanelContext

log = logging.getLogger(__name__)

PARTS = ("M1", "M2", "M3", "M4", "M5", "M6", "M7", "IR1", "IR2")
KINDS = ("dead", "jammed", "weak", "stuck")
PART_LABELS = {
    "M1": "M1 rear leg",
    "M2": "M2 rear wheel",
    "M3": "M3 right front leg",
    "M4": "M4 left front wheel",
    "M5": "M5 left front leg",
    "M6": "M6 right front wheel",
    "M7": "M7 body hinge",
    "IR1": "IR1 left IR sensor",
    "IR2": "IR2 right IR sensor",
}


class DamageFolder:
    """Part, kind and amount, Break and Repair; learning on/off, its rate, reset and save."""

    def __init__(self, ctx: PanelContext, api: viser.GuiApi, snap: Snapshot) -> None:
        self.ctx = ctx
        self.part = api.add_dropdown(
            "Part",
            PARTS,
            initial_value="M4",
            hint="A motor (M1..M7, named after its motor neuron) or an IR sensor.",
        )
        self.kind = api.add_dropdown(
            "Kind",
            KINDS,
            initial_value="dead",
            hint="dead: no torque (an IR sensor reads nothing); jammed: the joint locks; "
            "weak: the torque fraction below is left; stuck: an IR sensor keeps its reading.",
        )
        self.amount = api.add_slider(
            "Torque left", 0.0, 0.95, 0.05, 0.3, hint="For a weak motor: the fraction left."
        )
        self.brk = api.add_button("Break", icon=viser.Icon.BOLT)
        self.repair = api.add_button("Repair part", icon=viser.Icon.TOOL)
        self.repair_all = api.add_button("Repair all", icon=viser.Icon.TOOLS)
        self.status = api.add_markdown(_status(snap))
        self.learning = api.add_checkbox(
            "Learning",
            False,
            hint="ICO + reward-modulated learning on the synapses D4 -> M2 and D6 -> M2: "
            "after a front wheel fails, the rear wheel learns to steer against the turn.",
        )
        lo, hi = LEARNING_RATE_RANGE
        self.rate = api.add_slider("Learning rate", lo, hi, 0.1, 1.0)
        self.reset = api.add_button("Reset learned weights")
        self.save = api.add_button("Save learned synapses", icon=viser.Icon.DOWNLOAD)
        ctx.controls.spec(self.part, "choice", choices=PARTS)
        ctx.controls.spec(self.kind, "choice", choices=KINDS)
        ctx.controls.spec(self.amount, "number", lo=0.0, hi=0.95)
        ctx.controls.spec(self.learning, "bool")
        ctx.controls.spec(self.rate, "number", lo=lo, hi=hi)
        for button in (self.brk, self.repair, self.repair_all, self.reset, self.save):
            ctx.controls.spec(button, "button")
        for handle in (self.part, self.kind, self.amount, self.learning, self.rate):
            ctx.controls.accepted(handle, handle.value)
        self.brk.on_click(ctx.forward("damage", self._damage))
        self.repair.on_click(ctx.forward("repair", lambda: self.part.value))
        self.repair_all.on_click(ctx.forward("repair", lambda: "all"))
        learn = ctx.forward("learning", lambda: [self.learning.value, self.rate.value])
        self.learning.on_update(learn)
        self.rate.on_update(learn)
        self.reset.on_click(ctx.forward("reset_learning", lambda: None))
        self.save.on_click(self._save)

    def _damage(self) -> list[Any]:
        if self.kind.value == "weak":
            return [self.part.value, self.kind.value, float(self.amount.value)]
        return [self.part.value, self.kind.value]

    def _save(self, event: Any) -> None:
        """Send the learned synapses (TOML) to the page that asked."""
        ctx = self.ctx
        state = ctx.loop.latest.damage
        if state is None:
            return
        data = state.learned_toml.encode()
        client = getattr(event, "client", None)
        targets = [client] if client is not None else list(ctx.server.get_clients().values())
        for target in targets:
            refused = ctx.downloads.start(
                target, "trisphere_learned.toml", lambda: (len(data), iter([data]))
            )
            if refused is not None:
                ctx.tell_once(target, "Download not started", refused)

    def publish(self, snap: Snapshot) -> None:
        """The damaged parts, the detector and the learned weights as the loop has them."""
        self.status.content = _status(snap)
        state = snap.damage
        if state is not None:
            self.learning.value = state.learning
            self.ctx.controls.accepted(self.learning, state.learning)


def _status(snap: Snapshot) -> str:
    state = snap.damage
    if state is None:
        return "This simulation has no damage model."
    broken = ", ".join(
        f"{PART_LABELS[p]} {k}" + (f" {a:g}" if a is not None else "")
        for p, (k, a) in state.damages.items()
    )
    fired = ", ".join(f"{p} {v:.2f}" for p, v in state.detector.items() if v > 0.05)
    weights = ", ".join(f"{k}: {v:+.2f}" for k, v in state.weights.items())
    return (
        f"**Damaged:** {broken or 'nothing'}  \n"
        f"**Detector** (0 healthy .. 1): {fired or 'all quiet'}  \n"
        f"**Learned:** {weights}" + (" (learning)" if state.learning else "")
    )
