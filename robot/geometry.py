"""Exact self-intersection check of the robot's parts.

MuJoCo collides meshes by their convex hulls, and a hemispherical shell's hull is a solid half
ball, so the robot's parts do not collide with each other in the simulation (see
:mod:`robot.model`). Whether a leg or a wheel passes through a shell wall, or through another
leg, is checked here against the true thin-walled, slotted shells instead.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from robot.model import LEG_NAMES, RobotParams, leg_layout

if TYPE_CHECKING:
    import mujoco

#: Sample points per leg axis and per wheel rim.
N_AXIS = 24
N_RIM = 24


def _frame(data: mujoco.MjData, body_id: int) -> tuple[np.ndarray, np.ndarray]:
    return data.xpos[body_id].copy(), data.xmat[body_id].reshape(3, 3).copy()


def part_points(
    model: mujoco.MjModel, data: mujoco.MjData, params: RobotParams
) -> dict[str, tuple[np.ndarray, float]]:
    """World points sampled on each leg axis and wheel rim, with the part's radius (m)."""
    parts: dict[str, tuple[np.ndarray, float]] = {}
    for name in LEG_NAMES:
        g = model.geom(f"leg_{name}")
        pos, mat = data.geom_xpos[g.id], data.geom_xmat[g.id].reshape(3, 3)
        half = model.geom_size[g.id][1]
        s = np.linspace(-half, half, N_AXIS)
        parts[f"leg_{name}"] = (pos + s[:, None] * mat[:, 2], float(model.geom_size[g.id][0]))
        wpos, wmat = _frame(data, model.body(f"wheel_{name}").id)
        ang = np.linspace(0, 2 * np.pi, N_RIM, endpoint=False)
        # Wheel disc: rim circle and hub in the plane normal to the axle (body z).
        rim = []
        for r in (0.0, 0.5, 1.0):
            for z in (-1.0, 1.0):
                rim.append(
                    wpos
                    + r
                    * params.wheel_radius
                    * (np.cos(ang)[:, None] * wmat[:, 0] + np.sin(ang)[:, None] * wmat[:, 1])
                    + z * params.wheel_half_width * wmat[:, 2]
                )
        parts[f"wheel_{name}"] = (np.vstack(rim), 0.0)
    return parts


def interpenetrations(
    model: mujoco.MjModel, data: mujoco.MjData, params: RobotParams, margin: float = 0.0
) -> list[str]:
    """Names of part pairs that pass through each other in the current state ([] = none).

    Checks every leg and wheel against the lower shell (with its slots) and the lid, and the
    legs against each other.
    """
    R, t = params.shell_radius, params.shell_thickness
    bpos, bmat = _frame(data, model.body("body").id)
    lpos, lmat = _frame(data, model.body("lid").id)
    legs = leg_layout(params)
    half_w = 0.5 * params.slot_width
    found = []
    parts = part_points(model, data, params)
    for part, (pts, rad) in parts.items():
        pb = (pts - bpos) @ bmat  # body frame
        r = np.linalg.norm(pb, axis=1)
        in_wall = (r > R - t - rad - margin) & (r < R + rad + margin) & (pb[:, 2] < rad)
        in_slot = np.zeros(len(pb), dtype=bool)
        for leg in legs:
            rel = pb - leg.hip_pos
            in_slot |= (np.abs(rel @ leg.hip_axis) < half_w - rad) & (
                np.linalg.norm(rel, axis=1) < leg.sweep_radius
            )
        if np.any(in_wall & ~in_slot):
            found.append(f"{part}/shell_lower")
        # Lid: sphere centre in the lid frame is at (R, 0, 0).
        pl = (pts - lpos) @ lmat - np.array([R, 0.0, 0.0])
        rl = np.linalg.norm(pl, axis=1)
        if np.any((rl > R - t - rad - margin) & (rl < R + rad + margin) & (pl[:, 2] > -rad)):
            found.append(f"{part}/shell_upper")
    names = list(LEG_NAMES)
    for i in range(3):
        for j in range(i + 1, 3):
            a, ra = parts[f"leg_{names[i]}"]
            b, rb = parts[f"leg_{names[j]}"]
            d = np.min(np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2))
            if d < ra + rb + margin:
                found.append(f"leg_{names[i]}/leg_{names[j]}")
            for wa, wb in ((names[i], names[j]), (names[j], names[i])):
                w, _ = parts[f"wheel_{wa}"]
                leg_pts, rl_ = parts[f"leg_{wb}"]
                if np.min(np.linalg.norm(w[:, None, :] - leg_pts[None, :, :], axis=2)) < rl_:
                    found.append(f"wheel_{wa}/leg_{wb}")
            wa_pts, _ = parts[f"wheel_{names[i]}"]
            wb_pts, _ = parts[f"wheel_{names[j]}"]
            if np.min(np.linalg.norm(wa_pts[:, None, :] - wb_pts[None, :, :], axis=2)) < 0.004:
                found.append(f"wheel_{names[i]}/wheel_{names[j]}")
    return found


def max_part_radius(model: mujoco.MjModel, data: mujoco.MjData, params: RobotParams) -> float:
    """Largest distance of any leg or wheel point from the sphere centre (m); below the
    inner shell radius when the robot is closed."""
    bpos = data.xpos[model.body("body").id]
    return max(
        float(np.max(np.linalg.norm(pts - bpos, axis=1))) + r
        for pts, r in part_points(model, data, params).values()
    )
