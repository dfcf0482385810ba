"""Graceful degradation: remove each module in turn and measure which behaviours survive.

The paper claims that "modules can be completely removed leading to graceful degradation of
the agent's functionality while as a whole the system can still function partially". Each
condition (the full network, the network without one of MRC, VRN, CPG, PSN, and the
two memoryless references, the network without the MRC's recurrent synapses and the
Braitenberg baseline) is run through five behaviour tests, each with
a measured number and a pass threshold:

=================== ========================================================== ==============
behaviour           test                                                       survives if
=================== ========================================================== ==============
forward             wheels, I1 = I2 = -1, 5 s on flat ground                   >= 0.25 m ahead,
                                                                               |turn| <= 20 deg
turning             wheels, I1 = +1 / I2 = -1 (obstacle left), 4 s, and the     right turn and
                    mirror                                                     left turn each
                                                                               >= 45 deg
obstacle avoidance  the corner trial (90 deg, IR drives I1/I2), N seeds        escape rate
                                                                               >= 0.5
sidestepping        legs, I5 = 0 for 8 s, then I5 = 1 for 8 s                  >= 2 cm sideways
                                                                               in each, in
                                                                               opposite
                                                                               directions
transformation      dormant, I4 = 1 for 1 s then 0, 6 s                        reaches the
                                                                               transformed mode
=================== ========================================================== ==============
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robot.experiments import adapter, corner
from robot.experiments.fig3 import body_frame_displacement
from robot.experiments.parallel import run_trials, trial_seed
from robot.experiments.recording import Segment, check_seconds_scale, run_schedule
from robot.experiments.report import TRACES, Section, table, write_rows

CONDITIONS = (
    "full",
    "without:MRC",
    "without:VRN",
    "without:CPG",
    "without:PSN",
    adapter.NO_RECURRENCE,
    "Braitenberg",
)
"""The full network, each module removed (the four ``without:`` rows, which the
graceful-degradation sentence is about), and two memoryless references."""
REMOVALS = CONDITIONS[1:5]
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
    "full": set(BEHAVIOURS),
    "without:MRC": {"transformation", "sidestepping"},  # MRC drives every wheel signal
    "without:VRN": set(BEHAVIOURS),  # only the rear wheel loses its turn assist
    "without:CPG": {"forward", "turning", "obstacle avoidance", "transformation"},
    "without:PSN": {"forward", "turning", "obstacle avoidance", "transformation"},
    # No memory: the paper expects it to "turn several times ... or sometimes get stuck" in a
    # corner, so corner escape is not predicted.
    adapter.NO_RECURRENCE: {"forward", "turning", "sidestepping", "transformation"},
    "Braitenberg": {"forward", "turning", "transformation"},
}


@dataclass(frozen=True)
class AblationSpec:
    condition: str
    behaviour: str
    index: int = 0
    seconds_scale: float = 1.0

    @property
    def controller(self) -> str:
        return "MRC" if self.condition == "full" else self.condition


def _manual(spec: AblationSpec, arena: str, start: str, segments: list[Segment]):
    sim = adapter.make_sim(
        arena=arena,
        controller=spec.controller,
        start=start,
        seed=trial_seed(f"ablation/{spec.condition}/{spec.behaviour}", spec.index),
    )
    return run_schedule(sim, segments)


def run_one(spec: AblationSpec) -> dict:
    """One behaviour test of one condition (module-level for worker processes)."""
    s = spec.seconds_scale
    b = spec.behaviour
    row: dict = {"condition": spec.condition, "behaviour": b, "index": spec.index}
    if b == "forward":
        tr = _manual(spec, "flat", "transformed", [Segment("F", 5.0 * s, (-1, -1, 0, 0, 0))])
        fwd, _, turn = body_frame_displacement(tr.pose)
        row |= {
            "forward_m": fwd,
            "turn_deg": turn,
            "ok": fwd >= FORWARD_MIN_M * s and abs(turn) <= FORWARD_MAX_TURN_DEG,
        }
    elif b == "turning":
        right = _manual(spec, "flat", "transformed", [Segment("R", 4.0 * s, (1, -1, 0, 0, 0))])
        left = _manual(spec, "flat", "transformed", [Segment("L", 4.0 * s, (-1, 1, 0, 0, 0))])
        r = body_frame_displacement(right.pose)[2]
        lt = body_frame_displacement(left.pose)[2]
        row |= {
            "right_turn_deg": r,
            "left_turn_deg": lt,
            "ok": r <= -TURN_MIN_DEG * s and lt >= TURN_MIN_DEG * s,
        }
    elif b == "obstacle avoidance":
        res = corner.run_trial(
            corner.TrialSpec(spec.controller, AVOIDANCE_ANGLE, spec.index, corner.TRIAL_SECONDS * s)
        )
        row |= {"escaped": res["escaped"], "episodes": res["episodes"], "ok": res["escaped"]}
    elif b == "sidestepping":
        tr = _manual(
            spec,
            "flat",
            "transformed",
            [Segment("SR", 8.0 * s, (-1, -1, 1, 0, 0)), Segment("SL", 8.0 * s, (-1, -1, 1, 0, 1))],
        )
        sr = body_frame_displacement(tr.pose[tr.where("SR")])[1]
        sl = body_frame_displacement(tr.pose[tr.where("SL")])[1]
        # Direction switching is the behaviour; which way I5 = 0 goes is checked in fig3.
        row |= {
            "left_I5_0_m": sr,
            "left_I5_1_m": sl,
            "ok": min(abs(sr), abs(sl)) >= SIDESTEP_MIN_M * s and sr * sl < 0,
        }
    elif b == "transformation":
        tr = _manual(
            spec,
            "flat",
            "dormant",
            [
                Segment("dormant", 1.0, (0, 0, 0, 1, 0)),
                Segment("open", 6.0 * max(s, 0.5), (0, 0, 0, 0, 0)),
            ],
        )
        done = np.isin(tr.mode, ("wheeled", "legged"))
        row |= {
            "transformed": bool(done.any()),
            "final_legs_deg": float(np.degrees(tr.legs[-1]).mean()),
            "ok": bool(done.any()),
        }
    else:
        raise ValueError(f"unknown behaviour {b!r}")
    row["ok"] = bool(row["ok"])
    return row


def specs(trials: int, seconds_scale: float) -> list[AblationSpec]:
    out = []
    for c in CONDITIONS:
        for b in BEHAVIOURS:
            n = trials if b == "obstacle avoidance" else 1
            out += [AblationSpec(c, b, i, seconds_scale) for i in range(n)]
    return out


def _measure_text(rows: list[dict], b: str) -> str:
    r = rows[0]
    if b == "forward":
        return f"{r['forward_m']:.2f} m, {r['turn_deg']:+.0f} deg"
    if b == "turning":
        return f"R {r['right_turn_deg']:+.0f} / L {r['left_turn_deg']:+.0f} deg"
    if b == "obstacle avoidance":
        k = sum(x["escaped"] for x in rows)
        return f"{k}/{len(rows)} escaped"
    if b == "sidestepping":
        return f"{100 * r['left_I5_0_m']:+.1f} / {100 * r['left_I5_1_m']:+.1f} cm"
    return f"legs {r['final_legs_deg']:.0f} deg" + ("" if r["transformed"] else ", not open")


def run(
    out: Path,
    trials: int | None = None,
    jobs: int = 1,
    seconds_scale: float = 1.0,
    progress: bool = True,
) -> Section:
    seconds_scale = check_seconds_scale(seconds_scale)
    trials = AVOIDANCE_TRIALS if trials is None else trials
    rows = run_trials(run_one, specs(trials, seconds_scale), jobs, progress, desc="ablation")
    n: dict = {}
    table_rows = []
    for c in CONDITIONS:
        cells = [c.replace("without:", "without ")]
        for b in BEHAVIOURS:
            sel = [r for r in rows if r["condition"] == c and r["behaviour"] == b]
            if b == "obstacle avoidance":
                rate = sum(r["escaped"] for r in sel) / len(sel)
                ok = rate >= AVOID_MIN_RATE
                n[f"{c}/{b}/rate"] = rate
            else:
                ok = sel[0]["ok"]
            n[f"{c}/{b}"] = ok
            n[f"{c}/{b}/score"] = _score(sel, b)
            mark = "yes" if ok else "no"
            if ok != (b in EXPECTED[c]):
                mark += " (!)"
            cells.append(f"{mark}: {_measure_text(sel, b)}")
        n[f"{c}/survive"] = sum(n[f"{c}/{b}"] for b in BEHAVIOURS)
        cells.append(f"{n[f'{c}/survive']}/{len(BEHAVIOURS)}")
        table_rows.append(cells)
    csv = write_rows(
        out / TRACES / "ablation.csv", [{k: r.get(k, "") for k in _keys(rows)} for r in rows]
    )
    files = [str(csv.relative_to(out))]
    surprises = [
        (c, b) for c in CONDITIONS for b in BEHAVIOURS if n[f"{c}/{b}"] != (b in EXPECTED[c])
    ]
    md = "\n".join(
        [
            "Each condition runs the five behaviour tests (thresholds in "
            "`robot/experiments/ablation.py`): forward >= "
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
            f"Per-test table: `{files[0]}`.",
        ]
    )
    n["rows"] = rows
    return Section("ablation", "Ablation: remove one module at a time", md, n, files)


def _keys(rows: list[dict]) -> list[str]:
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    return keys


def _score(rows: list[dict], b: str) -> float:
    """One number per behaviour, larger is better, to compare a condition with the full
    network: distance ahead, the smaller of the two turns, escape rate, the smaller sideways
    travel (0 unless the two directions differ), mean leg angle after opening."""
    r = rows[0]
    if b == "forward":
        return r["forward_m"]
    if b == "turning":
        return min(-r["right_turn_deg"], r["left_turn_deg"])
    if b == "obstacle avoidance":
        return sum(x["escaped"] for x in rows) / len(rows)
    if b == "sidestepping":
        a, c = r["left_I5_0_m"], r["left_I5_1_m"]
        return min(abs(a), abs(c)) if a * c < 0 else 0.0
    return r["final_legs_deg"] if r["transformed"] else 0.0


WEAKENED = 0.5
"""A surviving behaviour counts as weakened below this fraction of the full network's score."""


def _degradation_sentence(n: dict) -> str:
    parts = []
    for c in REMOVALS:
        lost = [b for b in BEHAVIOURS if n["full/" + b] and not n[f"{c}/{b}"]]
        kept = [b for b in BEHAVIOURS if n[f"{c}/{b}"]]
        weak = []
        for b in kept:
            full, got = n[f"full/{b}/score"], n[f"{c}/{b}/score"]
            if full > 0 and got < WEAKENED * full:
                weak.append(f"{b} weakened to {got / full:.0%} of the full network's")
        parts.append(
            f"- {c.replace('without:', 'Without ')}: loses "
            f"{', '.join(lost) if lost else 'nothing'}; keeps "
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
