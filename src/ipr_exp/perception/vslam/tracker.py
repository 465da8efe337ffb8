"""Stereo ORB-SLAM-style tracking: constant-velocity projection search (widened when it
finds too few matches), a PnP-RANSAC fallback on descriptor matches against the local map,
motion-only BA, keyframes with local BA, and reset on tracking loss.

There is no loop closure and no relocalisation after a loss: a tracking loss is recorded as
an event (a failure when the lost map was established) and a new map is initialised on the
next frame with enough stereo points, which is how the paper counts failures. The same code
runs ORB-SLAM (no cost map) and IV-SLAM (a cost-map function giving each feature its own
Huber threshold).
"""

from __future__ import annotations

import logging
from itertools import chain

import cv2
import numpy as np
from scipy.spatial import cKDTree

from ipr_exp.contracts.distributions import HuberReprojection
from ipr_exp.data.calib import StereoCalib
from ipr_exp.perception.vslam import backend
from ipr_exp.perception.vslam.costs import (
    CostFn,
    EdgeOracle,
    costs_at,
    information_weight,
)
from ipr_exp.perception.vslam.frontend import (
    TH_HIGH,
    OrbFrontend,
    StereoFeatures,
    best_per_row,
    best_two_per_row,
    hamming_pairs,
    unique_targets,
)
from ipr_exp.perception.vslam.map import KeyFrame, Map
from ipr_exp.perception.vslam.records import FrameLog, SubTrajectory
from ipr_exp.perception.vslam.settings import SlamSettings

log = logging.getLogger(__name__)





#: ORB-SLAM2's TrackWithMotionModel: with fewer than this x ``min_matches`` matches the
#: projection search is repeated at this x the radius
WIDEN_SEARCH = 2
#: the PnP path is tried too when the best pose has fewer inliers than this x ``min_tracked``
RECHECK_TRACKED = 2
#: fewest matches RANSAC PnP (AP3P: 4 per hypothesis) is given, and its confidence
MIN_PNP_MATCHES = 6
PNP_CONFIDENCE = 0.99
















