"""The lab as a process: bad model files, a busy port, signals, and the address it binds."""

from __future__ import annotations

import contextlib
import gc
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from app.server import freeze_long_lived
from tests.support.paths import ROOT

URL = re.compile(r"Trisphere lab running at http://127\.0\.0\.1:(\d+)")


def serve_with_meshes(mesh_dir: Path) -> subprocess.CompletedProcess:
    code = (
        "import sys, pathlib, robot.model as m; m.MESH_DIR = pathlib.Path(sys.argv[1]); "
        "from app.cli import main; sys.exit(main(['serve', '--port', '0']))"
    )
    return subprocess.run(
        [sys.executable, "-c", code, str(mesh_dir)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_missing_model_file_is_one_line_and_non_zero(tmp_path):
    out = serve_with_meshes(tmp_path / "nothing-here")
    assert out.returncode == 1
    (line,) = out.stderr.strip().splitlines()
    assert line.startswith("trisphere: error: cannot build the robot model (missing ")
    assert "shell_lower.stl" in line and "shell_upper.stl" in line  # every missing file, by us
    assert "make_meshes.py" in line
    assert "Traceback" not in out.stderr + out.stdout


def test_corrupt_model_file_is_one_line_and_non_zero(tmp_path):
    for name in ("shell_lower.stl", "shell_upper.stl"):
        (tmp_path / name).write_bytes(b"this is not an STL file")
    out = serve_with_meshes(tmp_path)
    assert out.returncode == 1
    (line,) = out.stderr.strip().splitlines()
    assert line.startswith("trisphere: error: cannot build the robot model (")
    assert "make_meshes.py" in line
    assert "Traceback" not in out.stderr + out.stdout


class Server:
    """`trisphere serve` in a subprocess, with the URL it prints."""

    def __init__(self, *args: str) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "app.cli", "serve", *args],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            # A server that does not stop is sent SIGABRT (see stop), and Python's
            # faulthandler then prints where each of its threads is.
            env={**os.environ, "PYTHONFAULTHANDLER": "1"},
        )
        self.output: list[str] = []
        self.port: int | None = None
        deadline = time.monotonic() + 90
        assert self.proc.stdout is not None
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                break
            self.output.append(line)
            match = URL.search(line)
            if match:
                self.port = int(match.group(1))
                break
        assert self.port is not None, "".join(self.output)
        # Keep reading what the server prints, as a terminal does: a pipe left full would
        # block the server's next write (a log line while it stops) and look like a hang.
        self._reader = threading.Thread(target=self._drain, daemon=True)
        self._reader.start()

    def _drain(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.output.append(line)

    def stop(self, signum: int) -> float:
        """Send ``signum`` and return the seconds until the process exited."""
        t0 = time.monotonic()
        self.proc.send_signal(signum)
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.send_signal(signal.SIGABRT)  # faulthandler: every thread's stack
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.proc.wait(timeout=5)
            self._reader.join(timeout=2)
            raise AssertionError(
                "still running 10 s after the signal:\n" + "".join(self.output)
            ) from None
        return time.monotonic() - t0

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def listening_addresses(port: int) -> set[str]:
    """Local addresses with a socket listening on ``port`` (from /proc/net/tcp{,6})."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for row in Path(table).read_text().splitlines()[1:]:
            local, state = row.split()[1], row.split()[3]
            address, hex_port = local.split(":")
            if int(hex_port, 16) == port and state == "0A":  # LISTEN
                if len(address) == 8:
                    found.add(socket.inet_ntoa(bytes.fromhex(address)[::-1]))
                else:
                    found.add(address)
    return found


@pytest.mark.timing
@pytest.mark.parametrize(
    "signum", [pytest.param(signal.SIGINT, id="ctrl-c"), pytest.param(signal.SIGTERM, id="sigterm")]
)
def test_signal_stops_the_server_within_2_s_and_frees_the_port(signum):
    server = Server("--port", "0")
    try:
        assert listening_addresses(server.port) == {"127.0.0.1"}
        assert server.stop(signum) < 2.0
        assert server.proc.returncode in (0, 130)
        with socket.socket() as s:
            s.bind(("127.0.0.1", server.port))
    finally:
        server.kill()


def test_busy_port_serves_on_another_and_prints_the_real_url():
    with socket.socket() as blocker:
        blocker.bind(("127.0.0.1", 0))
        blocker.listen()
        busy = blocker.getsockname()[1]
        server = Server("--port", str(busy))
        try:
            assert server.port != busy
            assert any(f"port {busy} was busy" in line for line in server.output)
            assert listening_addresses(server.port) == {"127.0.0.1"}
        finally:
            server.kill()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc_trim")
def test_freed_memory_can_be_handed_back_to_the_os():
    from app.deps import libc

    assert libc.release_free_memory() is True


# Blocks of 2 MB freed between small live ones, after an 8 MB block was freed: what a rebuild
# does to the heap. Prints the resident megabytes they leave behind.
FREED_BLOCKS = """
import sys
import numpy as np
from app.deps import libc

def rss_mb():
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) / 1024 for line in f if line.startswith("VmRSS"))

