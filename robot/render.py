"""Videos of recorded runs, drawn headless by MuJoCo's own renderer.

:func:`render` plays a :class:`~robot.Trace` with state (a Parquet file) back on the model it
was recorded on (:meth:`Simulation.from_trace <robot.Simulation.from_trace>`, checked by
:meth:`~robot.Simulation.restore`), draws every frame with MuJoCo's OpenGL renderer in an
offscreen EGL or OSMesa context (no window, no display, no GPU needed: Mesa renders in
software), adds the body's trail and the IR rays to the scene, and encodes H.264 with PyAV
(the ``render`` extra). Frames that fall between two recorded rows interpolate the joint
positions (``mj_differentiatePos``), so slow motion and frame rates above the 25 Hz control
rate move smoothly; the IR rays are cast at the drawn pose, as the lab draws them.

:func:`frames` yields the same pictures as arrays, for a notebook or another encoder.

Example:
    >>> import robot, robot.render                       # doctest: +SKIP
    >>> trace = robot.Trace.load("run.parquet")          # doctest: +SKIP
    >>> robot.render.render(trace, "run.mp4", camera="top", speed=2.0)   # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
from collections.abc import Iterator
from fractions import Fraction
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from robot import mapping
from robot.arenas import ground_height
from robot.model import build_spec
from robot.offscreen import RenderError as RenderError  # the error of every render call
from robot.offscreen import _Offscreen, gl_backend
from robot.outputs import replacing, same_file
from robot.sensors import ir_rays
from robot.simulation import STATE_SPEC, Simulation
from robot.trace import Trace

CAMERAS = ("follow", "top", "side")
"""Named views: ``follow`` tracks the body from above at a fixed bearing (it does not turn
with the robot); ``top`` looks straight down on the whole path (+x to the right, +y up);
``side`` looks at the whole path from its -y side, a little from above."""
#: (azimuth deg, elevation deg, distance m or None = fit the path) of each named view.
VIEWS: dict[str, tuple[float, float, float | None]] = {
    "follow": (135.0, -28.0, 1.6),
    "top": (90.0, -90.0, None),
    "side": (90.0, -25.0, None),
}
#: Height the cameras look at above the ground (m): about the body's centre when standing.
LOOK_HEIGHT_M = 0.12
#: Free space kept around the path by the fitted views (m): what the IR sensors could see.
VIEW_MARGIN_M = 0.6

FPS_RANGE = (1.0, 120.0)
SPEED_RANGE = (0.01, 100.0)
#: Width and height (pixels); H.264 in 4:2:0 needs both even.
SIZE_RANGE = (16, 4096)
FORMATS = {".mp4": "mp4", ".mov": "mov", ".mkv": "matroska"}
"""Video files by extension, all holding H.264."""
#: x264's constant quality (0 lossless .. 51; 18 looks like the source) and speed preset.
CRF = 18
PRESET = "veryfast"

TRAIL_RADIUS_M = 0.006
TRAIL_LIFT_M = 0.004  # above the ground, so the floor does not hide it
TRAIL_SPACING_M = 0.01
#: Segments drawn at most: a long run's trail is thinned evenly to this many.
TRAIL_MAX_SEGMENTS = 2000
TRAIL_RGBA = (0.16, 0.43, 0.86, 1.0)
RAY_RADIUS_M = 0.004
#: IR ray colours: far (proximity 0) to touching (proximity 1), and nothing in range.
RAY_FAR_RGBA = (1.0, 0.85, 0.1, 1.0)
RAY_NEAR_RGBA = (0.9, 0.08, 0.05, 1.0)
RAY_FREE_RGBA = (0.6, 0.6, 0.6, 0.6)
SKY_RGB = (0.72, 0.82, 0.93)  # at the zenith, fading to white at the horizon


@dataclasses.dataclass(frozen=True)
class Rendered:
    """What :func:`render` wrote."""

    path: Path
    frames: int
    width: int
    height: int
    fps: float
    backend: str  # "egl" or "osmesa"
    wall_s: float  # wall-clock time of drawing and encoding

    @property
    def seconds(self) -> float:
        """Length of the video (s)."""
        return self.frames / self.fps

    @property
    def frames_per_s(self) -> float:
        """Frames drawn and encoded per wall-clock second."""
        return self.frames / self.wall_s if self.wall_s > 0 else math.inf


# ------------------------------------------------------------------ OpenGL backend


# ------------------------------------------------------------------ timing and views
def frame_times(
    first: float, last: float, period: float, fps: float, speed: float,
    start: float | None = None, end: float | None = None,
) -> np.ndarray:  # fmt: skip
    """Simulated time (s) each frame shows, for rows at ``first`` .. ``last`` (the end of each
    control ``period``): the video covers ``start`` .. ``end`` (default: the run, from
    ``first - period``) in ``(end - start) / speed`` seconds, one frame per ``speed / fps``
    simulated seconds, each showing the end of its interval (at 25 fps and speed 1: one
    frame per row). Times outside the rows are held at the nearest row.

    Raises:
        RenderError: the interval is empty or lies outside the rows.
    """
    begin = first - period if start is None else float(start)
    stop = last if end is None else float(end)
    span = f"the run covers {_s(first - period)} .. {_s(last)} s"
    if not (math.isfinite(begin) and math.isfinite(stop)):
        raise RenderError("start and end must be finite numbers of seconds")
    if begin >= last:
        raise RenderError(f"start {_s(begin)} s is at or after the end of the run ({span})")
    if stop <= first - period:
        raise RenderError(f"end {_s(stop)} s is at or before the start of the run ({span})")
    if stop <= begin:
        raise RenderError(f"end ({_s(stop)} s) must come after start ({_s(begin)} s)")
    begin, stop = max(begin, first - period), min(stop, last)
    step = speed / fps
    n = max(1, round((stop - begin) / step))
    times: np.ndarray = np.clip(begin + step * np.arange(1, n + 1), first, last)
    return times


def _s(seconds: float) -> str:
    return f"{round(seconds, 6):g}"


def fit_distance(
    points: np.ndarray, lookat: np.ndarray, azimuth: float, elevation: float, fovy: float,
    aspect: float,
) -> float:  # fmt: skip
    """Camera distance (m) from ``lookat`` at which every one of ``points`` (n, 3) is in view
    of a camera at ``azimuth`` and ``elevation`` (deg, MuJoCo's free camera) with vertical
    field of view ``fovy`` (deg) and width / height ``aspect``."""
    az, el = math.radians(azimuth), math.radians(elevation)
    forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    right = np.array([math.sin(az), -math.cos(az), 0.0])
    up = np.cross(right, forward)
    rel = np.asarray(points, dtype=float) - lookat
    ty = math.tan(math.radians(fovy) / 2)
    tx = ty * aspect
    # A point at depth (distance + rel . forward) is in view while |rel . right| fits in it.
    need = np.maximum(np.abs(rel @ right) / tx, np.abs(rel @ up) / ty) - rel @ forward
    return float(max(need.max(), 0.1))


# ------------------------------------------------------------------ checks
def _check(v: Video) -> None:
    fps, width, height, camera, speed = v.fps, v.width, v.height, v.camera, v.speed
    distance, azimuth, elevation = v.distance, v.azimuth, v.elevation
    lo, hi = FPS_RANGE
    if not (isinstance(fps, int | float) and math.isfinite(fps) and lo <= fps <= hi):
        raise RenderError(f"fps must be a number of frames per second in {lo:g}..{hi:g}: {fps}")
    lo, hi = SPEED_RANGE
    if not (math.isfinite(speed) and lo <= speed <= hi):
        raise RenderError(f"speed must be in {lo:g}..{hi:g} (1 = real time): {speed}")
    lo_px, hi_px = SIZE_RANGE
    for name, value in (("width", width), ("height", height)):
        if not isinstance(value, int) or not lo_px <= value <= hi_px or value % 2:
            raise RenderError(
                f"{name} must be an even number of pixels in {lo_px}..{hi_px}: {value}"
            )
    if camera not in CAMERAS:
        raise RenderError(f"unknown camera {camera!r}; choose from {', '.join(CAMERAS)}")
    if distance is not None and not (math.isfinite(distance) and distance > 0):
        raise RenderError(f"distance must be a positive number of metres: {distance}")
    for name, angle in (("azimuth", azimuth), ("elevation", elevation)):
        if angle is not None and not math.isfinite(angle):
            raise RenderError(f"{name} must be a finite number of degrees: {angle}")


def _out_path(out: str | os.PathLike[str], force: bool = False) -> Path:
    """The video's path, or :class:`RenderError`: a name of another format, a folder, no
    folder to write into, or a file that exists (unless ``force``)."""
    path = Path(out)
    if path.suffix.lower() not in FORMATS:
        raise RenderError(
            f"{path}: the video's name must end in {', '.join(FORMATS)} (H.264 video)"
        )
    if path.is_dir():
        raise RenderError(f"{path} is a folder; name the video file")
    parent = path.parent
    if not parent.is_dir():
        raise RenderError(f"{path}: no folder {parent} to write into")
    if not os.access(parent, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise RenderError(f"{path}: not writable here")
    if path.exists() and not force:
        raise RenderError(f"{path} exists; give --force (force=True) to replace it")
    return path


def _one_run(trace: Trace, run: int | None, name: str) -> Trace:
    if len(trace) == 0:
        raise RenderError(f"{name} has no rows")
    runs = trace["run"].astype(int)
    values = sorted(set(runs.tolist()))
    chosen = values[-1] if run is None else int(run)
    if chosen not in values:
        held = ", ".join(map(str, values))
        raise RenderError(f"{name} has no run {chosen}; it holds runs {held}")
    rows = np.flatnonzero(runs == chosen)
    if rows[-1] - rows[0] + 1 != len(rows):
        raise RenderError(f"{name}: the rows of run {chosen} are not one block")
    part = trace.copy(int(rows[0]), int(rows[-1]) + 1)
    if len(part) > 1 and not np.all(np.diff(part["time_s"]) > 0):
        raise RenderError(f"{name}: the times of run {chosen} do not increase row by row")
    return part


def _simulation(trace: Trace, name: str) -> Simulation:
    if trace.state_size == 0:
        raise RenderError(
            f"{name} has no simulation state (a CSV keeps only the table; the arena, wheels "
            "and robot a video needs are in the Parquet file: robot.Trace.to_parquet)"
        )
    meta = trace.meta
    try:
        sim = Simulation.from_trace(trace, record=False)
    except ValueError as exc:
        raise RenderError(f"{name}: {' '.join(str(exc).split())}") from None
    recorded = (meta.get("model") or {}).get("fingerprint")
    if recorded != sim.fingerprint:
        raise RenderError(
            f"{name} was recorded on another model than this version builds for its arena "
            f"{sim.arena!r}, wheels {sim.wheels!r} and mechanics {sim.mechanics!r} (model "
            f"{recorded}, here {sim.fingerprint}); render it with trisphere-lab "
            f"{meta.get('package', '(its version)')}"
        )
    try:
        sim.restore(trace, 0)  # also refuses a controller of other neurons
    except ValueError as exc:
        raise RenderError(f"{name}: {' '.join(str(exc).split())}") from None
    return sim


# ------------------------------------------------------------------ frames
def _video_model(sim: Simulation) -> mujoco.MjModel:
    """The simulation's model again, with a sky: the physics model has none, and MuJoCo
    draws black behind the floor's horizon without one."""
    spec, _ = build_spec(sim.params, sim.wheels, sim.arena, sim.arena_config)
    spec.add_texture(name="video_sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=SKY_RGB, rgb2=(1, 1, 1),
                     width=256, height=256)  # fmt: skip
    model = spec.compile()
    same = ("nq", "nv", "nbody", "ngeom", "nsite", "nsensordata")
    if any(getattr(model, n) != getattr(sim.model, n) for n in same):  # pragma: no cover
        raise RenderError("the video's model differs from the simulation's")
    return model


class _Scene:
    """The video's model, the rows' joint positions, and what is drawn over MuJoCo's scene."""

    def __init__(self, trace: Trace, sim: Simulation) -> None:
        self.params, self.arena, self.arena_config = sim.params, sim.arena, sim.arena_config
        k = mujoco.mj_stateSize(sim.model, STATE_SPEC)
        self.qpos = np.empty((len(trace), sim.model.nq))
        for i, state in enumerate(trace.state):
            mujoco.mj_setState(sim.model, sim.data, state[:k], STATE_SPEC)
            self.qpos[i] = sim.data.qpos
        self.model = m = _video_model(sim)
        self.data = mujoco.MjData(m)
        self.times = trace["time_s"].copy()
        self.modes = trace["mode"]
        xy = trace.values("x_m", "y_m")
        self.path = np.column_stack([xy, trace["z_m"]])
        # Trail vertices: rows at least `spacing` apart along the path, thinned evenly so that
        # a long run stays within TRAIL_MAX_SEGMENTS.
        length = float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum()) if len(xy) > 1 else 0
        spacing = max(TRAIL_SPACING_M, length / TRAIL_MAX_SEGMENTS)
        keep, last = [0], xy[0]
        for i in range(1, len(xy)):
            if np.linalg.norm(xy[i] - last) >= spacing:
                keep.append(i)
                last = xy[i]
        self.trail_rows = np.array(keep)
        arena, cfg = self.arena, self.arena_config
        self.trail_points = np.array(
            [[x, y, ground_height(arena, x, y, cfg) + TRAIL_LIFT_M] for x, y in xy[keep]]
        )
        self._qvel = np.zeros(m.nv)

    def pose_at(self, t: float) -> int:
        """Put the model at simulated time ``t`` (joint positions interpolated between the
        rows around it) and compute its kinematics and sensors; returns the row at or before
        ``t``."""
        m, d = self.model, self.data
        i = int(np.searchsorted(self.times, t, side="right")) - 1
        i = min(max(i, 0), len(self.times) - 1)
        d.qpos[:] = self.qpos[i]
        if i + 1 < len(self.times) and t > self.times[i]:
            a = (t - self.times[i]) / (self.times[i + 1] - self.times[i])
            mujoco.mj_differentiatePos(m, self._qvel, 1.0, self.qpos[i], self.qpos[i + 1])
            mujoco.mj_integratePos(m, d.qpos, self._qvel, a)
        mujoco.mj_forward(m, d)
        return i

    def add_trail(self, scene: mujoco.MjvScene, row: int, body: np.ndarray) -> None:
        upto = int(np.searchsorted(self.trail_rows, row, side="right"))
        pts = self.trail_points[:upto]
        x, y = float(body[0]), float(body[1])
        here = [x, y, ground_height(self.arena, x, y, self.arena_config) + TRAIL_LIFT_M]
        pts = np.vstack([pts, here])
        rgba = np.array(TRAIL_RGBA, dtype=np.float32)
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            if not _add_connector(scene, a, b, TRAIL_RADIUS_M, rgba):
                return

    def add_rays(self, scene: mujoco.MjvScene) -> None:
        m, d, p = self.model, self.data, self.params
        _, origins, ends, dist = ir_rays(m, d)
        prox = mapping.proximity(dist, p)
        far, near = np.array(RAY_FAR_RGBA), np.array(RAY_NEAR_RGBA)
        for origin, end, dd, pp in zip(origins, ends, dist, prox, strict=True):
            ray = end - origin
            length = float(np.linalg.norm(ray))
            # Beyond ir_range the controller senses nothing: draw the ray that far only.
            if dd < 0 or pp <= 0.0:
                rgba = np.array(RAY_FREE_RGBA)
                end = origin + ray * (min(length, p.ir_range) / max(length, 1e-9))
            else:
                rgba = far + pp * (near - far)
            _add_connector(scene, origin, end, RAY_RADIUS_M, rgba.astype(np.float32))


