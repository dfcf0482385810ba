"""Damage: how fast the neural detector finds a broken part, whether it raises false alarms in
normal behaviour, and whether learning (ICO + reward-modulated, :mod:`neuro.learning`) recovers
straight wheeling after a front wheel fails.

* **Latency**: per (part, damage kind), a robot runs the behaviour that commands the part
  (straight wheeling for the front wheels and the rear leg, autonomous wheeling into the corner
  for the IR sensors, turning for the rear wheel M2; the legged gait for the front legs;
  closing for the hinge), is damaged after 2 s, and the time until ``detect_<part>`` exceeds
  0.5 is measured (censored at 4 s), with any other part that fired.
* **False alarms**: periods with any detector output above 0.5 in healthy runs of the
  schedule of Fig. 3, a transformation, random inputs, the corner and the obstacle arena and
  pushes.
* **Recovery**: heading drift per metre of straight wheeling over a held-out 10 s, healthy,
  damaged, and damaged after ``LEARN_S`` of learning (learning off for the held-out part);
  the learning curve is the drift in 5 s windows while learning. One-sided exact Mann-Whitney
  tests (learned < damaged in |drift|), Holm-adjusted.
* **Behaviours** with the left front wheel M4 dead, healthy, damaged, and with the weights
  learned on straight wheeling: corner escape, contacts per minute in the obstacles arena; and
  sidestep speed with a front leg damaged (no learned synapse acts on the legs).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from experiments import fig3, stats
from experiments.report import Section, frame, new_figure, table, table_file
from experiments.schedule import check_seconds_scale, check_trials
from robot import ArenaConfig, Simulation, measure, metrics
from robot import trace as tr

STRAIGHT = (-1.0, -1.0, 0.0, 0.0, 0.0)
TURN = (1.0, -1.0, 0.0, 0.0, 0.0)
LEGS = (-1.0, -1.0, 1.0, 0.0, 0.0)
CLOSE = (-1.0, -1.0, 0.0, 1.0, 0.0)
#: (part, kind, amount, behaviour before, inputs after the damage, arena).
LATENCY_CASES = (
    ("M2", "dead", None, TURN, TURN, "flat"),
    ("M2", "jammed", None, TURN, TURN, "flat"),
    ("M2", "weak", 0.3, TURN, TURN, "flat"),
    ("M4", "dead", None, STRAIGHT, STRAIGHT, "flat"),
    ("M4", "jammed", None, STRAIGHT, STRAIGHT, "flat"),
    ("M4", "weak", 0.3, STRAIGHT, STRAIGHT, "flat"),
    ("M6", "dead", None, STRAIGHT, STRAIGHT, "flat"),
    ("M6", "jammed", None, STRAIGHT, STRAIGHT, "flat"),
    ("M1", "dead", None, STRAIGHT, STRAIGHT, "flat"),
    ("M1", "jammed", None, STRAIGHT, STRAIGHT, "flat"),
    ("M1", "weak", 0.3, STRAIGHT, STRAIGHT, "flat"),
    ("M3", "dead", None, LEGS, LEGS, "flat"),
    ("M3", "jammed", None, LEGS, LEGS, "flat"),
    ("M3", "weak", 0.3, LEGS, LEGS, "flat"),
    ("M5", "dead", None, LEGS, LEGS, "flat"),
    ("M5", "jammed", None, LEGS, LEGS, "flat"),
    ("M7", "dead", None, STRAIGHT, CLOSE, "flat"),
    ("M7", "jammed", None, STRAIGHT, CLOSE, "flat"),
    ("M7", "weak", 0.3, STRAIGHT, CLOSE, "flat"),
    ("IR1", "stuck", None, None, None, "corner"),
    ("IR1", "dead", None, None, None, "corner"),
)
LATENCY_PRE_S = 2.0
LATENCY_MAX_S = 4.0
#: Straight-wheeling recovery cases: (label, part, kind, amount).
RECOVERY_CASES = (
    ("M4 dead", "M4", "dead", None),
    ("M6 dead", "M6", "dead", None),
    ("M4 weak 0.3", "M4", "weak", 0.3),
    ("M4 jammed", "M4", "jammed", None),
)
LEARN_S = 20.0
HELD_OUT_S = 10.0
WINDOW_S = 5.0
RECOVERED_DEG_M = 3.0
DEFAULT_TRIALS = 20
#: Random inputs: this many segments of 2 s each (ten minutes), new inputs every segment.
RANDOM_SEGMENTS = 300
#: Runs of each normal behaviour for the false alarms (at most this many, and the trials).
BEHAVIOUR_RUNS = 3
REC_HEADER = ["case", "healthy", "damaged", "learning", "recovered", "time to recover s", "p",
              "p Holm"]  # fmt: skip


def _detected(sim: Simulation, part: str, seconds: float) -> tuple[float, set[str]]:
    t0, first, others = sim.time, math.nan, set()
    for _ in range(round(seconds * sim.control_hz)):
        sim.step()
        d = sim.detector
        if math.isnan(first) and d[part] > 0.5:
            first = sim.time - t0
        others |= {k for k, v in d.items() if v > 0.5 and k != part}
    return first, others


def latency_trial(
    case: tuple[Any, ...], seed: int, scale: float, mechanics: str = "lab"
) -> dict[str, Any]:
    part, kind, amount, before, after, arena = case
    sim = Simulation(arena=arena, seed=seed, record=False, mechanics=mechanics)
    if before is None:  # an IR sensor: autonomous, until it sees the wall
        sim.ir_drives_inputs = True
        for _ in range(round(20 * sim.control_hz)):
            sim.step()
            seen = sim.closed_loop.ir_seen
            if seen is not None and seen[0] >= 0.0:
                break
    else:
        sim.inputs = list(before)
        sim.run(LATENCY_PRE_S * scale)
    sim.damage(part, kind, amount)
    if after is not None:
        sim.inputs = list(after)
    first, others = _detected(sim, part, LATENCY_MAX_S)
    return {"part": part, "kind": kind if amount is None else f"{kind} {amount:g}", "seed": seed,
            "latency_s": first, "others": " ".join(sorted(others))}  # fmt: skip


def _behaviours(seed: int, scale: float, mechanics: str = "lab") -> dict[str, Simulation]:
    """Healthy runs of the normal behaviours (each returns its simulation with its trace)."""
    out: dict[str, Simulation] = {}
    sim = Simulation(seed=seed, mechanics=mechanics)
    for _, seconds, inputs in fig3.SEGMENTS:
        sim.inputs = list(inputs)
        sim.run(seconds * scale)
    out["Fig. 3 schedule"] = sim
    sim = Simulation(seed=seed, mechanics=mechanics)
    for inputs in (STRAIGHT, TURN, (-1, 1, 0, 0, 0), (1, 1, 0, 0, 0), STRAIGHT):
        sim.inputs = list(inputs)
        sim.run(3.0 * scale)
    out["turning both ways, reversing"] = sim
    sim = Simulation(start="dormant", seed=seed, mechanics=mechanics)
    sim.inputs = [-1, -1, 0, 1, 0]
    sim.run(1.0 * scale)
    sim.inputs = list(STRAIGHT)
    sim.run(6.0 * scale)
    sim.inputs = list(CLOSE)
    sim.run(4.0 * scale)
    out["transformation"] = sim
    rng = np.random.default_rng((seed, 77))
    sim = Simulation(seed=seed, mechanics=mechanics)
    for _ in range(max(1, round(RANDOM_SEGMENTS * scale))):
        sim.inputs = [rng.uniform(-1, 1), rng.uniform(-1, 1), float(rng.random() < 0.3),
                      float(rng.random() < 0.15), float(rng.random() < 0.5)]  # fmt: skip
        sim.run(2.0)
    out["random inputs"] = sim
    for arena in ("corner", "obstacles"):
        sim = Simulation(arena=arena, seed=seed, mechanics=mechanics)
        sim.ir_drives_inputs = True
        sim.run(30.0 * scale)
        out[f"{arena} arena"] = sim
    sim = Simulation(seed=seed, mechanics=mechanics)
    body = sim.model.body("body").id
    for k in range(round(20.0 * scale * sim.control_hz)):
        push = k % 50 < 3
        angle = 2.0 * math.pi * rng.random() if k % 50 == 0 else 0.0
        if k % 50 == 0:
            sim.data.xfrc_applied[body, :2] = [8.0 * math.cos(angle), 8.0 * math.sin(angle)]
        if not push:
            sim.data.xfrc_applied[body, :] = 0.0
        sim.step()
    out["pushes"] = sim
    return out


def _drift(sim: Simulation, seconds: float) -> float:
    x0, y0, yaw0 = sim.pose
    sim.run(seconds)
    x, y, yaw = sim.pose
    dist = math.hypot(x - x0, y - y0)
    return math.degrees(math.remainder(yaw - yaw0, math.tau)) / dist if dist > 0.05 else math.nan


def recovery_trial(
    case: tuple[Any, ...], condition: str, seed: int, scale: float, mechanics: str = "lab"
) -> dict[str, Any]:
    label, part, kind, amount = case
    sim = Simulation(seed=seed, record=False, mechanics=mechanics)
    sim.run(1.5)
    if condition != "healthy":
        sim.damage(part, kind, amount)
    sim.set_learning(condition == "learning")
    curve = [_drift(sim, WINDOW_S * scale) for _ in range(round(LEARN_S / WINDOW_S))]
    sim.set_learning(False)
    held_out = _drift(sim, HELD_OUT_S * scale)
    recover = next(
        (WINDOW_S * scale * (k + 1) for k, v in enumerate(curve) if abs(v) < RECOVERED_DEG_M),
        math.nan,
    )
    row = {"case": label, "condition": condition, "seed": seed, "held_out_deg_per_m": held_out,
           "time_to_recover_s": recover, **{f"window_{k}": v for k, v in enumerate(curve)},
           **{f"w {k}": v for k, v in sim.learning.weights.items()}}  # fmt: skip
    return row


def _learned(seed: int, part: str, mechanics: str, scale: float) -> tuple[Any, Any]:
    """The learner's weights (ICO, reward parts) after ``LEARN_S`` of straight wheeling with
    ``part`` dead and learning on."""
    sim = Simulation(seed=seed, record=False, mechanics=mechanics)
    sim.run(1.5)
    sim.damage(part, "dead")
    sim.set_learning(True)
    sim.run(LEARN_S * scale)
    return sim.learning.w_ico.copy(), sim.learning.w_rl.copy()


def _autonomous(
    condition: str, seed: int, scale: float, mechanics: str, part: str, **world: Any
) -> Simulation:
    """A robot in ``world`` (arena, pose, arena_config) with the IR sensors driving I1 and I2:
    healthy, with ``part`` dead from the start, or dead with the weights learned beforehand on
    straight wheeling (learning off)."""
    sim = Simulation(seed=seed, record=False, mechanics=mechanics, **world)
    if condition != "healthy":
        sim.damage(part, "dead")
    if condition == "learning":
        sim.learning.set_weights(*_learned(seed, part, mechanics, scale))
    sim.ir_drives_inputs = True
    return sim


def corner_trial(
    condition: str, seed: int, scale: float, mechanics: str = "lab", part: str = "M4"
) -> dict[str, Any]:
    """A 90 deg corner trial (``robot.measure``'s start and escape rule), autonomous: healthy,
    with ``part`` dead, or dead with the weights learned beforehand on straight wheeling
    (learning off in the corner)."""
    start = measure.corner_start(measure.CORNER_ANGLE, seed)
    sim = _autonomous(condition, seed, scale, mechanics, part, arena="corner", pose=start.pose,
                      arena_config=ArenaConfig(corner_angle_deg=measure.CORNER_ANGLE))  # fmt: skip
    escaped_s = math.nan
    for _ in range(round(measure.TRIAL_SECONDS * sim.control_hz)):
        sim.step()
        x, y, _ = sim.pose
        if metrics.escaped(math.hypot(x, y), start.distance):
            escaped_s = sim.time
            break
    return {"behaviour": "corner escape", "case": f"{part} dead", "condition": condition,
            "seed": seed, "escaped": not math.isnan(escaped_s), "escape_s": escaped_s}  # fmt: skip


def obstacles_trial(
    condition: str, seed: int, scale: float, mechanics: str = "lab", part: str = "M4"
) -> dict[str, Any]:
    """An avoidance run (``robot.measure``'s start and obstacles for ``seed``, the IR sensors
    driving I1 and I2) of :data:`robot.measure.AVOIDANCE_SECONDS`: healthy, with ``part`` dead
    from the start, or dead with the weights learned beforehand on straight wheeling (learning
    off in the arena). Contacts per minute and the path's length (a slower robot meets fewer
    obstacles)."""
    start = measure.avoidance_start(seed)
    sim = _autonomous(condition, seed, scale, mechanics, part, arena="obstacles", pose=start.pose,
                      arena_config=ArenaConfig(obstacle_seed=start.obstacle_seed))  # fmt: skip
    seconds = measure.AVOIDANCE_SECONDS * scale
    path = 0.0
    x0, y0, _ = sim.pose
    for _ in range(max(1, round(seconds * sim.control_hz))):
        sim.step()
        x, y, _ = sim.pose
        path += math.hypot(x - x0, y - y0)
        x0, y0 = x, y
    return {"behaviour": "obstacle contacts", "case": f"{part} dead", "condition": condition,
            "seed": seed, "contacts": sim.wall_contacts,
            "contacts_per_min": sim.wall_contacts / (sim.time / 60.0), "path_m": path}  # fmt: skip


#: Sidestepping (I3 = 1) with a front leg damaged: learning has no synapse for the legs.
SIDESTEP_CASES = (("M5 dead", "M5", "dead", None), ("M3 jammed", "M3", "jammed", None))
SIDESTEP_S = 10.0


def sidestep_trial(
    case: tuple[Any, ...], condition: str, seed: int, scale: float, mechanics: str = "lab"
) -> dict[str, Any]:
    """Sidestep speed (m/s over ``SIDESTEP_S``) healthy, damaged, or damaged with learning."""
    label, part, kind, amount = case
    sim = Simulation(seed=seed, record=False, mechanics=mechanics)
    sim.inputs = list(LEGS)
    sim.run(2.0)
    if condition != "healthy":
        sim.damage(part, kind, amount)
    sim.set_learning(condition == "learning")
    x0, y0, _ = sim.pose
    seconds = SIDESTEP_S * scale
    sim.run(seconds)
    x, y, _ = sim.pose
    return {"behaviour": "sidestep", "case": label, "condition": condition, "seed": seed,
            "speed_m_s": math.hypot(x - x0, y - y0) / seconds}  # fmt: skip


def run(
    trials: int | None = None,
    seconds_scale: float = 1.0,
    progress: bool = False,
    mechanics: str = "lab",
) -> Section:
    """The experiment with ``trials`` seeded trials per condition (default
    :data:`DEFAULT_TRIALS`) on the friction wheels and ``mechanics``."""
    seconds_scale = check_seconds_scale(seconds_scale)
    n = check_trials(trials, DEFAULT_TRIALS)
    lat = frame(
        latency_trial(c, s, seconds_scale, mechanics) for c in LATENCY_CASES for s in range(n)
    )
    fa_rows = []
    for s in range(min(n, BEHAVIOUR_RUNS)):
        for name, sim in _behaviours(1000 + s, seconds_scale, mechanics).items():
            detect = sim.trace.values(*tr.DETECT)
            fired = detect > 0.5
            seen = np.any(np.asarray(fired), axis=0).tolist()
            parts = [p for p, on in zip(tr.PARTS, seen, strict=True) if on]
            fa_rows.append({"behaviour": name, "seed": 1000 + s, "seconds": sim.time,
                            "alarm_periods": int(fired.any(axis=1).sum()),
                            "parts": " ".join(parts)})  # fmt: skip
    fa = frame(fa_rows)
    rec = frame(
        recovery_trial(c, cond, 2000 + s, seconds_scale, mechanics)
        for c in RECOVERY_CASES
        for cond in ("healthy", "damaged", "learning")
        for s in range(n)
    )
    conditions = ("healthy", "damaged", "learning")
    corner = frame(
        corner_trial(cond, 3000 + s, seconds_scale, mechanics)
        for cond in conditions
        for s in range(n)
    )
    side = frame(
        sidestep_trial(c, cond, 4000 + s, seconds_scale, mechanics)
        for c in SIDESTEP_CASES
        for cond in conditions
        for s in range(n)
    )
    arena = frame(
        obstacles_trial(cond, 5000 + s, seconds_scale, mechanics)
        for cond in conditions
        for s in range(n)
    )
    section = _section(lat, fa, rec, n, seconds_scale, mechanics)
    _behaviour_tables(section, corner, side, arena, seconds_scale)
    return section


def _behaviour_tables(
    section: Section, corner: pd.DataFrame, side: pd.DataFrame, arena: pd.DataFrame, scale: float
) -> None:
    """Corner escape, obstacle contacts and sidestep speed, healthy / damaged / learning, with
    exact tests."""
    by = {c: g for c, g in corner.groupby("condition")}
    esc = {c: int(by[c]["escaped"].sum()) for c in by}
    n = {c: len(by[c]) for c in by}
    _, p_damage = stats.fisher(
        esc["healthy"], n["healthy"], esc["damaged"], n["damaged"], alternative="greater"
    )
    _, p_learn = stats.fisher(
        esc["learning"], n["learning"], esc["damaged"], n["damaged"], alternative="greater"
    )
    corner_rows = [[c, stats.fmt_rate(esc[c], n[c]), by[c]["escape_s"].median()]
                   for c in ("healthy", "damaged", "learning")]  # fmt: skip
    side_rows = []
    for label, g in side.groupby("case", sort=False):
        sp = {c: h["speed_m_s"] for c, h in g.groupby("condition")}
        p = stats.mann_whitney_less(sp["damaged"].to_numpy(), sp["healthy"].to_numpy())
        same = bool((sp["learning"].to_numpy() == sp["damaged"].to_numpy()).all())
        side_rows.append([label, sp["healthy"].median(), sp["damaged"].median(),
                          sp["learning"].median(), p, "yes" if same else "no"])  # fmt: skip
    hit = {c: g for c, g in arena.groupby("condition")}
    rate = {c: hit[c]["contacts_per_min"].to_numpy() for c in hit}
    p_hit_damage = stats.mann_whitney_less(rate["healthy"], rate["damaged"])
    p_hit_learn = stats.mann_whitney_less(rate["learning"], rate["damaged"])
    per_m = {c: (hit[c]["contacts"] / hit[c]["path_m"]).to_numpy() for c in hit}
    p_metre = stats.mann_whitney_less(per_m["learning"], per_m["damaged"])
    arena_rows = [
        [c, float(np.median(rate[c])), float(np.mean(rate[c])), hit[c]["path_m"].median(),
         float(np.median(per_m[c]))]
        for c in ("healthy", "damaged", "learning")
    ]  # fmt: skip
    section.numbers["obstacle_contacts_per_min"] = {c: float(np.median(rate[c])) for c in rate}
    section.numbers["corner_escapes"] = esc
    section.body += f"""
