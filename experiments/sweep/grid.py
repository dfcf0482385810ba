"""Parameter sweeps: seeded trials over a grid of weights, biases, controllers, wheel models,
mechanics and corner angles, batched, on this machine or a Ray cluster, into a Parquet
dataset that a later run resumes.

A **grid** is the product of its axes: ``controllers x wheels x mechanics x angles x`` one
value per ``--weight`` axis ``x`` one value per ``--bias`` axis (a weight axis may name several
synapses, ``H1>H1,H2>H2``, that take each value together). Each point is a
**condition**; each condition runs ``trials`` trials, ``0 .. trials-1``. The weight and bias
axes apply to the network controllers; the Braitenberg baseline has neither, so it runs once
per other setting (its weight columns are empty), as the reference.

**Seeds** come from the experiment's own rule and the trial index alone: a corner trial's
seed is ``robot.metrics.trial_seed(corner_condition(controller, angle), index)``, exactly as
in ``trisphere run corner``. Every weight setting therefore meets the same starts and the
same IR noise (common random numbers: differences between cells are the weights', not the
draws'), the cell of the paper's weights *is* ``corner_trial(controller, angle, index)``
trial for trial, and the table is the same for any engine, any number of workers and any
batching. ``tests/experiments/test_sweep.py`` checks that.

**Engines.** ``local`` runs the batches (:mod:`robot.batch`) one after another in this
process, the physics in ``workers`` threads. ``ray`` sends them to a Ray cluster as tasks (a
local one when no address is given); Ray workers keep their compiled models between batches
(``robot.batch.compiled``); a task whose worker dies is retried (:data:`RAY_RETRIES`), and a
batch's rows are written once, by the driver, when its task returns, so a trial is never lost
nor counted twice. Workers report a fingerprint of their code; results from other code are
refused.

**Storage.** ``OUT/results.parquet`` is a directory of Parquet files (one per finished batch,
written atomically) that ``pandas.read_parquet`` reads as one table: one row per trial with
every parameter of its condition, its index and seed, and the experiment's measures. A resumed
sweep (``resume=True``) skips the trials that are there already. ``OUT/summary.csv`` and
``summary.md`` hold a row per condition (rates with Wilson 95 % intervals, means);
``OUT/figures/`` the heat maps (PNG and SVG) of each rate over the first two swept axes, with
the base network's values marked; ``OUT/sweep.json`` the grid.

Example:
    >>> import experiments
    >>> df = experiments.sweep(                                   # doctest: +SKIP
    ...     "corner", weights={"H1>H1,H2>H2": [2, 4, 5.4, 7], "H1>H2,H2>H1": [-6, -3.55, -1]},
    ...     angles=[90], trials=20, out="sweeps/mrc")
    >>> df.pivot_table("single_turn", "w:H1>H2,H2>H1", "w:H1>H1,H2>H2")  # doctest: +SKIP
"""

from __future__ import annotations

import contextlib
import contextvars
import hashlib
import itertools
import json
import math
import os
import re
import socket
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

import neuro
import robot
from experiments import stats
from experiments.report import new_figure, write_csv, write_figure, write_text
from robot import batch, corner_batch, measure

ENGINES = ("local", "ray")
TRIAL_LIMIT = 20_000
"""Trials a sweep runs without ``yes=True`` (``--yes``): 20,000 corner trials are about an hour
of two cores."""
MAX_VALUES = 1000
"""Values per axis at most."""
LOCAL_BATCH = 256
"""Trials per batch of the local engine: larger batches keep the threads busier, smaller ones
lose less to an interruption (a batch is written when it ends)."""
RAY_BATCH = (4, 128)
"""Least and most trials per Ray task (a sweep aims at four tasks per worker)."""
RAY_RETRIES = 3
"""Times a Ray task is retried when its worker process dies."""
RESULTS = "results.parquet"
MAX_PART_BYTES = 64_000_000
"""Bytes a part of the results (one batch, at most ``batch.MAX_BATCH`` rows) may decode to: a
row of parameters and measures is well under 1 kB; this leaves 60 kB a row for error texts."""
MAX_PANELS = 24
"""Panels of a heat-map figure at most (the summary has every condition)."""
FORMAT = 1
"""Version of the sweep dataset; the Parquet files carry it in their metadata."""
META_KEY = b"trisphere.sweep"
CRASH_ENV = "TRISPHERE_SWEEP_CRASH_ONCE"
"""Fault injection for the tests: a Ray worker that sees this variable (a file path) and no
such file creates it and dies, so its task must be retried."""


class SweepError(ValueError):
    """Bad input to a sweep: a malformed axis, an unknown neuron or synapse, an empty grid,
    a grid over :data:`TRIAL_LIMIT`, an unreachable cluster, results of another grid in the
    output folder. Raised before anything is written or run."""


class SweepFailed(RuntimeError):
    """A sweep stopped part-way (a Ray task failed after its retries); what finished is on disk
    and ``resume`` continues from there."""


# --------------------------------------------------------------------------- argument names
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


