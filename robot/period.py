"""One control period of :class:`robot.Simulation` (:meth:`~robot.Simulation.step`, its
:class:`~robot.closed_loop.ClosedLoop`'s): the compiled kernels of :mod:`robot.kernels`
where they apply, else :func:`reference_step`, the same period in Python, which is also
their oracle (``tests/robot/test_period.py``).

The compiled period covers the paper's network (:class:`neuro.Controller` without
proprioceptive inputs) with the learner idle (off, nothing learned), healthy or damaged, in
every arena and on both wheel models; any other controller, and learning, take the
reference. Both read and write the same state: the period's small state lives in one float
array (:class:`PeriodState`, the closed loop's), the detector's in
:attr:`neuro.damage_detector.DamageDetector.values`, the learner's filters in
:attr:`neuro.learning.Learner.filters`, so a run may switch between them at any period.
The functions below take the simulation's closed loop as ``sim``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

import mujoco
import numpy as np

import neuro
from neuro import learning
from neuro.inputs import INPUT_RANGE
from robot import damage as dmg
from robot import kernels as kn
from robot import mapping
from robot import trace as tr

if TYPE_CHECKING:
    from robot.params import RobotParams
    from robot.wheels import WheelGrounds


class RowWriter(Protocol):
    """Who writes a period's trace row (``robot.sim_record.Recorder``): the Python period
    calls :meth:`record`, the compiled one writes the row itself in the trace's columns for
    the controller's values (``_row_index``, ``_ctrl_order``), the autonomy flag and the
    sensors onwards, in their legs' and wheels' order, with the MuJoCo state ``state_spec``."""

    state_spec: int
    _row_index: np.ndarray
    _ctrl_order: np.ndarray
    _col_auto: int
    _col_ir: int
    _leg_order: list[int]
    _wheel_order: list[int]

    def record(self, loop: Any, s: list[float], ir_l: float, ir_r: float, prox_l: float,
               prox_r: float) -> None: ...  # fmt: skip


class Loop(Protocol):
    """What a period reads and writes of its closed loop (``robot.closed_loop.ClosedLoop``):
    the model, its data and the sensor and actuator addresses, the settings, the controller,
    the body, the recorder and trace, and the state between periods (:class:`PeriodState`'s
    array, walls touched, warnings, the last motor outputs)."""

    model: mujoco.MjModel
    data: mujoco.MjData
    params: RobotParams
    control_hz: float
    substeps: int
    opening_tilt: float
    ir_drives_inputs: bool
    record: bool
    trace: tr.Trace
    recorder: RowWriter
    body: dmg.Body
    _controller: neuro.ControllerLike
    _grounds: WheelGrounds | None
    _i_ir: int
    _i_lid: int
    _s_acc: slice
    _s_gyro: slice
    _s_pot: slice
    _s_wheel: slice
    _a_lid: int
    _a_cmd: np.ndarray
    _wall_geom: np.ndarray
    _has_walls: bool
    _wall_list: list[int]
    _tilt_alpha: float
    _ps: np.ndarray
    _inputs: np.ndarray
    _motors: np.ndarray
    _warnings: int
    _wall_contacts: int
    _walls_touching: set[int]
    _noise_index: int
    _acc_filter: list[float]
    _tilt: float
    _rest_s: float
    _righting: bool
    _leg_tgt: np.ndarray

    @property
    def _ir_seen(self) -> tuple[float, float] | None: ...

    @_ir_seen.setter
    def _ir_seen(self, value: tuple[float, float]) -> None: ...

    def _noise(self) -> tuple[float, float]: ...

    def _warning_count(self) -> int: ...


class PeriodState:
    """The state one period hands the next, as attributes of the closed loop, kept in one
    float array (:data:`robot.kernels.STATE`) that the compiled period updates in place."""

    _ps: np.ndarray

    def __new__(cls, *args: Any, **kwargs: Any) -> Any:
        obj = super().__new__(cls)
        obj._ps = np.zeros(kn.STATE)
        return obj

    @property
    def _noise_index(self) -> int:
        """The index of the next period's IR and proprioceptive noise."""
        return int(self._ps[kn.NOISE_INDEX])

    @_noise_index.setter
    def _noise_index(self, value: int) -> None:
        self._ps[kn.NOISE_INDEX] = int(value)

    @property
    def _acc_filter(self) -> list[float]:
        """The low-passed accelerometer (m/s^2, body frame)."""
        values: list[float] = self._ps[kn.ACC : kn.ACC + 3].tolist()
        return values

    @_acc_filter.setter
    def _acc_filter(self, value: list[float]) -> None:
        self._ps[kn.ACC : kn.ACC + 3] = value

    @property
    def _tilt(self) -> float:
        """The sensed tilt (rad), from :attr:`_acc_filter`."""
        return float(self._ps[kn.TILT])

    @_tilt.setter
    def _tilt(self, value: float) -> None:
        self._ps[kn.TILT] = value

    @property
    def _rest_s(self) -> float:
        """How long the body has been at rest (s)."""
        return float(self._ps[kn.REST])

    @_rest_s.setter
    def _rest_s(self, value: float) -> None:
        self._ps[kn.REST] = value

    @property
    def _righting(self) -> bool:
        """The self-righting latch (:func:`robot.mapping.righting`)."""
        return bool(self._ps[kn.RIGHTING])

    @_righting.setter
    def _righting(self, value: bool) -> None:
        self._ps[kn.RIGHTING] = 1.0 if value else 0.0

    @property
    def _leg_tgt(self) -> np.ndarray:
        """The legs' servo targets (rad; rear, left, right), a copy."""
        return self._ps[kn.LEG_TARGET : kn.LEG_TARGET + 3].copy()

    @_leg_tgt.setter
    def _leg_tgt(self, value: np.ndarray) -> None:
        self._ps[kn.LEG_TARGET : kn.LEG_TARGET + 3] = value

    @property
    def _ir_seen(self) -> tuple[float, float] | None:
        """The IR readings the controller saw last (m, -1 = nothing seen); None before the
        first period."""
        ps = self._ps
        if not ps[kn.IR_KNOWN]:
            return None
        return float(ps[kn.IR_SEEN]), float(ps[kn.IR_SEEN + 1])

    @_ir_seen.setter
    def _ir_seen(self, value: tuple[float, float]) -> None:
        ps = self._ps
        ps[kn.IR_SEEN], ps[kn.IR_SEEN + 1], ps[kn.IR_KNOWN] = value[0], value[1], 1.0


