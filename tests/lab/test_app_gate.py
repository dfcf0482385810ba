"""The gate in front of viser, tried as an attacker would: raw HTTP requests and a websocket
client that sends what no page would (``app.testing.wsclient``).

Each test names the defect it guards against. The lab runs the toy simulation of
``tests.support.toy_lab`` on a free port.
"""

from __future__ import annotations

import contextlib
import dataclasses
import http.client
import logging
import socket
import threading
import time

import msgspec
import pytest
import viser
import websockets.exceptions

from app import Lab
from app.deps import viser_private
from app.testing.wsclient import CAMERA, SilentClient, ViserClient, wait_for
from app.ui.switches import SWITCHES
from app.web.gate import connection, hook, limits, messages, policy
from tests.support.http import get, tunnel
from tests.support.toy_lab import asyncio_errors, make_lab

I3_SWITCH, I5_SWITCH = SWITCHES["I3"][0], SWITCHES["I5"][0]


def page_with_token(
    lab: Lab, path: str, headers: dict[str, str] | None = None
) -> http.client.HTTPResponse:
    """The page as a browser gets it with the token in its URL: the redirect to the URL without
    it (which sets the cookie), followed with that cookie and the same headers."""
    moved = get(lab, path, headers)
    assert moved.status == 302, (moved.status, moved.body[:200])
    location, cookie = moved.getheader("Location"), moved.getheader("Set-Cookie")
    assert lab.token not in location and cookie is not None
    return get(lab, location, {**(headers or {}), "Cookie": cookie.split(";")[0]})


def refused_status(connect) -> int:
    """The HTTP status with which the server refused a websocket handshake."""
    with pytest.raises(websockets.exceptions.InvalidStatus) as info:
        connect()
    return info.value.response.status_code


def mode_follows_i3(lab: Lab, client: ViserClient) -> bool:
    """I3 still drives the lab through this client: legs, then wheels again."""
    i3 = client.find_gui(I3_SWITCH)
    client.set_value(i3, True)
    legs = wait_for(lambda: lab.loop.latest.mode == "legged")
    client.set_value(i3, False)
    return legs and wait_for(lambda: lab.loop.latest.mode == "wheeled")


# -- who may connect ---------------------------------------------------------------------------


def test_the_page_needs_the_token_and_gets_a_cookie(lab: Lab) -> None:
    refused = get(lab, "/")
    assert refused.status == 403
    assert b"trisphere serve" in refused.body and b"?token=" in refused.body
    assert get(lab, "/?token=wrong").status == 403
    # With the token in its URL, the page is the same URL without it, and the cookie.
    moved = get(lab, f"/?token={lab.token}&fixedDpr=0.5")
    assert moved.status == 302 and moved.getheader("Location") == "/?fixedDpr=0.5"
    assert lab.token not in moved.getheader("Location") and lab.token not in moved.body.decode()
    cookie = moved.getheader("Set-Cookie")
    assert cookie is not None
    assert f"trisphere-token-{lab.port}={lab.token}" in cookie
    assert "HttpOnly" in cookie and "SameSite=Strict" in cookie
    assert get(lab, f"/?token={lab.token}").getheader("Location") == "/"
    # Only the page is redirected, and to itself: a path naming another host does not lead there.
    assert get(lab, f"//evil.example/?token={lab.token}").getheader("Location") == "/"
    assert get(lab, f"/assets/x.js?token={lab.token}").getheader("Location") is None
    # The cookie alone lets the page load again (a reload without the token in the URL).
    again = get(lab, "/", {"Cookie": f"trisphere-token-{lab.port}={lab.token}"})
    assert again.status == 200
    assert get(lab, "/", {"Cookie": f"trisphere-token-{lab.port}=nope"}).status == 403


def test_every_response_forbids_framing(lab: Lab) -> None:
    for response in (get(lab, "/"), get(lab, f"/?token={lab.token}")):
        assert response.getheader("X-Frame-Options") == "DENY"
        assert response.getheader("Content-Security-Policy") == "frame-ancestors 'none'"
        assert response.getheader("Referrer-Policy") == "no-referrer"


def test_websocket_needs_the_token_in_the_url_or_the_cookie(lab: Lab) -> None:
    assert refused_status(lambda: ViserClient(lab.port)) == 403
    assert refused_status(lambda: ViserClient(f"{lab.address}/?token=x{lab.token}")) == 403
    with ViserClient(lab.url) as client:
        assert mode_follows_i3(lab, client)
    cookie = {"Cookie": f"trisphere-token-{lab.port}={lab.token}"}
    with ViserClient(lab.address, headers=cookie) as client:
        assert client.find_gui(I3_SWITCH)


