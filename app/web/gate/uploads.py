"""The files pages send: an upload is let through only to an upload button the lab offers, of a
size it accepts, declared in the parts that size takes, one transfer per page, at most
``MAX_UPLOADS_IN_FLIGHT`` at once across pages and ``UPLOADS_PER_MINUTE`` per page; each part
must belong to the transfer in progress, come once, in range, and have the size due."""

from __future__ import annotations

import math
import threading
from collections.abc import Callable

from app.sim.requests import InvalidRequest
from app.web.gate.connection import Session, Upload
from app.web.gate.limits import (
    MAX_UPLOAD_BYTES,
    MAX_UPLOADS_IN_FLIGHT,
    UPLOAD_PART_BYTES,
    UPLOADS_PER_MINUTE,
)
from app.web.gate.messages import MAX_NAME_CHARS, _UploadPart, _UploadStart

# An upload validator: (upload button uuid, declared size in bytes) -> the size; raises
# InvalidRequest for a control that takes no file or a file too large for it.
UploadValidator = Callable[[str, int], int]


class Uploads:
    """The transfers in progress on one lab server. ``validator``: the lab's check of an
    upload's button and size (``app.ui.context.ControlRegistry``); without one every upload is
    refused. Each check returns why a message is refused, or None to let it through."""

    def __init__(self, validator: UploadValidator | None = None) -> None:
        self.validator = validator
        self.in_flight = 0
        self._lock = threading.Lock()

    def start(self, session: Session, now: float, m: _UploadStart) -> str | None:
        texts = (m.source_component_uuid, m.transfer_uuid, m.filename, m.mime_type)
        if any(len(t) > MAX_NAME_CHARS for t in texts) or not m.transfer_uuid:
            return "upload with an overlong name or no transfer id"
        validator = self.validator
        if validator is None:
            return "upload before the lab is ready"
        if m.size_bytes > MAX_UPLOAD_BYTES:
            return f"upload refused: larger than {MAX_UPLOAD_BYTES} B"
        try:
            size = validator(m.source_component_uuid, m.size_bytes)
        except InvalidRequest as exc:
            return f"upload refused: {str(exc)[:100]}"
        parts = math.ceil(size / UPLOAD_PART_BYTES)
        if m.part_count != parts:
            return f"upload of {size} B declared in {m.part_count} parts"
        if session.upload is not None:
            return "upload refused: another one is in progress"
        with self._lock:
            busy = self.in_flight >= MAX_UPLOADS_IN_FLIGHT
        if busy:
            return "upload refused: the lab is receiving other files"
        if not session.uploads.take(now):
            return f"over {UPLOADS_PER_MINUTE} uploads a minute"
        with self._lock:
            self.in_flight += 1
        session.upload = Upload(m.source_component_uuid, m.transfer_uuid, size, parts)
        return None

    def part(self, session: Session, m: _UploadPart) -> str | None:
        upload = session.upload
        if upload is None or m.transfer_uuid != upload.transfer:
            return "upload part of no transfer in progress"
        if m.source_component_uuid != upload.component:
            return "upload part for another control"
        if not 0 <= m.part_index < upload.parts or m.part_index in upload.passed:
            return f"upload part {m.part_index} out of place"
        if len(m.content) != upload.part_size(m.part_index):
            return f"upload part of {len(m.content)} B, not the size due"
        upload.passed.add(m.part_index)
        if len(upload.passed) == upload.parts:
            self.abandon(session)  # complete: no longer in flight
        return None

    def abandon(self, session: Session) -> None:
        """The page's transfer, if any, is over (finished, or its page left)."""
        with self._lock:  # checked and cleared at once: a page leaving as its last part passes
            if session.upload is not None:
                session.upload = None
                self.in_flight -= 1
