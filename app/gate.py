"""The gate in front of viser: who may connect to the lab, and what a connected page may send.

viser 1.1.1 on its own serves any ``Host`` and any ``Origin``, accepts client messages of up
to 50 MB, writes every key of a GUI update onto the control's state (``update_cb``,
``sync_cb``, ...), applies updates from clients that never finished their handshake, and
broadcasts a new value to every tab before the application has seen it. A lab on 127.0.0.1 is
reachable from any web page its user visits (cross-site websockets, DNS rebinding), so every
byte a client sends passes through this module first:

* **Handshakes** (the page and its websocket): the ``Host`` must name the bound address, a
  loopback name or a name the user allowed (``--allow-host``), on any port, so that an SSH
  tunnel (``ssh -L 9000:localhost:8080`` sends ``Host: localhost:9000``) works while a rebound
  hostname is refused: the check is on the name, which is what DNS rebinding changes; an
  ``Origin``, when present, must be the origin the ``Host`` names (``http`` or ``https``), or
  an allowed name's; the run's token must be presented, in the URL (``?token=...``) or in the
  cookie set on the first authenticated visit (``HttpOnly``, ``SameSite=Strict``), as Jupyter
  does: a page asked for with the token in its URL is redirected to the same URL without it,
  with the cookie, so the token stays out of the address bar and the browser's history. Every
  response forbids framing, but for the one answer to an *embed ticket*
  (:meth:`Gate.embed_ticket`, what ``Lab.show()`` puts in a notebook cell's frame): single
  use, valid for :data:`EMBED_TICKET_S`, it lets the page be framed by loopback origins only
  (:data:`EMBED_HEADERS`) and hands the page's websocket the token in its URL (a notebook
  on another loopback name is another site, to which the ``SameSite=Strict`` cookie is not
  sent). At most ``max_connections`` websockets at once.
* **Messages**: at most :data:`MAX_MESSAGE_BYTES` each (a larger one closes the connection)
  and :data:`RATE_PER_S` per client (a client far above that is disconnected); only the
  message types the page sends, with the fields and types viser expects; GUI updates only as
  ``{"value": v}``, only after the client's handshake (its first camera message), only for
  enabled controls the lab offers, validated by the lab (``app.requests``) and re-encoded with
  the validated value, so viser, and every other tab, only ever sees values the lab accepted.
* **Uploads** (viser's ``FileTransferStartUpload`` and ``FileTransferPart``): only to an
  upload button the lab offers and of a size it accepts (``upload_validator``), one transfer
  per client at a time, :data:`UPLOADS_PER_MINUTE` per client, :data:`MAX_UPLOADS_IN_FLIGHT`
  over the lab; each part must belong to the client's transfer, be new and have exactly the
  size the declared file size implies, so the parts viser assembles are the file declared. A
  part is the only message larger than :data:`MAX_MESSAGE_BYTES` (up to
  :data:`MAX_FRAME_BYTES`); every client's bytes pass a token bucket of
  :data:`MAX_BYTES_PER_S` with room for one upload (:data:`BYTE_BURST`).
* **Commands and renders**: a hotkey or command palette entry (``CommandTriggerMessage``)
  only for a command the lab offers and has enabled; a render of the page's view
  (``GetRenderResponseMessage``, the screenshot) only when the lab has asked that client for
  one (:meth:`Gate.expect_render`), at most :data:`MAX_RENDER_BYTES`.
* **Scene gestures**: a click in the scene (``ScenePointerMessage``), a drag or click on a
  node (``SceneNodeDragMessage``, ``SceneNodeClickMessage``) and a transform gizmo's moves
  (``TransformControls*Message``) only with finite numbers of a sane size, and, but for the
  scene click, only for a node the lab offers that gesture on (``scene_validator``).
* **Log**: what is dropped is counted; at most one line per client per second says how many
  and why. Nothing a client sends can put a traceback in the log.

:func:`start_viser` installs the gate: viser builds its websocket server through
``websockets.asyncio.server.serve``, and for the duration of that call it is handed a
``serve`` with the gate's hooks (handshake checks, response headers, size limit and a
connection class that filters every message). This depends on viser's private server code,
which is why viser is pinned; :func:`start_viser` refuses to return a server the gate is not
in front of.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import http
import http.cookies
import io
import ipaddress
import logging
import math
import secrets
import threading
import time
import types
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, Literal
from urllib.parse import parse_qs, parse_qsl, urlencode, urlsplit

import msgspec
import viser
from websockets.asyncio.server import ServerConnection
from websockets.extensions.permessage_deflate import ServerPerMessageDeflateFactory
from websockets.frames import Frame
from websockets.http11 import Request, Response

from app import index_page, viser_private
from app.requests import InvalidRequest

log = logging.getLogger(__name__)

MAX_MESSAGE_BYTES = 64 * 1024  # the page's largest message (a camera update) is ~300 B
# viser's page sends an uploaded file in parts of 512 KiB: one part is the largest frame.
UPLOAD_PART_BYTES = 512 * 1024
MAX_FRAME_BYTES = UPLOAD_PART_BYTES + 4096  # a part and its message around it
MAX_UPLOAD_BYTES = 1_000_000  # the gate's own ceiling; the lab's controls accept less or equal
UPLOADS_PER_MINUTE = 6  # per client, in a burst of UPLOAD_BURST
UPLOAD_BURST = 3.0
MAX_UPLOADS_IN_FLIGHT = 4  # over every client: each may hold up to a file in viser's memory
MAX_CONNECTIONS = 32
# A render of the page's view (the screenshot) arrives as one message: the largest frame
# bounds it. JPEG renders of a full-HD view are 100-300 kB.
MAX_RENDER_BYTES = UPLOAD_PART_BYTES
RENDER_TIMEOUT_S = 15.0
MAX_RENDERS_EXPECTED = 2
# Messages per second per client. A page sends at most ~20 slider values per second per
# control while dragging, and camera updates while the view moves; 200/s leaves room for both.
RATE_PER_S = 200.0
BURST = 400.0
# A new connection starts with a small part of the burst, so that reconnecting does not buy a
# client a fresh burst; every client together may send LAB_RATE_PER_S (32 busy pages' worth
# is far more than the lab needs).
FIRST_BURST = 50.0
LAB_RATE_PER_S = 1000.0
LAB_BURST = 2000.0
# A client that has this many messages dropped for its rate within one second is disconnected:
# it is not a page, and reading its flood would cost the lab CPU.
KICK_AFTER_DROPS = 2000
# Frames of any kind (pings and message fragments included, which never reach the message
# filter) one client may send per second before it is cut off.
MAX_FRAMES_PER_S = 3000
# Bytes one client may send per second (a page sends a few kB; three messages of the largest
# size fit), saved up to one upload's worth. A new connection starts with a second's worth:
# reconnecting buys no upload allowance. Checked before the bytes are parsed: parsing a flood
# of tiny frames is what costs.
MAX_BYTES_PER_S = 3 * MAX_MESSAGE_BYTES
BYTE_BURST = MAX_UPLOAD_BYTES + MAX_FRAME_BYTES
# permessage-deflate towards the page: every plot update resends its whole window (viser sends
# arrays uncompressed), so with a window large enough to hold one round of plot updates (32 kB,
# the largest deflate has) the previous round is found again and little more than the new rows
# travels. Level 1 costs a few percent of a core per tab; higher levels save a few percent.
DEFLATE_WINDOW_BITS = 15
DEFLATE_LEVEL = 1
# A client that has not sent its camera message (a page does at once) within this time, or
# whose connection has taken no data for STALLED_S, holds a connection slot for nothing.
HANDSHAKE_TIMEOUT_S = 10.0
STALLED_S = 30.0
WATCH_INTERVAL_S = 1.0
LOG_INTERVAL_S = 1.0
# Lines the gate may log per second over all clients (bursts of LOG_BURST).
LOG_LINES_PER_S = 5.0
LOG_BURST = 20.0
# New websockets per second over all clients: each one is sent the whole scene and GUI state,
# a page opens one when it loads, and a client that reconnects in a loop is refused (429).
CONNECT_RATE_PER_S = 20.0
CONNECT_BURST = 40.0
MAX_COUNTED_REASONS = 64
TOKEN_PARAM = "token"
LOOPBACK_NAMES = frozenset({"localhost", "127.0.0.1", "::1"})
FORBIDDEN_TEXT = (
    "403 Forbidden: this lab needs its access token. Open the URL that `trisphere serve` "
    "printed when it started (it ends in ?token=...).\n"
)
EMBED_PARAM = "embed"
EMBED_TICKET_S = 120.0  # a cell's frame loads within seconds of lab.show()
MAX_EMBED_TICKETS = 16
# The embedded page may be framed by pages of this machine's loopback origins on any port
# (Jupyter's, VS Code's), nothing else. CSP has no syntax for an IPv6 literal host.
EMBED_ANCESTORS = "'self' http://localhost:* http://127.0.0.1:*"
EMBED_TEXT = (
    "403 Forbidden: this embedded view's link was used already or has expired; run "
    "lab.show() again.\n"
)
SECURITY_HEADERS = {
    "X-Frame-Options": "DENY",
    "Content-Security-Policy": "frame-ancestors 'none'",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-store",
}


# A GUI value validator: (control uuid, raw value) -> the value to apply; raises
# app.requests.InvalidRequest, whose message says why, for a value the lab does not accept.
Validator = Callable[[str, Any], Any]
# A scene validator: (gesture "drag" | "click" | "gizmo", node name) -> whether the lab offers
# that gesture on that node.
SceneValidator = Callable[[str, str], bool]
# An upload validator: (upload button uuid, declared size in bytes) -> the size; raises
# InvalidRequest for a control that takes no file or a file too large for it.
UploadValidator = Callable[[str, int], int]


# -- the messages a page may send (viser 1.1.1's wire format) ---------------------------------


# forbid_unknown_fields: viser itself fails on a field it does not know (a traceback).
class _Camera(
    msgspec.Struct, tag="ViewerCameraMessage", tag_field="type", forbid_unknown_fields=True
):
    wxyz: tuple[float, float, float, float]
    position: tuple[float, float, float]
    fov: float
    near: float
    far: float
    image_height: int
    image_width: int
    look_at: tuple[float, float, float]
    up_direction: tuple[float, float, float]


class _GuiUpdate(
    msgspec.Struct, tag="GuiUpdateMessage", tag_field="type", forbid_unknown_fields=True
):
    uuid: str
    # Scalars only: a control's value is a number, a bool or a string, and a nested value
    # is refused before it is parsed any deeper (2 KB of nested lists would otherwise exhaust
    # the decoder's recursion).
    updates: dict[str, bool | int | float | str | None]


class _UploadStart(
    msgspec.Struct, tag="FileTransferStartUpload", tag_field="type", forbid_unknown_fields=True
):
    source_component_uuid: str
    transfer_uuid: str
    filename: str
    mime_type: str
    part_count: int
    size_bytes: int


class _UploadPart(
    msgspec.Struct, tag="FileTransferPart", tag_field="type", forbid_unknown_fields=True
):
    source_component_uuid: str | None
    transfer_uuid: str
    part_index: int
    content: bytes


class _CommandTrigger(
    msgspec.Struct, tag="CommandTriggerMessage", tag_field="type", forbid_unknown_fields=True
):
    uuid: str


class _RenderResponse(
    msgspec.Struct, tag="GetRenderResponseMessage", tag_field="type", forbid_unknown_fields=True
):
    payload: bytes
    render_uuid: str


Vec3 = tuple[float, float, float]
Modifier = Literal[
    "cmd/ctrl", "alt", "shift", "cmd/ctrl+alt", "cmd/ctrl+shift", "alt+shift",
    "cmd/ctrl+alt+shift",
]  # fmt: skip
# Scene coordinates a page may send (m): far beyond any arena, small enough to square.
MAX_SCENE_COORD = 1e4


class _ScenePointer(
    msgspec.Struct, tag="ScenePointerMessage", tag_field="type", forbid_unknown_fields=True
):
    event_type: Literal["click", "rect-select"]
    ray_origin: Vec3 | None
    ray_direction: Vec3 | None
    screen_pos: tuple[tuple[float, float], ...]
    modifier: Modifier | None


class _NodeDrag(
    msgspec.Struct, tag="SceneNodeDragMessage", tag_field="type", forbid_unknown_fields=True
):
    phase: Literal["start", "update", "end"]
    name: str
    instance_index: int | None
    start_position: Vec3
    start_screen_pos: tuple[float, float]
    end_position: Vec3
    end_screen_pos: tuple[float, float]
    button: Literal["left", "middle", "right"]
    modifier: Modifier | None
    owner: str = ""


class _NodeClick(
    msgspec.Struct, tag="SceneNodeClickMessage", tag_field="type", forbid_unknown_fields=True
):
    name: str
    instance_index: int | None
    ray_origin: Vec3
    ray_direction: Vec3
    screen_pos: tuple[float, float]
    modifier: Modifier | None
    owner: str = ""


class _GizmoUpdate(
    msgspec.Struct,
    tag="TransformControlsUpdateMessage",
    tag_field="type",
    forbid_unknown_fields=True,
):
    name: str
    wxyz: tuple[float, float, float, float]
    position: Vec3
    owner: str = ""


class _GizmoStart(
    msgspec.Struct,
    tag="TransformControlsDragStartMessage",
    tag_field="type",
    forbid_unknown_fields=True,
):
    name: str
    owner: str = ""


class _GizmoEnd(
    msgspec.Struct,
    tag="TransformControlsDragEndMessage",
    tag_field="type",
    forbid_unknown_fields=True,
):
    name: str
    owner: str = ""


_SCENE_MESSAGES = (_ScenePointer, _NodeDrag, _NodeClick, _GizmoUpdate, _GizmoStart, _GizmoEnd)
# The gesture a scene validator is asked about, by message.
_GESTURES: dict[type, str] = {
    _NodeDrag: "drag",
    _NodeClick: "click",
    _GizmoUpdate: "gizmo",
    _GizmoStart: "gizmo",
    _GizmoEnd: "gizmo",
}


def _scene_problem(m: Any) -> str | None:
    """What is wrong with a scene gesture's numbers and shape, or None."""
    numbers: list[float] = []
    for name in ("ray_origin", "ray_direction", "start_position", "end_position", "position",
                 "wxyz", "start_screen_pos", "end_screen_pos"):  # fmt: skip
        value = getattr(m, name, None)
        if value is not None:
            numbers.extend(value)
    screen = getattr(m, "screen_pos", None)
    if screen is not None:
        numbers.extend(screen if isinstance(m, _NodeClick) else [x for p in screen for x in p])
    if not all(math.isfinite(x) and abs(x) <= MAX_SCENE_COORD for x in numbers):
        return f"{type(m).__name__[1:]} with a non-finite or huge number"
    if isinstance(m, _ScenePointer):
        if m.event_type == "click" and (
            m.ray_origin is None or m.ray_direction is None or len(m.screen_pos) != 1
        ):
            return "scene click without its ray"
        if m.event_type == "rect-select" and len(m.screen_pos) != 2:
            return "rect-select without its two corners"
    if len(getattr(m, "name", "")) > MAX_NAME_CHARS or len(getattr(m, "owner", "")) > 40:
        return "scene gesture with an overlong name"
    return None


