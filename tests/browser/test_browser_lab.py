"""End-to-end tests in a real browser: Debian's chromium driven by playwright.

They fail, not skip, when /usr/bin/chromium is missing. The software renderer costs a core or
more while the scene streams, so the tests are few and short.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from app import Lab
from app.deps import viser_private
from app.testing.browser import ANTIALIAS_JS, CHROMIUM, CHROMIUM_FLAGS
from app.ui.switches import ANALOG_LABEL, SWITCHES
from tests.support.pages import serve_html

pytestmark = pytest.mark.browser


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
    switch = page.locator(f"[id='{viser_private.handle_uuid(lab.gui.switches.boxes['I4'])}']")
    switch.click()
    assert wait_text(page, lambda: status_mode(page) == "dormant", 20.0), page.locator(
        "#lab-status"
    ).inner_text()
    assert lab.loop.latest.network.inputs[3] == 1.0
    switch.click()
    assert wait_text(page, lambda: status_mode(page) != "dormant", 10.0)
    assert lab.loop.latest.network.inputs[3] == 0.0
    # Analog inputs: I4 as a 0..1 slider again.
    page.get_by_label(ANALOG_LABEL).click()
    slider = page.locator(f"[id='{viser_private.handle_uuid(lab.gui.inputs['I4'])}']").get_by_role(
        "slider"
    )
    slider.focus()
    page.keyboard.press("End")
    assert wait_text(page, lambda: status_mode(page) == "dormant", 20.0)
    assert lab.loop.latest.network.inputs[3] == 1.0


@pytest.mark.xfail(
    strict=False,
    reason="known bug, not yet understood: in headless chromium with software WebGL the "
    "page sometimes never draws the uPlot series (data arrive, axes and grid drawn, no lines, "
    "not even after a forced redraw or a resize); seen in 3 of 4 page loads of a lab "
    "without the gate too, so the gate is not its cause",
)
def test_a_plot_updates(lab_page) -> None:
    lab, page = lab_page
    lab.gui.plot_board.show_preset("Hidden neurons by module")
    # The oscillator's plot changes all the time (its neurons run in every mode).
    cpg = page.locator(".uplot", has_text="CPG hidden neurons")
    cpg.locator("canvas").first.wait_for(timeout=10_000)
    # A software-rendered page on a busy machine may skip frames: the chart must change
    # within a few seconds (it is pushed at 15 Hz), not within one fixed interval.
    first = cpg.screenshot()
    changed = False
    deadline = time.monotonic() + 10.0
    while not changed and time.monotonic() < deadline:
        page.wait_for_timeout(500)
        changed = cpg.screenshot() != first
    assert changed
    legend = cpg.inner_text()
    assert "H11" in legend and "H12" in legend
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
    import robot
    from app.sim.history import lab_columns

    lab, page = lab_page
    time.sleep(1.0)
    with page.expect_download(timeout=20_000) as info:
        page.get_by_role("button", name="Download traces (CSV)").click()
    download = info.value
    assert download.suggested_filename == "trisphere_traces.csv"
    lines = Path(download.path()).read_text().splitlines()
    assert lines[0].split(",") == list(lab_columns())  # the trace schema, every lab neuron
    assert {"x_m", "yaw_rad", "I1", "H1", "H11", "M7", "ir_left_m", "leg_M5_rad"} <= set(
        lab_columns()
    )
    assert len(lines) > 20
    trace = robot.Trace.load(download.path())  # a trace file, as robot writes them
    assert np.isfinite(trace.values("x_m", "H11", "M7", "leg_M5_rad")).all()


# -- a page from another origin cannot control the lab -------------------------------------------

# The attacker's script: open the lab's websocket as viser's own page does (its subprotocol),
# and, if it opens, send a camera message (the handshake the gate waits for) and a GUI update
# that would put the robot to sleep (I4 dormant = 1). Messages are msgpack, encoded by hand.
ATTACK_JS = """
window.results = {};
function pack(value) {
  const out = [];
  const bytes = (n, write) => {
    const view = new DataView(new ArrayBuffer(n));
    write(view);
    for (let i = 0; i < n; i++) out.push(view.getUint8(i));
  };
  const put = (v) => {
    if (typeof v === "bigint") { out.push(0xcd); bytes(2, (d) => d.setUint16(0, Number(v))); }
    else if (typeof v === "number") { out.push(0xcb); bytes(8, (d) => d.setFloat64(0, v)); }
    else if (typeof v === "string") {
      const s = new TextEncoder().encode(v);
      out.push(0xd9, s.length, ...s);
    }
    else if (Array.isArray(v)) { out.push(0x90 | v.length); v.forEach(put); }
    else {
      const keys = Object.keys(v);
      out.push(0x80 | keys.length);
      keys.forEach((k) => { put(k); put(v[k]); });
    }
  };
  put(value);
  return new Uint8Array(out);
}
const camera = pack({
  type: "ViewerCameraMessage", wxyz: [1, 0, 0, 0], position: [0.5, -0.7, 0.4], fov: 0.9,
  near: 0.01, far: 100, image_height: 600n, image_width: 800n, look_at: [0, 0, 0.05],
  up_direction: [0, 0, 1],
});
const sleep = pack({type: "GuiUpdateMessage", uuid: I4_UUID, updates: {value: true}});
function attempt(name, url) {
  let ws;
  try { ws = new WebSocket(url, ["viser-v1.1.1"]); }
  catch (e) { window.results[name] = "threw"; return; }
  ws.binaryType = "arraybuffer";
  ws.onopen = () => { window.results[name] = "open"; ws.send(camera); ws.send(sleep); };
  ws.onerror = () => { window.results[name] ??= "error"; };
  ws.onclose = () => { window.results[name] ??= "closed"; };
}
"""


@pytest.fixture
def lab() -> Iterator[Lab]:
    lab = Lab(port=0, environment_map=False, shadows=False).start()
    try:
        yield lab
    finally:
        lab.stop()


def attack_script(lab: Lab) -> str:
    # The I4 switch: the control a page may use (the I4 slider is disabled unless analog).
    return ATTACK_JS.replace(
        "I4_UUID", json.dumps(viser_private.handle_uuid(lab.gui.switches.boxes["I4"]))
    )


def test_a_page_from_another_origin_cannot_open_the_websocket_or_frame_the_lab(
    browser, lab: Lab
) -> None:
    before = lab.loop.latest.network.inputs
    assert before[3] == 0.0  # the attack would set I4 (dormant) to 1
    ws = f"ws://127.0.0.1:{lab.port}/"
    # Even the run's token, stolen, must not help: the page's Origin is not the lab's.
    html = (
        f"<!doctype html><html><body><script>{attack_script(lab)}\n"
        f"attempt('with token', {json.dumps(f'{ws}?token={lab.token}')});\n"
        f"attempt('without token', {json.dumps(ws)});\n"
        f"</script><iframe id=lab src={json.dumps(lab.url)} width=800 height=600></iframe>"
        "</body></html>"
    )
    with serve_html(html) as attacker:
        context = browser.new_context()
        try:
            page = context.new_page()
            page.goto(attacker)  # waits for the iframe's load too
            page.wait_for_function("() => Object.keys(window.results).length == 2", timeout=10_000)
            results = page.evaluate("() => window.results")
            # Framing is forbidden (X-Frame-Options, CSP frame-ancestors): Chromium shows its
            # error page in the frame instead of the lab (no viser root, no status panel).
            frame = page.locator("#lab").element_handle().content_frame()
            assert frame is not None
            assert frame.url != lab.url, "the lab was rendered inside another site's page"
            assert frame.query_selector("#root") is None
            assert frame.query_selector("#lab-status") is None
            time.sleep(1.5)  # time for a GUI update that got through to reach the loop
        finally:
            context.close()
    # A refused handshake fires "error" (then "close"); "open" would mean the lab served it.
    assert results.keys() == {"with token", "without token"}
    assert set(results.values()) <= {"error", "closed"}, results
    assert lab.gate.counts.get("refused origin", 0) >= 2
    assert not lab.server.get_clients()
    assert lab.loop.latest.network.inputs == before
    assert lab.gui.inputs["I4"].value == 0.0 and lab.gui.switches.boxes["I4"].value is False


def test_dns_rebinding_in_a_real_browser_is_refused(browser, lab: Lab) -> None:
    # A name the attacker controls that resolves to 127.0.0.1: the browser treats
    # http://evil.example:PORT as the attacker's own origin, so only the Host check stops it.
    rules = "--host-resolver-rules=MAP evil.example 127.0.0.1"
    rebound = browser.browser_type.launch(executable_path=CHROMIUM, args=[*CHROMIUM_FLAGS, rules])
    try:
        page = rebound.new_page()
        origin = f"evil.example:{lab.port}"
        response = page.goto(f"http://{origin}/?token={lab.token}")
        assert response is not None and response.status == 403
        assert page.query_selector("#root") is None
        # The attacker's script, running in that origin (its Origin equals the Host it sends).
        page.evaluate(attack_script(lab))
        page.evaluate(
            f"() => attempt('rebound', {json.dumps(f'ws://{origin}/?token={lab.token}')})"
        )
        page.wait_for_function("() => 'rebound' in window.results", timeout=10_000)
        assert page.evaluate("() => window.results") == {"rebound": "error"}
        assert page.query_selector("#lab-status") is None
    finally:
        rebound.close()
    assert lab.gate.counts.get("refused host", 0) >= 2
    assert lab.gate.counts.get("refused origin", 0) == 0
    assert not lab.server.get_clients()
    assert lab.loop.latest.network.inputs[3] == 0.0


def test_the_lab_page_works_with_the_token_then_with_its_cookie(lab_page) -> None:
    # Loaded from lab.url and #lab-status appeared. viser's page opens its websocket at the
    # page's URL without the query, so even that first websocket was let in by the cookie.
    lab, page = lab_page
    cookies = {c["name"]: c for c in page.context.cookies()}
    cookie = cookies[f"trisphere-token-{lab.port}"]
    assert cookie["value"] == lab.token
    assert cookie["httpOnly"] and cookie["sameSite"] == "Strict"
    assert page.evaluate("() => document.cookie") == ""  # HttpOnly: no script can read it
    response = page.goto(lab.address)  # no token in the URL: the cookie carries it
    assert response is not None and response.status == 200
    page.wait_for_selector("#lab-status", timeout=30_000)
    assert "token" not in page.url
    assert lab.gate.counts.get("refused token", 0) == 0


def test_the_token_leaves_the_address_bar_and_never_enters_the_history(lab_page) -> None:
    """Opened at lab.url (``/?token=...``), the page's address is the lab's without the token
    (the cookie carries it): a reload keeps it out, and no entry of the history has it."""
    lab, page = lab_page
    assert lab.token not in page.url
    assert "fixedDpr=0.5" in page.url  # the page's own script still chose its resolution
    entries = page.evaluate("() => history.length")
    page.reload()
    page.wait_for_selector("#lab-status", timeout=30_000)
    assert lab.token not in page.url
    assert page.evaluate("() => history.length") == entries
    visited = [page.url]
    while page.go_back() is not None:
        visited.append(page.url)
    assert not [url for url in visited if lab.token in url], visited


# -- the network, changed through the page ----------------------------------------------------


def open_network_tab(page) -> None:
    page.get_by_role("tab", name="Network").nth(1).click()  # the control panel's; 0 is the panel


def open_network_panel(page) -> None:
    """Open the diagram's panel, which starts minimised to a strip at the left edge."""
    page.get_by_role("tab", name="Network").first.click()
    page.wait_for_selector("#network-diagram", timeout=10_000)


