"""The second robot in the page (see ``app.sim.compare``): a translucent ghost with its own trail
in the scene, dashed lines in the plots, a line in the status, and the "Compare side by side"
controls that choose it.

The ghost is drawn from the snapshots' :class:`app.sim.compare.CompareView`, with the geoms of its
own model (merged per body by mjviser's converter), one batched mesh per distinct body shape.
It shows the live run only: while the timeline shows a recorded row, the ghost, its trail and
its plot lines are hidden (the comparison pauses with the live run).
"""

from __future__ import annotations

import logging
import threading
from typing import Any

import numpy as np
import viser

import neuro
from app.deps import viser_private
from app.sim import controls as decl
from app.sim.controls import MAX_NETWORK_BYTES, Field
from app.sim.requests import COMPARE_OFF, COMPARE_SAME
from app.ui.context import PanelContext
from app.ui.network_editor import read_network_upload

log = logging.getLogger(__name__)

DASH = (6.0, 4.0)  # px on, px off: the second robot's plot lines
SECOND = " (2nd)"  # legend suffix of the second robot's lines
FILE_PREFIX = "network file: "
# "Compare with" labels -> the kind sent to the loop (a file's label is added when one is read).
CHOICES = {"off": COMPARE_OFF, **{label: kind for kind, label in neuro.KINDS.items()}}
NETWORK_UPLOAD = Field(
    "Its network file (TOML)",
    "upload",
    hi=float(MAX_NETWORK_BYTES),
    hint="Run the second robot with a network file (the Network tab's download).",
)
TRACES_DOWNLOAD = Field(
    "Download its traces (CSV)",
    "button",
    hint="The second robot's rows, numbered with the first robot's runs.",
)


def dashed(series: dict[str, Any]) -> dict[str, Any]:
    """The second robot's line of a plot series: the same colour, dashed."""
    return {**series, "label": f"{series.get('label', '')}{SECOND}", "dash": DASH}


