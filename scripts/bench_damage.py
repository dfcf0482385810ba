"""Measure what the damage detector and the learner cost a healthy robot per control period.

Two simulations of the same healthy robot in the corner arena, autonomous (Fig. 3's network,
IR driving I1/I2, recording as the lab does): one as built, one whose body skips the detector
and the learner (its ``sense`` does nothing, ``motors`` passes the network's outputs through
and its state in the trace's rows is left as it was). They run in alternating blocks of
periods, so that both see the same load on a shared machine, and the script reports the median
per-period CPU time of each and their ratio (1.0: the detector and learner cost nothing).
Both run the Python period (``robot.period.reference_step``), where the body's parts can be
left out; the compiled period (``robot.kernels``) computes the detector inside its kernel.

Usage: PYTHONPATH=$PWD .venv/bin/python scripts/bench_damage.py [--blocks 40] [--periods 250]
       [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from robot import Simulation, period  # noqa: E402


def _simulation(detector: bool) -> Simulation:
    sim = Simulation(arena="corner", seed=1, ir_drives_inputs=True)
    if not detector:
        body = sim.body
        body.sense = lambda cmd, ir: None  # type: ignore[method-assign]
        body.motors = lambda motors: motors  # type: ignore[method-assign]
        body.write_state = lambda out: None  # type: ignore[method-assign]
    return sim


def _block(sim: Simulation, periods: int) -> float:
    """Seconds per period over one block (a restart at the block's start if the trace is long,
    so recording costs the same throughout)."""
    if len(sim.trace) > 20_000:
        sim.reset()
    t0 = time.process_time()  # CPU time: what other processes on the cores take is not ours
    for _ in range(periods):
        sim.step()
    return (time.process_time() - t0) / periods


def measure(blocks: int, periods: int) -> dict[str, float]:
    period._compiled_applies = lambda sim: False  # type: ignore[assignment]  # see above
    sims = {True: _simulation(True), False: _simulation(False)}
    for sim in sims.values():
        _block(sim, periods)  # warm up
    cost: dict[bool, list[float]] = {True: [], False: []}
    ratios = []
    for b in range(blocks):
        order = (True, False) if b % 2 == 0 else (False, True)
        got = {d: _block(sims[d], periods) for d in order}
        for d, v in got.items():
            cost[d].append(v)
        ratios.append(got[True] / got[False])
    return {
        "periods_per_block": periods,
        "blocks": blocks,
        "with_detector_us": statistics.median(cost[True]) * 1e6,
        "without_detector_us": statistics.median(cost[False]) * 1e6,
        "ratio_median": statistics.median(ratios),
        "ratio_quartiles": statistics.quantiles(ratios, n=4)[0::2],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blocks", type=int, default=40)
    ap.add_argument("--periods", type=int, default=250)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.blocks < 2 or a.periods < 1:
        ap.error("--blocks must be >= 2 and --periods >= 1")
    r = measure(a.blocks, a.periods)
    if a.json:
        print(json.dumps(r))
    else:
        for k, v in r.items():
            print(f"{k:22s} {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
