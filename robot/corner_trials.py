"""The corner trial (the conventions are :mod:`robot.measure`'s): its start, its seed's label, its
simulation, the stop at the escape, and seeded series of trials of one controller."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

import neuro
from robot.arenas import ArenaConfig
from robot.metrics import (
    CornerMeasures,
    corner_measures,
    escaped,
    trial_seed,
)
from robot.model import RobotParams
from robot.simulation import Simulation
from robot.trace import Trace
from robot.trials import _options, _stage

CORNER_TRIALS = 20
"""Corner trials per controller in the tests and ``scripts/measure_robot.py``."""
CORNER_ANGLE = 90.0
"""Corner angle (deg) unless another is asked for."""
TRIAL_SECONDS = 20.0
START_DISTANCE = (0.7, 1.2)
"""m from the vertex along the bisector, uniform."""
START_OFFSET = 0.15
"""m, lateral offset from the bisector, uniform in +-; clipped to keep the robot well inside
the narrowest corners."""
START_HEADING_DEG = 30.0
"""deg, heading error from facing the vertex, uniform in +-."""
ROBOT_RADIUS = RobotParams().shell_radius


@dataclass(frozen=True)
class CornerStart:
    """Where a corner trial starts: position (m), heading (rad) and distance from the vertex."""

    x: float
    y: float
    yaw: float
    distance: float

    @property
    def pose(self) -> tuple[float, float, float]:
        return self.x, self.y, self.yaw


def corner_condition(
    kind: str, angle: float, without: Iterable[str] = (), stage: str | None = None
) -> str:
    """The label a corner trial's seed is made from: controller kind (with the modules
    removed, if any) and corner angle, e.g. ``"corner/network/90"``; a ``stage`` of
    :data:`TUNING` puts it first (``"tuning/corner/braitenberg/90"``), so that the trials a
    baseline is tuned on never share a seed with the trials it is evaluated on. A controller's
    options (a Braitenberg gain and bias) are not part of the label: every member of a family
    meets the same starts."""
    removed = sorted(without)
    name = kind + (f" without {'+'.join(removed)}" if removed else "")
    return f"{_stage(stage)}corner/{name}/{float(angle):g}"


def corner_start(angle: float, seed: int) -> CornerStart:
    """The start of a corner trial in a corner of ``angle`` deg, drawn from ``seed`` (the
    distribution is in the module docstring)."""
    if not 0.0 < angle < 180.0:
        raise ValueError(f"corner angle must be in (0, 180) deg, got {angle!r}")
    rng = np.random.default_rng(seed)
    dist = rng.uniform(*START_DISTANCE)
    half = math.radians(angle) / 2
    limit = max(0.0, dist * math.tan(half) - 2 * ROBOT_RADIUS)
    offset = float(np.clip(rng.uniform(-START_OFFSET, START_OFFSET), -limit, limit))
    err = math.radians(rng.uniform(-START_HEADING_DEG, START_HEADING_DEG))
    x, y = dist, offset
    yaw = math.atan2(-y, -x) + err
    return CornerStart(x, y, math.atan2(math.sin(yaw), math.cos(yaw)), math.hypot(x, y))


@dataclass(frozen=True)
class CornerTrial:
    """One seeded corner trial: its condition, start, measures and (optionally) its trace."""

    kind: str
    without: tuple[str, ...]
    angle_deg: float
    index: int
    seed: int
    wheels: str
    start: CornerStart
    measures: CornerMeasures
    # The recorded trace; from the batched engine (robot.batch), its columns by name.
    trace: Trace | Mapping[str, np.ndarray] | None = dataclasses.field(
        default=None, repr=False, compare=False
    )
    options: tuple[tuple[str, float], ...] = ()
    stage: str | None = None
    mechanics: str = "lab"

    def row(self) -> dict[str, Any]:
        """The trial as one flat table row (booleans as bool; the modules removed and the
        trace left out; the controller's options, e.g. ``gain`` and ``bias``, as columns)."""
        row: dict[str, Any] = {
            "controller": self.kind,
            **dict(self.options),
            "wheels": self.wheels,
            "mechanics": self.mechanics,
            "angle_deg": self.angle_deg,
            "index": self.index,
            "seed": self.seed,
            "start_x_m": self.start.x,
            "start_y_m": self.start.y,
            "start_yaw_deg": math.degrees(self.start.yaw),
            "start_distance_m": self.start.distance,
        }
        return row | self.measures.as_dict()


def corner_simulation(
    controller: Any,
    angle: float,
    seed: int,
    *,
    wheels: str = "friction",
    mechanics: str = "lab",
    params: RobotParams | None = None,
) -> tuple[Simulation, CornerStart]:
    """The simulation of a corner trial before its first step: ``controller`` in a corner of
    ``angle`` deg, started where ``seed`` draws (:func:`corner_start`), the IR sensors driving
    I1 and I2, and that start; ``params`` another body (default :class:`RobotParams`)."""
    start = corner_start(angle, seed)
    sim = Simulation(
        arena="corner",
        wheels=wheels,
        controller=controller,
        pose=start.pose,
        seed=seed,
        arena_config=ArenaConfig(corner_angle_deg=float(angle)),
        mechanics=mechanics,
        params=params,
        ir_drives_inputs=True,
    )
    return sim, start


def run_corner(sim: Simulation, start: CornerStart, seconds: float = TRIAL_SECONDS) -> None:
    """Step a corner trial's simulation until it escapes (:func:`escaped`) or ``seconds``
    of simulated time have passed, as every corner trial stops."""
    for _ in range(max(1, round(seconds * sim.control_hz))):
        sim.step()
        x, y, _ = sim.pose
        if escaped(math.hypot(x, y), start.distance):
            break


def corner_trial(
    kind: str = "network",
    angle: float = CORNER_ANGLE,
    index: int = 0,
    *,
    without: Iterable[str] = (),
    wheels: str = "friction",
    seconds: float = TRIAL_SECONDS,
    keep_trace: bool = True,
    options: Mapping[str, float] | None = None,
    stage: str | None = None,
    mechanics: str = "lab",
    params: RobotParams | None = None,
) -> CornerTrial:
    """Corner trial ``index`` of controller ``kind`` (a key of ``neuro.KINDS``, with the
    network's modules ``without`` removed and ``options`` passed on, e.g. a Braitenberg
    ``{"gain": 7, "bias": 1}``) in a corner of ``angle`` deg: the start, the stop at the escape
    and the measures of the module docstring. ``stage`` = :data:`TUNING` draws the seed from
    the tuning label (:func:`corner_condition`). ``keep_trace=False`` drops the recorded trace
    from the result (for many trials). ``params``: the robot's constants (default
    ``RobotParams()``), e.g. another ``ir_range``; the starts and the noise stay the same."""
    if not seconds > 0:
        raise ValueError(f"seconds must be > 0, got {seconds!r}")
    removed = tuple(sorted(without))
    items = _options(kind, options)
    seed = trial_seed(corner_condition(kind, angle, removed, stage), index)
    kw: dict[str, Any] = dict(items) | ({"without": set(removed)} if removed else {})
    sim, start = corner_simulation(
        neuro.make_controller(kind, **kw),
        angle,
        seed,
        wheels=wheels,
        mechanics=mechanics,
        params=params,
    )
    run_corner(sim, start, seconds)
    return CornerTrial(
        kind=kind,
        without=removed,
        angle_deg=float(angle),
        index=index,
        seed=seed,
        wheels=wheels,
        start=start,
        measures=corner_measures(sim.trace, start.distance),
        trace=sim.trace if keep_trace else None,
        options=items,
        stage=stage,
        mechanics=mechanics,
    )


@dataclass(frozen=True)
class Corner:
    """Seeded corner trials of one controller."""

    trials: tuple[CornerTrial, ...]

    @property
    def n(self) -> int:
        return len(self.trials)

    @property
    def escapes(self) -> int:
        return sum(t.measures.escaped for t in self.trials)

    @property
    def single_turns(self) -> int:
        """Trials that escaped in one turning episode (or none)."""
        return sum(t.measures.single_turn for t in self.trials)

    @property
    def stuck(self) -> int:
        return sum(t.measures.stuck for t in self.trials)

    @property
    def escape_times(self) -> list[float]:
        return [t.measures.escape_time_s for t in self.trials if t.measures.escaped]

    @property
    def mean_time(self) -> float:
        """Mean time of the escaped trials, s (nan if none escaped)."""
        times = self.escape_times
        return sum(times) / len(times) if times else math.nan

    @property
    def max_time(self) -> float:
        """Longest time of the escaped trials, s (nan if none escaped)."""
        times = self.escape_times
        return max(times) if times else math.nan

    @property
    def mean_episodes(self) -> float:
        """Mean turning episodes per trial (nan without trials)."""
        if not self.trials:
            return math.nan
        return sum(t.measures.episodes for t in self.trials) / self.n


def corner(
    wheels: str = "friction",
    kind: str = "network",
    n: int = CORNER_TRIALS,
    angle: float = CORNER_ANGLE,
    options: Mapping[str, float] | None = None,
    stage: str | None = None,
) -> Corner:
    """Corner trials ``0..n-1`` of controller ``kind`` (:func:`corner_trial`), without traces."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    return Corner(
        tuple(
            corner_trial(
                kind, angle, i, wheels=wheels, keep_trace=False, options=options, stage=stage
            )
            for i in range(n)
        )
    )
