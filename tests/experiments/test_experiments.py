"""The headless experiments on short configurations: their tables and numbers, checked against
the paper's statements with tolerances that can fail, and the files they write."""

from __future__ import annotations

import importlib
import math

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

import experiments
import robot
from experiments import ablation, avoidance, corner, fig4, stats
from robot import measure, metrics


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


def test_fig3_writes_its_figure_traces_and_tables_and_a_summary_naming_them(fig3_run):
    """Fig. 3 writes a PNG over 10 kB, an SVG, its traces and tables (segments F, SR, SL, F2) and a
    summary that names each file."""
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


@pytest.fixture(scope="module")
def fig4a_run():
    return experiments.run("fig4a", seconds_scale=0.5, progress=False)


def test_fig4a_transforms_in_under_1_9_s_to_the_stance_and_rises_over_7_mm(fig4a_run):
    """From legs under 10 deg to the stance (within 5 deg) in under 1.9 s (measured 1.36 s),
    the body over 7 mm higher (measured 15.0 -> 16.1 cm), with the IR inputs clear."""
    result = fig4a_run
    n = result.numbers
    assert n["transformed"]
    assert 0 < n["transform_time_s"] < 1.9  # measured 1.36 s, 0.5 s of it the rest check
    assert np.allclose(n["legs_end_deg"], n["stance_deg"], atol=5)
    assert np.all(np.asarray(n["legs_start_deg"]) < 10)
    assert n["height_end_m"] > n["height_start_m"] + 0.007  # measured 15.0 -> 16.1 cm
    assert isinstance(result.figures["fig4a"], Figure)
    values = result.tables["fig4a"].set_index("metric")["value"]
    assert values["transformed"] == 1 and values["transform_time"] == n["transform_time_s"]
    assert values["drift_until_transformed"] == n["drift_until_transformed_m"]
    trace = result.traces["fig4a"]
    assert (trace[["I1", "I2"]].to_numpy() == fig4.CLEAR).all()  # the IR inputs clear


def test_fig4a_expands_in_place_with_the_ir_inputs_clear(fig4a_run):
    """From I4 = 0 to the transformed mode the body moves 2.1 cm (the paper's I1 = I2 = 0
    gives the same): the wheel neurons command drive all along, but the wheels stay free
    until the robot stands transformed."""
    n = fig4a_run.numbers
    assert n["drift_until_transformed_m"] < fig4.DRIFT_MAX_M  # measured 0.021 m
    assert n["zero_ir_drift_until_transformed_m"] == pytest.approx(
        n["drift_until_transformed_m"], abs=0.005
    )
    assert n["front_drive_while_opening"] > 0.5  # measured 0.80: commanded, not applied


@pytest.mark.parametrize(("wheels", "mechanics"), [("rollers", "lab"), ("friction", "paper")])
def test_fig4a_expands_in_place_for_the_other_wheels_and_mechanics(wheels, mechanics):
    """Measured 2.2 cm (rollers) and 1.3 cm (the paper's mechanics), transformed in 0.8 s."""
    n = fig4.run_a(wheels=wheels, mechanics=mechanics).numbers
    assert n["final_mode"] == "wheeled"
    assert n["drift_until_transformed_m"] < fig4.DRIFT_MAX_M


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
    assert n["no-memory/episodes"] > 16  # measured 24
    table = section.tables["fig4b"]
    assert table["controller"].tolist() == list(corner.CONTROLLERS)
    assert table["escaped"].tolist() == [1, 0, 0]
    assert set(section.traces) == {"fig4b_network", "fig4b_no-memory", "fig4b_braitenberg"}
    assert (
        "H1" in section.traces["fig4b_network"] and "H1" not in section.traces["fig4b_braitenberg"]
    )


