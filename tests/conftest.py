"""Fixtures shared by the lab's tests."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from test_app_fixtures import make_lab

from app import Lab


@pytest.fixture
def lab() -> Iterator[Lab]:
    """A lab running the toy simulation on a free port, stopped after the test."""
    lab = make_lab()
    try:
        yield lab
    finally:
        lab.stop()
