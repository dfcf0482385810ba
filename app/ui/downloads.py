"""File downloads to a page: one in flight per client, streamed, abandoned when the client lags.

viser's ``send_file_download`` takes the whole file as bytes and queues every part at once, so
a page that asks for the traces again and again without reading them keeps every copy queued
in the server (100 presses: +660 MB, never returned). Here a download reads its source in
parts and queues the next part only once the client's connection has taken the previous one;
a download holds at most a part or two in memory, a client gets one download at a time, and a
client that does not take a part within ``LAG_TIMEOUT_S`` (a tab that does not read) has its
download abandoned.

The transfer speaks viser's own download messages (``FileTransferStartDownload``,
``FileTransferPart``) and watches the client's outgoing buffer, both private to the pinned
viser version; the tests download through a real browser and through a client that never
reads.
"""

from __future__ import annotations

import logging
import math
import mimetypes
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from typing import Any

import viser

from app.deps import viser_private

log = logging.getLogger(__name__)

PART_BYTES = 256 * 1024  # per message: small next to a client's 64 KB..1 MB socket buffers
LAG_TIMEOUT_S = 10.0  # a page that reads at all takes a part within milliseconds
MAX_DOWNLOADS = 4  # at once, over all clients: each one reads files on its own thread
POLL_S = 0.005

Source = Callable[[], tuple[int, Iterator[bytes]]]  # () -> (size in bytes, chunks)


def _parts(chunks: Iterator[bytes], size: int) -> Iterator[bytes]:
    """The chunks regrouped into parts of exactly ``size`` bytes (the last one shorter)."""
    buf = bytearray()
    for chunk in chunks:
        buf += chunk
        while len(buf) >= size:
            yield bytes(buf[:size])
            del buf[:size]
    if buf:
        yield bytes(buf)


class Downloads:
    """Streams files to clients, one download per client at a time."""

    def __init__(
        self,
        part_bytes: int = PART_BYTES,
        lag_timeout_s: float = LAG_TIMEOUT_S,
        max_downloads: int = MAX_DOWNLOADS,
    ) -> None:
        self.part_bytes = part_bytes
        self.lag_timeout_s = lag_timeout_s
        self.max_downloads = max_downloads
        self._lock = threading.Lock()
        self._active: set[int] = set()  # client ids
        self.completed = 0
        self.abandoned = 0

    @property
    def active(self) -> int:
        with self._lock:
            return len(self._active)

    def start(self, client: viser.ClientHandle, filename: str, source: Source) -> str | None:
        """Begin sending ``source()`` to ``client`` on a thread of its own.

        Returns None when the download started, or why it did not (the client already has
        one in flight, or too many are running).
        """
        with self._lock:
            if client.client_id in self._active:
                return "a download to this page is already in progress"
            if len(self._active) >= self.max_downloads:
                return "too many downloads are in progress; try again in a moment"
            self._active.add(client.client_id)
        threading.Thread(
            target=self._send,
            args=(client, filename, source),
            name="trisphere-download",
            daemon=True,
        ).start()
        return None

    def _send(self, client: viser.ClientHandle, filename: str, source: Source) -> None:
        chunks: Iterator[bytes] | None = None
        try:
            size, chunks = source()
            ok = self._transfer(client, filename, size, chunks)
            with self._lock:
                if ok:
                    self.completed += 1
                else:
                    self.abandoned += 1
        except Exception:  # a failed download must not take the lab down; say why once
            log.exception("download of %s failed", filename)
        finally:
            close = getattr(chunks, "close", None)
            if close is not None:
                close()
            with self._lock:
                self._active.discard(client.client_id)

    def _transfer(
        self, client: viser.ClientHandle, filename: str, size: int, chunks: Iterator[bytes]
    ) -> bool:
        connection = viser_private.client_connection(client)
        buffer = connection.get_message_buffer()
        transfer = uuid.uuid4().hex
        connection.queue_message(
            viser_private.DownloadStartMessage(
                save_immediately=True,
                transfer_uuid=transfer,
                filename=filename,
                mime_type=mimetypes.guess_type(filename)[0] or "application/octet-stream",
                part_count=max(1, math.ceil(size / self.part_bytes)),
                size_bytes=size,
            )
        )
        for index, content in enumerate(_parts(chunks, self.part_bytes)):
            part = viser_private.FilePartMessage(
                None, transfer_uuid=transfer, part_index=index, content=content
            )
            connection.queue_message(part)
            buffer.flush()
            deadline = time.monotonic() + self.lag_timeout_s
            # The client's producer takes a message out of its buffer when it sends it; while
            # the previous part is still being written to a slow socket, this one waits.
            while _queued(buffer, part):
                if buffer.done:
                    return False  # the client left
                if time.monotonic() > deadline:
                    log.warning(
                        "download of %s to client %d abandoned: the page took no data for %.0f s",
                        filename,
                        client.client_id,
                        self.lag_timeout_s,
                    )
                    buffer.remove_from_buffer(lambda m, t=transfer: _is_part_of(m, t))
                    return False
                time.sleep(POLL_S)
        return True


def _queued(buffer: Any, part: Any) -> bool:
    """Whether ``part`` still waits in the client's buffer (read under the buffer's lock: the
    event loop takes messages out of it while this thread looks)."""
    with buffer.buffer_lock:
        return any(m is part for m in buffer.message_from_id.values())


def _is_part_of(message: Any, transfer: str) -> bool:
    return isinstance(message, viser_private.FilePartMessage) and message.transfer_uuid == transfer
