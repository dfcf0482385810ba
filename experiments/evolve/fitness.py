"""An evolution's trials and fitness: the trial specs of a candidate, their run on the sweep's
engines, the fitness components and their weighted sum, and the held-out trials."""

from __future__ import annotations

import importlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from experiments.evolve.parameters import HELDOUT_ANGLES, MRC_RECURRENT, Setup
from robot import corner_batch, measure

# The package binds the name experiments.sweep to the function; this is the module.
sw: Any = importlib.import_module("experiments.sweep")


def _spec(setup: Setup, index: int, angle: float, stage: str | None, weights=(), biases=(),
          network: str | None = None) -> Any:  # fmt: skip
    """One trial of ``setup``'s experiment with these weights, biases or network file."""
    if setup.experiment == "corner":
        return corner_batch.CornerSpec(
            kind="network", angle=angle, index=index, wheels=setup.wheels,
            mechanics=setup.mechanics, seconds=setup.seconds, weights=tuple(weights),
            biases=tuple(biases), network=network, stage=stage,
        )  # fmt: skip
    spec = {"kind": "network", "index": index, "wheels": setup.wheels,
            "mechanics": setup.mechanics, "seconds": setup.seconds, "stage": stage}  # fmt: skip
    if weights:
        spec["weights"] = tuple(weights)
    if biases:
        spec["biases"] = tuple(biases)
    if network is not None:
        spec["network"] = network
    return spec


@dataclass(frozen=True)
class Candidate:
    """What one individual's trials run: weights and biases on the base network, or a whole
    network file (a structure)."""

    weights: tuple[tuple[tuple[str, str], float], ...] = ()
    biases: tuple[tuple[str, float], ...] = ()
    network: str | None = None


def candidate(setup: Setup, x: np.ndarray) -> Candidate:
    """The trials' changes for parameter vector ``x`` (the zeroed memory where it applies)."""
    weights: dict[tuple[str, str], float] = {}
    if setup.start == "zeroed":
        weights.update({k: 0.0 for k in MRC_RECURRENT})
    biases: dict[str, float] = {}
    for p, v in zip(setup.parameters, x, strict=True):
        if p.is_bias:
            biases[p.neuron] = float(v)
        else:
            weights[p.synapse] = float(v)
    return Candidate(tuple(weights.items()), tuple(biases.items()))


def run_trials(
    setup: Setup,
    jobs: Sequence[tuple[Any, int, Any]],
    engine: str,
    workers: int | None,
    batch_size: int | None,
    bar: Any,
) -> dict[tuple[Any, int], dict[str, Any]]:
    """Rows of ``(key, k, spec)`` trials by ``(key, k)``, through the sweep's engines."""
    out: dict[tuple[Any, int], dict[str, Any]] = {}

    def on_rows(task: Any, rows: list[dict[str, Any]]) -> None:
        for (key, k, _), row in zip(task.trials, rows, strict=True):
            out[(key, k)] = row

    runner = sw.experiments_available()[setup.experiment]
    size = sw.batch_size_for(engine, len(jobs), workers, batch_size)
    sw.run_tasks(setup.experiment, sw.plan_tasks(runner, jobs, size), engine, workers, on_rows,
                 bar)  # fmt: skip
    return out


def components(setup: Setup, rows: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """The fitness components of one individual's trials."""
    if setup.experiment == "corner":
        escaped = np.array([bool(r["escaped"]) for r in rows])
        times = np.array([float(r["escape_time_s"]) if e else setup.seconds
                          for r, e in zip(rows, escaped, strict=True)])  # fmt: skip
        return {
            "one_turn_rate": float(np.mean([bool(r["single_turn"]) for r in rows])),
            "escape_rate": float(escaped.mean()),
            "time_to_escape_s": float(times.mean()),
        }
    return {
        "contacts_per_min": float(np.mean([r["contacts_per_min"] for r in rows])),
        "coverage_m2": float(np.mean([r["area_m2"] for r in rows])),
        "stuck_s": float(np.mean([r["stuck_s"] for r in rows])),
    }


def fitness_of(setup: Setup, parts: Mapping[str, float], synapses: int = 0) -> float:
    w = dict(setup.fitness)
    if setup.experiment == "corner":
        f = (w["one_turn"] * parts["one_turn_rate"] + w["escape"] * parts["escape_rate"]
             - w["time"] * parts["time_to_escape_s"] / setup.seconds)  # fmt: skip
    else:
        f = (w["coverage"] * parts["coverage_m2"] - w["contacts"] * parts["contacts_per_min"]
             - w["stuck"] * parts["stuck_s"] / setup.seconds)  # fmt: skip
    if setup.structure:
        f -= setup.synapse_cost * synapses
    return float(f)


def _evaluate(setup, generation, candidates, engine, workers, batch_size, bar):
    """Every candidate of a generation on the generation's trials: their rows (with the
    individual and generation) and each one's components."""
    jobs = []
    for i, c in enumerate(candidates):
        for k in range(setup.trials):
            spec = _spec(setup, setup.index(generation, k), setup.angle(k), measure.EVOLUTION,
                         c.weights, c.biases, c.network)  # fmt: skip
            jobs.append((i, k, spec))
    rows = run_trials(setup, jobs, engine, workers, batch_size, bar)
    trial_rows, parts = [], []
    for i in range(len(candidates)):
        mine = [rows[(i, k)] for k in range(setup.trials)]
        parts.append(components(setup, mine))
        for row in mine:
            trial_rows.append({"generation": generation, "individual": i} | row)
    return trial_rows, parts


def heldout_trials(setup: Setup) -> list[tuple[float, int]]:
    """``(angle, index)`` of the held-out trials: evaluation-stage indices ``0..heldout-1`` at
    the training and the held-out angles (corner), runs ``0..heldout-1`` (avoidance)."""
    if setup.experiment != "corner":
        return [(math.nan, i) for i in range(setup.heldout)]
    angles = sorted(set(setup.angles) | set(HELDOUT_ANGLES))
    return [(a, i) for a in angles for i in range(setup.heldout)]


def _heldout_size(setup: Setup) -> int:
    return 2 * len(heldout_trials(setup))


def _unseen(setup: Setup, angle: float) -> bool:
    return setup.experiment == "corner" and angle not in setup.angles
