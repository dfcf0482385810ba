"""The corner claim: the MRC's memory escapes a corner in one large turn, a controller
without memory "needs to turn several times ... or sometimes gets stuck".

Two memoryless controllers stand against the MRC: the same network with the MRC's recurrent
synapses removed (the memory ablation proper) and the Braitenberg baseline of :mod:`neuro`
(the paper's "classical Braitenberg control").

Many seeded trials per condition (controller x corner angle). The robot starts on the corner's
bisector at a random distance, with a random lateral offset and heading error, facing the
vertex, with I1/I2 from its IR sensors (autonomous) and I3 = I4 = I5 = 0 (wheels, open).

Definitions used in the summary:

* **escaped**: the distance of the robot's centre from the corner vertex reaches its starting
  distance plus :data:`ESCAPE_MARGIN` (0.5 m) within :data:`TRIAL_SECONDS` (20 s). The trial
  stops there, and every other measure is taken up to that moment (or over the whole 20 s).
* **stuck**: not escaped, and the robot moved less than :data:`STUCK_DISTANCE` in the last
  :data:`STUCK_WINDOW` seconds (pinned against a wall or turning on the spot).
* **turning episode**: a maximal run of ``|yaw rate| > 20 deg/s`` in one direction, lasting
  at least 0.2 s, where same-direction runs less than 0.2 s apart count as one
  (:func:`robot.experiments.stats.turning_episodes`).
* **total turning angle**: the path length of the unwrapped heading (turning left then right
  by 90 deg counts 180 deg).
* **wall contacts**: new contacts between the robot's body and the walls
  (``Simulation.wall_contacts``).

Intervals: Wilson 95 % for rates, seeded percentile bootstrap 95 % for means.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from robot.experiments import adapter, stats
from robot.experiments.parallel import run_trials, trial_seed
from robot.experiments.recording import DT, Segment, Trace, check_seconds_scale, run_schedule
from robot.experiments.report import TRACES, Section, save_figure, table, write_rows

ANGLES = (60.0, 90.0, 120.0)
CONTROLLERS = ("MRC", adapter.NO_RECURRENCE, "Braitenberg")
BASELINES = CONTROLLERS[1:]
SHORT = {"MRC": "MRC", adapter.NO_RECURRENCE: "NoRec", "Braitenberg": "Br"}
"""Labels for crowded plot axes."""
TRIALS = 100
TRIAL_SECONDS = 20.0
ESCAPE_MARGIN = 0.5  # m beyond the starting distance from the vertex
STUCK_WINDOW = 5.0  # s
STUCK_DISTANCE = 0.05  # m
START_DISTANCE = (0.7, 1.2)  # m from the vertex, along the bisector, uniform
START_OFFSET = 0.15  # m, lateral offset from the bisector, uniform in +-
START_HEADING = 30.0  # deg, heading error from "facing the vertex", uniform in +-
SAMPLE_TRAJECTORIES = 8  # per condition, in the figure
AUTONOMOUS = (None, None, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class TrialSpec:
    controller: str
    angle: float
    index: int
    seconds: float = TRIAL_SECONDS

    @property
    def condition(self) -> str:
        return f"corner/{self.controller}/{self.angle:g}"

    @property
    def seed(self) -> int:
        return trial_seed(self.condition, self.index)


def start_pose(angle: float, seed: int) -> tuple[float, float, float, float]:
    """Random start for a trial: ``(x, y, yaw, distance from the vertex)`` in world
    coordinates, drawn from the trial's own seed (independent of any other trial).

    The distance is drawn along the bisector; the lateral offset is clipped so that the robot
    starts well inside the corner's sector also for the narrowest angle.
    """
    rng = np.random.default_rng(seed)
    dist = rng.uniform(*START_DISTANCE)
    half = math.radians(angle) / 2
    limit = max(0.0, dist * math.tan(half) - 2 * adapter.ROBOT_RADIUS)
    offset = float(np.clip(rng.uniform(-START_OFFSET, START_OFFSET), -limit, limit))
    err = math.radians(rng.uniform(-START_HEADING, START_HEADING))
    vx, vy, bis = adapter.corner_frame(angle)  # vertex and the bisector's outward direction
    x = vx + dist * math.cos(bis) - offset * math.sin(bis)
    y = vy + dist * math.sin(bis) + offset * math.cos(bis)
    yaw = math.atan2(vy - y, vx - x) + err
    return x, y, math.atan2(math.sin(yaw), math.cos(yaw)), math.hypot(x - vx, y - vy)


def measure_trial(trace: Trace, angle: float, d0: float) -> dict:
    """Corner measures of one recorded trial (definitions in the module docstring)."""
    vx, vy, _ = adapter.corner_frame(angle)
    dist = np.hypot(trace.pose[:, 0] - vx, trace.pose[:, 1] - vy)
    hit = np.flatnonzero(dist >= d0 + ESCAPE_MARGIN)
    escaped = len(hit) > 0
    end = int(hit[0]) + 1 if escaped else len(trace)
    yaw = trace.pose[:end, 2]
    episodes = stats.turning_episodes(yaw, DT)
    window = int(round(STUCK_WINDOW / DT))
    tail = trace.pose[max(0, len(trace) - window) :, :2]
    moved = float(np.hypot(*(tail[-1] - tail[0]))) if len(tail) > 1 else 0.0
    return {
        "escaped": bool(escaped),
        "t_escape": float(trace.t[end - 1]) if escaped else math.nan,
        "stuck": bool(not escaped and moved < STUCK_DISTANCE),
        "episodes": len(episodes),
        "largest_turn_deg": max((abs(math.degrees(e.angle)) for e in episodes), default=0.0),
        "total_turn_deg": math.degrees(stats.total_turning(yaw)),
        "net_turn_deg": math.degrees(float(np.unwrap(yaw)[-1] - yaw[0])) if end > 1 else 0.0,
        "wall_contacts": int(trace.contacts[end - 1]) if end else 0,
        "min_distance_m": float(dist[:end].min()),
        # Where a trial ends: how hard the front wheels still drive and what the IR sees.
        "final_front_drive": float(np.mean(np.abs(trace.motors[-window:, [3, 5]]))),
        "final_ir": float(np.mean(trace.ir[-window:])),
    }


def run_trial(spec: TrialSpec) -> dict:
    """One corner trial (module-level so that worker processes can run it)."""
    x, y, yaw, d0 = start_pose(spec.angle, spec.seed)
    sim = adapter.make_sim(
        arena="corner",
        angle=spec.angle,
        controller=spec.controller,
        start="transformed",
        pose=(x, y, yaw),
        seed=spec.seed,
    )
    vx, vy, _ = adapter.corner_frame(spec.angle)
    goal = d0 + ESCAPE_MARGIN

    def escaped(trace: Trace) -> bool:
        px, py, _ = trace.pose[-1]
        return math.hypot(px - vx, py - vy) >= goal

    trace = run_schedule(sim, [Segment("corner", spec.seconds, AUTONOMOUS)], stop=escaped)
    row = {
        "controller": spec.controller,
        "angle_deg": spec.angle,
        "index": spec.index,
        "seed": spec.seed,
        "start_x": x,
        "start_y": y,
        "start_yaw_deg": math.degrees(yaw),
        "start_distance_m": d0,
    }
    row |= measure_trial(trace, spec.angle, d0)
    step = max(1, len(trace) // 200)
    row["_path"] = trace.pose[::step, :2].copy()
    return row


def specs(trials: int, angles=ANGLES, seconds: float = TRIAL_SECONDS) -> list[TrialSpec]:
    return [
        TrialSpec(c, float(a), i, seconds)
        for a in angles
        for c in CONTROLLERS
        for i in range(trials)
    ]


def summarize(rows: list[dict], angles=ANGLES) -> dict:
    """Per-condition statistics, keyed ``"{controller}/{angle}/{measure}"``."""
    n: dict = {}
    for a in angles:
        for c in CONTROLLERS:
            sel = [r for r in rows if r["controller"] == c and r["angle_deg"] == a]
            key = f"{c}/{a:g}"
            k = sum(r["escaped"] for r in sel)
            n[f"{key}/trials"] = len(sel)
            n[f"{key}/escaped"] = k
            n[f"{key}/success_rate"] = k / len(sel) if sel else math.nan
            n[f"{key}/success_ci"] = stats.wilson(k, len(sel))
            n[f"{key}/stuck"] = sum(r["stuck"] for r in sel)
            one = sum(r["escaped"] and r["episodes"] <= 1 for r in sel)
            n[f"{key}/single_turn"] = one
            n[f"{key}/single_turn_rate"] = one / len(sel) if sel else math.nan
            n[f"{key}/single_turn_ci"] = stats.wilson(one, len(sel))
            boot_seed = trial_seed(f"bootstrap/{key}", 0)
            ok = [r for r in sel if r["escaped"]]
            n[f"{key}/t_escape"] = stats.bootstrap_mean([r["t_escape"] for r in ok], boot_seed)
            for m in ("episodes", "total_turn_deg", "largest_turn_deg", "wall_contacts"):
                n[f"{key}/{m}"] = stats.bootstrap_mean([r[m] for r in sel], boot_seed)
            n[f"{key}/episodes_escaped"] = stats.bootstrap_mean(
                [r["episodes"] for r in ok], boot_seed
            )
            stuck = [r for r in sel if r["stuck"]]
            if stuck:
                n[f"{key}/stuck_state"] = (
                    float(np.mean([r["final_front_drive"] for r in stuck])),
                    float(np.mean([r["final_ir"] for r in stuck])),
                )
    return n


def plot_trajectories(rows: list[dict], out: Path, angles=ANGLES) -> str:
    fig, axes = plt.subplots(
        len(CONTROLLERS),
        len(angles),
        figsize=(3.6 * len(angles), 3.6 * len(CONTROLLERS)),
        squeeze=False,
    )
    for j, a in enumerate(angles):
        walls = adapter.corner_walls(a)
        for i, c in enumerate(CONTROLLERS):
            ax = axes[i][j]
            for (x0, y0), (x1, y1) in walls:
                ax.plot([x0, x1], [y0, y1], color="k", lw=2)
            sel = [r for r in rows if r["controller"] == c and r["angle_deg"] == a]
            for r in sel[:SAMPLE_TRAJECTORIES]:
                p = r["_path"]
                style = "-" if r["escaped"] else ":"
                (line,) = ax.plot(p[:, 0], p[:, 1], style, lw=1)
                ax.plot(p[0, 0], p[0, 1], "o", ms=3, color=line.get_color())
                if not r["escaped"]:
                    ax.plot(p[-1, 0], p[-1, 1], "x", ms=5, color=line.get_color())
            ax.set_aspect("equal")
            ax.set_title(f"{c}, {a:g} deg", fontsize=9)
            ax.grid(alpha=0.3)
            ax.set_xlim(*adapter.corner_view(a)[0])
            ax.set_ylim(*adapter.corner_view(a)[1])
    fig.suptitle("Corner trials (first trials of each condition; dotted, x = not escaped)")
    return save_figure(fig, out, "corner_trajectories")


def plot_measures(rows: list[dict], out: Path, angles=ANGLES) -> str:
    measures = (
        ("episodes", "turning episodes"),
        ("total_turn_deg", "total turning (deg)"),
        ("t_escape", "time to escape (s)"),
        ("wall_contacts", "wall contacts"),
    )
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    for ax, (m, label) in zip(axes.ravel(), measures, strict=True):
        data, names = [], []
        for a in angles:
            for c in CONTROLLERS:
                vals = [r[m] for r in rows if r["controller"] == c and r["angle_deg"] == a]
                vals = [v for v in vals if math.isfinite(v)]
                data.append(vals or [math.nan])
                names.append(f"{SHORT[c]}\n{a:g}")
        ax.boxplot(data, tick_labels=names, showmeans=True)
        ax.set_title(label, fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    fig.suptitle(
        "Corner trials: per-trial measures by controller and corner angle\n"
        "(NoRec = MRC without recurrence, Br = Braitenberg; triangles: means)"
    )
    fig.tight_layout()
    return save_figure(fig, out, "corner_measures")


def run(
    out: Path,
    trials: int | None = None,
    jobs: int = 1,
    seconds_scale: float = 1.0,
    progress: bool = True,
    angles=ANGLES,
) -> Section:
    seconds_scale = check_seconds_scale(seconds_scale)
    trials = TRIALS if trials is None else trials
    rows = run_trials(
        run_trial,
        specs(trials, angles, TRIAL_SECONDS * seconds_scale),
        jobs,
        progress,
        desc="corner",
    )
    n = summarize(rows, angles)
    table_rows = [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows]
    csv = write_rows(out / TRACES / "corner_trials.csv", table_rows)
    files = [
        plot_trajectories(rows, out, angles),
        plot_measures(rows, out, angles),
        str(csv.relative_to(out)),
    ]
    n["rows"] = table_rows
    return Section(
        "corner",
        "Corner: MRC (memory) against controllers without memory",
        _markdown(n, files, trials, angles, TRIAL_SECONDS * seconds_scale),
        n,
        files,
    )


def _markdown(n: dict, files: list[str], trials: int, angles, seconds: float) -> str:
    rows = []
    for a in angles:
        for c in CONTROLLERS:
            k = f"{c}/{a:g}"
            rows.append(
                (
                    f"{a:g}",
                    c,
                    stats.fmt_rate(n[f"{k}/escaped"], n[f"{k}/trials"]),
                    stats.fmt_rate(n[f"{k}/single_turn"], n[f"{k}/trials"]),
                    n[f"{k}/stuck"],
                    stats.fmt_ci(*n[f"{k}/t_escape"], digits=1),
                    stats.fmt_ci(*n[f"{k}/episodes"], digits=1),
                    stats.fmt_ci(*n[f"{k}/episodes_escaped"], digits=1),
                    stats.fmt_ci(*n[f"{k}/largest_turn_deg"], digits=0),
                    stats.fmt_ci(*n[f"{k}/total_turn_deg"], digits=0),
                    stats.fmt_ci(*n[f"{k}/wall_contacts"], digits=1),
                )
            )
    text = [
        f"{trials} seeded trials per controller and corner angle, {seconds:g} s each at most. "
        f"Start on the bisector {START_DISTANCE[0]:g}-{START_DISTANCE[1]:g} m from the vertex, "
        f"lateral offset up to +-{START_OFFSET:g} m, heading error up to +-{START_HEADING:g} deg, "
        "facing the vertex; IR sensors drive I1 and I2. Trial i of a condition draws its start "
        "and its IR noise from a seed made of the condition and i alone, so the results do "
        "not depend on `--jobs`.",
        "",
        "**Escaped**: distance from the vertex reaches the starting distance + "
        f"{ESCAPE_MARGIN:g} m. **Single turn**: escaped with at most one turning episode. "
        "**Stuck**: not escaped and moved less than "
        f"{STUCK_DISTANCE * 100:g} cm in the last {STUCK_WINDOW:g} s. **Turning episode**: a "
        "run of |yaw rate| > 20 deg/s in one direction for at least 0.2 s (gaps under 0.2 s "
        "merged). Time to escape is over escaped trials; the other means over all trials, up "
        "to escape or the end. Rates with Wilson 95 % intervals, means with bootstrap 95 % "
        "intervals.",
        "",
        table(
            (
                "angle",
                "controller",
                "escaped",
                "single turn",
                "stuck",
                "time to escape (s)",
                "turning episodes",
                "turning episodes (escaped)",
                "largest turn (deg)",
                "total turning (deg)",
                "wall contacts",
            ),
            rows,
        ),
        _verdict(n, angles),
        "",
        f"![corner trajectories]({files[0]})",
        "",
        f"![corner measures]({files[1]})",
        "",
        f"Per-trial table: `{files[2]}`.",
    ]
    return "\n".join(text)


def _verdict(n: dict, angles) -> str:
    lines = [
        "The claim, tested angle by angle. *MRC: one large turn* = escaped with at most one "
        "turning episode; *without memory: several turns or stuck* = everything else. A "
        "baseline is beaten when the Wilson intervals of the one-turn rates are disjoint.",
        "",
    ]
    holds = {b: [] for b in BASELINES}
    for a in angles:
        m = f"MRC/{a:g}"
        nm = n[f"{m}/trials"]
        parts = [
            f"- **{a:g} deg**: MRC escaped {n[f'{m}/escaped']}/{nm}, "
            f"{n[f'{m}/single_turn']}/{nm} in one turn (largest turn "
            f"{n[f'{m}/largest_turn_deg'][0]:.0f} deg)."
        ]
        for base in BASELINES:
            b = f"{base}/{a:g}"
            nb = n[f"{b}/trials"]
            better = n[f"{m}/single_turn_ci"][0] > n[f"{b}/single_turn_ci"][1]
            holds[base].append(better)
            esc = n[f"{b}/episodes_escaped"][0]
            parts.append(
                f"{base}: escaped {n[f'{b}/escaped']}/{nb}, {n[f'{b}/single_turn']}/{nb} in one "
                f"turn, {n[f'{b}/stuck']} stuck, "
                f"{n[f'{b}/episodes'][0]:.1f} turning episodes per trial"
                + (f" ({esc:.1f} when escaping)" if math.isfinite(esc) else "")
                + (" - MRC better." if better else " - not distinguishable from the MRC.")
            )
        lines.append(" ".join(parts))
    lines.append("")
    for base in BASELINES:
        h = holds[base]
        if all(h):
            lines.append(
                f"Against {base} the claim holds at every angle tested: the MRC escapes in "
                "one large turn significantly more often."
            )
        else:
            bad = ", ".join(f"{a:g}" for a, ok in zip(angles, h, strict=True) if not ok)
            lines.append(f"Against {base} the claim is not shown at {bad} deg.")
    lines += [""]
    for a in angles:
        stuck = n.get(f"Braitenberg/{a:g}/stuck_state")
        if stuck is not None:
            lines.append(
                f"Stuck Braitenberg trials ({a:g} deg) end with the front wheels at |M4|, |M6| = "
                f"{stuck[0]:.2f} and IR proximity {stuck[1]:.2f}: the two IR signals balance "
                "and the robot stops in front of the corner."
            )
            break
    lines += [
        "",
        f"{adapter.NO_RECURRENCE} is the paper's network with the MRC's self (5.4) and cross "
        "(-3.55) synapses removed and nothing else changed, so it isolates the memory: H1 and "
        "H2 follow the IR signals, and the robot switches between turning and driving as the "
        "readings change. Braitenberg is `neuro.Braitenberg` (each IR signal reverses the "
        "opposite front wheel through the MRC's input gain). Other memoryless designs (a "
        "forward bias, other gains) are not tested here. A stuck robot turns little, so "
        "turning counts over all trials can be lower for a baseline than for the MRC.",
    ]
    return "\n".join(lines)
