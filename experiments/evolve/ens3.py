"""The structure evolution's genomes and ENS³-style operators: a module's synapses, biases and
inserted neurons, where synapses may go, and the variation that makes an offspring."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass

import numpy as np

import neuro
from experiments.evolve.parameters import (
    BIAS_BOUNDS,
    MRC_RECURRENT,
    WEIGHT_BOUNDS,
    Setup,
    paper_network,
)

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


def base_network(setup: Setup) -> neuro.Controller:
    """The network an evolution varies: the paper's, its MRC memory zeroed for
    ``start="zeroed"``."""
    ctrl = paper_network()
    if setup.start == "zeroed":
        ctrl.edit(weights={k: 0.0 for k in MRC_RECURRENT})
    return ctrl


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
