"""The search: CMA-ES over the weights and biases or a (μ+λ) evolution of a module's structure,
generation by generation, resumed from the tables; :func:`evolve` runs it all."""

from __future__ import annotations

import importlib
import json
import math
import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

import neuro
from experiments.evolve.checkpoint import (
    HELDOUT_TABLE,
    TABLE,
    TRIALS,
    _heldout_done,
    _meta,
    _previous,
    _read_heldout,
    _write_parquet,
)
from experiments.evolve.ens3 import Genome, Module, base_network, vary
from experiments.evolve.evolve_report import write_outputs
from experiments.evolve.fitness import (
    Candidate,
    _evaluate,
    _heldout_size,
    _spec,
    _unseen,
    candidate,
    fitness_of,
    heldout_trials,
    run_trials,
)
from experiments.evolve.parameters import (
    WEIGHT_BOUNDS,
    EvolveError,
    Setup,
    column,
    make_setup,
    paper_network,
)
from robot import measure, metrics

# The package binds the name experiments.sweep to the function; this is the module.
sw: Any = importlib.import_module("experiments.sweep")


def start_vector(setup: Setup) -> np.ndarray:
    """The parameters' values the search starts from."""
    if setup.start == "random":
        rng = np.random.default_rng([setup.seed, 1])
        return np.array([rng.uniform(p.low, p.high) for p in setup.parameters])
    base = base_network(setup)
    values = [base.bias(p.neuron) if p.is_bias else base.weight(*p.synapse)
              for p in setup.parameters]  # fmt: skip
    lows = np.array([p.low for p in setup.parameters])
    highs = np.array([p.high for p in setup.parameters])
    return np.clip(np.array(values, dtype=float), lows, highs)


def _cma(setup: Setup):
    try:
        import cma
    except ImportError:
        raise EvolveError(
            "evolution needs cma: pip install 'trisphere-lab[evolve]' (or 'cma>=3.3')"
        ) from None
    lows = [p.low for p in setup.parameters]
    highs = [p.high for p in setup.parameters]
    rng = np.random.RandomState(setup.seed)
    opts = {"popsize": setup.population, "seed": setup.seed + 1, "bounds": [lows, highs],
            "randn": rng.randn, "verbose": -9,
            "CMA_stds": [(p.high - p.low) / (WEIGHT_BOUNDS[1] - WEIGHT_BOUNDS[0])
                         for p in setup.parameters], "tolfun": 0, "tolx": 0,
            "tolflatfitness": 10**9, "tolstagnation": 10**9}  # fmt: skip
    return cma.CMAEvolutionStrategy(start_vector(setup).tolist(), setup.sigma, opts)


def _generation_rows(setup, generation, parts, genomes_cols, extra) -> list[dict[str, Any]]:
    seeds = []
    for k in range(setup.trials):
        s = _spec(setup, setup.index(generation, k), setup.angle(k), measure.EVOLUTION)
        seeds.append(str(s.seed if hasattr(s, "seed") else _avoidance_seed(s["index"])))
    rows = []
    for i, part in enumerate(parts):
        row = {"generation": generation, "individual": i, "fitness": extra[i]["fitness"]}
        row |= part
        row |= genomes_cols[i]
        row |= {k: v for k, v in extra[i].items() if k != "fitness"}
        row["seeds"] = " ".join(seeds)
        rows.append(row)
    return rows


def _avoidance_seed(index: int) -> int:
    return metrics.trial_seed(measure.avoidance_condition(measure.EVOLUTION), index)


def _columns_of_vector(setup: Setup, x: np.ndarray) -> dict[str, float]:
    return {p.name: float(v) for p, v in zip(setup.parameters, x, strict=True)}


def _columns_of_genome(module: Module, genome: Genome) -> dict[str, Any]:
    syn = dict(genome.synapses)
    cols: dict[str, Any] = {column(k): float(syn.get(k, math.nan)) for k in module.possible()}
    cols |= {column(n): float(b) for n, b in genome.biases if n in module.neurons}
    cols["synapses"] = len(syn)
    cols["neurons"] = len(genome.neurons)
    cols["genome"] = genome.to_json()
    return cols


