"""Statistics, parallel runner and report helpers of the experiments, on synthetic data."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from experiments import stats
from experiments.parallel import run_trials
from experiments.report import frame, table, write_csv
from tests.support.paths import ROOT


def test_wilson_known_values():
    # Reference values of the Wilson score interval (z = 1.96), e.g. Newcombe (1998).
    low, high = stats.wilson(8, 10)
    assert low == pytest.approx(0.4902, abs=1e-4)
    assert high == pytest.approx(0.9433, abs=1e-4)
    low, high = stats.wilson(0, 20)
    assert low == 0.0 and high == pytest.approx(0.1611, abs=1e-4)
    assert stats.wilson(5, 5)[1] == 1.0
    assert all(math.isnan(v) for v in stats.wilson(0, 0))
    with pytest.raises(ValueError, match="0 <= successes <= n"):
        stats.wilson(3, 2)


def test_bootstrap_mean_covers_and_is_seeded():
    x = np.random.default_rng(1).normal(3.0, 1.0, size=200)
    m, lo, hi = stats.bootstrap_mean(x, seed=7)
    assert m == pytest.approx(float(x.mean()))
    assert lo < 3.0 < hi
    # The percentile interval of a mean is about +-1.96 standard errors wide.
    assert hi - lo == pytest.approx(2 * 1.96 * x.std(ddof=1) / math.sqrt(200), rel=0.1)
    assert stats.bootstrap_mean(x, seed=7) == (m, lo, hi)
    assert stats.bootstrap_mean(x, seed=8) != (m, lo, hi)
    assert stats.bootstrap_mean([2.0, 2.0, 2.0]) == (2.0, 2.0, 2.0)
    one = stats.bootstrap_mean([2.0, math.nan])
    assert one[0] == 2.0 and math.isnan(one[1]) and math.isnan(one[2])
    assert all(math.isnan(v) for v in stats.bootstrap_mean([math.nan]))


def _fisher_reference(k1: int, n1: int, k2: int, n2: int) -> float:
    """Two-sided Fisher p from the hypergeometric law: the probability of every table with the
    same margins that is no more likely than the observed one."""
    total, k = n1 + n2, k1 + k2

    def prob(a: int) -> float:
        return math.comb(n1, a) * math.comb(n2, k - a) / math.comb(total, k)

    observed = prob(k1)
    tables = range(max(0, k - n2), min(k, n1) + 1)
    return sum(p for p in map(prob, tables) if p <= observed * (1 + 1e-7))


@pytest.mark.parametrize("counts", [(3, 4, 1, 4), (8, 10, 2, 10), (19, 20, 0, 20), (5, 9, 4, 12)])
def test_fisher_matches_the_hypergeometric_law(counts):
    odds, p = stats.fisher(*counts)
    assert p == pytest.approx(_fisher_reference(*counts), rel=1e-9)
    k1, n1, k2, n2 = counts
    expected = math.inf if k2 == 0 or n1 == k1 else (k1 * (n2 - k2)) / ((n1 - k1) * k2)
    assert odds == pytest.approx(expected)


def _upper_tail(k1: int, n1: int, k2: int, n2: int) -> float:
    """One-sided Fisher p (first rate higher): P(X >= k1) for the hypergeometric count X of
    successes in the first sample, given the margins."""
    total, k = n1 + n2, k1 + k2
    top = min(k, n1)
    return sum(
        math.comb(n1, a) * math.comb(n2, k - a) / math.comb(total, k) for a in range(k1, top + 1)
    )


@pytest.mark.parametrize(
    "counts", [(3, 4, 1, 4), (8, 10, 2, 10), (19, 20, 0, 20), (5, 9, 4, 12), (1, 10, 6, 10)]
)
def test_one_sided_fisher_is_the_upper_tail(counts):
    _, p = stats.fisher(*counts, alternative="greater")
    assert p == pytest.approx(_upper_tail(*counts), rel=1e-9)
    k1, n1, k2, n2 = counts
    _, lower = stats.fisher(k2, n2, k1, n1, alternative="less")
    assert lower == pytest.approx(p, rel=1e-9)  # the same tail seen from the other sample


def test_one_sided_fisher_known_values():
    assert stats.fisher(4, 4, 0, 4, alternative="greater")[1] == pytest.approx(1 / 70)
    assert stats.fisher(4, 4, 0, 4)[1] == pytest.approx(2 / 70)
    # A baseline doing better gives no evidence for the network: p close to 1.
    assert stats.fisher(0, 10, 6, 10, alternative="greater")[1] == 1.0
    with pytest.raises(ValueError, match="alternative must be one of"):
        stats.fisher(1, 2, 1, 2, alternative="bigger")


def test_holm_known_values():
    # Holm (1979): sorted p times m, m-1, ...; made monotone; capped at 1; order kept.
    p = [0.01, 0.04, 0.03, 0.005]
    assert stats.holm(p) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert stats.holm([0.5, 0.6]) == pytest.approx([1.0, 1.0])
    out = stats.holm([0.01, math.nan, 0.02])
    assert out[0] == pytest.approx(0.02) and math.isnan(out[1]) and out[2] == pytest.approx(0.02)
    assert len(stats.holm([])) == 0
    # Never more conservative than Bonferroni, never below the raw p.
    rng = np.random.default_rng(3)
    raw = rng.uniform(0, 0.1, 20)
    adj = stats.holm(raw)
    assert np.all(adj <= np.minimum(1, raw * 20) + 1e-15) and np.all(adj >= raw)
    assert np.sum(adj < 0.05) >= np.sum(raw * 20 < 0.05)


def test_fisher_known_value_and_bad_counts():
    assert stats.fisher(3, 4, 1, 4)[1] == pytest.approx(0.4857, abs=1e-4)  # the tea tasting
    assert stats.fisher(0, 4, 0, 4)[1] == 1.0
    with pytest.raises(ValueError, match="n >= 1"):
        stats.fisher(1, 0, 1, 2)
    with pytest.raises(ValueError, match="0 <= successes <= n"):
        stats.fisher(5, 4, 1, 4)


def test_rates_intervals_and_p_values_print_as_in_the_summary():
    """A rate prints as "8/10 = 0.80 [0.49, 0.94]", an interval without bounds as its value, a p
    value below 1e-10 as "< 1e-10"."""
    assert stats.fmt_rate(8, 10) == "8/10 = 0.80 [0.49, 0.94]"
    assert stats.fmt_ci(1.0, 0.5, 1.5, digits=1) == "1.0 [0.5, 1.5]"
    assert stats.fmt_ci(1.0, math.nan, math.nan) == "1.00"
    assert stats.fmt_ci(math.nan, 0, 1) == "n/a"
    assert stats.fmt_p(0.0123) == "0.012" and stats.fmt_p(1e-30) == "< 1e-10"


def _square(x: int) -> int:
    return x * x


def test_run_trials_is_ordered_and_identical_across_jobs():
    specs = list(range(7))
    one = run_trials(_square, specs, jobs=1, progress=False)
    two = run_trials(_square, specs, jobs=2, progress=False)
    assert one == two == [x * x for x in specs]
    with pytest.raises(ValueError, match="jobs must be >= 1"):
        run_trials(_square, specs, jobs=0)


def test_tables_are_tidy_csv(tmp_path):
    md = table(("a", "b"), [(1, 0.5), ("x", math.nan)])
    assert "| 1 | 0.50 |" in md and "| x | n/a |" in md
    df = frame([{"t": 0.0, "ok": True, "v": 1}, {"t": 0.04, "ok": False, "v": math.nan}])
    assert df["ok"].dtype == np.int8
    path = write_csv(df, tmp_path / "sub" / "t.csv")
    assert path.read_text().splitlines() == ["t,ok,v", "0,1,1", "0.04,0,NaN"]
    back = pd.read_csv(path)
    assert back["ok"].tolist() == [1, 0] and math.isnan(back["v"][1])


def test_importing_robot_pulls_in_neither_matplotlib_nor_tqdm():
    code = (
        "import sys, robot, robot.measure\n"
        "assert 'matplotlib' not in sys.modules and 'tqdm' not in sys.modules, "
        "sorted(m for m in sys.modules if m.startswith(('matplotlib', 'tqdm')))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_experiments_never_touch_the_matplotlib_backend():
    """Importing the experiments and building and saving a figure leave pyplot unimported (the
    backend is chosen and resolved there), so a notebook's or an application's choice stands."""
    code = (
        "import sys, io\n"
        "import experiments\n"
        "from experiments import fig4\n"
        "section = fig4.run_c(0.05)\n"
        "section.figures['fig4c'].savefig(io.BytesIO(), format='png')\n"
        "section.figures['fig4c'].savefig(io.BytesIO(), format='svg')\n"
        "assert 'matplotlib.pyplot' not in sys.modules\n"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
