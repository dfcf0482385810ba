"""Real-time pacing and update-rate policy, as small pure functions.

The simulation loop keeps simulated time in step with wall-clock time multiplied by the speed
factor. When a control period takes longer than it simulates, the loop falls behind; rather
than trying to catch up forever (which would make the robot jump), it drops the backlog and
reports a real-time factor below the requested speed.
"""

from __future__ import annotations

import collections
import math
import time

from app.sim.state import Clock

# A lag longer than this (in simulated seconds) is dropped instead of caught up. Shorter lags
# are caught up within a few iterations: on a busy machine the loop thread is sometimes not
# scheduled for a few hundred milliseconds, and catching up keeps the long-run pace exact.
MAX_LAG_S = 0.5
# At most this many control periods per loop iteration, so that requests (pause, reset) are
# still applied promptly when the loop is behind.
MAX_STEPS_PER_ITERATION = 8
# The loop counts as "not keeping real time" when it runs slower than this fraction of the
# requested speed, measured over RATE_WINDOW_S.
REALTIME_TOLERANCE = 0.05
RATE_WINDOW_S = 2.0
# The warning appears only after the lag has lasted this long, so a single slow frame (a model
# rebuild, a garbage collection) does not flash it.
BEHIND_GRACE_S = 1.0


def steps_due(sim_elapsed: float, wall_elapsed: float, speed: float, dt: float) -> int:
    """Number of control periods to run now so that simulated time catches up.

    Args:
        sim_elapsed: simulated seconds run since the pacing anchor.
        wall_elapsed: wall-clock seconds since the pacing anchor.
        speed: requested simulated seconds per wall second (1.0 = real time).
        dt: simulated seconds per control period.

    Returns:
        Periods to run, between 0 and MAX_STEPS_PER_ITERATION.
    """
    if dt <= 0 or speed <= 0 or not math.isfinite(wall_elapsed):
        return 0
    behind = wall_elapsed * speed - sim_elapsed
    n = math.floor(behind / dt + 1e-9)
    return max(0, min(MAX_STEPS_PER_ITERATION, n))


def may_step_early(sim_elapsed: float, wall_elapsed: float, speed: float) -> bool:
    """Whether the next control period may run now, before it is due (to apply an input at
    once): only while simulated time is not ahead of the clock, so it runs at most one period
    ahead, and the periods after it keep their times (:func:`steps_due` waits it out)."""
    return speed > 0 and sim_elapsed <= wall_elapsed * speed + 1e-9


def should_drop_backlog(sim_elapsed: float, wall_elapsed: float, speed: float) -> bool:
    """True when the loop is so far behind that it should re-anchor instead of catching up."""
    return wall_elapsed * speed - sim_elapsed > MAX_LAG_S


def seconds_until_next_step(
    sim_elapsed: float, wall_elapsed: float, speed: float, dt: float
) -> float:
    """Wall seconds to wait until the next control period is due (0 if it is due already)."""
    if speed <= 0:
        return math.inf
    return max(0.0, (sim_elapsed + dt) / speed - wall_elapsed)


def is_behind(rtf: float, speed: float) -> bool:
    """Whether a measured real-time factor falls short of the requested speed."""
    return rtf < speed * (1.0 - REALTIME_TOLERANCE)


class RateMeter:
    """Rate of a quantity over a sliding wall-clock window.

    ``add(now, amount)`` records that ``amount`` (simulated seconds, frames, ...) happened at
    wall time ``now``; ``rate(now)`` is the total per wall second over the last window.
    """

    def __init__(self, window_s: float = RATE_WINDOW_S) -> None:
        self.window_s = window_s
        self._events: collections.deque[tuple[float, float]] = collections.deque()
        self._start: float | None = None
        self.total = 0.0  # everything ever added, for benchmarks over their own window

    def reset(self, now: float) -> None:
        self._events.clear()
        self._start = now

    def add(self, now: float, amount: float = 1.0) -> None:
        if self._start is None:
            self._start = now
        self._events.append((now, amount))
        self.total += amount
        self._trim(now)

    def _trim(self, now: float) -> None:
        while self._events and self._events[0][0] < now - self.window_s:
            self._events.popleft()

    def rate(self, now: float) -> float:
        """Amount per second over the window (or since the first event if the window is young)."""
        self._trim(now)
        if self._start is None:
            return 0.0
        span = min(self.window_s, now - self._start)
        if span <= 1e-6:
            return 0.0
        return sum(a for _, a in self._events) / span


