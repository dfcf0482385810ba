"""experiments.sweep and `trisphere sweep`: grids, seeds, identical tables for any engine and
any number of workers, resume, outputs, bad input (one line, exit 2, nothing written), Ray."""

from __future__ import annotations

import importlib
import math

import numpy as np
import pandas as pd
import pytest

from app.cli import main
from robot import batch, measure

sw = importlib.import_module("experiments.sweep")  # experiments.sweep is also the function
sw_store = importlib.import_module("experiments.sweep.store")
sw_engines = importlib.import_module("experiments.sweep.engines")

TINY = {
    "weights": {"H1>H1": [2.0, 5.4], "H1>H2": "-3.55,-1"},
    "controllers": "network,braitenberg",
    "angles": [60, 90],
    "trials": 2,
    "seconds": 1.5,
    "progress": False,
}
"""(4 weight cells x 2 angles + 2 baseline cells) x 2 trials = 20 short trials."""


@pytest.fixture(scope="module")
def tiny() -> pd.DataFrame:
    return sw.sweep("corner", workers=2, **TINY)


# ----------------------------------------------------------------------- axes and grids
def test_weight_and_bias_axes_parse_lists_and_ranges_and_refuse_bad_syntax_by_name():
    """Weight and bias axes take lists ("2,4,5.4") and ranges ("lo:hi:n"), tied synapses
    together; each malformed axis is refused with a message saying what is wrong."""
    assert sw.parse_weight("H1>H1=2,4,5.4") == ((("H1", "H1"),), (2.0, 4.0, 5.4))
    assert sw.parse_weight(" H1 > H2 = -6:-1:3") == ((("H1", "H2"),), (-6.0, -3.5, -1.0))
    # Synapses that take each value together: the MRC's two self connections.
    assert sw.parse_weight("H1>H1, H2>H2=0,8") == ((("H1", "H1"), ("H2", "H2")), (0.0, 8.0))
    assert sw.parse_bias("H3=0.5") == ("H3", (0.5,))
    assert sw.parse_values("0:1:11")[3] == 0.3  # printed values, not 0.30000000000000004
    for bad, message in [
        ("H1H1=1", "expected SRC>TGT"),
        ("H1>H1=", "no values"),
        ("H1>H1=1,x", "not a number"),
        ("H1>H1=1,nan", "finite"),
        ("H1>H1=1,1", "repeat"),
        ("H1>H1=0:1", "lo:hi:n"),
        ("H1>H1=0:1:0", "1..1000"),
        ("H1>H1=0:1:2.5", "whole number"),
        ("H1>H1,H1>H1=1", "named twice"),
        ("H1>H1,=1", "expected SRC>TGT"),
    ]:
        with pytest.raises(sw.SweepError, match=message):
            sw.parse_weight(bad)
    with pytest.raises(sw.SweepError, match="expected NEURON="):
        sw.parse_bias("H3")


