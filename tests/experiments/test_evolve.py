"""experiments.evolve and `trisphere evolve`: the same table for any engine, number of workers
and batch size; seeds; resume; the best network as a file the lab loads; structure variation
within a module; bad input (one line, exit 2, nothing written); Ray."""

from __future__ import annotations

import importlib

import numpy as np
import pandas as pd
import pytest

import neuro
from app.cli import main
from robot import measure, metrics

pytest.importorskip("cma", reason="the evolve extra is not installed (pip install cma)")
ev = importlib.import_module("experiments.evolve")

TINY = {
    "generations": 2,
    "population": 4,
    "trials": 3,
    "seconds": 3.0,
    "seed": 3,
    "heldout": 1,
    "progress": False,
}
"""2 generations x 4 individuals x 3 trials of 3 s, and 2 x 7 held-out trials."""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> tuple[pd.DataFrame, object]:
    out = tmp_path_factory.mktemp("evolve") / "run"
    return ev.evolve("corner", workers=1, out=out, **TINY), out


# ----------------------------------------------------------------------- the table
def test_the_table_has_a_row_per_individual_with_components_parameters_and_seeds(tiny):
    df, _ = tiny
    assert list(df[["generation", "individual"]].itertuples(index=False, name=None)) == [
        (g, i) for g in range(2) for i in range(4)
    ]
    for col in ("fitness", *ev.COMPONENTS["corner"], "H1>H1", "H2>H2", "H1>H2", "H2>H1",
                "bias H1", "bias H2", "seeds"):  # fmt: skip
        assert col in df.columns, col
    # The fitness is the documented sum of its components.
    w = ev.FITNESS["corner"]
    expect = (w["one_turn"] * df["one_turn_rate"] + w["escape"] * df["escape_rate"]
              - w["time"] * df["time_to_escape_s"] / TINY["seconds"])  # fmt: skip
    np.testing.assert_allclose(df["fitness"], expect)
    # Bounds hold for every candidate CMA-ES drew.
    assert df[["H1>H1", "H2>H2", "H1>H2", "H2>H1"]].abs().le(10).all().all()
    assert df[["bias H1", "bias H2"]].abs().le(3).all().all()


def test_seeds_are_new_each_generation_shared_within_one_and_never_the_evaluation_seeds(tiny):
    df, out = tiny
    seeds = df.groupby("generation")["seeds"].agg(set)
    assert all(len(s) == 1 for s in seeds)  # every individual of a generation: the same trials
    g0, g1 = (set(map(int, next(iter(s)).split())) for s in seeds)
    assert len(g0) == 3 and not g0 & g1
    trials = pd.read_parquet(out / ev.TRIALS)
    assert set(trials["seed"]) == g0 | g1
    setup = ev.make_setup("corner", **{k: v for k, v in TINY.items() if k != "progress"})
    evaluation = {
        metrics.trial_seed(measure.corner_condition("network", a), i)
        for a, i in ev.heldout_trials(setup)
    }
    held = pd.read_parquet(out / ev.HELDOUT_TABLE)
    assert set(held["seed"]) == evaluation and not evaluation & (g0 | g1)


def test_the_same_seed_gives_the_identical_table_for_any_workers_and_batch_size(tiny):
    df, _ = tiny
    other = ev.evolve("corner", workers=2, batch_size=2, **TINY)
    pd.testing.assert_frame_equal(other, df)
    third = ev.evolve("corner", workers=2, batch_size=5, **(TINY | {"heldout": 0}))
    pd.testing.assert_frame_equal(third, df)


def test_resume_continues_after_the_last_finished_generation(tiny, tmp_path):
    df, _ = tiny
    out = tmp_path / "resumed"
    first = ev.evolve("corner", workers=2, out=out, **(TINY | {"generations": 1}))
    pd.testing.assert_frame_equal(first, df[df["generation"] == 0].reset_index(drop=True))
    again = ev.evolve("corner", workers=2, out=out, resume=True, **TINY)
    pd.testing.assert_frame_equal(again, df)
    # Other options in the same folder are refused, and nothing changes there.
    before = (out / ev.TABLE).read_bytes()
    with pytest.raises(ev.EvolveError, match="other options"):
        ev.evolve("corner", out=out, resume=True, **(TINY | {"population": 6}))
    with pytest.raises(ev.EvolveError, match="add --resume"):
        ev.evolve("corner", out=out, **TINY)
    assert (out / ev.TABLE).read_bytes() == before


