"""The evolution's throughput, for ``trisphere bench``."""

from __future__ import annotations

import math
import os
import time
from typing import Any

from experiments.evolve.fitness import _spec, candidate, components, fitness_of
from experiments.evolve.parameters import make_setup
from experiments.evolve.search import _ask, _cma
from robot import batch, corner_batch, measure


def bench(
    generations: int = 2,
    population: int = 8,
    trials: int = 9,
    seconds: float = 20.0,
    threads: int | None = None,
) -> dict[str, float]:
    """The evolution's throughput (``trisphere bench --json``'s ``"evolve"``): a small
    CMA-ES corner evolution whose generations run as the local engine runs them (one batch per
    angle, :func:`robot.corner_batch.run_corner_batch`), with bare ``mj_step`` timed from states of
    its own trials in the same threads at the same moments (``robot.bench``'s sampler; that
    time is left out). ``evaluations_per_s``: individuals evaluated per wall-clock second,
    CMA-ES included; ``parallel_ratio``: the evolution's physics steps per second over bare
    ``mj_step``'s in as many threads. The default is two generations of ``trisphere run
    evolve`` (8 candidates x 9 trials, 24 trials per corner angle in a batch); measured 0.87
    at a load average of 4 on two cores, 0.68 at a load of 11 (smaller batches cost more:
    0.40 at 6 x 3 trials)."""
    from robot import bench as robot_bench

    setup = make_setup("corner", generations=generations, population=population,
                       trials=trials, seconds=seconds, heldout=0)  # fmt: skip
    cores = threads or batch.default_threads()
    es = _cma(setup)
    got = {"steps": 0, "skip": 0.0, "par_steps": 0, "par_wall": 0.0}
    load = os.getloadavg()[0]
    start = time.perf_counter()
    for g in range(generations):
        xs = _ask(es)
        cands = [candidate(setup, x) for x in xs]
        groups: dict[float, list[tuple[int, Any]]] = {}
        for i, c in enumerate(cands):
            for k in range(setup.trials):
                spec = _spec(setup, setup.index(g, k), setup.angle(k), measure.EVOLUTION,
                             c.weights, c.biases)  # fmt: skip
                groups.setdefault(setup.angle(k), []).append((i, spec))
        rows: dict[int, list[dict[str, Any]]] = {i: [] for i in range(len(cands))}
        for members in groups.values():
            specs = [s for _, s in members]
            model = batch.compiled(specs[0].model_key).model
            every = max(1, len(specs) * specs[0].steps * 4 * cores // robot_bench.BARE_SAMPLES)
            sampler = robot_bench._BareSampler(model, cores, every)
            done = corner_batch.run_corner_batch(specs, threads=cores, each_step=sampler.sample)
            for (i, _), (_, trial, _) in zip(members, done, strict=True):
                rows[i].append(trial.row())
            got["steps"] += sampler.got["steps"]
            got["skip"] += sampler.got["skip_wall"]
            got["par_steps"] += sampler.got["par_steps"]
            got["par_wall"] += sampler.got["par_wall"]
        es.tell(xs, [-fitness_of(setup, components(setup, rows[i])) for i in range(len(xs))])
    wall = time.perf_counter() - start - got["skip"]
    parallel = got["par_steps"] / got["par_wall"] if got["par_wall"] else math.nan
    return {
        "evaluations": generations * population,
        "trials_per_evaluation": trials,
        "seconds_per_trial": seconds,
        "cores": cores,
        "wall_s": wall,
        "evaluations_per_s": generations * population / wall,
        "steps_per_s": got["steps"] / wall,
        "parallel_bare_steps_per_s": parallel,
        "parallel_ratio": got["steps"] / wall / parallel,
        "load_average": load,
    }