def test_cross_site_websocket_is_refused_even_with_the_token(lab: Lab) -> None:
    for origin in ("http://evil.example", "null", f"http://127.0.0.1:{lab.port + 1}"):
        assert refused_status(lambda o=origin: ViserClient(lab.url, origin=o)) == 403
    # The lab's own page is its origin.
    with ViserClient(lab.url, origin=f"http://127.0.0.1:{lab.port}") as client:
        assert client.find_gui("I1 left IR")
    with ViserClient(
        lab.url, origin=f"http://localhost:{lab.port}", host_header=f"localhost:{lab.port}"
    ) as client:
        assert client.find_gui("I1 left IR")
    assert lab.gate.counts["refused origin"] == 3


def test_dns_rebinding_is_refused(lab: Lab) -> None:
    """A name the attacker controls, resolving to 127.0.0.1, reaches the lab's socket with its
    own Host header: refused for the page and for the websocket, token or not."""
    host = f"evil.example:{lab.port}"
    assert get(lab, f"/?token={lab.token}", {"Host": host}).status == 403
    assert refused_status(lambda: ViserClient(lab.url, host_header=host)) == 403
    for name in ("localhost", "127.0.0.1", "[::1]"):
        # Accepted: the page's address without the token, and the cookie.
        assert get(lab, f"/?token={lab.token}", {"Host": f"{name}:{lab.port}"}).status == 302


def test_an_ssh_tunnel_on_another_port_is_served_with_the_token(lab: Lab) -> None:
    """``ssh -L 9000:localhost:8080`` delivers the browser's ``Host: localhost:9000`` (and its
    Origin) to the lab's port: a loopback name on any port is served, still only with the
    token, and the origin must still be the one the Host names."""
    port = lab.port + 1000
    for name in ("localhost", "127.0.0.1", "[::1]"):
        host = f"{name}:{port}"
        assert page_with_token(lab, f"/?token={lab.token}", {"Host": host}).status == 200, host
        assert get(lab, "/", {"Host": host}).status == 403, host  # no token
        with ViserClient(lab.url, origin=f"http://{host}", host_header=host) as client:
            assert client.find_gui(I3_SWITCH)
    host = f"localhost:{port}"
    assert refused_status(lambda: ViserClient(lab.address, host_header=host)) == 403
    # The page of another loopback port is another origin, tunnel or not.
    origin = f"http://localhost:{port + 1}"
    assert refused_status(lambda: ViserClient(lab.url, origin=origin, host_header=host)) == 403


def test_the_page_and_its_websocket_work_through_a_tunnel(lab: Lab) -> None:
    """Through a relay on another port, as through ``ssh -L``, the client sends the relay's
    own Host and Origin; with the token the page loads and its websocket drives the robot."""
    with tunnel(lab.port) as port:
        url = f"http://localhost:{port}/?token={lab.token}"
        conn = http.client.HTTPConnection("localhost", port, timeout=10)
        conn.request("GET", f"/?token={lab.token}")
        moved = conn.getresponse()
        moved.read()
        assert moved.status == 302 and moved.getheader("Location") == "/"
        cookie = moved.getheader("Set-Cookie").split(";")[0]
        conn.request("GET", "/", headers={"Cookie": cookie})
        page = conn.getresponse()
        assert page.status == 200 and b"<html" in page.read()
        conn.close()
        with ViserClient(url, origin=f"http://localhost:{port}") as client:
            assert mode_follows_i3(lab, client)
        assert refused_status(lambda: ViserClient(f"http://localhost:{port}/")) == 403


