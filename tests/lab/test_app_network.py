"""Changing the network in the lab: the pure parts (requests, changes and reverts, the live
quantities, the diagram), then the running lab (toy simulation, real controller) driven through
its GUI handles and a websocket client.

What must hold: an edit reaches the loop's controller at its next control period and the
simulation goes on (no reset, the neurons keep their state); a revert gives the paper's values
and records back; a bad network file changes nothing and says why; the measured CPG frequency
follows a change of the oscillator's weights as theory says.
"""

from __future__ import annotations

import math
import time
import xml.dom.minidom

import numpy as np
import pytest

import neuro
from app import Lab
from app.deps import viser_private
from app.sim import network_edits as net
from app.sim.controls import parse_network, sanitize
from app.sim.requests import (
    AddSynapse,
    ApplyTeaching,
    InvalidRequest,
    LoadNetwork,
    Rebuild,
    RemoveSynapse,
    Revert,
    SetNetwork,
    SetWeight,
    coalesce,
)
from app.testing.wsclient import ViserClient, wait_for
from app.ui.network_diagram import DRIVER_Y, HEIGHT, WIDTH, Marks, layout, network_svg
from neuro import analysis
from tests.support.toy_lab import make_lab

PAPER = neuro.Controller()
NAMES = PAPER.neurons
SYNAPSES = {(s.source, s.target) for s in PAPER.synapses}


def edit(control: str, value: object) -> object:
    return sanitize(control, value, neurons=NAMES, synapses=SYNAPSES)


# -- requests ---------------------------------------------------------------------------------


def test_network_edits_are_validated_and_clamped() -> None:
    assert edit("weight", ("H1", "H1", 2.5)) == SetWeight("H1", "H1", 2.5)
    assert edit("weight", ("bias", "H3", 1e9)) == SetWeight("bias", "H3", 20.0)
    assert edit("add_synapse", ("I1", "M2", -0.3)) == AddSynapse("I1", "M2", -0.3)
    assert edit("remove_synapse", ["H27", "M2"]) == RemoveSynapse("H27", "M2")
    assert edit("revert", ("bias", "H3")) == Revert(("bias", "H3"))
    assert edit("revert_all", None) == Revert(None)
    assert edit("teaching", "faster CPG (angle x1.5)") == ApplyTeaching("faster CPG (angle x1.5)")
    refused = {
        ("weight", ("H1", "H99", 1.0)): "target neuron",
        ("weight", ("H1", "H1", math.nan)): "finite",
        ("weight", ("H1", "H1", "1")): "number",
        ("weight", ("H1", "H6", 1.0)): "no synapse H1 -> H6",
        ("add_synapse", ("I1", "H1", 1.0)): "exists already",
        ("add_synapse", ("H1", "I2", 1.0)): "target neuron",  # an input is never a target
        ("remove_synapse", ("I1", "M2")): "no synapse",
        ("weight", ("bias", "I1", 1.0)): "neuron",  # inputs have no bias
        ("weight", ("H1", "H1")): "expected",
        ("teaching", "everything at once"): "teaching preset",
    }
    for (control, value), message in refused.items():
        with pytest.raises(InvalidRequest, match=message):
            edit(control, value)


def test_coalescing_keeps_the_last_value_of_each_synapse() -> None:
    batch = [
        SetWeight("H1", "H1", 1.0),
        SetWeight("H2", "H2", 1.0),
        SetWeight("H1", "H1", 2.0),
        AddSynapse("I1", "M2", 0.3),
        Revert(None),
        Revert(None),
    ]
    assert coalesce(batch) == [
        SetWeight("H2", "H2", 1.0),
        SetWeight("H1", "H1", 2.0),
        AddSynapse("I1", "M2", 0.3),
        Revert(None),
    ]


def test_a_network_file_from_a_page_is_read_or_refused_in_one_line() -> None:
    good = neuro.files.dumps(neuro.Controller(weights={("H1", "H1"): 4.0})).encode()
    assert parse_network("net.toml", good).weight("H1", "H1") == 4.0
    bad = good.replace(b"weight = 4.0", b'weight = "four"')
    cases = {
        "../../etc/x.toml": (bad, r"^x\.toml:\d+: synapse H1 -> H1: weight must be a number"),
        "binary.toml": (b"\xff\xfe\x00 not text", "not a text file"),
        "big.toml": (b"#" * (neuro.files.MAX_BYTES + 1), "larger than 1000 kB"),
        "nested.toml": (b"a = " + b"[" * 100_000, r"^nested\.toml:1: not valid TOML \(nested too"),
        "garbage.toml": (b"x", "not valid TOML"),
        "empty.toml": (b"", "not a network file"),
    }
    for name, (content, message) in cases.items():
        with pytest.raises(InvalidRequest, match=message) as info:
            parse_network(name, content)
        assert "\n" not in str(info.value) and len(str(info.value)) <= 300


