"""One argument style across the Python API: ``network=`` takes a controller, a path or TOML
text everywhere; a synapse is ``("H1", "H1")`` or ``"H1>H1"`` everywhere; the errors name the
Python argument; plain defaults and reprs a newcomer can read."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import experiments
import neuro
import robot


@pytest.fixture(scope="module")
def network_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("net") / "mine.toml"
    neuro.save(neuro.Controller(weights={("H1", "H1"): 4.0}), path)
    return path


def test_a_synapse_is_a_pair_or_src_gt_tgt_everywhere() -> None:
    assert neuro.synapse_key("H1>H2") == neuro.synapse_key(("H1", "H2")) == ("H1", "H2")
    assert neuro.synapse_key(" H1 -> H2 ") == ("H1", "H2")
    for bad in ("H1", "H1>H2>H3", ">H2", ("H1",), 5):
        with pytest.raises(ValueError, match="source>target"):
            neuro.synapse_key(bad)  # type: ignore[arg-type]
    ctrl = neuro.Controller(weights={"H1>H1": 4.0})
    assert ctrl.weight("H1", "H1") == ctrl.weight("H1>H1") == ctrl.weight(("H1", "H1")) == 4.0
    ctrl.edit(weights={"H1>H1": 2.0, ("H2", "H2"): 3.0})
    assert ctrl.weight("H1>H1") == 2.0 and ctrl.weight("H2>H2") == 3.0
    ctrl.edit(remove_synapses="H1>H2")
    ctrl.edit(remove_synapses=[("H2", "H1")])
    assert ("H1", "H2") not in {(s.source, s.target) for s in ctrl.synapses}
    assert ("H2", "H1") not in {(s.source, s.target) for s in ctrl.synapses}
    with pytest.raises(ValueError, match="no synapse H1 -> H9"):
        ctrl.edit(weights={"H1>H9": 1.0})


def test_network_is_a_controller_a_path_or_toml_text(network_file: Path) -> None:
    ctrl = neuro.load(network_file)
    text = neuro.files.dumps(ctrl)
    assert neuro.as_controller(ctrl) is ctrl
    for given in (network_file, str(network_file), text):
        got = neuro.as_controller(given)
        assert neuro.files.dumps(got) == text and got.weight("H1>H1") == 4.0
    with pytest.raises(ValueError, match="^network: no network file 'nope.toml'"):
        neuro.as_controller("nope.toml")
    with pytest.raises(ValueError, match=r"^network \(TOML text\):1"):
        neuro.as_controller("not = [toml\nat all")
    with pytest.raises(ValueError, match="^network must be a neuro.Controller"):
        neuro.as_controller(3.5)


def test_simulation_and_lab_take_network_in_every_form(network_file: Path) -> None:
    from tests.support.toy_lab import make_lab

    text = network_file.read_text()
    runs = []
    for given in (network_file, str(network_file), text, neuro.load(network_file)):
        sim = robot.Simulation(network=given)
        assert sim.controller.weight("H1>H1") == 4.0
        sim.inputs = [-1, -1, 0, 0, 0]
        sim.run(0.4)
        runs.append(sim.pose)
    assert all(p == runs[0] for p in runs)
    with pytest.raises(ValueError, match="not both"):
        robot.Simulation(network=network_file, controller=neuro.Controller())
    lab = make_lab(network=str(network_file))
    try:
        assert lab.loop.latest.network.controller_name == neuro.load(network_file).name
    finally:
        lab.stop()


def test_experiments_run_takes_network_in_every_form(network_file: Path) -> None:
    """The same network given as a path, its text or a Controller gives the same fig3."""
    tables = []
    for given in (network_file, network_file.read_text(), neuro.load(network_file)):
        result = experiments.run("fig3", seconds_scale=0.25, progress=False, network=given)
        assert "a network file" in result.markdown
        assert math.isfinite(result.numbers["frequency_hz"])
        tables.append(repr(sorted(result.numbers.items())))
    assert tables[0] == tables[1] == tables[2]
    with pytest.raises(ValueError, match="^network: no network file"):
        experiments.run("fig3", seconds_scale=0.05, progress=False, network="nope.toml")
    with pytest.raises(ValueError, match="^network: a Braitenberg cannot replace"):
        experiments.run("fig3", seconds_scale=0.05, progress=False, network=neuro.Braitenberg())


def test_run_refuses_a_time_that_is_not_positive() -> None:
    sim = robot.Simulation()
    for bad in (-1, 0, math.nan, math.inf, "soon"):
        with pytest.raises(ValueError, match="seconds must be"):
            sim.run(bad)  # type: ignore[arg-type]
    assert len(sim.trace) == 0  # nothing ran
    sim.run(0.001)  # less than a period: one period
    assert len(sim.trace) == 1


def test_the_ir_sensors_drive_the_inputs_where_there_are_walls() -> None:
    assert robot.Simulation(arena="corner").ir_drives_inputs
    assert not robot.Simulation(arena="flat").ir_drives_inputs
    assert not robot.Simulation(arena="corner", ir_drives_inputs=False).ir_drives_inputs
    assert robot.Simulation(arena="flat", ir_drives_inputs=True).ir_drives_inputs
    # Facing the corner's vertex from 0.3 m, I1 and I2 follow the IR readings (about 0.69
    # after 0.2 s), not the -1 (nothing seen) the user set; told otherwise, they stay.
    for drives, low, high in ((True, 0.5, 1.0), (False, -1.0, -1.0)):
        sim = robot.Simulation(arena="corner", pose=(0.3, 0.0, math.pi), ir_drives_inputs=drives)
        sim.inputs = [-1, -1, 0, 0, 0]
        sim.run(0.2)
        assert all(low <= i <= high for i in sim.inputs[:2]), (drives, sim.inputs)


def test_reprs_say_what_the_object_is() -> None:
    sim = robot.Simulation(arena="corner", network=neuro.Controller())
    sim.run(0.2)
    text = repr(sim)
    assert text.startswith("<Simulation arena='corner' wheels='friction' mechanics='lab'")
    assert "t=0.20 s" in text and "rows>" in text and "ir_drives_inputs=True" in text
    assert repr(sim.trace).startswith(f"<Trace {len(sim.trace)} rows")
    assert repr(neuro.Controller()).startswith("<Controller 'network': ")
    assert repr(neuro.Braitenberg()) == "<Braitenberg gain=7 bias=0>"


# -- replaying a row ---------------------------------------------------------------------------


def test_a_sweep_row_replays_as_the_same_trial(tmp_path) -> None:
    """``experiments.trial(row)`` rebuilds a swept corner trial (weights, bias, index, seed,
    stop rule) and ends where the sweep measured it; ``keep_traces`` keeps those traces."""
    from experiments.sweep import SweepError
    from robot import measure, metrics

    out = tmp_path / "s"
    df = experiments.sweep("corner", weights={"H1>H1": [3.0, 5.4]}, biases={"H3": 1.5},
                           angles=60, trials=2, seconds=4.0, progress=False, out=out,
                           keep_traces=1)  # fmt: skip
    assert len(df) == 4
    for _, row in df.iterrows():
        sim = experiments.trial(row)
        assert sim.controller.weight("H1>H1") == row["w:H1>H1"] and sim.controller.bias("H3") == 1.5
        assert sim.seed == row["seed"]
        start = measure.corner_start(60.0, sim.seed)
        got = metrics.corner_measures(sim.trace, start.distance).as_dict()
        for name in ("escaped", "escape_time_s", "total_turn_deg", "wall_contacts"):
            assert got[name] == row[name] or (got[name] != got[name] and row[name] != row[name])
    kept = sorted((out / "traces").rglob("*.parquet"))
    assert len(kept) == 2 and all(p.name == "trial-0.parquet" for p in kept)
    back = robot.Trace.load(kept[0])
    assert len(back) > 0 and back.state_size > 0
    # trisphere replay opens a kept trace: the lab builds its simulation from it.
    from app import server
    from app.sim import replay
    from app.sim.state import SimSettings

    run = replay.read_run(kept[0])
    _, settings, _ = replay.simulation_for(
        run, kept[0].name, SimSettings(), server.default_simulation, server.default_controller
    )
    assert settings.arena == "corner"
    with pytest.raises(SweepError, match="^keep_traces needs out"):
        experiments.sweep("corner", trials=1, keep_traces=1)
    with pytest.raises(SweepError, match="^keep_traces must be >= 1"):
        experiments.sweep("corner", trials=1, keep_traces=0, out=tmp_path / "t")
    assert not (tmp_path / "t").exists()


def test_a_row_of_the_corner_experiment_replays(network_file: Path) -> None:
    from robot import measure

    ref = measure.corner_trial("braitenberg", 90.0, 3, seconds=3.0, options={"gain": 5, "bias": 1})
    row = ref.row() | {"seconds": 3.0}
    sim = experiments.trial(row)
    assert (sim.controller.gain, sim.controller.bias) == (5.0, 1.0)
    assert sim.trace["x_m"][-1] == ref.trace["x_m"][-1] and len(sim.trace) == len(ref.trace)
    with pytest.raises(ValueError, match="a tuning trial draws from another seed"):
        experiments.trial(row | {"seed": row["seed"] + 1})
    with pytest.raises(ValueError, match="replays corner trials"):
        experiments.trial({"experiment": "avoidance", "controller": "network", "index": 0})
    with pytest.raises(ValueError, match="pass network="):
        experiments.trial(row | {"controller": "network", "network": "mine.toml"})