def test_grid_order_columns_and_baseline():
    grid = sw.make_grid("corner", **{k: v for k, v in TINY.items() if k != "progress"})
    conds = grid.conditions()
    assert len(conds) == 4 * 2 + 2 and grid.size == 20
    # The last axis varies fastest; braitenberg has no weight axes.
    assert [c.weights for c in conds[:2]] == [
        ((("H1", "H1"), 2.0), (("H1", "H2"), -3.55)),
        ((("H1", "H1"), 2.0), (("H1", "H2"), -1.0)),
    ]
    assert conds[-1].controller == "braitenberg" and conds[-1].weights == ()
    assert len({c.id for c in conds}) == len(conds)
    cols = grid.columns(conds[-1])
    assert math.isnan(cols["w:H1>H1"]) and cols["angle_deg"] == 90.0
    # The paper's weights are the base values marked on the heat maps.
    assert [(a[0], a[2]) for a in grid.axes()][:2] == [("w:H1>H1", 5.4), ("w:H1>H2", -3.55)]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"weights": ["H1>H99=1"]}, "no neuron 'H99'"),
        ({"weights": ["H1>H9=1"]}, "no synapse H1 -> H9"),
        ({"weights": ["H1>H1=1"], "controllers": "no-memory"}, "no synapse H1 -> H1"),
        ({"biases": ["H1=1"], "controllers": "braitenberg"}, "no weights or biases"),
        ({"biases": ["I1=1"]}, "I1 is an input"),
        ({"weights": ["H1>H1=1", "H1>H1=2"]}, "given twice"),
        ({"controllers": "network,robot"}, "unknown controller 'robot'"),
        ({"wheels": "tracks"}, "unknown wheel model"),
        ({"mechanics": "lab,lab"}, "repeat"),
        ({"angles": "90,200"}, "10..170"),
        ({"trials": 0}, "trials must be"),
        ({"seconds": 0}, "seconds must be"),
        ({"weights": ["H1>H1=0:8:200", "H1>H2=-8:0:200"]}, r"add yes=True"),
        ({"network": "no/such/file.toml"}, "network: no network file"),
        ({"network": 3}, "network must be a neuro.Controller"),
    ],
)
def test_bad_grids_are_refused_with_one_clear_message(kwargs, message):
    with pytest.raises(sw.SweepError, match=message):
        sw.make_grid("corner", **kwargs)


def test_errors_name_the_python_argument_and_the_cli_the_flag():
    """The same mistakes, in Python and within ``cli_names`` (as ``trisphere sweep``)."""
    cases = [
        ({"weights": {"H1>H1": [1, 1]}}, "weights['H1>H1']: values repeat",
         "--weight H1>H1: values repeat"),
        ({"biases": ["H3=1,x"]}, "biases['H3']: not a number", "--bias H3: not a number"),
        ({"angles": [90, 200]}, "angles: corner angles must", "--angles: corner angles must"),
        ({"seconds": -1}, "seconds must be in", "--seconds must be in"),
        ({"network": "nope.toml"}, "network: no network file", "--network: no network file"),
    ]  # fmt: skip
    for kwargs, python, cli in cases:
        with pytest.raises(sw.SweepError) as info:
            sw.make_grid("corner", **kwargs)
        assert str(info.value).startswith(python), info.value
        with sw.cli_names(), pytest.raises(sw.SweepError) as info:
            sw.make_grid("corner", **kwargs)
        assert str(info.value).startswith(cli), info.value
    with pytest.raises(sw.SweepError, match="^address needs engine='ray'"):
        sw.sweep("corner", address="auto")


def test_one_value_stands_for_a_list_of_one():
    """A scalar where a list is taken: a weight, a bias, an angle."""
    grid = sw.make_grid("corner", weights={"H1>H1": 4.0, ("H2", "H2"): 3}, biases={"H3": 0},
                        angles=60, trials=1)  # fmt: skip
    listed = sw.make_grid("corner", weights={"H1>H1": [4.0], ("H2", "H2"): [3]},
                          biases={"H3": [0]}, angles=[60], trials=1)  # fmt: skip
    assert grid.as_dict() == listed.as_dict()
    assert [c.weights for c in grid.conditions()] == [((("H1", "H1"), 4.0), (("H2", "H2"), 3.0))]
    assert grid.angles == (60.0,)


def test_tied_synapses_form_one_axis():
    grid = sw.make_grid("corner", weights=["H1>H1,H2>H2=2,5.4", "H1>H2,H2>H1=-3.55,-1"], trials=1)
    conds = grid.conditions()
    assert len(conds) == 4
    assert dict(conds[1].weights) == {("H1", "H1"): 2.0, ("H2", "H2"): 2.0,
                                      ("H1", "H2"): -1.0, ("H2", "H1"): -1.0}  # fmt: skip
    assert [a[0] for a in grid.axes()] == ["w:H1>H1,H2>H2", "w:H1>H2,H2>H1"]
    assert [a[2] for a in grid.axes()] == [5.4, -3.55]  # the paper's, marked on the maps
    with pytest.raises(sw.SweepError, match=r"weights\['H1>H1'\] is given twice"):
        sw.make_grid("corner", weights=["H1>H1,H2>H2=1", "H1>H1=2"])
    df = sw.sweep("corner", weights={"H1>H1,H2>H2": [5.4]}, trials=1, seconds=1.0,
                  progress=False)  # fmt: skip
    ref = measure.corner_trial("network", 90.0, 0, seconds=1.0)
    assert df.loc[0, "w:H1>H1,H2>H2"] == 5.4 and df.loc[0, "seed"] == ref.seed
    assert df.loc[0, "total_turn_deg"] == ref.measures.total_turn_deg


