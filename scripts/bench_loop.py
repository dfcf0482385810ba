"""Control-loop throughput against bare MuJoCo stepping, on the same model, in one run.

For each wheel model the robot drives forward on flat ground. "loop" is
``Simulation.step()`` (IR sensors and noise, controller, motor mapping, physics, divergence
and contact checks, trace recording); "bare" is ``mujoco.mj_step(model, data, nstep)`` on a
fresh ``MjData`` of the same model with the same controls, ``nstep`` physics steps per control
period, integrating the same trajectory. Short blocks of both alternate, so machine load
affects both alike, and the clock is this process's CPU time, so other processes on a
busy machine do not count. Figures are medians over the block pairs; the ratio is bare time /
loop time (1.0 = no overhead).

Run from the repository root: ``python scripts/bench_loop.py [--seconds 60]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import mujoco  # noqa: E402

import robot  # noqa: E402


def measure(wheels: str, seconds: float, block: int = 25) -> dict[str, float]:
    """Alternate blocks of ``block`` control periods: bare stepping from a copy of the
    simulation's state, then the same periods through the control loop. Both therefore
    integrate the same trajectory, and machine load hits both alike."""
    sim = robot.Simulation(arena="flat", wheels=wheels)
    sim.inputs = [-1.0, -1.0, 0.0, 0.0, 0.0]
    model = sim.model
    bare = mujoco.MjData(model)
    blocks = max(1, round(seconds * sim.control_hz / block))
    loop_times, bare_times = [], []
    for _ in range(blocks):
        mujoco.mj_copyData(bare, model, sim.data)
        t0 = time.process_time()
        for _ in range(block):
            mujoco.mj_step(model, bare, nstep=sim.substeps)
        t1 = time.process_time()
        for _ in range(block):
            sim.step()
        t2 = time.process_time()
        bare_times.append(t1 - t0)
        loop_times.append(t2 - t1)
    steps = block * sim.substeps
    # Medians over block pairs: a block hit by a scheduler hiccup does not skew the figure.
    t_loop, t_bare = statistics.median(loop_times), statistics.median(bare_times)
    return {
        "loop_steps_per_s": steps / t_loop,
        "bare_steps_per_s": steps / t_bare,
        "ratio": statistics.median(b / lo for b, lo in zip(bare_times, loop_times, strict=True)),
        "realtime_factor": steps / t_loop * model.opt.timestep,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="simulated s per model")
    args = parser.parse_args()
    header = ("wheels", "loop steps/s", "bare steps/s", "ratio", "x real time")
    print(f"{header[0]:10s} {header[1]:>13s} {header[2]:>13s} {header[3]:>6s} {header[4]:>11s}")
    for wheels in robot.WHEEL_MODELS:
        r = measure(wheels, args.seconds)
        print(
            f"{wheels:10s} {r['loop_steps_per_s']:13.0f} {r['bare_steps_per_s']:13.0f} "
            f"{r['ratio']:6.3f} {r['realtime_factor']:11.1f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
