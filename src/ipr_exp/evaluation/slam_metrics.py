"""SLAM metrics the paper reports: RPE (evo) over segments ``delta_m`` apart, per tracked
sub-trajectory, combined over sub-trajectories by length; failures, distance and MDBF.

RPE uses the TUM benchmark definition through evo: translation error in percent of the
segment length and rotation error in degrees per metre. Sub-trajectories shorter than
1.3 m are skipped (IV-SLAM's evaluation scripts), as are those with no pose pair
``delta_m`` apart.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from evo.core import metrics
from evo.core.filters import FilterException
from evo.core.metrics import PoseRelation, Unit
from evo.core.trajectory import PoseTrajectory3D
from evo.tools import file_interface

MIN_SUBTRAJ_M = 1.3
PER_TRAJECTORY_COLUMNS = ["method", "dataset", "trajectory", "delta_m", "trans_err_pct",
                          "rot_err_deg_per_m", "failures", "distance_m", "evaluated_m",
                          "subtrajectories", "frames", "frames_tracked"]
AGGREGATE_COLUMNS = ["method", "dataset", "delta_m", "trans_err_pct", "rot_err_deg_per_m",
                     "failures", "distance_m", "mdbf_m"]


def path_length(poses: np.ndarray) -> float:
    p = np.asarray(poses)[:, :3, 3]
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0


def _traj(poses: np.ndarray, times: np.ndarray) -> PoseTrajectory3D:
    return PoseTrajectory3D(poses_se3=[np.asarray(T, float) for T in poses],
                            timestamps=np.asarray(times, float))


@dataclass
class SubTrajMetrics:
    trans_rmse_m: float
    rot_rmse_deg: float
    length_m: float
    pairs: int


def rpe(est: np.ndarray, ref: np.ndarray, times: np.ndarray,
        delta_m: float) -> SubTrajMetrics | None:
    """evo RPE (SE3-aligned) of one sub-trajectory; None if too short or no pairs."""
    length = path_length(ref)
    if length < MIN_SUBTRAJ_M or len(est) < 2:
        return None
    traj_ref, traj_est = _traj(ref, times), _traj(est, times)
    traj_est = copy.deepcopy(traj_est)
    traj_est.align(traj_ref, correct_scale=False)
    out = []
    for rel in (PoseRelation.translation_part, PoseRelation.rotation_angle_deg):
        m = metrics.RPE(rel, delta=delta_m, delta_unit=Unit.meters, all_pairs=True,
                        pairs_from_reference=True)
        try:
            m.process_data((traj_ref, traj_est))
        except (metrics.MetricsException, FilterException):
            return None
        out.append(float(m.get_statistic(metrics.StatisticsType.rmse)))
        pairs = len(m.error)
    return SubTrajMetrics(out[0], out[1], length, pairs)


def combine_rmse(rmse: list[float], lengths: list[float]) -> float:
    """sqrt(sum(rmse^2 len) / sum(len)): the paper's length-weighted combination."""
    r, w = np.asarray(rmse, float), np.asarray(lengths, float)
    if len(r) == 0 or w.sum() <= 0:
        return float("nan")
    return float(np.sqrt(np.sum(r ** 2 * w) / np.sum(w)))


def trajectory_metrics(subs: list[tuple[np.ndarray, np.ndarray, np.ndarray]], failures: int,
                       delta_m: float) -> dict[str, float]:
    """Metrics of one run over one trajectory from its (est, ref, times) sub-trajectories.

    ``distance_m`` is the reference path length over every tracked sub-trajectory;
    trans/rot errors combine the evaluable ones (RMSE in m or deg over ``delta_m``).
    """
    res = [(rpe(e, r, t, delta_m), path_length(r)) for e, r, t in subs]
    ok = [(m, L) for m, L in res if m is not None]
    t = combine_rmse([m.trans_rmse_m for m, _ in ok], [L for _, L in ok])
    r = combine_rmse([m.rot_rmse_deg for m, _ in ok], [L for _, L in ok])
    return {
        "delta_m": float(delta_m),
        "trans_err_pct": 100.0 * t / delta_m,
        "rot_err_deg_per_m": r / delta_m,
        "trans_rmse_m": t,
        "rot_rmse_deg": r,
        "failures": int(failures),
        "distance_m": float(sum(L for _, L in res)),
        "evaluated_m": float(sum(L for _, L in ok)),
        "subtrajectories": len(subs),
    }


def aggregate(rows: list[dict[str, float]], delta_m: float) -> dict[str, float]:
    """Combine per-trajectory metrics: RMSEs weighted by evaluated length; MDBF =
    total distance / total failures (the distance itself, a lower bound, when none)."""
    L = [r["evaluated_m"] for r in rows]
    t = combine_rmse([r["trans_rmse_m"] for r in rows if np.isfinite(r["trans_rmse_m"])],
                     [r["evaluated_m"] for r in rows if np.isfinite(r["trans_rmse_m"])])
    rr = combine_rmse([r["rot_rmse_deg"] for r in rows if np.isfinite(r["rot_rmse_deg"])],
                      [r["evaluated_m"] for r in rows if np.isfinite(r["rot_rmse_deg"])])
    fails = int(sum(r["failures"] for r in rows))
    dist = float(sum(r["distance_m"] for r in rows))
    return {"delta_m": float(delta_m), "trans_err_pct": 100.0 * t / delta_m,
            "rot_err_deg_per_m": rr / delta_m, "failures": fails, "distance_m": dist,
            "mdbf_m": dist / max(fails, 1), "evaluated_m": float(sum(L))}


def aggregate_table(per: pd.DataFrame, delta_m: float) -> pd.DataFrame:
    """One :func:`aggregate` row per (method, dataset) of the per-trajectory table, in the
    order they first appear."""
    rows = [{"method": method, "dataset": dataset,
             **aggregate(g.to_dict("records"), delta_m)}
            for (method, dataset), g in per.groupby(["method", "dataset"], sort=False)]
    return pd.DataFrame(rows)[AGGREGATE_COLUMNS]


def subtrajectory_poses(subtrajectories: list, ref_poses: np.ndarray,
                        times: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(estimated poses, reference poses, timestamps) of each saved sub-trajectory of a run
    (``SubTrajectory``: its frames and poses): what :func:`trajectory_metrics` takes."""
    out = []
    for st in subtrajectories:
        fr = np.array(st.frames)
        out.append((np.stack(st.poses), ref_poses[fr], times[fr]))
    return out


def never_tracked(metrics: dict[str, float]) -> dict[str, float]:
    """A run that never initialised a map (black or blank images, no stereo matches) has
    no failures to count and no distance between them: both undefined (NaN), not 0, so
    no table reads it as a perfect run."""
    return {**metrics, "failures": float("nan"), "distance_m": float("nan")}


def frames_tracked(logs: list) -> int:
    """Frames a run initialised a map on or tracked (``FrameLog.event``)."""
    return sum(fl.event in ("init", "tracked") for fl in logs)


def write_tum(path: Path, poses: np.ndarray, times: np.ndarray) -> Path:
    """A TUM trajectory file (timestamp tx ty tz qx qy qz qw) through evo's writer."""
    path.parent.mkdir(parents=True, exist_ok=True)
    file_interface.write_tum_trajectory_file(str(path), _traj(poses, times))
    return path
