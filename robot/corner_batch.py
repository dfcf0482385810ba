"""The corner experiment on the batch engine: :func:`corner_trials` is
:func:`robot.measure.corner_trial` for many trials (:class:`CornerSpec` each), with the same
start, seed, stop rule and measures (``robot.measure``'s functions, not copies of them),
returning the same :class:`~robot.measure.CornerTrial` rows; it splits large sets into batches
of one model each (:func:`run_corner_batches`). ``tests/robot/test_batch.py`` checks them
against the one-by-one runs.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

import neuro
from robot import measure, metrics
from robot.arenas import ArenaConfig
from robot.batch import (
    MAX_BATCH,
    TURNS,
    Batch,
    Finished,
    ModelKey,
    batch_limit,
    compiled,
    default_threads,
)
from robot.model import RobotParams


@dataclass(frozen=True)
class CornerSpec:
    """One corner trial (:func:`robot.measure.corner_trial`), with the controller's weights,
    biases or whole network changed if asked, and the robot's mechanics.

    ``network`` is the TOML text of a network file (:func:`neuro.files.loads`); without it the
    controller is ``neuro.make_controller(kind, without=...)``. ``weights`` and ``biases``
    (``((source, target), weight)`` and ``(neuron, bias)`` pairs) are applied on top. The seed
    is ``trial_seed(corner_condition(kind, angle, without), index)`` as in ``corner_trial``
    (for a network file: its kind and its modules removed), so the starts and the IR noise of
    a trial are the same whatever the weights: trial ``i`` of every weight setting starts in
    the same place (common random numbers)."""

    kind: str = "network"
    angle: float = measure.CORNER_ANGLE
    index: int = 0
    wheels: str = "friction"
    mechanics: str = "lab"
    seconds: float = measure.TRIAL_SECONDS
    without: tuple[str, ...] = ()
    weights: tuple[tuple[tuple[str, str], float], ...] = ()
    biases: tuple[tuple[str, float], ...] = ()
    network: str | None = None
    options: tuple[tuple[str, float], ...] = ()
    stage: str | None = None
    params: RobotParams | None = None  # the robot's constants (None: RobotParams())

    def controller(self) -> Any:
        """A fresh controller of this trial (:func:`robot.measure.trial_controller`)."""
        return measure.trial_controller(
            self.kind,
            options=self.options,
            without=self.without,
            weights=self.weights,
            biases=self.biases,
            network=self.network,
        )

    @property
    def condition(self) -> str:
        """The label of the seed (:func:`robot.measure.corner_condition`)."""
        removed = tuple(sorted(self.without))
        if self.stage is None:
            return measure.corner_condition(self.kind, self.angle, removed)
        return measure.corner_condition(self.kind, self.angle, removed, self.stage)

    @property
    def seed(self) -> int:
        return metrics.trial_seed(self.condition, self.index)

    @property
    def steps(self) -> int:
        return max(1, round(self.seconds * neuro.CONTROL_HZ))

    @property
    def model_key(self) -> ModelKey:
        return ModelKey(
            arena="corner",
            wheels=self.wheels,
            mechanics=self.mechanics,
            arena_config=ArenaConfig(corner_angle_deg=float(self.angle)),
            params=self.params,
        )


def corner_spec(spec: CornerSpec | Mapping[str, Any]) -> CornerSpec:
    """``spec`` as a :class:`CornerSpec` (a mapping of its fields is accepted), checked."""
    if not isinstance(spec, CornerSpec):
        spec = CornerSpec(**dict(spec))
    if not spec.seconds > 0:
        raise ValueError(f"seconds must be > 0, got {spec.seconds!r}")
    if not 0.0 < spec.angle < 180.0:
        raise ValueError(f"corner angle must be in (0, 180) deg, got {spec.angle!r}")
    return spec


def corner_trials(
    specs: Iterable[CornerSpec | Mapping[str, Any]],
    threads: int | None = None,
    batch_size: int | None = None,
    keep_columns: bool = False,
    on_done: Callable[[int], None] | None = None,
) -> list[measure.CornerTrial]:
    """Many :func:`robot.measure.corner_trial` s, batched: the same trials, the same results.

    Trials of one model (wheels, mechanics, angle) run in batches of at most ``batch_size``
    (default: as many as :func:`batch_limit` allows, at most :data:`MAX_BATCH`) with
    ``threads`` physics threads. Returns one :class:`~robot.measure.CornerTrial` per spec, in
    the order given; ``keep_columns`` attaches the recorded :data:`COLUMNS` as its ``trace``
    (a dict of arrays, which :func:`~robot.metrics.corner_measures` also reads).
    ``on_done(k)`` is called whenever ``k`` trials finish.

    Raises:
        robot.SimulationDiverged: a trial's physics diverged (as ``corner_trial`` raises);
            :func:`run_corner_batch` returns such trials instead.
    """
    from robot.simulation import SimulationDiverged

    results = run_corner_batches(specs, threads, batch_size, keep_columns, on_done)
    for spec, _, error in results:
        if error is not None:
            raise SimulationDiverged(f"corner trial {spec}: {error}")
    return [trial for _, trial, _ in results]


def run_corner_batches(
    specs: Iterable[CornerSpec | Mapping[str, Any]],
    threads: int | None = None,
    batch_size: int | None = None,
    keep_columns: bool = False,
    on_done: Callable[[int], None] | None = None,
) -> list[tuple[CornerSpec, measure.CornerTrial, str | None]]:
    """As :func:`corner_trials`, but a diverged trial does not stop the others: each result
    is ``(spec, trial, error)``, with ``error`` the divergence message (and the trial's
    measures taken up to it) or ``None``."""
    todo = [corner_spec(s) for s in specs]
    groups: dict[tuple[ModelKey, int], list[int]] = {}
    for i, s in enumerate(todo):
        groups.setdefault((s.model_key, s.steps), []).append(i)
    out: list[Any] = [None] * len(todo)
    for (_, steps), members in groups.items():
        size = min(batch_limit(steps), batch_size or MAX_BATCH)
        for lo in range(0, len(members), size):
            chunk = members[lo : lo + size]
            done = run_corner_batch(
                [todo[i] for i in chunk], threads, keep_columns, on_done=on_done
            )
            for i, result in zip(chunk, done, strict=True):
                out[i] = result
    return out


def run_corner_batch(
    specs: Sequence[CornerSpec],
    threads: int | None = None,
    keep_columns: bool = False,
    each_step: Callable[[Batch], None] | None = None,
    on_done: Callable[[int], None] | None = None,
) -> list[tuple[CornerSpec, measure.CornerTrial, str | None]]:
    """One batch of corner trials of one model and one length (see :func:`run_corner_batches`).
    With :data:`TURNS` = 2, several threads and at least four trials per thread it runs as two
    batches in turn: one batch's physics runs in the threads while the other's controllers,
    mapping and measures run, and queues behind it, so that no thread waits at the end of a
    period.
    ``each_step(batch)`` runs after each batch's control period, before its finished trials
    leave (the other batch's physics may be running then); ``on_done(k)`` whenever ``k``
    trials finish."""
    specs = [corner_spec(s) for s in specs]
    if not specs:
        return []
    keys = {(s.model_key, s.steps) for s in specs}
    if len(keys) != 1:
        raise ValueError("a corner batch needs trials of one model (wheels, mechanics, angle) "
                         "and one length")  # fmt: skip
    steps = specs[0].steps
    model = compiled(specs[0].model_key)
    seeds = [s.seed for s in specs]
    starts = [measure.corner_start(s.angle, seed) for s, seed in zip(specs, seeds, strict=True)]
    start_distance = np.array([st.distance for st in starts])
    threads = max(1, int(threads or default_threads()))
    # Two halves in turn keep the threads busy: one half's physics runs while the other's
    # controllers and measures are computed (and queues behind it, so no thread waits).
    parts = TURNS if threads > 1 and len(specs) >= 4 * threads else 1
    bounds = np.linspace(0, len(specs), parts + 1).round().astype(int).tolist()
    batches = []
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        b = Batch(
            model,
            [s.controller() for s in specs[lo:hi]],
            [st.pose for st in starts[lo:hi]],
            seeds[lo:hi],
            max_steps=steps,
            ir_drives_inputs=True,
            threads=threads,
        )
        batches.append((b, lo))
    finished: list[Finished] = []
    running = {}
    for b, _ in batches:
        b.prepare()
        running[id(b)] = b.launch()
    live = list(batches)
    while live:
        for item in list(live):
            b, lo = item
            b.complete(running.pop(id(b)))
            if each_step is not None:
                each_step(b)
            done = metrics.escaped(b.distance(), start_distance[lo + b.trial])
            done |= np.array([e is not None for e in b.error], dtype=bool)
            if b.steps >= steps:
                done[:] = True
            gone = b.retire(done)
            for f in gone:
                f.trial += lo
            if gone:
                finished += gone
                if on_done is not None:
                    on_done(len(gone))
            if b.n:
                b.prepare()
                running[id(b)] = b.launch()
            else:
                live.remove(item)
    finished.sort(key=lambda f: f.trial)
    return _corner_results(finished, specs, seeds, starts, keep_columns)


def _corner_results(
    finished: Sequence[Finished],
    specs: Sequence[CornerSpec],
    seeds: Sequence[int],
    starts: Sequence[measure.CornerStart],
    keep_columns: bool,
) -> list[tuple[CornerSpec, measure.CornerTrial, str | None]]:
    """Each finished trial as the :class:`~robot.measure.CornerTrial` ``corner_trial`` gives."""
    out = []
    fields = {f.name for f in dataclasses.fields(measure.CornerTrial)}
    for f, spec, seed, start in zip(finished, specs, seeds, starts, strict=True):
        extra: dict[str, Any] = {
            "options": tuple(sorted((str(k), float(v)) for k, v in spec.options)),
            "stage": spec.stage,
            "mechanics": spec.mechanics,
        }
        trial = measure.CornerTrial(
            kind=spec.kind,
            without=tuple(sorted(spec.without)),
            angle_deg=float(spec.angle),
            index=spec.index,
            seed=seed,
            wheels=spec.wheels,
            start=start,
            measures=metrics.corner_measures(f.columns, start.distance),
            trace=_columns(f) if keep_columns else None,
            # The fields this robot.measure's CornerTrial has (options, stage, mechanics).
            **{k: v for k, v in extra.items() if k in fields},
        )
        out.append((spec, trial, f.error))
    return out


def _columns(f: Finished) -> dict[str, np.ndarray]:
    cols = dict(f.columns)
    cols["qpos_final"] = f.qpos
    cols["qvel_final"] = f.qvel
    return cols
