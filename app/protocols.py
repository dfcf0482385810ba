"""The small interfaces the lab needs from the simulation and the controller.

The lab is written against these protocols, not against ``robot.Simulation`` and
``neuro.Controller`` directly, so that it can be exercised with any compiled MuJoCo model and
so that the contract between the packages is written down in one place.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Protocol, runtime_checkable

import mujoco
import numpy as np


@runtime_checkable
class ControllerLike(Protocol):
    """A neural controller: five inputs in, seven motor commands out, one step per period."""

    def step(self, inputs: Sequence[float]) -> np.ndarray:
        """Advance one control period; returns M1..M7, shape (7,), each in [-1, 1]."""
        ...

    def reset(self) -> None: ...

    @property
    def activity(self) -> Mapping[str, float]:
        """Output of every neuron by its paper name ("I1", "H1", "M7", ...)."""
        ...


@runtime_checkable
class SimulationLike(Protocol):
    """The simulation the lab drives; one call of ``step`` is one control period."""

    model: mujoco.MjModel
    data: mujoco.MjData
    inputs: Any
    ir_drives_inputs: bool
    controller: Any
    trace: Any
    """A :class:`robot.Trace` that gains one row per ``step`` (the lab takes and clears them);
    a new one on ``reset`` and on a controller change."""

    def step(self) -> Any: ...

    def reset(self) -> Any: ...

    @property
    def time(self) -> float: ...

    @property
    def mode(self) -> str: ...
