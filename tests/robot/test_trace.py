"""robot.Trace: the one recorded run (schema, files, metadata) and rewinding a simulation to
any of its rows."""

import json
import math

import numpy as np
import pandas as pd
import pytest

import neuro
import robot
from robot import trace as tr

FIXED = ["run", "time_s", "mode", "x_m", "y_m", "z_m", "yaw_rad", "roll_rad", "pitch_rad",
         "I1", "I2", "I3", "I4", "I5", "autonomous"]  # fmt: skip
SENSORS = ["ir_left_m", "ir_right_m", "ir_left_p", "ir_right_p", "leg_M1_rad", "leg_M3_rad",
           "leg_M5_rad", "lid_M7_rad", "tilt_rad", "wheel_M2_rad_s", "wheel_M4_rad_s",
           "wheel_M6_rad_s",
           *(f"damage_{p}" for p in ("M1", "M2", "M3", "M4", "M5", "M6", "M7", "IR1", "IR2")),
           *(f"detect_{p}" for p in ("M1", "M2", "M3", "M4", "M5", "M6", "M7", "IR1", "IR2")),
           "learned_D4_M2", "learned_D6_M2",
           "wall_contacts"]  # fmt: skip
POSE = ("x_m", "y_m", "z_m", "yaw_rad", "roll_rad", "pitch_rad")


def schedule(sim, k):
    """Autonomous in the corner, then legs, a sidestep switch, and closing."""
    if k == 0:
        sim.ir_drives_inputs = True
    if k == 120:
        sim.ir_drives_inputs = False
        sim.inputs = [-1, -1, 1, 0, 0]
    if k == 200:
        sim.inputs = [-1, -1, 1, 0, 1]
    if k == 260:
        sim.inputs = [-1, -1, 0, 1, 0]


def run(sim, start, stop):
    for k in range(start, stop):
        schedule(sim, k)
        sim.step()


@pytest.fixture(scope="module")
def corner_run():
    sim = robot.Simulation(arena="corner", seed=3)
    run(sim, 0, 320)
    return sim, sim.trace.copy()


def test_columns_units_and_conventions(corner_run):
    sim, trace = corner_run
    cols = list(trace.columns)
    assert cols[: len(FIXED)] == FIXED
    assert cols[-len(SENSORS) :] == SENSORS
    neurons = cols[len(FIXED) : -len(SENSORS)]
    hidden = [n for n in neurons if n.startswith("H")]
    assert hidden == [f"H{i}" for i in sorted(int(n[1:]) for n in hidden)]
    assert neurons[-7:] == [f"M{i}" for i in range(1, 8)]
    assert set(neurons) | set(neuro.INPUTS) == set(sim.controller.neurons)
    # One row per control period.
    assert len(trace) == 320
    assert np.allclose(np.diff(trace["time_s"]), 1 / neuro.CONTROL_HZ)
    df = trace.to_pandas()
    assert set(df["mode"].cat.categories) == set(tr.MODES)
    assert df["wall_contacts"].dtype == np.int64 and df["run"].dtype == np.int64
    assert set(df["autonomous"].unique()) == {0, 1}
    assert df["wall_contacts"].is_monotonic_increasing and df["wall_contacts"].max() > 0
    # Nothing in range reads NaN, never -1; the proximity is then 0.
    blind = df["ir_left_m"].isna()
    assert blind.any() and (~blind).any()
    assert (df.loc[blind, "ir_left_p"] == 0).all()
    seen = df.loc[~blind]
    ir_range = sim.params.ir_range
    assert np.allclose(seen["ir_left_p"], np.clip(1 - seen["ir_left_m"] / ir_range, 0, 1))
    assert (df[["ir_left_m", "ir_right_m"]].dropna() > 0).all().all()
    # I1 follows the left proximity while autonomous (the MRC's convention I = 2p - 1).
    auto = df[df["autonomous"] == 1]
    assert np.allclose(auto["I1"], 2 * auto["ir_left_p"] - 1)
    assert {"wheeled", "legged"} <= set(df["mode"])
    # The pose columns agree with the simulation's pose.
    assert (trace["x_m"][-1], trace["y_m"][-1], trace["yaw_rad"][-1]) == pytest.approx(sim.pose)


