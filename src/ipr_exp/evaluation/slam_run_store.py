"""Finished SLAM evaluation jobs on disk, so a killed or crashed evaluate resumes.

The IV-SLAM evaluate stage runs every method on every (session, repeat) job: at
``profile=default`` that is tens of minutes. Each finished job's runs are written as one
``.npz`` (plain arrays, no pickles) named by the job's order and stamped with a key over
everything that decides its numbers (the session, the perturbation, the SLAM settings, the
RPE length, the cost-map net's bytes and the oracle scale); a stored job whose key no
longer matches is run again.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ipr_exp.atomic_io import atomic_open
from ipr_exp.data.errors import DataError
from ipr_exp.evaluation.slam_jobs import SessionJob, SlamRun
from ipr_exp.perception.vslam.logio import logs_from_arrays, logs_to_arrays
from ipr_exp.perception.vslam.records import SubTrajectory
from ipr_exp.safe_files import UnsafeFileError, load_npz


def _file_digest(path: Path | None) -> str | None:
    if path is None or not Path(path).exists():
        return None
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def job_key(job: SessionJob) -> str:
    """A digest of what decides the job's runs (not its order or worker count)."""
    seq = job.seq
    settings = asdict(job.settings)
    if settings.get("cost_memory") == "frame":  # the default: absent, so runs stored
        del settings["cost_memory"]             # before the setting existed stay valid
    what = {
        "dataset": job.dataset, "trajectory": job.trajectory, "session": str(seq.path),
        "frames": len(seq), "perturbation": asdict(job.perturbation),
        "settings": settings, "delta_m": job.delta_m,
        "model": _file_digest(job.model_path),
        "oracle": None if job.oracle_scale is None else asdict(job.oracle_scale),
        "keep_logs": job.keep_logs,
    }
    if job.pose_oracle:  # absent when off, so the keys of runs stored before it still hold
        what["pose_oracle"] = True
    return hashlib.sha256(json.dumps(what, sort_keys=True, default=str).encode()).hexdigest()


def path_of(root: Path, job: SessionJob) -> Path:
    return Path(root) / f"job{job.order:05d}.npz"


def save(root: Path, job: SessionJob, runs: list[SlamRun]) -> Path:
    data: dict[str, np.ndarray] = {"key": np.array(job_key(job)),
                                   "n_runs": np.array(len(runs))}
    for i, run in enumerate(runs):
        p = f"r{i}_"
        subs = run.subtrajectories
        data.update({
            p + "method": np.array(run.method), p + "dataset": np.array(run.dataset),
            p + "trajectory": np.array(run.trajectory), p + "repeat": np.array(run.repeat),
            p + "metrics": np.array(json.dumps(run.metrics)),
            p + "failures": np.array(run.failures, int),
            p + "numbers": np.array([run.frames_tracked, run.seconds, run.net_seconds,
                                     run.net_calls], float),
            p + "sub_map_id": np.array([s.map_id for s in subs], int),
            p + "sub_n_keyframes": np.array([s.n_keyframes for s in subs], int),
            p + "sub_counts": np.array([len(s.frames) for s in subs], int),
            p + "sub_frames": np.array([f for s in subs for f in s.frames], int),
            p + "sub_poses": (np.stack([T for s in subs for T in s.poses]) if subs
                              else np.zeros((0, 4, 4))),
            p + "has_logs": np.array(bool(run.logs)),
            **logs_to_arrays(run.logs, p + "log_"),
        })
        if run.last_costmap is not None:
            data[p + "last_costmap"] = np.asarray(run.last_costmap)
    path = path_of(root, job)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(path) as fh:
        np.savez_compressed(fh, **data)
    return path


def load(root: Path, job: SessionJob) -> list[SlamRun] | None:
    """The job's stored runs, or None when absent, unreadable or made for another key."""
    path = path_of(root, job)
    if not path.exists():
        return None
    try:
        d = load_npz(path, "stored SLAM runs")
        if str(d["key"]) != job_key(job):
            return None
        return [_run(d, f"r{i}_") for i in range(int(d["n_runs"]))]
    except UnsafeFileError:
        raise  # a planted pickle is refused, not silently replaced
    except (DataError, OSError, ValueError, KeyError, EOFError):
        return None  # a partial or foreign file: the job runs again


def _run(d: object, p: str) -> SlamRun:
    g = d  # an open .npz
    counts = g[p + "sub_counts"]  # type: ignore[index]
    off = np.r_[0, np.cumsum(counts)]
    frames, poses = g[p + "sub_frames"], g[p + "sub_poses"]  # type: ignore[index]
    subs = [SubTrajectory(int(m), frames[off[k]:off[k + 1]].tolist(),
                          list(poses[off[k]:off[k + 1]]), int(n))
            for k, (m, n) in enumerate(zip(g[p + "sub_map_id"], g[p + "sub_n_keyframes"],  # type: ignore[index]
                                           strict=True))]
    tracked, seconds, net_seconds, net_calls = g[p + "numbers"]  # type: ignore[index]
    files = getattr(g, "files", [])
    return SlamRun(
        str(g[p + "method"]), str(g[p + "dataset"]), str(g[p + "trajectory"]),  # type: ignore[index]
        int(g[p + "repeat"]), json.loads(str(g[p + "metrics"])), subs,  # type: ignore[index]
        g[p + "failures"].tolist(), int(tracked), float(seconds), float(net_seconds),  # type: ignore[index]
        int(net_calls),
        logs_from_arrays(g, p + "log_") if bool(g[p + "has_logs"]) else [],  # type: ignore[index]
        g[p + "last_costmap"] if p + "last_costmap" in files else None)  # type: ignore[index]
