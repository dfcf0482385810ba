"""A live drawing of the neural network in the spirit of the paper's Fig. 2, as SVG.

Inputs sit on the left, motor neurons on the right and the hidden modules (MRC, VRN, CPG,
PSN and the gating neurons) in labelled boxes between them. Every synapse is drawn (green
excitatory, red inhibitory, width growing with |weight|) and every neuron is filled by its
current output: blue for -1, white for 0, red for +1.
"""

from __future__ import annotations

import html
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

WIDTH, HEIGHT = 720, 606  # for the network panel, about 600-800 px wide
NEURON_R = 11.0
# Three columns between the inputs (top row) and the motor neurons (bottom row), as the
# signals flow: obstacle memory and rear-wheel steering on the left, the gates in the middle,
# the oscillator and the step direction on the right; the push-pull pairs that drive each motor
# sit in one row just above their motor. Boxes: x, y, width, height in SVG units.
BOXES: dict[str, tuple[float, float, float, float]] = {
    "MRC": (8, 58, 228, 78),
    "VRN": (8, 148, 228, 236),
    "glue": (246, 58, 228, 96),
    "optional": (246, 166, 228, 70),
    "CPG": (484, 58, 228, 78),
    "PSN": (484, 148, 228, 296),
    "drivers": (8, 456, 704, 58),
    "detector": (246, 248, 228, 84),
}
BOX_TITLES = {
    "MRC": "MRC: obstacle memory",
    "CPG": "CPG: oscillator",
    "VRN": "VRN: rear wheel steering",
    "PSN": "PSN: step direction",
    "glue": "gates (wheels / legs / body)",
    "optional": "optional synapses",
    "drivers": "motor drivers: push-pull pairs, switched by the gates",
    "detector": "damage detector (D -> M2: learned)",
}
INPUT_Y, MOTOR_Y = 32.0, 556.0
DRIVER_Y = 492.0
INPUT_X = {"I1": 66.0, "I2": 178.0, "I3": 306.0, "I4": 414.0, "I5": 598.0}
# The proprioceptive inputs a network uses share the input row, in the gaps between I1..I5,
# the wheels' on the left (above the wheel motors), the legs' on the right.
PROPRIO_X = {"P4": 20.0, "P2": 122.0, "P6": 242.0, "P7": 360.0, "P5": 506.0, "P1": 552.0,
             "P3": 660.0}  # fmt: skip
# Motors grouped by what they move: wheels (left, rear, right), body, legs (left, rear, right).
MOTOR_ORDER = ("M4", "M2", "M6", "M7", "M5", "M1", "M3")
DRIVER_SPACING = 30.0
INPUT_LABELS = {
    "I1": "left IR",
    "I2": "right IR",
    "I3": "legs",
    "I4": "dormant",
    "I5": "step left",
}
MOTOR_LABELS = {
    "M1": "rear leg",
    "M2": "rear wheel",
    "M3": "right leg",
    "M4": "left wheel",
    "M5": "left leg",
    "M6": "right wheel",
    "M7": "body",
}
# Synapses: the paper's (green excitatory, red inhibitory), changed from the paper's (orange),
# added (orange, dashed), the paper's that were removed (grey, dotted); the selected one on top.
EXCITATORY, INHIBITORY = "#2e8b57", "#c0392b"
CHANGED, REMOVED, SELECTED = "#e67e22", "#8a8a8a", "#6a1b9a"

Layout = dict[str, tuple[float, float]]


@dataclass(frozen=True)
class Marks:
    """What the diagram shows besides the network: changes from the paper and the selection.

    ``changed``: synapses ``(source, target)`` whose weight differs from the paper's;
    ``added``: synapses the paper's network lacks; ``removed``: the paper's synapses
    ``(source, target, weight)`` this network lacks; ``biases``: neurons whose bias differs;
    ``selected``: a synapse ``(source, target)`` or ``("bias", neuron)``.
    """

    changed: frozenset[tuple[str, str]] = frozenset()
    added: frozenset[tuple[str, str]] = frozenset()
    removed: tuple[tuple[str, str, float], ...] = ()
    biases: frozenset[str] = frozenset()
    selected: tuple[str, str] | None = None


