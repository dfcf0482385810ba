"""The timeline's controls in the page: time slider, period steps, playback, "Resume from
here", "Live", saved runs (Parquet download and upload) and the screenshot, with hotkeys.

Callbacks run on viser's thread pool and change only the :class:`app.sim.timeline.Timeline`
(which hands a branch to the loop as a request); :meth:`TimelineControls.publish`, on the
panel thread, shows where the timeline is.
"""

from __future__ import annotations

import io
import logging
import threading
from collections.abc import Callable
from typing import Any

import numpy as np
import viser

from app.deps import viser_private
from app.sim import replay
from app.sim.controls import Field
from app.sim.state import Snapshot
from app.sim.timeline import REPLAY_SPEED_RANGE, Timeline
from app.ui.context import PanelContext
from app.ui.widgets import COMMAND
from app.web.gate.limits import MAX_UPLOAD_BYTES

log = logging.getLogger(__name__)

SECOND_STEPS = 25  # periods in the "1 s" steps (one second at neuro.CONTROL_HZ)
STEP_CHOICES = ("-1 s", "-1 period", "+1 period", "+1 s")
MAX_TIME_S = 1e9  # a time a page may ask for (clamped to the recording afterwards)
TIME = Field(
    "Time (s)",
    "slider",
    0.0,
    MAX_TIME_S,
    live_range=True,  # the recording's first and last time, one control period a step
    hint="Simulated time. Move it to pause and see the robot, the plots, the "
    "network and the status as they were then (the last 10-20 minutes are kept).",
)
STEPS = Field(
    "Step",
    "buttons",
    choices=STEP_CHOICES,
    hint="Back or forward by one control period or second.",
)
PLAY_RECORDING = Field(
    "Play recording",
    "button",
    hint="Play the recorded run from the time shown, at the replay speed.",
)
REPLAY_SPEED = Field(
    "Replay speed",
    "slider",
    *REPLAY_SPEED_RANGE,
    step=0.1,
    default=1.0,
    marks=((0.1, "0.1x"), (1.0, "1x"), (5.0, "5x"), (10.0, "10x")),
    hint="Simulated seconds per real second while a recording plays.",
)
BRANCH = Field(
    "Resume from here",
    "button",
    hint="Go on live from the moment shown, as a new run; what followed it stays "
    "in the recorded traces under the old run number.",
)
LIVE = Field(
    "Live",
    "button",
    hint="Back to the live run where it was paused, without branching.",
)
DOWNLOAD_RUN = Field(
    "Download run (Parquet)",
    "button",
    hint="The run shown, every row with its simulation state and the run's "
    "metadata (robot.Trace.load reads it; `trisphere replay FILE` replays it).",
)
DOWNLOAD_ABANDONED = Field(
    "Download run before the branch (Parquet)",
    "button",
    hint="The run as it was before the last 'Resume from here', "
    "with the future that was left behind.",
)
OPEN_RUN = Field(
    "Open a saved run (Parquet)",
    "upload",
    hi=float(MAX_UPLOAD_BYTES),
    hint=f"Replay a saved run (at most {MAX_UPLOAD_BYTES // 1000} kB here; "
    "any size with `trisphere replay FILE`).",
)
SCREENSHOT = Field(
    "Screenshot (PNG)",
    "button",
    hint="A PNG of the 3D view as this page shows it.",
)
RENDER_TIMEOUT_S = 10.0  # a page renders its view in well under a second
MAX_RENDER_PX = 1920  # the longer side of a screenshot (the gate bounds its bytes)
# (label, hotkey, modifier, what it does): the timeline's commands (Ctrl/Cmd+K lists them).
COMMANDS = (
    ("Timeline: back one period", "J", None, "step:-1"),
    ("Timeline: forward one period", "L", None, "step:1"),
    ("Timeline: back one second", "J", "shift", f"step:-{SECOND_STEPS}"),
    ("Timeline: forward one second", "L", "shift", f"step:{SECOND_STEPS}"),
    ("Timeline: play or pause the recording", "K", None, "play"),
    ("Timeline: resume from here", "B", None, "branch"),
    ("Timeline: back to live", "G", None, "live"),
    ("Screenshot of the view (PNG)", "P", None, "screenshot"),
)