def test_fig4c_shows_both_mechanics_side_by_side():
    section = fig4.run_c(seconds_scale=0.5)
    n = section.numbers
    for mech in ("lab", "paper"):
        swing = n[f"{mech}/leg_swing_deg"]
        assert swing[1] == pytest.approx(n[f"{mech}/commanded_swing_deg"], rel=0.3)
        assert swing[2] == pytest.approx(n[f"{mech}/commanded_swing_deg"], rel=0.3)
    # Measured over 6 s: lab 0.078 m/s to the right, paper 0.023 m/s (0.30 of it).
    assert n["lab/lateral_speed_mps"] > 0.054
    assert 0.016 < n["paper/lateral_speed_mps"] < 0.42 * n["lab/lateral_speed_mps"]
    assert abs(n["lab/left_m"]) > 15 * abs(n["lab/forward_m"])  # measured 22 times
    table = section.tables["fig4c"]
    assert list(table.columns) == ["mechanics", "metric", "value", "unit"]
    assert table.groupby("mechanics").size().to_dict() == {"lab": 9, "paper": 9}
    right = table[table["metric"] == "right"].set_index("mechanics")["value"]
    assert right["paper"] == -n["paper/left_m"] and right["lab"] == -n["lab/left_m"]
    assert set(section.traces) == {"fig4c_lab", "fig4c_paper"}
    for name in ("fig4c_lab", "fig4c_paper"):
        meta = section.traces[name].attrs["trisphere"]
        assert meta["mechanics"] == name.removeprefix("fig4c_")


SMALL_GRID = ({"gain": 7.0, "bias": 0.0}, {"gain": 3.5, "bias": 1.0})


@pytest.fixture(scope="module")
def corner_runs(tmp_path_factory):
    kw = {
        "trials": 4,
        "progress": False,
        "angles": (90.0,),
        "wheels": ("friction",),
        "tuning_trials": 2,
        "grid": SMALL_GRID,
    }
    one = corner.run(jobs=1, **kw)
    two = corner.run(jobs=2, **kw)
    outs = [tmp_path_factory.mktemp(f"corner{i}") for i in (1, 2)]
    for section, out in zip((one, two), outs, strict=True):
        experiments.write(experiments.Result("corner", [section], section.render()), out)
    return one, two, *outs


def test_corner_identical_for_any_number_of_jobs(corner_runs):
    one, two, out1, out2 = corner_runs
    for name in one.tables:
        pd.testing.assert_frame_equal(one.tables[name], two.tables[name])
        a = (out1 / "tables" / f"{name}.csv").read_text()
        assert a == (out2 / "tables" / f"{name}.csv").read_text()
    assert len(one.tables["corner_trials"]) == len(corner.CONTROLLERS) * 4
    assert len(one.tables["corner_tuning"]) == len(SMALL_GRID) * 2


def test_corner_trials_are_the_measure_procedure(corner_runs):
    trials = corner_runs[0].tables["corner_trials"]
    row = trials[(trials["controller"] == "no-memory") & (trials["index"] == 2)].iloc[0]
    same = measure.corner_trial("no-memory", 90.0, 2, keep_trace=False).row()
    assert row["seed"] == metrics.trial_seed("corner/no-memory/90", 2) == same["seed"]
    for key, value in same.items():
        assert row[key] == (int(value) if isinstance(value, bool) else value) or (
            isinstance(value, float) and math.isnan(value) and math.isnan(row[key])
        ), key
    assert math.isnan(row["gain"]) and math.isnan(row["bias"])  # not a Braitenberg
    for column in ("escaped", "stuck", "single_turn"):
        assert trials[column].dtype == np.int8


