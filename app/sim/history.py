"""What the lab records: the simulation's own :class:`robot.Trace` rows, spooled to disk for the
CSV download and for rewinding, and a rolling window of them for the live plots.

The simulation loop is the only writer: after each control period it hands the new rows of
``sim.trace`` to :meth:`TraceSpool.write` and clears ``sim.trace``, so memory stays flat however
long the lab runs. Readers (the plot publisher, the CSV download running on a GUI callback
thread, :meth:`TraceSpool.last`) take copies or open files under a short lock, so none sees
half a row.

On disk a recording is a series of numbered parts, three files each:

* ``trace-<stamp>-<pid>-0000.csv``: the rows in the trace schema over :func:`lab_columns`
  (every neuron any of the lab's controllers can have; NaN for the ones a controller lacks),
  formatted by :func:`robot.trace.csv_lines`, the formatter of every trace CSV;
* ``...-0000.state``: for each CSV row, in the same order, the simulation's own trace row and
  its state (:attr:`robot.Trace.state`) as float64, exactly as recorded;
* ``...-0000.segments.jsonl``: one JSON line per *segment* begun in the part (a segment is the
  rows of one ``sim.trace``: one simulation with one controller): its number, first row in
  the part, byte offset in the state file, neuron columns, state size and the trace's
  metadata. :func:`read_last` reads the newest rows back as a :class:`robot.Trace` with state,
  which ``sim.restore`` accepts.
"""

from __future__ import annotations

import contextlib
import functools
import io
import json
import logging
import os
import shutil
import tempfile
import threading
import time
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

log = logging.getLogger(__name__)

# Rows per trace part: ten minutes at 25 Hz (11 MB of CSV and, with the friction wheels, 26 MB
# of state; 62 MB with the roller wheels). Unless the user asked to keep traces, the newest
# CSV_PARTS parts keep their CSV (the download: the last 60-70 minutes) and the newest
# STATE_PARTS their state (the last 10-20 minutes can be rewound); older files are removed.
MAX_LOG_ROWS = 15_000
CSV_PARTS = 7
STATE_PARTS = 2
_FLOAT = np.dtype("<f8")


@functools.cache
def lab_columns() -> tuple[str, ...]:
    """The trace columns of the lab's spool and plots: the trace schema over every neuron a
    lab controller can have (``neuro.Controller(optional_synapses=True)``)."""
    import neuro
    from robot import trace as tr

    return tr.columns(tr.neuron_columns(neuro.Controller(optional_synapses=True).neurons))


class RollingWindow:
    """Fixed-size ring buffer of the newest trace rows (in ``columns``) for the live plots."""

    def __init__(self, columns: Sequence[str], capacity: int) -> None:
        self.columns = tuple(columns)
        self.index = {c: i for i, c in enumerate(self.columns)}
        self._buf = np.full((capacity, len(self.columns)), np.nan)
        self._count = 0
        self._lock = threading.Lock()

    @property
    def capacity(self) -> int:
        return self._buf.shape[0]

    def clear(self) -> None:
        with self._lock:
            self._buf[:] = np.nan
            self._count = 0

    def append(self, rows: np.ndarray) -> None:
        """Add rows of shape (n, len(columns)), oldest first."""
        rows = np.asarray(rows, dtype=float).reshape(-1, len(self.columns))[-self.capacity :]
        with self._lock:
            slots = (self._count + np.arange(len(rows))) % self.capacity
            self._buf[slots] = rows
            self._count += len(rows)

    def arrays(self) -> tuple[int, np.ndarray]:
        """(rows ever appended, array of shape (n, len(columns)) oldest first)."""
        with self._lock:
            n = min(self._count, self.capacity)
            start = self._count % self.capacity if self._count > self.capacity else 0
            return self._count, np.roll(self._buf, -start, axis=0)[:n].copy()


class _Segment:
    """The rows of one source trace object, and how its columns map onto the spool's."""

    def __init__(self, number: int, trace: Any, index: dict[str, int]) -> None:
        self.number = number
        self.trace = trace  # kept so that the identity of a live sim.trace is not reused
        self.columns = tuple(trace.columns)
        self.neurons = tuple(trace.neurons)
        self.state_size = int(trace.state_size)
        self.meta = trace.meta
        pairs = [(k, index[c]) for k, c in enumerate(self.columns) if c in index]
        self.src = np.array([k for k, _ in pairs], dtype=int)
        self.dst = np.array([i for _, i in pairs], dtype=int)


