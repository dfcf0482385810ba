"""requirements.lock: every dependency of pyproject.toml locked within its range, and the
environment the tests run in is the lock (``./lab.sh test``), unless it is ``--latest``."""

from __future__ import annotations

import importlib.metadata as md
import sys
import tomllib
from pathlib import Path

import pytest
from packaging.markers import Marker
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

from tests.support.paths import ROOT


def _locked() -> dict[str, list[tuple[str, Marker | None]]]:
    """name -> [(version, marker)] of requirements.lock (one name may be locked per Python)."""
    out: dict[str, list[tuple[str, Marker | None]]] = {}
    for line in (ROOT / "requirements.lock").read_text().splitlines():
        if not line or not line[0].isalnum():
            continue
        req = Requirement(line)
        (spec,) = req.specifier
        assert spec.operator == "==", line
        out.setdefault(canonicalize_name(req.name), []).append((spec.version, req.marker))
    return out


def _here(entries: list[tuple[str, Marker | None]]) -> str | None:
    """The locked version for this interpreter and platform."""
    versions = [v for v, m in entries if m is None or m.evaluate()]
    assert len(versions) <= 1, entries
    return versions[0] if versions else None


def test_every_dependency_and_extra_is_locked_within_its_range():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    wanted = list(project["dependencies"])
    for extra in project["optional-dependencies"].values():
        wanted += extra
    locked = _locked()
    for text in wanted:
        req = Requirement(text)
        name = canonicalize_name(req.name)
        assert name in locked, f"{req.name} is not in requirements.lock: run ./lab.sh lock"
        version = _here(locked[name])
        assert version is not None and req.specifier.contains(version, prereleases=True), (
            f"{req.name}=={version} in requirements.lock is outside {req.specifier}: "
            "run ./lab.sh lock"
        )


@pytest.mark.skipif(
    Path(sys.prefix).name == ".venv-latest", reason="./lab.sh test --latest: newest versions"
)
def test_the_tests_run_in_the_locked_environment():
    """``./lab.sh test`` installs the lock: every installed package that the lock names is at
    its locked version (the lock also holds extras that the tests do not install)."""
    if Path(sys.prefix).name != ".venv":
        pytest.skip("not ./lab.sh's .venv")
    wrong = []
    for name, entries in _locked().items():
        version = _here(entries)
        if version is None:
            continue
        try:
            installed = md.version(name)
        except md.PackageNotFoundError:
            continue
        if installed != version:
            wrong.append(f"{name}: locked {version}, installed {installed}")
    assert not wrong, wrong
