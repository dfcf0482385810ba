"""An evolution's tables on disk: written whole after each generation (atomically), with the
setup and the code's fingerprint in their metadata, read back to resume."""

from __future__ import annotations

import importlib
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from experiments.evolve.parameters import EvolveError, Setup

# The package binds the name experiments.sweep to the function; this is the module.
sw: Any = importlib.import_module("experiments.sweep")

FORMAT = 1
META_KEY = b"trisphere.evolve"
TABLE, TRIALS, HELDOUT_TABLE, BEST = (
    "evolution.parquet", "trials.parquet", "heldout.parquet", "best.toml",
)  # fmt: skip


def _write_parquet(df: pd.DataFrame, path: Path, meta: Mapping[str, Any]) -> None:
    sw.write_table(df, path, META_KEY, meta)


def _read_meta(path: Path) -> dict[str, Any]:
    import pyarrow.parquet as pq

    try:
        raw = (pq.read_schema(path).metadata or {}).get(META_KEY)
        return json.loads(raw) if raw else {}
    except Exception:  # a file that is not ours: refused by the caller
        return {}


def _meta(setup: Setup) -> dict[str, Any]:
    return {"format": FORMAT, "code": sw.code_fingerprint(), "setup": setup.identity()}


def _previous(out: Path | None, setup: Setup, resume: bool) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The finished generations in ``out`` (refused unless resuming the same evolution)."""
    empty = pd.DataFrame(), pd.DataFrame()
    if out is None:
        return empty
    if out.exists() and not out.is_dir():
        raise EvolveError(f"--out {out}: exists and is not a folder")
    path = out / TABLE
    if not path.exists():
        return empty
    if not resume:
        raise EvolveError(
            f"{path} holds an evolution already; add --resume to continue it or choose "
            "another --out"
        )
    meta = _read_meta(path)
    if meta.get("code") != sw.code_fingerprint():
        raise EvolveError(
            f"the evolution in {out} was made by other code (fingerprint {meta.get('code')}, "
            f"now {sw.code_fingerprint()}); choose another --out"
        )
    if meta.get("setup") != json.loads(json.dumps(setup.identity())):
        raise EvolveError(
            f"the evolution in {out} has other options ({_difference(meta.get('setup'), setup)}"
            "); resume it with the same options (only --generations may grow)"
        )
    df = pd.read_parquet(path)
    trials = pd.read_parquet(out / TRIALS) if (out / TRIALS).exists() else pd.DataFrame()
    done = int(df["generation"].max()) + 1 if len(df) else 0
    if len(trials):
        trials = trials[trials["generation"] < done]
    return df, trials


def _difference(stored: Any, setup: Setup) -> str:
    if not isinstance(stored, dict):
        return "unreadable"
    mine = json.loads(json.dumps(setup.identity()))
    for k, v in mine.items():
        if stored.get(k) != v:
            return f"{k}: {stored.get(k)!r} there, {v!r} now"
    return "unknown"


def _heldout_done(folder: Path, setup: Setup) -> bool:
    """Whether ``folder`` holds the held-out evaluation of these generations already."""
    path = folder / HELDOUT_TABLE
    if not path.exists():
        return False
    meta = _read_meta(path)
    want = _meta(setup) | {"heldout": setup.heldout, "generations": setup.generations}
    return json.loads(json.dumps(want)) == meta


def _read_heldout(folder: Path | None) -> pd.DataFrame:
    if folder is None or not (folder / HELDOUT_TABLE).exists():
        return pd.DataFrame()
    return pd.read_parquet(folder / HELDOUT_TABLE)


def read(out: str | os.PathLike[str]) -> pd.DataFrame:
    """The table of the evolution in ``out``."""
    return pd.read_parquet(Path(out) / TABLE)
