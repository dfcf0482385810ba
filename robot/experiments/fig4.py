"""Fig. 4 of the paper, in simulation: (a) transformation, (b) obstacle avoidance in a
corner, (c) sidestepping to the right.

The paper shows these on its real prototype; here they run on the MuJoCo model with the same
inputs: (a) I4 from 1 to 0 with the other inputs 0, (b) I1/I2 from the IR sensors with
I3 = I4 = I5 = 0, (c) I1 = I2 = -1, I3 = 1, I4 = I5 = 0.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from robot.experiments import adapter, stats
from robot.experiments.corner import AUTONOMOUS, CONTROLLERS, ESCAPE_MARGIN, measure_trial
from robot.experiments.fig3 import body_frame_displacement
from robot.experiments.recording import DT, Segment, Trace, check_seconds_scale, run_schedule
from robot.experiments.report import TRACES, Section, save_figure, table

# --- (a) transformation ----------------------------------------------------------------------
DORMANT_SECONDS = 1.0
TRANSFORM_SECONDS = 6.0
TRANSFORMED_MODES = ("wheeled", "legged")


def _leg_plot(ax, trace: Trace) -> None:
    for i, name in enumerate(("rear (M1)", "front left (M5)", "front right (M3)")):
        ax.plot(trace.t, np.degrees(trace.legs[:, i]), label=name)
    ax.set_ylabel("leg angle (deg)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)


def run_a(out: Path, seconds_scale: float = 1.0) -> Section:
    seconds_scale = check_seconds_scale(seconds_scale)
    sim = adapter.make_sim(arena="flat", controller=None, start="dormant", seed=0)
    trace = run_schedule(
        sim,
        [
            Segment("dormant", DORMANT_SECONDS, (0.0, 0.0, 0.0, 1.0, 0.0)),
            Segment("transform", TRANSFORM_SECONDS * seconds_scale, (0.0, 0.0, 0.0, 0.0, 0.0)),
        ],
    )
    n = {}
    done = np.flatnonzero(np.isin(trace.mode, TRANSFORMED_MODES))
    start = trace.t[np.flatnonzero(trace.segment == "transform")[0]] - DT
    n["transformed"] = bool(len(done))
    n["transform_time_s"] = float(trace.t[done[0]] - start) if len(done) else math.nan
    n["final_mode"] = str(trace.mode[-1])
    n["legs_start_deg"] = np.degrees(trace.legs[0]).tolist()
    n["legs_end_deg"] = np.degrees(trace.legs[-1]).tolist()
    n["height_start_m"] = float(trace.height[0])
    n["height_end_m"] = float(trace.height[-1])
    n["stance_deg"] = math.degrees(adapter.PARAMS.leg_stance_angle)
    n["drift_m"] = float(np.hypot(*(trace.pose[-1, :2] - trace.pose[0, :2])))

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    axes[0].plot(trace.t, trace.inputs[:, 3], label="I4")
    axes[0].plot(trace.t, trace.motor("M7"), label="M7 (hinge)")
    axes[0].plot(trace.t, trace.motor("M1"), "--", label="M1")
    axes[0].set_ylabel("signal")
    axes[0].legend(fontsize=8)
    axes[0].grid(alpha=0.3)
    _leg_plot(axes[1], trace)
    axes[1].axhline(n["stance_deg"], color="k", lw=0.6, ls=":")
    axes[2].plot(trace.t, trace.height * 100)
    axes[2].set_ylabel("body centre height (cm)")
    axes[2].set_xlabel("time (s)")
    axes[2].grid(alpha=0.3)
    if len(done):
        for ax in axes:
            ax.axvline(trace.t[done[0]], color="g", lw=0.8, alpha=0.6)
    fig.suptitle("Fig. 4(a): transformation, dormant to transformed (I4: 1 -> 0)")
    files = [
        save_figure(fig, out, "fig4a"),
        str(trace.to_csv(out / TRACES / "fig4a.csv").relative_to(out)),
    ]
    legs = ", ".join(f"{v:.1f}" for v in n["legs_end_deg"])
    md = "\n".join(
        [
            f"Start dormant with I4 = 1 for {DORMANT_SECONDS:g} s, then I4 = 0 (other inputs 0, as "
            "in the paper). The extension stops when the leg potentiometers reach the stance.",
            "",
            table(
                ("quantity", "measured"),
                [
                    ("transformed", n["transformed"]),
                    ("time from I4 = 0 to transformed mode (s)", n["transform_time_s"]),
                    ("mode at the end", n["final_mode"]),
                    (f"leg angles at the end (deg; stance {n['stance_deg']:.0f})", legs),
                    (
                        "body centre height, dormant -> transformed (cm)",
                        f"{100 * n['height_start_m']:.1f} -> {100 * n['height_end_m']:.1f}",
                    ),
                    ("horizontal drift during the run (cm)", 100 * n["drift_m"]),
                ],
            ),
            "With I1 = I2 = 0 the MRC stays in its free-path state (H1, H2 < 0), so once the body "
            "is open the front wheels drive (I3 = 0); any drift is that wheeled motion, not "
            "part of the transformation.",
            "",
            f"![Fig. 4a]({files[0]})",
            "",
            f"Trace: `{files[1]}`.",
        ]
    )
    return Section("fig4a", "Fig. 4(a): transformation", md, n, files)


# --- (b) obstacle avoidance in a corner -------------------------------------------------------
CORNER_ANGLE = 90.0
CORNER_SECONDS = 20.0
CORNER_START = (1.0, 0.15, math.pi - math.radians(12.0))
"""Start 1 m from the vertex, facing it, a little to the robot's right of the bisector
(+y is on its right) and turned towards that wall, so that the right IR sensor sees the wall
first, as in the paper's description ("turned left since its IR sensor detected the right
wall")."""


