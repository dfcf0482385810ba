"""The lab as a process: bad model files, a busy port, signals, and the address it binds."""

from __future__ import annotations

import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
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
    assert "cannot build the robot model" in line and "shell_lower.stl" in line
    assert "make_meshes.py" in line
    assert "Traceback" not in out.stderr + out.stdout


def test_corrupt_model_file_is_one_line_and_non_zero(tmp_path):
    for name in ("shell_lower.stl", "shell_upper.stl"):
        (tmp_path / name).write_bytes(b"this is not an STL file")
    out = serve_with_meshes(tmp_path)
    assert out.returncode == 1
    (line,) = out.stderr.strip().splitlines()
    assert "cannot build the robot model" in line and "STL" in line


class Server:
    """`trisphere serve` in a subprocess, with the URL it prints."""

    def __init__(self, *args: str) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "app.cli", "serve", *args],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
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

    def stop(self, signum: int) -> float:
        """Send ``signum`` and return the seconds until the process exited."""
        t0 = time.monotonic()
        self.proc.send_signal(signum)
        self.proc.wait(timeout=10)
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


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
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
    from app import memory

    assert memory.release_free_memory() is True