class _Plan:
    """What the compiled period needs of one simulation and its trace: indices, constants,
    views of the MjData arrays, the IR noise block as an array."""

    def __init__(self, sim: Loop, state_spec: int) -> None:
        m, d, p = sim.model, sim.data, sim.params
        self.spec = int(state_spec)  # an int: the binding converts an mjtState more slowly
        self.data, self.trace = d, sim.trace
        self.sd, self.ctrl, self.qpos, self.qacc = d.sensordata, d.ctrl, d.qpos, d.qacc
        self.act_force, self.qfrc = d.actuator_force, d.qfrc_actuator
        self.warn = d.warning.number
        body = sim.body
        ii = np.zeros(kn.INDICES, dtype=np.int64)
        ii[kn.I_IR], ii[kn.I_LID_ACT] = sim._i_ir, sim._a_lid
        ii[kn.I_POT], ii[kn.I_LID] = sim._s_pot.start, sim._i_lid
        ii[kn.I_ACC], ii[kn.I_GYRO], ii[kn.I_WHEEL] = (
            sim._s_acc.start, sim._s_gyro.start, sim._s_wheel.start,
        )  # fmt: skip
        ii[kn.I_LID_NEURON] = mapping.LID_NEURON
        rec = sim.recorder
        ii[kn.I_COL_AUTO], ii[kn.I_COL_IR] = rec._col_auto, rec._col_ir
        self.state_k = mujoco.mj_stateSize(m, self.spec)
        ii[kn.I_STATE_K], ii[kn.I_NSENSOR] = self.state_k, m.nsensordata
        ii[kn.I_CMD : kn.I_CMD + 10] = sim._a_cmd
        for k, (drive, damp, dof, _) in enumerate(body._wheel_list):
            ii[kn.I_DRIVE + k], ii[kn.I_DAMP + k], ii[kn.I_DOF + k] = drive, damp, dof
        ii[kn.I_LEG_NEURON : kn.I_LEG_NEURON + 3] = mapping.LEG_NEURON
        ii[kn.I_WHEEL_NEURON : kn.I_WHEEL_NEURON + 3] = mapping.WHEEL_NEURON
        ii[kn.I_LEG_ORDER : kn.I_LEG_ORDER + 3] = rec._leg_order
        ii[kn.I_WHEEL_ORDER : kn.I_WHEEL_ORDER + 3] = rec._wheel_order
        # The trace's columns of the inputs and neurons (a new trace has a new plan).
        self.row_index, self.ctrl_order = rec._row_index, rec._ctrl_order
        modes = ("dormant", "transforming", "wheeled", "legged", "tipped")
        ii[kn.I_MODE : kn.I_MODE + 5] = [tr.MODES.index(name) for name in modes]
        self.ii = ii
        det = body.detector
        c = np.zeros(kn.CONSTANTS)
        scalars = {
            kn.C_IR_RANGE: p.ir_range, kn.C_HZ: sim.control_hz, kn.C_ALPHA: sim._tilt_alpha,
            kn.C_OPENING_TILT: sim.opening_tilt, kn.C_STANCE: p.leg_stance_angle,
            kn.C_SWING: mapping.LEG_SWING, kn.C_LID_OPEN: p.lid_open_angle,
            kn.C_WHEEL_GAIN: p.wheel_gain, kn.C_BRAKE_GAIN: p.wheel_brake_gain,
            kn.C_SPEED_MAX: p.wheel_speed_max, kn.C_GAIT_LIMIT: mapping.LEG_GAIT_LIMIT,
            kn.C_RETRACTED: mapping.LEG_RETRACTED_M, kn.C_LEG_SLEW: mapping.LEG_SLEW,
            kn.C_EXTEND_LEAD: mapping.LEG_EXTEND_LEAD,
            kn.C_STANCE_TOL: mapping.STANCE_TOLERANCE,
            kn.C_RETRACT_TOL: mapping.RETRACT_TOLERANCE,
            kn.C_EXPANSION_TILT: mapping.EXPANSION_TILT_LIMIT, kn.C_TIPPED: mapping.TIPPED_TILT,
            kn.C_REST_RATE2: mapping.REST_RATE**2, kn.C_REST_HOLD: mapping.REST_HOLD_S,
            kn.C_LID_CLOSED: mapping.LID_CLOSED_M, kn.C_LID_SLEW: mapping.LID_SLEW,
            kn.C_LID_TOL: mapping.LID_TOLERANCE, kn.C_DEADBAND: mapping.WHEEL_DEADBAND,
            kn.C_STRAIGHT_TOL: learning.STRAIGHT_TOLERANCE,
            kn.C_YAW_FILTER: learning.YAW_FILTER,
            kn.C_REFLEX_THRESHOLD: learning.REFLEX_THRESHOLD,
            kn.C_REFLEX_GAIN: learning.REFLEX_GAIN,
            kn.C_GAIN: neuro.damage_detector.GAIN, kn.C_SERVO: neuro.damage_detector.SERVO_FOLLOW,
        }  # fmt: skip
        for k, v in scalars.items():
            c[k] = v
        c[kn.C_LIMIT : kn.C_LIMIT + 3] = [w[3] for w in body._wheel_list]
        c[kn.C_SIGN : kn.C_SIGN + 3] = mapping.WHEEL_SIGN
        c[kn.C_FRONT : kn.C_FRONT + 3] = mapping.FRONT_WHEELS
        c[kn.C_LOW : kn.C_LOW + 5] = [low for low, _ in INPUT_RANGE]
        c[kn.C_HIGH : kn.C_HIGH + 5] = [high for _, high in INPUT_RANGE]
        n = neuro.damage_detector.N
        c[kn.C_LEAK : kn.C_LEAK + n] = det._leak
        c[kn.C_CAP : kn.C_CAP + n] = neuro.damage_detector.CAP
        c[kn.C_THETA : kn.C_THETA + n] = neuro.damage_detector.THETA
        c[kn.C_TO_PARTS : kn.C_TO_PARTS + n] = neuro.damage_detector._TO_PARTS
        self.c = c
        self.no_fix, self.no_flags = np.zeros(4), np.zeros(len(tr.PARTS))
        self.no_walls = np.zeros(len(sim._wall_list))
        self.no_row, self.no_state = np.zeros(0), np.zeros(0)