def test_each_leg_column_follows_its_own_motor_neuron_best():
    sim = robot.Simulation(controller=neuro.Controller(optional_synapses=True))
    sim.inputs = [-1, -1, 1, 0, 0]
    sim.run(2.0)
    sim.trace.clear()
    sim.run(8.0)
    t = sim.trace
    assert (t["I3"] == 1).all()  # walking on the legs (the rear one swings too)
    lag = 1  # the servo follows its target one control period later
    for own in ("M1", "M3", "M5"):
        leg = t[f"leg_{own}_rad"][lag:]
        corr = {m: abs(np.corrcoef(leg, t[m][:-lag])[0, 1]) for m in ("M1", "M3", "M5")}
        assert corr[own] >= 0.95, corr
        assert all(corr[own] > c + 0.1 for m, c in corr.items() if m != own), (own, corr)


def test_restore_reproduces_the_recorded_rows_and_truncates(corner_run):
    _, ref = corner_run
    sim = robot.Simulation(arena="corner", seed=3)
    run(sim, 0, 320)
    for row in (40, 150, 230):
        sim.restore(sim.trace, row)
        assert len(sim.trace) == row + 1
        assert sim.time == pytest.approx(ref["time_s"][row], abs=1e-12)
        run(sim, row + 1, 320)
        assert np.abs(sim.trace.values(*POSE) - ref.values(*POSE)).max() <= 1e-9
        assert (sim.trace["wall_contacts"] == ref["wall_contacts"]).all()
        assert (sim.trace["mode"] == ref["mode"]).all()
        assert np.allclose(sim.trace.values("M4", "M6", "H1"), ref.values("M4", "M6", "H1"))


def test_restore_into_a_simulation_of_another_seed_takes_the_traces_seed(corner_run):
    """The IR noise of the later periods follows from the seed: with the target's own seed
    the continuation drifted 2.0-2.2 cm from the recorded run."""
    _, ref = corner_run
    sim = robot.Simulation(arena="corner", seed=11)
    sim.restore(ref, 100)
    assert sim.seed == 3 and sim.trace.meta["seed"] == 3
    run(sim, 101, 320)
    for column in ("x_m", "y_m", "ir_left_m", "ir_right_m", "H1", "M4"):
        np.testing.assert_array_equal(sim.trace[column], ref[column], err_msg=column)


def test_restore_then_other_inputs_is_a_branch(corner_run):
    _, ref = corner_run
    sim = robot.Simulation(arena="corner", seed=3)
    sim.restore(ref, 100)  # a trace of another simulation object, same model
    assert len(sim.trace) == 101 and sim.trace is not ref
    assert sim.ir_drives_inputs
    sim.ir_drives_inputs = False
    sim.inputs = [1, -1, 0, 0, 0]  # turn right instead
    sim.run(2.0)
    moved = np.hypot(sim.trace["x_m"][-1] - ref["x_m"][150], sim.trace["y_m"][-1] - ref["y_m"][150])
    assert moved > 0.05
    assert len(ref) == 320  # the source trace is untouched


@pytest.mark.parametrize(
    "other, message",
    [
        (dict(arena="flat"), "another model"),
        (dict(arena="corner", wheels="rollers"), "another model"),
        (dict(arena="corner", arena_config=robot.ArenaConfig(corner_angle_deg=60)), "another"),
        (dict(arena="corner", controller=neuro.Braitenberg()), "other neurons"),
        (dict(arena="corner", controller=neuro.Controller(without={"CPG"})), "other neurons"),
    ],
)
def test_restore_refuses_a_trace_of_another_model_or_controller(corner_run, other, message):
    _, ref = corner_run
    sim = robot.Simulation(**other)
    before = sim.data.qpos.copy()
    with pytest.raises(ValueError, match=message):
        sim.restore(ref, 10)
    assert np.array_equal(sim.data.qpos, before)


def test_restore_refuses_rows_outside_and_tables_without_state(corner_run, tmp_path):
    _, ref = corner_run
    sim = robot.Simulation(arena="corner", seed=3)
    with pytest.raises(ValueError, match="outside"):
        sim.restore(ref, 320)
    ref.to_csv(tmp_path / "run.csv")
    with pytest.raises(ValueError, match="no simulation state"):
        sim.restore(robot.Trace.load(tmp_path / "run.csv"), 5)
    assert sim.restore(ref, -1) is None and len(sim.trace) == 320


