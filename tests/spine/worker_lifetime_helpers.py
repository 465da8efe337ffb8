"""Tasks for the worker-lifetime tests, importable by name in the pools' spawned and
fork-served children (the tests put this folder on PYTHONPATH): each writes its process
id to a file named by it in ``$IPR_LIFETIME_OUT``, then sleeps long past the test."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

SLEEP_S = 120.0


def report_and_sleep(*_args: Any) -> None:
    """A pool task (``slam_runs.run_job``, ``generator.render_chunk``) that never ends."""
    out = Path(os.environ["IPR_LIFETIME_OUT"])
    (out / f"{os.getpid()}.tmp").write_text("")
    os.replace(out / f"{os.getpid()}.tmp", out / str(os.getpid()))
    time.sleep(SLEEP_S)


def sleeping_runner(recipe: dict[str, Any], mode: str, inputs: dict[str, Any],
                    device: str) -> Callable[[], Any]:
    """A compute-cost runner (``CostSpec.recipe['runner']``) that never returns."""
    report_and_sleep()
    return lambda: None


def served_child(parent_pid: int) -> None:
    """A fork-served process's target: bound to its caller, then a never-ending task."""
    from ipr_exp.worker_lifetime import die_with_parent

    die_with_parent(parent_pid)
    report_and_sleep()