class StereoSlam:
    """Stereo visual SLAM on one sequence; call :meth:`process` frame by frame."""

    def __init__(self, settings: SlamSettings, calib: StereoCalib,
                 cost_fn: CostFn | None = None, edge_oracle: EdgeOracle | None = None) -> None:
        self.settings = settings
        self.s = settings
        self.calib = calib
        self.cost_fn = cost_fn
        #: overrides the cost of every matched edge (``introspection.pose_oracle``)
        self.edge_oracle = edge_oracle
        self._index = -1  # the frame being tracked
        self._last_index = -1  # the frame whose pose T_last is
        self.frontend: OrbFrontend | None = None
        self.K = backend.calibration(calib.fx, calib.fy, calib.cx, calib.cy, calib.baseline_m)
        self.sigmas = settings.scale_factor ** np.arange(settings.n_levels)
        self.K_cv = np.asarray(calib.K, np.float64)
        self.map = Map(0)
        self.n_maps = 0
        self.state = "uninitialised"
        self.failures: list[int] = []
        self.losses: list[int] = []
        self.logs: list[FrameLog] = []
        self.subtrajectories: list[SubTrajectory] = []
        self._current: SubTrajectory | None = None
        self.T_last: np.ndarray = np.eye(4)
        self.T_prev: np.ndarray | None = None
        self.ref_kf: KeyFrame | None = None
        self.last_kf_frame = -1
        self.ref_tracked = 0
        self.last_inliers = 0
        self.last_costmap: np.ndarray | None = None
        self._hw: tuple[int, int] = (0, 0)
        self._kf_logs: dict[int, FrameLog] = {}
        self._info: np.ndarray | None = None  # the current frame's information weights
        self._cost: np.ndarray | None = None  # and its features' costs
        self._huber: np.ndarray | None = None  # and Huber thresholds
        self._pixel_cost: np.ndarray | None = None  # the cost map's, before any memory

    # ------------------------------------------------------------------------------ helpers

    @property
    def _intr(self) -> tuple[float, float, float, float, float]:
        c = self.calib
        return c.fx, c.fy, c.cx, c.cy, c.baseline_m

    def _feature_cost(self, feats: StereoFeatures, costmap: np.ndarray | None) -> np.ndarray:
        if costmap is None or len(feats) == 0:
            return np.zeros(len(feats))
        return costs_at(costmap, feats.uv)

    def _obs(self, feats: StereoFeatures, idx: np.ndarray) -> np.ndarray:
        return np.stack([feats.uv[idx, 0], feats.u_right[idx], feats.uv[idx, 1]], axis=1)

    # --------------------------------------------------------------------------- main entry

    def process(self, index: int, timestamp: float, left: np.ndarray,
                right: np.ndarray) -> FrameLog:
        """Track one stereo frame; returns (and keeps) its log."""
        if self.frontend is None or left.shape[:2] != self._hw:
            self._size_for(left.shape[1])
        self._hw = left.shape[:2]
        costmap = None
        if self.cost_fn is not None:
            frame_cost = getattr(self.cost_fn, "frame_cost", None)
            stereo = getattr(self.cost_fn, "views", "left") == "stereo"
            costmap = np.asarray(
                frame_cost(index, left) if frame_cost is not None
                else self.cost_fn(left, right) if stereo else self.cost_fn(left), np.float32)
            self.last_costmap = costmap
        feats = self.frontend.extract(left, right, costmap)
        cost = np.asarray(self._feature_cost(feats, costmap), np.float64)
        # the predicted error distribution of each feature sets its Huber threshold; without
        # a cost map every cost is 0, which gives ORB-SLAM's theta_max
        huber = HuberReprojection.from_cost(cost, self.s.theta_max).threshold
        self._info = information_weight(cost) if self.s.cost_information else None
        self._index, self._cost, self._huber = index, cost, huber
        # only the point memory reads the cost map's own costs after they are overwritten
        self._pixel_cost = cost.copy() if self.s.cost_memory == "point_mean" else cost
        if self.state != "tracking":
            entry = self._initialise(index, timestamp, feats, huber, cost)
        else:
            entry = self._track(index, timestamp, feats, cost, huber)
        entry.n_features = len(feats)
        self.logs.append(entry)
        if entry.keyframe:
            self._kf_logs[entry.index] = entry
        return entry

    def _size_for(self, width: int) -> None:
        """Scale the settings to the image width and build the front end for it."""
        self.s = self.settings.for_width(width)
        self.frontend = OrbFrontend(self.s.frontend())
        self.frontend.set_stereo(self.calib.fx, self.calib.baseline_m)

    def finish(self) -> list[SubTrajectory]:
        """Close the current sub-trajectory at the end of the sequence."""
        self._close_subtrajectory()
        return self.subtrajectories

    # ----------------------------------------------------------------------- initialisation

    def _initialise(self, index: int, ts: float, feats: StereoFeatures,
                    huber: np.ndarray, cost: np.ndarray) -> FrameLog:
        stereo = np.flatnonzero(feats.has_stereo)
        if len(stereo) < self.s.min_init_points:
            return FrameLog(index, ts, "skipped", self.n_maps, None)
        self.map = Map(self.n_maps)
        T = self.T_last.copy()
        kf = self.map.new_keyframe(index, T, feats, huber, self._info)
        pc = backend.triangulate_stereo(feats.uv[stereo], feats.u_right[stereo], *self._intr)
        pw = pc @ T[:3, :3].T + T[:3, 3]
        for f, p in zip(stereo, pw, strict=True):
            self.map.new_point(kf, int(f), p)
        self.ref_kf = kf
        self.ref_tracked = len(stereo)
        self.last_inliers = 0
        self.last_kf_frame = index
        self.T_prev = None
        self.T_last = T
        self._last_index = index
        self.state = "tracking"
        self._current = SubTrajectory(self.map.map_id, [index], [T.copy()], 1)
        return FrameLog(index, ts, "init", self.map.map_id, T.copy(), keyframe=True,
                        uv=feats.uv[stereo], chi2=np.zeros(len(stereo)),
                        inlier=np.ones(len(stereo), bool), n_seen=np.ones(len(stereo), int),
                        cost=np.asarray(cost, float)[stereo].copy(),
                        point_ids=kf.point_ids[stereo].copy())

    def _close_subtrajectory(self) -> None:
        # keyframe logs get the poses local BA refined (the labeler's frame gate uses them)
        for kf in self.map.keyframes.values():
            entry = self._kf_logs.get(kf.frame_index)
            if entry is not None and entry.map_id == self.map.map_id:
                entry.T_wc = kf.T_wc.copy()
        self._kf_logs.clear()
        cur = self._current
        if cur is not None:
            cur.n_keyframes = len(self.map.keyframes)
            if cur.n_keyframes > self.s.failure_keyframes and len(cur.frames) >= 2:
                self.subtrajectories.append(cur)
        self._current = None

    def _lose_track(self, index: int, ts: float) -> FrameLog:
        """Tracking loss: record it, save the sub-trajectory, reset the map.

        Every loss is in ``losses``; it counts as a *failure* when the lost map was
        established (more than ``failure_keyframes`` keyframes, as IV-SLAM counts them, so
        its sub-trajectory is saved): a run of failed re-initialisations is one failure.
        """
        self.losses.append(index)
        n_saved = len(self.subtrajectories)
        self._close_subtrajectory()
        if len(self.subtrajectories) > n_saved:
            self.failures.append(index)
        log.info("tracking lost at frame %d (map %d)", index, self.map.map_id)
        self.n_maps += 1
        self.state = "lost"
        if self.T_prev is not None:  # continue the new map from the predicted pose
            self.T_last = self.T_last @ (np.linalg.inv(self.T_prev) @ self.T_last)
        self.T_prev = None
        return FrameLog(index, ts, "lost", self.map.map_id, None)

    # ----------------------------------------------------------------------------- matching

    def search_by_projection(self, T_wc: np.ndarray, point_ids: np.ndarray,
                             feats: StereoFeatures, radius: float,
                             taken: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Match map points to features near their projection (vectorised over all pairs).

        Returns (feature index, point id) of new matches and the ids of points that
        projected inside the image (for the visible counters).
        """
        if len(point_ids) == 0 or len(feats) == 0:
            return np.zeros(0, int), np.zeros(0, int), np.zeros(0, int)
        pos, desc, oct_ref, dist_ref = self.map.arrays(point_ids)
        proj, z = backend.project_stereo(T_wc, pos, *self._intr)
        h, w = self._hw
        inside = (z > 0) & (proj[:, 0] >= 0) & (proj[:, 0] < w) & (proj[:, 2] >= 0) & \
            (proj[:, 2] < h)
        dist = np.linalg.norm(pos - T_wc[:3, 3], axis=1)
        pred_oct = np.clip(np.rint(oct_ref + np.log(np.maximum(dist_ref, 1e-6) /
                                                    np.maximum(dist, 1e-6))
                                   / np.log(self.s.scale_factor)), 0, self.s.n_levels - 1)
        vis = np.flatnonzero(inside)
        if len(vis) == 0:
            return np.zeros(0, int), np.zeros(0, int), np.zeros(0, int)
        p = proj[vis]
        po = pred_oct[vis].astype(int)
        r = radius * self.sigmas[po]
        rows, fidx = self._candidates(feats, p[:, [0, 2]], r)
        keep = (np.abs(po[rows] - feats.octave[fidx]) <= 1) & ~taken[fidx]
        has_r = feats.has_stereo[fidx]
        keep &= ~has_r | (np.abs(p[rows, 1] - np.where(has_r, feats.u_right[fidx], 0.0))
                          <= r[rows])
        rows, fidx = rows[keep], fidx[keep]
        if len(rows) == 0:
            return np.zeros(0, int), np.zeros(0, int), point_ids[vis]
        d = hamming_pairs(desc[vis], feats.desc, rows, fidx)
        rows, fidx, d = best_per_row(rows, fidx, d)
        good = d <= TH_HIGH
        rows, fidx, d = unique_targets(rows[good], fidx[good], d[good])
        return fidx, point_ids[vis[rows]], point_ids[vis]

    def _candidates(self, feats: StereoFeatures, uv: np.ndarray,
                    radius: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """All (row of ``uv``, feature index) pairs within ``radius`` of each other."""
        hits = self._tree(feats).query_ball_point(uv, radius, return_sorted=False)
        counts = np.fromiter(map(len, hits), int, len(hits))
        rows = np.repeat(np.arange(len(uv)), counts)
        return rows, np.fromiter(chain.from_iterable(hits), int, int(counts.sum()))

    def _tree(self, feats: StereoFeatures) -> cKDTree:
        if getattr(self, "_tree_for", None) is not feats:
            self._tree_cache = cKDTree(feats.uv)
            self._tree_for = feats
        return self._tree_cache

    def search_by_descriptor(self, T_wc: np.ndarray, point_ids: np.ndarray,
                             feats: StereoFeatures) -> tuple[np.ndarray, np.ndarray]:
        """Match map points to features within ``pnp_window_px`` of their projection by
        descriptor alone (best match, ratio test against the second best): the wide search
        that does not trust the motion prior (ORB-SLAM2's reference-keyframe / relocalisation
        matching, with a window in place of its bag of words)."""
        if len(point_ids) == 0 or len(feats) < 2:
            return np.zeros(0, int), np.zeros(0, int)
        pos, desc, _, _ = self.map.arrays(point_ids)
        proj, z = backend.project_stereo(T_wc, pos, *self._intr)
        h, w = self._hw
        m = self.s.pnp_window_px
        vis = np.flatnonzero((z > 0) & (proj[:, 0] > -m) & (proj[:, 0] < w + m) &
                             (proj[:, 2] > -m) & (proj[:, 2] < h + m))
        if len(vis) == 0:
            return np.zeros(0, int), np.zeros(0, int)
        rows, fidx = self._candidates(feats, proj[vis][:, [0, 2]], m)
        if len(rows) == 0:
            return np.zeros(0, int), np.zeros(0, int)
        d = hamming_pairs(desc[vis], feats.desc, rows, fidx)
        rows, fidx, d, d2 = best_two_per_row(rows, fidx, d)
        good = (d <= TH_HIGH) & (d < self.s.pnp_ratio * d2)
        r, f, _ = unique_targets(rows[good], fidx[good], d[good])
        return f, point_ids[vis[r]]

    def _pnp_pose(self, feats: StereoFeatures, fidx: np.ndarray,
                  pids: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Camera pose from 2D-3D matches by RANSAC PnP (OpenCV), or None if too few agree."""
        if len(fidx) < max(self.s.min_matches, MIN_PNP_MATCHES):
            return None
        pos, _, _, _ = self.map.arrays(pids)
        ok, rvec, tvec, inl = cv2.solvePnPRansac(
            pos.astype(np.float64), feats.uv[fidx].astype(np.float64), self.K_cv, None,
            iterationsCount=int(self.s.pnp_iterations),
            reprojectionError=float(self.s.pnp_reprojection_px), confidence=PNP_CONFIDENCE,
            flags=cv2.SOLVEPNP_AP3P)
        if not ok or inl is None or len(inl) < self.s.min_matches:
            return None
        T_cw = np.eye(4)
        T_cw[:3, :3] = cv2.Rodrigues(rvec)[0]
        T_cw[:3, 3] = tvec.ravel()
        return np.linalg.inv(T_cw), inl.ravel()

    def _pose_optimisation(self, T0: np.ndarray, feats: StereoFeatures, fidx: np.ndarray,
                           pids: np.ndarray, huber: np.ndarray) -> backend.MotionOnlyResult:
        # Only features with a stereo match make stereo edges (no monocular edges here).
        st = feats.has_stereo[fidx]
        fidx, pids = fidx[st], pids[st]
        pos, _, _, _ = self.map.arrays(pids)
        if self.edge_oracle is not None:
            self._oracle_costs(feats, fidx, pos)
        elif self.s.cost_memory == "point_mean" and self.cost_fn is not None:
            self._point_costs(fidx, pids)
        res = backend.motion_only_ba(
            T0, pos, self._obs(feats, fidx), self.sigmas[feats.octave[fidx]], huber[fidx],
            self.K, rounds=self.s.ba_rounds, iterations=self.s.ba_iterations,
            robust_rounds=self.s.robust_rounds, solver=self.s.motion_only_solver,
            info=None if self._info is None else self._info[fidx])
        res.fidx, res.pids = fidx, pids
        return res

    def _point_costs(self, fidx: np.ndarray, pids: np.ndarray) -> None:
        """``cost_memory="point_mean"``: each matched feature's cost becomes its map point's
        running mean of the cost map's costs at its observations, this frame's included,
        written in place like the edge oracle's (pose optimisation, log, keyframe)."""
        assert self._pixel_cost is not None
        c = np.array([self.map.points[int(p)].remember_cost(self._index, float(x))
                      for p, x in zip(pids, self._pixel_cost[fidx], strict=True)])
        self._write_costs(fidx, c)

    def _write_costs(self, fidx: np.ndarray, c: np.ndarray) -> None:
        assert self._cost is not None and self._huber is not None
        self._cost[fidx] = c
        self._huber[fidx] = HuberReprojection.from_cost(c, self.s.theta_max).threshold
        if self._info is not None:
            self._info[fidx] = information_weight(c)

    def _oracle_costs(self, feats: StereoFeatures, fidx: np.ndarray, pos: np.ndarray) -> None:
        """The edge oracle's cost of each matched feature, written into the frame's cost,
        Huber and information arrays in place: this pose optimisation, the frame's log and
        the keyframe (local BA) then read it as they read a cost map's."""
        c = self.edge_oracle.edge_costs(  # type: ignore[union-attr]
            self._index, self._last_index, self.T_last, pos, self._obs(feats, fidx),
            self.sigmas[feats.octave[fidx]], self._intr)
        self._write_costs(fidx, c)

    # ----------------------------------------------------------------------------- tracking

    def _predict(self) -> np.ndarray:
        """Constant-velocity prediction (the last pose right after initialisation)."""
        if self.T_prev is None:
            return self.T_last
        return self.T_last @ (np.linalg.inv(self.T_prev) @ self.T_last)

    def _track_motion_model(self, T_pred: np.ndarray, feats: StereoFeatures,
                            local_pts: np.ndarray, huber: np.ndarray,
                            visible: set[int]) -> backend.MotionOnlyResult | None:
        """Projection search around the prediction, with twice the radius when it finds too
        few matches (ORB-SLAM2's TrackWithMotionModel), then motion-only BA."""
        taken = np.zeros(len(feats), bool)
        r = self.s.search_radius_px
        fidx, pids, vis = self.search_by_projection(T_pred, local_pts, feats, r, taken)
        if len(fidx) < WIDEN_SEARCH * self.s.min_matches:
            fidx, pids, vis = self.search_by_projection(T_pred, local_pts, feats,
                                                        WIDEN_SEARCH * r, taken)
        visible.update(int(p) for p in vis)
        if len(fidx) < self.s.min_matches:
            return None
        res = self._pose_optimisation(T_pred, feats, fidx, pids, huber)
        return res if int(res.inliers.sum()) >= self.s.min_matches else None

    def _track_pnp(self, feats: StereoFeatures, local_pts: np.ndarray,
                   huber: np.ndarray) -> backend.MotionOnlyResult | None:
        """The fallback that does not trust the motion prior: descriptor matches against the
        local map, RANSAC PnP for the pose, then motion-only BA on PnP's inliers."""
        fidx, pids = self.search_by_descriptor(self.T_last, local_pts, feats)
        found = self._pnp_pose(feats, fidx, pids)
        if found is None:
            return None
        T0, inl = found
        res = self._pose_optimisation(T0, feats, fidx[inl], pids[inl], huber)
        return res if int(res.inliers.sum()) >= self.s.min_matches else None

    def _track_local_map(self, res: backend.MotionOnlyResult, feats: StereoFeatures,
                         local_pts: np.ndarray, huber: np.ndarray, visible: set[int],
                         radius: float | None = None) -> backend.MotionOnlyResult:
        """Search the rest of the local map from the optimised pose and optimise again
        (with a wider ``radius`` after the PnP fallback, as ORB-SLAM2 widens it after a
        relocalisation)."""
        fidx, pids = res.fidx[res.inliers], res.pids[res.inliers]
        taken = np.zeros(len(feats), bool)
        taken[fidx] = True
        rest = np.setdiff1d(local_pts, pids)
        f2, p2, vis2 = self.search_by_projection(
            res.T_wc, rest, feats, radius or self.s.local_search_radius_px, taken)
        visible.update(int(p) for p in vis2)
        return self._pose_optimisation(res.T_wc, feats, np.concatenate([fidx, f2]),
                                       np.concatenate([pids, p2]), huber)

    def _track(self, index: int, ts: float, feats: StereoFeatures, cost: np.ndarray,
               huber: np.ndarray) -> FrameLog:
        if len(feats) == 0:
            return self._lose_track(index, ts)
        local_kfs = self._local_keyframes()
        local_pts = self.map.points_of(local_kfs)[-self.s.max_local_points:]
        best: backend.MotionOnlyResult | None = None
        best_vis: set[int] = set()
        vis: set[int] = set()
        first = self._track_motion_model(self._predict(), feats, local_pts, huber, vis)
        if first is not None:
            best, best_vis = self._track_local_map(first, feats, local_pts, huber, vis), vis
        # A weak result (few inliers, or far fewer than the last frame) may be a motion
        # prior gone wrong (e.g. far points fitting a stopped camera): try the PnP path too
        # and keep whichever explains more features.
        n_best = 0 if best is None else int(best.inliers.sum())
        if n_best < max(RECHECK_TRACKED * self.s.min_tracked,
                        self.s.recheck_ratio * self.last_inliers):
            vis2: set[int] = set()
            alt = self._track_pnp(feats, local_pts, huber)
            if alt is not None:
                alt = self._track_local_map(alt, feats, local_pts, huber, vis2,
                                            self.s.search_radius_px)
                if int(alt.inliers.sum()) > n_best:
                    best, best_vis = alt, vis2
        if best is None:
            return self._lose_track(index, ts)
        res = best
        n_in = int(res.inliers.sum())
        for pid in best_vis:
            if pid in self.map.points:
                self.map.points[pid].n_visible += 1
        if n_in < self.s.min_tracked:
            return self._lose_track(index, ts)
        self.last_inliers = n_in
        fin, pin = res.fidx, res.pids
        for pid in pin[res.inliers]:
            self.map.points[int(pid)].n_found += 1
        n_seen = np.array([self.map.points[int(p)].n_found for p in pin], int)
        entry = FrameLog(index, ts, "tracked", self.map.map_id, res.T_wc.copy(),
                         uv=feats.uv[fin].copy(), chi2=res.chi2.copy(),
                         inlier=res.inliers.copy(), n_seen=n_seen, cost=cost[fin].copy(),
                         point_ids=pin.copy())
        self.T_prev, self.T_last = self.T_last, res.T_wc.copy()
        self._last_index = index
        if self._need_keyframe(index, feats, fin[res.inliers], n_in):
            self._insert_keyframe(index, feats, huber, fin[res.inliers], pin[res.inliers])
            entry.keyframe = True
            entry.T_wc = self.T_last.copy()
        assert self._current is not None
        self._current.frames.append(index)
        self._current.poses.append(self.T_last.copy())
        return entry

    def _local_keyframes(self) -> list[int]:
        assert self.ref_kf is not None
        return [self.ref_kf.id] + self.map.covisible(self.ref_kf.id, self.s.local_ba_keyframes)

    def _need_keyframe(self, index: int, feats: StereoFeatures, tracked_f: np.ndarray,
                       n_in: int) -> bool:
        """ORB-SLAM2's stereo rule: too few tracked points relative to the reference
        keyframe, or too few close tracked points while many new close ones could be
        added; or a maximum number of frames since the last keyframe."""
        if index - self.last_kf_frame >= self.s.kf_max_frames:
            return n_in > self.s.kf_min_tracked
        close = feats.has_stereo & (feats.depth < self.s.close_depth_baselines *
                                    self.calib.baseline_m)
        tracked = np.zeros(len(feats), bool)
        tracked[tracked_f] = True
        n = self.s.n_features
        need_close = (np.sum(close & tracked) < self.s.kf_close_tracked_frac * n and
                      np.sum(close & ~tracked) > self.s.kf_close_new_frac * n)
        return ((n_in < self.s.kf_ref_ratio * self.ref_tracked or need_close)
                and n_in > self.s.kf_min_tracked)

    def _insert_keyframe(self, index: int, feats: StereoFeatures, huber: np.ndarray,
                         tracked_f: np.ndarray, tracked_p: np.ndarray) -> None:
        kf = self.map.new_keyframe(index, self.T_last, feats, huber, self._info)
        for f, p in zip(tracked_f, tracked_p, strict=True):
            if int(p) in self.map.points and kf.id not in self.map.points[int(p)].obs:
                self.map.add_observation(kf, int(f), int(p))
        free = np.flatnonzero(feats.has_stereo & (kf.point_ids < 0))
        free = free[np.argsort(feats.depth[free])][: self.s.max_new_points]
        if len(free):
            pc = backend.triangulate_stereo(feats.uv[free], feats.u_right[free], *self._intr)
            pw = pc @ self.T_last[:3, :3].T + self.T_last[:3, 3]
            for f, p in zip(free, pw, strict=True):
                self.map.new_point(kf, int(f), p)
        self.ref_kf = kf
        self.last_kf_frame = index
        self.map.cull_points(kf.id)
        self._local_ba(kf)
        self.T_last = self.map.keyframes[kf.id].T_wc.copy()
        self.ref_tracked = self._ref_matches(kf)

    def _ref_matches(self, kf: KeyFrame) -> int:
        """Points of the reference keyframe seen by >= 2 keyframes (all if it is the only one)."""
        pids = [int(p) for p in kf.point_ids if p >= 0 and int(p) in self.map.points]
        if len(self.map.keyframes) <= 1:
            return len(pids)
        return sum(len(self.map.points[p].obs) >= 2 for p in pids)

    def _local_ba(self, kf: KeyFrame) -> None:
        """Local BA over the new keyframe and its covisible ones, others observing fixed."""
        local = [kf.id] + self.map.covisible(kf.id, self.s.local_ba_keyframes)
        if len(local) < 2:
            return
        pts = self.map.points_of(local)
        # every (keyframe, feature, point) observation, in point order, gathered per keyframe
        trip = [(k, f, int(pid)) for pid in pts
                for k, f in self.map.points[int(pid)].obs.items()]
        if not trip:
            return
        kf_ids, fi, pt_ids = (np.array(c, int) for c in zip(*trip, strict=True))
        n = len(trip)
        obs, sig = np.empty((n, 3)), np.empty(n)
        hub, inf = np.empty(n), np.ones(n)
        for k in np.unique(kf_ids).tolist():
            sel = kf_ids == k
            o, f = self.map.keyframes[k], fi[sel]
            obs[sel] = np.stack([o.feats.uv[f, 0], o.feats.u_right[f], o.feats.uv[f, 1]], axis=1)
            sig[sel] = self.sigmas[o.feats.octave[f]]
            hub[sel] = o.huber[f]
            if o.info is not None:
                inf[sel] = o.info[f]
        ok = np.isfinite(obs[:, 1])  # stereo edges only
        if not ok.any():
            return
        kf_ids, pt_ids, obs, sig, hub, inf = (a[ok] for a in (kf_ids, pt_ids, obs, sig, hub, inf))
        fixed = set(np.unique(kf_ids).tolist()) - set(local) or {min(local)}
        problem = backend.LocalBAProblem(
            kf_poses={k: self.map.keyframes[k].T_wc for k in set(kf_ids.tolist())},
            fixed_kfs=fixed, points={int(p): self.map.points[int(p)].pos for p in pts},
            kf_ids=kf_ids, point_ids=pt_ids, obs=obs, sigmas=sig, huber=hub, info=inf)
        poses, points, outlier = backend.local_ba(problem, self.K,
                                                  tuple(self.s.local_ba_iterations))
        for k, T in poses.items():
            if k not in fixed:
                self.map.keyframes[k].T_wc = T
        for p, x in points.items():
            if p in self.map.points:
                self.map.points[p].pos = x
        for e in np.flatnonzero(outlier):
            self.map.erase_observation(int(problem.kf_ids[e]), int(problem.point_ids[e]))


def run_sequence(slam: StereoSlam, frames: object) -> StereoSlam:
    """Run SLAM over an iterable of frames (``ipr_exp.data.Frame``) and close it."""
    for fr in frames:  # type: ignore[attr-defined]
        slam.process(fr.index, fr.timestamp, fr.left, fr.right)
    slam.finish()
    return slam
