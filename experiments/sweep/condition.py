"""A point of a sweep's grid (:class:`Condition`): what a trial's spec is made of, and the
identity under which its trials are stored."""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Condition:
    """One point of a grid."""

    experiment: str
    controller: str
    network: str  # the network file's name, "" for the built-in controllers
    network_sha: str  # sha256 (16 hex) of the network file, ""
    wheels: str
    mechanics: str
    angle_deg: float  # NaN where the experiment has no angle
    seconds: float
    without: tuple[str, ...] = ()
    weights: tuple[tuple[tuple[str, str], float], ...] = ()
    biases: tuple[tuple[str, float], ...] = ()

    @property
    def id(self) -> str:
        """16 hex digits of the condition's parameters (the file's content, not its name)."""
        key = [
            self.experiment,
            self.controller,
            self.network_sha,
            self.wheels,
            self.mechanics,
            None if math.isnan(self.angle_deg) else repr(float(self.angle_deg)),
            repr(float(self.seconds)),
            sorted(self.without),
            sorted([f"{s}>{t}", repr(float(w))] for (s, t), w in self.weights),
            sorted([n, repr(float(b))] for n, b in self.biases),
        ]
        return hashlib.sha256(json.dumps(key).encode()).hexdigest()[:16]
