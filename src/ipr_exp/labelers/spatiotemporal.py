"""Spatio-temporal labels for IV-SLAM: a feature's reprojection error against its refined map
point, kept only on frames whose SLAM pose agrees with the reference (lidar-SLAM stand-in).

Consistency constraint 2 of the paper: error = F(x_t) minus the posterior estimate made at
time t. Per feature: the chi-square of its stereo edge at the final motion-only BA round,
normalised with the chi-square quantiles of the edge's dof.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Any

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.stats import chi2 as chi2_dist

from ipr_exp.contracts.ranges import TINY, Count, Nested, NonNegative, Positive, Range, Size
from ipr_exp.labelers.base import Labeler
from ipr_exp.labelers.costmap_gp import CostmapGP, paint_sparse
from ipr_exp.labelers.gt_reprojection import point_key
from ipr_exp.perception.vslam.records import FrameLog

# The original's fixed frame and motion gates (REFERENCE.md section 3); not settings in conf.
#: 95% chi-square quantile for 6 dof: the frame gate on the relative pose error
CHI2_POSE_6DOF = 12.59
#: information of the relative pose error's rotation (rad) and translation (m) components,
#: set for KITTI's camera (``info_reference_focal_px`` scales them to another camera)
POSE_INFO_ROT = 2e3
POSE_INFO_TRANS = 2e2
#: a frame is labelled only while the reference moves at least this fast (either one)
MIN_SPEED_MPS = 0.3
MIN_ROT_DEG_S = 10.0
#: a stereo edge's residual (u_L, u_R, v): the chi-square dof of its normalisation
STEREO_EDGE_DOF = 3
#: what one label describes: each observation's own error (REFERENCE.md s3), or the mean
#: over every labelled observation of its map point (docs/IVSLAM.md: the pose error's
#: headroom lives in map points, so a point's badness is the target a cost must predict)
LABEL_SCOPES = ("observation", "point_mean")


def normalised_chi2(chi2: np.ndarray, dof: int = STEREO_EDGE_DOF) -> np.ndarray:
    """s = clamp((chi2 - q50) / (q99 - q50), 0, 1) with the chi-square quantiles of ``dof``."""
    q50, q99 = chi2_dist.ppf(0.5, dof), chi2_dist.ppf(0.99, dof)
    return np.clip((np.asarray(chi2, float) - q50) / (q99 - q50), 0.0, 1.0)


def relative_pose_error(T_a_est: np.ndarray, T_b_est: np.ndarray, T_a_ref: np.ndarray,
                        T_b_ref: np.ndarray) -> np.ndarray:
    """6-vector [axis-angle, translation] of the estimated vs reference relative pose a -> b."""
    rel_est = np.linalg.inv(T_a_est) @ T_b_est
    rel_ref = np.linalg.inv(T_a_ref) @ T_b_ref
    E = np.linalg.inv(rel_ref) @ rel_est
    return np.concatenate([Rotation.from_matrix(E[:3, :3]).as_rotvec(), E[:3, 3]])


def pose_chi2(e: np.ndarray, info_rot: float = POSE_INFO_ROT,
              info_trans: float = POSE_INFO_TRANS) -> float:
    """e^T diag(info_rot x3, info_trans x3) e."""
    w = np.array([info_rot] * 3 + [info_trans] * 3)
    return float(np.sum(w * np.asarray(e) ** 2))


@dataclass
class FrameLabel:
    """Sparse labels of one frame (pixel, normalised error) and why it was kept or gated."""

    index: int
    uv: np.ndarray
    value: np.ndarray
    gate_chi2: float
    status: str  # "labelled", "no_keyframe", "pose_gate", "motion_gate", "few_features"


class SpatioTemporalLabeler(Labeler):
    """Turns a plain SLAM run's logs plus reference poses into dense cost-map labels.

    Its error samples are per tracked frame (:class:`FrameLabel`): the frame gate needs
    the keyframe poses before it, so one logged estimate is a whole run's frame logs.
    """

    #: a session's reference trajectory (lidar-SLAM stand-in); ground truth where the
    #: dataset has no other (real KITTI / EuRoC, as in the paper)
    reference = "reference_poses"

    def supervision_of(self, logged: Any) -> Any:
        ref = getattr(logged, self.reference, None)
        return ref if ref is not None else getattr(logged, "poses", None)

    def __init__(self, min_back: Annotated[int, Range(1, at_most="max_back")] = 20,
                 max_back: Count = 35, chi2_gate: Positive = CHI2_POSE_6DOF,
                 info_rot: NonNegative = POSE_INFO_ROT, info_trans: NonNegative = POSE_INFO_TRANS,
                 min_speed_mps: NonNegative = MIN_SPEED_MPS,
                 min_rot_deg_s: NonNegative = MIN_ROT_DEG_S, min_seen: Size = 3,
                 min_features: Size = 5, dof: Count = STEREO_EDGE_DOF,
                 gp: Annotated[dict | None, Nested("ipr_exp.labelers.costmap_gp.CostmapGP")]
                 = None,
                 info_reference_focal_px: Annotated[float | None, Range(TINY)] = None,
                 sparse_radius_px: Annotated[float | None, Range(TINY)] = None,
                 label_scope: str = "observation") -> None:
        if label_scope not in LABEL_SCOPES:
            raise ValueError(f"labeler.label_scope: unknown value {label_scope!r}; one of "
                             f"{', '.join(LABEL_SCOPES)}")
        self.min_back, self.max_back = min_back, max_back
        self.chi2_gate = chi2_gate
        self.info_rot, self.info_trans = info_rot, info_trans
        self.info_reference_focal_px = info_reference_focal_px
        self.min_speed_mps, self.min_rot_deg_s = min_speed_mps, min_rot_deg_s
        self.min_seen, self.min_features, self.dof = min_seen, min_features, dof
        self.gp = CostmapGP(**(gp or {}))
        #: None: the GP densifies the labels (REFERENCE.md s3); a radius (px at the GP's
        #: reference width, scaled like it): each feature's own label in a disk instead
        self.sparse_radius_px = sparse_radius_px
        self.label_scope = label_scope

    def info_scale(self, focal_px: float | None) -> float:
        """How much to scale the gate's information for a camera of ``focal_px``.

        The original's information values were set for KITTI's camera (f ~ 718 px); a
        visual pose is about f times less precise per pixel of noise, so its information
        scales with f^2: a 208 px simulation camera gets 0.084 of it, KITTI itself 1.
        """
        if self.info_reference_focal_px is None or focal_px is None:
            return 1.0
        return float(focal_px / self.info_reference_focal_px) ** 2

    def gate(self, logs: list[FrameLog], i: int, ref_poses: np.ndarray,
             times: np.ndarray, focal_px: float | None = None) -> tuple[str, float]:
        """Chi2 gate of the relative pose to a keyframe ``min_back``-``max_back`` frames back
        (same map) against the reference, then the motion gate."""
        cur = logs[i]
        cands = [j for j in range(max(0, i - self.max_back), i - self.min_back + 1)
                 if logs[j].keyframe and logs[j].T_wc is not None
                 and logs[j].map_id == cur.map_id]
        if not cands:
            return "no_keyframe", float("nan")
        j = cands[-1]
        a, b = logs[j].index, cur.index
        e = relative_pose_error(logs[j].T_wc, cur.T_wc, ref_poses[a], ref_poses[b])
        k = self.info_scale(focal_px)
        c2 = pose_chi2(e, k * self.info_rot, k * self.info_trans)
        if c2 > self.chi2_gate:
            return "pose_gate", c2
        dt = max(float(times[b] - times[a]), 1e-9)
        rel = np.linalg.inv(ref_poses[a]) @ ref_poses[b]
        speed = np.linalg.norm(rel[:3, 3]) / dt
        rot = np.degrees(np.linalg.norm(Rotation.from_matrix(rel[:3, :3]).as_rotvec())) / dt
        if speed < self.min_speed_mps and rot < self.min_rot_deg_s:
            return "motion_gate", c2
        return "labelled", c2

    def error_samples(self, estimate: list[FrameLog], supervision: np.ndarray, *,
                      times: np.ndarray, focal_px: float | None = None) -> list[FrameLabel]:
        """Labels of every tracked frame of one SLAM run (its frame logs) against the
        reference poses, with the frames' ``times`` and the camera's ``focal_px``."""
        logs, ref_poses = estimate, supervision
        out, keys = [], []
        for i, fl in enumerate(logs):
            if fl.event != "tracked" or fl.T_wc is None:
                continue
            status, c2 = self.gate(logs, i, ref_poses, times, focal_px)
            keep = fl.n_seen >= self.min_seen
            uv, val = fl.uv[keep], normalised_chi2(fl.chi2[keep], self.dof)
            if status == "labelled" and len(uv) < self.min_features:
                status = "few_features"
            out.append(FrameLabel(fl.index, uv, val, c2, status))
            keys.append(point_key(fl.map_id, fl.point_ids[keep]) if self.label_scope
                        == "point_mean" else None)
        if self.label_scope == "point_mean":
            _point_means(out, keys)
        return out

    def costmap(self, label: FrameLabel, shape: tuple[int, int]) -> tuple[np.ndarray,
                                                                          np.ndarray]:
        if self.sparse_radius_px is None:
            return self.gp.fit_predict(label.uv, label.value, shape)
        scale = shape[1] / self.gp.reference_width
        return paint_sparse(label.uv, label.value, shape, self.sparse_radius_px * scale)


def _point_means(labels: list[FrameLabel], keys: list[np.ndarray | None]) -> None:
    """Replace each labelled observation's value by the mean over its map point's labelled
    observations (frames the gate trusts only: a gated frame's errors come from a wrong pose).
    Observations of gated frames are left as they are; they are never trained on."""
    used = [i for i, lab in enumerate(labels) if lab.status == "labelled"]
    if not used:
        return
    k = np.concatenate([keys[i] for i in used])
    v = np.concatenate([labels[i].value for i in used])
    uniq, inv = np.unique(k, return_inverse=True)
    mean = np.bincount(inv, weights=v, minlength=len(uniq)) / np.bincount(inv,
                                                                           minlength=len(uniq))
    start = 0
    for i in used:
        n = len(labels[i].value)
        labels[i].value = mean[inv[start:start + n]]
        start += n
