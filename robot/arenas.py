"""The arenas the robot runs in: flat ground, the corner of Fig. 4(c), a room, a field of
obstacles and a ramp, each built into an ``MjSpec`` from an :class:`ArenaConfig`.

An :class:`ArenaConfig` is checked when it is made: every number finite and within
:data:`ARENA_RANGES`, at most :data:`MAX_OBSTACLES` obstacles, a seed that is an integer. So a
file or a page cannot ask for an arena that takes minutes to build or breaks the physics.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

#: Collision bits. Robot geoms have contype 0, so robot parts never collide with each other.
GROUND_BIT = 1  # floor plane and ramps
WALL_BIT = 2  # walls and obstacles

ARENA_COLORS = {
    "floor": [0.85, 0.85, 0.82, 1.0],
    "wall": [0.55, 0.62, 0.7, 1.0],
    "obstacle": [0.45, 0.55, 0.45, 1.0],
    "ramp": [0.7, 0.6, 0.45, 1.0],
}


def quat_z(angle: float) -> list[float]:
    """The quaternion (wxyz) of a turn by ``angle`` (rad) about the vertical axis."""
    return [math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)]


OBSTACLE_SHAPES = ("box", "cylinder")
#: Limits of the obstacles an arena may list: how many, their full extents (m) and how far
#: their centres may lie from the origin (m). Each obstacle is one more geom for the IR rays
#: and the collision check; a page cannot make a model of thousands.
MAX_OBSTACLES = 64
OBSTACLE_SIZE_RANGE_M = (0.02, 3.0)
OBSTACLE_HEIGHT_RANGE_M = (0.02, 1.0)
OBSTACLE_POSITION_LIMIT_M = 5.0


#: The range of every number of an :class:`ArenaConfig` (m, deg; inclusive, but the corner
#: angle is above 0). Walls and fields stay within OBSTACLE_POSITION_LIMIT_M of the origin,
#: on the floor; walls as thick and high as an obstacle may be; a ramp is a slope, not a wall.
ARENA_RANGES: dict[str, tuple[float, float]] = {
    "corner_angle_deg": (0.0, 180.0),
    "corner_wall_length": (0.2, OBSTACLE_POSITION_LIMIT_M),
    "wall_height": OBSTACLE_HEIGHT_RANGE_M,
    "wall_thickness": (0.01, 0.5),
    "room_half_size": (0.5, OBSTACLE_POSITION_LIMIT_M),
    "obstacle_field_half_size": (0.5, OBSTACLE_POSITION_LIMIT_M),
    "obstacle_wall_margin": (0.0, 2.0),
    "obstacle_gap": (0.0, 2.0),
    "obstacle_clear_radius": (0.0, OBSTACLE_POSITION_LIMIT_M),
    "ramp_angle_deg": (0.0, 45.0),
    "ramp_length": (0.2, OBSTACLE_POSITION_LIMIT_M),
}
MAX_SEED = 2**63 - 1
"""obstacle_seed is an integer in 0..MAX_SEED (what numpy's generator takes)."""


def _integer(what: str, value: object, lo: int, hi: int) -> int:
    """An integer in lo..hi (a float of an integer value, as JSON may write it, is taken)."""
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ValueError(f"{what} must be an integer in {lo}..{hi}, not {value!r:.40}")
    return value


def _finite(what: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{what} must be a finite number, not {value!r:.40}")
    return float(value)


def _numbers(what: str, value: object, count: int) -> tuple[float, ...]:
    if not isinstance(value, tuple | list) or len(value) != count:
        raise ValueError(f"{what} must be {count} numbers")
    return tuple(_finite(what, v) for v in value)


@dataclass(frozen=True)
class Obstacle:
    """A box or an upright cylinder standing on the floor (m, deg).

    ``size`` is the full extent: a box's length (along its x before the yaw), width and
    height; a cylinder's diameter, the same diameter again, and height.
    """

    shape: str = "box"  # one of OBSTACLE_SHAPES
    position: tuple[float, float] = (0.0, 0.0)  # m, centre on the floor
    size: tuple[float, float, float] = (0.2, 0.2, 0.3)  # m, full extents
    yaw_deg: float = 0.0  # deg, counter-clockwise about the vertical

    def __post_init__(self) -> None:
        if self.shape not in OBSTACLE_SHAPES:
            raise ValueError(
                f"an obstacle's shape must be one of {OBSTACLE_SHAPES}, not {self.shape!r:.40}"
            )
        position = _numbers("an obstacle's position (x, y)", self.position, 2)
        size = _numbers("an obstacle's size (length, width, height)", self.size, 3)
        lim = OBSTACLE_POSITION_LIMIT_M
        if any(abs(v) > lim for v in position):
            raise ValueError(f"an obstacle's centre must lie within {lim:g} m of the origin")
        lo, hi = OBSTACLE_SIZE_RANGE_M
        if not all(lo <= v <= hi for v in size[:2]):
            raise ValueError(
                f"an obstacle's length and width must be {lo:g}..{hi:g} m, "
                f"not {size[0]:g} x {size[1]:g}"
            )
        lo, hi = OBSTACLE_HEIGHT_RANGE_M
        if not lo <= size[2] <= hi:
            raise ValueError(f"an obstacle's height must be {lo:g}..{hi:g} m, not {size[2]:g}")
        if self.shape == "cylinder" and size[0] != size[1]:
            raise ValueError("a cylinder's two diameters must be equal")
        object.__setattr__(self, "position", position)
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "yaw_deg", _finite("an obstacle's yaw", self.yaw_deg))


def _obstacle(item: object) -> Obstacle:
    """An obstacle from an :class:`Obstacle` or a dict of its fields (a trace's metadata)."""
    if isinstance(item, Obstacle):
        return item
    if not isinstance(item, dict):
        raise ValueError(f"an obstacle must be an Obstacle or a dict, not {item!r:.40}")
    fields = {f.name for f in dataclasses.fields(Obstacle)}
    unknown = sorted(str(k) for k in item if k not in fields)
    if unknown:
        raise ValueError(f"an obstacle has no field {unknown[0]!r:.40}")
    return Obstacle(**item)


@dataclass(frozen=True)
class ArenaConfig:
    """Arena parameters (m, deg), and obstacles placed in any arena (:class:`Obstacle`;
    in a trace's metadata they are dicts, read back into obstacles here)."""

    corner_angle_deg: float = 90.0  # angle between the two corner walls
    corner_wall_length: float = 2.5  # m
    wall_height: float = 0.3  # m
    wall_thickness: float = 0.05  # m
    room_half_size: float = 2.0  # m, the room is a square of side 2*this
    obstacle_count: int | None = None  # None: 8..12, drawn from obstacle_seed
    obstacle_field_half_size: float = 2.0  # m, walls of the obstacles arena at +-this
    obstacle_wall_margin: float = 0.35  # m, free band along the walls
    obstacle_gap: float = 0.4  # m, least free space between two obstacles
    obstacle_clear_radius: float = 0.7  # m, free zone around the start
    obstacle_seed: int = 0
    ramp_angle_deg: float = 15.0
    ramp_length: float = 1.2  # m, along the slope
    obstacles: tuple[Obstacle, ...] = ()  # on top of the arena's own; at most MAX_OBSTACLES

    def __post_init__(self) -> None:
        """Every number finite and in :data:`ARENA_RANGES`, the counts integers: whatever made
        the config (the page, an arena file, a trace's metadata), building it is bounded."""
        angle = _finite("the corner angle", self.corner_angle_deg)
        if not 0.0 < angle <= 180.0:
            raise ValueError(f"the corner angle must be above 0 and at most 180 deg, not {angle:g}")
        for name, (lo, hi) in ARENA_RANGES.items():
            what = name.replace("_", " ").removesuffix(" deg")
            value = _finite(f"the arena's {what}", getattr(self, name))
            if not lo <= value <= hi:
                raise ValueError(f"the arena's {what} must be in {lo:g}..{hi:g}, not {value:g}")
            object.__setattr__(self, name, value)
        if self.obstacle_count is not None:
            count = _integer("the arena's obstacle count", self.obstacle_count, 0, MAX_OBSTACLES)
            object.__setattr__(self, "obstacle_count", count)
        seed = _integer("the arena's obstacle seed", self.obstacle_seed, 0, MAX_SEED)
        object.__setattr__(self, "obstacle_seed", seed)
        items: object = self.obstacles
        if not isinstance(items, tuple | list):
            raise ValueError("an arena's obstacles must be a list")
        if len(items) > MAX_OBSTACLES:
            raise ValueError(f"an arena holds at most {MAX_OBSTACLES} obstacles, not {len(items)}")
        object.__setattr__(self, "obstacles", tuple(_obstacle(item) for item in items))

    def replace(self, **changes: Any) -> ArenaConfig:
        return dataclasses.replace(self, **changes)


def _wall(
    spec: mujoco.MjSpec,
    name: str,
    a: np.ndarray,
    b: np.ndarray,
    cfg: ArenaConfig,
    inside: np.ndarray,
) -> None:
    """A wall whose face towards ``inside`` runs along the segment a-b."""
    u = b - a
    length = float(np.linalg.norm(u))
    u /= length
    n = np.array([-u[1], u[0]])
    if n @ (inside - a) > 0:
        n = -n  # n points away from the inside
    centre = 0.5 * (a + b) + 0.5 * cfg.wall_thickness * n
    yaw = math.atan2(u[1], u[0])
    spec.worldbody.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[
            0.5 * length + 0.5 * cfg.wall_thickness,
            0.5 * cfg.wall_thickness,
            0.5 * cfg.wall_height,
        ],
        pos=[centre[0], centre[1], 0.5 * cfg.wall_height],
        quat=quat_z(yaw),
        contype=WALL_BIT,
        conaffinity=0,
        rgba=ARENA_COLORS["wall"],
    )


