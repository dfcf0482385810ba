"""The lab's hotkeys, as viser commands (they also show in the command palette, Ctrl/Cmd+K).

A viser command fires on a key *press*: the page (Mantine's ``useHotkeys`` in viser 1.1.1's
client) listens to ``keydown`` and sends a ``CommandTriggerMessage`` for every one, the
browser's auto-repeat included, and sends nothing when the key is released. So "an obstacle
while the arrow key is held" is built from the presses: the first press puts the virtual
obstacle in front of the sensor for :data:`HOLD_FIRST_S`, longer than the usual auto-repeat
delay (500-660 ms), and every press that arrives while it is there keeps it until
:data:`HOLD_REPEAT_S` after that press (auto-repeat sends one every 30-40 ms). A tap is thus a
0.7 s obstacle, and a held key's obstacle lifts about 0.3 s after the key is let go.

Callbacks run on viser's thread pool and only queue requests (``PanelContext.submit``); the panel
thread calls :meth:`LabKeys.poll`, which lifts the obstacles whose time is up.
"""

from __future__ import annotations

import threading
import time
from typing import Any, cast

from app.sim.controls import Control
from app.ui.context import PanelContext
from app.ui.switches import InputSwitches
from app.ui.timeline_panel import COMMANDS as TIMELINE_COMMANDS
from app.ui.widgets import COMMAND

HOLD_FIRST_S = 0.7  # a first press outlasts the browser's auto-repeat delay (500-660 ms)
HOLD_REPEAT_S = 0.3  # presses while held are the auto-repeat (every 30-40 ms); a page busy
# drawing (software WebGL) may hold its key events back for 0.2 s: margin for that
OBSTACLE = 1.0  # I1/I2 of an obstacle touching the sensor

# (label, hotkey, modifier, action): the lab's commands. Not W A S D Q E (viser's page moves
# the camera with them); the arrow keys also orbit viser's camera, which cannot be turned off.
COMMANDS = (
    ("Play or pause the simulation", "space", None, "play"),
    ("Step one control period", "N", None, "step"),
    ("Reset the robot", "backspace", None, "reset"),
    ("I3: wheels / legs", "3", None, "toggle:I3"),
    ("I4: transformed / dormant", "4", None, "toggle:I4"),
    ("I5: step right / step left", "5", None, "toggle:I5"),
    ("IR sensors drive I1/I2 on / off", "I", None, "autonomous"),
    ("Obstacle on the left (I1) while held", "arrowleft", None, "obstacle:I1"),
    ("Obstacle on the right (I2) while held", "arrowright", None, "obstacle:I2"),
    ("Obstacle ahead (I1 and I2) while held", "arrowup", None, "obstacle:I1,I2"),
)


class Hold:
    """When a virtual obstacle, pressed by key presses that come and go, is to be lifted."""

    def __init__(self, first_s: float = HOLD_FIRST_S, repeat_s: float = HOLD_REPEAT_S) -> None:
        self.first_s = first_s
        self.repeat_s = repeat_s
        self.until: float | None = None  # when it lifts; None: not held

    def press(self, now: float) -> bool:
        """A press at ``now``; True if it starts a hold (nothing was held)."""
        if self.until is None:
            self.until = now + self.first_s
            return True
        self.until = max(self.until, now + self.repeat_s)
        return False

    def lift(self, now: float) -> bool:
        """True once, when the hold is over at ``now``."""
        if self.until is not None and now >= self.until:
            self.until = None
            return True
        return False


def key_name(hotkey: str, modifier: str | None) -> str:
    """A hotkey as the About folder writes it: "Shift+J", "Space", "←"."""
    names = {"arrowleft": "←", "arrowright": "→", "arrowup": "↑", "arrowdown": "↓"}
    key = names.get(hotkey, hotkey.capitalize() if len(hotkey) > 1 else hotkey)
    return "+".join([*(m.capitalize() for m in (modifier or "").split("+") if m), key])


def hotkey_table() -> str:
    """Markdown table of every hotkey of the page (the lab's and the timeline's)."""
    rows = ["| key | what it does |", "|---|---|"]
    for label, hotkey, modifier, _ in (*COMMANDS, *TIMELINE_COMMANDS):
        rows.append(f"| {key_name(hotkey, modifier)} | {label} |")
    rows.append("| Ctrl/Cmd+K | the command palette: every command by name |")
    return "\n".join(rows)


class LabKeys:
    """The lab's commands (:data:`COMMANDS`) and the virtual obstacles of the arrow keys."""

    def __init__(self, ctx: PanelContext, switches: InputSwitches) -> None:
        self.ctx = ctx
        self.switches = switches
        api: Any = ctx.server.gui  # COMMANDS holds viser's hotkey names as plain strings
        self._lock = threading.Lock()
        self.holds = {name: Hold() for name in ("I1", "I2")}
        self._before: dict[str, float] = {}  # the input's value before its obstacle
        self.commands = {
            action: ctx.add(api, COMMAND, label=label, hotkey=key, modifier=modifier)
            for label, key, modifier, action in COMMANDS
        }
        for action, command in self.commands.items():
            command.on_trigger(lambda event, a=action: self.trigger(a, event))

    def trigger(self, action: str, event: Any = None, now: float | None = None) -> None:
        """Do what command ``action`` says (``event``: viser's, with the page's client)."""
        ctx = self.ctx
        client = getattr(event, "client", None)
        latest = ctx.loop.latest
        kind, _, arg = action.partition(":")
        if kind == "play":
            ctx.submit("running", not latest.clock.running, client=client)
        elif kind == "step":
            ctx.submit("step", None, client=client)
        elif kind == "reset":
            ctx.submit("reset", None, client=client)
        elif kind == "toggle":
            self.switches.toggle(arg, client=client)
        elif kind == "autonomous":
            ctx.submit("autonomous", not latest.network.autonomous, client=client)
        elif kind == "obstacle":
            if latest.network.autonomous:
                if client is not None:
                    ctx.tell_once(
                        client,
                        "I1/I2 follow the IR sensors",
                        "Press I (or untick 'IR sensors drive I1/I2') to put obstacles "
                        "with the arrow keys.",
                    )
                return
            self.press(arg.split(","), time.monotonic() if now is None else now, client)

    def press(self, names: list[str], now: float, client: Any = None) -> None:
        """Arrow-key presses at ``now``: an obstacle before the sensors ``names``."""
        ctx = self.ctx
        for name in names:
            with self._lock:
                started = self.holds[name].press(now)
                if started:
                    self._before[name] = float(self.switches.sliders[name].value)
            if started and ctx.submit(cast(Control, name), OBSTACLE, client=client) is not None:
                ctx.show(self.switches.sliders[name], OBSTACLE)

    def poll(self, now: float | None = None) -> None:
        """Lift the obstacles whose time is up (the panel thread calls this)."""
        now = time.monotonic() if now is None else now
        ctx = self.ctx
        for name, hold in self.holds.items():
            with self._lock:
                if not hold.lift(now):
                    continue
                before = self._before.pop(name, -1.0)
            if ctx.submit(cast(Control, name), before) is not None:
                ctx.show(self.switches.sliders[name], before)

    def wait_time(self, now: float | None = None) -> float:
        """Seconds until the next obstacle lifts (inf: none held)."""
        now = time.monotonic() if now is None else now
        with self._lock:
            due = [h.until for h in self.holds.values() if h.until is not None]
        return max(0.0, min(due) - now) if due else float("inf")