# --------------------------------------------------------------------------- experiments
class CornerSweep:
    """Corner trials (:func:`robot.measure.corner_trial`, batched by :mod:`robot.batch`)."""

    name = "corner"
    has_angles = True
    default_angles = (measure.CORNER_ANGLE,)
    default_seconds = measure.TRIAL_SECONDS
    rates = ("escaped", "single_turn", "stuck")
    means = ("escape_time_s", "episodes", "largest_turn_deg", "total_turn_deg", "wall_contacts")
    heat = ("single_turn", "escaped")
    weights = True

    def spec(self, cond: Condition, index: int, network: str | None) -> corner_batch.CornerSpec:
        return corner_batch.CornerSpec(
            kind=cond.controller,
            angle=cond.angle_deg,
            index=index,
            wheels=cond.wheels,
            mechanics=cond.mechanics,
            seconds=cond.seconds,
            without=cond.without,
            weights=cond.weights,
            biases=cond.biases,
            network=network if cond.network else None,
        )

    def group(self, spec: corner_batch.CornerSpec) -> Any:
        """Trials that can share a batch (one model, one length)."""
        return spec.model_key, spec.steps

    def run(
        self,
        specs: Sequence[corner_batch.CornerSpec],
        threads: int | None = None,
        on_done: Callable[[int], None] | None = None,
    ) -> list[dict[str, Any]]:
        results = corner_batch.run_corner_batches(specs, threads=threads, on_done=on_done)
        rows = []
        for _, trial, error in results:
            row = trial.row()
            row["error"] = error
            rows.append(row)
        return rows


class AvoidanceSweep:
    """Autonomous runs in the obstacles arena (``robot.measure.avoidance_run``), one by one:
    each run index has its own obstacle layout, so runs share no model to batch on, and the
    procedure builds its controller from a kind, so its weights cannot be swept yet."""

    name = "avoidance"
    has_angles = False
    default_angles = (math.nan,)
    default_seconds = getattr(measure, "AVOIDANCE_SECONDS", 60.0)
    rates = ("left_arena",)
    means = ("contacts_per_min", "wall_contacts_per_min", "obstacle_contacts_per_min",
             "area_m2", "stuck_s", "path_m")  # fmt: skip
    heat = ("contacts_per_min", "area_m2")
    weights = False

    def spec(self, cond: Condition, index: int, network: str | None) -> dict[str, Any]:
        return {"kind": cond.controller, "index": index, "wheels": cond.wheels,
                "mechanics": cond.mechanics, "seconds": cond.seconds}  # fmt: skip

    def group(self, spec: dict[str, Any]) -> Any:
        return spec["index"]

    def run(self, specs, threads=None, on_done=None) -> list[dict[str, Any]]:
        rows = []
        for spec in specs:
            s = dict(spec)
            run = measure.avoidance_run(s.pop("kind"), s.pop("index"), keep_trace=False, **s)
            row = run.row()
            row["error"] = None
            rows.append(row)
            if on_done is not None:
                on_done(1)
        return rows


def experiments_available() -> dict[str, Any]:
    """The sweepable experiments by name (avoidance where ``robot.measure`` has it)."""
    out: dict[str, Any] = {"corner": CornerSweep()}
    if hasattr(measure, "avoidance_run"):
        out["avoidance"] = AvoidanceSweep()
    return out


EXPERIMENTS = ("corner", "avoidance")
"""Experiments ``trisphere sweep`` knows (avoidance runs where ``robot.measure`` has it)."""


# --------------------------------------------------------------------------- the grid
@dataclass(frozen=True)
class Condition:
    """One point of a grid."""

    experiment: str
    controller: str
    network: str  # the network file's name, "" for the built-in controllers
    network_sha: str  # sha256 (16 hex) of the network file, ""
    wheels: str
    mechanics: str
    angle_deg: float  # NaN where the experiment has no angle
    seconds: float
    without: tuple[str, ...] = ()
    weights: tuple[tuple[tuple[str, str], float], ...] = ()
    biases: tuple[tuple[str, float], ...] = ()

    @property
    def id(self) -> str:
        """16 hex digits of the condition's parameters (the file's content, not its name)."""
        key = [
            self.experiment,
            self.controller,
            self.network_sha,
            self.wheels,
            self.mechanics,
            None if math.isnan(self.angle_deg) else repr(float(self.angle_deg)),
            repr(float(self.seconds)),
            sorted(self.without),
            sorted([f"{s}>{t}", repr(float(w))] for (s, t), w in self.weights),
            sorted([n, repr(float(b))] for n, b in self.biases),
        ]
        return hashlib.sha256(json.dumps(key).encode()).hexdigest()[:16]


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
        extra = "" if experiment not in EXPERIMENTS else " (robot.measure has no avoidance_run)"
        raise SweepError(f"unknown experiment {experiment!r}{extra}; choose from {known}")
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


# --------------------------------------------------------------------------- storage
def code_fingerprint() -> str:
    """16 hex digits of the code and models a trial's result depends on (``robot``, ``neuro``,
    ``static_models``, MuJoCo's and numpy's versions, the machine's architecture and C
    library, whose ``acos``, ``sin`` and ``cos`` the simulation calls): a Ray worker must match
    the driver. The CPU model is not part of it: the controller's arithmetic gives the same
    bits on every x86-64-v3 CPU (:mod:`neuro.arithmetic`)."""
    global _FINGERPRINT
    if _FINGERPRINT is None:
        import platform

        import mujoco

        import static_models

        libc = " ".join(platform.libc_ver())
        env = f"mujoco {mujoco.__version__} numpy {np.__version__} {platform.machine()} {libc}"
        h = hashlib.sha256(env.encode())
        roots = [Path(robot.__file__).parent, Path(neuro.__file__).parent]
        roots.append(Path(static_models.__file__).parent)
        for root in roots:
            for path in sorted(root.rglob("*")):
                if path.name in _NOT_FINGERPRINTED:
                    continue
                if path.is_file() and path.suffix in (".py", ".xml", ".stl", ".obj"):
                    h.update(str(path.relative_to(root.parent)).encode())
                    h.update(path.read_bytes())
        _FINGERPRINT = h.hexdigest()[:16]
    return _FINGERPRINT


