"""Shared fixtures for the learned-stereo tests: a tiny consistent stereo dataset."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from su_builders import write_dataset  # noqa: E402


@pytest.fixture(scope="session")
def stereo_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_dataset(tmp_path_factory.mktemp("stereo_data"))