def test_a_big_grid_runs_with_yes_and_unknown_experiments_are_refused():
    grid = sw.make_grid("corner", weights=["H1>H1=0:8:200", "H1>H2=-8:0:200"], yes=True)
    assert grid.size == 200 * 200 * 20
    with pytest.raises(sw.SweepError, match="unknown experiment"):
        sw.make_grid("maze")


# ----------------------------------------------------------------------- results
def test_the_table_has_a_row_per_trial_with_every_parameter(tiny):
    assert len(tiny) == 20
    for column in ("experiment", "condition", "controller", "wheels", "mechanics", "angle_deg",
                   "seconds", "w:H1>H1", "w:H1>H2", "index", "seed", "escaped", "single_turn",
                   "error"):  # fmt: skip
        assert column in tiny.columns
    assert tiny["error"].isna().all()
    assert tiny.groupby("condition").size().eq(2).all()


def test_seeds_come_from_condition_and_index_alone(tiny):
    """Every weight cell meets the same starts (common random numbers), and the cell of the
    paper's weights is corner_trial itself, trial for trial."""
    net = tiny[tiny["controller"] == "network"]
    assert net.groupby(["angle_deg", "index"])["seed"].nunique().eq(1).all()
    assert net.groupby(["angle_deg", "index"])["start_x_m"].nunique().eq(1).all()
    paper = net[(net["w:H1>H1"] == 5.4) & (net["w:H1>H2"] == -3.55)]
    for row in paper.to_dict("records"):
        ref = measure.corner_trial("network", row["angle_deg"], row["index"], seconds=1.5)
        for key, value in ref.row().items():
            assert row[key] == value or (value != value and row[key] != row[key]), key


def test_identical_table_for_any_workers_and_batch_size(tiny):
    one = sw.sweep("corner", workers=1, batch_size=3, **TINY)
    pd.testing.assert_frame_equal(one, tiny)


def test_resume_skips_what_is_there_and_ends_with_the_same_table(tmp_path, tiny, monkeypatch):
    out = tmp_path / "s"
    first = sw.sweep("corner", out=out, **TINY | {"trials": 1})
    assert len(first) == 10
    with pytest.raises(sw.SweepError, match="add resume=True"):
        sw.sweep("corner", out=out, **TINY)
    ran = []
    real = sw.CornerSweep.run

    def counting(self, specs, threads=None, on_done=None):
        ran.extend(s.index for s in specs)
        return real(self, specs, threads, on_done)

    monkeypatch.setattr(sw.CornerSweep, "run", counting)
    again = sw.sweep("corner", out=out, resume=True, **TINY)
    assert sorted(set(ran)) == [1] and len(ran) == 10  # only trial 1 of each condition ran
    pd.testing.assert_frame_equal(again, tiny)
    # On disk: the same table, read back by pandas as one dataset.
    disk = pd.read_parquet(out / "results.parquet")
    assert len(disk) == 20 and set(disk.columns) == set(tiny.columns)
    # A resume with nothing left to do runs nothing and returns the table.
    ran.clear()
    pd.testing.assert_frame_equal(sw.sweep("corner", out=out, resume=True, **TINY), tiny)
    assert ran == []
    # Results of another grid are refused.
    with pytest.raises(sw.SweepError, match="another grid"):
        sw.sweep("corner", out=out, resume=True, **TINY | {"weights": {"H2>H2": [1.0, 2.0]}})