Pose = tuple[float, float, float]
"""A start pose: x, y (m), heading (rad)."""

ROOM_PILLAR_RADIUS = 0.15  # m
ROOM_PILLAR_XY = (0.9, 0.8)  # m
#: The seeded obstacles arena: how many, and their half extents (m).
SEEDED_OBSTACLE_COUNT = (8, 12)  # least and most, when ArenaConfig.obstacle_count is None
SEEDED_BOX_HALF_SIZE = (0.08, 0.25)  # m, each side drawn in this range
SEEDED_CYLINDER_RADIUS = (0.06, 0.2)  # m
SEEDED_PLACEMENT_TRIES = 10_000
RAMP_THICKNESS = 0.05  # m
RAMP_HALF_WIDTH = 0.6  # m, across the slope
RAMP_START_FRACTION = 0.85  # the default start: this far up the slope, of its run


def _arena_flat(spec: mujoco.MjSpec, cfg: ArenaConfig) -> Pose:
    return (0.0, 0.0, 0.0)


def _arena_corner(spec: mujoco.MjSpec, cfg: ArenaConfig) -> Pose:
    """Two walls meeting at the origin; the corner opens towards +x."""
    half = math.radians(cfg.corner_angle_deg) / 2
    o = np.zeros(2)
    inside = np.array([1.0, 0.0])
    for name, s in (("wall_corner_left", 1.0), ("wall_corner_right", -1.0)):
        end = cfg.corner_wall_length * np.array([math.cos(half), s * math.sin(half)])
        _wall(spec, name, o, end, cfg, inside)
    return (1.0, 0.0, math.pi)


