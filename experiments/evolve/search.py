"""Evolution of the network as the MRC was evolved (ENS³, Hülse, Wischmann and Pasemann 2004):
weights and biases by CMA-ES, or the structure of a module by a (μ+λ) evolution with
ENS³-style operators, every fitness from seeded trials on ``trisphere sweep``'s engines.

**What evolves.** A set of weights and biases named as in ``sweep`` (``"H1>H1"``, the synapse
from H1 to itself; ``"bias H1"``), each within bounds (default :data:`WEIGHT_BOUNDS`,
:data:`BIAS_BOUNDS`; ``"H1>H1=0:8"`` gives its own); default the MRC's four recurrent weights
and its two biases (:data:`DEFAULT_WEIGHTS`, :data:`DEFAULT_BIASES`). The rest of the network
is the paper's. The search starts from the paper's values (``start="paper"``), from the
network with the MRC's recurrent weights zeroed (``"zeroed"``) or from values drawn uniformly
within the bounds (``"random"``).

**How.**

* *Weights*: CMA-ES (``cma``, Hansen's reference implementation): a population of
  ``population`` candidates per generation drawn from an adapted Gaussian, bounded by its
  ``BoundTransform``; it uses the fitness ranks only, so the components' scales matter only
  through the weights of the sum. Its random numbers come from a ``RandomState`` of the
  evolution's seed, not numpy's global one.
* *Structure* (``structure=True``): ENS³ varies the structure and the parameters of networks
  with no crossover: each offspring is a parent's copy in which synapses are inserted and
  deleted, neurons inserted and deleted, weights and biases perturbed by Gaussian noise, each
  with its own probability (:data:`OPERATORS`), and the fitness pays a cost per synapse
  (:data:`SYNAPSE_COST`) so that structure which does nothing is removed again. Here the
  variation stays within one module (the MRC by default): its neurons are the targets, they
  and the module's inputs the sources; inserted neurons (``E1``, ``E2``, ...,
  ``neurons=True``) belong to the module. Selection is a (μ+λ) evolution, μ = population / 4
  parents kept: the parents are evaluated again on each generation's trials beside their λ
  offspring and the μ best of all survive, so a parent is never judged on luckier seeds than
  its offspring. Not CMA-ES: a structural change makes a genome of another length, which a
  CMA-ES distribution cannot carry over.

**Fitness** (:data:`FITNESS`, the components reported apart in the table):

* corner: ``one_turn * one_turn_rate + escape * escape_rate - time * time_to_escape_s /
  seconds`` (the time to escape of a trial that does not escape counts as its full length),
  over ``trials`` corner trials spread over the training angles (:data:`TRAIN_ANGLES`);
* avoidance: ``coverage * coverage_m2 - contacts * contacts_per_min - stuck * stuck_s /
  seconds``, over ``trials`` runs of the obstacles arena;
* minus ``synapse_cost`` per synapse of the module when the structure evolves.

**Seeds.** Every generation meets new trials, and all individuals of a generation the same ones
(common random numbers: within a generation, differences are the networks'; across
generations, no network is fitted to a fixed set of starts). Trial ``k`` of generation ``g`` of
an evolution of seed ``S`` has index ``(S * MAX_GENERATIONS + g) * MAX_TRIALS + k`` in the
:data:`robot.measure.EVOLUTION` stage (seed ``trial_seed("evolution/corner/network/<angle>",
index)``), never shared with the evaluation trials. The **held-out** evaluation
(``heldout`` trials per angle) runs the best network and the paper's on evaluation-stage seeds
(those of ``trisphere run corner``) at the training angles and at :data:`HELDOUT_ANGLES`, which
evolution never saw.

**Engines.** ``local`` or ``ray``, as in ``sweep`` (:func:`experiments.sweep.run_tasks`): a
generation's trials are batched by model, run, and put back in order; CMA-ES and the variation
run in this process. The table is the same for any engine, number of workers and batch size
(``tests/experiments/test_evolve.py``).

**Outputs** (``out``): ``evolution.parquet`` (one row per evaluated individual: ``generation``,
``individual``, ``fitness``, each component, one column per parameter, the trials' ``seeds``;
for a structure, the ``genome``, its ``synapses`` and its ``parent``), ``trials.parquet`` (every
fitness trial), ``heldout.parquet``, ``best.toml`` (the best individual of the last generation,
a network file for ``neuro.load``, ``trisphere serve --network`` and ``--compare``),
``figures/evolution_fitness.png`` and ``.svg``, ``summary.md`` and ``evolve.json`` (the
options). Both tables are written whole after each generation (atomically); ``resume=True``
continues after the last finished generation, replaying CMA-ES from the table (each replayed
candidate must equal the stored one bit for bit, or the folder is refused).

Example:
    >>> import experiments
    >>> df = experiments.evolve("corner", start="zeroed", generations=10, population=8,
    ...                         trials=6, seed=1, out="evolved")       # doctest: +SKIP
    >>> df.groupby("generation")["fitness"].max()                      # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import math
import os
import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

import neuro
from experiments import stats
from experiments.report import new_figure, table, write_figure
from robot import batch, corner_batch, measure, metrics

# The package binds the name experiments.sweep to the function; this is the module.
sw: Any = importlib.import_module("experiments.sweep")

EXPERIMENTS = ("corner", "avoidance")
DEFAULT_WEIGHTS = ("H1>H1", "H2>H2", "H1>H2", "H2>H1")
"""The MRC's recurrent synapses: its memory (self excitation) and its mutual inhibition."""
DEFAULT_BIASES = ("H1", "H2")
WEIGHT_BOUNDS = (-10.0, 10.0)
BIAS_BOUNDS = (-3.0, 3.0)
SIGMA = 2.0
"""Initial CMA-ES step size for a parameter of the weights' range (20); a narrower range gets a
proportionally smaller one (the biases' 0.6). The structure evolution's mutation scale is half
of it."""
STARTS = ("paper", "zeroed", "random")
TRAIN_ANGLES = (60.0, 90.0, 120.0)
"""Corner angles of the fitness trials (trial ``k`` at ``angles[k % len(angles)]``)."""
HELDOUT_ANGLES = (45.0, 75.0, 105.0, 135.0)
"""Corner angles of the held-out evaluation only."""
HELDOUT = 10
"""Held-out trials per angle (corner) or runs (avoidance), per network."""
FITNESS: dict[str, dict[str, float]] = {
    "corner": {"one_turn": 1.0, "escape": 0.5, "time": 0.25},
    "avoidance": {"coverage": 1.0, "contacts": 0.1, "stuck": 1.0},
}
"""Weights of the fitness components by experiment (see the module docstring)."""
COMPONENTS = {
    "corner": ("one_turn_rate", "escape_rate", "time_to_escape_s"),
    "avoidance": ("contacts_per_min", "coverage_m2", "stuck_s"),
}
SYNAPSE_COST = 0.01
"""Fitness lost per synapse of the evolving module (``structure=True``): one synapse weighs
what one more one-turn escape in a hundred trials is worth."""
OPERATORS = {
    "mutate": 0.3,
    "insert_synapse": 0.2,
    "delete_synapse": 0.1,
    "insert_neuron": 0.05,
    "delete_neuron": 0.05,
}
"""Probabilities of the structure evolution's operators: each weight and bias of an offspring
is perturbed with ``mutate`` (Gaussian, SIGMA / 2), a synapse is inserted with
``insert_synapse``, one deleted with ``delete_synapse``, and (``neurons=True``) a neuron inserted
or deleted with the last two."""
MAX_NEURONS = 3
"""Neurons an evolution may insert into the module at most."""
MAX_GENERATIONS = 1000
MAX_POPULATION = 1000
MAX_TRIALS = 1000
TRIAL_LIMIT = 500_000
"""Fitness trials an evolution may ask for at most (generations x population x trials)."""
MAX_SEED = 2**31 - 1
FORMAT = 1
META_KEY = b"trisphere.evolve"
TABLE, TRIALS, HELDOUT_TABLE, BEST = (
    "evolution.parquet", "trials.parquet", "heldout.parquet", "best.toml",
)  # fmt: skip


