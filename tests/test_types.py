"""The typed seams: neuro and robot type-check under ``mypy --strict`` (the configuration is
``[tool.mypy]`` in pyproject.toml), and both controllers satisfy the protocol the robot is
written against (the type checker holds them to it; tests/test_neuro.py at run time)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_neuro_and_robot_type_check_strictly():
    done = subprocess.run(
        [sys.executable, "-m", "mypy", "--no-error-summary", "--cache-dir", "/tmp/mypy-cache"],
        cwd=ROOT, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr


def test_the_packages_ship_their_type_information():
    for package in ("neuro", "robot"):
        assert (ROOT / package / "py.typed").is_file()
