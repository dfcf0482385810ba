"""Arena editing in the lab: obstacles added, moved, resized and deleted through the page
change the model (the IR sensors see a placed box at its distance), the corner angle slider,
arena files saved and loaded, and what a page would never send refused with the lab untouched.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterator

import pytest

from app import Lab
from app.sim.requests import SetRunning
from app.testing.wsclient import ViserClient, wait_for
from robot import arena_file
from robot.arenas import ArenaConfig, Obstacle


@pytest.fixture
def robot_lab() -> Iterator[Lab]:
    lab = Lab(port=0, environment_map=False).start()
    try:
        yield lab
    finally:
        lab.stop()


def _config(lab: Lab) -> ArenaConfig | None:
    return lab.loop.latest.settings.arena_config


def _ir(face_x: float, robot_x: float) -> float:
    r = math.sqrt(0.15**2 - 0.02**2) - 0.004
    return (face_x - robot_x - r * math.cos(math.radians(15))) / math.cos(math.radians(15))


def test_obstacles_added_moved_resized_and_deleted_from_the_page(robot_lab: Lab) -> None:
    lab = robot_lab
    lab.loop.submit(SetRunning(False))
    with ViserClient(lab.url) as page:
        page.send({"type": "GuiUpdateMessage", "uuid": page.find_gui("Add box"),
                   "updates": {"value": True}})  # fmt: skip
        assert wait_for(lambda: _config(lab) is not None and len(_config(lab).obstacles) == 1, 5)
        x0 = float(lab.loop.latest.body.qpos[0])
        for label, value in (("x (m)", 0.6), ("y (m)", 0.0), ("Length / diameter (m)", 0.1),
                             ("Width (m)", 1.0), ("Yaw (deg)", 0.0)):  # fmt: skip
            page.set_value(page.find_gui(label), value)
            time.sleep(0.3)  # one field after the other, as a person types them
        want = Obstacle("box", (0.6, 0.0), (0.1, 1.0, 0.3), 0.0)
        assert wait_for(lambda: _config(lab).obstacles == (want,), 6), (
            _config(lab),
            lab.gate.counts,
        )
        time.sleep(0.1)
        snap = lab.loop.latest
        assert snap.body.model.geom("placed_0").size == pytest.approx([0.05, 0.5, 0.15])
        assert float(snap.body.qpos[0]) == pytest.approx(x0, abs=1e-6)  # the robot kept its place
        expected = _ir(0.55, float(snap.body.qpos[0]))
        assert snap.ir.distance == pytest.approx([expected, expected], abs=2e-3)
        page.send({"type": "GuiUpdateMessage", "uuid": page.find_gui("Delete obstacle"),
                   "updates": {"value": True}})  # fmt: skip
        assert wait_for(lambda: _config(lab).obstacles == (), 6)
        time.sleep(0.1)
        assert list(lab.loop.latest.ir.distance) == [-1.0, -1.0]


def test_the_corner_angle_slider_rebuilds_the_corner(robot_lab: Lab) -> None:
    lab = robot_lab
    lab.gui.simulation.arena.value = "corner"
    assert wait_for(lambda: lab.loop.latest.settings.arena == "corner", 5)
    with ViserClient(lab.url) as page:
        page.set_value(page.find_gui("Corner angle (deg)"), 60.0)
        assert wait_for(lambda: _config(lab) is not None and _config(lab).corner_angle_deg == 60, 5)
    quat = lab.loop.latest.body.model.geom("wall_corner_left").quat
    assert math.degrees(2 * math.atan2(quat[3], quat[0])) == pytest.approx(30.0, abs=0.01)


def test_an_arena_file_round_trips_and_a_bad_one_changes_nothing(lab: Lab) -> None:
    cfg = ArenaConfig(
        corner_angle_deg=70.0, obstacles=(Obstacle("cylinder", (1, 1), (0.2, 0.2, 0.3)),)
    )
    text = arena_file.dumps("corner", cfg)
    assert arena_file.loads(text) == ("corner", cfg)
    for bad in (text.replace('"version": 1', '"version": 2'), "{", text.replace("corner", "moon")):
        with pytest.raises(ValueError):
            arena_file.loads(bad)
    with ViserClient(lab.url) as page:
        button = page.find_gui("Upload arena (JSON)")
        page.upload(button, "arena.json", text.encode())
        assert wait_for(
            lambda: _config(lab) == cfg and lab.loop.latest.settings.arena == "corner", 6
        )
        before = lab.loop.latest.settings
        bad = json.loads(text)
        bad["config"]["obstacles"] = [bad["config"]["obstacles"][0]] * 10_000
        for name, content in (
            ("many.json", json.dumps(bad).encode()[: arena_file.MAX_BYTES - 1] + b"}"),
            ("nan.json", text.replace("70.0", "NaN").encode()),
        ):
            page.clear()
            page.upload(button, name, content)

            def refused() -> bool:
                with page._lock:
                    return any(m.get("type") == "NotificationShowMessage"
                               and m["props"]["title"] == "Arena file refused"
                               for m in page.messages)  # fmt: skip

            assert wait_for(refused, 5), name
        time.sleep(1.2)
        assert lab.loop.latest.settings == before


def test_ten_thousand_boxes_or_nan_are_refused_by_robot_and_page(lab: Lab) -> None:
    with pytest.raises(ValueError, match="at most"):
        ArenaConfig(obstacles=(Obstacle(),) * 10_000)
    with ViserClient(lab.url) as page:
        page.set_value(page.find_gui("Corner angle (deg)"), math.nan)
        page.set_value(page.find_gui("x (m)"), 1e300)
        time.sleep(0.5)
    assert _config(lab) is None  # nothing was rebuilt
    assert lab.gate.counts.get("Corner angle (deg)", 0) + lab.gate.counts.get("x (m)", 0) >= 1


def test_an_obstacle_put_onto_the_robot_moves_the_robot_to_the_start_not_into_the_air(
    robot_lab: Lab,
) -> None:
    """A rebuilt arena keeps the robot where it stands; with a box placed over it, MuJoCo used
    to throw it out (0.31 m up). The robot starts again at the arena's start instead."""
    from app.sim.requests import SetArena

    lab = robot_lab
    start = [float(v) for v in lab.loop.latest.body.qpos[:2]]

    def away() -> float:
        q = lab.loop.latest.body.qpos
        return math.hypot(float(q[0]) - start[0], float(q[1]) - start[1])

    # It drove off, far enough for the box over it to leave the start free (with the start
    # inside the box too, the arena is refused: the next test).
    assert wait_for(lambda: away() > 0.6, 20.0)
    x, y = (float(v) for v in lab.loop.latest.body.qpos[:2])
    start_z = float(lab.loop.latest.body.qpos[2])
    box = Obstacle("box", (x, y), (0.4, 0.4, 0.3), 0.0)
    lab.loop.submit(SetArena(ArenaConfig(obstacles=(box,))))
    assert wait_for(lambda: _config(lab) is not None and _config(lab).obstacles == (box,), 10)
    heights = []
    for _ in range(40):
        heights.append(float(lab.loop.latest.body.qpos[2]))
        print("Q", [round(float(v), 3) for v in lab.loop.latest.body.qpos[:3]])
        time.sleep(0.025)
    assert max(heights) - start_z < 0.05, max(heights)  # not thrown
    qpos = lab.loop.latest.body.qpos
    assert math.hypot(qpos[0] - x, qpos[1] - y) > 0.15  # no longer inside the box
    assert lab.loop.latest.mode != "tipped"


