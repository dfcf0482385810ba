"""Drive a :class:`robot.Simulation` through an input schedule and return what it recorded.

The simulation records one row per control period (``1 / neuro.CONTROL_HZ``) into its
:class:`robot.Trace`; :func:`run_schedule` returns that table as a DataFrame with one more
column, ``segment``, the label of the schedule segment each row belongs to.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

import neuro
import robot

DT = 1.0 / neuro.CONTROL_HZ
"""Seconds per control period and per recorded row."""

SECONDS_SCALE_RANGE = (0.01, 100.0)
"""Valid ``seconds_scale`` of every experiment. At 0.01 the shortest scaled segment of any
experiment (the ablation's 4 s turning test) still spans one control period, and every
experiment runs to its summary; numbers that need longer runs (fig3's CPG frequency and phase
below about 0.2) read NaN. At 100, fig3 alone simulates an hour; beyond that a slip such as
1e30 would never finish."""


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


def check_trials(trials: int | None, default: int, what: str = "trials") -> int:
    """``trials`` (``default`` when None) as a count of at least one, or ValueError naming
    ``what``, before any simulation runs (every experiment's counts are checked here)."""
    value = default if trials is None else trials
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{what} must be >= 1, got {value}")
    return value


def check_wheels(wheels: Sequence[str] | str) -> tuple[str, ...]:
    """``wheels`` as a tuple of wheel models (a single name allowed); ValueError for an
    unknown or repeated one, or none."""
    out = (wheels,) if isinstance(wheels, str) else tuple(wheels)
    if not out:
        raise ValueError("wheels must name at least one wheel model")
    for w in out:
        if w not in robot.WHEEL_MODELS:
            raise ValueError(
                f"unknown wheel model {w!r}; choose from {', '.join(robot.WHEEL_MODELS)}"
            )
    if len(set(out)) != len(out):
        raise ValueError(f"wheel models repeat: {', '.join(out)}")
    return out


@dataclass(frozen=True)
class Segment:
    """A stretch of constant manual inputs: ``label`` for ``seconds`` with I1..I5 = ``inputs``.

    ``None`` for I1 and I2 leaves them to the IR sensors (autonomous obstacle avoidance).
    """

    label: str
    seconds: float
    inputs: tuple[float | None, float | None, float, float, float]


AUTONOMOUS = (None, None, 0.0, 0.0, 0.0)
"""Inputs of an obstacle-avoidance run: IR sensors drive I1/I2, wheels, open, I5 = 0."""


def make_sim(
    arena: str,
    kind: str = "network",
    *,
    without: Iterable[str] = (),
    start: str = "transformed",
    pose: Sequence[float] | None = None,
    seed: int = 0,
    angle: float | None = None,
    wheels: str = "friction",
    mechanics: str = "lab",
) -> robot.Simulation:
    """A recording simulation (friction wheels and the lab's mechanics unless asked otherwise)
    with a fresh controller of ``kind`` (a key of ``neuro.KINDS``, with the network's modules
    ``without`` removed); ``angle`` sets the corner arena's angle (deg)."""
    removed = set(without)
    arena_config = None if angle is None else robot.ArenaConfig(corner_angle_deg=float(angle))
    start_pose: tuple[float, float, float] | None = None
    if pose is not None:
        x, y, yaw = (float(v) for v in pose)
        start_pose = (x, y, yaw)
    return robot.Simulation(
        arena=arena,
        wheels=wheels,
        controller=neuro.make_controller(kind, **({"without": removed} if removed else {})),
        start=start,
        pose=start_pose,
        seed=seed,
        arena_config=arena_config,
        mechanics=mechanics,
    )


def run_schedule(sim: robot.Simulation, schedule: Sequence[Segment]) -> pd.DataFrame:
    """Step ``sim`` through ``schedule`` and return the rows it recorded meanwhile:
    ``sim.trace.to_pandas()`` (its metadata in ``attrs["trisphere"]``) plus a last column
    ``segment``."""
    if not sim.record:
        raise ValueError("run_schedule needs a simulation with record=True")
    first = len(sim.trace)
    labels: list[str] = []
    for seg in schedule:
        autonomous = seg.inputs[0] is None
        sim.ir_drives_inputs = autonomous
        current = np.asarray(sim.inputs, dtype=float).copy()
        for i, v in enumerate(seg.inputs):
            if v is not None:
                current[i] = v
        sim.inputs = current.tolist()
        steps = round(seg.seconds / DT)
        for _ in range(steps):
            sim.step()
        labels += [seg.label] * steps
    df = sim.trace.copy(first).to_pandas()
    df["segment"] = pd.Categorical(labels, categories=list(dict.fromkeys(labels)))
    return df


def rows(df: pd.DataFrame, label: str, settle: float = 0.0) -> np.ndarray:
    """Row mask of segment ``label``, skipping its first ``settle`` seconds."""
    mask = (df["segment"] == label).to_numpy().copy()
    if settle > 0 and mask.any():
        t = df["time_s"].to_numpy()
        mask &= t >= t[np.flatnonzero(mask)[0]] + settle - 1e-9
    return mask


def pose(df: pd.DataFrame) -> np.ndarray:
    """``x_m, y_m, yaw_rad`` of every row, shape (n, 3)."""
    return df[["x_m", "y_m", "yaw_rad"]].to_numpy()
