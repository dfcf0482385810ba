"""Compare side by side: a second robot in the same arena, from the same start, driven by
another controller or built with another wheel model or mechanics.

The second robot is a simulation of its own (its own ``MjModel`` and ``MjData``), so the two
robots never touch: each sees only the arena and itself. The loop (``app.sim.loop``) steps it
right after the first robot in every control period, with the same inputs I1..I5; in
autonomous mode each one's I1/I2 come from its own IR sensors. It starts again with every new
run of the first robot (a reset, a rebuild, an experiment); after "Resume from here" it starts
where the first robot is at that moment, at rest (its own past is not kept with state).

Its rows go to a spool and a plot window of their own (:attr:`Comparison.spool`,
:attr:`Comparison.window`), numbered with the first robot's run. A :class:`CompareView`
copied after each period is what the scene (a translucent ghost), the plots (dashed) and the
status show. Only the loop thread calls :meth:`Comparison.start` and :meth:`Comparison.step`;
:meth:`Comparison.prepare` builds a second robot on any thread (the loop's builder).
"""

from __future__ import annotations

import copy
import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from app.sim.history import RollingWindow, TraceSpool
from app.sim.protocols import SimulationLike
from app.sim.requests import INPUT_NAMES, SetCompare, SetNetwork
from robot.sensors import ir_rays

if TYPE_CHECKING:  # app.sim.loop imports this module
    from app.sim.state import SimSettings

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CompareView:
    """The second robot after a control period, for the publishers."""

    label: str  # what it is ("Braitenberg", "network without MRC memory, rollers", ...)
    controller_name: str
    wheels: str
    mechanics: str
    generation: int  # increases whenever its model is rebuilt
    model: mujoco.MjModel  # read only
    sim_time: float  # s
    mode: str
    run: int  # the first robot's run it belongs to
    xpos: np.ndarray  # (nbody, 3) m
    xquat: np.ndarray  # (nbody, 4) wxyz
    ir_distance: np.ndarray  # (n_ir,) m, -1 when nothing is in range
    inputs: tuple[float, ...]  # I1..I5 as fed to its controller
    autonomous: bool
    columns: frozenset[str]  # the trace columns its rows have (its controller's neurons)


def describe(spec: SetCompare) -> str:
    """The second robot in a few words, for the status and the notices."""
    import neuro

    what = (
        f"network file {spec.source}"
        if spec.controller == "file"
        else neuro.KINDS.get(spec.controller or "", str(spec.controller))
    )
    extras = [v for v in (spec.wheels, spec.mechanics and f"{spec.mechanics} mechanics") if v]
    return ", ".join([what, *extras])


def companion_settings(settings: SimSettings) -> SimSettings:
    """The second robot's ``SimSettings``: the first one's world and start, with its own
    wheels and mechanics (and no second robot of its own)."""
    spec = settings.compare
    assert spec is not None  # only a first robot with a second one has one
    return replace(
        settings,
        wheels=spec.wheels or settings.wheels,
        mechanics=spec.mechanics or settings.mechanics,
        compare=None,
    )


def _world_key(settings: SimSettings) -> tuple[Any, ...]:
    """What a built second robot depends on: when it is unchanged a reset is enough."""
    spec = settings.compare
    net = id(spec.network) if spec is not None else None
    return (settings.arena, settings.wheels, settings.mechanics, settings.posture,
            settings.pose, spec, net)  # fmt: skip


