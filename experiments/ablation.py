"""Graceful degradation: remove each module in turn and measure which behaviours survive.

The paper claims that "modules can be completely removed leading to graceful degradation of
the agent's functionality while as a whole the system can still function partially". Each
condition (the full network, the network without one of MRC, VRN, CPG, PSN, and the two
memoryless references of ``neuro.KINDS``) is run through five behaviour tests, each with a
measured number and a pass threshold:

=================== ========================================================== ==============
behaviour           test                                                       survives if
=================== ========================================================== ==============
forward             wheels, I1 = I2 = -1, 5 s on flat ground                   >= 0.25 m ahead,
                                                                               |turn| <= 20 deg
turning             wheels, I1 = +1 / I2 = -1 (obstacle left), 4 s, and the     right turn and
                    mirror                                                     left turn each
                                                                               >= 45 deg
obstacle avoidance  the corner trial (90 deg, ``robot.measure.corner_trial``),  escape rate
                    N seeds                                                    >= 0.5
sidestepping        legs, I5 = 0 for 8 s, then I5 = 1 for 8 s                  >= 2 cm sideways
                                                                               in each, in
                                                                               opposite
                                                                               directions
transformation      dormant, I4 = 1 for 1 s then 0, 6 s                        reaches the
                                                                               transformed mode
=================== ========================================================== ==============

Distances and turns are :func:`robot.metrics.body_frame_displacement`'s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

import neuro
from experiments.parallel import run_trials
from experiments.report import Section, frame, table, table_file
from experiments.schedule import (
    Segment,
    check_seconds_scale,
    check_trials,
    make_sim,
    pose,
    rows,
    run_schedule,
)
from robot import measure, metrics

CONDITIONS = {
    "network": ("network", ()),
    "without MRC": ("network", ("MRC",)),
    "without VRN": ("network", ("VRN",)),
    "without CPG": ("network", ("CPG",)),
    "without PSN": ("network", ("PSN",)),
    "no-memory": ("no-memory", ()),
    "braitenberg": ("braitenberg", ()),
}
"""Condition -> (controller kind, modules removed): the full network, each module removed (the
four ``without`` rows, which the graceful-degradation sentence is about), and the two
memoryless references."""
REMOVALS = tuple(c for c in CONDITIONS if c.startswith("without "))
BEHAVIOURS = ("forward", "turning", "obstacle avoidance", "sidestepping", "transformation")
AVOIDANCE_TRIALS = 20
AVOIDANCE_ANGLE = 90.0

FORWARD_MIN_M = 0.25
FORWARD_MAX_TURN_DEG = 20.0
TURN_MIN_DEG = 45.0
AVOID_MIN_RATE = 0.5
SIDESTEP_MIN_M = 0.02

EXPECTED = {
    # What the wiring predicts (module -> what it feeds), for the comparison column.
    "network": set(BEHAVIOURS),
    "without MRC": {"transformation", "sidestepping"},  # MRC drives every wheel signal
    "without VRN": set(BEHAVIOURS),  # only the rear wheel loses its turn assist
    "without CPG": {"forward", "turning", "obstacle avoidance", "transformation"},
    "without PSN": {"forward", "turning", "obstacle avoidance", "transformation"},
    # No memory: the paper expects it to "turn several times ... or sometimes get stuck" in a
    # corner, so corner escape is not predicted.
    "no-memory": {"forward", "turning", "sidestepping", "transformation"},
    "braitenberg": {"forward", "turning", "transformation"},
}


def label(condition: str) -> str:
    """A condition's name in text: ``neuro.KINDS`` labels for the controller kinds."""
    return neuro.KINDS.get(condition, condition)


@dataclass(frozen=True)
class AblationSpec:
    condition: str
    behaviour: str
    index: int = 0
    seconds_scale: float = 1.0
    wheels: str = "friction"
    mechanics: str = "lab"