if sys.argv[1] == "fixed":
    assert libc.fix_mmap_threshold()
big = np.ones((8 << 20) // 8)
del big
base = rss_mb()
blocks, pins = [], []
for _ in range(20):
    blocks.append(np.ones((2 << 20) // 8))
    pins.append(bytearray(4096))
del blocks
print(rss_mb() - base)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_a_fixed_mmap_threshold_gives_freed_model_sized_blocks_back():
    def left(mode: str) -> float:
        out = subprocess.run(
            [sys.executable, "-c", FREED_BLOCKS, mode],
            capture_output=True, text=True, check=True, cwd=ROOT,
        )  # fmt: skip
        return float(out.stdout)

    # glibc's own threshold has risen to 8 MB: the 2 MB blocks stay resident (7.7 MB measured).
    assert left("dynamic") > 5.0
    assert left("fixed") < 1.0


@pytest.mark.timing
def test_a_page_leaving_and_a_rebuild_give_freed_memory_back_within_seconds(lab, monkeypatch):
    """Not at the next 20 s trim: a flood of pages or rebuilds would outgrow it."""
    from app.deps import libc
    from app.sim.requests import Rebuild
    from app.testing.wsclient import ViserClient, wait_for
    from app.ui.gui import TRIM_DELAY_S

    trims: list[float] = []
    monkeypatch.setattr(libc, "release_free_memory", lambda: trims.append(time.monotonic()))
    time.sleep(0.5)  # the periodic trim of the start has run; the next is 20 s away

    def trim_after(event: Callable[[], object]) -> float:
        seen = len(trims)
        event()
        start = time.monotonic()
        assert wait_for(lambda: len(trims) > seen, TRIM_DELAY_S + 5.0, 0.05)
        return trims[seen] - start

    page = ViserClient(lab.url)
    page.find_gui("I5 step direction")
    delay = trim_after(page.close)
    assert TRIM_DELAY_S - 0.5 < delay < TRIM_DELAY_S + 3.0
    # The loop takes requests once it runs (its first period loads the compiled network).
    assert wait_for(lambda: lab.loop.latest.clock.total_steps > 0, 60.0, 0.1)
    generation = lab.loop.latest.clock.generation
    delay = trim_after(lambda: lab.loop.submit(Rebuild(arena="corner")))
    assert lab.loop.latest.clock.generation > generation
    assert TRIM_DELAY_S - 0.5 < delay < TRIM_DELAY_S + 4.0


def broken_network(tmp_path: Path) -> tuple[Path, int]:
    """A network file with a word for a weight, and the line of that weight."""
    import neuro

    text = neuro.files.dumps(neuro.Controller())
    line = text[: text.index("weight = 5.4")].count("\n") + 1
    path = tmp_path / "net.toml"
    path.write_text(text.replace("weight = 5.4", 'weight = "strong"', 1))
    return path, line


def test_a_bad_network_file_is_one_line_and_exit_2(tmp_path):
    bad, line = broken_network(tmp_path)
    runs = {
        "serve": ["serve", "--port", "0", "--network", str(bad)],
        "run": ["run", "fig3", "--out", str(tmp_path / "out"), "--network", str(bad)],
    }
    for command, args in runs.items():
        out = subprocess.run(
            [sys.executable, "-m", "app.cli", *args],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert out.returncode == 2, out.stderr
        (message,) = out.stderr.strip().splitlines()
        assert message.startswith(f"trisphere {command}: error: ")
        assert f"{bad}:{line}: synapse H1 -> H1: weight must be a number, got 'strong'" in message
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("bomb", ["neurons", "bias"])
def test_a_network_bomb_or_an_extreme_bias_is_one_line_and_exit_2(tmp_path, bomb):
    """60,000 neurons in one inline table (a MemoryError and a 60-line traceback once), or a
    bias of 1e308: refused by the one reader of network files before anything is served."""
    import neuro

    text = neuro.files.dumps(neuro.Controller())
    if bomb == "neurons":
        names = [*neuro.MOTORS, *(f"X{i}" for i in range(60_000))]
        neurons = ", ".join(f"{n} = {{}}" for n in names)
        text = f"format = 1\nsynapses = []\nneurons = {{ {neurons} }}\n"
    else:
        text = text.replace("bias = -2.0", "bias = 1e308", 1)
    path = tmp_path / "bomb.toml"
    path.write_text(text)
    for flag in ("--network", "--compare"):
        out = subprocess.run(
            [sys.executable, "-m", "app.cli", "serve", "--port", "0", flag, str(path)],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert out.returncode == 2, out.stderr[-2000:]
        (message,) = out.stderr.strip().splitlines()
        assert "bomb.toml" in message and ("at most" in message or "-20..20" in message), message


def test_serve_starts_with_a_network_file_and_the_paper_s_mechanics(tmp_path):
    import neuro
    from app.testing.wsclient import ViserClient, wait_for

    path = tmp_path / "fast.toml"
    neuro.save(neuro.Controller(**neuro.TEACHING["faster CPG (angle x1.5)"]), path)
    server = Server("--port", "0", "--network", str(path), "--mechanics", "paper")
    try:
        # After the URL, whatever else is printed (the server's output is read as it comes).
        assert wait_for(lambda: any(x.startswith("Running the network ") for x in server.output))
        ours = next(x.strip() for x in server.output if x.startswith("Running the network "))
        assert ours == "Running the network 'network, 4 edits'"
        url = re.search(r"http://\S+", "".join(server.output)).group(0)
        with ViserClient(url) as page:

            def status() -> str:
                with page._lock:
                    found = [
                        m["props"]["content"]
                        for m in page.messages
                        if m.get("type") == "GuiHtmlMessage"
                        and "lab-status" in m["props"].get("content", "")
                    ]
                return found[-1] if found else ""

            assert wait_for(lambda: "mechanics paper" in status(), 20.0), status()
            assert "network, 4 edits" in status()
        assert server.stop(signal.SIGTERM) < 2.0
    finally:
        server.kill()


def test_run_measures_the_network_of_a_file(tmp_path):
    import neuro

    path = tmp_path / "fast.toml"
    neuro.save(neuro.Controller(**neuro.TEACHING["faster CPG (angle x1.5)"]), path)

    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-m", "app.cli", "run", *args, "--network", str(path), "--quiet"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=120,
        )

    out = run("fig3", "--seconds-scale", "0.5", "--out", str(tmp_path / "fig3"))
    assert out.returncode == 0, out.stderr
    summary = (tmp_path / "fig3" / "summary.md").read_text()
    row = next(line for line in summary.splitlines() if line.startswith("| CPG frequency"))
    assert float(row.split("|")[3].strip().split()[0]) == pytest.approx(1.41, abs=0.03)
    assert "**Network:** a network file (`network, 4 edits`" in summary
    refused = run("ablation", "--out", str(tmp_path / "ablation"))
    assert refused.returncode == 2
    (line,) = refused.stderr.strip().splitlines()
    assert "--network cannot be used with ablation" in line


@pytest.mark.timing
def test_a_full_collection_passes_over_what_a_served_lab_froze(lab) -> None:
    """``trisphere serve`` freezes what the started lab holds (``freeze_long_lived``): a full
    collection, which holds the interpreter and with it the control period, then walks only
    what came later. Measured in a test process with a toy lab: 100-150 ms walked, under 0.01 ms
    frozen."""
    gc.collect()
    start = time.perf_counter()
    gc.collect()
    walked = time.perf_counter() - start
    freeze_long_lived()
    try:
        start = time.perf_counter()
        gc.collect()
        frozen = time.perf_counter() - start
    finally:
        gc.unfreeze()
    assert frozen < walked / 10, (walked, frozen)
