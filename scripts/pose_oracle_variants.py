"""Where the pose oracle's gain lives: in *which* features of a frame are bad, or in *how
bad the frame* is? Runs ORB-SLAM and variants of the pose oracle on the *training* sessions,
with the evaluate stage's repeats and paired intervals (training sessions only):

- ``pose oracle``: each edge's own cost (``introspection.pose_oracle``);
- ``frame mean``: every edge of a pose optimisation gets the mean of its edges' oracle
  costs (what a predictor that knows only how bad the frame is could give);
- ``shuffled``: the oracle's costs permuted within the pose optimisation (the frame's cost
  distribution kept, which edge carries which cost lost);
- ``point first``: each map point keeps the oracle cost of the first pose optimisation that
  saw it (what a cost known when the point is made, from its keyframe's image, could give);
- ``point mean``: each map point's running mean of its oracle costs so far (causal).

And the learned cost-map net (``--net=PATH``, an exported net; score it on a session held
out of its fit, ``--only=<env>/<session>``), consumed two ways:

- ``learned``: the net's cost at each feature's pixel of the current frame (IV-SLAM as the
  evaluate stage runs it);
- ``learned point mean``: each map point's running mean of the net's costs at its
  observations so far, this frame's included (one per frame): the tracker's
  ``cost_memory="point_mean"``;
- ``learned point first``: the net's cost at the point's first observation.

``--modes=a,b`` picks variants (by the names above, spaces as underscores); ``--out=F``
writes the per-run rows as CSV.

A variant that keeps most of the oracle's gain says a frame-level cost is the lever for the
learned net, which sees one image at a time and ranks features within it poorly.

Usage (after ``stages=[perceive]``): ``.venv/bin/python scripts/pose_oracle_variants.py
[--workers=N] [HYDRA OVERRIDE ...]``, e.g. ``ivslam.repeats.count=3``.
"""

from __future__ import annotations

import sys
import zlib
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
from hydra import compose, initialize_config_dir
from oracle_on_training import paired_cells  # the sibling script (scripts/ is on the path)

import ipr_exp.config  # noqa: F401  (registers the schema)
from ipr_exp.evaluation import paired_stats
from ipr_exp.evaluation.slam_runs import ORB_SLAM, _result, _run
from ipr_exp.experiments.ivslam import _jobs, train_sequences
from ipr_exp.introspection.pose_oracle import PoseOracle
from ipr_exp.perception.vslam import StereoSlam

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = ("pose oracle", "frame mean", "shuffled", "point first", "point mean")
LEARNED = ("learned", "learned point mean", "learned point first")


class _Variant(PoseOracle):
    def __init__(self, poses: np.ndarray, mode: str, seed: int) -> None:
        super().__init__(poses)
        self.mode = mode
        self.rng = np.random.default_rng(seed)
        self.pids = np.zeros(0, int)  # the map points of the current call's edges
        self.first: dict[int, float] = {}
        self.sums: dict[int, tuple[float, int]] = {}

    def edge_costs(self, *args, **kwargs) -> np.ndarray:  # type: ignore[override]
        c = super().edge_costs(*args, **kwargs)
        if len(c) == 0 or self.mode == "pose oracle":
            return c
        if self.mode == "frame mean":
            return np.full_like(c, c.mean())
        if self.mode == "shuffled":
            return self.rng.permutation(c)
        out = np.empty_like(c)
        for j, (pid, cj) in enumerate(zip(self.pids.tolist(), c.tolist(), strict=True)):
            if self.mode == "point first":
                out[j] = self.first.setdefault(pid, cj)
            else:
                s, n = self.sums.get(pid, (0.0, 0))
                self.sums[pid] = (s + cj, n + 1)
                out[j] = (s + cj) / (n + 1)
        return out


class _Recording:
    """The net as the tracker's cost map, keeping the current frame's map."""

    def __init__(self, predictor) -> None:
        self.predictor = predictor
        self.views = predictor.views
        self.last: np.ndarray | None = None

    def __call__(self, rgb: np.ndarray, *right: np.ndarray) -> np.ndarray:
        self.last = np.asarray(self.predictor(rgb, *right))
        return self.last


