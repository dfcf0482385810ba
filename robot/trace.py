"""One recorded run: one row per control period, tidy columns with units in their names, and
the full simulation state of every row, so a run can be rewound and branched.

Columns, in order (``neurons`` are the controller's, hidden first, then M1..M7):

===================== =====================================================================
``run``               run number (the lab counts resets; a :class:`Simulation` keeps 0)
``time_s``            simulated time at the end of the period
``mode``              ``dormant``, ``transforming``, ``wheeled``, ``legged`` or ``tipped``
``x_m`` ``y_m``       body position (world frame; ``z_m`` is the height of the centre)
``yaw_rad`` ...       heading (counter-clockwise), ``roll_rad``, ``pitch_rad`` (ZYX angles)
``I1`` .. ``I5``      the inputs the controller saw this period (clamped to their ranges)
``autonomous``        1 when the IR sensors drove I1/I2, else 0
``H1`` .. ``M7``      every neuron's output after the update
``ir_left_m`` ...     IR distance the controller saw (noise included), NaN: nothing in range
``ir_left_p`` ...     IR proximity 0 (nothing) .. 1 (touching)
``leg_M1_rad`` ...    leg joint angles, named after the motor neuron that drives each leg
``lid_M7_rad``        body hinge angle
``tilt_rad``          tilt the robot senses (filtered accelerometer against its up axis)
``wheel_M2_rad_s``    wheel speeds (rad/s), named after their motor neurons
``damage_M1`` ...     1 while that part is damaged (M1..M7, IR1, IR2; see :mod:`robot.damage`)
``detect_M1`` ...     the damage detector's output for that part, 0 (healthy) .. 1
``learned_D4_M2`` ... the weight of a learned synapse (``neuro.learning``)
``wall_contacts``     body-wall contacts begun since the run started
===================== =====================================================================

Missing values are NaN everywhere; booleans are 0/1. The state of a row (MuJoCo's integration
state, its sensor readings, the IR noise generator's position, the walls being touched) is kept
beside the table (:attr:`Trace.state`) and in Parquet files, never in CSV.
"""

from __future__ import annotations

import io
import json
import math
import os
import re
from collections.abc import Sequence
from typing import Any

import numpy as np

from robot import bounded_parquet

FORMAT = 1
"""Version of the trace format; :meth:`Trace.load` refuses files of a newer one."""
META_KEY = b"trisphere"
"""Parquet schema metadata key holding :attr:`Trace.meta` as JSON."""

MAX_ROWS = 30_000
"""Most rows a trace file may hold: 20 minutes at 25 Hz, the part of a run the lab keeps with
its state (``app.sim.history``: two parts of 15,000 rows). Counted from the file's footer."""
MAX_STATE_SIZE = 1_000
"""Most floats of state per row (the roller wheels' model in the obstacles arena with 64 seeded
and 64 listed obstacles has 570)."""
MAX_DECODED_BYTES = 160_000_000
"""Most bytes a trace file may decode to, as its page headers state: 20 minutes of the roller
wheels' state and the table take 126 MB (154 MB with the 570 floats of state above). Files
that compress well (constant rows) are measured by what they become, not by their size
(:mod:`robot.bounded_parquet`)."""
# Columns that are never missing (the run and the clock; with state, the wall contacts a resumed
# run counts on from): a file's must be finite, as must every row's state; other columns may
# be NaN (missing), never infinite.
_NEVER_MISSING = ("run", "time_s")
_NEVER_MISSING_WITH_STATE = ("wall_contacts",)

