"""The simplest peer of our stereo SLAM: frame-to-frame stereo visual odometry.

ORB features of the previous left image are matched into its right image along the
rectified rows and triangulated; the current left image's ORB features are matched to
them and the pose comes from PnP + RANSAC (OpenCV). No map, no keyframes, no bundle
adjustment: what any tracker should at least match. Written here on purpose rather than
taken from a library: it is the yardstick, so it stays this small.

Usage:
  .venv/bin/python bench/stereo_vo_peer.py <session folder> [<session folder> ...]
      [--delta 10] [--loader sim|kitti]
A session folder is the simulator's layout (docs/FORMAT.md) or, with ``--loader kitti``,
``<root>/<sequence>`` of KITTI odometry (image_0/1 or image_2/3, calib.txt, poses). Prints
per session, for the peer and for our tracker (ORB-SLAM mode, the config's default
settings): RPE translation % over --delta m, end-point drift % of the distance, failures.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np

from ipr_exp.data.sequence import Sequence
from ipr_exp.evaluation import slam_metrics


def _gray(img: np.ndarray) -> np.ndarray:
    return img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)


class StereoVO:
    """Frame-to-frame stereo VO (see the module docstring)."""

    def __init__(self, K: np.ndarray, baseline_m: float, n_features: int = 2000) -> None:
        self.K, self.b = K, baseline_m
        self.orb = cv2.ORB_create(n_features)
        self.bf = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True)
        self.prev: tuple[np.ndarray, np.ndarray] | None = None  # (points 3D, descriptors)
        self.T_wc = np.eye(4)
        self.failures = 0

    def _stereo(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        kl, dl = self.orb.detectAndCompute(left, None)
        kr, dr = self.orb.detectAndCompute(right, None)
        if dl is None or dr is None:
            return np.zeros((0, 3)), np.zeros((0, 32), np.uint8)
        pts, desc = [], []
        for m in self.bf.match(dl, dr):
            (ul, vl), (ur, vr) = kl[m.queryIdx].pt, kr[m.trainIdx].pt
            d = ul - ur
            if abs(vl - vr) > 1.5 or d < 0.5:
                continue
            z = self.K[0, 0] * self.b / d
            pts.append([(ul - self.K[0, 2]) * z / self.K[0, 0],
                        (vl - self.K[1, 2]) * z / self.K[1, 1], z])
            desc.append(dl[m.queryIdx])
        return np.array(pts).reshape(-1, 3), np.array(desc, np.uint8).reshape(-1, 32)

    def step(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        """The current camera-to-world pose (the previous one kept on failure)."""
        left, right = _gray(left), _gray(right)
        if self.prev is not None and len(self.prev[0]) >= 6:
            kc, dc = self.orb.detectAndCompute(left, None)
            ok = False
            if dc is not None:
                matches = self.bf.match(self.prev[1], dc)
                if len(matches) >= 6:
                    obj = self.prev[0][[m.queryIdx for m in matches]]
                    img = np.array([kc[m.trainIdx].pt for m in matches])
                    ok, rvec, tvec, inl = cv2.solvePnPRansac(
                        obj, img, self.K, None, reprojectionError=2.0, confidence=0.999,
                        iterationsCount=200, flags=cv2.SOLVEPNP_ITERATIVE)
                    ok = bool(ok) and inl is not None and len(inl) >= 6
            if ok:
                T_cp = np.eye(4)  # previous camera -> current camera
                T_cp[:3, :3] = cv2.Rodrigues(rvec)[0]
                T_cp[:3, 3] = tvec.ravel()
                self.T_wc = self.T_wc @ np.linalg.inv(T_cp)
            else:
                self.failures += 1
        self.prev = self._stereo(left, right)
        return self.T_wc.copy()


def _load(path: Path, loader: str) -> Sequence:
    if loader == "kitti":
        from ipr_exp.data.kitti import load_kitti_odometry

        return load_kitti_odometry(path.parent, path.name)
    from ipr_exp.data.sim_format import load_sequence

    return load_sequence(path)


def _scores(est: np.ndarray, seq: Sequence, delta: float) -> tuple[float, float]:
    ref = seq.poses
    m = slam_metrics.rpe(ref[0] @ np.linalg.inv(est[0]) @ est, ref, seq.times, delta)
    dist = slam_metrics.path_length(ref)
    aligned = ref[0] @ np.linalg.inv(est[0]) @ est[-1]
    drift = 100 * np.linalg.norm(aligned[:3, 3] - ref[-1][:3, 3]) / max(dist, 1e-9)
    return (100 * m.trans_rmse_m / delta if m is not None else float("nan")), float(drift)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("sessions", nargs="+", type=Path)
    ap.add_argument("--delta", type=float, default=10.0)
    ap.add_argument("--loader", choices=("sim", "kitti"), default="sim")
    ap.add_argument("--min-features", type=int, default=1000)
    args = ap.parse_args()
    from ipr_exp.perception.vslam import SlamSettings, StereoSlam

    print("| session | distance_m | method | rpe_trans_pct | end_drift_pct | failures | fps |")
    print("|:--|--:|:--|--:|--:|--:|--:|")
    for path in args.sessions:
        seq = _load(path, args.loader)
        dist = slam_metrics.path_length(seq.poses)
        vo = StereoVO(seq.calib.K, seq.calib.baseline_m)
        t0 = time.perf_counter()
        est = np.stack([vo.step(seq[i].left, seq[i].right) for i in range(len(seq))])
        fps = len(seq) / (time.perf_counter() - t0)
        rpe, drift = _scores(est, seq, args.delta)
        print(f"| {path.name} | {dist:.0f} | stereo VO peer | {rpe:.2f} | {drift:.2f} | "
              f"{vo.failures} | {fps:.1f} |")
        slam = StereoSlam(SlamSettings(min_features=args.min_features), seq.calib)
        t0 = time.perf_counter()
        for i in range(len(seq)):
            fr = seq[i]
            slam.process(fr.index, fr.timestamp, fr.left, fr.right)
        slam.finish()
        fps = len(seq) / (time.perf_counter() - t0)
        subs = slam_metrics.subtrajectory_poses(slam.subtrajectories, seq.poses, seq.times)
        m = slam_metrics.trajectory_metrics(subs, len(slam.failures), args.delta)
        longest = max(subs, key=lambda s: len(s[0]), default=None)
        drift = float("nan")
        if longest is not None and len(longest[0]) == len(seq):
            drift = _scores(longest[0], seq, args.delta)[1]
        print(f"| {path.name} | {dist:.0f} | our tracker (ORB-SLAM mode) | "
              f"{m['trans_err_pct']:.2f} | {drift:.2f} | {len(slam.failures)} | {fps:.1f} |")


if __name__ == "__main__":
    main()
