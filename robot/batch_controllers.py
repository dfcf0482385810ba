"""The controllers of a batch's N trials, updated at once (:class:`BatchController`).

:class:`neuro.Controller` networks with the same neurons are stacked and updated with the
``(N, neurons)`` state by :func:`neuro.arithmetic.layer`, the function :class:`neuro.Network`
calls, so each trial's sums are added in the same order as when it runs alone; the
Braitenberg baseline is vectorised the same way. :class:`robot.batch.Batch` steps them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

import neuro
from neuro import arithmetic
from neuro import weights as weights_table
from neuro.inputs import INPUT_RANGE

INPUT_LOW = np.array([low for low, _ in INPUT_RANGE])
"""The lower ends of :data:`neuro.inputs.INPUT_RANGE`, I1..I5 as an array."""
INPUT_HIGH = np.array([high for _, high in INPUT_RANGE])
"""The upper ends of :data:`neuro.inputs.INPUT_RANGE`."""


class _NetworkGroup:
    """Trials whose networks have the same neurons in the same order: one matmul for all."""

    def __init__(self, rows: np.ndarray, controllers: Sequence[neuro.Controller]) -> None:
        net0 = controllers[0].network
        self.rows = rows
        self.n_in = len(net0.inputs)
        self.tanh = np.array([n.transfer == "tanh" for n in net0.neurons], dtype=bool)
        self.motor_index = np.array([net0.index[m] for m in weights_table.MOTORS])
        mats = [c.network.weights[self.n_in :].T for c in controllers]
        if all(np.array_equal(mats[0], w) for w in mats[1:]):
            # One matrix broadcast over the batch.
            self.weights_t = np.ascontiguousarray(mats[0])
        else:
            self.weights_t = np.ascontiguousarray(np.stack(mats))
        self.bias = np.stack([c.network.bias[self.n_in :] for c in controllers])
        for c in controllers:
            c.reset()
        self.output = np.stack([c.output for c in controllers]).astype(float, copy=True)

    def keep(self, mask: np.ndarray) -> None:
        self.output = self.output[mask]
        self.bias = self.bias[mask]
        if self.weights_t.ndim == 3:
            self.weights_t = self.weights_t[mask]

    def step(self, inputs: np.ndarray) -> np.ndarray:
        o = self.output
        o[:, : self.n_in] = inputs
        arithmetic.layer(self.weights_t, o, self.bias, self.tanh, self.n_in)
        return o[:, self.motor_index]


class _BraitenbergGroup:
    """Braitenberg baselines, their gains and biases as arrays (as :meth:`Braitenberg.step`)."""

    def __init__(self, rows: np.ndarray, controllers: Sequence[neuro.Braitenberg]) -> None:
        self.rows = rows
        self.gain = np.array([c.gain for c in controllers])
        self.bias = np.array([c.bias for c in controllers])
        self.output = np.zeros((len(controllers), 12))

    def keep(self, mask: np.ndarray) -> None:
        self.gain, self.bias, self.output = self.gain[mask], self.bias[mask], self.output[mask]

    def step(self, x: np.ndarray) -> np.ndarray:
        i1, i2, i3, i4 = x[:, 0], x[:, 1], x[:, 2], x[:, 3]
        g, b = self.gain, self.bias
        wheels_on = (1.0 - np.clip(i3, 0, 1)) * (1.0 - np.clip(i4, 0, 1))
        m = self.output[:, 5:]
        m[:, 0] = m[:, 2] = m[:, 4] = weights_table.DORMANT_LEG * i4
        m[:, 1] = g * (i2 - i1) / 2
        m[:, 3] = g * i2 - b
        m[:, 5] = g * i1 - b
        m[:, 6] = weights_table.HINGE_GAIN * i4 + weights_table.HINGE_BIAS
        arithmetic.tanh(m, out=m)
        m[:, weights_table.WHEEL_MOTORS] *= wheels_on[:, None]
        self.output[:, :5] = x
        return m


class _ScalarGroup:
    """Any other controller (``step(inputs) -> (7,)``), stepped one by one."""

    def __init__(self, rows: np.ndarray, controllers: Sequence[Any]) -> None:
        self.rows = rows
        self.controllers = list(controllers)
        for c in self.controllers:
            c.reset()

    def keep(self, mask: np.ndarray) -> None:
        self.controllers = [c for c, k in zip(self.controllers, mask, strict=True) if k]

    def step(self, x: np.ndarray) -> np.ndarray:
        return np.array(
            [np.asarray(c.step(xi), dtype=float) for c, xi in zip(self.controllers, x, strict=True)]
        )


class BatchController:
    """The controllers of N trials, updated at once: ``step(inputs (N, 5)) -> (N, 7)``.

    :class:`neuro.Controller` networks with the same neurons share one matrix product
    (each trial may have weights and biases of its own), :class:`neuro.Braitenberg` baselines
    are vectorised, anything else is stepped one by one. Inputs are clamped to
    ``neuro.inputs.INPUT_RANGE`` as :meth:`neuro.Controller.step` does. The controllers
    given are reset (as :class:`~robot.Simulation` resets its controller) and then only read.
    """

    def __init__(self, controllers: Sequence[Any]) -> None:
        self.n = len(controllers)
        buckets: dict[tuple[Any, ...], list[int]] = {}
        for i, c in enumerate(controllers):
            key: tuple[Any, ...]
            if isinstance(c, neuro.Controller):
                if c.proprioception:
                    raise ValueError(
                        f"a batch has no proprioception; a network with inputs "
                        f"{', '.join(c.proprioception)} runs in robot.Simulation"
                    )
                net = c.network
                key = ("network", net.names, tuple(n.transfer for n in net.neurons))
            elif type(c) is neuro.Braitenberg:
                key = ("braitenberg",)
            else:
                key = ("scalar",)
            buckets.setdefault(key, []).append(i)
        self.groups: list[Any] = []
        for key, rows in buckets.items():
            members = [controllers[i] for i in rows]
            cls = {"network": _NetworkGroup, "braitenberg": _BraitenbergGroup}.get(
                key[0], _ScalarGroup
            )
            self.groups.append(cls(np.array(rows), members))
        self._single = self.groups[0] if len(self.groups) == 1 else None

    def keep(self, mask: np.ndarray) -> None:
        """Keep the trials where ``mask`` is true (in order)."""
        mask = np.asarray(mask, dtype=bool)
        position = np.cumsum(mask) - 1
        groups = []
        for g in self.groups:
            mine = mask[g.rows]
            if mine.any():
                g.keep(mine)
                g.rows = position[g.rows[mine]]
                groups.append(g)
        self.groups = groups
        self.n = int(mask.sum())
        self._single = self.groups[0] if len(self.groups) == 1 else None

    def step(self, inputs: np.ndarray) -> np.ndarray:
        x = np.minimum(np.maximum(np.asarray(inputs, dtype=float), INPUT_LOW), INPUT_HIGH)
        if self._single is not None:
            return np.array(self._single.step(x))
        motors = np.empty((self.n, 7))
        for g in self.groups:
            motors[g.rows] = g.step(x[g.rows])
        return motors