_FINGERPRINT: str | None = None
_NOT_FINGERPRINTED = ("bench.py",)
"""Files of those packages that no trial runs (robot/bench.py times the engine)."""
code_fingerprint()  # at import, when the code it describes is loaded (files may change later)


class Store:
    """``OUT/results.parquet``: a directory of Parquet parts, one per finished batch."""

    def __init__(self, out: str | os.PathLike[str]) -> None:
        self.out = Path(out)
        self.dir = self.out / RESULTS

    def parts(self) -> list[Path]:
        if not self.dir.is_dir():
            return []
        return sorted(p for p in self.dir.glob("part-*.parquet"))

    def read(self) -> pd.DataFrame:
        """Every row written so far, each trial once. A part is read through the one bounded
        Parquet reader (:func:`robot.bounded_parquet.read_table`): at most a batch's rows and
        :data:`MAX_PART_BYTES` decoded, or a :class:`SweepError` of one line."""
        import pyarrow.parquet as pq

        from robot import bounded_parquet

        parts = self.parts()
        if not parts:
            return pd.DataFrame()
        tables = []
        for p in parts:
            try:
                names = pq.read_schema(p).names
                tables.append(
                    bounded_parquet.read_table(
                        p, names, max_rows=batch.MAX_BATCH, max_bytes=MAX_PART_BYTES
                    ).to_pandas()
                )
            except (ValueError, OSError) as exc:
                raise SweepError(f"{arg('resume')}: {' '.join(str(exc).split())[:300]}") from None
        df = pd.concat(tables, ignore_index=True)
        return df.drop_duplicates(["condition", "index"], keep="first", ignore_index=True)

    def meta(self) -> list[dict[str, Any]]:
        import pyarrow.parquet as pq

        out = []
        for p in self.parts():
            try:
                raw = (pq.read_schema(p).metadata or {}).get(META_KEY)
                out.append(json.loads(raw) if raw else {})
            except (ValueError, OSError, RecursionError) as exc:
                why = " ".join(str(exc).split())[:200]
                raise SweepError(f"{p}: not a part of a sweep ({why})") from None
        return out

    def write(self, df: pd.DataFrame, meta: Mapping[str, Any]) -> Path:
        """Write one part atomically (a temporary file renamed): a part is whole or absent."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        self.dir.mkdir(parents=True, exist_ok=True)
        keys = "\n".join(f"{c} {i}" for c, i in zip(df["condition"], df["index"], strict=True))
        name = f"part-{hashlib.sha256(keys.encode()).hexdigest()[:20]}.parquet"
        table = pa.Table.from_pandas(df, preserve_index=False)
        if "error" in table.column_names:
            i = table.column_names.index("error")
            table = table.set_column(i, "error", table.column("error").cast(pa.string()))
        table = table.replace_schema_metadata(
            (table.schema.metadata or {}) | {META_KEY: json.dumps(dict(meta)).encode()}
        )
        tmp = self.dir / f".{name}.{os.getpid()}.tmp"
        pq.write_table(table, tmp)
        os.replace(tmp, self.dir / name)
        return self.dir / name


# --------------------------------------------------------------------------- engines
@dataclass(frozen=True)
class _Task:
    """One batch: trials of one model, as (condition id, index, spec)."""

    trials: tuple[tuple[str, int, Any], ...]


def _plan(grid: Grid, todo: Sequence[tuple[Condition, int]], size: int) -> list[_Task]:
    runner = grid.runner
    return plan_tasks(runner, [(c.id, i, runner.spec(c, i, grid.network)) for c, i in todo], size)


def plan_tasks(runner: Any, trials: Sequence[tuple[Any, int, Any]], size: int) -> list[_Task]:
    """``(key, index, spec)`` trials in batches of at most ``size`` trials that share a model
    (``runner.group``), in the order given within each batch. The results do not depend on
    ``size``; :func:`batch_size_for` picks one."""
    groups: dict[Any, list[tuple[Any, int, Any]]] = {}
    for item in trials:
        groups.setdefault(runner.group(item[2]), []).append(item)
    tasks = []
    for members in groups.values():
        for lo in range(0, len(members), size):
            tasks.append(_Task(tuple(members[lo : lo + size])))
    return tasks


def batch_size_for(engine: str, trials: int, workers: int | None, size: int | None = None) -> int:
    """Trials per batch: ``size`` if given; local: :data:`LOCAL_BATCH`; Ray: about four tasks
    per worker, within :data:`RAY_BATCH`."""
    if size:
        return size
    if engine == "local":
        return LOCAL_BATCH
    share = math.ceil(trials / (4 * (workers or batch.default_threads())))
    return min(max(share, RAY_BATCH[0]), RAY_BATCH[1])


def run_tasks(
    experiment: str,
    tasks: Sequence[_Task],
    engine: str,
    workers: int | None,
    on_rows: Callable[[_Task, list[dict[str, Any]]], None],
    bar: Any,
) -> None:
    """Run ``tasks`` on ``engine`` (Ray joined already, :func:`ray_session`): each batch's
    rows, in its order, go to ``on_rows(task, rows)`` when it finishes; ``bar.update(k)``
    counts trials. Local batches run in order, Ray's as they return."""
    runner = experiments_available()[experiment]
    if engine == "local":
        _run_local(runner, tasks, workers, on_rows, bar)
    else:
        _run_ray(experiment, tasks, workers, on_rows, bar)