def test_a_weight_changed_in_the_page_reaches_the_loop_s_controller(lab_page) -> None:
    lab, page = lab_page
    editor = lab.gui.editor
    open_network_tab(page)
    # Pick the synapse from the searchable list, as a person types it.
    chooser = page.locator(f"[id='{viser_private.handle_uuid(editor.element)}']")
    chooser.click()
    chooser.fill("H2 → H1")
    page.get_by_role("option", name="H2 → H1").click()
    assert wait_text(page, lambda: "H2 → H1" in page.locator("#lab-element").inner_text())
    assert lab.loop.sim.controller.weight("H2", "H1") == -3.55
    run, clock = lab.loop.latest.clock.run, lab.loop.latest.clock.sim_time
    slider = page.locator(f"[id='{viser_private.handle_uuid(editor.value)}']")
    box = slider.locator("xpath=..").locator(".mantine-NumberInput-input")
    assert wait_text(page, lambda: box.input_value() == "-3.55")  # the server set it
    box.fill("-1.25")
    box.press("Enter")
    assert wait_text(page, lambda: lab.loop.sim.controller.weight("H2", "H1") == -1.25, 10.0)
    snap = lab.loop.latest
    assert snap.clock.run == run and snap.clock.sim_time > clock  # no reset: the robot went on
    assert snap.network.controller_name == "network, 1 edit"
    # The page shows it: the diagram marks the synapse, the list offers to undo it.
    open_network_panel(page)
    changed = page.locator("#network-diagram [data-change='changed']")
    assert wait_text(page, lambda: changed.count() == 1)
    assert changed.first.get_attribute("data-synapse") == "H2>H1"
    undo = page.get_by_role("button", name="Undo H2 → H1: -3.55 → -1.25")
    undo.click()
    assert wait_text(page, lambda: lab.loop.sim.controller.weight("H2", "H1") == -3.55, 10.0)
    assert wait_text(page, lambda: changed.count() == 0)
    assert lab.loop.latest.clock.run == run


