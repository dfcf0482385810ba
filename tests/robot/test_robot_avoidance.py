"""Autonomous obstacle avoidance with the IR sensors driving I1 and I2.

Corner trials are :func:`robot.measure.corner_trial` (start distribution, escape and stuck
rules, turning episodes: see :mod:`robot.measure`), the procedure the experiments and
``scripts/measure_robot.py`` run too. Thresholds are about 70 % of what was measured, in 20
trials per controller at 90 deg: the network escaped 20/20 with both wheel models, 19 of them
in one turn, in 10.2 s (friction) and 10.6 s (rollers) on average, with 1.05 turning episodes
per trial; the network without MRC memory and Braitenberg escaped 0/20, both stuck in 20/20,
the memoryless network after 25.1 (friction) and 22.2 (rollers) turning episodes per trial.
In the walled obstacles arena (runs 0 and 1 of ``measure.avoidance_run``) the network touched
walls and obstacles 29 / 14.5 times per minute, covered 2.22 / 2.13 m^2 and was never stuck.
"""

from __future__ import annotations

import math

import pytest

import robot
from experiments.stats import fisher
from robot import measure, metrics

TRIALS = measure.CORNER_TRIALS


@pytest.fixture(scope="module")
def corners() -> dict[tuple[str, str], measure.Corner]:
    out = {(w, "network"): measure.corner(w, "network", n=TRIALS) for w in robot.WHEEL_MODELS}
    for kind in ("no-memory", "braitenberg"):
        out["friction", kind] = measure.corner("friction", kind, n=TRIALS)
    return out


@pytest.mark.parametrize("wheels", robot.WHEEL_MODELS)
def test_network_escapes_the_corner_in_one_large_turn(corners, wheels):
    c = corners[wheels, "network"]
    assert c.escapes >= 14, f"{c.escapes}/{c.n} escaped"
    assert c.single_turns >= 13, f"{c.single_turns}/{c.n} in one turn"
    assert c.stuck == 0
    assert c.mean_time < 15.0
    assert c.mean_episodes < 1.5


@pytest.mark.parametrize("kind", ["no-memory", "braitenberg"])
def test_without_memory_the_robot_turns_back_and_forth_or_gets_stuck(corners, kind):
    """The paper's claim: without memory the robot "needs to turn several times ... or
    sometimes gets stuck"; its one-turn escapes are significantly fewer than the network's."""
    net, base = corners["friction", "network"], corners["friction", kind]
    _, p = fisher(net.single_turns, net.n, base.single_turns, base.n, alternative="greater")
    assert p < 1e-3, (net.single_turns, base.single_turns, p)  # measured 19 against 0 of 20
    assert base.escapes <= 2 and base.stuck >= 14  # measured 0 escapes, 20 stuck
    if kind == "no-memory":
        assert base.mean_episodes > 17  # dithering: many short turns (measured 24.4)


def test_trials_are_seeded_by_condition_and_index(corners):
    trial = corners["friction", "network"].trials[3]
    again = measure.corner_trial("network", measure.CORNER_ANGLE, 3, keep_trace=False)
    assert again == trial  # the same start, noise and outcome, whatever ran before
    assert trial.seed == metrics.trial_seed("corner/network/90", 3)
    assert trial.start == measure.corner_start(90.0, trial.seed)
    other = corners["friction", "braitenberg"].trials[3]
    assert other.start != trial.start


def test_a_trial_keeps_its_trace_up_to_the_escape():
    trial = measure.corner_trial("network", 90.0, 0)
    assert trial.measures.escaped
    trace = trial.trace
    assert trace["time_s"][-1] == pytest.approx(trial.measures.escape_time_s)
    assert metrics.corner_measures(trace, trial.start.distance) == trial.measures
    row = trial.row()
    assert row["controller"] == "network" and row["escaped"] is True
    assert row["start_distance_m"] == trial.start.distance


