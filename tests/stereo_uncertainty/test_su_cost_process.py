"""Memory is measured in a process of its own: clean, and its errors reach the caller."""

from __future__ import annotations

import numpy as np
import pytest

from ipr_exp.evaluation.compute_cost import CostSpec, measure_memory


def _spec(runner: str) -> CostSpec:
    return CostSpec("M", "total", 16, 16, "cpu", 1, {"runner": f"su_cost_runners.{runner}"})


def test_a_method_measured_in_its_own_process_costs_its_tensors() -> None:
    mem = measure_memory(_spec("allocating_runner"))
    assert mem["memory_mb"] == pytest.approx(8e6 / 2 ** 20, rel=0.05)  # weights + temporary
    assert 0.0 <= mem["memory_rss_mb"] < 50.0  # not the ~500 MB of torch and Lightning
    # each measurement forks the same clean server: the same figure again
    assert measure_memory(_spec("allocating_runner"))["memory_mb"] == mem["memory_mb"]


def test_a_failing_runner_is_an_error_naming_the_method_and_the_cause() -> None:
    with pytest.raises(RuntimeError, match=r"memory measurement of M failed(.|\n)*no weights "
                                           r"at member0\.pt"):
        measure_memory(_spec("failing_runner"))


def test_a_dying_process_is_an_error_with_its_exit_code_and_its_own_output() -> None:
    """Its output goes to a log of its own (torch's profiler writes "ERROR" lines there on
    a machine without a GPU), and the error quotes it."""
    with pytest.raises(RuntimeError, match=r"died \(exit code 3\)(.|\n)*last words on stderr"):
        measure_memory(_spec("dying_runner"))


def test_without_a_fork_server_each_measurement_is_a_new_interpreter(monkeypatch) -> None:
    import multiprocessing as mp

    monkeypatch.setattr(mp, "get_all_start_methods", lambda: ["spawn"])
    mem = measure_memory(_spec("allocating_runner"))
    assert mem["memory_mb"] == pytest.approx(8e6 / 2 ** 20, rel=0.05)


@pytest.mark.parametrize("preload", [True, False])
def test_the_fork_server_imports_the_preloaded_method_modules(tmp_path, monkeypatch,
                                                              preload) -> None:
    """A method's modules are imported once, by the fork server, not by every measuring
    process; without the preload each measuring process imports them itself."""
    import os
    from multiprocessing import forkserver
    from pathlib import Path

    # the server is a fresh interpreter whose sys.path is not the test's (Python 3.11
    # does not pass it on): the test's module must be findable there as a package's is
    here = str(Path(__file__).parent)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([here, os.environ.get("PYTHONPATH", "")]))
    forkserver._forkserver._stop()  # the preload is read when the server starts
    out = tmp_path / "pids.txt"
    spec = CostSpec("M", "total", 16, 16, "cpu", 1,
                    {"runner": "su_cost_preloaded.pid_runner", "out": str(out)})
    measure_memory(spec, preload=("su_cost_preloaded",) if preload else ())
    imported_by, measured_in = out.read_text().split()
    assert (imported_by != measured_in) is preload
    forkserver._forkserver._stop()


def test_a_baseline_is_costed_in_its_faster_form_and_its_extra_timed_alone() -> None:
    """Like for like: the sampling baseline runs in whichever form measures faster here
    (sequential, in this runner), the other form's time is kept, and its extra is its own
    measurement (1 ms), not a difference of two medians (4 - 2 ms)."""
    from ipr_exp.evaluation.compute_cost import ComputeCost

    runner = {"runner": "su_cost_runners.two_form_runner"}
    rows = ComputeCost(runs=9, warmup=1, device="cpu").measure(
        [("B", {**runner, "parallel": True}), ("I", dict(runner))], dict(runner), 16, 16,
        50.0)
    b, i = rows
    assert b["form"] == "sequential" and i["form"] == "-"
    assert b["total_time_ms"] == pytest.approx(4.0, abs=1.5)
    assert b["other_form_total_time_ms"] == pytest.approx(8.0, abs=2.0)
    assert b["time_ms"] == pytest.approx(1.0, abs=0.8)
    assert b["perception_time_ms"] == pytest.approx(2.0, abs=1.0)


@pytest.mark.skipif(not __import__("torch").cuda.is_available(), reason="no CUDA device")
def test_on_a_gpu_time_and_memory_come_from_the_device() -> None:
    """The CUDA branch: the timer synchronises the device, memory is
    max_memory_allocated in a fresh process (runs only where a GPU exists)."""
    import torch

    from ipr_exp.evaluation.compute_cost import time_runner

    x = torch.ones(4096, 4096, device="cuda")
    times = time_runner(lambda: x @ x, "cuda", runs=5, warmup=1)
    assert (times > 0).all()
    mem = measure_memory(CostSpec("M", "total", 16, 16, "cuda", 1,
                                  {"runner": "su_cost_runners.allocating_runner"}))
    assert mem["memory_mb"] == pytest.approx(8e6 / 2 ** 20, rel=0.05)  # on the device


def test_compared_runners_take_turns_so_a_burst_of_load_hits_them_alike() -> None:
    """A method's total and extra (and a baseline's two forms) are timed run by run in
    turn: a slow spell of the machine (here runs 3 to 5) lands on
    both, where timing them one block after the other put it on one block only and once
    read a total below its own extra. Every measured run is one call: no hidden warm-ups
    between the measurements (torch's ``Timer.timeit`` would add two per run)."""
    import time

    from ipr_exp.evaluation.compute_cost import time_runners

    calls: list[str] = []

    def runner(name: str, ms: float):
        def run() -> None:
            calls.append(name)
            time.sleep((ms + (20.0 if 8 <= len(calls) - 1 <= 13 else 0.0)) / 1e3)
        return run

    total, extra = time_runners([runner("total", 10.0), runner("extra", 2.0)], "cpu",
                                runs=7, warmup=1)
    assert calls == ["total", "extra"] + ["total", "extra"] * 7
    assert len(total) == len(extra) == 7
    # the slow spell shows in the same runs of both, and in no other
    slow = (np.arange(7) >= 3) & (np.arange(7) <= 5)
    assert (total[slow] > 21).all() and (extra[slow] > 21).all()
    assert (total[~slow] < 21).all() and (extra[~slow] < 21).all()
    assert np.median(total) > np.median(extra)
