"""What every controller offers the robot and the lab: its kind (:data:`KINDS`) and the members
of :class:`ControllerLike`.

:class:`neuro.Controller` (the paper's network, and any network edited or loaded from a file)
and :class:`neuro.Braitenberg` (the memoryless baseline) both satisfy it; ``robot`` and ``app``
are written against it, so a new baseline only has to provide these members.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol, runtime_checkable

import numpy as np

KINDS = {
    "network": "network",
    "no-memory": "network without MRC memory",
    "braitenberg": "Braitenberg",
}
"""The controllers the lab and the experiments compare, by kind (the one name used in code,
on the command line and in tables) with the label shown in the page and in figures:
the paper's network; the same network without the MRC's recurrent synapses (its memory:
``Controller(mrc_memory=False)``); and the memoryless Braitenberg baseline."""


@runtime_checkable
class ControllerLike(Protocol):
    """A neural controller: five inputs I1..I5 in, seven motor neurons M1..M7 out, one
    synchronous update per control period."""

    @property
    def kind(self) -> str:
        """A key of :data:`neuro.KINDS` (``"network"``, ``"no-memory"``, ``"braitenberg"``)."""
        ...

    @property
    def name(self) -> str:
        """The label shown in the page and in figures."""
        ...

    @property
    def neurons(self) -> tuple[str, ...]:
        """Every neuron by name, inputs first (the order of :attr:`output`)."""
        ...

    @property
    def groups(self) -> Mapping[str, tuple[str, ...]]:
        """Neuron names by module (``"input"``, ``"MRC"``, ..., ``"motor"``)."""
        ...

    @property
    def without(self) -> frozenset[str]:
        """The modules this controller lacks."""
        ...

    @property
    def optional_synapses(self) -> bool:
        """Whether the network has the synapses the paper leaves out (at weight 0)."""
        ...

    @property
    def connections(self) -> list[tuple[str, str, float]]:
        """Every synapse as (source, target, weight)."""
        ...

    @property
    def activity(self) -> Mapping[str, float]:
        """The output of every neuron by name."""
        ...

    @property
    def output(self) -> np.ndarray:
        """The outputs of :attr:`neurons`, in their order (may be a live view: read, never
        write)."""
        ...

    def step(self, inputs: Sequence[float] | np.ndarray) -> np.ndarray:
        """One update; returns M1..M7, shape (7,), each in [-1, 1]."""
        ...

    def reset(self) -> None:
        """Every neuron back to its initial output."""
        ...

    def set_state(self, outputs: Sequence[float] | np.ndarray) -> None:
        """Every neuron's output, in the order of :attr:`neurons`."""
        ...
