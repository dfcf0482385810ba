"""The I3/I4/I5 switches, the hotkeys and the plots the user chooses, through the lab's Python
API and a websocket client that sends what a page sends.

The lab runs the toy simulation of ``tests.support.toy_lab``.
"""

from __future__ import annotations

import dataclasses
import logging
import time

import numpy as np
import pytest

from app import Lab
from app.deps import viser_private
from app.sim.history import lab_columns
from app.sim.requests import SetAutonomous, SetInput, SetRunning
from app.sim.state import PresetState
from app.testing.wsclient import ViserClient, wait_for
from app.ui.context import Panel
from app.ui.keys import COMMANDS, HOLD_REPEAT_S, Hold, hotkey_table
from app.ui.plots import DEFAULT_PRESET, MAX_PLOTS, MAX_SERIES, plot_data, presets
from app.ui.switches import ANALOG_LABEL, SWITCHES
from app.ui.timeline_panel import COMMANDS as TIMELINE_COMMANDS
from tests.support.toy_lab import asyncio_errors


def no_traceback(caplog: pytest.LogCaptureFixture, capfd: pytest.CaptureFixture[str]) -> bool:
    out, err = capfd.readouterr()
    text = out + err + caplog.text
    return "Traceback" not in text and not asyncio_errors(caplog)


# -- switches ------------------------------------------------------------------------------------


def test_every_folder_and_panel_of_the_page_publishes_the_loop_s_snapshot(lab: Lab) -> None:
    gui = lab.gui
    panels = (
        *gui._folders,
        gui.timeline_controls,
        gui.compare,
        gui.editor,
        gui.hands,
        gui.arena_editor,
    )
    assert len(panels) == 13 and all(isinstance(p, Panel) for p in panels)
    # A snapshot whose inputs a running preset set shows them on the sliders.
    snap = lab.loop.latest
    inputs = (0.25, -0.5, *snap.network.inputs[2:])
    preset = dataclasses.replace(
        snap,
        preset=PresetState("fig3", "wheels", 1.0),
        network=dataclasses.replace(snap.network, inputs=inputs),
    )
    with gui.ctx.mirrored():
        gui.input_folder.publish(preset)
    assert (gui.inputs["I1"].value, gui.inputs["I2"].value) == (0.25, -0.5)
    assert lab.loop.latest.network.inputs[:2] == snap.network.inputs[:2]  # nothing requested


def test_a_switch_sets_its_input_to_one_or_zero(lab: Lab) -> None:
    with ViserClient(lab.url) as client:
        i3 = client.find_gui(SWITCHES["I3"][0])
        time.sleep(0.3)
        client.set_value(i3, True)
        assert wait_for(lambda: lab.loop.latest.network.inputs[2] == 1.0)
        assert wait_for(lambda: lab.loop.latest.mode == "legged")
        assert lab.gui.inputs["I3"].value == 1.0  # the hidden slider follows
        client.set_value(i3, False)
        assert wait_for(lambda: lab.loop.latest.network.inputs[2] == 0.0)
        assert wait_for(lambda: lab.loop.latest.mode == "wheeled")
        i5 = client.find_gui(SWITCHES["I5"][0])
        client.set_value(i5, True)
        assert wait_for(lambda: lab.loop.latest.network.inputs[4] == 1.0)