def test_a_page_s_network_file_is_bounded_after_parsing_whatever_its_spelling() -> None:
    """The page reads files with neuro.files' one reader: synapses counted after TOML has read
    them (``"\\u0073ource"`` is ``source``), numbers within the page's own range."""
    paper = neuro.Controller()
    have = {(s.source, s.target) for s in paper.synapses}
    targets = [n.name for n in paper.neuron_table]
    over = neuro.files.MAX_SYNAPSES - len(paper.synapses) + 1
    pairs = [(s, t) for s in paper.neurons for t in targets if (s, t) not in have][:over]
    added = "".join(
        f'  {{ "\\u0073ource" = "{s}", target = "{t}", weight = 0.1 }},\n' for s, t in pairs
    )
    text = neuro.files.dumps(paper).replace("synapses = [\n", "synapses = [\n" + added)
    assert text.count("source") < neuro.files.MAX_SYNAPSES
    with pytest.raises(
        InvalidRequest, match=f"at most {neuro.files.MAX_SYNAPSES} synapses"
    ) as info:
        parse_network("escaped.toml", text.encode())
    assert "\n" not in str(info.value)
    huge = neuro.files.dumps(paper).replace("bias = -2.0", "bias = 1e308", 1).encode()
    with pytest.raises(InvalidRequest, match="bias must lie in -20..20"):
        parse_network("huge.toml", huge)
    from app.sim.requests import WEIGHT_RANGE

    assert WEIGHT_RANGE == neuro.files.VALUE_RANGE


# -- changes and reverts ------------------------------------------------------------------------


def stepped(ctrl: neuro.Controller, n: int = 40) -> neuro.Controller:
    for _ in range(n):
        ctrl.step([-1, -1, 1, 0, 0])
    return ctrl


def test_an_edit_is_a_new_controller_with_the_state_carried_over() -> None:
    old = stepped(neuro.Controller())
    new = net.edited(old, weights={("H1", "H1"): 0.0}, biases={"H3": 1.5})
    net.carry_state(old, new)
    assert new is not old and old.weight("H1", "H1") == 5.4  # the running one is untouched
    assert np.array_equal(new.output, old.output)
    assert net.changes(new) == (("H1", "H1", 5.4, 0.0), ("bias", "H3", 2.0, 1.5))
    assert new.name == "network, 2 edits"
    # Dragged back to the paper's value, a weight is the paper's again, tag and all.
    back = net.edited(new, weights={("H1", "H1"): 5.4})
    assert net.changes(back) == (("bias", "H3", 2.0, 1.5),) and back.edits == 1
    assert {s.origin for s in back.synapses if (s.source, s.target) == ("H1", "H1")} == {"S"}


def test_revert_one_change_or_all_of_them() -> None:
    paper = neuro.Controller()
    ctrl = net.edited(
        paper,
        weights={("H2", "H1"): -1.0},
        biases={"H3": 0.0},
        extra_synapses=[("I1", "M2", 0.3)],
        remove_synapses=[("H27", "M2")],
    )
    assert len(net.changes(ctrl)) == 4
    one = net.reverted(ctrl, [("H27", "M2")])  # a removed synapse comes back
    assert ("H27", "M2") not in {net.key_of(c) for c in net.changes(one)}
    assert one.weight("H27", "M2") == paper.weight("H27", "M2")
    added = net.reverted(ctrl, [("I1", "M2")])  # an added one goes
    assert ("I1", "M2") not in {(s.source, s.target) for s in added.synapses}
    every = net.reverted(ctrl)
    assert every.synapses == paper.synapses and every.neuron_table == paper.neuron_table
    assert every.name == "network" and net.changes(every) == ()
    # The reverted network runs exactly as the paper's.
    a, b = stepped(neuro.Controller(), 60), stepped(every, 60)
    assert np.array_equal(a.output, b.output)


