"""How many triangles the page draws the robot with: viser's level of detail, by surface area.

A page without a graphics card draws WebGL in software (SwiftShader, llvmpipe), where every
triangle costs CPU time whatever its size on screen. The robot's meshes have about 30,000
triangles (the shells 15,600, each leg capsule 4,096 from mjviser's converter), most of them on
thin legs a few pixels wide. Each moving mesh is drawn with about :data:`TRIANGLES_PER_M2`
triangles per square metre of its surface, at least :data:`MIN_TRIANGLES`, through viser's
``lod`` setting: the page simplifies the mesh once with meshoptimizer, and the simulation's own
meshes (inertia, collisions) are untouched. The *Detailed meshes* box of the control panel
draws them whole again, for computers with a graphics card. ``scripts/bench_lab.py`` measures
the effect (docs/benchmarks.md has the numbers).
"""

from __future__ import annotations

import hashlib
import io
import threading
from typing import Any, Literal

import trimesh

TRIANGLES_PER_M2 = 2500.0  # a shell (0.26-0.28 m² inside and out) gets about 680 triangles
MIN_TRIANGLES = 96  # a leg capsule (0.01 m²) stays round with this many
LOD_FROM_M = 0.01  # the simplified mesh is drawn from this camera distance on (viser 1.1.1's
# page stops drawing when a level starts at 0)

Lod = Literal["off"] | tuple[tuple[float, float], ...]

# Levels already worked out, by the GLB's digest: a rebuilt arena has the same robot meshes,
# and parsing them again (about 60 ms for the robot) would hold the interpreter each time.
_KNOWN: dict[bytes, Lod] = {}
_KNOWN_MAX = 64
_KNOWN_LOCK = threading.Lock()


def triangles_for(area_m2: float, triangles: int) -> int:
    """The triangles a mesh of ``area_m2`` and ``triangles`` is drawn with."""
    return min(triangles, max(MIN_TRIANGLES, round(area_m2 * TRIANGLES_PER_M2)))


def level_of_detail(mesh: trimesh.Trimesh) -> Lod:
    """viser's ``lod`` setting for ``mesh``: "off" when it is small enough as it is."""
    n = len(mesh.faces)
    target = triangles_for(float(mesh.area), n)
    return "off" if target >= n else ((LOD_FROM_M, target / n),)


def glb_level_of_detail(handle: Any) -> Lod:
    """The level of detail of a batched GLB mesh handle (mjviser's moving meshes)."""
    data = bytes(handle.glb_data)
    key = hashlib.blake2b(data, digest_size=16).digest()
    with _KNOWN_LOCK:
        known = _KNOWN.get(key)
    if known is not None:
        return known
    mesh = trimesh.load(io.BytesIO(data), file_type="glb", force="mesh")
    assert isinstance(mesh, trimesh.Trimesh)  # force="mesh" concatenates the GLB's meshes
    lod = level_of_detail(mesh)
    with _KNOWN_LOCK:
        if len(_KNOWN) >= _KNOWN_MAX:
            _KNOWN.pop(next(iter(_KNOWN)))
        _KNOWN[key] = lod
    return lod
