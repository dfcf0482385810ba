"""What the compiled kernels of :mod:`neuro.arithmetic` buy: the control loop against bare
``mj_step`` (``robot.bench.measure``) with the kernels and with their numpy references, in
alternating rounds of one process (so machine load hits both alike), and what loading the
kernels costs a process (seconds, resident memory).

Usage: ``.venv/bin/python scripts/bench_arithmetic.py [--seconds 20] [--rounds 3] [--json]``
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) / 1024 for line in f if line.startswith("VmRSS"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated s per measure")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if not (args.seconds > 0 and 1 <= args.rounds <= 20):
        parser.error("--seconds must be > 0 and --rounds in 1..20")
    import numpy as np

    from neuro import arithmetic
    from robot import bench

    before, t0 = _rss_mb(), time.perf_counter()
    if not arithmetic.compiled():
        parser.error("numba is not installed: there are no compiled kernels to compare")
    arithmetic.tanh(np.zeros(2))
    load = {"seconds": round(time.perf_counter() - t0, 2), "rss_mb": round(_rss_mb() - before)}
    kernels = arithmetic._kernels
    result: dict[str, object] = {"load": load, "load_average": os.getloadavg()[0]}
    for wheels in ("friction", "rollers"):
        rounds: dict[str, list[float]] = {"compiled": [], "reference": []}
        us: dict[str, list[float]] = {"compiled": [], "reference": []}
        for _ in range(args.rounds):
            for mode in rounds:
                arithmetic._kernels = kernels if mode == "compiled" else False
                r = bench.measure(wheels, args.seconds)
                rounds[mode].append(r.ratio)
                us[mode].append(r.loop_us_per_period - r.bare_us_per_period)
        arithmetic._kernels = kernels
        result[wheels] = {
            f"{mode}_ratio": round(statistics.median(v), 3) for mode, v in rounds.items()
        } | {f"{mode}_overhead_us": round(statistics.median(v)) for mode, v in us.items()}
    if args.json:
        print(json.dumps(result, indent=1))
        return
    print(f"loading the kernels: {load['seconds']} s, +{load['rss_mb']} MB resident")
    for wheels in ("friction", "rollers"):
        r = result[wheels]
        print(f"{wheels}: loop/bare {r['compiled_ratio']} compiled, {r['reference_ratio']} "
              f"reference; overhead {r['compiled_overhead_us']} vs {r['reference_overhead_us']} "
              "us a period")  # fmt: skip


if __name__ == "__main__":
    main()
