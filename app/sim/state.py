"""What the simulation loop publishes and is built from: immutable values any thread may read.

:class:`Snapshot` is the loop's state after a control period, in typed parts (the clock, the
bodies, the IR rays, the network, the preset, the damage); :class:`SimSettings` is what a new
simulation is built from. The publishers and panels read only these, never the simulation.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from app.sim import network_edits as net
from app.sim.protocols import SimulationLike
from app.sim.requests import SetCompare, SetNetwork
from robot.sensors import ir_rays


@dataclass(frozen=True)
class SimSettings:
    """What a new simulation is built from."""

    arena: str = "flat"
    wheels: str = "friction"
    mechanics: str = "lab"
    posture: str = "transformed"
    pose: tuple[float, float, float] | None = None  # x (m), y (m), yaw (deg); None = default
    network: SetNetwork = field(default_factory=SetNetwork)
    arena_config: Any = None  # a robot.ArenaConfig (obstacles, corner angle); None: default
    compare: SetCompare | None = None  # a second robot beside the first (app.sim.compare)
    seed: int = 0  # the IR sensors' noise (robot.Simulation's seed); equal seeds, equal runs


# What the loop tells every page (title, body), e.g. why a request was refused.
Notice = tuple[str, str]
SimulationFactory = Callable[[SimSettings, Any], SimulationLike]
ControllerFactory = Callable[[SetNetwork], Any]


@dataclass(frozen=True)
class Clock:
    """Where the loop is in time: counters, simulated and wall time, and its pace."""

    seq: int  # increases with every published snapshot
    generation: int  # increases whenever the model is rebuilt
    wall_time: float  # s, time.perf_counter() when published
    sim_time: float  # s, simulated
    running: bool  # False while paused
    speed: float  # requested simulated seconds per wall second
    dt: float  # s, simulated seconds per control period
    steps: int  # control periods since the last reset
    total_steps: int  # control periods since the lab started (never reset)
    late_s: float  # s, how long after its due wall time the newest period ran (0 when paused)
    run: int  # increases with every reset (the trace's run column)
    rtf: float  # measured simulated seconds per wall second
    behind: bool  # the loop cannot keep the requested speed


@dataclass(frozen=True)
class DamageState:
    """The damaged parts, the detector's outputs and the learner (``robot.damage``)."""

    damages: dict[str, tuple[str, float | None]]
    detector: dict[str, float]
    learning: bool
    rate: float
    weights: dict[str, float]
    learned_toml: str


def damage_state(sim: Any) -> DamageState | None:
    """What a simulation with ``sim.damage`` shows of it (None for one without)."""
    if not hasattr(sim, "damages"):
        return None
    lrn = sim.learning
    return DamageState(dict(sim.damages), sim.detector, bool(lrn.on), float(lrn.rate),
                       lrn.weights, lrn.dumps())  # fmt: skip


def recorded_damage_state(trace: Any, values: np.ndarray, index: Mapping[str, int], row: int
                          ) -> DamageState | None:  # fmt: skip
    """What a recorded row shows of the damage: the parts its ``damage_<part>`` columns mark,
    of the kind its metadata's events say, the detector and the learned weights of the row."""
    from robot import trace as tr

    if any(c not in index for c in (*tr.DAMAGE, *tr.DETECT, *tr.LEARNED)):
        return None
    kinds: dict[str, tuple[str, float | None]] = {}
    for event in trace.meta.get("damage", []):
        if int(event.get("row", 0)) <= row:
            kinds[str(event.get("part"))] = (str(event.get("kind")), event.get("amount"))
    damages = {
        p: kinds.get(p, ("damaged", None))
        for p, c in zip(tr.PARTS, tr.DAMAGE, strict=True)
        if values[index[c]] == 1.0
    }
    detector = {p: float(values[index[c]]) for p, c in zip(tr.PARTS, tr.DETECT, strict=True)}
    weights = {c.removeprefix("learned_").replace("_", " -> "): float(values[index[c]])
               for c in tr.LEARNED}  # fmt: skip
    return DamageState(damages, detector, False, 0.0, weights, "")


@dataclass(frozen=True)
class Body:
    """The robot's model and where its bodies are (world frame)."""

    model: mujoco.MjModel  # the compiled model (read only; replaced on rebuild)
    qpos: np.ndarray  # (nq,) joint positions (m, rad; a free joint's orientation as wxyz)
    xpos: np.ndarray  # (nbody, 3) body positions, m
    xquat: np.ndarray  # (nbody, 4) body orientations, unit quaternions wxyz
    push: tuple[np.ndarray, np.ndarray] | None = None  # (point m, force N) of a push, world

    @classmethod
    def of(
        cls, model: mujoco.MjModel, data: mujoco.MjData, push: tuple[np.ndarray, np.ndarray] | None
    ) -> Body:
        """The bodies as ``data`` has them now (copies: the simulation goes on)."""
        return cls(model, data.qpos.copy(), data.xpos.copy(), data.xquat.copy(), push)


@dataclass(frozen=True)
class IrRays:
    """The IR sensors' rays as drawn (``robot.sensors.ir_rays``)."""

    names: tuple[str, ...]  # (n_ir,) sensor names
    origin: np.ndarray  # (n_ir, 3) m, world
    end: np.ndarray  # (n_ir, 3) m, world, end of the drawn ray
    distance: np.ndarray  # (n_ir,) m, -1 when nothing is in range

    @classmethod
    def of(cls, model: mujoco.MjModel, data: mujoco.MjData) -> IrRays:
        """The rays of the pose ``data`` holds (after ``mj_forward`` or a step)."""
        names, origin, end, distance = ir_rays(model, data)
        return cls(names=names, origin=origin, end=end, distance=distance)


@dataclass(frozen=True)
class NetworkState:
    """The controller: what it is fed, what its neurons output, and its structure."""

    inputs: tuple[float, ...]  # I1..I5 as fed to the controller (dimensionless)
    activity: Mapping[str, float]  # neuron outputs by name
    autonomous: bool  # the IR sensors drive the inputs
    controller_name: str  # the running controller's name
    groups: Mapping[str, tuple[str, ...]]  # neuron names by module ("input", "MRC", ...)
    connections: tuple[tuple[str, str, float], ...]  # (source, target, weight)
    view: net.NetworkView  # the running network, its changes from the paper's
    since: float  # s, simulated time since which the current network runs


@dataclass(frozen=True)
class PresetState:
    """The running preset (``app.sim.presets``): empty when none runs."""

    name: str | None  # running preset name; None when none runs
    phase: str  # label of the running preset phase ("" when none runs)
    elapsed: float  # s (simulated) since the preset began (0 when none runs)


NO_PRESET = PresetState(None, "", 0.0)


@dataclass(frozen=True)
class Snapshot:
    """Everything the publishers show, copied out of the simulation after a control period."""

    clock: Clock
    body: Body
    ir: IrRays
    network: NetworkState
    preset: PresetState
    mode: str  # the robot's mode (robot.trace.MODES: "wheeled", "legged", ...)
    note: str  # why the robot does not do what its inputs ask (robot.Simulation.note), or ""
    settings: SimSettings  # what the simulation was built from
    compare: Any = None  # the second robot (app.sim.compare.CompareView), None without one
    damage: DamageState | None = None  # damages, detector, learning (None: a sim without)
    view: str = "live"  # "live", or a recorded row: "past" (the paused run's), "replay" (a file)
    view_note: str = ""  # what the recorded row is, for the status line
    # A new simulation is waiting for its turn or being built (settings: what runs until then).
    rebuilding: bool = False