class TimelineControls:
    """The "Timeline" folder above the tabs and its hotkeys."""

    def __init__(self, ctx: PanelContext, timeline: Timeline, *, order: float) -> None:
        self.ctx = ctx
        self.timeline = timeline
        self.server: viser.ViserServer = ctx.server
        self._reading = threading.Lock()  # one uploaded run read at a time
        self._rendering: set[int] = set()  # clients whose screenshot is on its way
        self._rendering_lock = threading.Lock()
        api: Any = self.server.gui  # COMMANDS holds viser's hotkey names as plain strings
        snap = ctx.loop.latest
        with api.add_folder("Timeline", order=order):
            clock = snap.clock
            shown = (0.0, max(clock.dt, clock.sim_time), clock.dt)
            self.time = ctx.add(api, TIME, value=clock.sim_time, shown=shown)
            self.steps = ctx.add(api, STEPS)
            self.play = ctx.add(api, PLAY_RECORDING, icon=viser.Icon.PLAYER_PLAY)
            self.speed = ctx.add(api, REPLAY_SPEED)
            self.branch = ctx.add(api, BRANCH, icon=viser.Icon.GIT_BRANCH)
            self.live = ctx.add(api, LIVE, icon=viser.Icon.BROADCAST)
            with api.add_folder("Saved runs and pictures", expand_by_default=False):
                self.download = ctx.add(api, DOWNLOAD_RUN, icon=viser.Icon.DOWNLOAD)
                self.download_abandoned = ctx.add(
                    api, DOWNLOAD_ABANDONED, icon=viser.Icon.DOWNLOAD, disabled=True
                )
                self.upload = ctx.add(api, OPEN_RUN, icon=viser.Icon.UPLOAD, mime_type=".parquet")
                self.screenshot = ctx.add(api, SCREENSHOT, icon=viser.Icon.CAMERA)
        self.commands = {
            action: ctx.add(api, COMMAND, label=label, hotkey=key, modifier=modifier)
            for label, key, modifier, action in COMMANDS
        }
        self._connect()

    # -- wiring ----------------------------------------------------------------------------

    def _connect(self) -> None:
        ctx = self.ctx
        self.time.on_update(
            self._quiet(lambda e: self.timeline.seek(float(ctx.controls.event_value(e))))
        )
        self.steps.on_click(self._quiet(self._step))
        self.play.on_click(self._quiet(lambda e: self.timeline.play()))
        self.speed.on_update(
            self._quiet(lambda e: self.timeline.set_speed(ctx.controls.event_value(e)))
        )
        self.branch.on_click(self._quiet(lambda e: self.timeline.branch()))
        self.live.on_click(self._quiet(lambda e: self.timeline.live()))
        self.download.on_click(self._quiet(self._send_run))
        self.download_abandoned.on_click(self._quiet(self._send_abandoned))
        self.upload.on_upload(self._quiet(self._uploaded))
        self.screenshot.on_click(self._quiet(self._screenshot))
        actions: dict[str, Callable[[Any], str | None]] = {
            "play": lambda e: self.timeline.play(),
            "branch": lambda e: self.timeline.branch(),
            "live": lambda e: self.timeline.live(),
            "screenshot": self._screenshot,
        }
        for action, command in self.commands.items():
            if action.startswith("step:"):
                periods = int(action.split(":")[1])
                command.on_trigger(self._quiet(lambda e, n=periods: self.timeline.step(n)))
            else:
                command.on_trigger(self._quiet(actions[action]))

    def _quiet(self, action: Callable[[Any], str | None]) -> Callable[[Any], None]:
        """A callback that ignores the panel's own writes, tells the page why an action did
        nothing, and never lets an error out of viser's thread pool."""

        def callback(event: Any) -> None:
            if self.ctx.mirroring:
                return
            try:
                problem = action(event)
            except Exception:
                log.exception("timeline action failed")
                problem = "it failed; the lab's log says why"
            client = getattr(event, "client", None)
            if problem and client is not None:
                self.ctx.tell_once(client, "Timeline", problem)

        return callback

    def _step(self, event: Any) -> str | None:
        choice = self.steps.value
        periods = {"-1 s": -SECOND_STEPS, "-1 period": -1, "+1 period": 1, "+1 s": SECOND_STEPS}
        return self.timeline.step(periods.get(choice, 0))

    # -- files -----------------------------------------------------------------------------

    def _send(self, event: Any, filename: str, trace: Any) -> str | None:
        client = getattr(event, "client", None)
        if client is None:
            return None
        return self.ctx.downloads.start(client, filename, lambda: replay.parquet_source(trace))

    def _send_run(self, event: Any) -> str | None:
        """The run shown (a recording, or the live run's kept rows) as Parquet."""
        shown = self.timeline.shown
        if shown is not None:
            trace, run = shown.recording.trace, shown.recording.name
        else:
            spool = self.ctx.loop.spool
            try:
                trace = spool.last(spool.part_rows * spool.state_parts)
            except ValueError as exc:
                return str(exc)
            if not len(trace):
                return "nothing is recorded yet"
            run = f"run {int(trace['run'][-1])}"
        name = run.removesuffix(".parquet").replace(" ", "")
        return self._send(event, f"trisphere_{name}.parquet", trace)

    def _send_abandoned(self, event: Any) -> str | None:
        rec = self.timeline.abandoned
        if rec is None:
            return "no run has been resumed from an earlier moment yet"
        name = rec.name.removesuffix(".parquet").replace(" ", "")
        return self._send(event, f"trisphere_{name}_before_branch.parquet", rec.trace)

    def _uploaded(self, event: Any) -> str | None:
        """A saved run arrived (through the gate, within its size): replay it, or say in one
        notice why not; the lab is untouched by a bad file."""
        client = getattr(event, "client", None)
        uploaded = viser_private.uploaded(event, self.upload)
        if not self._reading.acquire(blocking=False):
            return "another run is being read; upload it again in a moment"
        try:
            trace = replay.read_bytes(replay.safe_name(uploaded.name), uploaded.content)
            loop = self.ctx.loop
            recording = replay.prepare(
                trace,
                replay.safe_name(uploaded.name),
                loop.latest,
                loop.make_simulation,
                loop.make_controller,
            )
        except replay.ReplayError as exc:
            log.warning("refused a saved run: %s", exc)
            if client is not None:
                client.add_notification(
                    "Saved run refused", str(exc), auto_close_seconds=12.0, color="red"
                )
            return None
        finally:
            self._reading.release()
        self.timeline.open(recording)
        return None

    def _screenshot(self, event: Any) -> str | None:
        """A PNG of the page's view (``client.get_render``), sent back to it as a download."""
        client = getattr(event, "client", None)
        if client is None:
            return None
        camera = client.camera
        width, height = int(camera.image_width), int(camera.image_height)
        scale = min(1.0, MAX_RENDER_PX / max(width, height, 1))
        width, height = max(16, round(width * scale)), max(16, round(height * scale))
        # One screenshot per page at a time: each waits for the page on a thread of viser's
        # pool, and a page pressing P 200 times a second must not take the whole pool.
        with self._rendering_lock:
            if client.client_id in self._rendering:
                return "a screenshot of this page is on its way"
            self._rendering.add(client.client_id)
        try:
            expect = self.ctx.expect_render
            if expect is not None and not expect(self.server, client.client_id):
                return "this page cannot send a picture now"
            image = client.get_render(
                height, width, transport_format="jpeg", timeout=RENDER_TIMEOUT_S
            )
        except (TimeoutError, RuntimeError) as exc:
            return f"the page did not send its view ({exc})"
        finally:
            with self._rendering_lock:
                self._rendering.discard(client.client_id)
        data = png_bytes(image)
        return self.ctx.downloads.start(
            client, "trisphere_view.png", lambda: (len(data), iter([data]))
        )

    # -- publishing (panel thread) ---------------------------------------------------------

    def publish(self, live: Snapshot) -> None:
        """Show where the timeline is: the slider over the kept window, its value, and which
        buttons apply."""
        shown = self.timeline.shown
        ctx = self.ctx
        with ctx.mirrored():
            if shown is None:
                spool = ctx.loop.spool
                kept = spool.part_rows * live.clock.dt
                lo, hi = max(live.network.since, live.clock.sim_time - kept), live.clock.sim_time
                value = hi
            else:
                rec = shown.recording
                lo, hi = float(rec.times[0]), float(rec.times[-1])
                row = self.timeline.row()
                value = float(rec.times[row if row is not None else rec.last])
            hi = max(hi, lo + live.clock.dt)
            if (self.time.min, self.time.max) != (round(lo, 2), round(hi, 2)):
                self.time.min, self.time.max = round(lo, 2), round(hi, 2)
            value = round(float(np.clip(value, self.time.min, self.time.max)), 2)
            if self.time.value != value:
                self.time.value = value
            playing = shown is not None and shown.playing
            label = "Pause recording" if playing else "Play recording"
            if self.play.label != label:
                self.play.label = label
                self.play.icon = viser.Icon.PLAYER_PAUSE if playing else viser.Icon.PLAYER_PLAY
            self.branch.disabled = shown is None
            self.live.disabled = shown is None
            self.download_abandoned.disabled = self.timeline.abandoned is None


def png_bytes(image: np.ndarray) -> bytes:
    """An image (H, W, 3 or 4) of uint8 as PNG."""
    import imageio.v3 as iio

    buf = io.BytesIO()
    iio.imwrite(buf, np.ascontiguousarray(image), extension=".png")
    return buf.getvalue()
