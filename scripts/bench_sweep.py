"""Sweep throughput: the corner set batched, and scaling with workers, local and on Ray.

    .venv/bin/python scripts/bench_sweep.py                 # everything (about 6-10 min on 2 cores)
    .venv/bin/python scripts/bench_sweep.py --skip-ray --corner-trials 20

1. The corner set of `trisphere run corner` (3 controllers x 60/90/120 deg x --corner-trials
   trials, 20 s each at most): first through the batched engine alone, one batch per angle
   (`robot.bench.measure_batch`, which also times bare `mj_step` on copies of the same trials,
   so it gives the physics floor: the set's physics steps over every core at bare speed), then
   as one `trisphere sweep` (Parquet, summary and figures included).
2. Scaling: --scaling-trials trials per controller at 90 deg with 1 and 2 local physics threads,
   and on a local Ray cluster with 1 and 2 workers (Ray's start-up, about 10 s, reported apart).

Every figure is wall-clock time on this machine as it is; the 1-minute load average before each
run says how busy it was. The tables are checked to be identical across runs (they must be:
seeds come from the trial's condition and index alone).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import pandas as pd  # noqa: E402

from experiments.sweep import sweep  # noqa: E402
from robot.batch import default_threads  # noqa: E402

CONTROLLERS = "network,no-memory,braitenberg"


def timed(**kw) -> tuple[pd.DataFrame, dict]:
    load = os.getloadavg()[0]
    w0, c0 = time.perf_counter(), time.process_time()
    df = sweep("corner", progress=False, **kw)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    fig = {"trials": len(df), "wall_s": wall, "trials_per_s": len(df) / wall,
           "cpu_s_this_process": cpu, "load_before": load}  # fmt: skip
    print(f"{kw.get('engine', 'local')} {kw.get('workers')}: {fig}", file=sys.stderr)
    return df, fig


def ray_start_seconds(workers: int) -> float:
    import ray

    t0 = time.perf_counter()
    ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False,
             configure_logging=False)  # fmt: skip
    ray.get(ray.remote(lambda: 0).remote())
    elapsed = time.perf_counter() - t0
    ray.shutdown()
    return elapsed


def _scaling(trials: int, with_ray: bool) -> dict[str, dict]:
    """The same small sweep on 1 and 2 local threads (and Ray workers): its figures by run;
    every run's table must be the first's."""
    runs = {}
    tables = []
    small = {"controllers": CONTROLLERS, "angles": [90], "trials": trials}
    for workers in (1, 2):
        df, runs[f"local, {workers} thread(s)"] = timed(workers=workers, **small)
        tables.append(df)
    if with_ray:
        try:
            import ray  # noqa: F401
        except ImportError:
            print("ray is not installed: skipping the Ray runs", file=sys.stderr)
        else:
            for workers in (1, 2):
                start = ray_start_seconds(workers)
                df, fig = timed(engine="ray", workers=workers, **small)
                fig["ray_start_s"] = start
                fig["trials_per_s_after_start"] = fig["trials"] / max(1e-9, fig["wall_s"] - start)
                runs[f"ray, {workers} worker(s)"] = fig
                tables.append(df)
    for df in tables[1:]:
        pd.testing.assert_frame_equal(df, tables[0])
    return runs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corner-trials", type=int, default=100)
    ap.add_argument("--scaling-trials", type=int, default=20)
    ap.add_argument("--skip-ray", action="store_true")
    ap.add_argument("--skip-corner", action="store_true", help="only the scaling runs")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    cores = default_threads()
    report: dict = {"machine": {"cpus": os.cpu_count(), "cores_here": cores,
                                "python": platform.python_version()}}  # fmt: skip
    from robot import bench

    per_angle = []
    if not args.skip_corner:
        for angle in (60, 90, 120):
            per_angle.append(bench.measure_batch(3 * args.corner_trials, 20.0, angle, cores))
            print(bench.format_batch(per_angle[-1]).splitlines()[-1], file=sys.stderr)
        wall = sum(r.wall_s for r in per_angle)
        steps = sum(r.steps_per_s * r.wall_s for r in per_angle)
        bare = sum(r.bare_steps_per_s * r.wall_s for r in per_angle) / wall
        report["corner_set_engine"] = {
            "trials": sum(r.trials for r in per_angle),
            "wall_s": wall,
            "physics_steps": steps,
            "physics_floor_s": steps / (cores * bare),
            "ratio": steps / wall / (cores * bare),
            "per_angle": [r.as_dict() for r in per_angle],
        }
        with tempfile.TemporaryDirectory() as tmp:
            _, report["corner_set"] = timed(
                controllers=CONTROLLERS, angles=[60, 90, 120], trials=args.corner_trials,
                workers=cores, out=Path(tmp) / "corner",
            )  # fmt: skip
    runs = _scaling(args.scaling_trials, with_ray=not args.skip_ray)
    report["scaling"] = runs
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"machine: {report['machine']}")
    if per_angle:
        c, e = report["corner_set"], report["corner_set_engine"]
        print(f"\ncorner set, batched engine ({e['trials']} trials, {cores} threads): "
              f"{e['wall_s']:.1f} s; physics {e['physics_steps']:,.0f} steps, floor at bare "
              f"speed on {cores} cores {e['physics_floor_s']:.1f} s; "
              f"ratio {e['ratio']:.3f}")  # fmt: skip
        for line in bench.format_batch(per_angle[0]).splitlines()[:2]:
            print(line)
        for r in per_angle:
            print(bench.format_batch(r).splitlines()[-1])
        print(f"\ncorner set, trisphere sweep ({c['trials']} trials, {cores} threads): "
              f"{c['wall_s']:.1f} s, {c['trials_per_s']:.2f} trials/s, "
              f"load before {c['load_before']:.2f}")  # fmt: skip
    print("\n| engine | trials | wall s | trials/s | Ray start s | trials/s after start | load |")
    print("|---|---|---|---|---|---|---|")
    for name, r in runs.items():
        start = f"{r['ray_start_s']:.1f}" if "ray_start_s" in r else "-"
        after = r.get("trials_per_s_after_start", r["trials_per_s"])
        print(f"| {name} | {r['trials']} | {r['wall_s']:.1f} | {r['trials_per_s']:.2f} | "
              f"{start} | {after:.2f} | {r['load_before']:.2f} |")  # fmt: skip
    print("\nidentical tables: yes")


if __name__ == "__main__":
    main()
