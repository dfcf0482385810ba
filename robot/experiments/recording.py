"""Drive a :class:`robot.Simulation` through an input schedule and record what it did.

The recording is taken once per control period (``1 / neuro.CONTROL_HZ``), the rate at which
the network updates, so neuron signals are sampled without aliasing and a trace of T seconds
has ``T * CONTROL_HZ`` rows.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import neuro
from robot import mapping
from robot.experiments.report import write_csv

DT = 1.0 / neuro.CONTROL_HZ
"""Seconds per control period and per recorded sample."""

LEG_MOTORS = tuple(neuro.MOTORS[i] for i in mapping.LEG_NEURON)
"""The motor neuron driving each leg joint, in the model's leg order (rear, left, right):
M1, M5, M3."""

NEURONS = ("H1", "H2")
"""Hidden neurons recorded besides the motors (the MRC's memory)."""

SECONDS_SCALE_RANGE = (0.01, 100.0)
"""Valid ``seconds_scale`` of every experiment. At 0.01 the shortest scaled segment of any
experiment (the ablation's 4 s turning test) still spans one control period, and every
experiment runs to its summary; numbers that need longer runs (fig3's CPG frequency and phase
below about 0.2) read NaN. Much smaller scales leave segments without a single sample (fig3
fails on an empty trace below 0.0017). At 100, fig3 alone simulates an hour; beyond that a slip
such as 1e30 would never finish."""


def check_seconds_scale(seconds_scale: float) -> float:
    """``seconds_scale`` as a float, or ValueError when it is outside
    :data:`SECONDS_SCALE_RANGE` (NaN and infinities included), before any simulation runs."""
    low, high = SECONDS_SCALE_RANGE
    try:
        value = float(seconds_scale)
    except (TypeError, ValueError):
        raise ValueError(f"seconds_scale must be a number, got {seconds_scale!r}") from None
    if not low <= value <= high:
        raise ValueError(f"seconds_scale must be in {low:g}..{high:g}, got {seconds_scale!r}")
    return value


@dataclass(frozen=True)
class Segment:
    """A stretch of constant manual inputs: ``label`` for ``seconds`` with I1..I5 = ``inputs``.

    ``None`` for I1 or I2 leaves them to the IR sensors (autonomous obstacle avoidance).
    """

    label: str
    seconds: float
    inputs: tuple[float | None, float | None, float, float, float]


@dataclass
class Trace:
    """Recorded signals, one row per control period.

    Attributes:
        t: time (s), shape (n,).
        inputs: I1..I5, shape (n, 5).
        motors: M1..M7, shape (n, 7).
        hidden: H1, H2 (NaN where the module is absent), shape (n, 2).
        pose: x (m), y (m), yaw (rad, CCW), shape (n, 3).
        height: body centre height (m), shape (n,).
        legs: measured leg joint angles (rad), shape (n, 3), in the order of
            :data:`LEG_MOTORS`: rear (M1), front left (M5), front right (M3).
        ir: IR proximities in [0, 1] (left, right), shape (n, 2).
        contacts: cumulative body-wall contacts, shape (n,).
        mode: robot mode per row.
        segment: label of the schedule segment per row.
    """

    t: list = field(default_factory=list)
    inputs: list = field(default_factory=list)
    motors: list = field(default_factory=list)
    hidden: list = field(default_factory=list)
    pose: list = field(default_factory=list)
    height: list = field(default_factory=list)
    legs: list = field(default_factory=list)
    ir: list = field(default_factory=list)
    contacts: list = field(default_factory=list)
    mode: list = field(default_factory=list)
    segment: list = field(default_factory=list)

    def freeze(self) -> Trace:
        """Convert the lists to arrays (call once, after recording)."""
        for name in ("t", "inputs", "motors", "hidden", "pose", "height", "legs", "ir", "contacts"):
            setattr(self, name, np.asarray(getattr(self, name), dtype=float))
        self.mode = np.asarray(self.mode)
        self.segment = np.asarray(self.segment)
        return self

    def __len__(self) -> int:
        return len(self.t)

    def where(self, label: str, settle: float = 0.0) -> np.ndarray:
        """Row mask of segment ``label``, skipping its first ``settle`` seconds."""
        mask = self.segment == label
        if settle > 0 and mask.any():
            start = self.t[np.flatnonzero(mask)[0]]
            mask &= self.t >= start + settle - 1e-9
        return mask

    def motor(self, name: str) -> np.ndarray:
        return self.motors[:, neuro.MOTORS.index(name)]

    def columns(self) -> dict[str, np.ndarray]:
        """Named columns for CSV export."""
        cols: dict[str, np.ndarray] = {"t": self.t, "segment": self.segment, "mode": self.mode}
        cols |= {name: self.inputs[:, i] for i, name in enumerate(neuro.INPUTS)}
        cols |= {name: self.hidden[:, i] for i, name in enumerate(NEURONS)}
        cols |= {name: self.motors[:, i] for i, name in enumerate(neuro.MOTORS)}
        cols |= {"x": self.pose[:, 0], "y": self.pose[:, 1], "yaw": self.pose[:, 2]}
        cols |= {"height": self.height, "ir_left": self.ir[:, 0], "ir_right": self.ir[:, 1]}
        cols |= {f"leg_{m}_rad": self.legs[:, i] for i, m in enumerate(LEG_MOTORS)}
        cols |= {"wall_contacts": self.contacts}
        return cols

    def to_csv(self, path: Path) -> Path:
        return write_csv(path, self.columns())


def run_schedule(
    sim,
    schedule: Sequence[Segment],
    stop: Callable[[Trace], bool] | None = None,
) -> Trace:
    """Step ``sim`` through ``schedule``, recording after every control period.

    ``stop(trace)`` is asked after every row; returning True ends the run early (a corner trial
    ends once the robot has escaped).
    """
    from robot.experiments import adapter

    trace = Trace()
    for seg in schedule:
        autonomous = seg.inputs[0] is None
        adapter.set_inputs(sim, seg.inputs, autonomous)
        for _ in range(int(round(seg.seconds / DT))):
            sim.step()
            adapter.record(sim, trace, seg.label)
            if stop is not None and stop(trace):
                return trace.freeze()
    return trace.freeze()