def test_a_network_file_goes_down_and_up_through_the_page(lab_page) -> None:
    import neuro

    lab, page = lab_page
    editor = lab.gui.editor
    open_network_tab(page)
    page.get_by_role("button", name="faster CPG (angle x1.5)").click()
    assert wait_text(page, lambda: lab.loop.latest.network.view.changes != (), 10.0)
    with page.expect_download(timeout=20_000) as info:
        page.get_by_role("button", name="Download network (TOML)").click()
    saved = Path(info.value.path()).read_text()
    assert info.value.suggested_filename == "trisphere_network.toml"
    assert neuro.files.loads(saved).diff(lab.loop.sim.controller) == []
    # A bad file: one line in the page, nothing changed.
    version = lab.loop.latest.network.view.version
    chooser = f"#file_upload_{viser_private.handle_uuid(editor.upload)}"
    bad = saved.replace("format = 1", "format = 1\n[[oops").encode()
    page.set_input_files(chooser, {"name": "bad.toml", "mimeType": "text/plain", "buffer": bad})
    notice = page.get_by_text("Network file refused")
    notice.wait_for(timeout=10_000)
    assert page.get_by_text("bad.toml:").count() >= 1
    time.sleep(0.5)
    assert lab.loop.latest.network.view.version == version
    # The paper's network from a file runs from now on.
    paper = neuro.files.dumps(neuro.Controller()).encode()
    page.set_input_files(chooser, {"name": "paper.toml", "mimeType": "text/plain", "buffer": paper})
    assert wait_text(page, lambda: lab.loop.latest.network.controller_name == "network", 10.0)
    assert lab.loop.latest.network.view.changes == ()