**Corner escape** (90 deg corner, autonomous, {measure.TRIAL_SECONDS:g} s; the left front wheel
M4 dead from the start; learning: the weights learned on straight wheeling beforehand, learning
off in the corner). One-sided Fisher exact tests: healthy escapes more often than damaged
p = {stats.fmt_p(p_damage)}; learned more often than damaged p = {stats.fmt_p(p_learn)}.

{table(["condition", "escaped", "median escape s"], corner_rows)}
**Obstacle contacts** (the walled obstacles arena of the avoidance experiment, autonomous,
{measure.AVOIDANCE_SECONDS * scale:g} s; M4 dead from the start; learning as in the
corner). Exact one-sided Mann-Whitney tests: healthy has fewer contacts per minute than damaged
p = {stats.fmt_p(p_hit_damage)}; learned fewer than damaged p = {stats.fmt_p(p_hit_learn)}, and
fewer per metre driven p = {stats.fmt_p(p_metre)} (a robot that drives less meets fewer
obstacles).

{
        table(
            [
                "condition",
                "contacts / min, median",
                "mean",
                "path m, median",
                "contacts / m, median",
            ],
            arena_rows,
        )
    }
**Sidestep speed** (m/s, legged, I5 = 0) with a front leg damaged: learning has no synapse for the
legs; *learning = damaged* says whether every run with learning on equals its damaged run
(the exploration noise reaches the rear wheel where a detector neuron of a front wheel fires).
p: exact one-sided Mann-Whitney, damaged slower than healthy.