def test_edits_follow_a_change_of_structure_where_they_apply() -> None:
    ctrl = net.edited(neuro.Controller(), weights={("H1", "H1"): 2.0, ("H11", "H11"): 1.2})
    moved, skipped = net.carried(ctrl, neuro.Controller(without={"CPG"}))
    assert net.changes(moved) == (("H1", "H1", 5.4, 2.0),)
    assert skipped == ["H11 → H11: 1.5 → 1.2"]
    view = net.make_view(moved, 7)
    assert view.version == 7 and view.changed == {("H1", "H1")} and view.editable
    assert not net.make_view(neuro.Braitenberg(), 8).editable


def test_the_cpg_rhythm_is_measured_since_the_last_change() -> None:
    rate = 25.0
    t = np.arange(0, 12, 1 / rate)
    columns = {"time_s": 0, "H11": 1, "M3": 2, "M5": 3}
    f_old, f_new, change = 0.8, 1.2, 6.0
    phase = np.where(t < change, 2 * np.pi * f_old * t, 2 * np.pi * f_new * (t - change))
    rows = np.stack([t, np.sin(phase), np.sin(phase), np.sin(phase + np.pi / 2)], axis=1)
    r = net.rhythm(rows, columns, since_s=change, rate_hz=rate)
    assert r.frequency_hz == pytest.approx(f_new, rel=0.02)  # the old rhythm is left out
    assert r.lead_deg == pytest.approx(90.0, abs=3.0)  # M5 leads M3 by a quarter cycle
    assert r.seconds == pytest.approx(12 - change, abs=0.1)
    whole = net.rhythm(rows, columns, since_s=0.0, rate_hz=rate)
    assert f_old < whole.frequency_hz < f_new
    rows[:, 2:] = 0.0  # legs still: no phase to measure
    assert math.isnan(net.rhythm(rows, columns, change, rate).lead_deg)
    assert math.isnan(net.rhythm(rows[:10], columns, 0.0, rate).frequency_hz)


def test_switching_levels_are_computed_once_per_network_off_the_caller() -> None:
    levels = net.SwitchLevels()
    try:
        view = net.make_view(neuro.Controller(), 1)
        assert levels.get(view) is None  # being computed, on its own thread
        assert wait_for(lambda: levels.get(view) is not None, 10.0)
        on, off = levels.get(view)
        assert (on, off) == analysis.mrc_switch_levels(neuro.Controller())
        for _ in range(50):
            levels.get(view)
        assert levels.computed == 1
        flat = net.make_view(neuro.Controller(**neuro.TEACHING["MRC without self-connections"]), 2)
        assert wait_for(lambda: levels.get(flat) is not None, 10.0)
        on2, off2 = levels.get(flat)
        assert on - off > 0.9 and abs(on2 - off2) < 0.01  # no more hysteresis
    finally:
        levels.close()


# -- the diagram ------------------------------------------------------------------------------


def test_the_diagram_marks_changes_and_keeps_neurons_apart() -> None:
    for ctrl in (neuro.Controller(), neuro.Controller(optional_synapses=True), neuro.Braitenberg()):
        pos = layout(ctrl.groups, ctrl.connections)
        assert set(pos) == set(ctrl.activity)
        assert all(0 < x < WIDTH and 0 < y < HEIGHT for x, y in pos.values())
        pts = np.array(list(pos.values()))
        gaps = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(len(pts)) * 1e3
        assert gaps.min() > 24.0  # two neuron radii and a little
    pos = layout(PAPER.groups, PAPER.connections)
    # Each push-pull pair sits in the drivers' row, next to the motor it drives.
    assert pos["H27"][1] == pos["H28"][1] == DRIVER_Y
    assert abs(pos["H27"][0] - pos["M2"][0]) < 30 and abs(pos["H33"][0] - pos["M3"][0]) < 30
    ctrl = net.edited(
        PAPER,
        weights={("H1", "H1"): 0.0},
        extra_synapses=[("I1", "M2", 0.3)],
        remove_synapses=[("H27", "M2")],
        biases={"H3": 1.0},
    )
    marks = Marks(
        changed=frozenset({("H1", "H1")}),
        added=frozenset({("I1", "M2")}),
        removed=(("H27", "M2", 1.0),),
        biases=frozenset({"H3"}),
        selected=("I1", "H1"),
    )
    svg = network_svg(ctrl.groups, ctrl.connections, ctrl.activity, pos, marks=marks)
    xml.dom.minidom.parseString(svg)
    assert 'data-synapse="H1&gt;H1" data-change="changed"' in svg
    assert 'data-synapse="I1&gt;M2" data-change="added"' in svg
    assert 'data-synapse="H27&gt;M2" data-change="removed"' in svg
    assert svg.count("data-change=") == 3
    assert svg.count("data-neuron=") == len(ctrl.activity)
    assert svg.count("#6a1b9a") == 1  # the selected synapse's halo