def test_parquet_keeps_table_state_and_metadata_exactly(corner_run, tmp_path):
    sim, ref = corner_run
    path = tmp_path / "run.parquet"
    ref.to_parquet(path)
    back = robot.Trace.load(path)
    assert back.columns == ref.columns
    assert np.array_equal(back.values(*ref.columns[3:]), ref.values(*ref.columns[3:]), True)
    assert (back["mode"] == ref["mode"]).all()
    assert np.array_equal(back.state, ref.state)
    meta = back.meta
    assert meta["arena"] == "corner" and meta["wheels"] == "friction" and meta["seed"] == 3
    assert meta["package"] and meta["model"]["fingerprint"] == sim.fingerprint
    assert meta["arena_config"]["corner_angle_deg"] == sim.arena_config.corner_angle_deg
    assert meta["robot"]["shell_radius"] == sim.params.shell_radius
    synapses = {(s, t): w for s, t, w in meta["controller"]["synapses"]}
    assert synapses[("H1", "H1")] == 5.4 and synapses[("H2", "H1")] == -3.55
    assert meta["controller"]["kind"] == "network"
    # A fresh simulation branches from the file and reproduces the original.
    fresh = robot.Simulation(arena="corner", seed=3)
    fresh.restore(back, 200)
    run(fresh, 201, 320)
    assert np.abs(fresh.trace.values(*POSE) - ref.values(*POSE)).max() <= 1e-9
    # pandas reads the file directly too.
    df = pd.read_parquet(path)
    assert list(df.columns) == [*ref.columns, "state"] and len(df) == 320


def test_csv_is_tidy_and_loads_back(corner_run, tmp_path):
    _, ref = corner_run
    path = tmp_path / "run.csv"
    ref.to_csv(path)
    text = path.read_text()
    assert text.splitlines()[0] == ",".join(ref.columns)
    assert "NaN" in text and ",nan," not in text and "True" not in text
    df = pd.read_csv(path)
    assert df["ir_left_m"].isna().sum() == np.isnan(ref["ir_left_m"]).sum()
    back = robot.Trace.load(path)
    assert back.columns == ref.columns and back.state_size == 0
    np.testing.assert_allclose(back.values("x_m", "M4"), ref.values("x_m", "M4"), rtol=1e-8)


