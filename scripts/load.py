"""Load test: pages coming and going while others spam sliders, in repeated rounds.

Starts a lab on a free port and keeps 5 websocket clients connected that each send slider
changes (I1/I2 and the speed-neutral inputs) as fast as ``--rate`` per second, while 20 more
clients connect, wait briefly and disconnect in a loop. After every round it records the
process's resident memory, the real-time factor over the round, exceptions logged by any
thread, and checks that every connected client ends in sync: one client sets I5 to a fresh
value and every other client must receive it, and the lab must apply it.

Verdict (exit status 1 if any fails): no exception; real-time factor >= 0.95 in every round;
memory bounded (growth from the second round to the last below ``--max-growth-mb``); every
remaining client in sync after every round.

Usage: ``.venv/bin/python scripts/load.py [--rounds 6] [--round-seconds 20] [--json]``
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from app import Lab  # noqa: E402
from app.wsclient import ViserClient, wait_for  # noqa: E402

PAGE = os.sysconf("SC_PAGE_SIZE")
SPAMMERS = 5
CHURNERS = 20


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE / 1e6


class Errors(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.ERROR)
        self.records: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(f"{record.name}: {record.getMessage()}")


def run_round(lab: Lab, spammers: list[ViserClient], seconds: float, rate: float, seed: int):
    labels = [lab.gui.inputs[n].label for n in ("I1", "I2")]
    uuids = [spammers[0].find_gui(label) for label in labels]
    stop = threading.Event()
    errors: list[str] = []
    sent = [0] * len(spammers)

    def spam(k: int) -> None:
        rng = np.random.default_rng(seed * 100 + k)
        period = 1.0 / rate
        next_t = time.perf_counter()
        try:
            while not stop.is_set():
                spammers[k].set_value(uuids[k % 2], float(rng.uniform(-1, 1)))
                sent[k] += 1
                next_t += period
                time.sleep(max(0.0, next_t - time.perf_counter()))
        except Exception as exc:
            errors.append(f"spammer {k}: {exc!r}")

    def churn(k: int) -> None:
        end = time.monotonic() + seconds
        try:
            while time.monotonic() < end:
                c = ViserClient(lab.port, keep=False)
                time.sleep(0.2 + 0.1 * (k % 5))
                c.close()
        except Exception as exc:
            errors.append(f"churner {k}: {exc!r}")

    assert lab.loop is not None
    sim0, wall0 = lab.loop.latest.sim_time, time.perf_counter()
    threads = [threading.Thread(target=spam, args=(k,)) for k in range(len(spammers))]
    threads += [threading.Thread(target=churn, args=(k,)) for k in range(CHURNERS)]
    for t in threads:
        t.start()
    time.sleep(seconds)
    stop.set()
    for t in threads:
        t.join(10.0)
    rtf = (lab.loop.latest.sim_time - sim0) / (time.perf_counter() - wall0)

    # In sync: a fresh I5 value from one client reaches the lab and every other client.
    target = round(0.1 + 0.8 * ((seed * 0.37) % 1.0), 2)
    i5 = spammers[0].find_gui(lab.gui.inputs["I5"].label)
    spammers[0].set_value(i5, target)
    applied = wait_for(lambda: abs(lab.loop.latest.inputs[4] - target) < 1e-9, 5.0)
    others = spammers[1:]
    synced = applied and all(
        wait_for(lambda c=c: c.updates_for(i5)[-1:] == [{"value": target}], 5.0) for c in others
    )
    return {
        "rtf": round(rtf, 4),
        "slider_messages_per_s": round(sum(sent) / seconds),
        "errors": errors,
        "in_sync": synced,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=6)
    parser.add_argument("--round-seconds", type=float, default=20.0)
    parser.add_argument("--rate", type=float, default=60.0, help="messages/s per spammer")
    parser.add_argument("--max-growth-mb", type=float, default=15.0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    errors = Errors()
    logging.getLogger().addHandler(errors)
    threading.excepthook = lambda a: errors.records.append(f"thread {a.thread}: {a.exc_value!r}")
    lab = Lab(port=0, environment_map=False).start()
    rounds = []
    try:
        spammers = [ViserClient(lab.port, keep=True) for _ in range(SPAMMERS)]
        for c in spammers:
            c.find_gui("I3 wheels/legs", timeout=30)
        for r in range(args.rounds):
            result = run_round(lab, spammers, args.round_seconds, args.rate, seed=r + 1)
            for c in spammers:  # the sync check has read what it needs
                with c._lock:
                    c.messages.clear()
            result["rss_mb"] = round(rss_mb(), 1)
            result["logged_errors"] = len(errors.records)
            result["loop_alive"] = bool(lab.loop and lab.loop.alive)
            rounds.append(result)
            if not args.json:
                print(f"round {r + 1}: {result}", flush=True)
        for c in spammers:
            c.close()
    finally:
        lab.stop()
    growth = rounds[-1]["rss_mb"] - rounds[min(1, len(rounds) - 1)]["rss_mb"]
    verdict = {
        "rounds": len(rounds),
        "clients": f"{SPAMMERS} spamming at {args.rate:g}/s each + {CHURNERS} connecting/"
        "disconnecting",
        "rtf_min": min(r["rtf"] for r in rounds),
        "slider_messages_per_s": round(
            sum(r["slider_messages_per_s"] for r in rounds) / len(rounds)
        ),
        "rss_first_mb": rounds[0]["rss_mb"],
        "rss_last_mb": rounds[-1]["rss_mb"],
        "rss_growth_after_round_1_mb": round(growth, 1),
        "exceptions": errors.records[:10] + [e for r in rounds for e in r["errors"]][:10],
        "no_exception": not errors.records and not any(r["errors"] for r in rounds),
        "realtime_held": all(r["rtf"] >= 0.95 for r in rounds),
        "memory_bounded": growth < args.max_growth_mb,
        "in_sync": all(r["in_sync"] and r["loop_alive"] for r in rounds),
    }
    ok = all(verdict[k] for k in ("no_exception", "realtime_held", "memory_bounded", "in_sync"))
    report = verdict if not args.json else {"verdict": verdict, "rounds": rounds}
    print(json.dumps(report, indent=2))
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