class Throttle:
    """Decides when a periodic publisher is due, on a fixed schedule without drift."""

    def __init__(self, hz: float) -> None:
        if hz <= 0:
            raise ValueError("rate must be positive")
        self.period = 1.0 / hz
        self._next: float | None = None

    def due(self, now: float) -> bool:
        """True (and schedules the next slot) when a period has elapsed."""
        if self._next is None:
            self._next = now + self.period
            return True
        if now + 1e-6 >= self._next:
            self._next += self.period
            if self._next < now:  # fell behind by more than a period: skip, do not burst
                self._next = now + self.period
            return True
        return False

    def wait_time(self, now: float) -> float:
        if self._next is None:
            return 0.0
        return max(0.0, self._next - now)


class Pacer:
    """The loop's clock: running or paused, at what speed, and which control periods are due.

    Simulated time follows wall time times the speed from an anchor (a wall time and the
    periods run until then). Every period since the lab started counts, so a reset or a
    rebuilt model keeps the schedule instead of losing the part of a period that had passed.
    It also measures the real-time factor and decides when the "cannot keep real time"
    warning shows. Loop thread only.
    """

    def __init__(self, dt: float) -> None:
        self.dt = dt
        self.running = True
        self.speed = 1.0
        self.total_steps = 0  # control periods since the lab started (never reset)
        self._rtf = RateMeter()
        self._behind_since: float | None = None
        self._anchor_wall = self._pace_start = time.perf_counter()
        self._anchor_steps = 0

    def _sim_elapsed(self) -> float:
        return (self.total_steps - self._anchor_steps) * self.dt

    def anchor(self, now: float, *, dropping_backlog: bool = False) -> None:
        """Restart pacing from now. A user action (start, resume, speed, reset) also restarts
        the grace period of the "cannot keep real time" warning; dropping a backlog does not."""
        self._anchor_wall = now
        self._anchor_steps = self.total_steps
        if not dropping_backlog:
            self._pace_start = now

    def set_running(self, running: bool, now: float) -> None:
        """Pause, or resume on a fresh anchor (a pause is not caught up)."""
        if running and not self.running:
            self.anchor(now)
            self._rtf.reset(now)
        self.running = running

    def set_speed(self, speed: float, now: float) -> None:
        self.speed = speed
        self.anchor(now)
        self._rtf.reset(now)

    def wait(self, now: float) -> float:
        """Wall seconds until the next period is due (0.05 while paused: requests still come)."""
        if not self.running:
            return 0.05
        return seconds_until_next_step(
            self._sim_elapsed(), now - self._anchor_wall, self.speed, self.dt
        )

    def due(self, now: float) -> int:
        """Periods to run now (0 while paused, which also restarts the rate meter)."""
        if not self.running:
            self._rtf.reset(now)
            self._behind_since = None
            return 0
        return steps_due(self._sim_elapsed(), now - self._anchor_wall, self.speed, self.dt)

    def may_step_early(self, now: float) -> bool:
        """Whether a period may run before it is due (see :func:`may_step_early`)."""
        return self.running and may_step_early(
            self._sim_elapsed(), now - self._anchor_wall, self.speed
        )

    def count(self) -> None:
        """One period ran (its simulated time counts from here)."""
        self.total_steps += 1

    def measure(self, now: float) -> None:
        """The period counted last was done at wall time ``now`` (the real-time factor)."""
        self._rtf.add(now, self.dt)

    def drop_backlog_if_far_behind(self, now: float) -> None:
        """Re-anchor instead of catching up a lag longer than MAX_LAG_S."""
        if should_drop_backlog(self._sim_elapsed(), now - self._anchor_wall, self.speed):
            self.anchor(now, dropping_backlog=True)

    def new_run(self, now: float) -> None:
        """A new run begins (reset, rebuild): its rate and the warning's grace start again;
        the anchor stays (see the class docstring)."""
        self._pace_start = now
        self._rtf.reset(now)
        self._behind_since = None

    def clock(
        self, now: float, *, seq: int, generation: int, sim_time: float, steps: int, run: int
    ) -> Clock:
        """The snapshot's clock at wall time ``now``, with the loop's counters."""
        rtf = self._rtf.rate(now) if self.running else 0.0
        behind = self.running and is_behind(rtf, self.speed)
        young = now - self._pace_start < BEHIND_GRACE_S
        if behind and not young:
            if self._behind_since is None:
                self._behind_since = now
        else:
            self._behind_since = None
        since = self._behind_since
        lagging = since is not None and now - since >= BEHIND_GRACE_S
        return Clock(
            seq=seq,
            generation=generation,
            wall_time=now,
            sim_time=sim_time,
            running=self.running,
            speed=self.speed,
            dt=self.dt,
            steps=steps,
            total_steps=self.total_steps,
            late_s=(
                now - self._anchor_wall - self._sim_elapsed() / self.speed if self.running else 0.0
            ),
            run=run,
            rtf=rtf,
            behind=lagging,
        )
