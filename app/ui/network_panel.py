"""The network's own panel, docked at the left of the page: the live diagram, the quantities
that show what an edit does (the CPG's frequency and the legs' phase, the MRC's switching
levels), and the CPG's phase plot.

:class:`NetworkPanel` is built by :class:`app.ui.network_editor.NetworkEditor` beside the
controls that change the network, and shown by it a few times a second; the diagram marks the
element those controls have chosen.
"""

from __future__ import annotations

import html
import math
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import viser

from app.sim import network_edits as net
from app.ui.network_diagram import Marks, layout, network_svg, phase_svg

if TYPE_CHECKING:
    from app.sim.state import Snapshot

NETWORK_PANEL_PX = 620  # wide enough for the diagram's labels at about 1:1
PHASE_WINDOW_S = 3.0  # the CPG phase plot shows about two and a half cycles


def live_html(snap: Snapshot, rhythm: net.Rhythm, levels: tuple[float, float] | None) -> str:
    """The quantities that show an edit's effect: the CPG's frequency and the legs' phase
    (measured since the network last changed), the MRC's switching levels (computed from the
    current weights)."""
    view = snap.network.view
    f, lead = rhythm.frequency_hz, rhythm.lead_deg
    if "CPG" not in snap.network.groups:
        cpg = "no CPG in this controller"
    elif math.isfinite(f):
        span = (
            f"the last {rhythm.seconds:.1f} s"
            if snap.clock.sim_time - snap.network.since > rhythm.seconds + 2 * snap.clock.dt
            else f"the {rhythm.seconds:.1f} s since the network last changed"
        )
        cpg = f"<b>{f:.3f} Hz</b> (a cycle every {1 / f:.2f} s), measured over {span}"
    else:
        cpg = "measuring... (needs a cycle and a half since the last change)"
    if math.isfinite(lead):
        legs = f"M5 leads M3 by <b>{lead:+.0f}°</b>"
    else:
        legs = "legs still (set I3 = 1, legs, to see their phase)"
    if not view.editable or not {"H1", "H2"} <= set(view.names):
        mrc = "no MRC in this controller"
    elif levels is None:
        mrc = "computing..."
    else:
        on, off = levels
        if math.isnan(on) and math.isnan(off):
            mrc = "H1 never switches"
        elif math.isnan(on):
            mrc = f"H1 never turns on below I1 = 1; off below I1 = {off:+.2f}"
        elif math.isnan(off):
            mrc = f"H1 turns on at I1 = {on:+.2f} and then stays on (latches)"
        else:
            mrc = (
                f"H1 turns on at I1 = <b>{on:+.2f}</b>, off at I1 = <b>{off:+.2f}</b> "
                f"(hysteresis {on - off:.2f})"
            )

    def attr(x: float | None) -> str:
        return "nan" if x is None or not math.isfinite(x) else f"{x:.5g}"

    level_on, level_off = levels if levels is not None else (None, None)
    return (
        f'<div id="lab-live" data-cpg-hz="{attr(f)}" data-lead-deg="{attr(lead)}" '
        f'data-mrc-on="{attr(level_on)}" data-mrc-off="{attr(level_off)}" '
        f'data-version="{view.version}" '
        'style="font-family:sans-serif;font-size:0.85em;line-height:1.5">'
        f"<b>{html.escape(view.name)}</b>"
        f"<br/><b>CPG:</b> {cpg}<br/><b>Legs:</b> {legs}<br/><b>MRC:</b> {mrc}</div>"
    )


