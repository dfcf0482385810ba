"""The modular neural controller of Fig. 2: :class:`Controller`.

Manoonpong et al., "Neural Control of a Three-Legged Reconfigurable Robot With Omnidirectional
Wheels" (CLAWAR 2013): MRC (obstacle memory) drives the front wheels, the VRN (a product of
its two inputs) the rear wheel, the CPG (an oscillator) and the PSN (phase switching) the front
legs; five inputs select behaviour. All numbers live in :mod:`neuro.weights`; the inputs' ranges
and checks in :mod:`neuro.inputs`; edits of synapses and biases in :mod:`neuro.synapse_edits`.
The memoryless baseline is :class:`neuro.Braitenberg`, and :func:`neuro.make_controller` makes
either by kind.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from neuro import arithmetic, synapse_edits
from neuro import weights as weights_table
from neuro.inputs import INPUT_RANGE, check_inputs, check_state
from neuro.network import Network, Neuron, Synapse
from neuro.protocol import KINDS
from neuro.synapse_edits import BIAS, Key, SynapseName, synapse_key

__all__ = [
    "BIAS",
    "CONTROL_HZ",
    "INPUT_RANGE",
    "KINDS",
    "MODULES",
    "Controller",
    "Key",
    "SynapseName",
    "synapse_key",
]

CONTROL_HZ = 25.0
"""Control updates per second. The CPG of :mod:`neuro.weights` has a period of about 31.8
updates, so 25 Hz gives 0.79 Hz, the paper's "approximately 0.8 Hz"."""

MODULES = weights_table.MODULES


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
        arithmetic.compiled()  # the network's update loaded now, not in a first period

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
        if isinstance(remove_synapses, str):  # one synapse, "H1>H2"
            remove_synapses = (remove_synapses,)
        synapses, neurons, removed = synapse_edits.apply_edits(
            self.network.index,
            self._synapses,
            self._neurons,
            dict(weights or {}),
            dict(biases or {}),
            extra_synapses,
            remove_synapses,
        )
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
        key = synapse_edits.existing_key(self.network.index, self._synapses, key)
        return self._synapses[key].weight

    def bias(self, neuron: str) -> float:
        """The bias of ``neuron`` (0 for an input)."""
        synapse_edits.check_neuron(self.network.index, neuron, "bias")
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

    def diff(self, other: Controller) -> list[synapse_edits.Difference]:
        """What differs from ``other``: ``(source, target, other's weight, this weight)`` per
        synapse (``None`` where one has no such synapse) and ``("bias", neuron, other's,
        this)`` per bias, in this network's order then ``other``'s."""
        return synapse_edits.differences(
            self._synapses, self._neurons, other.synapses, other.neuron_table
        )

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
        self.network.output[:] = check_state(outputs, len(self.network.names))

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
        x = check_inputs(inputs)
        if self._proprio:
            x = np.concatenate([x, self._p_values])
        out = self.network.step(x)
        motors: np.ndarray = out[self._motor_index].copy()
        return motors
