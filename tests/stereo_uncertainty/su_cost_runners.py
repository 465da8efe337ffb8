"""Cost runners for the compute-cost process tests, importable by dotted path in the
measuring process (as a method's ``cost_recipe`` names its runner)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch


def allocating_runner(recipe: dict[str, Any], mode: str, inputs: dict[str, Any],
                      device: str) -> Callable[[], Any]:
    """4 MB of "weights" kept, a 4 MB temporary per run: 8 MB live at the peak."""
    weights = torch.ones(1_000_000, device=device)

    def run() -> Any:
        return (weights * 2).sum()
    return run


def failing_runner(recipe: dict[str, Any], mode: str, inputs: dict[str, Any],
                   device: str) -> Callable[[], Any]:
    raise FileNotFoundError("no weights at member0.pt")


def dying_runner(recipe: dict[str, Any], mode: str, inputs: dict[str, Any],
                 device: str) -> Callable[[], Any]:
    """Writes to the C-level stderr, as torch's profiler does, then dies without a word."""
    import os

    os.write(2, b"ERROR: last words on stderr\n")
    os._exit(3)


def two_form_runner(recipe: dict[str, Any], mode: str, inputs: dict[str, Any],
                    device: str) -> Callable[[], Any]:
    """A baseline whose batched form is slower than its sequential one (as on a CPU):
    F's pass 2 ms; total 8 ms batched, 4 ms one after another; the extra alone 1 ms."""
    import time

    ms = {"perception": 2.0, "uncertainty": 1.0,
          "total": 8.0 if recipe.get("parallel") else 4.0}[mode]

    def run() -> Any:
        time.sleep(ms / 1e3)
    return run
