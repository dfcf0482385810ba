"""The timeline: what the page shows when it is not the live run.

The lab keeps the state of every recorded row (``app.sim.history``). Moving the timeline pauses
the run and shows a recorded row in its place: the robot posed from the row's MuJoCo state in a
display-only ``MjData`` of its own (``mj_setState`` and ``mj_forward``, about 40 us), the plots
over the window ending at that row, and the network and the status as the row has them. The
simulation's own ``MjData`` is never touched and the loop thread does no work for it. "Resume
from here" hands the row to the loop (``requests.Branch``), which restores it and goes on as a
new run. A saved run (``app.sim.replay``) is shown the same way, at any speed.

:class:`Recording` is one recorded run ready to be shown; :class:`Timeline` is what every
page shows now: live, or a recording at a row, playing or not. Both are independent of the GUI.
"""

from __future__ import annotations

import itertools
import math
import threading
import time
from dataclasses import dataclass, replace
from typing import Any

import mujoco
import numpy as np

from app.sim.loop import SimulationLoop
from app.sim.requests import INPUT_NAMES, Branch, SetRunning
from app.sim.state import NO_PRESET, IrRays, SimSettings, Snapshot, recorded_damage_state
from robot.trace import MODES

# Snapshot numbers of recorded rows start here, far above any live snapshot's, so that a
# publisher never takes a recorded row for the live snapshot it showed last.
SEQ_BASE = 1 << 40
REPLAY_SPEED_RANGE = (0.1, 10.0)  # simulated seconds per wall second while a recording plays
PAUSE_TIMEOUT_S = 2.0  # the loop pauses within a period; more means it is stuck
POLL_S = 0.005
STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION  # the first floats of a row's state
TRAIL_SPACING_M = 0.01  # as the live trail (app.scene.publisher)
TRAIL_MAX_POINTS = 2000


def replay_row(row: int, since: float, now: float, speed: float, dt: float, last: int) -> int:
    """The row a recording playing from ``row`` since wall time ``since`` has reached at
    ``now``, at ``speed`` simulated seconds per second with rows ``dt`` apart (at most
    ``last``)."""
    if dt <= 0 or speed <= 0:
        return min(row, last)
    ahead = math.floor(max(0.0, now - since) * speed / dt + 1e-9)
    return int(min(last, row + ahead))