def _arena_room(spec: mujoco.MjSpec, cfg: ArenaConfig) -> Pose:
    _square_walls(spec, "wall_room", cfg.room_half_size, cfg)
    spec.worldbody.add_geom(
        name="obstacle_pillar",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[ROOM_PILLAR_RADIUS, 0.5 * cfg.wall_height, 0],
        pos=[*ROOM_PILLAR_XY, 0.5 * cfg.wall_height],
        contype=WALL_BIT,
        conaffinity=0,
        rgba=ARENA_COLORS["obstacle"],
    )
    return (0.0, 0.0, 0.0)


def _square_walls(spec: mujoco.MjSpec, prefix: str, h: float, cfg: ArenaConfig) -> None:
    c = [np.array(v, float) for v in ((-h, -h), (h, -h), (h, h), (-h, h))]
    for i in range(4):
        _wall(spec, f"{prefix}_{i}", c[i], c[(i + 1) % 4], cfg, np.zeros(2))


def _too_close(
    xy: np.ndarray,
    radius: float,
    gap: float,
    placed: list[tuple[np.ndarray, float]],
    centres: np.ndarray,
    radii: np.ndarray,
) -> bool:
    """Whether a footprint at ``xy`` comes nearer than ``gap`` to a placed one. Decided with one
    vector operation (a try among 64 obstacles costs about what one distance did); only a
    distance within 1e-9 of its limit is computed again as the seeded arenas always computed
    it, so that every seed keeps its obstacles exactly."""
    k = len(placed)
    if k == 0:
        return False
    limit = radii[:k] + radius + gap
    distance = np.sqrt(((xy - centres[:k]) ** 2).sum(axis=1))
    if (distance < limit - 1e-9).any():
        return True
    near = np.flatnonzero(np.abs(distance - limit) <= 1e-9)
    return any(np.linalg.norm(xy - placed[i][0]) < placed[i][1] + radius + gap for i in near)