def test_an_allowed_name_is_served_and_an_unlisted_one_refused() -> None:
    """``--allow-host`` (a reverse proxy, which may terminate TLS): the allowed name, on any
    port, from its http or https origin, with the token; a name not listed stays refused, and
    so does a rebound name that merely ends like the allowed one."""
    lab = make_lab(allow_hosts=("lab.proxy.example",))
    try:
        for host in ("lab.proxy.example", "lab.proxy.example:443", "LAB.proxy.example:8443"):
            assert page_with_token(lab, f"/?token={lab.token}", {"Host": host}).status == 200
        assert get(lab, "/", {"Host": "lab.proxy.example"}).status == 403  # token still needed
        for origin in ("https://lab.proxy.example", "http://lab.proxy.example:8000"):
            with ViserClient(lab.url, origin=origin, host_header="lab.proxy.example") as c:
                assert c.find_gui(I3_SWITCH)
        # A proxy that rewrites the Host to the lab's own address keeps the page's origin.
        own = f"127.0.0.1:{lab.port}"
        with ViserClient(lab.url, origin="https://lab.proxy.example", host_header=own) as c:
            assert c.find_gui(I3_SWITCH)
        for host in ("other.example", "evil.lab.proxy.example", "lab.proxy.example.evil"):
            assert get(lab, f"/?token={lab.token}", {"Host": host}).status == 403, host
        for origin in ("https://evil.example", "ftp://lab.proxy.example"):
            assert (
                refused_status(
                    lambda o=origin: ViserClient(lab.url, origin=o, host_header="lab.proxy.example")
                )
                == 403
            ), origin
    finally:
        lab.stop()
    with pytest.raises(ValueError, match="allow_hosts: not a host name"):
        Lab(port=0, allow_hosts=("*.example",))
    with pytest.raises(ValueError, match="without a port"):
        Lab(port=0, allow_hosts="proxy.example:443")


def test_without_token_only_on_loopback_and_still_same_origin() -> None:
    with pytest.raises(ValueError, match="loopback"):
        Lab(host="0.0.0.0", port=0, require_token=False)
    lab = make_lab(require_token=False)
    try:
        assert lab.token is None and lab.url == lab.address
        assert get(lab, "/").status == 200
        with ViserClient(lab.port) as client:
            assert mode_follows_i3(lab, client)
        assert refused_status(lambda: ViserClient(lab.port, origin="http://evil.example")) == 403
        assert get(lab, "/", {"Host": f"evil.example:{lab.port}"}).status == 403
    finally:
        lab.stop()


def test_connections_are_capped() -> None:
    lab = make_lab(max_connections=3)
    clients = []
    try:
        clients = [ViserClient(lab.url, keep=False) for _ in range(3)]
        assert refused_status(lambda: ViserClient(lab.url, keep=False)) == 503
        clients.pop().close()
        assert wait_for(lambda: lab.gate.connections == 2)
        clients.append(ViserClient(lab.url, keep=False))
        assert lab.gate.connections == 3
    finally:
        for c in clients:
            c.close()
        lab.stop()


# -- what a connected client may send ----------------------------------------------------------


