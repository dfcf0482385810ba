"""The state a trace row keeps of a :class:`robot.Simulation`, beyond its table: its layout,
writing it (each recorded period), putting a simulation back where a row was
(:meth:`~robot.Simulation.restore`) and handing a robot's state to the same robot in another
arena (:meth:`~robot.Simulation.take_state`).

A row's state is MuJoCo's integration state, the sensor readings the next period starts from,
and the closed loop's own state (:class:`robot.closed_loop.ClosedLoop`: noise position,
accelerometer filter, rest timer, righting, walls touched), then the damage detector's and
the learner's (:mod:`robot.damage`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol

import mujoco
import numpy as np

from robot import damage as dmg
from robot import mapping
from robot import trace as tr
from robot.closed_loop import ClosedLoop
from robot.model import RobotParams
from robot.sim_model import Addresses

#: The MuJoCo state a trace row keeps: everything ``mj_step`` integrates from.
STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION
#: The robot's part of it, which another arena's model shares: without the mocap bodies (the
#: friction wheels' ground planes of robot.model.WheelGrounds, laid anew before every step).
ROBOT_STATE_SPEC = STATE_SPEC & ~(
    mujoco.mjtState.mjSTATE_MOCAP_POS | mujoco.mjtState.mjSTATE_MOCAP_QUAT
)


class Owner(Protocol):
    """What a restore reads and sets of the simulation (``robot.Simulation``) besides its
    loop's state."""

    model: mujoco.MjModel
    data: mujoco.MjData
    params: RobotParams
    fingerprint: str
    arena: str
    wheels: str
    seed: int
    ir_drives_inputs: bool
    trace: tr.Trace


