"""The corner claim: the MRC's memory escapes a corner in one large turn, a controller
without memory "needs to turn several times ... or sometimes gets stuck".

Two memoryless controllers stand against the network (``neuro.KINDS``): the same network
without the MRC's recurrent synapses (``"no-memory"``, the memory ablation proper) and the
Braitenberg baseline (``"braitenberg"``, the paper's "classical Braitenberg control").

Many seeded trials per condition (controller x corner angle), each one
:func:`robot.measure.corner_trial`: the start distribution, the escape rule, the stuck rule and
the turning episodes are defined there, once, for the tests, ``scripts/measure_robot.py`` and
this experiment.

Intervals: Wilson 95 % for rates, seeded percentile bootstrap 95 % for means; the claim is
tested with Fisher's exact test per angle and baseline, Bonferroni-corrected over the summary's
tests (:mod:`experiments.stats`).
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

import neuro
from experiments import stats
from experiments.parallel import run_trials
from experiments.report import Section, figure_file, frame, new_figure, table, table_file
from experiments.schedule import check_seconds_scale
from robot import measure
from robot.model import ArenaConfig

ANGLES = (60.0, 90.0, 120.0)
CONTROLLERS = tuple(neuro.KINDS)
"""``network``, ``no-memory``, ``braitenberg``."""
BASELINES = CONTROLLERS[1:]
TRIALS = 100
SAMPLE_TRAJECTORIES = 8
"""Trials per condition drawn in the trajectory figure."""
PATH_POINTS = 200
"""Points kept of each trial's path for the figure."""
OUTCOMES = ("single_turn", "escaped")
"""The per-trial outcomes compared between the network and each baseline; ``single_turn``
(escaped with at most one turning episode) is the paper's claim."""
RATES = ("escaped", "single_turn", "stuck")
MEANS = (
    ("escape_time_s", True),
    ("episodes", False),
    ("episodes_escaped", True),
    ("largest_turn_deg", False),
    ("total_turn_deg", False),
    ("wall_contacts", False),
)
"""Means in the summary, and whether each is over the escaped trials only."""


@dataclass(frozen=True)
class TrialSpec:
    kind: str
    angle: float
    index: int
    seconds: float = measure.TRIAL_SECONDS


