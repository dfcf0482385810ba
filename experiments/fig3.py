"""Fig. 3 of the paper: wheels forward, sidestep right, sidestep left, wheels again.

Inputs are set by hand as in the paper's first experiment: I1 = I2 = -1 (nothing seen),
I4 = 0 (transformed); I3 switches between wheels (0) and legs (1), I5 between sidestepping
right (0) and left (1). The summary measures what the figure shows, next to what the paper
states: the CPG frequency (about 0.8 Hz), the M3/M5 phase relation (M5 leads M3 by pi/2 when
stepping right, and the reverse when stepping left), the wheel signals (about -1 forward, 0
for free rolling) and, beyond the figure, how far the robot actually moved in each segment
(:func:`robot.metrics.body_frame_displacement`).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

import neuro
from experiments.report import (
    Section,
    figure_file,
    frame,
    new_figure,
    table,
    table_file,
    trace_file,
    verdict,
)
from experiments.schedule import (
    DT,
    Segment,
    check_seconds_scale,
    make_sim,
    pose,
    rows,
    run_schedule,
)
from neuro import analysis
from robot import metrics

SEGMENTS = (
    # label, seconds, (I1, I2, I3, I4, I5)
    ("F", 6.0, (-1.0, -1.0, 0.0, 0.0, 0.0)),
    ("SR", 12.0, (-1.0, -1.0, 1.0, 0.0, 0.0)),
    ("SL", 12.0, (-1.0, -1.0, 1.0, 0.0, 1.0)),
    ("F2", 6.0, (-1.0, -1.0, 0.0, 0.0, 0.0)),
)
"""The schedule: segment label, duration (s), inputs. Sidestep segments span about nine CPG
cycles, so frequency and phase are measured over whole cycles well clear of the switch."""

SETTLE = 2.0
"""Seconds skipped at the start of each segment before measuring: the PSN adds a few control
steps of delay and the push-pull gates and the body need about a second to settle."""

PAPER = {"frequency_hz": 0.8, "lead_SR_deg": 90.0, "lead_SL_deg": -90.0}
FREQ_TOL = 0.05  # relative: the paper says "approximately 0.8 Hz"
PHASE_TOL_DEG = 15.0  # the paper reads pi/2 off a plot
WHEEL_TOL = 0.15  # "about -1" / "zero activation"
SIDESTEP_MIN_M = 0.02  # sideways displacement that counts as a step in a segment
SIDESTEP_MAX_TURN_DEG = 30.0  # heading change in a sidestep segment worth pointing out
WORDS = {"F": "forward", "SR": "sidestep right", "SL": "sidestep left", "F2": "forward again"}


def schedule(seconds_scale: float = 1.0) -> list[Segment]:
    return [Segment(label, s * seconds_scale, inputs) for label, s, inputs in SEGMENTS]


def measure_trace(trace: pd.DataFrame, settle: float = SETTLE) -> dict:
    """Every number of the summary, from a recorded trace with segments."""
    rate = neuro.CONTROL_HZ
    n: dict = {}
    m3, m5 = trace["M3"].to_numpy(), trace["M5"].to_numpy()
    freqs = [analysis.frequency(m3[rows(trace, s, settle)], rate) for s in ("SR", "SL")]
    n["frequency_hz"] = float(np.nanmean(freqs)) if np.isfinite(freqs).any() else math.nan
    n["frequency_SR_hz"], n["frequency_SL_hz"] = freqs
    f = n["frequency_hz"]
    for seg in ("SR", "SL"):
        m = rows(trace, seg, settle)
        n[f"lead_{seg}_deg"] = (
            analysis.phase_lead_deg(m5[m], m3[m], rate, f)
            if math.isfinite(f) and m.sum() > 2
            else math.nan
        )
        n[f"amp_M3_{seg}"] = analysis.amplitude(m3[m])
        n[f"amp_M5_{seg}"] = analysis.amplitude(m5[m])
    n["leg_samples"] = int((rows(trace, "SR", settle) | rows(trace, "SL", settle)).sum())
    p = pose(trace)
    for seg, *_ in SEGMENTS:
        m = rows(trace, seg, settle)
        for motor in ("M2", "M4", "M6"):
            col = trace[motor].to_numpy()[m]
            n[f"{motor}_{seg}"] = float(col.mean()) if m.any() else math.nan
        whole = rows(trace, seg)
        fwd, left, dyaw = metrics.body_frame_displacement(p[whole])
        n[f"forward_{seg}_m"], n[f"left_{seg}_m"], n[f"turn_{seg}_deg"] = fwd, left, dyaw
        seconds = whole.sum() * DT
        n[f"speed_{seg}_mps"] = math.hypot(fwd, left) / seconds if seconds else math.nan
    return n


def claims(n: dict) -> pd.DataFrame:
    """What the paper states against what was measured, one row per quantity and segment."""
    out = []
    f = n["frequency_hz"]
    want = PAPER["frequency_hz"]
    out.append(
        ("CPG frequency (M3)", "SR+SL", "approx. 0.8 Hz", f, "Hz", abs(f - want) <= FREQ_TOL * want)
    )
    for seg, word in (("SR", "right"), ("SL", "left")):
        lead, want = n[f"lead_{seg}_deg"], PAPER[f"lead_{seg}_deg"]
        out.append(
            (
                f"M5 lead over M3, sidestep {word}",
                seg,
                f"{want:+.0f} deg",
                lead,
                "deg",
                abs(lead - want) <= PHASE_TOL_DEG,
            )
        )
    for seg, *_ in SEGMENTS:
        forward = seg.startswith("F")
        for motor in ("M2", "M4", "M6"):
            want = -1.0 if forward and motor != "M2" else 0.0
            got = n[f"{motor}_{seg}"]
            out.append(
                (
                    f"{motor} mean, {WORDS[seg]}",
                    seg,
                    "approx. -1 (drive)" if want else "0 (free)",
                    got,
                    "",
                    abs(got - want) <= WHEEL_TOL,
                )
            )
    got = n["forward_F_m"]
    out.append(("travel on wheels, ahead", "F", "forward", got, "m", got > SIDESTEP_MIN_M))
    for seg, word, sign in (("SR", "right", -1), ("SL", "left", 1)):
        got = n[f"left_{seg}_m"]
        ok = sign * got > SIDESTEP_MIN_M and abs(got) >= abs(n[f"forward_{seg}_m"])
        out.append(
            (
                f"sideways travel, I5 = {int(seg == 'SL')} (left +)",
                seg,
                f"to the {word}",
                got,
                "m",
                ok,
            )
        )
    cols = ("quantity", "segment", "paper", "measured", "unit", "agrees")
    return frame(dict(zip(cols, r, strict=True)) for r in out)


def segments_table(n: dict) -> pd.DataFrame:
    """Motion and mean wheel signals per segment, one row per segment."""
    return frame(
        {
            "segment": seg,
            "forward_m": n[f"forward_{seg}_m"],
            "left_m": n[f"left_{seg}_m"],
            "heading_change_deg": n[f"turn_{seg}_deg"],
            "speed_m_s": n[f"speed_{seg}_mps"],
            "M2_mean": n[f"M2_{seg}"],
            "M4_mean": n[f"M4_{seg}"],
            "M6_mean": n[f"M6_{seg}"],
        }
        for seg, *_ in SEGMENTS
    )


def plot(trace: pd.DataFrame):
    fig = new_figure(9, 8.5)
    axes = fig.subplots(4, 1, sharex=True)
    t = trace["time_s"]
    ax = axes[0]
    ax.plot(t, trace["I1"], label="I1")
    ax.plot(t, trace["I2"], "--", label="I2")
    ax.set_ylabel("(a) I1, I2")
    ax.set_ylim(-1.2, 1.2)
    ax = axes[1]
    for name, style in zip(("I3", "I4", "I5"), ("-", "--", ":"), strict=True):
        ax.plot(t, trace[name], style, label=name)
    ax.set_ylabel("(b) I3, I4, I5")
    ax.set_ylim(-0.2, 1.2)
    for ax, motors, label in (
        (axes[2], ("M1", "M3", "M5"), "(c) legs"),
        (axes[3], ("M2", "M4", "M6"), "(d) wheels"),
    ):
        for motor in motors:
            ax.plot(t, trace[motor], label=motor)
        ax.set_ylabel(label)
    axes[3].set_xlabel("time (s)")
    for ax in axes:
        ax.legend(loc="upper right", fontsize=8, ncol=3)
        ax.grid(alpha=0.3)
        label_segments(ax, trace)
    fig.suptitle("Fig. 3: inputs and motor signals (F forward, SR/SL sidestep right/left)")
    return fig


def label_segments(ax, trace: pd.DataFrame) -> None:
    """Vertical lines at segment changes and each segment's label on top."""
    labels = trace["segment"].astype(str).to_numpy()
    t = trace["time_s"].to_numpy()
    if not len(labels):
        return
    starts = [0, *(np.flatnonzero(labels[1:] != labels[:-1]) + 1).tolist()]
    top = ax.get_ylim()[1]
    for i, s in enumerate(starts):
        end = starts[i + 1] if i + 1 < len(starts) else len(labels)
        if s:
            ax.axvline(t[s], color="k", lw=0.6, alpha=0.5)
        ax.text(
            (t[s] + t[end - 1]) / 2,
            top,
            labels[s].rstrip("2"),
            ha="center",
            va="bottom",
            fontsize=8,
        )


