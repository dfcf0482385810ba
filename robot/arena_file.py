"""Arena files: an arena by name and its :class:`~robot.arenas.ArenaConfig` (the corner angle,
the listed obstacles, every other dimension) as a small, versioned JSON document.

Example::

    {"format": "trisphere-arena", "version": 1, "arena": "flat",
     "config": {"corner_angle_deg": 90.0,
                "obstacles": [{"shape": "box", "position": [0.8, 0.0],
                               "size": [0.2, 0.6, 0.3], "yaw_deg": 0.0}]}}

``config`` may leave out any field (its default is used); unknown fields, other versions and
invalid values (every number must lie in :data:`robot.arenas.ARENA_RANGES`, at most
:data:`robot.arenas.MAX_OBSTACLES` obstacles, a seeded field that holds its obstacles) are
refused with one sentence. Reading a file only checks it: the model is built once, by whoever
uses the arena (the lab: off the simulation thread), with the seeded obstacles placed here.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from robot.arenas import ARENAS, ArenaConfig, seeded_obstacles

FORMAT = "trisphere-arena"
VERSION = 1
MAX_BYTES = 64_000  # 64 obstacles take about 6 kB


def dumps(arena: str, config: ArenaConfig) -> str:
    """The arena file of ``arena`` built with ``config``."""
    return json.dumps(
        {
            "format": FORMAT,
            "version": VERSION,
            "arena": arena,
            "config": dataclasses.asdict(config),
        },
        indent=1,
    )


def loads(text: str | bytes) -> tuple[str, ArenaConfig]:
    """(arena, config) of an arena file.

    Raises:
        ValueError: not an arena file of this version, or an invalid arena (one sentence).
    """
    if len(text) > MAX_BYTES:
        raise ValueError(f"an arena file has at most {MAX_BYTES // 1000} kB")
    try:
        doc = json.loads(text)
    except (ValueError, RecursionError):
        raise ValueError("not an arena file (not JSON)") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ValueError(f'not an arena file (no "format": "{FORMAT}")')
    if doc.get("version") != VERSION:
        raise ValueError(
            f"an arena file of version {doc.get('version')!r:.20} (this reads {VERSION})"
        )
    unknown = sorted(str(k) for k in doc if k not in ("format", "version", "arena", "config"))
    if unknown:
        raise ValueError(f"an arena file has no field {unknown[0]!r:.40}")
    arena = doc.get("arena")
    if arena not in ARENAS:
        raise ValueError(f"the arena must be one of {', '.join(ARENAS)}, not {arena!r:.40}")
    config: Any = doc.get("config", {})
    if not isinstance(config, dict):
        raise ValueError("an arena file's config must be an object")
    fields = {f.name for f in dataclasses.fields(ArenaConfig)}
    unknown = sorted(str(k) for k in config if k not in fields)
    if unknown:
        raise ValueError(f"an arena's config has no field {unknown[0]!r:.40}")
    for key, value in config.items():
        if key == "obstacles" or (key == "obstacle_count" and value is None):
            continue
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"the arena's {key} must be a number, not {value!r:.40}")
    try:
        cfg = ArenaConfig(**config)
        if arena == "obstacles":  # placed once; the build takes the same placement
            seeded_obstacles(cfg)
    except (TypeError, ValueError) as exc:
        detail = " ".join(str(exc).removeprefix("Error: ").split())[:200]
        raise ValueError(f"an invalid arena ({detail})") from None
    return arena, cfg
