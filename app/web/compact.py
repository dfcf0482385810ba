"""What the lab sends to every page, made small: plot windows and scene poses.

viser sends numpy arrays uncompressed after each message, and a uPlot update resends its whole
window, so the plots are most of the traffic. Three cuts keep them small without changing what a
page shows: every second control period of the window (on a grid of absolute periods, so the
points already sent keep their values and the newest period is always there), float32 instead of
float64, and the gate's permessage-deflate (``app.web.gate.limits.DEFLATE_WINDOW_BITS``), which
finds the previous round of windows again and sends little more than the new points. Scene poses
are rounded to far below a pixel (:data:`POSITION_STEP_M`, :data:`QUAT_STEP`), so that a body
that has not moved sends nothing (viser skips a property set to the value it has)."""

from __future__ import annotations

from typing import Any

import numpy as np

from app.deps import viser_private

PLOT_EVERY = 2  # periods per plotted point: 12.5 points/s at 25 Hz, 16 per CPG cycle (0.8 Hz)
POSITION_STEP_M = 1e-4  # 0.1 mm: a 60th of a pixel of the 0.2 m robot seen 400 px wide
QUAT_STEP = 1e-4  # about 0.01 deg


def decimated(
    arrays: tuple[np.ndarray, ...], sim_time: float, dt: float, every: int = PLOT_EVERY
) -> tuple[np.ndarray, ...]:
    """The points of a plot window (``app.ui.gui.plot_data``: one slot per control period, the
    last at ``sim_time``) on periods that are multiples of ``every``, and the newest.

    Choosing by the period's absolute number, not by its place in the window, keeps a point
    once sent unchanged while the window slides, which is what lets deflate skip it.
    """
    n = len(arrays[0])
    if every <= 1 or n < 2:
        return arrays
    last = round(sim_time / dt)
    periods = last - np.arange(n - 1, -1, -1)
    keep = periods % every == 0
    keep[-1] = True
    return tuple(a[keep] for a in arrays)


def send_plot(handle: Any, arrays: tuple[np.ndarray, ...]) -> None:
    """Show ``arrays`` (x, y1, ...) in a uPlot handle as float32.

    ``handle.data = ...`` casts to float64 (8 bytes a value); the page reads any typed array,
    so the update is queued as the setter would queue it, with float32 arrays, and the
    handle's own copy is kept as the setter keeps it (``handle.data`` reads back the values).
    """
    kept = tuple(np.asarray(a, dtype=np.float64) for a in arrays)
    wire = tuple(np.ascontiguousarray(a, dtype=np.float32) for a in arrays)
    viser_private.queue_plot_data(handle, kept, wire)


def quantised(values: np.ndarray, step: float) -> np.ndarray:
    """``values`` rounded to multiples of ``step``."""
    return np.round(np.asarray(values) / step) * step
