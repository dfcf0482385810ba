"""Statistics for the headless experiments: confidence intervals and turning episodes.

Pure numpy, so every number in a summary can be checked on synthetic data.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

Z95 = 1.959963984540054
"""Two-sided 95 % normal quantile."""

BOOTSTRAP_RESAMPLES = 2000
"""Resamples for bootstrap intervals: enough for stable 2.5/97.5 percentiles at two digits."""


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval for a binomial rate; ``(nan, nan)`` when ``n == 0``."""
    if n <= 0:
        return float("nan"), float("nan")
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def bootstrap_mean(
    values: Sequence[float] | np.ndarray, seed: int = 0, resamples: int = BOOTSTRAP_RESAMPLES
) -> tuple[float, float, float]:
    """Mean with a seeded percentile-bootstrap 95 % interval: ``(mean, low, high)``.

    NaNs are dropped first; an empty sample gives NaNs, a single value a zero-width interval.
    """
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return float("nan"), float("nan"), float("nan")
    mean = float(x.mean())
    if len(x) == 1:
        return mean, mean, mean
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(x), size=(resamples, len(x)))
    means = x[idx].mean(axis=1)
    low, high = np.percentile(means, [2.5, 97.5])
    return mean, float(low), float(high)


def unwrap_yaw(yaw: np.ndarray) -> np.ndarray:
    """Continuous heading (rad) from a yaw series wrapped to (-pi, pi]."""
    return np.unwrap(np.asarray(yaw, dtype=float))


def yaw_rate(yaw: np.ndarray, dt: float) -> np.ndarray:
    """Yaw rate (rad/s) per sample, central differences of the unwrapped heading."""
    y = unwrap_yaw(yaw)
    if len(y) < 2:
        return np.zeros_like(y)
    return np.gradient(y, dt)


@dataclass(frozen=True)
class Episode:
    """One turning episode: sample indices ``[start, stop)`` and the signed angle turned (rad)."""

    start: int
    stop: int
    angle: float


def turning_episodes(
    yaw: np.ndarray,
    dt: float,
    rate_threshold: float = math.radians(20.0),
    min_duration: float = 0.2,
    merge_gap: float = 0.2,
) -> list[Episode]:
    """Turning episodes of a heading series.

    An episode is a maximal run of samples with ``|yaw rate| > rate_threshold`` in one direction;
    runs in the same direction separated by less than ``merge_gap`` seconds are merged (a wobble
    is not a new turn), and runs shorter than ``min_duration`` seconds are dropped (a bump is not
    a turn). A change of turning direction always starts a new episode.
    """
    y = unwrap_yaw(yaw)
    rate = yaw_rate(y, dt)
    sign = np.where(rate > rate_threshold, 1, np.where(rate < -rate_threshold, -1, 0))
    runs: list[list[int]] = []  # [start, stop, sign]
    i = 0
    n = len(sign)
    while i < n:
        if sign[i] == 0:
            i += 1
            continue
        j = i
        while j < n and sign[j] == sign[i]:
            j += 1
        runs.append([i, j, int(sign[i])])
        i = j
    merged: list[list[int]] = []
    gap = int(round(merge_gap / dt))
    for run in runs:
        if merged and merged[-1][2] == run[2] and run[0] - merged[-1][1] <= gap:
            merged[-1][1] = run[1]
        else:
            merged.append(run)
    shortest = int(round(min_duration / dt))
    out = []
    for start, stop, _ in merged:
        if stop - start < shortest:
            continue
        last = min(stop, len(y) - 1)
        out.append(Episode(start, stop, float(y[last] - y[start])))
    return out


def total_turning(yaw: np.ndarray) -> float:
    """Total absolute angle turned (rad): the path length of the unwrapped heading."""
    y = unwrap_yaw(yaw)
    return float(np.sum(np.abs(np.diff(y)))) if len(y) > 1 else 0.0


def fmt_ci(mean: float, low: float, high: float, digits: int = 2) -> str:
    """``"m [lo, hi]"`` with a fixed number of decimals; ``"n/a"`` for NaN."""
    if not math.isfinite(mean):
        return "n/a"
    return f"{mean:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def fmt_rate(successes: int, n: int) -> str:
    """``"k/n = p [lo, hi]"`` with the Wilson interval."""
    if n == 0:
        return "n/a"
    low, high = wilson(successes, n)
    return f"{successes}/{n} = {successes / n:.2f} [{low:.2f}, {high:.2f}]"
