"""Scripted input schedules that replay the paper's experiments.

Each preset fixes the arena and start posture and then changes the controller inputs at given
simulated times, as described for Fig. 3 (simulated locomotion modes) and Fig. 4 (a: the
transformation, b: obstacle avoidance in a corner, c: sidestepping) of the paper. The paper does
not print the exact switching times; the ones here leave each phase long enough to watch.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Phase:
    start_s: float  # simulated seconds after the preset began
    label: str  # what the robot should be doing, shown in the status line
    inputs: dict[str, float]  # inputs changed at the start of this phase; others keep value


@dataclass(frozen=True)
class Preset:
    name: str
    title: str
    description: str
    arena: str
    posture: str  # start posture: "transformed" or "dormant"
    autonomous: bool  # IR sensors drive I1/I2
    duration_s: float
    phases: tuple[Phase, ...]


PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset(
            name="fig3",
            title="Fig. 3: wheels, legs, sidestep right and left",
            description=(
                "I1 = I2 = -1 (nothing seen), I4 = 0 (transformed). Drive forward on wheels, "
                "switch to legs (I3 = 1) and sidestep right (I5 = 0), then left (I5 = 1), then "
                "back to wheels."
            ),
            arena="flat",
            posture="transformed",
            autonomous=False,
            duration_s=30.0,
            phases=(
                Phase(0.0, "wheels forward", {"I1": -1, "I2": -1, "I3": 0, "I4": 0, "I5": 0}),
                Phase(6.0, "legs, sidestep right", {"I3": 1, "I5": 0}),
                Phase(14.0, "legs, sidestep left", {"I5": 1}),
                Phase(22.0, "back to wheels", {"I3": 0, "I5": 0}),
            ),
        ),
        Preset(
            name="fig4a",
            title="Fig. 4a: transformation from dormant",
            description=(
                "Start closed as a sphere (I4 = 1), then set I4 from 1 to 0 with the other "
                "inputs at 0: the body opens and the legs extend."
            ),
            arena="flat",
            posture="dormant",
            autonomous=False,
            duration_s=8.0,
            phases=(
                Phase(0.0, "dormant", {"I1": 0, "I2": 0, "I3": 0, "I4": 1, "I5": 0}),
                Phase(2.0, "transforming", {"I4": 0}),
            ),
        ),
        Preset(
            name="fig4b",
            title="Fig. 4b: obstacle avoidance in a corner",
            description=(
                "Wheels (I3 = I4 = I5 = 0) with the IR sensors driving I1/I2: the robot drives "
                "into a corner and makes one large turn thanks to the MRC's hysteresis."
            ),
            arena="corner",
            posture="transformed",
            autonomous=True,
            duration_s=20.0,
            phases=(Phase(0.0, "wheels, IR drives I1/I2", {"I3": 0, "I4": 0, "I5": 0}),),
        ),
        Preset(
            name="fig4c",
            title="Fig. 4c: sidestepping right on legs",
            description="I1 = I2 = -1, I3 = 1 (legs), I4 = I5 = 0: rhythmic sidestepping right.",
            arena="flat",
            posture="transformed",
            autonomous=False,
            duration_s=15.0,
            phases=(
                Phase(0.0, "legs, sidestep right", {"I1": -1, "I2": -1, "I3": 1, "I4": 0, "I5": 0}),
            ),
        ),
    )
}


def phase_at(preset: Preset, t: float) -> int:
    """Index of the phase active at ``t`` simulated seconds into the preset (0 before start)."""
    index = 0
    for i, phase in enumerate(preset.phases):
        if t + 1e-9 >= phase.start_s:
            index = i
    return index


def inputs_at(preset: Preset, t: float) -> dict[str, float]:
    """All inputs the schedule sets at time ``t`` (phases accumulate; later ones override)."""
    values: dict[str, float] = {}
    for phase in preset.phases[: phase_at(preset, t) + 1]:
        values.update({k: float(v) for k, v in phase.inputs.items()})
    return values
