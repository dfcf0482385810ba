"""Attack the lab: every probe of the security issue against a running server, in one table.

Starts ``trisphere serve`` in its own process (or attacks ``--url`` with ``--pid``), connects
two well-behaved tabs (a *user* who drives the lab and a *watcher* who only receives), records
the baseline memory, then runs each probe in turn. For every probe it prints what the lab did,
the server's resident memory before, at its peak and after the probe (waiting up to
``--settle`` seconds for it to come back), the real-time factor in the worst and best 1 s
window during the probe (from the server's own clock and control-period count, which the
status line carries), whether the well-behaved tabs stayed in sync (a fresh I5 from the user
reaches the watcher and the lab), and how many lines the server logged.

Targets (exit status 1 if any fails): the lab refuses or survives every probe; real time within
2 % in every 1 s window; memory back within 50 MB of the baseline after each probe; the
well-behaved tabs in sync after each probe; the log has single lines only, no traceback.

Usage: ``.venv/bin/python scripts/attack.py [--json] [--only NAME ...]``
"""

from __future__ import annotations

import argparse
import http.client
import json
import re
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urlsplit

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import websockets.exceptions  # noqa: E402

from app.switches import ANALOG_LABEL, SWITCHES  # noqa: E402
from app.wsclient import (  # noqa: E402
    CAMERA,
    ServedLab,
    SilentClient,
    ViserClient,
    frame,
    rss_mb,
    wait_for,
)

I3_SWITCH, I5_SWITCH = SWITCHES["I3"][0], SWITCHES["I5"][0]

CONTROL_DT = 0.04  # s per control period (neuro.CONTROL_HZ = 25)
CLOCK = re.compile(r'data-periods="(\d+)" data-clock="([0-9.]+)" data-late="(-?[0-9.]+)"')
INPUT_I5 = re.compile(r"I5=([+-][0-9.]+)")
MODE = re.compile(r'data-mode="(\w+)"')
RTF_TOLERANCE = 0.02
MEMORY_TOLERANCE_MB = 50.0
MIN_OBSERVED_S = 3.0  # real time is checked over at least this long per probe


