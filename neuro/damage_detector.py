"""A neural damage detector: each motor's command (its efference copy) against what the
proprioceptive sensors report, integrated with a leak so that one bump is not a damage.

Per watched part k (M1..M7, then the IR sensors IR1, IR2) three neurons, updated once per
control period (all numbers here are **R**, set from measured healthy and damaged runs; see
``scripts/measure_damage.py`` and ``docs/damage.md``):

* a mismatch neuron ``E_k = min(|f_k - p_k|, CAP_k)`` between the response ``p_k`` that the
  efference copy predicts and the proprioceptive feedback ``f_k``. The cap bounds what one jolt
  can contribute.
* a leaky integrator ``L_k(t+1) = a_k L_k(t) + (1 - a_k) E_k(t)`` (a linear neuron with
  self-weight ``a_k``, time constant ``TAU_k``);
* the output neuron ``D_k = max(0, tanh(GAIN * (L_k - THETA_k)))``, 0 (healthy) .. 1.

What is compared, per kind of part:

* **a wheel** (M2, M4, M6): the torque its speed loop asks for (the efference copy, clipped
  to the healthy motor's limit) against the torque the motor's current sensor reports
  (``wheel_torque`` fractions). A healthy motor gives what it is asked, whatever holds the
  wheel back (an obstacle it brushes, a wall, the body rocking): the comparison is exact but
  for the sensor's noise, so a load is never a damage. A dead or jammed motor gives nothing
  while its loop asks for the speed the wheel lost; a weak one is found only when it is asked
  for more than it has left. The wheel's speed cannot tell a dead front wheel apart from a
  held-back one: a dead wheel keeps rolling with the body (6.8 against 7.6 rad/s commanded).
* **a joint** (M1, M3, M5 legs, M7 hinge): its servo follows a moving target (the gait) with
  a lag, so the efference copy goes through a forward model of the healthy servo
  (:data:`SERVO_FOLLOW`, a first-order low-pass in motor units) and is compared with the
  potentiometer's angle.
* **an IR sensor** has no command; its mismatch neuron fires when a reading that sees
  something stays exactly the same from one period to the next (a live sensor's reading always
  carries noise), so a stuck sensor is found and a dead one (reading "nothing seen") is not: it
  cannot be told apart from free space.

The neurons are kept in the order of :data:`ORDER` (wheels, legs, hinge, IR sensors: the
order of the robot's sensors). The detector runs on every robot, healthy or not (its false
alarms are measured there): ``scripts/bench_damage.py`` measures what it costs a period.
The state is ``L``, the forward models and the IR sensors' previous readings
(:data:`STATE_SIZE` floats), so a restored simulation continues exactly.
"""

from __future__ import annotations

import math

import numpy as np

from neuro import arithmetic
from neuro.weights import DETECTOR_NEURONS

PARTS = tuple(part for _, part, _ in DETECTOR_NEURONS)
"""The watched parts in the order of the outputs: M1..M7, IR1, IR2."""
NEURONS = tuple(name for name, _, _ in DETECTOR_NEURONS)
N = len(PARTS)
ORDER = ("M2", "M4", "M6", "M1", "M5", "M3", "M7", "IR1", "IR2")
"""The parts in the order of the detector's arrays: wheels (rear, left, right), legs (rear,
left, right), the hinge, the IR sensors (left, right)."""
WHEELS = slice(0, 3)
JOINTS = slice(3, 7)
LEGS = slice(3, 6)
SENSORS = slice(7, 9)
_TO_PARTS = np.array([ORDER.index(p) for p in PARTS])

#: Largest mismatch one period contributes: wheels (torque fractions), joints (motor units).
CAP = np.array([0.3] * 3 + [0.5] * 4 + [1.0] * 2)
#: Integration time constants (s).
TAU = np.array([0.2] * 3 + [0.3] * 4 + [0.3] * 2)
#: Integrated mismatch at which the output starts to rise. Wheels: a healthy motor's mismatch
#: is its current sensor's noise alone (on average 0.0032 of the limit, 0.8 sigma), a dead front
#: wheel's grows to 0.06-0.08 within a second as it falls behind its command; 0.025 is eight
#: times the first and a third of the second.
THETA = np.array([0.025] * 3 + [0.12, 0.12, 0.12, 0.16, 0.5, 0.5])
GAIN = 20.0
#: Forward model of a healthy joint servo: its angle follows the target with this lag per
#: period (in motor units).
SERVO_FOLLOW = 0.6
STATE_SIZE = 3 * N
"""Levels (N), the joints' forward models (4) and whether they are there yet (1), the IR
sensors' previous readings (2) and whether they are there yet (2), zeros to 3 N."""


#: Where the detector keeps its state in :attr:`DamageDetector.values` (one float array, which
#: the compiled control period of :mod:`robot.period` updates in place): the levels ``L`` and
#: the mismatches ``E`` (in :data:`ORDER`), the joints' forward models, whether they are there
#: yet, the IR sensors' previous readings (NaN: none yet), the outputs ``D`` (in :data:`PARTS`).
LEVEL, MISMATCH, MODEL, MODEL_KNOWN, IR_PREV, OUTPUT = 0, N, 2 * N, 2 * N + 4, 2 * N + 5, 2 * N + 7
VALUES = 3 * N + 7


