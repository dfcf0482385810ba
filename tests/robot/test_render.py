"""`trisphere render` and robot.render: a saved run becomes a video of the right length and size,
with the robot moving, its IR rays and its trail drawn; bad input is one line and exit 2."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import av
import numpy as np
import pytest

import neuro
import robot
from app import cli
from robot import offscreen, render

SECONDS = 4.0  # the saved run
SMALL = {"width": 96, "height": 64}  # enough pixels to count frames and see motion


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    """4 s of driving forward at the corner's vertex from 1 m (0.7 m of trail): the IR sensors
    end up seeing the walls."""
    sim = robot.Simulation(arena="corner", seed=3, ir_drives_inputs=False)
    sim.inputs = [-1, -1, 0, 0, 0]
    sim.run(SECONDS)
    path = tmp_path_factory.mktemp("render") / "run.parquet"
    sim.trace.to_parquet(path)
    return path


@pytest.fixture(scope="module")
def trace(run_file):
    return robot.Trace.load(run_file)


def read_video(path):
    """(frames as RGB arrays, the stream's width, height, frame rate, frame count)."""
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        meta = (stream.width, stream.height, float(stream.average_rate), stream.frames)
        images = [f.to_ndarray(format="rgb24") for f in container.decode(stream)]
    return images, *meta


# ---------------------------------------------------------------- the video
@pytest.mark.parametrize(("fps", "speed"), [(25, 1.0), (10, 1.0), (25, 4.0), (40, 2.0)])
def test_video_has_the_runs_length_and_size(run_file, tmp_path, fps, speed):
    out = tmp_path / "run.mp4"
    done = render.render_file(run_file, out, fps=fps, speed=speed, **SMALL)
    images, width, height, rate, count = read_video(out)
    expected = round(SECONDS / speed * fps)
    assert len(images) == expected == done.frames == count
    assert (width, height, rate) == (96, 64, fps)
    assert images[0].shape == (64, 96, 3)
    assert done.seconds == pytest.approx(SECONDS / speed)


def test_cli_writes_a_video_from_a_window_of_the_run(run_file, tmp_path, capsys):
    out = tmp_path / "part.mp4"
    args = ["render", str(run_file), "--out", str(out), "--width", "64", "--height", "48",
            "--start", "0.5", "--end", "1.5", "--fps", "20", "--camera", "top",
            "--quiet"]  # fmt: skip
    assert cli.main(args) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    assert captured.out.startswith(f"video: {out} (20 frames, 64x48, 1.00 s at 20 fps")
    images, width, height, _, _ = read_video(out)
    assert len(images) == 20 and (width, height) == (64, 48)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["part.mp4"]  # no partial file left


def test_frames_change_as_the_robot_moves(trace):
    x, y = trace["x_m"], trace["y_m"]
    assert math.hypot(x[-1] - x[0], y[-1] - y[0]) > 0.5  # the robot did move
    # A still camera and no time label: only the robot (and what it draws) changes.
    images = list(render.frames(trace, camera="top", label=False, width=160, height=120,
                                end=2.0))  # fmt: skip
    steps = [np.abs(a.astype(int) - b).sum() for a, b in zip(images[:-1], images[1:], strict=True)]
    assert min(steps) > 0  # every frame shows a new pose
    # Between the recorded rows (slow motion) the pose is interpolated, not held.
    slow = list(render.frames(trace, camera="top", label=False, width=160, height=120,
                              start=1.0, end=1.2, speed=0.25))  # fmt: skip
    assert len(slow) == 20
    assert all(np.any(a != b) for a, b in zip(slow[:-1], slow[1:], strict=True))


def last_frame(trace, **options):
    # At 3 s the walls are 0.3-0.4 m ahead: long rays, coloured by proximity.
    options = {
        "camera": "top",
        "label": False,
        "width": 320,
        "height": 240,
        "start": 2.96,
        "end": 3.0,
        **options,
    }
    return list(render.frames(trace, **options))[-1].astype(int)


def test_rays_and_trail_are_drawn(trace):
    bare = last_frame(trace, rays=False, trail=False)
    assert np.array_equal(bare, last_frame(trace, rays=False, trail=False))  # deterministic
    for what, colour in (("rays", "warm"), ("trail", "blue")):
        drawn = last_frame(trace, **{"rays": what == "rays", "trail": what == "trail"})
        changed = np.abs(drawn - bare).sum(axis=2) > 60
        assert changed.sum() > 20, what
        r, _, b = drawn[changed].mean(axis=0)
        # Rays seeing a wall are yellow to red; the trail is blue.
        assert (r > b + 60) if colour == "warm" else (b > r + 60), (what, r, b)


def test_the_rays_see_the_walls_at_3_s(trace):
    # So that the rays of the test above are coloured by proximity, not the grey of no hit.
    row = int(np.argmin(np.abs(trace["time_s"] - 3.0)))
    assert trace["ir_left_p"][row] > 0.2 and trace["ir_right_p"][row] > 0.2


# ---------------------------------------------------------------- timing and views
def test_frame_times_one_frame_per_row_at_the_control_rate():
    rows = np.arange(1, 51) * 0.04
    times = render.frame_times(rows[0], rows[-1], 0.04, 25.0, 1.0)
    np.testing.assert_allclose(times, rows)
    times = render.frame_times(rows[0], rows[-1], 0.04, 50.0, 1.0)
    assert len(times) == 100 and times[0] == rows[0] and times[-1] == pytest.approx(rows[-1])
    times = render.frame_times(rows[0], rows[-1], 0.04, 25.0, 0.5, start=1.0, end=1.4)
    assert len(times) == 20
    np.testing.assert_allclose(times[[0, -1]], [1.02, 1.4])
    for start, end in ((3.0, None), (None, -1.0), (1.0, 0.5), (math.nan, None)):
        with pytest.raises(render.RenderError):
            render.frame_times(rows[0], rows[-1], 0.04, 25.0, 1.0, start, end)


@pytest.mark.parametrize(("azimuth", "elevation", "aspect"), [(90, -90, 16 / 9), (30, -25, 1.0)])
def test_fitted_distance_shows_every_point_and_no_more(azimuth, elevation, aspect):
    rng = np.random.default_rng(0)
    points = rng.uniform(-1.0, 1.0, (40, 3)) * [2.0, 0.7, 0.2]
    lookat, fovy = np.zeros(3), 45.0
    d = render.fit_distance(points, lookat, azimuth, elevation, fovy, aspect)
    az, el = math.radians(azimuth), math.radians(elevation)
    forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    eye = lookat - d * forward
    right = np.array([math.sin(az), -math.cos(az), 0.0])
    up = np.cross(right, forward)
    rel = points - eye
    depth = rel @ forward
    ty = math.tan(math.radians(fovy) / 2)
    # Where each point falls on the image, -1 .. 1 across and up.
    u, v = (rel @ right) / (depth * ty * aspect), (rel @ up) / (depth * ty)
    edge = np.maximum(np.abs(u), np.abs(v))
    assert edge.max() == pytest.approx(1.0, abs=1e-9)  # in view, and the farthest at the edge


# ---------------------------------------------------------------- the run it shows
def test_simulation_from_trace_goes_on_as_the_recorded_run(trace):
    for row in (10, 30):
        sim = robot.Simulation.from_trace(trace)
        sim.restore(trace, row)
        sim.run(0.4)
        np.testing.assert_allclose(
            sim.trace.values("x_m", "y_m", "yaw_rad")[-10:],
            trace.values("x_m", "y_m", "yaw_rad")[row + 1 : row + 11],
            atol=1e-9,
        )


def test_simulation_from_trace_rebuilds_a_braitenberg_run(tmp_path):
    sim = robot.Simulation(arena="corner", controller=neuro.Braitenberg(gain=2.5, bias=0.5))
    sim.ir_drives_inputs = True
    sim.run(0.4)
    back = robot.Simulation.from_trace(sim.trace)
    assert back.controller.kind == "braitenberg"
    assert (back.controller.gain, back.controller.bias) == (2.5, 0.5)
    back.restore(sim.trace, 4)
    assert back.pose == pytest.approx(tuple(sim.trace.values("x_m", "y_m", "yaw_rad")[4]))


def test_a_trace_of_several_runs_renders_the_chosen_one(trace):
    first, second = trace.copy(0, 25), trace.copy(25, 40)  # 1.0 s and 0.6 s
    data = np.vstack([first.values(*first.columns), second.values(*second.columns)])
    data[25:, first.index["run"]] = 1
    both = robot.Trace.from_arrays(
        trace.neurons, data, np.vstack([first.state, second.state]), trace.meta
    )
    assert len(list(render.frames(both, **SMALL))) == 15  # the last run by default
    assert len(list(render.frames(both, run=0, **SMALL))) == 25
    with pytest.raises(render.RenderError, match="no run 7"):
        render.frames(both, run=7)


def test_import_robot_stays_free_of_video_and_opengl():
    code = (
        "import sys, robot, robot.render; "
        "print(sorted(m for m in ('av', 'OpenGL', 'tqdm') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# ---------------------------------------------------------------- bad input
def damaged(tmp_path, run_file, kind):
    """A file of one kind of bad input, in ``tmp_path``."""
    if kind == "missing":
        return tmp_path / "nothing.parquet"
    path = tmp_path / f"{kind}.{'csv' if kind == 'csv' else 'parquet'}"
    if kind == "corrupt":
        path.write_bytes(run_file.read_bytes()[:3000])
    elif kind == "csv":
        robot.Trace.load(run_file).to_csv(path)
    elif kind in ("other model", "unknown arena"):
        trace = robot.Trace.load(run_file)
        if kind == "other model":
            trace.meta["model"]["fingerprint"] = "0123456789abcdef"
        else:
            trace.meta["arena"] = "moon"
        trace.to_parquet(path)
    elif kind == "newer":
        import pyarrow.parquet as pq

        table = pq.read_table(run_file)
        meta = dict(table.schema.metadata)
        fields = json.loads(meta[b"trisphere"])
        fields["format"] += 1
        meta[b"trisphere"] = json.dumps(fields).encode()
        pq.write_table(table.replace_schema_metadata(meta), path)
    elif kind in ("nan state", "too long", "arena bomb"):
        trace = robot.Trace.load(run_file)
        if kind == "nan state":
            trace._state[5, 0] = np.nan
        elif kind == "arena bomb":
            trace.meta["arena_config"]["ramp_angle_deg"] = 1e308
        else:
            rows = robot.trace.MAX_ROWS + 1
            trace = robot.Trace.from_arrays(
                trace.neurons,
                np.resize(trace._data[: len(trace)], (rows, len(trace.columns))),
                np.resize(trace.state, (rows, trace.state_size)),
                trace.meta,
            )
        trace.to_parquet(path)
    return path


BAD_FILES = [
    ("missing", "no such file"),
    ("corrupt", "not a readable Parquet file"),
    ("csv", "a CSV keeps only the table"),
    ("newer", "is newer than this version reads"),
    ("other model", "was recorded on another model"),
    ("unknown arena", "cannot be rebuilt by this version"),
    ("nan state", "not finite"),
    ("too long", "at most 30000 rows"),
    ("arena bomb", "ramp angle must be in 0..45"),
]
BAD_OPTIONS = [
    (["--fps", "0"], "fps must be"),
    (["--fps", "121"], "fps must be"),
    (["--fps", "nan"], "fps must be"),
    (["--fps", "fast"], "not a number: 'fast'"),
    (["--width", "wide"], "not an integer: 'wide'"),
    (["--width", "95"], "width must be an even number"),
    (["--height", "8"], "height must be an even number"),
    (["--speed", "0"], "speed must be"),
    (["--camera", "drone"], "unknown camera"),
    (["--start", "5"], "after the end of the run"),
    (["--start", "1.5", "--end", "1"], "must come after start"),
    (["--distance", "-1"], "distance must be"),
    (["--run", "3"], "no run 3"),
]


def run_bad(tmp_path, capsys, args):
    try:
        code = cli.main(["render", *args, "--quiet"])
    except SystemExit as exit_:
        code = exit_.code
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    return code, lines, err


@pytest.mark.parametrize(("kind", "message"), BAD_FILES)
def test_a_bad_file_is_one_line_and_exit_2(run_file, tmp_path, capsys, kind, message):
    path = damaged(tmp_path, run_file, kind)
    before = sorted(p.name for p in tmp_path.iterdir())
    code, lines, err = run_bad(tmp_path, capsys, [str(path), "--out", str(tmp_path / "x.mp4")])
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("trisphere: error: "), err
    assert message in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written


@pytest.mark.parametrize(("options", "message"), BAD_OPTIONS)
def test_a_bad_option_is_one_line_and_exit_2(run_file, tmp_path, capsys, options, message):
    out = tmp_path / "x.mp4"
    code, lines, err = run_bad(tmp_path, capsys, [str(run_file), "--out", str(out), *options])
    assert code == 2, err
    assert len(lines) == 1 and message in lines[0], err
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize(
    ("out", "message"),
    [("no-such-folder/x.mp4", "no folder"), ("x.avi", "must end in .mp4"),
     ("folder.mp4", "is a folder")],
)  # fmt: skip
def test_an_unwritable_out_is_one_line_and_exit_2(run_file, tmp_path, capsys, out, message):
    (tmp_path / "folder.mp4").mkdir()
    code, lines, err = run_bad(tmp_path, capsys, [str(run_file), "--out", str(tmp_path / out)])
    assert code == 2, err
    assert len(lines) == 1 and message in lines[0], err
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["folder.mp4"]  # nothing written


def test_an_existing_video_is_kept_unless_forced(run_file, tmp_path, capsys):
    out = tmp_path / "existing.mp4"
    out.write_bytes(b"the user's video")
    code, lines, err = run_bad(tmp_path, capsys, [str(run_file), "--out", str(out)])
    assert code == 2, err
    assert len(lines) == 1 and "exists" in lines[0] and "--force" in lines[0], err
    assert out.read_bytes() == b"the user's video"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["existing.mp4"]
    args = ["render", str(run_file), "--out", str(out), "--force", "--quiet", "--end", "0.4",
            "--width", "64", "--height", "48"]  # fmt: skip
    assert cli.main(args) == 0
    assert len(read_video(out)[0]) == 10


def test_the_video_never_replaces_the_run_it_is_drawn_from(run_file, tmp_path, capsys):
    """``render trace.mp4 --out trace.mp4`` once turned a 157 kB trace into a 17 kB video."""
    path = tmp_path / "trace.mp4"
    path.write_bytes(run_file.read_bytes())
    (tmp_path / "link.mp4").symlink_to(path)
    for out in (path, tmp_path / "." / "trace.mp4", tmp_path / "link.mp4"):
        code, lines, err = run_bad(tmp_path, capsys, [str(path), "--out", str(out), "--force"])
        assert code == 2, err
        assert len(lines) == 1 and "is the run" in lines[0], err
    assert path.read_bytes() == run_file.read_bytes()


def test_no_offscreen_opengl_names_the_debian_package(run_file, tmp_path, capsys, monkeypatch):
    def none_here():
        return offscreen.choose_backend(lambda backend: False, {})

    monkeypatch.setattr(render, "gl_backend", none_here)
    code, lines, err = run_bad(tmp_path, capsys, [str(run_file), "--out", str(tmp_path / "x.mp4")])
    assert code == 2, err
    assert len(lines) == 1 and "apt-get install libegl1" in lines[0], err
    assert not any(tmp_path.iterdir())


def test_egl_is_chosen_first_and_an_osmesa_the_user_asks_for_is_never_replaced():
    """EGL when it works, else OSMesa; MUJOCO_GL=osmesa is kept (or refused naming libosmesa6),
    PYOPENGL_PLATFORM=glx is refused, and MUJOCO_GL=glfw (not offscreen) is passed over for EGL."""
    assert offscreen.choose_backend(lambda b: True, {}) == "egl"
    assert offscreen.choose_backend(lambda b: b == "osmesa", {}) == "osmesa"
    assert offscreen.choose_backend(lambda b: True, {"MUJOCO_GL": "osmesa"}) == "osmesa"
    # A backend the user asked for is not silently replaced by another.
    with pytest.raises(render.RenderError, match="MUJOCO_GL=osmesa.*libosmesa6"):
        offscreen.choose_backend(lambda b: b == "egl", {"MUJOCO_GL": "osmesa"})
    with pytest.raises(render.RenderError, match="PYOPENGL_PLATFORM=glx"):
        offscreen.choose_backend(lambda b: True, {"PYOPENGL_PLATFORM": "glx"})
    assert offscreen.choose_backend(lambda b: True, {"MUJOCO_GL": "glfw"}) == "egl"


def test_this_machine_has_an_offscreen_backend():
    # CI installs EGL (lab.sh); a machine without it fails here with the package to install.
    assert offscreen.gl_backend() in offscreen.BACKENDS
