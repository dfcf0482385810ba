"""The compiled model of a :class:`robot.Simulation`: building it (with a :class:`ModelError`
that names what is wrong), where its sensors, actuators, joints and walls are
(:class:`Addresses`), its fingerprint, and the settings of a recorded run (for
:meth:`robot.Simulation.from_trace`)."""

from __future__ import annotations

import hashlib
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import mujoco
import numpy as np

import neuro
from robot import trace as tr
from robot.arenas import WALL_BIT, ArenaConfig
from robot.model import LEG_NAMES, RobotParams

S = TypeVar("S")


class ModelError(ValueError):
    """The robot model cannot be built: a mesh file of ``static_models/`` is missing or
    unreadable, or MuJoCo refuses the model."""


def _missing_meshes(spec: mujoco.MjSpec) -> list[str]:
    """The mesh files of ``spec`` that are neither in its assets nor in its mesh folder, in
    the spec's order."""
    folder, assets = Path(spec.meshdir), spec.assets
    return [m.file for m in spec.meshes if m.file not in assets and not (folder / m.file).is_file()]


def compile_model(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """``spec`` compiled, or a :class:`ModelError` that says how to mend it."""
    try:
        return spec.compile()
    except ValueError as exc:
        missing = _missing_meshes(spec)
        if missing:  # named by us: which file MuJoCo reports first is its own affair
            detail = f"missing {', '.join(missing)} in {spec.meshdir}"
        else:
            detail = " ".join(str(exc).removeprefix("Error: ").split())
        raise ModelError(
            f"cannot build the robot model ({detail}); "
            "run `python scripts/make_meshes.py` to regenerate static_models/"
        ) from exc


def fingerprint(spec: mujoco.MjSpec, model: mujoco.MjModel) -> str:
    """A short hash of everything that makes a model: its MJCF (without the machine's mesh
    path) and the mesh vertices."""
    xml = re.sub(r'meshdir="[^"]*"', "", spec.to_xml())
    h = hashlib.sha256(xml.encode())
    h.update(np.ascontiguousarray(model.mesh_vert, dtype=np.float32).tobytes())
    return h.hexdigest()[:16]


class Addresses:
    """Where the closed loop finds what it reads and drives in a compiled model, looked up by
    name once: ``s_*`` slices and ``i_*`` indexes of ``sensordata``, ``a_*`` actuator ids,
    ``q_*`` ``qpos`` addresses, and the arena's wall and obstacle geoms. The simulation and the
    batch engine (:mod:`robot.batch`) read them here, so each is named in one place."""

    def __init__(self, m: mujoco.MjModel) -> None:
        def sensor(name: str) -> slice:
            s = m.sensor(name)
            return slice(int(s.adr[0]), int(s.adr[0] + s.dim[0]))

        first, last = LEG_NAMES[0], LEG_NAMES[-1]
        self.s_ir = slice(sensor("ir_left").start, sensor("ir_right").stop)
        self.i_ir = self.s_ir.start
        self.s_acc = sensor("accelerometer")
        self.s_gyro = sensor("gyro")
        self.s_pot = slice(sensor(f"pot_{first}").start, sensor(f"pot_{last}").stop)
        self.i_lid = sensor("pot_body_hinge").start
        wheel = f"wheel_speed_{first}", f"wheel_speed_{last}"
        self.s_wheel = slice(sensor(wheel[0]).start, sensor(wheel[1]).stop)
        self.a_leg = [m.actuator(f"leg_{n}").id for n in LEG_NAMES]
        self.a_lid = m.actuator("body_hinge").id
        self.a_drive = [m.actuator(f"wheel_{n}_drive").id for n in LEG_NAMES]
        self.a_damp = [m.actuator(f"wheel_{n}_damp").id for n in LEG_NAMES]
        #: Every command of a period, written to ``ctrl`` at once.
        self.a_cmd = np.array([*self.a_leg, self.a_lid, *self.a_drive, *self.a_damp])
        self.q_leg = np.array([m.jnt_qposadr[m.joint(f"leg_{n}").id] for n in LEG_NAMES])
        self.q_lid = int(m.jnt_qposadr[m.joint("body_hinge").id])
        #: Per geom: is it a wall or obstacle of the arena (the robot's contacts with them count).
        self.wall_geom = (m.geom_bodyid == 0) & ((m.geom_contype & WALL_BIT) != 0)
        self.has_walls = bool(self.wall_geom.any())
        self.wall_ids = np.flatnonzero(self.wall_geom)
        self.wall_list: list[int] = self.wall_ids.tolist()


def rebuild(make: Callable[..., S], trace: tr.Trace, record: bool) -> S:
    """``make(...)`` (the ``Simulation`` class) called with the settings of the run ``trace``
    recorded, from its metadata: :meth:`robot.Simulation.from_trace` documents the rules and
    the errors."""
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
        return make(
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
