"""The controller's inputs I1..I5 as the lab feeds them, and the preset that may be scripting them.

Three sources set them: the page (a slider, a key), the IR sensors (autonomous: each period
the simulation replaces I1 and I2 with its rangefinders) and a running preset, whose schedule
(``app.sim.presets``) sets them at given simulated times until the user touches an input. The
loop thread owns one :class:`InputFeed` and hands its values to the simulation before every
period.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from app.sim.presets import Preset, inputs_at, phase_at
from app.sim.protocols import SimulationLike
from app.sim.requests import INPUT_NAMES
from app.sim.state import NO_PRESET, Notice, PresetState


class InputFeed:
    """I1..I5, whether the IR sensors drive I1 and I2, and the running preset (loop thread only)."""

    def __init__(self, posture: str) -> None:
        self.values = {"I1": -1.0, "I2": -1.0, "I3": 0.0, "I4": 0.0, "I5": 0.0}
        if posture == "dormant":
            self.values["I4"] = 1.0
        self.autonomous = False
        self.preset: Preset | None = None
        self._preset_t0 = 0.0  # simulated time the preset began
        self._phase = ""

    def set(self, name: str, value: float) -> Notice | None:
        """An input set by hand: it stops a running preset (the notice says so) and is ignored
        for I1 and I2 while the IR sensors drive them."""
        notice = None
        if self.preset is not None:
            notice = ("Preset stopped", "An input was changed by hand.")
            self.preset = None
        if not (self.autonomous and name in ("I1", "I2")):
            self.values[name] = value
        return notice

    def set_autonomous(self, enabled: bool, fed: Sequence[float]) -> None:
        """Switch the IR sensors' drive of I1 and I2. Switched off, hand control goes on where
        the sensors left them (``fed``: the inputs the controller last received), which is
        also what the I1/I2 sliders show at that moment."""
        if self.autonomous and not enabled:
            self.values["I1"], self.values["I2"] = float(fed[0]), float(fed[1])
        self.autonomous = enabled

    def take_from(self, sim: SimulationLike) -> None:
        """Go on with the inputs ``sim`` holds (a branch from a recorded row); no preset."""
        self.values = dict(zip(INPUT_NAMES, (float(v) for v in sim.inputs), strict=True))
        self.autonomous = bool(sim.ir_drives_inputs)
        self.preset = None

    def begin(self, preset: Preset, sim_time: float) -> None:
        """Start ``preset``'s schedule at simulated time ``sim_time``."""
        self.autonomous = preset.autonomous
        self.values.update(inputs_at(preset, 0.0))
        self.preset = preset
        self._preset_t0 = sim_time
        self._phase = preset.phases[0].label

    def stop_preset(self) -> None:
        self.preset = None

    def play(self, sim_time: float) -> Notice | None:
        """Set the inputs the running preset gives at ``sim_time``; past its end it stops (the
        notice says so)."""
        preset = self.preset
        if preset is None:
            return None
        t = sim_time - self._preset_t0
        if t >= preset.duration_s:
            self.preset = None
            return ("Preset finished", preset.title)
        self.values.update(inputs_at(preset, t))
        self._phase = preset.phases[phase_at(preset, t)].label
        return None

    def feed(self, sim: SimulationLike) -> None:
        """Hand the inputs to the simulation for its next period."""
        sim.ir_drives_inputs = self.autonomous
        sim.inputs = np.array([self.values[n] for n in INPUT_NAMES])

    def preset_state(self, sim_time: float) -> PresetState:
        """What the snapshot shows of the preset at ``sim_time``."""
        preset = self.preset
        if preset is None:
            return NO_PRESET
        return PresetState(name=preset.name, phase=self._phase, elapsed=sim_time - self._preset_t0)