def test_corner_baseline_is_tuned_on_seeds_of_its_own(corner_runs):
    section = corner_runs[0]
    tuning = section.tables["corner_tuning"]
    trials = section.tables["corner_trials"]
    # Every member met the same tuning starts, from the tuning labels ...
    for m in SMALL_GRID:
        sel = tuning[(tuning["gain"] == m["gain"]) & (tuning["bias"] == m["bias"])]
        assert sel["seed"].tolist() == [
            metrics.trial_seed("tuning/corner/braitenberg/90", i) for i in range(2)
        ]
    # ... which no evaluation trial uses.
    assert set(tuning["seed"]).isdisjoint(trials["seed"])
    # The member evaluated is the one the criterion ranks first on the tuning trials.
    summary = section.tables["corner_tuning_summary"]
    key = [(-r.escaped, r.episodes, r.escape_time_s if r.escaped else math.inf, i)
           for i, r in enumerate(summary.itertuples())]  # fmt: skip
    first = summary.iloc[min(key)[-1]]
    assert summary["chosen"].tolist() == [int(i == min(key)[-1]) for i in range(len(summary))]
    evaluated = trials[trials["controller"] == "braitenberg"]
    assert set(evaluated["gain"]) == {first["gain"]} and set(evaluated["bias"]) == {first["bias"]}
    assert section.numbers["best/friction/gain"] == first["gain"]
    n = first["n"]
    assert n == 2 and summary["escaped"].between(0, n).all()


def test_tuning_and_evaluation_seeds_never_overlap_at_the_defaults():
    grid_labels = {
        measure.corner_condition("braitenberg", a, stage=measure.TUNING) for a in corner.ANGLES
    }
    tuning = {metrics.trial_seed(c, i) for c in grid_labels for i in range(corner.TUNING_TRIALS)}
    evaluation = {
        metrics.trial_seed(measure.corner_condition(k, a), i)
        for k in corner.CONTROLLERS
        for a in corner.ANGLES
        for i in range(corner.TRIALS)
    }
    assert len(evaluation) == len(corner.CONTROLLERS) * len(corner.ANGLES) * corner.TRIALS
    assert tuning.isdisjoint(evaluation)
    runs = {metrics.trial_seed(measure.avoidance_condition(), i) for i in range(avoidance.RUNS)}
    tuned = {
        metrics.trial_seed(measure.avoidance_condition(measure.TUNING), i)
        for i in range(avoidance.TUNING_RUNS)
    }
    assert runs.isdisjoint(tuned)


def test_corner_numbers_are_the_trials_table_summed(corner_runs):
    """The section's numbers and Wilson intervals are what its trials table says (the
    behaviour itself, over enough trials, is :func:`test_corner_claims_over_24_trials`)."""
    section = corner_runs[0]
    n = section.numbers
    trials = section.tables["corner_trials"]
    for kind in ("network", "no-memory"):
        sel = trials[trials["controller"] == kind]
        key = f"friction/{kind}/90/"
        assert n[key + "escaped"] == sel["escaped"].mean()
        assert n[key + "single_turn"] == sel["single_turn"].mean()
        assert n[key + "episodes"] == pytest.approx(sel["episodes"].mean())
    s = section.tables["corner_summary"]
    rates = s[s["interval"] == "wilson"].set_index(["controller", "metric"])
    net = trials[trials["controller"] == "network"]
    low, _ = stats.wilson(int(net["escaped"].sum()), len(net))
    assert rates.loc[("network", "escaped"), "ci_low"] == pytest.approx(low)


def test_corner_tests_are_one_sided_fisher_tests_holm_adjusted(corner_runs):
    section = corner_runs[0]
    tests = section.tables["corner_tests"]
    assert len(tests) == len(corner.BASELINES) * len(corner.OUTCOMES)
    assert set(tests["alternative"]) == {"greater"}
    for r in tests.itertuples():
        _, p = stats.fisher(
            r.network_count, r.network_n, r.baseline_count, r.baseline_n, alternative="greater"
        )
        assert r.p_value == p
        assert r.network_better == int(r.p_adjusted < stats.ALPHA)
    for outcome in corner.OUTCOMES:
        sel = tests[tests["outcome"] == outcome]
        assert np.array_equal(sel["p_adjusted"], stats.holm(sel["p_value"]))
    # The summary reports each test in a row of its own, with its counts and p-values.
    r = tests[(tests["outcome"] == "escaped") & (tests["baseline"] == "no-memory")].iloc[0]
    row = (
        f"| friction | 90 | network without MRC memory | escaped | {r.network_count}/"
        f"{r.network_n} | {r.baseline_count}/{r.baseline_n} | {stats.fmt_p(r.p_value)} | "
        f"{stats.fmt_p(r.p_adjusted)} | {'yes' if r.network_better else 'no'} |"
    )
    assert row in section.body


