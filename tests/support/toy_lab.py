"""A small stand-in for ``robot.Simulation`` built with MjSpec, for the lab's own tests.

It satisfies ``app.sim.protocols.SimulationLike``: a free-floating ball with one leg, one wheel and
two rangefinders, stepped one control period at a time with the real neural controller, and
recording a ``robot.Trace`` row (with its MuJoCo state) per period as ``robot.Simulation`` does.
The lab is tested with it so that its tests do not depend on the robot model's tuning.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import mujoco
import numpy as np

from robot import trace as tr

CONTROL_DT = 0.04  # s, one control period at 25 Hz
PHYSICS_DT = 0.004  # s
IR_CUTOFF_M = 0.4
BALL_RADIUS_M = 0.1  # the toy robot: a ball


def asyncio_errors(caplog: Any) -> list[str]:
    """asyncio's own error records (a task that died unseen, a callback that raised), which
    the lab's event loop is to have none of: found by logger and level, whatever their words."""
    return [
        r.getMessage() for r in caplog.records if r.name == "asyncio" and r.levelno >= logging.ERROR
    ]


def toy_model(arena: str = "flat") -> mujoco.MjModel:
    spec = mujoco.MjSpec()
    spec.option.timestep = PHYSICS_DT
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    world = spec.worldbody
    world.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1], rgba=[0.8, 0.8, 0.8, 1])
    if arena == "corner":
        world.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[1.0, 0.02, 0.1], pos=[0, 0.6, 0.1])
        world.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.02, 1.0, 0.1], pos=[0.6, 0, 0.1])
    body = world.add_body(name="robot", pos=[0, 0, 0.12])
    body.add_freejoint()
    body.add_geom(
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[BALL_RADIUS_M, 0, 0],
        rgba=[0.9, 0.5, 0.1, 1],
        mass=1.0,
    )
    leg = body.add_body(name="leg", pos=[0.0, 0.1, 0.0])
    leg.add_joint(
        name="leg",
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=[1, 0, 0],
        range=[-1, 1],
        armature=1e-4,
        damping=0.002,
    )
    leg.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, 0, 0, 0.08, 0],
        size=[0.01, 0, 0],
        mass=0.05,
        contype=0,
        conaffinity=0,
    )
    wheel = body.add_body(name="wheel", pos=[0, -0.1, 0])
    wheel.add_joint(
        name="wheel", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0], armature=1e-4, damping=0.001
    )
    wheel.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.03, 0.01, 0],
        mass=0.05,
        euler=[90, 0, 0],
        contype=0,
        conaffinity=0,
    )
    for side, yaw in (("left", 20.0), ("right", -20.0)):
        a = math.radians(yaw)
        # The rangefinder looks along the site's z axis: tilt z onto +x, then turn by yaw.
        quat = np.zeros(4)
        pitch = np.array([math.cos(math.pi / 4), 0, math.sin(math.pi / 4), 0])
        mujoco.mju_mulQuat(quat, np.array([math.cos(a / 2), 0, 0, math.sin(a / 2)]), pitch)
        body.add_site(name=f"ir_{side}", pos=[0.1 * math.cos(a), 0.1 * math.sin(a), 0], quat=quat)
        spec.add_sensor(
            name=f"IR {side}",
            type=mujoco.mjtSensor.mjSENS_RANGEFINDER,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"ir_{side}",
            cutoff=IR_CUTOFF_M,
            intprm=[1, 0, 0],
        )  # data: distance only
    spec.add_actuator(
        name="leg",
        target="leg",
        trntype=mujoco.mjtTrn.mjTRN_JOINT,
        gainprm=[2.0] + [0] * 9,
        biasprm=[0, -2.0, -0.1] + [0] * 7,
        biastype=mujoco.mjtBias.mjBIAS_AFFINE,
        ctrlrange=[-1, 1],
        ctrllimited=1,
    )
    return spec.compile()