class _LearnedPoint:
    """Each edge's cost is the net's cost at its map point's first observation."""

    def __init__(self, recording: _Recording) -> None:
        self.rec = recording
        self.pids = np.zeros(0, int)
        self.first: dict[int, float] = {}

    def edge_costs(self, index, last_index, T_last, points_w, obs, sigmas, intr):  # type: ignore[no-untyped-def]
        from ipr_exp.perception.vslam.costs import costs_at

        if len(points_w) == 0:
            return np.zeros(0)
        now = costs_at(self.rec.last, obs[:, [0, 2]])
        return np.array([self.first.setdefault(p, c)
                         for p, c in zip(self.pids.tolist(), now.tolist(), strict=True)])


class _PidSlam(StereoSlam):
    """Tells the edge oracle which map point each edge of a pose optimisation is."""

    def _pose_optimisation(self, T0, feats, fidx, pids, huber):  # type: ignore[override]
        if self.edge_oracle is not None:
            self.edge_oracle.pids = np.asarray(pids)[feats.has_stereo[fidx]]
        return super()._pose_optimisation(T0, feats, fidx, pids, huber)


def _run_variant(job, frames, oracle, cost_fn=None) -> tuple[StereoSlam, float]:
    import time

    slam = _PidSlam(job.settings, job.seq.calib, cost_fn, oracle)
    t0 = time.perf_counter()
    for fr in frames:
        slam.process(fr.index, fr.timestamp, fr.left, fr.right)
    slam.finish()
    return slam, time.perf_counter() - t0


def _one(item) -> list[dict]:
    job, modes, net = item
    import cv2
    import torch

    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    frames = list(job.perturbation.frames(job.seq, job.trajectory))
    runs = [_result(job, ORB_SLAM, *_run(job, frames))]
    seed = zlib.crc32(f"{job.trajectory}/{job.perturbation.repeat}".encode())
    for mode in modes:
        if mode in LEARNED:
            from ipr_exp.introspection.costmap_net import CostmapPredictor

            rec = _Recording(CostmapPredictor(Path(net)))
            j = job if mode != "learned point mean" else replace(
                job, settings=replace(job.settings, cost_memory="point_mean"))
            oracle = _LearnedPoint(rec) if mode == "learned point first" else None
            runs.append(_result(j, mode, *_run_variant(j, frames, oracle, rec)))
            continue
        runs.append(_result(job, mode, *_run_variant(job, frames,
                                                     _Variant(job.seq.poses, mode, seed))))
    return [{"method": r.method, "dataset": r.dataset, "trajectory": r.trajectory,
             "repeat": r.repeat, **r.metrics} for r in runs]


def main(args: list[str]) -> None:
    flag = {a.split("=", 1)[0]: a.split("=", 1)[1] for a in args if a.startswith("--")}
    workers = int(flag.get("--workers", 2))
    modes = tuple(m.replace("_", " ") for m in flag["--modes"].split(",")) if "--modes" in flag \
        else VARIANTS
    if unknown := set(modes) - set(VARIANTS) - set(LEARNED):
        raise SystemExit(f"--modes: unknown {sorted(unknown)} (known: {VARIANTS + LEARNED})")
    if set(modes) & set(LEARNED) and "--net" not in flag:
        raise SystemExit("--net=PATH (an exported cost-map net) is needed by the learned modes")
    overrides = [a for a in args if not a.startswith("--")]
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=["experiment=ivslam", "profile=default",
                                           *overrides])
    work = Path(cfg.paths.work_dir) / "ivslam"
    tests = [("training", s) for s in train_sequences(cfg)
             if flag.get("--only") in (None, f"{s.environment}/{s.name}")]
    jobs = _jobs(cfg, tests, work / "model")
    with ProcessPoolExecutor(workers) as pool:
        items = [(j, modes, flag.get("--net")) for j in jobs]
        rows = [r for rs in pool.map(_one, items) for r in rs]
    per = pd.DataFrame(rows)
    if "--out" in flag:
        per.to_csv(flag["--out"], index=False)
    delta = float(cfg.ivslam.delta_m)
    print(f"{per['repeat'].nunique()} repeats, {per['trajectory'].nunique()} sessions")
    print("| method | trans. err. % | failures | diff to ORB-SLAM (pp) | failures diff |")
    print("|---|---|---|---|---|")
    for method in (ORB_SLAM, *modes):
        agg = paired_stats.repeat_aggregate(per[per["method"] == method], delta)
        line = f"| {method} | {agg['trans_err_pct']:.2f} | {agg['failures']:.1f} |"
        if method != ORB_SLAM:
            line += paired_cells(per, method, cfg)
        print(line)
    print(per.pivot_table(index="trajectory", columns="method", values="trans_err_pct",
                          aggfunc="mean").round(2).to_string())


if __name__ == "__main__":
    main(sys.argv[1:])
