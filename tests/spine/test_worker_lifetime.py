"""A kill of the parent leaves no worker process behind (issue 26): the simulator's render
pool, the fork-served memory measurement and IV-SLAM's evaluation pool all bind their
children to the caller (``ipr_exp.worker_lifetime``), and multiprocessing's resource
tracker then exits by itself."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import psutil
import pytest

HERE = Path(__file__).parent
GONE_WITHIN_S = 10.0

# the simulate stage's pool, as generate_dataset runs it, with a render task that never ends
SIMULATE = """
from pathlib import Path
import worker_lifetime_helpers as h
from ipr_exp.sim import generator

class Bar:
    def update(self, n):
        pass

generator.render_chunk = h.report_and_sleep
tasks = [(Path("."), "env", 0, 0, 1), (Path("."), "env", 0, 1, 2)]
generator._run_pool(None, 0, tasks, 2, Bar())
"""

# a process started through multiprocessing's fork server, as measure_memory starts one
FORK_SERVED = """
import multiprocessing as mp, os
import worker_lifetime_helpers as h

proc = mp.get_context("forkserver").Process(target=h.served_child, args=(os.getpid(),))
proc.start()
proc.join()
"""


def _running(p: psutil.Process) -> bool:
    try:
        return p.is_running() and p.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def _kill_parent_and_watch(script: str, n_workers: int, tmp_path: Path
                           ) -> tuple[list[str], list[str]]:
    """Run ``script`` in a parent interpreter until ``n_workers`` tasks have reported, kill
    it with SIGKILL, and return the command lines of all its descendants at the kill and
    of those still running ``GONE_WITHIN_S`` later."""
    out = tmp_path / "pids"
    out.mkdir()
    env = {**os.environ, "IPR_LIFETIME_OUT": str(out),
           "PYTHONPATH": os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")])}
    with open(tmp_path / "stderr.txt", "w") as err:
        parent = subprocess.Popen([sys.executable, "-c", textwrap.dedent(script)], env=env,
                                  stdout=subprocess.DEVNULL, stderr=err, cwd=tmp_path)
    family: list[psutil.Process] = []
    try:
        deadline = time.monotonic() + 60.0
        while len([p for p in out.iterdir() if p.suffix != ".tmp"]) < n_workers:
            assert parent.poll() is None, (tmp_path / "stderr.txt").read_text()
            assert time.monotonic() < deadline, "the workers never started their tasks"
            time.sleep(0.05)
        family = psutil.Process(parent.pid).children(recursive=True)
        cmdlines = {p.pid: " ".join(p.cmdline()) for p in family}
        workers = {int(p.name) for p in out.iterdir() if p.suffix != ".tmp"}
        assert workers <= {p.pid for p in family}
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait()
        deadline = time.monotonic() + GONE_WITHIN_S
        while any(_running(p) for p in family) and time.monotonic() < deadline:
            time.sleep(0.1)
        return list(cmdlines.values()), [cmdlines[p.pid] for p in family if _running(p)]
    finally:
        for p in [*family, psutil.Process(parent.pid) if parent.poll() is None else None]:
            if p is not None and _running(p):
                p.kill()


def test_a_killed_simulate_leaves_no_render_worker_and_no_resource_tracker(tmp_path) -> None:
    family, left = _kill_parent_and_watch(SIMULATE, 2, tmp_path)
    assert any("resource_tracker" in c for c in family)  # the tracker was there, too
    assert left == []


def test_a_fork_served_process_dies_with_its_caller_not_its_parent(tmp_path) -> None:
    """Its parent, the fork server, stays up while the child holds its pipe: the child
    watches the caller itself (compute_cost's memory measurement)."""
    family, left = _kill_parent_and_watch(FORK_SERVED, 1, tmp_path)
    assert any("forkserver" in c for c in family)
    assert left == []


def _die_with_parent_in_child(parent_pid: str) -> subprocess.CompletedProcess[str]:
    code = ("from ipr_exp.worker_lifetime import die_with_parent\n"
            f"die_with_parent({parent_pid})\nprint('still here')")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=30)


def test_a_worker_whose_parent_is_already_gone_exits_at_once() -> None:
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()  # reaped: no process has this pid (barring reuse within the test)
    proc = _die_with_parent_in_child(str(gone.pid))
    assert (proc.returncode, proc.stdout) == (1, "")
    proc = _die_with_parent_in_child("__import__('os').getppid()")
    assert (proc.returncode, proc.stdout) == (0, "still here\n")


class _Stop(Exception):
    pass


def _stop_at_die_with_parent(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """``die_with_parent`` records its argument and stops the caller there."""
    import ipr_exp.worker_lifetime

    calls: list[int] = []

    def record(parent_pid: int) -> None:
        calls.append(parent_pid)
        raise _Stop

    monkeypatch.setattr(ipr_exp.worker_lifetime, "die_with_parent", record)
    return calls


def test_slam_evaluation_workers_die_with_the_evaluate_process(monkeypatch) -> None:
    """The real pool is killed above through the simulator's: here, that IV-SLAM's pool
    hands its workers the same initializer-and-parent-pid binding."""
    import concurrent.futures

    from ipr_exp.evaluation import slam_runs

    pools: list[dict[str, Any]] = []

    def pool(**kwargs: Any) -> None:
        pools.append(kwargs)
        raise _Stop

    monkeypatch.setattr(concurrent.futures, "ProcessPoolExecutor", pool)
    with pytest.raises(_Stop):
        slam_runs.run_jobs([SimpleNamespace(order=0), SimpleNamespace(order=1)], workers=2)
    calls = _stop_at_die_with_parent(monkeypatch)
    with pytest.raises(_Stop):  # before anything else the worker does
        pools[0]["initializer"](*pools[0]["initargs"])
    assert calls == [os.getpid()]


def test_the_memory_measuring_process_dies_with_the_measuring_one(monkeypatch) -> None:
    import multiprocessing as mp

    from ipr_exp.evaluation import compute_cost

    started: list[tuple[Any, tuple[Any, ...]]] = []

    class Process:
        def __init__(self, target: Any, args: tuple[Any, ...], **_: Any) -> None:
            started.append((target, args))

        def start(self) -> None:
            raise _Stop

    real = mp.get_context
    monkeypatch.setattr(mp, "get_context", lambda method: SimpleNamespace(
        set_forkserver_preload=lambda _: None, Pipe=real(method).Pipe, Process=Process))
    spec = compute_cost.CostSpec("M", "total", 16, 16, "cpu", 1, {"runner": "x.y"})
    with pytest.raises(_Stop):
        compute_cost.measure_memory(spec)
    calls = _stop_at_die_with_parent(monkeypatch)
    target, args = started[0]
    with pytest.raises(_Stop):  # before its output is redirected, before any measuring
        target(*args)
    assert calls == [os.getpid()]