def test_corner_states_whether_the_memoryless_robot_sometimes_gets_stuck(corner_runs):
    section = corner_runs[0]
    n = section.numbers
    trials = section.tables["corner_trials"]
    base = n["stuck_claim/friction/controller"]
    assert base == corner.best_memoryless(trials, "friction")
    sel = trials[trials["controller"] == base]
    assert n["stuck_claim/friction/stuck"] == sel["stuck"].sum()
    k, total = int(sel["stuck"].sum()), len(sel)
    assert f"stuck in {k}/{total} trials" in section.body


CLAIM_TRIALS = 24
"""Trials per controller behind the corner's claims: 7 of 24 trials may go the other way
before a bound at 70 % of the measured rate fails, so no single chaotic trial decides."""


def test_corner_claims_over_24_trials():
    """The paper's corner claim at 90 deg, 24 seeded trials a controller on the batch engine:
    the network escapes (measured 24/24, 23 in one turn) and every memoryless controller gets
    stuck (the network without its memory and both Braitenberg settings: 24/24 stuck, 0
    escapes); bounds at 70 % of those rates, and the network's escapes beat each baseline's
    in a one-sided Fisher test at p < 1e-6 (24/24 against 0/24: p = 3e-14)."""
    from robot import corner_batch

    controllers = {
        "network": (),
        "no-memory": (),
        "braitenberg 7/0": (("gain", 7.0), ("bias", 0.0)),
        "braitenberg 3.5/1": (("gain", 3.5), ("bias", 1.0)),
    }
    counts = {}
    for name, options in controllers.items():
        kind = name.split()[0]
        specs = [
            corner_batch.CornerSpec(kind=kind, angle=90.0, index=i, options=options)
            for i in range(CLAIM_TRIALS)
        ]
        done = corner_batch.corner_trials(specs)
        counts[name] = {
            k: sum(bool(getattr(t.measures, k)) for t in done)
            for k in ("escaped", "stuck", "single_turn")
        }
    bound = math.ceil(0.7 * CLAIM_TRIALS)
    assert counts["network"]["escaped"] >= bound, counts
    assert counts["network"]["single_turn"] >= math.ceil(0.7 * 23), counts
    for name in list(controllers)[1:]:
        assert counts[name]["stuck"] >= bound, (name, counts)
        _, p = stats.fisher(
            counts["network"]["escaped"], CLAIM_TRIALS, counts[name]["escaped"], CLAIM_TRIALS,
            alternative="greater",
        )  # fmt: skip
        assert p < 1e-6, (name, counts, p)


@pytest.fixture(scope="module")
def avoidance_run():
    return avoidance.run(
        trials=2,
        tuning_trials=1,
        wheels=("friction",),
        grid=SMALL_GRID,
        seconds_scale=0.5,
        progress=False,
    )