def test_load_refuses_damaged_foreign_and_newer_files(corner_run, tmp_path):
    _, ref = corner_run
    good = tmp_path / "good.parquet"
    ref.to_parquet(good)
    cases = {
        "cut.parquet": good.read_bytes()[: good.stat().st_size // 2],
        "noise.parquet": b"PAR1" + bytes(range(256)) * 4,
        "text.csv": b"hello,world\n1,2\n",
        "binary.csv": bytes(range(256)),
    }
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(ValueError, match=name) as err:
            robot.Trace.load(tmp_path / name)
        assert "\n" not in str(err.value)
    import pyarrow.parquet as pq

    table = pq.read_table(good)
    pq.write_table(table.replace_schema_metadata({}), tmp_path / "foreign.parquet")
    with pytest.raises(ValueError, match="not a trisphere trace"):
        robot.Trace.load(tmp_path / "foreign.parquet")
    meta = json.loads(table.schema.metadata[tr.META_KEY])
    meta["format"] = tr.FORMAT + 1
    newer = table.replace_schema_metadata({tr.META_KEY: json.dumps(meta).encode()})
    pq.write_table(newer, tmp_path / "newer.parquet")
    with pytest.raises(ValueError, match="newer"):
        robot.Trace.load(tmp_path / "newer.parquet")


def test_braitenberg_and_module_ablations_record_their_own_neurons():
    for ctrl in (neuro.Braitenberg(), neuro.Controller(without={"VRN", "CPG"})):
        sim = robot.Simulation(controller=ctrl)
        sim.run(0.4)
        names = set(tr.neuron_columns(ctrl.neurons))
        assert set(sim.trace.neurons) == names
        assert not np.isnan(sim.trace.values(*names)).any()
        assert sim.trace.meta["controller"]["name"] == ctrl.name


def test_reset_and_controller_change_start_a_new_trace(sim):
    sim.run(0.4)
    assert len(sim.trace) == 10
    sim.reset()
    assert len(sim.trace) == 0
    sim.run(0.2)
    sim.controller = neuro.Braitenberg()
    assert len(sim.trace) == 0 and "H1" not in sim.trace.columns
    sim.run(0.2)
    assert not math.isnan(sim.trace["M4"][-1])


# -- bounded reading ----------------------------------------------------------------------------


def tiled(ref, rows, state=None, **meta):
    """``ref``'s rows repeated to ``rows`` rows (constant runs compress to almost nothing), with
    ``state`` (rows, k) in place of its own and ``meta`` over its metadata."""
    data = np.resize(ref._data[: len(ref)], (rows, len(ref.columns)))
    state = np.resize(ref.state, (rows, ref.state_size)) if state is None else state
    return tr.Trace.from_arrays(ref.neurons, data, state, {**ref.meta, **meta})


def refused(path, *words):
    with pytest.raises(ValueError) as err:
        robot.Trace.load(path)
    message = str(err.value)
    assert "\n" not in message and message.startswith(str(path)), message
    for word in words:
        assert word in message, message
    return message


def test_the_lab_s_twenty_minutes_of_state_are_the_rows_a_file_may_hold():
    from app.sim import history

    assert tr.MAX_ROWS == history.MAX_LOG_ROWS * history.STATE_PARTS == 20 * 60 * 25


def test_more_rows_than_the_limit_are_refused_from_the_footer(corner_run, tmp_path, monkeypatch):
    """A run of constant rows compresses to a few kB whatever its length (three million rows
    fit in 110 kB): the rows are counted from the footer, before anything is decoded."""
    import pyarrow.parquet as pq

    _, ref = corner_run
    path = tmp_path / "long.parquet"
    tiled(ref, tr.MAX_ROWS + 1).to_parquet(path)
    decoded = []
    monkeypatch.setattr(pq.ParquetFile, "read", lambda *a, **k: decoded.append(a))
    monkeypatch.setattr(pq, "read_table", lambda *a, **k: decoded.append(a))
    refused(path, f"at most {tr.MAX_ROWS} rows")
    assert decoded == []
    monkeypatch.undo()
    tiled(ref, tr.MAX_ROWS).to_parquet(path)
    assert len(robot.Trace.load(path)) == tr.MAX_ROWS


def test_a_decoded_size_beyond_the_limit_is_refused_from_the_footer(corner_run, tmp_path):
    _, ref = corner_run
    k = tr.MAX_STATE_SIZE
    rows = tr.MAX_DECODED_BYTES // (8 * k) + 1
    layout = {"mujoco": k}
    meta = {"model": {**ref.meta["model"], "state_layout": layout}}
    path = tmp_path / "wide.parquet"
    tiled(ref, rows, np.zeros((rows, k)), **meta).to_parquet(path)
    refused(path, "decoded", f"{tr.MAX_DECODED_BYTES // 1_000_000} MB")


@pytest.mark.parametrize("what", ["state too large", "state against model", "neurons"])
def test_state_size_and_neurons_are_checked_before_decoding(corner_run, tmp_path, what):
    _, ref = corner_run
    path = tmp_path / "odd.parquet"
    if what == "neurons":
        names = [f"X{i}" for i in range(neuro.files.MAX_NEURONS + 1)]
        data = np.zeros((3, len(tr.columns((*names, *tr.MOTORS)))))
        tr.Trace.from_arrays((*names, *tr.MOTORS), data, np.zeros((3, 2)), ref.meta).to_parquet(
            path
        )
        refused(path, "neurons")
        return
    k = tr.MAX_STATE_SIZE + 1 if what == "state too large" else ref.state_size + 1
    tiled(ref, 5, np.zeros((5, k))).to_parquet(path)
    refused(path, "state")


@pytest.mark.parametrize("where", ["state", "time_s", "run"])
def test_a_non_finite_state_or_count_is_refused_in_one_line(corner_run, tmp_path, where):
    """NaN in a row's state once reached *Resume from here* ("cannot convert float NaN to
    integer"); the file is refused when it is read instead."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    _, ref = corner_run
    bad = ref.copy()
    if where == "state":
        bad._state[7, 3] = np.nan
    elif where == "time_s":
        bad._data[7, bad.index[where]] = np.inf
    path = tmp_path / "nan.parquet"
    bad.to_parquet(path)
    if where == "run":  # a count of NaN: a float column where the lab writes integers
        table = pq.read_table(path)
        runs = np.where(np.arange(len(bad)) == 7, np.nan, 0.0)
        i = table.column_names.index("run")
        pq.write_table(table.set_column(i, "run", pa.array(runs)), path)
    refused(path, "row 7", "finite")


def test_a_compressed_csv_is_not_inflated(corner_run, tmp_path):
    """pandas would decompress ``run.csv.gz`` (a CSV bomb); a trace's CSV is read as it is, and
    at most MAX_ROWS rows of it."""
    import gzip

    _, ref = corner_run
    text = tiled(ref, tr.MAX_ROWS + 1).to_csv()
    path = tmp_path / "run.csv.gz"
    path.write_bytes(gzip.compress(text.encode()))
    refused(path, "not a readable CSV")
    path = tmp_path / "run.csv"
    path.write_text(text)
    refused(path, f"at most {tr.MAX_ROWS} rows")


def test_a_column_given_twice_is_one_sentence(corner_run, tmp_path):
    import pyarrow.parquet as pq

    _, ref = corner_run
    path = tmp_path / "twice.parquet"
    ref.to_parquet(path)
    table = pq.read_table(path)
    pq.write_table(table.append_column("x_m", table.column("x_m")), path)
    refused(path, "2 columns x_m")


def test_a_mode_column_that_decodes_past_the_limit_is_refused_before_it_is_expanded(
    corner_run, tmp_path
):
    """One 200 kB mode name repeated on 1,000 rows: a dictionary page of 200 kB that zstd makes
    ~100 kB, whose footer states 0.2 MB but which decodes to 200 MB of strings. Refused from
    what it would decode to; the decoder's memory stays small (a process of its own)."""
    import subprocess
    import sys

    import pyarrow as pa
    import pyarrow.parquet as pq

    _, ref = corner_run
    real = tmp_path / "real.parquet"
    tiled(ref, 1000).to_parquet(real)
    table = pq.read_table(real)
    mode = pa.array(["dormant" + "x" * 200_000] * table.num_rows, type=pa.string())
    table = table.set_column(table.column_names.index("mode"), "mode", mode)
    path = tmp_path / "mode.parquet"
    pq.write_table(table, path, compression="zstd")
    assert path.stat().st_size < 1_000_000
    script = (
        "import sys, pyarrow as pa, robot\n"
        "try:\n    robot.Trace.load(sys.argv[1])\n"
        "except ValueError as exc:\n    print(exc)\n"
        "print(pa.default_memory_pool().max_memory())\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script, str(path)], capture_output=True, text=True, check=True
    )
    message, peak = done.stdout.strip().splitlines()
    assert message.startswith(str(path)) and "decoded" in message, message
    assert int(peak) < 20_000_000  # measured 4 MB; 207 MB when the strings were expanded


def _varint(v):
    out = bytearray()
    while True:
        out.append((v & 0x7F) | (0x80 if v > 0x7F else 0))
        v >>= 7
        if not v:
            return bytes(out)


def _lie_in_a_page_header(path, column, values, claimed):
    """Rewrite the first data page of ``column`` to claim ``claimed`` values instead of
    ``values`` (a count of as many bytes), leaving the footer as it was."""
    import pyarrow.parquet as pq

    from robot import bounded_parquet as bp

    footer = pq.ParquetFile(path).metadata.row_group(0)
    chunk = next(
        footer.column(c) for c in range(footer.num_columns)
        if footer.column(c).path_in_schema == column
    )  # fmt: skip
    raw = bytearray(path.read_bytes())
    at = chunk.data_page_offset
    old, new = b"\x15" + _varint(2 * values), b"\x15" + _varint(2 * claimed)  # field 1, i32
    assert len(old) == len(new)
    k = bytes(raw[at : at + 4096]).index(old, 2)
    raw[at + k : at + k + len(old)] = new
    path.write_bytes(bytes(raw))
    assert bp._Compact(bytes(raw[at : at + 4096])).struct()[5][1] == claimed  # it says so now


@pytest.mark.parametrize("column", ["time_s", "state.list.element"])
def test_a_page_header_that_claims_other_values_than_its_footer_is_refused_before_decoding(
    corner_run, tmp_path, monkeypatch, column
):
    """The footer is a real run's; one data page claims one value more than its rows hold."""
    import pyarrow.parquet as pq

    _, ref = corner_run
    rows = 10
    path = tmp_path / "lie.parquet"
    ref.copy(0, rows).to_parquet(path)
    values = rows * (1 if column == "time_s" else ref.state_size)
    _lie_in_a_page_header(path, column, values, values + 1)
    decoded = []
    monkeypatch.setattr(pq.ParquetFile, "read", lambda *a, **k: decoded.append(a))
    monkeypatch.setattr(pq, "read_table", lambda *a, **k: decoded.append(a))
    refused(path, "damaged")
    assert decoded == []
