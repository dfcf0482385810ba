"""Measure the damage detector: its latency per damage kind and its false alarms over the
normal behaviours of a healthy robot (the cases and behaviours of :mod:`experiments.damage`).

Prints one JSON object: per latency case the median and range of the latency over the seeds
(NaN: not detected within LATENCY_MAX_S), and per behaviour the alarm periods (any detector
output above 0.5) and the parts that fired.

Usage: PYTHONPATH=$PWD .venv/bin/python scripts/measure_damage.py [--seeds 5] [--runs 1]
       [--scale 1.0] [--only latency|alarms]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from experiments import damage  # noqa: E402
from robot import trace as tr  # noqa: E402


def latency(seeds: int, scale: float) -> dict[str, dict[str, object]]:
    out = {}
    for case in damage.LATENCY_CASES:
        rows = [damage.latency_trial(case, s, scale) for s in range(seeds)]
        lat = [r["latency_s"] for r in rows]
        found = [v for v in lat if not math.isnan(v)]
        others = sorted({o for r in rows for o in r["others"].split()})
        out[f"{rows[0]['part']} {rows[0]['kind']}"] = {
            "detected": f"{len(found)}/{len(lat)}",
            "median_s": round(float(np.median(found)), 3) if found else None,
            "min_s": round(min(found), 3) if found else None,
            "max_s": round(max(found), 3) if found else None,
            "others": " ".join(others),
        }
    return out


def alarms(runs: int, scale: float) -> dict[str, dict[str, object]]:
    out: dict[str, dict[str, object]] = {}
    for s in range(runs):
        for name, sim in damage._behaviours(1000 + s, scale).items():
            fired = np.asarray(sim.trace.values(*tr.DETECT)) > 0.5
            seen = fired.any(axis=0).tolist()
            row = out.setdefault(name, {"seconds": 0.0, "alarm_periods": 0, "parts": []})
            row["seconds"] = round(row["seconds"] + sim.time, 1)  # type: ignore[operator]
            row["alarm_periods"] += int(fired.any(axis=1).sum())  # type: ignore[operator]
            row["parts"] = sorted(
                set(row["parts"]) | {p for p, on in zip(tr.PARTS, seen, strict=True) if on}  # type: ignore[arg-type]
            )
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--only", choices=("latency", "alarms"))
    a = ap.parse_args(argv)
    if a.seeds < 1 or a.runs < 1 or not a.scale > 0.0:
        ap.error("--seeds and --runs must be >= 1 and --scale > 0")
    r: dict[str, object] = {}
    if a.only != "alarms":
        r["latency"] = latency(a.seeds, a.scale)
    if a.only != "latency":
        r["false_alarms"] = alarms(a.runs, a.scale)
    print(json.dumps(r, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
