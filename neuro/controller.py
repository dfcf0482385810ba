"""The modular neural controller of Fig. 2, and a memoryless Braitenberg baseline.

Manoonpong et al., "Neural Control of a Three-Legged Reconfigurable Robot With Omnidirectional
Wheels" (CLAWAR 2013): MRC (obstacle memory) drives the front wheels, the VRN (a product of
its two inputs) the rear wheel, the CPG (an oscillator) and the PSN (phase switching) the front
legs; five inputs select behaviour. All numbers live in :mod:`neuro.weights`.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from neuro import arithmetic
from neuro import weights as weights_table
from neuro.network import Network, Neuron, Synapse

CONTROL_HZ = 25.0
"""Control updates per second. The CPG of :mod:`neuro.weights` has a period of about 31.8
updates, so 25 Hz gives 0.79 Hz, the paper's "approximately 0.8 Hz"."""

MODULES = weights_table.MODULES


INPUT_RANGE = ((-1.0, 1.0), (-1.0, 1.0), (0.0, 1.0), (0.0, 1.0), (0.0, 1.0))
"""``(low, high)`` of I1..I5 (see :mod:`neuro.weights`): the IR sensors I1/I2 run from -1
(nothing seen) to +1 (touching), the switches I3..I5 from 0 to 1. :meth:`Controller.step`
clamps every input to its range."""

_LOW = np.array([low for low, _ in INPUT_RANGE])
_HIGH = np.array([high for _, high in INPUT_RANGE])


def _real(inputs: Sequence[Any] | np.ndarray) -> bool:
    """Whether the inputs are real numbers by their own types: not text, not complex, whatever
    a numpy version would make of those."""
    if isinstance(inputs, np.ndarray):
        return inputs.dtype.kind in "biuf"
    return all(
        isinstance(v, (float, int, numbers.Real))  # float and int first: no ABC look-up
        or (isinstance(v, np.ndarray) and v.dtype.kind in "biuf")
        for v in inputs
    )


def _check_inputs(inputs: Sequence[float] | np.ndarray) -> np.ndarray:
    """I1..I5 as a new float array, each clamped to :data:`INPUT_RANGE`.

    Non-finite inputs are refused rather than clamped: NaN has no place in a range, and a NaN
    that reached the network would stay in its recurrent neurons forever. Clamping keeps every
    neuron's input finite, since the weights are finite and the inputs of the linear VRN neurons
    are tanh outputs: an input of 1e308 would otherwise overflow to inf, and inf times the zero
    weights of the matrix product is NaN.
    """
    try:
        x = np.asarray(inputs, dtype=float)
    except (TypeError, ValueError, OverflowError):  # text, or an int beyond any float
        raise ValueError(f"expected 5 finite numbers I1..I5, got {inputs!r:.80}") from None
    if x.shape != (5,):
        raise ValueError(f"expected 5 inputs I1..I5, got shape {x.shape}")
    if not _real(inputs):  # what np.asarray made of it (a complex part dropped?) is numpy's
        raise ValueError(f"expected 5 finite numbers I1..I5, got {inputs!r:.80}")
    finite = np.isfinite(x)
    if not finite.all():
        i = int(np.flatnonzero(~finite)[0])
        raise ValueError(f"input {weights_table.INPUTS[i]} must be a finite number, got {x[i]}")
    clamped: np.ndarray = np.minimum(np.maximum(x, _LOW), _HIGH)
    return clamped


KINDS = {
    "network": "network",
    "no-memory": "network without MRC memory",
    "braitenberg": "Braitenberg",
}
"""The controllers the lab and the experiments compare, by kind (the one name used in code,
on the command line and in tables) with the label shown in the page and in figures:
the paper's network; the same network without the MRC's recurrent synapses (its memory:
``Controller(mrc_memory=False)``); and the memoryless Braitenberg baseline."""


def make_controller(kind: str = "network", **options: Any) -> Controller | Braitenberg:
    """A fresh controller of ``kind`` (a key of :data:`KINDS`). ``options`` go to
    :class:`Controller` (``without``, ``optional_synapses``) or :class:`Braitenberg` (``gain``,
    ``bias``)."""
    if kind not in KINDS:
        raise ValueError(f"unknown controller {kind!r}; choose from {', '.join(KINDS)}")
    if kind == "braitenberg":
        unknown = set(options) - {"gain", "bias"}
        if unknown:
            raise ValueError(f"the Braitenberg baseline takes gain and bias, not {sorted(unknown)}")
        return Braitenberg(**options)
    return Controller(mrc_memory=kind == "network", **options)


