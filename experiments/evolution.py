"""Does evolution rediscover the MRC's memory? CMA-ES (:mod:`experiments.evolve`) evolves the
MRC's four recurrent weights and two biases for corner escape, from the network with those
weights zeroed (no memory) and from random weights, and the best network of each is judged on
held-out trials against the paper's network and the best memoryless baseline.

* **Evolution**: :data:`GENERATIONS` generations of :data:`POPULATION` candidates, each on the
  same :data:`TRIALS` fitness trials per generation (new ones every generation, spread over
  ``evolve.TRAIN_ANGLES``), fitness ``evolve.FITNESS["corner"]``.
* **Held-out evaluation**: the evaluation seeds of ``trisphere run corner`` (never used by the
  evolution) at the training angles and at ``evolve.HELDOUT_ANGLES``, which the evolution never
  saw; :data:`HELDOUT` trials per angle and controller. The memoryless baselines are those of
  the corner experiment (:mod:`experiments.baselines`): the network without MRC memory and the
  Braitenberg member chosen on tuning trials of its own; the better of the two over all angles
  (``corner.best_memoryless``) is "the best memoryless baseline".
* **Tests**: Fisher's exact test on the pooled one-turn escapes and escapes, each evolved
  network against the paper's (two-sided: is it different?) and against the best memoryless
  baseline (one-sided: does it escape more?), Holm-adjusted per outcome.
* **Memory**: whether each evolved MRC latches (``neuro.analysis.mrc_switch_levels``) and where
  its (self, cross) weights sit against the paper's on the memory sweep's plane.

Budget of ``trisphere run evolve``: 2 x 15 x 8 x 9 = 2,160 fitness trials, 12 x 7 Braitenberg
tuning trials and 5 x 7 x 10 = 350 held-out trials of 20 s, about 2,600 corner trials (the
memory sweep is 1,000): roughly 15 minutes on two free cores.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

import neuro
from experiments import baselines, corner, stats
from experiments.report import Section, figure_file, frame, new_figure, table, table_file
from experiments.schedule import check_seconds_scale, check_trials
from robot import corner_batch, measure

ev: Any = importlib.import_module("experiments.evolve")  # the module, not the function

GENERATIONS = 15
POPULATION = 8
TRIALS = 9
"""Fitness trials per candidate and generation (three per training angle)."""
HELDOUT = 10
"""Held-out trials per angle and controller."""
STARTS = ("zeroed", "random")
SEED = 1
TUNING_TRIALS = 1
"""Braitenberg tuning trials per member and angle."""
OUTCOMES = ("single_turn", "escaped")


def _networks(results: Mapping[str, tuple[pd.DataFrame, Any]]) -> dict[str, neuro.Controller]:
    return {f"evolved ({s})": ev.network_of(setup, ev.best_individual(df, setup))
            for s, (df, setup) in results.items()}  # fmt: skip


def run(
    trials: int | None = None,
    jobs: int = 1,
    seconds_scale: float = 1.0,
    progress: bool = True,
    wheels: str = "friction",
    mechanics: str = "lab",
    tuning_trials: int | None = None,
    generations: int = GENERATIONS,
    population: int = POPULATION,
    memory: pd.DataFrame | None = None,
) -> Section:
    """The evolutions, the held-out evaluation and the section. ``trials``: fitness trials
    per candidate and generation and held-out trials per angle and controller (default
    :data:`TRIALS` and :data:`HELDOUT`); ``memory``: the memory sweep's cells, drawn under the
    evolved weights when given (``trisphere run all``)."""
    seconds_scale = check_seconds_scale(seconds_scale)
    seconds = measure.TRIAL_SECONDS * seconds_scale
    fit_trials = check_trials(trials, TRIALS)
    held_trials = check_trials(trials, HELDOUT)
    tuning_trials = check_trials(tuning_trials, TUNING_TRIALS, "tuning trials")
    results = {}
    for start in STARTS:
        options: dict[str, Any] = dict(
            generations=generations, population=population, trials=fit_trials, seed=SEED,
            start=start, seconds=seconds, wheels=wheels, mechanics=mechanics, heldout=0,
        )  # fmt: skip
        df = ev.evolve("corner", workers=jobs, progress=progress, **options)
        results[start] = (df, ev.make_setup("corner", **options))
    nets = _networks(results)
    angles = tuple(sorted(set(ev.TRAIN_ANGLES) | set(ev.HELDOUT_ANGLES)))

    members = baselines.check_grid(None)
    *_, chosen = baselines.tune(
        lambda todo, desc: corner.run_batched(todo, jobs, progress, desc),
        corner.tuning_specs(members, tuning_trials, angles, (wheels,), seconds, mechanics),
        corner.tuning_summary,
        members,
        "evolve",
    )
    best = chosen[wheels]

    specs, names = [], []
    controllers: list[tuple[str, dict[str, Any]]] = [
        (name, {"kind": "network", "network": neuro.files.dumps(c)}) for name, c in nets.items()
    ]
    controllers += [("paper", {"kind": "network"}), ("no-memory", {"kind": "no-memory"}),
                    ("braitenberg", {"kind": "braitenberg",
                                     "options": tuple(sorted(best.items()))})]  # fmt: skip
    for name, kw in controllers:
        for a in angles:
            for i in range(held_trials):
                specs.append(corner_batch.CornerSpec(angle=a, index=i, wheels=wheels,
                                                     mechanics=mechanics, seconds=seconds,
                                                     **kw))  # fmt: skip
                names.append(name)
    done = corner_batch.run_corner_batches(specs, threads=jobs)
    rows = []
    for name, (spec, trial, error) in zip(names, done, strict=True):
        rows.append({"network": name, "unseen_angle": spec.angle not in ev.TRAIN_ANGLES}
                    | trial.row() | {"error": error})  # fmt: skip
    held = frame(rows)
    base = corner.best_memoryless(held.assign(controller=held["network"]), wheels)
    summary = _summary(held)
    tests = _tests(held, list(nets), base)
    nets_table = _network_table(nets)
    generations_table = pd.concat(
        [ev.per_generation(df, setup).assign(start=s) for s, (df, setup) in results.items()],
        ignore_index=True,
    )
    individuals = pd.concat([df.assign(start=s) for s, (df, _) in results.items()],
                            ignore_index=True)  # fmt: skip
    numbers = _numbers(summary, tests, nets_table, generations_table, base)
    section = Section(
        "evolve",
        "Evolution: does CMA-ES rediscover the MRC's memory?",
        "",
        numbers,
        tables={
            "evolve_generations": generations_table,
            "evolve_individuals": individuals,
            "evolve_networks": nets_table,
            "evolve_heldout": held,
            "evolve_heldout_summary": summary,
            "evolve_tests": tests,
        },
        figures={
            "evolve_fitness": _fitness_figure(results),
            "evolve_weights": _weights_figure(nets, memory),
        },
    )
    section.body = _markdown(numbers, summary, tests, nets_table, generations_table, base,
                             best, generations, population, fit_trials, held_trials,
                             seconds, angles)  # fmt: skip
    return section


def _summary(held: pd.DataFrame) -> pd.DataFrame:
    out = []
    for name, sel in held.groupby("network", sort=False):
        for scope, part in (("all", sel), ("training", sel[~sel["unseen_angle"].astype(bool)]),
                            ("unseen", sel[sel["unseen_angle"].astype(bool)])):  # fmt: skip
            row: dict[str, Any] = {"network": name, "angles": scope, "n": len(part)}
            for m in OUTCOMES:
                k = int(part[m].sum())
                row[f"{m}_count"], row[f"{m}_rate"] = k, k / len(part) if len(part) else math.nan
                row[f"{m}_low"], row[f"{m}_high"] = stats.wilson(k, len(part))
            ok = part[part["escaped"].astype(bool)]
            row["escape_time_s_mean"] = float(ok["escape_time_s"].mean()) if len(ok) else math.nan
            out.append(row)
    return pd.DataFrame(out)


def _tests(held: pd.DataFrame, evolved: Sequence[str], base: str) -> pd.DataFrame:
    out = []
    for name in evolved:
        mine = held[held["network"] == name]
        for other, alternative in (("paper", "two-sided"), (base, "greater")):
            theirs = held[held["network"] == other]
            for m in OUTCOMES:
                k1, n1, k2, n2 = int(mine[m].sum()), len(mine), int(theirs[m].sum()), len(theirs)
                odds, p = stats.fisher(k1, n1, k2, n2, alternative=alternative)
                out.append({"network": name, "against": other, "outcome": m,
                            "alternative": alternative, "count": k1, "n": n1,
                            "their_count": k2, "their_n": n2, "odds_ratio": odds,
                            "p_value": p})  # fmt: skip
    df = pd.DataFrame(out)
    df["p_adjusted"] = np.nan
    for m in OUTCOMES:
        sel = df["outcome"] == m
        df.loc[sel, "p_adjusted"] = stats.holm(df.loc[sel, "p_value"].to_numpy())
    return df


def _network_table(nets: Mapping[str, neuro.Controller]) -> pd.DataFrame:
    rows = []
    for name, ctrl in {"paper": ev.paper_network(), **nets}.items():
        on, off = neuro.analysis.mrc_switch_levels(ctrl, resolution=401, updates=400)
        row: dict[str, Any] = {"network": name}
        row |= {ev.column(k): ctrl.weight(*k) for k in ev.MRC_RECURRENT}
        row |= {ev.column(n): ctrl.bias(n) for n in ev.DEFAULT_BIASES}
        row |= {"switch_on_I1": on, "switch_off_I1": off, "latches": int(math.isnan(off))}
        rows.append(row)
    return pd.DataFrame(rows)


def _numbers(summary, tests, nets_table, gens, base) -> dict[str, Any]:
    n: dict[str, Any] = {"best_memoryless": base}
    for r in summary.itertuples():
        for m in OUTCOMES:
            n[f"{r.network}/{r.angles}/{m}"] = getattr(r, f"{m}_rate")
    for r in tests.itertuples():
        n[f"p_adjusted/{r.network}/{r.against}/{r.outcome}"] = r.p_adjusted
    for r in nets_table.to_dict("records"):
        n[f"latches/{r['network']}"] = r["latches"]
    for s, sel in gens.groupby("start"):
        n[f"fitness/{s}/first"] = float(sel["best_fitness"].iloc[0])
        n[f"fitness/{s}/last"] = float(sel["best_fitness"].iloc[-1])
    return n


def _fitness_figure(results):
    fig = new_figure(5.0 * len(results), 3.6)
    axes = fig.subplots(1, len(results), squeeze=False)[0]
    for ax, (start, (df, setup)) in zip(axes, results.items(), strict=True):
        g = ev.per_generation(df, setup)
        ax.plot(df["generation"], df["fitness"], ".", color="0.6", ms=4, label="candidates")
        ax.plot(g["generation"], g["best_fitness"], "o-", label="best")
        ax.plot(g["generation"], g["mean_fitness"], "s--", label="mean")
        ax.set_title(f"start {start}", fontsize=9)
        ax.set_xlabel("generation")
        ax.set_ylabel("fitness")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("CMA-ES on the MRC's weights and biases: fitness over generations")
    fig.tight_layout()
    return fig


def latch_map(selfs: np.ndarray, crosses: np.ndarray) -> np.ndarray:
    """1 where a symmetric MRC (both self weights ``s``, both cross ``c``, biases 0) latches."""
    out = np.zeros((len(crosses), len(selfs)))
    for i, c in enumerate(crosses):
        for j, s in enumerate(selfs):
            ctrl = ev.paper_network()
            ctrl.edit(weights={("H1", "H1"): s, ("H2", "H2"): s, ("H1", "H2"): c, ("H2", "H1"): c})
            _, off = neuro.analysis.mrc_switch_levels(ctrl, resolution=101, updates=200)
            out[i, j] = float(math.isnan(off))
    return out


def _weights_figure(nets: Mapping[str, neuro.Controller], memory: pd.DataFrame | None):
    """The (self, cross) plane of the memory sweep: its one-turn rates (when given) or the
    latching region of a symmetric MRC, the paper's weights and each evolved network's two
    halves (H1: H1>H1 with H2>H1, H2: H2>H2 with H1>H2)."""
    fig = new_figure(6.0, 4.6)
    ax = fig.subplots()
    if memory is not None and len(memory):
        cells = memory.pivot_table("single_turn_rate", "cross_weight", "self_weight")
        image = ax.pcolormesh(cells.columns, cells.index, cells.to_numpy(), shading="nearest",
                              cmap="viridis", vmin=0, vmax=1)  # fmt: skip
        fig.colorbar(image, ax=ax, label="one-turn escape rate (memory sweep)")
    else:
        selfs, crosses = np.linspace(0, 10, 21), np.linspace(-10, 0, 21)
        image = ax.pcolormesh(selfs, crosses, latch_map(selfs, crosses), shading="nearest",
                              cmap="Greys", vmin=0, vmax=2)  # fmt: skip
        ax.text(9.5, -9.5, "grey: a symmetric MRC (biases 0) latches", ha="right", fontsize=7)
    ax.plot([5.4], [-3.55], "*", ms=16, color="w", mec="k", label="paper")
    for (name, ctrl), marker in zip(nets.items(), "os^v", strict=False):
        pts = [(ctrl.weight("H1", "H1"), ctrl.weight("H2", "H1")),
               (ctrl.weight("H2", "H2"), ctrl.weight("H1", "H2"))]  # fmt: skip
        ax.plot(*zip(*pts, strict=True), marker + "-", ms=8, mec="k", label=name)
    ax.set_xlabel("self weight (H1>H1, H2>H2)")
    ax.set_ylabel("cross weight onto it (H2>H1, H1>H2)")
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title("evolved MRC weights against the paper's", fontsize=9)
    fig.tight_layout()
    return fig


def _markdown(n, summary, tests, nets_table, gens, base, best, generations, population,
              fit_trials, held_trials, seconds, angles) -> str:  # fmt: skip
    def rate(name, scope, m):
        r = summary[(summary["network"] == name) & (summary["angles"] == scope)].iloc[0]
        return stats.fmt_rate(int(r[f"{m}_count"]), int(r["n"]))

    names = [x for x in summary["network"].unique()]
    rows = [[name, rate(name, "all", "single_turn"), rate(name, "unseen", "single_turn"),
             rate(name, "all", "escaped"), rate(name, "unseen", "escaped")]
            for name in names]  # fmt: skip
    trows = [[r.network, r.against, r.outcome.replace("_", " "), r.alternative,
              f"{r.count}/{r.n} vs {r.their_count}/{r.their_n}", stats.fmt_p(r.p_value),
              stats.fmt_p(r.p_adjusted)] for r in tests.itertuples()]  # fmt: skip
    nrows = [[r["network"], *[r[ev.column(k)] for k in ev.MRC_RECURRENT],
              *[r[ev.column(b)] for b in ev.DEFAULT_BIASES], r["switch_on_I1"],
              r["switch_off_I1"], "yes" if r["latches"] else "no"]
             for r in nets_table.to_dict("records")]  # fmt: skip
    grows = []
    for s, sel in gens.groupby("start", sort=False):
        grows.append([s, sel["best_fitness"].iloc[0], sel["best_fitness"].iloc[-1],
                      sel["best_fitness"].max(), sel["mean_fitness"].iloc[0],
                      sel["mean_fitness"].iloc[-1]])  # fmt: skip
    evolved = [x for x in names if x.startswith("evolved")]
    better = [x for x in evolved
              if tests[(tests["network"] == x) & (tests["against"] == "paper")
                       & (tests["outcome"] == "single_turn")]["p_adjusted"].iloc[0] < stats.ALPHA
              and n[f"{x}/all/single_turn"] > n["paper/all/single_turn"]]  # fmt: skip
    latching = [x for x in evolved if n[f"latches/{x}"]]
    verdict = (
        ("Evolution found a network that escapes in one turn more often than the paper's: "
         + ", ".join(better) + ".") if better else
        "No evolved network escapes in one turn significantly more often than the paper's "
        "on the held-out trials (two-sided Fisher test, Holm-adjusted, alpha 0.05)."
    )  # fmt: skip
    return "\n".join([
        f"`trisphere run evolve`: CMA-ES (`trisphere evolve corner --start zeroed|random "
        f"--generations {generations} --population {population} --trials {fit_trials} --seed "
        f"{SEED}`) on H1>H1, H2>H2, H1>H2, H2>H1, bias H1 and bias H2, from the network with "
        f"the MRC's recurrent weights zeroed and from random weights; fitness trials of "
        f"{seconds:g} s at {', '.join(f'{a:g}' for a in ev.TRAIN_ANGLES)} deg, new each "
        "generation; fitness = one-turn escape rate + 0.5 x escape rate - 0.25 x mean time to "
        "escape / trial length. The best candidate of each last generation is evaluated on "
        f"{held_trials} held-out trials per angle at {', '.join(f'{a:g}' for a in angles)} deg "
        "(evaluation seeds, never used by the evolution; "
        f"{', '.join(f'{a:g}' for a in ev.HELDOUT_ANGLES)} deg never seen), beside the "
        "paper's network, the network without MRC memory and the Braitenberg member "
        f"(gain {best['gain']:g}, bias {best['bias']:g}) chosen on tuning trials.",
        "",
        f"![fitness over generations]({figure_file('evolve_fitness')})",
        "",
        table(["start", "best fitness, first generation", "best, last", "best, any",
               "mean, first", "mean, last"], grows),  # fmt: skip
        f"![evolved weights]({figure_file('evolve_weights')})",
        "",
        "The MRC of each network (`neuro.analysis.mrc_switch_levels`: the I1 at which H1 "
        "turns on and off; an off level of n/a means it latches):",
        "",
        table(["network", *[ev.column(k) for k in ev.MRC_RECURRENT],
               *[ev.column(b) for b in ev.DEFAULT_BIASES], "on at I1", "off at I1",
               "latches"], nrows),  # fmt: skip
        f"Evolved networks that latch: {len(latching)} of {len(evolved)}"
        + (f" ({', '.join(latching)})" if latching else "") + ".",
        "",
        "Held-out trials (rates with Wilson 95 % intervals; unseen: the angles evolution never "
        "met):",
        "",
        table(["controller", "one-turn escapes", "one-turn, unseen angles", "escapes",
               "escapes, unseen angles"], rows),  # fmt: skip
        f"Fisher's exact tests, pooled over the angles (the best memoryless baseline here is "
        f"{base}):",
        "",
        table(["network", "against", "outcome", "alternative", "counts", "p", "p (Holm)"],
              trows),  # fmt: skip
        verdict,
        "",
        f"Tables: `{table_file('evolve_generations')}`, `{table_file('evolve_individuals')}` "
        f"(every candidate), `{table_file('evolve_networks')}`, "
        f"`{table_file('evolve_heldout')}` (every held-out trial), "
        f"`{table_file('evolve_heldout_summary')}`, `{table_file('evolve_tests')}`.",
    ])  # fmt: skip
