"""How much the corner and avoidance results depend on the IR range, a reconstructed constant.

The paper prints no range for its IR sensors; the model's ``RobotParams.ir_range`` (0.6 m,
tagged R) is where the proximity falls to 0, and the MRC's off level (I1 = -0.992) sits at
that limit, so the corner behaviour depends on it. :func:`run` repeats corner trials
(:func:`robot.measure.corner_trial` through the batched engine, the same starts and IR noise
for every range) and avoidance runs (:func:`robot.measure.avoidance_run`) with the range at
each of :data:`RANGES`, for the network, the network without its memory and the default
Braitenberg baseline.

Run it with ``python -m experiments.ir_range [--trials N] [--runs N] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from robot import RobotParams, corner_batch, measure

RANGES = (0.4, 0.6, 0.8)
"""IR ranges compared (m)."""
KINDS = ("network", "no-memory", "braitenberg")
ANGLES = (90.0, 135.0)
TRIALS = 20
"""Corner trials per range, controller and angle."""
RUNS = 3
"""Avoidance runs per range and controller (runs 0..2 of the avoidance experiment)."""


def corner(
    trials: int = TRIALS,
    ranges: Sequence[float] = RANGES,
    angles: Sequence[float] = ANGLES,
    kinds: Sequence[str] = KINDS,
    wheels: str = "friction",
    threads: int | None = None,
) -> list[dict[str, Any]]:
    """Per range, controller and angle: trials, escapes, one-turn escapes, stuck trials and
    the mean time to escape (s, over the escaped trials)."""
    specs = [
        corner_batch.CornerSpec(
            kind=k, angle=float(a), index=i, wheels=wheels, params=RobotParams(ir_range=r)
        )
        for r in ranges
        for k in kinds
        for a in angles
        for i in range(trials)
    ]
    results = corner_batch.corner_trials(specs, threads=threads)
    rows = []
    for r in ranges:
        for k in kinds:
            for a in angles:
                sel = [
                    t.measures
                    for s, t in zip(specs, results, strict=True)
                    if (s.params.ir_range, s.kind, s.angle) == (r, k, a)  # type: ignore[union-attr]
                ]
                times = [m.escape_time_s for m in sel if m.escaped]
                rows.append(
                    {
                        "ir_range_m": r,
                        "controller": k,
                        "angle_deg": a,
                        "trials": len(sel),
                        "escaped": sum(m.escaped for m in sel),
                        "single_turn": sum(m.single_turn for m in sel),
                        "stuck": sum(m.stuck for m in sel),
                        "escape_time_s": round(float(np.mean(times)), 1) if times else None,
                    }
                )
    return rows


def avoidance(
    runs: int = RUNS,
    ranges: Sequence[float] = RANGES,
    kinds: Sequence[str] = KINDS,
    wheels: str = "friction",
) -> list[dict[str, Any]]:
    """Per range and controller: the mean contacts per minute, area covered (m^2) and time
    stuck (s) over ``runs`` minutes in the walled obstacles arena."""
    rows = []
    for r in ranges:
        for k in kinds:
            ms = [
                measure.avoidance_run(
                    k, i, wheels=wheels, keep_trace=False, params=RobotParams(ir_range=r)
                ).measures
                for i in range(runs)
            ]
            rows.append(
                {
                    "ir_range_m": r,
                    "controller": k,
                    "runs": runs,
                    "contacts_per_min": round(float(np.mean([m.contacts_per_min for m in ms])), 1),
                    "area_m2": round(float(np.mean([m.area_m2 for m in ms])), 2),
                    "stuck_s": round(float(np.mean([m.stuck_s for m in ms])), 1),
                }
            )
    return rows


def markdown(result: dict[str, Any]) -> str:
    lines = [
        "| IR range | controller | angle | escaped | one turn | stuck | mean escape time |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in result["corner"]:
        t = r["escape_time_s"]
        lines.append(
            f"| {r['ir_range_m']:g} m | {r['controller']} | {r['angle_deg']:g} deg | "
            f"{r['escaped']}/{r['trials']} | {r['single_turn']}/{r['trials']} | "
            f"{r['stuck']}/{r['trials']} | {'-' if t is None else f'{t:g} s'} |"
        )
    lines += [
        "",
        "| IR range | controller | contacts/min | area | time stuck |",
        "|---|---|---|---|---|",
    ]
    for r in result["avoidance"]:
        lines.append(
            f"| {r['ir_range_m']:g} m | {r['controller']} | {r['contacts_per_min']:g} | "
            f"{r['area_m2']:g} m^2 | {r['stuck_s']:g} s |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=TRIALS, help="corner trials per cell")
    parser.add_argument("--runs", type=int, default=RUNS, help="avoidance runs per cell")
    parser.add_argument("--threads", type=int, default=None, help="physics threads")
    parser.add_argument("--json", action="store_true", help="print JSON instead of markdown")
    args = parser.parse_args(argv)
    if not 1 <= args.trials <= 1000 or not 1 <= args.runs <= 100:
        parser.error("--trials must be 1..1000 and --runs 1..100")
    result = {
        "corner": corner(args.trials, threads=args.threads),
        "avoidance": avoidance(args.runs),
    }
    print(json.dumps(result, indent=1) if args.json else markdown(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
