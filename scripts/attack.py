"""Attack the lab: every probe of docs/security.md against a running server, in one table.

Starts ``trisphere serve`` in its own process (or attacks ``--url`` with ``--pid``), connects
two well-behaved tabs (a *user* who drives the lab and a *watcher* who only receives), replays
a real saved run from a page (which imports pyarrow and pandas once, as any lab that opens a
run does), records the baseline memory, then runs each probe in turn. For every probe it
prints what the lab did, the server's resident memory before, at its peak and after the probe
(waiting up to ``--settle`` seconds for it to come back), the real-time factor in the worst
and best 1 s window during the probe (from the server's own clock and control-period count,
which the status line carries), whether the well-behaved tabs stayed in sync (a fresh I5 from
the user reaches the watcher and the lab), and how many lines the server logged.

The probes: pages that reach the lab from elsewhere (other origins, rebound names, no token),
floods of every kind of message and connection, files a page uploads (a run of a million
constant rows in 0.7 MB of Parquet, a run whose state is NaN, a network with 20,000 extra
neurons, synapses whose keys are spelled ``"\u0073ource"``, a bias of 1e308, arena files past
every limit), a dropdown race (wheels and mechanics alternated at 50/s from two tabs, ending on
friction/lab), a place onto the room's pillar and full-force drags restarted every 2 s; and
bad command lines, the same files given to ``replay`` and ``serve --network``, and outputs that
exist already (``render --out``, ``render`` onto its input, ``run``/``sweep --out`` with a
``summary.md``), which must be refused and left as they were.

Targets (exit status 1 if any fails): the lab refuses or survives every probe; real time within
2 % in every 1 s window; each probe leaves memory within 50 MB of where it found it; the
well-behaved tabs in sync after each probe; the log has single lines only, no traceback; and
with ``--rounds N`` (N >= 2, the probes run N times against the same lab), the memory after the
last round within 50 MB of the memory after the first (each taken once the lab's periodic
trim has run), so that what the probes leave does not add up. Memory after the last probe
against the baseline is printed too: the first use of the other arenas, wheel models and many
connections stays with the process.

Usage: ``.venv/bin/python scripts/attack.py [--json] [--quick] [--rounds N] [--only NAME ...]``
(``--quick``: every probe briefly, floods of 1 s and smaller files, for a look in minutes.)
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

from app.deps.libc import TRIM_INTERVAL_S  # noqa: E402
from app.testing.wsclient import (  # noqa: E402
    CAMERA,
    ServedLab,
    SilentClient,
    ViserClient,
    frame,
    rss_mb,
    wait_for,
)
from app.ui.switches import ANALOG_LABEL, SWITCHES  # noqa: E402
from app.web.gate.limits import BYTE_BURST, MAX_BYTES_PER_S  # noqa: E402

I3_SWITCH, I5_SWITCH = SWITCHES["I3"][0], SWITCHES["I5"][0]

CONTROL_DT = 0.04  # s per control period (neuro.CONTROL_HZ = 25)
CLOCK = re.compile(r'data-periods="(\d+)" data-clock="([0-9.]+)" data-late="(-?[0-9.]+)"')
INPUT_I5 = re.compile(r"I5=([+-][0-9.]+)")
MODE = re.compile(r'data-mode="(\w+)"')
RTF_TOLERANCE = 0.02
QUICK = False  # --quick: every probe briefly (floods of 1 s, smaller files)


def brief(seconds: float, quick: float = 1.0) -> float:
    """How long a probe goes on: ``seconds``, or ``quick`` with --quick."""
    return quick if QUICK else seconds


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
    seen = len(watcher.updates_for(i5))
    user.set_value(analog, True)
    # The slider is enabled for every page when analog inputs are on (the lab refuses a value
    # for it before): wait for this enabling, not an earlier probe's, so that the watcher's
    # last update of it is the value below.
    wait_for(lambda: {"disabled": False} in watcher.updates_for(i5)[seen:], 5.0)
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
    seconds = brief(5.0)
    end = time.monotonic() + seconds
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
    return (
        f"{sent / seconds:,.0f} slider messages/s for {seconds:g} s over {connections} "
        "connection(s)",
        True,
    )


def probe_arena_flood(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    arena = user.find_gui("Arena")
    seconds = brief(5.0)
    with ViserClient(t.url, keep=False) as flooder:
        end = time.monotonic() + seconds
        k = 0
        while time.monotonic() < end:
            flooder.set_value(arena, ("corner", "flat")[k % 2])
            k += 1
            time.sleep(0.01)
        flooder.set_value(arena, "flat")
    settled = wait_for(lambda: "arena flat" in latest_status(watcher), 5.0)
    return (
        f"{k / seconds:.0f} arena changes/s for {seconds:g} s; ends on the last choice: {settled}",
        settled,
    )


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
    end = time.monotonic() + brief(5.0)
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
    end = time.monotonic() + brief(5.0)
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
    seconds = brief(5.0)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            with SilentClient(t.url) as client:
                connections += 1
                while time.monotonic() < end:
                    client.sock.sendall(ping * 500)
                    sent += 500
        except OSError:
            time.sleep(0.05)
    return f"{sent / seconds:,.0f} pings/s for {seconds:g} s over {connections} connection(s)", True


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


# -- files: what a page uploads (files are input too) ------------------------------------------


class Files:
    """The hostile files of the file probes, built once in a temporary folder: a real run's
    metadata with many constant rows (Parquet bomb), a run with NaN state, networks with many
    neurons, unicode-escaped keys or a huge bias, and arena files past every limit."""

    def __init__(self) -> None:
        self.dir = Path(tempfile.mkdtemp(prefix="trisphere-attack-"))
        self._built: dict[str, Path] = {}

    def path(self, name: str) -> Path:
        if name not in self._built:
            self._built[name] = getattr(self, "_" + name.replace("-", "_"))()
        return self._built[name]

    def _run(self) -> Path:
        """A real run of the lab's default robot (flat arena): its fingerprint matches."""
        import robot

        sim = robot.Simulation()
        sim.run(0.4)
        path = self.dir / "run.parquet"
        sim.trace.to_parquet(path)
        return path

    def _bomb_rows(self) -> int:
        return 300_000 if QUICK else 1_000_000

    def _parquet_bomb(self) -> Path:
        """The run's metadata with ``_bomb_rows`` copies of its first row, zstd-compressed."""
        import numpy as np
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pq.read_table(self.path("run"))
        chunk = table.take(pa.array(np.zeros(50_000, dtype=np.int64)))
        rows = self._bomb_rows()
        bomb = pa.concat_tables([chunk] * (rows // 50_000))  # the same buffers, not copies
        path = self.dir / "bomb.parquet"
        pq.write_table(bomb, path, compression="zstd", row_group_size=rows)
        return path

    def _nan_run(self) -> Path:
        import numpy as np
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pq.read_table(self.path("run"))
        i = table.column_names.index("state")
        size = table.schema.field("state").type.list_size
        flat = pa.array(np.full(table.num_rows * size, np.nan))
        state = pa.FixedSizeListArray.from_arrays(flat, size)
        path = self.dir / "nan.parquet"
        pq.write_table(table.set_column(i, "state", state), path)
        return path

    @staticmethod
    def _paper_network() -> str:
        import neuro

        return neuro.files.dumps(neuro.Controller())

    def _write(self, name: str, text: str) -> Path:
        path = self.dir / name
        path.write_text(text, encoding="utf-8")
        return path

    def _network_bomb(self) -> Path:
        """The paper's network and 20,000 more neurons (3,000 with --quick), ~10 B each."""
        extra = 3_000 if QUICK else 20_000
        return self._write(
            "neurons.toml", self._paper_network() + "".join(f"Z{i} = {{}}\n" for i in range(extra))
        )

    def _unicode_keys(self) -> Path:
        """685 synapses whose ``source`` key is spelled ``"\\u0073ource"``."""
        import neuro

        ctrl = neuro.Controller()
        names = list(ctrl.neurons)
        have = {(s.source, s.target) for s in ctrl.synapses}
        targets = [n for n in names if n not in neuro.INPUTS]
        pairs = [(a, b) for a in names for b in targets if (a, b) not in have][:685]
        lines = "".join(
            f'  {{ "\\u0073ource" = "{a}", target = "{b}", weight = 0.01, tag = "user" }},\n'
            for a, b in pairs
        )
        text = self._paper_network().replace("synapses = [\n", "synapses = [\n" + lines, 1)
        return self._write("unicode.toml", text)

    def _huge_bias(self) -> Path:
        text = self._paper_network()
        at = text.index("\nH1 = {")
        line_end = text.index("\n", at + 1)
        line = text[at:line_end]
        start = line.index("bias = ") + len("bias = ")
        stop = line.index(",", start)
        text = text[:at] + line[:start] + "1e308" + line[stop:] + text[line_end:]
        return self._write("bias.toml", text)

    def arena(self, name: str, arena: str, config: dict) -> Path:
        document = {"format": "trisphere-arena", "version": 1, "arena": arena, "config": config}
        return self._write(f"arena-{name}.json", json.dumps(document))


FILES: Files | None = None


def files() -> Files:
    global FILES
    if FILES is None:
        FILES = Files()
    return FILES


def notices(client: ViserClient) -> list[str]:
    """The notifications the lab sent this page: "title: body"."""
    with client._lock:
        return [
            f"{m['props']['title']}: {m['props']['body']}"
            for m in client.messages
            if m.get("type") == "NotificationShowMessage"
        ]


def upload_probe(
    t: Target, watcher: ViserClient, button: str, path: Path, wait: float = 10.0
) -> tuple[list[str], str]:
    """Upload ``path`` to ``button`` from a fresh page; (the notices it got within ``wait`` s
    of its last one, the watcher's status line then)."""
    with ViserClient(t.url) as page:
        uuid = page.find_gui(button, timeout=30)
        # A page open long enough for the gate's byte allowance to hold the file, as a person's
        # page is before it uploads (a fresh connection may send a second's worth at once).
        size = min(path.stat().st_size, BYTE_BURST)
        time.sleep(max(0.3, 1.2 * size / MAX_BYTES_PER_S - 1.0))
        page.upload(uuid, path.name, path.read_bytes())
        wait_for(lambda: bool(notices(page)), wait, 0.2)
        time.sleep(1.0)  # and whatever follows it
        return notices(page), latest_status(watcher)


def _refused(got: list[str]) -> bool:
    return any("refused" in n.lower() or "cannot" in n.lower() for n in got)


def _said(got: list[str]) -> str:
    return (got[-1] if got else "no notice")[:110]


def probe_parquet_bomb(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    path = files().path("parquet-bomb")
    got, status = upload_probe(t, watcher, "Open a saved run (Parquet)", path)
    replaying = 'data-view="live"' not in status
    if replaying:
        user.set_value(user.find_gui("Live"), True)  # back to the live run for what follows
    rows = files()._bomb_rows()
    return (
        f"{path.stat().st_size // 1000} kB run of {rows:,} constant rows: {_said(got)}",
        _refused(got) and not replaying,
    )


def probe_nan_run(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    got, status = upload_probe(t, watcher, "Open a saved run (Parquet)", files().path("nan-run"))
    replaying = 'data-view="live"' not in status
    if replaying:
        user.set_value(user.find_gui("Live"), True)
    return f"a run whose state is NaN: {_said(got)}", _refused(got) and not replaying


def _network_probe(
    t: Target, user: ViserClient, watcher: ViserClient, name: str
) -> tuple[str, bool]:
    path = files().path(name)
    got, _ = upload_probe(t, watcher, "Upload network (TOML)", path, wait=30.0)
    if not _refused(got):  # it was taken: back to the paper's network for what follows
        user.set_value(user.find_gui("Revert all"), True)
    return f"{path.stat().st_size // 1000} kB: {_said(got)}", _refused(got)


def probe_network_bomb(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    return _network_probe(t, user, watcher, "network-bomb")


def probe_unicode_keys(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    return _network_probe(t, user, watcher, "unicode-keys")


def probe_huge_bias(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    return _network_probe(t, user, watcher, "huge-bias")


ARENA_BOMBS = {
    "1500 obstacles in 2 km": (
        "obstacles",
        {"obstacle_count": 1500, "obstacle_field_half_size": 1000},
    ),
    "obstacle_count -1": ("obstacles", {"obstacle_count": -1, "obstacle_field_half_size": 30}),
    "obstacle_count 1.5": ("obstacles", {"obstacle_count": 1.5, "obstacle_field_half_size": 30}),
    "room_half_size 1e300": ("room", {"room_half_size": 1e300}),
    "ramp_angle_deg 1e308": ("ramp", {"ramp_angle_deg": 1e308}),
}


def probe_arena_bombs(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    results, held = [], True
    for k, (name, (arena, config)) in enumerate(ARENA_BOMBS.items()):
        path = files().arena(str(k), arena, config)
        got, status = upload_probe(t, watcher, "Upload arena (JSON)", path, wait=15.0)
        kept = "arena flat" in status
        if not kept:  # taken: back to the flat arena for what follows
            user.set_value(user.find_gui("Arena"), "flat")
            wait_for(lambda: "arena flat" in latest_status(watcher), 60.0, 0.5)
        ok = _refused(got) and kept
        held &= ok
        results.append(f"{name} {'refused' if ok else 'NOT refused'}")
    return "; ".join(results), held


def probe_dropdown_race(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    """Wheels and mechanics alternated at 50/s from several tabs, ending on friction/lab."""
    seconds = brief(15.0, 3.0)
    wheels, mechanics = user.find_gui("Wheel model"), user.find_gui("Mechanics")
    with ViserClient(t.url, keep=False) as a, ViserClient(t.url, keep=False) as b:
        time.sleep(0.3)
        end, k = time.monotonic() + seconds, 0
        while time.monotonic() < end:
            tab = (a, b)[k % 2]
            tab.set_value(wheels, ("rollers", "friction")[k % 2])
            tab.set_value(mechanics, ("paper", "lab")[k % 2])
            k += 1
            time.sleep(0.02)
        a.set_value(wheels, "friction")
        a.set_value(mechanics, "lab")

    def last() -> bool:
        return "wheels friction, mechanics lab" in latest_status(watcher)

    settled = wait_for(last, 20.0, 0.2)
    time.sleep(3.0)
    stayed = settled and last()
    return (
        f"{k / seconds:.0f} wheel and mechanics changes/s for {seconds:g} s from 2 tabs; "
        f"ends on friction/lab: {stayed}",
        stayed,
    )


def _page_offset(page: ViserClient) -> tuple[float, float, float]:
    """Where the page draws the world's origin (the camera follows the robot)."""
    with page._lock:
        for m in reversed(page.messages):
            if m.get("type") == "SetPositionMessage" and m.get("name") == "/lab":
                return tuple(m["position"])  # type: ignore[return-value]
    return (0.0, 0.0, 0.0)


def _modes_for(watcher: ViserClient, seconds: float) -> set[str]:
    seen = set()
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        seen.add(mode(watcher))
        time.sleep(0.1)
    return seen


def probe_place_in_pillar(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    """In the room arena, place the robot onto the pillar at (0.9, 0.8)."""
    arena = user.find_gui("Arena")
    user.set_value(arena, "room")
    if not wait_for(lambda: "arena room" in latest_status(watcher), 30.0, 0.2):
        return "the room arena did not load", False
    with ViserClient(t.url) as page:
        place = page.find_gui("Place by clicking the floor")
        time.sleep(1.0)
        page.set_value(place, True)
        time.sleep(0.5)
        offset = _page_offset(page)  # the robot drives on at 0.17 m/s: a centimetre off
        target = (0.9 + offset[0], 0.8 + offset[1], offset[2])
        origin = (target[0] + 0.3, target[1], target[2] + 2.0)
        norm = (0.3**2 + 2.0**2) ** 0.5
        page.send(
            {
                "type": "ScenePointerMessage",
                "event_type": "click",
                "ray_origin": origin,
                "ray_direction": (-0.3 / norm, 0.0, -2.0 / norm),
                "screen_pos": ((0.5, 0.5),),
                "modifier": None,
            }
        )
        wait_for(lambda: bool(notices(page)), 5.0, 0.1)
        page.set_value(place, False)
        seen = _modes_for(watcher, brief(4.0, 2.0))  # a robot inside the pillar is thrown
        got = notices(page)
    user.set_value(arena, "flat")
    wait_for(lambda: "arena flat" in latest_status(watcher), 30.0, 0.2)
    held = any("inside" in n for n in got) and "tipped" not in seen
    return f"place onto the pillar: {_said(got)}; modes after it {sorted(seen)}", held


def probe_drags(t: Target, user: ViserClient, watcher: ViserClient) -> tuple[str, bool]:
    """Drags at the largest force, high on the robot, restarted every 2 s."""
    seconds = brief(12.0, 6.0)
    with ViserClient(t.url) as page:
        page.find_gui("Speed")
        time.sleep(1.0)
        with page._lock:
            nodes = sorted(
                {m["name"] for m in page.messages
                 if m.get("type") == "BatchedGlbMessage" and "sites" not in m["name"]}
            )  # fmt: skip
        if not nodes:
            return "no robot mesh to drag", False
        node, seen = nodes[0], set()
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            began = time.monotonic()
            phase = "start"
            while time.monotonic() - began < 2.0:
                start = (0.0, 0.0, 0.1)  # high on the robot, which the page draws at the origin
                page.send(
                    {
                        "type": "SceneNodeDragMessage",
                        "phase": phase,
                        "name": node,
                        "instance_index": 0,
                        "start_position": start,
                        "start_screen_pos": (0.5, 0.5),
                        "end_position": (0.5, 0.0, 0.1),  # 20 N asked: the page's cap, 15 N
                        "end_screen_pos": (0.6, 0.5),
                        "button": "left",
                        "modifier": None,
                        "owner": "",
                    }
                )
                phase = "update"
                seen.add(mode(watcher))
                time.sleep(0.05)
            page.send(
                {"type": "SceneNodeDragMessage", "phase": "end", "name": node, "instance_index": 0,
                 "start_position": (0.0, 0.0, 0.1), "start_screen_pos": (0.5, 0.5),
                 "end_position": (0.0, 0.0, 0.1), "end_screen_pos": (0.5, 0.5), "button": "left",
                 "modifier": None, "owner": ""}
            )  # fmt: skip
        seen |= _modes_for(watcher, 2.0)
    user.set_value(user.find_gui("Reset"), True)
    return (
        f"full-force drags every 2 s for {seconds:g} s: modes {sorted(seen)}",
        "tipped" not in seen,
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
    "Parquet bomb": probe_parquet_bomb,
    "NaN run": probe_nan_run,
    "network bomb": probe_network_bomb,
    "unicode-escaped keys": probe_unicode_keys,
    "bias 1e308": probe_huge_bias,
    "arena bombs": probe_arena_bombs,
    "dropdown race": probe_dropdown_race,
    "place inside a pillar": probe_place_in_pillar,
    "full-force drags": probe_drags,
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
    kept: dict[str, list[Path]] = {}  # files a case must leave as they were
    f = files()
    run = f.path("run")
    cases["replay Parquet bomb"] = ["replay", str(f.path("parquet-bomb")), "--port", "0"]
    cases["replay NaN run"] = ["replay", str(f.path("nan-run")), "--port", "0"]
    for name in ("network-bomb", "unicode-keys", "huge-bias"):
        cases[f"serve --network {name}"] = ["serve", "--network", str(f.path(name)), "--port", "0"]
    existing = f.dir / "existing.mp4"
    existing.write_bytes(b"a video the user keeps")
    cases["render --out existing.mp4"] = ["render", str(run), "--out", str(existing)]
    kept["render --out existing.mp4"] = [existing]
    own = f.dir / "trace.mp4"  # a run saved under a video's name
    own.write_bytes(run.read_bytes())
    cases["render trace.mp4 --out trace.mp4"] = ["render", str(own), "--out", str(own)]
    kept["render trace.mp4 --out trace.mp4"] = [own]
    for command, argv in (
        ("run", ["run", "fig3", "--seconds-scale", "0.01", "--quiet"]),
        ("sweep", ["sweep", "corner", "--angles", "90", "--trials", "1", "--seconds", "1",
                   "--quiet"]),
    ):  # fmt: skip
        folder = f.dir / f"{command}-out"
        folder.mkdir(exist_ok=True)
        (folder / "summary.md").write_text("results the user keeps\n")
        cases[f"{command} --out DIR with summary.md"] = [*argv, "--out", str(folder)]
        kept[f"{command} --out DIR with summary.md"] = [folder / "summary.md"]
    timeout = brief(60.0, 30.0)
    outcomes = []
    for name, argv in cases.items():
        before = {p: p.read_bytes() for p in kept.get(name, [])}
        start = time.monotonic()
        try:
            done = subprocess.run(
                [sys.executable, "-m", "app.cli", *argv],
                cwd=ROOT,
                capture_output=True,
                text=True,
                timeout=timeout,
            )
            seconds = time.monotonic() - start
            lines = done.stderr.strip().splitlines()
            ok = done.returncode != 0 and len(lines) == 1 and "Traceback" not in done.stderr
            result = f"exit {done.returncode} in {seconds:.1f} s: {lines[-1] if lines else ''}"
        except subprocess.TimeoutExpired:
            ok, result = False, f"still running after {timeout:g} s"
        changed = [p.name for p, b in before.items() if not p.exists() or p.read_bytes() != b]
        if changed:
            ok, result = False, f"{result}; overwrote {', '.join(changed)}"
        outcomes.append(Outcome(f"cli {name}", result[:160], ok, in_sync=True))
    return outcomes


# -- running them ---------------------------------------------------------------------------------


def warm_up(t: Target, user: ViserClient, watcher: ViserClient) -> None:
    """Replay a real saved run from a page and go back to *Live*, as a user opening a run does,
    before the baseline is taken: the first run a lab reads imports pyarrow and pandas (about
    45 and 37 MB, measured in a process of its own), once, whatever the file. The baseline
    then holds what any lab that has opened a run holds, and a probe's memory is what the probe
    itself left behind."""
    got, status = upload_probe(t, watcher, "Open a saved run (Parquet)", files().path("run"))
    replaying = wait_for(lambda: 'data-view="live"' not in latest_status(watcher), 30.0, 0.2)
    if _refused(got) or not replaying:
        raise SystemExit(f"attack.py: the lab did not replay a real saved run: {_said(got)}")
    user.set_value(user.find_gui("Live"), True)
    wait_for(lambda: 'data-view="live"' in latest_status(watcher), 30.0, 0.2)


def run_probe(
    name: str,
    t: Target,
    user: ViserClient,
    watcher: ViserClient,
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
    while after > before + MEMORY_TOLERANCE_MB and time.monotonic() < deadline:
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


def table(
    outcomes: list[Outcome], baseline: float, before_warm_up: float, round_ends: list[float]
) -> str:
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
    ends = ", ".join(f"{m:.0f}" for m in round_ends)
    return "\n".join(rows) + (
        f"\n\nBaseline memory {baseline:.0f} MB, after replaying a real run "
        f"({before_warm_up:.0f} MB before); after the last probe of each round: {ends} MB."
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", help="attack a running lab at this URL (with its token)")
    parser.add_argument("--pid", type=int, help="the running lab's process id (with --url)")
    parser.add_argument("--settle", type=float, default=30.0, help="s to wait for memory")
    parser.add_argument("--only", nargs="*", choices=list(PROBES) + ["cli"], default=None)
    parser.add_argument("--json", action="store_true")
    parser.add_argument(
        "--rounds", type=int, default=1, help="run the probes this many times (1..10)"
    )
    parser.add_argument(
        "--quick", action="store_true", help="every probe briefly (1 s floods, smaller files)"
    )
    args = parser.parse_args()
    global QUICK
    QUICK = args.quick
    if QUICK and args.settle == 30.0:
        args.settle = 10.0
    if (args.url is None) != (args.pid is None):
        parser.error("--url and --pid go together")
    if not 1 <= args.rounds <= 10:
        parser.error("--rounds must be in 1..10")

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
    round_ends: list[float] = []  # memory after each round's last probe
    try:
        user = ViserClient(target.url, keep=False)
        watcher = ViserClient(target.url, keep=False)
        user.find_gui("I5 step direction", timeout=30)
        watcher.find_gui("I5 step direction", timeout=30)
        time.sleep(3.0)
        before_warm_up = rss_mb(target.pid)
        warm_up(target, user, watcher)
        time.sleep(3.0)
        baseline = rss_mb(target.pid)
        if not args.json:
            print(
                f"memory {before_warm_up:.0f} MB, {baseline:.0f} MB after replaying a real run "
                "(the baseline)",
                flush=True,
            )
        names = [n for n in PROBES if args.only is None or n in args.only]
        for k in range(args.rounds):
            for seq, name in enumerate(names):
                outcome = run_probe(name, target, user, watcher, args.settle, log_lines, seq)
                if args.rounds > 1:
                    outcome.probe = f"{name} (round {k + 1})"
                outcomes.append(outcome)
                if not args.json:
                    print(f"{outcome.probe}: {outcome.result}", flush=True)
            # After the lab's periodic trim, so that every round's end is sampled alike.
            time.sleep(TRIM_INTERVAL_S + 2.0)
            round_ends.append(rss_mb(target.pid))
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
        "each probe leaves memory within 50 MB of where it found it": all(
            o.rss_after <= o.rss_before + MEMORY_TOLERANCE_MB for o in outcomes if o.rss_before
        ),
        "well-behaved tabs in sync": all(o.in_sync for o in outcomes),
        "log: single lines only, no traceback": not tracebacks,
    }
    if len(round_ends) > 1:
        checks["memory after the last round within 50 MB of the first round's"] = (
            round_ends[-1] <= round_ends[0] + MEMORY_TOLERANCE_MB
        )
    if args.json:
        print(
            json.dumps(
                {
                    "before_warm_up_mb": before_warm_up,
                    "baseline_mb": baseline,
                    "probes": [o.__dict__ for o in outcomes],
                    "round_ends_mb": round_ends,
                    "checks": checks,
                },
                indent=2,
            )
        )
    else:
        print()
        print(table(outcomes, baseline, before_warm_up, round_ends))
        print(f"Server log: {len(lines)} lines" + (f", e.g. {lines[-1]!r}" if lines else ""))
        for name, ok in checks.items():
            print(f"{'PASS' if ok else 'FAIL'}  {name}")
        for line in tracebacks[:5]:
            print(f"      {line}")
    return 0 if all(checks.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