def _corner_axes(ax, angle: float) -> None:
    for (x0, y0), (x1, y1) in adapter.corner_walls(angle):
        ax.plot([x0, x1], [y0, y1], color="k", lw=2)
    ax.set_aspect("equal")
    ax.set_xlim(*adapter.corner_view(angle)[0])
    ax.set_ylim(*adapter.corner_view(angle)[1])
    ax.grid(alpha=0.3)


def run_b(out: Path, seconds_scale: float = 1.0) -> Section:
    seconds_scale = check_seconds_scale(seconds_scale)
    traces: dict[str, Trace] = {}
    n: dict = {}
    x, y, yaw = CORNER_START
    d0 = math.hypot(x, y)
    for ctrl in CONTROLLERS:
        sim = adapter.make_sim(
            arena="corner",
            angle=CORNER_ANGLE,
            controller=ctrl,
            start="transformed",
            pose=CORNER_START,
            seed=0,
        )
        trace = run_schedule(sim, [Segment("corner", CORNER_SECONDS * seconds_scale, AUTONOMOUS)])
        traces[ctrl] = trace
        m = measure_trial(trace, CORNER_ANGLE, d0)
        seen = np.flatnonzero(trace.ir.max(axis=1) > 0)
        m["first_seen_side"] = (
            "none"
            if not len(seen)
            else "left"
            if trace.ir[seen[0], 0] >= trace.ir[seen[0], 1]
            else "right"
        )
        m["first_turn"] = _first_turn(trace)
        for k, v in m.items():
            n[f"{ctrl}/{k}"] = v
    n["mrc_memory_s"] = _memory_seconds(traces["MRC"])

    fig = plt.figure(figsize=(11, 7.5))
    grid = fig.add_gridspec(3, 2, width_ratios=(1, 1.4))
    ax = fig.add_subplot(grid[:, 0])
    _corner_axes(ax, CORNER_ANGLE)
    for ctrl, style in zip(CONTROLLERS, ("-", "-.", "--"), strict=True):
        p = traces[ctrl].pose
        ax.plot(p[:, 0], p[:, 1], style, label=ctrl)
    ax.plot(x, y, "ko", ms=4)
    ax.add_patch(plt.Circle((0, 0), d0 + ESCAPE_MARGIN, fill=False, ls=":", color="gray"))
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("top view (dotted: escape distance)", fontsize=9)
    tr = traces["MRC"]
    ax1 = fig.add_subplot(grid[0, 1])
    ax1.plot(tr.t, tr.ir[:, 0], label="IR left (p)")
    ax1.plot(tr.t, tr.ir[:, 1], label="IR right (p)")
    ax1.set_ylabel("proximity")
    ax2 = fig.add_subplot(grid[1, 1], sharex=ax1)
    ax2.plot(tr.t, tr.hidden[:, 0], label="H1")
    ax2.plot(tr.t, tr.hidden[:, 1], label="H2")
    ax2.set_ylabel("MRC")
    ax3 = fig.add_subplot(grid[2, 1], sharex=ax1)
    for motor in ("M2", "M4", "M6"):
        ax3.plot(tr.t, tr.motor(motor), label=motor)
    ax3.set_ylabel("wheels")
    ax3.set_xlabel("time (s)")
    for a in (ax1, ax2, ax3):
        a.legend(fontsize=8, loc="upper right")
        a.grid(alpha=0.3)
    ax1.set_title("MRC run: IR readings, H1/H2, wheel signals", fontsize=9)
    fig.suptitle(f"Fig. 4(b): obstacle avoidance in a {CORNER_ANGLE:g} deg corner")
    files = [save_figure(fig, out, "fig4b")]
    for ctrl, trace in traces.items():
        slug = ctrl.replace(" ", "_")
        files.append(str(trace.to_csv(out / TRACES / f"fig4b_{slug}.csv").relative_to(out)))

    def col(k):
        return [n[f"{c}/{k}"] for c in CONTROLLERS]

    rows = [
        ("first wall seen by", *col("first_seen_side")),
        ("first turn", *col("first_turn")),
        ("escaped", *col("escaped")),
        ("time to escape (s)", *col("t_escape")),
        ("turning episodes", *col("episodes")),
        ("largest single turn (deg)", *col("largest_turn_deg")),
        ("total turning (deg)", *col("total_turn_deg")),
        ("wall contacts", *col("wall_contacts")),
        ("closest approach to the vertex (m)", *col("min_distance_m")),
    ]
    md = "\n".join(
        [
            f"One run into a {CORNER_ANGLE:g} deg corner from ({x:g}, {y:g}) m, heading "
            f"{math.degrees(yaw):.0f} deg, with the MRC and, from the same start, the two "
            "controllers without memory (see Corner below). IR sensors drive I1, I2; "
            "I3 = I4 = I5 = 0.",
            "",
            table(("", *CONTROLLERS), rows),
            f"MRC memory: H1 or H2 stayed active for {n['mrc_memory_s']:.2f} s in total while both "
            'IR proximities were 0 (the turn outlasting the stimulus; paper: "keep on turning for '
            'longer than the stimulus itself").',
            "",
            f"![Fig. 4b]({files[0]})",
            "",
            "Traces: " + ", ".join(f"`{f}`" for f in files[1:]) + ".",
        ]
    )
    return Section("fig4b", "Fig. 4(b): obstacle avoidance in a corner", md, n, files)