class NetworkPanel:
    """The docked *Network* panel: live quantities, the diagram, the phase plot."""

    def __init__(
        self,
        api: viser.GuiApi,
        snap: Snapshot,
        plot_rows: Callable[[], tuple[Any, np.ndarray, dict[str, int], float]],
        selected: net.Key,
    ) -> None:
        self.plot_rows = plot_rows  # the rows the plots show (the live window or a recorded one)
        self.levels = net.SwitchLevels()
        self._layout_key: tuple[Any, ...] | None = None
        self._positions: dict[str, tuple[float, float]] = {}
        self.panel = api.add_panel()
        with self.panel.add_tab("Network", viser.Icon.TOPOLOGY_STAR_3):
            self.live = api.add_html(live_html(snap, net.Rhythm(math.nan, math.nan, 0.0), None))
            self.diagram = api.add_html(self._diagram_html(snap, selected))
            self.phase = api.add_html(self._phase_html(snap))
        self.panel.dock_left()
        self.panel.set_width(NETWORK_PANEL_PX)
        # Minimised to a strip at the left edge: open, beside the plots and the control panel it
        # would leave a 1280-pixel-wide window no room for the 3D view.
        self.panel.minimize()

    def publish(self, snap: Snapshot, selected: net.Key) -> None:
        """The live quantities, the diagram (marking ``selected``) and the phase plot."""
        view = snap.network.view
        _, rows, index, _ = self.plot_rows()
        rhythm = net.rhythm(rows, index, snap.network.since, 1.0 / snap.clock.dt)
        levels = self.levels.get(view) if view.editable else None
        self.live.content = live_html(snap, rhythm, levels)
        self.diagram.content = self._diagram_html(snap, selected)
        self.phase.content = self._phase_html(snap)

    def _diagram_html(self, snap: Snapshot, selected: net.Key) -> str:
        view = snap.network.view
        removed = tuple((s.source, s.target, s.weight) for s in view.removed)
        synapses = frozenset((s, t) for s, t, _ in snap.network.connections)
        key = (tuple(snap.network.groups.items()), synapses, removed)
        if key != self._layout_key:
            self._layout_key = key
            self._positions = layout(snap.network.groups, (*snap.network.connections, *removed))
        kinds: dict[str, set[net.Key]] = {"changed": set(), "added": set(), "biases": set()}
        for source, target, old, new in view.changes:
            if source == net.BIAS:
                kinds["biases"].add((source, target))
            elif old is None:
                kinds["added"].add((source, target))
            elif new is not None:
                kinds["changed"].add((source, target))
        marks = Marks(
            changed=frozenset(kinds["changed"]),
            added=frozenset(kinds["added"]),
            removed=removed,
            biases=frozenset(n for _, n in kinds["biases"]),
            selected=selected if view.editable else None,
        )
        groups, connections, activity = with_detector(snap)
        if groups is not snap.network.groups:
            key = (
                tuple((k, tuple(v)) for k, v in groups.items()),
                frozenset((s, t) for s, t, _ in connections),
                removed,
            )
            if key != self._detector_key:
                self._detector_key = key
                self._detector_positions = layout(groups, (*connections, *removed))
            positions = self._detector_positions
        else:
            positions = self._positions
        return network_svg(groups, connections, activity, positions, marks=marks)

    _detector_key: Any = None
    _detector_positions: Any = None

    def _phase_html(self, snap: Snapshot) -> str:
        cpg = tuple(snap.network.groups.get("CPG", ()))
        if len(cpg) < 2:
            return "<p style='font-size:0.8em'>CPG phase plot: no CPG in this controller.</p>"
        _, data, index, _ = self.plot_rows()
        n = max(2, int(PHASE_WINDOW_S / snap.clock.dt))
        x = data[-n:, index[cpg[0]]] if cpg[0] in index else np.zeros(0)
        y = data[-n:, index[cpg[1]]] if cpg[1] in index else np.zeros(0)
        return (
            "<div style='font-size:0.8em;font-family:sans-serif'><b>CPG phase plot</b>: the "
            "two oscillator outputs against each other; a circle means a steady rhythm.</div>"
            + phase_svg(x, y, (cpg[0], cpg[1]))
        )

    def close(self) -> None:
        self.levels.close()


def with_detector(
    snap: Snapshot,
) -> tuple[Mapping[str, Sequence[str]], Sequence[tuple[str, str, float]], Mapping[str, float]]:
    """The diagram's groups, synapses and activity with the damage detector's neurons D1..D9
    and the learned synapses onto M2 (``robot.damage``), when the simulation has them."""
    state = snap.damage
    net_state = snap.network
    if state is None:
        return net_state.groups, net_state.connections, net_state.activity
    from neuro.weights import DETECTOR_NEURONS

    names = tuple(n for n, _, _ in DETECTOR_NEURONS)
    groups = {**dict(net_state.groups), "detector": names}
    learned = [
        (key.split(" -> ")[0], key.split(" -> ")[1], float(w)) for key, w in state.weights.items()
    ]
    activity = dict(net_state.activity)
    for name, part, _ in DETECTOR_NEURONS:
        activity[name] = float(state.detector.get(part, 0.0))
    return groups, (*net_state.connections, *learned), activity