def test_corner_trial_refuses_bad_arguments():
    with pytest.raises(ValueError, match="unknown controller 'mrc'"):
        measure.corner_trial("mrc")
    with pytest.raises(ValueError, match="seconds must be > 0"):
        measure.corner_trial("network", seconds=0.0)
    with pytest.raises(ValueError, match="corner angle"):
        measure.corner_trial("network", angle=0.0)
    with pytest.raises(ValueError, match="index must be >= 0"):
        measure.corner_trial("network", index=-1)
    with pytest.raises(ValueError, match="n must be >= 1"):
        measure.corner("friction", "network", n=0)


ARENA_RUNS = 8
"""Obstacles-arena runs per wheel model behind the avoidance claims: enough that one run
that gets stuck or grinds along a wall cannot decide them."""


@pytest.fixture(scope="module")
def arena_runs() -> dict[str, list[measure.AvoidanceRun]]:
    return {
        w: [
            measure.avoidance_run("network", i, wheels=w, keep_trace=False)
            for i in range(ARENA_RUNS)
        ]
        for w in robot.WHEEL_MODELS
    }


@pytest.mark.parametrize("wheels", robot.WHEEL_MODELS)
def test_the_network_avoids_walls_and_obstacles_for_a_minute(arena_runs, wheels):
    runs = [r.measures for r in arena_runs[wheels]]
    # Measured (runs 0..7): friction 14.4 contacts per minute on average, 2.35 m^2, never
    # stuck in 6 of 8 runs; rollers 7.6, 2.34 m^2, never stuck in 7 of 8.
    contacts = {"friction": 20.5, "rollers": 10.9}  # at most: the measured means / 0.7
    area = {"friction": 1.65, "rollers": 1.64}  # at least: 70 % of the measured means
    never_stuck = {"friction": 6, "rollers": 7}
    assert sum(m.stuck_s == 0 for m in runs) >= math.ceil(0.7 * never_stuck[wheels])
    assert sum(m.contacts_per_min for m in runs) / len(runs) <= contacts[wheels]
    assert sum(m.area_m2 for m in runs) / len(runs) >= area[wheels]


@pytest.mark.parametrize(
    ("kind", "options"),
    [("network", None), ("braitenberg", {"gain": 3.5, "bias": 2.0})],
    ids=["network", "braitenberg-pushing"],
)
def test_the_walled_arena_holds_for_a_minute(arena_runs, kind, options):
    """The obstacles arena is walled: in 60 s the robot never leaves the 4 m square, even the
    Braitenberg member that presses hardest on the walls (tuning run 0: 200 contacts per minute,
    191 of them with the walls; largest |x| or |y| 1.84 m)."""
    half = robot.ArenaConfig().obstacle_field_half_size
    runs = (
        arena_runs["friction"]
        if kind == "network"
        else [
            measure.avoidance_run(kind, 0, options=options, stage=measure.TUNING, keep_trace=False)
        ]
    )
    for r in runs:
        assert r.measures.seconds == pytest.approx(measure.AVOIDANCE_SECONDS)
        assert not r.measures.left_arena
        # The shell (radius 0.15 m) keeps the centre off the walls' inner faces.
        assert r.measures.max_extent_m < half - 0.1
        assert r.measures.contacts == r.measures.wall_contacts + r.measures.obstacle_contacts
        assert 8 <= len(r.obstacles) <= 12


@pytest.mark.parametrize("wheels", robot.WHEEL_MODELS)
def test_roams_the_room_for_a_minute_without_getting_stuck(wheels):
    r = measure.roam(wheels, seconds=60.0, window=5.0, seed=3, cell=0.5)
    assert r.least_travel > 0.27  # m in every 5 s window (measured 0.44 and 0.39)
    assert r.cells >= 17  # it explores, rather than circling in one place (25 and 24)
    half = robot.ArenaConfig().room_half_size
    assert r.extent < half
