"""The corner experiment's text in ``docs/``: method, the tuned baselines, the evaluation table,
the tests' verdict and the numbers behind "sometimes gets stuck" (:func:`corner_markdown`).

The numbers come from the tables of :func:`experiments.corner.run`, its figures from
:mod:`experiments.corner_figures`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import pandas as pd

from experiments import baselines, stats
from experiments.baselines import BASELINES, CONTROLLERS
from experiments.corner_figures import controller_names
from experiments.report import Section, figure_file, table, table_file
from robot import measure, metrics


def corner_markdown(
    section: Section,
    trials: int,
    tuning_trials: int,
    angles: Sequence[float],
    wheels: Sequence[str],
    seconds: float,
    mechanics: str,
) -> str:
    """The section's markdown, from its tables and numbers."""
    per_trial = section.tables["corner_trials"]
    tuning = section.tables["corner_tuning_summary"]
    rows = _evaluation_rows(section.tables["corner_summary"], per_trial, angles, wheels)
    text = [
        *_method_text(trials, seconds, mechanics),
        *_baselines_text(tuning, tuning_trials, wheels),
        "### Evaluation",
        "",
        "Rates with Wilson 95 % intervals; means with bootstrap 95 % intervals (time to escape "
        "and turning episodes (escaped) over escaped trials, the others over all trials, up to "
        "the escape or the end).",
        "",
        table(
            (
                "wheels",
                "angle",
                "controller",
                "escaped",
                "single turn",
                "stuck",
                "time to escape (s)",
                "turning episodes",
                "turning episodes (escaped)",
                "total turning (deg)",
                "wall contacts",
            ),
            rows,
        ),
        _verdict(section.tables["corner_tests"], per_trial, wheels),
        "",
        _stuck_paragraph(section.numbers, per_trial, wheels),
        "",
        f"![corner trajectories]({figure_file('corner_trajectories')})",
        "",
        f"![corner measures]({figure_file('corner_measures')})",
        "",
        f"Tables: `{table_file('corner_trials')}` (one row per evaluation trial), "
        f"`{table_file('corner_summary')}` (one row per condition and metric), "
        f"`{table_file('corner_tests')}` (the tests), `{table_file('corner_tuning')}` (one row "
        f"per tuning trial), `{table_file('corner_tuning_summary')}` (one row per wheel model "
        "and grid member).",
    ]
    return "\n".join(t for t in text if t is not None)


def _evaluation_rows(
    table_summary: pd.DataFrame,
    per_trial: pd.DataFrame,
    angles: Sequence[float],
    wheels: Sequence[str],
) -> list[tuple]:
    """The evaluation table's rows: one per wheel model, angle and controller."""
    summary = table_summary.set_index(["wheels", "controller", "angle_deg", "metric"])

    def rate(w, kind, a, m):
        r = summary.loc[(w, kind, a, m)]
        return stats.fmt_rate(int(r["count"]), int(r["n"]))

    def mean(w, kind, a, m, digits):
        r = summary.loc[(w, kind, a, m)]
        return stats.fmt_ci(r["estimate"], r["ci_low"], r["ci_high"], digits=digits)

    return [
        (
            w,
            f"{a:g}",
            controller_names(per_trial, w)[c],
            rate(w, c, a, "escaped"),
            rate(w, c, a, "single_turn"),
            int(summary.loc[(w, c, a, "stuck")]["count"]),
            mean(w, c, a, "escape_time_s", 1),
            mean(w, c, a, "episodes", 1),
            mean(w, c, a, "episodes_escaped", 1),
            mean(w, c, a, "total_turn_deg", 0),
            mean(w, c, a, "wall_contacts", 1),
        )
        for w in wheels
        for a in angles
        for c in CONTROLLERS
    ]


