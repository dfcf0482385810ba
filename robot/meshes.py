"""Hemispherical shell meshes of the robot body, built with trimesh.

Both shells are thick-walled, watertight hemispheres centred on the sphere centre (mesh origin =
sphere centre, z up). The lower shell has one slot per leg, cut along the plane in which the
leg swings, so the legs can fold out of the body and back in without passing through the
shell. The slots are computed from the leg geometry in :class:`robot.model.RobotParams`, so a
change of leg layout regenerates matching shells (``scripts/make_meshes.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import trimesh

if TYPE_CHECKING:
    from robot.model import RobotParams

#: Grid resolution of the shells: longitude cells around the axis, latitude cells rim-to-pole.
N_LON = 96
N_LAT = 24


#: A cell edge's neighbour: a cell (row, column), "pole", or None (the open rim).
_Neighbour = tuple[int, int] | str | None


def _unit_grid(upper: bool) -> np.ndarray:
    """Unit vectors of the grid's corners, shape (N_LAT+1, N_LON, 3), rim (row 0) to pole."""
    sign = 1.0 if upper else -1.0
    lat = sign * np.linspace(0.0, np.pi / 2, N_LAT + 1)
    lon = np.linspace(0.0, 2 * np.pi, N_LON, endpoint=False)
    cl, sl = np.cos(lat), np.sin(lat)
    return np.stack(
        [
            cl[:, None] * np.cos(lon)[None, :],
            cl[:, None] * np.sin(lon)[None, :],
            np.repeat(sl[:, None], N_LON, axis=1),
        ],
        axis=-1,
    )


def _kept_cells(
    unit: np.ndarray, r_mid: float, cut_test: Callable[[np.ndarray], bool] | None
) -> np.ndarray:
    """Which cells stay, shape (N_LAT, N_LON): those whose centre at mid-wall radius ``r_mid``
    does not satisfy ``cut_test``."""
    keep = np.ones((N_LAT, N_LON), dtype=bool)
    if cut_test is None:
        return keep
    for a in range(N_LAT):
        for j in range(N_LON):
            c = (
                unit[a, j]
                + unit[a, (j + 1) % N_LON]
                + unit[a + 1, j]
                + unit[a + 1, (j + 1) % N_LON]
            ) * 0.25
            c = c / np.linalg.norm(c) * r_mid
            if cut_test(c):
                keep[a, j] = False
    return keep


def _wall_triangles(
    unit: np.ndarray, keep: np.ndarray, r_out: float, r_in: float
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Triangles of the kept cells' outer and inner faces and of the open edges' walls, each
    with a vector pointing out of the solid (two triangles per quad)."""
    tris: list[np.ndarray] = []
    outward: list[np.ndarray] = []

    def quad(
        p0: np.ndarray, p1: np.ndarray, p2: np.ndarray, p3: np.ndarray, out: np.ndarray
    ) -> None:
        tris.append(np.array([p0, p1, p2]))
        tris.append(np.array([p0, p2, p3]))
        outward.extend([out, out])

    def corners(a: int, j: int, r: float) -> list[np.ndarray]:
        at = ((a, j), (a, j + 1), (a + 1, j + 1), (a + 1, j))
        return [unit[row, col % N_LON] * r for row, col in at]

    for a in range(N_LAT):
        for j in range(N_LON):
            if not keep[a, j]:
                continue
            o, i = corners(a, j, r_out), corners(a, j, r_in)
            centre = (o[0] + o[1] + o[2] + o[3]) / 4.0
            quad(o[0], o[1], o[2], o[3], centre)
            quad(i[0], i[1], i[2], i[3], -centre)
            edges: list[tuple[tuple[int, int], _Neighbour]] = [
                ((0, 1), (a - 1, j) if a > 0 else None),
                ((1, 2), (a, (j + 1) % N_LON)),
                ((2, 3), (a + 1, j) if a + 1 < N_LAT else "pole"),
                ((3, 0), (a, (j - 1) % N_LON)),
            ]
            for (k0, k1), nb in edges:
                if nb == "pole":
                    continue
                if nb is not None and keep[nb]:
                    continue
                mid = 0.5 * (o[k0] + o[k1])
                quad(o[k0], o[k1], i[k1], i[k0], mid - centre)
    return tris, outward


def _oriented_mesh(tris: list[np.ndarray], outward: list[np.ndarray]) -> trimesh.Trimesh:
    """A watertight mesh of the triangles, degenerate ones dropped, each wound outwards."""
    tri = np.array(tris)
    out = np.array(outward)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(normal, axis=1)
    good = area2 > 1e-12
    tri, out, normal = tri[good], out[good], normal[good]
    flip = np.einsum("ij,ij->i", normal, out) < 0
    tri[flip] = tri[flip][:, ::-1]
    verts = tri.reshape(-1, 3)
    faces = np.arange(len(verts)).reshape(-1, 3)
    mesh = trimesh.Trimesh(vertices=verts, faces=faces, process=True)
    mesh.merge_vertices(digits_vertex=9)
    mesh.remove_unreferenced_vertices()
    return mesh


def _shell(
    radius: float,
    thickness: float,
    upper: bool,
    cut_test: Callable[[np.ndarray], bool] | None = None,
) -> trimesh.Trimesh:
    """Thick hemispherical shell; cells whose centre satisfies ``cut_test(p)`` are removed."""
    r_out, r_in = radius, radius - thickness
    unit = _unit_grid(upper)
    keep = _kept_cells(unit, r_out - 0.5 * thickness, cut_test)
    return _oriented_mesh(*_wall_triangles(unit, keep, r_out, r_in))


def shell_meshes(params: RobotParams) -> dict[str, trimesh.Trimesh]:
    """The two shells of ``params`` (a :class:`robot.model.RobotParams`), keyed by file stem."""
    from robot.model import leg_layout

    half_w = 0.5 * params.slot_width
    legs = leg_layout(params)

    def in_slot(p: np.ndarray) -> bool:
        for leg in legs:
            rel = p - leg.hip_pos
            if abs(float(rel @ leg.hip_axis)) < half_w and np.linalg.norm(rel) < leg.sweep_radius:
                return True
        return False

    return {
        "shell_upper": _shell(params.shell_radius, params.shell_thickness, upper=True),
        "shell_lower": _shell(
            params.shell_radius, params.shell_thickness, upper=False, cut_test=in_slot
        ),
    }