@pytest.mark.parametrize("key", ["update_cb", "sync_cb", "removed", "gui_api", "disabled"])
def test_updates_of_anything_but_the_value_are_dropped(lab: Lab, key: str) -> None:
    """viser 1.1.1 writes any key of an update onto the control's state: one message used to
    disconnect I3 from the lab for every tab, break I5 or kill Speed."""
    with ViserClient(lab.url) as attacker, ViserClient(lab.url) as user:
        for label, value in ((I3_SWITCH, True), (I5_SWITCH, True), ("Speed", 1.0)):
            uuid = attacker.find_gui(label)
            attacker.send({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {key: None}})
            attacker.send(
                {"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value, key: 1}}
            )
        time.sleep(0.5)
        assert mode_follows_i3(lab, user)
        i5, speed = user.find_gui(I5_SWITCH), user.find_gui("Speed")
        user.set_value(i5, True)
        user.set_value(speed, 2.0)
        assert wait_for(
            lambda: lab.loop.latest.network.inputs[4] == 1.0 and lab.loop.latest.clock.speed == 2.0
        )
        assert lab.gate.counts["GUI update of other properties than value"] == 6


def test_updates_before_the_handshake_are_dropped(lab: Lab) -> None:
    with ViserClient(lab.url) as user:
        i3 = user.find_gui(I3_SWITCH)
        i1 = user.find_gui("I1 left IR")
        user.clear()
        sneaky = ViserClient(lab.url, handshake=False)
        try:
            sneaky.set_value(i3, True)
            sneaky.set_value(i1, "nan")
            time.sleep(1.0)
            assert lab.loop.latest.mode == "wheeled" and lab.loop.latest.network.inputs[0] == -1.0
            assert user.updates_for(i3) == [] and user.updates_for(i1) == []
            assert lab.gate.counts["GUI update before the handshake"] == 2
        finally:
            sneaky.close()


def test_values_are_validated_before_any_other_tab_sees_them(lab: Lab) -> None:
    with ViserClient(lab.url) as client, ViserClient(lab.url) as other:
        i1, arena = client.find_gui("I1 left IR"), client.find_gui("Arena")
        checkbox = client.find_gui("IR sensors drive I1/I2")
        time.sleep(0.3)
        other.clear()
        for bad in (float("nan"), float("inf"), "abc", None, [1.0], {"x": 1}, True):
            client.set_value(i1, bad)
        client.set_value(arena, "moon")
        client.set_value(checkbox, "false")  # bool("false") would be True
        client.set_value("no-such-element", 1.0)
        time.sleep(0.5)
        assert other.updates_for(i1) == [] and other.updates_for(arena) == []
        assert other.updates_for(checkbox) == []
        snap = lab.loop.latest
        assert (
            snap.network.inputs[0] == -1.0
            and snap.settings.arena == "flat"
            and not snap.network.autonomous
        )
        client.set_value(i1, 1e300)  # clamped, and every tab sees the clamped value
        assert wait_for(lambda: other.updates_for(i1)[-1:] == [{"value": 1.0}])
        assert wait_for(lambda: lab.loop.latest.network.inputs[0] == 1.0)
        client.set_value(checkbox, True)  # I1/I2 are now the sensors': their sliders disabled
        assert wait_for(lambda: lab.loop.latest.network.autonomous)
        assert wait_for(lambda: lab.gui.inputs["I1"].disabled)
        client.set_value(i1, -0.3)
        time.sleep(0.3)
        assert all(u.get("value") != -0.3 for u in other.updates_for(i1))


def test_other_messages_are_dropped_without_a_traceback(
    lab: Lab, caplog: pytest.LogCaptureFixture, capfd: pytest.CaptureFixture[str]
) -> None:
    caplog.set_level(logging.WARNING)
    with ViserClient(lab.url) as client:
        i1 = client.find_gui("I1 left IR")
        client.send({"type": "ShareUrlRequest"})
        client.send({"type": "FileTransferStartUpload", "source_component_uuid": "x"})
        client.send({"type": "ViewerCameraMessage", "wxyz": "nope"})
        bad_camera = dict(CAMERA, fov=float("nan"))
        client.send(bad_camera)
        client.send({"no": "type"})
        client.send([1, 2, 3])
        client.ws.send(b"\xc1\xc1 not msgpack")
        client.ws.send("a text frame")
        client.send({"type": "GuiUpdateMessage", "uuid": 7, "updates": {"value": 1}})
        time.sleep(0.5)
        client.set_value(i1, -0.5)  # the connection still works
        assert wait_for(lambda: lab.loop.latest.network.inputs[0] == -0.5)
    assert viser_private.share_tunnel(lab.server) is None
    out, err = capfd.readouterr()
    assert "Traceback" not in out + err + caplog.text
    assert not asyncio_errors(caplog)
    assert sum(lab.gate.counts.values()) >= 9


def test_oversized_messages_close_the_connection(lab: Lab) -> None:
    with ViserClient(lab.url) as user:
        big = ViserClient(lab.url)
        try:
            uuid = big.find_gui("I1 left IR")
            big.send(
                {"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": "x" * 100_000}}
            )
            assert wait_for(lambda: big.ws.close_code == 1009)
        finally:
            big.close()
        assert mode_follows_i3(lab, user)


def test_a_flood_is_cut_off_and_logged_once_per_second(
    lab: Lab, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.WARNING, logger="app.web.gate")
    with ViserClient(lab.url) as user:
        flooder = ViserClient(lab.url, keep=False)
        try:
            i2 = flooder.find_gui("I2 right IR")
            payload = msgspec.msgpack.encode(
                {"type": "GuiUpdateMessage", "uuid": i2, "updates": {"value": 0.5}}
            )
            sent = 0
            start = time.monotonic()
            with pytest.raises(websockets.exceptions.ConnectionClosed):
                while time.monotonic() - start < 5.0:
                    flooder.ws.send(payload)
                    sent += 1
            assert flooder.ws.close_code in (1006, 1008)  # cut off, with or without a close frame
        finally:
            flooder.close()
        elapsed = time.monotonic() - start
        assert sent >= limits.KICK_AFTER_DROPS
        assert mode_follows_i3(lab, user)
    lines = [
        r
        for r in caplog.records
        if r.name.startswith("app.web.gate") and "dropped" in r.getMessage()
    ]
    assert 1 <= len(lines) <= elapsed + 2  # one line per client per second, with a count
    assert "over the message rate limit" in lines[-1].getMessage()
    assert lab.loop.latest.network.inputs[1] == 0.5  # what got through was applied, once per period