class TraceSpool:
    """Every recorded row, spooled to numbered part files of ``part_rows`` rows each.

    Rows reach the operating system as they are written (the CSV is line-buffered, the state
    file unbuffered), so a lab killed even with SIGKILL loses no row it had recorded; only a
    crash of the machine itself can lose the newest rows. In a folder of its own
    (``directory=None``) the spool keeps the CSV of the ``csv_parts`` newest parts and the state
    of the ``state_parts`` newest, and removes them on :meth:`close`; in a folder the user
    named, every part is kept.

    Args:
        columns: the CSV columns (default :func:`lab_columns`); a source trace's columns that
            are not among them are not written to the CSV (its state file keeps them).
        part_rows: rows per part; the CSV download holds at least this many recent rows.
        directory: where to keep the parts permanently, or ``None`` for a temporary folder.
    """

    def __init__(
        self,
        columns: Sequence[str] | None = None,
        part_rows: int = MAX_LOG_ROWS,
        directory: str | os.PathLike[str] | None = None,
        csv_parts: int = CSV_PARTS,
        state_parts: int = STATE_PARTS,
    ) -> None:
        if not 1 <= state_parts <= csv_parts:
            raise ValueError(f"need 1 <= state_parts <= csv_parts, got {state_parts}, {csv_parts}")
        self.csv_parts, self.state_parts = int(csv_parts), int(state_parts)
        self.columns = tuple(lab_columns() if columns is None else columns)
        self.index = {c: i for i, c in enumerate(self.columns)}
        self.header_line = ",".join(self.columns) + "\n"
        self.part_rows = int(part_rows)
        self.keep_all = directory is not None
        if directory is None:
            self.directory = Path(tempfile.mkdtemp(prefix="trisphere-traces-"))
        else:
            self.directory = Path(directory)
            self.directory.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._parts: list[Path] = []  # the CSV files; the other two are named after them
        self._csv: io.TextIOWrapper | None = None
        self._state: BinaryIO | None = None
        self._segments: io.TextIOWrapper | None = None
        self._segment: _Segment | None = None
        self._segment_count = 0
        self._rows_in_part = 0
        self._total = 0
        self._stamp = f"{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}"
        self.error: str | None = None  # why recording stopped (a write failed), or None
        self._new_part()

    # -- writing ---------------------------------------------------------------------------

    def _new_part(self) -> None:
        for f in (self._csv, self._state, self._segments):
            if f is not None:
                f.close()
        path = self.directory / f"trace-{self._stamp}-{len(self._parts):04d}.csv"
        self._parts.append(path)
        # Line-buffered text and an unbuffered state file: every write() is a write(2).
        self._csv = open(path, "w", encoding="utf-8", newline="", buffering=1)  # noqa: SIM115
        self._csv.write(self.header_line)
        self._state = open(_state_path(path), "wb", buffering=0)  # noqa: SIM115
        self._segments = open(  # noqa: SIM115
            _segments_path(path), "w", encoding="utf-8", buffering=1
        )
        self._rows_in_part = 0
        if self._segment is not None:
            self._declare(self._segment)  # the segment goes on in the new part
        if not self.keep_all:
            while len(self._parts) > self.csv_parts:
                self._parts.pop(0).unlink(missing_ok=True)
            for old in self._parts[: -self.state_parts]:
                for p in (_state_path(old), _segments_path(old)):
                    p.unlink(missing_ok=True)

    def _declare(self, segment: _Segment) -> None:
        assert self._segments is not None and self._state is not None
        line = {
            "segment": segment.number,
            "row": self._rows_in_part,
            "offset": self._state.tell(),
            "neurons": list(segment.neurons),
            "state_size": segment.state_size,
            "meta": segment.meta,
        }
        self._segments.write(json.dumps(line, default=str) + "\n")

    def __len__(self) -> int:
        """Rows written since the spool began."""
        with self._lock:
            return self._total

    def write(self, trace: Any) -> np.ndarray:
        """Spool every row of ``trace`` (a :class:`robot.Trace`) and return them in
        :attr:`columns`, shape (rows, columns). Rows of one trace object written over several
        calls form one segment; another trace object begins a new one. A spool that is closed,
        or that stopped on a failed write (:attr:`error`), only returns the rows."""
        n = len(trace)
        data = trace.values(*trace.columns)
        with self._lock:
            segment = self._segment
            begins = segment is None or segment.trace is not trace
            if begins:
                self._segment_count += 1
                segment = self._segment = _Segment(self._segment_count, trace, self.index)
            assert segment is not None
            rows = np.full((n, len(self.columns)), np.nan)
            rows[:, segment.dst] = data[:, segment.src]
            if self._csv is None:
                return rows
            lines = _csv_lines(rows, self.columns)
            records = np.hstack([data, np.asarray(trace.state, dtype=float)[:n]])
            records = np.ascontiguousarray(records, dtype=_FLOAT)
            start = 0
            try:
                if begins:
                    self._declare(segment)
                while start < n:
                    if self._rows_in_part >= self.part_rows:
                        self._new_part()
                    assert self._csv is not None and self._state is not None
                    stop = min(n, start + self.part_rows - self._rows_in_part)
                    # State first: a row whose state could not be written is not in the CSV.
                    _write_all(self._state, records[start:stop].tobytes())
                    self._csv.write("".join(lines[start:stop]))
                    self._rows_in_part += stop - start
                    self._total += stop - start
                    start = stop
            except OSError as exc:  # e.g. the disk is full: stop recording, keep what is there
                self.error = f"{exc.strerror or exc} ({exc.filename or self.directory})"
                log.warning("trace recording stopped: %s", self.error)
                self._close_files()
        return rows

    def rows(self, trace: Any) -> np.ndarray:
        """The rows of ``trace`` in :attr:`columns` (NaN where it has none), shape (rows,
        columns), without spooling them (the plots of a branched run start with these)."""
        pairs = [(k, self.index[c]) for k, c in enumerate(trace.columns) if c in self.index]
        out = np.full((len(trace), len(self.columns)), np.nan)
        data = trace.values(*trace.columns)
        out[:, [i for _, i in pairs]] = data[:, [k for k, _ in pairs]]
        return out

    def _close_files(self) -> None:
        for f in (self._csv, self._state, self._segments):
            if f is not None:
                with contextlib.suppress(OSError):  # what could not be written is lost anyway
                    f.close()
        self._csv = self._state = self._segments = None
        self._segment = None

    def close(self) -> None:
        """Close the current part; a temporary folder is removed with its files."""
        with self._lock:
            self._close_files()
            if not self.keep_all:
                shutil.rmtree(self.directory, ignore_errors=True)

    # -- reading ---------------------------------------------------------------------------

    def stream_csv(self, chunk_bytes: int = 256 * 1024) -> tuple[int, Iterator[bytes]]:
        """The most recent rows as CSV, read from the part files in chunks (never all in
        memory): (size in bytes, chunks). The rows are those recorded when this is called;
        the parts are opened at once, so rows written or parts removed later change nothing.
        The columns are :attr:`columns`, the trace schema."""
        header = self.header_line.encode()
        with self._lock:
            sources = []
            for path in self._parts[-self.csv_parts :]:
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

    def last(self, rows: int) -> Any:
        """The newest ``rows`` rows of the newest segment as a :class:`robot.Trace` with their
        state and metadata (fewer if the segment is shorter), ready for ``sim.restore``.

        Raises:
            ValueError: the part files cannot be read."""
        with self._lock:
            parts = list(self._parts) if self.keep_all else self._parts[-self.state_parts :]
            # Parts in the user's folder stay: open them as they are needed. A temporary spool
            # removes its older part as it writes: open both now.
            opened = None if self.keep_all else list(_open_parts(parts))
        if opened is None:
            return _read_last(_open_parts(parts), rows)
        try:
            return _read_last(opened, rows)
        finally:
            for _, f, _ in opened:
                f.close()


