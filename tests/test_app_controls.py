"""The I3/I4/I5 switches, the hotkeys and the plots the user chooses, through the lab's Python
API and a websocket client that sends what a page sends.

The lab runs the toy simulation of ``test_app_fixtures``.
"""

from __future__ import annotations

import logging
import time

import pytest

from app import Lab
from app.requests import SetInput
from app.switches import ANALOG_LABEL, SWITCHES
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
