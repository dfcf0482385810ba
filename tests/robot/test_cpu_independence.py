"""The controller's arithmetic gives the same bits on every CPU (:mod:`neuro.arithmetic`).

Oracle tests hold the CPU-independent functions against the obvious, slow computation; the
emulation test runs seeded corner trials and a sweep under another CPU's numpy kernels and
OpenBLAS kernels (``scripts/cpu_emulation.py``) and finds them bitwise identical."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from neuro import arithmetic
from tests.support.paths import ROOT


def _ulps(got: np.ndarray, want: np.ndarray) -> np.ndarray:
    return np.abs(got - want) / np.spacing(np.maximum(np.abs(want), 1e-300))


def test_tanh_is_within_4_ulp_of_the_c_library_and_keeps_nan_zero_and_limits():
    """Measured: at most 4 ulp from ``math.tanh`` (numpy's own tanh: 3) over 300,000 values."""
    rng = np.random.default_rng(7)
    x = np.concatenate(
        [rng.normal(0, 3, 200_000), rng.normal(0, 1e-3, 50_000), rng.uniform(-25, 25, 50_000)]
    )
    want = np.array([math.tanh(v) for v in x.tolist()])
    assert _ulps(arithmetic.tanh(x), want).max() <= 4
    special = np.array([0.0, -0.0, 19.1, -40.0, 1e308, -np.inf, np.inf, 5e-324, np.nan])
    got = arithmetic.tanh(special)
    assert got[0] == 0.0 and math.copysign(1.0, got[1]) == -1.0
    assert got[2:7].tolist() == [1.0, -1.0, 1.0, -1.0, 1.0]
    assert got[7] == 5e-324 and math.isnan(got[8])


def test_tanh_writes_into_out_and_keeps_the_shape():
    x = np.linspace(-3, 3, 12).reshape(3, 4)
    out = np.empty_like(x)
    assert arithmetic.tanh(x, out=out) is out and out.shape == (3, 4)
    assert np.array_equal(out, arithmetic.tanh(x.ravel()).reshape(3, 4))
    arithmetic.tanh(x, out=x)
    assert np.array_equal(x, out)


def test_weighted_sums_add_in_the_sources_order_and_a_batch_row_equals_one_network():
    rng = np.random.default_rng(3)
    w_t, o = rng.normal(size=(30, 25)), rng.normal(size=30)
    ordered = w_t[0] * o[0]
    for j in range(1, 30):
        ordered = ordered + w_t[j] * o[j]
    assert np.array_equal(arithmetic.weighted_sums(w_t, o), ordered)
    wb, ob = rng.normal(size=(16, 30, 25)), rng.normal(size=(16, 30))
    batch = arithmetic.weighted_sums(wb, ob)
    for i in range(16):
        assert np.array_equal(batch[i], arithmetic.weighted_sums(wb[i], ob[i]))


def _bits(a: np.ndarray) -> np.ndarray:
    """The values' bit patterns, every NaN as one."""
    a = np.where(np.isnan(a), np.nan, a)
    return np.ascontiguousarray(a).view(np.int64)


@pytest.mark.skipif(not arithmetic.compiled(), reason="numba is not installed")
def test_the_compiled_kernels_give_their_numpy_references_bits():
    rng = np.random.default_rng(11)
    x = np.concatenate([
        rng.normal(0, 3, 400_000), rng.uniform(-40, 40, 100_000), rng.normal(0, 1e-3, 50_000),
        [0.0, -0.0, 19.1, -19.1, np.nextafter(19.1, 0), 1e308, -np.inf, np.inf, 5e-324, np.nan],
        np.log(2) / 4 * np.arange(-200, 201),  # where the range reduction changes its k
    ])  # fmt: skip
    assert np.array_equal(_bits(arithmetic.tanh(x)), _bits(arithmetic.reference_tanh(x)))
    grid = x[:24].reshape(2, 3, 4)
    assert np.array_equal(arithmetic.tanh(grid), arithmetic.reference_tanh(grid))
    view = x[:40:2]  # not contiguous
    assert np.array_equal(arithmetic.tanh(view), arithmetic.reference_tanh(view))

    w_t, o = rng.normal(size=(48, 43)), rng.normal(size=48)
    wb, ob = rng.normal(size=(16, 48, 43)), rng.normal(size=(16, 48))
    mask = rng.random(43) < 0.8  # some neurons linear
    bb = rng.normal(size=(16, 43))
    # one network, a batch of networks, a batch of one network's states (the batch engine's)
    for w, s, b in ((w_t, o, rng.normal(size=43)), (wb, ob, bb), (w_t, ob, bb)):
        for m in (mask, np.ones(43, dtype=bool)):
            mine, ref = s.copy(), s.copy()
            for _ in range(50):  # a recurrent network, 50 updates
                arithmetic.layer(w, mine, b, m, 5)
                arithmetic.reference_layer(w, ref, b, m, 5)
            assert np.array_equal(_bits(mine), _bits(ref))
            assert np.array_equal(mine[..., :5], s[..., :5])  # the inputs are left alone


@pytest.mark.slow
def test_seeded_trials_and_a_sweep_are_bitwise_the_same_under_other_cpus_kernels():
    """Before the controller's arithmetic was CPU-independent, none of these traces stayed
    identical and outcomes flipped (4 of 72 at 4 trials each; the robot up to 0.34 m away)."""
    done = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "cpu_emulation.py"), "--trials", "1", "--json"],
        capture_output=True, text=True, timeout=600, check=True,
    )  # fmt: skip
    report = json.loads(done.stdout)
    assert set(report) == {"numpy X86_V3 off", "OpenBLAS Nehalem", "numba generic CPU"}
    for name, r in report.items():
        assert r["corner_identical"] == r["corner_trials"] == 6, (name, r)
        assert r["corner_largest_position_difference_m"] == 0.0, (name, r)
        assert r["sweep_table_identical"], (name, r)
