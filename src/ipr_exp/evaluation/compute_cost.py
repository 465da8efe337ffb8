"""Compute cost of uncertainty estimation: per-frame time and peak memory, IPr vs baselines.

Two definitions, both reported (REPORT.md compares the *extra* one with the paper's
table, which gives "the extra cost of uncertainty estimation on top of perception"):

- ``time_ms``, ``memory_mb`` and their ratios (the *extra* cost): what a method costs
  beyond one pass of the perception function F, each timed on its own, the same way, from
  F's inputs and F's disparity (given, already computed). IPr: I_F. Ensemble: members
  1..N-1 and the combination with F (member 0); MC-Dropout: S-1 more dropout samples and
  the combination with F's pass; KG: its variance head. A method whose runner has no
  separate ``uncertainty`` mode gets its total minus F's one pass (measured as
  ``perception``), clipped at 0.
- ``total_*``: perception and uncertainty together: F then I_F for IPr; the N members /
  S samples for the baselines (their estimate *is* their mean, so that is one run).

Each method says how to rebuild it in a fresh process (``cost_recipe``: the dotted path
of a runner function and the files it loads), so nothing here knows a method by name.

Time: ``warmup`` untimed runs, then at least ``runs`` timed ones, each on torch's
benchmark clock (which synchronises a GPU before reading it; ``time_runners``);
median and standard deviation (and the 10-90 % spread) in ms, torch's intra-op threads
fixed to ``threads`` on the CPU.

Form: a baseline whose recipe has ``parallel`` (its S samples / N members as one batched
or vectorised pass, or one after another) is timed in both forms and measured in the
faster one on the device at hand (``form``; ``other_form_total_time_ms`` keeps the
other's time), so no ratio rests on a baseline run slower than it need be. A method's
forms, total and extra are timed in one block, run by run in turn, so the figures that are
compared with each other see the same load.

Memory: measured in a fresh process per method and mode (forked from a server that has
imported torch, Lightning and the methods' modules and done nothing else) so that
nothing earlier in the process (other models, allocator caches) is counted, over building
the method's networks (weights) and running it once (peak activations). The input
tensors (the image pair, and for I_F alone F's disparity and depth) are made before the
measured span and not counted. On a GPU: ``max_memory_allocated`` minus what was
allocated before. On the CPU the same quantity, the peak of live tensor bytes, from torch's profiler
(``profile_memory``: every allocation and free, in time order, summed; a transient
allocated and freed inside one kernel call is netted out). ``memory_rss_mb`` is, on the
CPU, the growth of the process's peak resident set over the same span (VmHWM, reset
through ``/proc/self/clear_refs``; ``ru_maxrss`` where unavailable): it adds what the
runtime and allocator keep around (oneDNN kernels, glibc heap), so it is larger and
noisier.

In the batched form a sampling baseline's memory grows linearly with S / N; one after
another it stays that of one pass.
"""

from __future__ import annotations

import json
import logging
import os
import resource
import statistics
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ipr_exp.contracts.ranges import Count, Size

log = logging.getLogger(__name__)

@dataclass
class CostSpec:
    """Everything a fresh process needs to rebuild and run one method: its name, the
    mode, the input size, and the method's JSON recipe (``UncertaintyMethod.cost_recipe``:
    the dotted path of its runner function and what that reads)."""

    method: str
    mode: str  # "uncertainty" (the extra alone), "total", or "perception" (F's one pass)
    height: int
    width: int
    device: str
    threads: int
    recipe: dict[str, Any]
    fx_baseline: float = 50.0


def resolve_device(device: str) -> str:
    if device == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise RuntimeError(f"compute_cost.device={device} but no CUDA device is available")
    return device


def _inputs(spec: CostSpec) -> tuple[torch.Tensor, torch.Tensor]:
    """A textured pair made the way the pipeline makes its tensors (uint8 HWC images
    through ``images_to_tensor``), so the timed path is the one real frames take."""
    from ipr_exp.perception.stereo_tensors import images_to_tensor

    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, size=(spec.height, spec.width + 4, 3), dtype=np.uint8)
    left = images_to_tensor(img[:, 4:])
    right = images_to_tensor(img[:, :-4])
    return left.to(spec.device), right.to(spec.device)