def _check_state(outputs: Sequence[float] | np.ndarray, n: int) -> np.ndarray:
    x = np.asarray(outputs, dtype=float).reshape(-1)
    if x.shape != (n,):
        raise ValueError(f"expected {n} neuron outputs, got {x.shape[0]}")
    if not np.isfinite(x).all():
        raise ValueError("neuron outputs must be finite numbers")
    return x


Key = tuple[str, str]
"""A synapse's key: ``(source, target)``, as in :attr:`Controller.connections`."""
BIAS = "bias"
"""The ``source`` of a bias in :meth:`Controller.diff`: ``("bias", neuron, old, new)``."""


SynapseName = Key | str
"""A synapse named ``(source, target)`` or ``"source>target"`` (``"H1>H1"``: H1's self
connection), as the sweep's ``--weight`` names it; every function that takes a synapse takes
both."""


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


class Controller:
    """The paper's network: inputs I1..I5, hidden neurons H1..H38, motor neurons M1..M7.

    Args:
        without: modules to remove, any of ``"MRC"``, ``"VRN"``, ``"CPG"``, ``"PSN"``. Their
            neurons and every synapse touching them are dropped; the rest runs unchanged.
        optional_synapses: add the paper's dashed "additional synapses" (here: the CPG also
            swings the rear leg M1 in legged mode).
        mrc_memory: keep the MRC's recurrent synapses (self 5.4, cross -3.55). ``False`` gives
            the same network without its memory (H1 = tanh(7 I1), H2 = tanh(7 I2)), the
            cleanest control for what the hysteresis does.
        weights: new weights of existing synapses, keyed ``(source, target)`` or
            ``"source>target"`` (:func:`synapse_key`).
        biases: new biases, keyed by neuron.
        extra_synapses: new synapses ``(source, target, weight)`` between existing neurons.

    Edited and added synapses and edited biases are tagged ``"user"``; :meth:`diff` lists
    them against another controller, :func:`neuro.save` writes the whole network to a file.

    Raises:
        ValueError: an unknown module or neuron, a synapse that does not exist (for
            ``weights``) or already exists (for ``extra_synapses``), a synapse onto an input,
            or a value that is not a finite number; the message names it and the nearest
            valid names.

    Example:
        >>> ctrl = Controller(weights={("H1", "H1"): 4.0}, biases={"H3": 1.5})
        >>> ctrl.weight("H1", "H1")
        4.0
        >>> motors = ctrl.step([-1, -1, 0, 0, 0])  # free path, wheels, transformed
    """

    def __init__(
        self,
        without: Iterable[str] = (),
        optional_synapses: bool = False,
        mrc_memory: bool = True,
        weights: Mapping[Any, float] | None = None,  # keys: SynapseName
        biases: Mapping[str, float] | None = None,
        extra_synapses: Iterable[tuple[str, str, float]] = (),
    ) -> None:
        self.without = frozenset(without)
        unknown = self.without - set(MODULES)
        if unknown:
            raise ValueError(f"unknown module(s) {sorted(unknown)}; choose from {MODULES}")
        self.optional_synapses = bool(optional_synapses)
        self.mrc_memory = bool(mrc_memory)
        parts = [m for m in weights_table.MODULE_TABLE if m not in self.without]
        if not self.optional_synapses:
            parts.remove("optional")
        neurons: list[Neuron] = [n for m in parts for n in weights_table.MODULE_TABLE[m][0]]
        present = set(weights_table.INPUTS) | {n.name for n in neurons}
        synapses: list[Synapse] = [
            s
            for m in parts
            for s in weights_table.MODULE_TABLE[m][1]
            if s.source in present
            and s.target in present
            and (self.mrc_memory or s not in weights_table.MRC_RECURRENT)
        ]
        initial = {k: v for k, v in weights_table.INITIAL.items() if k in present}
        self._setup(neurons, synapses, initial)
        self.edit(weights=weights, biases=biases, extra_synapses=extra_synapses)

    @classmethod
    def from_parts(
        cls,
        neurons: Sequence[Neuron],
        synapses: Sequence[Synapse],
        initial: Mapping[str, float] | None = None,
        without: Iterable[str] = (),
        optional_synapses: bool = False,
        mrc_memory: bool = True,
    ) -> Controller:
        """A controller of exactly these neurons and synapses (inputs are always I1..I5), as
        :func:`neuro.load` reads them from a file; the options only describe it."""
        ctrl = cls.__new__(cls)
        ctrl.without = frozenset(without)
        ctrl.optional_synapses = bool(optional_synapses)
        ctrl.mrc_memory = bool(mrc_memory)
        ctrl._setup(list(neurons), list(synapses), dict(initial or {}))
        return ctrl

    def _setup(
        self, neurons: list[Neuron], synapses: list[Synapse], initial: dict[str, float]
    ) -> None:
        names = [n.name for n in neurons]
        if len(set(names)) != len(names) or set(names) & set(weights_table.INPUTS):
            raise ValueError("duplicate neuron names")
        taken = sorted(set(names) & set(weights_table.PROPRIO))
        if taken:
            raise ValueError(f"{taken[0]} is a proprioceptive input, not a neuron name")
        missing = set(weights_table.MOTORS) - set(names)
        if missing:
            raise ValueError(f"the network lacks motor neurons {sorted(missing)}")
        self._neurons = {n.name: n for n in neurons}
        self._synapses: dict[Key, Synapse] = {}
        for syn in synapses:
            key = (syn.source, syn.target)
            if key in self._synapses:
                raise ValueError(f"synapse {syn.source} -> {syn.target} appears twice")
            self._synapses[key] = syn
        self._initial = dict(initial)
        self._removed = 0
        self._compile(None)
        self.groups: dict[str, tuple[str, ...]] = {"input": weights_table.INPUTS}
        self._group_modules(neurons)

    def _group_modules(self, neurons: Sequence[Neuron]) -> None:
        if self._proprio:
            self.groups["proprioception"] = self._proprio
        for module in (*MODULES, "glue", "optional"):
            group = tuple(n.name for n in neurons if n.module == module)
            if group:
                self.groups[module] = group
        self.groups["motor"] = weights_table.MOTORS

    def _compile(self, keep: Mapping[str, float] | None) -> None:
        """Build the weight matrix; ``keep`` carries the neurons' outputs over (by name). The
        proprioceptive inputs P1..P7 that some synapse comes from are inputs after I1..I5."""
        sources = {s.source for s in self._synapses.values()}
        self._proprio = tuple(p for p in weights_table.PROPRIO if p in sources)
        self._p_values = np.zeros(len(self._proprio))
        self.network = Network(
            list(self._neurons.values()),
            list(self._synapses.values()),
            weights_table.INPUTS + self._proprio,
            self._initial,
        )
        self._motor_index = np.array([self.network.index[m] for m in weights_table.MOTORS])
        if keep is not None:
            out = self.network.output
            for i, name in enumerate(self.network.names):
                if name in keep:
                    out[i] = keep[name]
                    if name in self._proprio:
                        self._p_values[self._proprio.index(name)] = keep[name]

    @property
    def proprioception(self) -> tuple[str, ...]:
        """The proprioceptive inputs (P1..P7, :data:`neuro.weights.PROPRIO_INPUTS`) that this
        network's synapses come from, in order; empty for the paper's network."""
        return self._proprio

    def set_proprioception(self, values: Sequence[float] | np.ndarray) -> None:
        """The readings of :attr:`proprioception` for the next :meth:`step` (motor units, each
        clamped to :data:`neuro.weights.PROPRIO_RANGE`).

        Raises:
            ValueError: not one finite number per proprioceptive input.
        """
        try:
            x = np.asarray(values, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"expected {len(self._proprio)} finite numbers") from None
        if x.shape != (len(self._proprio),) or not np.isfinite(x).all():
            raise ValueError(
                f"expected {len(self._proprio)} finite numbers for {', '.join(self._proprio)}"
            )
        low, high = weights_table.PROPRIO_RANGE
        np.clip(x, low, high, out=self._p_values)

    # ------------------------------------------------------------------ editing
    def _neuron(self, name: str, what: str, source: bool = False) -> None:
        if source and name in weights_table.PROPRIO:
            return
        if name not in self.network.index:
            raise ValueError(
                f"{what}: no neuron {name!r} in this network" + _nearest(name, self.network.index)
            )

    def _key(self, source: str, target: str) -> Key:
        key = (str(source), str(target))
        self._neuron(key[0], f"synapse {key[0]} -> {key[1]}")
        self._neuron(key[1], f"synapse {key[0]} -> {key[1]}")
        if key not in self._synapses:
            raise ValueError(
                f"no synapse {key[0]} -> {key[1]} in this network"
                + _nearest(f"{key[0]} -> {key[1]}", (f"{s} -> {t}" for s, t in self._synapses))
                + "; add one with extra_synapses"
            )
        return key

    def edit(
        self,
        weights: Mapping[Any, float] | None = None,  # keys: SynapseName
        biases: Mapping[str, float] | None = None,
        extra_synapses: Iterable[tuple[str, str, float]] = (),
        remove_synapses: Iterable[SynapseName] | str = (),
    ) -> None:
        """Change weights and biases, add and remove synapses, all at once or not at all. The
        neurons keep their outputs: a running controller continues from its state with the new
        weights at its next :meth:`step`. Arguments as in the constructor; ``remove_synapses``
        lists the synapses to delete; a synapse is ``(source, target)`` or ``"source>target"``
        everywhere (:func:`synapse_key`)."""
        synapses = dict(self._synapses)
        neurons = dict(self._neurons)
        for name, value in dict(weights or {}).items():
            key = self._key(*synapse_key(name))
            w = _finite(value, f"weight of {key[0]} -> {key[1]}")
            synapses[key] = dataclasses.replace(synapses[key], weight=w, origin="user")
        for name, value in dict(biases or {}).items():
            self._neuron(str(name), "bias")
            if name in weights_table.INPUTS or name in weights_table.PROPRIO:
                raise ValueError(f"bias: {name} is an input, it has no bias")
            b = _finite(value, f"bias of {name}")
            neurons[name] = dataclasses.replace(neurons[name], bias=b, origin="user")
        for item in extra_synapses:
            try:
                source, target, value = item
            except (TypeError, ValueError):
                raise ValueError(
                    f"extra synapse must be (source, target, weight), got {item!r:.60}"
                ) from None
            key = (str(source), str(target))
            self._neuron(key[0], f"synapse {key[0]} -> {key[1]}", source=True)
            self._neuron(key[1], f"synapse {key[0]} -> {key[1]}")
            if key[1] in weights_table.INPUTS or key[1] in weights_table.PROPRIO:
                raise ValueError(f"synapse {key[0]} -> {key[1]}: an input cannot be a target")
            if key in synapses:
                raise ValueError(
                    f"synapse {key[0]} -> {key[1]} exists already; change it with weights="
                )
            w = _finite(value, f"weight of {key[0]} -> {key[1]}")
            synapses[key] = Synapse(key[0], key[1], w, "user", "added")
        removed = 0
        if isinstance(remove_synapses, str):  # one synapse, "H1>H2"
            remove_synapses = (remove_synapses,)
        for name in remove_synapses:
            removed += synapses.pop(self._key(*synapse_key(name))).origin != "user"
        keep = self.activity
        self._synapses, self._neurons = synapses, neurons
        self._removed += removed
        self._compile(keep)
        self.groups.pop("proprioception", None)
        if self._proprio:  # after "input", as the constructor orders them
            groups = list(self.groups.items())
            groups.insert(1, ("proprioception", self._proprio))
            self.groups = dict(groups)

    def weight(self, source: SynapseName, target: str | None = None) -> float:
        """The weight of synapse ``source -> target``; ``weight("H1>H1")`` and
        ``weight(("H1", "H1"))`` name it in one argument."""
        key = synapse_key(source) if target is None else (str(source), str(target))
        return self._synapses[self._key(*key)].weight

    def bias(self, neuron: str) -> float:
        """The bias of ``neuron`` (0 for an input)."""
        self._neuron(neuron, "bias")
        n = self._neurons.get(neuron)
        return 0.0 if n is None else n.bias

    @property
    def synapses(self) -> tuple[Synapse, ...]:
        """Every synapse with its weight, tag (``S``, ``R`` or ``user``) and note."""
        return tuple(self._synapses.values())

    @property
    def neuron_table(self) -> tuple[Neuron, ...]:
        """Every neuron but the inputs, with its module, role, transfer, bias and tag."""
        return tuple(self._neurons.values())

    @property
    def initial(self) -> dict[str, float]:
        """Initial outputs that are not 0 (the CPG's seed)."""
        return dict(self._initial)

    def diff(self, other: Controller) -> list[tuple[str, str, float | None, float | None]]:
        """What differs from ``other``: ``(source, target, other's weight, this weight)`` per
        synapse (``None`` where one has no such synapse) and ``("bias", neuron, other's,
        this)`` per bias, in this network's order then ``other``'s."""
        out: list[tuple[str, str, float | None, float | None]] = []
        theirs = {(s.source, s.target): s.weight for s in other.synapses}
        for key, syn in self._synapses.items():
            old = theirs.get(key)
            if old != syn.weight:
                out.append((key[0], key[1], old, syn.weight))
        out += [(s, t, w, None) for (s, t), w in theirs.items() if (s, t) not in self._synapses]
        their_bias = {n.name: n.bias for n in other.neuron_table}
        for name, n in self._neurons.items():
            old = their_bias.get(name)
            if old is not None and old != n.bias:
                out.append((BIAS, name, old, n.bias))
        return out

    @property
    def edits(self) -> int:
        """Number of synapses and biases tagged ``"user"``, plus the synapses of the paper
        removed by :meth:`edit`."""
        return (
            sum(s.origin == "user" for s in self._synapses.values())
            + sum(n.origin == "user" for n in self._neurons.values())
            + self._removed
        )

    @property
    def kind(self) -> str:
        """``"network"``, or ``"no-memory"`` without the MRC's recurrent synapses (see
        :data:`KINDS`)."""
        return "network" if self.mrc_memory else "no-memory"

    @property
    def name(self) -> str:
        """The kind's label, the modules removed and the number of edits
        (``"network without CPG+VRN, 2 edits"``, ``"network without CPG and MRC memory"``)."""
        n = self.edits
        edited = "" if n == 0 else f", {n} edit{'s' if n > 1 else ''}"
        if not self.without:
            return KINDS[self.kind] + edited
        removed = "+".join(sorted(self.without))
        memory = "" if self.mrc_memory else " and MRC memory"
        return f"{KINDS['network']} without {removed}{memory}{edited}"

    @property
    def neurons(self) -> tuple[str, ...]:
        """Names of all neurons, inputs first."""
        return self.network.names

    def __repr__(self) -> str:
        return (
            f"<Controller {self.name!r}: {len(self.neurons)} neurons, "
            f"{len(self._synapses)} synapses>"
        )

    @property
    def connections(self) -> list[tuple[str, str, float]]:
        """``(source, target, weight)`` of every synapse present."""
        return [(s.source, s.target, s.weight) for s in self._synapses.values()]

    @property
    def activity(self) -> dict[str, float]:
        """Output of every neuron present, by name."""
        return dict(zip(self.network.names, self.network.output.tolist(), strict=True))

    @property
    def output(self) -> np.ndarray:
        """Outputs of all neurons in the order of :attr:`neurons` (a live view; do not modify)."""
        return self.network.output

    def reset(self) -> None:
        """Restore the initial state (CPG restarts from its small seed state)."""
        self.network.reset()

    def set_state(self, outputs: Sequence[float] | np.ndarray) -> None:
        """Put every neuron's output back to ``outputs`` (in the order of :attr:`neurons`, as
        :attr:`output` gives them): the network's whole state, so the next :meth:`step`
        continues exactly as it would have from there."""
        self.network.output[:] = _check_state(outputs, len(self.network.names))

    def step(self, inputs: Sequence[float] | np.ndarray) -> np.ndarray:
        """One control update. Returns M1..M7 as an array of shape (7,) in [-1, 1].

        Each input is clamped to its range (:data:`INPUT_RANGE`; the network sees, and
        :attr:`activity` shows, the clamped value), so that no input, however large, can drive
        the state out of the finite range in which it recovers. With finite weights, clamped
        inputs and tanh neurons the state is always finite.

        Raises:
            ValueError: not exactly five inputs, or one of them is NaN or infinite (named in
                the message); the state is left as it was.
        """
        x = _check_inputs(inputs)
        if self._proprio:
            x = np.concatenate([x, self._p_values])
        out = self.network.step(x)
        motors: np.ndarray = out[self._motor_index].copy()
        return motors


