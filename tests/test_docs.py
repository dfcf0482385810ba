"""The documentation: the site builds with ``mkdocs build --strict`` (every page in the nav,
every link and cross-reference found, the API reference generated from the docstrings)."""

from __future__ import annotations

import os
import subprocess
import sys

from tests.support.paths import ROOT


def test_the_site_builds_strictly(tmp_path) -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NO_MKDOCS_2_WARNING": "1"}
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(tmp_path / "site")],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    api = (tmp_path / "site" / "api" / "app" / "index.html").read_text(encoding="utf-8")
    assert "Show the live lab in a Jupyter cell" in api  # from Lab.show's docstring
    for page in ("notebooks", "python", "remote", "results", "architecture"):
        assert (tmp_path / "site" / page / "index.html").is_file(), page


def test_the_readme_is_one_screen_and_its_first_experiment_runs() -> None:
    """At most 200 lines (the rest lives in docs/), and the Python of its *A first experiment*
    runs as printed."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 200
    block = text.split("## A first experiment", 1)[1].split("```python\n", 1)[1].split("```")[0]
    assert 5 <= len(block.strip().splitlines()) <= 12
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    done = subprocess.run(
        [sys.executable, "-c", block], cwd=ROOT, env=env, capture_output=True, text=True,
        timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert "w:H1>H1,H2>H2" in done.stdout  # the grouped table was printed
    for page in (
        "getting-started",
        "lab",
        "controller",
        "robot",
        "traces",
        "experiments",
        "sweeps",
        "remote",
        "security",
        "benchmarks",
        "testing",
        "architecture",
    ):
        assert f"docs/{page}.md" in text, page  # every page is linked from the README