MODES = ("dormant", "transforming", "wheeled", "legged", "tipped")
POSE = ("x_m", "y_m", "z_m", "yaw_rad", "roll_rad", "pitch_rad")
INPUTS = ("I1", "I2", "I3", "I4", "I5")
SENSORS = (
    "ir_left_m",
    "ir_right_m",
    "ir_left_p",
    "ir_right_p",
    "leg_M1_rad",
    "leg_M3_rad",
    "leg_M5_rad",
    "lid_M7_rad",
    "tilt_rad",
    "wheel_M2_rad_s",
    "wheel_M4_rad_s",
    "wheel_M6_rad_s",
)
#: The parts a damage can strike and the detector watches (robot.damage.PARTS).
PARTS = ("M1", "M2", "M3", "M4", "M5", "M6", "M7", "IR1", "IR2")
DAMAGE = tuple(f"damage_{p}" for p in PARTS)
DETECT = tuple(f"detect_{p}" for p in PARTS)
#: The weights of the learned synapses (neuro.learning.SYNAPSES: D4 -> M2, D6 -> M2).
LEARNED = ("learned_D4_M2", "learned_D6_M2")
#: Filled in when a file written before they existed lacks them: no damage, no detector.
ADDED = {**dict.fromkeys(DAMAGE, 0.0), **dict.fromkeys(DETECT, math.nan),
         **dict.fromkeys(LEARNED, 0.0)}  # fmt: skip
INTEGER = ("run", "wall_contacts")
BOOLEAN = ("autonomous",)
MOTORS = ("M1", "M2", "M3", "M4", "M5", "M6", "M7")


def neuron_columns(neurons: Sequence[str]) -> tuple[str, ...]:
    """The neuron columns of a controller with ``neurons``: hidden neurons in their order, then
    M1..M7 (inputs have their own columns)."""
    hidden = [n for n in neurons if n not in INPUTS and n not in MOTORS]
    number = re.compile(r"(\d+)")
    hidden.sort(key=lambda n: [int(p) if p.isdigit() else p for p in number.split(n)])
    return (*hidden, *MOTORS)


def columns(neurons: Sequence[str]) -> tuple[str, ...]:
    """Every column of a trace whose neuron columns are ``neurons`` (see the module table)."""
    return ("run", "time_s", "mode", *POSE, *INPUTS, "autonomous", *neurons, *SENSORS,
            *DAMAGE, *DETECT, *LEARNED, "wall_contacts")  # fmt: skip


