"""A live drawing of the neural network in the spirit of the paper's Fig. 2, as SVG.

Inputs sit on the left, motor neurons on the right and the hidden modules (MRC, VRN, CPG,
PSN and the gating neurons) in labelled boxes between them. Every synapse is drawn (green
excitatory, red inhibitory, width growing with |weight|) and every neuron is filled by its
current output: blue for -1, white for 0, red for +1.
"""

from __future__ import annotations

import html
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

WIDTH, HEIGHT = 400, 516  # portrait, to fit the control panel at about 1:1
NEURON_R = 8.0
# Box of each hidden module: x, y, width, height in SVG units. Signals flow downwards, from
# the inputs (top row) to the motor neurons (bottom row), as the modules feed each other.
BOXES: dict[str, tuple[float, float, float, float]] = {
    "MRC": (8, 44, 188, 62),
    "glue": (204, 44, 188, 118),
    "VRN": (8, 114, 188, 168),
    "CPG": (204, 170, 188, 56),
    "optional": (8, 290, 188, 50),
    "PSN": (204, 234, 188, 204),
}
BOX_TITLES = {
    "MRC": "MRC: obstacle memory",
    "CPG": "CPG: oscillator",
    "VRN": "VRN: rear wheel",
    "PSN": "PSN: step direction",
    "glue": "gates (wheels / legs / body)",
    "optional": "optional synapses",
}
INPUT_Y, MOTOR_Y = 22.0, 468.0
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
    "M3": "leg",
    "M4": "wheel",
    "M5": "leg",
    "M6": "wheel",
    "M7": "body",
}

Layout = dict[str, tuple[float, float]]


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


def layout(
    groups: Mapping[str, Sequence[str]], connections: Sequence[tuple[str, str, float]]
) -> Layout:
    """Position (x, y) of every neuron, in SVG units."""
    pos: Layout = {}
    for row_y, key in ((INPUT_Y, "input"), (MOTOR_Y, "motor")):
        names = list(groups.get(key, ()))
        for i, n in enumerate(names):
            pos[n] = (20 + (WIDTH - 40) * (i + 0.5) / max(1, len(names)), row_y)
    per_row = int(BOXES["MRC"][2] // (2.6 * NEURON_R))
    for group, names in groups.items():
        if group in ("input", "motor") or not names:
            continue
        x0, y0, w, h = BOXES.get(group, BOXES["glue"])
        depth = _depths(names, connections)
        layers: dict[int, list[str]] = {}
        for n in names:
            layers.setdefault(depth[n], []).append(n)
        # A layer wider than the box wraps onto extra rows.
        rows: list[list[str]] = []
        for d in sorted(layers):
            members = layers[d]
            rows.extend(members[i : i + per_row] for i in range(0, len(members), per_row))
        for r, members in enumerate(rows):
            y = y0 + 20 + (h - 24) * (r + 0.5) / len(rows)
            for i, n in enumerate(members):
                pos[n] = (x0 + w * (i + 0.5) / len(members), y)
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


def network_svg(
    groups: Mapping[str, Sequence[str]],
    connections: Sequence[tuple[str, str, float]],
    activity: Mapping[str, float],
    positions: Layout | None = None,
    title: str = "",
) -> str:
    """The whole diagram as one SVG string."""
    pos = positions if positions is not None else layout(groups, connections)
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {WIDTH} {HEIGHT}" '
        'style="width:100%;height:auto;font-family:sans-serif" id="network-diagram">'
    ]
    parts.append(
        f'<text x="4" y="{HEIGHT - 4}" font-size="9" fill="#444">'
        '<tspan fill="#2e8b57">green</tspan> excitatory, <tspan fill="#c0392b">red</tspan> '
        'inhibitory synapse; neuron colour: <tspan fill="#2166ac">blue -1</tspan>, 0 white, '
        '<tspan fill="#b2182b">red +1</tspan></text>'
    )
    if title:
        parts.append(
            f'<text x="{WIDTH - 4}" y="10" font-size="9" fill="#444" '
            f'text-anchor="end">{html.escape(title)}</text>'
        )
    for group in groups:
        if group in BOXES and groups[group]:
            x, y, w, h = BOXES[group]
            parts.append(
                f'<rect x="{x}" y="{y}" width="{w}" height="{h}" rx="6" fill="#f4f6fb" '
                'stroke="#9aa5c0"/>'
                f'<text x="{x + 4}" y="{y + 12}" font-size="10" fill="#334">'
                f"{html.escape(BOX_TITLES.get(group, group))}</text>"
            )
    for s, t, w in connections:
        if s not in pos or t not in pos:
            continue
        color = "#2e8b57" if w >= 0 else "#c0392b"
        width = 0.4 + min(2.6, abs(w) / 3.0)
        (x1, y1), (x2, y2) = pos[s], pos[t]
        if s == t:
            parts.append(
                f'<circle cx="{x1}" cy="{y1 - NEURON_R}" r="{NEURON_R * 0.7:.1f}" fill="none" '
                f'stroke="{color}" stroke-width="{width:.2f}" opacity="0.7"/>'
            )
        else:
            parts.append(
                f'<line x1="{x1:.1f}" y1="{y1:.1f}" x2="{x2:.1f}" y2="{y2:.1f}" '
                f'stroke="{color}" stroke-width="{width:.2f}" opacity="0.45"/>'
            )
    for n, (x, y) in pos.items():
        value = activity.get(n, float("nan"))
        fill = activity_color(value)
        parts.append(
            f'<g><title>{n}: {value:+.3f}</title><circle cx="{x:.1f}" cy="{y:.1f}" '
            f'r="{NEURON_R}" fill="{fill}" stroke="#333" stroke-width="0.8" data-neuron="{n}"/>'
            f'<text x="{x:.1f}" y="{y + 3:.1f}" font-size="7" text-anchor="middle">{n}</text></g>'
        )
        label = INPUT_LABELS.get(n) if n in INPUT_LABELS else MOTOR_LABELS.get(n)
        if label and y in (INPUT_Y, MOTOR_Y):
            ty = y - NEURON_R - 3 if y == INPUT_Y else y + NEURON_R + 10
            parts.append(
                f'<text x="{x:.1f}" y="{ty:.1f}" font-size="9" fill="#555" '
                f'text-anchor="middle">{label}</text>'
            )
    parts.append("</svg>")
    return "".join(parts)


def phase_svg(x: np.ndarray, y: np.ndarray, labels: tuple[str, str] = ("H11", "H12")) -> str:
    """Phase portrait of the two CPG outputs: the recent path and the current point."""
    size, pad = 200, 22

    def sx(v: np.ndarray) -> np.ndarray:
        return pad + (np.clip(v, -1.05, 1.05) + 1.05) / 2.1 * (size - 2 * pad)

    def sy(v: np.ndarray) -> np.ndarray:
        return size - sx(v)

    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {size} {size}" '
        'style="width:60%;height:auto;font-family:sans-serif" id="cpg-phase">',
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
