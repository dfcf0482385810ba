"""The live plots, in their own dockable panel: any trace column in any number of plots, and
presets for the paper's figures.

Every plot shows the last :data:`PLOT_WINDOW_S` of simulated time of some trace columns
(``app.sim.history.lab_columns``: neurons, inputs, IR distance and proximity, leg and lid angles,
wheel speeds, pose and tilt). A page adds and removes plots and their series, or shows a
preset. Its callbacks run on viser's thread pool and only queue the change; the panel thread
(``app.ui.gui.PanelPublisher``) applies them (:meth:`PlotBoard.apply`) and then sends the data
(``LabGui.push_plots``), so only that thread creates, removes or feeds a plot.

A plot update resends its whole window (viser has no partial update), so what a page receives
grows with the series shown: a plot holds at most :data:`MAX_SERIES` series and the board at most
:data:`MAX_PLOTS` plots; the default preset has two.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import viser
import viser.uplot as uplot

from app.sim.controls import Field
from app.sim.history import lab_columns
from app.sim.requests import NETWORK_MODULES
from app.ui.context import PanelContext

PLOT_WINDOW_S = 10.0  # simulated seconds shown by the live plots
PLOT_X_LABEL = "t - now (s)"  # x: simulated seconds before the current time
MAX_PLOTS = 8  # plots on the board
MAX_SERIES = 8  # series in one plot
PLOT_HEIGHT_PX = 210  # tall enough to tell eight lines apart
PANEL_WIDTH_PX = 480
PALETTE = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
    "#7f7f7f", "#bcbd22", "#17becf", "#393b79", "#637939",
)  # fmt: skip
NOT_PLOTTED = ("run", "time_s", "mode", "autonomous", "wall_contacts")  # not signals over time
ADD_SERIES = "+ add a series"  # the first entry of a plot's series dropdown
DEFAULT_PRESET = "Inputs and motor neurons"
PRESET = Field(
    "Preset",
    "dropdown",
    offered="the plot presets of the trace's columns",
    hint="Plot sets of the paper's figures (Fig. 3: the inputs, leg and wheel "
    "motors of the locomotion modes; Fig. 4a: transformation; Fig. 4b: avoidance), "
    "every hidden neuron, or the robot's pose and wheels. Replaces the plots.",
)
NEW_PLOT_OF = Field(
    "New plot of",
    "dropdown",
    offered="the trace's columns",
    hint="The first series of the plot 'Add plot' makes; add more in the plot.",
)
ADD_PLOT = Field("Add plot", "button")
ADD_SERIES_TO = Field("Add series", "dropdown", offered="the trace's columns")
REMOVE_SERIES = Field(
    "Remove series",
    "buttons",
    offered="the plot's series",
    hint="Click a series to take it off this plot.",
)
REMOVE_PLOT = Field("Remove plot", "button")

Plot = tuple[str, tuple[str, ...]]  # (title, trace columns)


def plottable(columns: Sequence[str]) -> tuple[str, ...]:
    """The columns a plot may show, in trace order."""
    return tuple(c for c in columns if c not in NOT_PLOTTED)


def unit_range(names: Sequence[str]) -> bool:
    """Whether every series lives in -1..1 (neurons, inputs, proximities): a fixed y range
    then; distances, angles, speeds and positions get an automatic one."""
    return all(not n.endswith(("_m", "_rad", "_rad_s")) for n in names)


def presets(groups: Mapping[str, Sequence[str]]) -> dict[str, list[Plot]]:
    """The preset plot sets, for a controller with neuron ``groups`` (module -> neurons)."""
    mrc = tuple(groups.get("MRC", ()))[:2]
    hidden = []
    for module in NETWORK_MODULES:
        neurons = tuple(groups.get(module, ()))
        parts = [neurons[k : k + MAX_SERIES] for k in range(0, len(neurons), MAX_SERIES)]
        for k, part in enumerate(parts):
            more = f" ({k + 1}/{len(parts)})" if len(parts) > 1 else ""
            hidden.append((f"{module} hidden neurons{more}", part))
    return {
        DEFAULT_PRESET: [
            ("Inputs I1..I5", ("I1", "I2", "I3", "I4", "I5")),
            ("Motor neurons M1..M7", ("M1", "M2", "M3", "M4", "M5", "M6", "M7")),
        ],
        "Fig. 3: inputs, leg and wheel motors": [
            ("Fig. 3a: I1, I2 (IR)", ("I1", "I2")),
            ("Fig. 3b: I3 legs, I4 dormant, I5 left", ("I3", "I4", "I5")),
            ("Fig. 3c: leg motors M1, M3, M5", ("M1", "M3", "M5")),
            ("Fig. 3d: wheel motors M2, M4, M6", ("M2", "M4", "M6")),
        ],
        "Fig. 4a: transformation": [
            ("I4 (dormant) and the lid motor M7", ("I4", "M7")),
            ("Lid and leg angles (rad)", ("lid_M7_rad", "leg_M1_rad", "leg_M3_rad", "leg_M5_rad")),
            ("Leg motors M1, M3, M5", ("M1", "M3", "M5")),
        ],
        "Fig. 4b: obstacle avoidance": [
            ("IR proximity (0 nothing .. 1 touching)", ("ir_left_p", "ir_right_p")),
            ("I1, I2 and the MRC's neurons", ("I1", "I2", *mrc)),
            ("Wheel motors M2, M4, M6", ("M2", "M4", "M6")),
            ("Heading (rad)", ("yaw_rad",)),
        ],
        "Hidden neurons by module": hidden[:MAX_PLOTS],
        "Robot: pose, tilt, wheel speeds": [
            ("Position (m)", ("x_m", "y_m")),
            ("Heading, tilt, roll, pitch (rad)", ("yaw_rad", "tilt_rad", "roll_rad", "pitch_rad")),
            ("Wheel speeds (rad/s)", ("wheel_M2_rad_s", "wheel_M4_rad_s", "wheel_M6_rad_s")),
            ("IR distance (m; gap: nothing in range)", ("ir_left_m", "ir_right_m")),
        ],
        "Damage: detector and wheels": [
            ("Wheel detector neurons (0 healthy .. 1)", ("detect_M2", "detect_M4", "detect_M6")),
            ("Joint detector neurons", ("detect_M1", "detect_M3", "detect_M5", "detect_M7")),
            ("Damaged parts (1 = broken)", ("damage_M2", "damage_M4", "damage_M6", "damage_M1")),
            ("Learned synapses D4, D6 -> M2", ("learned_D4_M2", "learned_D6_M2")),
            ("Wheel speeds (rad/s)", ("wheel_M2_rad_s", "wheel_M4_rad_s", "wheel_M6_rad_s")),
        ],
    }


def plot_data(
    window: np.ndarray,
    columns: Sequence[str],
    names: Sequence[str],
    sim_time: float,
    *,
    span_s: float = PLOT_WINDOW_S,
    dt: float = 0.04,
) -> tuple[np.ndarray, ...]:
    """Arrays (t, y1, ...) for one plot: the last ``span_s`` of simulated time.

    ``window`` holds trace rows in ``columns`` (which include ``time_s``), oldest first.
    x is simulated time relative to now, from -``span_s`` to 0 s, on a fixed grid one control
    period apart; slots without data (before the first step, after a reset) are NaN. The
    page keeps each plot's zoom as a fraction of its data's x range and rescales whenever that
    range moves; with absolute times it moves on every update, and a page that renders slowly
    sometimes ends up showing a one-second sliver of the window. A fixed x range avoids that.
    """
    n = max(2, round(span_s / dt))
    ago = -dt * np.arange(n - 1, -1, -1)
    ys = [np.full(n, np.nan) for _ in names]
    if len(window):
        index = {c: i for i, c in enumerate(columns)}
        times = window[:, index["time_s"]]
        end = max(sim_time, float(times[-1]))
        # Rows whose time matches a slot (to half a period); the window is sorted by time.
        slot = np.round((times - end) / dt).astype(int) + n - 1
        ok = (slot >= 0) & (slot < n)
        for y, name in zip(ys, names, strict=True):
            if name in index:
                y[slot[ok]] = window[ok, index[name]]
    return (ago, *ys)


class _PlotControls:
    """One plot on the board: its folder, chart, series dropdown and buttons."""

    def __init__(self, folder: Any, chart: Any, add: Any, drop: Any, remove: Any) -> None:
        self.folder, self.chart, self.add, self.drop, self.remove = folder, chart, add, drop, remove


class PlotBoard:
    """The "Plots" panel: a preset chooser, "Add plot", and one folder per plot.

    :attr:`plots` is the list of (chart, series) that ``LabGui.push_plots`` feeds; only the
    panel thread changes it (in :meth:`apply`).
    """

    def __init__(self, ctx: PanelContext, groups: Mapping[str, Sequence[str]]) -> None:
        self.ctx = ctx
        self.server: viser.ViserServer = ctx.server
        self.columns = plottable(lab_columns())
        self.plots: list[tuple[Any, tuple[str, ...]]] = []
        self._controls: list[_PlotControls] = []
        self._ops: list[Callable[[], None]] = []  # queued by callbacks, run by apply()
        self._lock = threading.Lock()
        self._groups = dict(groups)
        api = self.server.gui
        self.panel = api.add_panel()
        with self.panel.add_tab("Plots", viser.Icon.CHART_LINE) as tab:
            self.tab = tab
            self.preset = ctx.add(
                api, PRESET, choices=tuple(presets(self._groups)), value=DEFAULT_PRESET
            )
            self.new_series = ctx.add(api, NEW_PLOT_OF, choices=self.columns, value="I1")
            self.add = ctx.add(api, ADD_PLOT, icon=viser.Icon.PLUS)
        self.panel.dock_left()
        self.panel.set_width(PANEL_WIDTH_PX)
        self.preset.on_update(self._quiet(lambda e: self.show_preset(ctx.controls.event_value(e))))
        self.add.on_click(self._quiet(lambda e: self.add_plot((self.new_series.value,))))
        self.show_preset(DEFAULT_PRESET)
        self.apply()

    # -- what a page or Python asks (any thread): queued -----------------------------------

    def show_preset(self, name: str) -> None:
        """Replace the plots with preset ``name`` (a key of :func:`presets`)."""
        self._queue(lambda: self._show_preset(name))

    def add_plot(self, names: Sequence[str], title: str | None = None) -> None:
        """Add a plot of trace columns ``names`` (unknown ones are left out)."""
        self._queue(lambda: self._add(tuple(names), title))

    def remove_plot(self, index: int) -> None:
        self._queue(lambda: self._remove(index))

    def set_series(self, index: int, names: Sequence[str]) -> None:
        """Show ``names`` in plot ``index`` instead of its series."""
        self._queue(lambda: self._set_series(index, tuple(names)))

    def _queue(self, op: Callable[[], None]) -> None:
        with self._lock:
            self._ops.append(op)

    def _quiet(self, action: Callable[[Any], None]) -> Callable[[Any], None]:
        def callback(event: Any) -> None:
            if not self.ctx.mirroring:
                action(event)

        return callback

    # -- applying (panel thread) -----------------------------------------------------------

    def apply(self) -> bool:
        """Make the queued changes; True if the plots changed (the next push resends all)."""
        with self._lock:
            ops, self._ops = self._ops, []
        for op in ops:
            op()
        return bool(ops)

    def _show_preset(self, name: str) -> None:
        chosen = presets(self.ctx.loop.latest.network.groups or self._groups).get(name)
        if chosen is None:
            return
        with self.server.atomic():
            while self._controls:
                self._remove(len(self._controls) - 1)
            for title, names in chosen:
                self._add(names, title)
        if self.preset.value != name:
            self.ctx.show(self.preset, name)

    def _add(self, names: tuple[str, ...], title: str | None) -> None:
        names = tuple(dict.fromkeys(n for n in names if n in self.columns))[:MAX_SERIES]
        if not names or len(self._controls) >= MAX_PLOTS:
            return
        ctx, api = self.ctx, self.server.gui
        title = title or ", ".join(names)
        with self.tab:
            folder = api.add_folder(title)
            with folder:
                chart = self._chart(title, names, order=None)
                add = ctx.add(
                    api, ADD_SERIES_TO, choices=(ADD_SERIES, *self.columns), value=ADD_SERIES
                )
                drop = ctx.add(api, REMOVE_SERIES, choices=names)
                remove = ctx.add(api, REMOVE_PLOT, icon=viser.Icon.TRASH)
        controls = _PlotControls(folder, chart, add, drop, remove)
        add.on_update(self._quiet(lambda e, c=controls: self._queue_add_series(c, e)))
        drop.on_click(self._quiet(lambda e, c=controls: self._queue_drop_series(c)))
        remove.on_click(self._quiet(lambda e, c=controls: self._queue(lambda: self._drop(c))))
        self._controls.append(controls)
        self.plots.append((chart, names))

    def _chart(self, title: str, names: tuple[str, ...], order: float | None) -> Any:
        series = [uplot.Series(label=PLOT_X_LABEL)]
        for i, n in enumerate(names):
            series.append(uplot.Series(label=n, stroke=PALETTE[i % len(PALETTE)], width=1.5))
        y = (
            uplot.Scale(auto=False, range=(-1.1, 1.1))
            if unit_range(names)
            else uplot.Scale(auto=True)
        )
        return self.server.gui.add_uplot(
            data=plot_data(np.zeros((0, 0)), (), names, 0.0, dt=self.ctx.loop.dt),
            series=tuple(series),
            title=title,
            scales={"x": uplot.Scale(time=False, auto=True), "y": y},
            legend=uplot.Legend(show=True),
            height=PLOT_HEIGHT_PX,
            order=order,
        )

    def _queue_add_series(self, controls: _PlotControls, event: Any) -> None:
        name = self.ctx.controls.event_value(event)
        if name == ADD_SERIES:
            return
        self._queue(lambda: self._change(controls, lambda names: (*names, name)))

    def _queue_drop_series(self, controls: _PlotControls) -> None:
        name = controls.drop.value
        self._queue(
            lambda: self._change(controls, lambda names: tuple(n for n in names if n != name))
        )

    def _change(self, controls: _PlotControls, how: Callable[[tuple[str, ...]], tuple]) -> None:
        if controls not in self._controls:
            return  # removed meanwhile
        index = self._controls.index(controls)
        self._set_series(index, how(self.plots[index][1]))

    def _set_series(self, index: int, names: tuple[str, ...]) -> None:
        if not 0 <= index < len(self._controls):
            return
        names = tuple(dict.fromkeys(n for n in names if n in self.columns))[:MAX_SERIES]
        controls = self._controls[index]
        if not names or names == self.plots[index][1]:
            self.ctx.show(controls.add, ADD_SERIES)
            return
        title = ", ".join(names)
        with self.server.atomic():
            self.ctx.controls.forget(controls.chart)
            controls.chart.remove()
            with controls.folder:  # above its controls again
                controls.chart = self._chart(title, names, order=controls.add.order - 0.5)
            controls.folder.label = title
            controls.drop.options = names
            self.ctx.controls.respec(controls.drop, names)
            self.ctx.show(controls.add, ADD_SERIES)
        self.plots[index] = (controls.chart, names)

    def _remove(self, index: int) -> None:
        if 0 <= index < len(self._controls):
            self._drop(self._controls[index])

    def _drop(self, controls: _PlotControls) -> None:
        if controls not in self._controls:
            return
        index = self._controls.index(controls)
        for handle in (controls.add, controls.drop, controls.remove):
            self.ctx.controls.forget(handle)
        controls.folder.remove()
        del self._controls[index]
        del self.plots[index]