def _manual(spec: AblationSpec, start: str, segments: list[Segment]) -> pd.DataFrame:
    kind, without = CONDITIONS[spec.condition]
    seed = metrics.trial_seed(f"ablation/{spec.condition}/{spec.behaviour}", spec.index)
    sim = make_sim(
        "flat",
        kind,
        without=without,
        start=start,
        seed=seed,
        wheels=spec.wheels,
        mechanics=spec.mechanics,
    )
    return run_schedule(sim, segments)


def run_one(spec: AblationSpec) -> dict[str, float]:
    """The measured metrics of one behaviour test of one condition (module-level for worker
    processes)."""
    s = spec.seconds_scale
    b = spec.behaviour
    if b == "forward":
        tr = _manual(spec, "transformed", [Segment("F", 5.0 * s, (-1, -1, 0, 0, 0))])
        fwd, _, turn = metrics.body_frame_displacement(pose(tr))
        return {"forward_m": fwd, "heading_change_deg": turn}
    if b == "turning":
        right = _manual(spec, "transformed", [Segment("R", 4.0 * s, (1, -1, 0, 0, 0))])
        left = _manual(spec, "transformed", [Segment("L", 4.0 * s, (-1, 1, 0, 0, 0))])
        return {
            "right_turn_deg": metrics.body_frame_displacement(pose(right))[2],
            "left_turn_deg": metrics.body_frame_displacement(pose(left))[2],
        }
    if b == "obstacle avoidance":
        kind, without = CONDITIONS[spec.condition]
        trial = measure.corner_trial(
            kind,
            AVOIDANCE_ANGLE,
            spec.index,
            without=without,
            seconds=measure.TRIAL_SECONDS * s,
            keep_trace=False,
            wheels=spec.wheels,
            mechanics=spec.mechanics,
        )
        return {"escaped": float(trial.measures.escaped), "episodes": trial.measures.episodes}
    if b == "sidestepping":
        tr = _manual(
            spec,
            "transformed",
            [Segment("SR", 8.0 * s, (-1, -1, 1, 0, 0)), Segment("SL", 8.0 * s, (-1, -1, 1, 0, 1))],
        )
        p = pose(tr)
        return {
            "left_I5_0_m": metrics.body_frame_displacement(p[rows(tr, "SR")])[1],
            "left_I5_1_m": metrics.body_frame_displacement(p[rows(tr, "SL")])[1],
        }
    if b == "transformation":
        tr = _manual(
            spec,
            "dormant",
            [
                Segment("dormant", 1.0, (0, 0, 0, 1, 0)),
                Segment("open", 6.0 * max(s, 0.5), (0, 0, 0, 0, 0)),
            ],
        )
        done = np.isin(tr["mode"].astype(str), ("wheeled", "legged"))
        legs = tr[["leg_M1_rad", "leg_M3_rad", "leg_M5_rad"]].to_numpy()[-1]
        return {"transformed": float(done.any()), "final_leg_deg": float(np.degrees(legs).mean())}
    raise ValueError(f"unknown behaviour {b!r}; choose from {', '.join(BEHAVIOURS)}")


def survives(behaviour: str, tests: list[dict[str, float]], seconds_scale: float) -> bool:
    """Whether ``behaviour`` survives, from the metrics of its tests (see the module table;
    distance and turn thresholds scale with ``seconds_scale``)."""
    s = seconds_scale
    r = tests[0]
    if behaviour == "forward":
        return r["forward_m"] >= FORWARD_MIN_M * s and abs(r["heading_change_deg"]) <= (
            FORWARD_MAX_TURN_DEG
        )
    if behaviour == "turning":
        return r["right_turn_deg"] <= -TURN_MIN_DEG * s and r["left_turn_deg"] >= TURN_MIN_DEG * s
    if behaviour == "obstacle avoidance":
        return float(np.mean([t["escaped"] for t in tests])) >= AVOID_MIN_RATE
    if behaviour == "sidestepping":
        # Direction switching is the behaviour; which way I5 = 0 goes is checked in fig3.
        a, c = r["left_I5_0_m"], r["left_I5_1_m"]
        return min(abs(a), abs(c)) >= SIDESTEP_MIN_M * s and a * c < 0
    return bool(r["transformed"])


