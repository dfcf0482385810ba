"""Where the robot's IR sensors look, in world coordinates, for drawing them: the lab's scene
and the videos of :mod:`robot.render` draw the same rays.
"""

from __future__ import annotations

import mujoco
import numpy as np

#: Length drawn for an IR ray that sees nothing, when the sensor has no cutoff of its own (m).
DEFAULT_IR_RANGE_M = 0.5


def rangefinders(model: mujoco.MjModel) -> list[tuple[str, int, int, float]]:
    """(name, site id, sensordata address, cutoff) of every rangefinder mounted on a site."""
    found = []
    for i in range(model.nsensor):
        if model.sensor_type[i] != mujoco.mjtSensor.mjSENS_RANGEFINDER:
            continue
        if model.sensor_objtype[i] != mujoco.mjtObj.mjOBJ_SITE:
            continue
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SENSOR, i) or f"ir{i}"
        found.append(
            (
                name,
                int(model.sensor_objid[i]),
                int(model.sensor_adr[i]),
                float(model.sensor_cutoff[i]),
            )
        )
    return found


def ir_rays(
    model: mujoco.MjModel, data: mujoco.MjData
) -> tuple[tuple[str, ...], np.ndarray, np.ndarray, np.ndarray]:
    """IR rays as measured: names, origins (n, 3), ends (n, 3) and distances (n,).

    A MuJoCo rangefinder looks along the +z axis of its site; a reading of -1 means nothing
    within range, drawn at the sensor's cutoff (or DEFAULT_IR_RANGE_M).
    """
    finders = rangefinders(model)
    n = len(finders)
    origins = np.zeros((n, 3))
    ends = np.zeros((n, 3))
    dist = np.full(n, -1.0)
    for k, (_, sid, adr, cutoff) in enumerate(finders):
        origin = data.site_xpos[sid]
        direction = data.site_xmat[sid].reshape(3, 3)[:, 2]
        d = float(data.sensordata[adr])
        length = d if d >= 0 else (cutoff if cutoff > 0 else DEFAULT_IR_RANGE_M)
        origins[k] = origin
        ends[k] = origin + length * direction
        dist[k] = d
    return tuple(f[0] for f in finders), origins, ends, dist
