"""Every private part of viser 1.1.1 the lab uses, in one place.

viser 1.1.1 has no public way to name a GUI handle on the wire (its uuid), to queue a message
for one client, to send a plot's arrays as float32, to stream a download part by part, or to
build its websocket server through a wrapper (the gate); and its message buffers wake their
event loop unsafely from other threads (:func:`wake_loops_safely`). Each of those is one
function here, so that a viser upgrade changes this module only;
``tests/lab/test_dependency_adapters.py`` checks every attribute named here against the installed
viser and names the one that moved.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import threading
from collections.abc import Iterator
from typing import Any

import viser
import viser.infra._async_message_buffer as _buffers
import viser.infra._infra as _infra
from viser import _messages

PINNED_VERSION = "1.1.1"

# viser's message classes the lab builds or parses (the wire format of the pinned version).
CameraMessage = _messages.ViewerCameraMessage
GuiUpdateMessage = _messages.GuiUpdateMessage
UploadStartMessage = _messages.FileTransferStartUpload
DownloadStartMessage = _messages.FileTransferStartDownload
FilePartMessage = _messages.FileTransferPart

# (owner, attribute) for every private attribute below, for the test to check.
HANDLE_STATE_FIELDS = ("uuid", "removed", "props", "gui_api")
GUI_API_ATTRIBUTES = ("_websock_interface",)
CLIENT_ATTRIBUTES = ("_websock_connection",)
SERVER_ATTRIBUTES = ("_websock_server", "_share_tunnel")
WEBSOCK_SERVER_ATTRIBUTES = ("_live_connections",)
INFRA_ATTRIBUTES = ("websockets",)
BUFFER_FIELDS = ("event_loop", "message_event", "flush_event", "buffer_lock", "message_from_id")


def handle_uuid(handle: Any) -> str:
    """The id viser gives a GUI handle on the wire (the page's element id and the ``uuid`` of
    its ``GuiUpdateMessage``)."""
    return str(handle._impl.uuid)


def queue_plot_data(handle: Any, kept: tuple[Any, ...], wire: tuple[Any, ...]) -> None:
    """Set a uPlot handle's data to ``kept`` (what ``handle.data`` reads back) and send ``wire``
    to the pages instead (the setter would send ``kept``); nothing once the handle is removed."""
    impl = handle._impl
    if impl.removed:
        return
    impl.props.data = kept
    impl.gui_api._websock_interface.queue_message(GuiUpdateMessage(impl.uuid, {"data": wire}))


def client_connection(client: viser.ClientHandle) -> Any:
    """A client's websocket connection: ``queue_message`` and ``get_message_buffer``."""
    return client._websock_connection


def live_connection(server: viser.ViserServer, client_id: int) -> Any | None:
    """A connected client's websocket connection (the gate's ``GatedConnection``), else None."""
    connections = getattr(getattr(server, "_websock_server", None), "_live_connections", {})
    return connections.get(client_id)


def websock_server(server: viser.ViserServer) -> Any:
    """viser's websocket server object (``queue_message`` broadcasts to every page)."""
    return server._websock_server


def share_tunnel(server: viser.ViserServer) -> Any:
    """The public share tunnel viser opened for ``server``, or None."""
    return server._share_tunnel


def serving_source() -> str:
    """The source of viser's server module (the gate checks it still calls ``serve``)."""
    import inspect

    return inspect.getsource(_infra)


def websockets_module() -> Any:
    """The ``websockets`` module viser's server module builds its server with."""
    return _infra.websockets  # type: ignore[attr-defined]  # imported there, not exported


@contextlib.contextmanager
def websockets_replaced(shim: Any) -> Iterator[None]:
    """While inside, viser's server module builds its server with ``shim`` as ``websockets``."""
    real = websockets_module()
    setattr(_infra, "websockets", shim)  # noqa: B010
    try:
        yield
    finally:
        setattr(_infra, "websockets", real)  # noqa: B010


# -- waking the event loop from other threads ---------------------------------------------------