def _depths(names: Sequence[str], connections: Iterable[tuple[str, str, float]]) -> dict[str, int]:
    """Feed-forward depth of each neuron inside its group; neurons on a loop stay at depth 0."""
    inside = set(names)
    edges = {(s, t) for s, t, _ in connections if s in inside and t in inside and s != t}
    incoming = {n: {s for s, t in edges if t == n} for n in names}
    depth = dict.fromkeys(names, 0)
    done: set[str] = set()
    frontier = [n for n in names if not incoming[n]]
    while frontier:
        n = frontier.pop(0)
        done.add(n)
        for s, t in edges:
            if s == n and t not in done:
                depth[t] = max(depth[t], depth[n] + 1)
                if incoming[t] <= done:
                    frontier.append(t)
    return depth


def drivers(
    groups: Mapping[str, Sequence[str]], connections: Sequence[tuple[str, str, float]]
) -> dict[str, str]:
    """Neurons of the gates and the optional synapses that feed exactly one motor neuron and
    nothing else, with that motor: the push-pull pairs, drawn above their motor."""
    motors = set(groups.get("motor", ()))
    out: dict[str, set[str]] = {}
    for s, t, _ in connections:
        out.setdefault(s, set()).add(t)
    found = {}
    for group in ("glue", "optional"):
        for n in groups.get(group, ()):
            targets = out.get(n, set())
            if len(targets) == 1 and targets <= motors:
                found[n] = next(iter(targets))
    return found


def _in_box(box: tuple[float, float, float, float], rows: list[list[str]], pos: Layout) -> None:
    x0, y0, w, h = box
    for r, members in enumerate(rows):
        y = y0 + 22 + (h - 28) * (r + 0.5) / len(rows)
        for i, n in enumerate(members):
            pos[n] = (x0 + w * (i + 0.5) / len(members), y)


def layout(
    groups: Mapping[str, Sequence[str]], connections: Sequence[tuple[str, str, float]]
) -> Layout:
    """Position (x, y) of every neuron, in SVG units."""
    pos: Layout = {}
    inputs = list(groups.get("input", ()))
    for i, n in enumerate(inputs):
        x = INPUT_X.get(n, 20 + (WIDTH - 40) * (i + 0.5) / max(1, len(inputs)))
        pos[n] = (x, INPUT_Y)
    for n in groups.get("proprioception", ()):
        pos[n] = (PROPRIO_X.get(n, 700.0), INPUT_Y)
    motors = list(groups.get("motor", ()))
    order = [m for m in MOTOR_ORDER if m in motors] + [m for m in motors if m not in MOTOR_ORDER]
    for i, n in enumerate(order):
        pos[n] = (8 + (WIDTH - 16) * (i + 0.5) / max(1, len(order)), MOTOR_Y)
    driving = drivers(groups, connections)
    for motor in order:
        pair = [n for n, m in driving.items() if m == motor]
        x = pos[motor][0]
        for i, n in enumerate(pair):
            pos[n] = (x + DRIVER_SPACING * (i - (len(pair) - 1) / 2), DRIVER_Y)
    per_row = int(BOXES["MRC"][2] // (2.4 * NEURON_R))
    for group, names in groups.items():
        names = [n for n in names if n not in pos]
        if group in ("input", "motor") or not names:
            continue
        depth = _depths(names, connections)
        layers: dict[int, list[str]] = {}
        for n in names:
            layers.setdefault(depth[n], []).append(n)
        # A layer wider than the box wraps onto extra rows.
        rows: list[list[str]] = []
        for d in sorted(layers):
            members = layers[d]
            rows.extend(members[i : i + per_row] for i in range(0, len(members), per_row))
        _in_box(BOXES.get(group, BOXES["glue"]), rows, pos)
    return pos


def activity_color(value: float) -> str:
    """Blue (-1) through white (0) to red (+1); grey when unknown."""
    if not np.isfinite(value):
        return "#bbbbbb"
    v = float(np.clip(value, -1.0, 1.0))
    blue, red, white = np.array([33, 102, 172]), np.array([178, 24, 43]), np.array([247, 247, 247])
    c = white + (red - white) * v if v >= 0 else white + (blue - white) * -v
    r, g, b = (int(round(x)) for x in c)
    return f"#{r:02x}{g:02x}{b:02x}"


def _line(
    x1: float, y1: float, x2: float, y2: float, color: str, width: float, style: str, tip: str
) -> str:
    """A synapse; a self-connection is a loop above its neuron."""
    inner = f"<title>{html.escape(tip)}</title>"
    if (x1, y1) == (x2, y2):
        return (
            f'<circle cx="{x1:.1f}" cy="{y1 - NEURON_R:.1f}" r="{NEURON_R * 0.7:.1f}" '
            f'fill="none" stroke="{color}" stroke-width="{width:.2f}" {style}>{inner}</circle>'
        )
    return (
        f'<line x1="{x1:.1f}" y1="{y1:.1f}" x2="{x2:.1f}" y2="{y2:.1f}" stroke="{color}" '
        f'stroke-width="{width:.2f}" {style}>{inner}</line>'
    )


def network_svg(
    groups: Mapping[str, Sequence[str]],
    connections: Sequence[tuple[str, str, float]],
    activity: Mapping[str, float],
    positions: Layout | None = None,
    title: str = "",
    marks: Marks | None = None,
) -> str:
    """The whole diagram as one SVG string: every synapse (``data-synapse="S>T"``, with a
    ``data-change`` of ``changed``, ``added`` or ``removed`` where it differs from the paper's)
    and every neuron (``data-neuron``)."""
    pos = positions if positions is not None else layout(groups, connections)
    marks = marks or Marks()
    parts = _legend(title)
    parts += _boxes(groups, connections, pos)
    parts += _synapses(connections, pos, marks)
    parts += _neurons(activity, pos, marks)
    parts.append("</svg>")
    return "".join(parts)


def _legend(title: str) -> list[str]:
    """The opening of the SVG, the colour legend and the title."""
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {WIDTH} {HEIGHT}" '
        'style="width:100%;height:auto;font-family:sans-serif" id="network-diagram">'
    ]
    parts.append(
        f'<text x="6" y="{HEIGHT - 6}" font-size="10.5" fill="#444">'
        f'<tspan fill="{EXCITATORY}">green</tspan> excitatory, '
        f'<tspan fill="{INHIBITORY}">red</tspan> inhibitory, '
        f'<tspan fill="{CHANGED}">orange</tspan> changed (dashed: added), '
        f'<tspan fill="{REMOVED}">grey dotted</tspan> removed; neuron: '
        '<tspan fill="#2166ac">blue -1</tspan>, white 0, <tspan fill="#b2182b">red +1</tspan>'
        "</text>"
    )
    if title:
        parts.append(
            f'<text x="{WIDTH - 4}" y="10" font-size="10" fill="#444" '
            f'text-anchor="end">{html.escape(title)}</text>'
        )
    return parts


