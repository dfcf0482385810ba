"""Writing results: markdown tables, CSV files and figures, and the per-experiment section.

Every experiment returns a :class:`Section` (markdown text, the measured numbers as a flat
dict, and the files it wrote), so that a single experiment and ``all`` write the same text.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # headless: never open a window, never need a display

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

FIGURES = "figures"
"""Subdirectory of the output directory for PNG figures."""
TRACES = "traces"
"""Subdirectory of the output directory for CSV traces and per-trial tables."""
DPI = 110
"""Figure resolution: readable on GitHub at page width, small enough to commit."""


@dataclass
class Section:
    """One experiment's results.

    Attributes:
        name: experiment name (``"fig3"``, ...).
        title: heading of the section.
        markdown: the section body (no heading).
        numbers: every measured number by key, for tests and for machine use.
        files: files written, relative to the output directory.
        seconds: wall-clock time the experiment took.
    """

    name: str
    title: str
    markdown: str
    numbers: dict[str, Any] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)
    seconds: float = 0.0

    def render(self, level: int = 2) -> str:
        return f"{'#' * level} {self.title}\n\n{self.markdown.strip()}\n"


def fmt(x: Any, digits: int = 2) -> str:
    """A number for a table: fixed decimals, ``n/a`` for NaN/None, text unchanged."""
    if x is None:
        return "n/a"
    if isinstance(x, bool):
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


def write_csv(path: Path, columns: Mapping[str, Sequence[Any] | np.ndarray]) -> Path:
    """Write equal-length columns as CSV with a header row; floats with 6 significant digits."""
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(columns)
    data = [np.asarray(columns[n]) for n in names]
    length = {len(d) for d in data}
    if len(length) > 1:
        sizes = dict(zip(names, map(len, data), strict=True))
        raise ValueError(f"columns of unequal length: {sizes}")
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(names)
        for i in range(length.pop() if length else 0):
            writer.writerow([_cell(d[i]) for d in data])
    return path


def write_rows(path: Path, rows: Sequence[Mapping[str, Any]]) -> Path:
    """Write a list of dicts (same keys) as CSV."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        if not rows:
            return path
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: _cell(v) for k, v in row.items()})
    return path


def _cell(v: Any) -> Any:
    if isinstance(v, float | np.floating):
        return f"{float(v):.6g}"
    if isinstance(v, np.integer | np.bool_):
        return v.item()
    return v


def save_figure(fig: plt.Figure, out: Path, name: str) -> str:
    """Save ``fig`` as ``out/figures/name.png``, close it, return the relative path."""
    rel = f"{FIGURES}/{name}.png"
    (out / FIGURES).mkdir(parents=True, exist_ok=True)
    fig.savefig(out / rel, dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    return rel


def verdict(ok: bool) -> str:
    """Agreement with the paper, as one word for a table."""
    return "agrees" if ok else "**differs**"