def make_inputs(spec: CostSpec) -> dict[str, Any]:
    """What a method receives (not its cost): the pair, f*b, and for an introspection
    function alone F's disparity and depth."""
    left, right = _inputs(spec)
    disp = torch.full(left.shape[:1] + left.shape[-2:], 8.0, device=left.device)
    return {"left": left, "right": right, "disp": disp, "depth": spec.fx_baseline / disp,
            "fx_baseline": spec.fx_baseline}


def perception_recipe(stereo_file: str) -> dict[str, Any]:
    """F's one pass, dropout off: what every method starts from."""
    return {"runner": f"{__name__}.perception_runner", "stereo": stereo_file}


def perception_runner(recipe: dict[str, Any], mode: str, inputs: dict[str, Any],
                      device: str) -> Callable[[], Any]:
    from ipr_exp.perception.stereo_net_loading import load_stereo_net
    from ipr_exp.perception.stereo_tensors import disparity_to_depth

    f = load_stereo_net(Path(recipe["stereo"])).to(device).eval()
    left, right, fxb = inputs["left"], inputs["right"], float(inputs["fx_baseline"])

    def run_f() -> Any:
        return disparity_to_depth(f(left, right), fxb, f.min_disparity)
    return run_f


def build_runner(spec: CostSpec, inputs: dict[str, Any] | None = None
                 ) -> Callable[[], Any] | None:
    """Load the method's networks through its recipe's runner and return a zero-argument
    function running it once (None: the method has no separate ``uncertainty`` part)."""
    from ipr_exp.components import import_object

    inputs = inputs if inputs is not None else make_inputs(spec)
    return import_object(spec.recipe["runner"])(spec.recipe, spec.mode, inputs,
                                                spec.device)


def time_runner(run: Callable[[], Any], device: str, runs: int, warmup: int) -> np.ndarray:
    """Per-run times in ms of one runner (see ``time_runners``)."""
    return time_runners([run], device, runs, warmup)[0]


def time_runners(runners: list[Callable[[], Any]], device: str, runs: int,
                 warmup: int) -> list[np.ndarray]:
    """Per-run times in ms of each runner, one call per measurement so the spread is the
    runs' own, on torch's benchmark clock (``torch.utils.benchmark.utils.timer.timer``: it
    synchronises CUDA before reading the clock) through the standard library's
    ``timeit.Timer``, the pair ``torch.utils.benchmark.Timer`` itself is built on. Not its
    ``timeit(1)``: that runs two untimed calls before every measured one, which tripled
    the step's time for warm-ups the explicit ``warmup`` runs already do.

    The runners take turns, run by run: figures that are compared with each other (a
    method's total and its extra, a baseline's two forms) then see the same load on a
    shared machine, where timing them one block after the other let a burst of other work
    land on one block only (a total read below its own extra under a parallel test run)."""
    import timeit

    from torch.utils.benchmark.utils.timer import timer as clock

    timers = [timeit.Timer(stmt="run()", timer=clock, globals={"run": run}) for run in runners]
    with torch.no_grad():
        for _ in range(warmup):
            for run in runners:
                run()
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        times = [[t.timeit(1) * 1e3 for t in timers] for _ in range(runs)]
    return list(np.asarray(times, dtype=float).reshape(runs, len(runners)).T)


def _reset_peak_rss() -> bool:
    """Reset the kernel's peak-RSS mark (VmHWM) of this process (Linux >= 4.0)."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
        return True
    except OSError:
        return False


def _peak_rss_mb() -> float:
    """Peak resident set (MB): VmHWM where the kernel has it, else ru_maxrss."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return float(line.split()[1]) / 1024.0  # kB
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def _warm_runtime() -> None:
    """Run each kind of kernel once on tiny tensors, so that one-time runtime set-up
    (oneDNN kernels, thread pools) is not counted as a method's memory. A GPU's
    ``max_memory_allocated`` counts tensors only, and this keeps the CPU figure alike."""
    import torch.nn.functional as F  # noqa: N812

    with torch.no_grad():
        x = torch.rand(1, 4, 8, 8)
        F.conv2d(x, torch.rand(4, 4, 3, 3), padding=1)
        F.conv2d(x, torch.rand(4, 4, 3, 3), padding=2, dilation=2, stride=2)
        v = torch.rand(1, 4, 4, 8, 8)
        F.conv3d(v, torch.rand(4, 4, 3, 3, 3), padding=1)
        F.interpolate(v, size=(8, 16, 16), mode="trilinear", align_corners=False)
        F.interpolate(x, size=(16, 16), mode="bilinear", align_corners=False)
        torch.softmax(v, dim=2)


