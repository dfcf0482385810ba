"""Measurements on recorded neuron signals: frequency, phase lead, hysteresis thresholds.

Used by the tests and the headless experiments, so the numbers they report come from one place.
"""

from __future__ import annotations

import numpy as np


def rising_crossings(signal: np.ndarray, rate_hz: float) -> np.ndarray:
    """Times (s) at which ``signal`` crosses its mean upwards, linearly interpolated."""
    x = np.asarray(signal, dtype=float)
    x = x - x.mean()
    idx = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    frac = -x[idx] / (x[idx + 1] - x[idx])
    return (idx + frac) / rate_hz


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


def switch_levels(levels: np.ndarray, response: np.ndarray, threshold: float = 0.0):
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