# -- the gate and the pinned viser ---------------------------------------------------------------


def test_the_gate_speaks_the_pinned_viser_format() -> None:
    """The gate parses viser's private message format; a viser upgrade that changes it must
    fail here, not open the lab."""
    assert viser.__version__ == "1.1.1"
    camera_fields = [f.name for f in dataclasses.fields(viser_private.CameraMessage)]
    assert camera_fields == list(messages._Camera.__struct_fields__)
    update_fields = [f.name for f in dataclasses.fields(viser_private.GuiUpdateMessage)]
    assert update_fields == list(messages._GuiUpdate.__struct_fields__)
    for theirs, ours in (
        (viser_private.UploadStartMessage, messages._UploadStart),
        (viser_private.FilePartMessage, messages._UploadPart),
    ):
        assert [f.name for f in dataclasses.fields(theirs)] == list(ours.__struct_fields__)
    # A message as viser itself serialises it decodes through the gate.
    message = viser_private.GuiUpdateMessage("abc", {"value": 0.25})
    raw = msgspec.msgpack.encode({"type": "GuiUpdateMessage", **message.as_serializable_dict([])})
    decoded = messages._DECODER.decode(raw)
    assert decoded.uuid == "abc" and decoded.updates == {"value": 0.25}
    # viser still builds its server through the call the gate hooks into.
    assert "websockets.asyncio.server.serve(" in viser_private.serving_source()


def test_the_gate_is_in_front_of_every_lab(lab: Lab) -> None:
    assert lab.gate.installed
    # Without the gate's hook, starting refuses rather than serving ungated.
    g = policy.Gate(token="t")
    with pytest.raises(RuntimeError, match="gate"):
        hook.start_viser(g, _NoServer)


class _NoServer:
    def __init__(self) -> None:
        pass

    def stop(self) -> None:
        pass


def test_a_slow_connection_attempt_does_not_block_others(lab: Lab) -> None:
    silent = socket.create_connection(("127.0.0.1", lab.port))  # never sends a request
    try:
        done = threading.Event()

        def connect() -> None:
            with ViserClient(lab.url, keep=False):
                done.set()

        threading.Thread(target=connect, daemon=True).start()
        assert done.wait(5.0)
    finally:
        silent.close()


def rss_mb() -> float:
    import os

    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


def test_download_spam_from_a_page_that_never_reads(lab: Lab) -> None:
    """100 presses of "Download traces" from a client that reads nothing used to queue 100
    copies of the traces in the server (+660 MB, never returned)."""
    import numpy as np

    import neuro
    from robot import trace as tr

    spool = lab.loop.spool
    trace = tr.Trace(tr.neuron_columns(neuro.Controller(optional_synapses=True).neurons))
    values = np.random.default_rng(1).uniform(-1, 1, (30_000, len(trace.columns)))
    for row in values:  # ~27 MB of CSV that compresses no better than traces do
        trace._append()[0][:] = row
    trace["mode"][:] = 2
    spool.write(trace)
    size, _ = spool.stream_csv()
    assert size > 15e6
    downloads = lab.gui.downloads
    downloads.lag_timeout_s = 2.0
    with ViserClient(lab.url) as reader:
        button = reader.find_gui("Download traces (CSV)")
    before = rss_mb()
    silent = SilentClient(lab.url)
    try:
        peak = 0
        for _ in range(100):
            silent.send({"type": "GuiUpdateMessage", "uuid": button, "updates": {"value": True}})
            time.sleep(0.01)
            peak = max(peak, downloads.active)
        assert wait_for(lambda: downloads.abandoned == 1, 10.0)
        grown = rss_mb() - before
        assert peak == 1 and downloads.completed == 0
        assert grown < 50, f"server memory grew by {grown:.0f} MB"
    finally:
        silent.close()
    # A page that reads gets the whole file.
    with ViserClient(lab.url) as reader:
        reader.set_value(button, True)
        assert wait_for(lambda: downloads.completed == 1, 30.0)

        def received() -> int:  # "completed" means sent; the last part may still be in flight
            with reader._lock:
                parts = [m for m in reader.messages if m.get("type") == "FileTransferPart"]
            return sum(len(m["content"]) for m in parts)

        assert wait_for(lambda: received() >= size, 10.0), f"{received()} of {size} bytes"