# -- the running lab ----------------------------------------------------------------------------


def controller(lab: Lab) -> neuro.Controller:
    return lab.loop.sim.controller


def test_a_weight_changed_in_the_page_applies_at_the_next_period_without_a_reset(
    lab: Lab,
) -> None:
    editor = lab.gui.editor
    time.sleep(0.5)
    editor.element.value = "H1 → H1"
    before = lab.loop.latest
    old = controller(lab)
    editor.value.value = 1.25  # as a page moves the slider
    assert wait_for(lambda: lab.loop.latest.network.view.version > before.network.view.version)
    after = lab.loop.latest
    # Installed before the next period: no period ran with the old weights after the edit
    # was queued, and the simulation went on (same run, same clock).
    assert after.clock.total_steps - before.clock.total_steps <= 1
    assert after.clock.run == before.clock.run and after.clock.sim_time >= before.clock.sim_time
    assert controller(lab).weight("H1", "H1") == 1.25 and old.weight("H1", "H1") == 5.4
    assert after.network.view.changes == (("H1", "H1", 5.4, 1.25),)
    time.sleep(0.6)
    snap = lab.loop.latest
    assert snap.clock.run == before.clock.run and snap.clock.sim_time > after.clock.sim_time + 0.3
    assert snap.network.controller_name == "network, 1 edit"
    assert wait_for(lambda: 'data-count="1"' in editor.changes.content)
    assert 'data-value="1.25"' in editor.info.content and 'data-tag="user"' in editor.info.content
    assert wait_for(lambda: 'data-change="changed"' in editor.network_panel.diagram.content)
    # The change list has a button that undoes it; the paper's value comes back.
    (button,) = editor._revert_buttons.values()
    assert button.label == "Undo H1 → H1: 5.4 → 1.25"
    button.value = True  # viser's click
    assert wait_for(lambda: controller(lab).weight("H1", "H1") == 5.4)
    assert wait_for(lambda: not editor._revert_buttons and editor.value.value == 5.4)
    assert lab.loop.latest.network.controller_name == "network"
    assert lab.loop.latest.clock.run == before.clock.run


def test_the_neurons_keep_their_state_across_an_edit(lab: Lab) -> None:
    lab.gui.ctx.submit("I3", 1.0)  # legs: the CPG drives M3 and M5
    time.sleep(1.0)
    lab.gui.ctx.submit("running", False)
    assert wait_for(lambda: not lab.loop.latest.clock.running)
    time.sleep(0.2)
    state = dict(controller(lab).activity)
    lab.gui.ctx.submit("weight", ("H35", "M5", 0.5))  # M5's drive: the CPG runs on unchanged
    assert wait_for(lambda: lab.loop.latest.network.view.changes)
    assert dict(controller(lab).activity) == state
    reference = neuro.Controller()
    reference.set_state([state[n] for n in reference.neurons])
    steps = lab.loop.latest.clock.total_steps
    lab.gui.ctx.submit("step", None)
    assert wait_for(lambda: lab.loop.latest.clock.total_steps == steps + 1)
    expected = reference.step(list(lab.loop.sim.inputs))
    assert controller(lab).activity["H11"] == reference.activity["H11"]
    assert controller(lab).activity["M3"] == float(expected[2])
    assert controller(lab).activity["M5"] != float(expected[4])  # the edit is in effect


def test_adding_removing_and_reverting_everything(lab: Lab) -> None:
    editor = lab.gui.editor
    editor.add_source.value, editor.add_target.value = "I1", "M2"
    editor.add_weight.value = -0.4
    editor.add.value = True
    assert wait_for(lambda: ("I1", "M2") in lab.loop.latest.network.view.changed)
    assert wait_for(lambda: "I1 → M2" in editor.element.options)
    editor.element.value = "H27 → M2"
    editor.remove_synapse.value = True
    assert wait_for(lambda: ("H27", "M2") in lab.loop.latest.network.view.changed)
    assert wait_for(lambda: 'data-change="removed"' in editor.network_panel.diagram.content)
    assert wait_for(lambda: "H27 → M2" not in editor.element.options)
    editor.teaching["MRC without self-connections"].value = True
    assert wait_for(lambda: len(lab.loop.latest.network.view.changes) == 4)
    assert wait_for(lambda: len(editor._revert_buttons) == 4)
    editor.revert_all.value = True
    assert wait_for(lambda: not lab.loop.latest.network.view.changes)
    assert controller(lab).synapses == neuro.Controller().synapses
    assert wait_for(lambda: editor.revert_all.disabled and not editor._revert_buttons)
    assert not [body for title, body in lab.loop.notices if title == "Edit refused"]


