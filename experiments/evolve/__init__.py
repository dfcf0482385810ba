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

**Modules**, by job: :mod:`.parameters` (what evolves, its bounds, the checked setup),
:mod:`.ens3` (genomes and the structure operators), :mod:`.fitness` (the trials and the
fitness), :mod:`.checkpoint` (the tables on disk, resume), :mod:`.search` (the generations,
:func:`evolve`), :mod:`.evolve_report` (figure, ``summary.md``, ``best.toml``) and
:mod:`.throughput` (:func:`bench`); this package re-exports their names.

Example:
    >>> import experiments
    >>> df = experiments.evolve("corner", start="zeroed", generations=10, population=8,
    ...                         trials=6, seed=1, out="evolved")       # doctest: +SKIP
    >>> df.groupby("generation")["fitness"].max()                      # doctest: +SKIP
"""

# The package is the face of its modules: every name below is re-exported.
# ruff: noqa: F401
from experiments.evolve.checkpoint import BEST, FORMAT, HELDOUT_TABLE, META_KEY, TABLE, TRIALS, read
from experiments.evolve.ens3 import MAX_NEURONS, OPERATORS, Genome, Module, base_network, vary
from experiments.evolve.evolve_report import (
    figure,
    heldout_summary,
    per_generation,
    summary_markdown,
    write_outputs,
)
from experiments.evolve.fitness import (
    Candidate,
    candidate,
    components,
    fitness_of,
    heldout_trials,
    run_trials,
)
from experiments.evolve.parameters import (
    BIAS_BOUNDS,
    COMPONENTS,
    DEFAULT_BIASES,
    DEFAULT_WEIGHTS,
    EXPERIMENTS,
    FITNESS,
    HELDOUT,
    HELDOUT_ANGLES,
    MAX_GENERATIONS,
    MAX_POPULATION,
    MAX_SEED,
    MAX_TRIALS,
    MRC_RECURRENT,
    SIGMA,
    STARTS,
    SYNAPSE_COST,
    TRAIN_ANGLES,
    TRIAL_LIMIT,
    WEIGHT_BOUNDS,
    EvolveError,
    Options,
    Parameter,
    Setup,
    batch_models,
    column,
    make_setup,
    paper_network,
    parse_bias,
    parse_weight,
)
from experiments.evolve.search import best_individual, evolve, network_of, start_vector
from experiments.evolve.throughput import bench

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
