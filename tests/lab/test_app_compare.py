"""Compare side by side: a second robot in the same arena, moved by its own controller.

The robot tests run ``robot.Simulation`` (a recorded run is checked against a standalone
simulation from the same start); the page tests run the toy simulation of
``tests.support.toy_lab`` and the raw websocket client.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import pytest

import neuro
from app import Lab
from app.cli import main
from app.cli.commands import _compare_request
from app.cli.parser import build_parser
from app.sim.controls import sanitize
from app.sim.requests import (
    INPUT_NAMES,
    InvalidRequest,
    Reset,
    SetAutonomous,
    SetCompare,
    SetInput,
    SetRunning,
)
from app.testing.wsclient import ViserClient, wait_for
from tests.support.toy_lab import make_lab

PERIODS = 150  # 6 s of simulated time: the corner robot meets the walls within it


def run_rows(spool, run: int) -> dict[str, np.ndarray]:
    """The recorded rows of ``run`` by column."""
    trace = spool.last(len(spool))
    keep = np.asarray(trace["run"]) == run
    return {c: np.asarray(trace[c])[keep] for c in trace.columns}


def standalone(arena: str, controller, rows: dict[str, np.ndarray], **kw) -> np.ndarray:
    """x, y, yaw of a robot.Simulation from the arena's start, stepped with the rows' inputs
    and autonomous flags (in autonomous mode its own IR sensors overwrite I1/I2)."""
    import robot

    sim = robot.Simulation(arena=arena, controller=controller, **kw)
    out = []
    for k in range(len(rows["time_s"])):
        sim.ir_drives_inputs = bool(rows["autonomous"][k])
        sim.inputs = [float(rows[n][k]) for n in INPUT_NAMES]
        sim.step()
        out.append(sim.pose)
    return np.array(out)


def recorded_pose(rows: dict[str, np.ndarray]) -> np.ndarray:
    return np.column_stack([rows["x_m"], rows["y_m"], rows["yaw_rad"]])


@pytest.fixture
def corner_lab() -> Iterator[Lab]:
    lab = Lab(
        port=0, arena="corner", environment_map=False, compare=SetCompare("braitenberg")
    ).start()
    try:
        yield lab
    finally:
        lab.stop()


def record_autonomous_run(lab: Lab) -> int:
    """Let both robots run PERIODS periods of their first run, autonomous from the first
    periods on (each row says whether it was), and pause."""
    lab.loop.submit(SetAutonomous(True))
    assert wait_for(lambda: lab.loop.latest.clock.steps >= PERIODS, 30)
    lab.loop.submit(SetRunning(False))
    assert wait_for(lambda: not lab.loop.latest.clock.running, 5)
    return lab.loop.latest.clock.run


def angle_gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| with the yaw column (2) taken around the circle."""
    d = np.abs(a - b)
    d[:, 2] = np.abs(np.angle(np.exp(1j * (a[:, 2] - b[:, 2]))))
    return d


