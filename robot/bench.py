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

import math
import statistics
import threading
import time
from dataclasses import asdict, dataclass
from typing import Any

import mujoco
import numpy as np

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


# --------------------------------------------------------------------------- batch
BATCH_TRIALS = 150
"""Corner trials of the batch benchmark (a third per controller kind)."""
BARE_SAMPLES = 400
"""States of its trials the batch benchmark times bare ``mj_step`` from (evenly over their
control periods)."""


@dataclass(frozen=True)
class BatchBench:
    """The batched engine (:mod:`robot.batch`) on corner trials against bare ``mj_step``.

    ``steps_per_s`` is the batch's physics steps (trials x substeps, summed over its control
    periods) per wall-clock second, setup and measures included; ``bare_steps_per_s`` is one
    thread's ``mj_step`` (a control period's steps at a time) from states of the batch's own
    trials, sampled evenly over their periods and timed as it runs; ``ratio``
    is ``steps_per_s / (cores * bare_steps_per_s)`` (1.0 = every core steps physics all the
    time). Two more figures tell the engine's own cost from the machine's load (which
    ``load_average``, 1 min before the run, shows): ``cpu_ratio``, the same in CPU time (bare
    CPU per step over the batch's CPU per step), and ``parallel_ratio``, the batch against
    ``parallel_bare_steps_per_s``: bare ``mj_step`` from the same states in ``cores`` threads
    at once, i.e. what the cores give pure physics at the same moments, however busy the
    machine.
    """

    trials: int
    cores: int
    seconds_per_trial: float
    wall_s: float
    steps_per_s: float
    trials_per_s: float
    bare_steps_per_s: float
    ratio: float
    cpu_ratio: float
    parallel_bare_steps_per_s: float
    parallel_ratio: float
    load_average: float

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)


class _BareSampler:
    """Between a batch's control periods, now and then: the states of a group of its trials
    stepped by bare ``mj_step`` on one thread, then shared by ``cores`` threads at once; the
    time this takes is counted apart (``skip_*``), so the batch's own time leaves it out."""

    def __init__(self, m: mujoco.MjModel, cores: int, every: int) -> None:
        self.m, self.cores, self.every = m, cores, every
        self.spec = mujoco.mjtState.mjSTATE_INTEGRATION
        self.group = 4 * cores  # states per sample: one thread steps them all, then the threads
        self.states = np.empty((self.group, mujoco.mj_stateSize(m, self.spec)))
        self.datas = [mujoco.MjData(m) for _ in range(self.group)]
        self.gate = threading.Barrier(cores)
        self.spans: list[tuple[float, float]] = []
        self.got: dict[str, Any] = {
            "steps": 0, "periods": 0, "next": 0, "skip_wall": 0.0, "skip_cpu": 0.0,
            "bare_wall": 0.0, "bare_cpu": 0.0, "bare_steps": 0, "par_wall": 0.0, "par_steps": 0,
        }  # fmt: skip

    def _parallel(self, t: int, k: int, substeps: int) -> None:
        self.gate.wait()
        t0 = time.perf_counter()
        for j in range(t, k, self.cores):
            mujoco.mj_step(self.m, self.datas[j], nstep=substeps)
        self.spans.append((t0, time.perf_counter()))

    def _one(self, b: Any, first: int) -> None:
        from robot import batch

        m, spec, got, states, datas = self.m, self.spec, self.got, self.states, self.datas
        k = min(b.n, self.group)
        for j in range(k):
            mujoco.mj_getState(m, b._datas[(first + j) % b.n], states[j], spec)
            mujoco.mj_setState(m, datas[j], states[j], spec)
        w1, c1 = time.perf_counter(), time.process_time()
        for j in range(k):
            mujoco.mj_step(m, datas[j], nstep=b.substeps)
        got["bare_wall"] += time.perf_counter() - w1
        got["bare_cpu"] += time.process_time() - c1
        got["bare_steps"] += k * b.substeps
        for j in range(k):
            mujoco.mj_setState(m, datas[j], states[j], spec)
        self.spans.clear()
        if min(self.cores, k) == self.cores:
            pool = batch._pool(self.cores)
            jobs = [pool.submit(self._parallel, t, k, b.substeps) for t in range(self.cores)]
            for f in jobs:
                f.result()
            spans = self.spans
            got["par_wall"] += max(e for _, e in spans) - min(s for s, _ in spans)
            got["par_steps"] += k * b.substeps

    def sample(self, b: Any) -> None:
        """The batch's ``each_step``: count its steps, and sample when one is due."""
        got = self.got
        w0, c0 = time.perf_counter(), time.process_time()
        got["steps"] += b.physics_steps
        got["periods"] += b.n
        while got["next"] < got["periods"]:
            first = got["next"] // self.every % b.n
            got["next"] += self.every
            self._one(b, first)
        got["skip_wall"] += time.perf_counter() - w0
        got["skip_cpu"] += time.process_time() - c0


