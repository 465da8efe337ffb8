"""Dataset generation: sessions -> FORMAT.md folders; deterministic, resumable, parallel.

Every random draw comes from a numpy Generator seeded by (seed, environment, session,
frame, purpose), so a frame's bytes do not depend on which process rendered it, in which
order, or whether the run was interrupted and resumed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import multiprocessing as mp
import os
import queue as queue_mod
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

import numpy as np

from ipr_exp.worker_lifetime import die_with_parent

from .config import ENVIRONMENTS, SimConfig, enabled_hard_cases
from .tags import TAG_LEGEND

# 2: calib.txt in the integer pixel-centre convention; 3: surface detail that follows the
# render resolution, periodic repetitive textures, car-like turns
GENERATOR_VERSION = "ipr-sim-3"
STREAMS = ("image_2", "image_3", "depth", "supervisory", "tags")
_RUNTIME_FIELDS = ("workers", "shard", "num_shards")


def _as_simconfig(cfg: Any) -> SimConfig:
    """Accept a SimConfig or an OmegaConf (structured) config."""
    if isinstance(cfg, SimConfig):
        return cfg
    from omegaconf import OmegaConf

    obj = OmegaConf.to_object(cfg) if not isinstance(cfg, dict) else cfg
    if isinstance(obj, SimConfig):
        return obj
    return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(SimConfig), obj))


def config_hash(cfg: SimConfig, seed: int) -> str:
    """Hash of everything that changes the bytes (not workers/sharding)."""
    d = dataclasses.asdict(cfg)
    for k in _RUNTIME_FIELDS:
        d.pop(k, None)
    blob = json.dumps({"cfg": d, "seed": int(seed), "v": GENERATOR_VERSION}, sort_keys=True)
    return hashlib.sha1(blob.encode()).hexdigest()[:16]


def dataset_folder(cfg: Any, seed: int, prefix: str = "") -> str:
    """The folder name of the dataset ``cfg`` and ``seed`` render, e.g. ``seed0-1a2b3c4d``.

    One folder per distinct simulator config and seed, so a sweep over ``seed`` or any
    ``sim.*`` key renders each dataset once and reuses it when it matches (the sessions'
    ``meta.json`` carry the full hash, checked on resume)."""
    return f"{prefix}seed{int(seed)}-{config_hash(_as_simconfig(cfg), seed)[:8]}"


def session_jobs(cfg: SimConfig) -> list[tuple[str, int]]:
    """All (environment, session index) pairs, in a fixed order, before sharding."""
    envs = [e for e in ENVIRONMENTS if e in cfg.sessions] + sorted(
        e for e in cfg.sessions if e not in ENVIRONMENTS)
    for e in envs:
        if e not in ENVIRONMENTS:
            raise ValueError(f"unknown environment {e!r}; expected one of {ENVIRONMENTS}")
    return [(e, i) for e in envs for i in range(int(cfg.sessions[e]))]


def shard_jobs(cfg: SimConfig) -> list[tuple[str, int]]:
    """The deterministic subset of sessions handled by shard `cfg.shard` of `num_shards`."""
    if not 0 <= cfg.shard < max(1, cfg.num_shards):
        raise ValueError(f"shard {cfg.shard} out of range for num_shards={cfg.num_shards}")
    return [j for k, j in enumerate(session_jobs(cfg)) if k % max(1, cfg.num_shards) == cfg.shard]


def frame_paths(sdir: Path, i: int) -> list[Path]:
    return [sdir / s / f"{i:06d}.png" for s in STREAMS]


def _meta(cfg: SimConfig, env: str, index: int, seed: int, weather: str, low_light: bool,
          fast: bool, complete: bool) -> dict[str, Any]:
    return {
        "environment": env, "session": f"s{index:03d}", "weather": weather, "seed": int(seed),
        "generator_version": GENERATOR_VERSION, "width": cfg.width, "height": cfg.height,
        "fps": cfg.fps, "num_frames": cfg.frames_per_session,
        "hard_cases": enabled_hard_cases(cfg), "tag_legend": dict(TAG_LEGEND),
        "low_light": bool(low_light), "fast_turns": bool(fast),
        "config_hash": config_hash(cfg, seed), "complete": bool(complete),
    }


def _prepare_session(cfg: SimConfig, root: Path, env: str, index: int, seed: int) -> Path | None:
    """Write calib/poses/times/meta(complete=false); None if the session is already complete."""
    from ipr_exp.data import (
        StereoCalib,
        write_calib,
        write_json_atomic,
        write_poses,
        write_times,
    )

    from .rig import T_cam_sup, intrinsics, opencv_intrinsics
    from .session import plan_session, reference_poses, relative_poses, world_left_poses

    sdir = root / env / f"s{index:03d}"
    meta_p = sdir / "meta.json"
    if meta_p.is_file():
        old = json.loads(meta_p.read_text())
        if old.get("config_hash") != config_hash(cfg, seed):
            raise ValueError(f"{sdir} was generated with another config or seed "
                             f"({old.get('config_hash')} != {config_hash(cfg, seed)}); "
                             "point dataset.root at another folder, or delete this one")
        if old.get("complete"):
            return None
    for s in STREAMS:
        (sdir / s).mkdir(parents=True, exist_ok=True)
    plan = plan_session(cfg, env, index, seed)
    gt = relative_poses(world_left_poses(cfg, plan))
    sc = cfg.supervisory
    calib = StereoCalib(K=opencv_intrinsics(intrinsics(cfg.width, cfg.height, cfg.fovy_deg)),
                        baseline_m=cfg.baseline_m,
                        K_sup=opencv_intrinsics(intrinsics(sc.width, sc.height, sc.fovy_deg)),
                        T_cam_sup=T_cam_sup(cfg), sup_size=(sc.width, sc.height))
    write_calib(sdir / "calib.txt", calib)
    write_poses(sdir / "poses.txt", gt)
    write_poses(sdir / "reference_poses.txt", reference_poses(cfg, plan, seed, gt))
    write_times(sdir / "times.txt", plan.times())
    write_json_atomic(meta_p, _meta(cfg, env, index, seed, plan.weather, plan.low_light,
                                    plan.fast_turns, False))
    return sdir


def _finish_session(cfg: SimConfig, sdir: Path, env: str, index: int, seed: int) -> None:
    from ipr_exp.data import write_json_atomic

    from .session import plan_session

    missing = [p for i in range(cfg.frames_per_session) for p in frame_paths(sdir, i)
               if not p.is_file()]
    if missing:
        raise RuntimeError(f"{sdir}: {len(missing)} frame files missing after generation")
    plan = plan_session(cfg, env, index, seed)
    write_json_atomic(sdir / "meta.json", _meta(cfg, env, index, seed, plan.weather,
                                                plan.low_light, plan.fast_turns, True))


_PROGRESS: Any = None


def _init_worker(q: Any, parent_pid: int) -> None:
    global _PROGRESS
    die_with_parent(parent_pid)  # a killed simulate leaves no render worker behind
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("LP_NUM_THREADS", "1")
    _PROGRESS = q


def render_chunk(cfg: SimConfig, sdir: Path, env: str, index: int, seed: int, start: int,
                 stop: int) -> int:
    """Render frames [start, stop) of a session whose files are not all there yet."""
    from ipr_exp.data import write_depth_png, write_rgb_png, write_tags_png

    from .session import SessionSim

    todo = [i for i in range(start, stop) if not all(p.is_file() for p in frame_paths(sdir, i))]
    skipped = (stop - start) - len(todo)
    if skipped:
        _report(skipped)
    if not todo:
        return 0
    sim = SessionSim(cfg, env, index, seed)
    try:
        for i in todo:
            out = sim.render(i)
            p2, p3, pd, ps, pt = frame_paths(sdir, i)
            write_rgb_png(p2, out["left"])
            write_rgb_png(p3, out["right"])
            write_depth_png(pd, out["depth"])
            write_depth_png(ps, out["supervisory"])
            write_tags_png(pt, out["tags"])
            _report(1)
    finally:
        sim.close()
    return len(todo)


def _report(n: int) -> None:
    if _PROGRESS is not None:
        try:
            _PROGRESS.put(n)
        except Exception:  # pragma: no cover - progress is best effort
            pass


def generate_dataset(cfg: SimConfig, root: Path, seed: int, progress: bool = True) -> list[Path]:
    """Generate (or resume) this shard's sessions under `root/<env>/<session>/`.

    Complete sessions are skipped; inside incomplete ones only frames with missing files are
    rendered. Returns the session folders of this shard, in job order."""
    from ipr_exp.progress import Progress

    cfg = _as_simconfig(cfg)
    root = Path(root)
    jobs = shard_jobs(cfg)
    pending: list[tuple[Path, str, int]] = []
    all_dirs: list[Path] = []
    for env, index in jobs:
        all_dirs.append(root / env / f"s{index:03d}")
        sdir = _prepare_session(cfg, root, env, index, seed)
        if sdir is not None:
            pending.append((sdir, env, index))
    if not pending:
        return all_dirs
    n = cfg.frames_per_session
    workers = max(1, int(cfg.workers))
    # split sessions into frame chunks only when there are fewer sessions than workers
    n_chunks = max(1, -(-workers // len(pending))) if workers > 1 else 1
    bounds = np.linspace(0, n, n_chunks + 1).astype(int)
    tasks = [(sdir, env, index, int(a), int(b)) for sdir, env, index in pending
             for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a]
    bar = Progress(n * len(pending), f"sim shard {cfg.shard}/{cfg.num_shards}", "frame",
                   enabled=progress)
    # Even one worker renders in a spawned process: the caller never holds a GL context
    # (importing triton, e.g. through torchvision, after an EGL context segfaults).
    try:
        _run_pool(cfg, seed, tasks, workers, bar)
    finally:
        bar.close()
    for sdir, env, index in pending:
        _finish_session(cfg, sdir, env, index, seed)
    return all_dirs


def _run_pool(cfg: SimConfig, seed: int, tasks: list[tuple[Path, str, int, int, int]],
              workers: int, bar: Any) -> None:
    if mp.get_start_method(allow_none=True) not in (None, "fork", "spawn", "forkserver"):
        # Inside a joblib/loky worker (hydra/launcher=joblib) the process-wide start method
        # is 'loky', which spawned children cannot restore: use plain spawn here.
        mp.set_start_method("spawn", force=True)
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    env_backup = {k: os.environ.get(k) for k in ("MUJOCO_GL", "LP_NUM_THREADS")}
    os.environ.setdefault("MUJOCO_GL", "egl")  # inherited by the spawned workers
    os.environ.setdefault("LP_NUM_THREADS", "1")
    try:
        with ProcessPoolExecutor(max_workers=min(workers, len(tasks)), mp_context=ctx,
                                 initializer=_init_worker, initargs=(q, os.getpid())) as ex:
            futs = {ex.submit(render_chunk, cfg, sdir, env, index, seed, a, b)
                    for sdir, env, index, a, b in tasks}
            while futs:
                done, futs = wait(futs, timeout=0.2, return_when=FIRST_COMPLETED)
                _drain(q, bar)
                for f in done:
                    f.result()  # re-raise worker errors
            _drain(q, bar)
    finally:
        for k, v in env_backup.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _drain(q: Any, bar: Any) -> None:
    while True:
        try:
            bar.update(q.get_nowait())
        except queue_mod.Empty:
            return