def evolve(
    experiment: str = "corner",
    *,
    engine: str = "local",
    address: str | None = None,
    workers: int | None = None,
    batch_size: int | None = None,
    out: str | os.PathLike[str] | None = None,
    resume: bool = False,
    progress: bool = True,
    **options: Any,
) -> pd.DataFrame:
    """Run an evolution (see the module docstring) and return its table, one row per
    evaluated individual, in the order (generation, individual).

    Args:
        experiment: ``"corner"`` or ``"avoidance"``.
        options: what evolves and how (``weights=``, ``generations=``, ``start=``, ...): the
            fields of :class:`Options`, checked by :func:`make_setup`.
        engine, address, workers, batch_size: as :func:`experiments.sweep.sweep`.
        out: the folder of the outputs; ``None`` keeps nothing on disk.
        resume: continue the evolution in ``out`` after its last finished generation.
        progress: a progress bar with the time left (stderr).

    Raises:
        EvolveError: bad input (nothing is written or run).
        TypeError: an option :class:`Options` does not have.
    """
    setup = make_setup(experiment, **options)
    try:
        sw._check_engine(engine, address, workers, batch_size, resume, out)
    except sw.SweepError as exc:
        raise EvolveError(str(exc)) from None
    es = None if setup.structure else _cma(setup)
    if engine == "ray":
        sw._ray()
        if address is not None:
            sw.check_address(address)
    folder = Path(out) if out is not None else None
    have, have_trials = _previous(folder, setup, resume)
    done = int(have["generation"].max()) + 1 if len(have) else 0
    todo = max(0, setup.generations - done)
    held_needed = setup.heldout > 0 and not (
        todo == 0 and folder is not None and _heldout_done(folder, setup)
    )
    from tqdm import tqdm

    total = todo * setup.population * setup.trials
    total += _heldout_size(setup) if held_needed else 0
    started = time.perf_counter()
    with sw.ray_session(engine, address, workers, total > 0), tqdm(
        total=total, unit="trial", desc=f"evolve {setup.experiment}", disable=not progress,
        smoothing=0.1,
    ) as bar:  # fmt: skip
        if folder is not None:  # Ray has answered: from here on, the run writes
            folder.mkdir(parents=True, exist_ok=True)
            (folder / "evolve.json").write_text(
                json.dumps(setup.as_dict() | {"code": sw.code_fingerprint()}, indent=2) + "\n"
            )
        run = _Run(setup, engine, workers, batch_size, bar, folder)
        df, trial_df = run.generations(es, have, have_trials, done)
        best = best_individual(df, setup)
        ctrl = network_of(setup, best)
        held = run.heldout(ctrl) if held_needed else _read_heldout(folder)
    elapsed = time.perf_counter() - started
    if folder is not None:
        write_outputs(folder, setup, df, best, ctrl, held, elapsed)
    return df


