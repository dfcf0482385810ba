"""The engines that run a sweep's trials in batches: ``local`` (one batch after another in this
process, the physics in threads) and ``ray`` (batches as tasks of a Ray cluster, retried when a
worker dies, refused when a worker runs other code). Each batch's rows go back to the caller
in their order; where they are written is the caller's business."""

from __future__ import annotations

import contextlib
import math
import os
import re
import socket
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from experiments.sweep.condition import Condition
from experiments.sweep.grid import Grid
from experiments.sweep.runners import experiments_available
from experiments.sweep.store import code_fingerprint
from experiments.sweep.syntax import SweepError, arg
from robot import batch

ENGINES = ("local", "ray")
LOCAL_BATCH = 256
"""Trials per batch of the local engine: larger batches keep the threads busier, smaller ones
lose less to an interruption (a batch is written when it ends)."""
RAY_BATCH = (4, 128)
"""Least and most trials per Ray task (a sweep aims at four tasks per worker)."""
RAY_RETRIES = 3
"""Times a Ray task is retried when its worker process dies."""
CRASH_ENV = "TRISPHERE_SWEEP_CRASH_ONCE"
"""Fault injection for the tests: a Ray worker that sees this variable (a file path) and no
such file creates it and dies, so its task must be retried."""


class SweepFailed(RuntimeError):
    """A sweep stopped part-way (a Ray task failed after its retries); what finished is on disk
    and ``resume`` continues from there."""


@dataclass(frozen=True)
class _Task:
    """One batch: trials of one model, as (condition id, index, spec)."""

    trials: tuple[tuple[str, int, Any], ...]


def _plan(grid: Grid, todo: Sequence[tuple[Condition, int]], size: int) -> list[_Task]:
    runner = grid.runner
    return plan_tasks(runner, [(c.id, i, runner.spec(c, i, grid.network)) for c, i in todo], size)


def plan_tasks(runner: Any, trials: Sequence[tuple[Any, int, Any]], size: int) -> list[_Task]:
    """``(key, index, spec)`` trials in batches of at most ``size`` trials that share a model
    (``runner.group``), in the order given within each batch. The results do not depend on
    ``size``; :func:`batch_size_for` picks one."""
    groups: dict[Any, list[tuple[Any, int, Any]]] = {}
    for item in trials:
        groups.setdefault(runner.group(item[2]), []).append(item)
    tasks = []
    for members in groups.values():
        for lo in range(0, len(members), size):
            tasks.append(_Task(tuple(members[lo : lo + size])))
    return tasks


def batch_size_for(engine: str, trials: int, workers: int | None, size: int | None = None) -> int:
    """Trials per batch: ``size`` if given; local: :data:`LOCAL_BATCH`; Ray: about four tasks
    per worker, within :data:`RAY_BATCH`."""
    if size:
        return size
    if engine == "local":
        return LOCAL_BATCH
    share = math.ceil(trials / (4 * (workers or batch.default_threads())))
    return min(max(share, RAY_BATCH[0]), RAY_BATCH[1])


def run_tasks(
    experiment: str,
    tasks: Sequence[_Task],
    engine: str,
    workers: int | None,
    on_rows: Callable[[_Task, list[dict[str, Any]]], None],
    bar: Any,
) -> None:
    """Run ``tasks`` on ``engine`` (Ray joined already, :func:`ray_session`): each batch's
    rows, in its order, go to ``on_rows(task, rows)`` when it finishes; ``bar.update(k)``
    counts trials. Local batches run in order, Ray's as they return."""
    runner = experiments_available()[experiment]
    if engine == "local":
        _run_local(runner, tasks, workers, on_rows, bar)
    else:
        _run_ray(experiment, tasks, workers, on_rows, bar)


@contextlib.contextmanager
def ray_session(engine: str, address: str | None, workers: int | None, needed: bool = True):
    """Join the Ray cluster (or start a local one) for the block when ``engine`` is ray and
    there is work (``needed``); a cluster started here is shut down at the end."""
    started = engine == "ray" and needed and _ray_connect(address, workers)
    try:
        yield
    finally:
        if started:
            _ray().shutdown()


def run_task(experiment: str, specs: Sequence[Any], threads: int | None = None):
    """Run one batch (in any process): its rows, in order, and this process's
    :func:`code_fingerprint`. Module-level so that Ray workers can import it."""
    path = os.environ.get(CRASH_ENV)
    if path and not os.path.exists(path):
        Path(path).write_text(str(os.getpid()))
        os._exit(17)  # a worker dying mid-task, for the retry test
    rows = experiments_available()[experiment].run(specs, threads=threads)
    return rows, code_fingerprint()


def _run_local(runner, tasks, workers, on_rows, bar) -> None:
    for task in tasks:
        rows = runner.run([s for _, _, s in task.trials], threads=workers, on_done=bar.update)
        on_rows(task, rows)