def _first_turn(trace: Trace) -> str:
    eps = stats.turning_episodes(trace.pose[:, 2], DT)
    if not eps:
        return "none"
    return "left" if eps[0].angle > 0 else "right"


def _memory_seconds(trace: Trace) -> float:
    """Seconds during which an MRC neuron is on (> 0) although neither IR sensor sees anything."""
    on = np.nanmax(trace.hidden, axis=1) > 0
    blind = trace.ir.max(axis=1) <= 0
    return float(np.sum(on & blind) * DT)


# --- (c) sidestepping -------------------------------------------------------------------------
SIDESTEP_SECONDS = 12.0


def run_c(out: Path, seconds_scale: float = 1.0) -> Section:
    seconds_scale = check_seconds_scale(seconds_scale)
    sim = adapter.make_sim(arena="flat", controller=None, start="transformed", seed=0)
    trace = run_schedule(
        sim, [Segment("SR", SIDESTEP_SECONDS * seconds_scale, (-1.0, -1.0, 1.0, 0.0, 0.0))]
    )
    fwd, left, dyaw = body_frame_displacement(trace.pose)
    seconds = trace.t[-1] - trace.t[0] + DT
    settle = trace.t >= trace.t[0] + 2.0
    n = {
        "forward_m": fwd,
        "left_m": left,
        "turn_deg": dyaw,
        "lateral_speed_mps": -left / seconds,
        "leg_swing_deg": [
            float(np.degrees(np.ptp(trace.legs[settle, i])) / 2) if settle.any() else math.nan
            for i in range(3)
        ],
    }
    n["commanded_swing_deg"] = adapter.commanded_swing_deg(trace.motor("M3")[settle])

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), gridspec_kw={"width_ratios": (1, 1.6)})
    ax = axes[0]
    p = trace.pose
    ax.plot(p[:, 0] * 100, p[:, 1] * 100)
    ax.plot(p[0, 0] * 100, p[0, 1] * 100, "ko", ms=4)
    step = max(1, len(p) // 12)
    ax.quiver(
        p[::step, 0] * 100,
        p[::step, 1] * 100,
        np.cos(p[::step, 2]),
        np.sin(p[::step, 2]),
        scale=20,
        width=0.004,
        color="gray",
    )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (cm)")
    ax.set_ylabel("y (cm)")
    ax.set_title("top view (arrows: heading)", fontsize=9)
    ax.grid(alpha=0.3)
    ax = axes[1]
    for motor in ("M1", "M3", "M5"):
        ax.plot(trace.t, trace.motor(motor), label=motor)
    ax2 = ax.twinx()
    for i, name in enumerate(("rear", "M5 leg", "M3 leg")):
        ax2.plot(trace.t, np.degrees(trace.legs[:, i]), ":", lw=1, label=f"{name} angle")
    ax2.set_ylabel("leg angle (deg, dotted)")
    ax.set_ylabel("motor signal")
    ax.set_xlabel("time (s)")
    ax.legend(fontsize=8, loc="upper left")
    ax2.legend(fontsize=8, loc="upper right")
    ax.grid(alpha=0.3)
    fig.suptitle("Fig. 4(c): sidestepping to the right (I3 = 1, I5 = 0)")
    files = [
        save_figure(fig, out, "fig4c"),
        str(trace.to_csv(out / TRACES / "fig4c.csv").relative_to(out)),
    ]
    swing = ", ".join(f"{v:.1f}" for v in n["leg_swing_deg"])
    if left < -0.02:
        sentence = "The robot steps to the right, as the paper's simulation shows."
        if abs(dyaw) > 30:
            sentence += (
                f" Its heading also changes by {dyaw:+.0f} deg, so the path over the ground "
                "curves (top view)."
            )
    elif left > 0.02:
        sentence = (
            f"The robot moves {100 * left:.1f} cm to the **left**, not to the right: in this "
            "model the paper's phase relation for I5 = 0 steps the other way (see Fig. 3)."
        )
    else:
        sentence = (
            "The robot does not clearly step sideways in this model (the paper's prototype "
            'could not either: "sidestepping using its legs cannot be effectively performed").'
        )
    md = "\n".join(
        [
            f"Legs (I3 = 1), I5 = 0, for {seconds:.0f} s; I1 = I2 = -1.",
            "",
            table(
                ("quantity", "measured"),
                [
                    ("displacement to the right (cm)", -100 * left),
                    ("displacement forward (cm)", 100 * fwd),
                    ("heading change (deg)", dyaw),
                    ("lateral speed to the right (cm/s)", 100 * n["lateral_speed_mps"]),
                    ("leg swing amplitude, rear / M5 / M3 (deg, measured)", swing),
                    ("front leg swing amplitude commanded (deg)", n["commanded_swing_deg"]),
                ],
            ),
            sentence,
            "",
            f"![Fig. 4c]({files[0]})",
            "",
            f"Trace: `{files[1]}`.",
        ]
    )
    return Section("fig4c", "Fig. 4(c): sidestepping to the right", md, n, files)