class LoopEvent(asyncio.Event):
    """An ``asyncio.Event`` that may be set from any thread.

    ``asyncio.Event.set`` walks the event's waiters and resolves their futures; both belong to
    the event loop's thread. viser 1.1.1's ``AsyncMessageBuffer.push`` calls
    ``message_event.set()`` in whichever thread queued the message (the scene thread, the
    panel thread, a GUI callback), while the loop thread adds and removes waiters: the walk
    then fails with "deque mutated during iteration" and the scene update that queued the
    message is lost. Set from another thread, this event hands the set to its loop
    (``call_soon_threadsafe``), as viser already does for the wake-up that follows.
    """

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        super().__init__()
        self._owner = loop

    def set(self) -> None:
        try:
            running = asyncio.get_running_loop()
        except RuntimeError:
            running = None
        if running is self._owner:
            super().set()
            return
        # A closed loop (a write after stop) has nothing waiting any more.
        with contextlib.suppress(RuntimeError):
            self._owner.call_soon_threadsafe(functools.partial(asyncio.Event.set, self))


_WAKE_LOCK = threading.Lock()


def wake_loops_safely() -> None:
    """Give every message buffer viser creates from now on :class:`LoopEvent` events (once per
    process; buffers are created before anything waits on them, so the swap is safe)."""
    cls = _buffers.AsyncMessageBuffer
    with _WAKE_LOCK:
        if getattr(cls, "_trisphere_loop_events", False):
            return
        original = cls.__init__

        @functools.wraps(original)
        def __init__(self: Any, *args: Any, **kwargs: Any) -> None:
            original(self, *args, **kwargs)
            self.message_event = LoopEvent(self.event_loop)
            self.flush_event = LoopEvent(self.event_loop)

        cls.__init__ = __init__  # type: ignore[method-assign]
        cls._trisphere_loop_events = True  # type: ignore[attr-defined]


GUI_API_UPLOAD_ATTRIBUTES = ("_finish_file_upload", "_current_file_upload_states")
_UPLOADS_LOCK = threading.Lock()
# (upload button uuid, client id) -> the file that client sent last, until its callback reads
# it. At most one file of each button per page (each within the button's size).
_uploads: dict[tuple[str, int], Any] = {}


def uploads_per_client() -> None:
    """Keep each page's upload its own (once per process). viser 1.1.1 puts every finished
    upload into the button's one shared ``value`` and then runs the callbacks on its thread
    pool, so two pages uploading at once can each read the other's file. Here the file is
    also kept per (button, client), before any callback is started; :func:`uploaded` reads it."""
    from viser import _gui_api

    cls = _gui_api.GuiApi
    with _UPLOADS_LOCK:
        if getattr(cls, "_trisphere_uploads", False):
            return
        original = cls._finish_file_upload

        @functools.wraps(original)
        def _finish_file_upload(
            self: Any, client_id: Any, transfer_uuid: str, source_component_uuid: Any
        ) -> None:
            state = self._current_file_upload_states.get(transfer_uuid)
            key = (str(source_component_uuid), int(client_id))
            if state is not None and source_component_uuid is not None:
                parts = state["parts"]
                content = b"".join(parts.get(i, b"") for i in range(state["part_count"]))
                if len(content) == state["total_bytes"]:  # else viser drops it too
                    with _UPLOADS_LOCK:
                        _uploads[key] = viser.UploadedFile(state["filename"], content)
            original(self, client_id, transfer_uuid, source_component_uuid)

        cls._finish_file_upload = _finish_file_upload  # type: ignore[method-assign]
        cls._trisphere_uploads = True  # type: ignore[attr-defined]


def uploaded(event: Any, handle: Any) -> Any:
    """The file the page of ``event`` (``handle``'s ``on_upload`` event) sent, whatever another
    page sent since (:func:`uploads_per_client`); the handle's value where the event names no
    client."""
    client_id = getattr(event, "client_id", None)
    if client_id is not None:
        with _UPLOADS_LOCK:
            file = _uploads.pop((handle_uuid(handle), int(client_id)), None)
        if file is not None:
            return file
    return handle.value


STOP_LINE = "[bold](viser)[/bold] Server stopped"
"""The line viser's server thread prints (``rich.print``) when a server stops, whatever its
``verbose``: in a notebook it lands in whichever cell runs at that moment."""


def quiet_stop_line() -> None:
    """Leave out :data:`STOP_LINE` (the lab turns viser's other lines off with
    ``verbose=False``). viser imports ``rich`` inside its server function, so the filter sits on
    ``rich.print`` itself and passes every other call through unchanged."""
    import rich

    real = rich.print
    if getattr(real, "trisphere_quiet", False):
        return

    def print_(*objects: Any, **kwargs: Any) -> None:
        if len(objects) == 1 and objects[0] == STOP_LINE:
            return
        real(*objects, **kwargs)

    print_.trisphere_quiet = True  # type: ignore[attr-defined]
    rich.print = print_
