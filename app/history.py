"""Recorded traces: a rolling window for the live plots and the full log for CSV export.

The simulation loop is the only writer. Readers (the plot publisher, the CSV download running
on a GUI callback thread) take copies under a short lock, so a plot never sees half a row.
"""

from __future__ import annotations

import csv
import io
import threading
from collections.abc import Mapping, Sequence

import numpy as np

# The full log keeps this many control periods (one hour at 25 Hz); older rows are dropped
# so that a lab left running for days does not grow without bound.
MAX_LOG_ROWS = 90_000


class RollingWindow:
    """Fixed-size ring buffer of (time, values...) rows for the live plots."""

    def __init__(self, columns: Sequence[str], capacity: int) -> None:
        self.columns = tuple(columns)
        self._index = {c: i for i, c in enumerate(self.columns)}
        self._buf = np.full((capacity, 1 + len(self.columns)), np.nan)
        self._count = 0
        self._lock = threading.Lock()

    @property
    def capacity(self) -> int:
        return self._buf.shape[0]

    def clear(self) -> None:
        with self._lock:
            self._buf[:] = np.nan
            self._count = 0

    def append(self, t: float, values: Mapping[str, float]) -> None:
        row = np.full(1 + len(self.columns), np.nan)
        row[0] = t
        for name, v in values.items():
            i = self._index.get(name)
            if i is not None:
                row[1 + i] = v
        with self._lock:
            self._buf[self._count % self.capacity] = row
            self._count += 1

    def arrays(self) -> tuple[int, np.ndarray]:
        """(rows ever appended, array of shape (n, 1 + columns) oldest first)."""
        with self._lock:
            n = min(self._count, self.capacity)
            start = self._count % self.capacity if self._count > self.capacity else 0
            data = np.roll(self._buf, -start, axis=0)[:n].copy()
            return self._count, data


class TraceLog:
    """Every control period since the lab started: inputs, neuron outputs, motors and pose."""

    def __init__(self, max_rows: int = MAX_LOG_ROWS) -> None:
        self.max_rows = max_rows
        self._rows: list[tuple[object, ...]] = []
        self._columns: list[str] = []
        self._lock = threading.Lock()

    def __len__(self) -> int:
        with self._lock:
            return len(self._rows)

    def append(
        self,
        run: int,
        t: float,
        mode: str,
        pose: Sequence[float],
        activity: Mapping[str, float],
    ) -> None:
        with self._lock:
            for name in activity:
                if name not in self._columns:
                    self._columns.append(name)
            row = (run, t, mode, *pose, {n: float(v) for n, v in activity.items()})
            self._rows.append(row)
            if len(self._rows) > self.max_rows:
                del self._rows[: len(self._rows) - self.max_rows]

    def to_csv(self) -> str:
        """The log as CSV: run, time_s, mode, x_m, y_m, yaw_rad, then one column per neuron."""
        with self._lock:
            rows = list(self._rows)
            columns = list(self._columns)
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(["run", "time_s", "mode", "x_m", "y_m", "yaw_rad", *columns])
        for run, t, mode, x, y, yaw, act in rows:
            values = [f"{act[c]:.6g}" if c in act else "" for c in columns]
            writer.writerow([run, f"{t:.4f}", mode, f"{x:.5f}", f"{y:.5f}", f"{yaw:.4f}", *values])
        return out.getvalue()
