"""Hands on the robot, on the loop's side: a push through MuJoCo's ``xfrc_applied`` and
placing the robot at a pose, applied by the loop thread between two control periods.

A page drags the robot: every drag update asks for a force at the grabbed point
(:class:`app.requests.Push`), and the loop keeps applying it over the next periods. The push is
bounded three ways, so that no page can launch the robot or destabilise the simulation: its
force stays below the robot's weight (it can never lift it), it stops along the robot's motion
once the robot moves faster than :data:`PUSH_MAX_SPEED_M_S`, and it ends by itself
:data:`PUSH_HOLD_S` after the page's last update and :data:`PUSH_MAX_S` after it began.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from app.protocols import SimulationLike
from app.requests import Place, Push

# The page sends drag updates about 20 times a second; a push it stops renewing (a closed
# page, a lost connection) ends this long after the last one (wall seconds).
PUSH_HOLD_S = 0.3
# One push lasts at most this long in simulated time; a new drag begins a new push.
PUSH_MAX_S = 2.0
# The force is at most this fraction of the robot's weight: a push never lifts it.
PUSH_WEIGHT_FRACTION = 0.6
# No more force along the robot's motion beyond this speed (it drives at about 0.17 m/s).
PUSH_MAX_SPEED_M_S = 1.0
# The lever arm of a push about the body's centre of mass is at most this (m): the robot's
# radius with its legs out.
PUSH_ARM_M = 0.25


def free_body(model: mujoco.MjModel) -> int:
    """The robot's root: the first body with a free joint (-1 if there is none)."""
    for j in range(model.njnt):
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            return int(model.jnt_bodyid[j])
    return -1


def bounded_force(force: np.ndarray, velocity: np.ndarray, weight_n: float) -> np.ndarray:
    """The force (3,) N a push may apply to a robot of ``weight_n`` moving at ``velocity``
    (3,) m/s: scaled to PUSH_WEIGHT_FRACTION of its weight, and without its component along
    the motion once the robot is faster than PUSH_MAX_SPEED_M_S."""
    f = np.array(force, dtype=float)
    size = float(np.linalg.norm(f))
    limit = PUSH_WEIGHT_FRACTION * weight_n
    if size > limit > 0.0:
        f *= limit / size
    speed = float(np.linalg.norm(velocity))
    if speed > PUSH_MAX_SPEED_M_S:
        along = velocity / speed
        component = float(f @ along)
        if component > 0.0:
            f -= component * along
    return f


def push_wrench(point: np.ndarray, force: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """``xfrc_applied`` (6,) for ``force`` at ``point``: the force and its torque about the
    body's centre of mass, with the lever arm limited to PUSH_ARM_M."""
    arm = np.asarray(point, float) - centre
    length = float(np.linalg.norm(arm))
    if length > PUSH_ARM_M:
        arm *= PUSH_ARM_M / length
    return np.concatenate([force, np.cross(arm, force)])


@dataclass
class _Active:
    point: np.ndarray  # (3,) m, world
    force: np.ndarray  # (3,) N, world, as asked
    began: float  # simulated s
    renewed: float  # wall s
    applied: np.ndarray | None = None  # (3,) N, the force of the last period


class Hands:
    """The push in progress and the placing of the robot; used by the loop thread only."""

    def __init__(self) -> None:
        self._active: _Active | None = None
        self._data: Any = None  # the MjData the push was applied to
        self._spent = False  # the push ran its longest time: renewals wait for its end

    def request(self, request: Push, sim_time: float, now: float) -> None:
        """Begin, renew or end a push (``now``: wall time)."""
        if request.force is None or request.point is None:
            self._active = None
            self._spent = False
            return
        if self._spent:
            return
        point, force = np.array(request.point), np.array(request.force)
        if self._active is None:
            self._active = _Active(point, force, sim_time, now)
        else:
            self._active.point, self._active.force, self._active.renewed = point, force, now

    def end(self) -> None:
        """End the push; the next period runs without it."""
        self._active = None
        self._spent = False

    def clear(self) -> None:
        """Forget the push (after a reset or a new model: the new data has no force on it)."""
        self._active = None
        self._data = None
        self._spent = False

    def before_step(self, sim: Any, now: float) -> None:
        """Write the push (or its end) into ``sim.data.xfrc_applied`` for the coming period."""
        model, data = sim.model, sim.data
        body = free_body(model)
        active = self._active
        if active is not None and float(sim.time) - active.began >= PUSH_MAX_S:
            active = self._active = None
            self._spent = True
        if active is not None and now - active.renewed > PUSH_HOLD_S:
            active = self._active = None
        if body < 0:
            return
        if active is None:
            if self._data is data:
                data.xfrc_applied[body] = 0.0
                self._data = None
            return
        weight = float(model.body_subtreemass[body]) * float(np.linalg.norm(model.opt.gravity))
        velocity = np.array(data.qvel[model.jnt_dofadr[model.body_jntadr[body]] :][:3])
        force = bounded_force(active.force, velocity, weight)
        data.xfrc_applied[body] = push_wrench(active.point, force, data.xipos[body])
        active.applied = force
        self._data = data

    def shown(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(point, force) of the push applied in the last period, for the page's arrow."""
        active = self._active
        if active is None or active.applied is None:
            return None
        return active.point.copy(), active.applied.copy()


def place(sim: SimulationLike, request: Place) -> tuple[float, float, float]:
    """Put the robot at the requested pose, at rest, keeping its joints (``sim.set_pose``:
    on the ground's height, in its posture); returns the pose (x m, y m, yaw rad)."""
    x, y, yaw = sim.pose
    if request.x is not None and request.y is not None:
        x, y = request.x, request.y
    if request.yaw_deg is not None:
        yaw = math.radians(request.yaw_deg)
    sim.set_pose(x, y, yaw)
    return x, y, yaw