def score(behaviour: str, tests: list[dict[str, float]]) -> float:
    """One number per behaviour, larger is better, to compare a condition with the full
    network: distance ahead, the smaller of the two turns, escape rate, the smaller sideways
    travel (0 unless the two directions differ), mean leg angle after opening."""
    r = tests[0]
    if behaviour == "forward":
        return r["forward_m"]
    if behaviour == "turning":
        return min(-r["right_turn_deg"], r["left_turn_deg"])
    if behaviour == "obstacle avoidance":
        return float(np.mean([t["escaped"] for t in tests]))
    if behaviour == "sidestepping":
        a, c = r["left_I5_0_m"], r["left_I5_1_m"]
        return min(abs(a), abs(c)) if a * c < 0 else 0.0
    return r["final_leg_deg"] if r["transformed"] else 0.0


def _cell(behaviour: str, tests: list[dict[str, float]]) -> str:
    r = tests[0]
    if behaviour == "forward":
        return f"{r['forward_m']:.2f} m, {r['heading_change_deg']:+.0f} deg"
    if behaviour == "turning":
        return f"R {r['right_turn_deg']:+.0f} / L {r['left_turn_deg']:+.0f} deg"
    if behaviour == "obstacle avoidance":
        return f"{int(sum(t['escaped'] for t in tests))}/{len(tests)} escaped"
    if behaviour == "sidestepping":
        return f"{100 * r['left_I5_0_m']:+.1f} / {100 * r['left_I5_1_m']:+.1f} cm"
    return f"legs {r['final_leg_deg']:.0f} deg" + ("" if r["transformed"] else ", not open")


def specs(
    trials: int, seconds_scale: float, wheels: str = "friction", mechanics: str = "lab"
) -> list[AblationSpec]:
    out = []
    for c in CONDITIONS:
        for b in BEHAVIOURS:
            n = trials if b == "obstacle avoidance" else 1
            out += [AblationSpec(c, b, i, seconds_scale, wheels, mechanics) for i in range(n)]
    return out


WEAKENED = 0.5
"""A surviving behaviour counts as weakened below this fraction of the full network's score."""


def _markdown(
    summary: pd.DataFrame,
    n: dict[str, Any],
    by_test: dict[tuple[str, str], list[dict[str, float]]],
    trials: int,
) -> str:
    """The section: what each test asks, the table of results, what they mean."""
    table_rows = []
    for c in CONDITIONS:
        cells = [label(c)]
        for b in BEHAVIOURS:
            ok = n[f"{c}/{b}"]
            mark = ("yes" if ok else "no") + (" (!)" if ok != (b in EXPECTED[c]) else "")
            cells.append(f"{mark}: {_cell(b, by_test[c, b])}")
        cells.append(f"{n[f'{c}/survive']}/{len(BEHAVIOURS)}")
        table_rows.append(cells)
    surprises = bool((summary["survives"] != summary["expected"]).any())
    return "\n".join(
        [
            "Each condition runs the five behaviour tests (thresholds in "
            "`experiments/ablation.py`): forward >= "
            f"{FORWARD_MIN_M:g} m in 5 s with |turn| <= {FORWARD_MAX_TURN_DEG:g} deg; turning "
            f">= {TURN_MIN_DEG:g} deg each way in 4 s with one IR input at +1; obstacle avoidance "
            f"= escape rate >= {AVOID_MIN_RATE:g} over {trials} corner trials at "
            f"{AVOIDANCE_ANGLE:g} deg; sidestepping >= {100 * SIDESTEP_MIN_M:g} cm sideways in 8 s "
            "with I5 = 0 and again with I5 = 1, in opposite directions (cells: sideways "
            "displacement, left positive, I5 = 0 / I5 = 1); transformation = reaches the "
            "transformed mode from dormant.",
            "",
            table(("condition", *BEHAVIOURS, "survive"), table_rows),
            "(!) marks a result that differs from what the wiring predicts (the MRC feeds every "
            "wheel signal; the VRN only the rear wheel; the CPG and PSN only the legs)."
            if surprises
            else "Every result matches what the wiring predicts: the MRC feeds every wheel "
            "signal, the VRN only the rear wheel, the CPG and PSN only the legs (and neither "
            "memoryless reference is expected to escape corners reliably).",
            "",
            _degradation_sentence(n),
            "",
            f"Tables: `{table_file('ablation')}` (one row per condition and behaviour), "
            f"`{table_file('ablation_tests')}` (one row per test, trial and metric).",
        ]
    )


