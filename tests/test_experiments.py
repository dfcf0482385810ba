"""The headless experiments on short configurations: their tables and numbers, checked against
the paper's statements with tolerances that can fail, and the files they write."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

import experiments
import robot
from experiments import ablation, corner, fig4, stats
from robot import measure


@pytest.fixture(scope="module")
def fig3_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("fig3")
    result = experiments.run("fig3", seconds_scale=0.5, progress=False)
    assert not any(out.iterdir())  # running writes nothing
    assert experiments.write(result, out) == out / "summary.md"
    return result, out


def test_fig3_cpg_frequency_and_phase(fig3_run):
    n = fig3_run[0].numbers
    # Measured: 0.785 Hz, +90.8 and -88.0 deg, amplitudes 0.90.
    assert n["frequency_hz"] == pytest.approx(0.8, rel=0.05)
    assert n["lead_SR_deg"] == pytest.approx(90, abs=15)
    assert n["lead_SL_deg"] == pytest.approx(-90, abs=15)
    assert n["amp_M3_SR"] > 0.63 and n["amp_M5_SL"] > 0.63


def test_fig3_wheel_levels_and_motion(fig3_run):
    result = fig3_run[0]
    n = result.numbers
    for seg in ("F", "F2"):
        assert n[f"M4_{seg}"] == pytest.approx(-1, abs=0.1)
        assert n[f"M6_{seg}"] == pytest.approx(-1, abs=0.1)
        assert abs(n[f"M2_{seg}"]) < 0.05
        assert n[f"speed_{seg}_mps"] > 0.11  # measured 0.166 and 0.176 m/s
    assert abs(n["turn_F_deg"]) < 5
    # F2 starts with the legs settling back from the gait into the stance (measured -7 deg).
    assert abs(n["turn_F2_deg"]) < 10
    for seg in ("SR", "SL"):
        for motor in ("M2", "M4", "M6"):
            assert abs(n[f"{motor}_{seg}"]) < 0.05
        # Measured 0.54 and 0.44 m, mostly sideways (the direction is asserted by the
        # behaviour tests and reported in the summary).
        assert math.hypot(n[f"left_{seg}_m"], n[f"forward_{seg}_m"]) > 0.3
    claims = result.tables["fig3"]
    assert claims["agrees"].dtype == np.int8 and claims["agrees"].tolist() == [1] * len(claims)
    segments = result.tables["fig3_segments"].set_index("segment")
    assert segments.loc["SR", "left_m"] == n["left_SR_m"]


def test_fig3_files(fig3_run):
    result, out = fig3_run
    assert (out / "figures" / "fig3.png").stat().st_size > 10_000
    assert "<svg" in (out / "figures" / "fig3.svg").read_text()[:2000]
    summary = (out / "summary.md").read_text()
    assert summary == result.markdown
    for path in ("figures/fig3.png", "traces/fig3.csv", "tables/fig3.csv"):
        assert path in summary and (out / path).exists()
    assert pd.read_csv(out / "tables" / "fig3_segments.csv")["segment"].tolist() == [
        "F",
        "SR",
        "SL",
        "F2",
    ]


def test_traces_are_robot_traces_plus_a_segment(fig3_run):
    result, out = fig3_run
    trace = result.traces["fig3"]
    columns = robot.Simulation(record=True).trace.columns
    assert tuple(trace.columns) == (*columns, "segment")
    assert trace.attrs["trisphere"]["controller"]["kind"] == "network"
    assert trace["segment"].astype(str).unique().tolist() == ["F", "SR", "SL", "F2"]
    assert len(trace) == round(18.0 * robot.Simulation().control_hz)
    text = (out / "traces" / "fig3.csv").read_text().splitlines()
    assert text[0] == ",".join((*columns, "segment"))
    first = dict(zip(text[0].split(","), text[1].split(","), strict=True))
    assert first["ir_left_m"] == "NaN"  # nothing in range on flat ground
    assert first["autonomous"] == "0" and first["mode"] == "wheeled" and first["segment"] == "F"
    back = pd.read_csv(out / "traces" / "fig3.csv")
    assert np.allclose(back["x_m"], trace["x_m"], rtol=1e-8, atol=1e-12)


def test_fig4a_transformation():
    result = experiments.run("fig4a", seconds_scale=0.5, progress=False)
    n = result.numbers
    assert n["transformed"]
    assert 0 < n["transform_time_s"] < 2.0
    assert np.allclose(n["legs_end_deg"], n["stance_deg"], atol=5)
    assert np.all(np.asarray(n["legs_start_deg"]) < 10)
    assert n["height_end_m"] > n["height_start_m"]
    assert isinstance(result.figures["fig4a"], Figure)
    values = result.tables["fig4a"].set_index("metric")["value"]
    assert values["transformed"] == 1 and values["transform_time"] == n["transform_time_s"]
    assert result.markdown.startswith("# Experiment `fig4a`")


def test_fig4b_network_turns_left_once_and_escapes():
    section = fig4.run_b()
    n = section.numbers
    assert n["network/first_seen_side"] == "right"
    assert n["network/first_turn"] == "left"
    assert n["network/escaped"] and n["network/episodes"] == 1
    assert n["network/largest_turn_deg"] > 90  # measured 129 deg
    assert n["memory_s"] > 0.28  # the turn outlasts the IR stimulus (measured 0.40 s)
    assert not n["braitenberg/escaped"]
    assert not n["no-memory/escaped"]
    assert n["no-memory/episodes"] > 15  # measured 24
    table = section.tables["fig4b"]
    assert table["controller"].tolist() == list(corner.CONTROLLERS)
    assert table["escaped"].tolist() == [1, 0, 0]
    assert set(section.traces) == {"fig4b_network", "fig4b_no-memory", "fig4b_braitenberg"}
    assert (
        "H1" in section.traces["fig4b_network"] and "H1" not in section.traces["fig4b_braitenberg"]
    )


def test_fig4c_legs_swing_and_move():
    n = fig4.run_c(seconds_scale=0.5).numbers
    assert n["leg_swing_deg"][1] == pytest.approx(n["commanded_swing_deg"], rel=0.3)
    assert n["leg_swing_deg"][2] == pytest.approx(n["commanded_swing_deg"], rel=0.3)
    assert math.hypot(n["left_m"], n["forward_m"]) > 0.33  # measured 0.47 m


@pytest.fixture(scope="module")
def corner_runs(tmp_path_factory):
    kw = {"trials": 4, "progress": False, "angles": (90.0,)}
    one = experiments.run("corner", jobs=1, **kw)
    two = experiments.run("corner", jobs=2, **kw)
    outs = [tmp_path_factory.mktemp(f"corner{i}") for i in (1, 2)]
    for result, out in zip((one, two), outs, strict=True):
        experiments.write(result, out)
    return one, two, *outs


def test_corner_identical_for_any_number_of_jobs(corner_runs):
    one, two, out1, out2 = corner_runs
    for name in ("corner_trials", "corner_summary", "corner_tests"):
        pd.testing.assert_frame_equal(one.tables[name], two.tables[name])
        a = (out1 / "tables" / f"{name}.csv").read_text()
        assert a == (out2 / "tables" / f"{name}.csv").read_text()
    assert len(one.tables["corner_trials"]) == len(corner.CONTROLLERS) * 4


def test_corner_trials_are_the_measure_procedure(corner_runs):
    trials = corner_runs[0].tables["corner_trials"]
    row = trials[(trials["controller"] == "no-memory") & (trials["index"] == 2)].iloc[0]
    same = measure.corner_trial("no-memory", 90.0, 2, keep_trace=False).row()
    assert row["seed"] == measure.trial_seed("corner/no-memory/90", 2) == same["seed"]
    for key, value in same.items():
        assert row[key] == (int(value) if isinstance(value, bool) else value) or (
            isinstance(value, float) and math.isnan(value) and math.isnan(row[key])
        ), key
    for column in ("escaped", "stuck", "single_turn"):
        assert trials[column].dtype == np.int8


def test_corner_summary_numbers(corner_runs):
    result = corner_runs[0]
    s = result.tables["corner_summary"]
    rates = s[s["interval"] == "wilson"]
    assert ((rates["ci_low"] <= rates["estimate"]) & (rates["estimate"] <= rates["ci_high"])).all()
    assert rates["ci_low"].min() >= 0 and rates["ci_high"].max() <= 1
    n = result.numbers
    # Measured with these 4 trials: the network escaped 4/4, 3 in one turn, in 1.25 turning
    # episodes with a largest turn of 134 deg; without its memory 0/4, 26 turning episodes
    # with a largest turn of 24 deg.
    assert n["network/90/escaped"] == 1.0
    assert n["network/90/single_turn"] >= 0.75
    assert n["network/90/escaped"] >= n["braitenberg/90/escaped"]
    assert n["no-memory/90/episodes"] > 14 * n["network/90/episodes"]
    assert n["no-memory/90/single_turn"] == 0
    assert n["no-memory/90/largest_turn_deg"] < 0.25 * n["network/90/largest_turn_deg"]
    t = s.set_index(["controller", "metric"]).loc[("network", "escape_time_s")]
    assert t["ci_low"] <= t["estimate"] <= t["ci_high"] < measure.TRIAL_SECONDS
    assert "Wilson" in result.markdown and "Fisher" in result.markdown


def test_corner_tests_are_fisher_tests_bonferroni_adjusted(corner_runs):
    tests = corner_runs[0].tables["corner_tests"]
    assert len(tests) == len(corner.BASELINES) * len(corner.OUTCOMES)
    for r in tests.itertuples():
        _, p = stats.fisher(r.network_count, r.network_n, r.baseline_count, r.baseline_n)
        assert r.p_value == p
        assert r.p_adjusted == min(1.0, p * len(tests))
    # 4/4 against 0/4 escapes: p = 2/70, not significant once adjusted over 4 tests.
    escaped = tests[(tests["outcome"] == "escaped") & (tests["baseline"] == "braitenberg")]
    assert escaped["p_value"].iloc[0] == pytest.approx(2 / 70)
    assert escaped["network_better"].iloc[0] == 0
    assert "Against Braitenberg: the claim is not shown at 90 deg." in corner_runs[0].markdown


def test_ablation_tables():
    section = ablation.run(trials=2, progress=False)
    n = section.numbers
    for b in ("forward", "turning", "obstacle avoidance", "transformation"):
        assert n[f"network/{b}"], b
    assert not n["without MRC/forward"] and not n["without MRC/turning"]
    assert n["without MRC/transformation"]
    assert n["without VRN/forward"] and n["without VRN/turning"]
    assert n["no-memory/sidestepping"] and n["no-memory/turning"]
    for c in ("without CPG", "without PSN", "braitenberg"):
        assert not n[f"{c}/sidestepping"]
        assert n[f"{c}/forward"]
    for c in ablation.REMOVALS:
        assert 0 < n[f"{c}/survive"] < len(ablation.BEHAVIOURS) or c == "without VRN"
    assert "| without MRC |" in section.body and "| Braitenberg |" in section.body
    summary = section.tables["ablation"]
    assert len(summary) == len(ablation.CONDITIONS) * len(ablation.BEHAVIOURS)
    assert (summary["survives"] == summary["expected"]).all()
    tests = section.tables["ablation_tests"]
    assert list(tests.columns) == ["condition", "behaviour", "trial", "metric", "value"]
    assert not summary.isna().any().any() and not tests.isna().any().any()
    escaped = tests[tests["metric"] == "escaped"]
    assert len(escaped) == 2 * len(ablation.CONDITIONS) and set(escaped["value"]) <= {0.0, 1.0}


def test_run_rejects_bad_arguments_before_running():
    for kwargs, message in (
        ({"name": "fig5"}, "unknown experiment 'fig5'"),
        ({"name": "fig3", "jobs": 0}, "jobs must be >= 1"),
        ({"name": "corner", "trials": 0}, "trials must be >= 1"),
        ({"name": "corner", "angles": (90.0, 200.0)}, "corner angles must be in"),
        ({"name": "fig3", "seconds_scale": 0}, "seconds_scale must be in"),
    ):
        with pytest.raises(ValueError, match=message):
            experiments.run(**kwargs)
    assert set(experiments.EXPERIMENTS) == {
        "fig3",
        "fig4a",
        "fig4b",
        "fig4c",
        "corner",
        "ablation",
        "all",
    }


def test_all_writes_every_section(tmp_path):
    result = experiments.run("all", trials=1, seconds_scale=0.25, progress=False, angles=(90.0,))
    path = experiments.write(result, tmp_path)
    assert path == tmp_path / "results.md"
    text = path.read_text()
    assert "--seconds-scale 0.25" in text and "--angles 90" in text
    for title in ("Fig. 3", "Fig. 4(a)", "Fig. 4(b)", "Fig. 4(c)", "Corner", "Ablation"):
        assert f"## {title}" in text
    for name in ("fig3", "fig4a", "fig4b", "fig4c", "corner_trajectories", "corner_measures"):
        assert f"figures/{name}.png" in text
        assert (tmp_path / "figures" / f"{name}.png").exists()
        assert (tmp_path / "figures" / f"{name}.svg").exists()
    for name, df in result.tables.items():
        assert f"tables/{name}.csv" in text, name
        assert (tmp_path / "tables" / f"{name}.csv").exists()
        assert not df.empty
    assert sorted(p.name for p in (tmp_path / "traces").iterdir()) == sorted(
        f"{name}.csv" for name in result.traces
    )
    assert result.numbers["corner/network/90/escaped"] in (0.0, 1.0)
