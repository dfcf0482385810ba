"""Who may reach the lab: the names it answers to (Host), the pages it serves (Origin), the run's
token (in the URL or its cookie) and the single-use tickets of a framed view.
"""

from __future__ import annotations

import contextlib
import hmac
import http.cookies
import ipaddress
import secrets
import threading
import time
from urllib.parse import parse_qs, parse_qsl, urlencode, urlsplit

from websockets.http11 import Request

from app.web import index_page
from app.web.gate.limits import (
    EMBED_PARAM,
    EMBED_TICKET_S,
    LOOPBACK_NAMES,
    MAX_EMBED_TICKETS,
    TOKEN_PARAM,
)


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


class Admission:
    """The names, origins, token and embed tickets a handshake is checked against.

    Args:
        token: the run's secret; ``None`` turns the token check off (loopback only).
        host: the address the server is bound to; with a wildcard (``0.0.0.0``, ``::``) any
            IP-literal Host is served (an IP literal cannot be rebound), names only if listed.
        extra_hosts: more host names to serve, every ``--allow-host`` (a reverse proxy's
            name, or another name of this machine). Their pages may also come from an
            ``https`` origin of that name on any port (a proxy that terminates TLS).
    """

    def __init__(self, token: str | None, host: str, extra_hosts: tuple[str, ...]) -> None:
        self.token = token
        self.wildcard = host in ("0.0.0.0", "::", "")
        self.hosts = frozenset(
            h.lower().strip("[]") for h in (*LOOPBACK_NAMES, host, *extra_hosts) if h
        )
        self.proxied = frozenset(h.lower().strip("[]") for h in extra_hosts if h)
        self._lock = threading.Lock()
        self._tickets: dict[str, float] = {}  # embed ticket -> monotonic expiry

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

    def redeem(self, request: Request) -> bool | None:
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

    def host_allowed(self, host_header: str) -> bool:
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

    def origin_allowed(self, origin: str, host_header: str) -> bool:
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

    def token_presented(self, request: Request, port: int) -> tuple[bool, bool]:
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
