"""The network that drives the robot, as the loop keeps and shows it.

An installed controller is only stepped, never edited, so a snapshot can share it: every
change (a weight, a synapse, a teaching preset, a revert, another structure, a network file)
builds a new controller (``app.sim.network_edits``) that :meth:`LiveNetwork.install` puts into
the simulation between two periods. The edits of one batch of requests fold into one pending
controller, installed once they are all applied. Each installed controller is a new *version*,
described once (name, structure, changes from the paper's) for the snapshots, which would
otherwise copy it every period. Loop thread only.
"""

from __future__ import annotations

from typing import Any

import neuro
from app.sim import network_edits as net
from app.sim.protocols import SimulationLike
from app.sim.requests import (
    AddSynapse,
    ApplyTeaching,
    LoadNetwork,
    RemoveSynapse,
    Request,
    Revert,
    SetNetwork,
    SetWeight,
)
from app.sim.state import ControllerFactory, NetworkState, Notice
from neuro import ControllerLike


class LiveNetwork:
    """The running network's description and version, and the edit waiting to be installed."""

    def __init__(self) -> None:
        self.version = 0  # one per installed controller
        self.since = 0.0  # s, simulated time since which the running network runs
        self.edited: Any = None  # the controller this batch's edits built, not installed yet
        self.name = ""
        self._groups: dict[str, tuple[str, ...]] = {}
        self._connections: tuple[tuple[str, str, float], ...] = ()
        self.view: net.NetworkView | None = None

    def describe(self, controller: ControllerLike, since: float) -> None:
        """Cache the controller's name and static structure for the status, diagram, plots;
        a new network version begins here, running since simulated time ``since``."""
        self._groups = {str(k): tuple(v) for k, v in controller.groups.items()}
        self._connections = tuple((str(s), str(t), float(w)) for s, t, w in controller.connections)
        self.name = controller.name
        self.version += 1
        self.view = net.make_view(controller, self.version)
        self.since = float(since)

    def install(self, sim: SimulationLike, controller: ControllerLike, *, keep_state: bool) -> None:
        """Drive ``sim`` with ``controller`` from its next period on. With ``keep_state`` its
        neurons take the outputs of the running network's (same names), so the robot goes on
        as it was, only with the new weights; the simulation begins a new trace segment whose
        metadata names the new network."""
        old = sim.controller
        sim.controller = controller  # restarts it (and the trace segment)
        if keep_state:
            net.carry_state(old, controller)
        self.describe(controller, sim.time)

    def take_edit(self) -> Any:
        """The controller this batch's edits built (None without edits), once."""
        edited, self.edited = self.edited, None
        return edited

    def edit(self, request: Request, running: ControllerLike) -> Notice | None:
        """Fold one edit into the pending controller (built on ``running``, the installed one,
        when none is pending); a refused edit changes nothing, and the notice says why."""
        base = self.edited if self.edited is not None else running
        if not net.editable(base):
            return ("Edit refused", f"The {self.name} controller has no weights.")
        try:
            match request:
                case SetWeight(source, target, value) if source == net.BIAS:
                    new = net.edited(base, biases={target: value})
                case SetWeight(source, target, value):
                    new = net.edited(base, weights={(source, target): value})
                case AddSynapse(source, target, weight):
                    new = net.edited(base, extra_synapses=[(source, target, weight)])
                case RemoveSynapse(source, target):
                    new = net.edited(base, remove_synapses=[(source, target)])
                case Revert(key):
                    new = net.reverted(base, None if key is None else [key])
                case ApplyTeaching(name):
                    new = net.edited(base, **neuro.TEACHING[name])
                case _:
                    return None
        except ValueError as exc:
            return ("Edit refused", str(exc))
        self.edited = new
        return None

    def switched(
        self, request: SetNetwork, running: ControllerLike, make_controller: ControllerFactory
    ) -> tuple[Any, Notice | None]:
        """A controller of another structure (``request``), to install at once, and a notice
        of the edits that have no place in it. The edits so far (pending or installed) go on
        in the new structure, where they still apply."""
        controller = make_controller(request)
        old = self.edited if self.edited is not None else running
        self.edited = None
        notice = None
        if net.editable(old) and net.editable(controller) and net.changes(old):
            controller, skipped = net.carried(old, controller)
            if skipped:
                notice = (
                    "Some edits do not apply",
                    f"{controller.name} has no place for: "
                    + "; ".join(skipped[:5])
                    + (" ..." if len(skipped) > 5 else ""),
                )
        return controller, notice

    def loaded(self, request: LoadNetwork) -> tuple[Any, SetNetwork]:
        """The controller of a network file, to install restarted (its neurons may differ),
        and the structure it has; the pending edits are dropped."""
        self.edited = None
        kind, without, optional = net.structure(request.controller)
        return request.controller, SetNetwork(kind, without, optional)

    def loaded_notice(self, request: LoadNetwork) -> Notice:
        """What the page is told once the file's network (``request``) is installed."""
        count = len(self.view.changes) if self.view is not None else 0
        return (
            "Network loaded",
            f"{request.source}: {request.controller.name}"
            + (f" ({count} change{'s' if count != 1 else ''} from the paper's)" if count else ""),
        )

    def state(self, sim: SimulationLike, autonomous: bool) -> NetworkState:
        """What the snapshot shows: the inputs ``sim`` fed its controller in the last period
        (the IR values in autonomous mode), its neurons' outputs and the running network."""
        assert self.view is not None  # described when the first simulation was adopted
        return NetworkState(
            inputs=tuple(float(v) for v in sim.inputs),
            activity={str(k): float(v) for k, v in sim.controller.activity.items()},
            autonomous=autonomous,
            controller_name=self.name,
            groups=self._groups,
            connections=self._connections,
            view=self.view,
            since=self.since,
        )
