"""The documentation: the site builds with ``mkdocs build --strict`` (every page in the nav,
every link and cross-reference found, the API reference generated from the docstrings)."""

from __future__ import annotations

import fnmatch
import os
import re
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


PATH_IN_DOCS = re.compile(
    r"(?<![\w./-])((?:app|robot|neuro|experiments|tests|scripts|static_models|examples)/[\w./*-]*[\w/*])"
)


def _named_paths(text: str) -> set[str]:
    return {m.group(1).rstrip(".") for m in PATH_IN_DOCS.finditer(text)}


def test_every_path_the_docs_name_is_in_the_repository() -> None:
    """A file, folder or glob that a page or the README names exists (results.md is written by
    ``trisphere run all`` and names only its own outputs)."""
    pages = [p for p in (ROOT / "docs").rglob("*.md") if p.name != "results.md"]
    missing = {
        (page.relative_to(ROOT).as_posix(), path)
        for page in [*pages, ROOT / "README.md"]
        for path in _named_paths(page.read_text(encoding="utf-8"))
        if not (any(ROOT.glob(path)) if "*" in path else (ROOT / path).exists())
    }
    assert missing == set()


def test_the_path_check_sees_a_missing_path() -> None:
    named = _named_paths("the gate (`app/web/gate.py`) and `tests/robot/test_robot_*.py`.")
    assert named == {"app/web/gate.py", "tests/robot/test_robot_*.py"}
    assert not (ROOT / "app/web/gate.py").exists()


def test_the_testing_page_names_every_test_module() -> None:
    """docs/testing.md's table covers every test module, by name or by a ``test_x_*.py`` glob."""
    text = (ROOT / "docs" / "testing.md").read_text(encoding="utf-8")
    named = set(re.findall(r"`(test_[\w*]+\.py)`", text))
    modules = {p.name for p in (ROOT / "tests").rglob("test_*.py")}
    unnamed = {m for m in modules if not any(fnmatch.fnmatch(m, n) for n in named)}
    assert unnamed == set()