def tensor_peak_mb(fn: Callable[[], Any]) -> float:
    """Peak of live tensor bytes (MB) while ``fn`` runs, from torch's CPU profiler: the
    CPU analogue of ``max_memory_allocated`` (counts tensors, not allocator caches)."""
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU], profile_memory=True) as prof:
        fn()
    events = sorted((e for e in prof.events() if e.self_cpu_memory_usage),
                    key=lambda e: e.time_range.start)
    live = peak = 0
    for e in events:
        live += e.self_cpu_memory_usage
        peak = max(peak, live)
    return peak / 2 ** 20


def measure_memory_here(spec: CostSpec) -> dict[str, float]:
    """Peak memory (MB) the method allocates; meant to run in a fresh process."""
    torch.set_num_threads(max(1, spec.threads))
    if spec.device.startswith("cuda"):
        inputs = make_inputs(spec)  # not the method's cost
        torch.cuda.synchronize()
        torch.cuda.reset_peak_memory_stats()
        before = torch.cuda.memory_allocated()
        run = build_runner(spec, inputs)
        with torch.no_grad():
            run()
        torch.cuda.synchronize()
        return {"memory_mb": (torch.cuda.max_memory_allocated() - before) / 2 ** 20,
                "memory_rss_mb": float("nan")}
    inputs = make_inputs(spec)  # the inputs are not the method's cost
    import lightning  # noqa: F401  (checkpoints unpickle Lightning types: import them first)

    from ipr_exp.components import import_object

    import_object(spec.recipe["runner"])  # importing the method's modules is not its cost
    _warm_runtime()
    # the peak of importing torch is not the method's either: reset the mark, so the
    # growth below is what building and running the method adds
    _reset_peak_rss()
    before = _peak_rss_mb()
    run = build_runner(spec, inputs)
    with torch.no_grad():
        run()
    rss = _peak_rss_mb() - before

    # a second build and run for the tensor peak: the profiler's own bookkeeping would
    # inflate the resident set measured above
    def build_and_run() -> None:
        again = build_runner(spec, inputs)
        with torch.no_grad():
            again()

    return {"memory_mb": tensor_peak_mb(build_and_run), "memory_rss_mb": rss}


#: What the measuring processes' parent (the fork server) imports once: every measurement is
#: a fork of it, so none pays the ~10 s of importing torch and Lightning again, and none
#: holds anything of an earlier measurement.
FORKSERVER_PRELOAD = ["torch", "lightning", __name__]
#: glibc then maps every buffer over this size and unmaps it on free, so the resident set
#: follows the live tensors instead of glibc's retained heap
MMAP_THRESHOLD_BYTES = 65536


def _set_mmap_threshold(nbytes: int) -> None:
    """``mallopt(M_MMAP_THRESHOLD, nbytes)`` where the C library is glibc; elsewhere no-op
    (the resident-set figure then includes the allocator's retained heap)."""
    import ctypes

    try:
        ctypes.CDLL("libc.so.6").mallopt(-3, int(nbytes))  # M_MMAP_THRESHOLD = -3
    except (OSError, AttributeError):
        pass


def _measure_in_child(spec: dict[str, Any], conn: Any, log_path: str,
                      parent_pid: int) -> None:
    """Body of one measuring process: the result, or the error's traceback, to ``conn``.

    Its output goes to ``log_path``, not the run's console: torch's profiler writes
    start/stop lines and, on a machine without a GPU, an "ERROR ... gpuGetDeviceCount"
    line to the C-level stderr, which would read as a failure of the run.
    """
    import traceback

    from ipr_exp.worker_lifetime import die_with_parent

    die_with_parent(parent_pid)  # its parent is the fork server: it watches the caller
    log = os.open(log_path, os.O_WRONLY | os.O_APPEND)
    for fd in (1, 2):
        os.dup2(log, fd)
    os.close(log)
    try:
        _set_mmap_threshold(MMAP_THRESHOLD_BYTES)
        conn.send(("ok", measure_memory_here(CostSpec(**spec))))
    except BaseException:  # noqa: BLE001  (reported to the parent, which raises)
        conn.send(("error", traceback.format_exc()[-2000:]))
    finally:
        conn.close()