class RunState:
    """The layout of a row's state on one model (:attr:`layout`, kept in the trace's metadata
    so that a restore can tell a trace of another model), and the moves in and out of it."""

    def __init__(self, m: mujoco.MjModel, addresses: Addresses) -> None:
        self._model = m
        self._mj_state_size = mujoco.mj_stateSize(m, STATE_SPEC)
        self._wall_ids = addresses.wall_ids
        self._wall_list = addresses.wall_list
        self._no_walls = [0.0] * len(self._wall_list)
        # Where the damage state starts in a row's state.
        self._state_body = self._mj_state_size + m.nsensordata + 6 + len(self._wall_list)
        #: State of a row: MuJoCo's, the sensor readings, the noise index, walls touched.
        self.layout = {
            "mujoco": self._mj_state_size,
            "sensordata": m.nsensordata,
            "noise_index": 1,
            "accel_filter": 3,
            "rest_s": 1,
            "righting": 1,
            "walls_touching": len(self._wall_ids),
            "damage": dmg.STATE_SIZE,
        }
        self.size = sum(self.layout.values())

    def write(self, loop: ClosedLoop, out: np.ndarray, sensordata: list[float]) -> None:
        """The state of ``loop``'s simulation after its period into ``out`` (a row's state)."""
        k = self._mj_state_size
        mujoco.mj_getState(self._model, loop.data, out[:k], STATE_SPEC)
        touching = loop._walls_touching
        walls = (
            [1.0 if g in touching else 0.0 for g in self._wall_list] if touching else self._no_walls
        )
        body = self._state_body
        out[k:body] = (*sensordata, loop._noise_index, *loop._acc_filter, loop._rest_s,
                       1.0 if loop._righting else 0.0, *walls)  # fmt: skip
        loop.body.write_state(out[body:])

    def restore(
        self, sim: Owner, loop: ClosedLoop, trace: tr.Trace, row: int,
        fresh: Callable[[], tr.Trace],
    ) -> None:  # fmt: skip
        """:meth:`robot.Simulation.restore` (which documents it) of ``sim``, whose loop is
        ``loop``; ``fresh()`` starts a new trace."""
        n = len(trace)
        if not -n <= row < n:
            raise ValueError(f"row {row} is outside the trace's {n} rows")
        row %= n
        model = trace.meta.get("model", {})
        if trace.state_size == 0 or "fingerprint" not in model:
            raise ValueError("this trace has no simulation state (a CSV keeps only the table)")
        if model["fingerprint"] != sim.fingerprint or model.get("state_layout") != self.layout:
            raise ValueError(
                f"the trace was recorded on another model (arena {trace.meta.get('arena')!r}, "
                f"wheels {trace.meta.get('wheels')!r}); this simulation is arena "
                f"{sim.arena!r}, wheels {sim.wheels!r}"
            )
        values = trace._data[row]
        controller = loop._controller
        names = tuple(getattr(controller, "neurons", ()) or controller.activity)
        have = {c for c in trace.neurons if not math.isnan(values[trace.index[c]])}
        want = set(tr.neuron_columns(names))
        if have != want:
            raise ValueError(
                "the trace's controller has other neurons than this one "
                f"({len(have)} against {len(want)}: {', '.join(sorted(have ^ want)[:5])} ...)"
            )
        # The IR noise of every later period follows from the seed: a run continues as it
        # was recorded only with the seed it was recorded with.
        sim.seed = int(trace.meta.get("seed", sim.seed))
        loop._noise_block = -1
        m, d = self._model, loop.data
        state = trace._state[row]
        k = self._mj_state_size
        mujoco.mj_setState(m, d, state[:k], STATE_SPEC)
        mujoco.mj_forward(m, d)
        # mj_step integrates from the state alone; the sensor readings the next period starts
        # from were taken one physics step earlier, so they come from the row, not mj_forward.
        mujoco.mj_setState(m, d, state[:k], STATE_SPEC)
        d.sensordata[:] = state[k : k + m.nsensordata]
        k += m.nsensordata
        loop._noise_index = int(state[k])
        loop._acc_filter = state[k + 1 : k + 4].tolist()
        loop._tilt = mapping.tilt_one(*loop._acc_filter)
        loop._rest_s = float(state[k + 4])
        loop._righting = bool(state[k + 5])
        walls = state[k + 6 : k + 6 + len(self._wall_ids)]
        loop._walls_touching = {int(g) for g, on in zip(self._wall_ids, walls, strict=True) if on}
        body = loop.body
        body.set_state(state[k + 6 + len(self._wall_ids) :])
        seen = [values[trace.index[c]] for c in ("ir_left_m", "ir_right_m")]
        left, right = (-1.0 if math.isnan(v) else float(v) for v in seen)
        loop._ir_seen = (left, right)
        events = [e for e in trace.meta.get("damage", []) if int(e["row"]) <= row]
        body.active = body.events_at(events, row)
        body._set_model()
        loop._wall_contacts = int(values[trace.index["wall_contacts"]])
        controller.set_state([values[trace.index[c]] for c in names])
        loop._inputs = np.array([values[trace.index[c]] for c in tr.INPUTS])
        sim.ir_drives_inputs = bool(values[trace.index["autonomous"]])
        loop._motors = np.array([values[trace.index[c]] for c in tr.MOTORS])
        loop._leg_tgt = d.ctrl[loop._a_leg].copy()
        loop._warnings = loop._warning_count()
        if trace is sim.trace:
            trace.truncate(row + 1)
        else:
            kept = trace.copy(0, row + 1)
            new = fresh()
            if kept.columns == new.columns:
                new.extend(kept)
            sim.trace = new
        sim.trace.meta["damage"] = events

    @staticmethod
    def take(sim: Owner, loop: ClosedLoop, other: Owner, theirs: ClosedLoop) -> bool:
        """:meth:`robot.Simulation.take_state` (which documents it): ``sim`` (whose loop is
        ``loop``) takes the robot's state of ``other`` (whose loop is ``theirs``)."""
        m, d = sim.model, sim.data
        size = mujoco.mj_stateSize(m, ROBOT_STATE_SPEC)
        if (
            other.params != sim.params
            or other.wheels != sim.wheels
            or mujoco.mj_stateSize(other.model, ROBOT_STATE_SPEC) != size
            or (other.model.nq, other.model.nv, other.model.nu) != (m.nq, m.nv, m.nu)
        ):
            return False
        state = np.empty(size)
        mujoco.mj_getState(other.model, other.data, state, ROBOT_STATE_SPEC)
        mujoco.mj_setState(m, d, state, ROBOT_STATE_SPEC)
        mujoco.mj_forward(m, d)
        loop._noise_index = theirs._noise_index
        loop._acc_filter = list(theirs._acc_filter)
        loop._tilt = theirs._tilt
        loop._rest_s = theirs._rest_s
        loop._righting = theirs._righting
        loop._inputs = theirs._inputs.copy()
        sim.ir_drives_inputs = other.ir_drives_inputs
        loop._motors = theirs._motors.copy()
        loop._leg_tgt = theirs._leg_tgt.copy()
        loop._wall_contacts = theirs._wall_contacts
        loop._walls_touching = set()
        loop._warnings = loop._warning_count()
        loop.body.detector.set_state(theirs.body.detector.get_state())
        return True
