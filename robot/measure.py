"""Measured behaviour of the closed loop (network + mapping + physics), one procedure per
measurement.

Each procedure builds a :class:`robot.Simulation`, runs it and returns what it measured. The
behaviour tests assert on these results, ``scripts/measure_robot.py`` tabulates them for both
wheel models and the headless experiments (:mod:`experiments`) run the same functions, so a
number means the same thing wherever it is quoted.

Conventions: speeds in m/s, angles in deg, yaw rates in deg/s (counter-clockwise, i.e. left,
positive), times in s of simulated time.

* **Body-frame displacement** (:func:`body_frame_displacement`): each control period's
  displacement is projected on the heading midway through that period and summed, so a robot
  that steps sideways while slowly rotating still counts as stepping sideways.
* **Turning episode** (:func:`turning_episodes`): a maximal run of ``|yaw rate| >``
  :data:`TURN_RATE_DEG` in one direction lasting at least :data:`TURN_MIN_SECONDS`, where
  same-direction runs less than :data:`TURN_MERGE_SECONDS` apart count as one.
* **Corner trial** (:func:`corner_trial`): the robot starts in a corner of ``angle`` degrees
  (vertex at the origin, opening towards +x) on the bisector, :data:`START_DISTANCE` from the
  vertex (uniform), with a lateral offset up to :data:`START_OFFSET` and a heading error up to
  :data:`START_HEADING_DEG` from facing the vertex (both uniform), wheels and open body
  (I3 = I4 = I5 = 0), the IR sensors driving I1 and I2. Trial ``index`` of a condition draws
  its start and its IR noise from :func:`trial_seed` of the condition and the index alone.
  It **escapes** when its distance from the vertex reaches the starting distance plus
  :data:`ESCAPE_MARGIN` within :data:`TRIAL_SECONDS`; the trial stops there and every measure
  is taken up to that moment. It is **stuck** when it did not escape and ends less than
  :data:`STUCK_DISTANCE` (straight line) from where it was :data:`STUCK_WINDOW` seconds
  earlier. Tuning trials of a baseline (``stage=TUNING``) draw from labels of their own
  (:func:`corner_condition`), never shared with the evaluation trials.
* **Avoidance run** (:func:`avoidance_run`): :data:`AVOIDANCE_SECONDS` of autonomous wheeled
  motion in the walled obstacles arena (a 4 m square, 8-12 seeded boxes and cylinders) from a
  start within :data:`AVOIDANCE_START_RADIUS` of the centre; run ``index`` draws its start, its
  obstacles and its IR noise from :func:`trial_seed` of ``"avoidance"`` and the index, the same
  for every controller. Measured: wall and obstacle contacts (per minute), the area covered
  (:data:`AVOIDANCE_CELL` cells visited, :func:`cells_visited`), the time stuck
  (:func:`stuck_seconds`: seconds within :data:`STUCK_WINDOW` windows of moving less than
  :data:`STUCK_DISTANCE`) and whether it left the square.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

import neuro
from robot.arenas import ArenaConfig, ground_height
from robot.metrics import (
    AVOIDANCE_CELL,
    DT,
    ESCAPE_MARGIN,
    STUCK_DISTANCE,
    STUCK_WINDOW,
    TURN_MERGE_SECONDS,
    TURN_MIN_SECONDS,
    TURN_RATE_DEG,
    AvoidanceMeasures,
    CornerMeasures,
    Episode,
    _heading_change_deg,
    body_frame_displacement,
    cells_visited,
    corner_measures,
    escaped,
    stuck_seconds,
    total_turning_deg,
    trial_seed,
    turning_episodes,
)
from robot.model import RobotParams
from robot.simulation import Simulation
from robot.trace import Trace

#: I1..I5 for driving forward on wheels (both IR inputs clear).
FORWARD = (-1.0, -1.0, 0.0, 0.0, 0.0)
#: I1..I5 for driving backward on wheels (both IR inputs at "obstacle").
BACKWARD = (1.0, 1.0, 0.0, 0.0, 0.0)
#: I1..I5 for turning: I2 (right IR) high turns left, I1 (left IR) high turns right.
TURN = {"left": (-1.0, 1.0, 0.0, 0.0, 0.0), "right": (1.0, -1.0, 0.0, 0.0, 0.0)}
#: Seconds the inputs are held before a measurement starts.
SETTLE_SECONDS = 1.0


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
TUNING = "tuning"
"""The stage of trials a baseline is tuned on (their seeds' labels start with it)."""
EVOLUTION = "evolution"
"""The stage of the trials an evolution's fitness is measured on (``experiments.evolve``):
never shared with the evaluation trials, on which the evolved network is judged."""
STAGES = (None, TUNING, EVOLUTION)
"""``None``: evaluation trials; :data:`TUNING`: tuning trials; :data:`EVOLUTION`: fitness
trials of an evolution."""

AVOIDANCE_SECONDS = 60.0
"""Length of one autonomous run in the walled obstacles arena (s)."""
AVOIDANCE_START_RADIUS = 0.25
"""m, the start lies uniformly in a disc of this radius around the arena's centre (inside the
obstacle-free zone, ``ArenaConfig.obstacle_clear_radius``), heading uniform."""


# --------------------------------------------------------------------------- helpers


def body_frame_motion(sim: Simulation, seconds: float) -> tuple[float, float, float]:
    """Run ``sim`` for ``seconds`` and return its mean forward and leftward speed (m/s) and mean
    yaw rate (deg/s), from :func:`body_frame_displacement` of the poses it passed through."""
    steps = round(seconds * sim.control_hz)
    if steps < 1:
        raise ValueError(f"seconds must span at least one control period, got {seconds!r}")
    poses = [sim.pose]
    for _ in range(steps):
        sim.step()
        poses.append(sim.pose)
    fwd, left, turned = body_frame_displacement(np.array(poses))
    span = steps / sim.control_hz
    return fwd / span, left / span, turned / span


def settled(
    wheels: str, inputs: Sequence[float], seconds: float = SETTLE_SECONDS, **kw: Any
) -> Simulation:
    """A transformed robot on flat ground that has held ``inputs`` for ``seconds``."""
    sim = Simulation(arena="flat", wheels=wheels, **kw)
    sim.inputs = list(inputs)
    sim.run(seconds)
    return sim


def time_until_mode(
    sim: Simulation,
    mode: str,
    timeout: float,
    each_step: Callable[[Simulation], None] | None = None,
) -> float:
    """Step until ``sim.mode == mode`` and return the seconds taken; ``math.inf`` once more
    than ``timeout`` seconds have passed without it. ``each_step(sim)`` runs after every
    control period."""
    t0 = sim.time
    while sim.mode != mode:
        sim.step()
        if each_step is not None:
            each_step(sim)
        if sim.time - t0 > timeout:
            return math.inf if sim.mode != mode else sim.time - t0
    return sim.time - t0


# --------------------------------------------------------------------------- turning


# --------------------------------------------------------------------------- wheels
@dataclass(frozen=True)
class Forward:
    """Driving ``distance`` m forward on wheels (:data:`FORWARD`)."""

    reached: bool  # covered the distance within the timeout
    seconds: float  # time taken
    speed: float  # m/s, distance / seconds
    heading_change_deg: float  # signed yaw change over the run
    alignment: float  # cos of the angle between the path and the starting heading
    mode: str  # at the end


def forward(wheels: str, distance: float = 2.0, timeout: float = 20.0) -> Forward:
    """Hold :data:`FORWARD` for :data:`SETTLE_SECONDS`, then time the next ``distance`` m
    (straight-line distance from where the timing started)."""
    sim = settled(wheels, FORWARD)
    x0, y0, yaw0 = sim.pose
    t0 = sim.time
    reached = True
    while math.hypot(sim.pose[0] - x0, sim.pose[1] - y0) < distance:
        sim.step()
        if sim.time - t0 >= timeout and math.hypot(sim.pose[0] - x0, sim.pose[1] - y0) < distance:
            reached = False
            break
    x, y, yaw = sim.pose
    seconds = sim.time - t0
    return Forward(
        reached=reached,
        seconds=seconds,
        speed=distance / seconds,
        heading_change_deg=_heading_change_deg(yaw0, yaw),
        alignment=math.cos(math.atan2(y - y0, x - x0) - yaw0),
        mode=sim.mode,
    )


@dataclass(frozen=True)
class Backward:
    """Driving backward on wheels (:data:`BACKWARD`) for a fixed time."""

    velocity: float  # m/s along the heading (body frame), negative when going backwards
    distance: float  # m, straight line from start to end
    heading_change_deg: float  # absolute yaw change over the run

    @property
    def speed(self) -> float:
        """Backward speed, m/s (positive when going backwards)."""
        return -self.velocity

    @property
    def heading_change_per_half_metre(self) -> float:
        """Absolute yaw change per 0.5 m travelled, deg."""
        return self.heading_change_deg * 0.5 / self.distance


def backward(wheels: str, seconds: float = 4.0) -> Backward:
    """Hold :data:`BACKWARD` for :data:`SETTLE_SECONDS`, then measure ``seconds`` more."""
    sim = settled(wheels, BACKWARD)
    x0, y0, yaw0 = sim.pose
    fwd, _, _ = body_frame_motion(sim, seconds)
    x, y, yaw = sim.pose
    return Backward(
        velocity=fwd,
        distance=math.hypot(x - x0, y - y0),
        heading_change_deg=abs(_heading_change_deg(yaw0, yaw)),
    )


def turn_rate(wheels: str, side: str, seconds: float = 2.0) -> float:
    """Mean yaw rate (deg/s, left positive) over ``seconds`` after :data:`SETTLE_SECONDS` of
    ``TURN[side]``: ``"left"`` is I2 high, ``"right"`` is I1 high."""
    sim = settled(wheels, TURN[side])
    _, _, rate = body_frame_motion(sim, seconds)
    return rate


# --------------------------------------------------------------------------- legs
@dataclass(frozen=True)
class Sidestep:
    """Walking on the legs (I3 = 1) with sidestep direction I5."""

    lateral: float  # m/s, leftward positive (body frame)
    forward: float  # m/s (body frame)
    yaw_rate: float  # deg/s, left positive
    mode: str  # after settling, before the measurement


def sidestep(wheels: str, i5: float, settle: float = 2.0, seconds: float = 12.0) -> Sidestep:
    """Hold I1 = I2 = -1, I3 = 1, I4 = 0 and ``i5`` for ``settle`` s, then measure the body
    frame motion over ``seconds``."""
    sim = settled(wheels, [-1.0, -1.0, 1.0, 0.0, i5], seconds=settle)
    mode = sim.mode
    fwd, lat, rate = body_frame_motion(sim, seconds)
    return Sidestep(lateral=lat, forward=fwd, yaw_rate=rate, mode=mode)


# --------------------------------------------------------------------------- transformation
@dataclass(frozen=True)
class Transformation:
    """Times of one expansion from the closed sphere and the closing that follows."""

    open_seconds: float  # I4 1 -> 0 until "wheeled"; inf if not within the timeout
    close_seconds: float  # I4 0 -> 1 until "dormant"; inf if not reached (or never opened)
    mode: str  # at the end (the mode it was stuck in, after a timeout)
    sim: Simulation  # the simulation at the end, ``hold`` s after closing


def transformation(
    wheels: str,
    timeout: float = 3.0,
    hold: float = 0.5,
    each_step: Callable[[Simulation], None] | None = None,
    opened: Callable[[Simulation], None] | None = None,
    dormant: Callable[[Simulation], None] | None = None,
) -> Transformation:
    """Start dormant with I4 = 1 for ``hold`` s, set all inputs to 0 (the expansion of Fig. 4a)
    and time it until "wheeled"; hold ``hold`` s, set I4 = 1 and time it until "dormant"; hold
    ``hold`` s. ``dormant(sim)`` runs before the expansion, ``opened(sim)`` after the hold in
    the open posture and ``each_step(sim)`` after every control period of either phase."""
    sim = Simulation(arena="flat", wheels=wheels, start="dormant")
    sim.inputs = [-1.0, -1.0, 0.0, 1.0, 0.0]
    sim.run(hold)
    if dormant is not None:
        dormant(sim)
    sim.inputs = [0.0, 0.0, 0.0, 0.0, 0.0]
    t_open = time_until_mode(sim, "wheeled", timeout, each_step)
    if math.isinf(t_open):
        return Transformation(t_open, math.inf, sim.mode, sim)
    sim.run(hold)
    if opened is not None:
        opened(sim)
    sim.inputs[3] = 1.0
    t_close = time_until_mode(sim, "dormant", timeout, each_step)
    mode = sim.mode
    if not math.isinf(t_close):
        sim.run(hold)
        mode = sim.mode
    return Transformation(t_open, t_close, mode, sim)


# --------------------------------------------------------------------------- avoidance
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


def _stage(stage: str | None) -> str:
    if stage not in STAGES:
        raise ValueError(f"stage must be one of {', '.join(map(str, STAGES))}, got {stage!r}")
    return "" if stage is None else f"{stage}/"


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


def trial_controller(
    kind: str = "network",
    *,
    options: Iterable[tuple[str, float]] | Mapping[str, float] = (),
    without: Iterable[str] = (),
    weights: Iterable[tuple[tuple[str, str], float]] | Mapping[tuple[str, str], float] = (),
    biases: Iterable[tuple[str, float]] | Mapping[str, float] = (),
    network: str | None = None,
) -> Any:
    """A fresh controller of a trial: the network file ``network`` (its TOML text,
    :func:`neuro.files.loads`) or ``neuro.make_controller(kind, without=..., **options)``,
    with ``weights`` (``((source, target), weight)``) and ``biases`` (``(neuron, bias)``)
    applied on top. The one place a corner trial, an avoidance run and a sweep or evolution
    of either build their controller."""
    ctrl: Any
    if network is not None:
        ctrl = neuro.files.loads(network)
    else:
        opts: dict[str, Any] = dict(options)
        removed = set(without)
        if removed:
            opts["without"] = removed
        ctrl = neuro.make_controller(kind, **opts)
    new_weights: dict[tuple[str, str], float] = dict(weights)
    new_biases: dict[str, float] = dict(biases)
    if new_weights or new_biases:
        if not isinstance(ctrl, neuro.Controller):
            raise ValueError(f"the {kind} controller has no weights or biases to set")
        ctrl.edit(weights=new_weights, biases=new_biases)
    return ctrl


def _options(kind: str, options: Mapping[str, float] | None) -> tuple[tuple[str, float], ...]:
    """A controller's options as sorted ``(name, value)`` pairs (checked by building it)."""
    items = tuple(sorted((str(k), float(v)) for k, v in (options or {}).items()))
    neuro.make_controller(kind, **dict(items))  # refuses unknown kinds and options here
    return items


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


# --------------------------------------------------------------------------- roaming
@dataclass(frozen=True)
class Roam:
    """Autonomous roaming in the room arena."""

    least_travel: float  # m, smallest displacement over any ``window`` s
    cells: int  # 0.5 m x 0.5 m floor cells visited
    extent: float  # m, largest |x| or |y| reached (walls at ArenaConfig.room_half_size)


def roam(
    wheels: str, seconds: float = 60.0, window: float = 5.0, seed: int = 3, cell: float = 0.5
) -> Roam:
    """Let the IR sensors drive I1 and I2 in the room for ``seconds`` and measure how little
    the robot moved in any ``window`` and how much of the floor it covered."""
    if not 0 < window < seconds:
        raise ValueError(f"window must be in (0, seconds), got {window!r} of {seconds!r}")
    sim = Simulation(arena="room", wheels=wheels, seed=seed)
    sim.ir_drives_inputs = True
    sim.run(seconds)
    xy = sim.trace.values("x_m", "y_m")
    k = round(window * sim.control_hz)
    moved = np.linalg.norm(xy[k:] - xy[:-k], axis=1)
    cells = {(int(x // cell), int(y // cell)) for x, y in xy}
    return Roam(
        least_travel=float(moved.min()),
        cells=len(cells),
        extent=float(np.abs(xy).max()),
    )


# --------------------------------------------------------------------------- avoidance arena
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


# --- orientation ---------------------------------------------------------------------------
OPEN_MODES = ("wheeled", "legged")


def true_tilt_deg(sim: Simulation) -> float:
    """The body's real tilt (deg), from the simulator, not from the robot's sensors."""
    zz = float(sim.data.xmat[sim.model.body("body").id][8])
    return math.degrees(math.acos(max(-1.0, min(1.0, zz))))


def body_speed(sim: Simulation) -> float:
    """Horizontal speed of the body (m/s)."""
    return math.hypot(float(sim.data.qvel[0]), float(sim.data.qvel[1]))


@dataclass(frozen=True)
class Opening:
    """What :func:`open_while_rolling` saw."""

    worst_tilt_deg: float  # the largest true tilt while an open mode was reported
    speed_at_start: float | None  # body speed (m/s) when the lid's target first left 0
    wheeled_at: float | None  # simulated time of the first "wheeled" (None: never)
    final_mode: str  # the mode at the end


def open_while_rolling(sim: Simulation, release_at: float, seconds: float) -> Opening:
    """Hold I4 = 1, set it to 0 at ``release_at`` s and run to ``seconds``."""
    sim.inputs = [-1, -1, 0, 1, 0]
    worst, began, wheeled = 0.0, None, None
    while sim.time < seconds:
        if sim.time >= release_at:
            sim.inputs[3] = 0.0
        before = body_speed(sim)
        sim.step()
        mode = sim.mode
        if began is None and sim.data.actuator("body_hinge").ctrl[0] > 0.0:
            began = before
        if mode in OPEN_MODES:
            worst = max(worst, true_tilt_deg(sim))
            if wheeled is None:
                wheeled = sim.time
    return Opening(worst, began, wheeled, sim.mode)


def pushed_opening(wheels: str = "friction", release_after: float = 0.5) -> tuple[Opening, float]:
    """The closed sphere pushed at 1.2 m/s on flat ground, I4 = 0 ``release_after`` s after
    the push: what :func:`open_while_rolling` saw, and the simulated time of the push."""
    sim = Simulation(start="dormant", wheels=wheels)
    sim.inputs = [-1, -1, 0, 1, 0]
    sim.run(0.5)
    sim.data.qvel[0] = 1.2
    sim.data.qvel[4] = 1.2 / sim.params.shell_radius
    t0 = sim.time
    return open_while_rolling(sim, t0 + release_after, t0 + 16.0), t0


def ramp_opening(
    angle_deg: float = 10.0, release_at: float = 1.0, wheels: str = "friction"
) -> Opening:
    """The closed sphere rolling down a ramp, I4 = 0 at ``release_at`` s, for 25 s."""
    cfg = ArenaConfig(ramp_angle_deg=angle_deg)
    sim = Simulation(arena="ramp", start="dormant", arena_config=cfg, wheels=wheels)
    return open_while_rolling(sim, release_at, 25.0)


SLOPE_SETTLE_S = 2.5
"""Seconds the closed sphere lies on the slope (I4 = 1) before I4 = 0 asks it to open."""
SLOPE_SECONDS = 5.0
"""Seconds after I4 = 0 in :func:`slope_opening`."""


@dataclass(frozen=True)
class SlopeOpening:
    """What :func:`slope_opening` saw (angles in degrees, times in s)."""

    slope_deg: float
    rest_tilt_deg: float  # the body's true tilt when I4 went to 0
    onset_slope_deg: float | None  # the ground's slope under the body as the lid began to open
    stood_at: float | None  # first "wheeled" or "legged" (None: never)
    tipped: bool  # "tipped" was reported in some period
    final_mode: str
    on_ramp: bool  # the body ended over the ramp (not rolled down onto the floor)
    note: str  # Simulation.note at the end


def slope_opening(
    slope_deg: float,
    wheels: str = "friction",
    mechanics: str = "lab",
    settle: float = SLOPE_SETTLE_S,
    seconds: float = SLOPE_SECONDS,
) -> SlopeOpening:
    """The closed sphere dropped at the ramp arena's start on a ramp of ``slope_deg``, left
    to come to rest with I4 = 1 for ``settle`` s, then asked to open (I4 = 0) for ``seconds``
    (stopping half a second after it stands)."""
    cfg = ArenaConfig(ramp_angle_deg=slope_deg)
    sim = Simulation(
        arena="ramp", start="dormant", arena_config=cfg, wheels=wheels, mechanics=mechanics,
        record=False,
    )  # fmt: skip
    sim.run(settle)
    rest = true_tilt_deg(sim)
    sim.inputs[3] = 0.0
    onset: float | None = None
    stood: float | None = None
    tipped = False
    end = sim.time + seconds
    while sim.time < end and (stood is None or sim.time < stood + 0.5):
        sim.step()
        if onset is None and sim.data.actuator("body_hinge").ctrl[0] > 0.0:
            x, y, _ = sim.pose
            onset = slope_deg if ground_height("ramp", x, y, cfg) > 0.0 else 0.0
        mode = sim.mode
        tipped = tipped or mode == "tipped"
        if stood is None and mode in OPEN_MODES:
            stood = sim.time
    x, y, _ = sim.pose
    on_ramp = ground_height("ramp", x, y, cfg) > 0.0
    return SlopeOpening(slope_deg, rest, onset, stood, tipped, sim.mode, on_ramp, sim.note)


def free_wheel_slide(
    wheels: str = "friction",
    mechanics: str = "lab",
    slope_deg: float = 10.0,
    seconds: float = 0.6,
) -> float:
    """How far (m) the robot, standing on free wheels (every wheel neuron 0: a Braitenberg
    baseline with I1 = I2 = 0 and no bias) across a ramp of ``slope_deg``, rolls in
    ``seconds`` from rest."""
    sim = Simulation(
        arena="ramp", arena_config=ArenaConfig(ramp_angle_deg=slope_deg), wheels=wheels,
        mechanics=mechanics, controller=neuro.Braitenberg(gain=1.0, bias=0.0),
        pose=(-0.9, 0.0, math.pi / 2), record=False,
    )  # fmt: skip
    sim.inputs = [0.0, 0.0, 0.0, 0.0, 0.0]
    start = sim.pose
    sim.run(seconds)
    if sim.mode != "wheeled" or float(np.abs(sim.motors[[1, 3, 5]]).max()) != 0.0:
        raise RuntimeError(f"the robot did not stand on free wheels ({sim.mode})")
    return math.hypot(sim.pose[0] - start[0], sim.pose[1] - start[1])


RIGHTING_SECONDS = 20.0
"""Seconds :func:`righting_trial` waits for the robot to stand again after a tip."""


@dataclass(frozen=True)
class RightingTrial:
    """What :func:`righting_trial` saw (times in s after the tip)."""

    tip_deg: float
    axis_deg: float
    tipped_after: float | None  # first "tipped" (None: never reported)
    wheel_speed: float  # largest wheel speed (rad/s) from 0.5 s after "tipped" until closed
    closed_after: float | None  # first "dormant"
    stood_after: float | None  # first open mode after "dormant" (None: not within the run)
    final_tilt_deg: float


def righting_trial(
    tip_deg: float,
    axis_deg: float = 0.0,
    wheels: str = "friction",
    mechanics: str = "lab",
    seconds: float = RIGHTING_SECONDS,
) -> RightingTrial:
    """The robot standing and driving forward (I1 = I2 = -1) on the flat floor, tipped by
    ``tip_deg`` about the horizontal axis at ``axis_deg`` from its heading and dropped from
    5 cm above its stance; then run until it stands again or ``seconds`` pass."""
    sim = Simulation(wheels=wheels, mechanics=mechanics, record=False)
    sim.run(SETTLE_SECONDS)
    a, u = math.radians(tip_deg), math.radians(axis_deg)
    sim.data.qpos[2] += 0.05
    half = math.sin(a / 2)
    sim.data.qpos[3:7] = [math.cos(a / 2), half * math.cos(u), half * math.sin(u), 0.0]
    sim.data.qvel[:] = 0.0
    mujoco.mj_forward(sim.model, sim.data)
    t0 = sim.time
    tipped = closed = stood = None
    wheel = 0.0
    while sim.time - t0 < seconds and stood is None:
        sim.step()
        mode, t = sim.mode, sim.time - t0
        if tipped is None and mode == "tipped":
            tipped = t
        if tipped is not None and closed is None and t > tipped + 0.5:
            wheel = max(wheel, float(np.abs(sim.sensors["wheel_speeds"]).max()))
        if closed is None and mode == "dormant":
            closed = t
        if closed is not None and mode in OPEN_MODES:
            stood = t
    return RightingTrial(tip_deg, axis_deg, tipped, wheel, closed, stood, true_tilt_deg(sim))


__all__ = [
    "free_wheel_slide",
    "RIGHTING_SECONDS",
    "RightingTrial",
    "righting_trial",
    "SLOPE_SECONDS",
    "SLOPE_SETTLE_S",
    "SlopeOpening",
    "slope_opening",
    "EVOLUTION",
    "trial_controller",
    "Opening",
    "body_speed",
    "open_while_rolling",
    "pushed_opening",
    "ramp_opening",
    "true_tilt_deg",
    "AVOIDANCE_CELL",
    "AVOIDANCE_SECONDS",
    "AVOIDANCE_START_RADIUS",
    "BACKWARD",
    "CORNER_ANGLE",
    "CORNER_TRIALS",
    "DT",
    "ESCAPE_MARGIN",
    "FORWARD",
    "START_DISTANCE",
    "START_HEADING_DEG",
    "START_OFFSET",
    "STUCK_DISTANCE",
    "STUCK_WINDOW",
    "TRIAL_SECONDS",
    "TURN",
    "TURN_MERGE_SECONDS",
    "TURN_MIN_SECONDS",
    "TURN_RATE_DEG",
    "TUNING",
    "AvoidanceMeasures",
    "AvoidanceRun",
    "AvoidanceStart",
    "Backward",
    "Corner",
    "CornerMeasures",
    "CornerStart",
    "CornerTrial",
    "Episode",
    "Forward",
    "Obstacle",
    "Roam",
    "Sidestep",
    "Transformation",
    "avoidance_condition",
    "avoidance_run",
    "avoidance_start",
    "backward",
    "body_frame_displacement",
    "cells_visited",
    "body_frame_motion",
    "corner",
    "corner_condition",
    "corner_measures",
    "corner_simulation",
    "corner_start",
    "corner_trial",
    "escaped",
    "forward",
    "roam",
    "run_corner",
    "settled",
    "sidestep",
    "stuck_seconds",
    "time_until_mode",
    "total_turning_deg",
    "transformation",
    "trial_seed",
    "turn_rate",
    "turning_episodes",
]
