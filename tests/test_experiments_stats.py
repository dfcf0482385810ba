"""Statistics, parallel runner and report helpers of robot.experiments, on synthetic data."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot.experiments import stats
from robot.experiments.parallel import run_trials, trial_seed
from robot.experiments.report import table, write_csv

DT = 0.04


def test_wilson_known_values():
    # Reference values of the Wilson score interval (z = 1.96).
    low, high = stats.wilson(8, 10)
    assert low == pytest.approx(0.4902, abs=1e-3)
    assert high == pytest.approx(0.9433, abs=1e-3)
    low, high = stats.wilson(0, 20)
    assert low == 0.0 and high == pytest.approx(0.1611, abs=1e-3)
    assert stats.wilson(5, 5)[1] == 1.0
    assert all(math.isnan(v) for v in stats.wilson(0, 0))


def test_bootstrap_mean_covers_and_is_seeded():
    x = np.random.default_rng(1).normal(3.0, 1.0, size=200)
    m, lo, hi = stats.bootstrap_mean(x, seed=7)
    assert lo < 3.0 < hi
    assert hi - lo == pytest.approx(2 * 1.96 / math.sqrt(200), rel=0.25)
    assert stats.bootstrap_mean(x, seed=7) == (m, lo, hi)
    assert stats.bootstrap_mean([2.0]) == (2.0, 2.0, 2.0)
    assert math.isnan(stats.bootstrap_mean([math.nan])[0])


def _heading(rates_deg: list[tuple[float, float]]) -> np.ndarray:
    """Yaw series from (seconds, yaw rate deg/s) pieces, wrapped to (-pi, pi]."""
    rate = np.concatenate([np.full(int(round(s / DT)), math.radians(r)) for s, r in rates_deg])
    yaw = np.cumsum(rate) * DT
    return np.angle(np.exp(1j * yaw))


def test_one_long_turn_is_one_episode_through_wrapping():
    yaw = _heading([(1, 0), (6, 60), (1, 0)])  # 360 deg, wraps twice
    eps = stats.turning_episodes(yaw, DT)
    assert len(eps) == 1
    assert math.degrees(eps[0].angle) == pytest.approx(360, abs=5)
    assert math.degrees(stats.total_turning(yaw)) == pytest.approx(360, abs=3)


def test_episodes_split_by_pause_and_direction_merged_over_short_gaps():
    yaw = _heading([(1, 45), (1, 0), (1, 45), (1, -45), (1, 0)])
    assert len(stats.turning_episodes(yaw, DT)) == 3
    yaw = _heading([(1, 45), (0.12, 0), (1, 45)])  # gap shorter than merge_gap
    assert len(stats.turning_episodes(yaw, DT)) == 1
    yaw = _heading([(0.12, 90), (2, 0)])  # a bump, not a turn
    assert stats.turning_episodes(yaw, DT) == []
    yaw = _heading([(3, 10)])  # slower than the threshold
    assert stats.turning_episodes(yaw, DT) == []


def _square(x: int) -> int:
    return x * x


def test_run_trials_is_ordered_and_identical_across_jobs():
    specs = list(range(7))
    one = run_trials(_square, specs, jobs=1, progress=False)
    two = run_trials(_square, specs, jobs=2, progress=False)
    assert one == two == [x * x for x in specs]
    with pytest.raises(ValueError):
        run_trials(_square, specs, jobs=0)


def test_trial_seed_is_stable_and_distinct():
    assert trial_seed("corner/MRC/90", 3) == trial_seed("corner/MRC/90", 3)
    seeds = {trial_seed(c, i) for c in ("a", "b") for i in range(100)}
    assert len(seeds) == 200
    assert 0 <= trial_seed("x", 10**9) < 2**32


def test_table_and_csv(tmp_path):
    md = table(("a", "b"), [(1, 0.5), ("x", math.nan)])
    assert "| 1 | 0.50 |" in md and "| x | n/a |" in md
    path = write_csv(tmp_path / "t.csv", {"t": [0.0, 0.04], "v": [1, 2]})
    assert path.read_text().splitlines() == ["t,v", "0,1", "0.04,2"]
    with pytest.raises(ValueError):
        write_csv(tmp_path / "bad.csv", {"a": [1], "b": [1, 2]})