def run(
    seconds_scale: float = 1.0,
    progress: bool = True,
    wheels: str = "friction",
    mechanics: str = "lab",
) -> Section:
    """Run the schedule once (network controller, seed 0)."""
    seconds_scale = check_seconds_scale(seconds_scale)
    sim = make_sim(
        "flat", "network", start="transformed", seed=0, wheels=wheels, mechanics=mechanics
    )
    trace = run_schedule(sim, schedule(seconds_scale))
    n = measure_trace(trace, settle=min(SETTLE, 6.0 * seconds_scale / 3))
    section = Section(
        "fig3",
        "Fig. 3: wheels, sidestep right, sidestep left",
        "",
        n,
        tables={"fig3": claims(n), "fig3_segments": segments_table(n)},
        traces={"fig3": trace},
        figures={"fig3": plot(trace)},
    )
    section.body = _markdown(section)
    return section


def _markdown(section: Section) -> str:
    n = section.numbers
    digits = {"Hz": 3, "deg": 1, "m": 3, "": 2}
    claim_rows = [
        (
            r.quantity,
            r.paper,
            f"{r.measured:+.{digits[r.unit]}f} {r.unit}".strip()
            if math.isfinite(r.measured)
            else "n/a",
            verdict(bool(r.agrees)),
        )
        for r in section.tables["fig3"].itertuples()
    ]
    seg = section.tables["fig3_segments"]
    out = [
        "The paper's input schedule with manual inputs (Fig. 3): wheels forward (F), "
        "legs with I5 = 0 (SR), legs with I5 = 1 (SL), wheels again. Measurements skip the "
        f"first {SETTLE:.0f} s of each segment.",
        "",
        table(("quantity", "paper", "measured", ""), claim_rows),
        "In forward motion the paper's M2 is the VRN output, 0 on a free path (the rear "
        "wheel rolls freely), so 0 is expected for M2 in every segment.",
        "",
        "Distance travelled in each segment along the robot's own axes (each step projected "
        "on the heading midway through it; left positive):",
        "",
        table(
            ("segment", "forward (m)", "left (m)", "heading change (deg)", "speed (m/s)"),
            [
                (r.segment, r.forward_m, r.left_m, r.heading_change_deg, r.speed_m_s)
                for r in seg.itertuples()
            ],
            digits=3,
        ),
        _motion_sentence(n),
        "",
        f"![Fig. 3]({figure_file('fig3')})",
        "",
        f"Trace: `{trace_file('fig3')}`; tables: `{table_file('fig3')}`, "
        f"`{table_file('fig3_segments')}`.",
    ]
    return "\n".join(out)


