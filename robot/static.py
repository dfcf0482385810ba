"""Contents of ``static_models/``: shell meshes and stand-alone MJCF files of the robot."""

from __future__ import annotations

import io

import mujoco

from robot.meshes import shell_meshes
from robot.model import START_CLEARANCE, WHEEL_MODELS, RobotParams, build_spec


def _keyframes(spec: mujoco.MjSpec, p: RobotParams) -> None:
    """Keyframes "dormant" and "transformed" (closed sphere / standing on the wheels)."""
    model = spec.compile()
    for name in ("dormant", "transformed"):
        qpos = model.qpos0.copy()
        ctrl = [0.0] * model.nu
        if name == "transformed":
            qpos[2] = p.stance_height + START_CLEARANCE
            for leg in ("rear", "left", "right"):
                qpos[model.jnt_qposadr[model.joint(f"leg_{leg}").id]] = p.leg_stance_angle
                ctrl[model.actuator(f"leg_{leg}").id] = p.leg_stance_angle
            qpos[model.jnt_qposadr[model.joint("body_hinge").id]] = p.lid_open_angle
            ctrl[model.actuator("body_hinge").id] = p.lid_open_angle
        else:
            qpos[2] = p.shell_radius + START_CLEARANCE
        spec.add_key(name=name, qpos=qpos.tolist(), ctrl=ctrl)


def generate(params: RobotParams | None = None) -> dict[str, bytes]:
    """Every file of ``static_models/`` by relative path."""
    p = params or RobotParams()
    files: dict[str, bytes] = {}
    for stem, mesh in shell_meshes(p).items():
        buf = io.BytesIO()
        mesh.export(buf, file_type="stl")
        files[f"meshes/{stem}.stl"] = buf.getvalue()
    for wheels in WHEEL_MODELS:
        spec, _ = build_spec(p, wheels, "flat", meshdir="meshes")
        spec.assets = {k.removeprefix("meshes/"): v for k, v in files.items()}
        _keyframes(spec, p)
        files[f"trisphere_{wheels}.xml"] = spec.to_xml().encode()
    return files
