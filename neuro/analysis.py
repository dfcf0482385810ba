"""Measurements on recorded neuron signals: frequency, phase lead, hysteresis thresholds.

Used by the tests and the headless experiments, so the numbers they report come from one place.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from neuro.controller import Controller


def rising_crossings(signal: np.ndarray, rate_hz: float) -> np.ndarray:
    """Times (s) at which ``signal`` crosses its mean upwards, linearly interpolated."""
    x = np.asarray(signal, dtype=float)
    x = x - x.mean()
    idx = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    frac = -x[idx] / (x[idx + 1] - x[idx])
    times: np.ndarray = (idx + frac) / rate_hz
    return times


def frequency(signal: np.ndarray, rate_hz: float) -> float:
    """Mean frequency (Hz) from the spacing of upward mean crossings; NaN if fewer than two."""
    t = rising_crossings(signal, rate_hz)
    if len(t) < 2:
        return float("nan")
    return float((len(t) - 1) / (t[-1] - t[0]))


def phase_lead_deg(a: np.ndarray, b: np.ndarray, rate_hz: float, freq_hz: float) -> float:
    """How far ``a`` leads ``b`` in phase (degrees, in (-180, 180]) at frequency ``freq_hz``.

    Both signals are projected on a complex exponential of that frequency over the whole
    window (best over a whole number of cycles); positive means ``a`` reaches its peak first.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    t = np.arange(len(a)) / rate_hz
    z = np.exp(-2j * np.pi * freq_hz * t)
    pa = np.sum((a - a.mean()) * z)
    pb = np.sum((b - b.mean()) * z)
    lead = np.degrees(np.angle(pa / pb))
    return float(lead if lead > -180 else lead + 360)


def amplitude(signal: np.ndarray) -> float:
    """Half the peak-to-peak swing."""
    x = np.asarray(signal, dtype=float)
    return float((x.max() - x.min()) / 2) if len(x) else 0.0


def switch_levels(
    levels: np.ndarray, response: np.ndarray, threshold: float = 0.0
) -> tuple[float, float]:
    """Input levels at which ``response`` first crosses ``threshold`` upwards and downwards.

    ``levels`` and ``response`` are a slow sweep up and back down; returns ``(on, off)``, NaN
    where the response never crosses.
    """
    levels = np.asarray(levels, dtype=float)
    response = np.asarray(response, dtype=float)
    above = response > threshold
    up = np.flatnonzero(~above[:-1] & above[1:])
    down = np.flatnonzero(above[:-1] & ~above[1:])
    on = float(levels[up[0] + 1]) if len(up) else float("nan")
    off = float(levels[down[0] + 1]) if len(down) else float("nan")
    return on, off


def mrc_switch_levels(
    ctrl: Controller, resolution: int = 2001, updates: int = 2000
) -> tuple[float, float]:
    """The left IR input I1 at which the MRC's H1 turns on (I1 rising from -1) and off (I1
    falling from +1), with I2 = -1, computed from ``ctrl``'s current MRC weights and biases:
    the two MRC neurons alone are run to their steady state at every level from H1 off and
    from H1 on. Equal levels mean no hysteresis. ``on`` is NaN if H1 never turns on below
    I1 = 1, ``off`` NaN if it stays on down to I1 = -1 (it latches); both NaN for a controller
    without H1 and H2."""
    if not {"H1", "H2"} <= set(getattr(ctrl, "neurons", ())):
        return float("nan"), float("nan")

    def w(source: str, target: str) -> float:
        try:
            return float(ctrl.weight(source, target))
        except ValueError:
            return 0.0

    levels = np.linspace(-1.0, 1.0, resolution)
    drive1 = w("I1", "H1") * levels + ctrl.bias("H1")
    drive2 = w("I2", "H2") * -1.0 + ctrl.bias("H2")
    s1, s2, c21, c12 = w("H1", "H1"), w("H2", "H2"), w("H2", "H1"), w("H1", "H2")

    def steady(h1: float) -> np.ndarray:
        o1 = np.full(resolution, h1)
        o2 = np.full(resolution, -1.0)
        for _ in range(updates):
            o1, o2 = np.tanh(drive1 + s1 * o1 + c21 * o2), np.tanh(drive2 + s2 * o2 + c12 * o1)
        return o1

    from_off, from_on = steady(-1.0) > 0.0, steady(1.0) > 0.0
    on = float(levels[np.argmax(from_off)]) if from_off.any() else float("nan")
    off_idx = np.flatnonzero(~from_on)
    off = float(levels[off_idx[-1]]) if len(off_idx) else float("nan")
    return on, off