def measure_memory(spec: CostSpec, timeout_s: float = 600.0,
                   preload: tuple[str, ...] = ()) -> dict[str, float]:
    """Run :func:`measure_memory_here` in a fresh process and return its result.

    The process is forked from a fork server that has imported torch and Lightning and
    nothing else (no model, no tensor, no thread pool started), so it starts as clean as a
    new interpreter, without paying for the imports once per method and mode. As with any
    multiprocessing start method but fork, a script that calls this must guard its entry
    point with ``if __name__ == "__main__":`` (the console script and ``python -m ipr_exp``
    do). ``preload``: more modules for the fork server to import (the methods' own, ~0.5 s
    each per measurement otherwise); it takes effect when the fork server starts.
    """
    import multiprocessing as mp
    import tempfile

    if "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload([*FORKSERVER_PRELOAD, *preload])
    else:  # no fork server on this platform: a new interpreter per measurement
        ctx = mp.get_context("spawn")
    fd, log_path = tempfile.mkstemp(prefix="ipr_exp_memory_", suffix=".log")
    os.close(fd)
    recv, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_measure_in_child, args=(dict(spec.__dict__), send, log_path,
                                                         os.getpid()),
                       name=f"memory of {spec.method} ({spec.mode})", daemon=True)
    what = f"memory measurement of {spec.method} ({spec.mode})"
    try:
        proc.start()
        send.close()
        try:
            if not recv.poll(timeout_s):
                raise RuntimeError(f"{what} took over {timeout_s:.0f} s")
            status, payload = recv.recv()
        except EOFError as e:  # died without a word (killed, out of memory, a crash)
            proc.join(5.0)
            tail = Path(log_path).read_text(errors="replace")[-2000:]
            raise RuntimeError(f"{what} died (exit code {proc.exitcode}):\n{tail}") from e
        finally:
            if proc.is_alive():
                proc.join(5.0)
            if proc.is_alive():
                proc.kill()
            recv.close()
    finally:
        Path(log_path).unlink(missing_ok=True)
    if status != "ok":
        raise RuntimeError(f"memory measurement of {spec.method} failed:\n{payload}")
    return {k: float(v) for k, v in payload.items()}


#: the fewest timed runs a table may come from, and the fewest a reported figure should
#: (below it the medians move by more than the methods differ at profile=fast's size)
MIN_RUNS, STABLE_RUNS = 5, 30