class Recorder:
    """The loop's one writer of both records: every row the simulation records goes to the
    spool (disk) and, in the same columns, to the plots' rolling window (loop thread only;
    readers read the spool and the window themselves)."""

    def __init__(self, trace_dir: str | None, plot_rows: int) -> None:
        self.spool = TraceSpool(directory=trace_dir)
        self.window = RollingWindow(self.spool.columns, capacity=plot_rows)

    def record(self, trace: Any, run: int) -> tuple[str, str] | None:
        """Take the rows ``trace`` (``sim.trace``) recorded this period, numbered with the
        lab's ``run``, and clear them from it; the first failed write says so (a notice)."""
        if not len(trace):
            return None
        trace["run"][:] = run
        failed = self.spool.error
        self.window.append(self.spool.write(trace))
        trace.clear()
        if self.spool.error and not failed:
            return (
                "Recording stopped",
                f"The traces could not be written ({self.spool.error}); the simulation "
                "goes on, and the download holds the rows recorded until now.",
            )
        return None

    def show_up_to(self, trace: Any, end: int) -> None:
        """Let the plots show the rows of ``trace`` before row ``end`` (a branch from a
        recorded row: the plots go on from there)."""
        rows = trace.copy(max(0, end - self.window.capacity), end)
        self.window.append(self.spool.rows(rows))

    def close(self) -> None:
        self.spool.close()


