"""Closed-loop simulation: MuJoCo physics at its own step, the neural controller at
``neuro.CONTROL_HZ``, joined by :mod:`robot.mapping`.

One :meth:`Simulation.step` is one control period: read the sensors, update the controller,
map its motor neurons onto the actuators, then advance the physics by
``round(1 / (CONTROL_HZ * timestep))`` steps in one ``mj_step`` call.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

import neuro
import neuro.learning
from neuro import damage_detector
from robot import damage as dmg
from robot import mapping, period
from robot import trace as tr
from robot.arenas import WALL_BIT, ArenaConfig
from robot.model import (
    LEG_NAMES,
    START_CLEARANCE,
    RobotParams,
    build_spec,
    closed_com_depth,
    ground_plane,
    wheel_grounds,
    with_mechanics,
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
IR_ARENAS = ("corner", "obstacles", "room")
"""Arenas whose walls the IR sensors see: there they drive I1 and I2 unless told otherwise
(``Simulation(ir_drives_inputs=False)``)."""
CONTROLLER_WARMUP_STEPS = 5
#: IR noise samples drawn at a time. Block ``b`` of a run comes from the generator seeded with
#: ``(seed, b)``, so the noise of any control period follows from the seed and the period's
#: index alone, and a restored run draws the same noise as the original.
NOISE_BLOCK = 1024
#: The MuJoCo state a trace row keeps: everything ``mj_step`` integrates from.
STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION
#: The robot's part of it, which another arena's model shares: without the mocap bodies (the
#: friction wheels' ground planes of robot.model.WheelGrounds, laid anew before every step).
ROBOT_STATE_SPEC = STATE_SPEC & ~(
    mujoco.mjtState.mjSTATE_MOCAP_POS | mujoco.mjtState.mjSTATE_MOCAP_QUAT
)


class SimulationDiverged(RuntimeError):
    """The physics state became non-finite or MuJoCo raised a warning."""


class ModelError(ValueError):
    """The robot model cannot be built: a mesh file of ``static_models/`` is missing or
    unreadable, or MuJoCo refuses the model."""


def _missing_meshes(spec: mujoco.MjSpec) -> list[str]:
    """The mesh files of ``spec`` that are neither in its assets nor in its mesh folder, in
    the spec's order."""
    folder, assets = Path(spec.meshdir), spec.assets
    return [m.file for m in spec.meshes if m.file not in assets and not (folder / m.file).is_file()]


