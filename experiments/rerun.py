"""Replay one trial of a table: :func:`trial` rebuilds the simulation a row of a sweep
(``experiments.sweep``, ``trisphere sweep``) or of the corner experiment (``trisphere run
corner``'s ``corner_trials``) ran, runs it to the row's end with the same stop rule, and
returns it with its trace, for plotting, branching (``sim.restore``) or opening in the lab
(``sim.trace.to_parquet(path)``, then ``trisphere replay path``).

The row says everything but a network file's text: its controller, wheels, mechanics, corner
angle, trial index (which gives the seed, as in every corner trial), the swept weights
(``w:SRC>TGT`` columns) and biases (``b:NEURON``) and the trial length (``seconds``, else
the experiment's 20 s). A row of a sweep over a network file names the file; pass its
network (any form ``network=`` takes) and its digest is checked against the row's.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections.abc import Mapping
from typing import Any

import neuro
import robot
from robot import corner_batch, measure


def _value(row: Mapping[str, Any], name: str, default: Any = None) -> Any:
    value = row.get(name, default)
    if isinstance(value, float) and math.isnan(value):
        return default
    return value


def trial(
    row: Mapping[str, Any], *, network: Any = None, seconds: float | None = None
) -> robot.Simulation:
    """The simulation of the corner trial ``row`` describes, run to the row's end (the escape,
    or the trial length), with its trace (``sim.trace``; ``sim.trace.to_pandas()``).

    Args:
        row: a row of a sweep's table or of ``corner_trials`` (a pandas Series or a dict).
        network: the network file of a sweep over one (the row names it; a
            ``neuro.Controller``, a path or its TOML text).
        seconds: another trial length (default the row's, else 20 s).

    Raises:
        ValueError: the row is not a corner trial's, names a network not given (or another
            one), or its seed is not the one its condition and index give (a tuning trial,
            which draws from another seed).
    """
    if hasattr(row, "to_dict"):
        row = row.to_dict()
    experiment = _value(row, "experiment", "corner")
    if experiment != "corner" or "angle_deg" not in row or "index" not in row:
        raise ValueError(
            "row: trial() replays corner trials (a row of a corner sweep or of corner_trials), "
            f"not {experiment!r}"
        )
    kind = str(row["controller"])
    text = None
    named = _value(row, "network", "")
    if named:
        if network is None:
            raise ValueError(f"row: the trial ran the network file {named!r}; pass network=")
        text = neuro.files.dumps(neuro.as_controller(network, "network"))
        digest = hashlib.sha256(text.encode()).hexdigest()[:16]
        if _value(row, "network_sha") not in (None, digest):
            raise ValueError(f"network: not the network the row ran ({named!r}: another digest)")
    elif network is not None:
        raise ValueError("network: the row ran the built-in network; leave network= out")
    weights: dict[tuple[str, str], float] = {}
    biases: dict[str, float] = {}
    options: dict[str, float] = {}
    for name, value in row.items():
        if not isinstance(name, str) or _value(row, name) is None:
            continue
        if name.startswith("w:"):
            for key in name[2:].split(","):
                weights[neuro.synapse_key(key)] = float(value)
        elif name.startswith("b:"):
            biases[name[2:]] = float(value)
        elif kind == "braitenberg" and name in ("gain", "bias"):
            options[name] = float(value)
    length = seconds if seconds is not None else _value(row, "seconds", measure.TRIAL_SECONDS)
    spec = corner_batch.CornerSpec(
        kind=kind,
        angle=float(row["angle_deg"]),
        index=int(row["index"]),
        wheels=str(_value(row, "wheels", "friction")),
        mechanics=str(_value(row, "mechanics", "lab")),
        seconds=float(length),
        weights=tuple(weights.items()),
        biases=tuple(biases.items()),
        network=text,
        options=tuple(sorted(options.items())),
    )
    if text is not None:  # a file's seed follows its own kind and modules removed
        ctrl = neuro.files.loads(text)
        spec = dataclasses.replace(spec, kind=ctrl.kind, without=tuple(sorted(ctrl.without)))
    seed = _value(row, "seed")
    if seed is not None and int(seed) != spec.seed:
        raise ValueError(
            f"row: its seed {int(seed)} is not corner trial {spec.index}'s of {spec.condition!r} "
            f"({spec.seed}); a tuning trial draws from another seed"
        )
    sim, start = measure.corner_simulation(
        spec.controller(), spec.angle, spec.seed, wheels=spec.wheels, mechanics=spec.mechanics
    )
    measure.run_corner(sim, start, spec.seconds)
    return sim