def test_the_sliders_of_switched_inputs_take_nothing_from_a_page_unless_analog(lab: Lab) -> None:
    with ViserClient(lab.url) as client:
        slider = client.find_gui(lab.gui.inputs["I3"].label)
        box = client.find_gui(SWITCHES["I3"][0])
        time.sleep(0.3)
        client.set_value(slider, 0.3)
        time.sleep(0.4)
        assert lab.loop.latest.network.inputs[2] == 0.0
        client.set_value(client.find_gui(ANALOG_LABEL), True)
        assert wait_for(lambda: not lab.gui.inputs["I3"].disabled)
        assert lab.gui.inputs["I3"].visible and not lab.gui.switches.boxes["I3"].visible
        client.set_value(slider, 0.3)
        assert wait_for(lambda: lab.loop.latest.network.inputs[2] == pytest.approx(0.3))
        client.set_value(box, True)  # the hidden switch is refused in analog mode
        time.sleep(0.4)
        assert lab.loop.latest.network.inputs[2] == pytest.approx(0.3)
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
        assert lab.loop.latest.network.inputs[3] == 0.0 and lab.loop.latest.mode == "wheeled"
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
    assert wait_for(lambda: box.value is False and lab.loop.latest.network.inputs[3] == 0.0)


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
        assert wait_for(lambda: not lab.loop.latest.clock.running)
        steps = lab.loop.latest.clock.total_steps
        fire("step")
        assert wait_for(lambda: lab.loop.latest.clock.total_steps == steps + 1)
        fire("play")
        assert wait_for(lambda: lab.loop.latest.clock.running)
        for i, name in ((2, "I3"), (3, "I4"), (4, "I5")):
            fire(f"toggle:{name}")
            assert wait_for(lambda i=i: lab.loop.latest.network.inputs[i] == 1.0)
            assert wait_for(lambda n=name: lab.gui.switches.boxes[n].value is True)
            fire(f"toggle:{name}")
            assert wait_for(lambda i=i: lab.loop.latest.network.inputs[i] == 0.0)
        fire("autonomous")
        assert wait_for(lambda: lab.loop.latest.network.autonomous)
        fire("autonomous")
        assert wait_for(lambda: not lab.loop.latest.network.autonomous)
        run = lab.loop.latest.clock.run
        fire("reset")
        assert wait_for(lambda: lab.loop.latest.clock.run == run + 1)
        fire("obstacle:I1")  # held: I1 sees an obstacle; let go: it lifts after HOLD_FIRST_S
        assert wait_for(lambda: lab.loop.latest.network.inputs[0] == 1.0)
        assert lab.loop.latest.network.inputs[1] == -1.0
        assert wait_for(lambda: lab.loop.latest.network.inputs[0] == -1.0, 5.0)
        fire("obstacle:I1,I2")
        assert wait_for(lambda: lab.loop.latest.network.inputs[:2] == (1.0, 1.0))
        assert wait_for(lambda: lab.loop.latest.network.inputs[:2] == (-1.0, -1.0), 5.0)


def test_an_arrow_key_obstacle_lifts_at_its_release_time_after_the_last_press(lab: Lab) -> None:
    keys = lab.gui.keys
    now = time.monotonic() + 1000.0  # the panel thread's own polls (at real time) lift nothing
    keys.trigger("obstacle:I2", now=now)
    assert wait_for(lambda: lab.loop.latest.network.inputs[1] == 1.0)
    for k in range(1, 30):  # auto-repeat after 0.5 s
        keys.trigger("obstacle:I2", now=now + 0.5 + 0.033 * k)
    last = now + 0.5 + 0.033 * 29
    keys.poll(last + HOLD_REPEAT_S - 0.01)
    time.sleep(0.3)
    assert lab.loop.latest.network.inputs[1] == 1.0
    assert keys.wait_time(last) == pytest.approx(HOLD_REPEAT_S)
    keys.poll(last + HOLD_REPEAT_S)
    assert wait_for(lambda: lab.loop.latest.network.inputs[1] == -1.0)
    assert lab.gui.inputs["I2"].value == -1.0


def test_arrow_keys_do_not_override_the_sensors_in_autonomous_mode(lab: Lab) -> None:
    lab.loop.submit(SetAutonomous(True))
    assert wait_for(lambda: lab.loop.latest.network.autonomous)
    lab.gui.keys.trigger("obstacle:I1")
    time.sleep(0.3)
    assert lab.loop.latest.network.inputs[0] < 1.0 and lab.gui.keys.holds["I1"].until is None


# -- plots ---------------------------------------------------------------------------------------


def series_of(lab: Lab) -> list[tuple[str, ...]]:
    return [names for _, names in lab.gui.plots]


def test_the_default_plots_are_light_and_every_preset_shows_trace_columns(lab: Lab) -> None:
    board = lab.gui.plot_board
    assert series_of(lab) == [
        names for _, names in presets(lab.loop.latest.network.groups)[DEFAULT_PRESET]
    ]
    assert sum(len(n) for n in series_of(lab)) <= 12
    columns = set(lab_columns())
    for name, plots in presets(lab.loop.latest.network.groups).items():
        board.show_preset(name)
        assert wait_for(lambda p=plots: series_of(lab) == [n for _, n in p]), name
        assert len(plots) <= MAX_PLOTS and all(set(n) <= columns for _, n in plots)
    fig3 = presets(lab.loop.latest.network.groups)["Fig. 3: inputs, leg and wheel motors"]
    assert [n for _, n in fig3] == [("I1", "I2"), ("I3", "I4", "I5"), ("M1", "M3", "M5"),
                                   ("M2", "M4", "M6")]  # fmt: skip
    hidden = presets(lab.loop.latest.network.groups)["Hidden neurons by module"]
    assert {n for _, names in hidden for n in names} >= set(lab.loop.latest.network.groups["MRC"])