class Braitenberg:
    """A Braitenberg vehicle with the controller's interface and no memory.

    Each IR input drives the opposite-side wheel directly (I1 -> M6, I2 -> M4, their
    difference -> rear wheel M2): ``M4 = tanh(gain * I2 - bias)``, ``M6 = tanh(gain * I1 -
    bias)``, ``M2 = tanh(gain * (I2 - I1) / 2)``. The default gain is the MRC's input gain, so
    that the only difference from the MRC is the missing recurrence; ``bias`` > 0 is a forward
    drive (-1 is forward) that keeps the robot moving where its two readings balance, which
    otherwise stops it. I3/I4 gate wheels and legs as in the network; there is no CPG, so legs
    hold the stance. It is the baseline of the paper's corner discussion ("without state memory
    the robot needs to turn several times ... or it sometimes gets stuck").

    Args:
        gain: IR input gain (finite, > 0).
        bias: forward drive of the front wheels (finite).
    """

    kind = "braitenberg"
    groups: dict[str, tuple[str, ...]] = {
        "input": weights_table.INPUTS,
        "motor": weights_table.MOTORS,
    }
    optional_synapses = False
    without: frozenset[str] = frozenset(MODULES)

    def __init__(self, gain: float = weights_table.MRC_INPUT, bias: float = 0.0) -> None:
        gain, bias = float(gain), float(bias)
        if not (np.isfinite(gain) and gain > 0):
            raise ValueError(f"Braitenberg gain must be a finite number > 0, got {gain}")
        if not np.isfinite(bias):
            raise ValueError(f"Braitenberg bias must be a finite number, got {bias}")
        self.gain, self.bias = gain, bias
        self._motors = np.zeros(7)
        self._inputs = np.zeros(5)

    def __repr__(self) -> str:
        return f"<Braitenberg gain={self.gain:g} bias={self.bias:g}>"

    @property
    def name(self) -> str:
        default = self.gain == weights_table.MRC_INPUT and self.bias == 0.0
        return KINDS["braitenberg"] + (
            "" if default else f" (gain {self.gain:g}, bias {self.bias:g})"
        )

    @property
    def neurons(self) -> tuple[str, ...]:
        return weights_table.INPUTS + weights_table.MOTORS

    @property
    def connections(self) -> list[tuple[str, str, float]]:
        g = self.gain
        return [
            ("I1", "M6", g),
            ("I2", "M4", g),
            ("I1", "M2", -g / 2),
            ("I2", "M2", g / 2),
            ("I4", "M1", weights_table.DORMANT_LEG),
            ("I4", "M3", weights_table.DORMANT_LEG),
            ("I4", "M5", weights_table.DORMANT_LEG),
            ("I4", "M7", weights_table.HINGE_GAIN),
        ]

    @property
    def activity(self) -> dict[str, float]:
        values = np.concatenate([self._inputs, self._motors])
        return dict(zip(self.neurons, values.tolist(), strict=True))

    @property
    def output(self) -> np.ndarray:
        return np.concatenate([self._inputs, self._motors])

    def reset(self) -> None:
        self._motors[:] = 0.0
        self._inputs[:] = 0.0

    def set_state(self, outputs: Sequence[float] | np.ndarray) -> None:
        """As :meth:`Controller.set_state`: inputs then motors, as :attr:`output`."""
        x = _check_state(outputs, 12)
        self._inputs[:] = x[:5]
        self._motors[:] = x[5:]

    def step(self, inputs: Sequence[float] | np.ndarray) -> np.ndarray:
        """One update, with the inputs checked and clamped as in :meth:`Controller.step`."""
        x = _check_inputs(inputs)
        i1, i2, i3, i4, _ = x
        g, b = self.gain, self.bias
        wheels_on = (1.0 - np.clip(i3, 0, 1)) * (1.0 - np.clip(i4, 0, 1))
        self._inputs[:] = x
        leg = weights_table.DORMANT_LEG * i4
        drive = (g * (i2 - i1) / 2, g * i2 - b, g * i1 - b)
        hinge = weights_table.HINGE_GAIN * i4 + weights_table.HINGE_BIAS
        m = arithmetic.tanh(np.array((leg, drive[0], leg, drive[1], leg, drive[2], hinge)))
        m[weights_table.WHEEL_MOTORS] *= wheels_on
        self._motors[:] = m
        return self._motors.copy()
