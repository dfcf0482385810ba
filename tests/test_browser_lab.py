"""End-to-end tests in a real browser: Debian's chromium driven by playwright.

They fail, not skip, when /usr/bin/chromium is missing. The software renderer costs a core or
more while the scene streams, so the tests are few and short.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from app import Lab

pytestmark = pytest.mark.browser

CHROMIUM = os.environ.get("TRISPHERE_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
    "--enable-unsafe-swiftshader",
]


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


def status_mode(page) -> str:
    return page.locator("#lab-status").get_attribute("data-mode") or ""


def test_page_connects_and_renders_the_robot(lab_page) -> None:
    lab, page = lab_page
    assert page.wait_for_function("() => document.querySelector('canvas') !== null", timeout=20_000)
    assert lab.server.get_clients()
    # The robot's shells are orange (robot.model.COLORS["shell"]); the floor is grey.
    deadline = time.monotonic() + 25.0
    orange = 0
    while time.monotonic() < deadline:
        png = page.locator("canvas").first.screenshot()
        image = decode_png(png)
        r, g, b = image[..., 0].astype(int), image[..., 1].astype(int), image[..., 2].astype(int)
        orange = int(np.sum((r > 150) & (r - b > 80) & (g > 50) & (g < r - 30)))
        if orange > 200:
            break
        time.sleep(1.0)
    assert orange > 200, f"only {orange} robot-coloured pixels in the scene"


def test_moving_an_input_in_the_page_changes_the_mode(lab_page) -> None:
    lab, page = lab_page
    assert wait_text(page, lambda: status_mode(page) == "wheeled")
    slider = page.get_by_role("slider").nth(3)  # I1, I2, I3, then I4 dormant
    slider.focus()
    page.keyboard.press("End")
    assert wait_text(page, lambda: status_mode(page) == "dormant", 20.0), page.locator(
        "#lab-status"
    ).inner_text()
    assert lab.loop.latest.inputs[3] == 1.0
    page.keyboard.press("Home")
    assert wait_text(page, lambda: status_mode(page) != "dormant", 10.0)


def test_a_plot_updates(lab_page) -> None:
    lab, page = lab_page
    page.get_by_role("tab", name="Plots").click()
    # The oscillator's plot changes all the time (its neurons run in every mode).
    cpg = page.locator(".uplot", has_text="CPG hidden neurons")
    cpg.locator("canvas").first.wait_for(timeout=10_000)
    first = cpg.screenshot()
    time.sleep(1.5)
    second = cpg.screenshot()
    assert first != second
    legend = page.locator(".uplot").first.inner_text()
    assert "I1" in legend and "I5" in legend
    # The x axis is simulated seconds before now, not a date: hovering near the right edge
    # shows a plain number a little below 0.
    over = cpg.locator(".u-over").first
    over.scroll_into_view_if_needed()
    box = over.bounding_box()
    legend_t = cpg.locator(".u-legend .u-series").first.locator(".u-value")
    value = "--"
    for k in range(20):  # the page may be slow to follow the pointer
        page.mouse.move(box["x"] + box["width"] * (0.88 + k % 2 * 0.02), box["y"] + 20)
        page.wait_for_timeout(150)
        value = legend_t.inner_text()
        if value != "--":
            break
    assert -2.5 < float(value) <= 0.0
    # Every chart shows the whole rolling window, the last 10 s.
    spans = page.evaluate(
        "() => Object.values(window.__viserTestpoints.uplots).map("
        "tp => [tp.chart.scales.x.min, tp.chart.scales.x.max])"
    )
    assert len(spans) == len(lab.gui.plots)
    for lo, hi in spans:
        assert (lo, hi) == (pytest.approx(-9.96, abs=0.05), pytest.approx(0.0, abs=0.05))


def wait_text(page, predicate, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        page.wait_for_timeout(100)
    return predicate()


def decode_png(data: bytes) -> np.ndarray:
    """RGB array of a PNG screenshot (via matplotlib, a project dependency)."""
    import io

    import matplotlib.image

    image = matplotlib.image.imread(io.BytesIO(data), format="png")
    return (image[..., :3] * 255).astype(np.uint8)


def test_traces_download_as_csv(lab_page) -> None:
    lab, page = lab_page
    time.sleep(1.0)
    with page.expect_download(timeout=20_000) as info:
        page.get_by_role("button", name="Download traces (CSV)").click()
    download = info.value
    assert download.suggested_filename == "trisphere_traces.csv"
    lines = Path(download.path()).read_text().splitlines()
    header = lines[0].split(",")
    assert header[:6] == ["run", "time_s", "mode", "x_m", "y_m", "yaw_rad"]
    assert {"I1", "H1", "H11", "M7"} <= set(header)
    assert len(lines) > 20
