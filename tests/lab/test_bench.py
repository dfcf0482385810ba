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
        timeout=240,  # the loop, the batch, a small evolution (about 10 s loaded) and the lab
        check=True,
    )
    report = json.loads(out.stdout)
    assert [r["wheels"] for r in report["loop"]] == ["friction", "rollers"]
    for r in report["loop"]:
        for key in ("bare_steps_per_s", "loop_steps_per_s", "ratio", "loop_realtime_factor"):
            assert math.isfinite(r[key]) and r[key] > 0
    assert [lab["clients"] for lab in report["lab"]] == [1, 10]
    for lab in report["lab"]:
        for key in (
            "realtime_factor",
            "scene_hz",
            "plot_hz",
            "bytes_per_s_to_client",
            "server_cpu_s_per_sim_s",
        ):
            assert math.isfinite(lab[key]) and lab[key] > 0, key
        # what reaches a client on the wire is less than before the websocket's compression
        assert lab["bytes_per_s_to_client"] < lab["payload_bytes_per_s_to_client"]
        assert lab["control_period_ms"] == 40.0
    assert report["machine"]["cpus"] >= 1
    for key in ("evaluations_per_s", "parallel_ratio"):
        assert math.isfinite(report["evolve"][key]) and report["evolve"][key] > 0, key
