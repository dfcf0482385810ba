"""Run the same seeded trials under other CPUs' arithmetic and compare them bit for bit.

numpy picks its SIMD kernels when it is imported (``NPY_DISABLE_CPU_FEATURES`` turns the
newer ones off), OpenBLAS picks its kernels by CPU (``OPENBLAS_CORETYPE`` chooses another) and
numba compiles for the CPU it runs on (``NUMBA_CPU_NAME`` names another); a machine with
another CPU runs the same code with other kernels. This script runs one set of
seeded trials in a child process per emulation and reports, against the machine's own
arithmetic:

* ``corner``: single corner trials (``robot.measure.corner_trial``, the network and the
  memoryless network at 45, 90 and 135 deg): how many traces are bitwise identical, the
  largest difference in the robot's position (m) and how many outcomes (escaped, stuck,
  single turn) flipped;
* ``sweep``: a small corner sweep on the batch engine (``experiments.sweep``): whether its
  table is identical.

Usage: .venv/bin/python scripts/cpu_emulation.py [--trials 4] [--json]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

EMULATIONS: dict[str, dict[str, str]] = {
    "native": {},
    # numpy without its AVX2/FMA3 (x86-64-v3) kernels: an older CPU's np.tanh, among others.
    "numpy X86_V3 off": {"NPY_DISABLE_CPU_FEATURES": "X86_V3"},
    # OpenBLAS with a 2008 core's kernels: another order of a matrix product's sums.
    "OpenBLAS Nehalem": {"OPENBLAS_CORETYPE": "Nehalem"},
    # neuro.arithmetic's kernels compiled for the baseline x86-64 (no AVX, no FMA) instead of
    # this CPU.
    "numba generic CPU": {"NUMBA_CPU_NAME": "generic"},
}
KINDS = ("network", "no-memory")
ANGLES = (45.0, 90.0, 135.0)
OUTCOMES = ("escaped", "stuck", "single_turn")


def child(trials: int) -> dict[str, Any]:
    """The trials under this process's arithmetic, as plain data."""
    import numpy as np

    import experiments
    from robot import measure

    corner = []
    for kind in KINDS:
        for angle in ANGLES:
            for i in range(trials):
                t = measure.corner_trial(kind, angle, i)
                state = np.asarray(t.trace.state)
                corner.append(
                    {
                        "trial": f"{kind}/{angle:g}/{i}",
                        "digest": hashlib.sha256(state.tobytes()).hexdigest(),
                        "xy": np.column_stack([t.trace["x_m"], t.trace["y_m"]]).tolist(),
                        **{k: bool(getattr(t.measures, k)) for k in OUTCOMES},
                    }
                )
    table = experiments.sweep(
        "corner",
        weights={"H1>H1": [1.0, 2.0]},
        angles=[90.0],
        trials=trials,
        progress=False,
    )
    return {"corner": corner, "sweep": hashlib.sha256(table.to_csv().encode()).hexdigest()}


def compare(ref: dict[str, Any], other: dict[str, Any]) -> dict[str, Any]:
    """How far ``other``'s trials are from ``ref``'s."""
    import numpy as np

    same, flips, worst = 0, 0, 0.0
    for a, b in zip(ref["corner"], other["corner"], strict=True):
        same += a["digest"] == b["digest"]
        flips += sum(a[k] != b[k] for k in OUTCOMES)
        xa, xb = np.asarray(a["xy"]), np.asarray(b["xy"])
        n = min(len(xa), len(xb))
        worst = max(worst, float(np.max(np.linalg.norm(xa[:n] - xb[:n], axis=1))))
    return {
        "corner_trials": len(ref["corner"]),
        "corner_identical": same,
        "corner_outcomes_flipped": flips,
        "corner_largest_position_difference_m": worst,
        "sweep_table_identical": ref["sweep"] == other["sweep"],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=4, help="trials per controller and angle")
    ap.add_argument("--json", action="store_true", help="print the report as JSON")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        json.dump(child(args.trials), sys.stdout)
        return 0
    runs = {}
    for name, env in EMULATIONS.items():
        out = subprocess.run(
            [sys.executable, __file__, "--child", "--trials", str(args.trials)],
            env=os.environ | env,
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        runs[name] = json.loads(out)
    report = {name: compare(runs["native"], runs[name]) for name in EMULATIONS if name != "native"}
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        for name, r in report.items():
            print(f"{name}: " + ", ".join(f"{k} {v}" for k, v in r.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