@contextlib.contextmanager
def ray_session(engine: str, address: str | None, workers: int | None, needed: bool = True):
    """Join the Ray cluster (or start a local one) for the block when ``engine`` is ray and
    there is work (``needed``); a cluster started here is shut down at the end."""
    started = engine == "ray" and needed and _ray_connect(address, workers)
    try:
        yield
    finally:
        if started:
            _ray().shutdown()


def run_task(experiment: str, specs: Sequence[Any], threads: int | None = None):
    """Run one batch (in any process): its rows, in order, and this process's
    :func:`code_fingerprint`. Module-level so that Ray workers can import it."""
    path = os.environ.get(CRASH_ENV)
    if path and not os.path.exists(path):
        Path(path).write_text(str(os.getpid()))
        os._exit(17)  # a worker dying mid-task, for the retry test
    rows = experiments_available()[experiment].run(specs, threads=threads)
    return rows, code_fingerprint()


def _run_local(runner, tasks, workers, on_rows, bar) -> None:
    for task in tasks:
        rows = runner.run([s for _, _, s in task.trials], threads=workers, on_done=bar.update)
        on_rows(task, rows)


def check_address(address: str, timeout: float = 5.0) -> None:
    """Refuse a Ray address that does not answer: ``host:port`` (or ``ray://host:port``) must
    accept a TCP connection within ``timeout`` s; ``auto`` is left to Ray."""
    if address == "auto":
        return
    m = re.fullmatch(r"(?:ray://)?\[?([^\]\s]+?)\]?:(\d{1,5})", address.strip())
    if not m:
        raise SweepError(
            f"{arg('address', address)}: expected HOST:PORT (e.g. 10.0.0.5:6379) or auto"
        )
    host, port = m.group(1), int(m.group(2))
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError as exc:
        reason = exc.strerror or str(exc) or type(exc).__name__
        raise SweepError(f"cannot reach a Ray cluster at {address}: {reason}") from None
    _probe_ray(address)


RAY_JOIN_TIMEOUT_S = 45.0
"""How long a Ray cluster may take to accept the sweep's driver. ``ray.init`` itself retries
for minutes when something that is not Ray answers at the address; the probe gives up here."""


def _probe_ray(address: str) -> None:
    """Join the cluster at ``address`` from a short-lived process, within
    :data:`RAY_JOIN_TIMEOUT_S`: a wrong address fails here, in bounded time, with one line."""
    import subprocess
    import sys

    code = (
        "import sys, ray\n"
        "ray.init(address=sys.argv[1], include_dashboard=False, log_to_driver=False,"
        " configure_logging=False)\n"
        "ray.shutdown()\n"
    )
    try:
        done = subprocess.run(
            [sys.executable, "-c", code, address], capture_output=True, text=True,
            timeout=RAY_JOIN_TIMEOUT_S,
        )  # fmt: skip
    except subprocess.TimeoutExpired:
        raise SweepError(
            f"cannot join the Ray cluster at {address}: no Ray answered within "
            f"{RAY_JOIN_TIMEOUT_S:g} s (is it the head's GCS port, 6379 by default?)"
        ) from None
    if done.returncode != 0:
        lines = [ln for ln in done.stderr.strip().splitlines() if ln.strip()]
        reason = lines[-1].strip()[:200] if lines else f"exit status {done.returncode}"
        raise SweepError(f"cannot join the Ray cluster at {address}: {reason}")


def _ray():
    try:
        import ray
    except ImportError:
        raise SweepError(
            f"{arg('engine', 'ray')} needs Ray: pip install 'trisphere-lab[ray]' (or "
            "'ray[default]>=2.9')"
        ) from None
    return ray


@contextlib.contextmanager
def _stderr_silenced():
    """File descriptor 2 goes nowhere within the block: Ray's C++ client writes a warning a
    second straight to it while it looks for a cluster, which would bury the one line a
    failure gets."""
    import sys

    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        sys.stderr.flush()
        os.dup2(saved, 2)
        os.close(saved)


def _ray_connect(address: str | None, workers: int | None) -> bool:
    """Join the cluster at ``address`` (or start a local one) unless Ray is running in this
    process already; True if this call started it (the sweep shuts it down at the end)."""
    ray = _ray()
    if ray.is_initialized():
        return False
    kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                          "configure_logging": False}  # fmt: skip
    if address:
        kw["address"] = address
    else:
        kw["num_cpus"] = workers or batch.default_threads()
    try:
        with _stderr_silenced():
            ray.init(**kw)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        where = f"join the Ray cluster at {address}" if address else "start a local Ray"
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise SweepError(f"cannot {where}: {first}") from None
    return True


