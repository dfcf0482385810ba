"""Recorded traces: a rolling window for the live plots and the log on disk for CSV export.

The simulation loop is the only writer. Readers (the plot publisher, the CSV download running
on a GUI callback thread) take copies under a short lock, so a plot never sees half a row.
"""

from __future__ import annotations

import collections
import io
import os
import shutil
import tempfile
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np

# Rows per trace part file: one hour at 25 Hz (about 25 MB of CSV). The download holds the
# last one to two hours; older parts are removed unless the user asked to keep traces.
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
    """Every control period: inputs, neuron outputs, motors and pose, spooled to CSV on disk.

    Rows are written to numbered part files of ``part_rows`` rows each, so the memory a lab uses
    stays flat however long it runs. Every row is handed to the operating system as it is
    appended (the files are line-buffered), so a lab killed even with SIGKILL loses no row it
    had recorded; only a crash of the machine itself can lose the newest rows. In a
    directory of its own (``directory=None``) the log keeps only the two newest parts on disk
    and removes them on :meth:`close`; in a directory the user named, every part is kept.

    Args:
        columns: neuron columns, in order (a row's unknown names are ignored, missing ones
            left empty); defaults to every neuron the lab's controllers can have.
        part_rows: rows per part file; the CSV download holds at least this many recent rows.
        directory: where to keep the parts permanently, or ``None`` for a temporary folder.
    """

    HEADER = ("run", "time_s", "mode", "x_m", "y_m", "yaw_rad")

    def __init__(
        self,
        columns: Sequence[str] | None = None,
        part_rows: int = MAX_LOG_ROWS,
        directory: str | os.PathLike[str] | None = None,
        tail_rows: int = 250,
    ) -> None:
        if columns is None:
            import neuro

            columns = neuro.Controller(optional_synapses=True).neurons
        self.columns = tuple(columns)
        self._index = {c: i for i, c in enumerate(self.columns)}
        self.part_rows = part_rows
        self.keep_all = directory is not None
        if directory is None:
            self.directory = Path(tempfile.mkdtemp(prefix="trisphere-traces-"))
        else:
            self.directory = Path(directory)
            self.directory.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._parts: list[Path] = []
        self._file: io.TextIOWrapper | None = None
        self._rows_in_part = 0
        self._total = 0
        self._tail: collections.deque[dict[str, float]] = collections.deque(maxlen=tail_rows)
        self._stamp = time.strftime("%Y%m%d-%H%M%S")
        self._new_part()

    @property
    def header_line(self) -> str:
        return ",".join((*self.HEADER, *self.columns)) + "\n"

    def _new_part(self) -> None:
        if self._file is not None:
            self._file.close()
        path = self.directory / f"trace-{self._stamp}-{len(self._parts):04d}.csv"
        self._parts.append(path)
        # Line-buffered: one write(2) per row, 25 per second, so a killed process loses nothing.
        self._file = open(path, "w", encoding="utf-8", newline="", buffering=1)  # noqa: SIM115
        self._file.write(self.header_line)
        self._rows_in_part = 0
        if not self.keep_all:
            while len(self._parts) > 2:
                self._parts.pop(0).unlink(missing_ok=True)

    def __len__(self) -> int:
        """Rows appended since the log began."""
        with self._lock:
            return self._total

    def append(
        self,
        run: int,
        t: float,
        mode: str,
        pose: Sequence[float],
        activity: Mapping[str, float],
    ) -> None:
        cells = [""] * len(self.columns)
        for name, v in activity.items():
            i = self._index.get(name)
            if i is not None:
                cells[i] = f"{float(v):.6g}"
        x, y, yaw = pose
        line = f"{run},{t:.4f},{mode},{x:.5f},{y:.5f},{yaw:.4f}," + ",".join(cells) + "\n"
        with self._lock:
            if self._file is None:
                return  # closed
            if self._rows_in_part >= self.part_rows:
                self._new_part()
            self._file.write(line)
            self._rows_in_part += 1
            self._total += 1
            self._tail.append(dict(activity))

    def tail(self, n: int) -> list[dict[str, float]]:
        """Activity of the last ``n`` rows (at most ``tail_rows``), oldest first."""
        with self._lock:
            return list(self._tail)[-n:]

    def stream_csv(self, chunk_bytes: int = 256 * 1024) -> tuple[int, Iterator[bytes]]:
        """The most recent rows as CSV, read from the part files in chunks (never all in
        memory): (size in bytes, chunks). The rows are those recorded when this is called;
        the parts are opened at once, so rows appended or parts removed later change nothing.
        Columns: run, time_s, mode, x_m, y_m, yaw_rad, then one column per neuron."""
        header = self.header_line.encode()
        with self._lock:
            if self._file is not None:
                self._file.flush()
            sources = []
            for path in self._parts[-2:]:
                f = open(path, "rb")  # noqa: SIM115 (closed by the generator)
                f.readline()  # each part repeats the header
                start = f.tell()
                sources.append((f, os.fstat(f.fileno()).st_size - start))
        size = len(header) + sum(n for _, n in sources)

        def chunks() -> Iterator[bytes]:
            try:
                yield header
                for f, n in sources:
                    while n > 0:
                        block = f.read(min(chunk_bytes, n))
                        if not block:
                            break
                        n -= len(block)
                        yield block
            finally:
                for f, _ in sources:
                    f.close()

        return size, chunks()

    def to_csv(self) -> str:
        """The most recent rows as CSV (at least ``part_rows`` of them once that many exist),
        as :meth:`stream_csv` gives them."""
        _, chunks = self.stream_csv()
        return b"".join(chunks).decode()

    def close(self) -> None:
        """Close the current part; a temporary folder is removed with its files."""
        with self._lock:
            if self._file is not None:
                self._file.close()
                self._file = None
            if not self.keep_all:
                shutil.rmtree(self.directory, ignore_errors=True)
