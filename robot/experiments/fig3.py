"""Fig. 3 of the paper: wheels forward, sidestep right, sidestep left, wheels again.

Inputs are set by hand as in the paper's first experiment: I1 = I2 = -1 (nothing seen),
I4 = 0 (transformed); I3 switches between wheels (0) and legs (1), I5 between sidestepping
right (0) and left (1). The summary measures what the figure shows, next to what the paper
states: the CPG frequency (about 0.8 Hz), the M3/M5 phase relation (M5 leads M3 by pi/2 when
stepping right, and the reverse when stepping left), the wheel signals (about -1 forward, 0
for free rolling) and, beyond the figure, how far the robot actually moved in each segment.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import neuro
from neuro import analysis
from robot.experiments import adapter
from robot.experiments.recording import DT, Segment, Trace, check_seconds_scale, run_schedule
from robot.experiments.report import TRACES, Section, save_figure, table, verdict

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


def schedule(seconds_scale: float = 1.0) -> list[Segment]:
    return [Segment(label, s * seconds_scale, inputs) for label, s, inputs in SEGMENTS]


def body_frame_displacement(pose: np.ndarray) -> tuple[float, float, float]:
    """Distance travelled along the robot's own axes over a pose series.

    Each step's displacement is projected on the heading at that step (midpoint) and summed,
    so a robot that steps sideways while slowly rotating still counts as stepping sideways.
    Returns ``(forward, left, heading change in degrees)``; ``left`` is positive to the
    robot's left, so sidestepping right gives a negative value.
    """
    if len(pose) < 2:
        return 0.0, 0.0, 0.0
    yaw = np.unwrap(pose[:, 2])
    mid = 0.5 * (yaw[1:] + yaw[:-1])
    dx, dy = np.diff(pose[:, 0]), np.diff(pose[:, 1])
    fwd = float(np.sum(dx * np.cos(mid) + dy * np.sin(mid)))
    left = float(np.sum(-dx * np.sin(mid) + dy * np.cos(mid)))
    return fwd, left, math.degrees(float(yaw[-1] - yaw[0]))


def measure(trace: Trace, settle: float = SETTLE) -> dict:
    """Every number of the summary, from a recorded trace."""
    rate = neuro.CONTROL_HZ
    n: dict = {}
    legs = trace.where("SR", settle) | trace.where("SL", settle)
    freqs = [
        analysis.frequency(trace.motor("M3")[trace.where(s, settle)], rate) for s in ("SR", "SL")
    ]
    n["frequency_hz"] = float(np.nanmean(freqs)) if np.isfinite(freqs).any() else float("nan")
    n["frequency_SR_hz"], n["frequency_SL_hz"] = freqs
    f = n["frequency_hz"]
    for seg in ("SR", "SL"):
        m = trace.where(seg, settle)
        n[f"lead_{seg}_deg"] = (
            analysis.phase_lead_deg(trace.motor("M5")[m], trace.motor("M3")[m], rate, f)
            if math.isfinite(f) and m.sum() > 2
            else float("nan")
        )
        n[f"amp_M3_{seg}"] = analysis.amplitude(trace.motor("M3")[m])
        n[f"amp_M5_{seg}"] = analysis.amplitude(trace.motor("M5")[m])
    n["leg_samples"] = int(legs.sum())
    for seg, *_ in SEGMENTS:
        m = trace.where(seg, settle)
        for motor in ("M2", "M4", "M6"):
            n[f"{motor}_{seg}"] = float(np.mean(trace.motor(motor)[m])) if m.any() else math.nan
        whole = trace.where(seg)
        fwd, left, dyaw = body_frame_displacement(trace.pose[whole])
        n[f"forward_{seg}_m"], n[f"left_{seg}_m"], n[f"turn_{seg}_deg"] = fwd, left, dyaw
        seconds = whole.sum() * DT
        n[f"speed_{seg}_mps"] = math.hypot(fwd, left) / seconds if seconds else math.nan
    return n


def plot(trace: Trace, out: Path) -> str:
    fig, axes = plt.subplots(4, 1, figsize=(9, 8.5), sharex=True)
    t = trace.t
    ax = axes[0]
    ax.plot(t, trace.inputs[:, 0], label="I1")
    ax.plot(t, trace.inputs[:, 1], "--", label="I2")
    ax.set_ylabel("(a) I1, I2")
    ax.set_ylim(-1.2, 1.2)
    ax = axes[1]
    for i, style in zip((2, 3, 4), ("-", "--", ":"), strict=True):
        ax.plot(t, trace.inputs[:, i], style, label=neuro.INPUTS[i])
    ax.set_ylabel("(b) I3, I4, I5")
    ax.set_ylim(-0.2, 1.2)
    ax = axes[2]
    for motor in ("M1", "M3", "M5"):
        ax.plot(t, trace.motor(motor), label=motor)
    ax.set_ylabel("(c) legs")
    ax = axes[3]
    for motor in ("M2", "M4", "M6"):
        ax.plot(t, trace.motor(motor), label=motor)
    ax.set_ylabel("(d) wheels")
    ax.set_xlabel("time (s)")
    for ax in axes:
        ax.legend(loc="upper right", fontsize=8, ncol=3)
        ax.grid(alpha=0.3)
        _label_segments(ax, trace)
    fig.suptitle("Fig. 3: inputs and motor signals (F forward, SR/SL sidestep right/left)")
    return save_figure(fig, out, "fig3")


def _label_segments(ax, trace: Trace) -> None:
    labels = trace.segment
    starts = [0, *np.flatnonzero(labels[1:] != labels[:-1]) + 1]
    for i, s in enumerate(starts):
        end = starts[i + 1] if i + 1 < len(starts) else len(labels)
        if s:
            ax.axvline(trace.t[s], color="k", lw=0.6, alpha=0.5)
        top = ax.get_ylim()[1]
        ax.text(
            (trace.t[s] + trace.t[end - 1]) / 2,
            top,
            labels[s].rstrip("2"),
            ha="center",
            va="bottom",
            fontsize=8,
        )


def run(out: Path, seconds_scale: float = 1.0, progress: bool = True) -> Section:
    seconds_scale = check_seconds_scale(seconds_scale)
    sim = adapter.make_sim(arena="flat", controller=None, start="transformed", seed=0)
    trace = run_schedule(sim, schedule(seconds_scale))
    files = [plot(trace, out), str(trace.to_csv(out / TRACES / "fig3.csv").relative_to(out))]
    n = measure(trace, settle=min(SETTLE, 6.0 * seconds_scale / 3))
    return Section(
        "fig3", "Fig. 3: wheels, sidestep right, sidestep left", _markdown(n, files), n, files
    )


def _markdown(n: dict, files: list[str]) -> str:
    f_ok = abs(n["frequency_hz"] - PAPER["frequency_hz"]) <= FREQ_TOL * PAPER["frequency_hz"]
    rows = [
        ("CPG frequency (M3)", "approx. 0.8 Hz", f"{n['frequency_hz']:.3f} Hz", verdict(f_ok)),
    ]
    for seg, word in (("SR", "right"), ("SL", "left")):
        lead = n[f"lead_{seg}_deg"]
        want = PAPER[f"lead_{seg}_deg"]
        rows.append(
            (
                f"M5 lead over M3, sidestep {word}",
                f"{want:+.0f} deg",
                f"{lead:+.1f} deg",
                verdict(abs(lead - want) <= PHASE_TOL_DEG),
            )
        )
    for seg, word in (
        ("F", "forward"),
        ("SR", "sidestep right"),
        ("SL", "sidestep left"),
        ("F2", "forward again"),
    ):
        forward = seg.startswith("F")
        for motor in ("M2", "M4", "M6"):
            want = -1.0 if forward and motor != "M2" else 0.0
            text = "approx. -1 (drive)" if want else "0 (free)"
            got = n[f"{motor}_{seg}"]
            rows.append(
                (
                    f"{motor} mean, {word}",
                    text,
                    f"{got:+.2f}",
                    verdict(abs(got - want) <= WHEEL_TOL),
                )
            )
    for seg, word, sign in (("F", "forward", 0), ("SR", "right", -1), ("SL", "left", 1)):
        if sign == 0:
            got = n["forward_F_m"]
            rows.append(
                (
                    "travel on wheels (m, ahead)",
                    "forward",
                    f"{got:+.3f}",
                    verdict(got > SIDESTEP_MIN_M),
                )
            )
            continue
        got = n[f"left_{seg}_m"]
        ok = sign * got > SIDESTEP_MIN_M and abs(got) >= abs(n[f"forward_{seg}_m"])
        rows.append(
            (
                f"sideways travel, I5 = {int(seg == 'SL')} (m, left +)",
                f"to the {word}",
                f"{got:+.3f}",
                verdict(ok),
            )
        )
    out = [
        "The paper's input schedule with manual inputs (Fig. 3): wheels forward (F), "
        "legs with I5 = 0 (SR), legs with I5 = 1 (SL), wheels again. Measurements skip the "
        f"first {SETTLE:.0f} s of each segment.",
        "",
        table(("quantity", "paper", "measured", ""), rows),
        "In forward motion the paper's M2 is the VRN output, 0 on a free path (the rear "
        "wheel rolls freely), so 0 is expected for M2 in every segment.",
        "",
        "Distance travelled in each segment along the robot's own axes (each step projected "
        "on the heading at that step; left positive):",
        "",
        table(
            ("segment", "forward (m)", "left (m)", "heading change (deg)", "speed (m/s)"),
            [
                (
                    seg,
                    n[f"forward_{seg}_m"],
                    n[f"left_{seg}_m"],
                    n[f"turn_{seg}_deg"],
                    n[f"speed_{seg}_mps"],
                )
                for seg, *_ in SEGMENTS
            ],
            digits=3,
        ),
        _motion_sentence(n),
        "",
        f"![Fig. 3]({files[0]})",
        "",
        f"Trace: `{files[1]}`.",
    ]
    return "\n".join(out)


def _motion_sentence(n: dict) -> str:
    sr, sl = n["left_SR_m"], n["left_SL_m"]
    step = SIDESTEP_MIN_M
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
    return _direction_sentence(sr, sl, step) + drift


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
