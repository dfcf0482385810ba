"""Headless experiments that reproduce the paper's figures and test its claims.

Each experiment returns its results as data: tidy tables (pandas DataFrames), recorded traces
(the rows of :class:`robot.Trace` plus a ``segment`` column), figures
(:class:`matplotlib.figure.Figure`, built without pyplot, so importing or running an experiment
never touches the matplotlib backend) and a markdown summary with the measured numbers next to
what the paper states. :func:`write` puts them on disk (``trisphere run`` calls both):

========== ==================================================================================
fig3       the input schedule of Fig. 3: CPG frequency, M3/M5 phase per sidestep direction,
           wheel signal levels and displacement per segment
fig4a      transformation from dormant: leg angles and body height over time
fig4b      obstacle avoidance in a corner: trajectory, IR readings, H1/H2 (network and the two
           controllers without memory)
fig4c      sidestepping to the right: trajectory and leg signals, the lab's and the paper's
           mechanics side by side
corner     many seeded corner trials at 45, 60, 90, 120 and 150 deg on both wheel models, the
           network against the network without MRC memory and the best member of a
           Braitenberg family (tuned on seeds of its own): success rate, one-turn escapes, time
           to escape, turning episodes, total turning angle, wall contacts, with 95 % intervals
           and one-sided Fisher exact tests of the claim
avoidance  a minute of autonomous runs in the walled obstacles arena, the same three
           controllers: contacts per minute (walls, obstacles), area covered, time stuck
ablation   each module removed in turn; which of five behaviours survive
memory     one-turn escapes at 90 deg over a grid of the MRC's self and cross weights (a
           ``trisphere sweep``), the paper's weights marked
evolve     CMA-ES evolves the MRC's recurrent weights and biases for corner escape from zeroed
           and from random weights (``trisphere evolve``); the best networks against the
           paper's and the best memoryless baseline on held-out seeds and angles
all        all of the above, into one ``results.md``
========== ==================================================================================

Example:
    >>> import experiments
    >>> result = experiments.run("corner", trials=20)            # doctest: +SKIP
    >>> result.tables["corner_summary"].query("metric == 'escaped'")  # doctest: +SKIP
    >>> result.figures["corner_trajectories"]                     # doctest: +SKIP
    >>> experiments.write(result, "out")                          # doctest: +SKIP
    PosixPath('out/summary.md')
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd
from matplotlib.figure import Figure

import robot
from experiments import (
    ablation,
    avoidance,
    corner,
    damage_recovery,
    evolution,
    fig3,
    fig4,
    memory,
    network_file,
)
from experiments.evolve import evolve
from experiments.parallel import default_jobs
from experiments.report import Section, table, write_section_files, write_text
from experiments.rerun import trial
from experiments.schedule import (
    SECONDS_SCALE_RANGE,
    check_seconds_scale,
    check_trials,
    check_wheels,
)
from experiments.sweep import sweep

EXPERIMENTS: tuple[str, ...] = (
    "fig3",
    "fig4a",
    "fig4b",
    "fig4c",
    "corner",
    "avoidance",
    "ablation",
    "memory",
    "damage",
    "evolve",
    "all",
)
MECHANICS = tuple(robot.MECHANICS)
"""``lab`` (default) and ``paper``: the mechanics every experiment's robot is built with (Fig. 4c
always shows both)."""
WHEELS = tuple(robot.WHEEL_MODELS)
"""Wheel models: ``corner`` and ``avoidance`` run each one asked for (default both); the other
experiments run on the first (default friction)."""

SUMMARY = "summary.md"
"""File name of the summary of a single experiment."""
RESULTS = "results.md"
"""File name of the summary written for ``all`` (``docs/results.md`` in the repository)."""


@dataclass
class Result:
    """What :func:`run` measured: one :class:`~experiments.report.Section` per experiment
    (one, or seven for ``"all"``) and the markdown summary of them all.

    ``tables``, ``traces`` and ``figures`` gather every section's by name; ``numbers`` is the
    section's numbers for one experiment, and for ``"all"`` every section's with its name as a
    prefix (``"corner/network/90/escaped"``).
    """

    name: str
    sections: list[Section]
    markdown: str
    options: dict[str, Any] = field(default_factory=dict)

    def _gather(self, attr: str) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for s in self.sections:
            out |= getattr(s, attr)
        return out

    @property
    def tables(self) -> dict[str, pd.DataFrame]:
        return self._gather("tables")

    @property
    def traces(self) -> dict[str, pd.DataFrame]:
        return self._gather("traces")

    @property
    def figures(self) -> dict[str, Figure]:
        return self._gather("figures")

    @property
    def numbers(self) -> dict[str, Any]:
        if len(self.sections) == 1:
            return dict(self.sections[0].numbers)
        return {f"{s.name}/{k}": v for s in self.sections for k, v in s.numbers.items()}

    @property
    def seconds(self) -> float:
        """Wall-clock seconds of all sections."""
        return sum(s.seconds for s in self.sections)


def _runners(
    jobs: int,
    trials: int | None,
    seconds_scale: float,
    progress: bool,
    angles: Sequence[float],
    wheels: tuple[str, ...] | None,
    mechanics: str,
    tuning_trials: int | None,
    done: dict[str, Section] | None = None,
) -> dict[str, Callable[[], Section]]:
    """The experiments by name; ``done`` holds the sections that have run (``evolve`` draws
    the memory sweep's cells when ``memory`` ran before it)."""
    done = {} if done is None else done
    one = "friction" if wheels is None else wheels[0]
    both = WHEELS if wheels is None else wheels
    return {
        "fig3": lambda: fig3.run(seconds_scale, progress, wheels=one, mechanics=mechanics),
        "fig4a": lambda: fig4.run_a(seconds_scale, wheels=one, mechanics=mechanics),
        "fig4b": lambda: fig4.run_b(seconds_scale, wheels=one, mechanics=mechanics),
        "fig4c": lambda: fig4.run_c(seconds_scale, wheels=one, mechanics=mechanics),
        "corner": lambda: corner.run(
            trials,
            jobs,
            seconds_scale,
            progress,
            angles,
            wheels=both,
            tuning_trials=tuning_trials,
            mechanics=mechanics,
        ),
        "avoidance": lambda: avoidance.run(
            trials,
            jobs,
            seconds_scale,
            progress,
            wheels=both,
            tuning_trials=tuning_trials,
            mechanics=mechanics,
        ),
        "ablation": lambda: ablation.run(
            trials, jobs, seconds_scale, progress, wheels=one, mechanics=mechanics
        ),
        "memory": lambda: memory.run(
            trials, jobs, seconds_scale, progress, wheels=one, mechanics=mechanics
        ),
        "damage": lambda: damage_recovery.run(trials, seconds_scale, progress, mechanics=mechanics),
        "evolve": lambda: evolution.run(
            trials,
            jobs,
            seconds_scale,
            progress,
            wheels=one,
            mechanics=mechanics,
            tuning_trials=tuning_trials,
            memory=done["memory"].tables["memory_sweep"] if "memory" in done else None,
        ),
    }


def check_mechanics(mechanics: str) -> str:
    if mechanics not in MECHANICS:
        raise ValueError(f"unknown mechanics {mechanics!r}; choose from {', '.join(MECHANICS)}")
    return mechanics


def run(
    name: str,
    trials: int | None = None,
    jobs: int = 1,
    seconds_scale: float = 1.0,
    progress: bool = True,
    angles: Sequence[float] = corner.ANGLES,
    wheels: Sequence[str] | str | None = None,
    mechanics: str = "lab",
    tuning_trials: int | None = None,
    network: Any = None,
) -> Result:
    """Run experiment ``name`` headless and return its results (nothing is written).

    Args:
        name: one of :data:`EXPERIMENTS`.
        trials: trials per condition (``corner``: evaluation trials, default 20; ``avoidance``:
            runs, default 6; ``ablation``: corner trials per condition, default 20; ``memory``:
            trials per cell, default 10; ``evolve``: fitness trials per candidate and held-out
            trials per angle, default 9 and 10); ``None`` for the defaults.
        jobs: worker processes for the trials of ``corner``, ``avoidance`` and ``ablation``
            (physics threads for ``memory``); the results do not depend on it (each trial is
            seeded from its condition and index).
        seconds_scale: multiplies every simulated duration (for quick runs and tests), within
            :data:`SECONDS_SCALE_RANGE` (0.01..100).
        progress: show progress bars.
        angles: corner angles (deg) of the ``corner`` experiment.
        wheels: wheel models (see :data:`WHEELS`); ``None``: both for ``corner`` and
            ``avoidance``, friction for the others.
        mechanics: ``"lab"`` or ``"paper"`` (see :data:`MECHANICS`).
        tuning_trials: tuning trials of the Braitenberg family per member (``corner``: per
            angle and wheel model, default 2; ``avoidance``: per wheel model, default 2).
        network: a network run wherever the experiment runs the paper's network: a
            ``neuro.Controller``, a path to a network file or its TOML text
            (``neuro.as_controller``); the baselines stay the paper's
            (:mod:`experiments.network_file`; not for ``ablation`` and ``all``).

    Raises:
        ValueError: unknown experiment name or invalid argument, before anything runs.
    """
    _check_counts(name, jobs, trials, tuning_trials)
    seconds_scale = check_seconds_scale(seconds_scale)
    angles = _check_angles(angles)
    wheels = None if wheels is None else check_wheels(wheels)
    mechanics = check_mechanics(mechanics)
    network = network_file.as_text(network, "network")
    network_file.check(name, network, jobs)
    done: dict[str, Section] = {}
    runners = _runners(
        jobs, trials, seconds_scale, progress, angles, wheels, mechanics, tuning_trials, done
    )
    names = list(runners) if name == "all" else [name]
    sections = []
    for n in names:
        if progress and name == "all":
            print(f"[{n}]", flush=True)
        start = time.perf_counter()
        with network_file.network_file(network):
            section = runners[n]()
        section.seconds = time.perf_counter() - start
        sections.append(section)
        done[n] = section
    options = {
        "jobs": jobs,
        "trials": trials,
        "seconds_scale": seconds_scale,
        "angles": angles,
        "wheels": wheels,
        "mechanics": mechanics,
        "tuning_trials": tuning_trials,
    }
    markdown = render(
        name,
        sections,
        jobs=jobs,
        trials=trials,
        seconds_scale=seconds_scale,
        angles=angles,
        wheels=wheels,
        mechanics=mechanics,
        tuning_trials=tuning_trials,
    )
    if network is not None:
        markdown += network_file.note(network)
    return Result(name, sections, markdown, options)


def _check_counts(name: str, jobs: int, trials: int | None, tuning_trials: int | None) -> None:
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; choose from {', '.join(EXPERIMENTS)}")
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    check_trials(trials, 1)  # None: each experiment's default
    check_trials(tuning_trials, 1, "tuning trials")


def _check_angles(angles: Sequence[float]) -> tuple[float, ...]:
    out = tuple(float(a) for a in angles)
    if not out:
        raise ValueError("angles must name at least one corner angle")
    for a in out:
        if not 0.0 < a < 180.0:
            raise ValueError(f"corner angles must be in (0, 180) deg, got {a:g}")
    return out


def summary_path(name: str, out: str | os.PathLike[str]) -> Path:
    """Where :func:`write` puts the summary of experiment ``name`` in folder ``out``."""
    return Path(out) / (RESULTS if name == "all" else SUMMARY)


def check_out(name: str, out: str | os.PathLike[str], force: bool = False) -> None:
    """Refuse (FileExistsError, one sentence) a folder that holds a summary already, unless
    ``force``: a run never replaces results the user has not asked it to."""
    path = summary_path(name, out)
    if path.exists() and not force:
        raise FileExistsError(f"{path} exists; give --force to replace it, or choose another --out")


def write(result: Result, out: str | os.PathLike[str], force: bool = False) -> Path:
    """Write ``result`` into folder ``out`` (created if missing): figures as
    ``figures/*.png`` and ``.svg``, tables as ``tables/*.csv``, traces as ``traces/*.csv`` and
    the summary as ``summary.md`` (``results.md`` for ``all``), whose links point at them.
    A summary there already is replaced only with ``force`` (:func:`check_out`); the new one
    takes its name in one rename. Returns the summary's path."""
    check_out(result.name, out, force)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for section in result.sections:
        write_section_files(section, out)
    return write_text(summary_path(result.name, out), result.markdown)


def render(
    name: str,
    sections: list[Section],
    jobs: int = 1,
    trials: int | None = None,
    seconds_scale: float = 1.0,
    angles: Sequence[float] = corner.ANGLES,
    wheels: Sequence[str] | None = None,
    mechanics: str = "lab",
    tuning_trials: int | None = None,
) -> str:
    """The markdown summary of ``sections``."""
    command = (
        f"`trisphere run {name}"
        + (f" --jobs {jobs}" if jobs != 1 else "")
        + (f" --trials {trials}" if trials is not None else "")
        + (f" --tuning-trials {tuning_trials}" if tuning_trials is not None else "")
        + (f" --seconds-scale {seconds_scale:g}" if seconds_scale != 1.0 else "")
        + (
            " --angles " + ",".join(f"{a:g}" for a in angles)
            if tuple(map(float, angles)) != corner.ANGLES and name in ("corner", "all")
            else ""
        )
        + (" --wheels " + ",".join(wheels) if wheels is not None else "")
        + (f" --mechanics {mechanics}" if mechanics != "lab" else "")
        + "`"
    )
    lines = [
        "# Reproducing the paper's experiments" if name == "all" else f"# Experiment `{name}`",
        "",
        "Manoonpong et al., *Neural Control of a Three-Legged Reconfigurable Robot With "
        "Omnidirectional Wheels* (CLAWAR 2013), reproduced on this repository's MuJoCo model "
        f"and neural controller. Generated by {command}; every number below is measured in "
        "that run. Figures are in `figures/` (PNG and SVG), tables in `tables/` and traces in "
        "`traces/` (CSV, NaN for missing values, 0/1 for booleans).",
        "",
        "Every trial is seeded: with the versions of `requirements.lock` the run gives these "
        "numbers bit for bit on any x86-64 CPU with AVX2 and FMA (the controller's arithmetic "
        "does not depend on the CPU's SIMD kernels or BLAS; `scripts/cpu_emulation.py`). The "
        "claims are statistical: the rates, intervals and exact tests below say how far they "
        "would move with other seeds, another MuJoCo or another model.",
        "",
    ]
    if name == "all":
        lines += [
            "Contents: "
            + ", ".join(f"[{s.title.split(':')[0]}](#{_anchor(s.title)})" for s in sections),
            "",
        ]
    lines += [s.render(2) for s in sections]
    lines += ["## Run", "", table_runtime(sections, jobs)]
    return "\n".join(lines)


def table_runtime(sections: list[Section], jobs: int) -> str:
    rows = [(s.name, f"{s.seconds:.1f}") for s in sections]
    rows.append(("total", f"{sum(s.seconds for s in sections):.1f}"))
    return (
        table(("experiment", "wall-clock (s)"), rows)
        + f"\n{jobs} job(s) on {default_jobs()} core(s), {platform.machine()}, "
        f"{platform.python_implementation()} {platform.python_version()}; other processes may "
        "have shared the cores.\n"
    )


def _anchor(title: str) -> str:
    keep = "".join(c for c in title.lower() if c.isalnum() or c in " -")
    return keep.replace(" ", "-")


__all__ = [
    "EXPERIMENTS",
    "MECHANICS",
    "WHEELS",
    "RESULTS",
    "SECONDS_SCALE_RANGE",
    "SUMMARY",
    "Result",
    "Section",
    "evolve",
    "run",
    "sweep",
    "trial",
    "write",
]