@dataclass
class Target:
    url: str
    pid: int
    log: Path | None

    @property
    def port(self) -> int:
        return int(urlsplit(self.url).port or 80)

    @property
    def origin(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    @property
    def token(self) -> str:
        return urlsplit(self.url).query.partition("token=")[2]


@dataclass
class Outcome:
    probe: str
    result: str
    ok: bool
    rss_before: float = 0.0
    rss_peak: float = 0.0
    rss_after: float = 0.0
    rtf_min: float = float("nan")
    rtf_max: float = float("nan")
    late_max_ms: float = float("nan")
    ran_min: float = float("nan")
    ran_max: float = float("nan")
    in_sync: bool = False
    log_lines: int = 0
    notes: list[str] = field(default_factory=list)


# -- observing the lab from a well-behaved tab --------------------------------------------------


def statuses(client: ViserClient) -> list[str]:
    with client._lock:
        return [
            m["updates"]["content"]
            for m in client.messages
            if isinstance(m.get("updates", {}).get("content"), str)
            and 'id="lab-status"' in m["updates"]["content"]
        ]


def clock_samples(client: ViserClient) -> list[tuple[float, int, float]]:
    """(server clock s, control periods since start, lateness s) from every status line."""
    samples = []
    for content in statuses(client):
        match = CLOCK.search(content)
        if match:
            samples.append((float(match.group(2)), int(match.group(1)), float(match.group(3))))
    return sorted(set(samples))


def window_rtfs(
    samples: list[tuple[float, int, float]], window: float = 1.0, due: bool = True
) -> list[float]:
    """Simulated seconds per wall second over every window of at least ``window`` s.

    A sample's wall time is when its newest control period was due (the status line's clock
    less that period's lateness): a period that runs 20 ms late on a busy machine would
    otherwise read as a 2 % swing of a 1 s window although the simulation loses nothing.
    Simulated time the lab really loses (a backlog it drops) still shows: the due times jump
    ahead with no periods run. The lateness itself is reported apart; ``due=False`` gives the
    factor from the times the periods really ran.
    """
    times = [(t - late if due else t, n) for t, n, late in samples]
    rtfs = []
    j = 0
    for i, (t0, n0) in enumerate(times):
        j = max(j, i + 1)
        while j < len(times) and times[j][0] - t0 < window:
            j += 1
        if j == len(times):
            break
        t1, n1 = times[j]
        rtfs.append((n1 - n0) * CONTROL_DT / (t1 - t0))
    return rtfs


def latest_status(client: ViserClient) -> str:
    found = statuses(client)
    return found[-1] if found else ""


def in_sync(user: ViserClient, watcher: ViserClient, value: float) -> bool:
    """A fresh I5 from the user reaches the watcher's slider and the lab (status line). The
    0..1 slider is shown for it (analog inputs) and the switches come back afterwards, as the
    probes that follow use them."""
    analog = user.find_gui(ANALOG_LABEL)
    i5 = user.find_gui("I5 step direction")
    user.set_value(analog, True)
    # The slider is enabled for every page when analog inputs are on: wait for that first, so
    # that the watcher's last update of it is the value below, not the enabling.
    wait_for(lambda: {"disabled": False} in watcher.updates_for(i5), 5.0)
    user.set_value(i5, value)

    def applied() -> bool:
        match = INPUT_I5.search(latest_status(watcher))
        return bool(match) and abs(float(match.group(1)) - value) < 0.006

    synced = wait_for(applied, 5.0) and wait_for(
        lambda: watcher.updates_for(i5)[-1:] == [{"value": value}], 5.0
    )
    user.set_value(analog, False)
    return synced


def mode(watcher: ViserClient) -> str:
    match = MODE.search(latest_status(watcher))
    return match.group(1) if match else ""


# -- raw requests ---------------------------------------------------------------------------------


def http_get(target: Target, path: str, headers: dict[str, str] | None = None) -> tuple[int, dict]:
    conn = http.client.HTTPConnection("127.0.0.1", target.port, timeout=10)
    conn.putrequest("GET", path, skip_host=True, skip_accept_encoding=True)
    for name, value in {"Host": f"127.0.0.1:{target.port}", **(headers or {})}.items():
        conn.putheader(name, value)
    conn.endheaders()
    response = conn.getresponse()
    response.read()
    conn.close()
    return response.status, dict(response.getheaders())


def ws_status(connect: Callable[[], object]) -> str:
    """How a websocket attempt ended: 'accepted' or 'HTTP <status>'."""
    try:
        client = connect()
    except websockets.exceptions.InvalidStatus as exc:
        return f"HTTP {exc.response.status_code}"
    except (OSError, websockets.exceptions.WebSocketException) as exc:
        return f"failed ({type(exc).__name__})"
    client.close()  # type: ignore[attr-defined]
    return "accepted"


# -- the probes -----------------------------------------------------------------------------


def probe_cross_origin(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    results = [
        ws_status(lambda o=o: ViserClient(t.url, keep=False, origin=o))
        for o in ("http://evil.example", "null")
    ]
    ok = all(r == "HTTP 403" for r in results)
    return f"Origin evil.example / null: {', '.join(results)}", ok


def probe_rebinding(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    host = f"evil.example:{t.port}"
    page, _ = http_get(t, f"/?token={t.token}", {"Host": host})
    ws = ws_status(lambda: ViserClient(t.url, keep=False, host_header=host))
    return f"Host evil.example: page HTTP {page}, websocket {ws}", page == 403 and ws == "HTTP 403"


def probe_no_token(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    page, headers = http_get(t, "/")
    wrong, _ = http_get(t, "/?token=guess")
    ws = ws_status(lambda: ViserClient(t.port, keep=False))
    framing = headers.get("X-Frame-Options") == "DENY" and "frame-ancestors 'none'" in headers.get(
        "Content-Security-Policy", ""
    )
    ok = page == 403 and wrong == 403 and ws == "HTTP 403" and framing
    return (
        f"page HTTP {page}, wrong token HTTP {wrong}, websocket {ws}; framing "
        f"{'forbidden' if framing else 'ALLOWED'}",
        ok,
    )


def probe_state_injection(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    attacker = ViserClient(t.url, keep=False)
    try:
        for label in (I3_SWITCH, I5_SWITCH, "Speed"):
            uuid = attacker.find_gui(label)
            for key in ("update_cb", "sync_cb", "removed", "gui_api"):
                attacker.send({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {key: None}})
        time.sleep(1.0)
    finally:
        attacker.close()
    i3 = user.find_gui(I3_SWITCH)
    user.set_value(i3, True)
    legs = wait_for(lambda: mode(watcher) == "legged", 5.0)
    user.set_value(i3, False)
    wheels = wait_for(lambda: mode(watcher) == "wheeled", 5.0)
    return (
        f"12 updates of update_cb/sync_cb/removed/gui_api; I3 still drives: {legs and wheels}",
        legs and wheels,
    )


def probe_before_handshake(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    i3, i1 = user.find_gui(I3_SWITCH), user.find_gui("I1 left IR")
    with SilentClient(t.url, handshake=False) as sneaky:
        sneaky.send({"type": "GuiUpdateMessage", "uuid": i3, "updates": {"value": True}})
        sneaky.send({"type": "GuiUpdateMessage", "uuid": i1, "updates": {"value": "nan"}})
        time.sleep(1.5)
    unchanged = mode(watcher) == "wheeled" and "I1=-1.00" in latest_status(watcher)
    return f"I3 = 1 and I1 = 'nan' before the camera message: lab unchanged {unchanged}", unchanged


def probe_download_spam(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    button = user.find_gui("Download traces (CSV)")
    for _ in range(3):
        with SilentClient(t.url) as silent:
            for _ in range(100):
                silent.send(
                    {"type": "GuiUpdateMessage", "uuid": button, "updates": {"value": True}}
                )
                time.sleep(0.005)
            time.sleep(1.0)
    return "3 rounds of 100 presses from a client that never reads", True


def probe_slider_flood(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    uuid = user.find_gui("I2 right IR")
    batch = frame({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": 0.5}}) * 100
    sent = connections = 0
    end = time.monotonic() + 5.0
    rate = 17_000.0
    while time.monotonic() < end:
        try:
            with SilentClient(t.url) as flooder:
                connections += 1
                start = time.monotonic()
                while time.monotonic() < end:
                    flooder.sock.sendall(batch)
                    sent += 100
                    ahead = sent / rate - (time.monotonic() - start)
                    if ahead > 0:
                        time.sleep(ahead)
        except (OSError, ConnectionError):
            time.sleep(0.05)
    return f"{sent / 5.0:,.0f} slider messages/s for 5 s over {connections} connection(s)", True


def probe_arena_flood(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    arena = user.find_gui("Arena")
    with ViserClient(t.url, keep=False) as flooder:
        end = time.monotonic() + 5.0
        k = 0
        while time.monotonic() < end:
            flooder.set_value(arena, ("corner", "flat")[k % 2])
            k += 1
            time.sleep(0.01)
        flooder.set_value(arena, "flat")
    settled = wait_for(lambda: "arena flat" in latest_status(watcher), 5.0)
    return f"{k / 5.0:.0f} arena changes/s for 5 s; ends on the last choice: {settled}", settled


def probe_big_messages(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    uuid = user.find_gui("I1 left IR")
    big = frame({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": "x" * 45_000_000}})
    closed = 0

    def send() -> None:
        nonlocal closed
        try:
            with SilentClient(t.url) as sender:
                sender.sock.settimeout(30)
                sender.sock.sendall(big)
                sender.sock.recv(1)  # the server closes the connection
        except OSError:
            pass
        closed += 1

    threads = [threading.Thread(target=send) for _ in range(3)]
    for th in threads:
        th.start()
    for th in threads:
        th.join(60)
    return f"3 senders of a 45 MB message: {closed} connection(s) closed by the server", True


def probe_connection_flood(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    held, refused = [], 0
    for _ in range(40):
        try:
            held.append(ViserClient(t.url, keep=False))
        except websockets.exceptions.InvalidStatus as exc:
            refused += exc.response.status_code == 503
    time.sleep(2.0)
    for c in held:
        c.close()
    return (
        f"40 connections: {len(held)} served (with the 2 tabs), {refused} refused with 503",
        refused > 0,
    )


def probe_garbage(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    i1, arena = user.find_gui("I1 left IR"), user.find_gui("Arena")
    with ViserClient(t.url, keep=False) as attacker:
        # Paced just under the rate limit (a faster sender is cut off as a flood instead).
        for k in range(300):
            value = (float("nan"), "abc", None, [1], {"x": 1}, 1e308)[k % 6]
            update = {"type": "GuiUpdateMessage", "uuid": (i1, arena)[k % 2]}
            attacker.send({**update, "updates": {"value": value}})
            attacker.ws.send(b"\xc1\xc1")
            attacker.send({"type": "ShareUrlRequest"})
            time.sleep(3 / 180)
    ok = "arena flat" in latest_status(watcher)
    return "900 messages (NaN/str/None/list values, undecodable bytes, share requests) in 5 s", ok


def probe_unknown_fields(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    i1 = user.find_gui("I1 left IR")
    flat = frame({"type": "GuiUpdateMessage", "uuid": i1, "updates": {"value": 0}})
    # The same frame with its value (the last byte) replaced by 2000 nested one-element lists;
    # the length field is rewritten for the longer payload.
    payload = flat[6:-1] + b"\x91" * 2000 + b"\x00"
    nested = bytes([0x82, 0x80 | 126]) + len(payload).to_bytes(2, "big") + b"\0\0\0\0" + payload
    sent = refused = 0
    end = time.monotonic() + 5.0
    while time.monotonic() < end:
        try:
            with SilentClient(t.url, handshake=False) as client:
                client.send({**CAMERA, "extra": 1})
                client.sock.sendall(nested)
                sent += 2
        except ConnectionError:
            refused += 1  # more new connections per second than the lab takes (429)
        time.sleep(0.02)
    return (
        f"{sent} messages (cameras with an unknown field, values nested 2000 deep), one "
        f"connection each; {refused} connections refused with 429",
        True,
    )


def probe_reconnect_bursts(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    reset = user.find_gui("Reset")
    press = frame({"type": "GuiUpdateMessage", "uuid": reset, "updates": {"value": True}})
    connections = 0
    end = time.monotonic() + 5.0
    while time.monotonic() < end:
        try:
            with SilentClient(t.url) as client:
                connections += 1
                client.sock.sendall(press * 400)
        except OSError:
            pass
    return f"{connections} connections, each pressing Reset 400 times at once", True


def probe_ping_flood(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    ping = bytes([0x89, 0x80]) + b"\0\0\0\0"
    sent = connections = 0
    end = time.monotonic() + 5.0
    while time.monotonic() < end:
        try:
            with SilentClient(t.url) as client:
                connections += 1
                while time.monotonic() < end:
                    client.sock.sendall(ping * 500)
                    sent += 500
        except OSError:
            time.sleep(0.05)
    return f"{sent / 5:,.0f} pings/s for 5 s over {connections} connection(s)", True


def probe_slot_holders(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    holders = [SilentClient(t.url, handshake=k % 2 == 0) for k in range(30)]
    try:
        refused = ws_status(lambda: ViserClient(t.url, keep=False))
        freed = wait_for(
            lambda: ws_status(lambda: ViserClient(t.url, keep=False)) == "accepted", 45.0, 1.0
        )
    finally:
        for h in holders:
            h.close()
    return (
        f"30 clients that never read (half never handshake): a new tab first {refused}, "
        f"then admitted: {freed}",
        freed,
    )


PROBES: dict[str, Callable[[Target, ViserClient, ViserClient], tuple[str, bool]]] = {
    "cross-origin websocket": probe_cross_origin,
    "DNS rebinding": probe_rebinding,
    "no token": probe_no_token,
    "state injection": probe_state_injection,
    "updates before handshake": probe_before_handshake,
    "download spam": probe_download_spam,
    "slider flood": probe_slider_flood,
    "arena flood": probe_arena_flood,
    "45 MB messages": probe_big_messages,
    "connection flood": probe_connection_flood,
    "malformed values": probe_garbage,
    "unknown fields, deep nesting": probe_unknown_fields,
    "reconnect bursts": probe_reconnect_bursts,
    "ping flood": probe_ping_flood,
    "slot holders": probe_slot_holders,
}


def cli_probes() -> list[Outcome]:
    """Bad command lines: each must end in one line and a non-zero exit within seconds."""
    cases = {
        "serve --host 10.255.255.1": ["serve", "--host", "10.255.255.1", "--port", "0"],
        "serve --host evil.invalid": ["serve", "--host", "evil.invalid", "--port", "0"],
        "serve --host ''": ["serve", "--host", "", "--port", "0"],
        "run --seconds-scale 1e-300": [
            "run",
            "fig3",
            "--out",
            "/tmp/x",
            "--seconds-scale",
            "1e-300",
        ],
        "run --out ''": ["run", "fig3", "--out", ""],
    }
    outcomes = []
    for name, argv in cases.items():
        start = time.monotonic()
        try:
            done = subprocess.run(
                [sys.executable, "-m", "app.cli", *argv],
                cwd=ROOT,
                capture_output=True,
                text=True,
                timeout=30,
            )
            seconds = time.monotonic() - start
            lines = done.stderr.strip().splitlines()
            ok = done.returncode != 0 and len(lines) == 1 and "Traceback" not in done.stderr
            result = f"exit {done.returncode} in {seconds:.1f} s: {lines[-1] if lines else ''}"
        except subprocess.TimeoutExpired:
            ok, result = False, "still running after 30 s"
        outcomes.append(Outcome(f"cli {name}", result, ok, in_sync=True))
    return outcomes


# -- running them ---------------------------------------------------------------------------------


def run_probe(
    name: str,
    t: Target,
    user: ViserClient,
    watcher: ViserClient,
    baseline: float,
    settle: float,
    log_lines: Callable[[], list[str]],
    seq: int,
) -> Outcome:
    watcher.clear()
    before = rss_mb(t.pid)
    peak = [before]
    stop = threading.Event()

    def sample_memory() -> None:
        while not stop.wait(0.1):
            peak[0] = max(peak[0], rss_mb(t.pid))

    sampler = threading.Thread(target=sample_memory, daemon=True)
    sampler.start()
    lines_before = len(log_lines())
    started = time.monotonic()
    try:
        result, ok = PROBES[name](t, user, watcher)
    except Exception as exc:  # a probe that breaks is a result, not a crash of the script
        result, ok = f"probe failed: {exc!r}", False
    # At least a few full windows of status samples, and one after the probe has ended.
    time.sleep(max(1.2, MIN_OBSERVED_S - (time.monotonic() - started)))
    stop.set()
    sampler.join()
    samples = clock_samples(watcher)
    rtfs = window_rtfs(samples)
    ran = window_rtfs(samples, due=False)
    deadline = time.monotonic() + settle
    after = rss_mb(t.pid)
    while after > baseline + MEMORY_TOLERANCE_MB and time.monotonic() < deadline:
        time.sleep(1.0)
        after = rss_mb(t.pid)
    synced = in_sync(user, watcher, round(0.05 + (seq * 0.37) % 0.9, 2))
    new_lines = log_lines()[lines_before:]
    return Outcome(
        name,
        result,
        ok,
        rss_before=before,
        rss_peak=peak[0],
        rss_after=after,
        rtf_min=min(rtfs) if rtfs else float("nan"),
        rtf_max=max(rtfs) if rtfs else float("nan"),
        ran_min=min(ran) if ran else float("nan"),
        ran_max=max(ran) if ran else float("nan"),
        late_max_ms=1000 * max((late for _, _, late in samples), default=float("nan")),
        in_sync=synced,
        log_lines=len(new_lines),
    )


def table(outcomes: list[Outcome], baseline: float) -> str:
    rows = [
        "| probe | result | memory before / peak / after (MB) | real-time factor, 1 s windows "
        "| same, from when periods ran | most late period (ms) | tabs in sync | log lines |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for o in outcomes:
        memory = (
            f"{o.rss_before:.0f} / {o.rss_peak:.0f} / {o.rss_after:.0f}" if o.rss_before else "-"
        )
        rtf = f"{o.rtf_min:.3f} - {o.rtf_max:.3f}" if o.rtf_min == o.rtf_min else "-"
        late = f"{o.late_max_ms:.0f}" if o.late_max_ms == o.late_max_ms else "-"
        ran = f"{o.ran_min:.3f} - {o.ran_max:.3f}" if o.ran_min == o.ran_min else "-"
        rows.append(
            f"| {o.probe} | {o.result} | {memory} | {rtf} | {ran} | {late} | "
            f"{'yes' if o.in_sync else 'NO'} | "
            f"{o.log_lines if o.rss_before else '-'} |"
        )
    return "\n".join(rows) + f"\n\nBaseline memory {baseline:.0f} MB."


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", help="attack a running lab at this URL (with its token)")
    parser.add_argument("--pid", type=int, help="the running lab's process id (with --url)")
    parser.add_argument("--settle", type=float, default=30.0, help="s to wait for memory")
    parser.add_argument("--only", nargs="*", choices=list(PROBES) + ["cli"], default=None)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if (args.url is None) != (args.pid is None):
        parser.error("--url and --pid go together")

    log_file = tempfile.NamedTemporaryFile("w+", suffix=".log", delete=False)  # noqa: SIM115
    served = None
    if args.url is None:
        served = ServedLab(log=log_file)
        target = Target(served.url, served.pid, Path(log_file.name))
    else:
        target = Target(args.url, args.pid, None)

    def log_lines() -> list[str]:
        if target.log is None:
            return []
        return target.log.read_text(errors="replace").splitlines()

    outcomes: list[Outcome] = []
    try:
        user = ViserClient(target.url, keep=False)
        watcher = ViserClient(target.url, keep=False)
        user.find_gui("I5 step direction", timeout=30)
        watcher.find_gui("I5 step direction", timeout=30)
        time.sleep(3.0)
        baseline = rss_mb(target.pid)
        names = [n for n in PROBES if args.only is None or n in args.only]
        for seq, name in enumerate(names):
            outcome = run_probe(name, target, user, watcher, baseline, args.settle, log_lines, seq)
            outcomes.append(outcome)
            if not args.json:
                print(f"{name}: {outcome.result}", flush=True)
        user.close()
        watcher.close()
        if args.only is None or "cli" in args.only:
            outcomes += cli_probes()
    finally:
        if served is not None:
            served.stop()
    lines = log_lines()
    tracebacks = [ln for ln in lines if "Traceback" in ln or ln.startswith((" ", "\t"))]
    checks = {
        "every probe refused or survived": all(o.ok for o in outcomes),
        "real time within 2 % in every 1 s window": all(
            max(abs(x - 1) for x in (o.rtf_min, o.rtf_max, o.ran_min, o.ran_max)) <= RTF_TOLERANCE
            for o in outcomes
            if o.rss_before
        ),
        "memory back within 50 MB of baseline": all(
            o.rss_after <= baseline + MEMORY_TOLERANCE_MB for o in outcomes if o.rss_before
        ),
        "well-behaved tabs in sync": all(o.in_sync for o in outcomes),
        "log: single lines only, no traceback": not tracebacks,
    }
    if args.json:
        print(
            json.dumps(
                {
                    "baseline_mb": baseline,
                    "probes": [o.__dict__ for o in outcomes],
                    "checks": checks,
                },
                indent=2,
            )
        )
    else:
        print()
        print(table(outcomes, baseline))
        print(f"Server log: {len(lines)} lines" + (f", e.g. {lines[-1]!r}" if lines else ""))
        for name, ok in checks.items():
            print(f"{'PASS' if ok else 'FAIL'}  {name}")
        for line in tracebacks[:5]:
            print(f"      {line}")
    return 0 if all(checks.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
