"""Edits of a network's synapses and biases, checked by name, and the differences between two.

:meth:`neuro.Controller.edit` and :meth:`neuro.Controller.diff` work through these functions on
the controller's tables (synapses by ``(source, target)``, neurons by name); an edit builds new
tables and leaves the old ones as they were, so that it applies all at once or not at all.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Iterable, Mapping

from neuro import weights as weights_table
from neuro.network import Neuron, Synapse

Key = tuple[str, str]
"""A synapse's key: ``(source, target)``, as in :attr:`Controller.connections`."""
BIAS = "bias"
"""The ``source`` of a bias in :meth:`Controller.diff`: ``("bias", neuron, old, new)``."""


SynapseName = Key | str
"""A synapse named ``(source, target)`` or ``"source>target"`` (``"H1>H1"``: H1's self
connection), as the sweep's ``--weight`` names it; every function that takes a synapse takes
both."""

Difference = tuple[str, str, float | None, float | None]
"""``(source, target, old weight, new weight)``, or ``("bias", neuron, old, new)``."""


def synapse_key(name: SynapseName) -> Key:
    """``(source, target)`` of a synapse named ``("H1", "H2")``, ``"H1>H2"`` or ``"H1->H2"``.

    Raises:
        ValueError: neither form (the neurons themselves are checked by the controller).
    """
    if isinstance(name, str):
        text = name.replace("->", ">")
        if text.count(">") == 1:
            source, target = (part.strip() for part in text.split(">"))
            if source and target:
                return source, target
        raise ValueError(
            f"a synapse is (source, target) or 'source>target' (e.g. 'H1>H1'), got {name!r:.40}"
        )
    try:
        source, target = name
    except (TypeError, ValueError):
        raise ValueError(
            f"a synapse is (source, target) or 'source>target' (e.g. 'H1>H1'), got {name!r:.40}"
        ) from None
    return str(source), str(target)


def _finite(value: float, what: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number, got {value!r:.40}") from None
    if not math.isfinite(x):
        raise ValueError(f"{what} must be a finite number, got {x}")
    return x


def _nearest(word: str, choices: Iterable[str]) -> str:
    close = difflib.get_close_matches(word, list(choices), n=3, cutoff=0.5)
    return f" (nearest: {', '.join(close)})" if close else ""


def check_neuron(index: Mapping[str, int], name: str, what: str, source: bool = False) -> None:
    """Refuse a neuron that is not in the network (by ``index``, name to position); a
    proprioceptive input P1..P7 is accepted as a ``source``: a synapse from it adds it."""
    if source and name in weights_table.PROPRIO:
        return
    if name not in index:
        raise ValueError(f"{what}: no neuron {name!r} in this network" + _nearest(name, index))


def existing_key(index: Mapping[str, int], synapses: Mapping[Key, Synapse], key: Key) -> Key:
    """``key`` as strings, refused unless both neurons and the synapse between them exist."""
    key = (str(key[0]), str(key[1]))
    check_neuron(index, key[0], f"synapse {key[0]} -> {key[1]}")
    check_neuron(index, key[1], f"synapse {key[0]} -> {key[1]}")
    if key not in synapses:
        raise ValueError(
            f"no synapse {key[0]} -> {key[1]} in this network"
            + _nearest(f"{key[0]} -> {key[1]}", (f"{s} -> {t}" for s, t in synapses))
            + "; add one with extra_synapses"
        )
    return key


def apply_edits(
    index: Mapping[str, int],
    synapses: Mapping[Key, Synapse],
    neurons: Mapping[str, Neuron],
    weights: Mapping[SynapseName, float],
    biases: Mapping[str, float],
    extra_synapses: Iterable[tuple[str, str, float]],
    remove_synapses: Iterable[SynapseName],
) -> tuple[dict[Key, Synapse], dict[str, Neuron], int]:
    """New tables of synapses and neurons with the edits applied (as
    :meth:`neuro.Controller.edit` describes them), and the number of the paper's synapses
    removed. Edited and added synapses and edited biases are tagged ``"user"``.

    Raises:
        ValueError: the first edit that names no such neuron or synapse, or whose value is not
            a finite number; the tables given are left as they were.
    """
    new_synapses = dict(synapses)
    new_neurons = dict(neurons)
    for name, value in weights.items():
        key = existing_key(index, synapses, synapse_key(name))
        w = _finite(value, f"weight of {key[0]} -> {key[1]}")
        new_synapses[key] = dataclasses.replace(new_synapses[key], weight=w, origin="user")
    for name, value in biases.items():
        check_neuron(index, str(name), "bias")
        if name in weights_table.INPUTS or name in weights_table.PROPRIO:
            raise ValueError(f"bias: {name} is an input, it has no bias")
        b = _finite(value, f"bias of {name}")
        new_neurons[name] = dataclasses.replace(new_neurons[name], bias=b, origin="user")
    for item in extra_synapses:
        try:
            source, target, value = item
        except (TypeError, ValueError):
            raise ValueError(
                f"extra synapse must be (source, target, weight), got {item!r:.60}"
            ) from None
        key = (str(source), str(target))
        check_neuron(index, key[0], f"synapse {key[0]} -> {key[1]}", source=True)
        check_neuron(index, key[1], f"synapse {key[0]} -> {key[1]}")
        if key[1] in weights_table.INPUTS or key[1] in weights_table.PROPRIO:
            raise ValueError(f"synapse {key[0]} -> {key[1]}: an input cannot be a target")
        if key in new_synapses:
            raise ValueError(
                f"synapse {key[0]} -> {key[1]} exists already; change it with weights="
            )
        w = _finite(value, f"weight of {key[0]} -> {key[1]}")
        new_synapses[key] = Synapse(key[0], key[1], w, "user", "added")
    removed = 0
    for name in remove_synapses:
        key = existing_key(index, synapses, synapse_key(name))
        removed += new_synapses.pop(key).origin != "user"
    return new_synapses, new_neurons, removed


def differences(
    synapses: Mapping[Key, Synapse],
    neurons: Mapping[str, Neuron],
    their_synapses: Iterable[Synapse],
    their_neurons: Iterable[Neuron],
) -> list[Difference]:
    """What differs from theirs, as :meth:`neuro.Controller.diff` lists it."""
    out: list[Difference] = []
    theirs = {(s.source, s.target): s.weight for s in their_synapses}
    for key, syn in synapses.items():
        old = theirs.get(key)
        if old != syn.weight:
            out.append((key[0], key[1], old, syn.weight))
    out += [(s, t, w, None) for (s, t), w in theirs.items() if (s, t) not in synapses]
    their_bias = {n.name: n.bias for n in their_neurons}
    for name, n in neurons.items():
        old = their_bias.get(name)
        if old is not None and old != n.bias:
            out.append((BIAS, name, old, n.bias))
    return out
