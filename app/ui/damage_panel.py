"""The Damage folder: break and repair parts of the running robot, watch the neural damage
detector, and let the robot learn around a failed part (``robot.damage``, ``neuro.learning``).

Every control turns into a request for the loop (``app.sim.requests.SetDamage``, ``Repair``,
``SetLearning``, ``ResetLearning``); the folder shows what the loop reports in its snapshot.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any

import viser

from app.sim import controls as decl
from app.sim.controls import Field
from app.sim.state import Snapshot

if TYPE_CHECKING:
    from app.ui.context import PanelContext

log = logging.getLogger(__name__)

SAVE_LEARNED = Field("Save learned synapses", "button")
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
        self.part = ctx.add(api, decl.DAMAGE_PART)
        self.kind = ctx.add(api, decl.DAMAGE_KIND)
        self.amount = ctx.add(api, decl.DAMAGE_AMOUNT)
        self.brk = ctx.add(api, decl.BREAK, icon=viser.Icon.BOLT)
        self.repair = ctx.add(api, decl.REPAIR_PART, icon=viser.Icon.TOOL)
        self.repair_all = ctx.add(api, decl.REPAIR_ALL, icon=viser.Icon.TOOLS)
        self.status = api.add_markdown(_status(snap))
        self.learning = ctx.add(api, decl.LEARNING)
        self.rate = ctx.add(api, decl.LEARNING_RATE)
        self.reset = ctx.add(api, decl.RESET_LEARNING)
        self.save = ctx.add(api, SAVE_LEARNED, icon=viser.Icon.DOWNLOAD)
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
