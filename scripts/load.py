"""Load test: pages coming and going while others spam sliders, in repeated rounds.

Starts ``trisphere serve`` in its own process (so that the clients' memory does not count as
the server's), keeps 5 websocket clients connected that each send slider changes (I1/I2) at
``--rate`` per second, while 20 more clients connect, wait briefly and disconnect in a loop.
After every round it records the server's resident memory, the real-time factor over the
round (from the simulated time in the status line the server pushes), anything the server
logged at ERROR or with a traceback, and checks that every connected client ends in sync: one
client sets I5 to a fresh value, every other client must receive it, and the status line must
show the lab applying it.

Verdict (exit status 1 if any fails): no exception; real-time factor >= 0.95 in every round;
memory bounded (growth over the second half of the rounds below ``--max-growth-mb``); every
remaining client in sync after every round.

Usage: ``.venv/bin/python scripts/load.py [--rounds 8] [--round-seconds 20] [--json]``
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import websockets.exceptions  # noqa: E402

from app.testing.wsclient import ServedLab, ViserClient, wait_for  # noqa: E402
from app.ui.switches import ANALOG_LABEL  # noqa: E402

SPAMMERS = 5
CHURNERS = 20
SIM_TIME = re.compile(r"<b>t</b> = ([0-9.]+) s")
INPUT_I5 = re.compile(r"I5=([+-][0-9.]+)")


def latest_status(client: ViserClient) -> str:
    with client._lock:
        for m in reversed(client.messages):
            content = m.get("updates", {}).get("content")
            if isinstance(content, str) and 'id="lab-status"' in content:
                return content
    return ""


def sim_time(client: ViserClient) -> float:
    match = SIM_TIME.search(latest_status(client))
    return float(match.group(1)) if match else float("nan")


def run_round(
    url: str, spammers: list[ViserClient], seconds: float, rate: float, seed: int, churners: int
):
    uuids = [spammers[0].find_gui(label) for label in ("I1 left IR", "I2 right IR")]
    stop = threading.Event()
    errors: list[str] = []
    sent = [0] * len(spammers)

    def spam(k: int) -> None:
        rng = np.random.default_rng(seed * 100 + k)
        next_t = time.perf_counter()
        try:
            while not stop.is_set():
                spammers[k].set_value(uuids[k % 2], float(rng.uniform(-1, 1)))
                sent[k] += 1
                next_t += 1.0 / rate
                time.sleep(max(0.0, next_t - time.perf_counter()))
        except Exception as exc:
            errors.append(f"spammer {k}: {exc!r}")

    def churn(k: int) -> None:
        end = time.monotonic() + seconds
        try:
            while time.monotonic() < end:
                try:
                    c = ViserClient(url, keep=False)
                except websockets.exceptions.InvalidStatus as exc:
                    if exc.response.status_code != 429:
                        raise
                    refused[k] += 1  # the lab's limit on new connections per second
                    time.sleep(0.2)
                    continue
                connected[k] += 1
                time.sleep(0.2 + 0.1 * (k % 5))
                c.close()
        except Exception as exc:
            errors.append(f"churner {k}: {exc!r}")

    connected = [0] * churners
    refused = [0] * churners

    watcher = spammers[-1]
    wait_for(lambda: not np.isnan(sim_time(watcher)), 5.0)  # a status push after clear()
    sim0, wall0 = sim_time(watcher), time.perf_counter()
    threads = [threading.Thread(target=spam, args=(k,)) for k in range(len(spammers))]
    threads += [threading.Thread(target=churn, args=(k,)) for k in range(churners)]
    for t in threads:
        t.start()
    time.sleep(seconds)
    stop.set()
    for t in threads:
        t.join(10.0)
    time.sleep(0.5)  # let the status line catch up (it is pushed at 5 Hz)
    rtf = (sim_time(watcher) - sim0) / (time.perf_counter() - wall0)

    # In sync: a fresh I5 value from one client reaches every other client and the lab.
    target = round(0.1 + 0.8 * ((seed * 0.37) % 1.0), 2)
    spammers[0].set_value(spammers[0].find_gui(ANALOG_LABEL), True)  # I5 as a 0..1 slider
    i5 = spammers[0].find_gui("I5 step direction")
    spammers[0].set_value(i5, target)

    def applied() -> bool:
        match = INPUT_I5.search(latest_status(watcher))
        return bool(match) and abs(float(match.group(1)) - target) < 0.006

    synced = wait_for(applied, 5.0) and all(
        wait_for(lambda c=c: c.updates_for(i5)[-1:] == [{"value": target}], 5.0)
        for c in spammers[1:]
    )
    return {
        "rtf": round(rtf, 4),
        "slider_messages_per_s": round(sum(sent) / seconds),
        "connections_per_s": round(sum(connected) / seconds, 1),
        "connections_refused_429": sum(refused),
        "errors": errors,
        "in_sync": synced,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=8)
    parser.add_argument("--round-seconds", type=float, default=20.0)
    parser.add_argument("--rate", type=float, default=60.0, help="messages/s per spammer")
    parser.add_argument("--max-growth-mb", type=float, default=10.0)
    parser.add_argument(
        "--churners", type=int, default=CHURNERS, help="clients connecting and disconnecting"
    )
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    log = tempfile.TemporaryFile(mode="w+")  # noqa: SIM115 (read back after the server ends)
    server = ServedLab(log=log)
    rounds = []
    try:
        spammers = [ViserClient(server.url, keep=False) for _ in range(SPAMMERS)]
        for c in spammers:
            c.find_gui("I3 wheels/legs", timeout=30)
        for r in range(args.rounds):
            result = run_round(
                server.url,
                spammers,
                args.round_seconds,
                args.rate,
                seed=r + 1,
                churners=args.churners,
            )
            for c in spammers:
                c.clear()
            result["server_rss_mb"] = round(server.rss_mb(), 1)
            result["server_alive"] = server.alive()
            rounds.append(result)
            if not args.json:
                print(f"round {r + 1}: {result}", flush=True)
        for c in spammers:
            c.close()
    finally:
        server.stop()
    log.seek(0)
    logged = [ln.strip() for ln in log if "Traceback" in ln or "ERROR" in ln or "Error" in ln]
    half = rounds[len(rounds) // 2 :]
    growth = half[-1]["server_rss_mb"] - half[0]["server_rss_mb"]
    verdict = {
        "rounds": len(rounds),
        "round_seconds": args.round_seconds,
        "clients": f"{SPAMMERS} spamming at {args.rate:g}/s each + {args.churners} connecting/"
        "disconnecting",
        "rtf_min": min(r["rtf"] for r in rounds),
        "slider_messages_per_s": round(
            sum(r["slider_messages_per_s"] for r in rounds) / len(rounds)
        ),
        "server_rss_mb": [r["server_rss_mb"] for r in rounds],
        "rss_growth_second_half_mb": round(growth, 1),
        "exceptions": logged[:10] + [e for r in rounds for e in r["errors"]][:10],
        "no_exception": not logged and not any(r["errors"] for r in rounds),
        "realtime_held": all(r["rtf"] >= 0.95 for r in rounds),
        "memory_bounded": growth < args.max_growth_mb,
        "in_sync": all(r["in_sync"] and r["server_alive"] for r in rounds),
    }
    ok = all(verdict[k] for k in ("no_exception", "realtime_held", "memory_bounded", "in_sync"))
    report = verdict if not args.json else {"verdict": verdict, "rounds": rounds}
    print(json.dumps(report, indent=2))
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