@pytest.mark.parametrize(
    ("arena", "config"),
    [
        ("corner", {"obstacle_count": 1500, "obstacle_field_half_size": 1000}),
        ("corner", {"obstacle_count": -1, "obstacle_field_half_size": 60}),
        ("corner", {"obstacle_count": 1.5, "obstacle_field_half_size": 60}),
        ("corner", {"room_half_size": 1e300}),
        ("corner", {"ramp_angle_deg": 1e308}),
    ],
    ids=["1500-obstacles", "minus-one", "one-and-a-half", "huge-room", "steep-ramp"],
)
def test_an_arena_bomb_from_a_page_is_refused_at_once_and_changes_nothing(
    lab: Lab, arena: str, config: dict
) -> None:
    """Every field of the config is checked whatever the arena (the toy lab offers the corner;
    the robot's obstacles arena once took 35 s to refuse 1500 obstacles, or never finished)."""
    text = json.dumps({"format": "trisphere-arena", "version": 1, "arena": arena,
                       "config": config})  # fmt: skip
    before = lab.loop.latest.settings
    with ViserClient(lab.url) as page:
        page.upload(page.find_gui("Upload arena (JSON)"), "bomb.json", text.encode())

        def refused() -> list[str]:
            with page._lock:
                return [m["props"]["body"] for m in page.messages
                        if m.get("type") == "NotificationShowMessage"
                        and m["props"]["title"] == "Arena file refused"]  # fmt: skip

        assert wait_for(refused, 5)
        (body,) = refused()
        assert body.startswith("bomb.json: ") and "\n" not in body
    time.sleep(1.2)  # a rebuild would have begun by now
    assert lab.loop.latest.settings == before


def test_a_rebuilt_arena_keeps_the_damage_and_what_was_learned(robot_lab: Lab) -> None:
    """The robot of a rebuilt arena is the same robot: a broken wheel stays broken (its model,
    the page's state, the trace's damage events), learning stays on at its rate."""
    from app.sim.requests import Rebuild, SetDamage, SetLearning

    lab = robot_lab
    lab.loop.submit(SetDamage("M4", "dead"))
    lab.loop.submit(SetDamage("IR2", "stuck"))
    lab.loop.submit(SetLearning(True, 0.5))
    assert wait_for(lambda: lab.loop.latest.damage.damages.get("M4") == ("dead", None), 10)
    old = lab.loop.sim
    lab.loop.submit(Rebuild(arena="corner"))
    assert wait_for(
        lambda: lab.loop.sim is not old and lab.loop.latest.settings.arena == "corner", 15
    )
    sim = lab.loop.sim
    assert sim.damages == {"M4": ("dead", None), "IR2": ("stuck", None)}
    assert sim.body.active["IR2"].value == old.body.active["IR2"].value
    j = sim.model.joint("wheel_left").id
    assert sim.model.jnt_actfrcrange[j].tolist() == [0.0, 0.0]
    assert sim.learning.on and sim.learning.rate == 0.5
    assert [e["part"] for e in sim.trace.meta["damage"]] == ["M4", "IR2"]
    assert wait_for(lambda: lab.loop.latest.damage.damages.get("M4") == ("dead", None), 10)