def _method_text(trials: int, seconds: float, mechanics: str) -> list[str]:
    """How the trials are run and what each measure means."""
    lo, hi = measure.START_DISTANCE
    return [
        f"{trials} seeded evaluation trials per wheel model, corner angle and controller, "
        f"{seconds:g} s each at most (`robot.measure.corner_trial`, mechanics "
        f'"{mechanics}"). Start on the bisector '
        f"{lo:g}-{hi:g} m from the vertex, lateral offset up to +-{measure.START_OFFSET:g} m, "
        f"heading error up to +-{measure.START_HEADING_DEG:g} deg, facing the vertex; IR "
        "sensors drive I1 and I2. Trial i of a condition draws its start and its IR noise from "
        "a seed made of the condition's label (controller and angle) and i alone, so the "
        "results do not depend on `--jobs`, and the two wheel models meet the same starts.",
        "",
        "**Escaped**: distance from the vertex reaches the starting distance + "
        f"{metrics.ESCAPE_MARGIN:g} m. **Single turn**: escaped with at most one turning "
        f"episode. **Stuck**: not escaped and moved less than {metrics.STUCK_DISTANCE * 100:g} "
        f"cm in the last {metrics.STUCK_WINDOW:g} s. **Turning episode**: a run of |yaw rate| "
        f"> {metrics.TURN_RATE_DEG:g} deg/s in one direction for at least "
        f"{metrics.TURN_MIN_SECONDS:g} s (gaps under {metrics.TURN_MERGE_SECONDS:g} s merged).",
        "",
    ]


def _baselines_text(tuning: pd.DataFrame, tuning_trials: int, wheels: Sequence[str]) -> list[str]:
    """How the baselines were chosen, with the best members' tuning results."""
    n_grid = len(tuning) // len(wheels)
    tuning_rows = [
        (
            r.wheels,
            f"{r.gain:g}",
            f"{r.bias:g}",
            f"{r.escaped}/{r.n}",
            f"{r.single_turn}/{r.n}",
            f"{r.stuck}/{r.n}",
            r.episodes,
            r.escape_time_s,
            r.rank,
        )
        for r in tuning.sort_values(["wheels", "rank"], kind="stable").itertuples()
        if r.rank <= 4
    ]
    return [
        "### The baselines, tuned on seeds of their own",
        "",
        f"Two memoryless controllers stand against the network. The "
        f"{baselines.label('no-memory')} is the paper's network with the MRC's self (5.4) and "
        "cross (-3.55) synapses removed and nothing else changed: it isolates the memory. The "
        "Braitenberg family `neuro.Braitenberg(gain, bias)` drives each front wheel from the "
        "opposite IR signal, M4 = tanh(gain I2 - bias), M6 = tanh(gain I1 - bias), with "
        f"bias > 0 a forward drive. All {n_grid} members of the grid (gain "
        f"{', '.join(f'{g:g}' for g in sorted(tuning['gain'].unique()))} x bias "
        f"{', '.join(f'{b:g}' for b in sorted(tuning['bias'].unique()))}) ran "
        f"{tuning_trials} tuning trial(s) per angle and wheel model "
        f"({int(tuning['n'].iloc[0])} per member and wheel model), from seeds labelled "
        "`tuning/corner/...` that no evaluation trial uses; the best member per wheel model "
        "(most escapes, then fewer turning episodes, then a shorter time to escape) is the "
        "Braitenberg baseline evaluated below. The best four members per wheel model:",
        "",
        table(
            (
                "wheels",
                "gain",
                "bias",
                "escaped",
                "single turn",
                "stuck",
                "turning episodes",
                "time to escape (s)",
                "rank",
            ),
            tuning_rows,
        ),
        f"![corner tuning]({figure_file('corner_tuning')})",
        "",
    ]


