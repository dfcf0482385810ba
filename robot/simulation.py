"""Closed-loop simulation: MuJoCo physics at its own step, the neural controller at
``neuro.CONTROL_HZ``, joined by :mod:`robot.mapping`.

One :meth:`Simulation.step` is one control period: read the sensors, update the controller,
map its motor neurons onto the actuators, then advance the physics by
``round(1 / (CONTROL_HZ * timestep))`` steps in one ``mj_step`` call.

:class:`Simulation` is the run as its user sees it; its collaborators do one job each:
:mod:`robot.sim_model` builds the model and finds its addresses, :mod:`robot.closed_loop`
steps the periods and keeps their state, :mod:`robot.posture` puts the robot down,
:mod:`robot.sim_record` writes the trace and :mod:`robot.sim_state` saves and restores a
row's state.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np

import neuro
import neuro.learning
from neuro import damage_detector
from robot import damage as dmg
from robot import mapping, posture
from robot import trace as tr
from robot.arenas import ArenaConfig
from robot.closed_loop import (
    CONTROLLER_WARMUP_STEPS,
    IR_NOISE,
    NOISE_BLOCK,
    ClosedLoop,
    SimulationDiverged,
)
from robot.model import RobotParams, build_spec, closed_com_depth, wheel_grounds, with_mechanics
from robot.sim_model import Addresses, ModelError, compile_model, fingerprint, rebuild
from robot.sim_record import Recorder
from robot.sim_state import ROBOT_STATE_SPEC, STATE_SPEC, RunState

__all__ = [
    "CONTROLLER_WARMUP_STEPS",
    "DEFAULT_INPUTS",
    "IR_ARENAS",
    "IR_NOISE",
    "NOISE_BLOCK",
    "ROBOT_STATE_SPEC",
    "STARTS",
    "STATE_SPEC",
    "ModelError",
    "Simulation",
    "SimulationDiverged",
]

STARTS = ("transformed", "dormant")
#: Inputs at start: free path, wheels, transformed (or dormant), sidestep right.
DEFAULT_INPUTS = {
    "transformed": (-1.0, -1.0, 0.0, 0.0, 0.0),
    "dormant": (-1.0, -1.0, 0.0, 1.0, 0.0),
}
IR_ARENAS = ("corner", "obstacles", "room")
"""Arenas whose walls the IR sensors see: there they drive I1 and I2 unless told otherwise
(``Simulation(ir_drives_inputs=False)``)."""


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
        self.model = compile_model(self.spec)
        self.data = mujoco.MjData(self.model)
        self.start = start
        self.start_pose = tuple(default_pose if pose is None else pose)
        self.seed = seed
        self.control_hz = float(neuro.CONTROL_HZ)
        self.substeps = max(1, round(1.0 / (self.control_hz * self.model.opt.timestep)))
        if network is not None:
            if controller is not None:
                raise ValueError("give controller= or network=, not both")
            controller = neuro.as_controller(network, "network")
        if ir_drives_inputs is None:
            ir_drives_inputs = arena in IR_ARENAS
        m = self.model
        #: Where each sensor, actuator, joint and wall is (:class:`robot.sim_model.Addresses`).
        self.addresses = Addresses(m)
        #: The friction wheels' ground planes (:class:`robot.wheels.WheelGrounds`), or None.
        self.grounds = wheel_grounds(m, arena, wheels, self.arena_config, self.params)
        self.com_depth = closed_com_depth(m)
        self.opening_tilt = mapping.opening_tilt(self.com_depth, self.params.shell_radius)
        self.fingerprint = fingerprint(self.spec, m)
        self._state = RunState(m, self.addresses)
        self._recorder = Recorder(self._state)
        self._loop = ClosedLoop(self, neuro.Controller() if controller is None else controller,
                                self._recorder, ir_drives_inputs=bool(ir_drives_inputs),
                                record=bool(record))  # fmt: skip
        #: The robot's damages, proprioception, damage detector and learner
        #: (:class:`robot.damage.Body`).
        self.body: dmg.Body = self._loop.body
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
        return rebuild(cls, trace, record)

    @property
    def inputs(self) -> np.ndarray:
        """I1..I5, shape (5,): set them by assignment or in place (``sim.inputs[4] = 1``).
        With :attr:`ir_drives_inputs`, I1 and I2 are overwritten from the IR sensors."""
        return self._loop._inputs

    @inputs.setter
    def inputs(self, values: Sequence[float]) -> None:
        arr = np.array(values, dtype=float).reshape(-1)
        if arr.shape != (5,):
            raise ValueError(f"inputs must be five numbers I1..I5, not {values!r}")
        self._loop._inputs = arr

    @property
    def ir_drives_inputs(self) -> bool:
        """The IR sensors drive I1 and I2 at every step (the inputs the user set are kept)."""
        return self._loop.ir_drives_inputs

    @ir_drives_inputs.setter
    def ir_drives_inputs(self, on: bool) -> None:
        self._loop.ir_drives_inputs = on

    @property
    def record(self) -> bool:
        """Each period appends its row to :attr:`trace`."""
        return self._loop.record

    @record.setter
    def record(self, on: bool) -> None:
        self._loop.record = on

    @property
    def trace(self) -> tr.Trace:
        """What the run recorded (:class:`~robot.Trace`), a row a period while :attr:`record`."""
        return self._loop.trace

    @trace.setter
    def trace(self, trace: tr.Trace) -> None:
        self._loop.trace = trace

    @property
    def controller(self) -> neuro.ControllerLike:
        return self._loop._controller

    @controller.setter
    def controller(self, ctrl: neuro.ControllerLike) -> None:
        """Swap the controller (its state is reset; the trace starts afresh)."""
        self._loop._controller = ctrl
        ctrl.reset()
        self._loop.warm_up()
        self.trace = self._recorder.new_trace(self)

    def reset(self) -> None:
        """Back to the start pose and posture, controller reset, trace cleared."""
        mujoco.mj_resetData(self.model, self.data)
        self.inputs = list(DEFAULT_INPUTS[self.start])
        legs = posture.set_posture(self, self.start_pose)
        self._loop.reset(legs)
        self.trace = self._recorder.new_trace(self)

    def set_pose(self, x: float, y: float, yaw: float) -> None:
        """Move the robot to (x, y, yaw) at rest, keeping its posture."""
        posture.place(self, (x, y, yaw), self.mode != "dormant")
        mujoco.mj_forward(self.model, self.data)

    # ---------------------------------------------------------------- queries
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
        return self._loop._wall_contacts

    @property
    def walls_touching(self) -> frozenset[int]:
        """The wall and obstacle geoms a robot part touches now (those :attr:`wall_contacts`
        counts the arrivals of)."""
        return frozenset(self._loop._walls_touching)

    @property
    def mode(self) -> str:
        """ "dormant", "transforming", "wheeled", "legged" or "tipped", from the
        potentiometers and the sensed tilt (see :mod:`robot.mapping`)."""
        return self._loop.mode()

    @property
    def note(self) -> str:
        """One sentence on why the robot does not do what its inputs ask, or "": it is
        righting itself after a tip, or it stays closed because it rests on a slope steeper
        than it can open on, or it waits to come to rest before opening."""
        return self._loop.note(self.com_depth)

    @property
    def sensors(self) -> dict[str, Any]:
        """Current sensor readings, without the IR noise the controller sees: IR distances
        (m, -1 = no hit) and proximities (left, right), accelerometer (m/s^2, body frame), gyro
        (rad/s, body frame), the sensed tilt (rad, filtered accelerometer),
        leg angles (rad; rear, left, right), lid angle (rad), wheel speeds (rad/s)."""
        return self._loop.sensors(self.addresses.s_ir)

    @property
    def closed_loop(self) -> ClosedLoop:
        """The closed loop, with read-only views of its state: ``ir_seen`` (the IR readings
        the controller saw last), ``leg_targets``, ``tilt``, ``rest_s``, ``noise_index``."""
        return self._loop

    # ------------------------------------------------------------------- loop
    def step(self) -> np.ndarray:
        """One control period. Returns the motor neuron outputs M1..M7 used in it."""
        return self._loop.step()

    # ---------------------------------------------------------- state, restore
    def metadata(self) -> dict[str, Any]:
        """What this run is, for a trace's :attr:`~robot.Trace.meta`: package version, model
        fingerprint, wheels, arena and its config, robot parameters, start, seed, and the
        controller with every synapse and bias."""
        return self._recorder.metadata(self)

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
        self._state.restore(self, self._loop, trace, row, lambda: self._recorder.new_trace(self))

    def take_state(self, other: Simulation) -> bool:
        """Put the robot where it is in ``other``, the same robot in another arena (a rebuilt
        arena keeps the robot's state): its MuJoCo state, sensor filters, noise position,
        inputs and motor commands; the controller is left as it is. Returns False, changing
        nothing, when ``other`` is another robot (another wheel model or mechanics)."""
        return self._state.take(self, self._loop, other, other._loop)

    def take_damage(self, other: Simulation) -> None:
        """Give this robot the damages of ``other`` (a rebuilt arena's robot is the same
        robot, broken where it was), its learner's settings and learned weights; recorded in
        this trace as damages from its next row."""
        for d in other.body.active.values():
            self._apply(dmg.Damage(len(self.trace), d.part, d.kind, d.amount, d.value))
        self.body.learner.set_state(other.body.learner.get_state())
        self.body.learner.rate = other.body.learner.rate
        self.trace.meta["learning"] = self.body.learning_meta()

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
            f"mechanics={self.mechanics!r} controller={self.controller.name!r} "
            f"t={self.time:.2f} s pose=({x:.3f} m, {y:.3f} m, {math.degrees(yaw):.1f} deg) "
            f"mode={self.mode!r} ir_drives_inputs={self.ir_drives_inputs} "
            f"trace={len(self.trace) if self.record else 'off'} rows>"
        )

    @property
    def motors(self) -> np.ndarray:
        """Motor neuron outputs M1..M7 of the last control period (with the learned
        synapses of :meth:`set_learning`)."""
        return self._loop._motors.copy()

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
        value = self._loop.ir_reading(0 if part == "IR1" else 1) if kind == "stuck" else None
        self._apply(dmg.Damage(len(self.trace), part, kind, amount, value))

    def repair(self, part: str | None = None) -> None:
        """Repair ``part``, or every part when None: the model is the healthy one again."""
        if part is not None and part not in dmg.PARTS:
            raise ValueError(f"unknown part {part!r:.20}; choose from {', '.join(dmg.PARTS)}")
        for p in [part] if part is not None else list(self.body.active):
            if p in self.body.active:
                self._apply(dmg.Damage(len(self.trace), p, "repair"))

    def _apply(self, event: dmg.Damage) -> None:
        """``event`` in force on the robot and in the trace's record of damages."""
        self.body.apply(event)
        self.trace.meta.setdefault("damage", []).append(dmg.event(event))

    @property
    def damages(self) -> dict[str, tuple[str, float | None]]:
        """The damaged parts: ``{part: (kind, amount)}``."""
        return {p: (d.kind, d.amount) for p, d in self.body.active.items()}

    @property
    def detector(self) -> dict[str, float]:
        """The damage detector's outputs by part (0 healthy .. 1 damaged)."""
        return dict(zip(damage_detector.PARTS, self.body.detector.output.tolist(), strict=True))

    def set_learning(self, on: bool, rate: float | None = None) -> None:
        """Turn the learning of :mod:`neuro.learning` on or off; ``rate`` scales its learning
        rates (1 = the defaults). What was learned stays when learning stops."""
        lrn = self.body.learner
        if rate is not None:
            lrn.rate = neuro.learning.check_rate(rate)
        lrn.on = bool(on)
        self.trace.meta["learning"] = self.body.learning_meta()

    def reset_learning(self) -> None:
        """Forget every learned weight."""
        self.body.learner.reset()
        self.trace.meta["learning"] = self.body.learning_meta()

    @property
    def learning(self) -> neuro.learning.Learner:
        """The learner (its :attr:`~neuro.learning.Learner.weights`, ``on``, ``rate``)."""
        return self.body.learner
