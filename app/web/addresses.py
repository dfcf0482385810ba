"""Check the address the lab is asked to listen on before any server starts.

viser moves on to the next port whenever a bind fails, whatever the reason: on an address that
no interface of this machine has, every port fails, and after 1000 attempts the server waits
forever for a start that never comes, deaf to Ctrl-C. A host name that does not resolve can
block in the system resolver for as long as the resolver likes. Both are answered here within
a few seconds, with a one-line :class:`AddressError` that says what is wrong.
"""

from __future__ import annotations

import errno
import ipaddress
import math
import queue
import re
import socket
import threading

RESOLVE_TIMEOUT = 3.0
"""Seconds to wait for the resolver: long enough for a slow DNS server, short enough that a
name that will never resolve does not look like a hung program."""


class AddressError(ValueError):
    """A host or port the lab cannot listen on; the message is one line for the user."""


def _show(host: str, limit: int = 60) -> str:
    """``repr`` of a user-given host, cut short so that the error stays one readable line."""
    text = repr(host)
    return text if len(text) <= limit else text[: limit - 4] + "...'"


def _cut(reason: object, limit: int = 80) -> str:
    """A third party's reason (the resolver's, the idna codec's) on one line of at most
    ``limit`` characters: its length and line breaks are not ours to promise."""
    text = " ".join(str(reason).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def normalize_host(host: str) -> str:
    """``host`` without surrounding spaces and URL brackets (``" [::1] "`` -> ``"::1"``):
    users copy IPv6 addresses out of URLs, brackets and all, and the server adds its own."""
    text = host.strip()
    if text.startswith("[") and text.endswith("]"):
        return text[1:-1]
    return text


_LABEL = re.compile(r"[a-z0-9]([a-z0-9-]{0,61}[a-z0-9])?")


def check_host_name(name: str, what: str = "--allow-host") -> str:
    """``name`` (a name the lab may be reached under) as the gate compares it: lower case,
    without brackets. A name, not a pattern: no port (every port of an allowed name is
    served), no wildcard, no scheme.

    Raises:
        AddressError: ``name`` is not a host name or an IP address; the message names
            ``what`` (the flag or the argument it came from).
    """
    text = normalize_host(str(name)).lower()
    try:
        ipaddress.ip_address(text)
        return text
    except ValueError:
        pass
    labels = text.split(".")
    if not text or len(text) > 253 or not all(_LABEL.fullmatch(label) for label in labels):
        hint = " (give the name without a port: every port is served)" if ":" in text else ""
        raise AddressError(f"{what}: not a host name: {_show(str(name))}{hint}")
    return text


def is_loopback(host: str) -> bool:
    """Whether ``host`` is reachable from this machine only ("localhost", 127.0.0.0/8, ::1,
    also as an IPv4-mapped IPv6 address), so that anything else can be warned about.

    A name other than "localhost" counts as reachable from elsewhere even when it resolves to
    a loopback address now: its answer may change. Check what :func:`bind_address` returned
    to know what is actually bound.
    """
    text = normalize_host(host)
    if text.lower() == "localhost":
        return True
    try:
        address = ipaddress.ip_address(text.partition("%")[0])
    except ValueError:
        return False
    if isinstance(address, ipaddress.IPv6Address) and address.ipv4_mapped is not None:
        address = address.ipv4_mapped
    return address.is_loopback


MAX_NAME = 253
"""Characters of a host name, without a final dot (RFC 1035's 255 octets on the wire)."""

MAX_LABEL = 63
"""Characters of one dot-separated label of a host name (RFC 1035)."""


def _check_name(host: str) -> None:
    """Refuse a name no resolver can answer before asking one, so that the reason is ours
    rather than whatever the codec or the system resolver says of it."""
    name = host[:-1] if host.endswith(".") else host
    if len(name) > MAX_NAME:
        raise AddressError(
            f"not a valid host name: {_show(host)} (longer than {MAX_NAME} characters)"
        )
    if any(len(label) > MAX_LABEL for label in name.split(".")):
        raise AddressError(
            f"not a valid host name: {_show(host)} (a part between dots is longer than "
            f"{MAX_LABEL} characters)"
        )


def _resolve(host: str, timeout: float) -> list[tuple[socket.AddressFamily, tuple]]:
    """``(family, sockaddr)`` of every TCP address of ``host``, in the resolver's order.

    The lookup runs in a daemon thread because ``getaddrinfo`` cannot be interrupted: a thread
    still stuck in it when the program exits is simply dropped.
    """
    _check_name(host)
    answer: queue.Queue[list | BaseException] = queue.Queue(maxsize=1)

    def lookup() -> None:
        try:
            answer.put(socket.getaddrinfo(host, None, type=socket.SOCK_STREAM))
        except Exception as exc:  # handed to the caller, which words it for the user
            answer.put(exc)

    threading.Thread(target=lookup, name="resolve-host", daemon=True).start()
    try:
        result = answer.get(timeout=timeout)
    except queue.Empty:
        raise AddressError(
            f"host {_show(host)} did not resolve within {timeout:g} s; check the name "
            "or give an IP address"
        ) from None
    if isinstance(result, socket.gaierror):
        raise AddressError(f"cannot resolve host {_show(host)}: {_cut(result.strerror)}") from None
    if isinstance(result, BaseException):
        raise AddressError(f"not a valid host name: {_show(host)} ({_cut(result)})") from None
    found: list[tuple[socket.AddressFamily, tuple]] = []
    for family, _type, _proto, _name, sockaddr in result:
        if family in (socket.AF_INET, socket.AF_INET6) and (family, sockaddr) not in found:
            found.append((family, sockaddr))
    if not found:
        raise AddressError(f"host {_show(host)} has no IPv4 or IPv6 address")
    return found


def _bind_error(family: socket.AddressFamily, sockaddr: tuple) -> OSError | None:
    """The error of binding a TCP socket to ``sockaddr`` on a free port, or None if it works."""
    try:
        with socket.socket(family, socket.SOCK_STREAM) as sock:
            sock.bind((sockaddr[0], 0, *sockaddr[2:]))
    except OSError as exc:
        return exc
    return None


def _text(family: socket.AddressFamily, sockaddr: tuple) -> str:
    """The address as the server's own resolver must read it back: numeric, with the zone
    of a link-local IPv6 address (``fe80::1%2``), which the address text alone loses."""
    address = str(sockaddr[0])
    if family == socket.AF_INET6 and len(sockaddr) >= 4 and sockaddr[3] and "%" not in address:
        address = f"{address}%{sockaddr[3]}"
    return address


def bind_address(host: str, timeout: float = RESOLVE_TIMEOUT) -> str:
    """Check ``host`` (a --host value) and return the numeric address to bind.

    The result is the first address of ``host`` that this machine can bind, in the resolver's
    order: "localhost" gives "127.0.0.1" here, "::1" and "[::1]" give "::1", "0.0.0.0" stays
    the wildcard. It is numeric on purpose: binding exactly the address that was checked means
    a name cannot resolve to something else (a public interface, say) between the check and
    the bind. Show the user's own name in URLs; bind this.

    Args:
        host: a host name, an IPv4 or IPv6 address (brackets allowed), surrounding spaces
            ignored.
        timeout: seconds to wait for the resolver.

    Raises:
        AddressError: ``host`` is empty, does not resolve (or not within ``timeout``), or
            none of its addresses can be bound on this machine.
    """
    if not (timeout > 0 and math.isfinite(timeout)):
        raise ValueError(f"timeout must be a positive number of seconds, got {timeout!r}")
    name = normalize_host(host)
    if not name:
        raise AddressError(
            "an empty host would listen on every interface; say 0.0.0.0 if you mean that"
        )
    candidates = _resolve(name, timeout)
    errors: list[tuple[str, OSError]] = []
    for family, sockaddr in candidates:
        error = _bind_error(family, sockaddr)
        if error is None:
            return _text(family, sockaddr)
        errors.append((_text(family, sockaddr), error))
    address, error = errors[0]
    where = address if address == name else f"{address} (from {_show(name)})"
    if error.errno == errno.EADDRNOTAVAIL:
        reason = "no interface of this machine has that address"
    elif error.errno == errno.EAFNOSUPPORT:
        reason = "IPv6 is not available on this machine"
    else:
        reason = (error.strerror or str(error)).lower()
    more = f" (nor any of its {len(errors) - 1} other addresses)" if len(errors) > 1 else ""
    raise AddressError(f"cannot listen on {where}: {reason}{more}")


def check_port(address: str, port: int) -> None:
    """Refuse a port that cannot be served for any reason other than being busy.

    A busy port is left to the server, which moves on to the next free one and says so; any
    other failure (a port number out of range, a privileged port without the right to it)
    would make it try the next thousand ports in vain, or land on an unexpected one.

    Args:
        address: a numeric address, as :func:`bind_address` returns it.
        port: 0 (any free port) to 65535.

    Raises:
        AddressError: the port is out of range or cannot be bound on ``address``.
    """
    if not 0 <= port <= 65535:
        raise AddressError(f"port must be in 0..65535 (0 = any free port), not {port}")
    if port == 0:
        return
    family = socket.AF_INET6 if ":" in address else socket.AF_INET
    try:
        with socket.socket(family, socket.SOCK_STREAM) as sock:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind((address, port))
    except OSError as exc:
        if exc.errno == errno.EADDRINUSE:
            return
        if exc.errno == errno.EACCES:
            raise AddressError(
                f"cannot listen on port {port}: permission denied (ports below 1024 usually "
                "need administrator rights; try 8080)"
            ) from None
        reason = (exc.strerror or str(exc)).lower()
        raise AddressError(f"cannot listen on {address} port {port}: {reason}") from None
