"""The memoryless baselines and how the best of them is chosen, on seeds of their own.

A claim about the MRC's memory is only as strong as the controller without memory it beats.
Two memoryless designs stand against the network:

* ``"no-memory"``: the paper's network with the MRC's recurrent synapses removed and nothing
  else changed (the memory ablation proper; it has no parameters to tune);
* ``"braitenberg"``: :class:`neuro.Braitenberg` ``(gain, bias)``, a family: each IR signal
  drives the opposite front wheel through ``gain``, and ``bias`` > 0 adds a forward drive
  (``M4 = tanh(gain * I2 - bias)``). :data:`GRID` spans it: half, once and twice the MRC's
  input gain (7) and four forward drives.

An experiment first runs every member of the grid on *tuning* trials (seeds from labels that
start with :data:`robot.measure.TUNING`, never shared with the evaluation trials), ranks the
members by the experiment's own criterion and then evaluates only the best member on the
evaluation seeds, next to the network and the memoryless network. So the baseline is as good as
the grid allows at the task, and its evaluation is not flattered by the search.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.patches import Rectangle

import neuro
from experiments.report import frame, new_figure

GAINS = (3.5, 7.0, 14.0)
"""Braitenberg IR input gains of the grid: half, once and twice the MRC's input gain."""
BIASES = (0.0, 0.5, 1.0, 2.0)
"""Braitenberg forward drives of the grid (0: the classical vehicle)."""
GRID: tuple[dict[str, float], ...] = tuple({"gain": g, "bias": b} for g in GAINS for b in BIASES)
"""Every member of the Braitenberg family that is searched, in a fixed order (the last
tie-break)."""
CONTROLLERS = tuple(neuro.KINDS)
"""``network``, ``no-memory``, ``braitenberg`` (the best member of :data:`GRID`)."""
BASELINES = CONTROLLERS[1:]


def check_grid(grid: Iterable[Mapping[str, float]] | None) -> tuple[dict[str, float], ...]:
    """``grid`` (``None``: :data:`GRID`) as a tuple of ``{"gain", "bias"}`` dicts, each a valid
    :class:`neuro.Braitenberg`; ValueError for an empty grid, a repeated member or a bad one."""
    members = GRID if grid is None else tuple(grid)
    if not members:
        raise ValueError("the Braitenberg grid must have at least one member")
    out = []
    for m in members:
        if set(m) != {"gain", "bias"}:
            raise ValueError(f"a grid member names gain and bias, got {sorted(m)}")
        neuro.Braitenberg(**m)  # refuses a gain <= 0 or a non-finite value
        out.append({"gain": float(m["gain"]), "bias": float(m["bias"])})
    if len({(m["gain"], m["bias"]) for m in out}) != len(out):
        raise ValueError("the Braitenberg grid repeats a member")
    return tuple(out)


def label(kind: str, options: Mapping[str, float] | None = None) -> str:
    """A controller's name in text: its ``neuro.KINDS`` label, with a Braitenberg member's gain
    and bias (``"Braitenberg (gain 7, bias 0.5)"``)."""
    if kind == "braitenberg" and options:
        return f"{neuro.KINDS[kind]} (gain {options['gain']:g}, bias {options['bias']:g})"
    return neuro.KINDS[kind]


def rank(summary: pd.DataFrame, keys: Sequence[tuple[str, bool]]) -> pd.DataFrame:
    """``summary`` (one row per member, in grid order, for one condition) with a ``rank``
    column (1 = best) and ``chosen`` (0/1): sorted by ``keys``, each ``(column, ascending)``,
    NaN counting as the worst value, then by grid order."""
    df = summary.reset_index(drop=True).copy()
    order = np.arange(len(df))
    sort_cols, ascending = [], []
    for col, asc in keys:
        worst = math.inf if asc else -math.inf
        df[f"_{col}"] = df[col].astype(float).fillna(worst)
        sort_cols.append(f"_{col}")
        ascending.append(asc)
    df["_order"] = order
    ranked = df.sort_values([*sort_cols, "_order"], ascending=[*ascending, True], kind="stable")
    df["rank"] = 0
    df.loc[ranked.index, "rank"] = np.arange(1, len(df) + 1)
    df["chosen"] = (df["rank"] == 1).astype(np.int8)
    return df.drop(columns=[*sort_cols, "_order"])


def options_of(row: Mapping[str, float]) -> dict[str, float]:
    """The ``{"gain", "bias"}`` of a table row."""
    return {"gain": float(row["gain"]), "bias": float(row["bias"])}


def summarize_tuning(
    tuning: pd.DataFrame,
    grid: Sequence[Mapping[str, float]],
    measures: Callable[[pd.DataFrame], dict[str, Any]],
    keys: Sequence[tuple[str, bool]],
) -> pd.DataFrame:
    """One row per wheel model and grid member of the tuning runs ``tuning``: ``measures`` of
    the member's runs, ranked by ``keys`` within each wheel model (:func:`rank`)."""
    out = []
    for w in dict.fromkeys(tuning["wheels"]):
        rows = []
        for m in grid:
            sel = tuning[
                (tuning["wheels"] == w)
                & (tuning["gain"] == m["gain"])
                & (tuning["bias"] == m["bias"])
            ]
            rows.append(
                {"wheels": w, "gain": m["gain"], "bias": m["bias"], "n": len(sel)} | measures(sel)
            )
        out.append(rank(frame(rows), keys))
    return pd.concat(out, ignore_index=True)


