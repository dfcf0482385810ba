"""The notebooks of examples/ run headless in a real Jupyter kernel (nbclient), each within a
minute on two cores, without an error, a warning on stderr or a traceback, and show what they
say they show."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.support.paths import ROOT

EXAMPLES = sorted((ROOT / "examples").glob("*.ipynb"))
SHOWN = {
    "01_first_simulation": ("image/png", "<Simulation arena='flat'"),
    "02_edit_a_weight": ("escaped=", "H1"),
    "03_corner_experiment": ("image/png", "metric"),
    "04_sweep_heatmap": ("image/png", "w:H1>H1,H2>H2"),
    "05_replay_and_branch": ("the branch at x =", "seed"),
    "06_lab_in_a_cell": ('<iframe src="http://127.0.0.1:', "time_s"),
}


def test_every_example_is_checked() -> None:
    assert [p.stem for p in EXAMPLES] == sorted(SHOWN)


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_example_runs_headless(path: Path, monkeypatch) -> None:
    import nbformat
    from nbclient import NotebookClient

    monkeypatch.setenv("PYTHONPATH", str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    book = nbformat.read(path, as_version=4)
    # A generous per-cell bound; the whole notebook takes 7-20 s here.
    NotebookClient(book, timeout=60, kernel_name="python3", cwd=str(ROOT)).execute()
    text = []
    for cell in book.cells:
        for out in cell.get("outputs", []):
            assert out.output_type != "error", out
            if out.output_type == "stream":
                assert out.name == "stdout", out.text  # no warning or traceback on stderr
                text.append(out.text)
            for kind, value in out.get("data", {}).items():
                text.append(kind)
                text.append(value if isinstance(value, str) else "")
    joined = "\n".join(text)
    for expected in SHOWN[path.stem]:
        assert expected in joined, (path.stem, expected)