def _add_connector(
    scene: mujoco.MjvScene, a: np.ndarray, b: np.ndarray, radius: float, rgba: np.ndarray
) -> bool:
    if scene.ngeom >= scene.maxgeom:
        return False
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3),
                        np.eye(3).ravel(), rgba)  # fmt: skip
    mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, radius, np.asarray(a, float),
                         np.asarray(b, float))  # fmt: skip
    g.category = mujoco.mjtCatBit.mjCAT_DECOR
    scene.ngeom += 1
    return True


@dataclasses.dataclass(frozen=True)
class Video:
    """What a video shows and how; the keyword arguments of :func:`render` and
    :func:`frames`, which document them."""

    fps: float = 25.0
    width: int = 1280
    height: int = 720
    camera: str = "follow"
    azimuth: float | None = None
    elevation: float | None = None
    distance: float | None = None
    start: float | None = None
    end: float | None = None
    speed: float = 1.0
    rays: bool = True
    trail: bool = True
    label: bool = True
    run: int | None = None

    def check(self) -> None:
        """Raises RenderError for an option out of its range."""
        _check(self)


@dataclasses.dataclass(frozen=True)
class _Plan:
    """A checked video: the run's rows, its simulation and the time of every frame."""

    video: Video
    trace: Trace
    sim: Simulation
    times: np.ndarray


