"""Obstacle avoidance in the walled obstacles arena: a minute of autonomous wheeled motion.

The paper: "Applying sensor inputs to the neural controller enables the robot to avoid
obstacles as well as a corner." Each run is :func:`robot.measure.avoidance_run`: the robot
starts near the centre of the walled 4 m x 4 m square (``arena="obstacles"``, 8-12 seeded boxes
and cylinders), the IR sensors drive I1 and I2, I3 = I4 = I5 = 0, for 60 s. Run ``i`` puts
every controller in the same arena at the same start (its seed is made from ``"avoidance"``
and ``i`` alone), so the controllers are compared run by run.

Per run: contacts per minute (a robot part starting to touch a wall or an obstacle,
``sim.wall_contacts``, split by what was touched), the area covered (0.25 m cells visited),
the time stuck (seconds within 5 s windows over which it moved less than 5 cm, the corner
trial's stuck rule), the path length and whether it ever left the square.

The network stands against the two memoryless baselines of :mod:`experiments.baselines`; the
Braitenberg member is chosen per wheel model on tuning runs (seeds labelled
``tuning/avoidance``) by the fewest contacts per minute, then the least time stuck, then the
most area.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from matplotlib.patches import Circle, Patch, Rectangle
from matplotlib.transforms import Affine2D

import robot
from experiments import baselines, stats
from experiments.baselines import BASELINES, CONTROLLERS
from experiments.parallel import run_trials
from experiments.report import Section, figure_file, frame, new_figure, table, table_file
from experiments.schedule import check_seconds_scale, check_trials, check_wheels
from robot import measure, metrics

WHEELS = tuple(robot.WHEEL_MODELS)
RUNS = 6
"""Evaluation runs per controller and wheel model."""
TUNING_RUNS = 2
"""Tuning runs per Braitenberg grid member and wheel model."""
PATH_POINTS = 600
TUNING_KEYS = (("contacts_per_min", True), ("stuck_s", True), ("area_m2", False))
"""How the best Braitenberg member is chosen on the tuning runs: fewest contacts per minute,
then least time stuck, then most area covered (then grid order)."""
METRICS = (
    ("contacts_per_min", "contacts per minute", 1),
    ("wall_contacts_per_min", "wall contacts per minute", 1),
    ("obstacle_contacts_per_min", "obstacle contacts per minute", 1),
    ("area_m2", "area covered (m^2)", 2),
    ("stuck_s", "time stuck (s)", 1),
    ("path_m", "path length (m)", 1),
    ("max_extent_m", "largest |x| or |y| (m)", 2),
    ("left_arena", "left the square", 2),
)
"""Per-run metrics summarised (column, label, decimals)."""
BETTER_LOWER = {"contacts_per_min", "wall_contacts_per_min", "obstacle_contacts_per_min", "stuck_s"}
"""Metrics where less is better (for the paired comparison)."""
PAIRED = ("contacts_per_min", "area_m2", "stuck_s")
"""Metrics compared run by run, network against each baseline."""


@dataclass(frozen=True)
class RunSpec:
    kind: str
    index: int
    seconds: float = measure.AVOIDANCE_SECONDS
    wheels: str = "friction"
    options: tuple[tuple[str, float], ...] = ()
    stage: str | None = None
    mechanics: str = "lab"


def run_one(spec: RunSpec) -> tuple[dict, np.ndarray, tuple[measure.Obstacle, ...]]:
    """One avoidance run (module-level for worker processes): its table row, its path (x, y)
    thinned to about :data:`PATH_POINTS` points, and the arena's obstacles."""
    r = measure.avoidance_run(
        spec.kind,
        spec.index,
        options=dict(spec.options),
        wheels=spec.wheels,
        seconds=spec.seconds,
        stage=spec.stage,
        mechanics=spec.mechanics,
    )
    assert r.trace is not None, "avoidance_run keeps its trace by default"
    path = np.vstack([r.start.pose[:2], r.trace.values("x_m", "y_m")])
    step = max(1, len(path) // PATH_POINTS)
    return r.row(), path[::step].copy(), r.obstacles


def tuning_specs(
    grid: Sequence[Mapping[str, float]],
    runs: int,
    wheels: Sequence[str],
    seconds: float,
    mechanics: str = "lab",
) -> list[RunSpec]:
    return [
        RunSpec("braitenberg", i, seconds, w, tuple(sorted(m.items())), measure.TUNING, mechanics)
        for w in wheels
        for m in grid
        for i in range(runs)
    ]


def specs(
    runs: int,
    wheels: Sequence[str],
    seconds: float,
    best: Mapping[str, Mapping[str, float]] | None = None,
    mechanics: str = "lab",
) -> list[RunSpec]:
    best = best or {}
    return [
        RunSpec(
            c,
            i,
            seconds,
            w,
            tuple(sorted(best.get(w, {}).items())) if c == "braitenberg" else (),
            None,
            mechanics,
        )
        for w in wheels
        for c in CONTROLLERS
        for i in range(runs)
    ]


def tuning_summary(tuning: pd.DataFrame, grid: Sequence[Mapping[str, float]]) -> pd.DataFrame:
    """One row per wheel model and grid member: the means of its tuning runs, ranked by
    :data:`TUNING_KEYS` within each wheel model."""
    return baselines.summarize_tuning(
        tuning, grid, lambda sel: {col: float(sel[col].mean()) for col, _, _ in METRICS},
        TUNING_KEYS,
    )  # fmt: skip


def _select(runs: pd.DataFrame, kind: str, wheels: str) -> pd.DataFrame:
    return runs[(runs["controller"] == kind) & (runs["wheels"] == wheels)]


def summarize(runs: pd.DataFrame, wheels: Sequence[str]) -> pd.DataFrame:
    """Means with seeded bootstrap 95 % intervals: one row per wheel model, controller and
    metric."""
    out = []
    for w in wheels:
        for kind in CONTROLLERS:
            sel = _select(runs, kind, w)
            for col, _, _ in METRICS:
                seed = metrics.trial_seed(f"bootstrap/avoidance/{w}/{kind}/{col}", 0)
                mean, low, high = stats.bootstrap_mean(sel[col].to_numpy(float), seed)
                out.append(
                    {
                        "wheels": w,
                        "controller": kind,
                        "metric": col,
                        "n": len(sel),
                        "estimate": mean,
                        "ci_low": low,
                        "ci_high": high,
                        "interval": "bootstrap",
                    }
                )
    return frame(out)


def paired(runs: pd.DataFrame, wheels: Sequence[str]) -> pd.DataFrame:
    """Network minus each baseline, run by run (the same arena and start), for
    :data:`PAIRED`: the mean difference with its bootstrap 95 % interval and the runs in which
    the network did better (fewer contacts, less time stuck, more area)."""
    out = []
    for w in wheels:
        net = _select(runs, "network", w).set_index("index")
        for base in BASELINES:
            other = _select(runs, base, w).set_index("index")
            common = net.index.intersection(other.index)
            for col in PAIRED:
                d = (net.loc[common, col] - other.loc[common, col]).to_numpy(float)
                seed = metrics.trial_seed(f"bootstrap/avoidance/{w}/{base}/{col}/diff", 0)
                mean, low, high = stats.bootstrap_mean(d, seed)
                better = d < 0 if col in BETTER_LOWER else d > 0
                worse = d > 0 if col in BETTER_LOWER else d < 0
                out.append(
                    {
                        "wheels": w,
                        "baseline": base,
                        "metric": col,
                        "n": len(d),
                        "difference": mean,
                        "ci_low": low,
                        "ci_high": high,
                        "network_better_runs": int(better.sum()),
                        "network_worse_runs": int(worse.sum()),
                    }
                )
    return frame(out)


def _arena_axes(ax, obstacles: Sequence[measure.Obstacle]) -> None:
    h = robot.ArenaConfig().obstacle_field_half_size
    ax.add_patch(Rectangle((-h, -h), 2 * h, 2 * h, fill=False, ec="k", lw=2))
    for o in obstacles:
        patch: Patch
        if o.shape == "box":
            patch = Rectangle((-o.half_x, -o.half_y), 2 * o.half_x, 2 * o.half_y, fc="0.6")
            patch.set_transform(Affine2D().rotate(o.yaw).translate(o.x, o.y) + ax.transData)
        else:
            patch = Circle((o.x, o.y), o.half_x, fc="0.6")
        ax.add_patch(patch)
    ax.set_aspect("equal")
    ax.set_xlim(-h - 0.1, h + 0.1)
    ax.set_ylim(-h - 0.1, h + 0.1)
    ax.grid(alpha=0.3)
    ax.tick_params(labelsize=6)


def plot(
    runs: pd.DataFrame,
    paths: list[np.ndarray],
    obstacles: list[tuple[measure.Obstacle, ...]],
    summary: pd.DataFrame,
    wheels: Sequence[str],
    names: Mapping[str, Mapping[str, str]],
    seconds: float = measure.AVOIDANCE_SECONDS,
):
    """Top: the paths of the first two runs per wheel model, every controller in the same
    arena; bottom: means with bootstrap 95 % intervals."""
    shown = sorted(runs["index"].unique())[:2]
    panels = [(w, i) for w in wheels for i in shown]
    fig = new_figure(max(3.4 * len(panels), 10.5), 7.4)
    grid = fig.add_gridspec(2, max(len(panels), 3), height_ratios=(1.25, 1))
    for j, (w, i) in enumerate(panels):
        ax = fig.add_subplot(grid[0, j])
        rows = runs[(runs["wheels"] == w) & (runs["index"] == i)]
        _arena_axes(ax, obstacles[rows.index[0]])
        for k, kind in enumerate(CONTROLLERS):
            row = rows[rows["controller"] == kind]
            if not len(row):
                continue
            p = paths[row.index[0]]
            ax.plot(p[:, 0], p[:, 1], lw=0.8, color=f"C{k}", label=names[w][kind])
            ax.plot(p[-1, 0], p[-1, 1], "x", ms=5, color=f"C{k}")
        ax.plot(p[0, 0], p[0, 1], "ko", ms=3)
        ax.set_title(f"{w}, run {i}", fontsize=9)
        if j == 0:
            ax.legend(fontsize=6, loc="lower left")
    bars = (("contacts_per_min", "contacts per minute"), ("area_m2", "area covered (m^2)"),
            ("stuck_s", "time stuck (s)"))  # fmt: skip
    s = summary.set_index(["wheels", "controller", "metric"])
    span = max(len(panels), 3)
    for j, (col, title) in enumerate(bars):
        ax = fig.add_subplot(grid[1, j * span // 3 : (j + 1) * span // 3])
        width = 0.8 / len(CONTROLLERS)
        for k, kind in enumerate(CONTROLLERS):
            est = [s.loc[(w, kind, col)]["estimate"] for w in wheels]
            low = [s.loc[(w, kind, col)]["ci_low"] for w in wheels]
            high = [s.loc[(w, kind, col)]["ci_high"] for w in wheels]
            err = np.nan_to_num(np.array([np.subtract(est, low), np.subtract(high, est)]))
            x = np.arange(len(wheels)) + (k - (len(CONTROLLERS) - 1) / 2) * width
            ax.bar(x, est, width, yerr=err, capsize=3, color=f"C{k}", label=kind)
        ax.set_xticks(range(len(wheels)), list(wheels))
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3, axis="y")
        if j == 0:
            ax.legend(fontsize=7)
    fig.suptitle(f"Obstacle avoidance, {seconds:g} s in the walled obstacles arena (x: end)")
    fig.tight_layout()
    return fig


def plot_tuning(summary: pd.DataFrame):
    """Contacts per minute of every grid member on the tuning runs, per wheel model."""
    return baselines.plot_tuning(
        summary,
        "contacts_per_min",
        "{w}: contacts/min, {n} tuning runs",
        "{:.0f}",
        "Braitenberg family on the avoidance tuning runs (red frame: evaluated)",
    )


def run(
    trials: int | None = None,
    jobs: int = 1,
    seconds_scale: float = 1.0,
    progress: bool = True,
    wheels: Sequence[str] = WHEELS,
    mechanics: str = "lab",
    tuning_trials: int | None = None,
    grid: Sequence[Mapping[str, float]] | None = None,
) -> Section:
    """Tune the Braitenberg family on ``tuning_trials`` runs per member and wheel model
    (default :data:`TUNING_RUNS`), then ``trials`` runs (default :data:`RUNS`) per controller
    and wheel model, each 60 s x ``seconds_scale``."""
    seconds_scale = check_seconds_scale(seconds_scale)
    n_runs = check_trials(trials, RUNS)
    n_tuning = check_trials(tuning_trials, TUNING_RUNS, "tuning trials")
    wheels = check_wheels(wheels)
    members = baselines.check_grid(grid)
    seconds = measure.AVOIDANCE_SECONDS * seconds_scale

    done = baselines.tune_then_evaluate(
        lambda todo, desc: run_trials(run_one, todo, jobs, progress, desc),
        tuning_specs(members, n_tuning, wheels, seconds, mechanics),
        tuning_summary,
        members,
        lambda best: specs(n_runs, wheels, seconds, best, mechanics),
        "avoidance",
    )
    table_tuning, tuning, best, runs = done.tuning_runs, done.tuning, done.best, done.runs
    paths = [p for _, p, _ in done.results]
    obstacles = [o for _, _, o in done.results]
    summary = summarize(runs, wheels)
    differences = paired(runs, wheels)
    names = {
        w: {k: baselines.label(k, best[w] if k == "braitenberg" else None) for k in CONTROLLERS}
        for w in wheels
    }
    numbers: dict = {
        f"{r.wheels}/{r.controller}/{r.metric}": r.estimate for r in summary.itertuples()
    }
    numbers |= {
        f"diff/{r.wheels}/{r.baseline}/{r.metric}": r.difference for r in differences.itertuples()
    }
    numbers |= baselines.best_numbers(best)
    numbers["left_arena_runs"] = int(runs["left_arena"].sum())
    numbers["max_extent_m"] = float(runs["max_extent_m"].max())
    section = Section(
        "avoidance",
        "Obstacle avoidance: a minute in the walled obstacles arena",
        "",
        numbers,
        tables={
            "avoidance_tuning": table_tuning,
            "avoidance_tuning_summary": tuning,
            "avoidance_runs": runs,
            "avoidance_summary": summary,
            "avoidance_paired": differences,
        },
        figures={
            "avoidance": plot(runs, paths, obstacles, summary, wheels, names, seconds),
            "avoidance_tuning": plot_tuning(tuning),
        },
    )
    section.body = _markdown(section, n_runs, n_tuning, wheels, seconds, mechanics, names)
    return section


SHOWN = ("contacts_per_min", "wall_contacts_per_min", "obstacle_contacts_per_min", "area_m2",
         "stuck_s", "path_m")  # fmt: skip
"""The summary table's measures, in its column order."""


def _tables(
    section: Section,
    wheels: Sequence[str],
    names: Mapping[str, Mapping[str, str]],
    labels: Mapping[str, tuple[str, int]],
) -> tuple[list[tuple], list[tuple], list[tuple]]:
    """The summary's three tables' rows: measures per controller, the best tuning members,
    network minus baseline."""
    s = section.tables["avoidance_summary"].set_index(["wheels", "controller", "metric"])
    tuning = section.tables["avoidance_tuning_summary"]

    def cell(w, k, col):
        r = s.loc[(w, k, col)]
        return stats.fmt_ci(r["estimate"], r["ci_low"], r["ci_high"], labels[col][1])

    rows = [
        (w, names[w][k], *(cell(w, k, col) for col in SHOWN)) for w in wheels for k in CONTROLLERS
    ]
    tuning_rows = [
        (r.wheels, f"{r.gain:g}", f"{r.bias:g}", r.contacts_per_min, r.stuck_s, r.area_m2, r.rank)
        for r in tuning.sort_values(["wheels", "rank"], kind="stable").itertuples()
        if r.rank <= 4
    ]
    diff_rows = [
        (
            r.wheels,
            names[r.wheels][r.baseline],
            labels[r.metric][0],
            stats.fmt_ci(r.difference, r.ci_low, r.ci_high, labels[r.metric][1]),
            f"{r.network_better_runs} / {r.network_worse_runs} of {r.n}",
        )
        for r in section.tables["avoidance_paired"].itertuples()
    ]
    return rows, tuning_rows, diff_rows


def _markdown(
    section: Section,
    n_runs: int,
    n_tuning: int,
    wheels: Sequence[str],
    seconds: float,
    mechanics: str,
    names: Mapping[str, Mapping[str, str]],
) -> str:
    runs = section.tables["avoidance_runs"]
    labels = {col: (label, digits) for col, label, digits in METRICS}
    rows, tuning_rows, diff_rows = _tables(section, wheels, names, labels)
    h = robot.ArenaConfig().obstacle_field_half_size
    n_obst = runs.drop_duplicates("index")["obstacles"]
    left = int(runs["left_arena"].sum())
    text = [
        f"{n_runs} runs per controller and wheel model, {seconds:g} s each "
        f'(`robot.measure.avoidance_run`, mechanics "{mechanics}"), in the walled '
        f"{2 * h:g} m x {2 * h:g} m square with "
        + (f"{n_obst.min()}" if n_obst.min() == n_obst.max() else f"{n_obst.min()}-{n_obst.max()}")
        + " boxes and "
        "cylinders. Run i's seed (from `avoidance` and i) draws the obstacle layout, the start "
        f"(within {measure.AVOIDANCE_START_RADIUS:g} m of the centre, heading uniform) and the "
        "IR noise, so every controller meets the same arenas. IR sensors drive I1 and I2; "
        "I3 = I4 = I5 = 0.",
        "",
        "**Contacts**: a robot part starting to touch a wall or an obstacle (`sim.wall_contacts`; "
        "a robot pressing on and off a wall counts each touch), split by the geom touched. "
        f"**Area covered**: {metrics.AVOIDANCE_CELL:g} m cells the body centre visited. "
        f"**Time stuck**: seconds within {metrics.STUCK_WINDOW:g} s windows over which it moved "
        f"less than {metrics.STUCK_DISTANCE * 100:g} cm (straight line). Means with bootstrap "
        "95 % intervals.",
        "",
        table(
            ("wheels", "controller", *(labels[c][0] for c in SHOWN)),
            rows,
        ),
        f"The walls held: {left} of {len(runs)} runs left the square (largest |x| or |y| of the "
        f"body centre {runs['max_extent_m'].max():.2f} m; walls at {h:g} m).",
        "",
        "Network minus baseline, run by run (same arena and start), with bootstrap 95 % "
        "intervals of the mean difference, and the runs in which the network did better and "
        "worse (fewer contacts, more area, less time stuck count as better):",
        "",
        table(
            ("wheels", "baseline", "metric", "network - baseline", "network better / worse"),
            diff_rows,
        ),
        f"The Braitenberg member evaluated was chosen per wheel model on {n_tuning} tuning "
        "run(s) per member (seeds `tuning/avoidance`, arenas no evaluation run uses) by the "
        "fewest contacts per minute, then the least time stuck, then the most area. The best "
        "four:",
        "",
        table(
            ("wheels", "gain", "bias", "contacts/min", "time stuck (s)", "area (m^2)", "rank"),
            tuning_rows,
        ),
        f"![avoidance]({figure_file('avoidance')})",
        "",
        f"![avoidance tuning]({figure_file('avoidance_tuning')})",
        "",
        f"Tables: `{table_file('avoidance_runs')}` (one row per run), "
        f"`{table_file('avoidance_summary')}` (one row per condition and metric), "
        f"`{table_file('avoidance_paired')}` (network minus baseline), "
        f"`{table_file('avoidance_tuning')}` (one row per tuning run), "
        f"`{table_file('avoidance_tuning_summary')}` (one row per wheel model and member).",
    ]
    return "\n".join(text)


__all__ = ["RUNS", "TUNING_RUNS", "run"]