def test_avoidance_runs_are_paired_and_the_measure_procedure(avoidance_run):
    runs = avoidance_run.tables["avoidance_runs"]
    assert len(runs) == len(corner.CONTROLLERS) * 2
    # Every controller meets the same arena and start in run i.
    for i in (0, 1):
        sel = runs[runs["index"] == i]
        assert sel["obstacle_seed"].nunique() == 1 and sel["start_x_m"].nunique() == 1
        assert sel["seed"].iloc[0] == metrics.trial_seed("avoidance", i)
    row = runs[(runs["controller"] == "network") & (runs["index"] == 1)].iloc[0]
    same = measure.avoidance_run("network", 1, seconds=30.0, keep_trace=False).row()
    for key, value in same.items():
        assert row[key] == (int(value) if isinstance(value, bool) else value), key
    assert (runs["contacts"] == runs["wall_contacts"] + runs["obstacle_contacts"]).all()
    assert runs["left_arena"].dtype == np.int8 and runs["left_arena"].sum() == 0


def test_avoidance_network_against_the_baselines(avoidance_run):
    n = avoidance_run.numbers
    # Measured over these two 30 s runs: the network 13 contacts/min, the memoryless network
    # 96 and the tuned Braitenberg 106; the network never stuck, the baselines 10.6 and 10.4 s.
    net = n["friction/network/contacts_per_min"]
    assert net < 0.2 * n["friction/no-memory/contacts_per_min"]
    assert net < 0.2 * n["friction/braitenberg/contacts_per_min"]
    assert n["friction/network/stuck_s"] == 0
    assert n["friction/no-memory/stuck_s"] > 7 and n["friction/braitenberg/stuck_s"] > 7
    tuning = avoidance_run.tables["avoidance_tuning"]
    runs = avoidance_run.tables["avoidance_runs"]
    assert set(tuning["seed"]).isdisjoint(runs["seed"])
    chosen = avoidance_run.tables["avoidance_tuning_summary"].query("chosen == 1").iloc[0]
    evaluated = runs[runs["controller"] == "braitenberg"]
    assert set(evaluated["gain"]) == {chosen["gain"]} and set(evaluated["bias"]) == {chosen["bias"]}
    diff = avoidance_run.tables["avoidance_paired"].set_index(["baseline", "metric"])
    assert diff.loc[("no-memory", "contacts_per_min"), "difference"] == pytest.approx(
        n["friction/network/contacts_per_min"] - n["friction/no-memory/contacts_per_min"]
    )


def test_every_ablation_keeps_exactly_the_behaviours_expected_of_it():
    """Each removed module costs the behaviours it drives and no others (without MRC: forward and
    turning; without CPG or PSN: sidestepping); the tables are complete and tidy."""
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
        ({"name": "corner", "tuning_trials": 0}, "tuning trials must be >= 1"),
        ({"name": "corner", "angles": (90.0, 200.0)}, "corner angles must be in"),
        ({"name": "corner", "angles": ()}, "at least one corner angle"),
        ({"name": "fig3", "seconds_scale": 0}, "seconds_scale must be in"),
        ({"name": "corner", "wheels": ("tracks",)}, "unknown wheel model 'tracks'"),
        ({"name": "corner", "wheels": ("friction", "friction")}, "wheel models repeat"),
        ({"name": "corner", "wheels": ()}, "at least one wheel model"),
        ({"name": "fig4c", "mechanics": "yars"}, "unknown mechanics 'yars'"),
    ):
        with pytest.raises(ValueError, match=message):
            experiments.run(**kwargs)
    assert set(experiments.EXPERIMENTS) == {
        "fig3",
        "fig4a",
        "fig4b",
        "fig4c",
        "corner",
        "avoidance",
        "ablation",
        "memory",
        "damage",
        "evolve",
        "all",
    }
    with pytest.raises(ValueError, match="repeats a member"):
        corner.run(grid=SMALL_GRID * 2)
    with pytest.raises(ValueError, match="gain must be a finite number > 0"):
        avoidance.run(grid=[{"gain": 0.0, "bias": 0.0}])


