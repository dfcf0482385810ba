"""Fixtures shared by the tests: a built robot (`sim`, `settled`), a running lab (`lab`, on the
toy simulation), and a real browser with the lab open in it (`browser`, `lab_page`)."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest

import robot
from app import Lab
from app.testing.browser import CHROMIUM, CHROMIUM_FLAGS
from tests.support.toy_lab import make_lab


@pytest.fixture
def lab() -> Iterator[Lab]:
    """A lab running the toy simulation on a free port, stopped after the test."""
    lab = make_lab()
    try:
        yield lab
    finally:
        lab.stop()


@pytest.fixture
def sim() -> robot.Simulation:
    """A fresh simulation: the default robot, transformed, on flat ground, at rest at t = 0."""
    return robot.Simulation()


@pytest.fixture
def settled(sim: robot.Simulation) -> robot.Simulation:
    """The default robot after 1 s with the default inputs: standing on its wheels."""
    sim.run(1.0)
    return sim


# -- a real browser: Debian's chromium driven by playwright (tests/browser/test_browser_lab.py) --


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    assert os.path.exists(CHROMIUM), (
        f"{CHROMIUM} is missing: apt-get install -y --no-install-recommends chromium"
    )
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)
        try:
            yield browser
        finally:
            browser.close()


@pytest.fixture
def lab_page(browser) -> Iterator[tuple[Lab, object]]:
    # No HDRI and no shadows: both multiply the cost of software rendering.
    lab = Lab(port=0, environment_map=False, shadows=False).start()
    context = browser.new_context(viewport={"width": 1280, "height": 800})
    page = context.new_page()
    try:
        page.goto(lab.url)
        page.wait_for_selector("#lab-status", timeout=30_000)
        yield lab, page
    finally:
        context.close()  # before stopping the server: an open page delays its shutdown
        lab.stop()
