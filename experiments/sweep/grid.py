"""A sweep's grid: the product of its axes (controllers, wheel models, mechanics, corner angles,
weights, biases), checked whole by :func:`make_grid` before anything runs, and its points
(:class:`~experiments.sweep.condition.Condition`) in a fixed order."""

from __future__ import annotations

import hashlib
import itertools
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import neuro
import robot
from experiments.sweep.condition import Condition
from experiments.sweep.runners import experiments_available
from experiments.sweep.syntax import (
    SweepError,
    _number,
    arg,
    bias_column,
    parse_bias,
    parse_values,
    parse_weight,
    weight_column,
)
from robot import measure

TRIAL_LIMIT = 20_000
"""Trials a sweep runs without ``yes=True`` (``--yes``): 20,000 corner trials are about an hour
of two cores."""


@dataclass(frozen=True)
class Grid:
    """A checked sweep grid (:func:`make_grid`)."""

    experiment: str
    controllers: tuple[str, ...]
    wheels: tuple[str, ...]
    mechanics: tuple[str, ...]
    angles: tuple[float, ...]
    weights: tuple[tuple[tuple[tuple[str, str], ...], tuple[float, ...]], ...]
    biases: tuple[tuple[str, tuple[float, ...]], ...]
    trials: int
    seconds: float
    network: str | None = None  # TOML text of the network file
    network_name: str = ""

    @property
    def runner(self) -> Any:
        return experiments_available()[self.experiment]

    def base(self, controller: str) -> Any:
        """The controller a condition's weights and biases are applied to."""
        if controller != "braitenberg" and self.network is not None:
            return neuro.files.loads(self.network)
        return neuro.make_controller(controller)

    def conditions(self) -> list[Condition]:
        """Every point, in a fixed order (controllers, wheels, mechanics, angles, weights,
        biases; the last axis varies fastest)."""
        sha = hashlib.sha256(self.network.encode()).hexdigest()[:16] if self.network else ""
        out = []
        for kind in self.controllers:
            file_net = self.network is not None and kind != "braitenberg"
            without: tuple[str, ...] = ()
            label = kind
            if file_net:
                ctrl = self.base(kind)
                label, without = ctrl.kind, tuple(sorted(ctrl.without))
            axes_w = self.weights if kind != "braitenberg" else ()
            axes_b = self.biases if kind != "braitenberg" else ()
            values = [v for _, v in axes_w] + [v for _, v in axes_b]
            for wheels, mech, angle in itertools.product(self.wheels, self.mechanics, self.angles):
                for combo in itertools.product(*values):
                    nw = len(axes_w)
                    out.append(
                        Condition(
                            experiment=self.experiment,
                            controller=label,
                            network=self.network_name if file_net else "",
                            network_sha=sha if file_net else "",
                            wheels=wheels,
                            mechanics=mech,
                            angle_deg=float(angle),
                            seconds=self.seconds,
                            without=without,
                            weights=tuple(
                                (k, float(v))
                                for (keys, _), v in zip(axes_w, combo[:nw], strict=True)
                                for k in keys
                            ),
                            biases=tuple(
                                (k, float(v)) for (k, _), v in zip(axes_b, combo[nw:], strict=True)
                            ),
                        )
                    )
        return out

    @property
    def size(self) -> int:
        """Trials in the grid."""
        return len(self.conditions()) * self.trials

    def columns(self, cond: Condition) -> dict[str, Any]:
        """A condition's parameter columns (every weight and bias axis of the grid; NaN where
        it does not apply)."""
        row: dict[str, Any] = {
            "experiment": cond.experiment,
            "condition": cond.id,
            "controller": cond.controller,
            "network": cond.network,
            "network_sha": cond.network_sha,
            "wheels": cond.wheels,
            "mechanics": cond.mechanics,
            "angle_deg": cond.angle_deg,
            "seconds": cond.seconds,
        }
        weights, biases = dict(cond.weights), dict(cond.biases)
        for keys, _ in self.weights:
            row[weight_column(keys)] = float(weights.get(keys[0], math.nan))
        for name, _ in self.biases:
            row[bias_column(name)] = float(biases.get(name, math.nan))
        return row

    def axes(self) -> list[tuple[str, tuple[float, ...], float | None]]:
        """The swept numeric axes with more than one value: ``(column, values, base value)``,
        the base being the network's own weight or bias (``None`` if unknown)."""
        base = None
        network_kinds = [c for c in self.controllers if c != "braitenberg"]
        if network_kinds:
            base = self.base(network_kinds[0])
        out: list[tuple[str, tuple[float, ...], float | None]] = []
        for keys, values in self.weights:
            ref = None
            if base is not None:
                refs = {base.weight(*k) for k in keys}
                ref = refs.pop() if len(refs) == 1 else None
            out.append((weight_column(keys), values, ref))
        for name, values in self.biases:
            ref = base.bias(name) if base is not None else None
            out.append((bias_column(name), values, ref))
        if self.runner.has_angles:
            out.append(("angle_deg", self.angles, None))
        return [a for a in out if len(a[1]) > 1]

    def as_dict(self) -> dict[str, Any]:
        return {
            "experiment": self.experiment,
            "controllers": list(self.controllers),
            "wheels": list(self.wheels),
            "mechanics": list(self.mechanics),
            "angles": [None if math.isnan(a) else a for a in self.angles],
            "weights": {weight_column(k)[2:]: list(v) for k, v in self.weights},
            "biases": {n: list(v) for n, v in self.biases},
            "trials": self.trials,
            "seconds": self.seconds,
            "network": self.network_name or None,
            "conditions": len(self.conditions()),
        }


