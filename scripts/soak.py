"""Soak test: the lab left running with the robot roaming autonomously in the room arena.

Starts a lab on a free port, connects one headless websocket client (a tab that receives every
scene and plot update), switches the IR sensors to drive I1/I2 and lets the robot roam. Every
``--sample`` seconds it records the process's resident memory, the real-time factor over the
last interval, and every log record at WARNING or above (MuJoCo warnings, divergences, refused
input). At the end it prints a table of samples and a verdict:

* memory flat: RSS growth over the second half of the run below ``--max-growth-mb``;
* real-time factor held: every interval within 2 % of 1.00;
* no warnings logged.

Usage: ``.venv/bin/python scripts/soak.py [--minutes 30] [--json]``; exit status 1 on a failed
criterion.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app import Lab  # noqa: E402
from app.sim.requests import SetAutonomous  # noqa: E402
from app.testing.wsclient import ViserClient  # noqa: E402

PAGE = os.sysconf("SC_PAGE_SIZE")


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE / 1e6


class Counter(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.records: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(f"{record.name}: {record.getMessage()}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=30.0)
    parser.add_argument("--sample", type=float, default=30.0, help="seconds between samples")
    parser.add_argument("--max-growth-mb", type=float, default=10.0)
    parser.add_argument("--wheels", default="friction")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    warnings = Counter()
    logging.getLogger().addHandler(warnings)
    lab = Lab(port=0, arena="room", wheels=args.wheels, environment_map=False).start()
    samples = []
    try:
        with ViserClient(lab.url, keep=False) as client:
            client.find_gui("IR sensors drive I1/I2", timeout=30)
            assert lab.loop is not None
            lab.loop.submit(SetAutonomous(True))
            time.sleep(5.0)
            end = time.monotonic() + args.minutes * 60
            sim0, wall0 = lab.loop.latest.clock.sim_time, time.perf_counter()
            start = wall0
            while time.monotonic() < end:
                time.sleep(args.sample)
                # The client keeps every GUI update it receives (tests read them back), the
                # plots' 120 a second among them; they are this script's memory, not the lab's.
                client.clear()
                snap = lab.loop.latest
                sim1, wall1 = snap.clock.sim_time, time.perf_counter()
                samples.append(
                    {
                        "wall_min": round((wall1 - start) / 60, 2),
                        "sim_s": round(sim1, 1),
                        "rtf": (sim1 - sim0) / (wall1 - wall0),
                        "rss_mb": round(rss_mb(), 1),
                        "mode": snap.mode,
                        "x": round(float(snap.body.xpos[1][0]), 2),
                        "y": round(float(snap.body.xpos[1][1]), 2),
                        "warnings": len(warnings.records),
                        "client_mb": round(client.received_bytes / 1e6, 1),
                    }
                )
                sim0, wall0 = sim1, wall1
                if not args.json:
                    s = samples[-1]
                    print(
                        f"{s['wall_min']:6.1f} min  t={s['sim_s']:8.1f} s  rtf={s['rtf']:.3f}  "
                        f"rss={s['rss_mb']:.1f} MB  mode={s['mode']}  at ({s['x']}, {s['y']})  "
                        f"warnings={s['warnings']}",
                        flush=True,
                    )
    finally:
        lab.stop()
    half = samples[len(samples) // 2 :]
    growth = half[-1]["rss_mb"] - half[0]["rss_mb"] if half else float("nan")
    rtfs = [s["rtf"] for s in samples]
    verdict = {
        "minutes": args.minutes,
        "samples": len(samples),
        "rss_start_mb": samples[0]["rss_mb"] if samples else None,
        "rss_end_mb": samples[-1]["rss_mb"] if samples else None,
        "rss_growth_second_half_mb": round(growth, 1),
        "rtf_min": round(min(rtfs), 3) if rtfs else None,
        "rtf_mean": round(sum(rtfs) / len(rtfs), 4) if rtfs else None,
        "warnings": warnings.records[:20],
        "memory_flat": growth < args.max_growth_mb,
        "realtime_held": bool(rtfs) and all(abs(r - 1.0) <= 0.02 for r in rtfs),
        "no_warnings": not warnings.records,
    }
    ok = verdict["memory_flat"] and verdict["realtime_held"] and verdict["no_warnings"]
    if args.json:
        print(json.dumps({"verdict": verdict, "samples": samples}, indent=2))
    else:
        print(json.dumps(verdict, indent=2))
        print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
