"""Adaptive sweeps (``trisphere sweep --sampler optuna --budget N``): instead of every cell of
the grid, optuna's TPE sampler picks ``budget`` weight and bias settings one round after
another, where the results so far say the objective is high, over the same seeded trials a grid
cell runs.

* **Space**: each ``--weight`` and ``--bias`` axis is searched as a continuous range from its
  smallest to its largest value (``"H1>H1=0:8:9"`` and ``"H1>H1=0,8"`` both mean 0..8; tied
  synapses, ``H1>H1,H2>H2``, take one value together, as in a grid). The other axes
  (controller, wheels, mechanics, angles) are as in the grid; the network controllers only.
* **Objective**: the mean over a setting's trials (all its angles) of ``objective`` (default
  the experiment's first heat-map measure: one-turn escapes for corner), maximised; for
  avoidance, contacts per minute are minimised.
* **Rounds**: :data:`ROUND` settings are asked for at once and run as one batch (the physics
  in parallel), then told; a fixed round size keeps the search the same for any engine and any
  number of workers. The sampler is seeded (``seed``), so the same call gives the same table.
* **Seeds**: setting ``s`` runs trials ``0 .. trials-1`` of the sweep's seed rule, so every
  setting meets the same starts (common random numbers) and a setting that a grid also has
  gets the grid's rows, trial for trial.
* **Storage**: the sweep's Parquet dataset (``results.parquet``, one part per round), plus
  ``search.csv`` (one row per setting: its number, values, objective) and ``summary.md``;
  ``resume`` tells the sampler the finished rounds again from the dataset and continues.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import time
from pathlib import Path
from typing import Any

import pandas as pd

from experiments.report import new_figure, table, write_csv, write_figure

sw: Any = importlib.import_module("experiments.sweep")  # the module, not the function

SAMPLERS = ("grid", "optuna")
ROUND = 4
"""Settings asked for, run and told together."""
MAX_BUDGET = 10_000
MINIMISE = ("contacts_per_min", "wall_contacts_per_min", "obstacle_contacts_per_min", "stuck_s",
            "escape_time_s", "episodes", "wall_contacts", "stuck")  # fmt: skip
"""Measures that are better when smaller."""


def _optuna():
    try:
        import optuna
    except ImportError:
        raise sw.SweepError(
            "--sampler optuna needs optuna: pip install 'trisphere-lab[evolve]' (or 'optuna>=3.6')"
        ) from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def _space(grid) -> list[tuple[str, Any, float, float]]:
    """``(column, axis key, low, high)`` per searched axis."""
    out = []
    for keys, values in grid.weights:
        out.append((sw.weight_column(keys), ("w", keys), min(values), max(values)))
    for name, values in grid.biases:
        out.append((sw.bias_column(name), ("b", name), min(values), max(values)))
    if not out:
        raise sw.SweepError("--sampler optuna needs at least one --weight or --bias axis")
    for col, _, lo, hi in out:
        if not lo < hi:
            raise sw.SweepError(f"--sampler optuna: axis {col[2:]} needs two values, a range")
    return out


def search(
    experiment: str,
    *,
    budget: int | None,
    seed: int = 0,
    objective: str | None = None,
    engine: str = "local",
    address: str | None = None,
    workers: int | None = None,
    batch_size: int | None = None,
    out: Any = None,
    resume: bool = False,
    progress: bool = True,
    yes: bool = False,
    **grid_kw: Any,
) -> pd.DataFrame:
    """An adaptive sweep (see the module docstring): its table, one row per trial, settings in
    the order asked for. ``grid_kw`` are :func:`experiments.sweep.make_grid`'s arguments;
    ``yes`` allows a budget of more than :data:`~experiments.sweep.TRIAL_LIMIT` trials (the
    grid itself is only the searched space, never run whole)."""
    if budget is None:
        raise sw.SweepError("--sampler optuna needs --budget N, the settings to run")
    if isinstance(budget, bool) or not isinstance(budget, int) or not 1 <= budget <= MAX_BUDGET:
        raise sw.SweepError(f"--budget must be a whole number in 1..{MAX_BUDGET}, got {budget!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise sw.SweepError(f"--seed must be a whole number >= 0, got {seed!r}")
    sw._check_engine(engine, address, workers, batch_size, resume, out)
    grid = sw.make_grid(experiment, yes=True, **grid_kw)
    kinds = [c for c in grid.controllers if c != "braitenberg"]
    if not kinds:
        raise sw.SweepError("--sampler optuna searches the network's weights: name a network")
    space = _space(grid)
    runner = grid.runner
    metric = objective or runner.heat[0]
    if metric not in (*runner.rates, *runner.means):
        raise sw.SweepError(
            f"--objective {metric!r}: choose from {', '.join((*runner.rates, *runner.means))}"
        )
    # The grid's conditions at the first value of every searched axis: the templates a
    # setting replaces the weights and biases of.
    one = dataclasses.replace(
        grid,
        controllers=tuple(kinds),
        weights=tuple((k, v[:1]) for k, v in grid.weights),
        biases=tuple((k, v[:1]) for k, v in grid.biases),
    )
    templates = one.conditions()
    per_setting = len(templates) * grid.trials
    if budget * per_setting > sw.TRIAL_LIMIT and not yes:
        raise sw.SweepError(
            f"{budget} settings x {per_setting} trials is more than {sw.TRIAL_LIMIT:,} trials"
        )
    optuna = _optuna()
    if engine == "ray":
        sw._ray()
        if address is not None:
            sw.check_address(address)
    store = sw.Store(out) if out is not None else None
    columns = list(grid.columns(templates[0]))
    have = sw._results_there(store, grid, columns, resume) if store is not None else pd.DataFrame()
    sampler = optuna.samplers.TPESampler(seed=seed)
    study = optuna.create_study(direction="minimize" if metric in MINIMISE else "maximize",
                                sampler=sampler)  # fmt: skip
    dists = {col: optuna.distributions.FloatDistribution(lo, hi) for col, _, lo, hi in space}
    meta = {"format": sw.FORMAT, "code": sw.code_fingerprint(), "experiment": experiment,
            "package": sw._version(), "sampler": "optuna", "seed": seed}  # fmt: skip
    from tqdm import tqdm

    parts: list[pd.DataFrame] = []
    points: list[dict[str, Any]] = []
    started = time.perf_counter()
    with sw.ray_session(engine, address, workers, True), tqdm(
        total=budget * per_setting, unit="trial", desc=f"sweep {experiment} (optuna)",
        disable=not progress, smoothing=0.1,
    ) as bar:  # fmt: skip
        number = 0
        while number < budget:
            asked = [study.ask(dists) for _ in range(min(ROUND, budget - number))]
            conds = []
            for t in asked:
                values = {col: float(t.params[col]) for col in dists}
                conds.append([_condition(c, space, values) for c in templates])
            params = {c.id: grid.columns(c) for cs in conds for c in cs}
            todo = [(c, i) for cs in conds for c in cs for i in range(grid.trials)]
            known = have[have["condition"].isin(params)] if len(have) else have
            done = set(zip(known.get("condition", []), known.get("index", []), strict=True))
            fresh: list[pd.DataFrame] = []

            def on_rows(task, rows, params=params, fresh=fresh) -> None:
                table_ = [params[cid] | row for (cid, _, _), row in zip(task.trials, rows,
                                                                        strict=True)]  # fmt: skip
                df = pd.DataFrame(table_)
                fresh.append(df)
                if store is not None:
                    store.write(df, meta)

            run = [(c, i) for c, i in todo if (c.id, i) not in done]
            bar.update(len(todo) - len(run))
            if run:
                size = sw.batch_size_for(engine, len(run), workers, batch_size)
                sw.run_tasks(experiment, sw._plan(grid, run, size), engine, workers, on_rows,
                             bar)  # fmt: skip
            rows = pd.concat([p for p in (known, *fresh) if len(p)], ignore_index=True)
            for t, cs in zip(asked, conds, strict=True):
                sel = rows[rows["condition"].isin({c.id for c in cs})]
                value = float(sel[metric].astype(float).mean())
                study.tell(t, value)
                number += 1
                points.append({"setting": number, **{c: t.params[c] for c in dists},
                               metric: value, "n": len(sel)})  # fmt: skip
                order = {c.id: k for k, c in enumerate(cs)}
                sel = sel.assign(_o=sel["condition"].map(order)).sort_values(["_o", "index"])
                parts.append(sel.drop(columns="_o").assign(setting=number))
    df = pd.concat(parts, ignore_index=True)
    if "error" in df.columns:
        df["error"] = df["error"].astype(object).where(df["error"].notna(), None)
    elapsed = time.perf_counter() - started
    if store is not None:
        _write(Path(out), grid, pd.DataFrame(points), metric, study.direction.name, seed, elapsed)
    return df


def _condition(template, space, values: dict[str, float]):
    weights = dict(template.weights)
    biases = dict(template.biases)
    for col, (what, key), _, _ in space:
        if what == "w":
            for k in key:
                weights[k] = values[col]
        else:
            biases[key] = values[col]
    return dataclasses.replace(template, weights=tuple(weights.items()),
                               biases=tuple(biases.items()))  # fmt: skip


def _write(out: Path, grid, points: pd.DataFrame, metric: str, direction: str, seed: int,
           elapsed: float) -> None:  # fmt: skip
    write_csv(points, out / "search.csv")
    (out / "sweep.json").write_text(json.dumps(grid.as_dict() | {
        "sampler": "optuna", "seed": seed, "objective": metric, "settings": len(points),
    }, indent=2) + "\n")  # fmt: skip
    best = points.sort_values(metric, ascending=direction == "MINIMIZE", kind="stable")
    cols = [c for c in points.columns if c.startswith(("w:", "b:"))]
    rows = [[int(r["setting"]), *[r[c] for c in cols], r[metric], int(r["n"])]
            for r in best.head(20).to_dict("records")]  # fmt: skip
    text = "\n".join([
        f"# Adaptive sweep `{grid.experiment}` (optuna TPE, seed {seed})",
        "",
        f"{len(points)} settings of {', '.join(c[2:] for c in cols)}, each on {grid.trials} "
        f"trials per angle and controller; objective: mean {metric} "
        f"({direction.lower()}d). The best 20 settings (all in `search.csv`, every trial in "
        "`results.parquet`):",
        "",
        table(["setting", *cols, metric, "trials"], rows, digits=3),
        "![search](figures/search.png)",
        "",
        f"Ran in {elapsed:.1f} s (wall clock).",
        "",
    ])  # fmt: skip
    (out / "summary.md").write_text(text, encoding="utf-8")
    fig = new_figure(9.0, 3.8)
    a, b = fig.subplots(1, 2)
    a.plot(points["setting"], points[metric], "o")
    a.set_xlabel("setting (order asked)")
    a.set_ylabel(metric.replace("_", " "))
    a.grid(alpha=0.3)
    if len(cols) >= 2:
        image = b.scatter(points[cols[0]], points[cols[1]], c=points[metric], cmap="viridis")
        fig.colorbar(image, ax=b, label=metric.replace("_", " "))
        b.set_xlabel(cols[0])
        b.set_ylabel(cols[1])
    else:
        b.plot(points[cols[0]], points[metric], "o")
        b.set_xlabel(cols[0])
        b.set_ylabel(metric.replace("_", " "))
    fig.tight_layout()
    write_figure(fig, out, "search")


def best(points: pd.DataFrame, metric: str) -> dict[str, float]:
    """The best setting of a ``search.csv`` table (maximised unless in :data:`MINIMISE`)."""
    asc = metric in MINIMISE
    row = points.sort_values(metric, ascending=asc, kind="stable").iloc[0]
    return {c: float(row[c]) for c in points.columns if c.startswith(("w:", "b:"))}


__all__ = ["MINIMISE", "ROUND", "SAMPLERS", "best", "search"]