def _listed(values: str | Iterable[Any] | None, what: str, choices: Sequence[str], default):
    if values is None:
        return tuple(default)
    items = values.split(",") if isinstance(values, str) else list(values)
    items = [str(v).strip() for v in items]
    if not items or any(not v for v in items):
        raise SweepError(f"{what}: empty name in {','.join(items)!r}")
    bad = [v for v in items if v not in choices]
    if bad:
        raise SweepError(f"unknown {what} {bad[0]!r}; choose from {', '.join(choices)}")
    if len(set(items)) != len(items):
        raise SweepError(f"{what}: names repeat")
    return tuple(items)


def _axes(items, parse, what):
    if items is None:
        return ()
    if isinstance(items, str):
        items = [items]
    out: dict[Any, tuple[float, ...]] = {}
    if isinstance(items, Mapping):
        pairs = []
        for key, values in items.items():
            if what == "weight":
                if isinstance(key, str):
                    key, _ = parse(f"{key}=0")
                elif isinstance(key[0], str):  # one (SRC, TGT)
                    key = (key,)
                key = tuple((str(a), str(b)) for a, b in key)
                label = arg("weights", weight_column(key)[2:])
            else:
                key = str(key)
                label = arg("biases", key)
            pairs.append((key, parse_values(values, label)))
    else:
        pairs = [parse(text) for text in items]
    seen: set[Any] = set()
    for key, values in pairs:
        for one in key if what == "weight" else (key,):
            if one in seen:
                name = f"{one[0]}>{one[1]}" if what == "weight" else one
                plural = "weights" if what == "weight" else "biases"
                raise SweepError(f"{arg(plural, name)} is given twice")
            seen.add(one)
        out[key] = values
    return tuple(out.items())


def _grid_angles(
    runner: Any, experiment: str, angles: str | float | Sequence[float] | None
) -> tuple:
    """The checked corner angles of a grid (NaN for an experiment without corners)."""
    if not runner.has_angles:
        if angles is not None:
            raise SweepError(f"the {experiment} experiment has no corner angles")
        return (math.nan,)
    if angles is None:
        angles_t = tuple(runner.default_angles)
    else:
        if isinstance(angles, bool):
            raise SweepError(f"{arg('angles')}: expected degrees, got {angles!r}")
        if isinstance(angles, int | float | np.number):
            angles = (float(angles),)  # one angle
        raw = angles.split(",") if isinstance(angles, str) else list(angles)
        angles_t = tuple(_number(str(a), arg("angles")) for a in raw)
    for a in angles_t:
        if not 10.0 <= a <= 170.0:
            raise SweepError(f"{arg('angles')}: corner angles must lie in 10..170 deg, got {a:g}")
    if len({f"{a:g}" for a in angles_t}) != len(angles_t):
        raise SweepError(f"{arg('angles')}: angles repeat")
    if not angles_t:
        raise SweepError(f"{arg('angles')}: no angles")
    return angles_t


