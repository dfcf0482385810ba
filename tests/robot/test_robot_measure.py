"""The single procedures of robot.measure on synthetic data: body-frame displacement, turning
episodes, the corner trial's start distribution, seeds, escape and stuck rules."""

from __future__ import annotations

import math

import numpy as np
import pytest

import robot
from robot import measure, metrics

DT = metrics.DT


def test_body_frame_displacement_of_a_straight_drive():
    heading = math.radians(30.0)
    s = np.linspace(0.0, 1.0, 26)
    pose = np.column_stack([s * math.cos(heading), s * math.sin(heading), np.full(26, heading)])
    fwd, left, turn = metrics.body_frame_displacement(pose)
    assert fwd == pytest.approx(1.0, abs=1e-12)
    assert left == pytest.approx(0.0, abs=1e-12)
    assert turn == pytest.approx(0.0, abs=1e-12)
    back = metrics.body_frame_displacement(pose[::-1].copy())
    assert back[0] == pytest.approx(-1.0, abs=1e-12)


def test_sideways_while_turning_counts_as_sideways():
    """A robot that faces the centre of a circle and steps to its right goes round it, turning
    left by 180 deg over a semicircle: in its own frame every step is to the right, although
    its world displacement (2r across) says little about it."""
    r = 0.5
    angle = np.linspace(0.0, math.pi, 400)  # position on the circle, counter-clockwise
    pose = np.column_stack([r * np.cos(angle), r * np.sin(angle), angle + math.pi])
    fwd, left, turn = metrics.body_frame_displacement(pose)
    assert left == pytest.approx(-math.pi * r, rel=1e-4)
    assert abs(fwd) < 1e-6
    assert turn == pytest.approx(180.0, abs=1e-9)


def test_body_frame_displacement_wraps_and_refuses_bad_shapes():
    pose = np.array([[0.0, 0.0, math.pi - 0.01], [-0.1, 0.0, -math.pi + 0.01]])
    fwd, left, turn = metrics.body_frame_displacement(pose)
    assert fwd == pytest.approx(0.1, abs=1e-5) and turn == pytest.approx(math.degrees(0.02))
    assert metrics.body_frame_displacement(np.zeros((1, 3))) == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match=r"shape \(n, 3\)"):
        metrics.body_frame_displacement(np.zeros((4, 2)))


def _heading(rates_deg: list[tuple[float, float]]) -> np.ndarray:
    """Yaw series from (seconds, yaw rate deg/s) pieces, wrapped to (-pi, pi]."""
    rate = np.concatenate([np.full(round(s / DT), math.radians(r)) for s, r in rates_deg])
    yaw = np.cumsum(rate) * DT
    return np.angle(np.exp(1j * yaw))


def test_one_long_turn_is_one_episode_through_wrapping():
    yaw = _heading([(1, 0), (6, 60), (1, 0)])  # 360 deg, wraps twice
    eps = metrics.turning_episodes(yaw)
    assert len(eps) == 1
    assert math.degrees(eps[0].angle) == pytest.approx(360, abs=5)
    assert metrics.total_turning_deg(yaw) == pytest.approx(360, abs=3)


def test_episodes_split_by_pause_and_direction_merged_over_short_gaps():
    yaw = _heading([(1, 45), (1, 0), (1, 45), (1, -45), (1, 0)])
    eps = metrics.turning_episodes(yaw)
    assert [e.angle > 0 for e in eps] == [True, True, False]
    assert metrics.total_turning_deg(yaw) == pytest.approx(135, abs=3)
    yaw = _heading([(1, 45), (0.12, 0), (1, 45)])  # gap shorter than TURN_MERGE_SECONDS
    assert len(metrics.turning_episodes(yaw)) == 1
    yaw = _heading([(1, 45), (0.4, 0), (1, 45)])  # a pause: two turns
    assert len(metrics.turning_episodes(yaw)) == 2
    yaw = _heading([(0.12, 90), (2, 0)])  # a bump, not a turn
    assert metrics.turning_episodes(yaw) == []
    yaw = _heading([(3, 15)])  # slower than TURN_RATE_DEG
    assert metrics.turning_episodes(yaw) == []
    assert metrics.turning_episodes(np.zeros(1)) == []


def test_trial_seeds_come_from_the_condition_and_index_alone():
    # A fixed value: the seeds, and so every trial, are the same on every machine and run.
    assert metrics.trial_seed("corner/network/90", 0) == 2131611701
    seeds = {metrics.trial_seed(c, i) for c in ("a", "b") for i in range(100)}
    assert len(seeds) == 200
    assert 0 <= metrics.trial_seed("x", 10**9) < 2**32
    with pytest.raises(ValueError, match="index must be >= 0"):
        metrics.trial_seed("x", -1)
    assert measure.corner_condition("network", 90) == "corner/network/90"
    assert measure.corner_condition("network", 90.0, ["VRN", "CPG"]) == (
        "corner/network without CPG+VRN/90"
    )


