"""Obstacles listed in ``ArenaConfig``: built in any arena, seen by the IR sensors, validated
with one sentence, kept in a trace's metadata; a rebuilt arena takes the robot's state."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import robot
from robot.arenas import ARENA_RANGES, MAX_OBSTACLES, ArenaConfig, Obstacle
from robot.model import build_spec


def _ir_distance_to_wall(face_x: float, p: robot.RobotParams) -> float:
    """What both IR sensors read from a wall across the x axis at ``face_x`` (robot at the
    origin facing +x): along rays turned by +-ir_yaw from sites on the shell's front."""
    r = math.sqrt(p.shell_radius**2 - p.ir_height**2) - 0.004
    return (face_x - r * math.cos(p.ir_yaw)) / math.cos(p.ir_yaw)


def test_listed_obstacles_are_built_in_any_arena() -> None:
    cfg = ArenaConfig(
        obstacles=(
            Obstacle("box", (1.0, -0.5), (0.4, 0.2, 0.3), 30.0),
            Obstacle("cylinder", (-1.0, 0.8), (0.3, 0.3, 0.5)),
        )
    )
    for arena in ("flat", "corner", "room"):
        sim = robot.Simulation(arena=arena, arena_config=cfg)
        m = sim.model
        box, cyl = m.geom("placed_0"), m.geom("placed_1")
        assert box.type[0] == robot.model.mujoco.mjtGeom.mjGEOM_BOX
        assert box.size == pytest.approx([0.2, 0.1, 0.15])
        assert box.pos == pytest.approx([1.0, -0.5, 0.15])
        yaw = 2 * math.atan2(box.quat[3], box.quat[0])
        assert math.degrees(yaw) == pytest.approx(30.0)
        assert cyl.type[0] == robot.model.mujoco.mjtGeom.mjGEOM_CYLINDER
        assert cyl.size[:2] == pytest.approx([0.15, 0.25])
        assert (m.geom_contype[box.id] & robot.arenas.WALL_BIT) != 0  # a wall to the robot
    plain = robot.Simulation(arena="flat")
    assert not any(
        (plain.model.geom(i).name or "").startswith("placed_") for i in range(plain.model.ngeom)
    )


@pytest.mark.parametrize("x", [0.5, 0.7])
def test_the_ir_sensors_see_a_placed_box_at_its_distance(x: float) -> None:
    depth = 0.1
    cfg = ArenaConfig(obstacles=(Obstacle("box", (x, 0.0), (depth, 1.0, 0.3)),))
    sim = robot.Simulation(arena="flat", arena_config=cfg)
    expected = _ir_distance_to_wall(x - depth / 2, sim.params)
    assert sim.sensors["ir_distance"] == pytest.approx([expected, expected], abs=1e-3)
    sim.inputs = [-1, -1, 0, 0, 0]
    sim.ir_drives_inputs = True
    sim.step()
    assert min(sim.trace["ir_left_p"][-1], sim.trace["ir_right_p"][-1]) > 0.0


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda: Obstacle("cone"), "shape must be one of"),
        (lambda: Obstacle(size=(0.0, 0.2, 0.3)), "length and width"),
        (lambda: Obstacle(size=(0.2, 0.2, 5.0)), "height"),
        (lambda: Obstacle(size=(0.2, math.nan, 0.3)), "finite"),
        (lambda: Obstacle(position=(99.0, 0.0)), "within"),
        (lambda: Obstacle(position=(0.0,)), "2 numbers"),
        (lambda: Obstacle("cylinder", size=(0.2, 0.3, 0.3)), "diameters"),
        (lambda: Obstacle(yaw_deg=math.inf), "finite"),
        (lambda: ArenaConfig(obstacles=(Obstacle(),) * (MAX_OBSTACLES + 1)), "at most"),
        (lambda: ArenaConfig(obstacles=({"shape": "box", "colour": "red"},)), "no field"),
        (lambda: ArenaConfig(obstacles=("box",)), "an Obstacle or a dict"),
        (lambda: ArenaConfig(corner_angle_deg=0.0), "corner angle"),
        (lambda: ArenaConfig(corner_angle_deg=math.nan), "corner angle"),
    ],
)
def test_bad_obstacles_are_refused_in_one_sentence(make, words: str) -> None:
    with pytest.raises(ValueError) as info:
        make()
    message = str(info.value)
    assert words in message
    assert "\n" not in message and message.count(". ") == 0


