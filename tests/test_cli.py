"""The `trisphere` command: help works, bad input ends in one line and a non-zero exit."""

from __future__ import annotations

import subprocess
import sys

import pytest

from app import cli


def trisphere(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *args], capture_output=True, text=True, timeout=timeout
    )


def test_help_lists_the_commands():
    out = trisphere("--help")
    assert out.returncode == 0
    for command in ("serve", "run"):
        assert command in out.stdout


def test_experiment_names_in_help_match_the_experiments():
    from robot import experiments

    assert cli.EXPERIMENTS == experiments.EXPERIMENTS


@pytest.mark.parametrize(
    ("args", "status", "message"),
    [
        (("--bogus",), 2, "unrecognized arguments: --bogus"),
        (("serve", "--port", "99999"), 2, "port must be in 0..65535"),
        (("serve", "--port", "eighty"), 2, "not a port number"),
        (("serve", "--arena", "moon"), 1, "unknown arena 'moon'"),
        (("serve", "--wheels", "tracks"), 1, "unknown wheel model 'tracks'"),
        (("run", "fig9", "--out", "x"), 1, "unknown experiment 'fig9'"),
        (("run", "fig3", "--out", "x", "--jobs", "0"), 2, "must be >= 1"),
        (("run", "corner", "--out", "x", "--angles", "90,abc"), 2, "comma-separated"),
        (("run", "fig3"), 2, "--out"),
    ],
)
def test_bad_input_is_one_line_and_non_zero(args, status, message):
    out = trisphere(*args)
    assert out.returncode == status
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert message in lines[0]
    assert "Traceback" not in out.stderr


def test_loopback_detection():
    assert cli._is_loopback("127.0.0.1") and cli._is_loopback("localhost")
    assert cli._is_loopback("::1")
    assert not cli._is_loopback("0.0.0.0") and not cli._is_loopback("192.168.1.2")
