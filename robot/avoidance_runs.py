"""The avoidance run (the conventions are :mod:`robot.measure`'s): its start, obstacles,
contacts and measures in the walled obstacles arena."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from robot.arenas import ArenaConfig
from robot.metrics import (
    AVOIDANCE_CELL,
    AvoidanceMeasures,
    cells_visited,
    stuck_seconds,
    trial_seed,
)
from robot.model import RobotParams
from robot.simulation import Simulation
from robot.trace import Trace
from robot.trials import _options, _stage, trial_controller

AVOIDANCE_SECONDS = 60.0
"""Length of one autonomous run in the walled obstacles arena (s)."""
AVOIDANCE_START_RADIUS = 0.25
"""m, the start lies uniformly in a disc of this radius around the arena's centre (inside the
obstacle-free zone, ``ArenaConfig.obstacle_clear_radius``), heading uniform."""


@dataclass(frozen=True)
class Obstacle:
    """One obstacle of the obstacles arena, for plots: footprint centre (m), half sizes (m; a
    cylinder's radius twice) and yaw (rad)."""

    name: str
    shape: str  # "box" or "cylinder"
    x: float
    y: float
    half_x: float
    half_y: float
    yaw: float


@dataclass(frozen=True)
class AvoidanceStart:
    """Where an avoidance run starts and which obstacles it meets."""

    x: float
    y: float
    yaw: float
    obstacle_seed: int

    @property
    def pose(self) -> tuple[float, float, float]:
        return self.x, self.y, self.yaw


def avoidance_condition(stage: str | None = None) -> str:
    """The label an avoidance run's seed is made from: ``"avoidance"`` (``"tuning/avoidance"``
    for :data:`TUNING`). The controller is not part of it: run ``index`` puts every controller
    in the same arena at the same start (a paired comparison)."""
    return f"{_stage(stage)}avoidance"


def avoidance_start(seed: int) -> AvoidanceStart:
    """The start of an avoidance run, drawn from ``seed``: uniform in the disc of radius
    :data:`AVOIDANCE_START_RADIUS` around the centre, heading uniform; the obstacle layout
    (``ArenaConfig.obstacle_seed``) is ``seed`` itself."""
    rng = np.random.default_rng(seed)
    r = AVOIDANCE_START_RADIUS * math.sqrt(rng.uniform())
    a = rng.uniform(-math.pi, math.pi)
    yaw = rng.uniform(-math.pi, math.pi)
    return AvoidanceStart(r * math.cos(a), r * math.sin(a), yaw, int(seed))


@dataclass(frozen=True)
class AvoidanceRun:
    """One seeded avoidance run: its condition, start, obstacles, measures and trace."""

    kind: str
    options: tuple[tuple[str, float], ...]
    index: int
    seed: int
    wheels: str
    stage: str | None
    mechanics: str
    start: AvoidanceStart
    obstacles: tuple[Obstacle, ...]
    measures: AvoidanceMeasures
    trace: Trace | None = dataclasses.field(default=None, repr=False, compare=False)

    def row(self) -> dict[str, Any]:
        """The run as one flat table row (booleans as bool)."""
        return {
            "controller": self.kind,
            **dict(self.options),
            "wheels": self.wheels,
            "mechanics": self.mechanics,
            "index": self.index,
            "seed": self.seed,
            "obstacle_seed": self.start.obstacle_seed,
            "obstacles": len(self.obstacles),
            "start_x_m": self.start.x,
            "start_y_m": self.start.y,
            "start_yaw_deg": math.degrees(self.start.yaw),
        } | self.measures.as_dict()


def _obstacles(sim: Simulation) -> tuple[Obstacle, ...]:
    m = sim.model
    out = []
    for g in range(m.ngeom):
        name = m.geom(g).name
        if not name.startswith("obstacle_"):
            continue
        box = m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
        w, _, _, z = m.geom_quat[g]
        sx, sy = (m.geom_size[g][0], m.geom_size[g][1]) if box else (m.geom_size[g][0],) * 2
        out.append(
            Obstacle(
                name,
                "box" if box else "cylinder",
                float(m.geom_pos[g][0]),
                float(m.geom_pos[g][1]),
                float(sx),
                float(sy),
                2.0 * math.atan2(float(z), float(w)),
            )
        )
    return tuple(out)


def _run_counting_contacts(sim: Simulation, periods: int) -> tuple[int, int]:
    """Run ``periods`` control periods; returns the contacts with walls and with obstacles
    (each a robot part starting to touch one: ``sim.wall_contacts`` split by the geom)."""
    m = sim.model
    obstacle = {g: m.geom(g).name.startswith("obstacle_") for g in range(m.ngeom)}
    counts = {True: 0, False: 0}
    before: frozenset[int] = frozenset()
    for _ in range(periods):
        sim.step()
        now = sim.walls_touching
        for g in now - before:
            counts[obstacle[g]] += 1
        before = now
    if counts[True] + counts[False] != sim.wall_contacts:  # pragma: no cover - a broken count
        raise RuntimeError("the contact split does not add up to sim.wall_contacts")
    return counts[False], counts[True]


def _avoidance_measures(
    sim: Simulation, start: AvoidanceStart, walls: int, obstacles: int, half: float
) -> AvoidanceMeasures:
    """The measures of a finished avoidance run (the module docstring)."""
    xy = sim.trace.values("x_m", "y_m")
    span = len(xy) / sim.control_hz
    per_min = 60.0 / span
    cells = cells_visited(xy)
    extent = float(np.abs(xy).max())
    return AvoidanceMeasures(
        seconds=span,
        contacts=sim.wall_contacts,
        wall_contacts=walls,
        obstacle_contacts=obstacles,
        contacts_per_min=sim.wall_contacts * per_min,
        wall_contacts_per_min=walls * per_min,
        obstacle_contacts_per_min=obstacles * per_min,
        cells=cells,
        area_m2=cells * AVOIDANCE_CELL**2,
        stuck_s=stuck_seconds(xy),
        path_m=float(
            np.linalg.norm(np.diff(np.vstack([start.pose[:2], xy]), axis=0), axis=1).sum()
        ),
        max_extent_m=extent,
        left_arena=extent > half,
        final_mode=sim.mode,
    )


def avoidance_run(
    kind: str = "network",
    index: int = 0,
    *,
    options: Mapping[str, float] | None = None,
    wheels: str = "friction",
    seconds: float = AVOIDANCE_SECONDS,
    stage: str | None = None,
    mechanics: str = "lab",
    keep_trace: bool = True,
    params: RobotParams | None = None,
    weights: Iterable[tuple[tuple[str, str], float]] | Mapping[tuple[str, str], float] = (),
    biases: Iterable[tuple[str, float]] | Mapping[str, float] = (),
    network: str | None = None,
) -> AvoidanceRun:
    """Avoidance run ``index``: controller ``kind`` (with ``options``) roams the walled
    obstacles arena (``arena="obstacles"``: a 4 m square, 8-12 boxes and cylinders) for
    ``seconds`` with the IR sensors driving I1 and I2 and I3 = I4 = I5 = 0, from
    :func:`avoidance_start` of :func:`trial_seed` ``(avoidance_condition(stage), index)``; the
    same seed draws the obstacles and the IR noise. Contacts are ``sim.wall_contacts`` (a robot
    part starting to touch a wall or an obstacle), split by the geom touched. ``params``: the
    robot's constants (default ``RobotParams()``). ``weights``, ``biases`` and ``network``
    change the controller as :func:`trial_controller` does (the seed stays the run's: every
    network meets the same arena)."""
    if not seconds > 0:
        raise ValueError(f"seconds must be > 0, got {seconds!r}")
    items = _options(kind, options)
    seed = trial_seed(avoidance_condition(stage), index)
    start = avoidance_start(seed)
    config = ArenaConfig(obstacle_seed=start.obstacle_seed)
    sim = Simulation(
        arena="obstacles",
        wheels=wheels,
        controller=trial_controller(
            kind, options=items, weights=weights, biases=biases, network=network
        ),
        pose=start.pose,
        seed=seed,
        arena_config=config,
        mechanics=mechanics,
        params=params,
    )
    sim.ir_drives_inputs = True
    walls, obstacles = _run_counting_contacts(sim, max(1, round(seconds * sim.control_hz)))
    measures = _avoidance_measures(sim, start, walls, obstacles, config.obstacle_field_half_size)
    return AvoidanceRun(
        kind=kind,
        options=items,
        index=index,
        seed=seed,
        wheels=wheels,
        stage=stage,
        mechanics=mechanics,
        start=start,
        obstacles=_obstacles(sim),
        measures=measures,
        trace=sim.trace if keep_trace else None,
    )
