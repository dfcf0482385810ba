"""The corner claim: the MRC's memory escapes a corner in one large turn, a controller
without memory "needs to turn several times ... or sometimes gets stuck".

Three controllers per wheel model and corner angle (:mod:`experiments.baselines`): the network,
the same network without the MRC's recurrent synapses (``"no-memory"``) and the best member of
the Braitenberg family (``neuro.Braitenberg(gain, bias)`` over :data:`baselines.GRID`), chosen
per wheel model on tuning trials whose seeds are never used for the evaluation.

Every trial is :func:`robot.measure.corner_trial`: the start distribution, the escape rule,
the stuck rule and the turning episodes are defined there, once, for the tests,
``scripts/measure_robot.py`` and this experiment.

Statistics (:mod:`experiments.stats`): Wilson 95 % intervals for rates, seeded percentile
bootstrap 95 % intervals for means; the claim is tested per wheel model, angle and baseline
with a one-sided Fisher exact test (H1: the network escapes in one turn more often), the p
values Holm-adjusted over the family of those tests.

Its figures are drawn by :mod:`experiments.corner_figures`, its text written by
:mod:`experiments.corner_text`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

import robot
from experiments import baselines, stats
from experiments.baselines import BASELINES, CONTROLLERS
from experiments.corner_figures import (
    plot_measures,
    plot_trajectories,
    plot_tuning,
    select,
)
from experiments.corner_text import corner_markdown
from experiments.report import Section, frame
from experiments.schedule import check_seconds_scale, check_trials, check_wheels
from robot import measure, metrics
from robot.corner_batch import CornerSpec, corner_trials

ANGLES = (45.0, 60.0, 90.0, 120.0, 150.0)
WHEELS = tuple(robot.WHEEL_MODELS)
TRIALS = 20
"""Evaluation trials per wheel model, angle and controller. With 20 against 20, a one-sided
Fisher test reaches p < 0.001 for 18 against 7 one-turn escapes, and the default run of ``all``
stays within about 15 minutes on two cores."""
TUNING_TRIALS = 2
"""Tuning trials per grid member, wheel model and angle (10 per member at the five angles)."""
PATH_POINTS = 200
"""Points kept of each trial's path for the figure."""
OUTCOMES = ("single_turn", "escaped")
"""The per-trial outcomes compared between the network and each baseline: ``single_turn``
(escaped with at most one turning episode) is the paper's claim and the primary family of
tests; ``escaped`` is secondary."""
PRIMARY = OUTCOMES[0]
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
TUNING_KEYS = (("escaped", False), ("episodes", True), ("escape_time_s", True))
"""How the best Braitenberg member is chosen on the tuning trials: most escapes, then fewer
turning episodes per trial, then a shorter mean time to escape (then grid order)."""


@dataclass(frozen=True)
class TrialSpec:
    kind: str
    angle: float
    index: int
    seconds: float = measure.TRIAL_SECONDS
    wheels: str = "friction"
    options: tuple[tuple[str, float], ...] = ()
    stage: str | None = None
    mechanics: str = "lab"


def run_trial(spec: TrialSpec) -> tuple[dict, np.ndarray]:
    """One corner trial (module-level so that worker processes can run it): its table row and
    its path (x, y), thinned to at most about :data:`PATH_POINTS` points."""
    trial = measure.corner_trial(
        spec.kind,
        spec.angle,
        spec.index,
        seconds=spec.seconds,
        wheels=spec.wheels,
        options=dict(spec.options),
        stage=spec.stage,
        mechanics=spec.mechanics,
    )
    assert isinstance(trial.trace, robot.Trace), "corner_trial keeps its trace by default"
    return trial.row(), _thinned(trial.trace.values("x_m", "y_m"))