def test_a_bad_network_file_changes_nothing_and_a_good_one_runs(lab: Lab) -> None:
    lab.gui.ctx.submit("weight", ("H1", "H1", 3.0))
    assert wait_for(lambda: lab.loop.latest.network.view.changes)
    version = lab.loop.latest.network.view.version
    with ViserClient(lab.url) as page:
        upload = page.find_gui("Upload network (TOML)")
        text = neuro.files.dumps(neuro.Controller())
        broken = text.replace("weight = 5.4", 'weight = "strong"', 1).encode()
        page.upload(upload, "broken.toml", broken)

        def notices() -> list[dict]:
            with page._lock:
                return [
                    m.get("props", {})
                    for m in page.messages
                    if m.get("type") == "NotificationShowMessage"
                ]

        assert wait_for(lambda: any("refused" in str(n) for n in notices()), 5.0)
        (notice,) = notices()
        assert notice["title"] == "Network file refused"
        line = text[: text.index("weight = 5.4")].count("\n") + 1
        assert notice["body"] == (
            f"broken.toml:{line}: synapse H1 -> H1: weight must be a number, got 'strong'"
        )
        time.sleep(0.3)
        assert lab.loop.latest.network.view.version == version
        assert controller(lab).weight("H1", "H1") == 3.0
        # A good file (here without the CPG, edited) runs from now on; the switches follow it.
        good = neuro.Controller(without={"CPG"}, weights={("H2", "H2"): 1.0})
        page.upload(upload, "mine.toml", neuro.files.dumps(good).encode())
        assert wait_for(lambda: lab.loop.latest.network.controller_name == good.name)
    assert lab.loop.latest.network.view.changes == (("H2", "H2", 5.4, 1.0),)
    assert lab.loop.latest.settings.network == SetNetwork("network", frozenset({"CPG"}), False)
    assert wait_for(lambda: lab.gui.controller.remove["CPG"].value)
    assert "H11" not in controller(lab).neurons


def test_the_displayed_cpg_frequency_follows_the_faster_cpg_preset(lab: Lab) -> None:
    live = lab.gui.editor.network_panel.live
    lab.gui.ctx.submit("speed", 4.0)

    def shown() -> float:
        text = live.content.split('data-cpg-hz="', 1)[1].split('"', 1)[0]
        return float(text)

    # The oscillation grows from a small seed, faster while small (tanh's linear range): the
    # plot window (10 s) must have left the first 5 s behind.
    assert wait_for(lambda: lab.loop.latest.clock.sim_time > 15.0, 10.0)
    base = shown()
    name = "faster CPG (angle x1.5)"
    lab.gui.editor.teaching[name].value = True
    version = lab.loop.latest.network.view.version
    assert wait_for(lambda: lab.loop.latest.network.view.version > version)
    # The new rhythm, measured from the rows since the change (a cycle and a half at least).
    assert wait_for(
        lambda: f'data-version="{lab.loop.latest.network.view.version}"' in live.content
    )
    assert wait_for(lambda: math.isfinite(shown()), 10.0)
    time.sleep(2.0)  # 8 simulated seconds at 4x
    faster = shown()
    # Theory: the same weights stepped on their own (the CPG has no input).
    assert base == pytest.approx(cpg_frequency(neuro.Controller()), rel=0.03)
    assert faster == pytest.approx(
        cpg_frequency(neuro.Controller(**neuro.TEACHING[name])), rel=0.03
    )
    assert faster / base > 1.5  # the rotation angle x1.5 speeds it up by more than that


def cpg_frequency(ctrl: neuro.Controller, n: int = 600) -> float:
    h11 = []
    for _ in range(n):
        ctrl.step([-1, -1, 0, 0, 0])
        h11.append(ctrl.activity["H11"])
    return analysis.frequency(np.array(h11[100:]), neuro.CONTROL_HZ)


