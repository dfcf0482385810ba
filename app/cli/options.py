"""The values the command line takes, each checked in the CLI's own words (one line, exit 2): ports,
bounded counts and numbers, folders, angles, wheel models, network files; and the errors a
command raises.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable
from pathlib import Path

LOOPBACK = "127.0.0.1"


# Listed here so that `trisphere --help` stays fast (the experiments import MuJoCo and
# matplotlib); tests check them against the experiments package.
EXPERIMENTS = (
    "fig3", "fig4a", "fig4b", "fig4c", "corner", "avoidance", "ablation", "memory", "damage",
    "evolve",
    "all",
)  # fmt: skip


WHEELS = ("friction", "rollers")
"""Wheel models (robot.WHEEL_MODELS)."""


MECHANICS = ("lab", "paper")
"""Mechanics (robot.MECHANICS)."""


NOT_WITH_A_NETWORK = ("ablation", "memory", "damage", "evolve", "all")
"""Experiments a network file cannot be run in (experiments.network_file.NOT_WITH_A_FILE)."""


SECONDS_SCALE_RANGE = (0.01, 100.0)
"""Valid --seconds-scale values (experiments.SECONDS_SCALE_RANGE)."""


MAX_TRIALS = 10_000
"""Trials per condition (the corner default is 100): a bound, so that a slip such as 1e9 ends in
a message, not in a run that never finishes or runs out of memory listing its trials."""


MAX_ANGLES = 12
"""Corner angles per run: each adds a column of plots and a full set of trials."""


BENCH_SECONDS_RANGE = (1.0, 3600.0)
"""--seconds and --lab-seconds of the benchmark: the loop benchmark times whole blocks of one
simulated second, and an hour is plenty for stable figures."""


class CliError(Exception):
    """An error worth one line to the user."""


class CliArgumentError(CliError):
    """A bad combination of arguments: one line, exit status 2."""


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text[:40]!r}") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"port must be in 0..65535 (0 = any free port): {port}")
    return port


def _integer(text: str) -> int:
    """An integer, refused in the CLI's own words (not argparse's "invalid int value")."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text[:40]!r}") from None


def integer_in(low: int, high: int | None = None) -> Callable[[str], int]:
    """A parser for an integer in ``low..high`` (no upper bound when ``high`` is None),
    refused in the CLI's own words: every bounded count and seed of the CLI is one of these."""

    def parse(text: str) -> int:
        value = _integer(text)
        if high is None and value < low:
            raise argparse.ArgumentTypeError(f"must be >= {low}: {value}")
        if high is not None and not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be in {low}..{high}: {value}")
        return value

    return parse


def _seed(text: str) -> int:
    from app.server import MAX_SEED

    return integer_in(0, MAX_SEED)(text)


_positive = integer_in(1)


_batch_trials = integer_in(3, 1024)


_connections = integer_in(1, 1000)


_trials = integer_in(1, MAX_TRIALS)


def _number(text: str) -> float:
    """A number, refused in the CLI's own words (not argparse's "invalid float value"); the
    range is left to the caller."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text[:40]!r}") from None


def number_in(low: float, high: float) -> Callable[[str], float]:
    """A parser for a finite number in ``low..high``: NaN and infinities parse as floats and
    would otherwise slip past a plain comparison, or run forever."""

    def parse(text: str) -> float:
        value = _number(text)
        if not (math.isfinite(value) and low <= value <= high):
            raise argparse.ArgumentTypeError(f"must be in {low:g}..{high:g}: {text[:40]}")
        return value

    return parse


def _folder(text: str) -> str:
    """An output folder: refuses the empty string, which would silently mean the current
    folder, and an existing file, which mkdir would only report as a cryptic error later."""
    if not text.strip():
        raise argparse.ArgumentTypeError(
            "an empty folder name would write into the current folder; say . if you mean that"
        )
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} exists and is not a folder")
    return text


def _angles(text: str) -> tuple[float, ...]:
    try:
        angles = tuple(float(a) for a in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"not a comma-separated list of degrees: {text!r}"
        ) from None
    if not all(10 <= a <= 170 for a in angles):
        raise argparse.ArgumentTypeError(f"corner angles must lie in 10..170 deg: {text[:60]}")
    if len(angles) > MAX_ANGLES:
        raise argparse.ArgumentTypeError(f"at most {MAX_ANGLES} corner angles, got {len(angles)}")
    # Results are keyed by the angle as printed (90 and 90.0000001 are one key).
    if len({f"{a:g}" for a in angles}) != len(angles):
        raise argparse.ArgumentTypeError(f"corner angles repeat: {text[:60]}")
    return angles


def _wheels(text: str) -> tuple[str, ...]:
    names = tuple(WHEELS) if text.strip() == "both" else tuple(t.strip() for t in text.split(","))
    for name in names:
        if name not in WHEELS:
            raise argparse.ArgumentTypeError(
                f"unknown wheel model {name[:40]!r}; choose from {', '.join(WHEELS)} or both"
            )
    if len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"wheel models repeat: {text[:60]}")
    return names


def _mechanics(text: str) -> str:
    if text not in MECHANICS:
        raise argparse.ArgumentTypeError(
            f"unknown mechanics {text[:40]!r}; choose from {', '.join(MECHANICS)}"
        )
    return text


def _network_file(text: str) -> object:
    """A network file (``neuro.save``) read as ``neuro.load`` reads it; its one-line message
    (with the line of the mistake) otherwise."""
    import neuro

    try:
        return neuro.load(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(" ".join(str(exc).split())) from None
    except RecursionError:  # tomllib recurses into nested arrays
        raise argparse.ArgumentTypeError(f"{text}: not valid TOML (nested too deeply)") from None


COMPARE_KINDS = ("network", "no-memory", "braitenberg")
"""Controllers a second robot can run by name (neuro.KINDS); else a network file."""


def _compare_with(text: str) -> tuple[str, object, str]:
    """--compare: (kind, None, "") for a controller's name, ("file", network, its name)
    for a network file."""
    if text in COMPARE_KINDS:
        return (text, None, "")
    if not text.endswith(".toml") and not Path(text).is_file():
        raise argparse.ArgumentTypeError(
            f"unknown controller {text[:40]!r}; choose from {', '.join(COMPARE_KINDS)} "
            "or a network file (FILE.toml)"
        )
    return ("file", _network_file(text), Path(text).name)


def _one_wheel_model(text: str) -> str:
    if text not in WHEELS:
        raise argparse.ArgumentTypeError(
            f"unknown wheel model {text[:40]!r}; choose from {', '.join(WHEELS)}"
        )
    return text


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity where the platform has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def cap_jobs(jobs: int, cores: int) -> tuple[int, str | None]:
    """``jobs`` limited to ``cores``, and the note to print when it was: more worker processes
    than cores only compete for them (and each holds a MuJoCo model in memory)."""
    if jobs <= cores:
        return jobs, None
    return cores, f"--jobs {jobs} is more than the {cores} core(s) here; using {cores}"


def _version() -> str:
    """The installed package's version (pyproject.toml is the one place it is written)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("trisphere-lab")
    except PackageNotFoundError:  # run from a checkout that was never installed
        return "unknown (not installed)"