def _run_ray(experiment, tasks, workers, on_rows, bar) -> None:
    ray = _ray()
    pending: dict[Any, _Task] = {}
    try:
        remote = ray.remote(num_cpus=1, max_retries=RAY_RETRIES)(run_task)
        mine = code_fingerprint()
        limit = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        queue = list(tasks)
        while queue or pending:
            while queue and len(pending) < 2 * limit:
                task = queue.pop(0)
                ref = remote.remote(experiment, [s for _, _, s in task.trials], 1)
                pending[ref] = task
            done, _ = ray.wait(list(pending), num_returns=1)
            task = pending.pop(done[0])
            try:
                rows, theirs = ray.get(done[0])
            except ray.exceptions.RayError as exc:
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
                raise SweepFailed(
                    f"a Ray task failed after {RAY_RETRIES} retries ({type(exc).__name__}: "
                    f"{first[:200]}); the finished batches are saved, --resume continues"
                ) from exc
            if theirs != mine:
                raise SweepError(
                    f"a Ray worker runs other code (fingerprint {theirs}, here {mine}): install "
                    "the same trisphere-lab on every node"
                )
            on_rows(task, rows)
            bar.update(len(task.trials))
    finally:
        for ref in pending:  # a failure stops the sweep: what is still queued is dropped
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)


# --------------------------------------------------------------------------- the sweep
def _check_engine(
    engine: str,
    address: str | None,
    workers: int | None,
    batch_size: int | None,
    resume: bool,
    out: str | os.PathLike[str] | None,
) -> None:
    if engine not in ENGINES:
        raise SweepError(f"unknown engine {engine!r}; choose from {', '.join(ENGINES)}")
    if address is not None and engine != "ray":
        raise SweepError(f"{arg('address')} needs {arg('engine', 'ray')}")
    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise SweepError(f"{arg('workers')} must be >= 1, got {workers!r}")
    if batch_size is not None and not 1 <= batch_size <= batch.MAX_BATCH:
        raise SweepError(f"batch_size must be in 1..{batch.MAX_BATCH}, got {batch_size!r}")
    if resume and out is None:
        raise SweepError(f"{arg('resume')} needs {arg('out')}, the folder of the sweep to continue")


def _results_there(
    store: Store, grid: Grid, columns: list[str], resume: bool, force: bool = False
) -> pd.DataFrame:
    """The trials already in ``store`` (refused unless resuming the same grid, same code; a
    summary there of no sweep's is kept unless ``force``)."""
    if store.out.exists() and not store.out.is_dir():
        raise SweepError(f"{arg('out', str(store.out))}: exists and is not a folder")
    if not store.parts():
        summary = store.out / "summary.md"
        if summary.exists() and not force:
            raise SweepError(
                f"{summary} exists; give --force to replace it, or choose another --out"
            )
        return pd.DataFrame()
    if not resume:
        raise SweepError(
            f"{store.dir} holds results already; add {arg('resume')} to continue that sweep "
            f"or choose another {arg('out')}"
        )
    for meta in store.meta():
        if meta.get("code") != code_fingerprint():
            raise SweepError(
                f"the results in {store.dir} were made by other code (fingerprint "
                f"{meta.get('code')}, now {code_fingerprint()}); choose another {arg('out')}"
            )
    have = store.read()
    missing = [c for c in columns if c not in have.columns]
    if missing or grid.experiment not in set(have["experiment"]):
        raise SweepError(
            f"the results in {store.dir} are of another grid (no column "
            f"{(missing or ['experiment'])[0]!r}); choose another {arg('out')}"
        )
    return have


def sweep(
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
    engine: str = "local",
    address: str | None = None,
    workers: int | None = None,
    out: str | os.PathLike[str] | None = None,
    resume: bool = False,
    yes: bool = False,
    progress: bool = True,
    batch_size: int | None = None,
    keep_traces: int | str | None = None,
    force: bool = False,
    sampler: str = "grid",
    budget: int | None = None,
    seed: int = 0,
    objective: str | None = None,
) -> pd.DataFrame:
    """Run a sweep (see the module docstring) and return its table: one row per trial of the
    grid, in grid order (conditions as :meth:`Grid.conditions`, then trial index); with
    ``sampler="optuna"``, ``budget`` settings chosen adaptively instead of the grid
    (:mod:`experiments.adaptive`; ``seed`` seeds the sampler, ``objective`` names the measure).

    Args:
        experiment: ``"corner"`` (or ``"avoidance"``, see :class:`AvoidanceSweep`).
        weights, biases, controllers, wheels, mechanics, angles, trials, seconds, network:
            the grid (:func:`make_grid`); ``seconds`` is the trial length (default the
            experiment's, 20 s for a corner trial).
        engine: ``"local"`` or ``"ray"``.
        address: a Ray cluster (``HOST:PORT`` of its head, or ``auto``); ``None`` starts a
            local one.
        workers: local: physics threads (default the cores here); ray: tasks at once
            (default the cluster's CPUs; a local cluster gets this many CPUs).
        out: folder of the dataset, summary and figures; ``None`` keeps nothing on disk.
        resume: continue the sweep in ``out``: trials already there are skipped.
        force: replace a ``summary.md`` in ``out`` that no sweep there made (without it, or
            ``resume``, that is a :class:`SweepError`).
        yes: allow more than :data:`TRIAL_LIMIT` trials.
        progress: a progress bar with the time left (stderr).
        batch_size: trials per batch (default :data:`LOCAL_BATCH`; Ray: a share of the
            grid, within :data:`RAY_BATCH`); the results do not depend on it.
        keep_traces: keep the traces (Parquet, with state: ``trisphere replay`` opens them)
            of chosen trials in ``out/traces/``: ``N`` the first N trials of every
            condition, or a query of the table (``"not escaped"``, ``"`w:H1>H1` == 2"``);
            at most :data:`MAX_KEPT_TRACES`. Each is replayed after the sweep
            (:func:`experiments.trial`), the same trial with the same result.

    Raises:
        SweepError: bad input (nothing is written or run).
    """
    if sampler not in ("grid", "optuna"):
        raise SweepError(f"unknown sampler {sampler!r}; choose from grid, optuna")
    if sampler == "optuna":
        from experiments import adaptive

        return adaptive.search(
            experiment, budget=budget, seed=seed,
            objective=objective, engine=engine, address=address, workers=workers,
            batch_size=batch_size, out=out, resume=resume, progress=progress,
            weights=weights, biases=biases, controllers=controllers, wheels=wheels,
            mechanics=mechanics, angles=angles, trials=trials, seconds=seconds,
            network=network,
        )  # fmt: skip
    if budget is not None or objective is not None:
        raise SweepError("--budget and --objective need --sampler optuna")
    _check_engine(engine, address, workers, batch_size, resume, out)
    _check_keep(keep_traces, out, experiment)
    grid = make_grid(
        experiment, weights=weights, biases=biases, controllers=controllers, wheels=wheels,
        mechanics=mechanics, angles=angles, trials=trials, seconds=seconds, network=network,
        yes=yes,
    )  # fmt: skip
    if engine == "ray":
        _ray()
        if address is not None:
            check_address(address)
    conditions = grid.conditions()
    params = {c.id: grid.columns(c) for c in conditions}
    columns = list(next(iter(params.values())))
    store = Store(out) if out is not None else None
    have = (
        _results_there(store, grid, columns, resume, force) if store is not None else pd.DataFrame()
    )
    done = set(zip(have.get("condition", []), have.get("index", []), strict=True))
    todo = [(c, i) for c in conditions for i in range(grid.trials) if (c.id, i) not in done]
    meta = {"format": FORMAT, "code": code_fingerprint(), "experiment": grid.experiment,
            "package": _version()}  # fmt: skip
    with ray_session(engine, address, workers, bool(todo)):
        df = _sweep_todo(grid, conditions, params, columns, store, have, todo, meta,
                         engine, workers, batch_size, progress)  # fmt: skip
    if keep_traces is not None and store is not None:
        keep_trial_traces(df, grid, store.out / "traces", keep_traces)
    return df