# -- messages that once put a traceback in the log or held a slot for good -------------------


def test_unknown_fields_and_nesting_are_dropped_before_viser(
    lab: Lab, caplog: pytest.LogCaptureFixture, capfd: pytest.CaptureFixture[str]
) -> None:
    caplog.set_level(logging.WARNING)
    with ViserClient(lab.url) as client:
        i1 = client.find_gui("I1 left IR")
        client.send({**CAMERA, "extra": 1})  # viser's own decoder fails on unknown fields
        # A value nested 2000 lists deep (msgpack 0x91: an array of one), about 2 KB.
        flat = msgspec.msgpack.encode(
            {"type": "GuiUpdateMessage", "uuid": i1, "updates": {"value": 0}}
        )
        client.ws.send(flat[:-1] + b"\x91" * 2000 + b"\x00")
        client.send({"type": "GuiUpdateMessage", "uuid": i1, "updates": {"value": 0.1}, "x": 1})
        time.sleep(0.5)
        client.set_value(i1, -0.25)
        assert wait_for(lambda: lab.loop.latest.network.inputs[0] == -0.25)
    out, err = capfd.readouterr()
    assert "Traceback" not in out + err + caplog.text
    assert lab.gate.counts["ViewerCameraMessage"] == 1
    # The nested one is refused by type before it is parsed; naming it for the log needs an
    # untyped parse, which hits the nesting limit, so the log calls it undecodable.
    assert lab.gate.counts["GuiUpdateMessage"] == 1 and lab.gate.counts["undecodable"] == 1


def test_malformed_handshakes_get_one_line_not_a_traceback(
    lab: Lab, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.WARNING)
    with socket.create_connection(("127.0.0.1", lab.port), timeout=10) as sock:
        sock.sendall(
            (
                f"GET /?token={lab.token} HTTP/1.1\r\nHost: 127.0.0.1:{lab.port}\r\n"
                "Upgrade: websocket\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n"
            ).encode()
        )
        assert sock.recv(100).startswith(b"HTTP/1.1 400")
    assert "Traceback" not in caplog.text
    # Host forms no browser sends: junk after the name, a bare IPv6 address, a port too long.
    for host in ("[localhost]evil.com", "localhost:evil", "::1", "localhost:1234567"):
        assert get(lab, f"/?token={lab.token}", {"Host": host}).status == 403, host


def test_silent_and_stalled_clients_lose_their_slot(lab: Lab, monkeypatch) -> None:
    """30 clients that never send their handshake, or never read, used to hold their
    connection slots for good: a token holder could lock everyone else out."""
    monkeypatch.setattr(connection, "HANDSHAKE_TIMEOUT_S", 1.0)
    monkeypatch.setattr(connection, "STALLED_S", 2.0)
    mute = SilentClient(lab.url, handshake=False)
    stalled = SilentClient(lab.url)
    try:
        assert wait_for(lambda: lab.gate.connections == 2, 2.0)
        assert wait_for(lambda: lab.gate.connections == 1, 5.0)  # the mute one is gone
        # The one that never reads stops taking the scene and plots once its socket buffers
        # are full: 11 s with seven plots, 20 s with the two default ones (fewer bytes a second).
        assert wait_for(lambda: lab.gate.connections == 0, 45.0)
    finally:
        mute.close()
        stalled.close()


def test_a_ping_flood_is_cut_off(lab: Lab) -> None:
    with SilentClient(lab.url) as flooder:
        ping = bytes([0x89, 0x80]) + b"\0\0\0\0"  # an empty masked ping frame
        with pytest.raises(OSError):
            for _ in range(200):
                flooder.sock.sendall(ping * 100)
                time.sleep(0.001)
            time.sleep(0.5)
            flooder.sock.sendall(ping)
            flooder.sock.recv(1 << 20)
            flooder.sock.sendall(ping)
    assert wait_for(lambda: lab.gate.connections == 0, 3.0)


