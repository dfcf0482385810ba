"""The 3D scene: the MuJoCo model through mjviser, plus IR rays, a trail and camera follow.

The publisher runs on its own thread and reads only the loop's snapshots. The controller runs
at 25 Hz, slower than the scene's 30+ Hz; so that motion looks smooth, the scene shows body
poses interpolated between the last two snapshots, one control period behind the simulation.
"""

from __future__ import annotations

import copy
import logging
import time
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np
import viser
from mjviser import ViserMujocoScene

from app.deps import mjviser_private
from app.scene import mesh_detail
from app.scene.ghost import Ghost
from app.scene.poses import (
    TRAIL_MAX_POINTS,
    TRAIL_PUSH_HZ,
    TRAIL_SPACING_M,
    interpolate_poses,
    interpolation_alpha,
    quat_to_mat,
    robot_body,
)
from app.scene.trail import TrailDrawing
from app.sim import pacing
from app.sim.loop import SimulationLoop
from app.sim.state import Snapshot
from app.sim.worker import Worker
from app.web import compact

log = logging.getLogger(__name__)

SCENE_HZ = 62.0  # a 60 Hz display gets a new pose every frame (2 Hz margin for timer jitter)
TRAIL_COLOR = (40, 110, 220)
IR_HIT_COLOR = (230, 40, 40)
IR_FREE_COLOR = (160, 160, 160)
DAMAGE_COLOR = (235, 30, 30)
DAMAGE_MARK_M = 0.035  # radius of the sphere that marks a damaged part
#: The body each damaged motor is marked at (robot.model's names); the IR sensors at their ray.
DAMAGE_BODY = {"M1": "leg_rear", "M2": "wheel_rear", "M3": "leg_right", "M4": "wheel_left",
               "M5": "leg_left", "M6": "wheel_right", "M7": "lid"}  # fmt: skip