def load_kernels() -> bool:
    """Load (or, the first time on a machine, compile) the kernels of :mod:`robot.kernels`
    now rather than in a first period, which a clock may already time; once per process.
    Whether they are there (numba is installed)."""
    return bool(kn._kernels or kn.compiled())


def _compiled_applies(sim: Loop) -> bool:
    """Whether :mod:`robot.kernels` can run this period (see the module docstring)."""
    ctrl, lrn = sim._controller, sim.body.learner
    return (
        type(ctrl) is neuro.Controller
        and not ctrl._proprio
        and not (lrn.on or lrn._learned or lrn._eligible)
        and load_kernels()
    )


def step(sim: Loop, state_spec: int) -> np.ndarray | None:
    """One control period of ``sim``: its motor neuron outputs, or None when the physics
    diverged (``sim._warnings`` then holds MuJoCo's warning count). ``state_spec``: the
    MuJoCo state a trace row keeps (``robot.simulation.STATE_SPEC``)."""
    if not _compiled_applies(sim):
        return reference_step(sim)
    plan: _Plan | None = sim.__dict__.get("_period_plan")
    if plan is None or plan.trace is not sim.trace or plan.data is not sim.data:
        plan = sim.__dict__["_period_plan"] = _Plan(sim, state_spec)
    k = kn._kernels
    ctrl: neuro.Controller = sim._controller  # type: ignore[assignment]  # as checked
    body, net = sim.body, ctrl.network
    ps, inputs, drives = sim._ps, sim._inputs, sim.ir_drives_inputs
    index = int(ps[kn.NOISE_INDEX])
    noise_l, noise_r = sim._noise()  # the IR noise, and the index on to the next period's
    fix, flags = plan.no_fix, plan.no_flags
    if body.active:
        fix, flags = _damage_arrays(body)
    motors = np.empty(7)
    if k.before(ps, plan.ii, plan.c, plan.sd, plan.ctrl, inputs, drives, net.output, net._wt,
                net._b, net._tanh, ctrl._motor_index, noise_l, noise_r, fix, motors):  # fmt: skip
        ps[kn.NOISE_INDEX] = index
        return reference_step(sim)  # an input is not finite: the reference says which
    sim._motors = motors
    m, d = sim.model, sim.data
    if sim._grounds is not None:
        sim._grounds.place(m, d)
    mujoco.mj_step(m, d, nstep=sim.substeps)
    contacts, touching = sim._wall_contacts, sim._walls_touching
    walls = plan.no_walls
    if sim._has_walls:
        contacts, touching = _walls(sim, d)
        if touching:
            walls = np.array([1.0 if g in touching else 0.0 for g in sim._wall_list])
    index += 1
    block, body_row = divmod(index, dmg.NOISE_BLOCK)
    if block != body._noise_block:
        body._noise(index)  # the proprioceptive noise's next block
    record = sim.record
    row, state = sim.trace._append() if record else (plan.no_row, plan.no_state)
    lrn = body.learner
    if k.after(ps, plan.ii, plan.c, plan.sd, plan.qacc, plan.warn, sim._warnings, plan.qpos,
               plan.act_force, plan.qfrc, body._noise_buf, body_row,
               body.detector.values, lrn.filters, lrn.reward_baseline, d.time, record, row,
               state, plan.row_index, plan.ctrl_order, net.output, flags, walls,
               float(contacts), inputs, drives):  # fmt: skip
        if record:
            sim.trace.truncate(len(sim.trace) - 1)
        sim._warnings = sim._warning_count()
        return None
    sim._wall_contacts, sim._walls_touching = contacts, touching
    if record:
        mujoco.mj_getState(m, d, state[: plan.state_k], plan.spec)
    return motors