def _plan(trace: Trace, video: Video, name: str) -> _Plan:
    video.check()
    part = _one_run(trace, video.run, name)
    sim = _simulation(part, name)
    t = part["time_s"]
    period = 1.0 / sim.control_hz
    times = frame_times(float(t[0]), float(t[-1]), period, video.fps, video.speed,
                        video.start, video.end)  # fmt: skip
    return _Plan(video, part, sim, times)


def _camera(plan: _Plan, scene: _Scene) -> mujoco.MjvCamera:
    v = plan.video
    az, el, dist = VIEWS[v.camera]
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.azimuth = az if v.azimuth is None else float(v.azimuth)
    cam.elevation = el if v.elevation is None else float(v.elevation)
    if v.distance is not None:
        cam.distance = float(v.distance)
    elif dist is not None:
        cam.distance = dist
    if v.camera == "follow":
        return cam  # lookat follows the body, frame by frame
    # One still camera on everything the video shows: the path in it, with a margin.
    shown = (scene.times >= plan.times[0] - 1e-9) & (scene.times <= plan.times[-1] + 1e-9)
    path = scene.path[shown] if shown.any() else scene.path
    lo, hi = path.min(axis=0) - VIEW_MARGIN_M, path.max(axis=0) + VIEW_MARGIN_M
    centre = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, LOOK_HEIGHT_M])
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (0.0, 0.3)])  # fmt: skip
    cam.lookat[:] = centre
    if v.distance is None:
        fovy = float(scene.model.vis.global_.fovy)
        cam.distance = fit_distance(corners, centre, cam.azimuth, cam.elevation, fovy,
                                    v.width / v.height)  # fmt: skip
    return cam