def test_the_best_network_is_a_file_the_lab_loads_and_runs_as_its_table_row(tiny):
    from app.cli.options import _compare_with, _network_file

    df, out = tiny
    setup = ev.make_setup("corner", **{k: v for k, v in TINY.items() if k != "progress"})
    best = ev.best_individual(df, setup)
    assert int(best["generation"]) == 1
    assert best["fitness"] == df[df["generation"] == 1]["fitness"].max()
    loaded = neuro.load(out / ev.BEST)
    for p in setup.parameters:
        value = loaded.bias(p.key) if p.is_bias else loaded.weight(*p.key)
        assert value == best[p.name]
    # serve --network and --compare read it (their argument parsers).
    assert isinstance(_network_file(str(out / ev.BEST)), neuro.Controller)
    assert _compare_with(str(out / ev.BEST))[0] == "file"
    summary = (out / "summary.md").read_text()
    assert "Held-out evaluation" in summary and "ctrl.diff" in summary
    assert (out / "figures" / "evolution_fitness.png").stat().st_size > 0
    assert (out / "figures" / "evolution_fitness.svg").stat().st_size > 0


def test_start_zeroed_starts_from_the_network_without_mrc_memory():
    setup = ev.make_setup("corner", start="zeroed")
    np.testing.assert_array_equal(ev.start_vector(setup), [0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    c = ev.candidate(setup, np.array([1.0, 2.0, -1.0, -2.0, 0.5, 0.0]))
    assert dict(c.weights)[("H1", "H1")] == 1.0 and dict(c.biases)["H1"] == 0.5
    only_bias = ev.make_setup("corner", biases=["H1"], start="zeroed")
    # Evolving a bias alone keeps the zeroed memory in every trial.
    assert dict(ev.candidate(only_bias, np.array([0.2])).weights)[("H2", "H1")] == 0.0


# ----------------------------------------------------------------------- structure
def test_structure_variation_stays_within_the_module_and_builds_runnable_networks():
    setup = ev.make_setup("corner", structure=True, neurons=True, sigma=4.0)
    module = ev.Module(setup)
    assert module.neurons == ("H1", "H2") and module.inputs == ("I1", "I2")
    genome = module.genome(module.base)
    assert len(genome.synapses) == 6  # I1>H1, I2>H2, the two self and two cross synapses
    rng = np.random.default_rng(0)
    seen_insert = seen_delete = seen_neuron = False
    g = genome
    for _ in range(200):
        child = ev.vary(g, module, setup, rng)
        keys = {k for k, _ in child.synapses}
        targets = set(module.neurons) | set(child.neurons)
        sources = targets | set(module.inputs)
        assert all(t in targets and s in sources for s, t in keys)
        seen_insert |= bool(keys - {k for k, _ in g.synapses})
        seen_delete |= bool({k for k, _ in g.synapses} - keys)
        seen_neuron |= bool(child.neurons)
        ctrl = module.network(child)
        ctrl.step([1.0, -1.0, 0, 0, 0])
        # Outside the module the network is the paper's.
        outside = {(s.source, s.target, s.weight) for s in ctrl.synapses if s.target not in targets}
        paper = {(s.source, s.target, s.weight) for s in module.base.synapses
                 if s.target not in set(module.neurons)}  # fmt: skip
        assert outside == paper
        assert ev.Genome.from_json(child.to_json()) == child
        g = child
    assert seen_insert and seen_delete and seen_neuron


def test_structure_evolution_keeps_its_parents_and_pays_for_synapses(tmp_path):
    run = TINY | {"population": 4, "heldout": 0}
    df = ev.evolve("corner", structure=True, out=tmp_path, workers=2, **run)
    setup = ev.make_setup("corner", structure=True, **{k: v for k, v in run.items()
                                                        if k != "progress"})  # fmt: skip
    assert setup.mu == 1
    g0, g1 = df[df["generation"] == 0], df[df["generation"] == 1]
    best0 = g0.sort_values(["fitness", "individual"], ascending=[False, True]).iloc[0]
    # The best of generation 0 is generation 1's parent, carried over unchanged...
    assert g1.iloc[0]["genome"] == best0["genome"]
    assert set(g1["parent"]) == {int(best0["individual"])}
    # ...and the fitness pays SYNAPSE_COST per synapse.
    cost = df["fitness"] - (df["one_turn_rate"] + 0.5 * df["escape_rate"]
                            - 0.25 * df["time_to_escape_s"] / run["seconds"])  # fmt: skip
    np.testing.assert_allclose(cost, -ev.SYNAPSE_COST * df["synapses"])
    assert isinstance(neuro.load(tmp_path / ev.BEST), neuro.Controller)


# ----------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "argv",
    [
        ["evolve", "corner", "--weight", "H1>H99"],
        ["evolve", "corner", "--weight", "H1>H1=2:1"],
        ["evolve", "corner", "--bias", "I1"],
        ["evolve", "corner", "--population", "1"],
        ["evolve", "corner", "--start", "best"],
        ["evolve", "corner", "--fitness", "speed=1"],
        ["evolve", "corner", "--seed", "-1"],
        ["evolve", "corner", "--sigma", "nan"],
        ["evolve", "corner", "--angles", "200"],
        ["evolve", "corner", "--neurons"],
        ["evolve", "corner", "--address", "127.0.0.1:1"],
        ["evolve", "corner", "--generations", "1000", "--population", "1000", "--trials", "1000"],
        ["evolve", "walk"],
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(argv, tmp_path, capsys):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--out", str(out), "--quiet"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("trisphere: error:") and "\n" not in err
    assert not out.exists()


def test_cli_runs_and_prints_where_the_outputs_are(tmp_path, capsys):
    out = tmp_path / "cli"
    argv = ["evolve", "corner", "--weight", "H1>H1=0:8", "--bias", "H1", "--generations", "1",
            "--population", "2", "--trials", "1", "--seconds", "1", "--heldout", "0",
            "--seed", "4", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    assert "best:" in capsys.readouterr().out
    df = pd.read_parquet(out / ev.TABLE)
    assert list(df.columns[:2]) == ["generation", "individual"]
    assert {"H1>H1", "bias H1"} <= set(df.columns) and df["H1>H1"].between(0, 8).all()
    assert main([*argv, "--resume"]) == 0  # nothing left to run


# ----------------------------------------------------------------------- Ray
def test_ray_engine_gives_the_identical_table(tiny):
    pytest.importorskip("ray", reason="Ray is not installed (pip install 'trisphere-lab[ray]')")
    df, _ = tiny
    other = ev.evolve("corner", engine="ray", workers=2, **(TINY | {"heldout": 0}))
    pd.testing.assert_frame_equal(other, df)


# ----------------------------------------------------------------------- adaptive sweeps
ADAPTIVE = {
    "sampler": "optuna",
    "budget": 5,
    "seed": 2,
    "weights": {"H1>H1,H2>H2": "0:8:9", "H1>H2,H2>H1": [-8, 0]},
    "angles": [90],
    "trials": 2,
    "seconds": 2.0,
    "progress": False,
}


def test_an_optuna_sweep_is_the_same_for_any_workers_and_batches_and_resumes(tmp_path):
    pytest.importorskip("optuna", reason="the evolve extra is not installed (pip install optuna)")
    sw = importlib.import_module("experiments.sweep")
    df = sw.sweep("corner", workers=2, out=tmp_path, **ADAPTIVE)
    assert list(df["setting"].drop_duplicates()) == [1, 2, 3, 4, 5]
    # Every setting meets the grid's trials: trial i of corner/network/90.
    expect = [metrics.trial_seed(measure.corner_condition("network", 90.0), i) for i in (0, 1)]
    assert (
        df.groupby("setting")["seed"].agg(list) == pd.Series([expect] * 5, index=range(1, 6))
    ).all()
    values = df.groupby("setting")["w:H1>H1,H2>H2"].first()
    assert values.between(0, 8).all() and values.nunique() == 5
    other = sw.sweep("corner", workers=1, batch_size=1, **ADAPTIVE)
    pd.testing.assert_frame_equal(other, df)
    again = sw.sweep("corner", out=tmp_path, resume=True, **ADAPTIVE)
    pd.testing.assert_frame_equal(again, df)
    points = pd.read_csv(tmp_path / "search.csv")
    assert len(points) == 5 and "single_turn" in points.columns
    assert (tmp_path / "summary.md").exists() and (tmp_path / "figures" / "search.png").exists()


def test_yes_lifts_the_trial_limit_of_an_optuna_sweep(monkeypatch):
    pytest.importorskip("optuna", reason="the evolve extra is not installed (pip install optuna)")
    from experiments import adaptive

    sw = importlib.import_module("experiments.sweep")
    monkeypatch.setattr(sw, "TRIAL_LIMIT", 9)  # the budget's 5 settings x 2 trials are 10

    class Searched(Exception):
        pass

    def searching() -> None:
        raise Searched  # past the budget's check: the search would start here

    monkeypatch.setattr(adaptive, "_optuna", searching)
    with pytest.raises(sw.SweepError, match="more than 9 trials"):
        sw.sweep("corner", **ADAPTIVE)
    with pytest.raises(Searched):
        sw.sweep("corner", yes=True, **ADAPTIVE)


@pytest.mark.parametrize(
    "extra",
    [
        ["--sampler", "optuna"],  # no budget
        ["--budget", "3"],  # a budget without the sampler
        ["--sampler", "optuna", "--budget", "3", "--objective", "speed"],
    ],
)
def test_bad_adaptive_sweeps_are_one_line_exit_2_and_write_nothing(extra, tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["sweep", "corner", "--weight", "H1>H1=0:8:3", "--out", str(out), "--quiet", *extra]
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("trisphere: error:") and "\n" not in err
    assert not out.exists()
    with pytest.raises(SystemExit) as exc:  # nothing to search
        main(["sweep", "corner", "--sampler", "optuna", "--budget", "2", "--out", str(out)])
    assert exc.value.code == 2 and not out.exists()


def test_avoidance_evolves_on_runs_of_the_evolution_stage(tmp_path):
    run = {"generations": 1, "population": 2, "trials": 1, "seconds": 1.0, "heldout": 1,
           "weights": ["H1>H1"], "biases": [], "progress": False}  # fmt: skip
    df = ev.evolve("avoidance", out=tmp_path, **run)
    assert list(df.columns[:3]) == ["generation", "individual", "fitness"]
    assert {"contacts_per_min", "coverage_m2", "stuck_s", "H1>H1"} <= set(df.columns)
    w = ev.FITNESS["avoidance"]
    np.testing.assert_allclose(
        df["fitness"],
        w["coverage"] * df["coverage_m2"] - w["contacts"] * df["contacts_per_min"]
        - w["stuck"] * df["stuck_s"] / run["seconds"],
    )  # fmt: skip
    seed = metrics.trial_seed(measure.avoidance_condition(measure.EVOLUTION), ev.make_setup(
        "avoidance", seed=0).index(0, 0))  # fmt: skip
    assert df["seeds"].iloc[0] == str(seed)
    trials = pd.read_parquet(tmp_path / ev.TRIALS)
    assert list(trials["individual"]) == [0, 1]
    # Each row is robot.measure.avoidance_run with that individual's weight, run alone.
    index = ev.make_setup("avoidance", seed=0).index(0, 0)
    for i in (0, 1):
        alone = measure.avoidance_run("network", index, seconds=1.0, stage=measure.EVOLUTION,
                                      weights={("H1", "H1"): float(df["H1>H1"].iloc[i])},
                                      keep_trace=False).row()  # fmt: skip
        for key in ("path_m", "area_m2", "contacts", "stuck_s"):
            assert trials[key].iloc[i] == alone[key], key
    held = pd.read_parquet(tmp_path / ev.HELDOUT_TABLE)
    assert list(held["network"]) == ["evolved", "paper"]
    assert set(held["seed"]) == {metrics.trial_seed(measure.avoidance_condition(), 0)}