{table(["case", "healthy", "damaged", "learning", "p", "learning = damaged"], side_rows, digits=3)}
Every trial: [corner]({table_file("damage_corner")}),
[obstacles]({table_file("damage_obstacles")}), [sidestep]({table_file("damage_sidestep")}).
"""
    section.tables["damage_corner"] = corner
    section.tables["damage_obstacles"] = arena
    section.tables["damage_sidestep"] = side


def _section(
    lat: pd.DataFrame, fa: pd.DataFrame, rec: pd.DataFrame, n: int, scale: float, mechanics: str
) -> Section:
    numbers: dict[str, Any] = {}
    lat_rows = []
    for (part, kind), g in lat.groupby(["part", "kind"], sort=False):
        found = g["latency_s"].notna()
        others = " ".join(sorted({o for s in g["others"] for o in s.split()}))
        lat_rows.append([part, kind, f"{int(found.sum())}/{len(g)}",
                         g["latency_s"].median() if found.any() else math.nan,
                         g["latency_s"].max() if found.any() else math.nan, others])  # fmt: skip
        numbers[f"latency_{part}_{kind}"] = float(g["latency_s"].median())
    fa_rows = []
    for name, g in fa.groupby("behaviour", sort=False):
        fa_rows.append([name, len(g), g["seconds"].sum(), int(g["alarm_periods"].sum()),
                        " ".join(sorted({p for s in g["parts"] for p in s.split()}))])  # fmt: skip
        numbers[f"false_alarm_periods_{name}"] = int(g["alarm_periods"].sum())
    rec_rows, pvals = [], []
    windows = [c for c in rec.columns if c.startswith("window_")]
    fig = new_figure(6, 3.5)
    ax = fig.add_subplot()
    for label, g in rec.groupby("case", sort=False):
        by = {c: h for c, h in g.groupby("condition")}
        d, lrn = (
            by["damaged"]["held_out_deg_per_m"].abs(),
            by["learning"]["held_out_deg_per_m"].abs(),
        )
        p = stats.mann_whitney_less(lrn.to_numpy(), d.to_numpy())
        pvals.append(p)
        recovered = int(by["learning"]["time_to_recover_s"].notna().sum())
        rec_rows.append([label, by["healthy"]["held_out_deg_per_m"].abs().median(), d.median(),
                         lrn.median(), f"{recovered}/{len(lrn)}",
                         by["learning"]["time_to_recover_s"].median(), p])  # fmt: skip
        curve = by["learning"][windows].abs().median().to_numpy()
        t = (np.arange(len(windows)) + 1) * WINDOW_S * scale
        ax.plot(t, curve, marker="o", label=label)
        numbers[f"held_out_{label}"] = {
            "healthy": float(rec_rows[-1][1]),
            "damaged": float(d.median()),
            "learning": float(lrn.median()),
        }
    holm: list[float] = list(stats.holm(pvals)) if pvals else []
    for row, p in zip(rec_rows, holm, strict=True):
        row.append(p)
    ax.set_xlabel("learning time (s)")
    ax.set_ylabel("median |heading drift| (deg/m)")
    ax.set_title("learning curve, straight wheeling after damage")
    ax.legend(fontsize=8)
    fig.tight_layout()
    body = f"""Trials per condition: {n}; durations x {scale:g}; friction wheels, {mechanics}
