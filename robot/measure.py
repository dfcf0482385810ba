"""Measured behaviour of the closed loop (network + mapping + physics), one procedure per
measurement.

Each procedure builds a :class:`robot.Simulation`, runs it and returns what it measured. The
behaviour tests assert on these results, ``scripts/measure_robot.py`` tabulates them for both
wheel models and the headless experiments (:mod:`experiments`) run the same functions, so a
number means the same thing wherever it is quoted.

The procedures live by job in :mod:`robot.trials` (a trial's stage and controller),
:mod:`robot.corner_trials`, :mod:`robot.avoidance_runs`, :mod:`robot.locomotion` and
:mod:`robot.orientation`; this module gathers them, with the pure measures of
:mod:`robot.metrics` they use.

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

# The face of the trial procedures: every name below is re-exported.
# ruff: noqa: F401
from robot.avoidance_runs import (
    AVOIDANCE_SECONDS,
    AVOIDANCE_START_RADIUS,
    AvoidanceRun,
    AvoidanceStart,
    Obstacle,
    avoidance_condition,
    avoidance_run,
    avoidance_start,
)
from robot.corner_trials import (
    CORNER_ANGLE,
    CORNER_TRIALS,
    ROBOT_RADIUS,
    START_DISTANCE,
    START_HEADING_DEG,
    START_OFFSET,
    TRIAL_SECONDS,
    Corner,
    CornerStart,
    CornerTrial,
    corner,
    corner_condition,
    corner_simulation,
    corner_start,
    corner_trial,
    run_corner,
)
from robot.locomotion import (
    BACKWARD,
    FORWARD,
    SETTLE_SECONDS,
    TURN,
    Backward,
    Forward,
    Roam,
    Sidestep,
    Transformation,
    backward,
    body_frame_motion,
    forward,
    roam,
    settled,
    sidestep,
    time_until_mode,
    transformation,
    turn_rate,
)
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
    body_frame_displacement,
    cells_visited,
    corner_measures,
    escaped,
    stuck_seconds,
    total_turning_deg,
    trial_seed,
    turning_episodes,
)
from robot.orientation import (
    OPEN_MODES,
    RIGHTING_SECONDS,
    SLOPE_SECONDS,
    SLOPE_SETTLE_S,
    Opening,
    RightingTrial,
    SlopeOpening,
    body_speed,
    free_wheel_slide,
    open_while_rolling,
    pushed_opening,
    ramp_opening,
    righting_trial,
    slope_opening,
    true_tilt_deg,
)
from robot.trials import (
    EVOLUTION,
    STAGES,
    TUNING,
    trial_controller,
)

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
