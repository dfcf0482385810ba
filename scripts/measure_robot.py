"""Measure the robot's behaviour for both wheel models and print it as a markdown table.

Runs every procedure of :mod:`robot.measure` (the ones the behaviour tests and the experiments
use) for the "friction" and the "rollers" wheel model, one after the other: forward and backward
driving, turning, sidestepping, transformation, 90 deg corner trials (``measure.corner_trial``)
with each controller of ``neuro.KINDS``, a minute of roaming in the room and
``AVOIDANCE_RUNS`` minutes of the network in the walled obstacles arena
(``measure.avoidance_run``).

Usage: .venv/bin/python scripts/measure_robot.py [--json] [--trials 20]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import neuro  # noqa: E402
import robot  # noqa: E402
from robot import measure  # noqa: E402

AVOIDANCE_RUNS = 3
"""Obstacles-arena runs of the network per wheel model (runs 0..2 of ``trisphere run
avoidance``)."""


def measure_wheels(wheels: str, trials: int) -> dict[str, Any]:
    """All measurements for one wheel model, as plain numbers."""
    fwd = measure.forward(wheels)
    back = measure.backward(wheels)
    side = {i5: measure.sidestep(wheels, float(i5)) for i5 in (0, 1)}
    trans = measure.transformation(wheels)
    ramp = measure.ramp_opening(10.0, 1.0, wheels)
    pushed, t_push = measure.pushed_opening(wheels, 0.5)
    corners = {kind: measure.corner(wheels, kind, n=trials) for kind in neuro.KINDS}
    room = measure.roam(wheels)
    arena = [
        measure.avoidance_run("network", i, wheels=wheels, keep_trace=False).measures
        for i in range(AVOIDANCE_RUNS)
    ]
    return {
        "forward_speed": fwd.speed,
        "forward_heading_change_deg": fwd.heading_change_deg,
        "backward_speed": back.speed,
        "backward_heading_change_per_half_metre_deg": back.heading_change_per_half_metre,
        "turn_rate_left_deg_s": measure.turn_rate(wheels, "left"),
        "turn_rate_right_deg_s": measure.turn_rate(wheels, "right"),
        **{
            f"sidestep_i5_{i5}_{key}": getattr(s, attr)
            for i5, s in side.items()
            for key, attr in (
                ("lateral", "lateral"),
                ("forward", "forward"),
                ("yaw_rate_deg_s", "yaw_rate"),
            )
        },
        "transform_open_s": trans.open_seconds,
        "transform_close_s": trans.close_seconds,
        "ramp10_worst_tilt_deg": ramp.worst_tilt_deg,
        "ramp10_wheeled_at_s": math.nan if ramp.wheeled_at is None else ramp.wheeled_at,
        "pushed_worst_tilt_deg": pushed.worst_tilt_deg,
        "pushed_wheeled_after_s": (
            math.nan if pushed.wheeled_at is None else pushed.wheeled_at - t_push
        ),
        "corner_trials": trials,
        **{
            f"corner_{kind}_{key}": value
            for kind, c in corners.items()
            for key, value in (
                ("escapes", c.escapes),
                ("single_turns", c.single_turns),
                ("stuck", c.stuck),
                ("mean_s", c.mean_time),
                ("mean_episodes", c.mean_episodes),
            )
        },
        "room_least_5s_travel": room.least_travel,
        "arena_runs": len(arena),
        "arena_contacts_per_min": sum(a.contacts_per_min for a in arena) / len(arena),
        "arena_area_m2": sum(a.area_m2 for a in arena) / len(arena),
        "arena_stuck_s": sum(a.stuck_s for a in arena) / len(arena),
        "arena_max_extent_m": max(a.max_extent_m for a in arena),
    }


def _sideways(v: float) -> str:
    return f"{abs(v):.3f} m/s {'left' if v >= 0 else 'right'}"


def _corner(m: dict[str, Any], kind: str) -> str:
    n, mean = m["corner_trials"], m[f"corner_{kind}_mean_s"]
    return (
        f"{m[f'corner_{kind}_escapes']}/{n}"
        + ("" if math.isnan(mean) else f" (mean {mean:.1f} s)")
        + f", {m[f'corner_{kind}_single_turns']} in one turn, {m[f'corner_{kind}_stuck']} stuck, "
        f"{m[f'corner_{kind}_mean_episodes']:.1f} turning episodes"
    )


ROWS = [
    ("forward speed (I1 = I2 = -1)", lambda m: f"{m['forward_speed']:.3f} m/s"),
    ("heading change over 2 m", lambda m: f"{abs(m['forward_heading_change_deg']):.1f} deg"),
    ("backward speed (I1 = I2 = +1)", lambda m: f"{m['backward_speed']:.3f} m/s"),
    (
        "heading change per 0.5 m backward",
        lambda m: f"{m['backward_heading_change_per_half_metre_deg']:.2f} deg",
    ),
    ("turn rate, I2 high (left)", lambda m: f"{m['turn_rate_left_deg_s']:+.1f} deg/s"),
    ("turn rate, I1 high (right)", lambda m: f"{m['turn_rate_right_deg_s']:+.1f} deg/s"),
    *(
        row
        for i5 in (0, 1)
        for row in (
            (
                f"sidestep I5 = {i5}: sideways / forward speed",
                lambda m, i5=i5: (
                    f"{_sideways(m[f'sidestep_i5_{i5}_lateral'])} / "
                    f"{m[f'sidestep_i5_{i5}_forward']:.3f} m/s"
                ),
            ),
            (
                f"sidestep I5 = {i5}: yaw rate",
                lambda m, i5=i5: f"{m[f'sidestep_i5_{i5}_yaw_rate_deg_s']:+.1f} deg/s",
            ),
        )
    ),
    (
        "transformation: I4 1 -> 0 until wheeled; 0 -> 1 until closed",
        lambda m: f"{m['transform_open_s']:.2f} s; {m['transform_close_s']:.2f} s",
    ),
    (
        "10 deg ramp, I4 = 0 at 1 s: worst tilt while open; wheeled at",
        lambda m: f"{m['ramp10_worst_tilt_deg']:.2f} deg; {m['ramp10_wheeled_at_s']:.1f} s",
    ),
    (
        "pushed at 1.2 m/s, I4 = 0 0.5 s later: worst tilt while open; wheeled after the push",
        lambda m: f"{m['pushed_worst_tilt_deg']:.2f} deg; {m['pushed_wheeled_after_s']:.1f} s",
    ),
    *(
        (f"90 deg corner, {{n}} seeded trials, {label}: escapes", lambda m, k=kind: _corner(m, k))
        for kind, label in neuro.KINDS.items()
    ),
    (
        "room, 60 s autonomous: least travel in any 5 s",
        lambda m: f"{m['room_least_5s_travel']:.2f} m",
    ),
    (
        "obstacles arena, network, 60 s x 3 runs: contacts, area, time stuck, extent",
        lambda m: (
            f"{m['arena_contacts_per_min']:.1f}/min, {m['arena_area_m2']:.2f} m^2, "
            f"{m['arena_stuck_s']:.1f} s, {m['arena_max_extent_m']:.2f} m"
        ),
    ),
]


def table(results: dict[str, dict[str, Any]], trials: int) -> str:
    wheels = list(results)
    lines = [
        "| behaviour | " + " | ".join(wheels) + " |",
        "|---|" + "---|" * len(wheels),
    ]
    for label, cell in ROWS:
        cells = " | ".join(cell(results[w]) for w in wheels)
        lines.append(f"| {label.format(n=trials)} | {cells} |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--json", action="store_true", help="print the numbers as JSON")
    parser.add_argument(
        "--trials", type=int, default=measure.CORNER_TRIALS, help="corner trials per controller"
    )
    args = parser.parse_args()
    if args.trials < 1:
        parser.error(f"--trials must be >= 1, got {args.trials}")
    t0 = time.perf_counter()
    results = {w: measure_wheels(w, args.trials) for w in robot.WHEEL_MODELS}
    elapsed = time.perf_counter() - t0
    if args.json:
        finite = {
            w: {k: v if math.isfinite(v) else None for k, v in m.items()}
            for w, m in results.items()
        }
        print(json.dumps(finite, indent=2, allow_nan=False))
    else:
        print(table(results, args.trials))
    print(f"measured in {elapsed:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
