"""The memoryless baseline the paper's network is compared with: :class:`Braitenberg`.

It takes the same inputs I1..I5 through the same checks (:mod:`neuro.inputs`) and drives the
same motor neurons M1..M7 as :class:`neuro.Controller`, with no hidden neuron and no state.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from neuro import arithmetic
from neuro import weights as weights_table
from neuro.inputs import check_inputs, check_state
from neuro.protocol import KINDS


class Braitenberg:
    """A Braitenberg vehicle with the controller's interface and no memory.

    Each IR input drives the opposite-side wheel directly (I1 -> M6, I2 -> M4, their
    difference -> rear wheel M2): ``M4 = tanh(gain * I2 - bias)``, ``M6 = tanh(gain * I1 -
    bias)``, ``M2 = tanh(gain * (I2 - I1) / 2)``. The default gain is the MRC's input gain, so
    that the only difference from the MRC is the missing recurrence; ``bias`` > 0 is a forward
    drive (-1 is forward) that keeps the robot moving where its two readings balance, which
    otherwise stops it. I3/I4 gate wheels and legs as in the network; there is no CPG, so legs
    hold the stance. It is the baseline of the paper's corner discussion ("without state memory
    the robot needs to turn several times ... or it sometimes gets stuck").

    Args:
        gain: IR input gain (finite, > 0).
        bias: forward drive of the front wheels (finite).
    """

    kind = "braitenberg"
    groups: dict[str, tuple[str, ...]] = {
        "input": weights_table.INPUTS,
        "motor": weights_table.MOTORS,
    }
    optional_synapses = False
    without: frozenset[str] = frozenset(weights_table.MODULES)

    def __init__(self, gain: float = weights_table.MRC_INPUT, bias: float = 0.0) -> None:
        gain, bias = float(gain), float(bias)
        if not (np.isfinite(gain) and gain > 0):
            raise ValueError(f"Braitenberg gain must be a finite number > 0, got {gain}")
        if not np.isfinite(bias):
            raise ValueError(f"Braitenberg bias must be a finite number, got {bias}")
        self.gain, self.bias = gain, bias
        self._motors = np.zeros(7)
        self._inputs = np.zeros(5)

    def __repr__(self) -> str:
        return f"<Braitenberg gain={self.gain:g} bias={self.bias:g}>"

    @property
    def name(self) -> str:
        default = self.gain == weights_table.MRC_INPUT and self.bias == 0.0
        return KINDS["braitenberg"] + (
            "" if default else f" (gain {self.gain:g}, bias {self.bias:g})"
        )

    @property
    def neurons(self) -> tuple[str, ...]:
        return weights_table.INPUTS + weights_table.MOTORS

    @property
    def connections(self) -> list[tuple[str, str, float]]:
        g = self.gain
        return [
            ("I1", "M6", g),
            ("I2", "M4", g),
            ("I1", "M2", -g / 2),
            ("I2", "M2", g / 2),
            ("I4", "M1", weights_table.DORMANT_LEG),
            ("I4", "M3", weights_table.DORMANT_LEG),
            ("I4", "M5", weights_table.DORMANT_LEG),
            ("I4", "M7", weights_table.HINGE_GAIN),
        ]

    @property
    def activity(self) -> dict[str, float]:
        values = np.concatenate([self._inputs, self._motors])
        return dict(zip(self.neurons, values.tolist(), strict=True))

    @property
    def output(self) -> np.ndarray:
        return np.concatenate([self._inputs, self._motors])

    def reset(self) -> None:
        self._motors[:] = 0.0
        self._inputs[:] = 0.0

    def set_state(self, outputs: Sequence[float] | np.ndarray) -> None:
        """As :meth:`Controller.set_state`: inputs then motors, as :attr:`output`."""
        x = check_state(outputs, 12)
        self._inputs[:] = x[:5]
        self._motors[:] = x[5:]

    def step(self, inputs: Sequence[float] | np.ndarray) -> np.ndarray:
        """One update, with the inputs checked and clamped as in :meth:`Controller.step`."""
        x = check_inputs(inputs)
        i1, i2, i3, i4, _ = x
        g, b = self.gain, self.bias
        wheels_on = (1.0 - np.clip(i3, 0, 1)) * (1.0 - np.clip(i4, 0, 1))
        self._inputs[:] = x
        leg = weights_table.DORMANT_LEG * i4
        drive = (g * (i2 - i1) / 2, g * i2 - b, g * i1 - b)
        hinge = weights_table.HINGE_GAIN * i4 + weights_table.HINGE_BIAS
        m = arithmetic.tanh(np.array((leg, drive[0], leg, drive[1], leg, drive[2], hinge)))
        m[weights_table.WHEEL_MOTORS] *= wheels_on
        self._motors[:] = m
        return self._motors.copy()
