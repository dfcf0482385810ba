"""A sweep's results on disk: ``OUT/results.parquet``, a directory of Parquet parts (one per
finished batch, each whole or absent) stamped with the :func:`code_fingerprint` of the code that
made them, which a resumed sweep and every Ray worker must match."""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

import neuro
import robot
from experiments.sweep.syntax import SweepError, arg
from robot import batch
from robot.outputs import replacing

RESULTS = "results.parquet"
MAX_PART_BYTES = 64_000_000
"""Bytes a part of the results (one batch, at most ``batch.MAX_BATCH`` rows) may decode to: a
row of parameters and measures is well under 1 kB; this leaves 60 kB a row for error texts."""
FORMAT = 1
"""Version of the sweep dataset; the Parquet files carry it in their metadata."""
META_KEY = b"trisphere.sweep"


def code_fingerprint() -> str:
    """16 hex digits of the code and models a trial's result depends on (``robot``, ``neuro``,
    ``static_models``, MuJoCo's and numpy's versions, the machine's architecture and C
    library, whose ``acos``, ``sin`` and ``cos`` the simulation calls): a Ray worker must match
    the driver. The CPU model is not part of it: the controller's arithmetic gives the same
    bits on every x86-64-v3 CPU (:mod:`neuro.arithmetic`)."""
    global _FINGERPRINT
    if _FINGERPRINT is None:
        import platform

        import mujoco

        import static_models

        libc = " ".join(platform.libc_ver())
        env = f"mujoco {mujoco.__version__} numpy {np.__version__} {platform.machine()} {libc}"
        h = hashlib.sha256(env.encode())
        roots = [Path(robot.__file__).parent, Path(neuro.__file__).parent]
        roots.append(Path(static_models.__file__).parent)
        for root in roots:
            for path in sorted(root.rglob("*")):
                if path.name in _NOT_FINGERPRINTED:
                    continue
                if path.is_file() and path.suffix in (".py", ".xml", ".stl", ".obj"):
                    h.update(str(path.relative_to(root.parent)).encode())
                    h.update(path.read_bytes())
        _FINGERPRINT = h.hexdigest()[:16]
    return _FINGERPRINT


_FINGERPRINT: str | None = None
_NOT_FINGERPRINTED = ("bench.py",)
"""Files of those packages that no trial runs (robot/bench.py times the engine)."""
code_fingerprint()  # at import, when the code it describes is loaded (files may change later)


class Store:
    """``OUT/results.parquet``: a directory of Parquet parts, one per finished batch."""

    def __init__(self, out: str | os.PathLike[str]) -> None:
        self.out = Path(out)
        self.dir = self.out / RESULTS

    def parts(self) -> list[Path]:
        if not self.dir.is_dir():
            return []
        return sorted(p for p in self.dir.glob("part-*.parquet"))

    def read(self) -> pd.DataFrame:
        """Every row written so far, each trial once. A part is read through the one bounded
        Parquet reader (:func:`robot.bounded_parquet.read_table`): at most a batch's rows and
        :data:`MAX_PART_BYTES` decoded, or a :class:`SweepError` of one line."""
        import pyarrow.parquet as pq

        from robot import bounded_parquet

        parts = self.parts()
        if not parts:
            return pd.DataFrame()
        tables = []
        for p in parts:
            try:
                names = pq.read_schema(p).names
                tables.append(
                    bounded_parquet.read_table(
                        p, names, max_rows=batch.MAX_BATCH, max_bytes=MAX_PART_BYTES
                    ).to_pandas()
                )
            except (ValueError, OSError) as exc:
                raise SweepError(f"{arg('resume')}: {' '.join(str(exc).split())[:300]}") from None
        df = pd.concat(tables, ignore_index=True)
        return df.drop_duplicates(["condition", "index"], keep="first", ignore_index=True)

    def meta(self) -> list[dict[str, Any]]:
        import pyarrow.parquet as pq

        out = []
        for p in self.parts():
            try:
                raw = (pq.read_schema(p).metadata or {}).get(META_KEY)
                out.append(json.loads(raw) if raw else {})
            except (ValueError, OSError, RecursionError) as exc:
                why = " ".join(str(exc).split())[:200]
                raise SweepError(f"{p}: not a part of a sweep ({why})") from None
        return out

    def write(self, df: pd.DataFrame, meta: Mapping[str, Any]) -> Path:
        """Write one part (:func:`write_table`): a part is whole or absent."""
        self.dir.mkdir(parents=True, exist_ok=True)
        keys = "\n".join(f"{c} {i}" for c, i in zip(df["condition"], df["index"], strict=True))
        path = self.dir / f"part-{hashlib.sha256(keys.encode()).hexdigest()[:20]}.parquet"
        write_table(df, path, META_KEY, meta)
        return path


def write_table(df: pd.DataFrame, path: Path, key: bytes, meta: Mapping[str, Any]) -> None:
    """``df`` as a Parquet file, whole or not at all (:func:`robot.outputs.replacing`), with
    ``meta`` as JSON under ``key`` in its schema metadata; an ``error`` column is text, null
    where the trial did not fail (a column of no errors would otherwise be numbers)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    frame = df
    if "error" in df.columns:
        frame = df.copy()
        frame["error"] = frame["error"].astype(object).where(frame["error"].notna(), None)
    table = pa.Table.from_pandas(frame, preserve_index=False)
    if "error" in table.column_names:
        i = table.column_names.index("error")
        table = table.set_column(i, "error", table.column("error").cast(pa.string()))
    table = table.replace_schema_metadata(
        (table.schema.metadata or {}) | {key: json.dumps(dict(meta)).encode()}
    )
    with replacing(path) as tmp:
        pq.write_table(table, tmp)
