"""Where the robot's bodies are drawn: poses between two snapshots, the body a trail follows.

Both robots of the scene (the lab's and the compare ghost) are posed and trailed the same way.
"""

from __future__ import annotations

import mujoco
import numpy as np

TRAIL_SPACING_M = 0.01  # a new trail point after the robot moved this far
TRAIL_MAX_POINTS = 2000
TRAIL_PUSH_HZ = 4.0  # the trail changes slowly; its newest chunk is sent 4 times a second


def quat_to_mat(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) from unit quaternions (n, 4) in wxyz order."""
    q = quat / np.linalg.norm(quat, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def interpolate_poses(
    pos0: np.ndarray, quat0: np.ndarray, pos1: np.ndarray, quat1: np.ndarray, alpha: float
) -> tuple[np.ndarray, np.ndarray]:
    """Body poses a fraction ``alpha`` (0..1) of the way from state 0 to state 1.

    Positions are interpolated linearly, orientations along the shorter arc (normalised
    linear interpolation, accurate for the small rotations of one control period).
    """
    a = float(np.clip(alpha, 0.0, 1.0))
    pos = (1.0 - a) * pos0 + a * pos1
    sign = np.where(np.sum(quat0 * quat1, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    quat = (1.0 - a) * quat0 + a * sign * quat1
    quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
    return pos, quat


def interpolation_alpha(now: float, published: float, dt: float, speed: float) -> float:
    """How far (0..1) the display has moved from the previous snapshot toward the latest."""
    period = dt / speed if speed > 0 else np.inf
    if not np.isfinite(period) or period <= 0:
        return 1.0
    return float(np.clip((now - published) / period, 0.0, 1.0))


def robot_body(model: mujoco.MjModel) -> int:
    """The body the camera follows: the first body with a free joint (else the first moving one)."""
    for j in range(model.njnt):
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            return int(model.jnt_bodyid[j])
    for b in range(1, model.nbody):
        if model.body_weldid[b] != 0:
            return b
    return 0
