"""What the lab needs from the simulation (:class:`SimulationLike`).

The lab is written against :class:`SimulationLike`, not against ``robot.Simulation``
directly, so that it can be exercised with any compiled MuJoCo model; what it needs from the
controller is :class:`neuro.ControllerLike`, written down once in ``neuro``.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import mujoco

from neuro import ControllerLike
from robot.trace import Trace


@runtime_checkable
class SimulationLike(Protocol):
    """The simulation the lab drives; one call of ``step`` is one control period."""

    model: mujoco.MjModel
    data: mujoco.MjData
    inputs: Any
    """I1..I5 (five numbers); with ``ir_drives_inputs`` each ``step`` overwrites I1 and I2
    from the IR sensors, so they are what the controller received in the last period."""
    ir_drives_inputs: bool
    controller: ControllerLike
    trace: Trace
    """A :class:`robot.Trace` that gains one row per ``step`` (the lab takes and clears them);
    a new one on ``reset`` and on a controller change."""

    @property
    def wheels(self) -> str:
        """The omni wheel model it was built with (``"friction"``, ``"rollers"``)."""
        ...

    @property
    def mechanics(self) -> str:
        """The mechanics it was built with (``"lab"``, ``"paper"``)."""
        ...

    @property
    def fingerprint(self) -> str:
        """A short hash of its MuJoCo model (a recorded run names the model it ran on)."""
        ...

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

    def take_state(self, other: Any) -> bool:
        """Put the robot where it is in ``other`` (the simulation this one replaces, same robot,
        another arena); False, changing nothing, when it cannot (another robot)."""
        ...

    @property
    def time(self) -> float:
        """Simulated time (s)."""
        ...

    @property
    def mode(self) -> str: ...

    @property
    def note(self) -> str:
        """One sentence on why the robot does not do what its inputs ask (it stays closed on
        a slope, it rights itself after a tip), or ""."""
        ...
