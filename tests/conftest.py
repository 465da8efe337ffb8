"""Shared fixtures: one real fast end-to-end run, reused by the tests that read its results."""

from __future__ import annotations

from pathlib import Path

import pytest
import torchvision  # noqa: F401
from helpers import run_cli

# torchvision (and the triton it pulls in) must be loaded before a test creates a
# MuJoCo EGL context in this process: importing triton after one segfaults. The CLI is
# safe by construction (start-up checks import every component before anything renders).


@pytest.fixture(scope="session")
def fast_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One real ``ipr-exp experiment=paper profile=fast`` run; returns its project root."""
    root = tmp_path_factory.mktemp("fast_run")
    proc = run_cli(["experiment=paper", "profile=fast", f"paths.root={root}"], cwd=root)
    (root / "console.txt").write_text(proc.stdout + proc.stderr)
    return root


#: fixtures too costly to build once per xdist worker, or whose tests run in order (the
#: DVC project is built by its first test): their tests share one worker
#: (``make test`` runs ``pytest -n 2 --dist loadgroup``)
SHARED_FIXTURES = {"fast_run": "fast_run", "project": "dvc_project"}


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        for fixture, group in SHARED_FIXTURES.items():
            if fixture in getattr(item, "fixturenames", ()):
                item.add_marker(pytest.mark.xdist_group(group))
                break
