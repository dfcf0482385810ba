"""The lab through an SSH-style tunnel in a real browser: chromium opens the lab on another
port of localhost, as ``ssh -L 9000:localhost:8080`` serves it, with the run's token."""

from __future__ import annotations

import pytest

from app import Lab
from app.testing.wsclient import wait_for
from tests.support.http import tunnel

pytestmark = pytest.mark.browser


def test_the_lab_works_through_a_tunnel_on_another_port(browser, lab: Lab) -> None:
    with tunnel(lab.port) as port:
        context = browser.new_context()
        try:
            page = context.new_page()
            response = page.goto(f"http://localhost:{port}/?token={lab.token}")
            assert response is not None and response.status == 200
            page.wait_for_selector("#lab-status", timeout=30_000)
            assert wait_for(lambda: len(lab.server.get_clients()) == 1, 10.0)
            # Without the token, through the same tunnel: refused.
            other = context.browser.new_context().new_page()
            refused = other.goto(f"http://localhost:{port}/")
            assert refused is not None and refused.status == 403
            other.context.close()
        finally:
            context.close()