class ComputeCost:
    """Times and measures every method of the experiment side by side (one process;
    memory in a fresh one per method and mode), through the methods' recipes."""

    def __init__(self, runs: Count = 30, warmup: Size = 3, threads: Count = 1,
                 device: str = "auto") -> None:
        if runs < MIN_RUNS:
            raise ValueError(f"compute_cost.runs must be >= {MIN_RUNS}, got {runs}")
        if runs < STABLE_RUNS:
            log.warning("compute_cost.runs=%d: medians over fewer than %d runs are not "
                        "stable; fine for checking the table (profile=fast), not for "
                        "reporting a cost", runs, STABLE_RUNS)
        self.runs, self.warmup, self.threads, self.device = int(runs), int(warmup), \
            int(threads), device

    def measure(self, methods: list[tuple[str, dict[str, Any]]],
                perception: dict[str, Any], height: int, width: int,
                fx_baseline: float) -> list[dict[str, Any]]:
        """One row per ``(name, recipe)`` in ``methods``; the first is the reference of
        the ratio columns. ``perception``: the recipe of F's one pass."""
        from ipr_exp.components import import_object

        device = resolve_device(self.device)
        if device == "cpu":
            torch.set_num_threads(max(1, self.threads))
        label = (torch.cuda.get_device_name(0) if device.startswith("cuda")
                 else f"cpu ({torch.get_num_threads()} threads)")
        # the methods' modules, imported once by the fork server instead of once per
        # measuring process (importing them is not a method's cost either way)
        preload = tuple(sorted({import_object(r["runner"]).__module__
                                for r in [perception, *(rc for _, rc in methods)]}))

        def spec_of(method: str, mode: str, recipe: dict[str, Any]) -> CostSpec:
            return CostSpec(method, mode, height, width, device, self.threads, recipe,
                            fx_baseline)

        def one(method: str, mode: str, recipe: dict[str, Any],
                times: np.ndarray) -> dict[str, float]:
            mem = measure_memory(spec_of(method, mode, recipe), preload=preload)
            p10, p90 = np.percentile(times, [10, 90])
            return {"time_ms": float(np.median(times)),
                    "time_ms_std": float(statistics.pstdev(times)),
                    "time_ms_p10": float(p10), "time_ms_p90": float(p90), **mem}

        def total_runner(method: str, recipe: dict[str, Any]) -> Callable[[], Any]:
            run = build_runner(spec_of(method, "total", recipe))
            if run is None:
                raise ValueError(f"compute_cost: {method} gives no runner for its total cost")
            return run

        def timed_forms(method: str, recipe: dict[str, Any]
                        ) -> dict[str, tuple[dict[str, Any], np.ndarray, np.ndarray | None]]:
            """Per form (batched / sequential, or "-" for a recipe with one form): the
            recipe, its total times and its extra's times (None: no uncertainty mode),
            all timed in one interleaved block."""
            forms = ({"-": recipe} if "parallel" not in recipe else
                     {form: {**recipe, "parallel": par} for form, par in FORMS.items()})
            runners, slots = [], {}
            for form, r in forms.items():
                extra_run = build_runner(spec_of(method, "uncertainty", r))
                slots[form] = (len(runners), None if extra_run is None else len(runners) + 1)
                runners += [total_runner(method, r)] + ([] if extra_run is None
                                                          else [extra_run])
            times = time_runners(runners, device, self.runs, self.warmup)
            return {form: (forms[form], times[t], None if e is None else times[e])
                    for form, (t, e) in slots.items()}

        warm = build_runner(CostSpec("F", "perception", height, width, device, self.threads,
                                     perception, fx_baseline))
        if warm is None:
            raise ValueError("compute_cost: the perception recipe gives no runner")
        # The process's first runs are slow well past a few warm-up runs (allocator and
        # kernel caches: F's pass at profile=default took a median 613 ms over runs 4-13
        # and 510-523 ms after), which made whatever is timed first look slower than F's
        # pass plus I_F. One untimed block of F's pass first.
        time_runner(warm, device, self.runs, self.warmup)
        f = one("F", "perception", perception, time_runner(warm, device, self.runs,
                                                            self.warmup))
        del warm
        rows = []
        for method, recipe in methods:
            tried = timed_forms(method, recipe)
            form = min(tried, key=lambda k: float(np.median(tried[k][1])))
            recipe, total_times, extra_times = tried[form]
            other_form_ms = next((float(np.median(t)) for k, (_, t, _) in tried.items()
                                  if k != form), float("nan"))
            total = one(method, "total", recipe, total_times)
            if extra_times is not None:
                extra = one(method, "uncertainty", recipe, extra_times)
            else:  # a runner with no uncertainty mode: its total minus F
                extra = {k: max(total[k] - f[k], 0.0) for k in ("time_ms", "memory_mb",
                                                                "memory_rss_mb")}
                extra.update(time_ms_std=total["time_ms_std"], time_ms_p10=float("nan"),
                             time_ms_p90=float("nan"))
            rows.append({"method": method, "device": label,
                         **extra,
                         **{f"total_{k}": v for k, v in total.items()},
                         "perception_time_ms": f["time_ms"],
                         "perception_memory_mb": f["memory_mb"], "runs": self.runs,
                         "form": form, "other_form_total_time_ms": other_form_ms})
        ref = rows[0]
        for row in rows:
            for kind in ("", "total_"):
                row[f"{kind}time_ratio_vs_ipr"] = row[f"{kind}time_ms"] / max(
                    ref[f"{kind}time_ms"], 1e-9)
                row[f"{kind}memory_ratio_vs_ipr"] = row[f"{kind}memory_mb"] / max(
                    ref[f"{kind}memory_mb"], 1e-6)
        return rows


#: time_ms / memory_mb (and ratios): the extra cost beyond F's pass; total_*: with F's pass
COLUMNS = ["method", "device", "time_ms", "time_ms_std", "memory_mb", "time_ratio_vs_ipr",
           "memory_ratio_vs_ipr", "total_time_ms", "total_time_ms_std", "total_memory_mb",
           "total_time_ratio_vs_ipr", "total_memory_ratio_vs_ipr", "perception_time_ms",
           "perception_memory_mb", "memory_rss_mb", "total_memory_rss_mb", "runs", "form",
           "other_form_total_time_ms"]

#: a sampling baseline's two forms (its recipe's ``parallel``): S samples / N members as
#: one batched pass, or one after another
FORMS = {"batched": True, "sequential": False}




if __name__ == "__main__":  # one measurement by hand: python -m ... '<CostSpec as JSON>'
    _set_mmap_threshold(MMAP_THRESHOLD_BYTES)
    print(json.dumps(measure_memory_here(CostSpec(**json.loads(sys.argv[1])))))
