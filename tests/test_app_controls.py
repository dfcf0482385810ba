"""The I3/I4/I5 switches, the hotkeys and the plots the user chooses, through the lab's Python
API and a websocket client that sends what a page sends.

The lab runs the toy simulation of ``test_app_fixtures``.
"""

from __future__ import annotations

import logging
import time

import pytest

from app import Lab
from app.keys import COMMANDS, HOLD_REPEAT_S, Hold, hotkey_table
from app.requests import SetAutonomous, SetInput
from app.switches import ANALOG_LABEL, SWITCHES
from app.timeline_gui import COMMANDS as TIMELINE_COMMANDS
from app.wsclient import ViserClient, wait_for


def no_traceback(caplog: pytest.LogCaptureFixture, capfd: pytest.CaptureFixture[str]) -> bool:
    out, err = capfd.readouterr()
    text = out + err + caplog.text
    return "Traceback" not in text and "Task exception" not in text


# -- switches ------------------------------------------------------------------------------------


def test_a_switch_sets_its_input_to_one_or_zero(lab: Lab) -> None:
    with ViserClient(lab.url) as client:
        i3 = client.find_gui(SWITCHES["I3"][0])
        time.sleep(0.3)
        client.set_value(i3, True)
        assert wait_for(lambda: lab.loop.latest.inputs[2] == 1.0)
        assert wait_for(lambda: lab.loop.latest.mode == "legged")
        assert lab.gui.inputs["I3"].value == 1.0  # the hidden slider follows
        client.set_value(i3, False)
        assert wait_for(lambda: lab.loop.latest.inputs[2] == 0.0)
        assert wait_for(lambda: lab.loop.latest.mode == "wheeled")
        i5 = client.find_gui(SWITCHES["I5"][0])
        client.set_value(i5, True)
        assert wait_for(lambda: lab.loop.latest.inputs[4] == 1.0)


def test_the_sliders_of_switched_inputs_take_nothing_from_a_page_unless_analog(lab: Lab) -> None:
    with ViserClient(lab.url) as client:
        slider = client.find_gui(lab.gui.inputs["I3"].label)
        box = client.find_gui(SWITCHES["I3"][0])
        time.sleep(0.3)
        client.set_value(slider, 0.3)
        time.sleep(0.4)
        assert lab.loop.latest.inputs[2] == 0.0
        client.set_value(client.find_gui(ANALOG_LABEL), True)
        assert wait_for(lambda: not lab.gui.inputs["I3"].disabled)
        assert lab.gui.inputs["I3"].visible and not lab.gui.switches.boxes["I3"].visible
        client.set_value(slider, 0.3)
        assert wait_for(lambda: lab.loop.latest.inputs[2] == pytest.approx(0.3))
        client.set_value(box, True)  # the hidden switch is refused in analog mode
        time.sleep(0.4)
        assert lab.loop.latest.inputs[2] == pytest.approx(0.3)
        # Still disabled after the panel's next status push (it re-derives the states).
        time.sleep(2.5 / 5.0)
        assert lab.gui.switches.boxes["I3"].disabled and not lab.gui.inputs["I3"].disabled


def test_values_a_page_would_never_send_to_a_switch_are_refused(
    lab: Lab, caplog: pytest.LogCaptureFixture, capfd: pytest.CaptureFixture[str]
) -> None:
    caplog.set_level(logging.WARNING)
    with ViserClient(lab.url) as client:
        i4 = client.find_gui(SWITCHES["I4"][0])
        analog = client.find_gui(ANALOG_LABEL)
        time.sleep(0.3)
        for bad in ("true", 1, 1.0, 0.7, None, [True], {"v": True}, float("nan")):
            client.set_value(i4, bad)
            client.set_value(analog, bad)
        time.sleep(0.5)
        assert lab.loop.latest.inputs[3] == 0.0 and lab.loop.latest.mode == "wheeled"
        assert not lab.gui.switches.analog.value and lab.gui.inputs["I4"].disabled
        client.set_value(i4, True)  # the connection still works
        assert wait_for(lambda: lab.loop.latest.mode == "dormant")
    assert no_traceback(caplog, capfd)


def test_a_value_the_loop_sets_shows_on_the_switch(lab: Lab) -> None:
    box = lab.gui.switches.boxes["I4"]
    assert box.value is False
    lab.loop.submit(SetInput("I4", 1.0))
    assert wait_for(lambda: box.value is True)
    lab.gui.inputs["I4"].value = 0.0  # the Python API: the slider, as before
    assert wait_for(lambda: box.value is False and lab.loop.latest.inputs[3] == 0.0)


# -- hotkeys -------------------------------------------------------------------------------------


