"""The headless experiments on short configurations: their summaries' numbers, checked
against the paper's statements with tolerances that can fail."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot import experiments
from robot.experiments import ablation, adapter, corner, fig3, fig4


@pytest.fixture(scope="module")
def fig3_numbers(tmp_path_factory):
    out = tmp_path_factory.mktemp("fig3")
    (section,) = experiments.run_sections("fig3", out, seconds_scale=0.5, progress=False)
    assert (out / "figures" / "fig3.png").stat().st_size > 10_000
    assert (out / "traces" / "fig3.csv").read_text().startswith("t,segment,mode,I1")
    return section.numbers


def test_fig3_cpg_frequency_and_phase(fig3_numbers):
    n = fig3_numbers
    assert n["frequency_hz"] == pytest.approx(0.8, rel=0.05)
    assert n["lead_SR_deg"] == pytest.approx(90, abs=15)
    assert n["lead_SL_deg"] == pytest.approx(-90, abs=15)
    assert n["amp_M3_SR"] > 0.5 and n["amp_M5_SL"] > 0.5


def test_fig3_wheel_levels_and_motion(fig3_numbers):
    n = fig3_numbers
    for seg in ("F", "F2"):
        assert n[f"M4_{seg}"] == pytest.approx(-1, abs=0.1)
        assert n[f"M6_{seg}"] == pytest.approx(-1, abs=0.1)
        assert abs(n[f"M2_{seg}"]) < 0.05
        # about 0.19 m/s straight ahead on wheels
        assert n[f"speed_{seg}_mps"] > 0.1
    assert abs(n["turn_F_deg"]) < 10
    # F2 starts with the legs settling back from the gait into the stance, which turns it a bit
    assert abs(n["turn_F2_deg"]) < 30
    for seg in ("SR", "SL"):
        for motor in ("M2", "M4", "M6"):
            assert abs(n[f"{motor}_{seg}"]) < 0.05
    # The legs move the robot (which way is reported, not asserted: see the summary).
    for seg in ("SR", "SL"):
        assert math.hypot(n[f"left_{seg}_m"], n[f"forward_{seg}_m"]) > 0.02


def test_fig4a_transformation(tmp_path):
    n = fig4.run_a(tmp_path, seconds_scale=0.5).numbers
    assert n["transformed"]
    assert 0 < n["transform_time_s"] < 2.0
    assert np.allclose(n["legs_end_deg"], n["stance_deg"], atol=5)
    assert np.all(np.asarray(n["legs_start_deg"]) < 10)
    assert n["height_end_m"] > n["height_start_m"]


def test_fig4b_mrc_turns_left_once_and_escapes(tmp_path):
    n = fig4.run_b(tmp_path).numbers
    assert n["MRC/first_seen_side"] == "right"
    assert n["MRC/first_turn"] == "left"
    assert n["MRC/escaped"] and n["MRC/episodes"] == 1
    assert n["MRC/largest_turn_deg"] > 90
    assert n["mrc_memory_s"] > 0.1  # the turn outlasts the IR stimulus
    assert not n["Braitenberg/escaped"]
    assert not n[f"{adapter.NO_RECURRENCE}/escaped"]


def test_fig4c_legs_swing_and_move(tmp_path):
    n = fig4.run_c(tmp_path, seconds_scale=0.5).numbers
    assert n["leg_swing_deg"][1] == pytest.approx(n["commanded_swing_deg"], rel=0.3)
    assert n["leg_swing_deg"][2] == pytest.approx(n["commanded_swing_deg"], rel=0.3)
    assert math.hypot(n["left_m"], n["forward_m"]) > 0.02


@pytest.fixture(scope="module")
def corner_runs(tmp_path_factory):
    out1 = tmp_path_factory.mktemp("corner1")
    out2 = tmp_path_factory.mktemp("corner2")
    kw = {"trials": 4, "progress": False, "angles": (90.0,)}
    (one,) = experiments.run_sections("corner", out1, jobs=1, **kw)
    (two,) = experiments.run_sections("corner", out2, jobs=2, **kw)
    return one, two, out1, out2


def test_corner_identical_for_any_number_of_jobs(corner_runs):
    one, two, out1, out2 = corner_runs
    assert repr(one.numbers["rows"]) == repr(two.numbers["rows"])  # NaN-safe equality
    a = (out1 / "traces" / "corner_trials.csv").read_text()
    assert a == (out2 / "traces" / "corner_trials.csv").read_text()
    assert len(a.splitlines()) == 1 + len(corner.CONTROLLERS) * 4


def test_corner_summary_numbers(corner_runs):
    n = corner_runs[0].numbers
    for c in corner.CONTROLLERS:
        key = f"{c}/90"
        assert 0 <= n[f"{key}/success_rate"] <= 1
        low, high = n[f"{key}/success_ci"]
        assert 0 <= low <= n[f"{key}/success_rate"] <= high <= 1
    assert n["MRC/90/success_rate"] >= n["Braitenberg/90/success_rate"]
    assert n["MRC/90/success_rate"] == 1.0
    assert n["MRC/90/single_turn"] >= 3
    mean, low, high = n["MRC/90/t_escape"]
    assert low <= mean <= high < corner.TRIAL_SECONDS
    assert "Wilson" in corner_runs[0].markdown
    # Without its recurrent synapses the same network dithers: many short turns, no one-turn
    # escape (the paper: "needs to turn several times").
    norec = f"{adapter.NO_RECURRENCE}/90"
    assert n[f"{norec}/episodes"][0] > 5 * n["MRC/90/episodes"][0]
    assert n[f"{norec}/single_turn"] == 0
    assert n[f"{norec}/largest_turn_deg"][0] < 0.5 * n["MRC/90/largest_turn_deg"][0]


def test_corner_trials_are_seeded_by_condition_and_index():
    a = corner.start_pose(90.0, corner.TrialSpec("MRC", 90.0, 0).seed)
    b = corner.start_pose(90.0, corner.TrialSpec("MRC", 90.0, 1).seed)
    assert a != b
    assert a == corner.start_pose(90.0, corner.TrialSpec("MRC", 90.0, 0).seed)
    for i in range(50):
        x, y, yaw, d = corner.start_pose(60.0, corner.TrialSpec("MRC", 60.0, i).seed)
        assert corner.START_DISTANCE[0] - 0.2 < d < corner.START_DISTANCE[1] + 0.2
        assert abs(math.degrees(math.atan2(y, x))) < 30  # inside the 60 deg sector


def test_ablation_table(tmp_path):
    section = ablation.run(tmp_path, trials=2, progress=False)
    n = section.numbers
    for b in ("forward", "turning", "obstacle avoidance", "transformation"):
        assert n[f"full/{b}"], b
    assert not n["without:MRC/forward"] and not n["without:MRC/turning"]
    assert n["without:MRC/transformation"]
    assert n["without:VRN/forward"] and n["without:VRN/turning"]
    assert n[f"{adapter.NO_RECURRENCE}/sidestepping"] and n[f"{adapter.NO_RECURRENCE}/turning"]
    for c in ("without:CPG", "without:PSN", "Braitenberg"):
        assert not n[f"{c}/sidestepping"]
        assert n[f"{c}/forward"]
    for c in ablation.REMOVALS:
        assert 0 < n[f"{c}/survive"] < len(ablation.BEHAVIOURS) or c == "without:VRN"
    assert "| without MRC |" in section.markdown


def test_run_writes_summary_and_rejects_unknown(tmp_path):
    with pytest.raises(ValueError, match="unknown experiment"):
        experiments.run("fig5", tmp_path)
    with pytest.raises(ValueError):
        experiments.run("fig3", tmp_path, jobs=0)
    path = experiments.run("fig4a", tmp_path, seconds_scale=0.5, progress=False)
    assert path == tmp_path / "summary.md"
    text = path.read_text()
    assert "Fig. 4(a)" in text and "figures/fig4a.png" in text
    assert (tmp_path / "figures" / "fig4a.png").exists()
    assert set(experiments.EXPERIMENTS) == {
        *fig3.__name__.split(".")[-1:],
        "fig4a",
        "fig4b",
        "fig4c",
        "corner",
        "ablation",
        "all",
    }


def test_all_writes_every_section(tmp_path):
    path = experiments.run(
        "all", tmp_path, trials=1, seconds_scale=0.25, progress=False, angles=(90.0,)
    )
    assert path == tmp_path / "results.md"
    text = path.read_text()
    assert "--seconds-scale 0.25" in text and "--angles 90" in text
    for title in ("Fig. 3", "Fig. 4(a)", "Fig. 4(b)", "Fig. 4(c)", "Corner", "Ablation"):
        assert f"## {title}" in text
    for name in ("fig3", "fig4a", "fig4b", "fig4c", "corner_trajectories", "corner_measures"):
        assert f"figures/{name}.png" in text
        assert (tmp_path / "figures" / f"{name}.png").exists()


def test_each_leg_column_follows_its_own_motor_neuron() -> None:
    """The left front leg is driven by M5 and the right one by M3 (robot.mapping); the
    recorded columns must say so (they once labelled the left leg "M3")."""
    from robot.experiments.recording import LEG_MOTORS, Segment, run_schedule

    sim = adapter.make_sim(arena="flat", controller=None, seed=0)
    trace = run_schedule(sim, [Segment("legs", 8.0, (-1.0, -1.0, 1.0, 0.0, 0.0))])
    cols = trace.columns()
    settled = trace.t > 2.0
    for leg in ("M3", "M5"):
        angle = cols[f"leg_{leg}_rad"][settled]
        corr = {m: abs(np.corrcoef(angle, cols[m][settled])[0, 1]) for m in ("M3", "M5")}
        other = "M5" if leg == "M3" else "M3"
        # Measured: 0.97 with its own neuron, 0.14-0.17 with the other one.
        assert corr[leg] > 0.68 and corr[leg] - corr[other] > 0.55, corr
    assert LEG_MOTORS == ("M1", "M5", "M3")
