"""Batched simulation: many trials of one model in one process, stepped together.

A :class:`Batch` runs N trials side by side with the results of running each one alone in a
:class:`robot.Simulation`, bit for bit:

* **one model** per process and arena: :func:`compiled` builds it once and keeps it (with a
  template :class:`~robot.Simulation` that knows where every sensor and actuator is), each
  trial has its own ``MjData``;
* **one controller update for all N** (:class:`BatchController`): the networks' weight
  matrices are stacked and updated with the ``(N, neurons)`` state by
  :func:`neuro.arithmetic.layer`, the function :class:`neuro.Network` calls, so each trial's
  sums are added in the same order;
  trials may have networks of their own weights; the Braitenberg baseline is vectorised the
  same way;
* **the physics of the N MjData in parallel threads**: ``mj_step`` releases the GIL, and a
  small thread pool hands the trials out one at a time (the slow ones do not hold up a whole
  chunk);
* **the per-trial Python work as array operations** over the leading batch axis: IR noise
  (drawn per ``(seed, block)`` exactly as :meth:`robot.closed_loop.ClosedLoop._noise`), proximities,
  :func:`robot.mapping.commands`, the accelerometer filter, tilt, the rest timer, the trace
  columns. The few scalar functions whose numpy versions round differently (``math.hypot``,
  ``math.atan2``, ``math.acos``) are called the scalar way.

The batched controllers are :mod:`robot.batch_controllers`; the corner experiment's trials on
this engine are :mod:`robot.corner_batch`.

Memory is bounded: a batch holds at most :data:`MAX_BATCH` trials, and its recorded columns
(:data:`COLUMNS`, one float per control period) at most :data:`MAX_RECORD_BYTES`.
"""

from __future__ import annotations

import math
import os
import threading
from collections import OrderedDict
from collections.abc import Iterable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

import neuro
from neuro import weights as weights_table
from robot import mapping, posture
from robot.arenas import ArenaConfig
from robot.batch_controllers import INPUT_HIGH, INPUT_LOW, BatchController
from robot.closed_loop import tilt_alpha
from robot.model import RobotParams
from robot.simulation import (
    CONTROLLER_WARMUP_STEPS,
    DEFAULT_INPUTS,
    IR_NOISE,
    NOISE_BLOCK,
    STARTS,
    Simulation,
)

MAX_BATCH = 1024
"""Trials per :class:`Batch` at most."""
MAX_RECORD_BYTES = 256 * 2**20
"""Bytes of recorded columns per batch at most (:func:`batch_limit`)."""
MODEL_CACHE = 8
"""Compiled models kept per process (least recently used dropped)."""
TURNS = 1
"""Batches that take turns in the threads in :func:`robot.corner_batch.run_corner_batch`.
With 2, one batch's physics runs while the other's controllers and measures do, and queues
behind it; measured on 2 cores (60 trials, 3 runs each) it was no faster than one batch (ratio
0.76-0.88 either way) and cost 2 % more CPU, so one batch it is; the option stays, tested."""
COLUMNS = (
    "time_s",
    "x_m",
    "y_m",
    "yaw_rad",
    "I1",
    "I2",
    "M1",
    "M2",
    "M3",
    "M4",
    "M5",
    "M6",
    "M7",
    "ir_left_m",
    "ir_right_m",
    "ir_left_p",
    "ir_right_p",
    "tilt_rad",
    "wall_contacts",
)
"""What a batch records per trial and control period, with the values and names of
:class:`robot.Trace`'s columns."""