def _verdict(tests: pd.DataFrame, trials: pd.DataFrame, wheels: Sequence[str]) -> str:
    primary = tests[tests["family"] == "primary"]
    m = len(primary)
    lines = [
        "**What is tested.** Per wheel model, angle and baseline, H0: the network escapes in "
        "one turn (escaped with at most one turning episode) no more often than the baseline; "
        "H1: more often. One-sided Fisher exact test on the 2 x 2 table of one-turn escapes "
        '(`scipy.stats.fisher_exact(..., alternative="greater")`); p is shown raw and '
        f"Holm-adjusted over the family of all {m} such tests (every wheel model, angle and "
        f"baseline), and the claim holds against a baseline where the adjusted p < "
        f"{stats.ALPHA:g}. The same test of plain escapes is a secondary family, adjusted on "
        "its own.",
        "",
        table(
            (
                "wheels",
                "angle",
                "baseline",
                "outcome",
                "network",
                "baseline",
                "p (one-sided)",
                "p (Holm)",
                "network more often",
            ),
            [
                (
                    r.wheels,
                    f"{r.angle_deg:g}",
                    controller_names(trials, r.wheels)[r.baseline],
                    r.outcome.replace("_", " "),
                    f"{r.network_count}/{r.network_n}",
                    f"{r.baseline_count}/{r.baseline_n}",
                    stats.fmt_p(r.p_value),
                    stats.fmt_p(r.p_adjusted),
                    "yes" if r.network_better else "no",
                )
                for r in tests.sort_values(
                    ["outcome", "wheels"], ascending=[False, True], kind="stable"
                ).itertuples()
            ],
        ),
    ]
    for w in wheels:
        names = controller_names(trials, w)
        for base in BASELINES:
            sel = primary[(primary["baseline"] == base) & (primary["wheels"] == w)]
            if len(sel) and sel["network_better"].all():
                worst = stats.fmt_p(sel["p_adjusted"].max())
                lines.append(
                    f"- {w}, against {names[base]}: the claim holds at every angle; the "
                    f"network escapes in one turn more often (Holm-adjusted p <= {worst})."
                )
            else:
                bad = ", ".join(f"{a:g}" for a in sel[sel["network_better"] == 0]["angle_deg"])
                lines.append(f"- {w}, against {names[base]}: the claim is not shown at {bad} deg.")
    return "\n".join(lines)


def _stuck_paragraph(numbers: Mapping, trials: pd.DataFrame, wheels: Sequence[str]) -> str:
    """Whether "without memory it sometimes gets stuck" holds for the best memoryless
    controller, in numbers."""
    lines = [
        '**"Without state memory the robot needs to turn several times ... or it sometimes '
        'gets stuck."** For the best memoryless controller per wheel model (the baseline with '
        "the most escapes over every angle, ties by fewer stuck trials):",
        "",
    ]
    for w in wheels:
        prefix = f"stuck_claim/{w}/"
        c = {k[len(prefix) :]: v for k, v in numbers.items() if k.startswith(prefix)}
        n, k = int(c["n"]), int(c["stuck"])
        share = k / n
        low, high = stats.wilson(k, n)
        if k == 0:
            verdict = "does not hold: it never got stuck"
        elif share <= 0.5:
            verdict = "holds: it got stuck, though not in most trials"
        else:
            verdict = (
                'holds, and understates it: it got stuck in most trials, more than "sometimes"'
            )
        esc = int(c["escaped"])
        several = int(c["several_turns"])
        turns = (
            f"; of its {esc} escapes, {several} took more than one turning episode (mean "
            f"{c['episodes_escaped']:.1f})"
            if esc
            else "; it never escaped"
        )
        neither = int(c["neither"])
        if neither:
            turns += (
                f"; {neither} more neither escaped nor got stuck (still turning back and forth "
                "at the end)"
            )
        names = controller_names(trials, w)
        name = names[str(c["controller"])]
        other = [b for b in BASELINES if b != c["controller"]]
        for b in other:
            sel = trials[(trials["controller"] == b) & (trials["wheels"] == w)]
            turns += (
                f"; the other baseline, {names[b]}, got stuck in "
                f"{int(sel['stuck'].sum())}/{len(sel)} and escaped {int(sel['escaped'].sum())}"
            )
        lines.append(
            f"- {w}, {name}: stuck in {k}/{n} trials = {share:.0%} [{low:.0%}, {high:.0%}], at "
            f"{c['angles_stuck']} of {c['angles']} angles (per angle "
            f'{c["stuck_min"]:.0%}-{c["stuck_max"]:.0%}){turns}. "Sometimes gets stuck" '
            f"{verdict}."
        )
    return "\n".join(lines)