def _check_keep(keep: Any, out: Any, experiment: str) -> None:
    """Refuse, before anything runs, a ``keep_traces`` that cannot be honoured."""
    if keep is None:
        return
    if out is None:
        raise SweepError(f"{arg('keep_traces')} needs {arg('out')}, the folder to keep them in")
    if experiment != "corner":
        raise SweepError(f"{arg('keep_traces')}: only a corner sweep's trials can be replayed")
    if isinstance(keep, bool) or not isinstance(keep, int | str):
        raise SweepError(f"{arg('keep_traces')}: a number of trials per condition or a query")
    if isinstance(keep, int) and keep < 1:
        raise SweepError(f"{arg('keep_traces')} must be >= 1, got {keep}")
    if isinstance(keep, str) and not keep.strip():
        raise SweepError(f"{arg('keep_traces')}: an empty query")


MAX_KEPT_TRACES = 500
"""Traces a sweep keeps at most (a 20 s corner trial's Parquet with its state is about 1 MB)."""


def keep_trial_traces(df: pd.DataFrame, grid: Grid, folder: Path, keep: int | str) -> list[Path]:
    """Replay the chosen trials of a sweep's table and write each one's trace as
    ``folder/<condition>/trial-<index>.parquet`` (see ``keep_traces`` of :func:`sweep`)."""
    from experiments.rerun import trial

    if isinstance(keep, int):
        chosen = df[df["index"] < keep]
    else:
        try:
            chosen = df.query(keep)
        except Exception as exc:  # pandas raises many kinds for a bad expression
            raise SweepError(f"{arg('keep_traces')}: not a query of the table ({exc})") from None
    if len(chosen) > MAX_KEPT_TRACES:
        raise SweepError(
            f"{arg('keep_traces')} chooses {len(chosen)} trials, more than {MAX_KEPT_TRACES}"
        )
    written = []
    for _, row in chosen.iterrows():
        sim = trial(row, network=grid.network if row.get("network") else None)
        path = folder / str(row["condition"]) / f"trial-{int(row['index'])}.parquet"
        path.parent.mkdir(parents=True, exist_ok=True)
        sim.trace.to_parquet(path)
        written.append(path)
    return written


def _sweep_todo(grid, conditions, params, columns, store, have, todo, meta, engine, workers,
                batch_size, progress) -> pd.DataFrame:  # fmt: skip
    """The part of :func:`sweep` that writes and runs (Ray joined already)."""
    if store is not None:
        store.out.mkdir(parents=True, exist_ok=True)
        (store.out / "sweep.json").write_text(
            json.dumps(grid.as_dict() | {"code": meta["code"]}, indent=2) + "\n"
        )
    fresh: list[pd.DataFrame] = []

    def on_rows(task: _Task, rows: list[dict[str, Any]]) -> None:
        table = []
        for (cond_id, index, _), row in zip(task.trials, rows, strict=True):
            if row.get("index", index) != index:
                raise RuntimeError("a batch returned its rows out of order")
            table.append(params[cond_id] | row)
        df = pd.DataFrame(table)
        fresh.append(df)
        if store is not None:
            store.write(df, meta)

    from tqdm.auto import tqdm

    started = time.perf_counter()
    with tqdm(total=len(todo), unit="trial", desc=f"sweep {grid.experiment}",
              disable=not progress, smoothing=0.1) as bar:  # fmt: skip
        if todo:
            size = batch_size_for(engine, len(todo), workers, batch_size)
            run_tasks(grid.experiment, _plan(grid, todo, size), engine, workers, on_rows, bar)
    elapsed = time.perf_counter() - started
    df = _table(grid, conditions, [have, *fresh], columns)
    if store is not None:
        write_outputs(df, grid, store.out, elapsed=elapsed, ran=len(todo))
    return df


