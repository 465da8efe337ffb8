"""A cost runner whose module records which process imported it (the fork server's
preload, or the measuring process itself)."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

IMPORTED_BY = os.getpid()


def pid_runner(recipe: dict[str, Any], mode: str, inputs: dict[str, Any],
               device: str) -> Callable[[], Any]:
    Path(recipe["out"]).write_text(f"{IMPORTED_BY} {os.getpid()}")
    return lambda: None
