"""The running network as something to change: the paper's network it is compared with, the
changes from it, undoing them, and the quantities that show what a change did.

The simulation loop (``app.sim.loop``) owns the live controller. Every change (a weight, a bias,
a synapse added or removed, a teaching preset, a revert) builds a *new* ``neuro.Controller``
here, from the old one's neurons and synapses; the loop installs it and carries the neurons'
outputs over, so the robot goes on from where it was. A controller that is installed is never
changed again, which is why a :class:`NetworkView` can hold it for the page (downloads, the
MRC's switching levels) while the loop steps a new one.

Values equal to the paper's are stored with the paper's record (tag ``S`` or ``R`` and note),
so a weight dragged back to its paper value, or reverted, is no longer counted as an edit.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import functools
import logging
import math
import threading
from collections.abc import Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TypeGuard

import numpy as np

import neuro
import neuro.controller as neuro_controller
from neuro import ControllerLike, analysis

log = logging.getLogger(__name__)

Key = tuple[str, str]
"""A change's key: ``(source, target)`` of a synapse, or ``("bias", neuron)``."""
Change = tuple[str, str, "float | None", "float | None"]
"""``(source, target, paper's value, current value)`` as :meth:`neuro.Controller.diff` gives
it; ``None`` where one side has no such synapse."""
BIAS = neuro_controller.BIAS
# Live quantities: the CPG is measured once it has made this many rising zero crossings since
# the last change (one cycle and a half), and the legs' phase only while both swing this much.
MIN_CROSSINGS = 2
LEG_AMPLITUDE = 0.1


def editable(controller: object) -> TypeGuard[neuro.Controller]:
    """Whether ``controller`` has weights to change (the Braitenberg baseline has none)."""
    return isinstance(controller, neuro.Controller)


@functools.lru_cache(maxsize=32)
def _paper(without: frozenset[str], optional: bool, memory: bool) -> neuro.Controller:
    return neuro.Controller(without=without, optional_synapses=optional, mrc_memory=memory)


def reference(ctrl: neuro.Controller) -> neuro.Controller:
    """The paper's network of the same structure (modules removed, optional synapses, MRC
    memory) that ``ctrl``'s changes are counted against. Shared and cached: never step it."""
    return _paper(frozenset(ctrl.without), ctrl.optional_synapses, ctrl.mrc_memory)


def structure(ctrl: ControllerLike) -> tuple[str, frozenset[str], bool]:
    """(kind, modules removed, optional synapses) of a controller, as the page's switches show
    them (``app.sim.requests.SetNetwork``)."""
    kind = ctrl.kind if ctrl.kind in neuro.KINDS else "network"
    return kind, frozenset(ctrl.without), bool(ctrl.optional_synapses)


def changes(ctrl: neuro.Controller) -> tuple[Change, ...]:
    """What differs from the paper's network (:func:`reference`), in the network's order."""
    return tuple(ctrl.diff(reference(ctrl)))


def _rebuilt(
    ctrl: neuro.Controller,
    neurons: Sequence[neuro.Neuron],
    synapses: Sequence[neuro.Synapse],
) -> neuro.Controller:
    return neuro.Controller.from_parts(
        neurons,
        synapses,
        ctrl.initial,
        without=ctrl.without,
        optional_synapses=ctrl.optional_synapses,
        mrc_memory=ctrl.mrc_memory,
    )


def reverted(ctrl: neuro.Controller, keys: Collection[Key] | None = None) -> neuro.Controller:
    """A new controller with the changes at ``keys`` (all when ``None``) undone: a changed
    weight or bias gets the paper's value back, an added synapse goes, a removed one returns.
    Anything equal to the paper's value gets the paper's record back (its tag and note). The
    neurons and their order are ``ctrl``'s, so its state carries over (:func:`carry_state`)."""
    ref = reference(ctrl)
    theirs = {(s.source, s.target): s for s in ref.synapses}
    mine = {(s.source, s.target): s for s in ctrl.synapses}
    undo = None if keys is None else set(keys)

    def back(key: Key) -> bool:
        return undo is None or key in undo

    synapses = []
    for key, paper in theirs.items():
        syn = mine.get(key)
        if syn is None:
            if back(key):
                synapses.append(paper)  # removed: restored
        elif back(key) or syn.weight == paper.weight:
            synapses.append(paper)
        else:
            synapses.append(syn)
    synapses += [s for k, s in mine.items() if k not in theirs and not back(k)]
    paper_neurons = {n.name: n for n in ref.neuron_table}
    neurons = []
    for n in ctrl.neuron_table:
        p = paper_neurons.get(n.name)
        if p is not None and (back((BIAS, n.name)) or n.bias == p.bias):
            n = dataclasses.replace(n, bias=p.bias, origin=p.origin)
        neurons.append(n)
    return _rebuilt(ctrl, neurons, synapses)