def _table(grid, conditions, parts, columns) -> pd.DataFrame:
    parts = [p for p in parts if len(p)]
    if not parts:
        return pd.DataFrame(columns=columns)
    df = pd.concat(parts, ignore_index=True)
    df = df.drop_duplicates(["condition", "index"], keep="first")
    order = {c.id: k for k, c in enumerate(conditions)}
    df = df[df["condition"].isin(order)]
    df = df.assign(_order=df["condition"].map(order)).sort_values(["_order", "index"])
    df = df.drop(columns="_order").reset_index(drop=True)
    if "error" in df.columns:  # None where no error, whether fresh or read back from Parquet
        df["error"] = df["error"].astype(object).where(df["error"].notna(), None)
    first = [c for c in columns if c in df.columns]
    rest = [c for c in df.columns if c not in first]
    return df[first + rest]


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("trisphere-lab")
    except PackageNotFoundError:  # pragma: no cover - a checkout never installed
        return "unknown"


# --------------------------------------------------------------------------- summary
def summarize(df: pd.DataFrame, grid: Grid) -> pd.DataFrame:
    """One row per condition: its parameters, ``n``, the errors, each rate with its count and
    Wilson 95 % interval, and each mean (``escape_time_s`` over the escaped trials)."""
    runner = grid.runner
    groups = dict(tuple(df.groupby("condition", sort=False))) if len(df) else {}
    empty = df.iloc[:0]
    out = []
    for cond in grid.conditions():
        sel = groups.get(cond.id, empty)
        n = len(sel)
        row = grid.columns(cond)
        row["n"] = n
        row["errors"] = int(sel["error"].notna().sum()) if "error" in sel else 0
        for rate in runner.rates:
            k = int(sel[rate].sum()) if n else 0
            low, high = stats.wilson(k, n)
            row[f"{rate}_count"] = k
            row[f"{rate}_rate"] = k / n if n else math.nan
            row[f"{rate}_low"], row[f"{rate}_high"] = low, high
        for mean in runner.means:
            values = sel[mean] if n else pd.Series(dtype=float)
            if mean == "escape_time_s" and n:
                values = values[sel["escaped"].astype(bool)]
            row[f"{mean}_mean"] = float(values.mean()) if len(values) else math.nan
        out.append(row)
    return pd.DataFrame(out)


def summary_markdown(summary: pd.DataFrame, grid: Grid, elapsed: float | None = None) -> str:
    """The summary as a markdown table (the grid's varying parameters, n, rates, means)."""
    from experiments.report import table

    runner = grid.runner
    varying = [
        c
        for c in ("controller", "network", "wheels", "mechanics", "angle_deg")
        if summary[c].nunique(dropna=False) > 1
    ]
    varying += [c for c in summary.columns if c.startswith(("w:", "b:"))]
    header = [*varying, "n"]
    header += [r.replace("_", " ") for r in runner.rates]
    header += [m.replace("_", " ") for m in runner.means[:3]]
    rows = []
    for r in summary.to_dict("records"):
        cells: list[Any] = [r[c] for c in varying] + [r["n"]]
        for rate in runner.rates:
            n = r["n"]
            cells.append(stats.fmt_rate(r[f"{rate}_count"], n) if n else "n/a")
        cells += [r[f"{m}_mean"] for m in runner.means[:3]]
        rows.append(cells)
    lines = [
        f"# Sweep `{grid.experiment}`",
        "",
        f"{len(summary)} conditions x {grid.trials} trials of {grid.seconds:g} s at most. "
        "Rates with Wilson 95 % intervals"
        + ("; time to escape over the escaped trials" if "escaped" in runner.rates else "")
        + ". Every trial's row is in `results.parquet`.",
        "",
        table(header, rows),
    ]
    if elapsed is not None:
        lines.append(f"Ran in {elapsed:.1f} s (wall clock).\n")
    return "\n".join(lines)