SeededObstacle = tuple[bool, tuple[float, float], tuple[float, float], float]
"""One seeded obstacle: a box (else a cylinder), its half extents (a cylinder: its radius
twice), its centre (m) and its yaw (rad)."""


def seeded_obstacles(cfg: ArenaConfig) -> tuple[SeededObstacle, ...]:
    """The seeded obstacles of the obstacles arena built with ``cfg``, placed once per field
    (cached: an arena file is checked with them and then built with the same ones).

    Raises:
        ValueError: the field cannot hold ``obstacle_count`` of them (one sentence).
    """
    return _seeded(
        cfg.obstacle_field_half_size, cfg.obstacle_wall_margin, cfg.obstacle_gap,
        cfg.obstacle_clear_radius, cfg.obstacle_seed, cfg.obstacle_count,
    )  # fmt: skip


@functools.lru_cache(maxsize=32)
def _seeded(
    h: float, margin: float, gap: float, clear: float, seed: int, wanted: int | None
) -> tuple[SeededObstacle, ...]:
    rng = np.random.default_rng(seed)
    least, most = SEEDED_OBSTACLE_COUNT
    count = int(rng.integers(least, most + 1)) if wanted is None else wanted
    placed: list[tuple[np.ndarray, float]] = []  # centre, radius of the footprint
    centres, radii = np.zeros((MAX_OBSTACLES, 2)), np.zeros(MAX_OBSTACLES)  # the same, as arrays
    out: list[SeededObstacle] = []
    inner = h - margin
    for _ in range(SEEDED_PLACEMENT_TRIES):
        if len(placed) == count:
            break
        box = len(placed) % 2 == 0
        if box:
            size = rng.uniform(*SEEDED_BOX_HALF_SIZE, size=2)
        else:
            size = np.full(2, rng.uniform(*SEEDED_CYLINDER_RADIUS))
        radius = float(np.hypot(*size)) if box else float(size[0])
        if inner - radius <= 0.0:  # no room for it between the walls' margins
            continue
        xy = rng.uniform(-(inner - radius), inner - radius, size=2)
        yaw = rng.uniform(0, math.pi)
        if np.linalg.norm(xy) < clear + radius:
            continue
        if _too_close(xy, radius, gap, placed, centres, radii):
            continue
        out.append((box, (float(size[0]), float(size[1])), (float(xy[0]), float(xy[1])), yaw))
        centres[len(placed)], radii[len(placed)] = xy, radius
        placed.append((xy, radius))
    if len(placed) < count:
        raise ValueError(f"cannot place {count} obstacles in the arena; use fewer or a larger one")
    return tuple(out)