def test_the_obstacles_are_kept_in_the_trace_metadata_and_read_back() -> None:
    cfg = ArenaConfig(
        corner_angle_deg=60.0,
        obstacles=(Obstacle("cylinder", (1.2, 0.3), (0.2, 0.2, 0.3)), Obstacle()),
    )
    sim = robot.Simulation(arena="corner", arena_config=cfg)
    sim.run(0.2)
    meta = json.loads(json.dumps(sim.trace.meta))  # as a Parquet file keeps it
    assert meta["arena_config"]["obstacles"][0]["shape"] == "cylinder"
    trace = robot.Trace.from_arrays(
        sim.trace.neurons, sim.trace._data[: len(sim.trace)], sim.trace.state, meta
    )
    again = robot.Simulation.from_trace(trace)
    assert again.arena_config == cfg
    assert again.fingerprint == sim.fingerprint
    again.restore(trace, -1)
    assert again.pose == pytest.approx(sim.pose)


def test_a_rebuilt_arena_takes_the_robots_state() -> None:
    sim = robot.Simulation(arena="flat")
    sim.inputs = [-1, -1, 0, 0, 0]
    sim.run(2.0)
    cfg = ArenaConfig(obstacles=(Obstacle("box", (-1.0, 1.0)),))
    rebuilt = robot.Simulation(arena="flat", arena_config=cfg)
    rebuilt.controller = sim.controller
    assert rebuilt.take_state(sim)
    assert rebuilt.pose == pytest.approx(sim.pose)
    assert rebuilt.data.qvel == pytest.approx(sim.data.qvel)
    assert rebuilt.mode == sim.mode == "wheeled"
    x0 = rebuilt.pose[0]
    rebuilt.run(1.0)
    assert rebuilt.pose[0] - x0 == pytest.approx(0.168, abs=0.01)  # it drives on at speed
    other = robot.Simulation(arena="flat", wheels="rollers")
    before = other.data.qpos.copy()
    assert not other.take_state(sim)  # another robot: nothing changes
    assert np.array_equal(other.data.qpos, before)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("obstacle_count", -1),
        ("obstacle_count", 1.5),
        ("obstacle_count", MAX_OBSTACLES + 1),
        ("obstacle_count", True),
        ("obstacle_seed", -3),
        ("obstacle_seed", 0.5),
        ("room_half_size", 1e300),
        ("ramp_angle_deg", 1e308),
        ("ramp_angle_deg", -5.0),
        ("obstacle_field_half_size", 1000.0),
        ("wall_thickness", 0.0),
        ("wall_height", math.inf),
        ("corner_wall_length", math.nan),
        ("obstacle_gap", -1.0),
        ("ramp_length", "long"),
    ],
)
def test_every_arena_field_is_finite_and_in_its_documented_range(field: str, value) -> None:
    """A file once asked for 1500 obstacles in a 2 km field (35 s to build), -1 or 1.5 of them
    (never done), a room of 1e300 m or a ramp of 1e308 deg (the simulation diverged)."""
    with pytest.raises(ValueError) as info:
        ArenaConfig(**{field: value})
    message = str(info.value)
    assert "\n" not in message and field.replace("_", " ").split()[0] in message, message


def test_the_documented_ranges_hold_the_defaults_and_their_own_ends() -> None:
    default = ArenaConfig()
    for field, (lo, hi) in ARENA_RANGES.items():
        assert lo <= getattr(default, field) <= hi, field
        for end in (lo, hi):
            if field == "corner_angle_deg" and end == 0:
                continue  # above 0
            ArenaConfig(**{field: end})
    assert ArenaConfig(obstacle_count=MAX_OBSTACLES).obstacle_count == MAX_OBSTACLES
    assert ArenaConfig(obstacle_count=0).obstacle_count == 0