def test_a_hold_lasts_past_the_repeat_delay_and_lifts_soon_after_the_last_repeat() -> None:
    hold = Hold(first_s=0.7, repeat_s=0.2)
    assert hold.press(10.0) and not hold.lift(10.69)
    assert hold.lift(10.7) and not hold.lift(10.8)  # a tap: 0.7 s, lifted once
    assert hold.press(20.0)
    for k in range(1, 60):  # auto-repeat from 0.5 s on, every 33 ms, until 2.45 s
        t = 20.5 + 0.033 * k
        assert not hold.press(t) and not hold.lift(t)
    last = 20.5 + 0.033 * 59
    assert not hold.lift(last + 0.19) and hold.lift(last + 0.2)


def test_hotkeys_are_unique_and_leave_the_camera_keys_alone() -> None:
    keys = [(key, mod) for _, key, mod, _ in (*COMMANDS, *TIMELINE_COMMANDS)]
    assert len(keys) == len(set(keys))
    assert not {k for k, mod in keys if mod is None} & set("WASDQE")
    table = hotkey_table()
    assert all(label in table for label, *_ in (*COMMANDS, *TIMELINE_COMMANDS))


def command_uuids(client: ViserClient) -> dict[str, dict]:
    with client._lock:
        found = [m for m in client.messages if m.get("type") == "RegisterCommandMessage"]
    return {m["props"]["label"]: {**m["props"], "uuid": m["uuid"]} for m in found}


def test_every_command_is_offered_with_its_hotkey_and_does_what_it_says(lab: Lab) -> None:
    with ViserClient(lab.url) as client:
        client.find_gui(SWITCHES["I3"][0])
        assert wait_for(lambda: len(command_uuids(client)) >= len(COMMANDS))
        offered = command_uuids(client)
        for label, key, modifier, _ in COMMANDS:
            assert (offered[label]["hotkey"], offered[label]["modifier"]) == (key, modifier)

        def fire(action: str) -> None:
            label = next(c[0] for c in COMMANDS if c[3] == action)
            client.send({"type": "CommandTriggerMessage", "uuid": offered[label]["uuid"]})

        fire("play")
        assert wait_for(lambda: not lab.loop.latest.running)
        steps = lab.loop.latest.total_steps
        fire("step")
        assert wait_for(lambda: lab.loop.latest.total_steps == steps + 1)
        fire("play")
        assert wait_for(lambda: lab.loop.latest.running)
        for i, name in ((2, "I3"), (3, "I4"), (4, "I5")):
            fire(f"toggle:{name}")
            assert wait_for(lambda i=i: lab.loop.latest.inputs[i] == 1.0)
            assert wait_for(lambda n=name: lab.gui.switches.boxes[n].value is True)
            fire(f"toggle:{name}")
            assert wait_for(lambda i=i: lab.loop.latest.inputs[i] == 0.0)
        fire("autonomous")
        assert wait_for(lambda: lab.loop.latest.autonomous)
        fire("autonomous")
        assert wait_for(lambda: not lab.loop.latest.autonomous)
        run = lab.loop.latest.run
        fire("reset")
        assert wait_for(lambda: lab.loop.latest.run == run + 1)
        fire("obstacle:I1")  # held: I1 sees an obstacle; let go: it lifts after HOLD_FIRST_S
        assert wait_for(lambda: lab.loop.latest.inputs[0] == 1.0)
        assert lab.loop.latest.inputs[1] == -1.0
        assert wait_for(lambda: lab.loop.latest.inputs[0] == -1.0, 5.0)
        fire("obstacle:I1,I2")
        assert wait_for(lambda: lab.loop.latest.inputs[:2] == (1.0, 1.0))
        assert wait_for(lambda: lab.loop.latest.inputs[:2] == (-1.0, -1.0), 5.0)


def test_an_arrow_key_obstacle_lifts_at_its_release_time_after_the_last_press(lab: Lab) -> None:
    keys = lab.gui.keys
    now = time.monotonic() + 1000.0  # the panel thread's own polls (at real time) lift nothing
    keys.trigger("obstacle:I2", now=now)
    assert wait_for(lambda: lab.loop.latest.inputs[1] == 1.0)
    for k in range(1, 30):  # auto-repeat after 0.5 s
        keys.trigger("obstacle:I2", now=now + 0.5 + 0.033 * k)
    last = now + 0.5 + 0.033 * 29
    keys.poll(last + HOLD_REPEAT_S - 0.01)
    time.sleep(0.3)
    assert lab.loop.latest.inputs[1] == 1.0
    assert keys.wait_time(last) == pytest.approx(HOLD_REPEAT_S)
    keys.poll(last + HOLD_REPEAT_S)
    assert wait_for(lambda: lab.loop.latest.inputs[1] == -1.0)
    assert lab.gui.inputs["I2"].value == -1.0


def test_arrow_keys_do_not_override_the_sensors_in_autonomous_mode(lab: Lab) -> None:
    lab.loop.submit(SetAutonomous(True))
    assert wait_for(lambda: lab.loop.latest.autonomous)
    lab.gui.keys.trigger("obstacle:I1")
    time.sleep(0.3)
    assert lab.loop.latest.inputs[0] < 1.0 and lab.gui.keys.holds["I1"].until is None
