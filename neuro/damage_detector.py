"""A neural damage detector: each motor's command (its efference copy) against what the
proprioceptive sensors report, integrated with a leak so that one bump is not a damage.

Per watched part k (M1..M7, then the IR sensors IR1, IR2) three neurons, updated once per
control period (all numbers here are **R**, set from measured healthy and damaged runs; see
``experiments/damage_recovery.py`` and ``docs/results.md``):

* a mismatch neuron ``E_k = min(|f_k - e_k|, CAP_k)`` between the efference copy ``e_k`` and the
  proprioceptive feedback ``f_k`` (both in the motor neuron's units, see
  :data:`neuro.weights.PROPRIO_INPUTS`). It is silenced while the command is changing (a leaky
  trace of ``|e_k(t) - e_k(t-1)|`` above :data:`SETTLE`): the comparison only predicts the
  settled response, and a servo or a wheel that is still following a new command is not broken.
  The cap bounds what one jolt (a push, a bump) can contribute.
* the front wheels' mismatch neurons inhibit each other (each keeps what exceeds the other's):
  a deficit both share is the body's load, not a motor;
* a leaky integrator ``L_k(t+1) = a_k L_k(t) + (1 - a_k) E_k(t)`` (a linear neuron with
  self-weight ``a_k``, time constant ``TAU_k``);
* the output neuron ``D_k = max(0, tanh(GAIN * (L_k - THETA_k)))``, 0 (healthy) .. 1.

An IR sensor has no command; its mismatch neuron fires when a reading that sees something
stays exactly the same from one period to the next (a live sensor's reading always carries
noise), so a stuck sensor is found and a dead one (reading "nothing seen") is not: it cannot be
told apart from free space.

A joint's servo follows a moving target (the gait) with a lag, so for the legs and the hinge
the efference copy goes through a forward model of the healthy servo (:data:`SERVO_FOLLOW`)
before the comparison, and the comparison is never silenced.

The state is ``L``, the command-change traces, the previous efference copies, the forward models
(:data:`STATE_SIZE` floats), so a restored simulation continues exactly.
"""

from __future__ import annotations

import math

import numpy as np

from neuro import arithmetic
from neuro.weights import DETECTOR_NEURONS

PARTS = tuple(part for _, part, _ in DETECTOR_NEURONS)
"""The watched parts in the order of the detector's arrays: M1..M7, IR1, IR2."""
NEURONS = tuple(name for name, _, _ in DETECTOR_NEURONS)
N = len(PARTS)
WHEELS = np.array([p in ("M2", "M4", "M6") for p in PARTS])
JOINTS = np.array([p in ("M1", "M3", "M5", "M7") for p in PARTS])
SENSORS = np.array([p.startswith("IR") for p in PARTS])
FRONT = (PARTS.index("M4"), PARTS.index("M6"))

#: Largest mismatch one period contributes (motor units): wheels, joints, IR (0/1).
CAP = np.where(WHEELS, 0.3, np.where(JOINTS, 0.5, 1.0))
#: Integration time constants (s).
TAU = np.where(WHEELS, 0.35, np.where(JOINTS, 0.3, 0.3))
#: Integrated mismatch at which the output starts to rise.
THETA = np.array([0.12, 0.06, 0.12, 0.06, 0.12, 0.06, 0.16, 0.5, 0.5])
GAIN = 20.0
#: Command-change trace: decay per period, and the level above which the comparison is off
#: (wheels only: a joint's servo is followed by its forward model instead).
CHANGE_DECAY = 0.8
SETTLE = 0.05
#: Forward model of a healthy joint servo: its angle follows the target with this lag per
#: period (a first-order low-pass, in motor units).
SERVO_FOLLOW = 0.6
STATE_SIZE = 6 * N
"""Levels, change traces, previous readings and joint models, and whether each of the last two
is there yet (a saved state is finite: a trace refuses NaN in its state)."""