def _thinned(path: np.ndarray) -> np.ndarray:
    step = max(1, len(path) // PATH_POINTS)
    return path[::step].copy()


def run_batched(
    todo: Sequence[TrialSpec], jobs: int, progress: bool, desc: str
) -> list[tuple[dict, np.ndarray]]:
    """:func:`run_trial` for every spec, through the batched engine (:mod:`robot.batch`: one
    compiled model per arena, the physics in ``jobs`` threads; the same trials, bit for bit),
    in the order of ``todo``."""
    specs = [
        CornerSpec(
            kind=t.kind,
            angle=t.angle,
            index=t.index,
            wheels=t.wheels,
            mechanics=t.mechanics,
            seconds=t.seconds,
            options=t.options,
            stage=t.stage,
        )  # fmt: skip
        for t in todo
    ]
    with tqdm(total=len(specs), desc=desc, unit="trial", disable=not progress, leave=False) as bar:
        trials = corner_trials(specs, threads=jobs, keep_columns=True, on_done=bar.update)
    return [(t.row(), _columns_path(t.trace)) for t in trials]


def _columns_path(columns: robot.Trace | Mapping[str, np.ndarray] | None) -> np.ndarray:
    """The thinned path (x, y) of a batched trial's recorded columns."""
    assert columns is not None, "corner_trials(keep_columns=True) attaches the columns"
    return _thinned(np.column_stack([columns["x_m"], columns["y_m"]]))


def _items(options: Mapping[str, float] | None) -> tuple[tuple[str, float], ...]:
    return tuple(sorted((options or {}).items()))


def tuning_specs(
    grid: Sequence[Mapping[str, float]],
    trials: int,
    angles: Sequence[float],
    wheels: Sequence[str],
    seconds: float,
    mechanics: str = "lab",
) -> list[TrialSpec]:
    """Every grid member on trials ``0..trials-1`` of the tuning stage (the same starts for
    every member)."""
    return [
        TrialSpec("braitenberg", float(a), i, seconds, w, _items(m), measure.TUNING, mechanics)
        for w in wheels
        for m in grid
        for a in angles
        for i in range(trials)
    ]


def specs(
    trials: int,
    angles: Sequence[float],
    seconds: float,
    wheels: Sequence[str] = ("friction",),
    best: Mapping[str, Mapping[str, float]] | None = None,
    mechanics: str = "lab",
) -> list[TrialSpec]:
    """The evaluation trials: each controller, angle and wheel model; ``best[wheels]`` is the
    Braitenberg member evaluated (the default member without it)."""
    best = best or {}
    return [
        TrialSpec(
            c,
            float(a),
            i,
            seconds,
            w,
            _items(best.get(w)) if c == "braitenberg" else (),
            None,
            mechanics,
        )
        for w in wheels
        for a in angles
        for c in CONTROLLERS
        for i in range(trials)
    ]


def tuning_summary(tuning: pd.DataFrame, grid: Sequence[Mapping[str, float]]) -> pd.DataFrame:
    """One row per wheel model and grid member: its tuning trials' escapes, one-turn escapes,
    stuck trials, mean turning episodes and mean time to escape, ranked by
    :data:`TUNING_KEYS` within each wheel model (``rank``, ``chosen``)."""
    return baselines.summarize_tuning(tuning, grid, _tuning_measures, TUNING_KEYS)


def _tuning_measures(sel: pd.DataFrame) -> dict[str, float]:
    ok = sel[sel["escaped"] == 1]
    return {
        "escaped": int(sel["escaped"].sum()),
        "single_turn": int(sel["single_turn"].sum()),
        "stuck": int(sel["stuck"].sum()),
        "episodes": float(sel["episodes"].mean()),
        "escape_time_s": float(ok["escape_time_s"].mean()) if len(ok) else math.nan,
        "wall_contacts": float(sel["wall_contacts"].mean()),
    }


def summarize(
    trials: pd.DataFrame, angles: Sequence[float], wheels: Sequence[str] = ("friction",)
) -> pd.DataFrame:
    """Per condition and metric: rates with Wilson intervals, means with bootstrap intervals
    (one row per wheel model, angle, controller and metric)."""
    out = []
    for w in wheels:
        for a in angles:
            for kind in CONTROLLERS:
                sel = select(trials, kind, a, w)
                key = {"wheels": w, "angle_deg": a, "controller": kind}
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
                seed = metrics.trial_seed(f"bootstrap/{w}/{kind}/{a:g}", 0)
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


def compare(
    trials: pd.DataFrame, angles: Sequence[float], wheels: Sequence[str] = ("friction",)
) -> pd.DataFrame:
    """One-sided Fisher exact tests, network against each baseline, per wheel model, angle and
    outcome (H1: the network's rate is higher); ``p_adjusted`` is Holm's over the tests of the
    same outcome (a family: every wheel model, angle and baseline), and ``network_better`` is 1
    where it is below :data:`stats.ALPHA`."""
    out = []
    for w in wheels:
        for a in angles:
            net = select(trials, "network", a, w)
            for base in BASELINES:
                other = select(trials, base, a, w)
                for outcome in OUTCOMES:
                    k1, n1 = int(net[outcome].sum()), len(net)
                    k2, n2 = int(other[outcome].sum()), len(other)
                    odds, p = stats.fisher(k1, n1, k2, n2, alternative="greater")
                    out.append(
                        {
                            "wheels": w,
                            "angle_deg": a,
                            "baseline": base,
                            "gain": float(other["gain"].iloc[0]) if "gain" in other else math.nan,
                            "bias": float(other["bias"].iloc[0]) if "bias" in other else math.nan,
                            "outcome": outcome,
                            "family": "primary" if outcome == PRIMARY else "secondary",
                            "network_count": k1,
                            "network_n": n1,
                            "baseline_count": k2,
                            "baseline_n": n2,
                            "odds_ratio": odds,
                            "alternative": "greater",
                            "p_value": p,
                        }
                    )
    df = frame(out)
    df["p_adjusted"] = np.nan
    for outcome in OUTCOMES:
        sel = df["outcome"] == outcome
        df.loc[sel, "p_adjusted"] = stats.holm(df.loc[sel, "p_value"].to_numpy())
    df["network_better"] = (df["p_adjusted"] < stats.ALPHA).astype(np.int8)
    return df


def run(
    trials: int | None = None,
    jobs: int = 1,
    seconds_scale: float = 1.0,
    progress: bool = True,
    angles: Sequence[float] = ANGLES,
    wheels: Sequence[str] = WHEELS,
    mechanics: str = "lab",
    tuning_trials: int | None = None,
    grid: Sequence[Mapping[str, float]] | None = None,
) -> Section:
    """Tune the Braitenberg family on ``tuning_trials`` per member, angle and wheel model
    (default :data:`TUNING_TRIALS`), then run ``trials`` evaluation trials (default
    :data:`TRIALS`) per controller, angle and wheel model."""
    seconds_scale = check_seconds_scale(seconds_scale)
    trials = check_trials(trials, TRIALS)
    tuning_trials = check_trials(tuning_trials, TUNING_TRIALS, "tuning trials")
    angles = tuple(float(a) for a in angles)
    if not angles:
        raise ValueError("angles must name at least one corner angle")
    wheels = check_wheels(wheels)
    members = baselines.check_grid(grid)
    seconds = measure.TRIAL_SECONDS * seconds_scale

    done = baselines.tune_then_evaluate(
        lambda todo, desc: run_batched(todo, jobs, progress, desc),
        tuning_specs(members, tuning_trials, angles, wheels, seconds, mechanics),
        tuning_summary,
        members,
        lambda best: specs(trials, angles, seconds, wheels, best, mechanics),
        "corner",
    )
    table_tuning, tuning, best, table_trials = done.tuning_runs, done.tuning, done.best, done.runs
    paths = [path for _, path in done.results]
    summary = summarize(table_trials, angles, wheels)
    tests = compare(table_trials, angles, wheels)
    numbers = {
        f"{r.wheels}/{r.controller}/{r.angle_deg:g}/{r.metric}": r.estimate
        for r in summary.itertuples()
    }
    numbers |= {
        f"p/{r.wheels}/{r.baseline}/{r.angle_deg:g}/{r.outcome}": r.p_value
        for r in tests.itertuples()
    }
    numbers |= {
        f"p_adjusted/{r.wheels}/{r.baseline}/{r.angle_deg:g}/{r.outcome}": r.p_adjusted
        for r in tests.itertuples()
    }
    numbers |= baselines.best_numbers(best)
    stuck = stuck_claim(table_trials, wheels)
    numbers |= {f"stuck_claim/{k}": v for k, v in stuck.items()}
    section = Section(
        "corner",
        "Corner: the network (memory) against the best controllers without memory",
        "",
        numbers,
        tables={
            "corner_tuning": table_tuning,
            "corner_tuning_summary": tuning,
            "corner_trials": table_trials,
            "corner_summary": summary,
            "corner_tests": tests,
        },
        figures={
            "corner_tuning": plot_tuning(tuning),
            "corner_trajectories": plot_trajectories(table_trials, paths, angles, wheels),
            "corner_measures": plot_measures(table_trials, summary, angles, wheels),
        },
    )
    section.body = corner_markdown(
        section, trials, tuning_trials, angles, wheels, seconds, mechanics
    )
    return section


def best_memoryless(trials: pd.DataFrame, wheels: str) -> str:
    """The baseline that escaped most often over every angle on ``wheels`` (ties: fewer stuck
    trials, then the order of :data:`BASELINES`)."""
    scores = []
    for i, base in enumerate(BASELINES):
        sel = trials[(trials["controller"] == base) & (trials["wheels"] == wheels)]
        scores.append((-int(sel["escaped"].sum()), int(sel["stuck"].sum()), i, base))
    return min(scores)[-1]


def stuck_claim(trials: pd.DataFrame, wheels: Sequence[str]) -> dict[str, float | str]:
    """The numbers behind "without memory it sometimes gets stuck", per wheel model, for the
    best memoryless controller (:func:`best_memoryless`): its stuck and escaped trials over
    every angle, the angles where it got stuck at least once, and the turning episodes of its
    escapes."""
    out: dict[str, float | str] = {}
    for w in wheels:
        base = best_memoryless(trials, w)
        sel = trials[(trials["controller"] == base) & (trials["wheels"] == w)]
        ok = sel[sel["escaped"] == 1]
        by_angle = sel.groupby("angle_deg")["stuck"].mean()
        out[f"{w}/controller"] = base
        out[f"{w}/n"] = len(sel)
        out[f"{w}/stuck"] = int(sel["stuck"].sum())
        out[f"{w}/escaped"] = int(sel["escaped"].sum())
        out[f"{w}/single_turn"] = int(sel["single_turn"].sum())
        out[f"{w}/angles_stuck"] = int((by_angle > 0).sum())
        out[f"{w}/angles"] = len(by_angle)
        out[f"{w}/stuck_min"] = float(by_angle.min())
        out[f"{w}/stuck_max"] = float(by_angle.max())
        out[f"{w}/episodes_escaped"] = float(ok["episodes"].mean()) if len(ok) else math.nan
        out[f"{w}/several_turns"] = int((ok["episodes"] > 1).sum())
        out[f"{w}/neither"] = int(((sel["escaped"] == 0) & (sel["stuck"] == 0)).sum())
    return out