def _motion_sentence(n: dict) -> str:
    sr, sl = n["left_SR_m"], n["left_SL_m"]
    mostly = [abs(n[f"left_{s}_m"]) >= abs(n[f"forward_{s}_m"]) for s in ("SR", "SL")]
    drift = ""
    if not all(mostly):
        drift = (
            " In at least one segment the robot moves more forward or backward than sideways "
            f"(forward/backward {n['forward_SR_m']:+.3f} m and {n['forward_SL_m']:+.3f} m, "
            f"heading change {n['turn_SR_deg']:+.0f} and {n['turn_SL_deg']:+.0f} deg): the "
            "gait is not a clean sidestep."
        )
    turns = [n[f"turn_{s}_deg"] for s in ("SR", "SL")]
    if max(abs(t) for t in turns) > SIDESTEP_MAX_TURN_DEG:
        drift += (
            f" The body also rotates while stepping ({turns[0]:+.0f} deg with I5 = 0, "
            f"{turns[1]:+.0f} deg with I5 = 1), so the path over the ground is curved; the "
            "paper does not say whether its sidestep keeps the heading."
        )
    return _direction_sentence(sr, sl, SIDESTEP_MIN_M) + drift


def _direction_sentence(sr: float, sl: float, step: float) -> str:
    if sr < -step and sl > step:
        return (
            f"The legs move the robot sideways as the paper describes: {-sr:.3f} m to the "
            f"right with I5 = 0 and {sl:.3f} m to the left with I5 = 1."
        )
    if sr > step and sl < -step:
        return (
            f"The legs move the robot sideways and I5 switches the direction, but the "
            f"**direction is reversed** relative to the paper: I5 = 0 moves it {sr:.3f} m "
            f"to the left (paper: right), I5 = 1 {-sl:.3f} m to the right (paper: left). "
            "With the paper's phase relation (M5 leading M3 for I5 = 0, measured above) "
            "this model's leg geometry steps the other way."
        )
    return (
        f"Sidestepping in this model: {sr:+.3f} m (I5 = 0, paper: right, i.e. negative) and "
        f"{sl:+.3f} m (I5 = 1, paper: left, positive): no clear sidestep in at least one "
        "direction. The paper itself reports that its prototype could not sidestep "
        "effectively."
    )
