"""Evolution of the network as the MRC was evolved (see :mod:`experiments.evolve.search`)."""

from experiments.evolve.search import (
    BEST, BIAS_BOUNDS, COMPONENTS, DEFAULT_BIASES, DEFAULT_WEIGHTS, EXPERIMENTS, FITNESS, FORMAT,
    HELDOUT, HELDOUT_ANGLES, HELDOUT_TABLE, MAX_GENERATIONS, MAX_NEURONS, MAX_POPULATION,
    MAX_SEED, MAX_TRIALS, META_KEY, MRC_RECURRENT, OPERATORS, SIGMA, STARTS, SYNAPSE_COST, TABLE,
    TRAIN_ANGLES, TRIAL_LIMIT, TRIALS, WEIGHT_BOUNDS, Candidate, EvolveError, Genome, Module,
    Options, Parameter, Setup, base_network, batch_models, bench, best_individual, candidate,
    column, components, evolve, figure, fitness_of, heldout_summary, heldout_trials, make_setup,
    network_of, paper_network, parse_bias, parse_weight, per_generation, read, run_trials,
    start_vector, summary_markdown, vary, write_outputs,
)  # fmt: skip
