"""Named edits of the paper's network for teaching: each shows what one group of synapses
does. Apply one with ``Controller(**TEACHING[name])`` or ``ctrl.edit(**TEACHING[name])``."""

from __future__ import annotations

import math
from typing import Any

from neuro import weights as table

Key = tuple[str, str]


def cpg_weights(angle_scale: float = 1.0, gain_scale: float = 1.0) -> dict[Key, float]:
    """The CPG's four synapses as an SO(2) rotation ``gain * [[cos a, sin a], [-sin a, cos
    a]]`` with the paper's gain (1.55) and angle (0.26 rad) scaled. The angle sets the
    frequency (about ``a / 2 pi`` cycles per update once it is well above the tanh's damping),
    the gain above 1 keeps the oscillation alive."""
    gain = math.hypot(table.CPG_DIAG, table.CPG_OFF) * gain_scale
    angle = math.atan2(table.CPG_OFF, table.CPG_DIAG) * angle_scale
    c, s = gain * math.cos(angle), gain * math.sin(angle)
    return {("H11", "H11"): c, ("H12", "H12"): c, ("H12", "H11"): s, ("H11", "H12"): -s}


TEACHING: dict[str, dict[str, dict[Any, Any]]] = {
    "MRC without self-connections": {"weights": {("H1", "H1"): 0.0, ("H2", "H2"): 0.0}},
    "MRC with weak cross inhibition": {"weights": {("H2", "H1"): -1.0, ("H1", "H2"): -1.0}},
    "MRC with strong self-connections": {"weights": {("H1", "H1"): 8.0, ("H2", "H2"): 8.0}},
    "faster CPG (angle x1.5)": {"weights": cpg_weights(angle_scale=1.5)},
    "slower CPG (angle x0.8)": {"weights": cpg_weights(angle_scale=0.8)},
    "CPG that dies out (gain x0.6)": {"weights": cpg_weights(gain_scale=0.6)},
    "rear wheel off (VRN output cut)": {
        "weights": {("H27", "M2"): 0.0, ("H28", "M2"): 0.0},
    },
}
"""Teaching presets: a label and the edit it makes (keyword arguments of
:meth:`neuro.Controller.edit`)."""