_DECODER = msgspec.msgpack.Decoder(
    _Camera
    | _GuiUpdate
    | _UploadStart
    | _UploadPart
    | _CommandTrigger
    | _RenderResponse
    | _ScenePointer
    | _NodeDrag
    | _NodeClick
    | _GizmoUpdate
    | _GizmoStart
    | _GizmoEnd
)
# The messages that may be large: an upload's part, and a render the lab asked the page for.
_PART_DECODER = msgspec.msgpack.Decoder(_UploadPart | _RenderResponse)
_ENCODER = msgspec.msgpack.Encoder()
MAX_NAME_CHARS = 255  # an uploaded file's name, its MIME type, a transfer's id


def _camera_problem(m: _Camera) -> str | None:
    numbers = (*m.wxyz, *m.position, m.fov, m.near, m.far, *m.look_at, *m.up_direction)
    if not all(math.isfinite(x) for x in numbers):
        return "camera message with a non-finite number"
    if not (0 < m.fov < math.pi and 0 < m.near < m.far):
        return "camera message with an impossible field of view or clipping range"
    if not (0 < m.image_width <= 16384 and 0 < m.image_height <= 16384):
        return "camera message with an impossible image size"
    return None


def _message_type(raw: bytes) -> str:
    """The ``type`` of a message that failed validation, for the log."""
    try:
        decoded = msgspec.msgpack.decode(raw)
    except Exception:  # undecodable or too deeply nested: nothing to name
        return "undecodable"
    if isinstance(decoded, dict) and isinstance(decoded.get("type"), str):
        return decoded["type"][:40]
    return type(decoded).__name__


