"""What every seeded trial shares: its stage (evaluation, tuning or an evolution's fitness),
which labels its seed, and the one way a trial builds its controller."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import neuro

TUNING = "tuning"
"""The stage of trials a baseline is tuned on (their seeds' labels start with it)."""
EVOLUTION = "evolution"
"""The stage of the trials an evolution's fitness is measured on (``experiments.evolve``):
never shared with the evaluation trials, on which the evolved network is judged."""
STAGES = (None, TUNING, EVOLUTION)
"""``None``: evaluation trials; :data:`TUNING`: tuning trials; :data:`EVOLUTION`: fitness
trials of an evolution."""


def _stage(stage: str | None) -> str:
    if stage not in STAGES:
        raise ValueError(f"stage must be one of {', '.join(map(str, STAGES))}, got {stage!r}")
    return "" if stage is None else f"{stage}/"


def trial_controller(
    kind: str = "network",
    *,
    options: Iterable[tuple[str, float]] | Mapping[str, float] = (),
    without: Iterable[str] = (),
    weights: Iterable[tuple[tuple[str, str], float]] | Mapping[tuple[str, str], float] = (),
    biases: Iterable[tuple[str, float]] | Mapping[str, float] = (),
    network: str | None = None,
) -> Any:
    """A fresh controller of a trial: the network file ``network`` (its TOML text,
    :func:`neuro.files.loads`) or ``neuro.make_controller(kind, without=..., **options)``,
    with ``weights`` (``((source, target), weight)``) and ``biases`` (``(neuron, bias)``)
    applied on top. The one place a corner trial, an avoidance run and a sweep or evolution
    of either build their controller."""
    ctrl: Any
    if network is not None:
        ctrl = neuro.files.loads(network)
    else:
        opts: dict[str, Any] = dict(options)
        removed = set(without)
        if removed:
            opts["without"] = removed
        ctrl = neuro.make_controller(kind, **opts)
    new_weights: dict[tuple[str, str], float] = dict(weights)
    new_biases: dict[str, float] = dict(biases)
    if new_weights or new_biases:
        if not isinstance(ctrl, neuro.Controller):
            raise ValueError(f"the {kind} controller has no weights or biases to set")
        ctrl.edit(weights=new_weights, biases=new_biases)
    return ctrl


def _options(kind: str, options: Mapping[str, float] | None) -> tuple[tuple[str, float], ...]:
    """A controller's options as sorted ``(name, value)`` pairs (checked by building it)."""
    items = tuple(sorted((str(k), float(v)) for k, v in (options or {}).items()))
    neuro.make_controller(kind, **dict(items))  # refuses unknown kinds and options here
    return items