def test_reconnecting_in_a_loop_is_slowed_down(lab: Lab, caplog) -> None:
    """Each new websocket is sent the whole scene; a client reconnecting in a loop gets 429
    beyond CONNECT_RATE_PER_S, and its refusals and drops stay within the log's budget."""
    caplog.set_level(logging.WARNING, logger="app.web.gate")
    # A connection takes this machine about 1/20 s, as long as the refill at the lab's rate
    # gives back: a slower refill shows the limit whatever the machine's speed.
    lab.gate._connect_rate.rate = 2.0
    statuses = []
    start = time.monotonic()
    for _ in range(int(limits.CONNECT_BURST) + 30):
        try:
            with SilentClient(lab.url, handshake=False) as client:
                client.send({**CAMERA, "extra": 1})  # one dropped message per connection
            statuses.append(101)
        except ConnectionError as exc:
            statuses.append(429 if "429" in str(exc) else 0)
    elapsed = time.monotonic() - start
    assert statuses.count(429) >= 10 and 0 not in statuses
    lines = [r for r in caplog.records if r.name.startswith("app.web.gate")]
    assert len(lines) <= limits.LOG_BURST + limits.LOG_LINES_PER_S * (elapsed + 2)


# -- uploads: only network files, to the upload button, within limits ----------------------------


def network_bytes(**edits: object) -> bytes:
    import neuro

    return neuro.files.dumps(neuro.Controller(**edits)).encode()


def upload_states(lab: Lab) -> int:
    """Transfers viser is holding in memory (each up to a file)."""
    return len(lab.server.gui._current_file_upload_states)


def test_a_network_file_uploads_through_the_gate(lab: Lab) -> None:
    with ViserClient(lab.url) as page:
        button = page.find_gui("Upload network (TOML)")
        page.upload(button, "net.toml", network_bytes(weights={("H1", "H1"): 2.0}))
        assert wait_for(lambda: lab.loop.latest.network.controller_name == "network, 1 edit")
        assert lab.loop.sim.controller.weight("H1", "H1") == 2.0
    assert upload_states(lab) == 0 and lab.gate.uploads.in_flight == 0


def test_oversize_and_foreign_uploads_are_refused_and_never_crash_the_lab(
    lab: Lab, caplog: pytest.LogCaptureFixture, capfd: pytest.CaptureFixture[str]
) -> None:
    caplog.set_level(logging.WARNING)
    name = lab.loop.latest.network.controller_name
    good = network_bytes(weights={("H1", "H1"): 2.0})
    with ViserClient(lab.url) as page, ViserClient(lab.url) as user:
        button = page.find_gui("Upload network (TOML)")
        slider = page.find_gui("I1 left IR")
        # Too large, declared or for the control; to a control that takes no file; to none.
        page.upload(button, "big.toml", good, size=2_000_000)
        page.upload(button, "big.toml", b"#" * 1000, size=1_000_001)
        page.upload(slider, "net.toml", good)
        page.upload("no-such-button", "net.toml", good)
        time.sleep(0.5)
        counts = dict(lab.gate.counts)
        assert counts["upload refused"] == 4
        assert counts["upload part of no transfer in progress"] == 4
        # Parts that do not belong to the transfer: another id, another size, twice, late.
        transfer = "t-1"
        page.send(
            {
                "type": "FileTransferStartUpload",
                "source_component_uuid": button,
                "transfer_uuid": transfer,
                "filename": "x.toml",
                "mime_type": "",
                "size_bytes": len(good),
                "part_count": 1,
            }
        )

        def part(content: bytes, index: int = 0, tid: str = transfer) -> dict:
            return {
                "type": "FileTransferPart",
                "source_component_uuid": button,
                "transfer_uuid": tid,
                "part_index": index,
                "content": content,
            }

        page.send(part(good, tid="t-other"))
        page.send(part(good[:-1]))
        page.send(part(good, index=1))
        page.upload(button, "second.toml", good)  # one transfer at a time
        time.sleep(0.5)
        assert lab.loop.latest.network.controller_name == name  # nothing arrived whole
        assert lab.gate.counts["upload refused"] == 5  # "another one is in progress"
        page.send(part(good))  # the transfer's own part completes it
        assert wait_for(lambda: lab.loop.latest.network.controller_name == "network, 1 edit")
        page.send(part(good))  # a part after the end
        # A file declared in the wrong number of parts is refused at the start.
        page.send(
            {
                "type": "FileTransferStartUpload",
                "source_component_uuid": button,
                "transfer_uuid": "t-2",
                "filename": "x.toml",
                "mime_type": "",
                "size_bytes": 10,
                "part_count": 3,
            }
        )
        time.sleep(0.3)
        assert any("declared in 3 parts" in k for k in lab.gate.counts)
        assert mode_follows_i3(lab, user)
        assert upload_states(lab) == 0
    out, err = capfd.readouterr()
    assert "Traceback" not in out + err + caplog.text
    assert not asyncio_errors(caplog)