# -- the timeline, saved runs and the screenshot, through the page --------------------------------


def status_of(page) -> dict[str, str]:
    status = page.locator("#lab-status")
    return {k: status.get_attribute(f"data-{k}") or "" for k in ("view", "time", "periods")}


def focus_the_view(page) -> None:
    """Click the 3D view (away from the notices in its top left corner)."""
    box = page.locator("canvas").first.bounding_box()
    page.mouse.click(box["x"] + box["width"] * 0.5, box["y"] + box["height"] * 0.8)


def test_scrubbing_and_branching_through_the_page(lab_page) -> None:
    lab, page = lab_page
    assert wait_text(page, lambda: lab.loop.latest.clock.total_steps > 75, 20.0)  # 3 s recorded
    slider = page.locator(f"[id='{viser_private.handle_uuid(lab.gui.timeline_controls.time)}']")
    slider.get_by_role("slider").focus()
    for _ in range(10):
        page.keyboard.press("ArrowLeft")  # back, step by step, as a person drags it
    assert wait_text(page, lambda: status_of(page)["view"] == "past", 10.0)
    live = lab.loop.latest
    assert not live.clock.running
    assert wait_text(page, lambda: float(status_of(page)["time"]) < live.clock.sim_time - 0.1, 10.0)
    assert "rewound" in page.locator("#lab-status").inner_text()
    # The hotkeys: J is one period back, L one forward (the page's focus on the 3D view).
    focus_the_view(page)
    row = lab.timeline.row()
    page.keyboard.press("j")
    assert wait_text(page, lambda: lab.timeline.row() == row - 1, 10.0)
    page.keyboard.press("Shift+L")
    assert wait_text(
        page, lambda: lab.timeline.row() == min(row + 24, lab.timeline.shown.recording.last), 10.0
    )
    shown = float(status_of(page)["time"])
    assert (
        lab.loop.latest.clock.total_steps == live.clock.total_steps
    )  # the simulation did not move
    run = live.clock.run
    page.get_by_role("button", name="Resume from here").click()
    assert wait_text(page, lambda: status_of(page)["view"] == "live", 10.0)
    assert wait_text(
        page, lambda: lab.loop.latest.clock.run == run + 1 and lab.loop.latest.clock.running
    )
    assert lab.loop.latest.clock.sim_time >= shown  # it goes on from the row it was shown
    assert lab.timeline.abandoned is not None


