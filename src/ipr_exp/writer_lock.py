"""One writer per project folder and profile: two jobs writing the same simdata/,
intermediate/ and results/ folders corrupt each other's files.

A single run stops at once when another job holds the lock, naming it; jobs of a sweep wait
their turn (a parallel launcher then runs them one after another in the same folder).
"""

from __future__ import annotations

import json
import logging
import os
import socket
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from filelock import FileLock, Timeout

log = logging.getLogger(__name__)


class LockHeldError(RuntimeError):
    """Another job writes the same project folder and profile (a user error: exit 2)."""


def lock_path(root: Path, profile: str) -> Path:
    return Path(root) / f".ipr_exp_{profile}.lock"


def _holder_path(lock: Path) -> Path:
    return lock.with_suffix(".holder.json")


def holder(lock: Path) -> str:
    """Who holds ``lock``, as a phrase (best effort: the holder writes it after locking)."""
    try:
        h = json.loads(_holder_path(lock).read_text())
        return (f"pid {h['pid']} on {h['host']}, started {h['started']}: "
                f"{' '.join(h['argv'])}")
    except (OSError, ValueError, KeyError):
        return "another ipr-exp job"


@contextmanager
def writer_lock(root: Path, profile: str, wait: bool) -> Iterator[None]:
    """Hold the project folder's lock for ``profile`` while the body runs."""
    path = lock_path(root, profile)
    path.parent.mkdir(parents=True, exist_ok=True)
    lock = FileLock(str(path))
    try:
        lock.acquire(timeout=0)
    except Timeout:
        who = holder(path)
        if not wait:
            raise LockHeldError(
                f"paths.root: another job is writing profile '{profile}' in '{root}' ({who}); "
                "wait for it to finish, or run this one with another paths.root") from None
        log.info("waiting for the job writing profile '%s' in %s (%s)", profile, root, who)
        lock.acquire()
    try:
        _holder_path(path).write_text(json.dumps({
            "pid": os.getpid(), "host": socket.gethostname(),
            "started": time.strftime("%Y-%m-%d %H:%M:%S"), "argv": sys.argv}) + "\n")
        yield
    finally:
        _holder_path(path).unlink(missing_ok=True)
        lock.release()
