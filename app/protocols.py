"""The small interface the lab needs from the simulation.

The lab is written against :class:`SimulationLike`, not against ``robot.Simulation``
directly, so that it can be exercised with any compiled MuJoCo model; what it needs from the
controller is :class:`neuro.ControllerLike`, written down once in ``neuro``.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import mujoco

from neuro import ControllerLike


@runtime_checkable
class SimulationLike(Protocol):
    """The simulation the lab drives; one call of ``step`` is one control period."""

    model: mujoco.MjModel
    data: mujoco.MjData
    inputs: Any
    ir_drives_inputs: bool
    controller: ControllerLike
    trace: Any
    """A :class:`robot.Trace` that gains one row per ``step`` (the lab takes and clears them);
    a new one on ``reset`` and on a controller change."""

    def step(self) -> Any: ...

    def reset(self) -> Any: ...

    @property
    def pose(self) -> tuple[float, float, float]:
        """(x m, y m, yaw rad) of the robot's body."""
        ...

    def set_pose(self, x: float, y: float, yaw: float) -> None:
        """Move the robot to (x, y, yaw) at rest, keeping its posture."""
        ...

    def restore(self, trace: Any, row: int) -> None:
        """Put the simulation where it was at ``row`` of ``trace`` (see ``robot.Simulation``)."""
        ...

    @property
    def time(self) -> float: ...

    @property
    def mode(self) -> str: ...
