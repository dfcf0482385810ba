"""The paper's neuron model and a compiled, synchronously updated network of such neurons.

Every neuron follows Manoonpong et al. (CLAWAR 2013), Sec. 3::

    a_i(t+1) = sum_j w_ij * o_j(t) + b_i,      o_i = tanh(a_i)

and input neurons are linear buffers (``o = a``). All neurons update at once from the outputs of
the previous step, so every synapse carries one step of delay. A network is described by plain
:class:`Neuron` and :class:`Synapse` records and compiled into a weight matrix, so that a control
step costs one small matrix-vector product, summed in a fixed order and squashed by a tanh
that give the same bits on every CPU (:mod:`neuro.arithmetic`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from neuro import arithmetic

Transfer = Literal["tanh", "linear"]
Origin = Literal["S", "R", "user"]
"""Where a number comes from: ``"S"`` public source (the paper or Manoonpong's AMOSII code),
``"R"`` reconstructed here to reproduce the behaviour the paper describes, ``"user"`` changed
or added by the user."""


@dataclass(frozen=True)
class Neuron:
    """One neuron: a stable name, its transfer function and its bias."""

    name: str
    module: str
    role: str
    transfer: Transfer = "tanh"
    bias: float = 0.0
    origin: Origin = "S"


@dataclass(frozen=True)
class Synapse:
    """A weighted connection ``source -> target``."""

    source: str
    target: str
    weight: float
    origin: Origin
    note: str = ""


class Network:
    """A compiled network of :class:`Neuron` s joined by :class:`Synapse` s.

    Args:
        neurons: every neuron that is updated by the network (not the external inputs).
        synapses: connections; a synapse whose source is neither a neuron nor an input is an
            error, so that a missing module shows up at construction, not as silent zeros.
        inputs: names of external input buffers, set on each :meth:`step`.
        initial: initial outputs by name (others start at 0).
    """

    def __init__(
        self,
        neurons: Sequence[Neuron],
        synapses: Iterable[Synapse],
        inputs: Sequence[str],
        initial: Mapping[str, float] | None = None,
    ) -> None:
        self.inputs: tuple[str, ...] = tuple(inputs)
        self.neurons: tuple[Neuron, ...] = tuple(neurons)
        self.names: tuple[str, ...] = self.inputs + tuple(n.name for n in self.neurons)
        if len(set(self.names)) != len(self.names):
            raise ValueError("duplicate neuron names")
        self.index: dict[str, int] = {name: i for i, name in enumerate(self.names)}
        n = len(self.names)
        self.weights = np.zeros((n, n))
        self.bias = np.zeros(n)
        self.synapses: tuple[Synapse, ...] = tuple(synapses)
        for s in self.synapses:
            if s.target not in self.index or s.target in self.inputs:
                raise ValueError(f"synapse {s.source}->{s.target}: no such target neuron")
            if s.source not in self.index:
                raise ValueError(f"synapse {s.source}->{s.target}: no such source neuron")
            self.weights[self.index[s.target], self.index[s.source]] += s.weight
        n_in = len(self.inputs)
        for i, neuron in enumerate(self.neurons):
            self.bias[n_in + i] = neuron.bias
        self._n_in = n_in
        self._w = self.weights[n_in:]
        self._wt = np.ascontiguousarray(self._w.T)  # (sources, neurons) for arithmetic.layer
        self._b = self.bias[n_in:]
        self._tanh = np.array([nr.transfer == "tanh" for nr in self.neurons], dtype=bool)
        self._initial = np.zeros(n)
        for name, value in (initial or {}).items():
            self._initial[self.index[name]] = value
        self.output = self._initial.copy()

    def reset(self) -> None:
        """Return every neuron to its initial output."""
        self.output[:] = self._initial

    def step(self, inputs: Sequence[float] | np.ndarray) -> np.ndarray:
        """Advance one synchronous update and return all outputs (inputs first, then neurons)."""
        o = self.output
        o[: self._n_in] = inputs
        arithmetic.layer(self._wt, o, self._b, self._tanh, self._n_in)
        return o

    def value(self, name: str) -> float:
        """Current output of one neuron by name."""
        return float(self.output[self.index[name]])