class _Run:
    """The generations of one evolution, written after each."""

    def __init__(self, setup, engine, workers, batch_size, bar, folder) -> None:
        self.setup, self.engine, self.workers = setup, engine, workers
        self.batch_size, self.bar, self.folder = batch_size, bar, folder
        self.meta = _meta(setup)

    def _save(self, tables: list[pd.DataFrame], trials: list[pd.DataFrame]):
        df = pd.concat([t for t in tables if len(t)], ignore_index=True)
        tr = pd.concat([t for t in trials if len(t)], ignore_index=True)
        if self.folder is not None:
            _write_parquet(tr, self.folder / TRIALS, self.meta)
            _write_parquet(df, self.folder / TABLE, self.meta)
        return df, tr

    def generations(self, es, have: pd.DataFrame, have_trials: pd.DataFrame, done: int):
        setup = self.setup
        tables, trials = [have], [have_trials]
        df, tr = have, have_trials
        if es is not None:
            for g in range(done):  # replay CMA-ES from the table
                xs = _ask(es)
                sel = have[have["generation"] == g].sort_values("individual")
                stored = sel[[p.name for p in setup.parameters]].to_numpy(float)
                if not np.array_equal(np.array(xs), stored):
                    raise EvolveError(
                        f"replaying generation {g} of {self.folder} gives other candidates "
                        "(another machine's arithmetic, or another cma version); choose "
                        "another --out"
                    )
                es.tell(xs, [-f for f in sel["fitness"].to_numpy(float)])
        for g in range(done, setup.generations):
            if es is not None:
                xs = _ask(es)
                cands = [candidate(setup, x) for x in xs]
                cols = [_columns_of_vector(setup, x) for x in xs]
                extra_cols: list[dict[str, Any]] = [{} for _ in xs]
            else:
                cands, cols, extra_cols = self._structure_generation(g, df)
            rows, parts = _evaluate(setup, g, cands, self.engine, self.workers,
                                    self.batch_size, self.bar)  # fmt: skip
            fits = [fitness_of(setup, p, int(c.get("synapses", 0))) for p, c in
                    zip(parts, cols, strict=True)]  # fmt: skip
            if es is not None:
                es.tell(xs, [-f for f in fits])
            extra = [e | {"fitness": f} for e, f in zip(extra_cols, fits, strict=True)]
            tables.append(pd.DataFrame(_generation_rows(setup, g, parts, cols, extra)))
            trials.append(pd.DataFrame(rows))
            df, tr = self._save(tables, trials)
        return df, tr

    def _structure_generation(self, g: int, df: pd.DataFrame):
        setup = self.setup
        module = Module(setup)
        rng = np.random.default_rng([setup.seed, 2, g])
        if g == 0:
            random = np.random.default_rng([setup.seed, 1]) if setup.start == "random" else None
            first = module.genome(module.base, random, setup)
            genomes = [first] + [vary(first, module, setup, rng)
                                 for _ in range(setup.population - 1)]  # fmt: skip
            parents = [-1] * setup.population
        else:
            last = df[df["generation"] == g - 1].sort_values(
                ["fitness", "individual"], ascending=[False, True], kind="stable"
            )
            kept = last.head(setup.mu)
            elite = [Genome.from_json(t) for t in kept["genome"]]
            ids = [int(i) for i in kept["individual"]]
            genomes, parents = list(elite), list(ids)
            while len(genomes) < setup.population:
                j = int(rng.integers(len(elite)))
                genomes.append(vary(elite[j], module, setup, rng))
                parents.append(ids[j])
        cands = [Candidate(network=neuro.files.dumps(module.network(gn))) for gn in genomes]
        cols = [_columns_of_genome(module, gn) for gn in genomes]
        return cands, cols, [{"parent": p} for p in parents]

    def heldout(self, ctrl: neuro.Controller) -> pd.DataFrame:
        """The best network and the paper's on the evaluation seeds (held out)."""
        setup = self.setup
        nets = {"evolved": neuro.files.dumps(ctrl), "paper": neuro.files.dumps(paper_network())}
        jobs = []
        for name, text in nets.items():
            for k, (angle, index) in enumerate(heldout_trials(setup)):
                jobs.append((name, k, _spec(setup, index, angle, None, network=text)))
        rows = run_trials(setup, jobs, self.engine, self.workers, self.batch_size, self.bar)
        held = pd.DataFrame(
            [{"network": name, "held_out_angle": _unseen(setup, a)} | rows[(name, k)]
             for name in nets for k, (a, _) in enumerate(heldout_trials(setup))]
        )  # fmt: skip
        if self.folder is not None:
            meta = self.meta | {"heldout": setup.heldout, "generations": setup.generations}
            _write_parquet(held, self.folder / HELDOUT_TABLE, meta)
        return held


def _ask(es) -> list[np.ndarray]:
    return [np.asarray(x, dtype=float) for x in es.ask()]


def best_individual(df: pd.DataFrame, setup: Setup) -> pd.Series:
    """The fittest individual of the last generation (ties: the lower individual number)."""
    last = df[df["generation"] == df["generation"].max()]
    return last.sort_values(["fitness", "individual"], ascending=[False, True]).iloc[0]


def network_of(setup: Setup, row: Mapping[str, Any]) -> neuro.Controller:
    """The network of a table row."""
    if setup.structure:
        return Module(setup).network(Genome.from_json(str(row["genome"])))
    c = candidate(setup, np.array([float(row[p.name]) for p in setup.parameters]))
    ctrl = paper_network()
    ctrl.edit(weights=dict(c.weights), biases=dict(c.biases))
    return ctrl
