"""Progress of long work: a tqdm bar on a terminal, a few plain log lines anywhere else.

A bar redrawn with carriage returns is unreadable in a log file or a CI transcript, so off a
terminal the same calls log ``desc: done/total unit`` at most every ``every_s`` seconds and
once at the end.
"""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Iterable, Iterator
from typing import Any, TypeVar

T = TypeVar("T")
log = logging.getLogger("ipr_exp.progress")


def on_terminal() -> bool:
    return bool(getattr(sys.stderr, "isatty", lambda: False)())


class Progress:
    """``update(n)`` / ``close()`` like tqdm, whichever way it reports."""

    def __init__(self, total: int | None, desc: str, unit: str = "it",
                 every_s: float = 30.0, enabled: bool = True) -> None:
        self.total, self.desc, self.unit = total, desc, unit
        self.every_s, self.enabled = float(every_s), bool(enabled)
        self.done = 0
        self._bar: Any = None
        self._last = time.monotonic()
        self._closed = False
        if self.enabled and on_terminal():
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=desc, unit=unit, mininterval=1.0)

    def _line(self) -> None:
        of = f"/{self.total}" if self.total else ""
        log.info("%s: %d%s %s", self.desc, self.done, of, self.unit)

    def update(self, n: int = 1) -> None:
        self.done += int(n)
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.update(n)
        elif time.monotonic() - self._last >= self.every_s:
            self._last = time.monotonic()
            self._line()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._bar is not None:
            self._bar.close()
        elif self.enabled and self.done:
            self._line()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def progress(items: Iterable[T], desc: str, unit: str = "it",
             total: int | None = None) -> Iterator[T]:
    """Iterate ``items`` reporting progress (see :class:`Progress`)."""
    if total is None and hasattr(items, "__len__"):
        total = len(items)  # type: ignore[arg-type]
    with Progress(total, desc, unit) as bar:
        for item in items:
            yield item
            bar.update(1)