def _arena_obstacles(spec: mujoco.MjSpec, cfg: ArenaConfig) -> Pose:
    """A walled square of side ``2 * obstacle_field_half_size`` with seeded boxes and
    cylinders (every other one a box), apart from the walls, the start and each other."""
    _square_walls(spec, "wall_obstacles", cfg.obstacle_field_half_size, cfg)
    z = 0.5 * cfg.wall_height
    for i, (box, size, xy, yaw) in enumerate(seeded_obstacles(cfg)):
        if box:
            spec.worldbody.add_geom(
                name=f"obstacle_{i}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[size[0], size[1], z],
                pos=[xy[0], xy[1], z],
                quat=quat_z(yaw),
                contype=WALL_BIT,
                conaffinity=0,
                rgba=ARENA_COLORS["obstacle"],
            )
        else:
            spec.worldbody.add_geom(
                name=f"obstacle_{i}",
                type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                size=[size[0], z, 0],
                pos=[xy[0], xy[1], z],
                contype=WALL_BIT,
                conaffinity=0,
                rgba=ARENA_COLORS["obstacle"],
            )
    return (0.0, 0.0, 0.0)


def _arena_ramp(spec: mujoco.MjSpec, cfg: ArenaConfig) -> Pose:
    """A slope descending towards +x that meets the floor at x = 0."""
    th = math.radians(cfg.ramp_angle_deg)
    L, t = cfg.ramp_length, RAMP_THICKNESS
    # Top-surface centre, then move the box centre half a thickness below it.
    top = np.array([-0.5 * L * math.cos(th), 0.0, 0.5 * L * math.sin(th)])
    normal = np.array([math.sin(th), 0.0, math.cos(th)])
    centre = top - 0.5 * t * normal
    spec.worldbody.add_geom(
        name="ramp",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.5 * L, RAMP_HALF_WIDTH, 0.5 * t],
        pos=centre.tolist(),
        quat=[math.cos(th / 2), 0.0, math.sin(th / 2), 0.0],
        contype=GROUND_BIT,
        conaffinity=0,
        rgba=ARENA_COLORS["ramp"],
    )
    return (-RAMP_START_FRACTION * L * math.cos(th), 0.0, 0.0)


def _add_obstacles(spec: mujoco.MjSpec, cfg: ArenaConfig) -> None:
    """The config's own obstacles, named ``placed_0``, ``placed_1``, ...: walls to the robot."""
    for i, ob in enumerate(cfg.obstacles):
        sx, sy, h = ob.size
        box = ob.shape == "box"
        spec.worldbody.add_geom(
            name=f"placed_{i}",
            type=mujoco.mjtGeom.mjGEOM_BOX if box else mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[sx / 2, sy / 2, h / 2] if box else [sx / 2, h / 2, 0],
            pos=[ob.position[0], ob.position[1], h / 2],
            quat=quat_z(math.radians(ob.yaw_deg)),
            contype=WALL_BIT,
            conaffinity=0,
            rgba=ARENA_COLORS["obstacle"],
        )


ARENA_BUILDERS: dict[str, Callable[[mujoco.MjSpec, ArenaConfig], Pose]] = {
    "flat": _arena_flat,
    "corner": _arena_corner,
    "obstacles": _arena_obstacles,
    "room": _arena_room,
    "ramp": _arena_ramp,
}
ARENAS = tuple(ARENA_BUILDERS)


def ground_height(arena: str, x: float, y: float, cfg: ArenaConfig = ArenaConfig()) -> float:
    """Height of the ground surface at (x, y) in ``arena`` (m)."""
    if arena == "ramp":
        th = math.radians(cfg.ramp_angle_deg)
        x0 = -cfg.ramp_length * math.cos(th)
        if x0 <= x <= 0.0 and abs(y) <= RAMP_HALF_WIDTH:
            return -x * math.tan(th)
    return 0.0
