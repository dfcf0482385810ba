"""What an evolution reports: the best per generation, the fitness figure, the held-out
summary, best.toml and summary.md."""

from __future__ import annotations

import math
from typing import Any

import pandas as pd

import neuro
from experiments import stats
from experiments.evolve.checkpoint import BEST
from experiments.evolve.parameters import COMPONENTS, Setup, paper_network
from experiments.report import new_figure, table, write_figure


def per_generation(df: pd.DataFrame, setup: Setup) -> pd.DataFrame:
    """Per generation: the best, mean and worst fitness and the best individual's components
    and parameters."""
    out = []
    for g, sel in df.groupby("generation", sort=True):
        best = sel.sort_values(["fitness", "individual"], ascending=[False, True]).iloc[0]
        row = {"generation": int(g), "best_fitness": float(best["fitness"]),
               "mean_fitness": float(sel["fitness"].mean()),
               "worst_fitness": float(sel["fitness"].min()),
               "best_individual": int(best["individual"])}  # fmt: skip
        row |= {c: float(best[c]) for c in COMPONENTS[setup.experiment]}
        names = [p.name for p in setup.parameters] if not setup.structure else ["synapses"]
        row |= {n: best[n] for n in names if n in best}
        out.append(row)
    return pd.DataFrame(out)


def figure(df: pd.DataFrame, setup: Setup):
    """Fitness over generations (every individual, the best and the mean) and the best
    individual's components."""
    gens = per_generation(df, setup)
    comps = COMPONENTS[setup.experiment]
    fig = new_figure(4.2 * (1 + len(comps)), 3.6)
    axes = fig.subplots(1, 1 + len(comps), squeeze=False)[0]
    ax = axes[0]
    ax.plot(df["generation"], df["fitness"], ".", color="0.6", ms=4, label="individuals")
    ax.plot(gens["generation"], gens["best_fitness"], "o-", label="best")
    ax.plot(gens["generation"], gens["mean_fitness"], "s--", label="mean")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    ax.set_title(f"{setup.population} individuals x {setup.trials} trials", fontsize=9)
    for ax, c in zip(axes[1:], comps, strict=True):
        ax.plot(gens["generation"], gens[c], "o-")
        ax.set_xlabel("generation")
        ax.set_ylabel(c.replace("_", " "))
        ax.set_title("best individual", fontsize=9)
        ax.grid(alpha=0.3)
    method = "structure, (mu+lambda)" if setup.structure else "CMA-ES"
    fig.suptitle(f"evolve {setup.experiment} ({method}, start {setup.start}, seed {setup.seed})")
    fig.tight_layout()
    return fig


def heldout_summary(held: pd.DataFrame, setup: Setup) -> pd.DataFrame:
    """Per network (and seen / unseen angles, corner): n and each measure; corner rates with
    Wilson intervals."""
    if held.empty:
        return pd.DataFrame()
    out = []
    groups = ["network", "held_out_angle"] if setup.experiment == "corner" else ["network"]
    for key, sel in held.groupby(groups, sort=False):
        key = key if isinstance(key, tuple) else (key,)
        row: dict[str, Any] = dict(zip(groups, key, strict=True)) | {"n": len(sel)}
        if setup.experiment == "corner":
            for m in ("single_turn", "escaped"):
                k = int(sel[m].sum())
                row[f"{m}_count"] = k
                row[f"{m}_rate"] = k / len(sel)
                row[f"{m}_low"], row[f"{m}_high"] = stats.wilson(k, len(sel))
            ok = sel[sel["escaped"].astype(bool)]
            row["escape_time_s_mean"] = float(ok["escape_time_s"].mean()) if len(ok) else math.nan
        else:
            for m in ("contacts_per_min", "area_m2", "stuck_s"):
                row[f"{m}_mean"] = float(sel[m].mean())
        out.append(row)
    return pd.DataFrame(out)


