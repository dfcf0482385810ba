"""The simulation loop's collaborators on their own, without a simulation: what a run of
rebuild requests folds into, what feeds the controller's inputs, and the pacer's schedule
(the loop itself is tested through a lab in the other modules of this folder)."""

from __future__ import annotations

import pytest

from app.sim.input_feed import InputFeed
from app.sim.pacing import Pacer
from app.sim.presets import PRESETS
from app.sim.rebuilds import fold
from app.sim.requests import Rebuild, RunPreset, SetArena, SetStart
from app.sim.state import SimSettings


def test_a_run_of_rebuild_requests_folds_into_one_build() -> None:
    base = SimSettings()
    settings, preset, i4 = fold(base, [Rebuild(arena="corner"), SetStart("dormant", None)])
    assert (settings.arena, settings.posture, preset, i4) == ("corner", "dormant", None, 1.0)
    fig4b = PRESETS["fig4b"]
    settings, preset, i4 = fold(base, [SetStart("dormant", (0.1, 0.2, 30.0)), RunPreset("fig4b")])
    assert preset is fig4b and i4 is None  # the preset's own inputs win
    assert (settings.arena, settings.posture, settings.pose) == (fig4b.arena, fig4b.posture, None)
    # A later rebuild drops the preset; an arena layout keeps it.
    assert fold(base, [RunPreset("fig4b"), Rebuild(wheels="rollers")])[1] is None
    assert fold(base, [RunPreset("fig4b"), SetArena(None, None)])[1] is fig4b


def test_inputs_by_hand_stop_a_preset_and_the_sensors_own_i1_i2() -> None:
    feed = InputFeed("dormant")
    assert feed.values["I4"] == 1.0  # a dormant start is asked to stay closed
    preset = PRESETS["fig4b"]  # autonomous: the IR sensors drive I1 and I2
    feed.begin(preset, sim_time=5.0)
    assert feed.autonomous and feed.preset_state(6.0).elapsed == pytest.approx(1.0)
    assert feed.set("I1", 0.7) == ("Preset stopped", "An input was changed by hand.")
    assert feed.preset is None and feed.values["I1"] != 0.7  # the sensors' input stays theirs
    assert feed.set("I3", 0.5) is None and feed.values["I3"] == 0.5
    feed.set_autonomous(False, fed=(0.25, -0.5, 0.0, 0.0, 0.0))
    assert (feed.values["I1"], feed.values["I2"]) == (0.25, -0.5)  # where the sensors left them


def test_a_preset_plays_to_its_end_and_says_so() -> None:
    feed = InputFeed("transformed")
    preset = PRESETS["fig3"]
    feed.begin(preset, sim_time=0.0)
    assert feed.play(preset.duration_s / 2) is None and feed.preset is preset
    assert feed.play(preset.duration_s) == ("Preset finished", preset.title)
    assert feed.preset is None and feed.preset_state(99.0).name is None


def test_the_pacer_runs_what_is_due_and_steps_early_at_most_one_period() -> None:
    dt = 0.04
    pacer = Pacer(dt)
    pacer.anchor(100.0)
    assert pacer.due(100.0 + 3.5 * dt) == 3
    for _ in range(3):
        pacer.count()
    assert pacer.due(100.0 + 3.5 * dt) == 0
    assert pacer.may_step_early(100.0 + 3.5 * dt)  # not ahead of the clock: one may run now
    pacer.count()
    assert not pacer.may_step_early(100.0 + 3.5 * dt)  # a period ahead: no second one
    pacer.set_running(False, 101.0)
    assert pacer.due(200.0) == 0 and pacer.wait(200.0) == 0.05
    assert not pacer.may_step_early(200.0)
    pacer.set_running(True, 200.0)  # resumed on a fresh anchor: the pause is not caught up
    assert pacer.due(200.0 + 0.5 * dt) == 0 and pacer.due(200.0 + 1.5 * dt) == 1