def run(
    trials: int | None = None,
    jobs: int = 1,
    seconds_scale: float = 1.0,
    progress: bool = True,
    wheels: str = "friction",
    mechanics: str = "lab",
) -> Section:
    """Every condition through every behaviour test; ``trials`` corner trials per condition
    for obstacle avoidance (default :data:`AVOIDANCE_TRIALS`)."""
    seconds_scale = check_seconds_scale(seconds_scale)
    trials = check_trials(trials, AVOIDANCE_TRIALS)
    todo = specs(trials, seconds_scale, wheels, mechanics)
    results = run_trials(run_one, todo, jobs, progress, desc="ablation")
    long = frame(
        {
            "condition": spec.condition,
            "behaviour": spec.behaviour,
            "trial": spec.index,
            "metric": metric,
            "value": float(value),
        }
        for spec, measured in zip(todo, results, strict=True)
        for metric, value in measured.items()
    )
    by_test: dict[tuple[str, str], list[dict[str, float]]] = {}
    for spec, measured in zip(todo, results, strict=True):
        by_test.setdefault((spec.condition, spec.behaviour), []).append(measured)
    summary = frame(
        {
            "condition": c,
            "behaviour": b,
            "trials": len(by_test[c, b]),
            "survives": survives(b, by_test[c, b], seconds_scale),
            "expected": b in EXPECTED[c],
            "score": score(b, by_test[c, b]),
        }
        for c in CONDITIONS
        for b in BEHAVIOURS
    )
    n: dict[str, float] = {
        f"{r.condition}/{r.behaviour}": bool(r.survives) for r in summary.itertuples()
    }
    n |= {f"{r.condition}/{r.behaviour}/score": r.score for r in summary.itertuples()}
    for c in CONDITIONS:
        n[f"{c}/survive"] = int(summary[summary["condition"] == c]["survives"].sum())
    md = _markdown(summary, n, by_test, trials)
    return Section(
        "ablation",
        "Ablation: remove one module at a time",
        md,
        n,
        tables={"ablation": summary, "ablation_tests": long},
    )


def _degradation_sentence(n: dict) -> str:
    parts = []
    for c in REMOVALS:
        lost = [b for b in BEHAVIOURS if n["network/" + b] and not n[f"{c}/{b}"]]
        kept = [b for b in BEHAVIOURS if n[f"{c}/{b}"]]
        weak = []
        for b in kept:
            full, got = n[f"network/{b}/score"], n[f"{c}/{b}/score"]
            if full > 0 and got < WEAKENED * full:
                weak.append(f"{b} weakened to {got / full:.0%} of the full network's")
        parts.append(
            f"- {c[0].upper() + c[1:]}: loses {', '.join(lost) if lost else 'nothing'}; keeps "
            f"{', '.join(kept) if kept else 'nothing'}"
            + (f" ({'; '.join(weak)})" if weak else "")
            + "."
        )
    graceful = all(n[f"{c}/survive"] > 0 for c in REMOVALS)
    head = (
        "Graceful degradation holds: no single removal stops every behaviour."
        if graceful
        else "Graceful degradation does not fully hold: some removal stops every behaviour."
    )
    return head + "\n\n" + "\n".join(parts)