@pytest.mark.parametrize("angle", [60.0, 90.0, 120.0])
def test_corner_starts_follow_the_distribution(angle):
    condition = measure.corner_condition("network", angle)
    starts = [measure.corner_start(angle, metrics.trial_seed(condition, i)) for i in range(300)]
    x = np.array([s.x for s in starts])
    y = np.array([s.y for s in starts])
    facing = np.array([math.atan2(-s.y, -s.x) for s in starts])
    err = np.degrees(np.angle(np.exp(1j * (np.array([s.yaw for s in starts]) - facing))))
    lo, hi = measure.START_DISTANCE
    assert x.min() >= lo and x.max() <= hi and np.ptp(x) > 0.9 * (hi - lo)
    assert np.abs(y).max() <= measure.START_OFFSET and np.abs(y).max() > 0.9 * measure.START_OFFSET
    assert np.abs(err).max() <= measure.START_HEADING_DEG + 1e-9
    assert np.abs(err).max() > 0.9 * measure.START_HEADING_DEG
    assert np.allclose([s.distance for s in starts], np.hypot(x, y))
    # Well inside the sector, clear of both walls.
    half = math.radians(angle) / 2
    assert np.all(np.abs(np.degrees(np.arctan2(y, x))) < math.degrees(half))
    assert starts[0] == measure.corner_start(angle, metrics.trial_seed(condition, 0))
    with pytest.raises(ValueError, match="corner angle"):
        measure.corner_start(180.0, 0)


def _run(xy: list[tuple[float, float]], yaw: np.ndarray | None = None) -> dict:
    """A synthetic corner run: the columns corner_measures reads, one row per period."""
    p = np.array(xy, dtype=float).reshape(-1, 2)
    n = len(p)
    return {
        "time_s": DT * np.arange(1, n + 1),
        "x_m": p[:, 0],
        "y_m": p[:, 1],
        "yaw_rad": np.full(n, math.pi) if yaw is None else yaw,
        "M4": np.full(n, -1.0),
        "M6": np.full(n, -1.0),
        "ir_left_p": np.zeros(n),
        "ir_right_p": np.zeros(n),
        "wall_contacts": np.zeros(n),
    }


def test_escape_rule_and_measures_stop_at_the_escape():
    d0 = 1.0
    assert metrics.escaped(d0 + metrics.ESCAPE_MARGIN, d0)
    assert not metrics.escaped(d0 + metrics.ESCAPE_MARGIN - 1e-9, d0)
    # In to 0.5 m, one 180 deg turn, out to 2 m, then a second turn after the escape.
    inward = [(d, 0.0) for d in np.linspace(1.0, 0.5, 50)]
    turn = [(0.5, 0.0)] * 75
    outward = [(d, 0.0) for d in np.linspace(0.5, 2.0, 150)]
    yaw = np.concatenate(
        [np.full(50, math.pi), np.linspace(math.pi, 2 * math.pi, 75), np.zeros(150)]
    )
    after = np.linspace(0, math.pi, 75)
    run = _run(inward + turn + outward + [(2.0, 0.0)] * 75, np.concatenate([yaw, after]))
    m = metrics.corner_measures(run, d0)
    hit = 50 + 75 + int(np.argmax(np.linspace(0.5, 2.0, 150) >= 1.5))
    assert m.escaped and m.single_turn and not m.stuck
    assert m.escape_time_s == pytest.approx(run["time_s"][hit])
    assert m.episodes == 1 and m.largest_turn_deg == pytest.approx(180, abs=3)
    assert m.min_distance_m == pytest.approx(0.5)
    assert m.total_turn_deg == pytest.approx(180, abs=1)  # the later turn is not counted


def test_a_robot_back_where_it_was_5_s_before_is_stuck_and_a_creeping_one_is_not():
    """Stuck: standing still, or wobbling back to where it was STUCK_WINDOW (5 s) before; a robot
    creeping on by more than STUCK_DISTANCE is not. No rows at all is an error."""
    still = metrics.corner_measures(_run([(0.4, 0.0)] * 300), 1.0)
    assert not still.escaped and still.stuck and not still.single_turn
    assert math.isnan(still.escape_time_s) and still.episodes == 0
    # Moving back and forth over more than STUCK_DISTANCE, but ending where it was 5 s before.
    k = round(metrics.STUCK_WINDOW / DT)
    wobble = [(0.4 + 0.2 * math.sin(i / 10), 0.0) for i in range(300)]
    wobble[-1] = wobble[-1 - k]
    assert metrics.corner_measures(_run(wobble), 1.0).stuck
    creep = [(0.4 + i * (2 * metrics.STUCK_DISTANCE / k), 0.0) for i in range(300)]
    assert not metrics.corner_measures(_run(creep), 1.0).stuck
    with pytest.raises(ValueError, match="no rows"):
        metrics.corner_measures(_run([]), 1.0)