def test_a_large_message_that_is_not_an_upload_part_closes_the_connection(lab: Lab) -> None:
    with ViserClient(lab.url) as user:
        big = ViserClient(lab.url)
        try:
            button = big.find_gui("Upload network (TOML)")
            big.send(  # larger than any message but a part, within a second's bytes
                {"type": "GuiUpdateMessage", "uuid": button, "updates": {"value": "x" * 150_000}}
            )
            assert wait_for(lambda: big.ws.close_code == 1009)
        finally:
            big.close()
        assert mode_follows_i3(lab, user)


def test_uploads_are_limited_per_client_and_over_the_lab(lab: Lab) -> None:
    good = network_bytes()
    with ViserClient(lab.url) as page:
        button = page.find_gui("Upload network (TOML)")
        for i in range(int(limits.UPLOAD_BURST) + 2):
            page.upload(button, f"n{i}.toml", good)
        time.sleep(0.5)
        assert lab.gate.counts[f"over {limits.UPLOADS_PER_MINUTE} uploads a minute"] == 2
    # Unfinished transfers: one per client, a few over the lab, and freed when a page leaves.
    pages = [ViserClient(lab.url) for _ in range(limits.MAX_UPLOADS_IN_FLIGHT + 1)]
    try:
        for p in pages:
            p.upload(p.find_gui("Upload network (TOML)"), "half.toml", good, size=len(good) + 1)
            time.sleep(0.1)
        time.sleep(0.3)
        assert lab.gate.uploads.in_flight == limits.MAX_UPLOADS_IN_FLIGHT
        assert upload_states(lab) <= limits.MAX_UPLOADS_IN_FLIGHT
        assert lab.gate.counts["upload refused"] == 1  # the lab is receiving other files
    finally:
        for p in pages:
            p.close()
    assert wait_for(lambda: lab.gate.uploads.in_flight == 0)
    assert wait_for(lambda: upload_states(lab) == 0)


def test_a_megabyte_upload_passes_whole_and_a_byte_flood_is_cut(
    lab: Lab, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.WARNING, logger="app.web.gate")
    with ViserClient(lab.url) as page:
        button = page.find_gui("Upload network (TOML)")
        # A page's allowance grows by MAX_BYTES_PER_S up to one upload; here it is full.
        for session in lab.gate._sessions.values():
            session.received.tokens = session.received.burst
            session.inflated.tokens = session.inflated.burst  # the same after decompression
        page.upload(button, "huge.toml", b"# " + b"x" * (limits.MAX_UPLOAD_BYTES - 2))  # 2 parts

        def refused() -> list[dict]:
            with page._lock:
                return [
                    m["props"]
                    for m in page.messages
                    if m.get("type") == "NotificationShowMessage"
                    and m["props"]["title"] == "Network file refused"
                ]

        assert wait_for(lambda: bool(refused()), 10.0)  # it arrived, and is no network
        assert refused()[0]["body"].startswith("huge.toml: ")
        assert lab.gate.uploads.in_flight == 0 and upload_states(lab) == 0
    flood = ViserClient(lab.url)
    try:  # a new connection has a second's allowance of bytes, not an upload's
        button = flood.find_gui("Upload network (TOML)")
        with contextlib.suppress(Exception):
            flood.upload(button, "huge.toml", b"x" * limits.MAX_UPLOAD_BYTES)
        assert wait_for(lambda: not flood._thread.is_alive(), 5.0)  # disconnected
    finally:
        flood.close()
    assert "kB a second" in caplog.text
    assert wait_for(lambda: lab.gate.uploads.in_flight == 0 and upload_states(lab) == 0)


def test_writes_to_lost_connections_log_at_most_a_line_a_second():
    import logging

    from app.web.gate.hook import _LostWritesFilter

    f = _LostWritesFilter()

    def record(msg):
        return logging.LogRecord("asyncio", logging.WARNING, __file__, 1, msg, (), None)

    passed = [f.filter(record("socket.send() raised exception.")) for _ in range(500)]
    assert sum(passed) == 1
    assert f.filter(record("something else"))