def test_the_command_palette_lists_the_timeline_s_hotkeys(lab_page) -> None:
    lab, page = lab_page
    focus_the_view(page)
    page.keyboard.press("Control+k")
    for label in (
        "Timeline: back one period",
        "Timeline: resume from here",
        "Screenshot of",
        "Play or pause the simulation",
        "Obstacle on the left (I1) while held",
        "I3: wheels / legs",
    ):
        page.locator(f"text={label} >> visible=true").first.wait_for(timeout=10_000)


def test_hotkeys_toggle_i3_and_hold_an_obstacle_in_the_page(lab_page) -> None:
    lab, page = lab_page
    assert wait_text(page, lambda: status_mode(page) == "wheeled", 20.0)
    focus_the_view(page)
    page.keyboard.press("3")
    assert wait_text(page, lambda: lab.loop.latest.network.inputs[2] == 1.0, 10.0)
    assert wait_text(page, lambda: page.get_by_label(SWITCHES["I3"][0]).is_checked(), 10.0)
    page.keyboard.press("3")
    assert wait_text(page, lambda: lab.loop.latest.network.inputs[2] == 0.0, 10.0)
    # One press: the obstacle is there, then lifts by itself (HOLD_FIRST_S later).
    page.keyboard.press("ArrowLeft")
    assert wait_text(page, lambda: lab.loop.latest.network.inputs[0] == 1.0, 10.0)
    assert wait_text(page, lambda: lab.loop.latest.network.inputs[0] == -1.0, 10.0)
    # Held: keydown again and again, as the browser's auto-repeat sends them (every 33 ms).
    page.keyboard.down("ArrowRight")
    assert wait_text(page, lambda: lab.loop.latest.network.inputs[1] == 1.0, 10.0)
    low = 0
    for _ in range(45):  # 1.5 s of auto-repeat; the obstacle must stay all along
        page.keyboard.down("ArrowRight")
        page.wait_for_timeout(33)
        low += lab.loop.latest.network.inputs[1] != 1.0
    page.keyboard.up("ArrowRight")
    # A software-rendered page may hold its key events back for a frame or two (> 0.3 s
    # on a busy machine): the obstacle may drop for a moment, not for most of the hold.
    assert low <= 4, f"the obstacle was missing in {low} of 45 samples"
    assert wait_text(page, lambda: lab.loop.latest.network.inputs[1] == -1.0, 10.0)


def open_saved_runs(page) -> None:
    page.get_by_text("Saved runs and pictures").click()


def test_a_saved_run_goes_down_and_up_through_the_page(lab_page, tmp_path) -> None:
    import robot

    lab, page = lab_page
    assert wait_text(page, lambda: lab.loop.latest.clock.total_steps > 50, 20.0)
    open_saved_runs(page)
    with page.expect_download(timeout=30_000) as info:
        page.get_by_role("button", name="Download run (Parquet)").click()
    saved = Path(info.value.path())
    trace = robot.Trace.load(saved)
    assert len(trace) > 50 and trace.state_size > 0
    assert trace.meta["model"]["fingerprint"] == lab.loop.sim.fingerprint
    uploads = f"#file_upload_{viser_private.handle_uuid(lab.gui.timeline_controls.upload)}"
    bad = {"name": "bad.parquet", "mimeType": "application/octet-stream", "buffer": b"PAR1?"}
    page.set_input_files(uploads, bad)
    page.get_by_text("Saved run refused").wait_for(timeout=10_000)
    assert lab.timeline.view == "live" and lab.loop.latest.clock.running
    good = {
        "name": "run.parquet",
        "mimeType": "application/octet-stream",
        "buffer": saved.read_bytes(),
    }
    page.set_input_files(uploads, good)
    assert wait_text(page, lambda: status_of(page)["view"] == "replay", 20.0)
    assert "replay of run.parquet" in page.locator("#lab-status").inner_text()
    assert float(status_of(page)["time"]) == pytest.approx(trace["time_s"][0], abs=0.005)