def _draw(plan: _Plan, backend: str) -> Iterator[np.ndarray]:
    v = plan.video
    scene = _Scene(plan.trace, plan.sim)
    m, d = scene.model, scene.data
    body = m.body("body").id
    cam = _camera(plan, scene)
    option = mujoco.MjvOption()
    option.sitegroup[:] = 0  # the sensor sites are drawn as the rays instead
    extra = (TRAIL_MAX_SEGMENTS + 2 if v.trail else 0) + 8
    mjv_scene = mujoco.MjvScene(m, maxgeom=m.ngeom + 2 * m.nbody + extra)
    gl = _Offscreen(m, v.width, v.height, backend)
    pace = "" if v.speed == 1 else f"   x{v.speed:g}"
    try:
        for t in plan.times:
            row = scene.pose_at(float(t))
            pos = d.xpos[body]
            if v.camera == "follow":
                x, y = float(pos[0]), float(pos[1])
                ground = ground_height(scene.arena, x, y, scene.arena_config)
                cam.lookat[:] = (x, y, ground + LOOK_HEIGHT_M)
            mujoco.mjv_updateScene(m, d, option, None, cam, mujoco.mjtCatBit.mjCAT_ALL,
                                   mjv_scene)  # fmt: skip
            if v.trail:
                scene.add_trail(mjv_scene, row, pos)
            if v.rays:
                scene.add_rays(mjv_scene)
            label = (f"{t:7.2f} s{pace}", str(scene.modes[row])) if v.label else None
            yield gl.draw(mjv_scene, label)
    finally:
        gl.close()