class EvolveError(sw.SweepError):
    """Bad input to an evolution (raised before anything is written or run)."""


# --------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class Parameter:
    """One evolved number: a weight (``key`` = (source, target)) or a bias (``key`` = neuron),
    with its bounds."""

    name: str
    key: tuple[str, str] | str
    low: float
    high: float

    @property
    def is_bias(self) -> bool:
        return isinstance(self.key, str)

    @property
    def neuron(self) -> str:
        """A bias's neuron."""
        assert isinstance(self.key, str), "a weight has no neuron"
        return self.key

    @property
    def synapse(self) -> tuple[str, str]:
        """A weight's ``(source, target)``."""
        assert not isinstance(self.key, str), "a bias has no synapse"
        return self.key


_NAME = r"[A-Za-z_][A-Za-z0-9_]*"


def _bounds(text: str | None, default: tuple[float, float], what: str) -> tuple[float, float]:
    if text is None:
        return default
    m = re.fullmatch(r"\s*([^:]+):([^:]+)\s*", text)
    if not m:
        raise EvolveError(f"{what}: bounds are LO:HI, got {text.strip()[:40]!r}")
    lo, hi = (sw._number(v, what) for v in m.groups())
    if not lo < hi:
        raise EvolveError(f"{what}: LO must be below HI, got {lo:g}:{hi:g}")
    return lo, hi


def parse_weight(text: str) -> Parameter:
    """``"SRC>TGT"`` or ``"SRC>TGT=LO:HI"``."""
    m = re.fullmatch(rf"\s*({_NAME})\s*>\s*({_NAME})\s*(?:=(.*))?", str(text), flags=re.S)
    if not m:
        raise EvolveError(
            f"--weight {str(text).strip()[:40]!r}: expected SRC>TGT or SRC>TGT=LO:HI "
            "(e.g. H1>H1=0:8)"
        )
    src, tgt, bounds = m.groups()
    name = f"{src}>{tgt}"
    return Parameter(name, (src, tgt), *_bounds(bounds, WEIGHT_BOUNDS, f"--weight {name}"))


def parse_bias(text: str) -> Parameter:
    """``"NEURON"`` or ``"NEURON=LO:HI"``."""
    m = re.fullmatch(rf"\s*({_NAME})\s*(?:=(.*))?", str(text), flags=re.S)
    if not m:
        raise EvolveError(
            f"--bias {str(text).strip()[:40]!r}: expected NEURON or NEURON=LO:HI (e.g. H1=-2:2)"
        )
    name, bounds = m.groups()
    return Parameter(f"bias {name}", name, *_bounds(bounds, BIAS_BOUNDS, f"--bias {name}"))


def column(key: tuple[str, str] | str) -> str:
    """The table column of a parameter: ``"H1>H1"``, ``"bias H1"``. A sweep names the same
    parameters ``"w:H1>H1"`` and ``"b:H1"`` (:func:`experiments.sweep.weight_column`)."""
    return f"bias {key}" if isinstance(key, str) else f"{key[0]}>{key[1]}"


def paper_network() -> neuro.Controller:
    ctrl = neuro.make_controller("network")
    assert isinstance(ctrl, neuro.Controller), "the network kind is a neuro.Controller"
    return ctrl


MRC_RECURRENT = tuple((s.source, s.target) for s in neuro.weights.MRC_RECURRENT)


