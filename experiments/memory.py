"""How much memory is enough: one-turn escapes from a 90 deg corner over a grid of the MRC's
self and cross weights (``trisphere sweep``'s engine, as one experiment of ``results.md``).

The MRC's two hidden neurons H1, H2 each excite themselves (``H1>H1``, ``H2>H2``: the memory,
5.4 in the paper) and inhibit each other (``H1>H2``, ``H2>H1``: -3.55). Both self weights take
each value of :data:`SELF` together and both cross weights each value of :data:`CROSS`, so the
network stays left-right symmetric. Every cell meets the same starts and IR noise (the corner
experiment's seeds), so differences between cells are the weights'.
"""

from __future__ import annotations

import math
from typing import TypedDict

import numpy as np
import pandas as pd

import neuro
from experiments.report import Section, figure_file, table, table_file
from experiments.schedule import check_seconds_scale, check_trials
from experiments.sweep import heatmaps, make_grid, summarize, sweep, weight_column
from robot import measure

SELF_AXIS = "H1>H1,H2>H2"
CROSS_AXIS = "H1>H2,H2>H1"


def _network() -> neuro.Controller:
    """A fresh controller of the paper's network (``neuro.make_controller("network")``)."""
    ctrl = neuro.make_controller("network")
    assert isinstance(ctrl, neuro.Controller), "the network kind is a neuro.Controller"
    return ctrl


_PAPER = _network()
PAPER_SELF = _PAPER.weight("H1", "H1")
PAPER_CROSS = _PAPER.weight("H1", "H2")
SELF = tuple(sorted({0.0, 1.0, 2.0, 3.0, 4.0, 5.0, PAPER_SELF, 6.0, 7.0, 8.0}))
CROSS = tuple(sorted({-8.0, -7.0, -6.0, -5.0, -4.0, PAPER_CROSS, -3.0, -2.0, -1.0, 0.0}))
ANGLE = 90.0
TRIALS = 10
"""Trials per cell: 100 cells x 10 trials, about 4 minutes on two cores."""


class _SweepSpec(TypedDict):
    """The grid of :func:`run`, as keyword arguments of ``sweep`` and ``make_grid``."""

    weights: dict[str, list[float]]
    controllers: str
    wheels: str
    mechanics: str
    angles: list[float]
    trials: int
    seconds: float


def run(
    trials: int | None = None,
    jobs: int = 1,
    seconds_scale: float = 1.0,
    progress: bool = True,
    wheels: str = "friction",
    mechanics: str = "lab",
    self_values: tuple[float, ...] = SELF,
    cross_values: tuple[float, ...] = CROSS,
) -> Section:
    """The sweep, its heat map and a summary (``jobs``: physics threads)."""
    seconds_scale = check_seconds_scale(seconds_scale)
    n = check_trials(trials, TRIALS)
    spec = _SweepSpec(
        weights={SELF_AXIS: list(self_values), CROSS_AXIS: list(cross_values)},
        controllers="network", wheels=wheels, mechanics=mechanics, angles=[ANGLE],
        trials=n, seconds=measure.TRIAL_SECONDS * seconds_scale,
    )  # fmt: skip
    df = sweep("corner", workers=jobs, progress=progress, **spec)
    grid = make_grid("corner", **spec)
    summary = summarize(df, grid)
    figure = heatmaps(df, grid)["sweep_single_turn"]
    s_col, c_col = weight_column(_keys(SELF_AXIS)), weight_column(_keys(CROSS_AXIS))
    rates = ["single_turn_count", "single_turn_rate", "single_turn_low", "single_turn_high"]
    cells = summary[[s_col, c_col, "n", *rates, "escaped_rate", "stuck_rate"]]
    cells = cells.rename(columns={s_col: "self_weight", c_col: "cross_weight"})
    cells = cells.join(pd.DataFrame([_hysteresis(a, b) for a, b in
                                     zip(cells["self_weight"], cells["cross_weight"], strict=True)],
                                    index=cells.index))  # fmt: skip
    numbers = _numbers(cells)
    return Section(
        "memory",
        "How much memory is enough: MRC self and cross weights at 90 deg",
        _markdown(cells, numbers, n, wheels),
        numbers=numbers,
        tables={"memory_sweep": cells.reset_index(drop=True)},
        figures={"memory_sweep": figure},
    )


def _hysteresis(self_w: float, cross_w: float) -> dict[str, float]:
    """Where the cell's MRC switches H1 on and off as I1 rises and falls (``neuro.analysis``);
    ``latches``: once on, H1 stays on even with nothing seen (I1 = -1)."""
    ctrl = _network()
    ctrl.edit(weights={("H1", "H1"): self_w, ("H2", "H2"): self_w,
                       ("H1", "H2"): cross_w, ("H2", "H1"): cross_w})  # fmt: skip
    on, off = neuro.analysis.mrc_switch_levels(ctrl, resolution=401, updates=400)
    return {"switch_on_I1": on, "switch_off_I1": off, "latches": float(math.isnan(off))}


def _keys(axis: str) -> tuple[tuple[str, str], ...]:
    return tuple((src, tgt) for src, tgt in (pair.split(">") for pair in axis.split(",")))


def _cell(cells: pd.DataFrame, self_w: float, cross_w: float) -> pd.Series:
    sel = cells[
        np.isclose(cells["self_weight"], self_w) & np.isclose(cells["cross_weight"], cross_w)
    ]
    return sel.iloc[0]