def edited(
    ctrl: neuro.Controller,
    weights: Mapping[Key, float] | None = None,
    biases: Mapping[str, float] | None = None,
    extra_synapses: Iterable[tuple[str, str, float]] = (),
    remove_synapses: Iterable[Key] = (),
) -> neuro.Controller:
    """A new controller: ``ctrl`` with :meth:`neuro.Controller.edit` applied (all or nothing;
    ValueError naming what does not exist) and values equal to the paper's given its record."""
    new = _rebuilt(ctrl, ctrl.neuron_table, ctrl.synapses)
    new.edit(
        weights=weights,
        biases=biases,
        extra_synapses=extra_synapses,
        remove_synapses=remove_synapses,
    )
    return reverted(new, ())


def carried(old: neuro.Controller, new: neuro.Controller) -> tuple[neuro.Controller, list[str]]:
    """``new`` (another structure: a module removed, the memory off) with ``old``'s changes
    from the paper applied where they still apply; also the changes that did not, as text."""
    skipped: list[str] = []
    out = new
    for change in changes(old):
        source, target, _, value = change
        try:
            if source == BIAS:
                out = edited(out, biases={target: value})  # type: ignore[dict-item]  # a bias is never removed
            elif value is None:
                out = edited(out, remove_synapses=[(source, target)])
            elif (source, target) in {(s.source, s.target) for s in out.synapses}:
                out = edited(out, weights={(source, target): value})
            else:
                out = edited(out, extra_synapses=[(source, target, value)])
        except ValueError:
            skipped.append(change_text(change))
    return out, skipped


def carry_state(old: ControllerLike, new: ControllerLike) -> None:
    """Give ``new`` the outputs of ``old``'s neurons of the same names (others start at 0)."""
    before = dict(old.activity)
    new.set_state([before.get(n, 0.0) for n in new.neurons])


def key_of(change: Change) -> Key:
    return (change[0], change[1])


def change_text(change: Change) -> str:
    """A change in words: ``"H1 -> H1: 5.4 -> 0"``, ``"bias of H3: 2 -> 1.5"``,
    ``"I1 -> M2 added (0.3)"``, ``"H27 -> M2 removed (was 1)"``."""
    source, target, old, new = change
    if source == BIAS:
        return f"bias of {target}: {_num(old)} → {_num(new)}"
    if old is None:
        return f"{source} → {target} added ({_num(new)})"
    if new is None:
        return f"{source} → {target} removed (was {_num(old)})"
    return f"{source} → {target}: {_num(old)} → {_num(new)}"


def _num(x: float | None) -> str:
    return "–" if x is None else f"{x:.4g}"


@dataclass(frozen=True)
class NetworkView:
    """The installed network as the page shows it (immutable; built once per change).

    ``controller`` is the installed controller's own copy for reading (downloads, the MRC's
    switching levels); nobody steps it.
    """

    version: int  # increases with every installed network
    name: str
    editable: bool
    controller: Any
    neurons: tuple[Any, ...]  # neuro.Neuron of every neuron but the inputs
    inputs: tuple[str, ...]
    synapses: tuple[Any, ...]  # neuro.Synapse
    changes: tuple[Change, ...]
    removed: tuple[Any, ...]  # the paper's synapses that this network lacks (to draw them)

    @property
    def names(self) -> tuple[str, ...]:
        """Every neuron, inputs first."""
        return (*self.inputs, *(n.name for n in self.neurons))

    @property
    def changed(self) -> frozenset[Key]:
        return frozenset(key_of(c) for c in self.changes)

    def weight(self, source: str, target: str) -> float | None:
        for s in self.synapses:
            if s.source == source and s.target == target:
                return float(s.weight)
        return None

    def paper_value(self, key: Key) -> float | None:
        for c in self.changes:
            if key_of(c) == key:
                return c[2]
        if key[0] == BIAS:
            return next((n.bias for n in self.neurons if n.name == key[1]), None)
        return self.weight(*key)


