"""Headless experiments that reproduce the paper's figures and test its claims.

Each experiment writes PNG figures (``figures/``), CSV traces (``traces/``) and a markdown
summary with the measured numbers next to what the paper states:

========== ==================================================================================
fig3       the input schedule of Fig. 3: CPG frequency, M3/M5 phase per sidestep direction,
           wheel signal levels and displacement per segment
fig4a      transformation from dormant: leg angles and body height over time
fig4b      obstacle avoidance in a corner: trajectory, IR readings, H1/H2 (MRC and baseline)
fig4c      sidestepping to the right: trajectory and leg signals
corner     many seeded corner trials, MRC against the memoryless Braitenberg baseline, at
           60, 90 and 120 deg: success rate, time to escape, turning episodes, total turning
           angle, wall contacts, with 95 % intervals
ablation   each module removed in turn; which of five behaviours survive
all        all of the above into one ``results.md``
========== ==================================================================================

Example:
    >>> from pathlib import Path
    >>> from robot import experiments
    >>> experiments.run("fig3", Path("out"))  # doctest: +SKIP
    PosixPath('out/summary.md')
"""

from __future__ import annotations

import platform
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from robot.experiments import ablation, corner, fig3, fig4
from robot.experiments.parallel import default_jobs
from robot.experiments.recording import SECONDS_SCALE_RANGE, check_seconds_scale
from robot.experiments.report import Section

EXPERIMENTS: tuple[str, ...] = ("fig3", "fig4a", "fig4b", "fig4c", "corner", "ablation", "all")

SUMMARY = "summary.md"
"""File name of the summary of a single experiment."""
RESULTS = "results.md"
"""File name of the summary written by ``all`` (``docs/results.md`` in the repository)."""


def _runners(
    jobs: int, trials: int | None, seconds_scale: float, progress: bool, angles: Sequence[float]
) -> dict[str, Callable[[Path], Section]]:
    return {
        "fig3": lambda out: fig3.run(out, seconds_scale, progress),
        "fig4a": lambda out: fig4.run_a(out, seconds_scale),
        "fig4b": lambda out: fig4.run_b(out, seconds_scale),
        "fig4c": lambda out: fig4.run_c(out, seconds_scale),
        "corner": lambda out: corner.run(
            out, trials, jobs, seconds_scale, progress, tuple(float(a) for a in angles)
        ),
        "ablation": lambda out: ablation.run(
            out, None if trials is None else trials, jobs, seconds_scale, progress
        ),
    }


def run_sections(
    name: str,
    out: Path,
    jobs: int = 1,
    trials: int | None = None,
    seconds_scale: float = 1.0,
    progress: bool = True,
    angles: Sequence[float] = corner.ANGLES,
) -> list[Section]:
    """Run one experiment (or ``"all"``) and return its sections without writing a summary."""
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; choose from {', '.join(EXPERIMENTS)}")
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    if trials is not None and trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    seconds_scale = check_seconds_scale(seconds_scale)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    runners = _runners(jobs, trials, seconds_scale, progress, angles)
    names = list(runners) if name == "all" else [name]
    sections = []
    for n in names:
        if progress and name == "all":
            print(f"[{n}]", flush=True)
        start = time.perf_counter()
        section = runners[n](out)
        section.seconds = time.perf_counter() - start
        sections.append(section)
    return sections


def run(
    name: str,
    out: Path,
    jobs: int = 1,
    trials: int | None = None,
    seconds_scale: float = 1.0,
    progress: bool = True,
    angles: Sequence[float] = corner.ANGLES,
) -> Path:
    """Run experiment ``name`` headless, writing figures, CSV traces and a summary into ``out``.

    Args:
        name: one of :data:`EXPERIMENTS`.
        out: output directory (created if missing).
        jobs: worker processes for the trials of ``corner`` and ``ablation``; the results do
            not depend on it (each trial is seeded from its condition and index).
        trials: trials per condition (``corner``: default 100; ``ablation``: corner trials per
            condition, default 20); ``None`` for the defaults.
        seconds_scale: multiplies every simulated duration (for quick runs and tests), within
            :data:`SECONDS_SCALE_RANGE` (0.01..100).
        progress: show progress bars.
        angles: corner angles (deg) of the ``corner`` experiment.

    Returns:
        The summary: ``out/summary.md``, or ``out/results.md`` for ``"all"``.

    Raises:
        ValueError: unknown experiment name or invalid argument.
    """
    sections = run_sections(name, out, jobs, trials, seconds_scale, progress, angles)
    path = Path(out) / (RESULTS if name == "all" else SUMMARY)
    path.write_text(render(name, sections, jobs, trials, seconds_scale, Path(out), angles))
    return path


def render(
    name: str,
    sections: list[Section],
    jobs: int,
    trials: int | None,
    seconds_scale: float,
    out: Path | None = None,
    angles: Sequence[float] = corner.ANGLES,
) -> str:
    """The markdown summary of ``sections``."""
    total = sum(s.seconds for s in sections)
    config = [
        f"`trisphere run {name}"
        + (f" --out {out}" if out is not None else "")
        + (f" --jobs {jobs}" if jobs != 1 else "")
        + (f" --trials {trials}" if trials is not None else "")
        + (f" --seconds-scale {seconds_scale:g}" if seconds_scale != 1.0 else "")
        + (
            " --angles " + ",".join(f"{a:g}" for a in angles)
            if tuple(map(float, angles)) != corner.ANGLES and name in ("corner", "all")
            else ""
        )
        + "`"
    ]
    lines = [
        "# Reproducing the paper's experiments" if name == "all" else f"# Experiment `{name}`",
        "",
        "Manoonpong et al., *Neural Control of a Three-Legged Reconfigurable Robot With "
        "Omnidirectional Wheels* (CLAWAR 2013), reproduced on this repository's MuJoCo model "
        "and neural controller. Generated by " + ", ".join(config) + "; every number below "
        "is measured in that run.",
        "",
    ]
    if name == "all":
        lines += [
            "Contents: "
            + ", ".join(f"[{s.title.split(':')[0]}](#{_anchor(s.title)})" for s in sections),
            "",
        ]
    for s in sections:
        lines.append(s.render(2))
    lines += [
        "## Run",
        "",
        table_runtime(sections, total, jobs),
    ]
    return "\n".join(lines)


def table_runtime(sections: list[Section], total: float, jobs: int) -> str:
    from robot.experiments.report import table

    rows = [(s.name, f"{s.seconds:.1f}") for s in sections]
    rows.append(("total", f"{total:.1f}"))
    return (
        table(("experiment", "wall-clock (s)"), rows)
        + f"\n{jobs} job(s) on {default_jobs()} core(s), {platform.machine()}, "
        f"{platform.python_implementation()} {platform.python_version()}; other processes may "
        "have shared the cores.\n"
    )


def _anchor(title: str) -> str:
    keep = "".join(c for c in title.lower() if c.isalnum() or c in " -")
    return keep.replace(" ", "-")


__all__ = ["EXPERIMENTS", "RESULTS", "SECONDS_SCALE_RANGE", "SUMMARY", "run", "run_sections"]
