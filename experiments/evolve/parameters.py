"""What an evolution varies and how it is set up: the evolved weights and biases and their
bounds, the fitness weights, the limits, and :func:`make_setup`, which checks the options."""

from __future__ import annotations

import dataclasses
import importlib
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

import neuro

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
MAX_GENERATIONS = 1000
MAX_POPULATION = 1000
MAX_TRIALS = 1000
TRIAL_LIMIT = 500_000
"""Fitness trials an evolution may ask for at most (generations x population x trials)."""
MAX_SEED = 2**31 - 1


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