# -- per-client state ------------------------------------------------------------------------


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


def without_token(path: str) -> str:
    """The page's ``path`` (``/?token=...&fixedDpr=0.5``) without its token parameter."""
    parts = urlsplit(path)
    assert parts.path in index_page.INDEX_PATHS, "only the page is redirected"
    kept = [(k, v) for k, v in parse_qsl(parts.query, keep_blank_values=True) if k != TOKEN_PARAM]
    query = urlencode(kept)
    return parts.path + (f"?{query}" if query else "")


def split_host(value: str) -> tuple[str, int | None] | None:
    """A Host header as (name, port), or None when it is not of the form name[:port],
    [v6address][:port]."""
    v = value.strip().lower()
    if v.startswith("["):
        end = v.find("]")
        if end < 0:
            return None
        name, rest = v[1:end], v[end + 1 :]
    elif v.count(":") > 1:
        return None  # an IPv6 address must be bracketed in a Host header
    else:
        name, sep, port = v.partition(":")
        rest = sep + port
    if not name:
        return None
    if not rest:
        return name, None
    if rest.startswith(":") and rest[1:].isdigit() and len(rest) <= 6:
        return name, int(rest[1:])
    return None


class Gate:
    """Handshake checks and the message filter for one lab server.

    Args:
        token: the run's secret; ``None`` turns the token check off (loopback only).
        host: the address the server is bound to; with a wildcard (``0.0.0.0``, ``::``) any
            IP-literal Host is served (an IP literal cannot be rebound), names only if listed.
        extra_hosts: more host names to serve, every ``--allow-host`` (a reverse proxy's
            name, or another name of this machine). Their pages may also come from an
            ``https`` origin of that name on any port (a proxy that terminates TLS).
        max_connections: websockets served at once; more are refused with HTTP 503.
    """

    def __init__(
        self,
        token: str | None,
        host: str = "127.0.0.1",
        extra_hosts: tuple[str, ...] = (),
        max_connections: int = MAX_CONNECTIONS,
    ) -> None:
        self.token = token
        self.wildcard = host in ("0.0.0.0", "::", "")
        self.hosts = frozenset(
            h.lower().strip("[]") for h in (*LOOPBACK_NAMES, host, *extra_hosts) if h
        )
        self.proxied = frozenset(h.lower().strip("[]") for h in extra_hosts if h)
        self.max_connections = max_connections
        self.validator: Validator | None = None  # set once the GUI exists
        self.upload_validator: UploadValidator | None = None  # likewise
        self.scene_validator: SceneValidator | None = None  # likewise
        self._uploads_in_flight = 0
        self.installed = False
        self._lock = threading.Lock()
        self._sessions: dict[int, Session] = {}
        self._numbers = 0
        self._refusals: dict[str, list[float]] = {}  # reason -> [count, last logged]
        self._lab_rate = _Bucket(LAB_RATE_PER_S, LAB_BURST)
        self._connect_rate = _Bucket(CONNECT_RATE_PER_S, CONNECT_BURST)
        self._log_rate = _Bucket(LOG_LINES_PER_S, LOG_BURST)
        self._suppressed = 0
        self.counts: dict[str, int] = {}  # dropped or refused, by reason (for tests, scripts)
        self._tickets: dict[str, float] = {}  # embed ticket -> monotonic expiry

    def warn(self, message: str, *args: Any) -> None:
        """One log line, within the gate's budget for all clients together: a client that
        reconnects again and again is a new client each time, so the per-client limit alone
        would let it fill the log."""
        with self._lock:
            allowed = self._log_rate.take(time.monotonic())
            suppressed = self._suppressed
            if allowed:
                self._suppressed = 0
            else:
                self._suppressed += 1
        if allowed:
            more = f" ({suppressed} more line(s) of the gate suppressed)" if suppressed else ""
            log.warning(message + "%s", *args, more)

    def allow(self, host: str) -> None:
        """Also serve requests whose Host is ``host`` (e.g. the numeric address bound)."""
        self.hosts = self.hosts | {host.lower().strip("[]")}

    @staticmethod
    def new_token() -> str:
        return secrets.token_urlsafe(24)

    def embed_ticket(self) -> str:
        """A new single-use ticket for one framed view of the page (``/?embed=TICKET``),
        valid for :data:`EMBED_TICKET_S`; at most :data:`MAX_EMBED_TICKETS` are open (the
        oldest is dropped)."""
        ticket = secrets.token_urlsafe(24)
        now = time.monotonic()
        with self._lock:
            self._tickets = {t: e for t, e in self._tickets.items() if e > now}
            while len(self._tickets) >= MAX_EMBED_TICKETS:
                self._tickets.pop(next(iter(self._tickets)))
            self._tickets[ticket] = now + EMBED_TICKET_S
        return ticket

    def _redeem(self, request: Request) -> bool | None:
        """None: the request carries no embed ticket; else whether its ticket was valid (it
        is spent either way)."""
        values = parse_qs(urlsplit(request.path).query).get(EMBED_PARAM)
        if not values:
            return None
        now = time.monotonic()
        with self._lock:
            for value in values:
                for ticket in list(self._tickets):
                    if hmac.compare_digest(value.encode(), ticket.encode()):
                        return self._tickets.pop(ticket) > now
        return False

    @property
    def connections(self) -> int:
        with self._lock:
            return len(self._sessions)

    # -- handshakes ----------------------------------------------------------------------

    def _host_allowed(self, host_header: str) -> bool:
        """The Host names an address the lab serves. Any port: a tunnel or a proxy forwards
        another port to the lab's, and what DNS rebinding changes is the name."""
        parts = split_host(host_header)
        if parts is None:
            return False
        name, _port = parts
        if name in self.hosts:
            return True
        if self.wildcard:
            try:
                ipaddress.ip_address(name)
            except ValueError:
                return False
            return True
        return False

    def _origin_allowed(self, origin: str, host_header: str) -> bool:
        """The page's origin is the one its Host names (the browser reached the lab under
        that name and port), or a name the user allowed (a proxy may rewrite the Host)."""
        host = host_header.strip().lower()
        if origin.lower() in (f"http://{host}", f"https://{host}"):
            return True
        scheme, sep, rest = origin.lower().partition("://")
        if not sep or scheme not in ("http", "https"):
            return False
        parts = split_host(rest)
        return parts is not None and parts[0] in self.proxied

    def _token_presented(self, request: Request, port: int) -> tuple[bool, bool]:
        """(the token is presented, it came in the URL and a cookie should be set)."""
        if self.token is None:
            return True, False
        query = parse_qs(urlsplit(request.path).query)
        for value in query.get(TOKEN_PARAM, []):
            if hmac.compare_digest(value.encode(), self.token.encode()):
                return True, True
        cookies = http.cookies.SimpleCookie()
        for header in request.headers.get_all("Cookie"):
            with contextlib.suppress(http.cookies.CookieError):
                cookies.load(header)
        morsel = cookies.get(self.cookie_name(port))
        if morsel is not None and hmac.compare_digest(morsel.value.encode(), self.token.encode()):
            return True, False
        return False, False

    @staticmethod
    def cookie_name(port: int) -> str:
        # One cookie per port: cookies are shared by every port of a host, so two labs on one
        # machine must not overwrite each other's.
        return f"trisphere-token-{port}"

    def check_request(self, connection: ServerConnection, request: Request) -> Response | None:
        """``process_request``: None lets the request through to viser; else the refusal.

        A request the checks cannot make sense of is refused with 400, in one log line."""
        try:
            return self._check_request(connection, request)
        except Exception as exc:
            return self._refuse(
                connection,
                http.HTTPStatus.BAD_REQUEST,
                "malformed",
                f"{type(exc).__name__}: {str(exc)[:60]}",
                "400 Bad Request\n",
            )

    def _check_request(self, connection: ServerConnection, request: Request) -> Response | None:
        port = connection.local_address[1] if connection.local_address else 0
        hosts = request.headers.get_all("Host")
        if len(hosts) != 1 or not self._host_allowed(hosts[0]):
            return self._refuse(
                connection,
                http.HTTPStatus.FORBIDDEN,
                "host",
                f"Host {hosts[-1:]!r:.60}",
                "403 Forbidden: this lab answers only to its own address "
                "(http://127.0.0.1:PORT or http://localhost:PORT) and the names given "
                "with --allow-host.\n",
            )
        origins = request.headers.get_all("Origin")
        if origins and (len(origins) != 1 or not self._origin_allowed(origins[0], hosts[0])):
            return self._refuse(
                connection,
                http.HTTPStatus.FORBIDDEN,
                "origin",
                f"Origin {origins!r:.60}",
                "403 Forbidden: requests from another site are refused.\n",
            )
        upgrade = [u.lower() for u in request.headers.get_all("Upgrade")]
        embed = None if "websocket" in upgrade else self._redeem(request)
        if embed is False:
            return self._refuse(
                connection, http.HTTPStatus.FORBIDDEN, "embed", "spent or unknown", EMBED_TEXT
            )
        if embed:
            if isinstance(connection, GatedConnection):
                connection.embed = True
            return None
        ok, from_url = self._token_presented(request, port)
        if not ok:
            return self._refuse(
                connection, http.HTTPStatus.FORBIDDEN, "token", "no valid token", FORBIDDEN_TEXT
            )
        upgrades = request.headers.get_all("Upgrade")
        if len(upgrades) > 1:
            raise ValueError("more than one Upgrade header")
        websocket = bool(upgrades) and upgrades[0].lower() == "websocket"
        if websocket:
            with self._lock:
                too_fast = not self._connect_rate.take(time.monotonic())
            if too_fast:
                return self._refuse(
                    connection,
                    http.HTTPStatus.TOO_MANY_REQUESTS,
                    "connect rate",
                    f"more than {CONNECT_RATE_PER_S:.0f} new connections a second",
                    "429 Too Many Requests: too many new connections; try again in a moment.\n",
                )
            with self._lock:
                full = len(self._sessions) >= self.max_connections
                if not full:
                    self._numbers += 1
                    session = Session(self._numbers)
                    self._sessions[id(connection)] = session
            if full:
                return self._refuse(
                    connection,
                    http.HTTPStatus.SERVICE_UNAVAILABLE,
                    "connections",
                    f"{self.max_connections} connections open",
                    f"503 Service Unavailable: the lab already serves {self.max_connections} "
                    "connections; close a tab and reload.\n",
                )
            if isinstance(connection, GatedConnection):
                connection.admit(session)
        elif from_url and urlsplit(request.path).path in index_page.INDEX_PATHS:
            # The token leaves the address: the cookie carries it from now on, so that it is
            # neither left in the address bar nor in the history (as Jupyter does it). Only
            # the page is redirected, and only to itself: no request names another place.
            response = connection.respond(http.HTTPStatus.FOUND, "302 Found\n")
            response.headers["Location"] = without_token(request.path)
            response.headers["Set-Cookie"] = (
                f"{self.cookie_name(port)}={self.token}; Path=/; HttpOnly; SameSite=Strict"
            )
            return response
        return None

    def add_headers(
        self, connection: ServerConnection, request: Request, response: Response
    ) -> None:
        """``process_response``: no framing, no sniffing, no referrer. The answer to an embed
        ticket may be framed by loopback origins (and sets no cookie)."""
        embed = getattr(connection, "embed", False)
        for name, value in SECURITY_HEADERS.items():
            if embed and name in ("X-Frame-Options", "Content-Security-Policy"):
                continue  # the CSP below says who may frame it
            response.headers[name] = value
        if embed:
            response.headers["Content-Security-Policy"] = f"frame-ancestors {EMBED_ANCESTORS}"

    def release(self, connection: ServerConnection) -> None:
        with self._lock:
            session = self._sessions.pop(id(connection), None)
            if session is not None and session.upload is not None:
                session.upload = None  # viser drops the client's unfinished transfers too
                self._uploads_in_flight -= 1
        if session is not None and session.dropped:
            self._log_drops(session, time.monotonic())

    def _refuse(
        self,
        connection: ServerConnection,
        status: http.HTTPStatus,
        kind: str,
        detail: str,
        text: str,
    ) -> Response:
        """An HTTP refusal; one log line per kind of refusal per second, with a count."""
        now = time.monotonic()
        with self._lock:
            self.counts[f"refused {kind}"] = self.counts.get(f"refused {kind}", 0) + 1
            tally = self._refusals.setdefault(kind, [0, 0.0])
            tally[0] += 1
            due = now - tally[1] >= LOG_INTERVAL_S
            if due:
                count, tally[0], tally[1] = int(tally[0]), 0, now
        if due:
            self.warn("refused %d request(s) (HTTP %d); last: %s", count, status, detail)
        return connection.respond(status, text)

    # -- messages ------------------------------------------------------------------------

    def filter(self, session: Session | None, raw: object) -> bytes | None:
        """The message to hand to viser (possibly re-encoded), or None to drop it."""
        if session is None:  # not admitted by check_request: cannot happen for a websocket
            return None
        if session.cut_off:
            return None
        now = time.monotonic()
        if not session.rate.take(now):
            session.rate_dropped += 1
            if session.rate_dropped >= KICK_AFTER_DROPS:
                session.cut_off = True
                self.warn(
                    "client %d: disconnected for flooding the lab (%d messages over the rate "
                    "limit within a second)",
                    session.number,
                    session.rate_dropped,
                )
                return None
            return self._drop(session, now, "over the message rate limit")
        if not self._lab_rate.take(now):
            return self._drop(session, now, "over the lab's message rate limit")
        if not isinstance(raw, bytes):
            return self._drop(session, now, "text frame")
        decoder = _DECODER
        if len(raw) > MAX_MESSAGE_BYTES:
            decoder = _PART_DECODER
        try:
            message = decoder.decode(raw)
        except msgspec.ValidationError as exc:
            if decoder is _PART_DECODER:
                session.too_big = True
                return self._drop(session, now, f"message of {len(raw)} bytes")
            return self._drop(session, now, f"{_message_type(raw)}: {str(exc)[:80]}")
        except Exception:  # undecodable, or a decoder limit such as nesting depth
            return self._drop(session, now, "undecodable message")
        if isinstance(message, _Camera):
            problem = _camera_problem(message)
            if problem is not None:
                return self._drop(session, now, problem)
            session.handshake_done = True
            return _ENCODER.encode(message)  # exactly the fields checked, nothing else
        if not session.handshake_done:
            return self._drop(session, now, "GUI update before the handshake")
        if isinstance(message, _UploadStart):
            return self._start_upload(session, now, message)
        if isinstance(message, _UploadPart):
            return self._upload_part(session, now, message)
        if isinstance(message, _RenderResponse):
            return self._render(session, now, message)
        if isinstance(message, _CommandTrigger):
            return self._command(session, now, message)
        if isinstance(message, _SCENE_MESSAGES):
            return self._scene(session, now, message)
        if set(message.updates) != {"value"}:
            keys = ", ".join(sorted(str(k)[:20] for k in message.updates))
            return self._drop(session, now, f"GUI update of other properties than value: {keys}")
        validator = self.validator
        if validator is None:
            return self._drop(session, now, "GUI update before the lab is ready")
        try:
            value = validator(message.uuid, message.updates["value"])
        except InvalidRequest as exc:
            return self._drop(session, now, str(exc)[:120])
        return _ENCODER.encode(
            {"type": "GuiUpdateMessage", "uuid": message.uuid, "updates": {"value": value}}
        )

    def _start_upload(self, session: Session, now: float, m: _UploadStart) -> bytes | None:
        texts = (m.source_component_uuid, m.transfer_uuid, m.filename, m.mime_type)
        if any(len(t) > MAX_NAME_CHARS for t in texts) or not m.transfer_uuid:
            return self._drop(session, now, "upload with an overlong name or no transfer id")
        validator = self.upload_validator
        if validator is None:
            return self._drop(session, now, "upload before the lab is ready")
        if m.size_bytes > MAX_UPLOAD_BYTES:
            return self._drop(session, now, f"upload refused: larger than {MAX_UPLOAD_BYTES} B")
        try:
            size = validator(m.source_component_uuid, m.size_bytes)
        except InvalidRequest as exc:
            return self._drop(session, now, f"upload refused: {str(exc)[:100]}")
        parts = math.ceil(size / UPLOAD_PART_BYTES)
        if m.part_count != parts:
            return self._drop(session, now, f"upload of {size} B declared in {m.part_count} parts")
        if session.upload is not None:
            return self._drop(session, now, "upload refused: another one is in progress")
        with self._lock:
            busy = self._uploads_in_flight >= MAX_UPLOADS_IN_FLIGHT
        if busy:
            return self._drop(session, now, "upload refused: the lab is receiving other files")
        if not session.uploads.take(now):
            return self._drop(session, now, f"over {UPLOADS_PER_MINUTE} uploads a minute")
        with self._lock:
            self._uploads_in_flight += 1
        session.upload = Upload(m.source_component_uuid, m.transfer_uuid, size, parts)
        return _ENCODER.encode(m)

    def _upload_part(self, session: Session, now: float, m: _UploadPart) -> bytes | None:
        upload = session.upload
        if upload is None or m.transfer_uuid != upload.transfer:
            return self._drop(session, now, "upload part of no transfer in progress")
        if m.source_component_uuid != upload.component:
            return self._drop(session, now, "upload part for another control")
        if not 0 <= m.part_index < upload.parts or m.part_index in upload.passed:
            return self._drop(session, now, f"upload part {m.part_index} out of place")
        if len(m.content) != upload.part_size(m.part_index):
            return self._drop(session, now, f"upload part of {len(m.content)} B, not the size due")
        upload.passed.add(m.part_index)
        if len(upload.passed) == upload.parts:
            session.upload = None
            with self._lock:
                self._uploads_in_flight -= 1
        return _ENCODER.encode(m)

    def expect_render(self, server: viser.ViserServer, client_id: int) -> bool:
        """Let one render of its view (``client.get_render``, at most MAX_RENDER_BYTES) from
        this client through within RENDER_TIMEOUT_S; False if the client is not connected.
        A client sends a render only when asked; one the lab did not ask for is dropped."""
        session = getattr(viser_private.live_connection(server, client_id), "session", None)
        if session is None:
            return False
        with self._lock:
            session.renders = min(session.renders + 1, MAX_RENDERS_EXPECTED)
            session.renders_until = time.monotonic() + RENDER_TIMEOUT_S
        return True

    def _render(self, session: Session, now: float, m: _RenderResponse) -> bytes | None:
        with self._lock:
            expected = session.renders > 0 and now <= session.renders_until
            if expected:
                session.renders -= 1
        if not expected:
            return self._drop(session, now, "render the lab did not ask for")
        if len(m.payload) > MAX_RENDER_BYTES or len(m.render_uuid) > MAX_NAME_CHARS:
            return self._drop(session, now, f"render of {len(m.payload)} B")
        return _ENCODER.encode(m)

    def _command(self, session: Session, now: float, m: _CommandTrigger) -> bytes | None:
        """A hotkey or command palette entry: only the lab's own, enabled commands."""
        validator = self.validator
        if validator is None:
            return self._drop(session, now, "command before the lab is ready")
        try:
            validator(m.uuid, True)
        except InvalidRequest as exc:
            return self._drop(session, now, f"command refused: {str(exc)[:100]}")
        return _ENCODER.encode(m)

    def _scene(self, session: Session, now: float, m: Any) -> bytes | None:
        """A gesture in the scene: sane numbers, on a node the lab offers it on."""
        problem = _scene_problem(m)
        if problem is not None:
            return self._drop(session, now, problem)
        gesture = _GESTURES.get(type(m))
        if gesture is not None:
            validator = self.scene_validator
            if validator is None or not validator(gesture, m.name):
                return self._drop(session, now, f"{gesture} on a node the lab offers none on")
        return _ENCODER.encode(m)

    def _drop(self, session: Session, now: float, reason: str) -> None:
        session.dropped += 1
        session.reason = reason
        with self._lock:
            key = reason.split(":", 1)[0]
            if key not in self.counts and len(self.counts) >= MAX_COUNTED_REASONS:
                key = "other"  # reasons quote what a client sent: keep their number bounded
            self.counts[key] = self.counts.get(key, 0) + 1
        if now - session.logged >= LOG_INTERVAL_S:
            self._log_drops(session, now)
        return None

    def _log_drops(self, session: Session, now: float) -> None:
        since = now - session.logged if session.logged else 0.0
        self.warn(
            "client %d: dropped %d message(s)%s; last: %s",
            session.number,
            session.dropped,
            f" in {since:.1f} s" if session.logged and since < 60 else "",
            session.reason,
        )
        session.dropped = 0
        session.rate_dropped = 0
        session.logged = now


class GatedConnection(ServerConnection):
    """A websocket connection whose every received message passes :meth:`Gate.filter`."""

    gate: Gate  # set on the subclass made for each gate (see start_viser)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.session: Session | None = None
        self.embed = False  # answering an embed ticket (Gate.embed_ticket)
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


# -- installing the gate into viser ------------------------------------------------------------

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
                page = index_page.embedded(request.path, page, gate.token)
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
