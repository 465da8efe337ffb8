"""Fixtures for tests/data: a factory for valid simulated sessions under tmp_path."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import pytest

# Make data_builders importable under any --import-mode (prepend already does this).
sys.path.insert(0, str(Path(__file__).resolve().parent))
from data_builders import write_sim_sequence  # noqa: E402


@pytest.fixture
def sim_sequence(tmp_path: Path) -> Callable[..., Path]:
    def build(env: str = "urban", session: str = "s000", **kw) -> Path:
        return write_sim_sequence(tmp_path / "ds" / env / session, **kw)

    return build