def test_outputs_summary_and_heat_maps(tmp_path):
    out = tmp_path / "o"
    sw.sweep("corner", out=out, **TINY)
    summary = pd.read_csv(out / "summary.csv")
    assert len(summary) == 10 and (summary["n"] == 2).all()
    assert {"single_turn_rate", "single_turn_low", "escaped_count"} <= set(summary.columns)
    assert "| w:H1>H1 |" in (out / "summary.md").read_text()
    for name in ("sweep_single_turn", "sweep_escaped"):
        for ext in ("png", "svg"):
            assert (out / "figures" / f"{name}.{ext}").stat().st_size > 1000
    assert (out / "sweep.json").exists()


def test_a_store_part_is_written_whole_and_a_trial_is_counted_once(tmp_path, tiny):
    store = sw.Store(tmp_path)
    part = tiny.head(4)
    store.write(part, {"code": "x"})
    store.write(part, {"code": "x"})  # the same batch again: the same file, no duplicates
    store.write(tiny.iloc[2:6], {"code": "x"})  # overlapping rows: counted once
    assert len(store.parts()) == 2
    assert not list((tmp_path / "results.parquet").glob(".*"))
    back = store.read()
    assert len(back) == 6
    np.testing.assert_array_equal(back["seed"], tiny["seed"].iloc[:6])