class Comparison:
    """The second robot, when there is one.

    Args:
        make_simulation, make_controller: the lab's factories (``app.sim.loop``).
        divergence_errors: what the simulation raises when it diverges.
        plot_rows: rows kept for the plots.
        trace_dir: a folder for its recorded rows (the first robot's ``--traces``);
            None: a temporary folder removed at :meth:`close`.
    """

    def __init__(
        self,
        make_simulation: Callable[[SimSettings, Any], SimulationLike],
        make_controller: Callable[[SetNetwork], Any],
        *,
        divergence_errors: tuple[type[BaseException], ...] = (),
        plot_rows: int = 250,
        trace_dir: str | None = None,
    ) -> None:
        self._make_simulation = make_simulation
        self._make_controller = make_controller
        self._divergence_errors = divergence_errors
        self.spool = TraceSpool(directory=trace_dir)
        self.window = RollingWindow(self.spool.columns, capacity=plot_rows)
        self.sim: SimulationLike | None = None
        self.spec: SetCompare | None = None
        self._key: tuple[Any, ...] | None = None
        self._prepared: tuple[tuple[Any, ...], Any, str | None] | None = None
        self._lock = threading.Lock()
        self._generation = 0
        self._run = 0
        self._view: CompareView | None = None

    @property
    def active(self) -> bool:
        return self.sim is not None

    # -- building (any thread) -------------------------------------------------------------

    def controller_for(self, spec: SetCompare) -> Any:
        """A fresh controller for the second robot (a network file's is a copy of it)."""
        if spec.controller == "file":
            if spec.network is None:
                raise ValueError("no network file for the second robot")
            return copy.deepcopy(spec.network)
        return self._make_controller(SetNetwork(str(spec.controller)))

    def build(self, settings: SimSettings) -> SimulationLike:
        """A new second robot for the first one's ``settings`` (``settings.compare`` set)."""
        assert settings.compare is not None  # (prepare and start build only then)
        return self._make_simulation(
            companion_settings(settings), self.controller_for(settings.compare)
        )

    def prepare(self, settings: SimSettings) -> None:
        """Build the second robot for ``settings`` ahead of :meth:`start` (on the thread that
        builds the first one, so that a rebuild does not cost the loop real time)."""
        if settings.compare is None:
            return
        sim, problem = None, None
        try:
            sim = self.build(settings)
        except Exception as exc:  # a bad file, a model that does not compile: said, not raised
            log.warning("could not build the second robot: %s", exc)
            problem = " ".join(str(exc).split())[:300] or type(exc).__name__
        with self._lock:
            self._prepared = (_world_key(settings), sim, problem)

    # -- loop thread -----------------------------------------------------------------------

    def start(
        self, settings: SimSettings, run: int, *, first: SimulationLike | None = None
    ) -> str | None:
        """Start the second robot again for a new run of the first (``settings`` as the first
        robot has them now); with ``first``, where that robot is now, at rest. Returns why it
        stopped instead (it could not be built), else None."""
        spec = settings.compare
        self._run = run
        if spec is None:
            self._drop()
            return None
        key = _world_key(settings)
        with self._lock:
            prepared, self._prepared = self._prepared, None
        try:
            if prepared is not None and prepared[0] == key:
                if prepared[2] is not None:
                    raise ValueError(prepared[2])
                self._adopt(prepared[1], spec, key)
            elif self.sim is not None and key == self._key:
                self._reset()
            else:
                self._adopt(self.build(settings), spec, key)
        except Exception as exc:
            self._drop()
            return f"the second robot ({describe(spec)}) could not be built: {exc}"
        if first is not None:
            self._place_like(first)
        self._publish()
        return None

    def _reset(self) -> None:
        """Back to the start, restarted as a Reset restarts the first robot
        (``RequestHandler._reset``): ``sim.reset`` restarts and warms up the controller, as in
        a new simulation."""
        assert self.sim is not None  # (a second robot is running)
        self.sim.reset()

    def _adopt(self, sim: SimulationLike, spec: SetCompare, key: tuple[Any, ...]) -> None:
        self.sim, self.spec, self._key = sim, spec, key
        self._generation += 1
        self.window.clear()

    def _drop(self) -> None:
        self.sim = self.spec = self._key = None
        self._view = None
        self.window.clear()

    def _place_like(self, first: SimulationLike) -> None:
        """Put the second robot where ``first`` is, at rest, at its time."""
        assert self.sim is not None  # (a second robot is running)
        self.sim.set_pose(*first.pose)
        self.sim.data.time = first.data.time
        self.sim.trace.clear()

    def step(self, inputs: dict[str, float], autonomous: bool) -> str | None:
        """One control period with the first robot's inputs (I1/I2 from its own IR sensors
        when ``autonomous``). A second robot that diverges or fails starts again and says so;
        the first one is never affected."""
        sim = self.sim
        if sim is None:
            return None
        sim.ir_drives_inputs = autonomous
        sim.inputs = np.array([inputs[n] for n in INPUT_NAMES])
        try:
            sim.step()
            ok = bool(np.all(np.isfinite(sim.data.qpos)) and np.all(np.isfinite(sim.data.qvel)))
        except self._divergence_errors:
            ok = False
        except Exception:  # its own bug must not stop the first robot
            log.exception("the second robot failed")
            ok = False
        if not ok:
            time = sim.data.time
            sim.trace.clear()
            sim.reset()
            sim.data.time = time
            self._publish()
            return "The second robot diverged and was put back at its start."
        self._record()
        self._publish()
        return None

    def _record(self) -> None:
        assert self.sim is not None  # (a second robot is running)
        trace = self.sim.trace
        if not len(trace):
            return
        trace["run"][:] = self._run
        self.window.append(self.spool.write(trace))
        trace.clear()

    def _publish(self) -> None:
        sim, spec = self.sim, self.spec
        if sim is None or spec is None:
            self._view = None
            return
        _, _, _, dist = ir_rays(sim.model, sim.data)
        self._view = CompareView(
            label=describe(spec),
            controller_name=sim.controller.name,
            wheels=str(sim.wheels),
            mechanics=str(sim.mechanics),
            generation=self._generation,
            model=sim.model,
            sim_time=float(sim.data.time),
            mode=str(sim.mode),
            run=self._run,
            xpos=sim.data.xpos.copy(),
            xquat=sim.data.xquat.copy(),
            ir_distance=dist,
            inputs=tuple(float(v) for v in sim.inputs),
            autonomous=bool(sim.ir_drives_inputs),
            columns=frozenset(sim.trace.columns),
        )

    def view(self) -> CompareView | None:
        """The second robot as of the last period (None when there is none)."""
        return self._view

    def close(self) -> None:
        self.spool.close()
