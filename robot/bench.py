"""Control-loop throughput against bare MuJoCo stepping, on the same model, in one run.

For each wheel model the robot drives forward on flat ground. "loop" is
:meth:`robot.Simulation.step` (IR sensors and noise, controller, motor mapping, physics,
divergence and contact checks, trace recording); "bare" is ``mujoco.mj_step(model, data,
nstep)`` on a separate ``MjData`` of the same model, restarted from the loop's state before
each block so both integrate the same trajectory. Short blocks of both alternate, so machine
load hits both alike, and the clock is this process's CPU time, so other processes on a busy
machine do not count. Figures are medians over the block pairs; the ratio is loop throughput /
bare throughput (1.0 = no overhead).
"""

from __future__ import annotations

import statistics
import time
from dataclasses import asdict, dataclass

import mujoco

from robot.simulation import Simulation

BLOCK_PERIODS = 25  # control periods per timed block: 1 s simulated, ~10 ms of CPU


@dataclass(frozen=True)
class LoopBench:
    """One wheel model's figures."""

    wheels: str
    bare_steps_per_s: float
    loop_steps_per_s: float
    ratio: float
    bare_realtime_factor: float
    loop_realtime_factor: float
    loop_us_per_period: float
    bare_us_per_period: float

    def as_dict(self) -> dict[str, float | str]:
        return asdict(self)


def measure(wheels: str, seconds: float = 60.0) -> LoopBench:
    """Alternate bare and loop blocks over ``seconds`` of simulated time for each."""
    sim = Simulation(arena="flat", wheels=wheels)
    sim.inputs = [-1.0, -1.0, 0.0, 0.0, 0.0]
    model = sim.model
    bare = mujoco.MjData(model)
    blocks = max(1, round(seconds * sim.control_hz / BLOCK_PERIODS))
    loop_times, bare_times = [], []
    for _ in range(blocks):
        mujoco.mj_copyData(bare, model, sim.data)
        t0 = time.process_time()
        for _ in range(BLOCK_PERIODS):
            mujoco.mj_step(model, bare, nstep=sim.substeps)
        t1 = time.process_time()
        for _ in range(BLOCK_PERIODS):
            sim.step()
        t2 = time.process_time()
        bare_times.append(t1 - t0)
        loop_times.append(t2 - t1)
    steps = BLOCK_PERIODS * sim.substeps
    t_loop, t_bare = statistics.median(loop_times), statistics.median(bare_times)
    return LoopBench(
        wheels=wheels,
        bare_steps_per_s=steps / t_bare,
        loop_steps_per_s=steps / t_loop,
        ratio=statistics.median(b / lo for b, lo in zip(bare_times, loop_times, strict=True)),
        bare_realtime_factor=steps / t_bare * model.opt.timestep,
        loop_realtime_factor=steps / t_loop * model.opt.timestep,
        loop_us_per_period=t_loop / BLOCK_PERIODS * 1e6,
        bare_us_per_period=t_bare / BLOCK_PERIODS * 1e6,
    )


def format_table(results: list[LoopBench]) -> str:
    """A markdown table of :func:`measure` results."""
    lines = [
        "| wheels | bare mj_step steps/s | loop steps/s | loop / bare | bare x real time "
        "| loop x real time | loop us / control period |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {r.wheels} | {r.bare_steps_per_s:,.0f} | {r.loop_steps_per_s:,.0f} | "
            f"{r.ratio:.3f} | {r.bare_realtime_factor:.1f} | {r.loop_realtime_factor:.1f} | "
            f"{r.loop_us_per_period:.0f} |"
        )
    return "\n".join(lines)