def write_outputs(folder, setup, df, best, ctrl, held, elapsed) -> None:
    """best.toml, the figure and summary.md."""
    header = (
        f"# Evolved by `trisphere evolve {setup.experiment}` (seed {setup.seed}, start "
        f"{setup.start}): generation {int(best['generation'])}, individual "
        f"{int(best['individual'])}, fitness {float(best['fitness']):.4g}.\n"
    )
    (folder / BEST).write_text(header + neuro.files.dumps(ctrl), encoding="utf-8")
    write_figure(figure(df, setup), folder, "evolution_fitness")
    (folder / "summary.md").write_text(summary_markdown(df, setup, ctrl, held, elapsed),
                                       encoding="utf-8")  # fmt: skip


def summary_markdown(df, setup, ctrl, held, elapsed: float | None = None) -> str:
    gens = per_generation(df, setup)
    comps = list(COMPONENTS[setup.experiment])
    names = [p.name for p in setup.parameters] if not setup.structure else ["synapses"]
    rows = [[int(r["generation"]), r["best_fitness"], r["mean_fitness"], *[r[c] for c in comps],
             *[r.get(n, math.nan) for n in names]] for r in gens.to_dict("records")]  # fmt: skip
    method = ("structure evolution ((mu+lambda), ENS3-style operators, module "
              f"{setup.module})" if setup.structure else "CMA-ES")  # fmt: skip
    w = ", ".join(f"{k} {v:g}" for k, v in setup.fitness)
    lines = [
        f"# Evolution `{setup.experiment}`",
        "",
        f"{method}; {setup.generations} generations x {setup.population} individuals x "
        f"{setup.trials} trials of {setup.seconds:g} s (new seeds each generation), start "
        f"{setup.start}, seed {setup.seed}; fitness weights {w}"
        + (f", {setup.synapse_cost:g} per synapse" if setup.structure else "")
        + ". Every individual is in `evolution.parquet`, every trial in `trials.parquet`; "
        "the best network is `best.toml`.",
        "",
        "![fitness over generations](figures/evolution_fitness.png)",
        "",
        "Best individual per generation:",
        "",
        table(["generation", "best fitness", "mean fitness", *comps, *names], rows, digits=3),
    ]
    diff = ctrl.diff(paper_network())
    if diff:
        lines += ["Best network against the paper's (`ctrl.diff`):", ""]
        lines += [f"- {_diff_text(d)}" for d in diff]
        lines.append("")
    if setup.experiment == "corner":
        on, off = neuro.analysis.mrc_switch_levels(ctrl, resolution=401, updates=400)
        latch = "latches (H1 stays on with nothing seen)" if math.isnan(off) else "does not latch"
        lines += [f"The best network's MRC switches H1 on at I1 = {on:.3f} and off at "
                  f"I1 = {off:.3f}: it {latch}.", ""]  # fmt: skip
    summary = heldout_summary(held, setup)
    if len(summary):
        lines += ["Held-out evaluation (evaluation seeds, never used by the evolution):", ""]
        lines.append(_heldout_table(summary, setup))
    if elapsed is not None:
        lines.append(f"Ran in {elapsed:.1f} s (wall clock).\n")
    return "\n".join(lines)


def _heldout_table(summary: pd.DataFrame, setup: Setup) -> str:
    if setup.experiment == "corner":
        header = ["network", "angles", "n", "one-turn escapes", "escapes", "time to escape (s)"]
        rows = [[r["network"], "unseen" if r["held_out_angle"] else "training", r["n"],
                 stats.fmt_rate(r["single_turn_count"], r["n"]),
                 stats.fmt_rate(r["escaped_count"], r["n"]), r["escape_time_s_mean"]]
                for r in summary.to_dict("records")]  # fmt: skip
    else:
        header = ["network", "n", "contacts/min", "area (m2)", "stuck (s)"]
        rows = [[r["network"], r["n"], r["contacts_per_min_mean"], r["area_m2_mean"],
                 r["stuck_s_mean"]] for r in summary.to_dict("records")]  # fmt: skip
    return table(header, rows)


def _diff_text(d: tuple[str, str, float | None, float | None]) -> str:
    src, tgt, old, new = d
    f = lambda v: "none" if v is None else f"{v:.4g}"  # noqa: E731
    if src == neuro.controller.BIAS:
        return f"bias of {tgt}: {f(old)} -> {f(new)}"
    return f"{src} -> {tgt}: {f(old)} -> {f(new)}"