class Simulation(period.PeriodState):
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
        record: keep a :class:`~robot.Trace` in :attr:`trace`.
        mechanics: ``"lab"`` (the tuned model, default) or ``"paper"`` (the paper's legs and
            free wheels), see :data:`robot.model.MECHANICS`; applied on top of ``params``.
        network: the controller as every ``network=`` takes it: a ``neuro.Controller``, a
            path to a network file or its TOML text (``neuro.as_controller``); give it or
            ``controller``, not both.
        ir_drives_inputs: the IR sensors drive I1 and I2 at every step (see
            :attr:`ir_drives_inputs`); ``None`` (default): in the arenas with walls to sense
            (:data:`IR_ARENAS`: corner, obstacles, room), not on the open floor or the ramp,
            where the inputs are the user's to set.

    Defaults kept on purpose: :meth:`reset` clears the trace (a fresh run; the lab's Reset
    keeps the recorded rows because the page shows them), and the IR noise is seeded
    (``seed=0``), so two simulations built alike run alike.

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
        controller: neuro.ControllerLike | None = None,
        start: str = "transformed",
        pose: tuple[float, float, float] | None = None,
        seed: int = 0,
        params: RobotParams | None = None,
        arena_config: ArenaConfig | None = None,
        record: bool = True,
        mechanics: str = "lab",
        *,
        network: Any = None,
        ir_drives_inputs: bool | None = None,
    ) -> None:
        if start not in STARTS:
            raise ValueError(f"start must be one of {STARTS}, not {start!r}")
        self.mechanics = mechanics
        self.params = with_mechanics(params or RobotParams(), mechanics)
        self.arena = arena
        self.wheels = wheels
        self.arena_config = arena_config or ArenaConfig()
        self.spec, default_pose = build_spec(self.params, wheels, arena, self.arena_config)
        try:
            self.model = self.spec.compile()
        except ValueError as exc:
            missing = _missing_meshes(self.spec)
            if missing:  # named by us: which file MuJoCo reports first is its own affair
                detail = f"missing {', '.join(missing)} in {self.spec.meshdir}"
            else:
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
        if network is not None:
            if controller is not None:
                raise ValueError("give controller= or network=, not both")
            controller = neuro.as_controller(network, "network")
        self._controller = neuro.Controller() if controller is None else controller
        if ir_drives_inputs is None:
            ir_drives_inputs = arena in IR_ARENAS
        self.ir_drives_inputs = bool(ir_drives_inputs)
        self._index_model()
        self._body = dmg.Body(self)
        self.fingerprint = _fingerprint(self.spec, self.model)
        self.trace = self._new_trace()
        self.reset()

    @classmethod
    def from_trace(cls, trace: tr.Trace, *, record: bool = True) -> Simulation:
        """A simulation of the run ``trace`` recorded, built from its metadata (arena and its
        config, wheels, mechanics, robot parameters, start, seed, controller), ready for
        :meth:`restore`. The controller is the recorded network file when the metadata has it
        (every network does), else a fresh one of the recorded kind (a Braitenberg baseline
        with its recorded gain and bias).

        Raises:
            ValueError: the trace has no metadata (a CSV), or names an arena, wheel model,
                mechanics, robot parameter or controller this version does not have.
        """
        meta = trace.meta
        keys = ("arena", "wheels", "robot", "arena_config", "start", "start_pose", "seed")
        missing = [k for k in keys if k not in meta]
        if missing:
            raise ValueError(
                "the trace does not say what run it is (no "
                f"{', '.join(missing)} in its metadata; a CSV keeps only the table)"
            )
        ctrl = meta.get("controller") or {}
        try:
            fields: dict[str, Any] = {
                k: tuple(v) if isinstance(v, list) else v for k, v in meta["robot"].items()
            }
            params = RobotParams(**fields)
            arena_config = ArenaConfig(**meta["arena_config"])
            controller: neuro.ControllerLike
            if ctrl.get("network_toml"):
                controller = neuro.files.loads(ctrl["network_toml"], "the trace's network")
            elif ctrl.get("kind") == "braitenberg":
                controller = neuro.Braitenberg(**ctrl.get("options", {}))
            else:
                controller = neuro.make_controller(ctrl.get("kind", "network"))
            return cls(
                arena=meta["arena"],
                wheels=meta["wheels"],
                controller=controller,
                start=meta["start"],
                pose=(
                    float(meta["start_pose"][0]),
                    float(meta["start_pose"][1]),
                    float(meta["start_pose"][2]),
                ),
                seed=int(meta["seed"]),
                params=params,
                arena_config=arena_config,
                record=record,
                mechanics=meta.get("mechanics", "lab"),
            )
        except ModelError:
            raise
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(
                f"the trace's run cannot be rebuilt by this version ({' '.join(str(exc).split())})"
            ) from None

    # ------------------------------------------------------------------ setup
    def _index_model(self) -> None:
        m = self.model

        def sensor(name: str) -> slice:
            s = m.sensor(name)
            return slice(int(s.adr[0]), int(s.adr[0] + s.dim[0]))

        self._s_ir = slice(sensor("ir_left").start, sensor("ir_right").stop)
        self._i_ir = self._s_ir.start
        self._s_acc = sensor("accelerometer")
        self._s_gyro = sensor("gyro")
        self._tilt_alpha = 1.0 / (1.0 + mapping.TILT_FILTER_S * self.control_hz)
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
        # Every command of a period, written to ``ctrl`` at once.
        self._a_cmd = np.array([*self._a_leg, self._a_lid, *self._a_drive, *self._a_damp])
        self._q_leg = np.array([m.jnt_qposadr[m.joint(f"leg_{n}").id] for n in LEG_NAMES])
        self._q_lid = int(m.jnt_qposadr[m.joint("body_hinge").id])
        self._wall_geom = (m.geom_bodyid == 0) & ((m.geom_contype & WALL_BIT) != 0)
        self._has_walls = bool(self._wall_geom.any())
        self._wall_ids = np.flatnonzero(self._wall_geom)
        self._grounds = wheel_grounds(m, self.arena, self.wheels, self.arena_config, self.params)
        self.com_depth = closed_com_depth(m)
        self.opening_tilt = mapping.opening_tilt(self.com_depth, self.params.shell_radius)
        # Trace columns of the sensors, in the model's leg order (rear, left, right).
        legs = [f"leg_{tr.MOTORS[k]}_rad" for k in mapping.LEG_NEURON]
        wheels = [f"wheel_{tr.MOTORS[k]}_rad_s" for k in mapping.WHEEL_NEURON]
        self._sensor_columns = ["ir_left_m", "ir_right_m", "ir_left_p", "ir_right_p", *legs,
                                "lid_M7_rad", "tilt_rad", *wheels]  # fmt: skip
        self._mj_state_size = mujoco.mj_stateSize(m, STATE_SPEC)
        self._wall_list = self._wall_ids.tolist()
        self._no_walls = [0.0] * len(self._wall_list)
        # Where the damage state starts in a row's state (see _state_layout).
        self._state_body = self._mj_state_size + m.nsensordata + 6 + len(self._wall_list)
        # State of a row: MuJoCo's, the sensor readings, the noise index, walls touched.
        self._state_layout = {
            "mujoco": self._mj_state_size,
            "sensordata": m.nsensordata,
            "noise_index": 1,
            "accel_filter": 3,
            "rest_s": 1,
            "righting": 1,
            "walls_touching": len(self._wall_ids),
            "damage": dmg.STATE_SIZE,
        }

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
    def controller(self) -> neuro.ControllerLike:
        return self._controller

    @controller.setter
    def controller(self, ctrl: neuro.ControllerLike) -> None:
        """Swap the controller (its state is reset; the trace starts afresh)."""
        self._controller = ctrl
        ctrl.reset()
        self._warm_up()
        self._clear_trace()

    def _new_trace(self) -> tr.Trace:
        names = getattr(self._controller, "neurons", None)
        if names is None:
            names = tuple(self._controller.activity)
        neurons = tr.neuron_columns(names)
        trace = tr.Trace(neurons, sum(self._state_layout.values()), self.metadata())
        self._row_index = np.array([trace.index[n] for n in (*tr.INPUTS, *neurons)], dtype=int)
        names = tuple(names)
        self._ctrl_order = np.array([names.index(n) for n in (*tr.INPUTS, *neurons)], dtype=int)
        first = trace.index["I1"]
        self._col_inputs = slice(first, first + 5)
        first = trace.index[neurons[0]]
        self._col_neurons = slice(first, first + len(neurons))
        self._col_auto = trace.index["autonomous"]
        s0 = trace.index["ir_left_m"]
        self._col_ir = slice(s0, s0 + 4)
        self._col_legs = np.array([trace.index[c] for c in self._sensor_columns[4:7]])
        self._col_lid = trace.index["lid_M7_rad"]
        self._col_tilt = trace.index["tilt_rad"]
        w0 = trace.index[self._sensor_columns[9]]
        self._col_wheels = slice(w0, w0 + 3)
        # _record writes the sensor columns onwards in one go, in the trace's column order.
        tail = ("ir_left_m", "ir_right_m", "ir_left_p", "ir_right_p",
                *(c for c in tr.SENSORS if c.startswith("leg_")), "lid_M7_rad", "tilt_rad",
                *(c for c in tr.SENSORS if c.startswith("wheel_")), *tr.DAMAGE, *tr.DETECT,
                *tr.LEARNED, "wall_contacts")  # fmt: skip
        assert trace.columns[s0:] == tail, "robot.trace's columns after the inputs moved"
        self._leg_order = [self._sensor_columns[4:7].index(c) for c in tail[4:7]]
        self._wheel_order = [self._sensor_columns[9:12].index(c) for c in tail[9:12]]
        d0 = trace.index[tr.DAMAGE[0]]
        self._col_damage = slice(d0, d0 + 2 * len(tr.PARTS) + len(tr.LEARNED))
        # A new trace starts with the damages in force (a reset keeps a broken part broken).
        body = getattr(self, "_body", None)
        trace.meta["damage"] = [] if body is None else [
            dmg.event(dataclasses.replace(d, row=0)) for d in body.active.values()
        ]  # fmt: skip
        return trace

    def _clear_trace(self) -> None:
        self.trace = self._new_trace()

    def _warm_up(self) -> None:
        for _ in range(CONTROLLER_WARMUP_STEPS):
            self._motors = np.asarray(self._controller.step(self.inputs), dtype=float)

    def reset(self) -> None:
        """Back to the start pose and posture, controller reset, trace cleared."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self.inputs = list(DEFAULT_INPUTS[self.start])
        self._set_posture(self.start_pose)
        self._controller.reset()
        self._motors = np.zeros(7)
        self._warm_up()
        self._clear_trace()
        self._wall_contacts = 0
        self._walls_touching: set[int] = set()
        self._noise_index = 0
        # The filtered accelerometer starts at the reading of a robot at rest, upright.
        self._acc_filter = [0.0, 0.0, -float(self.model.opt.gravity[2])]
        self._tilt = 0.0
        self._rest_s = 0.0  # rest is sensed, never assumed
        self._righting = False
        self._noise_block = -1
        self._noise_buf: list[list[float]] = []
        self._body.detector.reset()
        self._warnings = self._warning_count()

    def _set_posture(self, pose: Sequence[float]) -> None:
        m, d, p = self.model, self.data, self.params
        transformed = self.start == "transformed"
        legs = np.full(3, p.leg_stance_angle if transformed else 0.0)
        lid = p.lid_open_angle if transformed else 0.0
        d.qpos[self._q_leg] = legs
        d.qpos[self._q_lid] = lid
        self._place(pose, transformed)
        self._leg_tgt = legs.copy()
        d.ctrl[:] = 0.0
        d.ctrl[self._a_leg] = legs
        d.ctrl[self._a_lid] = lid
        mujoco.mj_forward(m, d)

    def _place(self, pose: Sequence[float], standing: bool) -> None:
        """The body at rest at ``pose`` (x, y, yaw), :data:`START_CLEARANCE` above the ground
        along its normal: a standing robot with its axis on the normal (on its three wheels
        on a slope), the closed sphere upright (it then rolls to its rest on the slope)."""
        d, p = self.data, self.params
        x, y, yaw = (float(v) for v in pose)
        h, slope = ground_plane(self.arena, x, y, math.inf, self.arena_config)
        normal = (math.sin(slope), 0.0, math.cos(slope))
        lift = (p.stance_height if standing else p.shell_radius) + START_CLEARANCE
        d.qpos[0:3] = [x + lift * normal[0], y, h + lift * normal[2]]
        upright = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
        if standing and slope:
            on_slope = np.array([math.cos(slope / 2), 0.0, math.sin(slope / 2), 0.0])
            mujoco.mju_mulQuat(upright, on_slope, upright.copy())
        d.qpos[3:7] = upright
        d.qvel[:] = 0.0

    def set_pose(self, x: float, y: float, yaw: float) -> None:
        """Move the robot to (x, y, yaw) at rest, keeping its posture."""
        self._place((x, y, yaw), self.mode != "dormant")
        mujoco.mj_forward(self.model, self.data)

    # ---------------------------------------------------------------- queries
    def _warning_count(self) -> int:
        # A view into the MjData (cached: building it costs more than summing it).
        if getattr(self, "_warning_data", None) is not self.data:
            self._warning_data = self.data
            self._warning_numbers = self.data.warning.number
        return int(self._warning_numbers.sum())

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
    def walls_touching(self) -> frozenset[int]:
        """The wall and obstacle geoms a robot part touches now (those :attr:`wall_contacts`
        counts the arrivals of)."""
        return frozenset(self._walls_touching)

    @property
    def mode(self) -> str:
        """ "dormant", "transforming", "wheeled", "legged" or "tipped", from the
        potentiometers and the sensed tilt (see :mod:`robot.mapping`)."""
        sd = self.data.sensordata
        return mapping.mode(sd[self._s_pot].tolist(), float(sd[self._s_lid]),
                            bool(self._inputs[2] > 0.5), self._tilt, self.params,
                            self._righting)  # fmt: skip

    @property
    def note(self) -> str:
        """One sentence on why the robot does not do what its inputs ask, or "": it is
        righting itself after a tip, or it stays closed because it rests on a slope steeper
        than it can open on, or it waits to come to rest before opening."""
        sd = self.data.sensordata
        closed = float(sd[self._s_pot].max()) < mapping.RETRACT_TOLERANCE
        if self._righting:
            return "tipped over: wheels braked, closing to roll upright and open again"
        if not closed or self._inputs[3] >= 0.5:
            return ""
        gyro = sd[self._s_gyro]
        resting = float((gyro * gyro).sum()) < mapping.REST_RATE**2
        if resting and self._tilt > self.opening_tilt:
            deg = math.degrees
            slope = mapping.slope_at_rest(self._tilt, self.com_depth, self.params.shell_radius)
            return (
                f"stays closed: it rests {deg(self._tilt):.0f} deg tilted, as on a slope of "
                f"about {deg(slope):.1f} deg; it opens on slopes up to "
                f"{deg(mapping.MAX_OPENING_SLOPE):.1f} deg (resting tilt "
                f"{deg(self.opening_tilt):.1f} deg)"
            )
        if self._rest_s >= mapping.REST_HOLD_S:
            return ""
        return "waits to come to rest before opening"

    @property
    def sensors(self) -> dict[str, Any]:
        """Current sensor readings, without the IR noise the controller sees: IR distances
        (m, -1 = no hit) and proximities (left, right), accelerometer (m/s^2, body frame), gyro
        (rad/s, body frame), the sensed tilt (rad, filtered accelerometer),
        leg angles (rad; rear, left, right), lid angle (rad), wheel speeds (rad/s)."""
        sd = self.data.sensordata
        ir = sd[self._s_ir].copy()
        return {
            "ir_distance": ir,
            "proximity": mapping.proximity(ir, self.params),
            "accelerometer": sd[self._s_acc].copy(),
            "gyro": sd[self._s_gyro].copy(),
            "tilt": self._tilt,
            "leg_angles": sd[self._s_pot].copy(),
            "lid_angle": float(sd[self._s_lid]),
            "wheel_speeds": sd[self._s_wheel].copy(),
        }

    # ------------------------------------------------------------------- loop
    def _noise(self) -> tuple[float, float]:
        block, i = divmod(self._noise_index, NOISE_BLOCK)
        if block != self._noise_block:
            rng = np.random.default_rng((self.seed, block))
            self._noise_buf = rng.normal(0.0, IR_NOISE, (NOISE_BLOCK, 2)).tolist()
            self._noise_block = block
        self._noise_index += 1
        n = self._noise_buf[i]
        return n[0], n[1]

    def step(self) -> np.ndarray:
        """One control period. Returns the motor neuron outputs M1..M7 used in it."""
        motors = period.step(self, STATE_SPEC)  # compiled where it applies (robot.kernels)
        if motors is None:
            raise SimulationDiverged(
                f"simulation diverged at t = {self.data.time:.3f} s ({self._warnings} MuJoCo "
                "warnings)"
            )
        return motors

    def _record(self, s: list[float], ir_l: float, ir_r: float, prox_l: float,
                prox_r: float) -> None:  # fmt: skip
        """Append the period's trace row and its state. ``s``: the sensor readings after the
        physics as floats. The row is written in three assignments (the pose, the controller's
        neurons, the sensors onwards): per-column writes cost more than the values."""
        d = self.data
        row, state = self.trace._append()
        x, y, z, qw, qx, qy, qz = d.qpos[:7].tolist()
        legs = s[self._s_pot]
        lid = s[self._i_lid]
        mode = mapping.mode(legs, lid, bool(self._inputs[2] > 0.5), self._tilt, self.params,
                            self._righting)  # fmt: skip
        row[:9] = (
            0.0,  # run
            d.time,
            tr.MODES.index(mode),
            x,
            y,
            z,
            math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz)),
            math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy)),
            math.asin(max(-1.0, min(1.0, 2.0 * (qw * qy - qz * qx)))),
        )
        out = getattr(self._controller, "output", None)
        if out is None:
            out = list(self._controller.activity.values())
        row[self._row_index] = np.asarray(out)[self._ctrl_order]
        row[self._col_auto] = 1.0 if self.ir_drives_inputs else 0.0
        body = self._body
        lrn = body.learner
        wheels = s[self._s_wheel]
        row[self._col_ir.start :] = (
            ir_l if ir_l >= 0.0 else math.nan,
            ir_r if ir_r >= 0.0 else math.nan,
            prox_l,
            prox_r,
            *[legs[k] for k in self._leg_order],
            lid,
            self._tilt,
            *[wheels[k] for k in self._wheel_order],
            *body.flags,
            *body.detector.outputs,
            *lrn.values,
            self._wall_contacts,
        )
        self._get_state(state, s)

    # ---------------------------------------------------------- state, restore
    def _get_state(self, out: np.ndarray, sensordata: list[float]) -> None:
        """A row's state (:attr:`_state_layout`) into ``out``."""
        k = self._mj_state_size
        mujoco.mj_getState(self.model, self.data, out[:k], STATE_SPEC)
        touching = self._walls_touching
        walls = (
            [1.0 if g in touching else 0.0 for g in self._wall_list] if touching else self._no_walls
        )
        body = self._state_body
        out[k:body] = (*sensordata, self._noise_index, *self._acc_filter, self._rest_s,
                       1.0 if self._righting else 0.0, *walls)  # fmt: skip
        self._body.write_state(out[body:])

    def metadata(self) -> dict[str, Any]:
        """What this run is, for a trace's :attr:`~robot.Trace.meta`: package version, model
        fingerprint, wheels, arena and its config, robot parameters, start, seed, and the
        controller with every synapse and bias."""
        ctrl = self._controller
        network = getattr(ctrl, "network", None)
        biases = {}
        if network is not None:
            biases = {
                name: float(b)
                for name, b in zip(network.names, network.bias.tolist(), strict=True)
                if b != 0.0
            }
        return {
            "package": _version(),
            "model": {
                "fingerprint": self.fingerprint,
                "state_layout": dict(self._state_layout),
                "timestep_s": float(self.model.opt.timestep),
                "substeps": self.substeps,
            },
            "wheels": self.wheels,
            "mechanics": self.mechanics,
            "arena": self.arena,
            "arena_config": dataclasses.asdict(self.arena_config),
            "robot": dataclasses.asdict(self.params),
            "start": self.start,
            "start_pose": [float(v) for v in self.start_pose],
            "seed": int(self.seed),
            "control_hz": self.control_hz,
            "controller": {
                "kind": str(getattr(ctrl, "kind", type(ctrl).__name__)),
                "name": str(getattr(ctrl, "name", type(ctrl).__name__)),
                "neurons": list(getattr(ctrl, "neurons", ())),
                "synapses": [[s, t, float(w)] for s, t, w in getattr(ctrl, "connections", ())],
                "biases": biases,
                # A baseline's own parameters (neuro.Braitenberg: gain and bias).
                "options": (
                    {"gain": float(ctrl.gain), "bias": float(ctrl.bias)}
                    if isinstance(ctrl, neuro.Braitenberg)
                    else {}
                ),
                # The whole network as a file neuro.load reads (neuro.Controller only).
                "network_toml": (
                    neuro.files.dumps(ctrl) if isinstance(ctrl, neuro.Controller) else None
                ),
            },
            "inputs": list(neuro.INPUTS),
        }

    def restore(self, trace: tr.Trace, row: int) -> None:
        """Put the simulation exactly where it was at ``row`` of ``trace`` (negative counts
        from the end) and make :attr:`trace` the rows up to and including it. Stepping on
        with the inputs the trace had reproduces its later rows; other inputs branch the run.
        The simulation takes the trace's seed (:attr:`seed`), so the IR noise goes on as
        recorded.

        Raises:
            ValueError: the trace has no state, or was recorded on another model (arena,
                wheels, robot parameters) or with a controller of other neurons.
        """
        n = len(trace)
        if not -n <= row < n:
            raise ValueError(f"row {row} is outside the trace's {n} rows")
        row %= n
        model = trace.meta.get("model", {})
        if trace.state_size == 0 or "fingerprint" not in model:
            raise ValueError("this trace has no simulation state (a CSV keeps only the table)")
        if model["fingerprint"] != self.fingerprint or model.get("state_layout") != dict(
            self._state_layout
        ):
            raise ValueError(
                f"the trace was recorded on another model (arena {trace.meta.get('arena')!r}, "
                f"wheels {trace.meta.get('wheels')!r}); this simulation is arena "
                f"{self.arena!r}, wheels {self.wheels!r}"
            )
        values = trace._data[row]
        names = tuple(getattr(self._controller, "neurons", ()) or self._controller.activity)
        have = {c for c in trace.neurons if not math.isnan(values[trace.index[c]])}
        want = set(tr.neuron_columns(names))
        if have != want:
            raise ValueError(
                "the trace's controller has other neurons than this one "
                f"({len(have)} against {len(want)}: {', '.join(sorted(have ^ want)[:5])} ...)"
            )
        # The IR noise of every later period follows from the seed: a run continues as it
        # was recorded only with the seed it was recorded with.
        self.seed = int(trace.meta.get("seed", self.seed))
        self._noise_block = -1
        m, d = self.model, self.data
        state = trace._state[row]
        k = self._mj_state_size
        mujoco.mj_setState(m, d, state[:k], STATE_SPEC)
        mujoco.mj_forward(m, d)
        # mj_step integrates from the state alone; the sensor readings the next period starts
        # from were taken one physics step earlier, so they come from the row, not mj_forward.
        mujoco.mj_setState(m, d, state[:k], STATE_SPEC)
        d.sensordata[:] = state[k : k + m.nsensordata]
        k += m.nsensordata
        self._noise_index = int(state[k])
        self._acc_filter = state[k + 1 : k + 4].tolist()
        self._tilt = mapping.tilt_one(*self._acc_filter)
        self._rest_s = float(state[k + 4])
        self._righting = bool(state[k + 5])
        walls = state[k + 6 : k + 6 + len(self._wall_ids)]
        self._walls_touching = {int(g) for g, on in zip(self._wall_ids, walls, strict=True) if on}
        body = self._body
        body.set_state(state[k + 6 + len(self._wall_ids) :])
        seen = [values[trace.index[c]] for c in ("ir_left_m", "ir_right_m")]
        left, right = (-1.0 if math.isnan(v) else float(v) for v in seen)
        self._ir_seen = (left, right)
        events = [e for e in trace.meta.get("damage", []) if int(e["row"]) <= row]
        body.active = body.events_at(events, row)
        body._set_model()
        self._wall_contacts = int(values[trace.index["wall_contacts"]])
        self._controller.set_state([values[trace.index[c]] for c in names])
        self._inputs = np.array([values[trace.index[c]] for c in tr.INPUTS])
        self.ir_drives_inputs = bool(values[trace.index["autonomous"]])
        self._motors = np.array([values[trace.index[c]] for c in tr.MOTORS])
        self._leg_tgt = d.ctrl[self._a_leg].copy()
        self._warnings = self._warning_count()
        if trace is self.trace:
            trace.truncate(row + 1)
        else:
            kept = trace.copy(0, row + 1)
            fresh = self._new_trace()
            if kept.columns == fresh.columns:
                fresh.extend(kept)
            self.trace = fresh
        self.trace.meta["damage"] = events

    def take_state(self, other: Simulation) -> bool:
        """Put the robot where it is in ``other``, the same robot in another arena (a rebuilt
        arena keeps the robot's state): its MuJoCo state, sensor filters, noise position,
        inputs and motor commands; the controller is left as it is. Returns False, changing
        nothing, when ``other`` is another robot (another wheel model or mechanics)."""
        m, d = self.model, self.data
        size = mujoco.mj_stateSize(m, ROBOT_STATE_SPEC)
        if (
            other.params != self.params
            or other.wheels != self.wheels
            or mujoco.mj_stateSize(other.model, ROBOT_STATE_SPEC) != size
            or (other.model.nq, other.model.nv, other.model.nu) != (m.nq, m.nv, m.nu)
        ):
            return False
        state = np.empty(size)
        mujoco.mj_getState(other.model, other.data, state, ROBOT_STATE_SPEC)
        mujoco.mj_setState(m, d, state, ROBOT_STATE_SPEC)
        mujoco.mj_forward(m, d)
        self._noise_index = other._noise_index
        self._acc_filter = list(other._acc_filter)
        self._tilt = other._tilt
        self._rest_s = other._rest_s
        self._righting = other._righting
        self._inputs = other._inputs.copy()
        self.ir_drives_inputs = other.ir_drives_inputs
        self._motors = other._motors.copy()
        self._leg_tgt = other._leg_tgt.copy()
        self._wall_contacts = other._wall_contacts
        self._walls_touching = set()
        self._warnings = self._warning_count()
        self._body.detector.set_state(other._body.detector.get_state())
        return True

    def take_damage(self, other: Simulation) -> None:
        """Give this robot the damages of ``other`` (a rebuilt arena's robot is the same
        robot, broken where it was), its learner's settings and learned weights; recorded in
        this trace as damages from its next row."""
        for d in other._body.active.values():
            event = dmg.Damage(len(self.trace), d.part, d.kind, d.amount, d.value)
            self._body.apply(event)
            self.trace.meta.setdefault("damage", []).append(dmg.event(event))
        self._body.learner.set_state(other._body.learner.get_state())
        self._body.learner.rate = other._body.learner.rate
        self.trace.meta["learning"] = self._body.learning_meta()

    def run(self, seconds: float) -> None:
        """Run for ``seconds`` of simulated time (whole control periods, at least one).

        Raises:
            ValueError: ``seconds`` is not a finite number > 0 (a negative time would
                silently run nothing).
        """
        try:
            value = float(seconds)
        except (TypeError, ValueError):
            raise ValueError(f"seconds must be a number > 0, got {seconds!r:.40}") from None
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"seconds must be a finite number > 0, got {seconds!r:.40}")
        for _ in range(max(1, round(value * self.control_hz))):
            self.step()

    def __repr__(self) -> str:
        x, y, yaw = self.pose
        return (
            f"<Simulation arena={self.arena!r} wheels={self.wheels!r} "
            f"mechanics={self.mechanics!r} controller={self._controller.name!r} "
            f"t={self.time:.2f} s pose=({x:.3f} m, {y:.3f} m, {math.degrees(yaw):.1f} deg) "
            f"mode={self.mode!r} ir_drives_inputs={self.ir_drives_inputs} "
            f"trace={len(self.trace) if self.record else 'off'} rows>"
        )

    @property
    def motors(self) -> np.ndarray:
        """Motor neuron outputs M1..M7 of the last control period (with the learned
        synapses of :meth:`set_learning`)."""
        return self._motors.copy()

    # ----------------------------------------------------- damage, learning
    def damage(self, part: str, kind: str, amount: float | None = None) -> None:
        """Break ``part`` (M1..M7, IR1, IR2) from the next period on: ``kind`` ``"dead"``,
        ``"jammed"``, ``"weak"`` (with ``amount``, the torque fraction left) or ``"stuck"``
        (see :mod:`robot.damage`). A new damage of a damaged part replaces the old one.

        Raises:
            ValueError: an unknown part or kind, or one that cannot apply to that part (a
                stuck motor, a jammed sensor), or a bad amount; the message names the valid ones.
        """
        part, kind, amount = dmg.check(part, kind, amount)
        value = None
        if kind == "stuck":
            # The reading the controller saw last (the noise-free one before the first period).
            seen = getattr(self, "_ir_seen", None)
            if seen is None:
                seen = tuple(self.data.sensordata[self._s_ir].tolist())
            value = float(seen[0 if part == "IR1" else 1])
        event = dmg.Damage(len(self.trace), part, kind, amount, value)
        self._body.apply(event)
        self.trace.meta.setdefault("damage", []).append(dmg.event(event))

    def repair(self, part: str | None = None) -> None:
        """Repair ``part``, or every part when None: the model is the healthy one again."""
        if part is not None and part not in dmg.PARTS:
            raise ValueError(f"unknown part {part!r:.20}; choose from {', '.join(dmg.PARTS)}")
        for p in [part] if part is not None else list(self._body.active):
            if p in self._body.active:
                event = dmg.Damage(len(self.trace), p, "repair")
                self._body.apply(event)
                self.trace.meta.setdefault("damage", []).append(dmg.event(event))

    @property
    def damages(self) -> dict[str, tuple[str, float | None]]:
        """The damaged parts: ``{part: (kind, amount)}``."""
        return {p: (d.kind, d.amount) for p, d in self._body.active.items()}

    @property
    def detector(self) -> dict[str, float]:
        """The damage detector's outputs by part (0 healthy .. 1 damaged)."""
        return dict(zip(damage_detector.PARTS, self._body.detector.output.tolist(), strict=True))

    def set_learning(self, on: bool, rate: float | None = None) -> None:
        """Turn the learning of :mod:`neuro.learning` on or off; ``rate`` scales its learning
        rates (1 = the defaults). What was learned stays when learning stops."""
        lrn = self._body.learner
        if rate is not None:
            lrn.rate = neuro.learning.check_rate(rate)
        lrn.on = bool(on)
        self.trace.meta["learning"] = self._body.learning_meta()

    def reset_learning(self) -> None:
        """Forget every learned weight."""
        self._body.learner.reset()
        self.trace.meta["learning"] = self._body.learning_meta()

    @property
    def learning(self) -> neuro.learning.Learner:
        """The learner (its :attr:`~neuro.learning.Learner.weights`, ``on``, ``rate``)."""
        return self._body.learner


@functools.cache
def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("trisphere-lab")
    except PackageNotFoundError:  # pragma: no cover - run from a checkout, not installed
        return "unknown"


def _fingerprint(spec: mujoco.MjSpec, model: mujoco.MjModel) -> str:
    """A short hash of everything that makes a model: its MJCF (without the machine's mesh
    path) and the mesh vertices."""
    xml = re.sub(r'meshdir="[^"]*"', "", spec.to_xml())
    h = hashlib.sha256(xml.encode())
    h.update(np.ascontiguousarray(model.mesh_vert, dtype=np.float32).tobytes())
    return h.hexdigest()[:16]