def frames(trace: Trace, *, name: str = "the trace", **options: Any) -> Iterator[np.ndarray]:
    """The frames :func:`render` encodes, as RGB arrays (height, width, 3) of uint8, top row
    first; ``options`` as there. The trace and the options are checked (:class:`RenderError`)
    before this returns, the frames drawn as they are asked for."""
    plan = _plan(trace, _video(options), name)
    return _draw(plan, gl_backend())


def _video(options: dict[str, Any]) -> Video:
    try:
        return Video(**options)
    except TypeError as exc:
        raise RenderError(" ".join(str(exc).split())) from None


def render(
    trace: Trace,
    out: str | os.PathLike[str],
    *,
    fps: float = 25.0,
    width: int = 1280,
    height: int = 720,
    camera: str = "follow",
    azimuth: float | None = None,
    elevation: float | None = None,
    distance: float | None = None,
    start: float | None = None,
    end: float | None = None,
    speed: float = 1.0,
    rays: bool = True,
    trail: bool = True,
    label: bool = True,
    run: int | None = None,
    progress: bool = False,
    name: str = "the trace",
    force: bool = False,
) -> Rendered:
    """Render a recorded run to an H.264 video file (``.mp4``, ``.mov`` or ``.mkv``).

    Args:
        trace: a trace with state (:meth:`robot.Trace.load` of a Parquet file).
        out: the video file; written whole or not at all (a partial file is removed).
        fps: frames per second of the video, 1..120; 25 with ``speed`` 1 is one frame per
            recorded row.
        width, height: pixels, even, 16..4096.
        camera: one of :data:`CAMERAS`; ``azimuth``, ``elevation`` (deg) and ``distance`` (m)
            replace the view's own (the still views fit their distance to the path).
        start, end: simulated seconds of the run to show (default: all of it).
        speed: simulated seconds per video second, 0.01..100 (0.25: slow motion).
        rays: draw the IR rays, from each sensor to what it sees, yellow (far) to red (near),
            grey where nothing is in range.
        trail: draw the body's path since the run began.
        label: write the simulated time and the mode in the top left corner.
        run: which run of a trace holding several (the ``run`` column); default the last.
        progress: a progress bar on stderr.
        name: how messages name the trace (:func:`render_file`: its path).
        force: replace ``out`` if it exists (else that is a :class:`RenderError`).

    Raises:
        RenderError: a bad option, a trace without state or of another model, a file that
            cannot be written, no offscreen OpenGL or no PyAV here. Nothing is written then.
    """
    video = Video(fps, width, height, camera, azimuth, elevation, distance, start, end, speed,
                  rays, trail, label, run)  # fmt: skip
    path = _out_path(out, force)
    plan = _plan(trace, video, name)
    try:
        import av
    except ImportError:
        raise RenderError("writing video needs PyAV: pip install 'trisphere-lab[render]'") from None
    backend = gl_backend()
    t0 = time.perf_counter()
    # Beside the video, so that the finished file takes its name in one rename; created by
    # the encoder, so that it gets the usual permissions.
    with replacing(path) as tmp:
        _encode(av, plan, backend, tmp, FORMATS[path.suffix.lower()], video, progress)
    return Rendered(path, len(plan.times), width, height, float(fps), backend,
                    time.perf_counter() - t0)  # fmt: skip