def test_a_reset_with_an_obstacle_on_the_start_pose_does_not_throw_the_robot(
    robot_lab: Lab,
) -> None:
    """A pillar on the arena's start pose: a Reset is refused in one line and the robot stays
    where it drives. Before, the robot was put into the pillar, and MuJoCo threw it 2.9 m across
    the floor within 1.5 s. A box over both the robot and the start is not applied."""
    from app.sim.requests import Reset, SetArena

    lab = robot_lab
    start = [float(v) for v in lab.loop.latest.body.qpos[:3]]

    def away() -> float:
        q = lab.loop.latest.body.qpos
        return math.hypot(float(q[0]) - start[0], float(q[1]) - start[1])

    assert wait_for(lambda: away() > 0.6, 20.0)  # it drove off, clear of the pillar below
    pillar = Obstacle("box", (start[0], start[1]), (0.2, 0.2, 0.3), 0.0)
    lab.loop.submit(SetArena(ArenaConfig(obstacles=(pillar,))))
    assert wait_for(lambda: _config(lab) is not None and _config(lab).obstacles == (pillar,), 10)
    time.sleep(0.3)
    seen = len(lab.loop.notices)
    before = [float(v) for v in lab.loop.latest.body.qpos[:3]]
    lab.loop.submit(Reset())
    path = []
    for _ in range(60):
        path.append([float(v) for v in lab.loop.latest.body.qpos[:3]])
        time.sleep(0.025)
    moved = max(math.hypot(q[0] - before[0], q[1] - before[1]) for q in path)
    assert moved < 0.5, moved  # it drives on (about 0.25 m in 1.5 s); thrown: 2.9 m
    assert max(q[2] for q in path) - start[2] < 0.05
    assert lab.loop.latest.mode != "tipped"
    said = [body for _, body in list(lab.loop.notices)[seen:]]
    assert any("start" in body for body in said) and all("\n" not in b for b in said), said
    # A box over the robot and the start at once: the arena is refused, the robot untouched.
    q = lab.loop.latest.body.qpos
    x, y = float(q[0]), float(q[1])
    cover = Obstacle("box", ((x + start[0]) / 2, (y + start[1]) / 2),
                     (abs(x - start[0]) + 0.6, 0.6, 0.3), 0.0)  # fmt: skip
    seen = len(lab.loop.notices)
    lab.loop.submit(SetArena(ArenaConfig(obstacles=(cover,))))
    assert wait_for(lambda: len(lab.loop.notices) > seen, 10)
    time.sleep(0.3)
    assert _config(lab).obstacles == (pillar,)
    q = lab.loop.latest.body.qpos
    assert math.hypot(float(q[0]) - x, float(q[1]) - y) < 0.5
    assert float(q[2]) - start[2] < 0.05
    said = [body for _, body in list(lab.loop.notices)[seen:]]
    assert any("left as it was" in b for b in said) and all("\n" not in b for b in said), said


def test_two_pages_uploading_at_once_each_read_their_own_file(monkeypatch) -> None:
    """viser keeps one value per upload button for every page; two uploads that finish before
    either page's callback reads it must still each be read as the page's own. The callbacks
    wait for each other here, so both uploads have finished before either reads."""
    import threading

    from app.ui.arena_editor import ArenaEditor

    both = threading.Barrier(2, timeout=10.0)
    real = ArenaEditor._on_upload

    def waiting(self, event):  # both uploads are in before either is read
        both.wait()
        real(self, event)

    monkeypatch.setattr(ArenaEditor, "_on_upload", waiting)
    lab = Lab(port=0, environment_map=False).start()
    try:
        with ViserClient(lab.url) as a, ViserClient(lab.url) as b:
            pages = {"a": a, "b": b}
            buttons = {k: p.find_gui("Upload arena (JSON)", timeout=30) for k, p in pages.items()}
            time.sleep(0.3)
            sent = [
                threading.Thread(target=p.upload, args=(buttons[k], f"{k}.json", b"{not json"))
                for k, p in pages.items()
            ]
            for thread in sent:
                thread.start()
            for thread in sent:
                thread.join()

            def said(page: ViserClient) -> list[str]:
                with page._lock:
                    return [m["props"]["body"] for m in page.messages
                            if m.get("type") == "NotificationShowMessage"]  # fmt: skip

            assert wait_for(lambda: all(said(p) for p in pages.values()), 10)
            for k, page in pages.items():
                assert [n.split(":")[0] for n in said(page)] == [f"{k}.json"], said(page)
    finally:
        lab.stop()