class CompareControls:
    """The "Compare side by side" folder: what the second robot is, its network file and the
    download of its traces; and its dashed lines in the plots."""

    def __init__(self, ctx: PanelContext, *, order: float) -> None:
        self.ctx = ctx
        self.loop = ctx.loop
        api = ctx.server.gui
        self._reading = threading.Lock()
        self._file: tuple[str, Any] | None = None  # (name, controller) of the last file read
        self._mirrored: Any = object()  # the settings.compare shown last
        self._plot: tuple[np.ndarray, float, frozenset[str]] | None = None
        self._lines: dict[str, tuple[str, ...]] = {}  # plot uuid -> names drawn dashed
        spec = self.loop.latest.settings.compare
        if spec is not None and spec.controller == "file":
            self._file = (spec.source, spec.network)
        with api.add_folder("Compare side by side", order=order, expand_by_default=False):
            self.what = ctx.add(api, decl.COMPARE_WHAT, choices=self._choices())
            self.wheels = ctx.add(
                api,
                decl.COMPARE_WHEELS,
                choices=(COMPARE_SAME, *ctx.wheel_models),
                value=COMPARE_SAME,
            )
            self.mechanics = ctx.add(
                api,
                decl.COMPARE_MECHANICS,
                choices=(COMPARE_SAME, *ctx.mechanics),
                value=COMPARE_SAME,
            )
            self.upload = ctx.add(api, NETWORK_UPLOAD, icon=viser.Icon.UPLOAD, mime_type=".toml")
            self.download = ctx.add(api, TRACES_DOWNLOAD, icon=viser.Icon.DOWNLOAD)
        self._connect()

    def _choices(self) -> tuple[str, ...]:
        extra = (f"{FILE_PREFIX}{self._file[0]}",) if self._file is not None else ()
        return (*CHOICES, *extra)

    def _connect(self) -> None:
        ctx = self.ctx
        for handle in (self.what, self.wheels, self.mechanics):
            ctx.controls.accepted(handle, handle.value)
            handle.on_update(ctx.forward("compare", self.value))
        self.upload.on_upload(self._uploaded)
        self.download.on_click(self._send_csv)

    def value(self) -> tuple[Any, ...]:
        """What the controls ask for, as ``controls.sanitize("compare", ...)`` takes it."""
        now = self.ctx.current  # the changed control's value is its event's
        label, wheels, mechanics = now(self.what), now(self.wheels), now(self.mechanics)
        if label.startswith(FILE_PREFIX) and self._file is not None:
            name, controller = self._file
            return ("file", wheels, mechanics, controller, name)
        kind = CHOICES.get(label, label)
        return (kind, wheels, mechanics, None, "")

    def _uploaded(self, event: Any) -> None:
        """A network file for the second robot: read (one at a time), offered and chosen."""
        client = getattr(event, "client", None)
        uploaded = viser_private.uploaded(event, self.upload)
        controller = read_network_upload(
            self.ctx, client, uploaded, self._reading, " for the second robot"
        )
        if controller is None:
            return
        self._file = (uploaded.name, controller)
        choices = self._choices()
        self.ctx.controls.respec(self.what, choices)
        with self.ctx.mirrored():
            self.what.options = choices
            self.what.value = choices[-1]
        self.ctx.controls.accepted(self.what, self.what.value)
        self.ctx.submit("compare", self.value(), client=client)

    def _send_csv(self, event: Any) -> None:
        client = getattr(event, "client", None)
        targets = [client] if client is not None else list(self.ctx.server.get_clients().values())
        for target in targets:
            refused = self.ctx.downloads.start(
                target, "trisphere_second_robot.csv", self.loop.compare.spool.stream_csv
            )
            if refused is not None:
                self.ctx.tell_once(target, "Download not started", refused)

    # -- publishing (panel thread) ---------------------------------------------------------

    def publish(self, snap: Any) -> None:
        """Show the second robot the loop runs (a command line, a failed build turning it
        off), written only when that changed."""
        spec = snap.settings.compare
        if spec == self._mirrored:
            return
        self._mirrored = spec
        if spec is not None and spec.controller == "file":
            self._file = (spec.source, spec.network)
        label = "off"
        if spec is not None:
            label = (
                f"{FILE_PREFIX}{spec.source}"
                if spec.controller == "file"
                else neuro.KINDS.get(spec.controller or "", "off")
            )
        choices = self._choices()
        self.ctx.controls.respec(self.what, choices)
        with self.ctx.mirrored():
            if tuple(self.what.options) != choices:
                self.what.options = choices
            self.what.value = label
            self.wheels.value = (spec.wheels if spec else None) or COMPARE_SAME
            self.mechanics.value = (spec.mechanics if spec else None) or COMPARE_SAME
        for handle in (self.what, self.wheels, self.mechanics):
            self.ctx.controls.accepted(handle, handle.value)

    def plot_key(self, live: bool) -> Any:
        """Read the second robot's plot rows for this push (none unless the page shows the
        live run); returns what changes whenever they do."""
        view = self.loop.latest.compare if live else None
        if view is None:
            self._plot = None
            return None
        count, rows = self.loop.compare.window.arrays()
        self._plot = (rows, view.sim_time, view.columns)
        return (view.generation, count)

    def extend(
        self, handle: Any, names: tuple[str, ...], arrays: tuple[np.ndarray, ...], dt: float
    ):
        """A plot's arrays with the second robot's dashed lines added (and its series changed
        when those lines changed)."""
        from app.ui.plots import plot_data

        plot = self._plot
        wanted = () if plot is None else tuple(n for n in names if n in plot[2])
        uuid = viser_private.handle_uuid(handle)
        if self._lines.get(uuid, ()) != wanted:
            base = tuple(handle.series)[: 1 + len(names)]
            by_name = {s.get("label"): s for s in base[1:]}
            extra = tuple(dashed(by_name.get(n, {"label": n})) for n in wanted)
            handle.series = (*base, *extra)
            self._lines[uuid] = wanted
        if not wanted or plot is None:
            return arrays
        rows, t, _ = plot
        second = plot_data(rows, self.loop.compare.window.columns, wanted, t, dt=dt)
        return (*arrays, *second[1:])
