"""Repeated SLAM runs of every method on every test session, in parallel processes.

One job is one (session, repeat): ORB-SLAM, then the oracle cost map built from that very
run, then IV-SLAM with the oracle cost and with the learned cost, all on the same perturbed
frames. The perturbation is what a real robot's runs also see and is seeded, so a run is
reproducible and every method's repeat r sees the same input (the pairing of
``paired_stats``):

- start frame: repeat r starts ``r * start_step_frames`` frames into the session (the
  frames before it are not seen; the reference poses are those of the frames it saw);
- sensor noise: zero-mean Gaussian noise of ``noise_std`` grey levels on every channel of
  both images, drawn from ``(seed, repeat, crc32(session), frame)`` and rounded back to
  uint8; 0 turns it off.

Jobs run in ``workers`` spawned processes (one torch and one OpenCV thread each, so the
numbers do not depend on how many run at once) and come back in job order.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from ipr_exp.contracts.slam_methods import (  # noqa: F401  (re-exported)
    IV_SLAM,
    METHOD_ORDER,
    ORACLE,
    ORB_SLAM,
    POSE_ORACLE,
    headroom_oracle,
)
from ipr_exp.data.sequence import Frame
from ipr_exp.evaluation import slam_metrics, slam_run_store
from ipr_exp.evaluation.slam_jobs import (  # noqa: F401  (re-exported)
    Perturbation,
    SessionJob,
    SlamRun,
)
from ipr_exp.perception.vslam import StereoSlam


def _run(job: SessionJob, frames: list[Frame], cost_fn: object = None,
         edge_oracle: object = None) -> tuple[StereoSlam, float]:
    slam = StereoSlam(job.settings, job.seq.calib, cost_fn, edge_oracle)  # type: ignore[arg-type]
    t0 = time.perf_counter()
    for fr in frames:
        slam.process(fr.index, fr.timestamp, fr.left, fr.right)
    slam.finish()
    return slam, time.perf_counter() - t0


def _result(job: SessionJob, method: str, slam: StereoSlam, seconds: float,
            net_seconds: float = 0.0, net_calls: int = 0) -> SlamRun:
    subs = slam_metrics.subtrajectory_poses(slam.subtrajectories, job.seq.poses,
                                            job.seq.times)
    m = slam_metrics.trajectory_metrics(subs, len(slam.failures), job.delta_m)
    tracked = slam_metrics.frames_tracked(slam.logs)
    if tracked == 0:
        m = slam_metrics.never_tracked(m)
    return SlamRun(method, job.dataset, job.trajectory, job.perturbation.repeat, m,
                   list(slam.subtrajectories), list(slam.failures), tracked,
                   seconds - net_seconds,
                   net_seconds, net_calls, list(slam.logs) if job.keep_logs else [],
                   slam.last_costmap)


def run_job(job: SessionJob) -> list[SlamRun]:
    """ORB-SLAM, the oracles (the map-point oracle where the session has depth and a scale
    was fitted, the pose oracle where asked) and the learned IV-SLAM on one session and
    repeat."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # the same numbers whatever the worker count
    try:
        out = []
        # the perturbed frames are read and made once and fed to every method
        frames = list(job.perturbation.frames(job.seq, job.trajectory))
        orb, dt = _run(job, frames)
        out.append(_result(job, ORB_SLAM, orb, dt))
        if job.oracle_scale is not None and job.seq.has_depth:
            from ipr_exp.introspection.oracle_cost import oracle_costmap

            seq = job.seq
            by_index = {fr.index: fr for fr in frames}  # the ORB-SLAM run logged only these
            oracle = oracle_costmap(orb.logs, seq.poses, lambda i: by_index[i].depth,
                                    seq.calib.K, job.oracle_scale, (seq.height, seq.width))
            slam, dt = _run(job, frames, oracle)
            out.append(_result(job, ORACLE, slam, dt))
        if job.pose_oracle and job.seq.poses is not None:
            from ipr_exp.introspection.pose_oracle import PoseOracle

            slam, dt = _run(job, frames, None, PoseOracle(job.seq.poses))
            out.append(_result(job, POSE_ORACLE, slam, dt))
        if job.model_path is not None:
            predictor = _predictor(job.model_path)
            s0, c0 = predictor.seconds, predictor.calls
            slam, dt = _run(job, frames, predictor)
            out.append(_result(job, IV_SLAM, slam, dt, predictor.seconds - s0,
                               predictor.calls - c0))
        return sorted(out, key=lambda r: METHOD_ORDER.index(r.method))
    finally:
        torch.set_num_threads(threads)


_PREDICTORS: dict[Path, Any] = {}


def _predictor(path: Path) -> Any:
    """One loaded cost-map net per process and file."""
    from ipr_exp.introspection.costmap_net import CostmapPredictor

    if path not in _PREDICTORS:
        _PREDICTORS[path] = CostmapPredictor(path)
    return _PREDICTORS[path]


def _init_worker(parent_pid: int) -> None:
    from ipr_exp.worker_lifetime import die_with_parent

    die_with_parent(parent_pid)  # a killed evaluate leaves no worker behind
    import cv2

    cv2.setNumThreads(1)


def run_jobs(jobs: list[SessionJob], workers: int,
             store: Path | None = None) -> list[SlamRun]:
    """Every job's runs, in job order, with a progress bar; ``workers`` > 1 spawns that
    many processes. With ``store`` (a folder), finished jobs are written there as they end
    and read back instead of rerun (``slam_run_store``: a killed evaluate resumes)."""
    from ipr_exp.progress import Progress

    jobs = sorted(jobs, key=lambda j: j.order)
    done: dict[int, list[SlamRun]] = {}
    if store is not None:
        for job in jobs:
            cached = slam_run_store.load(store, job)
            if cached is not None:
                done[job.order] = cached
    todo = [j for j in jobs if j.order not in done]
    by_order = {j.order: j for j in jobs}

    def finished(order: int, runs: list[SlamRun]) -> None:
        done[order] = runs
        if store is not None:
            slam_run_store.save(store, by_order[order], runs)
        bar.update()

    # a bar on a terminal, a few log lines elsewhere (tqdm's redraws fill a log file)
    bar = Progress(len(jobs), "IV-SLAM evaluate (session x repeat)", "job")
    if done:
        bar.update(len(done))
    try:
        if workers <= 1 or len(todo) <= 1:
            for job in todo:
                finished(job.order, run_job(job))
        else:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor, as_completed

            with ProcessPoolExecutor(max_workers=min(workers, len(todo)),
                                     mp_context=mp.get_context("spawn"),
                                     initializer=_init_worker,
                                     initargs=(os.getpid(),)) as pool:
                futures = {pool.submit(run_job, job): job.order for job in todo}
                for fut in as_completed(futures):
                    finished(futures[fut], fut.result())
    finally:
        bar.close()
    return [run for job in jobs for run in done[job.order]]
