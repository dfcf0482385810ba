"""The lab and the experiments in a notebook: figures that draw themselves, the live lab's
rows as a DataFrame, the lab framed in a cell (its embed ticket, headers and a real browser),
and no stray server lines printed into cells."""

from __future__ import annotations

import http.client
import time

import pytest
import websockets.exceptions

import robot
from app import Lab
from app.testing.wsclient import ViserClient, wait_for
from app.web.gate import admission, limits
from experiments.report import new_figure
from tests.support.toy_lab import make_lab

PNG = b"\x89PNG\r\n\x1a\n"


def get(lab: Lab, path: str) -> http.client.HTTPResponse:
    conn = http.client.HTTPConnection("127.0.0.1", lab.port, timeout=10)
    conn.request("GET", path)
    response = conn.getresponse()
    response.body = response.read()  # type: ignore[attr-defined]
    conn.close()
    return response


def test_figures_display_in_a_notebook_without_pyplot() -> None:
    """IPython shows an object through its ``_repr_png_``; the experiments' figures are built
    without pyplot, which would otherwise be what turns figure display on."""
    from IPython.core.formatters import PNGFormatter

    fig = new_figure(2.0, 1.5)
    fig.add_subplot().plot([0, 1], [1, 0])
    png = PNGFormatter()(fig)
    assert png is not None and png.startswith(PNG) and len(png) > 1000


def test_the_live_lab_s_rows_come_back_as_a_dataframe(lab: Lab) -> None:
    assert wait_for(lambda: len(lab.loop.spool) >= 10, 10.0)
    df = lab.trace()
    neurons = lab.loop.spool.last(1).neurons
    assert list(df.columns) == list(robot.Trace(neurons).to_pandas().columns)
    assert len(df) >= 10 and df["time_s"].is_monotonic_increasing
    assert "arena" in df.attrs["trisphere"]
    last = lab.trace(rows=5)
    assert len(last) == 5 and last["time_s"].iloc[-1] >= df["time_s"].iloc[-1]
    with pytest.raises(ValueError, match="rows must be >= 0"):
        lab.trace(rows=-1)


def test_an_embed_ticket_opens_one_framable_page_and_nothing_else(lab: Lab) -> None:
    view = lab.show()  # no IPython kernel here: the view itself
    assert "<iframe" in view._repr_html_() and lab.token not in view._repr_html_()
    path = view.src.removeprefix(lab.address)
    page = get(lab, path)
    assert page.status == 200 and b"<html" in page.body
    assert page.getheader("X-Frame-Options") is None
    assert page.getheader("Content-Security-Policy") == (
        "frame-ancestors 'self' http://localhost:* http://127.0.0.1:*"
    )
    assert page.getheader("Set-Cookie") is None
    assert lab.token.encode() in page.body  # for the frame's websocket, inside the frame
    # Single use: the same link again, a made-up one, and the standalone page keep DENY.
    for path_again in (path, "/?embed=made-up"):
        refused = get(lab, path_again)
        assert refused.status == 403 and b"lab.show() again" in refused.body
        assert refused.getheader("X-Frame-Options") == "DENY"
    standalone = get(lab, f"/?token={lab.token}")
    assert standalone.getheader("X-Frame-Options") == "DENY"
    assert standalone.getheader("Content-Security-Policy") == "frame-ancestors 'none'"
    # A ticket opens no websocket: that needs the token.
    ticket = lab.gate.admission.embed_ticket()
    with pytest.raises(websockets.exceptions.InvalidStatus):
        ViserClient(f"{lab.address}/?embed={ticket}")


def test_an_embed_ticket_expires(lab: Lab, monkeypatch) -> None:
    monkeypatch.setattr(admission, "EMBED_TICKET_S", 0.0)
    ticket = lab.gate.admission.embed_ticket()
    time.sleep(0.01)
    assert get(lab, f"/?embed={ticket}").status == 403
    # Tickets are bounded: old ones are dropped, not hoarded.
    monkeypatch.setattr(admission, "EMBED_TICKET_S", 60.0)
    tickets = [lab.gate.admission.embed_ticket() for _ in range(limits.MAX_EMBED_TICKETS + 5)]
    assert get(lab, f"/?embed={tickets[0]}").status == 403
    assert get(lab, f"/?embed={tickets[-1]}").status == 200


def test_no_server_line_is_printed_when_a_lab_stops(capfd) -> None:
    """viser prints "(viser) Server stopped" from its server thread, which in a notebook
    lands in whatever cell runs then."""
    lab = make_lab()
    lab.stop()
    time.sleep(0.3)
    out, err = capfd.readouterr()
    assert "(viser)" not in out + err


@pytest.mark.browser
def test_lab_show_draws_the_live_lab_inside_a_page_of_another_loopback_site(
    browser, lab: Lab
) -> None:
    """The notebook page is served from http://localhost:OTHER, another site than the lab's
    http://127.0.0.1:PORT (no cookie of the lab is sent into its frame): the framed lab loads,
    its websocket connects with the token it was handed, and a switch in the frame drives the
    loop."""
    from app.deps import viser_private
    from tests.support.pages import serve_html

    view = lab.show(height=700)
    html = f"<!doctype html><html><body><h1>notebook</h1>{view._repr_html_()}</body></html>"
    with serve_html(html) as notebook:
        context = browser.new_context(viewport={"width": 1280, "height": 900})
        try:
            page = context.new_page()
            page.goto(notebook.replace("127.0.0.1", "localhost"))
            frame = page.frame_locator("iframe")
            frame.locator("#lab-status").wait_for(timeout=30_000)
            assert wait_for(lambda: len(lab.server.get_clients()) == 1, 10.0)
            switch = viser_private.handle_uuid(lab.gui.switches.boxes["I4"])
            frame.locator(f"[id='{switch}']").click()
            assert wait_for(lambda: lab.loop.latest.network.inputs[3] == 1.0, 10.0)
            # The page that frames it learns nothing of the token: the frame is another origin.
            with pytest.raises(Exception, match="(?i)cross-origin|blocked"):
                page.evaluate("() => document.querySelector('iframe').contentWindow.location.href")
        finally:
            context.close()
    assert lab.gate.counts.get("refused embed", 0) == 0
