"""The experiments' only contact with :mod:`robot`: building a simulation, setting inputs,
reading one row of signals, and the corner arena's geometry."""

from __future__ import annotations

import math

import numpy as np

import neuro
from robot import mapping
from robot.model import ArenaConfig, RobotParams
from robot.simulation import Simulation

PARAMS = RobotParams()
ROBOT_RADIUS = PARAMS.shell_radius
"""Body radius (m); the legs in the stance reach a little further."""
CORNER_WALL_LENGTH = ArenaConfig().corner_wall_length


NO_RECURRENCE = "MRC without recurrence"
"""The memory ablation: the paper's network with the MRC's four recurrent synapses removed."""
MRC_NEURONS = ("H1", "H2")


def mrc_without_recurrence() -> neuro.Controller:
    """The paper's network with the MRC's self (5.4) and cross (-3.55) synapses removed.

    Everything else (input gain 7.0, VRN, CPG, PSN, gates) is unchanged, so H1 = tanh(7 I1)
    and H2 = tanh(7 I2) follow the IR signals with no hysteresis: the same controller without
    its memory, the cleanest test of what the memory does in a corner.
    """
    return neuro.Controller(mrc_memory=False)


def make_controller(name: str | None):
    """``None`` or ``"MRC"``: the paper's network; ``"Braitenberg"``: the memoryless baseline;
    :data:`NO_RECURRENCE`: the network without the MRC's recurrent synapses;
    ``"without:VRN"`` or ``"without:VRN+CPG"``: the network with modules removed."""
    if name in (None, "MRC"):
        return neuro.Controller()
    if name == NO_RECURRENCE:
        return mrc_without_recurrence()
    if name == "Braitenberg":
        return neuro.Braitenberg()
    if name.startswith("without:"):
        return neuro.Controller(without=set(name.split(":", 1)[1].split("+")))
    raise ValueError(f"unknown controller {name!r}")


def make_sim(
    arena: str,
    controller: str | None,
    start: str = "transformed",
    pose=None,
    seed: int = 0,
    angle: float | None = None,
):
    kwargs = {}
    if angle is not None:
        kwargs["arena_config"] = ArenaConfig(corner_angle_deg=angle)
    if pose is not None:
        kwargs["pose"] = tuple(float(v) for v in pose)
    return Simulation(
        arena=arena,
        wheels="friction",
        controller=make_controller(controller),
        start=start,
        seed=seed,
        record=False,
        **kwargs,
    )


def set_inputs(sim, inputs, autonomous: bool) -> None:
    """Manual inputs; ``None`` in I1/I2 hands them to the IR sensors."""
    sim.ir_drives_inputs = autonomous
    current = np.asarray(sim.inputs, dtype=float).copy()
    for i, v in enumerate(inputs):
        if v is not None:
            current[i] = v
    sim.inputs = current


def record(sim, trace, label: str) -> None:
    """Append the state after the latest control step to ``trace``."""
    act = sim.controller.activity
    trace.t.append(sim.time)
    trace.inputs.append([act.get(k, math.nan) for k in neuro.INPUTS])
    trace.motors.append([act.get(k, math.nan) for k in neuro.MOTORS])
    trace.hidden.append([act.get(k, math.nan) for k in ("H1", "H2")])
    trace.pose.append(list(sim.pose))
    s = sim.sensors
    trace.height.append(float(sim.data.qpos[2]))
    trace.legs.append(s["leg_angles"].tolist())
    trace.ir.append(s["proximity"].tolist())
    trace.contacts.append(float(sim.wall_contacts))
    trace.mode.append(sim.mode)
    trace.segment.append(label)


def commanded_swing_deg(m: np.ndarray) -> float:
    """Half the peak-to-peak leg joint target (deg) that leg neuron outputs ``m`` command."""
    if len(m) == 0:
        return math.nan
    return float(np.degrees(np.ptp(mapping.leg_target(m, PARAMS))) / 2)


def corner_frame(angle: float) -> tuple[float, float, float]:
    """Vertex ``(x, y)`` of the corner arena and the direction (rad) in which it opens."""
    return 0.0, 0.0, 0.0


def corner_walls(angle: float) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """The corner's two wall faces as segments, for plots."""
    half = math.radians(angle) / 2
    L = CORNER_WALL_LENGTH
    return [((0.0, 0.0), (L * math.cos(half), s * L * math.sin(half))) for s in (1.0, -1.0)]


def corner_view(angle: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """Axis limits that show the corner and the escape region."""
    return (-0.3, 2.2), (-1.25, 1.25)