def default_threads() -> int:
    """Cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def batch_limit(steps: int) -> int:
    """Trials per batch for trials of ``steps`` control periods: :data:`MAX_BATCH`, fewer
    where the recorded columns would pass :data:`MAX_RECORD_BYTES`."""
    per_trial = max(1, steps) * len(COLUMNS) * 8
    return max(1, min(MAX_BATCH, MAX_RECORD_BYTES // per_trial))


# --------------------------------------------------------------------------- models
@dataclass(frozen=True)
class ModelKey:
    """What a compiled model is made of."""

    arena: str = "flat"
    wheels: str = "friction"
    mechanics: str = "lab"
    arena_config: ArenaConfig = ArenaConfig()
    params: RobotParams | None = None


class CompiledModel:
    """One compiled model and a template :class:`~robot.Simulation` on it, which sets every
    trial's start state (its :meth:`~robot.Simulation.reset`) and names the sensor and
    actuator addresses (:class:`robot.sim_model.Addresses`), so that they are defined once."""

    def __init__(self, key: ModelKey) -> None:
        self.key = key
        self.template = Simulation(
            arena=key.arena,
            wheels=key.wheels,
            controller=neuro.Controller(),
            params=key.params,
            arena_config=key.arena_config,
            record=False,
            mechanics=key.mechanics,
        )
        self.model = self.template.model
        self.params = self.template.params
        self.substeps = self.template.substeps
        self.control_hz = self.template.control_hz
        self._lock = threading.Lock()

    def initial_data(self, start: str, pose: Sequence[float]) -> mujoco.MjData:
        """A fresh ``MjData`` in the state a new ``Simulation(start=, pose=)`` starts from."""
        tmpl = self.template
        with self._lock:
            # The physics half of Simulation.reset (the rest is the loop state, which the
            # batch keeps as arrays).
            tmpl.start = start
            mujoco.mj_resetData(self.model, tmpl.data)
            posture.set_posture(tmpl, pose)
            data = mujoco.MjData(self.model)
            mujoco.mj_copyData(data, self.model, tmpl.data)
        return data


_models: OrderedDict[tuple[int, ModelKey], CompiledModel] = OrderedDict()
_models_lock = threading.Lock()


def compiled(key: ModelKey) -> CompiledModel:
    """The model of ``key``, compiled once per process and kept (:data:`MODEL_CACHE`)."""
    cache_key = (os.getpid(), key)
    with _models_lock:
        model = _models.get(cache_key)
        if model is not None:
            _models.move_to_end(cache_key)
            return model
    model = CompiledModel(key)
    with _models_lock:
        _models[cache_key] = model
        while len(_models) > MODEL_CACHE:
            _models.popitem(last=False)
    return model


_pools: dict[tuple[int, int], ThreadPoolExecutor] = {}
_pools_lock = threading.Lock()


def _pool(threads: int) -> ThreadPoolExecutor:
    """A thread pool of ``threads`` workers, made once per process (a forked child makes its
    own: a parent's threads do not exist in it)."""
    key = (os.getpid(), threads)
    with _pools_lock:
        pool = _pools.get(key)
        if pool is None:
            pool = _pools[key] = ThreadPoolExecutor(threads, thread_name_prefix="batch-physics")
        return pool


# --------------------------------------------------------------------------- the batch
@dataclass
class Finished:
    """A trial that left the batch: its position in the batch's input, the control periods
    it ran, its recorded :data:`COLUMNS` (one value per period), its final MuJoCo state and,
    if the physics diverged, the error."""

    trial: int
    steps: int
    columns: dict[str, np.ndarray]
    qpos: np.ndarray
    qvel: np.ndarray
    error: str | None = None


class Batch:
    """N trials on one compiled model, one control period at a time for all of them.

    Args:
        model: from :func:`compiled`.
        controllers: one per trial (see :class:`BatchController`).
        poses: start ``(x, y, yaw)`` per trial.
        seeds: IR noise seed per trial (as ``Simulation(seed=)``).
        max_steps: control periods recorded at most (the trials' length).
        start: ``"transformed"`` or ``"dormant"``.
        ir_drives_inputs: the IR sensors drive I1 and I2 (as ``Simulation.ir_drives_inputs``).
        threads: physics threads (default: the cores available).

    :meth:`step` advances every trial still in the batch; :meth:`retire` takes trials out and
    returns what they recorded. A trial whose physics diverges is marked in :attr:`error`
    (the message :class:`~robot.SimulationDiverged` would carry) and should be retired.
    """

    def __init__(
        self,
        model: CompiledModel,
        controllers: Sequence[Any],
        poses: Sequence[Sequence[float]],
        seeds: Sequence[int],
        max_steps: int,
        start: str = "transformed",
        ir_drives_inputs: bool = True,
        threads: int | None = None,
    ) -> None:
        n = len(controllers)
        if not (n == len(poses) == len(seeds)):
            raise ValueError("controllers, poses and seeds must have one entry per trial")
        if not 1 <= n <= MAX_BATCH:
            raise ValueError(f"a batch holds 1..{MAX_BATCH} trials, got {n}")
        if max_steps < 1 or n > batch_limit(max_steps):
            raise ValueError(
                f"{n} trials of {max_steps} periods exceed a batch (at most "
                f"{batch_limit(max(1, max_steps))}; see robot.batch.batch_limit)"
            )
        if start not in STARTS:
            raise ValueError(f"start must be one of {STARTS}, not {start!r}")
        self.model = model
        tmpl = model.template
        m = model.model
        self._m = m
        self.substeps = model.substeps
        self.control_hz = model.control_hz
        self.params = model.params
        self.max_steps = int(max_steps)
        self.ir_drives_inputs = bool(ir_drives_inputs)
        self.threads = max(1, int(threads or default_threads()))
        self.trial = np.arange(n)
        self.seeds = np.array([int(s) for s in seeds], dtype=np.int64)
        self.steps = 0
        # Addresses, from the template simulation.
        a = tmpl.addresses
        self._s_ir = a.s_ir
        self._s_acc, self._s_gyro = a.s_acc, a.s_gyro
        self._s_pot, self._i_lid = a.s_pot, a.i_lid
        self._tilt_alpha = tilt_alpha(model.control_hz)
        self._a_leg, self._a_lid = a.a_leg, a.a_lid
        self._a_drive, self._a_damp = a.a_drive, a.a_damp
        self._wall_geom = a.wall_geom
        self._has_walls = a.has_walls
        self._grounds = tmpl.grounds
        # Per-trial MuJoCo data, and views into them (made once: each access builds one).
        self._datas = [model.initial_data(start, pose) for pose in poses]
        self._views = [_Views(d) for d in self._datas]
        self._sensors = np.array([v.sensordata for v in self._views])
        self._qpos = np.array([v.qpos for v in self._views])
        self._time = np.array([d.time for d in self._datas])
        self._ctrl = np.array([v.ctrl for v in self._views])
        self._qacc = np.array([v.qacc for v in self._views])
        self._warnings = np.array([sum(v.warnings.tolist()) for v in self._views])
        self._warn_now = self._warnings.copy()
        self._wall_set = frozenset(a.wall_list)
        self.error: list[str | None] = [None] * n
        self._touching: list[set[int]] = [set() for _ in range(n)]
        self.wall_contacts = np.zeros(n)
        # Loop state, as Simulation.reset leaves it.
        self.inputs = np.tile(np.array(DEFAULT_INPUTS[start], dtype=float), (n, 1))
        self._leg_tgt = self._ctrl[:, self._a_leg].copy()
        self.tilt = np.zeros(n)
        self._acc = np.tile([0.0, 0.0, -float(m.opt.gravity[2])], (n, 1))
        self._rest_s = np.zeros(n)
        self._righting = np.zeros(n, dtype=bool)
        self._opening_tilt = tmpl.opening_tilt
        self._noise = np.zeros((n, NOISE_BLOCK, 2))  # rows: trials in input order
        self._noise_block = -1
        self.controller = BatchController(controllers)
        for _ in range(CONTROLLER_WARMUP_STEPS):
            self.motors = self.controller.step(self.inputs)
        self._record = {c: np.full((n, self.max_steps), np.nan) for c in COLUMNS}
        self._pending: tuple[np.ndarray, ...] | None = None

    @property
    def n(self) -> int:
        """Trials still in the batch."""
        return len(self.trial)

    @property
    def pose(self) -> np.ndarray:
        """``(x, y, yaw)`` of every trial, as :attr:`Simulation.pose`, shape (n, 3)."""
        q = self._qpos
        out = np.empty((self.n, 3))
        out[:, :2] = q[:, :2]
        out[:, 2] = _yaw(q)
        return out

    def distance(self) -> np.ndarray:
        """Distance from the origin (m) of every trial: ``math.hypot`` of the pose's x, y,
        exactly as the scalar procedures compute it."""
        return np.array([math.hypot(x, y) for x, y in self._qpos[:, :2].tolist()])

    # -------------------------------------------------------------- one period
    def _draw_noise(self, block: int) -> None:
        for i, seed in zip(self.trial.tolist(), self.seeds.tolist(), strict=True):
            rng = np.random.default_rng((seed, block))
            self._noise[i] = rng.normal(0.0, IR_NOISE, (NOISE_BLOCK, 2))
        self._noise_block = block

    def step(self) -> None:
        """One control period for every trial in the batch (see :meth:`Simulation.step`)."""
        self.prepare()
        self.complete(self.launch())

    def prepare(self) -> None:
        """The first half of :meth:`step`: sensors, IR noise, controller and mapping, up to
        the actuator controls. :meth:`launch` then starts the physics, :meth:`complete`
        waits for it and does the rest; a driver may prepare another batch meanwhile."""
        if self.steps >= self.max_steps:
            raise RuntimeError(f"the batch has run its {self.max_steps} control periods")
        if self._pending is not None:
            raise RuntimeError("prepare() twice without complete()")
        p = self.params
        sd = self._sensors
        block, j = divmod(self.steps, NOISE_BLOCK)
        if self.n and block != self._noise_block:
            self._draw_noise(block)
        raw = sd[:, self._s_ir]
        ir = np.where(raw >= 0.0, raw + self._noise[self.trial, j], -1.0)
        prox = np.where(ir < 0.0, 0.0, np.minimum(1.0, np.maximum(0.0, 1.0 - ir / p.ir_range)))
        inputs = self.inputs
        if self.ir_drives_inputs:
            inputs[:, 0:2] = 2.0 * prox - 1.0
        motors = self.controller.step(inputs) if self.n else np.zeros((0, 7))
        self.motors = motors

        at_rest = self._rest_s >= mapping.REST_HOLD_S
        cmd = mapping.commands(
            motors, self._leg_tgt, self._ctrl[:, self._a_lid], sd[:, self._s_pot],
            sd[:, self._i_lid], self.tilt, at_rest, inputs[:, 2] > 0.5, p, self.control_hz,
            self._righting,
        )  # fmt: skip
        self._leg_tgt = cmd.leg
        ctrl = self._ctrl
        ctrl[:, self._a_leg] = cmd.leg
        ctrl[:, self._a_lid] = cmd.lid
        ctrl[:, self._a_drive] = cmd.drive
        ctrl[:, self._a_damp] = cmd.damp
        seen = np.minimum(np.maximum(inputs[:, :2], INPUT_LOW[:2]), INPUT_HIGH[:2])
        self._pending = (ir, prox, motors, seen)

    def launch(self) -> list[Future[None]]:
        """Start the physics of the prepared period: ``mj_step`` every trial in
        :attr:`threads` threads that take the next trial when they are free (with one
        thread, or one trial, here and now). Returns what :meth:`complete` waits for."""
        if self._pending is None:
            raise RuntimeError("launch() before prepare()")
        n = self.n
        if self.threads == 1 or n <= 1:
            for i in range(n):
                self._advance(i)
            return []
        todo = iter(range(n))  # next() on one iterator is atomic under the GIL

        def work() -> None:
            for i in todo:
                self._advance(i)

        pool = _pool(self.threads)
        return [pool.submit(work) for _ in range(min(self.threads, n))]

    def complete(self, futures: Iterable[Future[None]]) -> None:
        """Wait for the physics :meth:`launch` started and finish the period: divergence,
        accelerometer filter, tilt, rest timer, recorded columns."""
        for f in futures:
            f.result()
        if self._pending is None:
            raise RuntimeError("complete() before prepare()")
        ir, prox, motors, seen = self._pending
        self._pending = None
        sd = self._sensors
        self._check()

        acc = self._acc
        acc += self._tilt_alpha * (sd[:, self._s_acc] - acc)
        self.tilt = mapping.tilt(acc)
        gyro = sd[:, self._s_gyro]
        spin = (gyro * gyro).sum(axis=-1)  # summed in order, as Simulation.step
        rest = (spin < mapping.REST_RATE**2) & (
            mapping.tilt(sd[:, self._s_acc]) < self._opening_tilt
        )
        self._rest_s = np.where(rest, self._rest_s + 1.0 / self.control_hz, 0.0)
        self._righting = mapping.righting_batch(
            self._righting, self.tilt, sd[:, self._s_pot], sd[:, self._i_lid]
        )

        k = self.steps
        rows = self.trial  # the recorded columns keep one row per trial, in input order
        values = {
            "time_s": self._time,
            "x_m": self._qpos[:, 0],
            "y_m": self._qpos[:, 1],
            "yaw_rad": _yaw(self._qpos),
            "I1": seen[:, 0],
            "I2": seen[:, 1],
            "ir_left_m": np.where(ir[:, 0] >= 0.0, ir[:, 0], np.nan),
            "ir_right_m": np.where(ir[:, 1] >= 0.0, ir[:, 1], np.nan),
            "ir_left_p": prox[:, 0],
            "ir_right_p": prox[:, 1],
            "tilt_rad": self.tilt,
            "wall_contacts": self.wall_contacts,
        }
        for c, name in enumerate(weights_table.MOTORS):
            values[name] = motors[:, c]
        for name, col in self._record.items():
            col[rows, k] = values[name]
        self.steps += 1

    def _advance(self, i: int) -> None:
        d, v = self._datas[i], self._views[i]
        np.copyto(v.ctrl, self._ctrl[i])
        if self._grounds is not None:
            self._grounds.place(self._m, d)
        mujoco.mj_step(self._m, d, nstep=self.substeps)
        self._sensors[i] = v.sensordata
        self._qpos[i] = v.qpos
        self._qacc[i] = v.qacc
        self._time[i] = d.time
        self._warn_now[i] = sum(v.warnings.tolist())
        if self._has_walls:
            ncon = d.ncon
            hit = None
            if ncon:
                walls = self._wall_set
                hit = {g for pair in d.contact.geom[:ncon].tolist() for g in pair if g in walls}
            if hit:
                self.wall_contacts[i] += len(hit - self._touching[i])
                self._touching[i] = hit
            elif self._touching[i]:
                self._touching[i] = set()

    def _check(self) -> None:
        """Mark the trials whose physics diverged: a new MuJoCo warning, or a non-finite
        acceleration (as :meth:`Simulation.step` checks)."""
        bad = (self._warn_now != self._warnings) | ~np.isfinite(self._qacc).all(axis=1)
        if bad.any():
            for i in np.flatnonzero(bad).tolist():
                if self.error[i] is None:
                    self.error[i] = (
                        f"simulation diverged at t = {self._time[i]:.3f} s "
                        f"({int(self._warn_now[i])} MuJoCo warnings)"
                    )
            self._warnings = self._warn_now.copy()

    # -------------------------------------------------------------- leaving
    def retire(self, mask: np.ndarray) -> list[Finished]:
        """Take the trials where ``mask`` (shape (n,)) is true out of the batch and return
        what they recorded, in batch order."""
        if self._pending is not None:
            raise RuntimeError("retire() between prepare() and complete()")
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (self.n,):
            raise ValueError(f"mask must have shape ({self.n},), got {mask.shape}")
        if not mask.any():
            return []
        out = []
        k = self.steps
        for i in np.flatnonzero(mask).tolist():
            out.append(
                Finished(
                    trial=int(self.trial[i]),
                    steps=k,
                    columns={c: col[self.trial[i], :k].copy() for c, col in self._record.items()},
                    qpos=self._views[i].qpos.copy(),
                    qvel=self._views[i].qvel.copy(),
                    error=self.error[i],
                )
            )
        keep = ~mask
        index = np.flatnonzero(keep).tolist()
        self.trial = self.trial[keep]
        self.seeds = self.seeds[keep]
        self._datas = [self._datas[i] for i in index]
        self._views = [self._views[i] for i in index]
        self.error = [self.error[i] for i in index]
        self._touching = [self._touching[i] for i in index]
        for name in _PER_TRIAL:
            setattr(self, name, getattr(self, name)[keep])
        self.controller.keep(keep)
        return out

    @property
    def physics_steps(self) -> int:
        """``mj_step`` substeps one :meth:`step` costs now (trials x substeps)."""
        return int(self.n * self.substeps)


_PER_TRIAL = (
    "_sensors", "_qpos", "_qacc", "_time", "_ctrl", "_warnings", "_warn_now", "wall_contacts",
    "inputs", "_leg_tgt", "tilt", "_acc", "_rest_s", "_righting", "motors",
)  # fmt: skip
"""The :class:`Batch` arrays with one row per trial."""


class _Views:
    """Numpy views into one ``MjData`` (the bindings build a new one on every access)."""

    __slots__ = ("ctrl", "qacc", "qpos", "qvel", "sensordata", "warnings")

    def __init__(self, d: mujoco.MjData) -> None:
        self.ctrl = d.ctrl
        self.qacc = d.qacc
        self.qpos = d.qpos
        self.qvel = d.qvel
        self.sensordata = d.sensordata
        self.warnings = d.warning.number


def _yaw(q: np.ndarray) -> np.ndarray:
    """Heading of quaternions ``q[:, 3:7]``, as :attr:`Simulation.pose` computes it (the
    arguments as arrays, ``math.atan2`` per trial: numpy's rounds differently)."""
    w, x, y, z = q[:, 3], q[:, 4], q[:, 5], q[:, 6]
    num = (2.0 * (w * z + x * y)).tolist()
    den = (1.0 - 2.0 * (y * y + z * z)).tolist()
    return np.array([math.atan2(a, b) for a, b in zip(num, den, strict=True)])


__all__ = [
    "COLUMNS",
    "MAX_BATCH",
    "MAX_RECORD_BYTES",
    "Batch",
    "BatchController",
    "CompiledModel",
    "Finished",
    "ModelKey",
    "batch_limit",
    "compiled",
    "default_threads",
]