def measure_batch(
    trials: int = BATCH_TRIALS,
    seconds: float = 20.0,
    angle: float = 90.0,
    threads: int | None = None,
) -> BatchBench:
    """Run ``trials`` corner trials (:func:`robot.corner_batch.run_corner_batch`, the three
    controller kinds in turn, up to ``seconds`` each) and time them, and bare ``mj_step``
    from states of those trials: a state now and then, evenly over the trials' control
    periods, stepped on one thread and on ``threads`` threads at once while the batch waits
    (that time is left out of the batch's), so that both see the machine as it is then."""
    import os

    import neuro
    from robot import batch, corner_batch

    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    if batch.TURNS != 1:
        raise ValueError("measure_batch times bare mj_step between the periods of one batch")
    cores = threads or batch.default_threads()
    kinds = tuple(neuro.KINDS)
    specs = [
        corner_batch.CornerSpec(kind=kinds[i % len(kinds)], angle=angle, index=i // len(kinds),
                         seconds=seconds)
        for i in range(trials)
    ]  # fmt: skip
    m = batch.compiled(specs[0].model_key).model
    every = max(1, trials * specs[0].steps * 4 * cores // BARE_SAMPLES)
    bare = _BareSampler(m, cores, every)
    got = bare.got
    load = os.getloadavg()[0]
    w0, c0 = time.perf_counter(), time.process_time()
    corner_batch.run_corner_batch(specs, threads=cores, each_step=bare.sample)
    wall = time.perf_counter() - w0 - got["skip_wall"]
    cpu = time.process_time() - c0 - got["skip_cpu"]
    steps_per_s = got["steps"] / wall
    bare_per_s = got["bare_steps"] / got["bare_wall"]
    parallel_per_s = got["par_steps"] / got["par_wall"] if got["par_wall"] else math.nan
    return BatchBench(
        trials=trials,
        cores=cores,
        seconds_per_trial=seconds,
        wall_s=wall,
        steps_per_s=steps_per_s,
        trials_per_s=trials / wall,
        bare_steps_per_s=bare_per_s,
        ratio=steps_per_s / (cores * bare_per_s),
        cpu_ratio=(got["bare_cpu"] / got["bare_steps"]) / (cpu / got["steps"]),
        parallel_bare_steps_per_s=parallel_per_s,
        parallel_ratio=steps_per_s / parallel_per_s,
        load_average=load,
    )


def format_batch(r: BatchBench) -> str:
    """A markdown table of one :func:`measure_batch` result."""
    return "\n".join(
        [
            "| trials | cores | batch steps/s | bare mj_step steps/s (1 thread) | ratio "
            "| CPU ratio | parallel ratio | trials/s | wall s | load avg |",
            "|---|---|---|---|---|---|---|---|---|---|",
            f"| {r.trials} | {r.cores} | {r.steps_per_s:,.0f} | {r.bare_steps_per_s:,.0f} | "
            f"{r.ratio:.3f} | {r.cpu_ratio:.3f} | {r.parallel_ratio:.3f} | {r.trials_per_s:.2f} | "
            f"{r.wall_s:.1f} | {r.load_average:.2f} |",
        ]
    )
