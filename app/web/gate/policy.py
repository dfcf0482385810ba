"""The gate's policy (:class:`Gate`): what a handshake must carry, and which messages of a
served page pass, are re-encoded or are dropped; ``app.web.gate`` says why."""

from __future__ import annotations

import http
import http.cookies
import logging
import threading
import time
from collections.abc import Callable
from typing import Any
from urllib.parse import urlsplit

import msgspec
import viser
from websockets.asyncio.server import ServerConnection
from websockets.http11 import Request, Response

from app.deps import viser_private
from app.sim.requests import InvalidRequest
from app.web import index_page
from app.web.gate.admission import (
    Admission,
    without_token,
)
from app.web.gate.connection import (
    GatedConnection,
    Session,
    _Bucket,
)
from app.web.gate.limits import (
    CONNECT_BURST,
    CONNECT_RATE_PER_S,
    EMBED_ANCESTORS,
    EMBED_TEXT,
    FORBIDDEN_TEXT,
    KICK_AFTER_DROPS,
    LAB_BURST,
    LAB_RATE_PER_S,
    LOG_BURST,
    LOG_INTERVAL_S,
    LOG_LINES_PER_S,
    MAX_CONNECTIONS,
    MAX_COUNTED_REASONS,
    MAX_MESSAGE_BYTES,
    MAX_RENDER_BYTES,
    MAX_RENDERS_EXPECTED,
    RENDER_TIMEOUT_S,
    SECURITY_HEADERS,
)
from app.web.gate.messages import (
    _DECODER,
    _ENCODER,
    _GESTURES,
    _PART_DECODER,
    _SCENE_MESSAGES,
    MAX_NAME_CHARS,
    _Camera,
    _camera_problem,
    _CommandTrigger,
    _message_type,
    _RenderResponse,
    _scene_problem,
    _UploadPart,
    _UploadStart,
)
from app.web.gate.uploads import Uploads, UploadValidator

log = logging.getLogger(__name__)


# A GUI value validator: (control uuid, raw value) -> the value to apply; raises
# app.sim.requests.InvalidRequest, whose message says why, for a value the lab does not accept.
Validator = Callable[[str, Any], Any]
# A scene validator: (gesture "drag" | "click" | "gizmo", node name) -> whether the lab offers
# that gesture on that node.
SceneValidator = Callable[[str, str], bool]


class Gate:
    """Handshake checks and the message filter for one lab server.

    Args:
        token, host, extra_hosts: what a handshake is checked against, as
            :class:`~app.web.gate.admission.Admission` takes them.
        max_connections: websockets served at once; more are refused with HTTP 503.
        validator, upload_validator, scene_validator: the lab's checks of a control's value,
            of an upload's size and of a scene gesture (``app.ui.context.ControlRegistry``);
            a message with no check to pass is refused.
    """

    def __init__(
        self,
        token: str | None,
        host: str = "127.0.0.1",
        extra_hosts: tuple[str, ...] = (),
        max_connections: int = MAX_CONNECTIONS,
        validator: Validator | None = None,
        upload_validator: UploadValidator | None = None,
        scene_validator: SceneValidator | None = None,
    ) -> None:
        self.admission = Admission(token, host, extra_hosts)
        self.max_connections = max_connections
        # The lab's checks of what a page sends; without one, every such message is refused.
        self.validator = validator
        self.uploads = Uploads(upload_validator)
        self.scene_validator = scene_validator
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

    @property
    def connections(self) -> int:
        with self._lock:
            return len(self._sessions)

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
        if len(hosts) != 1 or not self.admission.host_allowed(hosts[0]):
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
        if origins and (
            len(origins) != 1 or not self.admission.origin_allowed(origins[0], hosts[0])
        ):
            return self._refuse(
                connection,
                http.HTTPStatus.FORBIDDEN,
                "origin",
                f"Origin {origins!r:.60}",
                "403 Forbidden: requests from another site are refused.\n",
            )
        upgrade = [u.lower() for u in request.headers.get_all("Upgrade")]
        embed = None if "websocket" in upgrade else self.admission.redeem(request)
        if embed is False:
            return self._refuse(
                connection, http.HTTPStatus.FORBIDDEN, "embed", "spent or unknown", EMBED_TEXT
            )
        if embed:
            if isinstance(connection, GatedConnection):
                connection.embed = True
            return None
        ok, from_url = self.admission.token_presented(request, port)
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
            cookie = f"{self.admission.cookie_name(port)}={self.admission.token}"
            response.headers["Set-Cookie"] = f"{cookie}; Path=/; HttpOnly; SameSite=Strict"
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
        if session is not None:
            self.uploads.abandon(session)  # viser drops the client's unfinished transfers too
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
        refusal = self.uploads.start(session, now, m)
        return self._drop(session, now, refusal) if refusal else _ENCODER.encode(m)

    def _upload_part(self, session: Session, now: float, m: _UploadPart) -> bytes | None:
        refusal = self.uploads.part(session, m)
        return self._drop(session, now, refusal) if refusal else _ENCODER.encode(m)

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
