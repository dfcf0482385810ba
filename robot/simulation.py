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
DEFAULT_INPUTS = {
    "transformed": (-1.0, -1.0, 0.0, 0.0, 0.0),
    "dormant": (-1.0, -1.0, 0.0, 1.0, 0.0),
}
#: Controller updates run before t = 0 so its outputs have settled on the start inputs.
CONTROLLER_WARMUP_STEPS = 5
#: IR noise samples drawn at a time.
NOISE_BLOCK = 1024


class SimulationDiverged(RuntimeError):
    """The physics state became non-finite or MuJoCo raised a warning."""


class ModelError(ValueError):
    """The robot model cannot be built: a mesh file of ``static_models/`` is missing or
    unreadable, or MuJoCo refuses the model."""


class Trace:
    """Recorded signals, one row per control period.

    Attributes (N rows): ``time`` (N,) s; ``inputs`` (N, 5) I1..I5; ``motors`` (N, 7)
    M1..M7; ``pose`` (N, 3) x, y (m), yaw (rad); ``ir_distance`` (N, 2) left, right (m,
    -1 = nothing in range); ``proximity`` (N, 2); ``leg_angle`` (N, 3) rear, left, right (rad);
    ``lid_angle`` (N,) rad; ``activity`` (N, K) outputs of the neurons named in ``neurons``.
    All are views of one preallocated array that grows by doubling.
    """

    #: Column slices of the fields in the underlying array.
    FIELDS = {
        "time": 0,
        "inputs": slice(1, 6),
        "motors": slice(6, 13),
        "pose": slice(13, 16),
        "ir_distance": slice(16, 18),
        "proximity": slice(18, 20),
        "leg_angle": slice(20, 23),
        "lid_angle": 23,
    }
    _FIXED = 24

    def __init__(self, neurons: Sequence[str] = ()) -> None:
        self.clear(neurons)

    def clear(self, neurons: Sequence[str] = ()) -> None:
        self.neurons = tuple(neurons)
        self._n = 0
        self._arr = np.zeros((256, self._FIXED + len(self.neurons)))

    def _row(self) -> np.ndarray:
        if self._n == len(self._arr):
            self._arr = np.concatenate([self._arr, np.zeros_like(self._arr)])
        row = self._arr[self._n]
        self._n += 1
        return row

    def __len__(self) -> int:
        return self._n

    def __getattr__(self, name: str) -> np.ndarray:
        if name == "activity":
            return self._arr[: self._n, self._FIXED :]
        if name in Trace.FIELDS:
            return self._arr[: self._n, Trace.FIELDS[name]]
        raise AttributeError(name)

    def columns(self) -> list[str]:
        cols = [
            "time",
            *(f"I{i}" for i in range(1, 6)),
            *(f"M{i}" for i in range(1, 8)),
            "x",
            "y",
            "yaw",
            "ir_left",
            "ir_right",
            "prox_left",
            "prox_right",
            *(f"leg_{n}" for n in LEG_NAMES),
            "lid",
        ]
        return cols + [f"act_{n}" for n in self.neurons]

    def to_array(self) -> np.ndarray:
        """All signals as one (N, C) array in the order of :meth:`columns` (a copy)."""
        return self._arr[: self._n].copy()

    def to_csv(self, path: str | None = None) -> str:
        """The trace as CSV text (written to ``path`` if given)."""
        buf = io.StringIO()
        buf.write(",".join(self.columns()) + "\n")
        np.savetxt(buf, self._arr[: self._n], delimiter=",", fmt="%.6g")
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
        try:
            self.model = self.spec.compile()
        except ValueError as exc:
            detail = " ".join(str(exc).removeprefix("Error: ").split())
            raise ModelError(
                f"cannot build the robot model ({detail}); "
                "run `python scripts/make_meshes.py` to regenerate static_models/"
            ) from exc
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
        self._i_ir = self._s_ir.start
        self._s_acc = sensor("accelerometer")
        self._s_pot = slice(
            sensor(f"pot_{LEG_NAMES[0]}").start, sensor(f"pot_{LEG_NAMES[-1]}").stop
        )
        self._s_lid = sensor("pot_body_hinge").start
        self._i_lid = self._s_lid
        self._s_wheel = slice(
            sensor(f"wheel_speed_{LEG_NAMES[0]}").start, sensor(f"wheel_speed_{LEG_NAMES[-1]}").stop
        )
        self._a_leg = [m.actuator(f"leg_{n}").id for n in LEG_NAMES]
        self._a_lid = m.actuator("body_hinge").id
        self._a_drive = [m.actuator(f"wheel_{n}_drive").id for n in LEG_NAMES]
        self._a_damp = [m.actuator(f"wheel_{n}_damp").id for n in LEG_NAMES]
        self._q_leg = np.array([m.jnt_qposadr[m.joint(f"leg_{n}").id] for n in LEG_NAMES])
        self._q_lid = int(m.jnt_qposadr[m.joint("body_hinge").id])
        self._wall_geom = (m.geom_bodyid == 0) & ((m.geom_contype & WALL_BIT) != 0)
        self._has_walls = bool(self._wall_geom.any())
        #: Wheels held by the brake while legged (the front ones; the rear one rolls freely).
        self._brake = [name != "rear" for name in LEG_NAMES]
        self._cos_upright = math.cos(mapping.UPRIGHT_TOLERANCE)

    @property
    def inputs(self) -> np.ndarray:
        """I1..I5, shape (5,): set them by assignment or in place (``sim.inputs[4] = 1``).
        With :attr:`ir_drives_inputs`, I1 and I2 are overwritten from the IR sensors."""
        return self._inputs

    @inputs.setter
    def inputs(self, values: Sequence[float]) -> None:
        arr = np.array(values, dtype=float).reshape(-1)
        if arr.shape != (5,):
            raise ValueError(f"inputs must be five numbers I1..I5, not {values!r}")
        self._inputs = arr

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
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self.inputs = np.array(DEFAULT_INPUTS[self.start], dtype=float)
        self._rng = np.random.default_rng(self.seed)
        self._set_posture(self.start_pose)
        self._controller.reset()
        self._motors = np.zeros(7)
        self._warm_up()
        self._clear_trace()
        self._wall_contacts = 0
        self._walls_touching: set[int] = set()
        self._noise_buf: list[list[float]] = []
        self._noise_i = 0
        self._warnings = self._warning_count()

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
        self._leg_tgt = legs.tolist()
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
        return int(self.data.warning.number.sum())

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
        """ "dormant", "transforming", "wheeled" or "legged", from the potentiometers."""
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
        """Current sensor readings, without the IR noise the controller sees: IR distances
        (m, -1 = no hit) and proximities (left, right), accelerometer (m/s^2, body frame),
        leg angles (rad; rear, left, right), lid angle (rad), wheel speeds (rad/s)."""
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
    def _noise(self) -> tuple[float, float]:
        if self._noise_i >= len(self._noise_buf):
            self._noise_buf = self._rng.normal(0.0, IR_NOISE, (NOISE_BLOCK, 2)).tolist()
            self._noise_i = 0
        n = self._noise_buf[self._noise_i]
        self._noise_i += 1
        return n[0], n[1]

    def step(self) -> np.ndarray:
        """One control period. Returns the motor neuron outputs M1..M7 used in it."""
        # Plain floats for the few signals of one period: numpy's per-call overhead on
        # 2- and 3-element arrays would cost more than the arithmetic.
        m, d, p = self.model, self.data, self.params
        sd = d.sensordata
        raw_l, raw_r = float(sd[self._i_ir]), float(sd[self._i_ir + 1])
        n_l, n_r = self._noise()
        ir_l = raw_l + n_l if raw_l >= 0.0 else -1.0
        ir_r = raw_r + n_r if raw_r >= 0.0 else -1.0
        rng_ir = p.ir_range
        prox_l = 0.0 if ir_l < 0.0 else min(1.0, max(0.0, 1.0 - ir_l / rng_ir))
        prox_r = 0.0 if ir_r < 0.0 else min(1.0, max(0.0, 1.0 - ir_r / rng_ir))
        inputs = self._inputs
        if self.ir_drives_inputs:
            inputs[0] = 2.0 * prox_l - 1.0
            inputs[1] = 2.0 * prox_r - 1.0
        motors = self._controller.step(inputs)
        self._motors = motors
        mo = motors.tolist() if isinstance(motors, np.ndarray) else [float(v) for v in motors]

        # Legs: slew-limited targets; extension follows the potentiometers. An expansion from
        # the closed sphere starts only when the accelerometer says the body is upright.
        ctrl = d.ctrl
        pots = sd[self._s_pot].tolist()
        step_max = mapping.LEG_SLEW / self.control_hz
        tgt = self._leg_tgt
        new_tgt = []
        for k in range(3):
            cmd = mapping.leg_target_scalar(mo[mapping.LEG_NEURON[k]], p)
            old = tgt[k]
            new = old + min(step_max, max(-step_max, cmd - old))
            if new > old:
                new = min(new, pots[k] + mapping.LEG_EXTEND_LEAD)
            new_tgt.append(new)
        lid = mapping.lid_target(mo[mapping.LID_NEURON], p)
        closed = max(pots) < mapping.RETRACT_TOLERANCE
        if closed and (lid > 0.0 or any(n > o for n, o in zip(new_tgt, tgt, strict=True))):
            ax, ay, az = sd[self._s_acc].tolist()
            norm = math.sqrt(ax * ax + ay * ay + az * az) or 1.0
            if az / norm < self._cos_upright:
                new_tgt = [min(n, o) for n, o in zip(new_tgt, tgt, strict=True)]
                lid = 0.0
        for k in range(3):
            tgt[k] = new_tgt[k]
            ctrl[self._a_leg[k]] = new_tgt[k]
        ctrl[self._a_lid] = lid
        legged = inputs[2] > 0.5
        for k in range(3):
            mk = mo[mapping.WHEEL_NEURON[k]]
            if -mapping.WHEEL_DEADBAND < mk < mapping.WHEEL_DEADBAND:
                mk = 0.0
            gain = p.wheel_gain * abs(mk)
            if legged and mk == 0.0 and self._brake[k]:
                gain = p.wheel_brake_gain
            ctrl[self._a_drive[k]] = -gain * mk * mapping.WHEEL_SIGN_LIST[k] * p.wheel_speed_max
            ctrl[self._a_damp[k]] = gain

        mujoco.mj_step(m, d, nstep=self.substeps)

        warnings = int(d.warning.number.sum())
        if warnings != self._warnings or not np.isfinite(d.qacc).all():
            self._warnings = warnings
            raise SimulationDiverged(
                f"simulation diverged at t = {d.time:.3f} s ({warnings} MuJoCo warnings)"
            )
        if self._has_walls:
            ncon = d.ncon
            hit = None
            if ncon:
                geoms = d.contact.geom[:ncon]
                mask = self._wall_geom[geoms]
                if mask.any():
                    hit = set(geoms[mask].tolist())
            if hit:
                self._wall_contacts += len(hit - self._walls_touching)
                self._walls_touching = hit
            elif self._walls_touching:
                self._walls_touching = set()

        if self.record:
            q = d.qpos
            qw, qx, qy, qz = q[3], q[4], q[5], q[6]
            yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
            row = self.trace._row()
            row[0] = d.time
            row[1:6] = inputs
            row[6:13] = mo
            row[13:16] = (q[0], q[1], yaw)
            row[16:20] = (ir_l, ir_r, prox_l, prox_r)
            row[20:23] = pots
            row[23] = sd[self._i_lid]
            out = getattr(self._controller, "output", None)
            row[24:] = out if out is not None else list(self._controller.activity.values())
        return motors

    def run(self, seconds: float) -> None:
        """Run for ``seconds`` of simulated time (whole control periods)."""
        for _ in range(max(0, round(seconds * self.control_hz))):
            self.step()

    @property
    def motors(self) -> np.ndarray:
        """Motor neuron outputs M1..M7 of the last control period."""
        return self._motors.copy()
