"""One page's websocket behind the gate: its per-client state (rates, upload, handshake) and the
connection class that cuts a client that floods, stalls or never finishes its handshake, and
passes every message it receives through the gate's filter.
"""

from __future__ import annotations

import asyncio
import time
from dataclasses import dataclass, field
from typing import Any, Protocol

from websockets.asyncio.server import ServerConnection
from websockets.frames import Frame

from app.web.gate.limits import (
    BURST,
    BYTE_BURST,
    FIRST_BURST,
    HANDSHAKE_TIMEOUT_S,
    MAX_BYTES_PER_S,
    MAX_FRAMES_PER_S,
    MAX_MESSAGE_BYTES,
    RATE_PER_S,
    STALLED_S,
    UPLOAD_BURST,
    UPLOAD_PART_BYTES,
    UPLOADS_PER_MINUTE,
    WATCH_INTERVAL_S,
)


class _Bucket:
    """A token bucket: ``rate`` tokens a second, at most ``burst`` saved up (used on the event
    loop only)."""

    def __init__(self, rate: float, burst: float, start: float | None = None) -> None:
        self.rate, self.burst = rate, burst
        self.tokens = burst if start is None else start
        self.refilled = time.monotonic()

    def take(self, now: float, amount: float = 1.0) -> bool:
        self.tokens = min(self.burst, self.tokens + (now - self.refilled) * self.rate)
        self.refilled = now
        if self.tokens < amount:
            return False
        self.tokens -= amount
        return True


@dataclass
class Upload:
    """A file a client is sending: what it declared and which parts have passed."""

    component: str
    transfer: str
    size: int
    parts: int
    passed: set[int] = field(default_factory=set)

    def part_size(self, index: int) -> int:
        """The exact size of part ``index`` of a file of :attr:`size` bytes."""
        if index < self.parts - 1:
            return UPLOAD_PART_BYTES
        return self.size - UPLOAD_PART_BYTES * (self.parts - 1)


@dataclass
class Session:
    """What the gate knows of one websocket client."""

    number: int
    rate: _Bucket = field(default_factory=lambda: _Bucket(RATE_PER_S, BURST, FIRST_BURST))
    started: float = field(default_factory=time.monotonic)
    frames: int = 0  # frames received in the current second
    frames_since: float = field(default_factory=time.monotonic)
    received: _Bucket = field(
        default_factory=lambda: _Bucket(MAX_BYTES_PER_S, BYTE_BURST, MAX_BYTES_PER_S)
    )  # bytes
    inflated: _Bucket = field(
        default_factory=lambda: _Bucket(MAX_BYTES_PER_S, BYTE_BURST, MAX_BYTES_PER_S)
    )  # bytes of frames after decompression: a small compressed frame may inflate a lot
    uploads: _Bucket = field(
        default_factory=lambda: _Bucket(UPLOADS_PER_MINUTE / 60.0, UPLOAD_BURST)
    )
    upload: Upload | None = None  # the transfer in progress
    too_big: bool = False  # sent a message above MAX_MESSAGE_BYTES that is not an upload part
    handshake_done: bool = False  # the first valid camera message has arrived
    renders: int = 0  # render responses the lab asked this client for (Gate.expect_render)
    renders_until: float = 0.0  # ... that may arrive until then
    dropped: int = 0  # since the last log line
    rate_dropped: int = 0  # since the last log line, for the rate alone
    reason: str = ""
    logged: float = 0.0
    cut_off: bool = False  # disconnected for flooding: the rest of its frames are ignored


class GateLike(Protocol):
    """What a connection asks of its gate (``app.web.gate.policy.Gate``)."""

    def filter(self, session: Session | None, raw: object) -> bytes | None: ...

    def release(self, connection: ServerConnection) -> None: ...

    def warn(self, message: str, *args: Any) -> None: ...


class GatedConnection(ServerConnection):
    """A websocket connection whose every received message passes its gate's ``filter``."""

    gate: GateLike  # set on the subclass made for each gate (see app.web.gate.hook)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.session: Session | None = None
        self.embed = False  # answering an embed ticket (Admission.embed_ticket)
        self._watchdog: asyncio.Task[None] | None = None

    def admit(self, session: Session) -> None:
        """Become a served websocket (called on the event loop during the handshake)."""
        self.session = session
        self._watchdog = asyncio.get_running_loop().create_task(self._watch())

    def _cut(self, why: str) -> None:
        if self.session is not None and not self.session.cut_off:
            self.session.cut_off = True
            self.gate.warn("client %d: disconnected: %s", self.session.number, why)
        if not self.transport.is_closing():
            # No closing handshake: the client would keep the connection (and whatever it
            # is doing) alive for the close timeout.
            self.transport.abort()

    async def _watch(self) -> None:
        """Cut a client that never finishes its handshake or has stopped taking data."""
        stalled_since: float | None = None
        while not self.transport.is_closing():
            await asyncio.sleep(WATCH_INTERVAL_S)
            session = self.session
            if session is None:
                return
            now = time.monotonic()
            if not session.handshake_done and now - session.started > HANDSHAKE_TIMEOUT_S:
                self._cut(f"no handshake within {HANDSHAKE_TIMEOUT_S:.0f} s")
            # Flow control pauses writing while the client does not read what it is sent.
            stalled_since = (stalled_since or now) if self.paused else None
            if stalled_since is not None and now - stalled_since > STALLED_S:
                self._cut(f"it has taken no data for {STALLED_S:.0f} s")

    def data_received(self, data: bytes) -> None:
        """Drop everything from a client that was cut off, and cut one that sends more bytes
        in a second than a page ever does, before any of it is parsed."""
        session = self.session
        if session is not None:
            if session.cut_off:
                return
            if not session.received.take(time.monotonic(), len(data)):
                self._cut(f"more than {MAX_BYTES_PER_S // 1024} kB a second")
                return
        super().data_received(data)

    def process_event(self, event: Any) -> None:
        """Count every frame, control frames and fragments too, before websockets acts on it."""
        session = self.session
        if session is not None and not session.cut_off:
            now = time.monotonic()
            if now - session.frames_since >= 1.0:
                session.frames, session.frames_since = 0, now
            session.frames += 1
            if session.frames > MAX_FRAMES_PER_S:
                self._cut(f"more than {MAX_FRAMES_PER_S} frames in a second")
                return
            if isinstance(event, Frame) and not session.inflated.take(now, len(event.data)):
                self._cut(f"more than {MAX_BYTES_PER_S // 1024} kB a second, decompressed")
                return
        super().process_event(event)

    async def recv(self, decode: bool | None = None) -> Any:  # type: ignore[override]
        while True:
            raw = await super().recv(decode)
            passed = self.gate.filter(self.session, raw)
            if passed is not None:
                return passed
            if self.session is not None and self.session.cut_off:
                self._cut("flooding the lab with messages")
            elif self.session is not None and self.session.too_big:
                # As websockets itself closes a connection over its size limit.
                await self.close(1009, f"message larger than {MAX_MESSAGE_BYTES} bytes")

    def connection_lost(self, exc: Exception | None) -> None:
        super().connection_lost(exc)
        if self._watchdog is not None:
            self._watchdog.cancel()
        self.gate.release(self)
