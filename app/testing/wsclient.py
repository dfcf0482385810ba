"""A headless client for viser's websocket protocol: what a browser tab sends and receives.

For tests, benchmarks and load scripts. It speaks the private wire format of the pinned viser
version: server packets are ``[8-byte size][8-byte compressed size][zstd(msgpack({"messages":
[...]}))]``, client messages are plain msgpack. GUI callbacks fire only after the client has
reported its camera, as the page does on connect, so the constructor sends one.
"""

from __future__ import annotations

import os
import socket
import threading
import time
from collections.abc import Callable
from typing import IO
from urllib.parse import urlsplit

import msgspec
import viser
import websockets.sync.client as ws_client
import zstandard

from app.web.gate.limits import UPLOAD_PART_BYTES

SUBPROTOCOL = f"viser-v{viser.__version__}"

TCP_INFO_SIZE = 232
TCP_BYTES_RECEIVED = 128  # offset of tcpi_bytes_received (u64, Linux >= 4.1) in struct tcp_info

CAMERA = {  # the camera message a page sends on connect (its handshake)
    "type": "ViewerCameraMessage",
    "wxyz": (1.0, 0.0, 0.0, 0.0),
    "position": (1.0, 1.0, 1.0),
    "fov": 1.0,
    "near": 0.01,
    "far": 100.0,
    "image_height": 480,
    "image_width": 640,
    "look_at": (0.0, 0.0, 0.0),
    "up_direction": (0.0, 0.0, 1.0),
}


def wait_for(predicate: Callable[[], bool], timeout: float = 5.0, poll: float = 0.02) -> bool:
    """Poll ``predicate`` until it is true or ``timeout`` seconds have passed."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(poll)
    return bool(predicate())


def websocket_url(url: str) -> str:
    """The websocket address of a lab page's URL (``http://host:port/?token=...``)."""
    parts = urlsplit(url)
    if parts.scheme not in ("http", "ws"):
        raise ValueError(f"not a lab URL: {url!r}")
    return f"ws://{parts.netloc}/" + (f"?{parts.query}" if parts.query else "")


