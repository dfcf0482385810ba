"""Behaviour measures of a recorded run, pure functions of its poses and rows: no simulation is
built or stepped here (:mod:`robot.measure` holds the procedures that run trials and use them).

Conventions as in :mod:`robot.measure`: speeds in m/s, angles in deg, yaw rates in deg/s
(counter-clockwise positive), times in s of simulated time. Each measure's definition is in
:mod:`robot.measure`'s docstring: body-frame displacement, turning episodes, escape, stuck
time and the area covered.
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from dataclasses import dataclass
from typing import Any

import numpy as np

import neuro
from robot.trace import Trace

#: Seconds per control period, and per trace row.
DT = 1.0 / neuro.CONTROL_HZ


#: Yaw rate above which the robot is turning (deg/s).
TURN_RATE_DEG = 20.0


#: Shortest turning episode (s): a bump is not a turn.
TURN_MIN_SECONDS = 0.2


#: Same-direction turning runs closer than this (s) are one episode: a wobble is not a new turn.
TURN_MERGE_SECONDS = 0.2


ESCAPE_MARGIN = 0.5
"""m beyond the starting distance from the vertex that count as an escape."""


STUCK_WINDOW = 5.0  # s


STUCK_DISTANCE = 0.05  # m


AVOIDANCE_CELL = 0.25
"""m, side of the floor cells counted for the area covered."""


def trial_seed(condition: str, index: int) -> int:
    """A 32-bit seed from a condition label and a trial index, stable across runs, processes
    and platforms (CRC32 of the label, not Python's salted ``hash``): trial ``index`` of a
    condition is the same whatever else runs, in whatever order."""
    if index < 0:
        raise ValueError(f"trial index must be >= 0, got {index}")
    return (zlib.crc32(condition.encode()) * 1_000_003 + index) % (2**32)


def body_frame_displacement(pose: np.ndarray) -> tuple[float, float, float]:
    """Distance travelled along the robot's own axes over a pose series ``(n, 3)`` of
    ``x, y, yaw`` (m, m, rad; e.g. ``trace.values("x_m", "y_m", "yaw_rad")``).

    Each step's displacement is projected on the heading midway through the step and summed.
    Returns ``(forward m, left m, heading change deg)``; left is positive to the robot's left,
    so sidestepping right gives a negative value. Fewer than two poses: no motion.
    """
    p = np.asarray(pose, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"pose must have shape (n, 3) of x, y, yaw, got {p.shape}")
    if len(p) < 2:
        return 0.0, 0.0, 0.0
    yaw = np.unwrap(p[:, 2])
    mid = 0.5 * (yaw[1:] + yaw[:-1])
    dx, dy = np.diff(p[:, 0]), np.diff(p[:, 1])
    # The C library's cos and sin: numpy's take other SIMD kernels on other CPUs.
    cos = np.array([math.cos(a) for a in mid.tolist()])
    sin = np.array([math.sin(a) for a in mid.tolist()])
    fwd = float(np.sum(dx * cos + dy * sin))
    left = float(np.sum(-dx * sin + dy * cos))
    return fwd, left, math.degrees(float(yaw[-1] - yaw[0]))


def _heading_change_deg(yaw0: float, yaw: float) -> float:
    return math.degrees(math.remainder(yaw - yaw0, 2 * math.pi))


@dataclass(frozen=True)
class Episode:
    """One turning episode: rows ``[start, stop)`` and the signed angle turned (rad)."""

    start: int
    stop: int
    angle: float


def turning_episodes(yaw: np.ndarray, dt: float = DT) -> list[Episode]:
    """The turning episodes (see the module docstring) of a heading series ``yaw`` (rad,
    wrapped or not) sampled every ``dt`` seconds. A change of turning direction always starts
    a new episode."""
    if not dt > 0:
        raise ValueError(f"dt must be > 0, got {dt!r}")
    y = np.unwrap(np.asarray(yaw, dtype=float))
    if len(y) < 2:
        return []
    rate = np.gradient(y, dt)
    threshold = math.radians(TURN_RATE_DEG)
    sign = np.where(rate > threshold, 1, np.where(rate < -threshold, -1, 0))
    edges = np.flatnonzero(np.diff(sign)) + 1
    bounds = [0, *edges.tolist(), len(sign)]
    runs = [[a, b, int(sign[a])] for a, b in zip(bounds[:-1], bounds[1:], strict=True) if sign[a]]
    merged: list[list[int]] = []
    gap = round(TURN_MERGE_SECONDS / dt)
    for run in runs:
        if merged and merged[-1][2] == run[2] and run[0] - merged[-1][1] <= gap:
            merged[-1][1] = run[1]
        else:
            merged.append(run)
    shortest = round(TURN_MIN_SECONDS / dt)
    out = []
    for start, stop, _ in merged:
        if stop - start >= shortest:
            last = min(stop, len(y) - 1)
            out.append(Episode(start, stop, float(y[last] - y[start])))
    return out


def total_turning_deg(yaw: np.ndarray) -> float:
    """Total absolute angle turned (deg): the path length of the unwrapped heading (turning
    left then right by 90 deg counts 180)."""
    y = np.unwrap(np.asarray(yaw, dtype=float))
    return math.degrees(float(np.sum(np.abs(np.diff(y))))) if len(y) > 1 else 0.0


def escaped(distance: float | np.ndarray, start_distance: float) -> bool | np.ndarray:
    """The escape rule: the distance from the vertex has reached the start distance plus
    :data:`ESCAPE_MARGIN`."""
    return np.asarray(distance) >= start_distance + ESCAPE_MARGIN


@dataclass(frozen=True)
class CornerMeasures:
    """What a corner run did, up to its escape (or its end)."""

    escaped: bool
    escape_time_s: float  # NaN unless escaped
    stuck: bool
    episodes: int  # turning episodes
    largest_turn_deg: float  # largest |angle| of one episode, 0 without any
    total_turn_deg: float  # total_turning_deg
    net_turn_deg: float  # signed heading change
    wall_contacts: int
    min_distance_m: float  # closest approach to the vertex
    final_front_drive: float  # mean |M4|, |M6| over the last STUCK_WINDOW s
    final_ir_p: float  # mean IR proximity (both sides) over the last STUCK_WINDOW s

    @property
    def single_turn(self) -> bool:
        """Escaped with at most one turning episode: the paper's "one large turn"."""
        return self.escaped and self.episodes <= 1

    def as_dict(self) -> dict[str, Any]:
        """Every measure by name, :attr:`single_turn` included."""
        return dataclasses.asdict(self) | {"single_turn": self.single_turn}


def corner_measures(trace: Trace | Any, start_distance: float) -> CornerMeasures:
    """The corner measures of a recorded run in a corner arena (vertex at the origin) that
    started ``start_distance`` m from the vertex: escape and stuck rules, turning episodes and
    the rest of :class:`CornerMeasures`, each taken up to the first row that escapes.
    ``trace`` is a :class:`robot.Trace` or its ``to_pandas()`` table (one row per period)."""

    def col(name: str) -> np.ndarray:
        return np.asarray(trace[name], dtype=float)

    x, y, yaw = col("x_m"), col("y_m"), col("yaw_rad")
    n = len(x)
    if n == 0:
        raise ValueError("the trace has no rows to measure")
    dist = np.hypot(x, y)
    hit = np.flatnonzero(escaped(dist, start_distance))
    out = len(hit) > 0
    end = int(hit[0]) + 1 if out else n
    episodes = turning_episodes(yaw[:end], DT)
    window = max(1, round(STUCK_WINDOW / DT))
    before = max(0, end - 1 - window)  # the row STUCK_WINDOW s before the last one
    moved = math.hypot(x[end - 1] - x[before], y[end - 1] - y[before])
    tail = slice(max(0, end - window), end)
    front = np.abs(np.concatenate([col("M4")[tail], col("M6")[tail]]))
    ir = np.concatenate([col("ir_left_p")[tail], col("ir_right_p")[tail]])
    return CornerMeasures(
        escaped=bool(out),
        escape_time_s=float(col("time_s")[end - 1]) if out else math.nan,
        stuck=bool(not out and moved < STUCK_DISTANCE),
        episodes=len(episodes),
        largest_turn_deg=max((abs(math.degrees(e.angle)) for e in episodes), default=0.0),
        total_turn_deg=total_turning_deg(yaw[:end]),
        net_turn_deg=math.degrees(float(np.unwrap(yaw[:end])[-1] - yaw[0])),
        wall_contacts=int(col("wall_contacts")[end - 1]),
        min_distance_m=float(dist[:end].min()),
        final_front_drive=float(front.mean()),
        final_ir_p=float(ir.mean()),
    )


def stuck_seconds(xy: np.ndarray, dt: float = DT) -> float:
    """Seconds spent in :data:`STUCK_WINDOW`-long spells of getting nowhere: the length of the
    union of every window ``[t, t + STUCK_WINDOW]`` whose ends lie less than
    :data:`STUCK_DISTANCE` apart (straight line, the corner trial's stuck rule), over a
    position series ``(n, 2)`` sampled every ``dt`` s. A run shorter than one window: 0."""
    p = np.asarray(xy, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"xy must have shape (n, 2), got {p.shape}")
    k = round(STUCK_WINDOW / dt)
    if len(p) <= k:
        return 0.0
    still = np.linalg.norm(p[k:] - p[:-k], axis=1) < STUCK_DISTANCE  # window starts
    cover = np.zeros(len(p), dtype=int)  # steps [j, j + 1) covered, by a difference array
    starts = np.flatnonzero(still)
    np.add.at(cover, starts, 1)
    np.add.at(cover, starts + k, -1)
    return float(np.count_nonzero(np.cumsum(cover)[: len(p) - 1]) * dt)


def cells_visited(xy: np.ndarray, cell: float = AVOIDANCE_CELL) -> int:
    """Floor cells of side ``cell`` (m, a grid aligned with the origin) the positions
    ``(n, 2)`` pass through."""
    p = np.floor(np.asarray(xy, dtype=float) / cell).astype(np.int64)
    return len(np.unique(p, axis=0)) if len(p) else 0


@dataclass(frozen=True)
class AvoidanceMeasures:
    """What an autonomous run in the walled obstacles arena did."""

    seconds: float
    contacts: int  # wall and obstacle contacts (sim.wall_contacts)
    wall_contacts: int  # of them, with the four walls
    obstacle_contacts: int  # of them, with the obstacles
    contacts_per_min: float
    wall_contacts_per_min: float
    obstacle_contacts_per_min: float
    cells: int  # AVOIDANCE_CELL cells visited
    area_m2: float  # cells * AVOIDANCE_CELL**2
    stuck_s: float  # stuck_seconds
    path_m: float  # length of the path of the body centre
    max_extent_m: float  # largest |x| or |y| of the body centre
    left_arena: bool  # the body centre went beyond the walls' inner faces
    final_mode: str

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)
