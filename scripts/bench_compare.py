"""Measure the lab's real-time factor with a second robot beside the first (compare mode).

Starts the lab in the corner arena, both robots in autonomous mode, with one headless websocket
client connected (it receives every scene and plot update, as a page does, and draws nothing),
and measures over a wall-clock window: the real-time factor (simulated seconds per wall
second), the worst 5 s window of it, and the server's CPU time per simulated second. With
``--compare off`` the same without the second robot, for the difference.

Usage: .venv/bin/python scripts/bench_compare.py [--seconds 60] [--compare braitenberg]
       [--compare-wheels rollers] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app import Lab  # noqa: E402
from app.sim.requests import SetAutonomous, SetCompare  # noqa: E402
from app.testing.wsclient import ViserClient  # noqa: E402

WINDOW_S = 5.0  # real-time factor windows: 125 periods, so one late period moves it < 1 %
WARMUP_S = 3.0


def measure(seconds: float, compare: SetCompare | None, wheels: str) -> dict[str, float | str]:
    lab = Lab(port=0, arena="corner", wheels=wheels, environment_map=False, compare=compare)
    lab.start()
    try:
        assert lab.loop is not None
        with ViserClient(lab.url, keep=False) as client:
            client.find_gui("I3 wheels/legs", timeout=30)
            lab.loop.submit(SetAutonomous(True))
            time.sleep(WARMUP_S)
            sim0, wall0 = lab.loop.latest.clock.sim_time, time.perf_counter()
            cpu0 = time.process_time() - client.cpu_seconds()
            windows, last = [], (sim0, wall0)
            while time.perf_counter() - wall0 < seconds:
                time.sleep(WINDOW_S)
                now = (lab.loop.latest.clock.sim_time, time.perf_counter())
                windows.append((now[0] - last[0]) / (now[1] - last[1]))
                last = now
            wall = time.perf_counter() - wall0
            sim = lab.loop.latest.clock.sim_time - sim0
            cpu = time.process_time() - client.cpu_seconds() - cpu0
            second = lab.loop.latest.compare
    finally:
        lab.stop()
    return {
        "compare": "off" if compare is None else f"{compare.controller} {compare.wheels or ''}",
        "second_robot_ran": second is not None,
        "wall_s": wall,
        "realtime_factor": sim / wall,
        "worst_window_rtf": min(windows),
        "cpu_s_per_sim_s": cpu / sim,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="measured wall time")
    parser.add_argument("--compare", default="braitenberg", help="kind, or off")
    parser.add_argument("--compare-wheels", default=None)
    parser.add_argument("--wheels", default="friction")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    compare = None
    if args.compare != "off":
        compare = SetCompare(args.compare, args.compare_wheels)
    result = measure(args.seconds, compare, args.wheels)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for key, value in result.items():
            print(f"{key}: {value:.3f}" if isinstance(value, float) else f"{key}: {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
