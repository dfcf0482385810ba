"""Hands on the robot, on the page's side: drag the robot to push it, click the floor to place
it and set its heading.

A drag on any part of the robot pulls the grabbed point towards the pointer like a spring
(:data:`PUSH_STIFFNESS_N_PER_M`); every drag update becomes a validated
:class:`app.sim.requests.Push` for the loop (see :mod:`app.sim.hands` for its bounds), and an arrow
shows the force while it is applied. With *Place* on, the first click on the floor puts the
robot there (heading kept) and the second turns it to face the second point.

Positions from the page are in the page's frame, which follows the robot when the camera does:
the scene's overlay frame (``/lab``) carries that offset, so a page position minus the
overlay's position is a world position, and what is drawn under ``/lab`` is drawn in world
coordinates.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from app.deps import mjviser_private
from app.sim.controls import Field
from app.sim.hands import PUSH_HOLD_S
from app.sim.requests import MAX_PUSH_N, Push
from app.sim.state import Snapshot

if TYPE_CHECKING:
    from app.ui.context import PanelContext

# A drag of 0.25 m pulls with 10 N (the page's cap is app.sim.requests.MAX_PUSH_N).
PUSH_STIFFNESS_N_PER_M = 40.0
ARROW_M_PER_N = 0.02  # drawn length of the force arrow: 10 N is 0.2 m long
ARROW_COLOR = (240, 120, 20)
ARROW_NAME = "/lab/push"
PLACE_MODE = Field(
    "Place by clicking the floor",
    "checkbox",
    default=False,
    hint="First click: the robot stands there (heading kept, at rest, legs and "
    "shells as they are). Second click: it turns to face that point.",
)
PLACE_HELP = (
    "Click the floor where the robot should stand.",
    "Now click where it should face (or turn *Place* off).",
)


def floor_point(origin: np.ndarray, direction: np.ndarray, floor_z: float) -> np.ndarray | None:
    """Where the ray ``origin + t * direction`` (t > 0) meets the plane z = ``floor_z``, or
    None if it points away from it or runs parallel to it."""
    dz = float(direction[2])
    if abs(dz) < 1e-9:
        return None
    t = (floor_z - float(origin[2])) / dz
    if t <= 0.0:
        return None
    return np.asarray(origin, float) + t * np.asarray(direction, float)


def heading_towards(frm: tuple[float, float], to: tuple[float, float]) -> float | None:
    """The heading (deg, counter-clockwise from +x) from one floor point to another; None if
    they are within a centimetre of each other."""
    dx, dy = to[0] - frm[0], to[1] - frm[1]
    if math.hypot(dx, dy) < 0.01:
        return None
    return math.degrees(math.atan2(dy, dx))


class HandsControls:
    """The *Hands on the robot* folder, the robot's drag callbacks and the push arrow."""

    def __init__(self, ctx: PanelContext) -> None:
        self.ctx = ctx
        self.server = ctx.server
        self._arrow: Any = None
        self._dragged_at = -math.inf  # wall time of the last drag message
        self._placed: tuple[float, float] | None = None  # first click of a placing
        g = self.server.gui
        with g.add_folder("Hands on the robot", expand_by_default=False):
            g.add_markdown(
                "**Drag** the robot to push it: the grabbed point is pulled towards the "
                "pointer (an arrow shows the force, at most "
                f"{MAX_PUSH_N:.0f} N, for at most 2 s per drag). **Place**: click the "
                "floor to put the robot there, click again to set its heading."
            )
            self.place = ctx.add(g, PLACE_MODE)
            self.place_help = g.add_markdown("")
        self.place.on_update(self._on_place_mode)
        ctx.scene.on_build(self._attach)

    # -- pushing -------------------------------------------------------------------------

    def _attach(self, scene: Any) -> None:
        """Make every moving mesh of a new mjviser scene draggable (they are the robot's)."""
        names = []
        for handle in mjviser_private.moving_meshes(scene):
            handle.on_drag(self._on_drag)
            names.append(handle.name)
        self.ctx.controls.offer("drag", "robot", names)

    def offset(self) -> np.ndarray:
        """The page frame's offset from the world (the camera follows the robot)."""
        return np.asarray(self.ctx.scene.overlay.position, dtype=float)

    async def _on_drag(self, event: Any) -> None:
        # async: viser runs it on the event loop, in message order (start, updates, end).
        self._dragged_at = time.monotonic()
        if event.phase == "end":
            self.ctx.submit("push", None, client=event.client)
            self._draw(None)
            return
        offset = self.offset()
        point = np.asarray(event.start_position, float) - offset
        target = np.asarray(event.end_position, float) - offset
        force = PUSH_STIFFNESS_N_PER_M * (target - point)
        request = self.ctx.submit(
            "push", (tuple(point.tolist()), tuple(force.tolist())), client=event.client
        )
        if isinstance(request, Push) and request.point is not None and request.force is not None:
            self._draw((np.array(request.point), np.array(request.force)))

    def _draw(self, push: tuple[np.ndarray, np.ndarray] | None) -> None:
        if push is None:
            if self._arrow is not None:
                self._arrow.visible = False
            return
        point, force = push
        points = np.array([[point, point + ARROW_M_PER_N * force]], dtype=np.float32)
        if self._arrow is None:
            self._arrow = self.server.scene.add_arrows(
                ARROW_NAME,
                points,
                ARROW_COLOR,
                shaft_radius=0.006,
                head_radius=0.016,
                head_length=0.03,
            )
        else:
            self._arrow.points = points
            self._arrow.visible = True

    def publish(self, snap: Snapshot) -> None:
        """Show the push the loop applies; hide the arrow once the loop has ended it."""
        if time.monotonic() - self._dragged_at < PUSH_HOLD_S:
            return  # the drag callbacks draw it meanwhile
        self._draw(snap.body.push)

    # -- placing -------------------------------------------------------------------------

    def _on_place_mode(self, event: Any) -> None:
        scene = self.server.scene
        self._placed = None
        if self.ctx.controls.event_value(event):
            scene.on_click()(self._on_click)
            self.place_help.content = PLACE_HELP[0]
        else:
            scene.remove_click_callback(self._on_click)
            self.place_help.content = ""

    def _on_click(self, event: Any) -> None:
        offset = self.offset()
        origin = np.asarray(event.ray_origin, float)
        hit = floor_point(origin, np.asarray(event.ray_direction, float), float(offset[2]))
        if hit is None:
            return
        x, y = float(hit[0] - offset[0]), float(hit[1] - offset[1])
        if self._placed is None:
            if self.ctx.submit("place", (x, y, None), client=event.client) is not None:
                self._placed = (x, y)
                self.place_help.content = PLACE_HELP[1]
            return
        yaw = heading_towards(self._placed, (x, y))
        if yaw is None:
            return
        if self.ctx.submit("place", (None, None, yaw), client=event.client) is not None:
            self._placed = None
            self.place_help.content = PLACE_HELP[0]