def test_the_screenshot_is_a_png_of_the_view(lab_page) -> None:
    lab, page = lab_page
    time.sleep(2.0)
    open_saved_runs(page)
    with page.expect_download(timeout=40_000) as info:
        page.get_by_role("button", name="Screenshot (PNG)").click()
    assert info.value.suggested_filename == "trisphere_view.png"
    data = Path(info.value.path()).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    image = decode_png(data)
    canvas = page.locator("canvas").first.bounding_box()
    # The view as the page draws it: at half resolution under software WebGL (app.web.index_page).
    ratio = page.evaluate(
        "() => window.__viserTestpoints.devSettings.get().fixedDpr ?? window.devicePixelRatio"
    )
    width, height = canvas["width"] * ratio, canvas["height"] * ratio
    assert abs(image.shape[1] - width) <= 2 and abs(image.shape[0] - height) <= 2, image.shape
    r, g, b = image[..., 0].astype(int), image[..., 1].astype(int), image[..., 2].astype(int)
    assert np.sum((r > 150) & (r - b > 80) & (g > 50) & (g < r - 30)) > 200  # the robot


# -- what the page costs to draw under software WebGL -------------------------------------------


TESTPOINTS = "() => window.__viserTestpoints !== undefined"
FIXED_DPR = "() => window.__viserTestpoints.devSettings.get().fixedDpr"


def drawn_triangles(page) -> int:
    return int(page.evaluate("() => window.__viserTestpoints.rendererInfo.render.triangles"))


def renderer_named(name: str) -> str:
    """An init script under which WebGL names its renderer ``name``, so that what
    app.web.index_page reads is the test's choice, not the browser's."""
    return """(() => {
  const RENDERER = 0x9246;  // WEBGL_debug_renderer_info.UNMASKED_RENDERER_WEBGL
  const stub = {UNMASKED_VENDOR_WEBGL: 0x9245, UNMASKED_RENDERER_WEBGL: RENDERER};
  for (const kind of [window.WebGLRenderingContext, window.WebGL2RenderingContext]) {
    if (!kind) continue;
    const getParameter = kind.prototype.getParameter;
    const getExtension = kind.prototype.getExtension;
    kind.prototype.getParameter = function (p) {
      return p === RENDERER ? NAME : getParameter.call(this, p);
    };
    kind.prototype.getExtension = function (e) {
      return getExtension.call(this, e) || (e === "WEBGL_debug_renderer_info" ? stub : null);
    };
  }
})();""".replace("NAME", json.dumps(name))


def test_under_software_webgl_the_view_starts_at_half_resolution_unsampled_with_few_triangles(
    lab_page, browser
) -> None:
    lab, page = lab_page
    page.context.add_init_script(renderer_named("Google SwiftShader"))
    page.goto(lab.url)
    page.wait_for_selector("#lab-status", timeout=30_000)
    assert "fixedDpr=0.5" in page.url  # app.web.index_page found SwiftShader
    page.wait_for_function(TESTPOINTS, timeout=20_000)
    assert page.evaluate(FIXED_DPR) == 0.5
    assert page.evaluate(ANTIALIAS_JS) is False  # one sample a pixel, not viser's four
    # The robot drawn at app.scene.mesh_detail's budget: 3,632 triangles with the floor, trail
    # and rays (30,166 with the whole meshes).
    assert wait_text(page, lambda: 0 < drawn_triangles(page) < 5_000), drawn_triangles(page)
    # A URL that chooses its resolution keeps it.
    context = browser.new_context(viewport={"width": 640, "height": 400})
    try:
        full = context.new_page()
        full.goto(lab.url + "&fixedDpr=1")
        full.wait_for_selector("#lab-status", timeout=30_000)
        assert "fixedDpr=1" in full.url and "fixedDpr=0.5" not in full.url
        full.wait_for_function(TESTPOINTS, timeout=20_000)
        assert full.evaluate(FIXED_DPR) == 1
        assert full.evaluate(ANTIALIAS_JS) is True  # viser's own antialiasing
    finally:
        context.close()
    # A graphics card's renderer keeps viser's resolution and antialiasing.
    context = browser.new_context(viewport={"width": 640, "height": 400})
    try:
        context.add_init_script(renderer_named("NVIDIA GeForce RTX 4070/PCIe/SSE2"))
        card = context.new_page()
        card.goto(lab.url)
        card.wait_for_selector("#lab-status", timeout=30_000)
        card.wait_for_function(TESTPOINTS, timeout=20_000)
        assert "fixedDpr" not in card.url and card.evaluate(FIXED_DPR) is None
        assert card.evaluate(ANTIALIAS_JS) is True
    finally:
        context.close()


