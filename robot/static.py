"""Contents of ``static_models/``: shell meshes and stand-alone MJCF files of the robot in every
arena, which a stock MuJoCo viewer opens (``python -m mujoco.viewer --mjcf FILE``)."""

from __future__ import annotations

import io

import mujoco

from robot.arenas import ARENAS
from robot.meshes import shell_meshes
from robot.model import SHAPED_GROUND_ARENAS, WHEEL_MODELS, RobotParams, build_spec


def _keyframes(spec: mujoco.MjSpec, wheels: str, arena: str) -> None:
    """Keyframes "dormant" and "transformed" (closed sphere / standing on the wheels) at the
    arena's start, in the posture :class:`robot.Simulation` starts from."""
    from robot.simulation import Simulation

    for start in ("dormant", "transformed"):
        sim = Simulation(arena=arena, wheels=wheels, start=start, record=False)
        m, d = sim.model, sim.data
        key: dict[str, object] = {"qpos": d.qpos.tolist(), "ctrl": d.ctrl.tolist()}
        if m.nmocap:
            key |= {"mpos": d.mocap_pos.ravel().tolist(), "mquat": d.mocap_quat.ravel().tolist()}
        spec.add_key(name=start, **key)


def file_name(wheels: str, arena: str) -> str:
    """``trisphere_<wheels>.xml`` on flat ground, ``trisphere_<wheels>_<arena>.xml`` else."""
    return f"trisphere_{wheels}.xml" if arena == "flat" else f"trisphere_{wheels}_{arena}.xml"


STATIC_MODELS = tuple(
    (wheels, arena)
    for arena in ARENAS
    for wheels in WHEEL_MODELS
    if not (wheels == "friction" and arena in SHAPED_GROUND_ARENAS)
)
"""(wheels, arena) of every MJCF file. The friction wheels on shaped ground (the ramp) roll on
ground planes the simulation lays under them before every step (robot.model.WheelGrounds);
a stock viewer steps without that, so their file would show another robot and is not made."""


def generate(params: RobotParams | None = None) -> dict[str, bytes]:
    """Every file of ``static_models/`` by relative path: the shell meshes and the robot in
    each of :data:`STATIC_MODELS` (the arena's default configuration)."""
    p = params or RobotParams()
    files: dict[str, bytes] = {}
    for stem, mesh in shell_meshes(p).items():
        buf = io.BytesIO()
        mesh.export(buf, file_type="stl")
        files[f"meshes/{stem}.stl"] = buf.getvalue()
    for wheels, arena in STATIC_MODELS:
        spec, _ = build_spec(p, wheels, arena, meshdir="meshes")
        spec.assets = {k.removeprefix("meshes/"): v for k, v in files.items()}
        _keyframes(spec, wheels, arena)
        files[file_name(wheels, arena)] = spec.to_xml().encode()
    return files