def test_a_store_part_is_read_bounded_by_what_it_decodes_to(tmp_path, tiny, monkeypatch):
    """A part whose text decodes past the limit (one long error repeated, which the file keeps
    once), or holds more rows than a batch, is refused in one line when a sweep resumes."""
    monkeypatch.setattr(sw_store, "MAX_PART_BYTES", 2_000_000)
    store = sw.Store(tmp_path)
    rows = tiny.head(4).copy()
    rows["error"] = "x" * 600_000  # 2.4 MB once decoded, a few kB in the file
    path = store.write(rows, {"code": "x"})
    assert path.stat().st_size < 100_000
    with pytest.raises(sw.SweepError) as err:
        store.read()
    assert "\n" not in str(err.value) and "decoded" in str(err.value)
    path.unlink()
    many = pd.concat([tiny] * (batch.MAX_BATCH // len(tiny) + 1), ignore_index=True)
    many["index"] = np.arange(len(many))
    store.write(many, {"code": "x"})
    with pytest.raises(sw.SweepError, match=f"at most {batch.MAX_BATCH}"):
        store.read()


# ----------------------------------------------------------------------- command line
def test_cli_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "never"
    cases = [
        ["--weight", "H1>H99=1,2"],
        ["--weight", "H1H1=1"],
        ["--weight", "H1>H1=0:10:200", "--weight", "H1>H2=0:-10:200"],
        ["--controller", "brain"],
        ["--engine", "ray", "--address", "127.0.0.1:1"],
        ["--engine", "spark"],
        ["--trials", "0"],
        ["--workers", "0"],
        ["--controller", ","],
        ["--angles", "90,90"],
        ["--seconds", "inf"],
    ]
    for extra in cases:
        with pytest.raises(SystemExit) as exc:
            main(["sweep", "corner", "--out", str(out), *extra])
        assert exc.value.code == 2, extra
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "error" in err, (extra, err)
        assert not out.exists(), extra


def test_an_address_that_answers_but_is_no_ray_cluster_is_one_line_and_writes_nothing(
    tmp_path, capsys, monkeypatch
):
    """Something listens at the address (it accepts and hangs up), so the TCP check passes,
    and ``ray.init`` would retry for minutes: the join is probed from a separate process
    that gives up after RAY_JOIN_TIMEOUT_S (5 s here), before anything is written."""
    import socket
    import threading

    pytest.importorskip("ray")
    monkeypatch.setattr(sw_engines, "RAY_JOIN_TIMEOUT_S", 5.0)
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]

    def hang_up() -> None:
        while True:
            try:
                conn, _ = server.accept()
            except OSError:
                return
            conn.close()

    threading.Thread(target=hang_up, daemon=True).start()
    out = tmp_path / "never"
    try:
        with pytest.raises(SystemExit) as exc:
            main(["sweep", "corner", "--engine", "ray", "--address", f"127.0.0.1:{port}",
                  "--out", str(out), "--quiet"])  # fmt: skip
    finally:
        server.close()
    assert exc.value.code == 2
    err = capsys.readouterr().err
    # Our line, whatever Ray says: a Ray that times out or one that refuses the driver
    # (Ray 2.61 asks for an authentication token first) both end in it.
    assert err.count("\n") == 1, err
    assert f"cannot join the Ray cluster at 127.0.0.1:{port}: " in err, err
    assert not out.exists()


def test_cli_runs_a_sweep(tmp_path, capsys):
    out = tmp_path / "cli"
    argv = ["sweep", "corner", "--out", str(out), "--weight", "H1>H1=3,5.4", "--trials", "1",
            "--seconds", "1", "--quiet"]  # fmt: skip
    assert main(argv) == 0
    assert "results:" in capsys.readouterr().out
    df = pd.read_parquet(out / "results.parquet")
    assert sorted(df["w:H1>H1"]) == [3.0, 5.4]
    assert main([*argv, "--resume"]) == 0


def test_network_file_sweep(tmp_path):
    import neuro

    path = tmp_path / "mine.toml"
    neuro.save(neuro.Controller(weights={("H1", "H1"): 4.0}), path)
    df = sw.sweep("corner", network=path, biases=["H1=0,0.2"], trials=1, seconds=1.0,
                  progress=False)  # fmt: skip
    assert set(df["network"]) == {"mine.toml"} and df["network_sha"].str.len().eq(16).all()
    with pytest.raises(sw.SweepError, match="^network replaces"):
        sw.make_grid("corner", network=path, controllers="no-memory")
    # The same network as a Controller or as its TOML text: the same table, named by the
    # network (a file is named by its name).
    ctrl = neuro.load(path)
    for network in (ctrl, neuro.files.dumps(ctrl)):
        again = sw.sweep("corner", network=network, biases=["H1=0,0.2"], trials=1,
                         seconds=1.0, progress=False)  # fmt: skip
        assert set(again["network"]) == {ctrl.name}
        cols = ["total_turn_deg", "seed", "network_sha"]
        pd.testing.assert_frame_equal(again[cols], df[cols])


# ----------------------------------------------------------------------- Ray
def test_ray_engine_gives_the_identical_table_and_retries_a_dead_worker(
    tiny, tmp_path, monkeypatch
):
    pytest.importorskip("ray", reason="Ray is not installed (pip install 'trisphere-lab[ray]')")
    marker = tmp_path / "crashed"
    monkeypatch.setenv(sw.CRASH_ENV, str(marker))  # the first task's worker dies
    out = tmp_path / "ray"
    df = sw.sweep("corner", engine="ray", workers=2, out=out, **TINY)
    assert marker.exists()  # a worker did die, and its batch was run again
    pd.testing.assert_frame_equal(df, tiny)
    assert len(pd.read_parquet(out / "results.parquet")) == len(tiny)


def test_avoidance_sweeps_over_controllers_but_not_weights(tmp_path):
    df = sw.sweep("avoidance", controllers="network,braitenberg", trials=1, seconds=1.0,
                  progress=False, out=tmp_path)  # fmt: skip
    assert list(df["controller"]) == ["network", "braitenberg"]
    assert df["angle_deg"].isna().all() and "contacts_per_min" in df.columns
    assert (tmp_path / "summary.md").exists()
    with pytest.raises(sw.SweepError, match="cannot sweep weights"):
        sw.make_grid("avoidance", weights=["H1>H1=1"])
    with pytest.raises(sw.SweepError, match="no corner angles"):
        sw.make_grid("avoidance", angles="90")
