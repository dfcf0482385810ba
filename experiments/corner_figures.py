"""The corner experiment's figures: the corner's walls, the trajectories of sample trials, the
measures per controller and angle, and the tuning grid.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Sequence

import numpy as np
import pandas as pd
from matplotlib.lines import Line2D

from experiments import baselines
from experiments.baselines import CONTROLLERS
from experiments.report import new_figure
from robot.arenas import ArenaConfig

SAMPLE_TRAJECTORIES = 8
"""Trials per condition drawn in the trajectory figure."""


def select(trials: pd.DataFrame, kind: str, angle: float, wheels: str) -> pd.DataFrame:
    return trials[
        (trials["controller"] == kind)
        & (trials["angle_deg"] == angle)
        & (trials["wheels"] == wheels)
    ]


def corner_walls(angle: float) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """The corner's two wall faces as segments from the vertex, for plots."""
    half = math.radians(angle) / 2
    length = ArenaConfig().corner_wall_length
    return [((0.0, 0.0), (length * math.cos(half), s * length * math.sin(half))) for s in (1, -1)]


def corner_axes(ax, angle: float) -> None:
    """Draw the walls of an ``angle`` corner on ``ax``, with equal axes around it."""
    for (x0, y0), (x1, y1) in corner_walls(angle):
        ax.plot([x0, x1], [y0, y1], color="k", lw=2)
    ax.set_aspect("equal")
    ax.set_xlim(-0.3, 2.2)
    ax.set_ylim(-1.25, 1.25)
    ax.grid(alpha=0.3)


def controller_names(trials: pd.DataFrame, wheels: str) -> dict[str, str]:
    """Controller labels for one wheel model (the Braitenberg member with its gain and bias)."""
    out = {}
    for kind in CONTROLLERS:
        sel = trials[(trials["controller"] == kind) & (trials["wheels"] == wheels)]
        opts = (
            baselines.options_of(sel.iloc[0])
            if kind == "braitenberg" and len(sel) and "gain" in sel
            else None
        )
        out[kind] = baselines.label(kind, opts)
    return out


def plot_trajectories(
    trials: pd.DataFrame,
    paths: list[np.ndarray],
    angles: Sequence[float],
    wheels: Sequence[str] = ("friction",),
):
    rows = [(w, k) for w in wheels for k in CONTROLLERS]
    fig = new_figure(2.8 * len(angles), 2.8 * len(rows))
    axes = fig.subplots(len(rows), len(angles), squeeze=False)
    for j, a in enumerate(angles):
        for i, (w, kind) in enumerate(rows):
            ax = axes[i][j]
            corner_axes(ax, a)
            sel = select(trials, kind, a, w).head(SAMPLE_TRAJECTORIES)
            for k, escaped in zip(sel.index, sel["escaped"], strict=True):
                p = paths[k]
                (line,) = ax.plot(p[:, 0], p[:, 1], "-" if escaped else ":", lw=1)
                ax.plot(p[0, 0], p[0, 1], "o", ms=3, color=line.get_color())
                if not escaped:
                    ax.plot(p[-1, 0], p[-1, 1], "x", ms=5, color=line.get_color())
            name = textwrap.fill(controller_names(trials, w)[kind], 30)
            ax.set_title(f"{name}\n{w}, {a:g} deg", fontsize=7)
            ax.tick_params(labelsize=6)
    fig.suptitle("Corner trials (first trials of each condition; dotted, x = not escaped)")
    fig.tight_layout()
    return fig


def plot_measures(
    trials: pd.DataFrame,
    summary: pd.DataFrame,
    angles: Sequence[float],
    wheels: Sequence[str] = ("friction",),
):
    """Every trial's value (dots, jittered sideways) and the summary's mean with its bootstrap
    95 % interval (black bar) per controller and angle, for four measures, one row of panels
    per wheel model."""
    measures = (
        ("episodes", "turning episodes"),
        ("total_turn_deg", "total turning (deg)"),
        ("escape_time_s", "time to escape (s), escaped trials"),
        ("wall_contacts", "wall contacts"),
    )
    means = summary.set_index(["wheels", "controller", "angle_deg", "metric"])
    jitter = np.random.default_rng(0)
    fig = new_figure(16, 3.6 * len(wheels))
    axes = fig.subplots(len(wheels), len(measures), squeeze=False)
    for row, w in enumerate(wheels):
        for ax, (m, title) in zip(axes[row], measures, strict=True):
            names = []
            for i, (a, kind) in enumerate((a, k) for a in angles for k in CONTROLLERS):
                vals = select(trials, kind, a, w)[m].to_numpy(float)
                vals = vals[np.isfinite(vals)]
                color = f"C{CONTROLLERS.index(kind)}"
                x = i + jitter.uniform(-0.25, 0.25, len(vals))
                ax.plot(x, vals, ".", ms=3, alpha=0.4, color=color)
                r = means.loc[(w, kind, a, m)]
                if np.isfinite(r["estimate"]):
                    low, high = r["ci_low"], r["ci_high"]
                    err = (
                        [[r["estimate"] - low], [high - r["estimate"]]]
                        if np.isfinite(low)
                        else None
                    )
                    ax.errorbar(
                        [i], [r["estimate"]], yerr=err, fmt="_", ms=10, color="k", capsize=3
                    )
                names.append(kind)
            k = len(CONTROLLERS)
            ax.set_xticks([j * k + (k - 1) / 2 for j in range(len(angles))])
            ax.set_xticklabels([f"{a:g} deg" for a in angles])
            for j in range(1, len(angles)):
                ax.axvline(j * k - 0.5, color="0.8", lw=0.8)
            ax.set_xlim(-0.5, len(names) - 0.5)
            ax.set_title(f"{title}, {w}", fontsize=9)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3, axis="y")
    handles = [
        Line2D([], [], ls="", marker="o", color=f"C{i}", label=kind)
        for i, kind in enumerate(CONTROLLERS)
    ]
    fig.legend(handles=handles, loc="upper right", fontsize=8, ncols=len(CONTROLLERS))
    fig.suptitle("Corner trials: every trial (dots) and the mean with its 95 % interval (black)")
    fig.tight_layout()
    return fig


def plot_tuning(summary: pd.DataFrame):
    """Escapes of every grid member on the tuning trials, per wheel model (red: chosen)."""
    return baselines.plot_tuning(
        summary,
        "escaped",
        "{w}: escapes of {n} tuning trials",
        "{:.0f}",
        "Braitenberg family on the tuning trials (red frame: the member evaluated)",
    )