class Trace:
    """Recorded rows of one run, growing by doubling; see the module docstring for columns.

    Args:
        neurons: the neuron columns (:func:`neuron_columns` of the controller's neurons).
        state_size: floats of state per row (0: no state is kept).
        meta: what the run was: package version, model, robot, arena, controller, seed.

    Examples:
        >>> sim = robot.Simulation()          # doctest: +SKIP
        >>> sim.run(2.0)                      # doctest: +SKIP
        >>> df = sim.trace.to_pandas()        # doctest: +SKIP
        >>> sim.trace["x_m"][-1]              # doctest: +SKIP
    """

    def __init__(
        self,
        neurons: Sequence[str] = MOTORS,
        state_size: int = 0,
        meta: dict[str, Any] | None = None,
    ) -> None:
        self.neurons = tuple(neurons)
        self.columns = columns(self.neurons)
        self.index = {c: i for i, c in enumerate(self.columns)}
        self.meta: dict[str, Any] = dict(meta or {})
        self.state_size = int(state_size)
        self._n = 0
        self._data = np.full((256, len(self.columns)), np.nan)
        self._state = np.zeros((256, self.state_size))

    @classmethod
    def from_arrays(
        cls,
        neurons: Sequence[str],
        data: np.ndarray,
        state: np.ndarray | None = None,
        meta: dict[str, Any] | None = None,
    ) -> Trace:
        """A trace of recorded rows: ``data`` (rows, columns) in the order of
        :func:`columns` (``mode`` as its index in :data:`MODES`) and ``state`` (rows,
        state size) or ``None``."""
        data = np.array(data, dtype=float, ndmin=2)
        state = np.zeros((len(data), 0)) if state is None else np.array(state, dtype=float)
        trace = cls(neurons, state.shape[1] if state.ndim == 2 else 0, meta)
        if data.shape[1] != len(trace.columns) or len(state) != len(data):
            raise ValueError(
                f"expected {len(trace.columns)} columns and one state row per row, got "
                f"{data.shape} and {state.shape}"
            )
        if len(data):
            trace._data, trace._state, trace._n = data, state.reshape(len(data), -1), len(data)
        return trace

    # ------------------------------------------------------------------ writing
    def _append(self) -> tuple[np.ndarray, np.ndarray]:
        """A new row and its state row to fill in place (the simulation's writer)."""
        if self._n == len(self._data):
            self._data = np.concatenate([self._data, np.full_like(self._data, np.nan)])
            self._state = np.concatenate([self._state, np.zeros_like(self._state)])
        i = self._n
        self._n += 1
        return self._data[i], self._state[i]

    def truncate(self, rows: int) -> None:
        """Keep the first ``rows`` rows."""
        rows = max(0, min(int(rows), self._n))
        self._data[rows : self._n] = np.nan
        self._state[rows : self._n] = 0.0
        self._n = rows

    def clear(self) -> None:
        self.truncate(0)

    def extend(self, other: Trace) -> None:
        """Append the rows of ``other``, which must have the same columns and state size."""
        if other.columns != self.columns or other.state_size != self.state_size:
            raise ValueError("cannot join traces with different columns or state")
        for k in range(len(other)):
            row, state = self._append()
            row[:] = other._data[k]
            state[:] = other._state[k]

    # ------------------------------------------------------------------ reading
    def __len__(self) -> int:
        return self._n

    def __repr__(self) -> str:
        n = self._n
        span = ""
        if n:
            t = self._data[:n, self.index["time_s"]]
            span = f", {t[0]:.2f}..{t[-1]:.2f} s"
        about: dict[str, Any] = {k: self.meta[k] for k in ("arena", "wheels") if k in self.meta}
        controller = self.meta.get("controller")
        if isinstance(controller, dict) and "name" in controller:
            about["controller"] = controller["name"]
        what = ", ".join(f"{k}={v!r}" for k, v in about.items())
        state = f", state {self.state_size} floats a row" if self.state_size else ""
        return (
            f"<Trace {n} rows{span}, {len(self.columns)} columns{state}"
            f"{'; ' + what if what else ''}>"
        )

    def __getitem__(self, name: str) -> np.ndarray:
        """One column: a float view (``mode``: an array of strings)."""
        try:
            i = self.index[name]
        except KeyError:
            raise KeyError(f"no column {name!r}; columns are {', '.join(self.columns)}") from None
        col = self._data[: self._n, i]
        if name == "mode":
            modes: np.ndarray = np.asarray(MODES, dtype=object)[col.astype(int)]
            return modes
        return col

    def values(self, *names: str) -> np.ndarray:
        """Columns ``names`` as one (rows, len(names)) array (a copy)."""
        return self._data[: self._n, [self.index[n] for n in names]].copy()

    @property
    def state(self) -> np.ndarray:
        """The state of every row, shape (rows, :attr:`state_size`) (a view)."""
        return self._state[: self._n]

    def copy(self, start: int = 0, stop: int | None = None) -> Trace:
        """Rows ``start:stop`` as a new trace with the same columns and metadata."""
        rows = range(self._n)[start:stop]
        out = Trace(self.neurons, self.state_size, json.loads(json.dumps(self.meta)))
        n = len(rows)
        out._data = self._data[rows.start : rows.start + n].copy() if n else out._data
        out._state = self._state[rows.start : rows.start + n].copy() if n else out._state
        out._n = n
        return out

    def to_pandas(self) -> Any:
        """The table as a ``pandas.DataFrame`` (``mode`` categorical, counts as integers,
        booleans as 0/1); :attr:`meta` is in ``df.attrs["trisphere"]``."""
        import pandas as pd

        data = self._data[: self._n]
        frame = {}
        for i, name in enumerate(self.columns):
            col = data[:, i]
            if name == "mode":
                frame[name] = pd.Categorical.from_codes(col.astype(int), categories=list(MODES))
            elif name in INTEGER:
                frame[name] = col.astype(np.int64)
            elif name in BOOLEAN:
                frame[name] = col.astype(np.int8)
            else:
                frame[name] = col.copy()
        df = pd.DataFrame(frame)
        df.attrs["trisphere"] = json.loads(json.dumps(self.meta))
        return df

    def to_csv(self, path: str | os.PathLike[str] | None = None) -> str:
        """The table as CSV text (no state; NaN written as ``NaN``), written to ``path`` if
        given."""
        buf = io.StringIO()
        buf.write(",".join(self.columns) + "\n")
        buf.writelines(csv_lines(self._data[: self._n], self.columns))
        text = buf.getvalue()
        if path is not None:
            with open(path, "w", encoding="utf-8", newline="") as f:
                f.write(text)
        return text

    def to_parquet(self, path: str | os.PathLike[str]) -> None:
        """Table, state (column ``state``, a fixed-size list per row) and metadata, exactly."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pandas(self.to_pandas(), preserve_index=False)
        state = self._state[: self._n]
        flat = pa.array(state.reshape(-1), type=pa.float64())
        table = table.append_column(
            "state",
            pa.FixedSizeListArray.from_arrays(flat, max(1, self.state_size))
            if self.state_size
            else pa.nulls(self._n, pa.float64()),
        )
        meta = dict(self.meta, format=FORMAT, neurons=list(self.neurons),
                    state_size=self.state_size)  # fmt: skip
        schema_meta = dict(table.schema.metadata or {})
        schema_meta[META_KEY] = json.dumps(meta).encode()
        pq.write_table(table.replace_schema_metadata(schema_meta), path)

    @classmethod
    def load(cls, path: str | os.PathLike[str], max_rows: int = MAX_ROWS) -> Trace:
        """A trace written by :meth:`to_parquet` (with its state and metadata) or
        :meth:`to_csv` (the table only). Raises ValueError with one sentence for a file that is
        not a trace, is damaged, has a newer format, holds more than ``max_rows`` rows (see
        :data:`MAX_ROWS`; Parquet: more than :data:`MAX_DECODED_BYTES` decoded, more than
        :data:`MAX_STATE_SIZE` floats of state per row), or a value that is not finite where a
        trace has none."""
        path = os.fspath(path)
        with open(path, "rb") as f:
            magic = f.read(4)
        if magic == b"PAR1":
            trace = _read_parquet(cls, path, max_rows)
        else:
            trace = _read_csv(cls, path, max_rows)
        trace._check_finite(path)
        return trace

    def _check_finite(self, path: str) -> None:
        """Refuse a row whose state, or whose value where a trace is never NaN, is not finite
        (the lab resumes from a row's state and counts with its integers)."""
        data = self._data[: self._n]
        never = _NEVER_MISSING + (_NEVER_MISSING_WITH_STATE if self.state_size else ())
        strict = [self.index[c] for c in never]
        bad = ~np.isfinite(self.state).all(axis=1) | ~np.isfinite(data[:, strict]).all(axis=1)
        bad |= np.isinf(data).any(axis=1)
        rows = np.flatnonzero(bad)
        if rows.size:
            raise ValueError(
                f"{path}: row {int(rows[0])} has a value that is not finite (NaN or infinite "
                f"{'state' if not np.isfinite(self.state[rows[0]]).all() else 'in its table'}); "
                "the file is damaged"
            )


# ------------------------------------------------------------------ reading trace files
def _parquet_header(path: str, schema: Any) -> tuple[tuple[str, ...], int, dict[str, Any]]:
    """(neurons, state size, metadata) from a Parquet file's schema metadata, checked
    against each other and the model it names before any row is decoded."""
    from neuro.files import MAX_NEURONS

    raw = (schema.metadata or {}).get(META_KEY)
    if raw is None:
        raise ValueError(f"{path}: a Parquet file, but not a trisphere trace")
    try:
        meta = json.loads(raw)
        fmt = int(meta.pop("format"))
        neurons = tuple(meta.pop("neurons"))
        state_size = int(meta.pop("state_size"))
    except (ValueError, KeyError, TypeError, AttributeError, RecursionError):
        raise ValueError(f"{path}: the trace's metadata is damaged") from None
    if fmt > FORMAT:
        raise ValueError(
            f"{path}: trace format {fmt} is newer than this version reads ({FORMAT}); "
            "upgrade trisphere-lab"
        )
    if not all(isinstance(n, str) for n in neurons) or len(neurons) > MAX_NEURONS:
        raise ValueError(
            f"{path}: {len(neurons)} neuron columns; a trace has at most {MAX_NEURONS} "
            "neurons (neuro.files.MAX_NEURONS), named by text"
        )
    if not 0 <= state_size <= MAX_STATE_SIZE:
        raise ValueError(
            f"{path}: {state_size} floats of state per row; a trace has 0..{MAX_STATE_SIZE}"
        )
    layout = (meta.get("model") or {}).get("state_layout") if isinstance(meta, dict) else None
    if state_size and isinstance(layout, dict):
        try:
            expected = sum(int(v) for v in layout.values())
        except (TypeError, ValueError):
            expected = -1
        if expected != state_size:
            raise ValueError(
                f"{path}: {state_size} floats of state per row, but its model's state "
                f"layout has {expected}; the file is damaged"
            )
    return neurons, state_size, meta


def _read_parquet(cls: type[Trace], path: str, max_rows: int) -> Trace:
    """A trace from a Parquet file of :meth:`Trace.to_parquet`, checked before it is decoded."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        file = pq.ParquetFile(path)
        footer, schema = file.metadata, file.schema_arrow
    except (pa.ArrowException, OSError) as exc:
        raise ValueError(f"{path}: not a readable Parquet file ({_one_line(exc)})") from None
    neurons, state_size, meta = _parquet_header(path, schema)
    trace = cls(neurons, state_size, meta)
    missing = [c for c in trace.columns if c not in schema.names and c not in ADDED]
    if missing:
        raise ValueError(f"{path}: the trace lacks columns {', '.join(missing)}")
    n = footer.num_rows
    if n > max_rows:
        raise ValueError(
            f"{path}: {n} rows; a trace file holds at most {max_rows} rows (20 minutes at 25 Hz)"
        )
    # An older trace lacks the ADDED columns; they are filled in below.
    present = [c for c in trace.columns if c in schema.names]
    wanted = [*present, *(["state"] if state_size else [])]
    for name in wanted:
        if schema.names.count(name) != 1:
            raise ValueError(f"{path}: the trace has {schema.names.count(name)} columns {name}")
        kind = schema.field(name).type
        if name == "mode":
            ok = pa.types.is_dictionary(kind) or pa.types.is_string(kind)
        elif name == "state":
            ok = pa.types.is_fixed_size_list(kind) and kind.list_size == state_size
            ok = ok and pa.types.is_floating(kind.value_type)
        else:
            ok = pa.types.is_integer(kind) or pa.types.is_floating(kind)
        if not ok:
            raise ValueError(f"{path}: the trace's column {name} is of type {kind}")
    # What the wanted columns decode to, from every page header, within MAX_DECODED_BYTES
    # before anything is decoded (robot.bounded_parquet: a page may claim less than it is).
    table = bounded_parquet.read_table(
        path, wanted, max_rows=max_rows, max_bytes=MAX_DECODED_BYTES,
        leaves={"state": state_size} if state_size else None, dictionaries=True,
    )  # fmt: skip
    data = np.empty((n, len(trace.columns)))
    for i, name in enumerate(trace.columns):
        if name not in table.column_names:
            data[:, i] = ADDED[name]
            continue
        col = table.column(name)
        if name == "mode":
            data[:, i] = _mode_codes(path, col)
        else:
            data[:, i] = col.to_numpy(zero_copy_only=False).astype(float)
    state = np.zeros((n, state_size))
    if state_size:
        flat = table.column("state").combine_chunks().flatten().to_numpy()
        if flat.size != n * state_size:
            raise ValueError(f"{path}: the trace's state column is damaged")
        state = flat.reshape(n, state_size).astype(float)
    trace._data, trace._state, trace._n = data, state, n
    return trace


def _read_csv(cls: type[Trace], path: str, max_rows: int) -> Trace:
    """A trace from a CSV file of :meth:`Trace.to_csv` (no state, no metadata)."""
    import pandas as pd

    try:  # as it is: never decompressed by its name (run.csv.gz), at most max_rows rows
        df = pd.read_csv(path, compression=None, nrows=max_rows + 1)
    except (ValueError, OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not a readable CSV trace ({_one_line(exc)})") from None
    if len(df) > max_rows:
        raise ValueError(
            f"{path}: a trace file holds at most {max_rows} rows (20 minutes at 25 Hz)"
        )
    cols = tuple(df.columns)
    try:
        first, last = cols.index("autonomous") + 1, cols.index("ir_left_m")
    except ValueError:
        raise ValueError(f"{path}: not a trisphere trace (no autonomous column)") from None
    trace = cls(cols[first:last])
    if cols == tuple(c for c in trace.columns if c not in ADDED):  # an older trace
        for name, value in ADDED.items():
            df.insert(trace.columns.index(name), name, value)
        cols = tuple(df.columns)
    if cols != trace.columns:
        raise ValueError(f"{path}: the columns are not a trace's ({', '.join(cols[:6])}...)")
    codes = {m: k for k, m in enumerate(MODES)}
    bad = set(df["mode"].astype(str)) - set(MODES)
    if bad:
        raise ValueError(f"{path}: unknown mode {sorted(bad)[0]!r}")
    df["mode"] = df["mode"].astype(str).map(codes)
    try:
        data = df.to_numpy(dtype=float)
    except ValueError:
        raise ValueError(f"{path}: a value is not a number") from None
    trace._data, trace._n = data, len(df)
    trace._state = np.zeros((len(df), 0))
    return trace


def _mode_codes(path: str, column: Any) -> np.ndarray:
    """The index in :data:`MODES` of every row's mode, through the column's dictionary (each
    distinct name is looked at once: a row's name is never copied out)."""
    import pyarrow as pa

    codes = {m: k for k, m in enumerate(MODES)}
    out = []
    for part in column.chunks:
        if not pa.types.is_dictionary(part.type):
            part = part.dictionary_encode()
        names = part.dictionary.to_pylist()
        lookup = np.array([codes.get(m, -1) if isinstance(m, str) else -1 for m in names] or [-1])
        indices = part.indices.to_numpy(zero_copy_only=False)
        if part.null_count or (len(indices) and indices.max() >= len(names)):
            raise ValueError(f"{path}: a row has no mode")
        got = lookup[indices]
        if (got < 0).any():
            raise ValueError(f"{path}: unknown mode {names[indices[got < 0][0]]!r:.40}")
        out.append(got)
    return np.concatenate(out) if out else np.empty(0)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:200]


def csv_lines(data: np.ndarray, cols: Sequence[str]) -> list[str]:
    """CSV lines of trace rows (the one formatter of every trace CSV, the lab's too)."""
    kinds = [
        "mode" if c == "mode" else "int" if c in INTEGER or c in BOOLEAN else "float" for c in cols
    ]
    lines = []
    for row in data.tolist():
        cells = []
        for kind, v in zip(kinds, row, strict=True):
            if kind == "mode":
                cells.append(MODES[int(v)])
            elif math.isnan(v):
                cells.append("NaN")
            elif kind == "int":
                cells.append(str(int(v)))
            else:
                cells.append(f"{v:.9g}")
        lines.append(",".join(cells) + "\n")
    return lines