def make_view(controller: ControllerLike, version: int) -> NetworkView:
    """A :class:`NetworkView` of an installed controller (any controller; only a
    ``neuro.Controller`` is editable)."""
    name = controller.name
    if not editable(controller):
        names = tuple(controller.neurons)
        synapses = tuple(
            neuro.Synapse(str(s), str(t), float(w), "S") for s, t, w in controller.connections
        )
        neurons = tuple(
            neuro.Neuron(n, "motor" if n.startswith("M") else "glue", "")
            for n in names
            if n not in neuro.INPUTS
        )
        return NetworkView(
            version, name, False, None, neurons, tuple(neuro.INPUTS), synapses, (), ()
        )
    diff = changes(controller)
    paper = {(s.source, s.target): s for s in reference(controller).synapses}
    removed = tuple(paper[(s, t)] for s, t, _, new in diff if new is None and s != BIAS)
    return NetworkView(
        version=version,
        name=name,
        editable=True,
        controller=controller,
        neurons=tuple(controller.neuron_table),
        inputs=(*neuro.INPUTS, *neuro.weights.PROPRIO),  # P1..P7: offered as sources
        synapses=tuple(controller.synapses),
        changes=diff,
        removed=removed,
    )


# -- what a change did ---------------------------------------------------------------------


@dataclass(frozen=True)
class Rhythm:
    """The CPG measured over the recorded rows since the network last changed."""

    frequency_hz: float  # from H11's rising zero crossings; NaN until MIN_CROSSINGS
    lead_deg: float  # how far M5 leads M3 (as in Fig. 3); NaN unless both legs swing
    seconds: float  # simulated time the measurement covers


def rhythm(rows: np.ndarray, index: Mapping[str, int], since_s: float, rate_hz: float) -> Rhythm:
    """CPG frequency and M5/M3 phase lead from recorded rows (oldest first, columns by
    ``index``, with ``time_s``) at or after ``since_s`` (the last change: earlier rows belong
    to another network)."""
    nan = math.nan
    if not len(rows) or "H11" not in index:
        return Rhythm(nan, nan, 0.0)
    t = rows[:, index["time_s"]]
    rows = rows[t >= since_s - 1e-9]
    if len(rows) < 3:
        return Rhythm(nan, nan, 0.0)
    seconds = float(rows[-1, index["time_s"]] - rows[0, index["time_s"]])
    h11 = rows[:, index["H11"]]
    if not np.isfinite(h11).all() or len(analysis.rising_crossings(h11, rate_hz)) < MIN_CROSSINGS:
        return Rhythm(nan, nan, seconds)
    f = analysis.frequency(h11, rate_hz)
    lead = nan
    if "M3" in index and "M5" in index:
        m3, m5 = rows[:, index["M3"]], rows[:, index["M5"]]
        swinging = min(analysis.amplitude(m3), analysis.amplitude(m5)) > LEG_AMPLITUDE
        if swinging and np.isfinite(m3).all() and np.isfinite(m5).all() and math.isfinite(f):
            lead = analysis.phase_lead_deg(m5, m3, rate_hz, f)
    return Rhythm(f, lead, seconds)


class SwitchLevels:
    """The MRC's switching levels (:func:`neuro.analysis.mrc_switch_levels`, about 0.1-0.2 s
    each) of the installed network, computed on a thread of their own once per network
    version, never on the simulation loop's thread or per frame."""

    def __init__(self) -> None:
        self._pool = concurrent.futures.ThreadPoolExecutor(1, "trisphere-mrc-levels")
        self._lock = threading.Lock()
        self._done: tuple[int, tuple[float, float]] | None = None
        self._running: int | None = None  # version being computed
        self._wanted: NetworkView | None = None
        self.computed = 0  # how many times the levels were computed (for tests)

    def get(self, view: NetworkView) -> tuple[float, float] | None:
        """The levels of ``view``, or None while they are being computed (one at a time: a
        page dragging a slider gets the levels of the newest weights once it stops)."""
        with self._lock:
            if self._done is not None and self._done[0] == view.version:
                return self._done[1]
            self._wanted = view
            if self._running is None:
                self._running = view.version
                self._pool.submit(self._compute, view)
            return None

    def _compute(self, view: NetworkView) -> None:
        while True:
            levels = (math.nan, math.nan)
            if view.editable:
                try:
                    levels = analysis.mrc_switch_levels(view.controller)
                except Exception:  # shown as unknown; the next network is computed anyway
                    log.exception("the MRC's switching levels could not be computed")
            with self._lock:
                self.computed += 1
                self._done = (view.version, levels)
                wanted = self._wanted
                if wanted is None or wanted.version == view.version:
                    self._running = None
                    return
                view = wanted
                self._running = view.version

    def close(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