class ViserClient:
    """One tab's worth of websocket traffic.

    Args:
        url: the lab's URL as ``Lab.url`` or ``trisphere serve`` gives it (with its token), or
            a bare port on 127.0.0.1 (a client without a token).
        keep: keep every decoded message (tests read them back); otherwise only GUI element
            definitions and GUI value updates are kept (see :meth:`clear`) and the rest, the
            scene and plot traffic, is only counted, so a long run stays small.
        origin: an ``Origin`` header to send, as a page of that origin would (default: none,
            as a script).
        host_header: connect to the URL's address but name this host in the request, as a
            page reaching the lab through a rebound DNS name would.
        headers: more request headers (e.g. a Cookie).
        handshake: send the camera message a page sends on connect (GUI callbacks fire only
            after it).
        decode: decompress and decode what arrives; without it every packet is only counted
            (``received_bytes``), so that ten clients in a benchmark cost the machine little.
    """

    def __init__(
        self,
        url: str | int,
        keep: bool = True,
        *,
        origin: str | None = None,
        host_header: str | None = None,
        headers: dict[str, str] | None = None,
        handshake: bool = True,
        decode: bool = True,
    ) -> None:
        address = websocket_url(url if isinstance(url, str) else f"http://127.0.0.1:{url}")
        sock = None
        if host_header is not None:
            parts = urlsplit(address)
            sock = socket.create_connection((parts.hostname, parts.port or 80), timeout=10)
            address = parts._replace(netloc=host_header).geturl()
        self.ws = ws_client.connect(
            address,
            sock=sock,
            origin=origin,  # type: ignore[arg-type]
            additional_headers=headers,
            subprotocols=[SUBPROTOCOL],  # type: ignore[list-item]
            max_size=None,
            open_timeout=10,
        )
        self.keep = keep
        self.decode = decode
        self.messages: list[dict] = []
        self.gui: dict[str, str] = {}  # label -> uuid
        self.received_messages = 0
        self.received_bytes = 0
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._receive, name="viser-client", daemon=True)
        self._thread.start()
        if handshake:
            self.send(CAMERA)

    def _receive(self) -> None:
        dctx = zstandard.ZstdDecompressor()
        try:
            for packet in self.ws:
                if not isinstance(packet, bytes):
                    continue
                if not self.decode:
                    self.received_bytes += len(packet)
                    continue
                size = int.from_bytes(packet[0:8], "little")
                compressed = int.from_bytes(packet[8:16], "little")
                inner = dctx.decompress(packet[16 : 16 + compressed], max_output_size=size)
                batch = msgspec.msgpack.decode(inner)["messages"]
                with self._lock:
                    self.received_bytes += len(packet)
                    self.received_messages += len(batch)
                    for m in batch:
                        label = m.get("props", {}).get("label") if isinstance(m, dict) else None
                        if label is not None and m.get("type", "").startswith("Gui"):
                            self.gui.setdefault(label, m["uuid"])
                    if self.keep:
                        self.messages.extend(batch)
                    else:
                        self.messages.extend(
                            m for m in batch if m.get("type") == "GuiUpdateMessage"
                        )
        except Exception:  # the connection closed: nothing more to read
            pass

    def send(self, message: dict) -> None:
        self.ws.send(msgspec.msgpack.encode(message))

    def find_gui(self, label: str, timeout: float = 5.0) -> str:
        """uuid of the GUI element with this label."""
        if not wait_for(lambda: label in self.gui, timeout):
            raise LookupError(f"no GUI element {label!r}")
        return self.gui[label]

    def clear(self) -> None:
        """Forget the messages kept so far (GUI element definitions stay known)."""
        with self._lock:
            self.messages.clear()

    def updates_for(self, uuid: str) -> list[dict]:
        """Every update the server sent for one GUI element since the last :meth:`clear`."""
        with self._lock:
            return [
                m["updates"]
                for m in self.messages
                if m.get("type") == "GuiUpdateMessage" and m.get("uuid") == uuid
            ]

    def set_value(self, uuid: str, value: object) -> None:
        """Send a GUI change exactly as the page does when a control moves."""
        self.send({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value}})

    def upload(
        self,
        uuid: str,
        filename: str,
        content: bytes,
        *,
        transfer: str | None = None,
        size: int | None = None,
    ) -> str:
        """Send a file to an upload button exactly as the page does: a start message, then
        parts of UPLOAD_PART_BYTES (``size`` declares another size, as a lying client would).
        Returns the transfer's id."""
        import uuid as uuids

        transfer = transfer or str(uuids.uuid4())
        parts = [
            content[i : i + UPLOAD_PART_BYTES] for i in range(0, len(content), UPLOAD_PART_BYTES)
        ]
        self.send(
            {
                "type": "FileTransferStartUpload",
                "source_component_uuid": uuid,
                "transfer_uuid": transfer,
                "filename": filename,
                "mime_type": "",
                "size_bytes": len(content) if size is None else size,
                "part_count": len(parts),
            }
        )
        for i, part in enumerate(parts):
            self.send(
                {
                    "type": "FileTransferPart",
                    "source_component_uuid": uuid,
                    "transfer_uuid": transfer,
                    "part_index": i,
                    "content": part,
                }
            )
        return transfer

    def wire_bytes(self) -> int:
        """Bytes this connection has received on the wire so far (TCP payload: websocket
        frames as sent, compressed, with their headers), from the kernel's ``tcp_info``."""
        raw = self.ws.socket.getsockopt(socket.IPPROTO_TCP, socket.TCP_INFO, TCP_INFO_SIZE)
        return int.from_bytes(raw[TCP_BYTES_RECEIVED : TCP_BYTES_RECEIVED + 8], "little")

    def cpu_seconds(self) -> float:
        """CPU time used so far by this client's own threads (receiving and decoding), so that
        a benchmark in the same process can leave it out of the server's cost."""
        tick = os.sysconf("SC_CLK_TCK")
        total = 0.0
        for thread in (self._thread, getattr(self.ws, "recv_events_thread", None)):
            if thread is None or thread.native_id is None:
                continue
            try:
                with open(f"/proc/self/task/{thread.native_id}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:  # the thread has ended
                continue
            total += (int(fields[11]) + int(fields[12])) / tick  # utime + stime
        return total

    def close(self) -> None:
        self.ws.close()
        self._thread.join(2.0)

    def __enter__(self) -> ViserClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def frame(message: dict) -> bytes:
    """One message as a client's binary websocket frame. Clients must mask their frames; an
    all-zero mask leaves the payload as it is, so a flood can repeat one frame cheaply."""
    payload = msgspec.msgpack.encode(message)
    n = len(payload)
    if n < 126:
        header = bytes([0x82, 0x80 | n])
    elif n < 65536:
        header = bytes([0x82, 0x80 | 126]) + n.to_bytes(2, "big")
    else:
        header = bytes([0x82, 0x80 | 127]) + n.to_bytes(8, "big")
    return header + b"\0\0\0\0" + payload


class SilentClient:
    """A websocket client that sends but never reads: a tab that has stopped reading, or an
    attacker filling the server's buffers. After the handshake nothing is received, and the
    socket's receive buffer is small, so the server's writes back up at once.

    Args:
        url: the lab's URL (with its token), as for :class:`ViserClient`.
        handshake: send the camera message a page sends on connect.
    """

    def __init__(self, url: str, *, handshake: bool = True, receive_buffer: int = 4096) -> None:
        import base64

        parts = urlsplit(websocket_url(url))
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, receive_buffer)
        self.sock.settimeout(10)
        self.sock.connect((parts.hostname, parts.port or 80))
        key = base64.b64encode(os.urandom(16)).decode()
        target = parts.path + (f"?{parts.query}" if parts.query else "")
        self.sock.sendall(
            (
                f"GET {target} HTTP/1.1\r\nHost: {parts.netloc}\r\nUpgrade: websocket\r\n"
                f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                f"Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: {SUBPROTOCOL}\r\n\r\n"
            ).encode()
        )
        response = b""
        while b"\r\n\r\n" not in response:
            chunk = self.sock.recv(1)
            if not chunk:
                raise ConnectionError("the server closed the connection during the handshake")
            response += chunk
        status = response.split(b"\r\n", 1)[0]
        if b" 101 " not in status:
            raise ConnectionError(f"handshake refused: {status.decode(errors='replace')}")
        if handshake:
            self.send(CAMERA)

    def send(self, message: dict) -> None:
        self.sock.sendall(frame(message))

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> SilentClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