def _boxes(
    groups: Mapping[str, Sequence[str]], connections: Sequence[tuple[str, str, float]], pos: Layout
) -> list[str]:
    """A titled box behind each module that has neurons in it."""
    parts: list[str] = []
    shown = set(groups)
    if any(n in pos and pos[n][1] == DRIVER_Y for n in drivers(groups, connections)):
        shown.add("drivers")
    for group in BOXES:
        if group not in shown or (group != "drivers" and not _boxed(group, groups, pos)):
            continue
        x, y, w, h = BOXES[group]
        parts.append(
            f'<rect x="{x}" y="{y}" width="{w}" height="{h}" rx="6" fill="#f4f6fb" '
            'stroke="#9aa5c0"/>'
            f'<text x="{x + 5}" y="{y + 14}" font-size="11.5" fill="#334">'
            f"{html.escape(BOX_TITLES.get(group, group))}</text>"
        )
    return parts


def _synapses(
    connections: Sequence[tuple[str, str, float]], pos: Layout, marks: Marks
) -> list[str]:
    """Every synapse as a line: the paper's faint, the changed over them, the chosen on top."""
    plain: list[str] = []
    changed: list[str] = []
    on_top: list[str] = []
    for s, t, w in connections:
        if s not in pos or t not in pos:
            continue
        key = (s, t)
        width = 0.6 + min(2.6, abs(w) / 3.0)
        (x1, y1), (x2, y2) = pos[s], pos[t]
        tip = f"{s} → {t}: weight {w:.4g}"
        attrs = f'data-synapse="{html.escape(s)}&gt;{html.escape(t)}"'
        if key in marks.added:
            color, style, bucket = CHANGED, f'stroke-dasharray="6 3" {attrs}', changed
            style, tip, width = style + ' data-change="added"', tip + " (added)", width + 0.8
        elif key in marks.changed:
            color, style, bucket = CHANGED, f'{attrs} data-change="changed"', changed
            tip, width = tip + " (changed)", width + 0.8
        else:
            color = EXCITATORY if w >= 0 else INHIBITORY
            style, bucket = f'opacity="0.5" {attrs}', plain
        if key == marks.selected:  # on top of everything, on a halo
            on_top.append(_line(x1, y1, x2, y2, SELECTED, width + 3.0, 'opacity="0.5"', tip))
            bucket = on_top
        bucket.append(_line(x1, y1, x2, y2, color, width, style, tip))
    for s, t, w in marks.removed:
        if s in pos and t in pos:
            (x1, y1), (x2, y2) = pos[s], pos[t]
            attrs = f'data-synapse="{html.escape(s)}&gt;{html.escape(t)}" data-change="removed"'
            changed.append(
                _line(
                    x1,
                    y1,
                    x2,
                    y2,
                    REMOVED,
                    1.4,
                    f'stroke-dasharray="2 3" {attrs}',
                    f"{s} → {t}: removed (the paper's weight {w:.4g})",
                )
            )
    return plain + changed + on_top


