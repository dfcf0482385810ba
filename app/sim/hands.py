"""Hands on the robot, on the loop's side: a push through MuJoCo's ``xfrc_applied`` and
placing the robot at a pose, applied by the loop thread between two control periods.

A page drags the robot: every drag update asks for a force at the grabbed point
(:class:`app.sim.requests.Push`), and the loop keeps applying it over the next periods. The push is
bounded so that no page can launch the robot, tip it or destabilise the simulation: its force
stays below the robot's weight (it can never lift it), it stops along the robot's motion once
the robot moves faster than :data:`PUSH_MAX_SPEED_M_S`, and it ends by itself
:data:`PUSH_HOLD_S` after the page's last update and :data:`PUSH_MAX_S` after it began. A robot
standing on its wheels or legs gets at most :data:`PUSH_ENERGY_J` of work from the pushes
(refilled at :data:`PUSH_ENERGY_PER_S`, so that drags restarted one after another cannot pump
it over), and a push lets go of it once it leans more than :data:`PUSH_MAX_LEAN_DEG`.

A place that would put the robot inside a wall or an obstacle (MuJoCo would throw it out) is
refused and leaves the robot where it was.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from app.sim.protocols import SimulationLike
from app.sim.requests import Place, Push

# The page sends drag updates about 20 times a second; a push it stops renewing (a closed
# page, a lost connection) ends this long after the last one (wall seconds).
PUSH_HOLD_S = 0.3
# One push lasts at most this long in simulated time; a new drag begins a new push.
PUSH_MAX_S = 2.0
# The force is at most this fraction of the robot's weight: a push never lifts it.
PUSH_WEIGHT_FRACTION = 0.6
# No more force along the robot's motion beyond this speed (it drives at about 0.17 m/s).
PUSH_MAX_SPEED_M_S = 1.0
# The energy a page's pushes may give the robot: at most PUSH_ENERGY_J at once (the work of
# a full-force push at the top of the robot tips it from about 0.9 J), refilled at
# PUSH_ENERGY_PER_S, so that drags restarted one after another cannot pump the robot over.
PUSH_ENERGY_J = 0.4
PUSH_ENERGY_PER_S = 0.2
# A push lets go of a robot on its wheels or legs that leans more than this (deg): held
# against a pivot, even a fifth of its weight pushes it over slowly, doing little work.
PUSH_MAX_LEAN_DEG = 10.0
# A place is refused when the robot would be deeper than this (m) inside something.
PLACE_TOLERANCE_M = 0.002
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


def stands(sim: Any) -> bool:
    """Whether the robot stands on its wheels or legs and can be pushed over: a simulation
    that senses its tilt (``robot.Simulation``'s ``sensors``), not closed into a sphere. The
    closed sphere rolls (its lean means nothing) and cannot tip; so does a bare ball."""
    if getattr(sim, "mode", "dormant") == "dormant":
        return False
    return "tilt" in getattr(sim, "sensors", {})


def lean_deg(xmat: np.ndarray) -> float:
    """How far (deg) a body's z axis leans from the vertical, from its rotation matrix (9,)."""
    z = float(np.clip(np.asarray(xmat).reshape(3, 3)[2, 2], -1.0, 1.0))
    return math.degrees(math.acos(z))


def push_wrench(point: np.ndarray, force: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """``xfrc_applied`` (6,) for ``force`` at ``point``: the force and its torque about the
    body's centre of mass, with the lever arm limited to PUSH_ARM_M."""
    arm = np.asarray(point, float) - centre
    length = float(np.linalg.norm(arm))
    if length > PUSH_ARM_M:
        arm *= PUSH_ARM_M / length
    return np.concatenate([force, np.cross(arm, force)])


def scaled_to_budget(
    force: np.ndarray, velocity: np.ndarray, mass: float, dt: float, budget: float
) -> np.ndarray:
    """``force`` scaled so that the work it does on a free ``mass`` moving at ``velocity``
    over ``dt`` (``f.v dt + |f|^2 dt^2 / 2m``, an upper bound) stays within ``budget`` J."""
    if budget <= 0.0:
        return np.zeros(3)
    gain = float(force @ velocity) * dt
    quadratic = float(force @ force) * dt * dt / (2.0 * mass)
    cost = max(gain, 0.0) + quadratic
    if cost <= budget:
        return force
    return force * (budget / cost)


def body_twist(model: mujoco.MjModel, data: mujoco.MjData, body: int) -> np.ndarray:
    """(6,) the body's (linear, angular) velocity at its centre of mass, world frame."""
    rot_lin = np.zeros(6)
    mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, body, rot_lin, 0)
    return np.concatenate([rot_lin[3:], rot_lin[:3]])


@dataclass
class _Active:
    point: np.ndarray  # (3,) m, world
    force: np.ndarray  # (3,) N, world, as asked
    began: float  # simulated s
    renewed: float  # wall s
    applied: np.ndarray | None = None  # (3,) N, the force of the last period


class Hands:
    """The push in progress and the placing of the robot; used by the loop thread only.

    ``period_s``: the simulated time between two calls of :meth:`before_step` (one control
    period), for the energy a push may give in the coming one.
    """

    def __init__(self, period_s: float = 0.04) -> None:
        self._active: _Active | None = None
        self._data: Any = None  # the MjData the push was applied to
        self._spent = False  # the push ran its longest time: renewals wait for its end
        self.period_s = period_s
        self.energy = PUSH_ENERGY_J  # J the pushes may still give the robot
        self._clock: float | None = None  # simulated time of the last period seen
        # (wrench, twist at its start) of the last period's push, to charge the work it did
        self._last: tuple[np.ndarray, np.ndarray] | None = None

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
        self._last, self._clock = None, None
        self.energy = PUSH_ENERGY_J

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
        twist = self._account(model, data, body, float(sim.time))
        if active is None:
            if self._data is data:
                data.xfrc_applied[body] = 0.0
                self._data = None
            return
        mass = float(model.body_subtreemass[body])
        weight = mass * float(np.linalg.norm(model.opt.gravity))
        force = bounded_force(active.force, twist[:3], weight)
        if stands(sim):
            force = scaled_to_budget(force, twist[:3], mass, self.period_s, self.energy)
            if lean_deg(data.xmat[body]) > PUSH_MAX_LEAN_DEG:
                force = np.zeros(3)  # a hand lets go of a robot that is falling over
        wrench = push_wrench(active.point, force, data.xipos[body])
        data.xfrc_applied[body] = wrench
        self._last = (wrench, twist)
        active.applied = force
        self._data = data

    def _account(self, model: Any, data: Any, body: int, sim_time: float) -> np.ndarray:
        """Refill the energy budget for the simulated time since the last period and take
        from it the work the last period's push did (its wrench times the mean of the body's
        twist before and after); returns the twist now."""
        twist = body_twist(model, data, body)
        last, self._last = self._last, None
        elapsed = 0.0 if self._clock is None else max(sim_time - self._clock, 0.0)
        self._clock = sim_time
        work = 0.0
        if last is not None and self._data is data:
            wrench, before = last
            work = max(float(wrench @ (before + twist)) * 0.5 * elapsed, 0.0)
        self.energy = min(PUSH_ENERGY_J, self.energy + PUSH_ENERGY_PER_S * elapsed - work)
        return twist

    def shown(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(point, force) of the push applied in the last period, for the page's arrow."""
        active = self._active
        if active is None or active.applied is None:
            return None
        return active.point.copy(), active.applied.copy()


def place(sim: SimulationLike, request: Place) -> tuple[float, float, float]:
    """Put the robot at the requested pose, at rest, keeping its joints (``sim.set_pose``:
    on the ground's height, in its posture); returns the pose (x m, y m, yaw rad).

    Raises:
        ValueError: the robot would be inside a wall or an obstacle there (MuJoCo would push
            it out at once, throwing it across the arena); the robot stays where it was.
    """
    x, y, yaw = sim.pose
    if request.x is not None and request.y is not None:
        x, y = request.x, request.y
    if request.yaw_deg is not None:
        yaw = math.radians(request.yaw_deg)
    depth = depth_at(sim, x, y, yaw)
    if depth > PLACE_TOLERANCE_M:
        raise ValueError(
            f"the robot would be {depth * 1000:.0f} mm inside a wall or an obstacle at "
            f"({x:.2f}, {y:.2f}); choose a free spot"
        )
    sim.set_pose(x, y, yaw)
    return x, y, yaw


def depth_at(sim: SimulationLike, x: float, y: float, yaw: float) -> float:
    """How deep (m) the robot would reach into anything at (x, y, yaw) in its posture
    (:func:`penetration_m` after ``sim.set_pose``); the robot is left as it was. A place, a
    Reset and a rebuilt arena ask this before they put the robot anywhere: MuJoCo pushes a
    robot out of what it is inside at once, throwing it across the arena."""
    model, data = sim.model, sim.data
    kind = mujoco.mjtState.mjSTATE_INTEGRATION
    before = np.empty(mujoco.mj_stateSize(model, kind))
    mujoco.mj_getState(model, data, before, kind)
    sim.set_pose(x, y, yaw)  # runs mj_forward: the contacts are those of the new pose
    depth = penetration_m(model, data)
    mujoco.mj_setState(model, data, before, kind)
    mujoco.mj_forward(model, data)
    return depth


def start_depth(sim: SimulationLike) -> float | None:
    """How deep (m) the robot would be inside an obstacle at its start pose (:func:`depth_at`),
    or None where it would be free (or it has no start pose): a Reset and a rebuilt arena are
    refused where the start itself is blocked."""
    start = getattr(sim, "start_pose", None)
    if start is None:
        return None
    depth = depth_at(sim, *(float(v) for v in start))
    return depth if depth > PLACE_TOLERANCE_M else None


def penetration_m(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """How deep (m) the robot reaches into anything that is not part of it, in the contacts of
    the last ``mj_forward``; 0 if it touches nothing."""
    root = free_body(model)
    if root < 0 or data.ncon == 0:
        return 0.0
    geoms = data.contact.geom[: data.ncon]
    mine = model.body_rootid[model.geom_bodyid[geoms]] == root
    between = mine[:, 0] != mine[:, 1]  # the robot against something else
    if not between.any():
        return 0.0
    return max(0.0, -float(data.contact.dist[: data.ncon][between].min()))
