"""Closed-loop simulation: MuJoCo physics at its own step, the neural controller at
``neuro.CONTROL_HZ``, joined by :mod:`robot.mapping`.

One :meth:`Simulation.step` is one control period: read the sensors, update the controller,
map its motor neurons onto the actuators, then advance the physics by
``round(1 / (CONTROL_HZ * timestep))`` steps in one ``mj_step`` call.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from robot import mapping
from robot.model import (
    LEG_NAMES,
    WALL_BIT,
    ArenaConfig,
    RobotParams,
    build_spec,
    ground_height,
)

STARTS = ("transformed", "dormant")
#: Standard deviation of the IR distance noise (m), drawn from the simulation's seed.
IR_NOISE = 0.005
#: Inputs at start: free path, wheels, transformed (or dormant), sidestep right.
DEFAULT_INPUTS = {"transformed": (-1.0, -1.0, 0.0, 0.0, 0.0),
                  "dormant": (-1.0, -1.0, 0.0, 1.0, 0.0)}
#: Controller updates run before t = 0 so its outputs have settled on the start inputs.
CONTROLLER_WARMUP_STEPS = 5


class SimulationDiverged(RuntimeError):
    """The physics state became non-finite or MuJoCo raised a warning."""


@dataclass
class Trace:
    """Recorded signals, one row per control period.

    Attributes (N rows): ``time`` (N,) s; ``inputs`` (N, 5) I1..I5; ``motors`` (N, 7)
    M1..M7; ``pose`` (N, 3) x, y (m), yaw (rad); ``ir_distance`` (N, 2) left, right (m,
    -1 = nothing in range); ``proximity`` (N, 2); ``leg_angle`` (N, 3) rear, left, right (rad);
    ``lid_angle`` (N,) rad; ``activity`` (N, K) outputs of the neurons named in ``neurons``.
    """

    neurons: tuple[str, ...] = ()
    _n: int = 0
    _cap: int = 0
    _data: dict[str, np.ndarray] = field(default_factory=dict)

    _WIDTH = {"time": 1, "inputs": 5, "motors": 7, "pose": 3, "ir_distance": 2,
              "proximity": 2, "leg_angle": 3, "lid_angle": 1}

    def clear(self, neurons: Sequence[str] = ()) -> None:
        self.neurons = tuple(neurons)
        self._n = 0
        self._cap = 0
        self._data = {}

    def _grow(self) -> None:
        cap = max(256, 2 * self._cap)
        widths = dict(self._WIDTH, activity=len(self.neurons))
        new = {k: np.zeros((cap, w)) for k, w in widths.items()}
        for k, arr in self._data.items():
            new[k][: self._n] = arr[: self._n]
        self._data = new
        self._cap = cap

    def append(self, **row: Any) -> None:
        if self._n == self._cap:
            self._grow()
        i = self._n
        for k, v in row.items():
            self._data[k][i] = v
        self._n += 1

    def __len__(self) -> int:
        return self._n

    def __getattr__(self, name: str) -> np.ndarray:
        if name.startswith("_") or name not in {*self._WIDTH, "activity"}:
            raise AttributeError(name)
        if not self._data:
            width = len(self.neurons) if name == "activity" else self._WIDTH[name]
            return np.zeros((0,) if width == 1 else (0, width))
        arr = self._data[name][: self._n]
        return arr[:, 0] if self._WIDTH.get(name) == 1 else arr

    def columns(self) -> list[str]:
        cols = ["time", *(f"I{i}" for i in range(1, 6)), *(f"M{i}" for i in range(1, 8)),
                "x", "y", "yaw", "ir_left", "ir_right", "prox_left", "prox_right",
                *(f"leg_{n}" for n in LEG_NAMES), "lid"]
        return cols + [f"act_{n}" for n in self.neurons]

    def to_array(self) -> np.ndarray:
        """All signals as one (N, C) array in the order of :meth:`columns`."""
        if not self._data:
            return np.zeros((0, len(self.columns())))
        keys = (*self._WIDTH, "activity")
        return np.hstack([self._data[k][: self._n] for k in keys])

    def to_csv(self, path: str | None = None) -> str:
        """The trace as CSV text (written to ``path`` if given)."""
        buf = io.StringIO()
        buf.write(",".join(self.columns()) + "\n")
        np.savetxt(buf, self.to_array(), delimiter=",", fmt="%.6g")
        text = buf.getvalue()
        if path is not None:
            with open(path, "w") as f:
                f.write(text)
        return text


class Simulation:
    """The robot in an arena, driven by a neural controller.

    Args:
        arena: one of :data:`robot.ARENAS`.
        wheels: omni wheel model, ``"friction"`` or ``"rollers"``.
        controller: anything with ``step(inputs) -> (7,)``, ``reset()`` and ``activity``;
            ``None`` builds ``neuro.Controller()``.
        start: ``"transformed"`` (standing on its wheels) or ``"dormant"`` (closed sphere).
        pose: start ``(x, y, yaw)`` in m, m, rad; ``None`` uses the arena's default.
        seed: seeds the IR sensor noise; equal seeds give equal runs.
        params: the robot's physical constants.
        arena_config: arena dimensions (e.g. ``ArenaConfig(corner_angle_deg=60)``).
        record: keep a :class:`Trace`.

    Example:
        >>> sim = Simulation(arena="flat")
        >>> sim.inputs = [-1, -1, 0, 0, 0]
        >>> sim.run(2.0)
        >>> x, y, yaw = sim.pose
    """

    def __init__(
        self,
        arena: str = "flat",
        wheels: str = "friction",
        controller: Any = None,
        start: str = "transformed",
        pose: tuple[float, float, float] | None = None,
        seed: int = 0,
        params: RobotParams | None = None,
        arena_config: ArenaConfig | None = None,
        record: bool = True,
    ) -> None:
        if start not in STARTS:
            raise ValueError(f"start must be one of {STARTS}, not {start!r}")
        import neuro

        self.params = params or RobotParams()
        self.arena = arena
        self.wheels = wheels
        self.arena_config = arena_config or ArenaConfig()
        self.spec, default_pose = build_spec(self.params, wheels, arena, self.arena_config)
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        self.start = start
        self.start_pose = tuple(default_pose if pose is None else pose)
        self.seed = seed
        self.record = record
        self.control_hz = float(neuro.CONTROL_HZ)
        self.substeps = max(1, round(1.0 / (self.control_hz * self.model.opt.timestep)))
        self._controller = neuro.Controller() if controller is None else controller
        self.ir_drives_inputs = False
        self.trace = Trace()
        self._index_model()
        self.reset()

    # ------------------------------------------------------------------ setup
    def _index_model(self) -> None:
        m = self.model

        def sensor(name: str) -> slice:
            s = m.sensor(name)
            return slice(int(s.adr[0]), int(s.adr[0] + s.dim[0]))

        self._s_ir = slice(sensor("ir_left").start, sensor("ir_right").stop)
        self._s_acc = sensor("accelerometer")
        self._s_pot = slice(sensor(f"pot_{LEG_NAMES[0]}").start, sensor(f"pot_{LEG_NAMES[-1]}").stop)
        self._s_lid = sensor("pot_body_hinge").start
        self._s_wheel = slice(sensor(f"wheel_speed_{LEG_NAMES[0]}").start,
                              sensor(f"wheel_speed_{LEG_NAMES[-1]}").stop)
        self._a_leg = np.array([m.actuator(f"leg_{n}").id for n in LEG_NAMES])
        self._a_lid = m.actuator("body_hinge").id
        self._a_drive = np.array([m.actuator(f"wheel_{n}_drive").id for n in LEG_NAMES])
        self._a_damp = np.array([m.actuator(f"wheel_{n}_damp").id for n in LEG_NAMES])
        self._q_leg = np.array([m.jnt_qposadr[m.joint(f"leg_{n}").id] for n in LEG_NAMES])
        self._q_lid = int(m.jnt_qposadr[m.joint("body_hinge").id])
        robot_bodies = {i for i in range(m.nbody) if m.body_rootid[i] == m.body("body").id}
        self._robot_geom = np.array([m.geom_bodyid[g] in robot_bodies for g in range(m.ngeom)])
        self._wall_geom = (m.geom_bodyid == 0) & ((m.geom_contype & WALL_BIT) != 0)
        self._front = np.array([False, True, True])

    @property
    def controller(self) -> Any:
        return self._controller

    @controller.setter
    def controller(self, ctrl: Any) -> None:
        """Swap the controller (its state is reset; the trace starts afresh)."""
        self._controller = ctrl
        ctrl.reset()
        self._warm_up()
        self._clear_trace()

    def _clear_trace(self) -> None:
        names = getattr(self._controller, "neurons", None)
        if names is None:
            names = tuple(self._controller.activity)
        self.trace.clear(tuple(names))

    def _warm_up(self) -> None:
        for _ in range(CONTROLLER_WARMUP_STEPS):
            self._motors = np.asarray(self._controller.step(self.inputs), dtype=float)

    def reset(self) -> None:
        """Back to the start pose and posture, controller reset, trace cleared."""
        m, d, p = self.model, self.data, self.params
        mujoco.mj_resetData(m, d)
        self.inputs = np.array(DEFAULT_INPUTS[self.start], dtype=float)
        self._rng = np.random.default_rng(self.seed)
        self._set_posture(self.start_pose)
        self._controller.reset()
        self._motors = np.zeros(7)
        self._warm_up()
        self._clear_trace()
        self._wall_contacts = 0
        self._walls_touching = np.zeros(m.ngeom, dtype=bool)
        self._warnings = self._warning_count()
        self._sensors_cache = None
        del p

    def _set_posture(self, pose: Sequence[float]) -> None:
        m, d, p = self.model, self.data, self.params
        x, y, yaw = (float(v) for v in pose)
        transformed = self.start == "transformed"
        legs = np.full(3, p.leg_stance_angle if transformed else 0.0)
        lid = p.lid_open_angle if transformed else 0.0
        height = p.stance_height if transformed else p.shell_radius
        d.qpos[0:3] = [x, y, ground_height(self.arena, x, y, self.arena_config) + height + 0.002]
        d.qpos[3:7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        d.qpos[self._q_leg] = legs
        d.qpos[self._q_lid] = lid
        d.qvel[:] = 0.0
        self._leg_tgt = legs.copy()
        d.ctrl[:] = 0.0
        d.ctrl[self._a_leg] = legs
        d.ctrl[self._a_lid] = lid
        mujoco.mj_forward(m, d)

    def set_pose(self, x: float, y: float, yaw: float) -> None:
        """Move the robot to (x, y, yaw) at rest, keeping its posture."""
        d = self.data
        lifted = self.params.stance_height if self.mode != "dormant" else self.params.shell_radius
        d.qpos[0:3] = [x, y, ground_height(self.arena, x, y, self.arena_config) + lifted + 0.002]
        d.qpos[3:7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        d.qvel[:] = 0.0
        mujoco.mj_forward(self.model, d)

    # ---------------------------------------------------------------- queries
    def _warning_count(self) -> int:
        return int(sum(w.number for w in self.data.warning))

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def pose(self) -> tuple[float, float, float]:
        """(x, y, yaw) of the body; yaw in rad, counter-clockwise positive."""
        q = self.data.qpos
        w, qx, qy, qz = q[3], q[4], q[5], q[6]
        yaw = math.atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        return (float(q[0]), float(q[1]), yaw)

    @property
    def wall_contacts(self) -> int:
        """Number of times a robot part started touching a wall or obstacle."""
        return self._wall_contacts

    @property
    def mode(self) -> str:
        """"dormant", "transforming", "wheeled" or "legged", from the potentiometers."""
        p = self.params
        pots = self.data.sensordata[self._s_pot]
        lid = self.data.sensordata[self._s_lid]
        if np.all(pots < mapping.RETRACT_TOLERANCE) and lid < mapping.LID_TOLERANCE:
            return "dormant"
        lid_open = lid > p.lid_open_angle - mapping.LID_TOLERANCE
        rear_ok = abs(pots[0] - p.leg_stance_angle) < mapping.STANCE_TOLERANCE
        band = mapping.LEG_SWING * mapping.LEG_GAIT_LIMIT + mapping.STANCE_TOLERANCE
        front_ok = np.all(np.abs(pots[1:] - p.leg_stance_angle) < band)
        if lid_open and rear_ok and front_ok:
            return "legged" if self.inputs[2] > 0.5 else "wheeled"
        return "transforming"

    @property
    def sensors(self) -> dict[str, Any]:
        """Current sensor readings: IR distances (m) and proximities, accelerometer (m/s^2,
        body frame), leg angles (rad; rear, left, right), lid angle (rad), wheel speeds."""
        sd = self.data.sensordata
        ir = sd[self._s_ir].copy()
        return {
            "ir_distance": ir,
            "proximity": mapping.proximity(ir, self.params),
            "accelerometer": sd[self._s_acc].copy(),
            "leg_angles": sd[self._s_pot].copy(),
            "lid_angle": float(sd[self._s_lid]),
            "wheel_speeds": sd[self._s_wheel].copy(),
        }

    # ------------------------------------------------------------------- loop
    def step(self) -> np.ndarray:
        """One control period. Returns the motor neuron outputs M1..M7 used in it."""
        m, d, p = self.model, self.data, self.params
        sd = d.sensordata
        ir = sd[self._s_ir] + self._rng.normal(0.0, IR_NOISE, 2)
        ir = np.where(sd[self._s_ir] < 0.0, -1.0, ir)
        prox = mapping.proximity(ir, p)
        inputs = self.inputs
        if self.ir_drives_inputs:
            inputs[0:2] = 2.0 * prox - 1.0
        motors = np.asarray(self._controller.step(inputs), dtype=float)
        self._motors = motors

        # Legs: slew-limited targets; extension follows the potentiometers.
        pots = sd[self._s_pot]
        cmd = mapping.leg_target(motors[list(mapping.LEG_NEURON)], p)
        dt = 1.0 / self.control_hz
        tgt = self._leg_tgt + np.clip(cmd - self._leg_tgt, -mapping.LEG_SLEW * dt,
                                      mapping.LEG_SLEW * dt)
        rising = tgt > self._leg_tgt
        if rising.any():
            acc = sd[self._s_acc]
            norm = math.sqrt(float(acc @ acc)) or 1.0
            upright = acc[2] / norm > math.cos(mapping.UPRIGHT_TOLERANCE)
            folded = pots < mapping.RETRACT_TOLERANCE
            hold = rising & folded & (not upright)
            tgt = np.where(rising, np.minimum(tgt, pots + mapping.LEG_EXTEND_LEAD), tgt)
            tgt = np.where(hold, self._leg_tgt, tgt)
        self._leg_tgt = tgt
        ctrl = d.ctrl
        ctrl[self._a_leg] = tgt
        ctrl[self._a_lid] = mapping.lid_target(motors[mapping.LID_NEURON], p)
        brake = self._front if inputs[2] > 0.5 else None
        drive, damp = mapping.wheel_controls(motors[list(mapping.WHEEL_NEURON)], p, brake)
        ctrl[self._a_drive] = drive
        ctrl[self._a_damp] = damp

        mujoco.mj_step(m, d, nstep=self.substeps)

        warnings = self._warning_count()
        if warnings != self._warnings or not np.isfinite(d.qacc).all():
            self._warnings = warnings
            raise SimulationDiverged(f"simulation diverged at t = {d.time:.3f} s "
                                     f"({warnings} MuJoCo warnings)")
        if d.ncon:
            geoms = d.contact.geom[: d.ncon]
            touching = np.zeros(m.ngeom, dtype=bool)
            touching[geoms[self._wall_geom[geoms].any(axis=1)].ravel()] = True
            touching &= self._wall_geom
            self._wall_contacts += int(np.count_nonzero(touching & ~self._walls_touching))
            self._walls_touching = touching
        elif self._walls_touching.any():
            self._walls_touching[:] = False

        if self.record:
            q = d.qpos
            yaw = math.atan2(2.0 * (q[3] * q[6] + q[4] * q[5]), 1.0 - 2.0 * (q[5] ** 2 + q[6] ** 2))
            out = getattr(self._controller, "output", None)
            act = (np.asarray(out) if out is not None
                   else np.fromiter(self._controller.activity.values(), float))
            self.trace.append(time=d.time, inputs=inputs, motors=motors,
                              pose=(q[0], q[1], yaw), ir_distance=ir, proximity=prox,
                              leg_angle=sd[self._s_pot], lid_angle=sd[self._s_lid],
                              activity=act)
        return motors

    def run(self, seconds: float) -> None:
        """Run for ``seconds`` of simulated time (whole control periods)."""
        for _ in range(max(0, round(seconds * self.control_hz))):
            self.step()

    @property
    def motors(self) -> np.ndarray:
        """Motor neuron outputs M1..M7 of the last control period."""
        return self._motors.copy()