# --------------------------------------------------------------------------- the setup
@dataclass(frozen=True)
class Setup:
    """A checked evolution (:func:`make_setup`); :meth:`identity` is what a resumed one must
    share."""

    experiment: str
    parameters: tuple[Parameter, ...]
    structure: bool
    neurons: bool
    module: str
    generations: int
    population: int
    trials: int
    seed: int
    start: str
    sigma: float
    angles: tuple[float, ...]
    seconds: float
    wheels: str
    mechanics: str
    fitness: tuple[tuple[str, float], ...]
    synapse_cost: float
    heldout: int

    @property
    def mu(self) -> int:
        """Parents kept by the structure evolution."""
        return max(1, self.population // 4)

    def identity(self) -> dict[str, Any]:
        d = self.as_dict()
        d.pop("generations")
        d.pop("heldout")
        return d

    def as_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["parameters"] = [[p.name, p.low, p.high] for p in self.parameters]
        d["angles"] = [a for a in self.angles if not math.isnan(a)]
        d["fitness"] = dict(self.fitness)
        return d

    def index(self, generation: int, k: int) -> int:
        """Trial ``k`` of ``generation``: its index in the evolution stage."""
        return (self.seed * MAX_GENERATIONS + generation) * MAX_TRIALS + k

    def angle(self, k: int) -> float:
        return self.angles[k % len(self.angles)]


def _count(value: Any, what: str, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise EvolveError(f"{what} must be a whole number, got {value!r}")
    if not low <= value <= high:
        raise EvolveError(f"{what} must be in {low}..{high}, got {value}")
    return int(value)


def _parse_fitness(experiment: str, fitness: Mapping[str, float] | str | None):
    weights = dict(FITNESS[experiment])
    if fitness is None:
        return tuple(weights.items())
    items: dict[str, Any] = {}
    if isinstance(fitness, str):
        for part in fitness.split(","):
            name, eq, value = part.partition("=")
            if not eq:
                raise EvolveError(f"--fitness: expected NAME=WEIGHT,..., got {part.strip()!r}")
            items[name.strip()] = value
    else:
        items = dict(fitness)
    for name, value in items.items():
        if name not in weights:
            raise EvolveError(
                f"--fitness: no component {name!r} for {experiment}; choose from "
                + ", ".join(weights)
            )
        weights[name] = sw._number(str(value), f"--fitness {name}")
    return tuple(weights.items())


@dataclass(frozen=True)
class Options:
    """An evolution's options as given, before :func:`make_setup` checks them: the keyword
    arguments that :func:`evolve` and :func:`make_setup` share, declared here alone.

    Attributes:
        weights: synapses ``"SRC>TGT"`` (``"SRC>TGT=LO:HI"`` with bounds); biases: neurons
            (``"N=LO:HI"``); both ``None``: the MRC's recurrent weights and biases.
        structure: evolve the module's structure (ENS³-style, (μ+λ)); ``neurons``: also
            insert and delete neurons.
        generations, population, trials: per generation ``population`` individuals, each on
            the same ``trials`` fitness trials.
        seed: the evolution's seed (its trials' indices, CMA-ES's random numbers, the
            variation's).
        start: ``"paper"``, ``"zeroed"`` or ``"random"`` (see the module docstring).
        sigma: CMA-ES's initial step size.
        angles: training corner angles (default :data:`TRAIN_ANGLES`).
        seconds: trial length (default the experiment's).
        wheels, mechanics: the robot the trials run (one of each).
        fitness: the components' weights (``{"one_turn": 1, ...}`` or ``"one_turn=1,..."``).
        synapse_cost: fitness lost per synapse of the module (structure).
        heldout: held-out trials per angle for the final evaluation (0: none).
    """

    weights: Sequence[str] | None = None
    biases: Sequence[str] | None = None
    structure: bool = False
    neurons: bool = False
    generations: int = 10
    population: int = 8
    trials: int = 6
    seed: int = 0
    start: str = "paper"
    sigma: float = SIGMA
    angles: Sequence[float] | str | None = None
    seconds: float | None = None
    wheels: str = "friction"
    mechanics: str = "lab"
    fitness: Mapping[str, float] | str | None = None
    synapse_cost: float = SYNAPSE_COST
    heldout: int = HELDOUT


def make_setup(experiment: str = "corner", **options: Any) -> Setup:
    """A checked :class:`Setup`; ``options`` are the fields of :class:`Options`.

    Raises:
        EvolveError: anything wrong, naming it.
        TypeError: an option :class:`Options` does not have.
    """
    o = Options(**options)
    if experiment not in EXPERIMENTS:
        raise EvolveError(f"unknown experiment {experiment!r}; choose from corner, avoidance")
    runner = sw.experiments_available().get(experiment)
    if runner is None:
        raise EvolveError(f"the {experiment} experiment is not available here")
    generations = _count(o.generations, "--generations", 1, MAX_GENERATIONS)
    population = _count(o.population, "--population", 2, MAX_POPULATION)
    trials = _count(o.trials, "--trials", 1, MAX_TRIALS)
    seed = _count(o.seed, "--seed", 0, MAX_SEED)
    heldout = _count(o.heldout, "--heldout", 0, MAX_TRIALS)
    if generations * population * trials > TRIAL_LIMIT:
        raise EvolveError(
            f"{generations} generations x {population} x {trials} trials is more than "
            f"{TRIAL_LIMIT:,} trials"
        )
    if o.start not in STARTS:
        raise EvolveError(f"unknown --start {o.start!r}; choose from {', '.join(STARTS)}")
    sigma = sw._number(str(o.sigma), "--sigma")
    if not 0 < sigma <= 20:
        raise EvolveError(f"--sigma must be in (0, 20], got {sigma:g}")
    if o.neurons and not o.structure:
        raise EvolveError("--neurons needs --structure (structure variation inserts neurons)")
    synapse_cost = sw._number(str(o.synapse_cost), "--synapse-cost")
    if synapse_cost < 0:
        raise EvolveError(f"--synapse-cost must be >= 0, got {synapse_cost:g}")
    try:
        angles_t = sw._grid_angles(runner, experiment, o.angles)
        if not runner.has_angles:
            angles_t = (math.nan,)
        elif o.angles is None:
            angles_t = TRAIN_ANGLES
        wheels_t = sw._listed(o.wheels, "wheel model", batch_models(), ("friction",))
        mech_t = sw._listed(o.mechanics, "mechanics", ("lab", "paper"), ("lab",))
    except sw.SweepError as exc:
        raise EvolveError(str(exc)) from None
    if len(wheels_t) != 1 or len(mech_t) != 1:
        raise EvolveError("an evolution runs on one wheel model and one mechanics")
    secs = runner.default_seconds if o.seconds is None else sw._number(str(o.seconds), "--seconds")
    if not 0.0 < secs <= 3600.0:
        raise EvolveError(f"--seconds must be in (0, 3600], got {secs:g}")
    params = _parameters(o.weights, o.biases)
    module = _module(params)
    if o.structure and not module:
        raise EvolveError("--structure needs parameters of one module (their target neurons)")
    return Setup(
        experiment=experiment, parameters=params, structure=bool(o.structure),
        neurons=bool(o.neurons), module=module, generations=generations,
        population=population, trials=trials, seed=seed, start=o.start, sigma=sigma,
        angles=tuple(float(a) for a in angles_t), seconds=float(secs), wheels=wheels_t[0],
        mechanics=mech_t[0], fitness=_parse_fitness(experiment, o.fitness),
        synapse_cost=synapse_cost, heldout=heldout,
    )  # fmt: skip


def batch_models() -> tuple[str, ...]:
    import robot

    return tuple(robot.WHEEL_MODELS)


def _parameters(weights, biases) -> tuple[Parameter, ...]:
    if isinstance(weights, str):
        weights = [weights]
    if isinstance(biases, str):
        biases = [biases]
    if weights is None and biases is None:
        weights, biases = DEFAULT_WEIGHTS, DEFAULT_BIASES
    params = [parse_weight(w) for w in weights or ()] + [parse_bias(b) for b in biases or ()]
    names = [p.name for p in params]
    for n in names:
        if names.count(n) > 1:
            raise EvolveError(f"{n} is named twice")
    base = paper_network()
    for p in params:
        try:
            if p.is_bias:
                base.edit(biases={p.neuron: p.low})
            else:
                base.edit(weights={p.synapse: p.low})
        except ValueError as exc:
            flag = "--bias" if p.is_bias else "--weight"
            raise EvolveError(f"{flag} {p.name}: {exc}") from None
    return tuple(params)


def _module(params: Sequence[Parameter]) -> str:
    """The module the structure evolution varies: that of the parameters' target neurons."""
    base = paper_network()
    module_of = {n.name: n.module for n in base.neuron_table}
    targets = {p.neuron if p.is_bias else p.synapse[1] for p in params}
    modules = {module_of[t] for t in targets}
    return modules.pop() if len(modules) == 1 else ""


# --------------------------------------------------------------------------- genomes
def base_network(setup: Setup) -> neuro.Controller:
    """The network an evolution varies: the paper's, its MRC memory zeroed for
    ``start="zeroed"``."""
    ctrl = paper_network()
    if setup.start == "zeroed":
        ctrl.edit(weights={k: 0.0 for k in MRC_RECURRENT})
    return ctrl


def start_vector(setup: Setup) -> np.ndarray:
    """The parameters' values the search starts from."""
    if setup.start == "random":
        rng = np.random.default_rng([setup.seed, 1])
        return np.array([rng.uniform(p.low, p.high) for p in setup.parameters])
    base = base_network(setup)
    values = [base.bias(p.neuron) if p.is_bias else base.weight(*p.synapse)
              for p in setup.parameters]  # fmt: skip
    lows = np.array([p.low for p in setup.parameters])
    highs = np.array([p.high for p in setup.parameters])
    return np.clip(np.array(values, dtype=float), lows, highs)


@dataclass(frozen=True)
class Genome:
    """A structure evolution's individual: the module's synapses ``(source, target) ->
    weight``, the biases of its neurons and the neurons inserted into it."""

    synapses: tuple[tuple[tuple[str, str], float], ...]
    biases: tuple[tuple[str, float], ...]
    neurons: tuple[str, ...] = ()

    def to_json(self) -> str:
        return json.dumps(
            {"synapses": [[s, t, w] for (s, t), w in self.synapses],
             "biases": [[n, b] for n, b in self.biases], "neurons": list(self.neurons)}
        )  # fmt: skip

    @classmethod
    def from_json(cls, text: str) -> Genome:
        d = json.loads(text)
        return cls(
            tuple(((str(s), str(t)), float(w)) for s, t, w in d["synapses"]),
            tuple((str(n), float(b)) for n, b in d["biases"]),
            tuple(str(n) for n in d["neurons"]),
        )


class Module:
    """Where the structure evolution may put synapses: targets are the module's neurons (and
    those inserted), sources those and the inputs that feed the module in the paper's
    network."""

    def __init__(self, setup: Setup) -> None:
        base = base_network(setup)
        self.name = setup.module
        self.neurons = tuple(n.name for n in base.neuron_table if n.module == setup.module)
        members = set(self.neurons)
        feeding = {s.source for s in base.synapses if s.target in members} - members
        self.inputs = tuple(sorted(feeding))
        self.base = base

    def sources(self, genome: Genome) -> tuple[str, ...]:
        return self.inputs + self.neurons + genome.neurons

    def targets(self, genome: Genome) -> tuple[str, ...]:
        return self.neurons + genome.neurons

    def possible(self) -> tuple[tuple[str, str], ...]:
        """Every synapse of the paper's module neurons (the table's columns)."""
        return tuple((s, t) for t in self.neurons for s in self.inputs + self.neurons)

    def genome(self, ctrl: neuro.Controller, random: np.random.Generator | None = None,
               setup: Setup | None = None) -> Genome:  # fmt: skip
        """The module of ``ctrl`` as a genome (zero weights: no synapse); ``random`` redraws
        every weight and bias within the bounds."""
        members = set(self.neurons)
        syn = tuple(
            ((s.source, s.target), float(s.weight))
            for s in ctrl.synapses
            if s.target in members and s.weight != 0.0
        )
        bias = tuple((n, float(ctrl.bias(n))) for n in self.neurons)
        if random is not None and setup is not None:
            lo, hi = WEIGHT_BOUNDS
            syn = tuple((k, float(random.uniform(lo, hi))) for k, _ in syn)
            blo, bhi = BIAS_BOUNDS
            bias = tuple((n, float(random.uniform(blo, bhi))) for n, _ in bias)
        return Genome(syn, bias)

    def network(self, genome: Genome) -> neuro.Controller:
        """The paper's network with this module replaced by ``genome``."""
        base = self.base
        members = set(self.neurons)
        added = {n: 0.0 for n in genome.neurons}
        biases = dict(genome.biases)
        neurons = []
        for n in base.neuron_table:
            b = biases.get(n.name, n.bias)
            neurons.append(n if b == n.bias else dataclasses.replace(n, bias=b, origin="user"))
        for name in added:
            neurons.append(
                neuro.Neuron(name, self.name, "inserted by evolution", "tanh",
                             biases.get(name, 0.0), "user")
            )  # fmt: skip
        theirs = {(s.source, s.target): s for s in base.synapses}
        synapses = [s for s in base.synapses if s.target not in members]
        for key, w in genome.synapses:
            old = theirs.get(key)
            if old is not None and old.weight == w:
                synapses.append(old)
            else:
                synapses.append(neuro.Synapse(key[0], key[1], w, "user", "evolved"))
        return neuro.Controller.from_parts(
            neurons, synapses, base.initial, without=base.without,
            optional_synapses=base.optional_synapses, mrc_memory=base.mrc_memory,
        )  # fmt: skip


def vary(parent: Genome, module: Module, setup: Setup, rng: np.random.Generator) -> Genome:
    """An offspring of ``parent`` by ENS³-style variation (:data:`OPERATORS`), within the
    module, weights and biases kept within :data:`WEIGHT_BOUNDS` and :data:`BIAS_BOUNDS`."""
    scale = setup.sigma / 2
    synapses = dict(parent.synapses)
    biases = dict(parent.biases)
    neurons = list(parent.neurons)
    wlo, whi = WEIGHT_BOUNDS
    blo, bhi = BIAS_BOUNDS
    for key in sorted(synapses):
        if rng.random() < OPERATORS["mutate"]:
            synapses[key] = float(np.clip(synapses[key] + rng.normal(0, scale), wlo, whi))
    for name in sorted(biases):
        if rng.random() < OPERATORS["mutate"]:
            biases[name] = float(np.clip(biases[name] + rng.normal(0, scale), blo, bhi))
    g = Genome(tuple(synapses.items()), tuple(biases.items()), tuple(neurons))
    if rng.random() < OPERATORS["insert_synapse"]:
        free = [(s, t) for t in module.targets(g) for s in module.sources(g)
                if (s, t) not in synapses]  # fmt: skip
        if free:
            key = free[int(rng.integers(len(free)))]
            synapses[key] = float(np.clip(rng.normal(0, setup.sigma), wlo, whi))
    if rng.random() < OPERATORS["delete_synapse"] and synapses:
        keys = sorted(synapses)
        del synapses[keys[int(rng.integers(len(keys)))]]
    if setup.neurons:
        if rng.random() < OPERATORS["insert_neuron"] and len(neurons) < MAX_NEURONS:
            name = next(f"E{i}" for i in range(1, MAX_NEURONS + 2) if f"E{i}" not in neurons)
            neurons.append(name)
            biases[name] = 0.0
            g = Genome((), (), tuple(neurons))
            src = module.sources(g)[int(rng.integers(len(module.sources(g))))]
            tgt = module.neurons[int(rng.integers(len(module.neurons)))]
            synapses[(src, name)] = float(np.clip(rng.normal(0, setup.sigma), wlo, whi))
            synapses[(name, tgt)] = float(np.clip(rng.normal(0, setup.sigma), wlo, whi))
        if rng.random() < OPERATORS["delete_neuron"] and neurons:
            gone = neurons.pop(int(rng.integers(len(neurons))))
            biases.pop(gone, None)
            synapses = {k: w for k, w in synapses.items() if gone not in k}
    ordered = tuple(sorted(synapses.items(), key=lambda kv: (kv[0][1], kv[0][0])))
    return Genome(ordered, tuple(biases.items()), tuple(neurons))


# --------------------------------------------------------------------------- trials
def _spec(setup: Setup, index: int, angle: float, stage: str | None, weights=(), biases=(),
          network: str | None = None) -> Any:  # fmt: skip
    """One trial of ``setup``'s experiment with these weights, biases or network file."""
    if setup.experiment == "corner":
        return corner_batch.CornerSpec(
            kind="network", angle=angle, index=index, wheels=setup.wheels,
            mechanics=setup.mechanics, seconds=setup.seconds, weights=tuple(weights),
            biases=tuple(biases), network=network, stage=stage,
        )  # fmt: skip
    spec = {"kind": "network", "index": index, "wheels": setup.wheels,
            "mechanics": setup.mechanics, "seconds": setup.seconds, "stage": stage}  # fmt: skip
    if weights:
        spec["weights"] = tuple(weights)
    if biases:
        spec["biases"] = tuple(biases)
    if network is not None:
        spec["network"] = network
    return spec


@dataclass(frozen=True)
class Candidate:
    """What one individual's trials run: weights and biases on the base network, or a whole
    network file (a structure)."""

    weights: tuple[tuple[tuple[str, str], float], ...] = ()
    biases: tuple[tuple[str, float], ...] = ()
    network: str | None = None


def candidate(setup: Setup, x: np.ndarray) -> Candidate:
    """The trials' changes for parameter vector ``x`` (the zeroed memory where it applies)."""
    weights: dict[tuple[str, str], float] = {}
    if setup.start == "zeroed":
        weights.update({k: 0.0 for k in MRC_RECURRENT})
    biases: dict[str, float] = {}
    for p, v in zip(setup.parameters, x, strict=True):
        if p.is_bias:
            biases[p.neuron] = float(v)
        else:
            weights[p.synapse] = float(v)
    return Candidate(tuple(weights.items()), tuple(biases.items()))


def run_trials(
    setup: Setup,
    jobs: Sequence[tuple[Any, int, Any]],
    engine: str,
    workers: int | None,
    batch_size: int | None,
    bar: Any,
) -> dict[tuple[Any, int], dict[str, Any]]:
    """Rows of ``(key, k, spec)`` trials by ``(key, k)``, through the sweep's engines."""
    out: dict[tuple[Any, int], dict[str, Any]] = {}

    def on_rows(task: Any, rows: list[dict[str, Any]]) -> None:
        for (key, k, _), row in zip(task.trials, rows, strict=True):
            out[(key, k)] = row

    runner = sw.experiments_available()[setup.experiment]
    size = sw.batch_size_for(engine, len(jobs), workers, batch_size)
    sw.run_tasks(setup.experiment, sw.plan_tasks(runner, jobs, size), engine, workers, on_rows,
                 bar)  # fmt: skip
    return out


def components(setup: Setup, rows: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """The fitness components of one individual's trials."""
    if setup.experiment == "corner":
        escaped = np.array([bool(r["escaped"]) for r in rows])
        times = np.array([float(r["escape_time_s"]) if e else setup.seconds
                          for r, e in zip(rows, escaped, strict=True)])  # fmt: skip
        return {
            "one_turn_rate": float(np.mean([bool(r["single_turn"]) for r in rows])),
            "escape_rate": float(escaped.mean()),
            "time_to_escape_s": float(times.mean()),
        }
    return {
        "contacts_per_min": float(np.mean([r["contacts_per_min"] for r in rows])),
        "coverage_m2": float(np.mean([r["area_m2"] for r in rows])),
        "stuck_s": float(np.mean([r["stuck_s"] for r in rows])),
    }


def fitness_of(setup: Setup, parts: Mapping[str, float], synapses: int = 0) -> float:
    w = dict(setup.fitness)
    if setup.experiment == "corner":
        f = (w["one_turn"] * parts["one_turn_rate"] + w["escape"] * parts["escape_rate"]
             - w["time"] * parts["time_to_escape_s"] / setup.seconds)  # fmt: skip
    else:
        f = (w["coverage"] * parts["coverage_m2"] - w["contacts"] * parts["contacts_per_min"]
             - w["stuck"] * parts["stuck_s"] / setup.seconds)  # fmt: skip
    if setup.structure:
        f -= setup.synapse_cost * synapses
    return float(f)


def _evaluate(setup, generation, candidates, engine, workers, batch_size, bar):
    """Every candidate of a generation on the generation's trials: their rows (with the
    individual and generation) and each one's components."""
    jobs = []
    for i, c in enumerate(candidates):
        for k in range(setup.trials):
            spec = _spec(setup, setup.index(generation, k), setup.angle(k), measure.EVOLUTION,
                         c.weights, c.biases, c.network)  # fmt: skip
            jobs.append((i, k, spec))
    rows = run_trials(setup, jobs, engine, workers, batch_size, bar)
    trial_rows, parts = [], []
    for i in range(len(candidates)):
        mine = [rows[(i, k)] for k in range(setup.trials)]
        parts.append(components(setup, mine))
        for row in mine:
            trial_rows.append({"generation": generation, "individual": i} | row)
    return trial_rows, parts


# --------------------------------------------------------------------------- storage
def _write_parquet(df: pd.DataFrame, path: Path, meta: Mapping[str, Any]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    frame = df.copy()
    if "error" in frame.columns:
        frame["error"] = frame["error"].astype(object).where(frame["error"].notna(), None)
    table_ = pa.Table.from_pandas(frame, preserve_index=False)
    if "error" in table_.column_names:
        i = table_.column_names.index("error")
        table_ = table_.set_column(i, "error", table_.column("error").cast(pa.string()))
    table_ = table_.replace_schema_metadata(
        (table_.schema.metadata or {}) | {META_KEY: json.dumps(dict(meta)).encode()}
    )
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    pq.write_table(table_, tmp)
    os.replace(tmp, path)


def _read_meta(path: Path) -> dict[str, Any]:
    import pyarrow.parquet as pq

    try:
        raw = (pq.read_schema(path).metadata or {}).get(META_KEY)
        return json.loads(raw) if raw else {}
    except Exception:  # a file that is not ours: refused by the caller
        return {}


def _meta(setup: Setup) -> dict[str, Any]:
    return {"format": FORMAT, "code": sw.code_fingerprint(), "setup": setup.identity()}


def _previous(out: Path | None, setup: Setup, resume: bool) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The finished generations in ``out`` (refused unless resuming the same evolution)."""
    empty = pd.DataFrame(), pd.DataFrame()
    if out is None:
        return empty
    if out.exists() and not out.is_dir():
        raise EvolveError(f"--out {out}: exists and is not a folder")
    path = out / TABLE
    if not path.exists():
        return empty
    if not resume:
        raise EvolveError(
            f"{path} holds an evolution already; add --resume to continue it or choose "
            "another --out"
        )
    meta = _read_meta(path)
    if meta.get("code") != sw.code_fingerprint():
        raise EvolveError(
            f"the evolution in {out} was made by other code (fingerprint {meta.get('code')}, "
            f"now {sw.code_fingerprint()}); choose another --out"
        )
    if meta.get("setup") != json.loads(json.dumps(setup.identity())):
        raise EvolveError(
            f"the evolution in {out} has other options ({_difference(meta.get('setup'), setup)}"
            "); resume it with the same options (only --generations may grow)"
        )
    df = pd.read_parquet(path)
    trials = pd.read_parquet(out / TRIALS) if (out / TRIALS).exists() else pd.DataFrame()
    done = int(df["generation"].max()) + 1 if len(df) else 0
    if len(trials):
        trials = trials[trials["generation"] < done]
    return df, trials


def _difference(stored: Any, setup: Setup) -> str:
    if not isinstance(stored, dict):
        return "unreadable"
    mine = json.loads(json.dumps(setup.identity()))
    for k, v in mine.items():
        if stored.get(k) != v:
            return f"{k}: {stored.get(k)!r} there, {v!r} now"
    return "unknown"


# --------------------------------------------------------------------------- evolution
def _cma(setup: Setup):
    try:
        import cma
    except ImportError:
        raise EvolveError(
            "evolution needs cma: pip install 'trisphere-lab[evolve]' (or 'cma>=3.3')"
        ) from None
    lows = [p.low for p in setup.parameters]
    highs = [p.high for p in setup.parameters]
    rng = np.random.RandomState(setup.seed)
    opts = {"popsize": setup.population, "seed": setup.seed + 1, "bounds": [lows, highs],
            "randn": rng.randn, "verbose": -9,
            "CMA_stds": [(p.high - p.low) / (WEIGHT_BOUNDS[1] - WEIGHT_BOUNDS[0])
                         for p in setup.parameters], "tolfun": 0, "tolx": 0,
            "tolflatfitness": 10**9, "tolstagnation": 10**9}  # fmt: skip
    return cma.CMAEvolutionStrategy(start_vector(setup).tolist(), setup.sigma, opts)


def _generation_rows(setup, generation, parts, genomes_cols, extra) -> list[dict[str, Any]]:
    seeds = []
    for k in range(setup.trials):
        s = _spec(setup, setup.index(generation, k), setup.angle(k), measure.EVOLUTION)
        seeds.append(str(s.seed if hasattr(s, "seed") else _avoidance_seed(s["index"])))
    rows = []
    for i, part in enumerate(parts):
        row = {"generation": generation, "individual": i, "fitness": extra[i]["fitness"]}
        row |= part
        row |= genomes_cols[i]
        row |= {k: v for k, v in extra[i].items() if k != "fitness"}
        row["seeds"] = " ".join(seeds)
        rows.append(row)
    return rows


def _avoidance_seed(index: int) -> int:
    return metrics.trial_seed(measure.avoidance_condition(measure.EVOLUTION), index)


def _columns_of_vector(setup: Setup, x: np.ndarray) -> dict[str, float]:
    return {p.name: float(v) for p, v in zip(setup.parameters, x, strict=True)}


def _columns_of_genome(module: Module, genome: Genome) -> dict[str, Any]:
    syn = dict(genome.synapses)
    cols: dict[str, Any] = {column(k): float(syn.get(k, math.nan)) for k in module.possible()}
    cols |= {column(n): float(b) for n, b in genome.biases if n in module.neurons}
    cols["synapses"] = len(syn)
    cols["neurons"] = len(genome.neurons)
    cols["genome"] = genome.to_json()
    return cols


def evolve(
    experiment: str = "corner",
    *,
    engine: str = "local",
    address: str | None = None,
    workers: int | None = None,
    batch_size: int | None = None,
    out: str | os.PathLike[str] | None = None,
    resume: bool = False,
    progress: bool = True,
    **options: Any,
) -> pd.DataFrame:
    """Run an evolution (see the module docstring) and return its table, one row per
    evaluated individual, in the order (generation, individual).

    Args:
        experiment: ``"corner"`` or ``"avoidance"``.
        options: what evolves and how (``weights=``, ``generations=``, ``start=``, ...): the
            fields of :class:`Options`, checked by :func:`make_setup`.
        engine, address, workers, batch_size: as :func:`experiments.sweep.sweep`.
        out: the folder of the outputs; ``None`` keeps nothing on disk.
        resume: continue the evolution in ``out`` after its last finished generation.
        progress: a progress bar with the time left (stderr).

    Raises:
        EvolveError: bad input (nothing is written or run).
        TypeError: an option :class:`Options` does not have.
    """
    setup = make_setup(experiment, **options)
    try:
        sw._check_engine(engine, address, workers, batch_size, resume, out)
    except sw.SweepError as exc:
        raise EvolveError(str(exc)) from None
    es = None if setup.structure else _cma(setup)
    if engine == "ray":
        sw._ray()
        if address is not None:
            sw.check_address(address)
    folder = Path(out) if out is not None else None
    have, have_trials = _previous(folder, setup, resume)
    done = int(have["generation"].max()) + 1 if len(have) else 0
    todo = max(0, setup.generations - done)
    held_needed = setup.heldout > 0 and not (
        todo == 0 and folder is not None and _heldout_done(folder, setup)
    )
    from tqdm import tqdm

    total = todo * setup.population * setup.trials
    total += _heldout_size(setup) if held_needed else 0
    started = time.perf_counter()
    with sw.ray_session(engine, address, workers, total > 0), tqdm(
        total=total, unit="trial", desc=f"evolve {setup.experiment}", disable=not progress,
        smoothing=0.1,
    ) as bar:  # fmt: skip
        if folder is not None:  # Ray has answered: from here on, the run writes
            folder.mkdir(parents=True, exist_ok=True)
            (folder / "evolve.json").write_text(
                json.dumps(setup.as_dict() | {"code": sw.code_fingerprint()}, indent=2) + "\n"
            )
        run = _Run(setup, engine, workers, batch_size, bar, folder)
        df, trial_df = run.generations(es, have, have_trials, done)
        best = best_individual(df, setup)
        ctrl = network_of(setup, best)
        held = run.heldout(ctrl) if held_needed else _read_heldout(folder)
    elapsed = time.perf_counter() - started
    if folder is not None:
        write_outputs(folder, setup, df, best, ctrl, held, elapsed)
    return df


class _Run:
    """The generations of one evolution, written after each."""

    def __init__(self, setup, engine, workers, batch_size, bar, folder) -> None:
        self.setup, self.engine, self.workers = setup, engine, workers
        self.batch_size, self.bar, self.folder = batch_size, bar, folder
        self.meta = _meta(setup)

    def _save(self, tables: list[pd.DataFrame], trials: list[pd.DataFrame]):
        df = pd.concat([t for t in tables if len(t)], ignore_index=True)
        tr = pd.concat([t for t in trials if len(t)], ignore_index=True)
        if self.folder is not None:
            _write_parquet(tr, self.folder / TRIALS, self.meta)
            _write_parquet(df, self.folder / TABLE, self.meta)
        return df, tr

    def generations(self, es, have: pd.DataFrame, have_trials: pd.DataFrame, done: int):
        setup = self.setup
        tables, trials = [have], [have_trials]
        df, tr = have, have_trials
        if es is not None:
            for g in range(done):  # replay CMA-ES from the table
                xs = _ask(es)
                sel = have[have["generation"] == g].sort_values("individual")
                stored = sel[[p.name for p in setup.parameters]].to_numpy(float)
                if not np.array_equal(np.array(xs), stored):
                    raise EvolveError(
                        f"replaying generation {g} of {self.folder} gives other candidates "
                        "(another machine's arithmetic, or another cma version); choose "
                        "another --out"
                    )
                es.tell(xs, [-f for f in sel["fitness"].to_numpy(float)])
        for g in range(done, setup.generations):
            if es is not None:
                xs = _ask(es)
                cands = [candidate(setup, x) for x in xs]
                cols = [_columns_of_vector(setup, x) for x in xs]
                extra_cols: list[dict[str, Any]] = [{} for _ in xs]
            else:
                cands, cols, extra_cols = self._structure_generation(g, df)
            rows, parts = _evaluate(setup, g, cands, self.engine, self.workers,
                                    self.batch_size, self.bar)  # fmt: skip
            fits = [fitness_of(setup, p, int(c.get("synapses", 0))) for p, c in
                    zip(parts, cols, strict=True)]  # fmt: skip
            if es is not None:
                es.tell(xs, [-f for f in fits])
            extra = [e | {"fitness": f} for e, f in zip(extra_cols, fits, strict=True)]
            tables.append(pd.DataFrame(_generation_rows(setup, g, parts, cols, extra)))
            trials.append(pd.DataFrame(rows))
            df, tr = self._save(tables, trials)
        return df, tr

    def _structure_generation(self, g: int, df: pd.DataFrame):
        setup = self.setup
        module = Module(setup)
        rng = np.random.default_rng([setup.seed, 2, g])
        if g == 0:
            random = np.random.default_rng([setup.seed, 1]) if setup.start == "random" else None
            first = module.genome(module.base, random, setup)
            genomes = [first] + [vary(first, module, setup, rng)
                                 for _ in range(setup.population - 1)]  # fmt: skip
            parents = [-1] * setup.population
        else:
            last = df[df["generation"] == g - 1].sort_values(
                ["fitness", "individual"], ascending=[False, True], kind="stable"
            )
            kept = last.head(setup.mu)
            elite = [Genome.from_json(t) for t in kept["genome"]]
            ids = [int(i) for i in kept["individual"]]
            genomes, parents = list(elite), list(ids)
            while len(genomes) < setup.population:
                j = int(rng.integers(len(elite)))
                genomes.append(vary(elite[j], module, setup, rng))
                parents.append(ids[j])
        cands = [Candidate(network=neuro.files.dumps(module.network(gn))) for gn in genomes]
        cols = [_columns_of_genome(module, gn) for gn in genomes]
        return cands, cols, [{"parent": p} for p in parents]

    def heldout(self, ctrl: neuro.Controller) -> pd.DataFrame:
        """The best network and the paper's on the evaluation seeds (held out)."""
        setup = self.setup
        nets = {"evolved": neuro.files.dumps(ctrl), "paper": neuro.files.dumps(paper_network())}
        jobs = []
        for name, text in nets.items():
            for k, (angle, index) in enumerate(heldout_trials(setup)):
                jobs.append((name, k, _spec(setup, index, angle, None, network=text)))
        rows = run_trials(setup, jobs, self.engine, self.workers, self.batch_size, self.bar)
        held = pd.DataFrame(
            [{"network": name, "held_out_angle": _unseen(setup, a)} | rows[(name, k)]
             for name in nets for k, (a, _) in enumerate(heldout_trials(setup))]
        )  # fmt: skip
        if self.folder is not None:
            meta = self.meta | {"heldout": setup.heldout, "generations": setup.generations}
            _write_parquet(held, self.folder / HELDOUT_TABLE, meta)
        return held


def _ask(es) -> list[np.ndarray]:
    return [np.asarray(x, dtype=float) for x in es.ask()]


def heldout_trials(setup: Setup) -> list[tuple[float, int]]:
    """``(angle, index)`` of the held-out trials: evaluation-stage indices ``0..heldout-1`` at
    the training and the held-out angles (corner), runs ``0..heldout-1`` (avoidance)."""
    if setup.experiment != "corner":
        return [(math.nan, i) for i in range(setup.heldout)]
    angles = sorted(set(setup.angles) | set(HELDOUT_ANGLES))
    return [(a, i) for a in angles for i in range(setup.heldout)]


def _heldout_size(setup: Setup) -> int:
    return 2 * len(heldout_trials(setup))


def _unseen(setup: Setup, angle: float) -> bool:
    return setup.experiment == "corner" and angle not in setup.angles


def _heldout_done(folder: Path, setup: Setup) -> bool:
    """Whether ``folder`` holds the held-out evaluation of these generations already."""
    path = folder / HELDOUT_TABLE
    if not path.exists():
        return False
    meta = _read_meta(path)
    want = _meta(setup) | {"heldout": setup.heldout, "generations": setup.generations}
    return json.loads(json.dumps(want)) == meta


def _read_heldout(folder: Path | None) -> pd.DataFrame:
    if folder is None or not (folder / HELDOUT_TABLE).exists():
        return pd.DataFrame()
    return pd.read_parquet(folder / HELDOUT_TABLE)


def best_individual(df: pd.DataFrame, setup: Setup) -> pd.Series:
    """The fittest individual of the last generation (ties: the lower individual number)."""
    last = df[df["generation"] == df["generation"].max()]
    return last.sort_values(["fitness", "individual"], ascending=[False, True]).iloc[0]


def network_of(setup: Setup, row: Mapping[str, Any]) -> neuro.Controller:
    """The network of a table row."""
    if setup.structure:
        return Module(setup).network(Genome.from_json(str(row["genome"])))
    c = candidate(setup, np.array([float(row[p.name]) for p in setup.parameters]))
    ctrl = paper_network()
    ctrl.edit(weights=dict(c.weights), biases=dict(c.biases))
    return ctrl


# --------------------------------------------------------------------------- outputs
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


# --------------------------------------------------------------------------- throughput
def bench(
    generations: int = 2,
    population: int = 8,
    trials: int = 9,
    seconds: float = 20.0,
    threads: int | None = None,
) -> dict[str, float]:
    """The evolution's throughput (``trisphere bench --json``'s ``"evolve"``): a small
    CMA-ES corner evolution whose generations run as the local engine runs them (one batch per
    angle, :func:`robot.corner_batch.run_corner_batch`), with bare ``mj_step`` timed from states of
    its own trials in the same threads at the same moments (``robot.bench``'s sampler; that
    time is left out). ``evaluations_per_s``: individuals evaluated per wall-clock second,
    CMA-ES included; ``parallel_ratio``: the evolution's physics steps per second over bare
    ``mj_step``'s in as many threads. The default is two generations of ``trisphere run
    evolve`` (8 candidates x 9 trials, 24 trials per corner angle in a batch); measured 0.87
    at a load average of 4 on two cores, 0.68 at a load of 11 (smaller batches cost more:
    0.40 at 6 x 3 trials)."""
    from robot import bench as robot_bench

    setup = make_setup("corner", generations=generations, population=population,
                       trials=trials, seconds=seconds, heldout=0)  # fmt: skip
    cores = threads or batch.default_threads()
    es = _cma(setup)
    got = {"steps": 0, "skip": 0.0, "par_steps": 0, "par_wall": 0.0}
    load = os.getloadavg()[0]
    start = time.perf_counter()
    for g in range(generations):
        xs = _ask(es)
        cands = [candidate(setup, x) for x in xs]
        groups: dict[float, list[tuple[int, Any]]] = {}
        for i, c in enumerate(cands):
            for k in range(setup.trials):
                spec = _spec(setup, setup.index(g, k), setup.angle(k), measure.EVOLUTION,
                             c.weights, c.biases)  # fmt: skip
                groups.setdefault(setup.angle(k), []).append((i, spec))
        rows: dict[int, list[dict[str, Any]]] = {i: [] for i in range(len(cands))}
        for members in groups.values():
            specs = [s for _, s in members]
            model = batch.compiled(specs[0].model_key).model
            every = max(1, len(specs) * specs[0].steps * 4 * cores // robot_bench.BARE_SAMPLES)
            sampler = robot_bench._BareSampler(model, cores, every)
            done = corner_batch.run_corner_batch(specs, threads=cores, each_step=sampler.sample)
            for (i, _), (_, trial, _) in zip(members, done, strict=True):
                rows[i].append(trial.row())
            got["steps"] += sampler.got["steps"]
            got["skip"] += sampler.got["skip_wall"]
            got["par_steps"] += sampler.got["par_steps"]
            got["par_wall"] += sampler.got["par_wall"]
        es.tell(xs, [-fitness_of(setup, components(setup, rows[i])) for i in range(len(xs))])
    wall = time.perf_counter() - start - got["skip"]
    parallel = got["par_steps"] / got["par_wall"] if got["par_wall"] else math.nan
    return {
        "evaluations": generations * population,
        "trials_per_evaluation": trials,
        "seconds_per_trial": seconds,
        "cores": cores,
        "wall_s": wall,
        "evaluations_per_s": generations * population / wall,
        "steps_per_s": got["steps"] / wall,
        "parallel_bare_steps_per_s": parallel,
        "parallel_ratio": got["steps"] / wall / parallel,
        "load_average": load,
    }


def read(out: str | os.PathLike[str]) -> pd.DataFrame:
    """The table of the evolution in ``out``."""
    return pd.read_parquet(Path(out) / TABLE)


__all__ = [
    "COMPONENTS",
    "EXPERIMENTS",
    "FITNESS",
    "EvolveError",
    "Genome",
    "Module",
    "Options",
    "Setup",
    "evolve",
    "make_setup",
    "read",
]
