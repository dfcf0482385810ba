"""The arena editor: add, move, resize and delete boxes and cylinders, set the corner angle,
and save or load the arena as a file (``robot.arena_file``).

Every edit makes a new ``robot.ArenaConfig`` (validated by ``robot``, so a page can never ask
for more than ``MAX_OBSTACLES`` obstacles or an impossible size) and queues it as one
:class:`app.sim.requests.SetArena`; the loop rebuilds the arena at most every
``app.sim.rebuilds.REBUILD_INTERVAL_S`` and the robot keeps its state. The selected obstacle
has a transform gizmo (under the scene's ``/lab`` frame, so in world coordinates) that moves
it on the floor and turns it about the vertical; it is applied when the drag ends.
"""

from __future__ import annotations

import math
import threading
from typing import TYPE_CHECKING, Any

import numpy as np

from app.deps import viser_private
from app.sim.controls import Field
from app.sim.requests import InvalidRequest, SetArena
from app.sim.state import Snapshot
from robot.arena_file import MAX_BYTES
from robot.arenas import (
    OBSTACLE_HEIGHT_RANGE_M,
    OBSTACLE_POSITION_LIMIT_M,
    OBSTACLE_SIZE_RANGE_M,
)

if TYPE_CHECKING:
    from app.ui.context import PanelContext

GIZMO_NAME = "/lab/arena_gizmo"
NEW_OBSTACLE_AHEAD_M = 0.8  # a new obstacle stands this far ahead of the robot
NEW_SIZE_M = {"box": (0.2, 0.6, 0.3), "cylinder": (0.3, 0.3, 0.3)}
NONE = "(none)"
CORNER_RANGE_DEG = (20.0, 180.0)
_SIZE = OBSTACLE_SIZE_RANGE_M
_LIMIT = OBSTACLE_POSITION_LIMIT_M
CORNER = Field(
    "Corner angle (deg)",
    "slider",
    *CORNER_RANGE_DEG,
    step=5.0,
    hint="The angle between the two walls of the corner arena.",
)
ADD_BOX = Field("Add box", "button", hint="A box ahead of the robot.")
ADD_CYLINDER = Field("Add cylinder", "button", hint="A cylinder ahead of it.")
SELECTED = Field(
    "Obstacle", "dropdown", offered="the arena's obstacles", hint="The obstacle to edit."
)
X = Field("x (m)", "number", -_LIMIT, _LIMIT, step=0.05, default=0.0)
Y = Field("y (m)", "number", -_LIMIT, _LIMIT, step=0.05, default=0.0)
LENGTH = Field("Length / diameter (m)", "number", *_SIZE, step=0.05, default=0.3)
WIDTH = Field("Width (m)", "number", *_SIZE, step=0.05, default=0.3)
HEIGHT = Field("Height (m)", "number", *OBSTACLE_HEIGHT_RANGE_M, step=0.05, default=0.3)
YAW = Field("Yaw (deg)", "number", -180.0, 180.0, step=5.0, default=0.0)
DELETE = Field("Delete obstacle", "button")
DOWNLOAD = Field("Download arena (JSON)", "button")
UPLOAD = Field("Upload arena (JSON)", "upload", hi=float(MAX_BYTES))


def _robot():  # the robot package, imported when a lab with the robot builds this editor
    import robot
    from robot import arena_file, arenas

    return robot, arenas, arena_file


def obstacle_label(i: int, ob: Any) -> str:
    return f"{i + 1}: {ob.shape}"


