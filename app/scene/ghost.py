"""The second robot in the scene (``serve --compare``): translucent bodies and an orange trail,
posed from the loop's snapshots as the first robot is (``app.scene.poses``)."""

from __future__ import annotations

from typing import Any

import numpy as np
import viser

from app.scene import mesh_detail
from app.scene.poses import (
    TRAIL_MAX_POINTS,
    TRAIL_PUSH_HZ,
    TRAIL_SPACING_M,
    interpolate_poses,
    robot_body,
)
from app.sim import pacing

GHOST_COLOR = (235, 130, 20)  # orange, far from the robot's own colours and its blue trail
GHOST_OPACITY = 0.35
TRAIL_COLOR = (235, 130, 20)
VISIBLE_GROUPS = 3  # geom groups 0..2, the ones mjviser shows by default


class Ghost:
    """The second robot in the scene: translucent bodies and an orange trail."""

    def __init__(self, server: viser.ViserServer) -> None:
        self.server = server
        self._generation: int | None = None
        self._groups: list[tuple[Any, np.ndarray]] = []  # (batched mesh, body ids)
        self._lods: list[mesh_detail.Lod] = []  # each mesh's level at the triangle budget
        self._detailed = False
        self._body = 0
        self._visible = False
        self._trail: list[np.ndarray] = []
        self._trail_key: tuple[int, int] | None = None
        self._trail_dirty = False
        self._trail_handle: Any = None
        self._trail_throttle = pacing.Throttle(TRAIL_PUSH_HZ)

    def detailed(self, detailed: bool) -> None:
        """Draw the meshes whole, or at the triangle budget (the scene thread)."""
        self._detailed = detailed
        for (handle, _), lod in zip(self._groups, self._lods, strict=True):
            handle.lod = "off" if detailed else lod

    def _build(self, view: Any) -> None:
        """Meshes for the bodies of ``view.model`` (one per distinct body shape)."""
        from mjviser.conversions import merge_geoms

        for handle, _ in self._groups:
            handle.remove()
        self._groups, self._lods = [], []
        model = view.model
        shapes: dict[bytes, tuple[Any, list[int]]] = {}
        for body in range(1, model.nbody):
            if model.body_weldid[body] == 0:
                continue  # fixed to the world: the arena, drawn once already
            geoms = [
                g
                for g in range(model.ngeom)
                if model.geom_bodyid[g] == body
                and model.geom_group[g] < VISIBLE_GROUPS
                and model.geom_rgba[g, 3] > 0
            ]
            if not geoms:
                continue
            mesh = merge_geoms(model, geoms)
            key = mesh.vertices.tobytes() + mesh.faces.tobytes()
            shapes.setdefault(key, (mesh, []))[1].append(body)
        for i, (mesh, bodies) in enumerate(shapes.values()):
            n = len(bodies)
            lod = mesh_detail.level_of_detail(mesh)
            handle = self.server.scene.add_batched_meshes_simple(
                f"/lab/ghost/shape{i}",
                np.asarray(mesh.vertices, dtype=np.float32),
                np.asarray(mesh.faces, dtype=np.uint32),
                batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
                batched_positions=np.zeros((n, 3)),
                batched_colors=GHOST_COLOR,
                opacity=GHOST_OPACITY,
                lod="off" if self._detailed else lod,
                cast_shadow=False,
                receive_shadow=False,
            )
            self._groups.append((handle, np.array(bodies, dtype=int)))
            self._lods.append(lod)
        self._body = robot_body(model)
        self._generation = view.generation
        self._visible = True

    def update(
        self, prev: Any, cur: Any, alpha: float, moving: bool, show_trail: bool, now: float
    ) -> None:
        """Pose the ghost between the second robot of snapshots ``prev`` and ``cur`` (as the
        first robot is posed); hide it when there is none or a recorded row is shown."""
        view = cur.compare if cur.view == "live" else None
        if view is None:
            self._hide()
            return
        if view.generation != self._generation:
            self._build(view)
        before = prev.compare if prev is not None and prev.view == "live" else None
        xpos, xquat = view.xpos, view.xquat
        if moving and before is not None and before.generation == view.generation:
            xpos, xquat = interpolate_poses(before.xpos, before.xquat, xpos, xquat, alpha)
        for handle, bodies in self._groups:
            handle.batched_positions = xpos[bodies].astype(np.float32)
            handle.batched_wxyzs = xquat[bodies].astype(np.float32)
            if not self._visible:
                handle.visible = True
        self._visible = True
        self._update_trail(view, xpos[self._body], show_trail, now)

    def _hide(self) -> None:
        if not self._visible:
            return
        self._visible = False
        for handle, _ in self._groups:
            handle.visible = False
        if self._trail_handle is not None:
            self._trail_handle.visible = False
        self._trail_dirty = True  # shown again in full when the ghost comes back

    def _update_trail(self, view: Any, pos: np.ndarray, show: bool, now: float) -> None:
        key = (view.run, view.generation)
        if key != self._trail_key:
            self._trail, self._trail_key, self._trail_dirty = [], key, True
        p = np.array([pos[0], pos[1], 0.003])
        if not self._trail or np.linalg.norm(p - self._trail[-1]) >= TRAIL_SPACING_M:
            self._trail.append(p)
            del self._trail[:-TRAIL_MAX_POINTS]
            self._trail_dirty = True
        if self._trail_handle is not None and self._trail_handle.visible != show:
            self._trail_handle.visible = show
        if not (self._trail_dirty and self._trail_throttle.due(now)):
            return
        self._trail_dirty = False
        arr = np.array(self._trail, dtype=np.float32).reshape(-1, 3)
        pts = np.stack([arr[:-1], arr[1:]], axis=1) if len(arr) >= 2 else np.zeros((1, 2, 3))
        if self._trail_handle is not None:
            self._trail_handle.remove()
        self._trail_handle = self.server.scene.add_line_segments(
            "/lab/ghost_trail",
            pts.astype(np.float32),
            TRAIL_COLOR,
            thickness=3.0,
            thickness_units="screen",
            visible=show,
        )
