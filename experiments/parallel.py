"""Run independent trials over local cores, with results in trial order.

Each trial is a picklable spec handed to a module-level function; its random seed is part of
the spec (:func:`robot.metrics.trial_seed` of its condition and index), never drawn from shared
state, so the results are identical for any number of jobs. ``jobs=1`` runs in this process (no
pool, easy to debug and profile).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import TypeVar

from tqdm.auto import tqdm

S = TypeVar("S")
R = TypeVar("R")


def default_jobs() -> int:
    """Cores available to this process."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def run_trials(
    fn: Callable[[S], R],
    specs: Sequence[S],
    jobs: int = 1,
    progress: bool = True,
    desc: str = "trials",
) -> list[R]:
    """``[fn(s) for s in specs]``, over ``jobs`` worker processes, in the order of ``specs``.

    Workers are forked where the platform allows (fast start, and scripts need no
    ``if __name__ == "__main__"`` guard); the pool is created before the progress bar so that
    no thread of ours exists at the fork. Elsewhere they are spawned. ``fn`` must be a
    module-level function.
    """
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    specs = list(specs)
    bar = {"total": len(specs), "desc": desc, "disable": not progress, "leave": False}
    if jobs == 1 or len(specs) <= 1:
        results = []
        with tqdm(unit="trial", **bar) as shown:
            for spec in specs:
                results.append(fn(spec))
                shown.update()
        return results
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    with ProcessPoolExecutor(max_workers=min(jobs, len(specs)), mp_context=ctx) as pool:
        futures = [pool.submit(fn, spec) for spec in specs]
        with tqdm(unit="trial", **bar) as shown:
            results = []
            for future in futures:
                results.append(future.result())
                shown.update()
        return results