def _damage_arrays(body: dmg.Body) -> tuple[np.ndarray, np.ndarray]:
    """The IR sensors' damages (per sensor: 0 none, 1 dead, 2 stuck; the stuck reading) and
    the damage flags of a damaged body."""
    fix = np.zeros(4)
    for k, part in enumerate(("IR1", "IR2")):
        broken = body.active.get(part)
        if broken is not None:
            dead = broken.kind == "dead"
            fix[2 * k] = 1.0 if dead else 2.0
            fix[2 * k + 1] = -1.0 if dead else float(broken.value or 0.0)
    return fix, np.array(body.flags)


def _walls(sim: Loop, d: mujoco.MjData) -> tuple[int, set[int]]:
    """The wall contacts counted and the walls touched after this period's physics."""
    contacts, touching = sim._wall_contacts, sim._walls_touching
    ncon = d.ncon
    hit = None
    if ncon:
        geoms = d.contact.geom[:ncon]
        mask = sim._wall_geom[geoms]
        if mask.any():
            hit = set(geoms[mask].tolist())
    if hit:
        return contacts + len(hit - touching), hit
    return contacts, set() if touching else touching


def reference_step(sim: Loop) -> np.ndarray | None:
    """:func:`step` in Python: the period as the compiled kernels compute it."""
    # Plain floats for the few signals of one period: numpy's per-call overhead on
    # 2- and 3-element arrays would cost more than the arithmetic.
    self = sim
    m, d, p = self.model, self.data, self.params
    sd = d.sensordata
    s = sd.tolist()  # the readings the period starts from
    raw_l, raw_r = s[self._i_ir], s[self._i_ir + 1]
    n_l, n_r = self._noise()
    ir_l = raw_l + n_l if raw_l >= 0.0 else -1.0
    ir_r = raw_r + n_r if raw_r >= 0.0 else -1.0
    body = self.body
    if body.active:
        ir_l, ir_r = body.ir(ir_l, ir_r)
    self._ir_seen = (ir_l, ir_r)
    rng_ir = p.ir_range
    prox_l = 0.0 if ir_l < 0.0 else min(1.0, max(0.0, 1.0 - ir_l / rng_ir))
    prox_r = 0.0 if ir_r < 0.0 else min(1.0, max(0.0, 1.0 - ir_r / rng_ir))
    inputs = self._inputs
    if self.ir_drives_inputs:
        inputs[0] = 2.0 * prox_l - 1.0
        inputs[1] = 2.0 * prox_r - 1.0
    proprio = getattr(self._controller, "proprioception", None)
    if proprio:  # P1..P7 as the last period's physics left them (the detector's reading)
        feed = self._controller.set_proprioception  # type: ignore[attr-defined]
        feed(body.readings(proprio, self._noise_index - 1))
    motors = body.motors(np.asarray(self._controller.step(inputs), dtype=float))
    self._motors = motors

    legged = bool(inputs[2] > 0.5)
    at_rest = self._rest_s >= mapping.REST_HOLD_S
    ctrl = d.ctrl
    cmd = mapping.commands(
        motors, self._leg_tgt, ctrl[self._a_lid], s[self._s_pot], s[self._i_lid], self._tilt,
        at_rest, legged, p, self.control_hz, self._righting,
    )  # fmt: skip
    self._leg_tgt = cmd.leg
    ctrl[self._a_cmd] = (*cmd.leg.tolist(), float(cmd.lid), *cmd.drive.tolist(),
                         *cmd.damp.tolist())  # fmt: skip

    if self._grounds is not None:
        self._grounds.place(m, d)
    mujoco.mj_step(m, d, nstep=self.substeps)

    warnings = self._warning_count()
    if warnings != self._warnings or not np.isfinite(d.qacc).all():
        self._warnings = warnings
        return None
    # The readings after the physics as plain floats, one list for the period's checks
    # and its trace row (each operation is numpy's on the same values, in its order).
    s = sd.tolist()
    i = self._s_acc.start
    ax, ay, az = s[i], s[i + 1], s[i + 2]
    fx, fy, fz = self._acc_filter
    alpha = self._tilt_alpha
    fx += alpha * (ax - fx)
    fy += alpha * (ay - fy)
    fz += alpha * (az - fz)
    self._acc_filter = [fx, fy, fz]
    self._tilt = mapping.tilt_one(fx, fy, fz)
    i = self._s_gyro.start
    gx, gy, gz = s[i], s[i + 1], s[i + 2]
    if (
        gx * gx + gy * gy + gz * gz < mapping.REST_RATE**2
        and mapping.tilt_one(ax, ay, az) < self.opening_tilt
    ):
        self._rest_s += 1.0 / self.control_hz
    else:
        self._rest_s = 0.0
    pots = s[self._s_pot]
    self._righting = mapping.righting(self._righting, self._tilt, pots, s[self._i_lid])
    body.sense(cmd, (ir_l, ir_r))
    if body.learner.on:
        self.trace.meta["learning"] = body.learning_meta()
    if self._has_walls:
        self._wall_contacts, self._walls_touching = _walls(self, d)

    if self.record:
        self.recorder.record(self, s, ir_l, ir_r, prox_l, prox_r)
    return motors