def _encode(
    av: Any, plan: _Plan, backend: str, tmp: Path, fmt: str, video: Video, progress: bool
) -> None:
    """Draw every frame of ``plan`` and encode it into ``tmp`` (H.264, ``fmt`` container)."""
    bar: Any = None
    try:
        with av.open(str(tmp), mode="w", format=fmt) as container:
            rate = Fraction(video.fps).limit_denominator(1001)
            stream = container.add_stream("libx264", rate=rate)
            stream.width, stream.height = video.width, video.height
            stream.pix_fmt = "yuv420p"
            stream.options = {"crf": str(CRF), "preset": PRESET}
            if progress:
                from tqdm.auto import tqdm

                bar = tqdm(total=len(plan.times), unit="frame", file=sys.stderr)
            for k, image in enumerate(_draw(plan, backend)):
                frame = av.VideoFrame.from_ndarray(image, format="rgb24")
                frame.pts = k
                container.mux(stream.encode(frame))
                if bar is not None:
                    bar.update(1)
            container.mux(stream.encode(None))
    finally:
        if bar is not None:
            bar.close()


def render_file(
    path: str | os.PathLike[str], out: str | os.PathLike[str], **options: Any
) -> Rendered:
    """:func:`render` of the trace in ``path`` (a Parquet file written by
    :meth:`robot.Trace.to_parquet`); every problem with the file is a :class:`RenderError`."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise RenderError(f"{path}: no such file")
    if same_file(path, out):  # even with force: the video would destroy its own run
        raise RenderError(f"{out} is the run to draw; name the video another file")
    _out_path(out, bool(options.get("force")))  # before the file is read: found at once
    try:
        trace = Trace.load(path)
    except ValueError as exc:
        raise RenderError(" ".join(str(exc).split())) from None
    except OSError as exc:
        raise RenderError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if trace.state_size == 0:
        raise RenderError(
            f"{path}: a CSV keeps only the table, not the simulation state and the arena a "
            "video is drawn from; render the run's Parquet file (robot.Trace.to_parquet)"
        )
    return render(trace, out, name=path, **options)
