"""Fig. 4 of the paper, in simulation: (a) transformation, (b) obstacle avoidance in a
corner, (c) sidestepping to the right.

The paper shows these on its real prototype; here they run on the MuJoCo model with the same
inputs: (a) I4 from 1 to 0 with the other inputs 0, (b) I1/I2 from the IR sensors with
I3 = I4 = I5 = 0, (c) I1 = I2 = -1, I3 = 1, I4 = I5 = 0.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.patches import Circle

import neuro
import robot
from experiments.corner import CONTROLLERS
from experiments.corner_figures import corner_axes
from experiments.report import (
    Section,
    figure_file,
    frame,
    new_figure,
    table,
    table_file,
    trace_file,
)
from experiments.schedule import (
    AUTONOMOUS,
    DT,
    Segment,
    check_seconds_scale,
    make_sim,
    pose,
    run_schedule,
)
from robot import mapping
from robot.metrics import (
    ESCAPE_MARGIN,
    body_frame_displacement,
    corner_measures,
    turning_episodes,
)
from robot.model import RobotParams

PARAMS = RobotParams()
LEGS = (
    ("leg_M1_rad", "rear (M1)"),
    ("leg_M5_rad", "front left (M5)"),
    ("leg_M3_rad", "front right (M3)"),
)
"""Leg joint columns with their labels, in the model's leg order: the rear leg follows M1, the
left front leg M5, the right front leg M3 (robot.mapping.LEG_NEURON)."""


def metrics(rows: list[tuple[str, float, str]]) -> pd.DataFrame:
    """A table of one experiment's scalar results: one row per metric (name, value, unit)."""
    return frame({"metric": m, "value": float(v), "unit": u} for m, v, u in rows)