def run_trial(spec: TrialSpec) -> tuple[dict, np.ndarray]:
    """One corner trial (module-level so that worker processes can run it): its table row and
    its path (x, y), thinned to at most about :data:`PATH_POINTS` points."""
    trial = measure.corner_trial(spec.kind, spec.angle, spec.index, seconds=spec.seconds)
    path = trial.trace.values("x_m", "y_m")
    step = max(1, len(path) // PATH_POINTS)
    return trial.row(), path[::step].copy()


def specs(trials: int, angles: Sequence[float], seconds: float) -> list[TrialSpec]:
    return [
        TrialSpec(c, float(a), i, seconds)
        for a in angles
        for c in CONTROLLERS
        for i in range(trials)
    ]


def _select(trials: pd.DataFrame, kind: str, angle: float) -> pd.DataFrame:
    return trials[(trials["controller"] == kind) & (trials["angle_deg"] == angle)]


def summarize(trials: pd.DataFrame, angles: Sequence[float]) -> pd.DataFrame:
    """Per condition and metric: rates with Wilson intervals, means with bootstrap intervals
    (one row per controller, angle and metric)."""
    out = []
    for a in angles:
        for kind in CONTROLLERS:
            sel = _select(trials, kind, a)
            key = {"angle_deg": a, "controller": kind}
            for metric in RATES:
                k, n = int(sel[metric].sum()), len(sel)
                low, high = stats.wilson(k, n)
                out.append(
                    key
                    | {
                        "metric": metric,
                        "n": n,
                        "count": k,
                        "estimate": k / n if n else math.nan,
                        "ci_low": low,
                        "ci_high": high,
                        "interval": "wilson",
                    }
                )
            seed = measure.trial_seed(f"bootstrap/{kind}/{a:g}", 0)
            ok = sel[sel["escaped"] == 1]
            for metric, escaped_only in MEANS:
                rows = ok if escaped_only else sel
                column = "episodes" if metric == "episodes_escaped" else metric
                mean, low, high = stats.bootstrap_mean(rows[column].to_numpy(float), seed)
                out.append(
                    key
                    | {
                        "metric": metric,
                        "n": len(rows),
                        "count": math.nan,
                        "estimate": mean,
                        "ci_low": low,
                        "ci_high": high,
                        "interval": "bootstrap",
                    }
                )
    return frame(out)


def compare(trials: pd.DataFrame, angles: Sequence[float]) -> pd.DataFrame:
    """Fisher's exact test of each outcome, network against each baseline, per angle; p
    Bonferroni-adjusted over every row. ``network_better`` is 1 where the adjusted p is below
    :data:`stats.ALPHA` and the network's rate is the higher one."""
    out = []
    for a in angles:
        net = _select(trials, "network", a)
        for base in BASELINES:
            other = _select(trials, base, a)
            for outcome in OUTCOMES:
                k1, n1 = int(net[outcome].sum()), len(net)
                k2, n2 = int(other[outcome].sum()), len(other)
                odds, p = stats.fisher(k1, n1, k2, n2)
                out.append(
                    {
                        "angle_deg": a,
                        "baseline": base,
                        "outcome": outcome,
                        "network_count": k1,
                        "network_n": n1,
                        "baseline_count": k2,
                        "baseline_n": n2,
                        "odds_ratio": odds,
                        "p_value": p,
                    }
                )
    df = frame(out)
    df["p_adjusted"] = np.minimum(1.0, df["p_value"] * len(df))
    better = df["network_count"] / df["network_n"] > df["baseline_count"] / df["baseline_n"]
    df["network_better"] = ((df["p_adjusted"] < stats.ALPHA) & better).astype(np.int8)
    return df


def corner_walls(angle: float) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """The corner's two wall faces as segments from the vertex, for plots."""
    half = math.radians(angle) / 2
    length = ArenaConfig().corner_wall_length
    return [((0.0, 0.0), (length * math.cos(half), s * length * math.sin(half))) for s in (1, -1)]


def corner_axes(ax, angle: float) -> None:
    """Draw the walls of an ``angle`` corner on ``ax``, with equal axes around it."""
    for (x0, y0), (x1, y1) in corner_walls(angle):
        ax.plot([x0, x1], [y0, y1], color="k", lw=2)
    ax.set_aspect("equal")
    ax.set_xlim(-0.3, 2.2)
    ax.set_ylim(-1.25, 1.25)
    ax.grid(alpha=0.3)


def plot_trajectories(trials: pd.DataFrame, paths: list[np.ndarray], angles: Sequence[float]):
    fig = new_figure(3.6 * len(angles), 3.6 * len(CONTROLLERS))
    axes = fig.subplots(len(CONTROLLERS), len(angles), squeeze=False)
    for j, a in enumerate(angles):
        for i, kind in enumerate(CONTROLLERS):
            ax = axes[i][j]
            corner_axes(ax, a)
            sel = _select(trials, kind, a).head(SAMPLE_TRAJECTORIES)
            for k, escaped in zip(sel.index, sel["escaped"], strict=True):
                p = paths[k]
                (line,) = ax.plot(p[:, 0], p[:, 1], "-" if escaped else ":", lw=1)
                ax.plot(p[0, 0], p[0, 1], "o", ms=3, color=line.get_color())
                if not escaped:
                    ax.plot(p[-1, 0], p[-1, 1], "x", ms=5, color=line.get_color())
            ax.set_title(f"{neuro.KINDS[kind]}, {a:g} deg", fontsize=9)
    fig.suptitle("Corner trials (first trials of each condition; dotted, x = not escaped)")
    return fig


def plot_measures(trials: pd.DataFrame, summary: pd.DataFrame, angles: Sequence[float]):
    """Every trial's value (dots, jittered sideways) and the summary's mean with its bootstrap
    95 % interval (black bar) per controller and angle, for four measures."""
    measures = (
        ("episodes", "turning episodes"),
        ("total_turn_deg", "total turning (deg)"),
        ("escape_time_s", "time to escape (s), escaped trials"),
        ("wall_contacts", "wall contacts"),
    )
    means = summary.set_index(["controller", "angle_deg", "metric"])
    jitter = np.random.default_rng(0)
    fig = new_figure(12, 8)
    axes = fig.subplots(2, 2)
    for ax, (m, title) in zip(axes.ravel(), measures, strict=True):
        names = []
        for i, (a, kind) in enumerate((a, k) for a in angles for k in CONTROLLERS):
            vals = _select(trials, kind, a)[m].to_numpy(float)
            vals = vals[np.isfinite(vals)]
            color = f"C{CONTROLLERS.index(kind)}"
            ax.plot(
                i + jitter.uniform(-0.25, 0.25, len(vals)), vals, ".", ms=3, alpha=0.4, color=color
            )
            r = means.loc[(kind, a, m)]
            if np.isfinite(r["estimate"]):
                low, high = r["ci_low"], r["ci_high"]
                err = [[r["estimate"] - low], [high - r["estimate"]]] if np.isfinite(low) else None
                ax.errorbar([i], [r["estimate"]], yerr=err, fmt="_", ms=14, color="k", capsize=4)
            names.append(textwrap.fill(neuro.KINDS[kind], 14) + f"\n{a:g} deg")
        ax.set_xticks(range(len(names)), names)
        ax.set_xlim(-0.5, len(names) - 0.5)
        ax.set_title(title, fontsize=9)
        ax.tick_params(labelsize=6)
        ax.grid(alpha=0.3)
    fig.suptitle("Corner trials: every trial (dots) and the mean with its 95 % interval (black)")
    fig.tight_layout()
    return fig


def run(
    trials: int | None = None,
    jobs: int = 1,
    seconds_scale: float = 1.0,
    progress: bool = True,
    angles: Sequence[float] = ANGLES,
) -> Section:
    """``trials`` seeded corner trials (default :data:`TRIALS`) per controller and angle."""
    seconds_scale = check_seconds_scale(seconds_scale)
    trials = TRIALS if trials is None else trials
    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    angles = tuple(float(a) for a in angles)
    if not angles:
        raise ValueError("angles must name at least one corner angle")
    seconds = measure.TRIAL_SECONDS * seconds_scale
    results = run_trials(run_trial, specs(trials, angles, seconds), jobs, progress, "corner")
    table_trials = frame(row for row, _ in results)
    paths = [path for _, path in results]
    summary = summarize(table_trials, angles)
    tests = compare(table_trials, angles)
    numbers = {
        f"{r.controller}/{r.angle_deg:g}/{r.metric}": r.estimate for r in summary.itertuples()
    }
    numbers |= {
        f"p/{r.baseline}/{r.angle_deg:g}/{r.outcome}": r.p_adjusted for r in tests.itertuples()
    }
    section = Section(
        "corner",
        "Corner: the network (memory) against controllers without memory",
        "",
        numbers,
        tables={"corner_trials": table_trials, "corner_summary": summary, "corner_tests": tests},
        figures={
            "corner_trajectories": plot_trajectories(table_trials, paths, angles),
            "corner_measures": plot_measures(table_trials, summary, angles),
        },
    )
    section.body = _markdown(section, trials, angles, seconds)
    return section


def _markdown(section: Section, trials: int, angles: Sequence[float], seconds: float) -> str:
    summary = section.tables["corner_summary"].set_index(["controller", "angle_deg", "metric"])
    per_trial = section.tables["corner_trials"]

    def rate(kind, a, m):
        r = summary.loc[(kind, a, m)]
        return stats.fmt_rate(int(r["count"]), int(r["n"]))

    def mean(kind, a, m, digits):
        r = summary.loc[(kind, a, m)]
        return stats.fmt_ci(r["estimate"], r["ci_low"], r["ci_high"], digits=digits)

    rows = [
        (
            f"{a:g}",
            neuro.KINDS[c],
            rate(c, a, "escaped"),
            rate(c, a, "single_turn"),
            int(summary.loc[(c, a, "stuck")]["count"]),
            mean(c, a, "escape_time_s", 1),
            mean(c, a, "episodes", 1),
            mean(c, a, "episodes_escaped", 1),
            mean(c, a, "largest_turn_deg", 0),
            mean(c, a, "total_turn_deg", 0),
            mean(c, a, "wall_contacts", 1),
        )
        for a in angles
        for c in CONTROLLERS
    ]
    lo, hi = measure.START_DISTANCE
    text = [
        f"{trials} seeded trials per controller and corner angle, {seconds:g} s each at most "
        "(`robot.measure.corner_trial`). Start on the bisector "
        f"{lo:g}-{hi:g} m from the vertex, lateral offset up to +-{measure.START_OFFSET:g} m, "
        f"heading error up to +-{measure.START_HEADING_DEG:g} deg, facing the vertex; IR "
        "sensors drive I1 and I2. Trial i of a condition draws its start and its IR noise from "
        "a seed made of the condition and i alone, so the results do not depend on `--jobs`.",
        "",
        "**Escaped**: distance from the vertex reaches the starting distance + "
        f"{measure.ESCAPE_MARGIN:g} m. **Single turn**: escaped with at most one turning "
        f"episode. **Stuck**: not escaped and moved less than {measure.STUCK_DISTANCE * 100:g} "
        f"cm in the last {measure.STUCK_WINDOW:g} s. **Turning episode**: a run of |yaw rate| "
        f"> {measure.TURN_RATE_DEG:g} deg/s in one direction for at least "
        f"{measure.TURN_MIN_SECONDS:g} s (gaps under {measure.TURN_MERGE_SECONDS:g} s merged). "
        "Time to escape and turning episodes (escaped) are over escaped trials; the other means "
        "over all trials, up to escape or the end. Rates with Wilson 95 % intervals, means with "
        "bootstrap 95 % intervals (scipy).",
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
        _verdict(section.tables["corner_tests"], summary, angles),
        "",
        _stuck_sentence(per_trial, angles),
        "",
        f"![corner trajectories]({figure_file('corner_trajectories')})",
        "",
        f"![corner measures]({figure_file('corner_measures')})",
        "",
        f"Tables: `{table_file('corner_trials')}` (one row per trial), "
        f"`{table_file('corner_summary')}` (one row per condition and metric), "
        f"`{table_file('corner_tests')}` (the tests).",
    ]
    return "\n".join(t for t in text if t is not None)


def _verdict(tests: pd.DataFrame, summary: pd.DataFrame, angles: Sequence[float]) -> str:
    m = len(tests)
    lines = [
        "The claim, tested angle by angle: *one large turn* = escaped with at most one turning "
        "episode. Fisher's exact test (two-sided) compares the network's count with each "
        f"baseline's; p is Bonferroni-adjusted over the summary's {m} tests (both outcomes, "
        f"every angle and baseline), and a baseline is beaten where the adjusted p < "
        f"{stats.ALPHA:g} and the network's rate is higher.",
        "",
        table(
            (
                "angle",
                "baseline",
                "outcome",
                "network",
                "baseline",
                "p (adjusted)",
                "network better",
            ),
            [
                (
                    f"{r.angle_deg:g}",
                    neuro.KINDS[r.baseline],
                    r.outcome.replace("_", " "),
                    f"{r.network_count}/{r.network_n}",
                    f"{r.baseline_count}/{r.baseline_n}",
                    stats.fmt_p(r.p_adjusted),
                    "yes" if r.network_better else "no",
                )
                for r in tests.itertuples()
            ],
        ),
    ]
    claim = tests[tests["outcome"] == "single_turn"]
    for base in BASELINES:
        sel = claim[claim["baseline"] == base]
        label = neuro.KINDS[base]
        if len(sel) and sel["network_better"].all():
            worst = stats.fmt_p(sel["p_adjusted"].max())
            lines.append(
                f"Against {label}: the claim holds at every angle tested; the network escapes "
                f"in one large turn significantly more often (adjusted p <= {worst})."
            )
        else:
            bad = ", ".join(f"{a:g}" for a in sel[sel["network_better"] == 0]["angle_deg"])
            lines.append(f"Against {label}: the claim is not shown at {bad} deg.")
    lines += [
        "",
        f"The {neuro.KINDS['no-memory']} is the paper's network with the MRC's self (5.4) and "
        "cross (-3.55) synapses removed and nothing else changed, so it isolates the memory: H1 "
        "and H2 follow the IR signals, and the robot switches between turning and driving as the "
        "readings change. Braitenberg is `neuro.Braitenberg` (each IR signal reverses the "
        "opposite front wheel through the MRC's input gain). Other memoryless designs (a forward "
        "bias, other gains) are not tested here. A stuck robot turns little, so turning counts "
        "over all trials can be lower for a baseline than for the network.",
    ]
    return "\n".join(lines)


def _stuck_sentence(trials: pd.DataFrame, angles: Sequence[float]) -> str | None:
    for a in angles:
        stuck = _select(trials, "braitenberg", a)
        stuck = stuck[stuck["stuck"] == 1]
        if len(stuck):
            return (
                f"Stuck Braitenberg trials ({a:g} deg) end with the front wheels at |M4|, |M6| = "
                f"{stuck['final_front_drive'].mean():.2f} and IR proximity "
                f"{stuck['final_ir_p'].mean():.2f}: the two IR signals balance and the robot "
                "stops in front of the corner."
            )
    return None
