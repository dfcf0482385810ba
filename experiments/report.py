"""Results of the experiments as data, and writing them.

Every experiment returns a :class:`Section`: its markdown text, its tables (pandas DataFrames,
tidy: one row per trial, or per condition and metric; booleans 0/1, NaN for missing), its
recorded traces (DataFrames of :class:`robot.Trace` rows plus ``segment``), its figures
(:class:`matplotlib.figure.Figure`, built without pyplot, so no backend is ever chosen or
switched) and its measured numbers. :func:`write_section_files` and :class:`Result` put them on
disk under fixed names, which the markdown links to:

================================ ==============================================================
``figures/NAME.png``, ``.svg``   each figure
``tables/NAME.csv``              each table
``traces/NAME.csv``              each trace (the columns of ``robot.Trace.to_csv``, then
                                 ``segment``)
================================ ==============================================================
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from robot.outputs import replacing

FIGURES = "figures"
TABLES = "tables"
TRACES = "traces"
DPI = 110
"""PNG resolution: readable on GitHub at page width, small enough to commit."""
FLOAT_FORMAT = "%.9g"
"""Floats in every CSV, as ``robot.Trace.to_csv`` writes them (NaN as ``NaN``)."""


def figure_file(name: str) -> str:
    return f"{FIGURES}/{name}.png"


def table_file(name: str) -> str:
    return f"{TABLES}/{name}.csv"


def trace_file(name: str) -> str:
    return f"{TRACES}/{name}.csv"


@dataclass
class Section:
    """One experiment's results (see the module docstring).

    Attributes:
        name: experiment name (``"fig3"``, ...).
        title: heading of the section.
        body: the section's markdown (no heading).
        numbers: measured numbers by key, for tests and quick use.
        tables, traces: DataFrames by file name (without ``.csv``).
        figures: figures by file name (without extension).
        seconds: wall-clock time the experiment took.
    """

    name: str
    title: str
    body: str
    numbers: dict[str, Any] = field(default_factory=dict)
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    traces: dict[str, pd.DataFrame] = field(default_factory=dict)
    figures: dict[str, Figure] = field(default_factory=dict)
    seconds: float = 0.0

    def render(self, level: int = 2) -> str:
        return f"{'#' * level} {self.title}\n\n{self.body.strip()}\n"


def frame(rows: Iterable[Mapping[str, Any]]) -> pd.DataFrame:
    """A table from row dicts, with boolean columns as 0/1 (int8)."""
    df = pd.DataFrame(list(rows))
    for name in df.columns:
        if df[name].dtype == bool:
            df[name] = df[name].astype(np.int8)
    return df


def write_text(path: Path, text: str) -> Path:
    """``text`` into ``path``, whole or not at all (:func:`robot.outputs.replacing`)."""
    with replacing(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path


def write_csv(df: pd.DataFrame, path: Path) -> Path:
    """``df`` as CSV (no index; floats as :data:`FLOAT_FORMAT`, NaN as ``NaN``)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(path, index=False, na_rep="NaN", float_format=FLOAT_FORMAT, lineterminator="\n")
    return path


def write_figure(fig: Figure, out: Path, name: str) -> list[Path]:
    """``fig`` as ``out/figures/name.png`` and ``.svg`` (the SVG without a date, so that an
    unchanged figure gives an unchanged file)."""
    folder = out / FIGURES
    folder.mkdir(parents=True, exist_ok=True)
    png, svg = folder / f"{name}.png", folder / f"{name}.svg"
    fig.savefig(png, dpi=DPI, bbox_inches="tight")
    fig.savefig(svg, bbox_inches="tight", metadata={"Date": None})
    return [png, svg]


def write_section_files(section: Section, out: Path) -> list[Path]:
    """Every figure, table and trace of ``section`` under ``out``; the paths written."""
    written: list[Path] = []
    for name, fig in section.figures.items():
        written += write_figure(fig, out, name)
    for name, df in section.tables.items():
        written.append(write_csv(df, out / table_file(name)))
    for name, df in section.traces.items():
        written.append(write_csv(df, out / trace_file(name)))
    return written


class NotebookFigure(Figure):
    """A matplotlib figure that draws itself in Jupyter. The experiments' figures are built
    without pyplot (no global state, safe in threads and worker processes), so nothing
    switches IPython's figure display on; ``_repr_png_`` is what IPython asks an object for,
    so a figure shown as a cell's value or with ``display()`` appears without
    ``%matplotlib inline``."""

    def _repr_png_(self) -> bytes:
        import io

        buffer = io.BytesIO()
        self.savefig(buffer, format="png", dpi=100, bbox_inches="tight")
        return buffer.getvalue()


def new_figure(width: float, height: float) -> Figure:
    """An empty figure of ``width`` x ``height`` inches, not registered with pyplot, that
    displays itself in a notebook (:class:`NotebookFigure`)."""
    return NotebookFigure(figsize=(width, height))


def fmt(x: Any, digits: int = 2) -> str:
    """A number for a table: fixed decimals, ``n/a`` for NaN/None, 0/1 flags as no/yes when
    bool, text unchanged."""
    if x is None:
        return "n/a"
    if isinstance(x, bool | np.bool_):
        return "yes" if x else "no"
    if isinstance(x, int | np.integer):
        return str(int(x))
    if isinstance(x, float | np.floating):
        return "n/a" if not math.isfinite(float(x)) else f"{float(x):.{digits}f}"
    return str(x)


def table(header: Sequence[str], rows: Sequence[Sequence[Any]], digits: int = 2) -> str:
    """A GitHub markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        lines.append("| " + " | ".join(fmt(c, digits) for c in row) + " |")
    return "\n".join(lines) + "\n"


def verdict(ok: bool) -> str:
    """Agreement with the paper, as one word for a table."""
    return "agrees" if ok else "**differs**"