def _write_all(f: BinaryIO, data: bytes) -> None:
    """An unbuffered file may take part of a write; give it the rest."""
    view = memoryview(data)
    while view:
        view = view[f.write(view) or 0 :]


def _csv_lines(rows: np.ndarray, columns: Sequence[str]) -> list[str]:
    from robot import trace as tr

    return tr.csv_lines(rows, columns)


def _state_path(csv: Path) -> Path:
    return csv.with_suffix(".state")


def _segments_path(csv: Path) -> Path:
    return csv.with_suffix(".segments.jsonl")


_Source = tuple[str, BinaryIO, int]  # (segments file text, open state file, its size)


def _open_parts(parts: Sequence[Path]) -> Iterator[_Source]:
    """The parts' segment indexes and open state files, newest first, opened one by one."""
    for csv in reversed(parts):
        try:
            segments = _segments_path(csv).read_text(encoding="utf-8")
            f = open(_state_path(csv), "rb")  # noqa: SIM115 (closed by _read_last)
        except (OSError, UnicodeDecodeError) as exc:
            raise ValueError(f"trace part {csv.name} cannot be read ({exc})") from None
        yield segments, f, os.fstat(f.fileno()).st_size


def read_last(directory: str | os.PathLike[str], rows: int) -> Any:
    """The newest ``rows`` rows of the newest segment of the newest recording in
    ``directory`` (a ``serve --traces`` folder) as a :class:`robot.Trace` with state.

    Raises:
        ValueError: the folder holds no trace parts, or their files are damaged.
    """
    parts = sorted(Path(directory).glob("trace-*.csv"))
    if not parts:
        raise ValueError(f"{directory}: no trace parts (trace-*.csv) in this folder")
    newest = parts[-1].name.rsplit("-", 1)[0]
    return _read_last(_open_parts([p for p in parts if p.name.rsplit("-", 1)[0] == newest]), rows)


def _read_last(sources: Iterable[_Source], rows: int) -> Any:
    """The newest rows of the newest segment, from parts given newest first (each state file
    is closed once read)."""
    from robot import Trace

    chunks: list[np.ndarray] = []
    want = max(0, int(rows))
    found: dict[str, Any] | None = None
    for segments, f, size in sources:
        with f:
            try:
                declared = [json.loads(line) for line in segments.splitlines() if line.strip()]
                if not declared or (found and declared[-1]["segment"] != found["segment"]):
                    break
                seg = declared[-1]
                width = len(_columns(tuple(seg["neurons"]))) + int(seg["state_size"])
                offset, first = int(seg["offset"]), int(seg["row"])
            except (ValueError, KeyError, TypeError):
                raise ValueError("a trace part's segment index is damaged") from None
            found = found or seg
            record = _FLOAT.itemsize * width
            available = max(0, (size - offset) // record)
            take = min(want, available)
            if take:
                f.seek(offset + (available - take) * record)
                chunk = np.frombuffer(f.read(take * record), dtype=_FLOAT)
                chunks.insert(0, chunk.reshape(take, width))
                want -= take
        if want == 0 or first != 0:
            break  # enough rows, or the segment began in this part
    if found is None:
        return Trace()
    neurons = tuple(found["neurons"])
    ncols = len(_columns(neurons))
    records = np.concatenate(chunks) if chunks else np.zeros((0, ncols + int(found["state_size"])))
    return Trace.from_arrays(neurons, records[:, :ncols], records[:, ncols:], found["meta"])


def _columns(neurons: tuple[str, ...]) -> tuple[str, ...]:
    from robot import trace as tr

    return tr.columns(neurons)
