"""`trisphere bench` runs end to end and reports every figure (the values are not asserted:
speed is measured by the benchmark itself, not by timed tests)."""

from __future__ import annotations

import json
import math
import subprocess
import sys


def test_bench_json_reports_both_wheel_models_and_the_lab():
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "app.cli",
            "bench",
            "--json",
            "--seconds",
            "1",
            "--lab-seconds",
            "1",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    report = json.loads(out.stdout)
    assert [r["wheels"] for r in report["loop"]] == ["friction", "rollers"]
    for r in report["loop"]:
        for key in ("bare_steps_per_s", "loop_steps_per_s", "ratio", "loop_realtime_factor"):
            assert math.isfinite(r[key]) and r[key] > 0
    (lab,) = report["lab"]
    assert lab["sim_s"] > 0 and lab["scene_hz"] > 0 and lab["plot_hz"] > 0
    assert math.isfinite(lab["cpu_s_per_sim_s"])
    assert report["machine"]["cpus"] >= 1