def _leg_plot(ax, trace: pd.DataFrame) -> None:
    for column, name in LEGS:
        ax.plot(trace["time_s"], np.degrees(trace[column]), label=name)
    ax.set_ylabel("leg angle (deg)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)


# --- (a) transformation ----------------------------------------------------------------------
DORMANT_SECONDS = 1.0
TRANSFORM_SECONDS = 6.0
TRANSFORMED_MODES = ("wheeled", "legged")


CLEAR = -1.0
"""I1 = I2 of Fig. 4a: the IR inputs at "nothing seen". The paper sets every input but I4 to
0, but I = 0 is an IR proximity of 0.5 on both sides, which the MRC reads as a balanced
obstacle; -1 is what the sensors give on open ground."""
DRIFT_MAX_M = 0.03
"""The body may drift at most this far (m) from dormant until the transformed mode."""


def _transformation(ir: float, seconds_scale: float, wheels: str, mechanics: str) -> pd.DataFrame:
    sim = make_sim("flat", "network", start="dormant", seed=0, wheels=wheels, mechanics=mechanics)
    return run_schedule(
        sim,
        [
            Segment("dormant", DORMANT_SECONDS, (ir, ir, 0.0, 1.0, 0.0)),
            Segment("transform", TRANSFORM_SECONDS * seconds_scale, (ir, ir, 0.0, 0.0, 0.0)),
        ],
    )


def drift_until_transformed(trace: pd.DataFrame) -> float:
    """Horizontal distance (m) of the body centre from the first row to the first row in a
    transformed mode (NaN if it never got there)."""
    done = np.flatnonzero(np.isin(trace["mode"].astype(str).to_numpy(), TRANSFORMED_MODES))
    if not len(done):
        return math.nan
    p = pose(trace)
    return float(np.hypot(*(p[done[0], :2] - p[0, :2])))


def _transformation_numbers(trace: pd.DataFrame, paper_inputs: pd.DataFrame) -> dict:
    """Fig. 4a's measures of the run with the IR clear (``trace``) and with the paper's
    I1 = I2 = 0 (``paper_inputs``)."""
    t = trace["time_s"].to_numpy()
    mode = trace["mode"].astype(str).to_numpy()
    legs = np.degrees(trace[[c for c, _ in LEGS]].to_numpy())
    z = trace["z_m"].to_numpy()
    done = np.flatnonzero(np.isin(mode, TRANSFORMED_MODES))
    start = t[np.flatnonzero((trace["segment"] == "transform").to_numpy())[0]] - DT
    n: dict = {
        "transformed": bool(len(done)),
        "transform_time_s": float(t[done[0]] - start) if len(done) else math.nan,
        "final_mode": str(mode[-1]),
        "legs_start_deg": legs[0].tolist(),
        "legs_end_deg": legs[-1].tolist(),
        "height_start_m": float(z[0]),
        "height_end_m": float(z[-1]),
        "stance_deg": math.degrees(PARAMS.leg_stance_angle),
        "drift_m": float(np.hypot(*(pose(trace)[-1, :2] - pose(trace)[0, :2]))),
        "drift_until_transformed_m": drift_until_transformed(trace),
        "zero_ir_drift_until_transformed_m": drift_until_transformed(paper_inputs),
        "zero_ir_drift_m": float(
            np.hypot(*(pose(paper_inputs)[-1, :2] - pose(paper_inputs)[0, :2]))
        ),
    }
    opening = (trace["segment"] == "transform").to_numpy() & ~np.isin(mode, TRANSFORMED_MODES)
    before = np.flatnonzero(opening)
    before = before[before < done[0]] if len(done) else before
    front = trace[["M4", "M6"]].to_numpy()[before]
    n["front_drive_while_opening"] = float(np.abs(front).mean()) if len(front) else math.nan
    return n


def _transformation_figure(trace: pd.DataFrame, n: dict) -> Figure:
    t = trace["time_s"].to_numpy()
    z = trace["z_m"].to_numpy()
    done = np.flatnonzero(np.isin(trace["mode"].astype(str).to_numpy(), TRANSFORMED_MODES))
    fig = new_figure(8, 7)
    axes = fig.subplots(3, 1, sharex=True)
    axes[0].plot(t, trace["I4"], label="I4")
    axes[0].plot(t, trace["M7"], label="M7 (hinge)")
    axes[0].plot(t, trace["M1"], "--", label="M1")
    axes[0].set_ylabel("signal")
    axes[0].legend(fontsize=8)
    axes[0].grid(alpha=0.3)
    _leg_plot(axes[1], trace)
    axes[1].axhline(n["stance_deg"], color="k", lw=0.6, ls=":")
    axes[2].plot(t, z * 100)
    axes[2].set_ylabel("body centre height (cm)")
    axes[2].set_xlabel("time (s)")
    axes[2].grid(alpha=0.3)
    if len(done):
        for ax in axes:
            ax.axvline(t[done[0]], color="g", lw=0.8, alpha=0.6)
    fig.suptitle("Fig. 4(a): transformation, dormant to transformed (I4: 1 -> 0)")
    return fig


def _transformation_table(n: dict) -> pd.DataFrame:
    names = [name.split(" (")[0].replace(" ", "_") for _, name in LEGS]
    return metrics(
        [
            ("transformed", n["transformed"], ""),
            ("transform_time", n["transform_time_s"], "s"),
            *((f"leg_end_{k}", v, "deg") for k, v in zip(names, n["legs_end_deg"], strict=True)),
            ("stance", n["stance_deg"], "deg"),
            ("height_start", n["height_start_m"], "m"),
            ("height_end", n["height_end_m"], "m"),
            ("drift_until_transformed", n["drift_until_transformed_m"], "m"),
            ("drift", n["drift_m"], "m"),
        ]
    )


def _transformation_markdown(n: dict) -> str:
    drift = n["drift_until_transformed_m"]
    legs_end = ", ".join(f"{v:.1f}" for v in n["legs_end_deg"])
    return "\n".join(
        [
            f"Start dormant with I4 = 1 for {DORMANT_SECONDS:g} s, then I4 = 0, with "
            f"I1 = I2 = {CLEAR:g} (IR clear) and I3 = I5 = 0. The paper sets the other inputs "
            "to 0, but I1 = I2 = 0 stands for an IR proximity of 0.5 on both sides; -1 is what "
            "the sensors give on open ground. The extension stops when the leg potentiometers "
            "reach the stance.",
            "",
            table(
                ("quantity", "measured"),
                [
                    ("transformed", n["transformed"]),
                    ("time from I4 = 0 to transformed mode (s)", n["transform_time_s"]),
                    ("mode at the end", n["final_mode"]),
                    (
                        f"leg angles at the end, rear / M5 / M3 (deg; stance "
                        f"{n['stance_deg']:.0f})",
                        legs_end,
                    ),
                    (
                        "body centre height, dormant -> transformed (cm)",
                        f"{100 * n['height_start_m']:.1f} -> {100 * n['height_end_m']:.1f}",
                    ),
                    ("horizontal drift until the transformed mode (cm)", 100 * drift),
                    ("horizontal travel over the whole run (cm)", 100 * n["drift_m"]),
                ],
            ),
            (
                f"The body moved {100 * drift:.1f} cm from dormant until the transformed mode: "
                + (
                    f"within the {100 * DRIFT_MAX_M:g} cm allowed."
                    if drift < DRIFT_MAX_M
                    else f"**more than the {100 * DRIFT_MAX_M:g} cm allowed**."
                )
                + " With the paper's I1 = I2 = 0 it moved "
                f"{100 * n['zero_ir_drift_until_transformed_m']:.1f} cm until transformed and "
                f"{100 * n['zero_ir_drift_m']:.0f} cm over the run: the MRC is in its free-path "
                "state (H1, H2 < 0) for both inputs. The front wheel neurons command forward "
                f"drive from the start of the expansion (mean |M4|, |M6| = "
                f"{n['front_drive_while_opening']:.2f} before the transformed mode), but the "
                "mapping leaves every wheel free until the robot stands transformed, and the "
                f"hinge opens at most {mapping.LID_SLEW:g} rad/s; driven wheels rolled the body "
                "13 cm and a hinge at full servo speed rocked it 20 deg. Once open, I3 = 0 and "
                "the IR clear command driving forward; the travel after that is wheeled motion."
            ),
            "",
            f"![Fig. 4a]({figure_file('fig4a')})",
            "",
            f"Trace: `{trace_file('fig4a')}`; table: `{table_file('fig4a')}`.",
        ]
    )


def run_a(seconds_scale: float = 1.0, mechanics: str = "lab", wheels: str = "friction") -> Section:
    """Fig. 4a: from dormant to transformed, with the IR clear and with the paper's inputs."""
    seconds_scale = check_seconds_scale(seconds_scale)
    trace = _transformation(CLEAR, seconds_scale, wheels, mechanics)
    paper_inputs = _transformation(0.0, seconds_scale, wheels, mechanics)
    n = _transformation_numbers(trace, paper_inputs)
    return Section(
        "fig4a",
        "Fig. 4(a): transformation",
        _transformation_markdown(n),
        n,
        tables={"fig4a": _transformation_table(n)},
        traces={"fig4a": trace},
        figures={"fig4a": _transformation_figure(trace, n)},
    )


# --- (b) obstacle avoidance in a corner -------------------------------------------------------
CORNER_ANGLE = 90.0
CORNER_SECONDS = 20.0
CORNER_START = (1.0, 0.15, math.pi - math.radians(12.0))
"""Start 1 m from the vertex, facing it, a little to the robot's right of the bisector
(+y is on its right) and turned towards that wall, so that the right IR sensor sees the wall
first, as in the paper's description ("turned left since its IR sensor detected the right
wall")."""


def _corner_runs(
    seconds_scale: float, mechanics: str, wheels: str
) -> tuple[dict[str, pd.DataFrame], dict, list[dict]]:
    """One corner run per controller: the traces, the measures by "controller/measure", and
    one table row per controller."""
    traces: dict[str, pd.DataFrame] = {}
    n: dict = {}
    rows = []
    d0 = math.hypot(*CORNER_START[:2])
    for kind in CONTROLLERS:
        sim = make_sim(
            "corner",
            kind,
            pose=CORNER_START,
            seed=0,
            angle=CORNER_ANGLE,
            wheels=wheels,
            mechanics=mechanics,
        )
        trace = run_schedule(sim, [Segment("corner", CORNER_SECONDS * seconds_scale, AUTONOMOUS)])
        traces[kind] = trace
        row = {"controller": kind}
        row |= corner_measures(trace, d0).as_dict()
        row["first_seen_side"] = _first_seen(trace)
        row["first_turn"] = _first_turn(trace)
        rows.append(row)
        for k, v in row.items():
            n[f"{kind}/{k}"] = v
    n["memory_s"] = _memory_seconds(traces["network"])
    return traces, n, rows


def _corner_figure(traces: dict[str, pd.DataFrame]) -> Figure:
    x, y, _ = CORNER_START
    d0 = math.hypot(x, y)
    fig = new_figure(11, 7.5)
    grid = fig.add_gridspec(3, 2, width_ratios=(1, 1.4))
    ax = fig.add_subplot(grid[:, 0])
    corner_axes(ax, CORNER_ANGLE)
    for kind, style in zip(CONTROLLERS, ("-", "-.", "--"), strict=True):
        p = pose(traces[kind])
        ax.plot(p[:, 0], p[:, 1], style, label=neuro.KINDS[kind])
    ax.plot(x, y, "ko", ms=4)
    ax.add_patch(Circle((0, 0), d0 + ESCAPE_MARGIN, fill=False, ls=":", color="gray"))
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("top view (dotted: escape distance)", fontsize=9)
    tr = traces["network"]
    t = tr["time_s"]
    ax1 = fig.add_subplot(grid[0, 1])
    ax1.plot(t, tr["ir_left_p"], label="IR left (p)")
    ax1.plot(t, tr["ir_right_p"], label="IR right (p)")
    ax1.set_ylabel("proximity")
    ax2 = fig.add_subplot(grid[1, 1], sharex=ax1)
    ax2.plot(t, tr["H1"], label="H1")
    ax2.plot(t, tr["H2"], label="H2")
    ax2.set_ylabel("MRC")
    ax3 = fig.add_subplot(grid[2, 1], sharex=ax1)
    for motor in ("M2", "M4", "M6"):
        ax3.plot(t, tr[motor], label=motor)
    ax3.set_ylabel("wheels")
    ax3.set_xlabel("time (s)")
    for a in (ax1, ax2, ax3):
        a.legend(fontsize=8, loc="upper right")
        a.grid(alpha=0.3)
    ax1.set_title(f"{neuro.KINDS['network']}: IR readings, H1/H2, wheel signals", fontsize=9)
    fig.suptitle(f"Fig. 4(b): obstacle avoidance in a {CORNER_ANGLE:g} deg corner")
    return fig


def _corner_markdown(n: dict) -> str:
    x, y, yaw = CORNER_START

    def col(k):
        return [n[f"{c}/{k}"] for c in CONTROLLERS]

    rows_md = [
        ("first wall seen by", *col("first_seen_side")),
        ("first turn", *col("first_turn")),
        ("escaped", *col("escaped")),
        ("time to escape (s)", *col("escape_time_s")),
        ("turning episodes", *col("episodes")),
        ("largest single turn (deg)", *col("largest_turn_deg")),
        ("total turning (deg)", *col("total_turn_deg")),
        ("wall contacts", *col("wall_contacts")),
        ("closest approach to the vertex (m)", *col("min_distance_m")),
    ]
    names = {kind: f"fig4b_{kind}" for kind in CONTROLLERS}
    return "\n".join(
        [
            f"One run into a {CORNER_ANGLE:g} deg corner from ({x:g}, {y:g}) m, heading "
            f"{math.degrees(yaw):.0f} deg, with the network and, from the same start, the two "
            "controllers without memory: the network without MRC memory and the classical "
            "Braitenberg vehicle (gain 7, bias 0; the Corner section tunes the family). IR "
            "sensors drive I1, I2; "
            "I3 = I4 = I5 = 0. The measures are the corner trial's "
            "(`robot.metrics.corner_measures`).",
            "",
            table(("", *(neuro.KINDS[c] for c in CONTROLLERS)), rows_md),
            f"MRC memory: H1 or H2 stayed active for {n['memory_s']:.2f} s in total while both "
            'IR proximities were 0 (the turn outlasting the stimulus; paper: "keep on turning for '
            'longer than the stimulus itself").',
            "",
            f"![Fig. 4b]({figure_file('fig4b')})",
            "",
            "Traces: "
            + ", ".join(f"`{trace_file(v)}`" for v in names.values())
            + f"; table: `{table_file('fig4b')}` (one row per controller).",
        ]
    )


def run_b(seconds_scale: float = 1.0, mechanics: str = "lab", wheels: str = "friction") -> Section:
    """Fig. 4b: the network and the two controllers without memory, each once into a corner."""
    seconds_scale = check_seconds_scale(seconds_scale)
    traces, n, rows = _corner_runs(seconds_scale, mechanics, wheels)
    return Section(
        "fig4b",
        "Fig. 4(b): obstacle avoidance in a corner",
        _corner_markdown(n),
        n,
        tables={"fig4b": frame(rows)},
        traces={f"fig4b_{k}": v for k, v in traces.items()},
        figures={"fig4b": _corner_figure(traces)},
    )


def _first_seen(trace: pd.DataFrame) -> str:
    ir = trace[["ir_left_p", "ir_right_p"]].to_numpy()
    seen = np.flatnonzero(ir.max(axis=1) > 0)
    if not len(seen):
        return "none"
    return "left" if ir[seen[0], 0] >= ir[seen[0], 1] else "right"


def _first_turn(trace: pd.DataFrame) -> str:
    eps = turning_episodes(trace["yaw_rad"].to_numpy())
    if not eps:
        return "none"
    return "left" if eps[0].angle > 0 else "right"


def _memory_seconds(trace: pd.DataFrame) -> float:
    """Seconds during which an MRC neuron is on (> 0) although neither IR sensor sees anything."""
    on = trace[["H1", "H2"]].to_numpy().max(axis=1) > 0
    blind = trace[["ir_left_p", "ir_right_p"]].to_numpy().max(axis=1) <= 0
    return float(np.sum(on & blind) * DT)


# --- (c) sidestepping -------------------------------------------------------------------------
SIDESTEP_SECONDS = 12.0


def commanded_swing_deg(m: np.ndarray) -> float:
    """Half the peak-to-peak leg joint target (deg) that leg neuron outputs ``m`` command."""
    if len(m) == 0:
        return math.nan
    return float(np.degrees(np.ptp(mapping.leg_target(m, PARAMS))) / 2)


MECHANICS = tuple(robot.MECHANICS)
"""``lab`` and ``paper``: Fig. 4c runs both, side by side."""


def _sidestep(mechanics: str, seconds_scale: float, wheels: str) -> tuple[pd.DataFrame, dict]:
    sim = make_sim(
        "flat", "network", start="transformed", seed=0, wheels=wheels, mechanics=mechanics
    )
    trace = run_schedule(
        sim, [Segment("SR", SIDESTEP_SECONDS * seconds_scale, (-1.0, -1.0, 1.0, 0.0, 0.0))]
    )
    p = pose(trace)
    t = trace["time_s"].to_numpy()
    fwd, left, dyaw = body_frame_displacement(p)
    seconds = t[-1] - t[0] + DT
    settle = t >= t[0] + 2.0
    legs = trace[[c for c, _ in LEGS]].to_numpy()
    n = {
        "forward_m": fwd,
        "left_m": left,
        "turn_deg": dyaw,
        "lateral_speed_mps": float(-left / seconds),
        "yaw_rate_deg_s": float(dyaw / seconds),
        "seconds": float(seconds),
        "leg_swing_deg": [
            float(np.degrees(np.ptp(legs[settle, i])) / 2) if settle.any() else math.nan
            for i in range(3)
        ],
        "commanded_swing_deg": commanded_swing_deg(trace["M3"].to_numpy()[settle]),
    }
    return trace, n


def _sentence(n: dict) -> str:
    left, dyaw = n["left_m"], n["turn_deg"]
    if left < -0.02:
        out = "steps to the right, as the paper's simulation shows"
        if abs(dyaw) > 30:
            out += f", while its heading changes by {dyaw:+.0f} deg (the path curves)"
        return out + "."
    if left > 0.02:
        return (
            f"moves {100 * left:.1f} cm to the **left**, not to the right (the phase relation "
            "for I5 = 0 steps the other way with these mechanics)."
        )
    return (
        "does not clearly step sideways (the paper's prototype could not either: "
        '"sidestepping using its legs cannot be effectively performed").'
    )


def run_c(seconds_scale: float = 1.0, mechanics: str = "lab", wheels: str = "friction") -> Section:
    """Sidestepping to the right with both mechanics (``mechanics`` is accepted for a uniform
    signature; Fig. 4c always shows ``lab`` and ``paper`` side by side)."""
    seconds_scale = check_seconds_scale(seconds_scale)
    robot.model.with_mechanics(PARAMS, mechanics)  # refuses an unknown name
    traces: dict[str, pd.DataFrame] = {}
    n: dict[str, float] = {}
    for mech in MECHANICS:
        traces[mech], got = _sidestep(mech, seconds_scale, wheels)
        n |= {f"{mech}/{k}": v for k, v in got.items()}
    return Section(
        "fig4c",
        "Fig. 4(c): sidestepping to the right, the lab's and the paper's mechanics",
        _sidestep_markdown(n, wheels),
        n,
        tables={"fig4c": _sidestep_table(n)},
        traces={f"fig4c_{m}": traces[m] for m in MECHANICS},
        figures={"fig4c": _sidestep_figure(traces)},
    )


def _sidestep_figure(traces: dict[str, pd.DataFrame]) -> Figure:
    """Per mechanics, the top view and the leg signals and angles."""
    fig = new_figure(11, 4.0 * len(MECHANICS))
    axes = fig.subplots(len(MECHANICS), 2, gridspec_kw={"width_ratios": (1, 1.6)}, squeeze=False)
    for row, mech in enumerate(MECHANICS):
        trace = traces[mech]
        p = pose(trace)
        t = trace["time_s"].to_numpy()
        ax = axes[row][0]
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
        ax.set_title(f'mechanics "{mech}": top view (arrows: heading)', fontsize=9)
        ax.grid(alpha=0.3)
        ax = axes[row][1]
        for motor in ("M1", "M3", "M5"):
            ax.plot(t, trace[motor], label=motor)
        ax2 = ax.twinx()
        for column, name in LEGS:
            ax2.plot(t, np.degrees(trace[column]), ":", lw=1, label=f"{name} angle")
        ax2.set_ylabel("leg angle (deg, dotted)")
        ax.set_ylabel("motor signal")
        ax.set_xlabel("time (s)")
        ax.set_title(f'mechanics "{mech}": leg signals and angles', fontsize=9)
        ax.legend(fontsize=7, loc="upper left")
        ax2.legend(fontsize=7, loc="upper right")
        ax.grid(alpha=0.3)
    fig.suptitle("Fig. 4(c): sidestepping to the right (I3 = 1, I5 = 0), both mechanics")
    fig.tight_layout()
    return fig


def _sidestep_table(n: dict) -> pd.DataFrame:
    names = [name.split(" (")[0].replace(" ", "_") for _, name in LEGS]
    return frame(
        {"mechanics": mech, "metric": m, "value": float(v), "unit": u}
        for mech in MECHANICS
        for m, v, u in (
            ("right", -n[f"{mech}/left_m"], "m"),
            ("forward", n[f"{mech}/forward_m"], "m"),
            ("heading_change", n[f"{mech}/turn_deg"], "deg"),
            ("lateral_speed_right", n[f"{mech}/lateral_speed_mps"], "m/s"),
            ("yaw_rate", n[f"{mech}/yaw_rate_deg_s"], "deg/s"),
            *(
                (f"leg_swing_{k}", v, "deg")
                for k, v in zip(names, n[f"{mech}/leg_swing_deg"], strict=True)
            ),
            ("front_leg_swing_commanded", n[f"{mech}/commanded_swing_deg"], "deg"),
        )
    )


def _sidestep_markdown(n: dict, wheels: str) -> str:
    def col(key, scale=1.0, fmt="{:.1f}"):
        return [fmt.format(scale * n[f"{m}/{key}"]) for m in MECHANICS]

    rows = [
        ("displacement to the right (cm)", *col("left_m", -100)),
        ("displacement forward (cm)", *col("forward_m", 100)),
        ("heading change (deg)", *col("turn_deg")),
        ("lateral speed to the right (cm/s)", *col("lateral_speed_mps", 100, "{:.2f}")),
        ("yaw rate (deg/s)", *col("yaw_rate_deg_s", 1, "{:.2f}")),
        (
            "leg swing amplitude, rear / M5 / M3 (deg, measured)",
            *(", ".join(f"{v:.1f}" for v in n[f"{m}/leg_swing_deg"]) for m in MECHANICS),
        ),
        ("front leg swing amplitude commanded (deg)", *col("commanded_swing_deg")),
    ]
    seconds = n[f"{MECHANICS[0]}/seconds"]
    return "\n".join(
        [
            f"Legs (I3 = 1), I5 = 0, for {seconds:.0f} s; I1 = I2 = -1; {wheels} wheels. Two "
            'mechanics side by side: "lab" (the default: front hips turned 40 deg, front '
            "wheels braked while legged, 22 deg toe-in; see docs/robot.md) and "
            '"paper" (the paper\'s robot as described: legs swinging straight up and down, no '
            "toe-in, every wheel free at activation 0). `--mechanics` does not change this "
            "section: it always runs both.",
            "",
            table(("quantity", *(f'"{m}"' for m in MECHANICS)), rows),
            *(
                f'- "{m}": the robot '
                + _sentence({k.split("/", 1)[1]: v for k, v in n.items() if k.startswith(f"{m}/")})
                for m in MECHANICS
            ),  # fmt: skip
            "",
            f"![Fig. 4c]({figure_file('fig4c')})",
            "",
            "Traces: "
            + ", ".join(f"`{trace_file(f'fig4c_{m}')}`" for m in MECHANICS)
            + f"; table: `{table_file('fig4c')}` (one row per mechanics and metric).",
        ]
    )