PAGE_BYTES = os.sysconf("SC_PAGE_SIZE")


def rss_mb(pid: int) -> float:
    """Resident memory of a process, MB."""
    with open(f"/proc/{pid}/statm") as f:
        return int(f.read().split()[1]) * PAGE_BYTES / 1e6


class ServedLab:
    """``trisphere serve`` in a process of its own, for scripts that measure the server alone
    (its memory, its log) while clients in this process load it.

    Args:
        args: extra ``trisphere serve`` arguments.
        log: a file that receives the server's stderr (its log).
    """

    def __init__(self, args: tuple[str, ...] = (), log: IO[str] | None = None) -> None:
        import re
        import subprocess
        import sys
        from pathlib import Path

        root = Path(__file__).resolve().parent.parent
        self.process = subprocess.Popen(
            [sys.executable, "-m", "app.cli", "serve", "--port", "0", *args],
            cwd=root,
            stdout=subprocess.PIPE,
            stderr=log if log is not None else subprocess.DEVNULL,
            text=True,
        )
        assert self.process.stdout is not None
        self.url = ""
        while not self.url:
            line = self.process.stdout.readline()
            if not line:
                raise RuntimeError("trisphere serve did not start")
            match = re.search(r"running at (http://\S+)", line)
            self.url = match.group(1) if match else ""
        self.port = int(urlsplit(self.url).port or 80)

    @property
    def pid(self) -> int:
        return self.process.pid

    def rss_mb(self) -> float:
        return rss_mb(self.pid)

    def alive(self) -> bool:
        return self.process.poll() is None

    def stop(self) -> None:
        self.process.terminate()
        try:
            self.process.wait(10)
        except Exception:
            self.process.kill()
            self.process.wait()

    def __enter__(self) -> ServedLab:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