def test_a_rebuilt_world_keeps_the_edited_network(lab: Lab) -> None:
    lab.gui.ctx.submit("weight", ("H2", "H1", -1.0))
    assert wait_for(lambda: lab.loop.latest.network.view.changes)
    run = lab.loop.latest.clock.run
    lab.gui.simulation.arena.value = "corner"
    assert wait_for(
        lambda: lab.loop.latest.settings.arena == "corner" and lab.loop.latest.clock.run > run
    )
    assert controller(lab).weight("H2", "H1") == -1.0
    lab.loop.submit(Rebuild(mechanics="paper"))  # the toy model ignores it; the settings do not
    assert wait_for(lambda: lab.loop.latest.settings.mechanics == "paper", 5.0)
    assert controller(lab).weight("H2", "H1") == -1.0
    # A structural switch keeps the edits that still apply.
    lab.gui.controller.remove["CPG"].value = True
    assert wait_for(lambda: "CPG" in lab.loop.latest.network.controller_name)
    assert controller(lab).weight("H2", "H1") == -1.0


def test_the_braitenberg_controller_offers_nothing_to_edit(lab: Lab) -> None:
    editor = lab.gui.editor
    lab.gui.controller.kind.value = "Braitenberg"
    assert wait_for(lambda: not lab.loop.latest.network.view.editable)
    assert wait_for(lambda: editor.value.disabled and editor.element.disabled)
    with pytest.raises(InvalidRequest, match="disabled"):
        lab.controls.check_update(viser_private.handle_uuid(editor.value), 1.0)
    lab.loop.submit(SetWeight("I1", "M6", 1.0))  # a request that got through anyway
    assert wait_for(lambda: any(t == "Edit refused" for t, _ in lab.loop.notices))
    assert lab.loop.latest.network.controller_name == "Braitenberg"
    assert not editor.upload.disabled  # a network file can replace it


def test_a_lab_can_start_with_a_network_file() -> None:
    ctrl = neuro.Controller(without={"VRN"}, biases={"H3": 1.0})
    lab = make_lab(network=neuro.files.loads(neuro.files.dumps(ctrl)))
    try:
        snap = lab.loop.latest
        assert snap.network.controller_name == ctrl.name
        assert snap.settings.network == SetNetwork("network", frozenset({"VRN"}), False)
        assert snap.network.view.changes == (("bias", "H3", 2.0, 1.0),)
        assert wait_for(lambda: lab.gui.controller.remove["VRN"].value)
        assert not lab.gui.controller.remove["CPG"].value
    finally:
        lab.stop()


def test_a_flood_of_edits_costs_one_install_per_period(lab: Lab) -> None:
    """A page dragging a slider sends 20 values a second, a script thousands: the loop keeps
    the last value of each synapse per period and installs one network per period at most."""
    time.sleep(0.3)
    version, steps = lab.loop.latest.network.view.version, lab.loop.latest.clock.total_steps
    for i in range(2000):
        lab.gui.ctx.submit("weight", ("H1", "H1", round(0.001 * i, 3)))
    assert wait_for(lambda: controller(lab).weight("H1", "H1") == 1.999)
    time.sleep(0.3)
    snap = lab.loop.latest
    installed = snap.network.view.version - version
    assert 1 <= installed <= snap.clock.total_steps - steps + 1, installed


def test_loading_requests_are_not_compared_by_value() -> None:
    a = LoadNetwork(neuro.Controller(), "a.toml")
    assert a != LoadNetwork(a.controller, "a.toml") and a == a


def test_the_editor_offers_proprioception_as_sources_and_the_diagram_draws_a_used_one() -> None:
    """P1..P7 are in the view's inputs (the editor's "From" list) whatever the network; a
    synapse may start at one, never end at one; a network that uses P4 draws it."""
    from app.ui import network_diagram

    view = net.make_view(PAPER, 1)
    assert set(neuro.weights.PROPRIO) <= set(view.names)
    names = view.names
    assert sanitize("add_synapse", ("P4", "M2", 0.4), neurons=names, synapses=SYNAPSES) == (
        AddSynapse("P4", "M2", 0.4)
    )
    with pytest.raises(InvalidRequest):
        sanitize("add_synapse", ("H1", "P4", 0.4), neurons=names, synapses=SYNAPSES)
    used = net.edited(PAPER, extra_synapses=[("P4", "M2", 0.4)])
    svg = network_diagram.network_svg(used.groups, used.connections, used.activity)
    assert 'data-neuron="P4"' in svg and 'data-synapse="P4&gt;M2"' in svg
    assert 'data-neuron="P4"' not in network_diagram.network_svg(
        PAPER.groups, PAPER.connections, PAPER.activity
    )