def trail_rows(xy: np.ndarray, spacing: float = TRAIL_SPACING_M) -> np.ndarray:
    """The rows of positions ``xy`` (rows, 2), oldest first, that a trail keeps: a point
    each time the robot has moved ``spacing`` from the last one kept, as the live trail grows.
    The trail up to any row is these rows up to it (the choice depends on earlier rows only)."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    kept: list[int] = []
    last = (math.inf, math.inf)
    for i, (x, y) in enumerate(xy.tolist()):
        if not (math.isfinite(x) and math.isfinite(y)):
            continue
        if not kept or (x - last[0]) ** 2 + (y - last[1]) ** 2 >= spacing * spacing:
            kept.append(i)
            last = (x, y)
    return np.array(kept, dtype=int)


class Recording:
    """Recorded rows with their state (a ``robot.Trace``), shown on a model of their own.

    Args:
        trace: the rows; every row's state begins with MuJoCo's integration state.
        model: the model they were recorded on.
        origin: "past" (the paused run's own rows) or "replay" (a saved run).
        base: a snapshot to take what the rows do not say from (settings, network).
        generation: the scene's model generation for these rows.
        name: what the rows are, for the status line ("run 3", a file name).
        simulation, controller: for a saved run, a simulation built for its model and the
            controller it ran, handed to the loop when the run is resumed from a row.
    """

    def __init__(
        self,
        trace: Any,
        model: mujoco.MjModel,
        *,
        origin: str,
        base: Snapshot,
        generation: int,
        name: str,
        simulation: Any = None,
        controller: Any = None,
    ) -> None:
        self._k = mujoco.mj_stateSize(model, STATE_SPEC)
        if len(trace) == 0 or trace.state_size < self._k:
            raise ValueError(f"{name}: no rows with the simulation's state to show")
        self.trace = trace
        self.model = model
        self.origin = origin
        self.base = base
        self.generation = generation
        self.name = name
        self.simulation = simulation
        self.controller = controller
        self.settings: SimSettings = base.settings
        self.index = dict(trace.index)
        self.columns = tuple(trace.columns)
        self.rows = trace.values(*trace.columns)  # (rows, columns)
        self.times = self.rows[:, self.index["time_s"]].copy()
        self.dt = float(np.median(np.diff(self.times))) if len(self.times) > 1 else base.clock.dt
        self._data = mujoco.MjData(model)
        self._lock = threading.Lock()
        self._trail_rows: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.times)

    @property
    def last(self) -> int:
        return len(self.times) - 1

    def row_at(self, t: float) -> int:
        """The row nearest to simulated time ``t`` (s)."""
        i = int(np.searchsorted(self.times, t))
        if i >= len(self.times):
            return self.last
        if i > 0 and t - self.times[i - 1] < self.times[i] - t:
            return i - 1
        return i

    def _pose(self, row: int) -> tuple[Any, ...]:
        """qpos, xpos, xquat and the IR rays of a row, from its state (display data only)."""
        with self._lock:
            d = self._data
            mujoco.mj_setState(self.model, d, self.trace.state[row, : self._k], STATE_SPEC)
            mujoco.mj_forward(self.model, d)
            return d.qpos.copy(), d.xpos.copy(), d.xquat.copy(), IrRays.of(self.model, d)

    def snapshot(self, row: int, seq: int, note: str, speed: float) -> Snapshot:
        """The row as the publishers show a snapshot (paused, nothing late or behind)."""
        values = self.rows[row]
        index = self.index
        qpos, xpos, xquat, ir = self._pose(row)
        activity = {
            n: float(values[index[n]])
            for n in (*INPUT_NAMES, *self.trace.neurons)
            if n in index and math.isfinite(values[index[n]])
        }
        base = self.base
        return replace(
            base,
            clock=replace(
                base.clock,
                seq=seq,
                generation=self.generation,
                wall_time=time.perf_counter(),
                sim_time=float(self.times[row]),
                running=False,
                speed=speed,
                rtf=0.0,
                behind=False,
                steps=row,
                late_s=0.0,
                run=int(values[index["run"]]),
            ),
            body=replace(base.body, model=self.model, qpos=qpos, xpos=xpos, xquat=xquat),
            ir=ir,
            network=replace(
                base.network,
                inputs=tuple(float(values[index[n]]) for n in INPUT_NAMES),
                activity=activity,
                autonomous=bool(values[index["autonomous"]]),
                since=float(self.times[0]),
            ),
            preset=NO_PRESET,
            mode=MODES[int(values[index["mode"]])],
            settings=self.settings,
            damage=recorded_damage_state(self.trace, values, index, row),
            view=self.origin,
            view_note=note,
        )

    def window(self, row: int, rows: int) -> np.ndarray:
        """The ``rows`` rows ending at ``row`` (fewer at the start), oldest first."""
        return self.rows[max(0, row + 1 - rows) : row + 1]

    def trail(self, row: int) -> np.ndarray:
        """The trail up to ``row`` (n, 3), as the live trail would have drawn it."""
        xy = self.rows[:, [self.index["x_m"], self.index["y_m"]]]
        if self._trail_rows is None:
            self._trail_rows = trail_rows(xy)  # once: about 30 ms for 30 000 rows
        kept = self._trail_rows[: np.searchsorted(self._trail_rows, row, side="right")]
        pts = xy[kept[-TRAIL_MAX_POINTS:]]
        return np.column_stack([pts, np.full(len(pts), 0.002)])


@dataclass(frozen=True)
class Shown:
    """A recording on the page: at ``row``, or playing from ``row`` since wall time
    ``since``; ``resume``: the live run was running when it was opened."""

    recording: Recording
    row: int
    playing: bool = False
    since: float = 0.0
    resume: bool = False


class Timeline:
    """What every page shows: the live run (``view == "live"``) or a recording.

    Thread-safe: GUI callbacks change it, the publishers read it. Reading takes no lock (the
    state is one immutable :class:`Shown`, replaced whole).
    """

    def __init__(self, loop: SimulationLoop) -> None:
        self.loop = loop
        self.speed = 1.0
        self.abandoned: Recording | None = None  # the run left by the last branch
        self._shown: Shown | None = None
        self._lock = threading.RLock()
        self._make = threading.Lock()
        self._seq = itertools.count(SEQ_BASE)
        self._generations = itertools.count(-1, -1)  # replays' scene generations
        self._cached: tuple[Shown, int, float, Snapshot] | None = None

    # -- reading (publisher threads) -------------------------------------------------------

    @property
    def shown(self) -> Shown | None:
        return self._shown

    @property
    def view(self) -> str:
        shown = self._shown
        return "live" if shown is None else shown.recording.origin

    def row(self, now: float | None = None) -> int | None:
        """The row shown now, or None when the page shows the live run."""
        shown = self._shown
        return None if shown is None else self._row(shown, now)

    def _row(self, shown: Shown, now: float | None = None) -> int:
        if not shown.playing:
            return shown.row
        now = time.perf_counter() if now is None else now
        rec = shown.recording
        return replay_row(shown.row, shown.since, now, self.speed, rec.dt, rec.last)

    def snapshot(self) -> Snapshot | None:
        """The recorded row to show, or None for the live run. A live run that runs again
        (Play, an experiment, another page's branch) ends the recording's view."""
        shown = self._shown
        if shown is None:
            return None
        if self.loop.latest.clock.running:
            with self._lock:
                if self._shown is shown:
                    self._shown = None
            return None
        row = self._row(shown)
        if shown.playing and row >= shown.recording.last:
            with self._lock:
                if self._shown is shown:
                    self._shown = shown = replace(shown, row=row, playing=False)
        with self._make:
            cached = self._cached
            if cached and cached[0] is shown and cached[1] == row and cached[2] == self.speed:
                return cached[3]
            snap = shown.recording.snapshot(row, next(self._seq), self._note(shown), self.speed)
            self._cached = (shown, row, self.speed, snap)
            return snap

    def _note(self, shown: Shown) -> str:
        rec = shown.recording
        playing = f", playing at {self.speed:g}x" if shown.playing else ""
        if rec.origin == "replay":
            return f"replay of {rec.name}{playing}"
        ago = rec.times[-1] - rec.times[self._row(shown)]
        return f"rewound {ago:.2f} s into {rec.name}{playing}"

    def plot_rows(self, rows: int) -> tuple[tuple[Any, ...], np.ndarray, dict[str, int], float]:
        """(key, rows ending at the shown row, column index, its time) for the plots; the
        key changes whenever the rows do."""
        shown = self._shown
        if shown is None:
            raise LookupError("the page shows the live run")
        row = self._row(shown)
        rec = shown.recording
        return (id(rec), row), rec.window(row, rows), rec.index, float(rec.times[row])

    def trail(self) -> tuple[tuple[int, int], np.ndarray] | None:
        """(key, trail points (n, 3)) up to the shown row, or None for the live run."""
        shown = self._shown
        if shown is None:
            return None
        row = self._row(shown)
        return (id(shown.recording), row), shown.recording.trail(row)

    # -- changing (GUI callback threads) ---------------------------------------------------

    def _pause(self) -> bool:
        """Pause the live run; whether it was running."""
        if not self.loop.latest.clock.running:
            return False
        self.loop.submit(SetRunning(False))
        deadline = time.monotonic() + PAUSE_TIMEOUT_S
        while self.loop.latest.clock.running and time.monotonic() < deadline:
            time.sleep(POLL_S)
        return True

    def open_past(self) -> str | None:
        """Pause the live run and show its newest recorded row; or why not (nothing of this
        run recorded yet, the spool unreadable). A recording shown already stays."""
        with self._lock:
            if self._shown is not None:
                return None
            resume = self._pause()
            snap = self.loop.latest
            spool = self.loop.spool
            try:
                trace = spool.last(spool.part_rows * spool.state_parts)
            except ValueError as exc:
                return str(exc)
            recorded = len(trace) > 0 and trace.state_size > 0
            if recorded and (
                int(trace["run"][-1]) != snap.clock.run
                or abs(float(trace["time_s"][-1]) - snap.clock.sim_time) > snap.clock.dt / 2
            ):
                recorded = False  # the newest rows are of a run before a reset or a rebuild
            if not recorded:
                if resume:
                    self.loop.submit(SetRunning(True))
                return "nothing of this run is recorded yet"
            rec = Recording(
                trace,
                snap.body.model,
                origin="past",
                base=snap,
                generation=snap.clock.generation,
                name=f"run {snap.clock.run}",
            )
            self._shown = Shown(rec, rec.last, resume=resume)
            return None

    def open(self, recording: Recording) -> None:
        """Show a saved run from its first row (the live run pauses)."""
        with self._lock:
            previous = self._shown
            resume = previous.resume if previous is not None else self._pause()
            recording.generation = next(self._generations)
            self._shown = Shown(recording, 0, resume=resume)

    def seek(self, t: float) -> str | None:
        """Show the row nearest to simulated time ``t``; or why there is nothing to show."""
        with self._lock:
            problem = self.open_past()
            shown = self._shown
            if shown is None:
                return problem
            row = shown.recording.row_at(t)
            self._shown = replace(shown, row=row, since=time.perf_counter())
            return None

    def step(self, periods: int) -> str | None:
        """Move by ``periods`` rows (negative: back); playing stops."""
        with self._lock:
            problem = self.open_past()
            shown = self._shown
            if shown is None:
                return problem
            row = int(np.clip(self._row(shown) + periods, 0, shown.recording.last))
            self._shown = replace(shown, row=row, playing=False)
            return None

    def play(self, playing: bool | None = None) -> str | None:
        """Play the recording from the shown row (``None``: toggle); at its end, from its
        start again."""
        with self._lock:
            problem = self.open_past()
            shown = self._shown
            if shown is None:
                return problem
            playing = not shown.playing if playing is None else playing
            row = self._row(shown)
            if playing and row >= shown.recording.last:
                row = 0
            self._shown = replace(shown, row=row, playing=playing, since=time.perf_counter())
            return None

    def set_speed(self, speed: float) -> None:
        """Playing speed, clamped to REPLAY_SPEED_RANGE; a playing recording goes on from the
        row it has reached."""
        with self._lock:
            shown = self._shown
            if shown is not None and shown.playing:
                now = time.perf_counter()
                self._shown = replace(shown, row=self._row(shown, now), since=now)
            self.speed = float(np.clip(speed, *REPLAY_SPEED_RANGE))

    def live(self) -> None:
        """Back to the live run where it was paused (running again if it ran before)."""
        with self._lock:
            shown, self._shown = self._shown, None
            if shown is not None and shown.resume and not self.loop.latest.clock.running:
                self.loop.submit(SetRunning(True))

    def branch(self) -> str | None:
        """Go on from the shown row as a new run; or why not. The recording is kept as
        :attr:`abandoned` (its rows after the branch are the future left behind)."""
        with self._lock:
            shown = self._shown
            if shown is None:
                return "move the timeline to the moment to resume from first"
            rec = shown.recording
            row = self._row(shown)
            if rec.origin == "replay":
                if rec.simulation is None:
                    return f"{rec.name} has been resumed from already; open it again"
                request = Branch(rec.trace, row, rec.simulation, rec.settings, rec.controller)
                rec.simulation = None  # the loop owns it from now on
            else:
                request = Branch(rec.trace, row)
            self.abandoned = rec
            self._shown = None
            self.loop.submit(request)
            return None
