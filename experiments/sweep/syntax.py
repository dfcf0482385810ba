"""The sweep's value syntax: axis values (``"v1,v2,..."``, ``"lo:hi:n"``), weight and bias axes
(``"H1>H1,H2>H2=0:8:9"``, ``"H3=0,0.5,1"``), their table columns, and how an error names the
argument at fault (the Python argument, or the command line's flag within :func:`cli_names`)."""

from __future__ import annotations

import contextlib
import contextvars
import math
import re
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

MAX_VALUES = 1000
"""Values per axis at most."""


class SweepError(ValueError):
    """Bad input to a sweep: a malformed axis, an unknown neuron or synapse, an empty grid,
    a grid over :data:`TRIAL_LIMIT`, an unreachable cluster, results of another grid in the
    output folder. Raised before anything is written or run."""


FLAGS = {
    "weights": "--weight", "biases": "--bias", "controllers": "--controller",
    "wheels": "--wheels", "mechanics": "--mechanics", "angles": "--angles",
    "trials": "--trials", "seconds": "--seconds", "network": "--network",
    "engine": "--engine", "address": "--address", "workers": "--workers", "out": "--out",
    "resume": "--resume", "yes": "--yes", "keep_traces": "--keep-traces",
}  # fmt: skip
"""The command line's flag of each argument of :func:`sweep`."""
_MAPPINGS = ("weights", "biases", "keep_traces")
_SWITCHES = ("resume", "yes")
_CLI_NAMES: contextvars.ContextVar[bool] = contextvars.ContextVar("cli_names", default=False)


@contextlib.contextmanager
def cli_names() -> Any:
    """Within the block, :class:`SweepError` messages name the command line's flags
    (``--weight H1>H1: values repeat``); outside, :func:`sweep`'s arguments
    (``weights['H1>H1']: values repeat``)."""
    token = _CLI_NAMES.set(True)
    try:
        yield
    finally:
        _CLI_NAMES.reset(token)


def arg(name: str, label: Any = None) -> str:
    """How an error names argument ``name`` of :func:`sweep` (and the item ``label`` of it):
    the flag on the command line (:func:`cli_names`), the Python argument elsewhere."""
    if _CLI_NAMES.get():
        flag = FLAGS[name]
        return flag if label is None else f"{flag} {label}"
    if label is None:
        return f"{name}=True" if name in _SWITCHES else name
    return f"{name}[{label!r}]" if name in _MAPPINGS else f"{name}={label!r}"


# --------------------------------------------------------------------------- axes
_NAME = r"[A-Za-z_][A-Za-z0-9_]*"


def _number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise SweepError(f"{what}: not a number: {text.strip()[:30]!r}") from None
    if not math.isfinite(value):
        raise SweepError(f"{what}: values must be finite numbers, got {text.strip()!r}")
    return value


def parse_values(text: str | float | Iterable[float], what: str = "values") -> tuple[float, ...]:
    """Axis values: ``"v1,v2,..."`` or ``"lo:hi:n"`` (``n`` evenly spaced values from ``lo`` to
    ``hi``, both included), or numbers. Finite, distinct, at most :data:`MAX_VALUES`."""
    if isinstance(text, bool):
        raise SweepError(f"{what}: expected numbers, got {text!r}")
    if isinstance(text, int | float | np.number):
        text = (float(text),)  # one value: an axis of one
    if isinstance(text, str):
        body = text.strip()
        if not body:
            raise SweepError(f"{what}: no values")
        if ":" in body and "," not in body:
            parts = body.split(":")
            if len(parts) != 3:
                raise SweepError(f"{what}: a range is lo:hi:n, got {body[:40]!r}")
            lo, hi = _number(parts[0], what), _number(parts[1], what)
            try:
                n = int(parts[2])
            except ValueError:
                raise SweepError(f"{what}: n of lo:hi:n must be a whole number") from None
            if not 1 <= n <= MAX_VALUES:
                raise SweepError(f"{what}: n of lo:hi:n must be in 1..{MAX_VALUES}, got {n}")
            if n > 1 and lo == hi:
                raise SweepError(f"{what}: lo and hi of lo:hi:n are equal")
            values = tuple(float(f"{v:.12g}") for v in np.linspace(lo, hi, n))
        else:
            values = tuple(_number(v, what) for v in body.split(","))
    else:
        try:
            items = list(text)
        except TypeError:
            raise SweepError(
                f"{what}: expected numbers, 'v1,v2,...' or 'lo:hi:n', got {text!r:.40}"
            ) from None
        values = tuple(_number(str(v), what) for v in items)
    if not values:
        raise SweepError(f"{what}: no values")
    if len(values) > MAX_VALUES:
        raise SweepError(f"{what}: at most {MAX_VALUES} values, got {len(values)}")
    if len(set(values)) != len(values):
        raise SweepError(f"{what}: values repeat")
    return values


def parse_weight(text: str) -> tuple[tuple[tuple[str, str], ...], tuple[float, ...]]:
    """``"SRC>TGT=v1,v2,..."`` (the synapse from SRC to TGT; ``H1>H1`` is H1's self
    connection) to ``(((SRC, TGT),), values)``. Several synapses before the ``=``
    (``"H1>H1,H2>H2=0:8:9"``) form one axis: they all take each value together."""
    syn = rf"{_NAME}\s*>\s*{_NAME}"
    m = re.fullmatch(rf"\s*({syn}(?:\s*,\s*{syn})*)\s*=(.*)", text, flags=re.S)
    if not m:
        raise SweepError(
            f"{arg('weights', text.strip()[:40])}: expected SRC>TGT=v1,v2,... (e.g. "
            "H1>H1=2,4,5.4), "
            "SRC>TGT=lo:hi:n, or SRC>TGT,SRC>TGT=... for synapses that take each value together"
        )
    left, values = m.groups()
    # The pattern above leaves exactly one ">" in each item.
    pairs = (item.split(">") for item in left.split(","))
    keys = tuple((src.strip(), tgt.strip()) for src, tgt in pairs)
    if len(set(keys)) != len(keys):
        raise SweepError(f"{arg('weights', left.strip())}: a synapse is named twice")
    label = ",".join(f"{a}>{b}" for a, b in keys)
    return keys, parse_values(values, arg("weights", label))


def parse_bias(text: str) -> tuple[str, tuple[float, ...]]:
    """``"NEURON=v1,v2,..."`` to ``(NEURON, values)``."""
    m = re.fullmatch(rf"\s*({_NAME})\s*=(.*)", text, flags=re.S)
    if not m:
        raise SweepError(
            f"{arg('biases', text.strip()[:40])}: expected NEURON=v1,v2,... (e.g. H3=0,0.5,1)"
        )
    name, values = m.groups()
    return name, parse_values(values, arg("biases", name))


def weight_column(keys: Sequence[tuple[str, str]]) -> str:
    """The table column of a weight axis: ``"w:H1>H1"``, ``"w:H1>H1,H2>H2"``."""
    return "w:" + ",".join(f"{a}>{b}" for a, b in keys)


def bias_column(name: str) -> str:
    """The table column of a bias axis: ``"b:H3"``."""
    return f"b:{name}"
