"""Shared fixtures: one real fast end-to-end run, reused by the tests that read its results."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
import torchvision  # noqa: F401
from filelock import FileLock
from helpers import run_cli

# torchvision (and the triton it pulls in) must be loaded before a test creates a
# MuJoCo EGL context in this process: importing triton after one segfaults. The CLI is
# safe by construction (start-up checks import every component before anything renders).


@pytest.fixture(scope="session")
def fast_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One real ``ipr-exp experiment=paper profile=fast`` run; returns its project root.

    ``make test`` runs the suite on 2 workers (pytest-xdist, ``--dist loadfile``): the
    first worker to need the run makes it in the folder the workers share, under a file
    lock, and the others wait and read it (its tests only read it, except one rerun of
    the simulate stage, which takes the project lock)."""
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent  # shared by every worker of this session
    root = base / "fast_run_shared"
    with FileLock(str(root) + ".lock"):
        if not (root / "console.txt").exists():
            shutil.rmtree(root, ignore_errors=True)  # a run that failed half-way
            root.mkdir(parents=True)
            proc = run_cli(["experiment=paper", "profile=fast", f"paths.root={root}"],
                           cwd=root)
            (root / "console.txt").write_text(proc.stdout + proc.stderr)
    return root
