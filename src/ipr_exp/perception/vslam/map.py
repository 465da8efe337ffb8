"""The SLAM map: keyframes, map points with descriptors, covisibility and culling."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ipr_exp.perception.vslam.frontend import StereoFeatures

# ORB-SLAM2's MapPointCulling: a point created up to CULL_MAX_AGE keyframes ago is culled
# when found in under MIN_FOUND_RATIO of the frames that should see it, or, from
# CULL_OBS_AGE keyframes after its creation, when fewer than MIN_KF_OBS keyframes observe it
CULL_MAX_AGE = 3
CULL_OBS_AGE = 2
MIN_FOUND_RATIO = 0.25
MIN_KF_OBS = 2


@dataclass
class KeyFrame:
    """A keyframe: its pose, its features, the map point of each feature (-1: none) and each
    feature's Huber threshold (from the cost map at the time it was observed)."""

    id: int
    frame_index: int
    T_wc: np.ndarray
    feats: StereoFeatures
    point_ids: np.ndarray
    huber: np.ndarray
    #: each feature's information weight (1 without ``cost_information``)
    info: np.ndarray | None = None


@dataclass
class MapPoint:
    id: int
    pos: np.ndarray
    desc: np.ndarray
    octave: int
    ref_dist: float
    first_kf: int
    obs: dict[int, int] = field(default_factory=dict)  # keyframe id -> feature index
    n_visible: int = 1
    n_found: int = 1
    bad: bool = False
    #: the cost map's costs at the point's observations (``cost_memory="point_mean"``):
    #: their sum, their count, and the last frame that added one (one per frame)
    cost_sum: float = 0.0
    cost_n: int = 0
    cost_frame: int = -1

    def remember_cost(self, frame: int, cost: float) -> float:
        """Adds this frame's cost (once per frame) and returns the mean so far."""
        if frame != self.cost_frame:
            self.cost_sum += cost
            self.cost_n += 1
            self.cost_frame = frame
        return self.cost_sum / self.cost_n


class Map:
    """Keyframes and map points of one map (a new map after each tracking loss)."""

    def __init__(self, map_id: int = 0) -> None:
        self.map_id = map_id
        self.keyframes: dict[int, KeyFrame] = {}
        self.points: dict[int, MapPoint] = {}
        self._next_kf = 0
        self._next_pt = 0

    def new_keyframe(self, frame_index: int, T_wc: np.ndarray, feats: StereoFeatures,
                     huber: np.ndarray, info: np.ndarray | None = None) -> KeyFrame:
        kf = KeyFrame(self._next_kf, frame_index, np.array(T_wc, float), feats,
                      np.full(len(feats), -1, int), np.asarray(huber, float),
                      None if info is None else np.asarray(info, float))
        self.keyframes[kf.id] = kf
        self._next_kf += 1
        return kf

    def add_observation(self, kf: KeyFrame, feat: int, point_id: int) -> None:
        kf.point_ids[feat] = point_id
        self.points[point_id].obs[kf.id] = feat

    def new_point(self, kf: KeyFrame, feat: int, pos_w: np.ndarray) -> int:
        dist = float(np.linalg.norm(pos_w - kf.T_wc[:3, 3]))
        mp = MapPoint(self._next_pt, np.asarray(pos_w, float), kf.feats.desc[feat].copy(),
                      int(kf.feats.octave[feat]), dist, kf.id)
        self.points[mp.id] = mp
        self._next_pt += 1
        self.add_observation(kf, feat, mp.id)
        return mp.id

    def erase_observation(self, kf_id: int, point_id: int) -> None:
        mp = self.points.get(point_id)
        kf = self.keyframes[kf_id]
        if mp is None:
            return
        feat = mp.obs.pop(kf_id, None)
        if feat is not None:
            kf.point_ids[feat] = -1
        if not mp.obs:
            self.erase_point(point_id)

    def erase_point(self, point_id: int) -> None:
        mp = self.points.pop(point_id, None)
        if mp is None:
            return
        for kf_id, feat in mp.obs.items():
            kf = self.keyframes.get(kf_id)
            if kf is not None and kf.point_ids[feat] == point_id:
                kf.point_ids[feat] = -1

    def covisible(self, kf_id: int, n: int) -> list[int]:
        """The ``n`` keyframes sharing most map points with ``kf_id`` (covisibility graph)."""
        counts: dict[int, int] = {}
        for pid in self.keyframes[kf_id].point_ids:
            if pid < 0 or pid not in self.points:
                continue
            for other in self.points[pid].obs:
                if other != kf_id:
                    counts[other] = counts.get(other, 0) + 1
        return [k for k, _ in sorted(counts.items(), key=lambda kv: -kv[1])[:n]]

    def points_of(self, kf_ids: list[int]) -> np.ndarray:
        ids: set[int] = set()
        for k in kf_ids:
            pids = self.keyframes[k].point_ids
            ids.update(int(p) for p in pids[pids >= 0] if int(p) in self.points)
        return np.array(sorted(ids), int)

    def arrays(self, point_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                     np.ndarray]:
        """Positions, descriptors, reference octave and reference distance of ``point_ids``."""
        if len(point_ids) == 0:
            return np.zeros((0, 3)), np.zeros((0, 32), np.uint8), np.zeros(0, int), np.zeros(0)
        mps = [self.points[int(p)] for p in point_ids]
        return (np.stack([m.pos for m in mps]), np.stack([m.desc for m in mps]),
                np.array([m.octave for m in mps]), np.array([m.ref_dist for m in mps]))

    def cull_points(self, current_kf: int, min_found_ratio: float = MIN_FOUND_RATIO,
                    min_kf_obs: int = MIN_KF_OBS) -> int:
        """ORB-SLAM's MapPointCulling for recent points: found/visible < 0.25, or seen by
        fewer than ``min_kf_obs`` keyframes two keyframes after creation."""
        bad = []
        for pid, mp in self.points.items():
            age = current_kf - mp.first_kf
            if age > CULL_MAX_AGE:
                continue
            if mp.n_found / max(mp.n_visible, 1) < min_found_ratio or (
                    age >= CULL_OBS_AGE and len(mp.obs) < min_kf_obs):
                bad.append(pid)
        for pid in bad:
            self.erase_point(pid)
        return len(bad)