def _neurons(activity: Mapping[str, float], pos: Layout, marks: Marks) -> list[str]:
    """Every neuron as a circle coloured by its output, inputs and motors labelled."""
    parts: list[str] = []
    selected_neuron = marks.selected[1] if marks.selected and marks.selected[0] == "bias" else None
    for n, (x, y) in pos.items():
        value = activity.get(n, float("nan"))
        fill = activity_color(value)
        ring, ring_w = "#333", 0.9
        if n in marks.biases:
            ring, ring_w = CHANGED, 3.0
        if n == selected_neuron:
            ring, ring_w = SELECTED, 3.5
        parts.append(
            f'<g><title>{n}: output {value:+.3f}</title><circle cx="{x:.1f}" cy="{y:.1f}" '
            f'r="{NEURON_R}" fill="{fill}" stroke="{ring}" stroke-width="{ring_w}" '
            f'data-neuron="{n}"/><text x="{x:.1f}" y="{y + 3.5:.1f}" font-size="9.5" '
            f'text-anchor="middle">{n}</text></g>'
        )
        label = INPUT_LABELS.get(n) if n in INPUT_LABELS else MOTOR_LABELS.get(n)
        if label and y in (INPUT_Y, MOTOR_Y):
            ty = y - NEURON_R - 4 if y == INPUT_Y else y + NEURON_R + 13
            parts.append(
                f'<text x="{x:.1f}" y="{ty:.1f}" font-size="10.5" fill="#555" '
                f'text-anchor="middle">{label}</text>'
            )
    return parts


def _boxed(group: str, groups: Mapping[str, Sequence[str]], pos: Layout) -> bool:
    """Whether any neuron of ``group`` sits in its box (drivers sit in their own row)."""
    return any(n in pos and pos[n][1] not in (DRIVER_Y,) for n in groups.get(group, ()))


def phase_svg(x: np.ndarray, y: np.ndarray, labels: tuple[str, str] = ("H11", "H12")) -> str:
    """Phase portrait of the two CPG outputs: the recent path and the current point."""
    size, pad = 200, 22

    def sx(v: np.ndarray) -> np.ndarray:
        return pad + (np.clip(v, -1.05, 1.05) + 1.05) / 2.1 * (size - 2 * pad)

    def sy(v: np.ndarray) -> np.ndarray:
        return size - sx(v)

    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {size} {size}" '
        'style="width:60%;max-width:240px;height:auto;font-family:sans-serif" id="cpg-phase">',
        f'<rect x="{pad}" y="{pad}" width="{size - 2 * pad}" height="{size - 2 * pad}" '
        'fill="#fafafa" stroke="#999"/>',
        f'<line x1="{size / 2}" y1="{pad}" x2="{size / 2}" y2="{size - pad}" stroke="#ddd"/>',
        f'<line x1="{pad}" y1="{size / 2}" x2="{size - pad}" y2="{size / 2}" stroke="#ddd"/>',
        f'<text x="{size / 2}" y="{size - 6}" font-size="10" text-anchor="middle">'
        f"{labels[0]}</text>",
        f'<text x="8" y="{size / 2}" font-size="10" transform="rotate(-90 8 {size / 2})" '
        f'text-anchor="middle">{labels[1]}</text>',
    ]
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if len(x) >= 2:
        pts = " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(sx(x), sy(y), strict=True))
        parts.append(f'<polyline points="{pts}" fill="none" stroke="#2166ac" stroke-width="1.2"/>')
    if len(x):
        parts.append(
            f'<circle cx="{sx(x[-1:])[0]:.1f}" cy="{sy(y[-1:])[0]:.1f}" r="4" fill="#b2182b"/>'
        )
    parts.append("</svg>")
    return "".join(parts)
