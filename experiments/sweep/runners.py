"""The experiments a sweep runs: how each turns a grid point and a trial index into the spec of
a trial, which trials share a batch, how a batch runs, and what the summary shows of it."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

from experiments.sweep.condition import Condition
from robot import corner_batch, measure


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
    default_seconds = measure.AVOIDANCE_SECONDS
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
    """The sweepable experiments by name."""
    return {runner.name: runner for runner in (CornerSweep(), AvoidanceSweep())}


EXPERIMENTS = tuple(experiments_available())
"""Experiments ``trisphere sweep`` knows."""