class ScenePublisher(Worker):
    """Pushes the robot's pose, IR rays and trail to every browser at SCENE_HZ."""

    thread_name = "trisphere-scene"

    def __init__(
        self,
        server: viser.ViserServer,
        loop: SimulationLoop,
        *,
        hz: float = SCENE_HZ,
        environment_map: bool = True,
        shadows: bool = True,
        timeline: Any = None,
    ) -> None:
        """``timeline``: an ``app.sim.timeline.Timeline``; while it shows a recorded row, so does
        the scene (with the trail up to that row)."""
        super().__init__()
        self.server = server
        self.loop = loop
        self.timeline = timeline
        self._past_trail: Any = None  # key of the recorded trail shown, None: the live one
        self.hz = hz
        self.environment_map = environment_map
        self.follow = True  # written by a GUI callback, read here: a plain flag is enough
        self.show_rays = True
        self.show_trail = True
        self.shadows = shadows  # written by a GUI callback, applied on this thread
        self._shadows_applied: bool | None = None
        self.detailed = False  # meshes whole (a GUI callback); else app.scene.mesh_detail's budget
        self._detail: list[tuple[Any, mesh_detail.Lod]] = []  # (moving mesh, its budget level)
        self._detailed_applied: bool | None = None
        self.frames = pacing.RateMeter()  # scene updates pushed per second
        self._scene: ViserMujocoScene | None = None
        self._generation = -1
        self._body = 0
        self._prev: Snapshot | None = None
        self._cur: Snapshot | None = None
        self._last_pushed: tuple[int, float, bool, bool, bool] | None = None
        self._trail: list[np.ndarray] = []
        self._trail_run = -1
        self._trail_gen = -1
        self._trail_dirty = False
        self._trail_throttle = pacing.Throttle(TRAIL_PUSH_HZ)
        self.overlay = server.scene.add_frame("/lab", show_axes=False)
        self._rays: viser.LineSegmentsHandle | None = None
        self._damage_marks: dict[str, Any] = {}  # part -> its red sphere
        self._trail_first = 0  # number (since the run began) of the first point in _trail
        self._trail_drawing = TrailDrawing(
            server, "/lab/trail", TRAIL_COLOR, visible=self.show_trail
        )
        self.ghost = Ghost(server)  # the second robot, when the lab compares two
        # Called with every new mjviser scene (the page's hands and arena editor use its meshes).
        self._build_hooks: list[Callable[[ViserMujocoScene], None]] = []
        self._build(loop.latest)

    def _main(self) -> None:
        throttle = pacing.Throttle(self.hz)
        while not self._stop.is_set():
            now = time.perf_counter()
            if throttle.due(now):
                try:
                    self.update(now)
                except Exception:
                    log.exception("scene update failed")
            self._stop.wait(max(throttle.wait_time(time.perf_counter()), 0.001))

    def _build(self, snap: Snapshot) -> None:
        if self._scene is not None:
            mjviser_private.dispose(self._scene)
        # mjviser adjusts the model's visual scales in place; give it its own copy.
        model = copy.copy(snap.body.model)
        self._scene = ViserMujocoScene(self.server, model, num_envs=1)
        self._body = robot_body(model)
        self._scene._tracked_body_id = self._body
        self._detail = [
            (handle, mesh_detail.glb_level_of_detail(handle))
            for handle in mjviser_private.moving_meshes(self._scene)
        ]
        self._apply_detail()
        if not self.environment_map:
            self.server.scene.configure_environment_map(None)
        self._shadows_applied = None
        self._generation = snap.clock.generation
        self._prev = self._cur = snap
        self._last_pushed = None
        for hook in self._build_hooks:
            hook(self._scene)

    def _apply_detail(self) -> None:
        """The moving meshes whole, or at app.scene.mesh_detail's triangle budget."""
        detailed = self.detailed
        for handle, lod in self._detail:
            handle.lod = "off" if detailed else lod
        self.ghost.detailed(detailed)
        self._detailed_applied = detailed

    def on_build(self, hook: Callable[[ViserMujocoScene], None]) -> None:
        """Call ``hook`` with the current mjviser scene now and with every rebuilt one."""
        self._build_hooks.append(hook)
        if self._scene is not None:
            hook(self._scene)

    def update(self, now: float) -> bool:
        """Push one frame if anything changed; returns whether it pushed."""
        snap = self.timeline.snapshot() if self.timeline is not None else None
        snap = snap or self.loop.latest
        if snap.clock.generation != self._generation:
            self._build(snap)
        if self.shadows != self._shadows_applied:
            # Shadows cost a second render pass per frame: about 3x under software WebGL.
            self.server.scene.configure_default_lights(True, cast_shadow=self.shadows)
            self._shadows_applied = self.shadows
        if self.detailed != self._detailed_applied:
            self._apply_detail()
        if self._cur is None or snap.clock.seq != self._cur.clock.seq:
            self._prev, self._cur = self._cur, snap
        assert self._cur is not None and self._scene is not None
        prev = self._prev if self._prev is not None else self._cur
        cur = self._cur
        moving = cur.clock.running and prev.clock.run == cur.clock.run
        alpha = (
            interpolation_alpha(now, cur.clock.wall_time, cur.clock.dt, cur.clock.speed)
            if moving
            else 1.0
        )
        key = (cur.clock.seq, round(alpha, 3), self.follow, self.show_rays, self.show_trail)
        if key == self._last_pushed:
            return False
        self._last_pushed = key
        if moving and prev.body.xpos.shape == cur.body.xpos.shape:
            xpos, xquat = interpolate_poses(
                prev.body.xpos, prev.body.xquat, cur.body.xpos, cur.body.xquat, alpha
            )
            ir0, ir1 = prev.ir.origin, prev.ir.end
            if ir0.shape == cur.ir.origin.shape:
                a = alpha
                ir0 = (1 - a) * ir0 + a * cur.ir.origin
                ir1 = (1 - a) * prev.ir.end + a * cur.ir.end
            else:
                ir0, ir1 = cur.ir.origin, cur.ir.end
        else:
            xpos, xquat = cur.body.xpos, cur.body.xquat
            ir0, ir1 = cur.ir.origin, cur.ir.end

        scene = self._scene
        scene.camera_tracking_enabled = self.follow
        offset = -xpos[self._body] if self.follow else np.zeros(3)
        with self.server.atomic():
            xpos = compact.quantised(xpos, compact.POSITION_STEP_M)
            xquat = compact.quantised(xquat, compact.QUAT_STEP)
            scene.update_from_arrays(xpos[None], quat_to_mat(xquat)[None])
            self.overlay.position = offset
            self._update_rays(ir0, ir1, cur.ir.distance)
            self._update_damage(cur, xpos, ir0)
            self._update_trail(cur, xpos[self._body], now)
            self.ghost.update(prev, cur, alpha, moving, self.show_trail, now)
        self.frames.add(now)
        return True

    def _update_damage(self, snap: Snapshot, xpos: np.ndarray, ir_origin: np.ndarray) -> None:
        """A red sphere on every damaged part (``snap.damage``), none on a healthy robot."""
        marks = self._damage_marks
        state = snap.damage
        broken = set(state.damages) if state is not None else set()
        model = snap.body.model
        for part in broken | set(marks):
            pos = None
            if part in broken and part in DAMAGE_BODY:
                bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, DAMAGE_BODY[part])
                pos = xpos[bid] if 0 <= bid < len(xpos) else None
            elif part in broken and part in ("IR1", "IR2"):
                k = 0 if part == "IR1" else 1
                pos = ir_origin[k] if k < len(ir_origin) else None
            handle = marks.get(part)
            if pos is None:
                if handle is not None:
                    handle.visible = False
                continue
            if handle is None:
                handle = marks[part] = self.server.scene.add_icosphere(
                    f"/lab/damage/{part}", radius=DAMAGE_MARK_M, color=DAMAGE_COLOR, opacity=0.6
                )
            handle.position = tuple(float(v) for v in pos)
            handle.visible = True

    def _update_rays(self, origin: np.ndarray, end: np.ndarray, distance: np.ndarray) -> None:
        if len(origin) == 0:
            return
        points = np.stack([origin, end], axis=1).astype(np.float32)
        colors = np.array(
            [IR_HIT_COLOR if d >= 0 else IR_FREE_COLOR for d in distance], dtype=np.uint8
        )
        colors = np.repeat(colors[:, None, :], 2, axis=1)
        if self._rays is None or self._rays.points.shape != points.shape:
            if self._rays is not None:
                self._rays.remove()
            self._rays = self.server.scene.add_line_segments(
                "/lab/ir_rays", points, colors, thickness=2.0, thickness_units="screen"
            )
        else:
            self._rays.points = points
            self._rays.colors = colors
        self._rays.visible = self.show_rays

    def _update_trail(self, snap: Snapshot, robot_pos: np.ndarray, now: float) -> None:
        past = self.timeline.trail() if self.timeline is not None else None
        key = None if past is None else past[0]
        if key != self._past_trail:
            self._past_trail = key
            self._trail_dirty = True
        self._trail_drawing.visible = self.show_trail
        if past is not None:
            if self._trail_dirty and self._trail_throttle.due(now):
                self._trail_dirty = False
                self._trail_drawing.show(past[1], 0, key=("past", key))
            return
        if snap.clock.run != self._trail_run or snap.clock.generation != self._trail_gen:
            self._trail = []
            self._trail_first = 0
            self._trail_run = snap.clock.run
            self._trail_gen = snap.clock.generation
            self._trail_dirty = True
        p = np.array([robot_pos[0], robot_pos[1], 0.002])
        if not self._trail or np.linalg.norm(p - self._trail[-1]) >= TRAIL_SPACING_M:
            self._trail.append(p)
            drop = len(self._trail) - TRAIL_MAX_POINTS
            if drop > 0:
                del self._trail[:drop]
                self._trail_first += drop
            self._trail_dirty = True
        if not (self._trail_dirty and self._trail_throttle.due(now)):
            return
        self._trail_dirty = False
        self._trail_drawing.show(
            np.array(self._trail, dtype=np.float32).reshape(-1, 3),
            self._trail_first,
            key=("live", self._trail_run, self._trail_gen),
        )