def check_address(address: str, timeout: float = 5.0) -> None:
    """Refuse a Ray address that does not answer: ``host:port`` (or ``ray://host:port``) must
    accept a TCP connection within ``timeout`` s; ``auto`` is left to Ray."""
    if address == "auto":
        return
    m = re.fullmatch(r"(?:ray://)?\[?([^\]\s]+?)\]?:(\d{1,5})", address.strip())
    if not m:
        raise SweepError(
            f"{arg('address', address)}: expected HOST:PORT (e.g. 10.0.0.5:6379) or auto"
        )
    host, port = m.group(1), int(m.group(2))
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError as exc:
        reason = exc.strerror or str(exc) or type(exc).__name__
        raise SweepError(f"cannot reach a Ray cluster at {address}: {reason}") from None
    _probe_ray(address)


RAY_JOIN_TIMEOUT_S = 45.0
"""How long a Ray cluster may take to accept the sweep's driver. ``ray.init`` itself retries
for minutes when something that is not Ray answers at the address; the probe gives up here."""


def _probe_ray(address: str) -> None:
    """Join the cluster at ``address`` from a short-lived process, within
    :data:`RAY_JOIN_TIMEOUT_S`: a wrong address fails here, in bounded time, with one line."""
    import subprocess
    import sys

    code = (
        "import sys, ray\n"
        "ray.init(address=sys.argv[1], include_dashboard=False, log_to_driver=False,"
        " configure_logging=False)\n"
        "ray.shutdown()\n"
    )
    try:
        done = subprocess.run(
            [sys.executable, "-c", code, address], capture_output=True, text=True,
            timeout=RAY_JOIN_TIMEOUT_S,
        )  # fmt: skip
    except subprocess.TimeoutExpired:
        raise SweepError(
            f"cannot join the Ray cluster at {address}: no Ray answered within "
            f"{RAY_JOIN_TIMEOUT_S:g} s (is it the head's GCS port, 6379 by default?)"
        ) from None
    if done.returncode != 0:
        lines = [ln for ln in done.stderr.strip().splitlines() if ln.strip()]
        reason = lines[-1].strip()[:200] if lines else f"exit status {done.returncode}"
        raise SweepError(f"cannot join the Ray cluster at {address}: {reason}")


def _ray():
    try:
        import ray
    except ImportError:
        raise SweepError(
            f"{arg('engine', 'ray')} needs Ray: pip install 'trisphere-lab[ray]' (or "
            "'ray[default]>=2.9')"
        ) from None
    return ray


@contextlib.contextmanager
def _stderr_silenced():
    """File descriptor 2 goes nowhere within the block: Ray's C++ client writes a warning a
    second straight to it while it looks for a cluster, which would bury the one line a
    failure gets."""
    import sys

    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        sys.stderr.flush()
        os.dup2(saved, 2)
        os.close(saved)


def _ray_connect(address: str | None, workers: int | None) -> bool:
    """Join the cluster at ``address`` (or start a local one) unless Ray is running in this
    process already; True if this call started it (the sweep shuts it down at the end)."""
    ray = _ray()
    if ray.is_initialized():
        return False
    kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                          "configure_logging": False}  # fmt: skip
    if address:
        kw["address"] = address
    else:
        kw["num_cpus"] = workers or batch.default_threads()
    try:
        with _stderr_silenced():
            ray.init(**kw)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        where = f"join the Ray cluster at {address}" if address else "start a local Ray"
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise SweepError(f"cannot {where}: {first}") from None
    return True


def _run_ray(experiment, tasks, workers, on_rows, bar) -> None:
    ray = _ray()
    pending: dict[Any, _Task] = {}
    try:
        remote = ray.remote(num_cpus=1, max_retries=RAY_RETRIES)(run_task)
        mine = code_fingerprint()
        limit = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        queue = list(tasks)
        while queue or pending:
            while queue and len(pending) < 2 * limit:
                task = queue.pop(0)
                ref = remote.remote(experiment, [s for _, _, s in task.trials], 1)
                pending[ref] = task
            done, _ = ray.wait(list(pending), num_returns=1)
            task = pending.pop(done[0])
            try:
                rows, theirs = ray.get(done[0])
            except ray.exceptions.RayError as exc:
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
                raise SweepFailed(
                    f"a Ray task failed after {RAY_RETRIES} retries ({type(exc).__name__}: "
                    f"{first[:200]}); the finished batches are saved, --resume continues"
                ) from exc
            if theirs != mine:
                raise SweepError(
                    f"a Ray worker runs other code (fingerprint {theirs}, here {mine}): install "
                    "the same trisphere-lab on every node"
                )
            on_rows(task, rows)
            bar.update(len(task.trials))
    finally:
        for ref in pending:  # a failure stops the sweep: what is still queued is dropped
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)