@pytest.mark.parametrize(
    "module", ["ablation", "avoidance", "corner", "damage_recovery", "evolution", "memory"]
)
def test_each_experiment_checks_its_counts_and_durations_in_one_place(module):
    """Called directly, not through experiments.run, every experiment refuses a bad count or
    duration before it simulates (experiments.schedule's checks)."""
    run = importlib.import_module(f"experiments.{module}").run
    with pytest.raises(ValueError, match="trials must be >= 1, got 0"):
        run(trials=0)
    with pytest.raises(ValueError, match="trials must be >= 1, got 2.5"):
        run(trials=2.5)
    with pytest.raises(ValueError, match="seconds_scale must be in"):
        run(seconds_scale=math.nan)


def test_all_writes_every_section(tmp_path):
    result = experiments.run(
        "all",
        trials=1,
        tuning_trials=1,
        seconds_scale=0.25,
        progress=False,
        angles=(90.0,),
        wheels=("friction",),
        mechanics="paper",
    )
    path = experiments.write(result, tmp_path)
    assert path == tmp_path / "results.md"
    text = path.read_text()
    assert "--seconds-scale 0.25" in text and "--angles 90" in text
    assert "--wheels friction" in text and "--mechanics paper" in text
    for title in (
        "Fig. 3",
        "Fig. 4(a)",
        "Fig. 4(b)",
        "Fig. 4(c)",
        "Corner",
        "Obstacle",
        "Ablation",
    ):
        assert f"## {title}" in text
    for name in (
        "fig3",
        "fig4a",
        "fig4b",
        "fig4c",
        "corner_tuning",
        "corner_trajectories",
        "corner_measures",
        "avoidance",
        "avoidance_tuning",
    ):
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
    # --mechanics reaches every simulation: the traces and the trials say "paper".
    assert result.traces["fig3"].attrs["trisphere"]["mechanics"] == "paper"
    assert result.traces["fig4a"].attrs["trisphere"]["mechanics"] == "paper"
    for name in ("corner_trials", "corner_tuning", "avoidance_runs", "avoidance_tuning"):
        assert set(result.tables[name]["mechanics"]) == {"paper"}, name


def test_memory_sweep_escapes_on_the_paper_s_weights_only():
    """Four cells of the memory sweep, 6 corner trials each: the paper's MRC (self 5.4, cross
    -3.55) escapes in one turn in 5 of 6; without self excitation, or with cross inhibition so
    strong that H1 latches, never (measured 0 of 6 in each)."""
    from experiments import memory

    section = memory.run(
        trials=6, jobs=2, progress=False, self_values=(0.0, memory.PAPER_SELF),
        cross_values=(-8.0, memory.PAPER_CROSS),
    )  # fmt: skip
    cells = section.tables["memory_sweep"].set_index(["self_weight", "cross_weight"])
    paper = cells.loc[(memory.PAPER_SELF, memory.PAPER_CROSS)]
    assert paper["n"] == 6 and paper["single_turn_count"] >= 4
    assert cells["single_turn_count"].sum() - paper["single_turn_count"] <= 1
    assert cells["latches"].tolist() == [1.0, 0.0, 1.0, 0.0]  # cross -8 latches H1
    assert paper["switch_off_I1"] < -0.9  # lets go only when almost nothing is seen
    assert section.numbers["paper_single_turn"] == paper["single_turn_rate"]
    assert isinstance(section.figures["memory_sweep"], Figure)


def test_a_network_text_beyond_the_file_bounds_is_refused_before_anything_runs():
    """experiments.run(network=TEXT) reads TEXT with neuro.files' one reader: a bias of 1e308
    or more neurons than a network file may have is one sentence, before any trial."""
    import neuro

    text = neuro.files.dumps(neuro.Controller())
    extra = "".join(f"X{i} = {{ bias = 0.1 }}\n" for i in range(neuro.files.MAX_NEURONS))
    for bad, words in (
        (text.replace("bias = -2.0", "bias = 1e308", 1), "-20..20"),
        (text + extra, "at most"),
    ):
        with pytest.raises(ValueError, match=words) as info:
            experiments.run("fig3", network=bad, progress=False)
        assert "\n" not in str(info.value)
