"""The sweep itself (:func:`sweep`): check every argument, find the trials already in the
output folder, run the others on an engine, write each batch as it ends, and return the whole
table in grid order, with its summary and figures beside it."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import pandas as pd

from experiments.sweep.engines import (
    ENGINES,
    _plan,
    _ray,
    _Task,
    batch_size_for,
    check_address,
    ray_session,
    run_tasks,
)
from experiments.sweep.grid import Grid, make_grid
from experiments.sweep.store import FORMAT, Store, code_fingerprint
from experiments.sweep.sweep_report import write_outputs
from experiments.sweep.syntax import SweepError, arg
from robot import batch


def _check_engine(
    engine: str,
    address: str | None,
    workers: int | None,
    batch_size: int | None,
    resume: bool,
    out: str | os.PathLike[str] | None,
) -> None:
    if engine not in ENGINES:
        raise SweepError(f"unknown engine {engine!r}; choose from {', '.join(ENGINES)}")
    if address is not None and engine != "ray":
        raise SweepError(f"{arg('address')} needs {arg('engine', 'ray')}")
    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise SweepError(f"{arg('workers')} must be >= 1, got {workers!r}")
    if batch_size is not None and not 1 <= batch_size <= batch.MAX_BATCH:
        raise SweepError(f"batch_size must be in 1..{batch.MAX_BATCH}, got {batch_size!r}")
    if resume and out is None:
        raise SweepError(f"{arg('resume')} needs {arg('out')}, the folder of the sweep to continue")


def _results_there(
    store: Store, grid: Grid, columns: list[str], resume: bool, force: bool = False
) -> pd.DataFrame:
    """The trials already in ``store`` (refused unless resuming the same grid, same code; a
    summary there of no sweep's is kept unless ``force``)."""
    if store.out.exists() and not store.out.is_dir():
        raise SweepError(f"{arg('out', str(store.out))}: exists and is not a folder")
    if not store.parts():
        summary = store.out / "summary.md"
        if summary.exists() and not force:
            raise SweepError(
                f"{summary} exists; give --force to replace it, or choose another --out"
            )
        return pd.DataFrame()
    if not resume:
        raise SweepError(
            f"{store.dir} holds results already; add {arg('resume')} to continue that sweep "
            f"or choose another {arg('out')}"
        )
    for meta in store.meta():
        if meta.get("code") != code_fingerprint():
            raise SweepError(
                f"the results in {store.dir} were made by other code (fingerprint "
                f"{meta.get('code')}, now {code_fingerprint()}); choose another {arg('out')}"
            )
    have = store.read()
    missing = [c for c in columns if c not in have.columns]
    if missing or grid.experiment not in set(have["experiment"]):
        raise SweepError(
            f"the results in {store.dir} are of another grid (no column "
            f"{(missing or ['experiment'])[0]!r}); choose another {arg('out')}"
        )
    return have


def sweep(
    experiment: str = "corner",
    *,
    engine: str = "local",
    address: str | None = None,
    workers: int | None = None,
    out: str | os.PathLike[str] | None = None,
    resume: bool = False,
    progress: bool = True,
    batch_size: int | None = None,
    keep_traces: int | str | None = None,
    force: bool = False,
    sampler: str = "grid",
    budget: int | None = None,
    seed: int = 0,
    objective: str | None = None,
    **grid_kw: Any,
) -> pd.DataFrame:
    """Run a sweep (see :mod:`experiments.sweep`) and return its table: one row per trial of
    the grid, in grid order (conditions as :meth:`Grid.conditions`, then trial index); with
    ``sampler="optuna"``, ``budget`` settings chosen adaptively instead of the grid
    (:mod:`experiments.adaptive`; ``seed`` seeds the sampler, ``objective`` names the measure).

    Args:
        experiment: ``"corner"`` (or ``"avoidance"``, see :class:`AvoidanceSweep`).
        **grid_kw: the grid, as :func:`make_grid` takes it: ``weights``, ``biases``,
            ``controllers``, ``wheels``, ``mechanics``, ``angles``, ``trials``, ``seconds``
            (the trial length, default the experiment's, 20 s for a corner trial),
            ``network`` and ``yes`` (allow more than :data:`TRIAL_LIMIT` trials).
        engine: ``"local"`` or ``"ray"``.
        address: a Ray cluster (``HOST:PORT`` of its head, or ``auto``); ``None`` starts a
            local one.
        workers: local: physics threads (default the cores here); ray: tasks at once
            (default the cluster's CPUs; a local cluster gets this many CPUs).
        out: folder of the dataset, summary and figures; ``None`` keeps nothing on disk.
        resume: continue the sweep in ``out``: trials already there are skipped.
        force: replace a ``summary.md`` in ``out`` that no sweep there made (without it, or
            ``resume``, that is a :class:`SweepError`).
        progress: a progress bar with the time left (stderr).
        batch_size: trials per batch (default :data:`LOCAL_BATCH`; Ray: a share of the
            grid, within :data:`RAY_BATCH`); the results do not depend on it.
        keep_traces: keep the traces (Parquet, with state: ``trisphere replay`` opens them)
            of chosen trials in ``out/traces/``: ``N`` the first N trials of every
            condition, or a query of the table (``"not escaped"``, ``"`w:H1>H1` == 2"``);
            at most :data:`MAX_KEPT_TRACES`. Each is replayed after the sweep
            (:func:`experiments.trial`), the same trial with the same result.

    Raises:
        SweepError: bad input (nothing is written or run).
    """
    if sampler not in ("grid", "optuna"):
        raise SweepError(f"unknown sampler {sampler!r}; choose from grid, optuna")
    if sampler == "optuna":
        from experiments import adaptive

        # The search bounds its budget (``yes`` lifts that bound), not the searched grid.
        return adaptive.search(
            experiment, budget=budget, seed=seed,
            objective=objective, engine=engine, address=address, workers=workers,
            batch_size=batch_size, out=out, resume=resume, progress=progress, **grid_kw,
        )  # fmt: skip
    if budget is not None or objective is not None:
        raise SweepError("--budget and --objective need --sampler optuna")
    _check_engine(engine, address, workers, batch_size, resume, out)
    _check_keep(keep_traces, out, experiment)
    grid = make_grid(experiment, **grid_kw)
    if engine == "ray":
        _ray()
        if address is not None:
            check_address(address)
    conditions = grid.conditions()
    params = {c.id: grid.columns(c) for c in conditions}
    columns = list(next(iter(params.values())))
    store = Store(out) if out is not None else None
    have = (
        _results_there(store, grid, columns, resume, force) if store is not None else pd.DataFrame()
    )
    done = set(zip(have.get("condition", []), have.get("index", []), strict=True))
    todo = [(c, i) for c in conditions for i in range(grid.trials) if (c.id, i) not in done]
    meta = {"format": FORMAT, "code": code_fingerprint(), "experiment": grid.experiment,
            "package": _version()}  # fmt: skip
    with ray_session(engine, address, workers, bool(todo)):
        df = _sweep_todo(grid, conditions, params, columns, store, have, todo, meta,
                         engine, workers, batch_size, progress)  # fmt: skip
    if keep_traces is not None and store is not None:
        keep_trial_traces(df, grid, store.out / "traces", keep_traces)
    return df


def _check_keep(keep: Any, out: Any, experiment: str) -> None:
    """Refuse, before anything runs, a ``keep_traces`` that cannot be honoured."""
    if keep is None:
        return
    if out is None:
        raise SweepError(f"{arg('keep_traces')} needs {arg('out')}, the folder to keep them in")
    if experiment != "corner":
        raise SweepError(f"{arg('keep_traces')}: only a corner sweep's trials can be replayed")
    if isinstance(keep, bool) or not isinstance(keep, int | str):
        raise SweepError(f"{arg('keep_traces')}: a number of trials per condition or a query")
    if isinstance(keep, int) and keep < 1:
        raise SweepError(f"{arg('keep_traces')} must be >= 1, got {keep}")
    if isinstance(keep, str) and not keep.strip():
        raise SweepError(f"{arg('keep_traces')}: an empty query")


MAX_KEPT_TRACES = 500
"""Traces a sweep keeps at most (a 20 s corner trial's Parquet with its state is about 1 MB)."""


def keep_trial_traces(df: pd.DataFrame, grid: Grid, folder: Path, keep: int | str) -> list[Path]:
    """Replay the chosen trials of a sweep's table and write each one's trace as
    ``folder/<condition>/trial-<index>.parquet`` (see ``keep_traces`` of :func:`sweep`)."""
    from experiments.rerun import trial

    if isinstance(keep, int):
        chosen = df[df["index"] < keep]
    else:
        try:
            chosen = df.query(keep)
        except Exception as exc:  # pandas raises many kinds for a bad expression
            raise SweepError(f"{arg('keep_traces')}: not a query of the table ({exc})") from None
    if len(chosen) > MAX_KEPT_TRACES:
        raise SweepError(
            f"{arg('keep_traces')} chooses {len(chosen)} trials, more than {MAX_KEPT_TRACES}"
        )
    written = []
    for _, row in chosen.iterrows():
        sim = trial(row, network=grid.network if row.get("network") else None)
        path = folder / str(row["condition"]) / f"trial-{int(row['index'])}.parquet"
        path.parent.mkdir(parents=True, exist_ok=True)
        sim.trace.to_parquet(path)
        written.append(path)
    return written


def _sweep_todo(grid, conditions, params, columns, store, have, todo, meta, engine, workers,
                batch_size, progress) -> pd.DataFrame:  # fmt: skip
    """The part of :func:`sweep` that writes and runs (Ray joined already)."""
    if store is not None:
        store.out.mkdir(parents=True, exist_ok=True)
        (store.out / "sweep.json").write_text(
            json.dumps(grid.as_dict() | {"code": meta["code"]}, indent=2) + "\n"
        )
    fresh: list[pd.DataFrame] = []

    def on_rows(task: _Task, rows: list[dict[str, Any]]) -> None:
        table = []
        for (cond_id, index, _), row in zip(task.trials, rows, strict=True):
            if row.get("index", index) != index:
                raise RuntimeError("a batch returned its rows out of order")
            table.append(params[cond_id] | row)
        df = pd.DataFrame(table)
        fresh.append(df)
        if store is not None:
            store.write(df, meta)

    from tqdm.auto import tqdm

    started = time.perf_counter()
    with tqdm(total=len(todo), unit="trial", desc=f"sweep {grid.experiment}",
              disable=not progress, smoothing=0.1) as bar:  # fmt: skip
        if todo:
            size = batch_size_for(engine, len(todo), workers, batch_size)
            run_tasks(grid.experiment, _plan(grid, todo, size), engine, workers, on_rows, bar)
    elapsed = time.perf_counter() - started
    df = _table(grid, conditions, [have, *fresh], columns)
    if store is not None:
        write_outputs(df, grid, store.out, elapsed=elapsed, ran=len(todo))
    return df


def _table(grid, conditions, parts, columns) -> pd.DataFrame:
    parts = [p for p in parts if len(p)]
    if not parts:
        return pd.DataFrame(columns=columns)
    df = pd.concat(parts, ignore_index=True)
    df = df.drop_duplicates(["condition", "index"], keep="first")
    order = {c.id: k for k, c in enumerate(conditions)}
    df = df[df["condition"].isin(order)]
    df = df.assign(_order=df["condition"].map(order)).sort_values(["_order", "index"])
    df = df.drop(columns="_order").reset_index(drop=True)
    if "error" in df.columns:  # None where no error, whether fresh or read back from Parquet
        df["error"] = df["error"].astype(object).where(df["error"].notna(), None)
    first = [c for c in columns if c in df.columns]
    rest = [c for c in df.columns if c not in first]
    return df[first + rest]


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("trisphere-lab")
    except PackageNotFoundError:  # pragma: no cover - a checkout never installed
        return "unknown"
