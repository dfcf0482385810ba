"""A :class:`robot.Simulation`'s robot put down at rest: at its start (standing on its wheels
or closed) or moved to a pose (:meth:`~robot.Simulation.set_pose`). The batch engine
(:mod:`robot.batch`) starts its trials the same way."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import mujoco
import numpy as np

from robot.arenas import ArenaConfig
from robot.model import START_CLEARANCE, ground_plane
from robot.params import RobotParams
from robot.sim_model import Addresses


class Robot(Protocol):
    """What putting the robot down reads of its simulation (``robot.Simulation``)."""

    model: mujoco.MjModel
    data: mujoco.MjData
    params: RobotParams
    addresses: Addresses
    start: str
    arena: str
    arena_config: ArenaConfig


def set_posture(sim: Robot, pose: Sequence[float]) -> np.ndarray:
    """``sim``'s robot in its start posture (``sim.start``) at ``pose``, its actuators holding
    it there; returns the leg targets (rad; rear, left, right)."""
    m, d, p, a = sim.model, sim.data, sim.params, sim.addresses
    transformed = sim.start == "transformed"
    legs = np.full(3, p.leg_stance_angle if transformed else 0.0)
    lid = p.lid_open_angle if transformed else 0.0
    d.qpos[a.q_leg] = legs
    d.qpos[a.q_lid] = lid
    place(sim, pose, transformed)
    d.ctrl[:] = 0.0
    d.ctrl[a.a_leg] = legs
    d.ctrl[a.a_lid] = lid
    mujoco.mj_forward(m, d)
    return legs.copy()


def place(sim: Robot, pose: Sequence[float], standing: bool) -> None:
    """The body at rest at ``pose`` (x, y, yaw), :data:`START_CLEARANCE` above the ground
    along its normal: a standing robot with its axis on the normal (on its three wheels
    on a slope), the closed sphere upright (it then rolls to its rest on the slope)."""
    d, p = sim.data, sim.params
    x, y, yaw = (float(v) for v in pose)
    h, slope = ground_plane(sim.arena, x, y, math.inf, sim.arena_config)
    normal = (math.sin(slope), 0.0, math.cos(slope))
    lift = (p.stance_height if standing else p.shell_radius) + START_CLEARANCE
    d.qpos[0:3] = [x + lift * normal[0], y, h + lift * normal[2]]
    upright = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    if standing and slope:
        on_slope = np.array([math.cos(slope / 2), 0.0, math.sin(slope / 2), 0.0])
        mujoco.mju_mulQuat(upright, on_slope, upright.copy())
    d.qpos[3:7] = upright
    d.qvel[:] = 0.0
