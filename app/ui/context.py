"""What a panel of the page sees: the controls a page may change, and a context to build on.

:class:`ControlRegistry` holds what every control accepts from a page, the values pages sent
and the scene gestures offered; it exists before the server, so the gate is built with its
checks (``check_update``, ``check_upload``, ``check_gesture``). :class:`PanelContext` is what a
panel is given: the server to add controls to, the loop to send requests to, the scene, the
downloads, the registry, and the few helpers every panel uses (``forward``, ``submit``,
``show``, ``mirrored``, ``tell_once``), and the builders of its widgets (``add``, ``control``:
one declaration of ``app.sim.controls`` makes the handle and the gate's check). Panels import
this module, never :mod:`app.ui.gui`.
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Protocol, runtime_checkable

import viser

from app.deps import viser_private
from app.sim.controls import (
    DECLS,
    Control,
    ControlSpec,
    Field,
    check_upload,
    check_value,
    sanitize,
)
from app.sim.presets import PRESETS
from app.sim.requests import InvalidRequest, LoadNetwork, Request
from app.ui import widgets
from app.ui.downloads import Downloads

log = logging.getLogger(__name__)

_UNSENT = object()  # no page has sent a value for this control
# Handles whose value is an event, not a setting (viser re-sends them on every press).
BUTTONS = (viser.GuiButtonHandle, viser.GuiUploadButtonHandle, viser.GuiButtonGroupHandle)
NOTICE_INTERVAL_S = 5.0  # at most one "not started" notice per page in this time


class ControlRegistry:
    """What each control accepts from a page, what pages sent and what the lab applied, and
    the scene gestures the lab offers. The gate asks it about every message a page sends."""

    def __init__(self) -> None:
        self._accepted: dict[str, Any] = {}  # last value applied, by control uuid
        self._sent: dict[str, Any] = {}  # last value a page sent, by control uuid (event loop)
        # uuid -> (handle, what it takes, its declaration)
        self._specs: dict[str, tuple[Any, ControlSpec, Field]] = {}
        # Scene gestures the page may make, by (gesture, owner): node names (copy on write).
        self._gestures: dict[tuple[str, str], frozenset[str]] = {}

    def declare(self, handle: Any, field: Field, choices: Sequence[str] = ()) -> None:
        """Register what a control accepts from a page (see :meth:`check_update`): its
        field's spec, with the label the handle has and ``choices``, the options it offers
        (``app.ui.widgets.build`` calls this for every handle it builds). A control without a
        declaration cannot be changed from a page at all."""
        self._specs[viser_private.handle_uuid(handle)] = (
            handle,
            field.spec(handle.label, choices),
            field,
        )

    def respec(self, handle: Any, choices: Sequence[str] | None = None) -> None:
        """Register a declared control again, with the label it has now and, for a field of
        run-time choices, the ``choices`` it offers now."""
        uuid = viser_private.handle_uuid(handle)
        _, spec, field = self._specs[uuid]
        if choices is not None and not field.offered:
            raise ValueError(f"{field.label}: its choices are declared, not offered")
        now = spec.choices if choices is None else choices
        self._specs[uuid] = (handle, field.spec(handle.label, now), field)

    def declared(self) -> Iterator[tuple[Any, Field, ControlSpec]]:
        """Every control a page can change: its handle, its field and what it accepts."""
        for handle, spec, field in list(self._specs.values()):
            yield handle, field, spec

    def accepted(self, handle: Any, value: Any) -> None:
        """Record ``value`` as the last one the lab applied to a control: a refused value
        from a page is put back to it (see :meth:`forward`)."""
        self._accepted[viser_private.handle_uuid(handle)] = value

    def last_accepted(self, handle: Any) -> Any:
        """The value the lab last applied to a control (its own value if none was recorded)."""
        return self._accepted.get(viser_private.handle_uuid(handle), handle.value)

    def forget(self, handle: Any) -> None:
        """A control that is removed takes nothing from a page any more."""
        self._specs.pop(viser_private.handle_uuid(handle), None)
        self._accepted.pop(viser_private.handle_uuid(handle), None)
        self._sent.pop(viser_private.handle_uuid(handle), None)

    def event_value(self, event: Any) -> Any:
        """The value a GUI change carries.

        viser 1.1.1's ``GuiEvent`` names the control, not the value, and runs the callback on
        its thread pool some time after the page's value was applied; by then the panel
        thread may have written the loop's own (older) value into the handle. A page's change
        therefore carries the value that page sent (recorded by :meth:`check_update` on the
        event loop, in the order the pages sent them); a change made from Python carries the
        handle's value, which this very thread has just set.
        """
        target = event.target
        if getattr(event, "client", None) is not None:
            sent = self._sent.get(viser_private.handle_uuid(target), _UNSENT)
            if sent is not _UNSENT:
                return sent
        return target.value

    def check_update(self, uuid: str, value: Any) -> Any:
        """The value a page may set on a control, checked before viser applies it or shows it
        to any other tab (the gate calls this for every GUI update a client sends).

        Raises:
            InvalidRequest: no such control, it is disabled, or the value is not acceptable.
        """
        spec = self._enabled(uuid)
        checked = check_value(spec, value)
        self._sent[uuid] = checked
        return checked

    def check_upload(self, uuid: str, size_bytes: int) -> int:
        """The size of a file a page may send to an upload control (the gate calls this for
        every upload a client begins).

        Raises:
            InvalidRequest: no such control, it is disabled, it takes no file, or the file is
                too large for it.
        """
        return check_upload(self._enabled(uuid), size_bytes)

    def _enabled(self, uuid: str) -> ControlSpec:
        """The spec of an enabled control, or InvalidRequest naming what is wrong."""
        entry = self._specs.get(uuid)
        if entry is None:
            raise InvalidRequest(f"no control {uuid!r:.40}")
        handle, spec, _ = entry
        if handle.disabled:
            raise InvalidRequest(f"{spec.label}: disabled")
        return spec

    def offer(self, gesture: str, owner: str, names: Sequence[str]) -> None:
        """The scene nodes ``owner`` takes ``gesture`` ("drag", "click", "gizmo") on from a
        page, replacing those it offered before (see :meth:`check_gesture`)."""
        gestures = dict(self._gestures)
        gestures[(gesture, owner)] = frozenset(names)
        self._gestures = gestures

    def check_gesture(self, gesture: str, name: str) -> bool:
        """Whether a page may make ``gesture`` on the scene node ``name`` (the gate asks)."""
        return any(g == gesture and name in names for (g, _), names in self._gestures.items())


class PanelContext:
    """What every panel is built with and works through (see the module's docstring).

    Args:
        server: the viser server the panels add their controls to.
        loop: the simulation loop (``app.sim.loop.SimulationLoop``) requests go to.
        scene: the scene publisher (``app.scene.publisher.ScenePublisher``).
        controls: the registry the gate checks pages' values against.
        arenas, wheel_models, mechanics: the choices this lab offers.
        expect_render: lets one render of a page's view through the gate
            (``app.web.gate.policy.Gate.expect_render``); None when no gate is in front.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        loop: Any,
        scene: Any,
        controls: ControlRegistry,
        *,
        arenas: Sequence[str],
        wheel_models: Sequence[str],
        mechanics: Sequence[str] = ("lab",),
        expect_render: Callable[[viser.ViserServer, int], bool] | None = None,
    ) -> None:
        self.server = server
        self.expect_render = expect_render
        self.loop = loop
        self.scene = scene
        self.controls = controls
        self.arenas = tuple(arenas)
        self.wheel_models = tuple(wheel_models)
        self.mechanics = tuple(mechanics)
        self.downloads = Downloads()
        self._local = threading.local()
        self._forwarding = threading.RLock()  # page values reach the loop in the order read
        self._told: dict[int, float] = {}  # client id -> when it was last notified

    def add(self, api: Any, field: Field, **kw: Any) -> Any:
        """The handle of ``field``, built in ``api``'s current container and declared to the
        gate (``app.ui.widgets.build``; ``kw``: its arguments)."""
        return widgets.build(api, field, self.controls, **kw)

    def control(self, api: Any, name: Control, **kw: Any) -> Any:
        """The handle of a control of one field (``app.sim.controls.DECLS[name]``), built as
        :meth:`add` builds it, whose changes go to the loop through :meth:`forward`."""
        (field,) = DECLS[name].fields
        handle = self.add(api, field, **kw)
        handle.on_update(self.forward(name))
        return handle

    def current(self, handle: Any) -> Any:
        """A control's value as the callback running in this thread sees it: the event's value
        for the control that changed (:meth:`event_value`), the handle's for the others."""
        event = getattr(self._local, "event", None)
        if event is not None and event.target is handle:
            return self.controls.event_value(event)
        return handle.value

    @property
    def mirroring(self) -> bool:
        """Whether this thread is showing the loop's own values (see :meth:`mirrored`)."""
        return bool(getattr(self._local, "mirroring", False))

    @contextlib.contextmanager
    def mirrored(self) -> Iterator[None]:
        """Set controls to values the loop already has: their callbacks request nothing."""
        before = self.mirroring
        self._local.mirroring = True
        try:
            yield
        finally:
            self._local.mirroring = before

    def forward(
        self, control: Control, value: Callable[[], Any] | None = None
    ) -> Callable[[Any], None]:
        """A callback that validates the control's value and queues it for the loop.

        ``value``: what to request (read with :meth:`current`); by default the event's value
        (:meth:`event_value`). Callbacks run at once on viser's threads, so reading the value
        and queuing it happen under one lock: the value read last is the one queued last, and
        the page's last choice is the one the lab ends on.

        A refused value is put back to the last accepted one and a clamped value is shown
        clamped, so that no page keeps displaying a value the lab did not apply.
        """

        def callback(event: Any) -> None:
            if getattr(self._local, "mirroring", False):
                return  # the publisher showing the loop's own value; nothing to request
            target = getattr(event, "target", None)
            with self._forwarding:
                self._local.event = event
                try:
                    wanted = value() if value is not None else self.controls.event_value(event)
                finally:
                    self._local.event = None
                request = self.submit(control, wanted, client=getattr(event, "client", None))
            if target is None or isinstance(target, BUTTONS):
                return
            if request is None:
                self.show(target, self.controls.last_accepted(target))
                return
            mine = self.controls.event_value(event)
            shown = getattr(request, "value", getattr(request, "speed", None))
            if isinstance(shown, float) and shown != mine:
                self.show(target, shown)
                mine = shown
            self.controls.accepted(target, mine)

        return callback

    def show(self, handle: Any, value: Any) -> None:
        """Set a control's value without requesting anything from the loop."""
        with self.mirrored():
            handle.value = value

    def submit(
        self, control: Control, value: Any, client: viser.ClientHandle | None = None
    ) -> Request | None:
        """Validate a GUI value and queue it; refusals are logged and shown to the sender.

        Returns the queued request, or None if the value was refused.
        """
        view = self.loop.latest.network.view
        try:
            request = sanitize(
                control,
                value,
                arenas=self.arenas,
                wheel_models=self.wheel_models,
                mechanics=self.mechanics,
                presets=tuple(PRESETS),
                neurons=view.names,
                synapses={(s.source, s.target) for s in view.synapses},
            )
        except InvalidRequest as exc:
            log.warning("refused GUI value: %s", exc)
            if client is not None:
                client.add_notification(
                    "Value refused", str(exc), auto_close_seconds=5.0, color="red"
                )
            return None
        self.loop.submit(request)
        return request

    def queue_network(self, controller: Any, source: str) -> None:
        """Run a network read from a file (validated already) from the next period on."""
        self.loop.submit(LoadNetwork(controller, source))

    def tell_once(self, client: viser.ClientHandle, title: str, body: str) -> None:
        """A notification to one page, at most one per NOTICE_INTERVAL_S (a page pressing a
        button 200 times a second must not queue 200 notifications)."""
        now = time.monotonic()
        last = self._told.get(client.client_id, -math.inf)
        if now - last < NOTICE_INTERVAL_S:
            return
        self._told[client.client_id] = now
        while len(self._told) > 64:  # forget the oldest pages
            self._told.pop(next(iter(self._told)))
        client.add_notification(title, body, auto_close_seconds=5.0, color="yellow")


@runtime_checkable
class Panel(Protocol):
    """A folder or panel of the page (``app.ui.control_folders``, ``app.ui.network_editor``,
    ``app.ui.timeline_panel``, ...): it builds its controls, turns their changes into
    requests through the GUI's ``forward``/``submit``, and shows a snapshot of the loop in
    ``publish``."""

    def publish(self, snap: Any) -> None:
        """Show ``snap`` (an ``app.sim.state.Snapshot``) in the panel's controls; on the panel
        thread only."""