def heatmaps(df: pd.DataFrame, grid: Grid) -> dict[str, Any]:
    """Figures by name: each of the experiment's heat-map measures over the first two swept
    axes (a grid of panels over the other parameters that vary), or a line with Wilson
    intervals over a single swept axis; the base network's values are marked (white star,
    dashed line). Empty when nothing is swept."""
    axes = grid.axes()
    if not axes or df.empty:
        return {}
    runner = grid.runner
    summary = summarize(df, grid)
    x_col, x_values, x_ref = axes[0]
    y = axes[1] if len(axes) > 1 else None
    facet_cols = [c for c in ("controller", "network", "wheels", "mechanics", "angle_deg")
                  if c not in (x_col, y[0] if y else None)]  # fmt: skip
    facet_cols += [a[0] for a in axes[2:] if a[0] not in facet_cols]
    summary = summary[summary[x_col].notna()]
    facets = list(summary.groupby(facet_cols, dropna=False, sort=False).groups)
    facets = [f if isinstance(f, tuple) else (f,) for f in facets]
    shown = facets[:MAX_PANELS]
    out = {}
    for metric in runner.heat:
        is_rate = metric in runner.rates
        value = f"{metric}_rate" if is_rate else f"{metric}_mean"
        ncol = min(3, len(shown))
        nrow = math.ceil(len(shown) / ncol)
        fig = new_figure(4.6 * ncol, 3.9 * nrow)
        panels = fig.subplots(nrow, ncol, squeeze=False)
        for k, facet in enumerate(shown):
            ax = panels[k // ncol][k % ncol]
            sel = summary
            for col, v in zip(facet_cols, facet, strict=True):
                sel = sel[(sel[col] == v) | (sel[col].isna() & pd.isna(v))]
            title = ", ".join(
                f"{c.replace('_deg', '')} {v:g}" if isinstance(v, float) else f"{v}"
                for c, v in zip(facet_cols, facet, strict=True)
                if not (isinstance(v, float) and math.isnan(v)) and v != ""
            )
            if y is not None:
                _heat_panel(fig, ax, sel, metric, value, is_rate, (x_col, x_values, x_ref), y)
            else:
                _line_panel(ax, sel, metric, value, is_rate, (x_col, x_values, x_ref))
            ax.set_xlabel(x_col)
            ax.set_title(title, fontsize=9)
        for k in range(len(facets), nrow * ncol):
            panels[k // ncol][k % ncol].set_visible(False)
        fig.suptitle(
            f"{grid.experiment} sweep: {metric.replace('_', ' ')} ({grid.trials} trials per cell)"
        )
        fig.tight_layout()
        out[f"sweep_{metric}"] = fig
    return out


def _heat_panel(
    fig: Any, ax: Any, sel: pd.DataFrame, metric: str, value: str, is_rate: bool,
    x: tuple[str, Sequence[float], Any], y: tuple[str, Sequence[float], Any],
) -> None:  # fmt: skip
    """One facet of a heat map: ``value`` over the x and y axes, each cell labelled."""
    (x_col, x_values, x_ref), (y_col, y_values, y_ref) = x, y
    xs, ys = sorted(x_values), sorted(y_values)
    grid_v = np.full((len(ys), len(xs)), np.nan)
    for r in sel.to_dict("records"):
        grid_v[ys.index(r[y_col]), xs.index(r[x_col])] = r[value]
    image = ax.pcolormesh(
        _edges(xs), _edges(ys), grid_v, cmap="viridis",
        vmin=0.0 if is_rate else None, vmax=1.0 if is_rate else None,
    )  # fmt: skip
    if len(xs) * len(ys) <= 144:
        for i, yv in enumerate(ys):
            for j, xv in enumerate(xs):
                if np.isfinite(grid_v[i, j]):
                    ax.text(xv, yv, f"{grid_v[i, j]:.2g}", ha="center",
                            va="center", fontsize=7, color="w")  # fmt: skip
    fig.colorbar(image, ax=ax, label=metric.replace("_", " "))
    if x_ref is not None and y_ref is not None:
        ax.plot([x_ref], [y_ref], marker="*", ms=14, color="w", mec="k",
                ls="none", label="base network")  # fmt: skip
        ax.legend(loc="upper right", fontsize=7)
    ax.set_ylabel(y_col)


def _line_panel(
    ax: Any, sel: pd.DataFrame, metric: str, value: str, is_rate: bool,
    x: tuple[str, Sequence[float], Any],
) -> None:  # fmt: skip
    """One facet over a single swept axis: the measure with its Wilson band for a rate."""
    x_col, _, x_ref = x
    sel = sel.sort_values(x_col)
    xs = sel[x_col].to_numpy(float)
    ax.plot(xs, sel[value], "o-")
    if is_rate:
        ax.fill_between(xs, sel[f"{metric}_low"], sel[f"{metric}_high"], alpha=0.25)
        ax.set_ylim(-0.02, 1.02)
    if x_ref is not None:
        ax.axvline(x_ref, ls="--", color="k", lw=1, label="base network")
        ax.legend(fontsize=7)
    ax.set_ylabel(metric.replace("_", " "))
    ax.grid(alpha=0.3)


def _edges(values: Sequence[float]) -> np.ndarray:
    """Cell edges around sorted ``values``: midway between neighbours, and as far out at the
    ends (so that an unevenly spaced axis is drawn where its values are)."""
    v = np.asarray(values, dtype=float)
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


def write_outputs(
    df: pd.DataFrame, grid: Grid, out: str | os.PathLike[str], elapsed: float | None = None,
    ran: int | None = None,
) -> list[Path]:  # fmt: skip
    """``summary.csv``, ``summary.md`` and the heat maps of ``df`` in ``out``."""
    out = Path(out)
    summary = summarize(df, grid)
    written = [write_csv(summary, out / "summary.csv")]
    written.append(write_text(out / "summary.md", summary_markdown(summary, grid, elapsed)))
    for name, fig in heatmaps(df, grid).items():
        written += write_figure(fig, out, name)
    return written


__all__ = [
    "ENGINES",
    "EXPERIMENTS",
    "TRIAL_LIMIT",
    "Condition",
    "Grid",
    "Store",
    "SweepError",
    "SweepFailed",
    "check_address",
    "code_fingerprint",
    "heatmaps",
    "make_grid",
    "parse_bias",
    "parse_values",
    "parse_weight",
    "summarize",
    "sweep",
    "write_outputs",
]