class ArenaEditor:
    """The *Arena editor* folder and the gizmo of the selected obstacle."""

    def __init__(self, ctx: PanelContext) -> None:
        self.ctx = ctx
        self.server = ctx.server
        _, arenas, arena_file = _robot()
        self.arenas, self.arena_file = arenas, arena_file
        snap = ctx.loop.latest
        self.config = snap.settings.arena_config or arenas.ArenaConfig()
        self._seen = snap.settings.arena_config
        self._gizmo: Any = None
        self._submitted: list[Any] = []  # the configs this editor queued, newest last
        self._lock = threading.RLock()
        g = self.server.gui
        add = ctx.add
        with g.add_folder("Arena editor", expand_by_default=False):
            self.corner = add(g, CORNER, value=self.config.corner_angle_deg)
            self.add_box = add(g, ADD_BOX)
            self.add_cylinder = add(g, ADD_CYLINDER)
            self.selected = add(g, SELECTED, choices=(NONE,))
            self.x = add(g, X)
            self.y = add(g, Y)
            self.length = add(g, LENGTH)
            self.width = add(g, WIDTH)
            self.height = add(g, HEIGHT)
            self.yaw = add(g, YAW)
            self.delete = add(g, DELETE)
            self.download = add(g, DOWNLOAD)
            self.upload = add(g, UPLOAD, mime_type="application/json")
        self._refresh_choices()
        self.corner.on_update(self._guarded(self._on_corner))
        self.add_box.on_click(self._guarded(lambda e: self._add(e, "box")))
        self.add_cylinder.on_click(self._guarded(lambda e: self._add(e, "cylinder")))
        self.delete.on_click(self._guarded(self._on_delete))
        self.selected.on_update(self._guarded(lambda _: self._show_selected()))
        for h in (self.x, self.y, self.length, self.width, self.height, self.yaw):
            h.on_update(self._guarded(self._on_fields))
        self.download.on_click(self._on_download)
        self.upload.on_upload(self._on_upload)

    # -- edits ---------------------------------------------------------------------------

    def _guarded(self, fn: Any) -> Any:
        def callback(event: Any) -> None:
            if self.ctx.mirroring:
                return
            with self._lock:  # callbacks run at once on viser's threads; edits go in turn
                fn(event)

        return callback

    def submit(self, config: Any, client: Any = None, arena: str | None = None) -> bool:
        """Queue the arena ``config``; False (and a notice to the page) if robot refuses it."""
        try:
            config = self.arenas.ArenaConfig(**{
                f: getattr(config, f) for f in config.__dataclass_fields__
            })  # fmt: skip
        except ValueError as exc:
            if client is not None:
                client.add_notification("Arena refused", str(exc), color="red")
            return False
        self.config = config
        self._submitted = [*self._submitted[-31:], config]
        self.ctx.loop.submit(SetArena(config, arena))
        self._refresh_choices(fields=False)
        return True

    def _index(self) -> int | None:
        labels = list(self.selected.options)
        if self.selected.value == NONE or self.selected.value not in labels:
            return None
        return labels.index(self.selected.value) - 1

    def _on_corner(self, event: Any) -> None:
        corner = float(self.ctx.controls.event_value(event))
        self.submit(self.config.replace(corner_angle_deg=corner), event.client)

    def _add(self, event: Any, shape: str) -> None:
        x, y, yaw = self._robot_pose()
        ahead = (x + NEW_OBSTACLE_AHEAD_M * math.cos(yaw), y + NEW_OBSTACLE_AHEAD_M * math.sin(yaw))
        ob = self.arenas.Obstacle(shape, ahead, NEW_SIZE_M[shape], math.degrees(yaw))
        if self.submit(self.config.replace(obstacles=(*self.config.obstacles, ob)), event.client):
            self._select(len(self.config.obstacles) - 1)

    def _on_delete(self, event: Any) -> None:
        i = self._index()
        if i is None:
            return
        obstacles = list(self.config.obstacles)
        del obstacles[i]
        self.submit(self.config.replace(obstacles=tuple(obstacles)), event.client)
        self._select(None)

    def _on_fields(self, event: Any) -> None:
        """One field changed: only it changes (other fields' updates may be in flight)."""
        i = self._index()
        target = getattr(event, "target", None)
        if i is None or target is None:
            return
        ob = self.config.obstacles[i]
        v = float(self.ctx.controls.event_value(event))
        (x, y), (sx, sy, h), yaw = ob.position, ob.size, ob.yaw_deg
        if target is self.x:
            x = v
        elif target is self.y:
            y = v
        elif target is self.length:
            sx = v
            sy = v if ob.shape == "cylinder" else sy
        elif target is self.width:
            sy = v
        elif target is self.height:
            h = v
        elif target is self.yaw:
            yaw = v
        self._replace(i, event.client, position=(x, y), size=(sx, sy, h), yaw_deg=yaw)

    def _replace(self, i: int, client: Any, **changes: Any) -> None:
        obstacles = list(self.config.obstacles)
        try:
            obstacles[i] = self.arenas.Obstacle(**{**obstacles[i].__dict__, **changes})
        except ValueError as exc:
            if client is not None:
                client.add_notification("Obstacle refused", str(exc), color="red")
            self._show_selected()
            return
        self.submit(self.config.replace(obstacles=tuple(obstacles)), client)

    def _on_gizmo(self, event: Any) -> None:
        if event.phase != "end":
            return
        i = self._index()
        if i is None or self._gizmo is None:
            return
        x, y, _ = (float(v) for v in self._gizmo.position)
        w, _, _, z = (float(v) for v in self._gizmo.wxyz)
        lim = self.arenas.OBSTACLE_POSITION_LIMIT_M
        x, y = float(np.clip(x, -lim, lim)), float(np.clip(y, -lim, lim))
        self._replace(i, event.client, position=(x, y), yaw_deg=math.degrees(2 * math.atan2(z, w)))

    # -- showing -------------------------------------------------------------------------

    def _robot_pose(self) -> tuple[float, float, float]:
        q = self.ctx.loop.latest.body.qpos
        w, qx, qy, qz = q[3:7]
        yaw = math.atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        return float(q[0]), float(q[1]), yaw

    def _refresh_choices(self, fields: bool = True) -> None:
        labels = (NONE, *(obstacle_label(i, ob) for i, ob in enumerate(self.config.obstacles)))
        i = self._index()
        with self.ctx.mirrored():
            self.selected.options = labels
            self.ctx.controls.respec(self.selected, labels)
            if i is not None and i + 1 < len(labels):
                self.selected.value = labels[i + 1]
            self.corner.value = self.config.corner_angle_deg
        self._show_selected(fields)

    def _select(self, i: int | None) -> None:
        labels = list(self.selected.options)
        with self.ctx.mirrored():
            self.selected.value = NONE if i is None or i + 1 >= len(labels) else labels[i + 1]
        self._show_selected()

    def _show_selected(self, fields: bool = True) -> None:
        i = self._index()
        controls = (self.x, self.y, self.length, self.width, self.height, self.yaw, self.delete)
        for h in controls:
            h.disabled = i is None
        if i is None:
            if self._gizmo is not None:
                self._gizmo.remove()
                self._gizmo = None
            self.ctx.controls.offer("gizmo", "arena", ())
            return
        ob = self.config.obstacles[i]
        with self.ctx.mirrored():
            if fields:  # not after an edit: the page may have other field values in flight
                self.x.value, self.y.value = ob.position
                self.length.value, self.width.value, self.height.value = ob.size
                self.yaw.value = ob.yaw_deg
        self.width.disabled = ob.shape == "cylinder"
        yaw = math.radians(ob.yaw_deg)
        wxyz = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        position = (ob.position[0], ob.position[1], ob.size[2] + 0.05)
        if self._gizmo is None:
            self._gizmo = self.server.scene.add_transform_controls(
                GIZMO_NAME, scale=0.4, active_axes=(True, True, False),
                disable_sliders=False, disable_rotations=False, depth_test=False,
                position=position, wxyz=wxyz,
            )  # fmt: skip
            self._gizmo.on_update(self._guarded(self._on_gizmo))
        else:
            self._gizmo.position, self._gizmo.wxyz = position, wxyz
        self.ctx.controls.offer("gizmo", "arena", (GIZMO_NAME,))

    def publish(self, snap: Snapshot) -> None:
        """Follow an arena the loop took from elsewhere (a file, a saved run, a preset)."""
        config = snap.settings.arena_config
        ours = any(config is c for c in self._submitted)  # queued here, arriving in turn
        if config is self._seen or config is None or ours or config == self.config:
            self._seen = config
            return
        with self._lock:
            self._seen = config
            self.config = config
            self._refresh_choices()

    # -- files ---------------------------------------------------------------------------

    def _on_download(self, event: Any) -> None:
        text = self.arena_file.dumps(self.ctx.loop.latest.settings.arena, self.config)
        client = getattr(event, "client", None)
        if client is not None:
            client.send_file_download("trisphere_arena.json", text.encode())

    def _on_upload(self, event: Any) -> None:
        file = viser_private.uploaded(event, self.upload)
        client = getattr(event, "client", None)
        try:
            arena, config = self.arena_file.loads(bytes(file.content))
            if arena not in self.ctx.arenas:
                raise InvalidRequest(f"this lab offers no arena {arena!r}")
        except ValueError as exc:
            if client is not None:
                client.add_notification("Arena file refused", f"{file.name[:60]}: {exc}",
                                        color="red", auto_close_seconds=8.0)  # fmt: skip
            return
        self.submit(config, client, arena=arena)
        self._select(None)
