"""A worker process dies with its parent (issue 26: a killed run leaves no worker behind).

A parent killed with SIGKILL runs no clean-up: without this, its pool workers (MuJoCo
render workers of ~430 MB each, IV-SLAM evaluators, the memory-measuring process) live on,
re-parented to PID 1, and with them multiprocessing's resource tracker, which exits by
itself only once every process holding its pipe is gone. Each child calls
:func:`die_with_parent` first thing (a pool's initializer, a process's target).
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time
from collections.abc import Callable

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
POLL_S = 1.0


def die_with_parent(parent_pid: int, poll_s: float = POLL_S) -> None:
    """Make this process exit as soon as process ``parent_pid`` is gone.

    ``parent_pid`` is ``os.getpid()`` read in the parent and handed over (a pool's
    ``initargs``): in a spawned child ``os.getppid()`` may already be 1 when it starts.
    On Linux the kernel sends SIGKILL when the parent dies (``PR_SET_PDEATHSIG``). That
    fires on the death of the parent *thread* that started this process, and not at all
    if the parent died before it was set, so the parent is checked right after, and a
    daemon thread checks it every ``poll_s`` seconds (the only guard off Linux).

    A child started through an intermediary (multiprocessing's fork server, which stays
    up as long as its children hold its pipe) has another parent: then ``parent_pid``
    itself is watched.
    """
    _set_pdeathsig()
    if os.getppid() == parent_pid:
        def alive() -> bool:
            return os.getppid() == parent_pid  # re-parented once the parent died
    else:  # an intermediary, or the parent is already gone (then the check below exits)
        def alive() -> bool:
            return _pid_alive(parent_pid)
    if not alive():
        os._exit(1)
    threading.Thread(target=_watch, args=(alive, poll_s), name="die-with-parent",
                     daemon=True).start()


def _set_pdeathsig() -> None:
    """SIGKILL from the kernel when the parent thread dies; Linux only, best effort (the
    watchdog still covers a libc without ``prctl``)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(ctypes.c_int(PR_SET_PDEATHSIG), ctypes.c_ulong(signal.SIGKILL),
                   ctypes.c_ulong(0), ctypes.c_ulong(0), ctypes.c_ulong(0))
    except (OSError, AttributeError):
        pass


def _watch(alive: Callable[[], bool], poll_s: float) -> None:
    while alive():
        time.sleep(poll_s)
    os._exit(1)  # no clean-up: nobody is left to receive this process's results


def _pid_alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, dead but not yet reaped, does not count)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            state = f.read().rsplit(b")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True  # no /proc (macOS): alive as far as can be told
    return state not in (b"Z", b"X")