def _grid_network(network: Any, kinds: Sequence[str]) -> tuple[str | None, str]:
    """The TOML text and name of the ``network`` (a ``neuro.Controller``, a network file or
    its TOML text; ``(None, "")`` without one): the file's name, else the network's."""
    if network is None:
        return None, ""
    from experiments.network_file import as_text

    try:
        text = as_text(network, arg("network"))
    except ValueError as exc:
        raise SweepError(str(exc)) from None
    others = set(kinds) - {"network", "braitenberg"}
    if others:
        raise SweepError(
            f"{arg('network')} replaces the network; {arg('controllers')} may then name "
            f"network (the file) and braitenberg, not {', '.join(sorted(others))}"
        )
    if isinstance(network, os.PathLike) or (isinstance(network, str) and "\n" not in network):
        name = Path(network).name
    else:
        name = neuro.files.loads(text).name if text is not None else ""
    return text, name


def _check_synapses(grid: Grid, kinds: Sequence[str], w_axes: Any, b_axes: Any) -> None:
    """Every weight and bias must exist in every network it is applied to."""
    for kind in kinds:
        if kind == "braitenberg" or not (w_axes or b_axes):
            continue
        base = grid.base(kind)
        try:
            base.edit(
                weights={k: v[0] for keys, v in w_axes for k in keys},
                biases={n: v[0] for n, v in b_axes},
            )
        except ValueError as exc:
            raise SweepError(f"{exc} (controller {kind})") from None
    if (w_axes or b_axes) and set(kinds) == {"braitenberg"}:
        raise SweepError("the braitenberg controller has no weights or biases to sweep")


def make_grid(
    experiment: str = "corner",
    *,
    weights: Mapping[Any, Any] | Sequence[str] | None = None,
    biases: Mapping[str, Any] | Sequence[str] | None = None,
    controllers: str | Sequence[str] | None = None,
    wheels: str | Sequence[str] | None = None,
    mechanics: str | Sequence[str] | None = None,
    angles: str | float | Sequence[float] | None = None,
    trials: int = measure.CORNER_TRIALS,
    seconds: float | None = None,
    network: Any = None,
    yes: bool = False,
) -> Grid:
    """A checked :class:`Grid`. ``weights`` maps ``"SRC>TGT"`` (or ``(SRC, TGT)``) to values (a
    list, ``"v1,v2"`` or ``"lo:hi:n"``), or lists ``"SRC>TGT=..."`` strings as the command line
    does; ``biases`` likewise with neuron names; one number stands for a list of one, wherever
    a list is taken. ``network`` (a ``neuro.Controller``, a network file or its TOML text,
    :func:`neuro.as_controller`) replaces the built-in network (``controllers`` may then
    name ``network``, meaning that one, and ``braitenberg``). Errors name these arguments;
    within :func:`cli_names`, the command line's flags.

    Raises:
        SweepError: anything wrong with the grid (see :class:`SweepError`).
    """
    available = experiments_available()
    if experiment not in available:
        known = ", ".join(available)
        raise SweepError(f"unknown experiment {experiment!r}; choose from {known}")
    runner = available[experiment]
    kinds = _listed(controllers, "controller", tuple(neuro.KINDS), ("network",))
    wheels_t = _listed(wheels, "wheel model", robot.WHEEL_MODELS, ("friction",))
    mech_t = _listed(mechanics, "mechanics", tuple(robot.MECHANICS), ("lab",))
    angles_t = _grid_angles(runner, experiment, angles)
    w_axes = _axes(weights, parse_weight, "weight")
    b_axes = _axes(biases, parse_bias, "bias")
    if not isinstance(trials, int | np.integer) or isinstance(trials, bool) or trials < 1:
        raise SweepError(f"{arg('trials')} must be a whole number >= 1, got {trials!r}")
    secs = runner.default_seconds if seconds is None else _number(str(seconds), arg("seconds"))
    if not 0.0 < secs <= 3600.0:
        raise SweepError(f"{arg('seconds')} must be in (0, 3600], got {secs:g}")
    text, name = _grid_network(network, kinds)
    if (w_axes or b_axes) and not runner.weights:
        raise SweepError(f"the {experiment} experiment cannot sweep weights or biases yet")
    grid = Grid(
        experiment=experiment,
        controllers=kinds,
        wheels=wheels_t,
        mechanics=mech_t,
        angles=angles_t,
        weights=w_axes,
        biases=b_axes,
        trials=int(trials),
        seconds=float(secs),
        network=text,
        network_name=name,
    )
    _check_synapses(grid, kinds, w_axes, b_axes)
    n = grid.size
    if n == 0:
        raise SweepError("the grid is empty")
    if n > TRIAL_LIMIT and not yes:
        raise SweepError(
            f"the grid has {n:,} trials ({len(grid.conditions()):,} conditions x {trials}), "
            f"more than {TRIAL_LIMIT:,}; add {arg('yes')} to run it"
        )
    return grid
