"""What a :class:`robot.Simulation` records: the trace's columns for its controller, the row of
each control period (with its state, :class:`robot.sim_state.RunState`), and the run's
metadata."""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any, Protocol

import numpy as np

import neuro
from robot import damage as dmg
from robot import mapping
from robot import trace as tr
from robot.arenas import ArenaConfig
from robot.closed_loop import ClosedLoop
from robot.model import RobotParams
from robot.sim_state import STATE_SPEC, RunState

#: Trace columns of the sensors, in the model's leg order (rear, left, right).
SENSOR_COLUMNS = (
    "ir_left_m", "ir_right_m", "ir_left_p", "ir_right_p",
    *(f"leg_{tr.MOTORS[k]}_rad" for k in mapping.LEG_NEURON), "lid_M7_rad", "tilt_rad",
    *(f"wheel_{tr.MOTORS[k]}_rad_s" for k in mapping.WHEEL_NEURON),
)  # fmt: skip


class Described(Protocol):
    """What the trace's metadata says of the simulation (``robot.Simulation``)."""

    model: Any
    body: dmg.Body
    fingerprint: str
    substeps: int
    wheels: str
    mechanics: str
    arena: str
    arena_config: ArenaConfig
    params: RobotParams
    start: str
    start_pose: tuple[float, ...]
    seed: int
    control_hz: float

    @property
    def controller(self) -> neuro.ControllerLike: ...


class Recorder:
    """The trace of one simulation's controller: where each of its values goes in a row, found
    when a trace starts (:meth:`new_trace`), so that a period's row is written in three
    assignments (:meth:`record`)."""

    def __init__(self, state: RunState) -> None:
        self._state = state
        #: The MuJoCo state a row keeps (:data:`robot.sim_state.STATE_SPEC`).
        self.state_spec = int(STATE_SPEC)
        sensor_columns = SENSOR_COLUMNS
        # The sensor columns onwards, in the trace's column order (one write per row).
        tail = ("ir_left_m", "ir_right_m", "ir_left_p", "ir_right_p",
                *(c for c in tr.SENSORS if c.startswith("leg_")), "lid_M7_rad", "tilt_rad",
                *(c for c in tr.SENSORS if c.startswith("wheel_")), *tr.DAMAGE, *tr.DETECT,
                *tr.LEARNED, "wall_contacts")  # fmt: skip
        self._tail = tail
        self._leg_order = [sensor_columns[4:7].index(c) for c in tail[4:7]]
        self._wheel_order = [sensor_columns[9:12].index(c) for c in tail[9:12]]

    def new_trace(self, sim: Described) -> tr.Trace:
        """An empty trace for ``sim``'s controller, its metadata :meth:`metadata`, starting
        with the damages in force (a reset keeps a broken part broken)."""
        controller = sim.controller
        names = getattr(controller, "neurons", None)
        if names is None:
            names = tuple(controller.activity)
        neurons = tr.neuron_columns(names)
        trace = tr.Trace(neurons, self._state.size, self.metadata(sim))
        self._row_index = np.array([trace.index[n] for n in (*tr.INPUTS, *neurons)], dtype=int)
        names = tuple(names)
        self._ctrl_order = np.array([names.index(n) for n in (*tr.INPUTS, *neurons)], dtype=int)
        self._col_auto = trace.index["autonomous"]
        self._col_ir = trace.index["ir_left_m"]
        assert trace.columns[self._col_ir :] == self._tail, (
            "robot.trace's columns after the inputs moved"
        )
        trace.meta["damage"] = [
            dmg.event(dataclasses.replace(d, row=0)) for d in sim.body.active.values()
        ]
        return trace

    def record(self, loop: ClosedLoop, s: list[float], ir_l: float, ir_r: float, prox_l: float,
               prox_r: float) -> None:  # fmt: skip
        """Append the period's trace row and its state. ``s``: the sensor readings after the
        physics as floats. The row is written in three assignments (the pose, the controller's
        neurons, the sensors onwards): per-column writes cost more than the values."""
        d = loop.data
        row, state = loop.trace._append()
        x, y, z, qw, qx, qy, qz = d.qpos[:7].tolist()
        legs = s[loop._s_pot]
        lid = s[loop._i_lid]
        mode = mapping.mode(legs, lid, bool(loop._inputs[2] > 0.5), loop._tilt, loop.params,
                            loop._righting)  # fmt: skip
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
        controller = loop._controller
        out = getattr(controller, "output", None)
        if out is None:
            out = list(controller.activity.values())
        row[self._row_index] = np.asarray(out)[self._ctrl_order]
        row[self._col_auto] = 1.0 if loop.ir_drives_inputs else 0.0
        body = loop.body
        lrn = body.learner
        wheels = s[loop._s_wheel]
        row[self._col_ir :] = (
            ir_l if ir_l >= 0.0 else math.nan,
            ir_r if ir_r >= 0.0 else math.nan,
            prox_l,
            prox_r,
            *[legs[k] for k in self._leg_order],
            lid,
            loop._tilt,
            *[wheels[k] for k in self._wheel_order],
            *body.flags,
            *body.detector.outputs,
            *lrn.values,
            loop._wall_contacts,
        )
        self._state.write(loop, state, s)

    def metadata(self, sim: Described) -> dict[str, Any]:
        """:meth:`robot.Simulation.metadata` (which documents it) of ``sim``."""
        ctrl = sim.controller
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
                "fingerprint": sim.fingerprint,
                "state_layout": dict(self._state.layout),
                "timestep_s": float(sim.model.opt.timestep),
                "substeps": sim.substeps,
            },
            "wheels": sim.wheels,
            "mechanics": sim.mechanics,
            "arena": sim.arena,
            "arena_config": dataclasses.asdict(sim.arena_config),
            "robot": dataclasses.asdict(sim.params),
            "start": sim.start,
            "start_pose": [float(v) for v in sim.start_pose],
            "seed": int(sim.seed),
            "control_hz": sim.control_hz,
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


@functools.cache
def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("trisphere-lab")
    except PackageNotFoundError:  # pragma: no cover - run from a checkout, not installed
        return "unknown"