def chosen_members(summary: pd.DataFrame) -> dict[str, dict[str, float]]:
    """The chosen member of a tuning summary, per wheel model."""
    chosen = summary[summary["chosen"] == 1]
    return {r["wheels"]: options_of(r) for _, r in chosen.iterrows()}


def tune(
    run: Callable[[Sequence[Any], str], Sequence[tuple]],
    tuning_specs: Sequence[Any],
    summarize: Callable[[pd.DataFrame, Sequence[Mapping[str, float]]], pd.DataFrame],
    members: Sequence[Mapping[str, float]],
    label: str,
) -> tuple[pd.DataFrame, pd.DataFrame, dict[str, dict[str, float]]]:
    """The tuning stage: ``run`` the grid ``members``' ``tuning_specs`` (desc ``"<label>
    tuning"``), rank them with ``summarize`` (the tuning runs' table and the members) and
    choose the best member per wheel model. Returns the runs' table, the ranked summary and
    the chosen members. ``run(specs, desc)`` returns one tuple per spec, its table row first."""
    tuning_runs = frame(result[0] for result in run(tuning_specs, f"{label} tuning"))
    tuning = summarize(tuning_runs, members)
    return tuning_runs, tuning, chosen_members(tuning)


@dataclass(frozen=True)
class TunedComparison:
    """What :func:`tune_then_evaluate` ran: the tuning runs' table and its ranked summary, the
    member chosen per wheel model, every evaluation result (its table row first) and the
    evaluation runs' table."""

    tuning_runs: pd.DataFrame
    tuning: pd.DataFrame
    best: dict[str, dict[str, float]]
    results: list[tuple]
    runs: pd.DataFrame


def tune_then_evaluate(
    run: Callable[[Sequence[Any], str], Sequence[tuple]],
    tuning_specs: Sequence[Any],
    summarize: Callable[[pd.DataFrame, Sequence[Mapping[str, float]]], pd.DataFrame],
    members: Sequence[Mapping[str, float]],
    evaluation_specs: Callable[[dict[str, dict[str, float]]], Sequence[Any]],
    label: str,
) -> TunedComparison:
    """A comparison against the tuned family: :func:`tune`, then ``run`` the
    ``evaluation_specs`` made for the chosen members."""
    tuning_runs, tuning, best = tune(run, tuning_specs, summarize, members, label)
    results = list(run(evaluation_specs(best), label))
    runs = frame(result[0] for result in results)
    return TunedComparison(tuning_runs, tuning, best, results, runs)


def heatmap(ax, table: pd.DataFrame, value: str, title: str, fmt: str = "{:g}") -> None:
    """Draw ``table[value]`` over the gain x bias grid on ``ax``, the chosen member framed."""
    gains = sorted(table["gain"].unique())
    biases = sorted(table["bias"].unique())
    grid = np.full((len(gains), len(biases)), np.nan)
    for r in table.itertuples():
        grid[gains.index(r.gain), biases.index(r.bias)] = getattr(r, value)
    ax.imshow(grid, cmap="viridis", aspect="auto", origin="lower")
    for i in range(len(gains)):
        for j in range(len(biases)):
            v = grid[i, j]
            text = "n/a" if not np.isfinite(v) else fmt.format(v)
            ax.text(j, i, text, ha="center", va="center", color="w", fontsize=8)
    chosen = table[table["chosen"] == 1]
    for r in chosen.itertuples():
        i, j = gains.index(r.gain), biases.index(r.bias)
        ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, ec="r", lw=2))
    ax.set_xticks(range(len(biases)), [f"{b:g}" for b in biases])
    ax.set_yticks(range(len(gains)), [f"{g:g}" for g in gains])
    ax.set_xlabel("bias (forward drive)")
    ax.set_ylabel("gain")
    ax.set_title(title, fontsize=9)


def plot_tuning(summary: pd.DataFrame, value: str, title: str, fmt: str, suptitle: str):
    """The tuning grid of every wheel model as a heat map of ``value`` (red frame: the member
    evaluated); ``title`` is formatted with the wheel model ``w`` and the tuning count ``n``."""
    wheels = list(dict.fromkeys(summary["wheels"]))
    fig = new_figure(4.2 * len(wheels), 3.4)
    axes = fig.subplots(1, len(wheels), squeeze=False)[0]
    for ax, w in zip(axes, wheels, strict=True):
        sel = summary[summary["wheels"] == w]
        heatmap(ax, sel, value, title.format(w=w, n=int(sel["n"].iloc[0])), fmt)
    fig.suptitle(suptitle)
    fig.tight_layout()
    return fig


def best_numbers(best: Mapping[str, Mapping[str, float]]) -> dict[str, float]:
    """The chosen member of every wheel model as a section's numbers (``best/W/gain``, ...)."""
    return {f"best/{w}/{k}": m[k] for w, m in best.items() for k in ("gain", "bias")}
