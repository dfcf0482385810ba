"""What a sweep's table says, per condition: rates with Wilson 95 % intervals and means
(:func:`summarize`), as a markdown table, as heat maps over the swept axes with the base
network's values marked, and the files they are written to (:func:`write_outputs`)."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from experiments import stats
from experiments.report import new_figure, write_csv, write_figure, write_text
from experiments.sweep.grid import Grid

MAX_PANELS = 24
"""Panels of a heat-map figure at most (the summary has every condition)."""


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
