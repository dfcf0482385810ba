"""The typed seams: neuro and robot type-check under ``mypy --strict`` and app and experiments
in mypy's basic mode (the configuration, with the ``files`` checked, is ``[tool.mypy]`` in
pyproject.toml), and both controllers satisfy the protocol the robot and the lab are written
against (the type checker holds them to it; tests/neuro/test_neuro.py at run time)."""

from __future__ import annotations

import subprocess
import sys
import tomllib

from tests.support.paths import ROOT


def test_neuro_and_robot_type_check_strictly_and_app_and_experiments_in_basic_mode():
    mypy = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mypy"]
    assert {"neuro", "robot", "app", "experiments"} <= set(mypy["files"])
    experiments = [o for o in mypy["overrides"] if "experiments" in o["module"]]
    assert experiments and all("follow_imports" not in o for o in experiments)
    assert all(o.get("check_untyped_defs") for o in experiments)
    done = subprocess.run(
        [sys.executable, "-m", "mypy", "--no-error-summary", "--cache-dir", "/tmp/mypy-cache"],
        cwd=ROOT, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr


def test_the_packages_ship_their_type_information():
    for package in ("neuro", "robot", "app"):
        assert (ROOT / package / "py.typed").is_file()