class ToySimulation:
    """A SimulationLike with the robot package's interface, on the toy model."""

    def __init__(
        self,
        arena: str = "flat",
        controller=None,
        posture: str = "transformed",
        pose=None,
        *,
        wheels: str = "friction",
        mechanics: str = "lab",
    ) -> None:
        self.arena = arena
        self.wheels = wheels  # what it was built with (the toy has one model for all)
        self.mechanics = mechanics
        self.model = toy_model(arena)
        self.data = mujoco.MjData(self.model)
        self._state_size = mujoco.mj_stateSize(self.model, mujoco.mjtState.mjSTATE_INTEGRATION)
        self.controller = controller
        self.inputs = [-1.0, -1.0, 0.0, 0.0, 0.0]
        self.ir_drives_inputs = False
        self.posture = posture
        self.pose0 = pose
        self.motors = np.zeros(7)
        self.diverge_at: float | None = None  # tests set this to provoke a divergence
        self.reset()

    @property
    def controller(self) -> Any:
        return self._controller

    @controller.setter
    def controller(self, controller: Any) -> None:
        """As robot.Simulation: a new controller starts a new trace."""
        self._controller = controller
        self._new_trace()

    def _new_trace(self) -> None:
        names = getattr(self._controller, "neurons", tr.MOTORS)
        meta = {"toy": self.arena, "arena": self.arena, "model": {"fingerprint": self.fingerprint}}
        self.trace = tr.Trace(tr.neuron_columns(names), self._state_size, meta)

    @property
    def fingerprint(self) -> str:
        return f"toy-{self.arena}-{self.model.nq}"

    def restore(self, trace: tr.Trace, row: int) -> None:
        """As robot.Simulation.restore: exactly where ``row`` of ``trace`` was."""
        if trace.meta.get("model", {}).get("fingerprint") != self.fingerprint:
            raise ValueError("the trace was recorded on another model")
        row %= len(trace)
        values = trace.values(*trace.columns)[row]
        mujoco.mj_setState(
            self.model, self.data, trace.state[row], mujoco.mjtState.mjSTATE_INTEGRATION
        )
        mujoco.mj_forward(self.model, self.data)
        names = tuple(getattr(self._controller, "neurons", ()))
        if names:
            self._controller.set_state([values[trace.index[n]] for n in names])
        self.inputs = [float(values[trace.index[n]]) for n in tr.INPUTS]
        self.ir_drives_inputs = bool(values[trace.index["autonomous"]])
        self.motors = np.array([values[trace.index[n]] for n in tr.MOTORS])
        kept = trace.copy(0, row + 1)
        self._new_trace()
        if kept.columns == self.trace.columns:
            self.trace.extend(kept)

    def take_state(self, other: Any) -> bool:
        """As robot.Simulation.take_state for another robot: the toy keeps no state across a
        rebuilt arena, so it starts at its start pose."""
        return False

    def reset(self) -> None:
        mujoco.mj_resetData(self.model, self.data)
        if self.controller is not None:
            self.controller.reset()  # as robot.Simulation.reset does
        if self.pose0 is not None:
            self.data.qpos[0:2] = self.pose0[:2]
        mujoco.mj_forward(self.model, self.data)
        self._new_trace()

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def pose(self) -> tuple[float, float, float]:
        w, x, y, z = self.data.qpos[3:7]
        yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        return float(self.data.qpos[0]), float(self.data.qpos[1]), yaw

    def set_pose(self, x: float, y: float, yaw: float) -> None:
        """As robot.Simulation: the ball moved there at rest, on the ground's height (resting,
        the soft contact lets it sink about 4 mm: a place would be refused)."""
        self.data.qpos[0:3] = (x, y, BALL_RADIUS_M)
        self.data.qpos[3:7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        self.data.qvel[:] = 0.0
        mujoco.mj_forward(self.model, self.data)

    @property
    def mode(self) -> str:
        i3, i4 = self.inputs[2], self.inputs[3]
        if i4 > 0.5:
            return "dormant"
        return "legged" if i3 > 0.5 else "wheeled"

    @property
    def note(self) -> str:
        return ""

    def _ir_inputs(self) -> tuple[float, float]:
        values = []
        for i in range(2):
            d = float(self.data.sensordata[i])
            p = 0.0 if d < 0 else max(0.0, 1.0 - d / IR_CUTOFF_M)
            values.append(2 * p - 1)
        return values[0], values[1]

    def step(self) -> np.ndarray:
        if self.ir_drives_inputs:
            self.inputs = [*self._ir_inputs(), *list(self.inputs)[2:]]
        if self.controller is not None:
            self.motors = np.asarray(self.controller.step(list(self.inputs)))
        self.data.ctrl[0] = float(self.motors[2])
        # Drive the ball forward with a force standing in for the wheels (about 0.1 m/s).
        target = -0.05 * float(self.motors[3] + self.motors[5])
        self.data.xfrc_applied[1, 0] = 3.0 * (target - float(self.data.qvel[0]))
        for _ in range(round(CONTROL_DT / PHYSICS_DT)):
            mujoco.mj_step(self.model, self.data)
        if self.diverge_at is not None and self.data.time >= self.diverge_at:
            self.data.qpos[0] = np.nan
        self._record()
        return self.motors

    def _record(self) -> None:
        row, state = self.trace._append()  # a Trace's writer, as robot.Simulation uses it
        index = self.trace.index
        x, y, yaw = self.pose
        row[index["run"]] = 0
        row[index["time_s"]] = self.time
        row[index["mode"]] = tr.MODES.index(self.mode)
        row[index["x_m"]], row[index["y_m"]] = x, y
        row[index["z_m"]], row[index["yaw_rad"]] = self.data.qpos[2], yaw
        for name, value in zip(tr.INPUTS, self.inputs, strict=True):
            row[index[name]] = value
        row[index["autonomous"]] = 1.0 if self.ir_drives_inputs else 0.0
        activity = getattr(self._controller, "activity", {})
        for name in self.trace.neurons:
            row[index[name]] = activity.get(name, np.nan)
        for k, side in enumerate(("left", "right")):
            d = float(self.data.sensordata[k])
            row[index[f"ir_{side}_m"]] = d if d >= 0 else np.nan
            row[index[f"ir_{side}_p"]] = 0.0 if d < 0 else max(0.0, 1.0 - d / IR_CUTOFF_M)
        row[index["wall_contacts"]] = 0
        mujoco.mj_getState(self.model, self.data, state, mujoco.mjtState.mjSTATE_INTEGRATION)


def toy_factory(settings, controller) -> ToySimulation:
    return ToySimulation(
        settings.arena,
        controller,
        settings.posture,
        settings.pose,
        wheels=settings.wheels,
        mechanics=settings.mechanics,
    )


def make_lab(**kwargs: Any) -> Any:
    """A started lab on a free port that runs the toy simulation (no robot model to build)."""
    from app import Lab

    return Lab(
        port=0,
        make_simulation=kwargs.pop("make_simulation", toy_factory),
        arenas=("flat", "corner"),
        wheel_models=kwargs.pop("wheel_models", ("friction",)),
        environment_map=False,
        **kwargs,
    ).start()


def toy_trace(rows: int, neurons=("M1", "M2", "M3", "M4", "M5", "M6", "M7"), state_size=3):
    """A robot.Trace of ``rows`` rows: time k * CONTROL_DT, x = k, M1 = -k, state (k, k, k)."""
    from robot import Trace

    trace = Trace(neurons, state_size, {"what": "toy"})
    for k in range(rows):
        row, state = trace._append()
        row[trace.index["time_s"]] = k * CONTROL_DT
        row[trace.index["mode"]] = 2
        row[trace.index["x_m"]] = k
        row[trace.index["M1"]] = -k
        row[trace.index["run"]] = 4
        state[:] = k
    return trace