class DamageDetector:
    """The detector's neurons for one robot, in plain floats: numpy's per-call cost on
    nine-element arrays (a microsecond or more per operation, several for a reduction) would
    be most of the detector's time; the outputs still go through :func:`neuro.arithmetic.tanh`.
    :meth:`step` is the reference of the compiled period's copy (``robot.period``).

    Args:
        control_hz: update rate (sets the leaks from :data:`TAU`).
    """

    def __init__(self, control_hz: float) -> None:
        self.leak = np.exp(-1.0 / (TAU * float(control_hz)))
        self._leak = self.leak.tolist()
        self._zero = [0.0] * N
        self.values = np.zeros(VALUES)
        self.reset()

    def reset(self) -> None:
        v = self.values
        v[:] = 0.0
        v[IR_PREV : IR_PREV + 2] = math.nan

    @property
    def level(self) -> np.ndarray:
        """``L`` in :data:`PARTS` order (a copy)."""
        level: np.ndarray = self.values[LEVEL : LEVEL + N][_TO_PARTS]
        return level

    @property
    def mismatch(self) -> np.ndarray:
        """``E`` in :data:`PARTS` order (a copy)."""
        mismatch: np.ndarray = self.values[MISMATCH : MISMATCH + N][_TO_PARTS]
        return mismatch

    @property
    def output(self) -> np.ndarray:
        """The outputs ``D`` in :data:`PARTS` order (a copy)."""
        return self.values[OUTPUT : OUTPUT + N].copy()

    @property
    def outputs(self) -> list[float]:
        """The outputs ``D`` in :data:`PARTS` order, as a list."""
        outputs: list[float] = self.values[OUTPUT : OUTPUT + N].tolist()
        return outputs

    def step(
        self, efference: list[float], feedback: list[float], ir_left: float, ir_right: float
    ) -> None:
        """One period. ``efference`` and ``feedback``: the first 7 parts of :data:`ORDER`
        (wheels: torques as fractions of the motor's limit, the asked and the sensed; joints:
        targets and angles in motor units); the IR readings the controller saw (m, negative =
        nothing seen)."""
        v = self.values
        if not v[MODEL_KNOWN]:
            v[MODEL : MODEL + 4] = feedback[3:7]
            v[MODEL_KNOWN] = 1.0
        model = v[MODEL : MODEL + 4].tolist()
        m = [0.0] * N
        for k in range(3):
            m[k] = min(abs(feedback[k] - efference[k]), _CAP[k])
        for k in range(4):
            y = model[k] + SERVO_FOLLOW * (efference[3 + k] - model[k])
            model[k] = y
            m[3 + k] = min(abs(feedback[3 + k] - y), _CAP[3 + k])
        prev = v[IR_PREV : IR_PREV + 2].tolist()
        m[7] = 1.0 if ir_left >= 0.0 and ir_left == prev[0] else 0.0
        m[8] = 1.0 if ir_right >= 0.0 and ir_right == prev[1] else 0.0
        level, leak, theta = v[LEVEL : LEVEL + N].tolist(), self._leak, _THETA
        above = False
        for k in range(N):
            a = leak[k]
            x = a * level[k] + (1.0 - a) * m[k]
            level[k] = x
            if x > theta[k]:
                above = True
        v[MODEL : MODEL + 4] = model
        v[MISMATCH : MISMATCH + N] = m
        v[IR_PREV], v[IR_PREV + 1] = ir_left, ir_right
        v[LEVEL : LEVEL + N] = level
        v[OUTPUT : OUTPUT + N] = self._compute_outputs() if above else self._zero

    def _compute_outputs(self) -> list[float]:
        """``max(0, tanh(GAIN (L - THETA)))`` in :data:`PARTS` order: exactly 0 wherever
        ``L <= THETA``."""
        level = self.values[LEVEL : LEVEL + N]
        x = GAIN * (level - THETA)
        out = np.where(level > THETA, np.maximum(arithmetic.tanh(x), 0.0), 0.0)
        result: list[float] = out[_TO_PARTS].tolist()
        return result

    # ---------------------------------------------------------------- state
    def get_state(self) -> np.ndarray:
        """:data:`STATE_SIZE` floats (:meth:`set_state` restores them)."""
        return np.array(self.state_list())

    def state_list(self) -> list[float]:
        """:meth:`get_state` as a list (one assignment fills a trace row's state)."""
        v = self.values.tolist()
        known = v[MODEL_KNOWN] != 0.0
        model = [*v[MODEL : MODEL + 4], 1.0] if known else _NO_MODEL
        a, b = v[IR_PREV], v[IR_PREV + 1]
        a_known, b_known = a == a, b == b  # not NaN
        return [*v[LEVEL : LEVEL + N], *model, a if a_known else 0.0, b if b_known else 0.0,
                float(a_known), float(b_known), *_STATE_PAD]  # fmt: skip

    def set_state(self, state: np.ndarray) -> None:
        s = np.asarray(state, dtype=float).tolist()
        v = self.values
        v[LEVEL : LEVEL + N] = s[:N]
        v[MISMATCH : MISMATCH + N] = 0.0
        v[MODEL_KNOWN] = 1.0 if s[N + 4] else 0.0
        v[MODEL : MODEL + 4] = s[N : N + 4]
        v[IR_PREV : IR_PREV + 2] = [s[N + 5 + k] if s[N + 7 + k] else math.nan for k in range(2)]
        above = any(x > t for x, t in zip(s[:N], _THETA, strict=True))
        v[OUTPUT : OUTPUT + N] = self._compute_outputs() if above else self._zero


_STATE_PAD = (0.0,) * (STATE_SIZE - N - 9)
_NO_MODEL = [0.0] * 5
_CAP = CAP.tolist()
_THETA = THETA.tolist()
