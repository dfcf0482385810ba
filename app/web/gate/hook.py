"""The one hook into viser's server: :func:`start_viser` builds a viser server whose websocket
server is made with the gate's handshake checks, response headers, size limit and connection
class, and refuses to return a server the gate is not in front of.
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import threading
import time
import types
from collections.abc import Iterator
from typing import Any

import viser
from websockets.asyncio.server import ServerConnection
from websockets.extensions.permessage_deflate import ServerPerMessageDeflateFactory
from websockets.http11 import Request

from app.deps import viser_private
from app.web import index_page
from app.web.gate.connection import (
    GatedConnection,
)
from app.web.gate.limits import (
    DEFLATE_LEVEL,
    DEFLATE_WINDOW_BITS,
    MAX_FRAME_BYTES,
)
from app.web.gate.policy import Gate

_INSTALL_LOCK = threading.Lock()


@contextlib.contextmanager
def _serving_through(gate: Gate) -> Iterator[None]:
    """While viser starts its server, hand it a ``websockets.serve`` with the gate's hooks."""
    real = viser_private.websockets_module()
    connection_class = type("LabConnection", (GatedConnection,), {"gate": gate})

    def serve(handler: Any, host: Any, port: Any, **kwargs: Any) -> Any:
        viser_static = kwargs.pop("process_request", None)

        def process_request(connection: ServerConnection, request: Request) -> Any:
            refused = gate.check_request(connection, request)
            if refused is not None or viser_static is None:
                return refused
            page = index_page.rewrite(request.path, viser_static(connection, request))
            if getattr(connection, "embed", False):
                page = index_page.embedded(request.path, page, gate.admission.token)
            return page

        kwargs.update(
            process_request=process_request,
            process_response=gate.add_headers,
            max_size=MAX_FRAME_BYTES,
            create_connection=connection_class,
            compression=None,
            extensions=[
                ServerPerMessageDeflateFactory(
                    server_max_window_bits=DEFLATE_WINDOW_BITS,
                    client_max_window_bits=DEFLATE_WINDOW_BITS,
                    compress_settings={"level": DEFLATE_LEVEL, "memLevel": 8},
                )
            ],
        )
        gate.installed = True
        return real.asyncio.server.serve(handler, host, port, **kwargs)

    shim = types.SimpleNamespace(
        asyncio=types.SimpleNamespace(
            server=types.SimpleNamespace(serve=serve, ServerConnection=ServerConnection)
        ),
        exceptions=real.exceptions,
        datastructures=real.datastructures,
    )
    with _INSTALL_LOCK, viser_private.websockets_replaced(shim):
        yield


class _LostWritesFilter(logging.Filter):
    """asyncio logs "socket.send() raised exception." for every write to a connection that is
    already gone (a flooding client cut off while replies to its frames were queued): at most
    one such line a second, with the count of those left out."""

    MESSAGE = "socket.send() raised exception."

    def __init__(self) -> None:
        super().__init__()
        self._last = -math.inf
        self._skipped = 0
        self._lock = threading.Lock()

    def filter(self, record: logging.LogRecord) -> bool:
        if record.getMessage() != self.MESSAGE:
            return True
        now = time.monotonic()
        with self._lock:
            if now - self._last < 1.0:
                self._skipped += 1
                return False
            self._last, skipped, self._skipped = now, self._skipped, 0
        if skipped:
            record.msg = f"{self.MESSAGE} ({skipped} more in the last second left out)"
            record.args = ()
        return True


_ASYNCIO_FILTER = _LostWritesFilter()


def start_viser(gate: Gate, server_class: type[viser.ViserServer], **kwargs: Any) -> Any:
    """Start a viser server (``server_class(**kwargs)``) with the gate in front of it.

    Raises:
        RuntimeError: viser no longer builds its server the way the gate hooks into (a viser
            version other than the pinned one); the server is stopped, never served ungated.
    """
    viser_private.wake_loops_safely()  # the lab's threads queue messages for every page
    viser_private.uploads_per_client()  # two pages uploading at once each read their own file
    asyncio_log = logging.getLogger("asyncio")
    if _ASYNCIO_FILTER not in asyncio_log.filters:
        asyncio_log.addFilter(_ASYNCIO_FILTER)
    # viser prints a banner with its URL, which lacks the token and would only lead to a 403.
    with _serving_through(gate), contextlib.redirect_stdout(io.StringIO()):
        server = server_class(**kwargs)
    if not gate.installed:
        server.stop()
        raise RuntimeError(
            f"viser {viser.__version__} did not start its server through the lab's gate; "
            "the lab needs the pinned viser version"
        )
    return server