class DamageDetector:
    """The detector's neurons for one robot (in plain floats: numpy's per-call cost on
    nine-element arrays would be most of the detector's time; the outputs still go through
    :func:`neuro.arithmetic.tanh`).

    Args:
        control_hz: update rate (sets the leaks from :data:`TAU`).
    """

    def __init__(self, control_hz: float) -> None:
        self._leak = [math.exp(-1.0 / (t * float(control_hz))) for t in TAU.tolist()]
        self.leak = np.array(self._leak)
        self.reset()

    def reset(self) -> None:
        self._level = [0.0] * N  # L_k
        self._change = [0.0] * N  # leaky |de/dt| trace
        self._prev = [math.nan] * N  # e_k(t-1) (IR: the previous reading)
        self._model = [math.nan] * N  # forward model of each joint's angle
        self._mismatch = [0.0] * N
        self._out = [0.0] * N

    @property
    def level(self) -> np.ndarray:
        return np.array(self._level)

    @property
    def mismatch(self) -> np.ndarray:
        return np.array(self._mismatch)

    @property
    def output(self) -> np.ndarray:
        """The outputs ``D`` (a copy), in :data:`PARTS` order."""
        return np.array(self._out)

    @property
    def outputs(self) -> list[float]:
        """The outputs ``D`` as a list (do not modify)."""
        return self._out

    def step(self, efference: list[float], feedback: list[float], expected: list[bool]) -> None:
        """One period. ``efference`` and ``feedback``: N values in motor units (IR entries:
        the reading the controller saw, m, negative = nothing seen, in ``feedback``);
        ``expected``: whether each part has a prediction now (a wheel that is driven, a servo
        that is powered)."""
        mismatch = [0.0] * N
        for k in range(N):
            e, f, prev = efference[k], feedback[k], self._prev[k]
            if _SENSOR[k]:
                # IR: a reading that sees something and equals the previous one exactly.
                mismatch[k] = 1.0 if f >= 0.0 and f == prev else 0.0
                self._prev[k] = f
                continue
            change = CHANGE_DECAY * self._change[k] + (0.0 if prev != prev else abs(e - prev))
            self._change[k] = change
            model = self._model[k]
            if model != model:
                model = f
            model = model + SERVO_FOLLOW * (e - model)
            self._model[k] = model
            predicted = model if _JOINT[k] else e
            if (change < SETTLE or _JOINT[k]) and expected[k]:
                mismatch[k] = min(abs(f - predicted), _CAP[k])
            self._prev[k] = e
        # The front wheels inhibit each other: a deficit both share is the body's load (the
        # robot rocking back while it reverses, a wall), one of them alone is its motor.
        a, b = FRONT
        m4, m6 = mismatch[a], mismatch[b]
        mismatch[a], mismatch[b] = max(0.0, m4 - m6), max(0.0, m6 - m4)
        self._mismatch = mismatch
        level = self._level
        above = []
        for k in range(N):
            leak = self._leak[k]
            level[k] = leak * level[k] + (1.0 - leak) * mismatch[k]
            if level[k] > _THETA[k]:
                above.append(k)
        self._out = self._outputs(above)

    def _outputs(self, above: list[int]) -> list[float]:
        """``max(0, tanh(GAIN (L - THETA)))``: exactly 0 wherever ``L <= THETA``."""
        out = [0.0] * N
        if above:
            x = np.array([GAIN * (self._level[k] - _THETA[k]) for k in above])
            for k, v in zip(above, arithmetic.tanh(x).tolist(), strict=True):
                out[k] = max(0.0, v)
        return out

    # ---------------------------------------------------------------- state
    def get_state(self) -> np.ndarray:
        known = [not math.isnan(v) for v in (*self._prev, *self._model)]
        values = [
            v if ok else 0.0 for v, ok in zip((*self._prev, *self._model), known, strict=True)
        ]
        return np.array([*self._level, *self._change, *values, *map(float, known)])

    def set_state(self, state: np.ndarray) -> None:
        s = np.asarray(state, dtype=float).tolist()
        self._level = s[:N]
        self._change = s[N : 2 * N]
        values, known = s[2 * N : 4 * N], s[4 * N : 6 * N]
        values = [v if ok else math.nan for v, ok in zip(values, known, strict=True)]
        self._prev, self._model = values[:N], values[N:]
        self._out = self._outputs([k for k in range(N) if self._level[k] > _THETA[k]])


_SENSOR = SENSORS.tolist()
_JOINT = JOINTS.tolist()
_CAP = CAP.tolist()
_THETA = THETA.tolist()