mechanics. Detector: `neuro.damage_detector`;
learning: `neuro.learning` (plastic synapses D4 -> M2, D6 -> M2).

**Detection latency** (damage after {LATENCY_PRE_S:g} s of the behaviour that commands the part;
censored at {LATENCY_MAX_S:g} s; *others*: other parts that fired, a misattribution):

{table(["part", "kind", "found", "median s", "max s", "others"], lat_rows)}
**False alarms** (healthy runs; periods with any detector output above 0.5):

{table(["behaviour", "runs", "simulated s", "alarm periods", "parts"], fa_rows)}
**Recovery of straight wheeling**: |heading drift| (deg/m) over a held-out {HELD_OUT_S * scale:g} s
with learning off, after {LEARN_S * scale:g} s healthy, damaged, or damaged with learning;
recovered: a {WINDOW_S * scale:g} s window below {RECOVERED_DEG_M:g} deg/m while learning; p: exact
one-sided Mann-Whitney (learning < damaged), Holm-adjusted.

{table(REC_HEADER, rec_rows, digits=3)}
![learning curve](figures/damage_learning.png)

Every trial: [latency]({table_file("damage_latency")}),
[false alarms]({table_file("damage_false_alarms")}), [recovery]({table_file("damage_recovery")}).

What the detector cannot tell apart: a dead IR sensor from free space (it reads "nothing
seen"); a jammed leg or hinge from a healthy one while its target stays put (found only when it
is commanded to move); a weak wheel from a healthy one until it is asked for more torque than
it has left; a dead wheel from a healthy one while its speed loop asks for no torque (a coasting
wheel, a command of 0). A wheel is judged by the torque its current sensor reports against
the torque its speed loop asks, so a healthy wheel held back by an obstacle is never a damage;
a fault that leaves the motor's torque as asked (a wheel slipping on the ground) would not be
seen. Learning acts only on the
heading of straight wheeling (the table says which front-wheel damages it recovers); damages of
the legs, the hinge, the rear wheel and the IR sensors have no learned synapse.
"""
    tables = {"damage_latency": lat, "damage_false_alarms": fa, "damage_recovery": rec}
    return Section("damage", "Damage: detection and recovery by learning", body, numbers=numbers,
                   tables=tables, figures={"damage_learning": fig})  # fmt: skip
