"""The status line over the control panel: the robot's mode, time, real-time factor, IR
readings, inputs, the controller and arena, notes and warnings, and the second robot."""

from __future__ import annotations

import html
from typing import Any

from app.sim.presets import PRESETS
from app.sim.requests import INPUT_NAMES
from app.sim.state import Snapshot

MODE_COLORS = {
    "dormant": "#7f7f7f",
    "transforming": "#e69f00",
    "wheeled": "#0072b2",
    "legged": "#009e73",
    "tipped": "#d55e00",
}


def sensor_label(name: str) -> str:
    """A rangefinder's model name as a reader says it: "ir_left" -> "left IR"."""
    words = name.replace("_", " ").split()
    if words and words[0].lower() == "ir":
        return " ".join([*words[1:], "IR"])
    return " ".join(words)


def status_html(snap: Snapshot) -> str:
    """The status line: mode, time, real-time factor, IR readings, warnings."""
    color = MODE_COLORS.get(snap.mode, "#444")
    state = "running" if snap.clock.running else "paused"
    if snap.view != "live":  # a recorded row: "replay of FILE", "rewound 3.2 s into run 1"
        state = html.escape(snap.view_note or snap.view)
    ir = " · ".join(
        f"{html.escape(sensor_label(n))} {d:.2f} m"
        if d >= 0
        else f"{html.escape(sensor_label(n))} clear"
        for n, d in zip(snap.ir.names, snap.ir.distance, strict=True)
    )
    inputs = " ".join(
        f"{n}={v:+.2f}" for n, v in zip(INPUT_NAMES, snap.network.inputs, strict=False)
    )
    lines = [
        f'<div id="lab-status" data-mode="{html.escape(snap.mode)}" '
        f'data-periods="{snap.clock.total_steps}" data-clock="{snap.clock.wall_time:.4f}" '
        f'data-late="{snap.clock.late_s:.4f}" data-view="{html.escape(snap.view)}" '
        f'data-time="{snap.clock.sim_time:.4f}" '
        f'style="font-family:sans-serif;font-size:0.85em;line-height:1.5">'
        f'<b>Mode:</b> <span id="lab-mode" style="background:{color};color:white;'
        f'padding:1px 6px;border-radius:4px">{html.escape(snap.mode)}</span> '
        f"&nbsp;<b>t</b> = {snap.clock.sim_time:.2f} s ({state})"
        f"&nbsp; <b>real-time factor</b> {snap.clock.rtf:.2f} (target {snap.clock.speed:.2f})",
        f"<br/><b>IR:</b> {ir or 'no sensors'}",
        f"<br/><b>Inputs:</b> <code>{inputs}</code>"
        + (" (I1/I2 from IR)" if snap.network.autonomous else ""),
        f"<br/><b>Controller:</b> {html.escape(snap.network.controller_name)}; arena "
        f"{html.escape(snap.settings.arena)}, wheels {html.escape(snap.settings.wheels)}, "
        f"mechanics {html.escape(snap.settings.mechanics)}"
        + (' <span id="lab-rebuilding">(rebuilding the model)</span>' if snap.rebuilding else ""),
    ]
    if snap.note:
        lines.append(f'<br/><b>Robot:</b> <span id="lab-note">{html.escape(snap.note)}</span>')
    if snap.preset.name:
        lines.append(
            f"<br/><b>Preset</b> {html.escape(PRESETS[snap.preset.name].title)}: "
            f"{html.escape(snap.preset.phase)} ({snap.preset.elapsed:.1f} / "
            f"{PRESETS[snap.preset.name].duration_s:.0f} s)"
        )
    if snap.clock.behind:
        lines.append(
            '<br/><span id="lab-warning" style="color:#b00;font-weight:bold">'
            "&#9888; The simulation cannot keep up with real time at this speed "
            f"(running at {snap.clock.rtf:.2f}x instead of {snap.clock.speed:.2f}x).</span>"
        )
    lines.append(status_line(snap))  # the second robot, if any
    lines.append("</div>")
    return "".join(lines)


def status_line(snap: Any) -> str:
    """The status's line about the second robot ("" without one, or for a recorded row)."""
    view = snap.compare
    if view is None or snap.view != "live":
        return ""
    color = MODE_COLORS.get(view.mode, "#444")
    inputs = " (I1/I2 from its own IR)" if view.autonomous else ""
    return (
        f'<br/><b>Second robot</b> (orange ghost): <span id="lab-compare-mode" '
        f'data-mode="{html.escape(view.mode)}" style="background:{color};color:white;'
        f'padding:1px 6px;border-radius:4px">{html.escape(view.mode)}</span> '
        f"{html.escape(view.label)}; wheels {html.escape(view.wheels)}, mechanics "
        f"{html.escape(view.mechanics)}{inputs}"
    )