def _numbers(cells: pd.DataFrame) -> dict[str, float]:
    paper = _cell(cells, PAPER_SELF, PAPER_CROSS)
    best = cells.sort_values("single_turn_rate", ascending=False).iloc[0]
    weak = cells[cells["self_weight"] <= 1.0]
    latching = cells[cells["latches"] == 1.0]
    ridge = cells[cells["single_turn_rate"] >= 0.5]
    top = cells[np.isclose(cells["single_turn_rate"], best["single_turn_rate"])]
    return {
        "paper_single_turn": float(paper["single_turn_rate"]),
        "paper_escaped": float(paper["escaped_rate"]),
        "best_single_turn": float(best["single_turn_rate"]),
        "best_self": float(best["self_weight"]),
        "best_cross": float(best["cross_weight"]),
        "weak_self_single_turn": _pooled(weak),
        "latching_cells": float(len(latching)),
        "latching_single_turn": _pooled(latching),
        "latching_escaped": float(latching["escaped_rate"].mean()) if len(latching) else math.nan,
        "ridge_cells": float(len(ridge)),
        "ridge_latching": float(ridge["latches"].sum()),
        "ridge_at_latch_edge": float(sum(_next_latches(cells, r) for r in ridge.itertuples())),
        "top_cells": float(len(top)),
        "top_switch_off_min": float(top["switch_off_I1"].min()),
        "top_switch_off_max": float(top["switch_off_I1"].max()),
        "cells": float(len(cells)),
    }


def _next_latches(cells: pd.DataFrame, cell) -> bool:
    """Whether the cell with the same self weight and the next stronger cross inhibition
    latches."""
    row = cells[np.isclose(cells["self_weight"], cell.self_weight)]
    stronger = row[row["cross_weight"] < cell.cross_weight]
    if stronger.empty:
        return False
    return bool(stronger.sort_values("cross_weight").iloc[-1]["latches"] == 1.0)


def _pooled(cells: pd.DataFrame) -> float:
    return float(cells["single_turn_count"].sum() / cells["n"].sum()) if len(cells) else math.nan


def _markdown(cells: pd.DataFrame, n: dict[str, float], trials: int, wheels: str) -> str:
    paper = _cell(cells, PAPER_SELF, PAPER_CROSS)
    rows = []
    for self_w in sorted(cells["self_weight"].unique()):
        row = [f"{self_w:g}"]
        for cross_w in sorted(cells["cross_weight"].unique()):
            r = _cell(cells, self_w, cross_w)
            mark = (
                "**"
                if math.isclose(self_w, PAPER_SELF) and math.isclose(cross_w, PAPER_CROSS)
                else ""
            )
            row.append(f"{mark}{r['single_turn_rate']:.1f}{mark}")
        rows.append(row)
    header = ["self \\ cross", *(f"{c:g}" for c in sorted(cells["cross_weight"].unique()))]
    return "\n".join(
        [
            f'`trisphere sweep corner --weight "{SELF_AXIS}=..." --weight "{CROSS_AXIS}=..." '
            f"--angles {ANGLE:g} --trials {trials}`: {len(cells)} cells x {trials} corner trials "
            f"({wheels} wheels), the same seeded starts in every cell. Both self weights "
            f"(H1>H1, H2>H2) take each row's value, both cross weights (H1>H2, H2>H1) each "
            f"column's; the paper's network is self {PAPER_SELF:g}, cross {PAPER_CROSS:g} "
            "(in bold, and the star in the figure).",
            "",
            f"![memory sweep]({figure_file('memory_sweep')})",
            "",
            "One-turn escape rate per cell:",
            "",
            table(header, rows),
            f"The paper's weights escape in one turn in {n['paper_single_turn']:.0%} of the "
            f"trials ({int(paper['single_turn_count'])}/{int(paper['n'])}, Wilson 95 % "
            f"{paper['single_turn_low']:.2f}-{paper['single_turn_high']:.2f}); no cell does "
            f"better than {n['best_single_turn']:.0%} ({n['top_cells']:.0f} cells reach it"
            + (
                ", the paper's among them"
                if n["paper_single_turn"] == n["best_single_turn"]
                else ""
            )
            + "). "
            f"With self weights up to 1 (little or no memory: "
            f"no hysteresis) the rate is {n['weak_self_single_turn']:.0%}. Strong memory is "
            f"no better: in {n['latching_cells']:.0f} cells the MRC *latches* (once H1 is on "
            "it stays on with nothing in sight, `neuro.analysis.mrc_switch_levels`), the robot "
            f"keeps turning and escapes in one turn in {n['latching_single_turn']:.0%} of the "
            f"trials. One-turn escapes of 50 % and more lie on a narrow ridge of "
            f"{n['ridge_cells']:.0f} cells ({n['ridge_latching']:.0f} of them latching) "
            f"along the edge of the latching region ({n['ridge_at_latch_edge']:.0f} of them "
            "border a latching cell with the next stronger cross inhibition): the most "
            "memory that still lets go once the way is clear, so the stronger the self "
            "weight, the weaker the cross inhibition must be. The paper's weights sit on it. The "
            f"{n['top_cells']:.0f} best cells all let H1 go only when the IR sees almost "
            f"nothing (I1 falling to {n['top_switch_off_max']:.2f} .. "
            f"{n['top_switch_off_min']:.3f}, where -1 is nothing in range). "
            f"Table: `{table_file('memory_sweep')}` (with the Wilson intervals, escape and "
            "stuck rates and the switch levels); every trial is reproducible from its seed "
            "with `robot.measure.corner_trial` and the cell's weights.",
        ]
    )