def test_the_second_robot_moves_by_its_own_controller(corner_lab: Lab) -> None:
    lab = corner_lab
    run = record_autonomous_run(lab)
    first = run_rows(lab.loop.spool, run)
    second = run_rows(lab.loop.compare.spool, run)
    n = min(len(first["time_s"]), len(second["time_s"]))
    assert n >= PERIODS
    first = {c: v[:n] for c, v in first.items()}
    second = {c: v[:n] for c, v in second.items()}
    # Same periods, both in autonomous mode, each with its own sensors.
    assert np.array_equal(first["time_s"], second["time_s"])
    assert np.array_equal(first["autonomous"], second["autonomous"])
    assert first["autonomous"][-PERIODS // 2 :].all()
    assert not np.array_equal(first["I1"], second["I1"])
    # Each one is a standalone simulation with its controller, from the same start.
    a = standalone("corner", neuro.make_controller("network"), first)
    b = standalone("corner", neuro.make_controller("braitenberg"), second)
    assert angle_gap(recorded_pose(first), a).max() <= 1e-9
    assert angle_gap(recorded_pose(second), b).max() <= 1e-9
    # And the two controllers take different paths (measured: about 5 cm apart after 6 s).
    gap = np.hypot(first["x_m"] - second["x_m"], first["y_m"] - second["y_m"])
    print(f"gap between the robots: {gap.max():.3f} m")
    assert lab.loop.sim.start_pose == lab.loop.compare.sim.start_pose
    assert gap[0] < 1e-3 and gap.max() > 0.02
    # The second robot's neurons are its own: the Braitenberg baseline has no hidden ones.
    assert "H1" in lab.loop.sim.trace.columns and np.isnan(second.get("H1", [np.nan])).all()


def test_the_two_robots_never_touch_and_a_trace_folder_keeps_both(tmp_path) -> None:
    """The same network on the same start drives both along the same path, through each
    other, bit for bit: in one model they would push each other apart. ``--traces DIR``
    keeps the second robot's rows in DIR/second-robot."""
    lab = Lab(
        port=0, environment_map=False, compare=SetCompare("network"), trace_dir=str(tmp_path)
    ).start()
    try:
        assert lab.loop.compare.sim.model is not lab.loop.sim.model
        assert lab.loop.compare.sim.data is not lab.loop.sim.data
        lab.loop.submit(SetInput("I2", 1.0))  # turn left: both turn, by hand
        lab.loop.submit(Reset())
        assert wait_for(lambda: lab.loop.latest.clock.run >= 1, 10)
        run = lab.loop.latest.clock.run
        assert wait_for(lambda: lab.loop.latest.clock.steps >= 50, 20)
        lab.loop.submit(SetRunning(False))
        assert wait_for(lambda: not lab.loop.latest.clock.running, 5)
        first = run_rows(lab.loop.spool, run)
        second = run_rows(lab.loop.compare.spool, run)
        n = min(len(first["x_m"]), len(second["x_m"]))
        assert n >= 50
        assert np.array_equal(recorded_pose(first)[:n], recorded_pose(second)[:n])
        assert abs(first["yaw_rad"][n - 1] - first["yaw_rad"][0]) > 0.1  # it did turn
        assert (second["I2"][:n] == 1.0).all()
    finally:
        lab.stop()
    import pandas as pd

    from app.sim.loop import SECOND_ROBOT_DIR

    for folder, rows in ((tmp_path, first), (tmp_path / SECOND_ROBOT_DIR, second)):
        csv = pd.concat(pd.read_csv(p) for p in sorted(folder.glob("trace-*.csv")))
        kept = csv[csv["run"] == run]
        assert len(kept) >= len(rows["x_m"]) >= 50
        assert np.allclose(kept["x_m"].to_numpy()[:n], rows["x_m"][:n], atol=1e-6)


# -- the page and the loop, on the toy simulation -------------------------------------------------


@pytest.fixture
def toy_lab() -> Iterator[Lab]:
    lab = make_lab(compare=SetCompare("braitenberg"))
    try:
        yield lab
    finally:
        lab.stop()


def test_manual_inputs_reach_both_and_the_status_shows_both_modes(toy_lab: Lab) -> None:
    lab = toy_lab
    assert wait_for(lambda: lab.loop.latest.compare is not None)
    lab.loop.submit(SetInput("I4", 1.0))  # close: the toy's mode follows I4
    assert wait_for(lambda: lab.loop.latest.compare.mode == "dormant", 5)
    assert lab.loop.latest.mode == "dormant"
    assert lab.loop.latest.compare.inputs[3] == 1.0
    assert wait_for(lambda: 'id="lab-compare-mode" data-mode="dormant"' in lab.gui.status.content)
    assert 'data-mode="dormant"' in lab.gui.status.content.split("lab-compare-mode")[0]
    assert "Braitenberg" in lab.gui.status.content
    lab.loop.submit(SetInput("I4", 0.0))
    lab.loop.submit(SetInput("I3", 1.0))
    assert wait_for(lambda: lab.loop.latest.compare.mode == "legged", 5)
    assert wait_for(lambda: 'id="lab-compare-mode" data-mode="legged"' in lab.gui.status.content)


def test_plots_show_the_second_robot_dashed(toy_lab: Lab) -> None:
    lab = toy_lab
    motors = next(h for h, names in lab.gui.plots if "M1" in names)

    def dashed(handle) -> list[str]:
        return [s["label"] for s in handle.series if s.get("dash")]

    assert wait_for(lambda: len(dashed(motors)) == 7, 5)
    assert dashed(motors)[0] == "M1 (2nd)"
    for handle, _ in lab.gui.plots:  # a Braitenberg robot has no hidden neurons to draw
        assert not any(label.startswith("H") for label in dashed(handle))
    assert wait_for(lambda: np.isfinite(motors.data[-1]).sum() > 5, 5)
    # The panel thread sets a plot's series and then its data: wait for both.
    assert wait_for(lambda: len(motors.data) == len(motors.series) == 1 + 7 + 7, 5)
    lab.loop.submit(SetCompare())
    assert wait_for(lambda: dashed(motors) == [], 5)
    assert wait_for(lambda: len(motors.data) == len(motors.series) == 1 + 7, 5)


def test_the_page_turns_compare_on_and_off(toy_lab: Lab) -> None:
    lab = toy_lab
    with ViserClient(lab.url) as client:
        what = client.find_gui("Compare with")
        time.sleep(0.3)
        client.set_value(what, "off")
        assert wait_for(lambda: lab.loop.latest.compare is None, 5)
        assert lab.scene is not None and wait_for(lambda: not lab.scene.ghost._visible, 5)
        assert wait_for(lambda: "lab-compare-mode" not in lab.gui.status.content, 5)
        client.set_value(what, neuro.KINDS["no-memory"])
        assert wait_for(lambda: lab.loop.latest.compare is not None, 5)
        assert lab.loop.latest.settings.compare == SetCompare("no-memory")
        assert "without" in lab.loop.latest.compare.controller_name
        assert wait_for(lambda: lab.scene.ghost._visible and lab.scene.ghost._groups, 5)
        # Values a page never offers are refused; the lab runs on as it was.
        steps = lab.loop.latest.clock.total_steps
        for uuid, value in ((what, "rocket"), (what, 3), (client.find_gui("Its wheel model"), "x")):
            client.set_value(uuid, value)
        assert wait_for(lambda: lab.loop.latest.clock.total_steps > steps + 10, 5)
        assert lab.loop.latest.settings.compare == SetCompare("no-memory")
        assert lab.loop.latest.clock.running and lab.loop.compare.active


def test_a_network_file_for_the_second_robot_and_a_bad_one(toy_lab: Lab, tmp_path) -> None:
    lab = toy_lab
    path = tmp_path / "strong.toml"
    network = neuro.make_controller("network")
    neuro.save(network, path)
    with ViserClient(lab.url) as client:
        upload = client.find_gui("Its network file (TOML)")
        time.sleep(0.3)
        client.upload(upload, "broken.toml", b"synapse = [[[")
        time.sleep(1.0)
        assert lab.loop.latest.settings.compare == SetCompare("braitenberg")
        assert lab.loop.latest.clock.running
        client.upload(upload, "strong.toml", path.read_bytes())
        assert wait_for(lambda: (lab.loop.latest.settings.compare or SetCompare()).source, 5)
        spec = lab.loop.latest.settings.compare
        assert spec.controller == "file" and spec.source == "strong.toml"
        assert wait_for(lambda: "strong.toml" in lab.gui.compare.what.value, 5)
        # The second robot runs a copy: the page's template is never stepped.
        assert wait_for(lambda: lab.loop.compare.spec is spec, 5)
        assert lab.loop.compare.sim.controller is not spec.network


def test_a_second_robot_that_diverges_starts_again_alone(toy_lab: Lab) -> None:
    lab = toy_lab
    assert wait_for(lambda: lab.loop.compare.active, 5)
    run = lab.loop.latest.clock.run
    lab.loop.compare.sim.diverge_at = 0.0  # its next period gives NaN
    assert wait_for(lambda: any(t == "Second robot reset" for t, _ in lab.loop.notices), 5)
    lab.loop.compare.sim.diverge_at = None
    steps = lab.loop.latest.clock.total_steps
    assert wait_for(lambda: lab.loop.latest.clock.total_steps > steps + 5, 5)
    assert lab.loop.latest.clock.run == run  # the first robot went on in its run
    assert lab.loop.compare.active


def test_a_branch_starts_the_second_robot_where_the_first_is(toy_lab: Lab) -> None:
    lab = toy_lab
    lab.loop.submit(SetInput("I1", 1.0))
    assert wait_for(lambda: lab.loop.latest.clock.steps >= 40, 10)
    assert lab.timeline.step(-10) is None
    assert wait_for(lambda: not lab.scene.ghost._visible, 5)  # hidden while scrubbing
    assert wait_for(lambda: "lab-compare-mode" not in lab.gui.status.content, 5)
    assert lab.timeline.branch() is None
    run = lab.loop.latest.clock.run
    assert wait_for(lambda: lab.loop.latest.clock.run > run, 5)
    snap = lab.loop.latest
    assert snap.compare is not None and snap.compare.run == snap.clock.run
    assert snap.compare.sim_time == pytest.approx(snap.clock.sim_time)


# -- requests and the command line ---------------------------------------------------------------


def test_compare_values_are_checked() -> None:
    offered = {"wheel_models": ("friction", "rollers"), "mechanics": ("lab", "paper")}
    request = sanitize("compare", ("braitenberg", "rollers", "same", None, ""), **offered)
    assert request == SetCompare("braitenberg", "rollers", None)
    assert sanitize("compare", ("off", "same", "same", None, ""), **offered) == SetCompare()
    for bad in (
        ("rocket", "same", "same", None, ""),
        ("network", "square", "same", None, ""),
        ("network", "same", "steam", None, ""),
        ("file", "same", "same", None, ""),
        ("network",),
        None,
    ):
        with pytest.raises(InvalidRequest):
            sanitize("compare", bad, **offered)
    with pytest.raises(ValueError, match="second robot"):
        Lab(port=0, compare=SetCompare("network", wheels="square"))
    with pytest.raises(ValueError, match="unknown controller"):
        Lab(port=0, compare=SetCompare("rocket"))


def test_serve_compare_flags(tmp_path) -> None:
    parser = build_parser()
    args = parser.parse_args(["serve", "--compare", "braitenberg"])
    assert _compare_request(args) == SetCompare("braitenberg")
    args = parser.parse_args(["serve", "--compare", "no-memory", "--compare-wheels", "rollers"])
    assert _compare_request(args) == SetCompare("no-memory", "rollers")
    args = parser.parse_args(["serve", "--compare-mechanics", "paper"])
    assert _compare_request(args) == SetCompare("network", None, "paper")
    assert _compare_request(parser.parse_args(["serve"])) is None
    path = tmp_path / "mine.toml"
    neuro.save(neuro.make_controller("network"), path)
    request = _compare_request(parser.parse_args(["serve", "--compare", str(path)]))
    assert request.controller == "file" and request.source == "mine.toml"
    assert request.network.neurons == neuro.make_controller("network").neurons


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--compare", "rocket"], "unknown controller 'rocket'"),
        (["--compare", "missing.toml"], "missing.toml: cannot read it"),
        (["--compare", "BAD"], "bad.toml: not valid TOML"),
        (["--compare-wheels", "square"], "unknown wheel model 'square'"),
        (["--compare-mechanics", "steam"], "unknown mechanics 'steam'"),
    ],
)
def test_serve_refuses_bad_compare_values(argv, expected, tmp_path, capsys) -> None:
    if "BAD" in argv:
        bad = tmp_path / "bad.toml"
        bad.write_text("synapse = [[[")
        argv = [str(bad) if a == "BAD" else a for a in argv]
    with pytest.raises(SystemExit) as exit_:
        main(["serve", "--port", "0", *argv])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith("trisphere serve: error: ") and expected in err


def test_serve_starts_comparing() -> None:
    from app.testing.wsclient import ServedLab

    args = ("--compare", "braitenberg", "--arena", "corner")
    with ServedLab(args) as served, ViserClient(served.url) as client:
        client.find_gui("Compare with", timeout=30)
        assert wait_for(
            lambda: any(
                "lab-compare-mode" in str(m.get("updates", {}).get("content", ""))
                for m in list(client.messages)
            ),
            15,
        )


@pytest.mark.timing
def test_real_time_holds_with_two_robots(corner_lab: Lab) -> None:
    lab = corner_lab
    lab.loop.submit(SetAutonomous(True))
    time.sleep(2.0)
    sim0, wall0 = lab.loop.latest.clock.sim_time, time.perf_counter()
    time.sleep(8.0)
    rtf = (lab.loop.latest.clock.sim_time - sim0) / (time.perf_counter() - wall0)
    assert rtf > 0.9  # measured 1.00 with a page open (scripts/bench_compare.py: 60 s)