def test_plots_are_added_removed_and_given_series_from_a_page(lab: Lab) -> None:
    with ViserClient(lab.url) as client:
        client.find_gui("Add plot")
        time.sleep(0.3)
        client.set_value(client.find_gui("New plot of"), "ir_left_m")
        client.set_value(client.find_gui("Add plot"), True)
        assert wait_for(lambda: series_of(lab)[-1:] == [("ir_left_m",)])
        assert len(series_of(lab)) == 3
        controls = lab.gui.plot_board._controls[-1]
        for name in ("wheel_M2_rad_s", "H1", "tilt_rad"):
            client.set_value(viser_private.handle_uuid(controls.add), name)
            assert wait_for(lambda n=name: series_of(lab)[-1][-1:] == (n,))
        assert series_of(lab)[-1] == ("ir_left_m", "wheel_M2_rad_s", "H1", "tilt_rad")
        drop = lab.gui.plot_board._controls[-1].drop
        client.set_value(viser_private.handle_uuid(drop), "H1")
        assert wait_for(lambda: series_of(lab)[-1] == ("ir_left_m", "wheel_M2_rad_s", "tilt_rad"))
        # Values no page sends: a series that does not exist, a removed one, a number.
        for bad in ("no_such_column", "run", 3, None):
            client.set_value(viser_private.handle_uuid(controls.add), bad)
            client.set_value(viser_private.handle_uuid(drop), bad)
        client.set_value(viser_private.handle_uuid(drop), "H1")  # no longer on the plot
        time.sleep(0.5)
        assert series_of(lab)[-1] == ("ir_left_m", "wheel_M2_rad_s", "tilt_rad")
        client.set_value(client.find_gui("Preset"), "Fig. 4a: transformation")
        # The panel thread builds a preset's plots one after the other (the list is empty for a
        # moment): wait for all three, by a slice that an empty list does not break.
        assert wait_for(lambda: series_of(lab)[:1] == [("I4", "M7")] and len(series_of(lab)) == 3)
        first = lab.gui.plot_board._controls[0]
        client.set_value(viser_private.handle_uuid(first.remove), True)
        assert wait_for(lambda: len(series_of(lab)) == 2)
        assert series_of(lab)[0][0] == "lid_M7_rad"
        assert lab.loop.alive


def test_no_more_plots_or_series_than_the_bounds(lab: Lab) -> None:
    board = lab.gui.plot_board
    for _ in range(MAX_PLOTS + 3):
        board.add_plot(("I1",))
    assert wait_for(lambda: len(series_of(lab)) == MAX_PLOTS)
    board.set_series(0, lab_columns())
    assert wait_for(lambda: len(series_of(lab)[0]) == MAX_SERIES)
    assert "run" not in series_of(lab)[0] and "time_s" not in series_of(lab)[0]


def test_the_data_sent_to_a_plot_are_its_trace_columns(lab: Lab) -> None:
    board = lab.gui.plot_board
    board.show_preset("Robot: pose, tilt, wheel speeds")
    board.add_plot(("H1", "ir_left_p", "leg_M1_rad"))
    # the board swaps its plots on the panel thread: the list may be empty for a moment
    assert wait_for(lambda: series_of(lab)[-1:] == [("H1", "ir_left_p", "leg_M1_rad")])
    assert wait_for(lambda: lab.loop.latest.clock.total_steps > 30)
    lab.loop.submit(SetRunning(False))
    assert wait_for(lambda: not lab.loop.latest.clock.running)

    def check() -> None:
        key, rows, index, now = lab.gui.plot_rows()
        for chart, names in lab.gui.plots:
            sent = chart.data
            expected = plot_data(rows, tuple(index), names, now, dt=lab.loop.dt)
            # What the page got may be thinned to every other period (app.web.compact):
            # match by time.
            assert len(sent) == 1 + len(names)
            columns = {round(t, 6): k for k, t in enumerate(expected[0])}
            picks = [columns[round(float(t), 6)] for t in sent[0]]
            for got, want in zip(sent[1:], expected[1:], strict=True):
                np.testing.assert_allclose(got, want[picks], rtol=1e-6, atol=1e-6)
            if names[0] in ("x_m", "H1"):  # columns the toy records (its IR may see nothing)
                assert np.isfinite(sent[1]).sum() > 10  # real data, not an empty window

    # The panel pushes the paused window at its own pace: a busy machine may take a while.
    deadline = time.monotonic() + 10.0
    while True:
        try:
            check()
            break
        except (AssertionError, KeyError):
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)
