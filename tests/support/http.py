"""HTTP as the tests speak it to a lab: a GET with exactly the headers given, and a TCP relay
that stands in for ``ssh -L``."""

from __future__ import annotations

import contextlib
import http.client
import socket
import threading
from typing import Any


def get(lab: Any, path: str, headers: dict[str, str] | None = None) -> http.client.HTTPResponse:
    """A plain HTTP GET to the lab with exactly these headers (Host defaults to the lab's)."""
    conn = http.client.HTTPConnection("127.0.0.1", lab.port, timeout=10)
    headers = {"Host": f"127.0.0.1:{lab.port}", **(headers or {})}
    conn.putrequest("GET", path, skip_host=True, skip_accept_encoding=True)
    for name, value in headers.items():
        conn.putheader(name, value)
    conn.endheaders()
    response = conn.getresponse()
    response.body = response.read()  # type: ignore[attr-defined]
    conn.close()
    return response


@contextlib.contextmanager
def tunnel(port: int):
    """A TCP relay from a free local port to ``port``, as ``ssh -L`` is one; yields its port."""
    listener = socket.create_server(("127.0.0.1", 0))
    stop = threading.Event()

    def pump(a: socket.socket, b: socket.socket) -> None:
        with contextlib.suppress(OSError):
            while data := a.recv(65536):
                b.sendall(data)
        for s in (a, b):
            with contextlib.suppress(OSError):
                s.shutdown(socket.SHUT_RDWR)

    def accept() -> None:
        listener.settimeout(0.2)
        while not stop.is_set():
            try:
                near, _ = listener.accept()
            except TimeoutError:
                continue
            far = socket.create_connection(("127.0.0.1", port))
            for a, b in ((near, far), (far, near)):
                threading.Thread(target=pump, args=(a, b), daemon=True).start()

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    try:
        yield listener.getsockname()[1]
    finally:
        stop.set()
        thread.join()
        listener.close()
