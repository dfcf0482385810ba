"""What goes into a controller: the ranges of I1..I5 and the checks every controller applies.

:class:`neuro.Controller` and :class:`neuro.Braitenberg` both take their inputs through
:func:`check_inputs` and their saved state through :func:`check_state`, so that the two refuse
the same bad input with the same message.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np

from neuro import weights as weights_table

INPUT_RANGE = ((-1.0, 1.0), (-1.0, 1.0), (0.0, 1.0), (0.0, 1.0), (0.0, 1.0))
"""``(low, high)`` of I1..I5 (see :mod:`neuro.weights`): the IR sensors I1/I2 run from -1
(nothing seen) to +1 (touching), the switches I3..I5 from 0 to 1. :meth:`Controller.step`
clamps every input to its range."""

_LOW = np.array([low for low, _ in INPUT_RANGE])
_HIGH = np.array([high for _, high in INPUT_RANGE])


def _real(inputs: Sequence[Any] | np.ndarray) -> bool:
    """Whether the inputs are real numbers by their own types: not text, not complex, whatever
    a numpy version would make of those."""
    if isinstance(inputs, np.ndarray):
        return inputs.dtype.kind in "biuf"
    return all(
        isinstance(v, (float, int, numbers.Real))  # float and int first: no ABC look-up
        or (isinstance(v, np.ndarray) and v.dtype.kind in "biuf")
        for v in inputs
    )


def check_inputs(inputs: Sequence[float] | np.ndarray) -> np.ndarray:
    """I1..I5 as a new float array, each clamped to :data:`INPUT_RANGE`.

    Non-finite inputs are refused rather than clamped: NaN has no place in a range, and a NaN
    that reached the network would stay in its recurrent neurons forever. Clamping keeps every
    neuron's input finite, since the weights are finite and the inputs of the linear VRN neurons
    are tanh outputs: an input of 1e308 would otherwise overflow to inf, and inf times the zero
    weights of the matrix product is NaN.
    """
    try:
        x = np.asarray(inputs, dtype=float)
    except (TypeError, ValueError, OverflowError):  # text, or an int beyond any float
        raise ValueError(f"expected 5 finite numbers I1..I5, got {inputs!r:.80}") from None
    if x.shape != (5,):
        raise ValueError(f"expected 5 inputs I1..I5, got shape {x.shape}")
    if not _real(inputs):  # what np.asarray made of it (a complex part dropped?) is numpy's
        raise ValueError(f"expected 5 finite numbers I1..I5, got {inputs!r:.80}")
    finite = np.isfinite(x)
    if not finite.all():
        i = int(np.flatnonzero(~finite)[0])
        raise ValueError(f"input {weights_table.INPUTS[i]} must be a finite number, got {x[i]}")
    clamped: np.ndarray = np.minimum(np.maximum(x, _LOW), _HIGH)
    return clamped


def check_state(outputs: Sequence[float] | np.ndarray, n: int) -> np.ndarray:
    """``n`` neuron outputs as a new float array, refused unless all are finite."""
    x = np.asarray(outputs, dtype=float).reshape(-1)
    if x.shape != (n,):
        raise ValueError(f"expected {n} neuron outputs, got {x.shape[0]}")
    if not np.isfinite(x).all():
        raise ValueError("neuron outputs must be finite numbers")
    return x