# -- compare side by side, through the page ------------------------------------------------------


def test_the_page_turns_a_second_robot_on_and_off_with_its_ghost(lab_page) -> None:
    import neuro
    from app.sim.requests import SetCompare

    lab, page = lab_page
    status = page.locator("#lab-status")
    ghost = lab.scene.ghost
    assert lab.loop.latest.compare is None and not ghost._groups
    page.get_by_text("Compare side by side").click()  # the folder starts closed
    what = page.locator(f"[id='{viser_private.handle_uuid(lab.gui.compare.what)}']")
    what.click()
    page.get_by_role("option", name=neuro.KINDS["braitenberg"], exact=True).click()
    assert wait_text(page, lambda: lab.loop.latest.compare is not None, 20.0)
    assert lab.loop.latest.settings.compare == SetCompare("braitenberg")
    assert lab.loop.latest.compare.controller_name == "Braitenberg"
    # The status names both robots: the first one's controller, then the second one.
    assert wait_text(page, lambda: "Second robot" in status.inner_text(), 20.0)
    text = status.inner_text()
    assert "Controller: network" in text and "Braitenberg" in text.split("Second robot")[1]
    # The ghost's translucent meshes are in the scene, shown.
    assert wait_text(page, lambda: bool(ghost._groups) and ghost._visible, 10.0)
    assert all(h.name.startswith("/lab/ghost/") and h.visible for h, _ in ghost._groups)
    # Off again: no second robot, no line about it, the ghost hidden.
    what.click()
    page.get_by_role("option", name="off", exact=True).click()
    assert wait_text(page, lambda: lab.loop.latest.compare is None, 20.0)
    assert wait_text(page, lambda: "Second robot" not in status.inner_text(), 20.0)
    assert wait_text(page, lambda: not ghost._visible, 10.0)
    assert not any(h.visible for h, _ in ghost._groups)


def test_a_wheel_broken_in_the_page_makes_its_detector_neuron_rise(lab_page) -> None:
    lab, page = lab_page
    folder = lab.gui.damage
    assert wait_text(page, lambda: lab.loop.latest.mode == "wheeled", 30.0)
    assert lab.loop.latest.damage.damages == {}
    page.get_by_text("Damage", exact=True).click()  # the folder starts closed
    kind = page.locator(f"[id='{viser_private.handle_uuid(folder.kind)}']")
    kind.click()
    page.get_by_role("option", name="jammed", exact=True).click()
    assert wait_text(page, lambda: folder.kind.value == "jammed")
    assert folder.part.value == "M4"  # the left front wheel
    page.get_by_role("button", name="Break").click()
    assert wait_text(page, lambda: lab.loop.latest.damage.damages == {"M4": ("jammed", None)})
    assert wait_text(page, lambda: lab.loop.latest.damage.detector["M4"] > 0.5, 20.0)
    others = {p: v for p, v in lab.loop.latest.damage.detector.items() if p != "M4"}
    assert max(others.values()) < 0.5
    assert wait_text(page, lambda: page.get_by_text("M4 left front wheel jammed").count() > 0)
    assert lab.scene._damage_marks["M4"].visible  # the 3-D view marks the wheel
    # The network panel draws the detector neuron D4 red (near +1).
    from app.ui.network_diagram import activity_color

    open_network_panel(page)
    d4 = page.locator("#network-diagram [data-neuron='D4']")
    red = {activity_color(v / 100) for v in range(50, 101)}
    assert wait_text(page, lambda: d4.count() == 1 and d4.get_attribute("fill") in red, 20.0)
    page.get_by_role("button", name="Repair all").click()
    assert wait_text(page, lambda: lab.loop.latest.damage.damages == {})
    assert wait_text(page, lambda: not lab.scene._damage_marks["M4"].visible)