def test_tuning_labels_are_their_own():
    assert measure.corner_condition("braitenberg", 90, stage=measure.TUNING) == (
        "tuning/corner/braitenberg/90"
    )
    assert measure.avoidance_condition() == "avoidance"
    assert measure.avoidance_condition(measure.TUNING) == "tuning/avoidance"
    with pytest.raises(ValueError, match="stage must be one of"):
        measure.corner_condition("network", 90, stage="eval")
    tuning = {metrics.trial_seed("tuning/corner/braitenberg/90", i) for i in range(100)}
    evaluation = {metrics.trial_seed("corner/braitenberg/90", i) for i in range(100)}
    assert tuning.isdisjoint(evaluation)


def test_stuck_seconds_is_the_union_of_still_windows():
    k = round(metrics.STUCK_WINDOW / DT)
    moving = np.column_stack([np.linspace(0, 3, 400), np.zeros(400)])
    assert metrics.stuck_seconds(moving) == 0.0
    still = np.zeros((400, 2))
    assert metrics.stuck_seconds(still) == pytest.approx(399 * DT)
    # Drive 2 s, stand 10 s, drive 4 s: stuck for the 10 s standing still and the 0.25 s on
    # either side over which it covers less than 5 cm (windows that reach into the stop).
    speed = 0.2  # m/s
    x = np.concatenate(
        [
            np.linspace(0, speed * 2, round(2 / DT), endpoint=False),
            np.full(round(10 / DT), speed * 2),
            speed * 2 + np.linspace(0, speed * 4, round(4 / DT)),
        ]
    )
    got = metrics.stuck_seconds(np.column_stack([x, np.zeros_like(x)]))
    assert got == pytest.approx(10.0 + 2 * metrics.STUCK_DISTANCE / speed, abs=2 * DT)
    # Dithering back and forth over 20 cm, ending where it was 5 s before: stuck.
    wobble = 0.1 * np.sin(np.arange(400) * DT * 2 * math.pi / metrics.STUCK_WINDOW)
    assert metrics.stuck_seconds(np.column_stack([wobble, np.zeros(400)])) > 10
    assert metrics.stuck_seconds(np.zeros((k, 2))) == 0.0  # shorter than one window
    with pytest.raises(ValueError, match=r"shape \(n, 2\)"):
        metrics.stuck_seconds(np.zeros((10, 3)))


def test_cells_visited_counts_the_0_25_m_grid_cells_a_path_passes_through():
    """A point is 1 cell, a 1 m line 4 cells of AVOIDANCE_CELL (0.25 m), a step across the origin's
    corner 2, no path 0."""
    cell = metrics.AVOIDANCE_CELL
    assert metrics.cells_visited(np.zeros((5, 2))) == 1
    line = np.column_stack([np.linspace(0.01, 1.0 - 0.01, 100), np.full(100, 0.1)])
    assert metrics.cells_visited(line) == round(1.0 / cell)
    across = np.array([[-0.01, -0.01], [0.01, 0.01]])  # either side of the origin's corner
    assert metrics.cells_visited(across) == 2
    assert metrics.cells_visited(np.zeros((0, 2))) == 0


def test_avoidance_starts_lie_in_the_clear_disc():
    starts = [measure.avoidance_start(metrics.trial_seed("avoidance", i)) for i in range(400)]
    r = np.hypot([s.x for s in starts], [s.y for s in starts])
    yaw = np.array([s.yaw for s in starts])
    assert r.max() <= measure.AVOIDANCE_START_RADIUS and r.max() > 0.95 * (
        measure.AVOIDANCE_START_RADIUS
    )
    # Uniform in the disc: half of them within 1/sqrt(2) of the radius.
    assert np.mean(r < measure.AVOIDANCE_START_RADIUS / math.sqrt(2)) == pytest.approx(
        0.5, abs=0.08
    )
    assert yaw.min() < -0.95 * math.pi and yaw.max() > 0.95 * math.pi
    assert len({s.obstacle_seed for s in starts}) == 400
    clear = robot.ArenaConfig().obstacle_clear_radius  # no obstacle nearer the centre
    assert clear > measure.AVOIDANCE_START_RADIUS + 2 * measure.ROBOT_RADIUS