def test_a_seeded_field_too_small_for_its_obstacles_is_one_sentence() -> None:
    for cfg in (
        ArenaConfig(obstacle_count=MAX_OBSTACLES, obstacle_field_half_size=0.5),
        ArenaConfig(obstacle_count=MAX_OBSTACLES, obstacle_gap=2.0, obstacle_field_half_size=5.0),
    ):
        with pytest.raises(ValueError, match="cannot place"):
            build_spec(arena="obstacles", arena_config=cfg)


def test_an_arena_file_is_checked_without_building_it(monkeypatch) -> None:
    """The lab builds an applied arena once, off the simulation thread; reading the file only
    checks it (it used to build and compile the model as well)."""
    from robot import arena_file

    built = []
    monkeypatch.setattr(robot.model, "build_spec", lambda *a, **k: built.append(a))
    monkeypatch.setattr(arena_file, "build_spec", lambda *a, **k: built.append(a), raising=False)
    cfg = ArenaConfig(obstacle_count=20, obstacle_field_half_size=4.0)
    text = arena_file.dumps("obstacles", cfg)
    assert arena_file.loads(text) == ("obstacles", cfg)
    assert built == []
    bomb = json.loads(text)
    bomb["config"].update(obstacle_count=1500, obstacle_field_half_size=1000)
    with pytest.raises(ValueError, match="obstacle"):
        arena_file.loads(json.dumps(bomb))
    full = json.loads(text)
    full["config"].update(obstacle_count=MAX_OBSTACLES, obstacle_gap=2.0)
    with pytest.raises(ValueError, match="cannot place"):
        arena_file.loads(json.dumps(full))
    assert built == []


def test_the_seeded_obstacles_a_file_was_checked_with_are_the_ones_built() -> None:
    from robot import arena_file

    cfg = ArenaConfig(obstacle_count=30, obstacle_field_half_size=4.0, obstacle_seed=11)
    before = robot.arenas._seeded.cache_info()
    arena_file.loads(arena_file.dumps("obstacles", cfg))
    spec, _ = build_spec(arena="obstacles", arena_config=cfg)
    after = robot.arenas._seeded.cache_info()
    assert (after.misses - before.misses, after.hits - before.hits) == (1, 1)
    names = [g.name for g in spec.geoms if g.name.startswith("obstacle_")]
    assert len(names) == 30


def test_the_vector_distance_check_decides_as_the_per_obstacle_one() -> None:
    """Seeded arenas keep their obstacles exactly: the one-vector check of a placement try
    gives the per-obstacle check's answer, also for distances on the limit."""
    from robot.arenas import _too_close

    rng = np.random.default_rng(7)
    disagree, borderline = 0, 0
    for _ in range(3000):
        k = int(rng.integers(0, 20))
        placed = [(rng.uniform(-2, 2, 2), float(rng.uniform(0.06, 0.35))) for _ in range(k)]
        centres, radii = np.zeros((MAX_OBSTACLES, 2)), np.zeros(MAX_OBSTACLES)
        for i, (c, r) in enumerate(placed):
            centres[i], radii[i] = c, r
        radius, gap = float(rng.uniform(0.06, 0.35)), float(rng.uniform(0, 0.5))
        xy = rng.uniform(-2, 2, 2)
        if placed and rng.random() < 0.5:  # exactly on the limit of the first one
            c, r = placed[0]
            direction = rng.normal(size=2)
            xy = c + direction / np.linalg.norm(direction) * (r + radius + gap)
            borderline += 1
        exact = any(np.linalg.norm(xy - c) < r + radius + gap for c, r in placed)
        disagree += _too_close(xy, radius, gap, placed, centres, radii) != exact
    assert borderline > 1000 and disagree == 0
