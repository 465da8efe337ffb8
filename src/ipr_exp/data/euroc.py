"""EuRoC MAV loader (ASL layout): ``mav0/cam0``, ``mav0/cam1`` (data.csv, sensor.yaml,
data/*.png) and ``mav0/state_groundtruth_estimate0/data.csv``.

EuRoC images are distorted and the pair is not rectified, so the loader rectifies with
OpenCV (``stereoRectify`` + ``initUndistortRectifyMap``) when a frame is read and returns
the same :class:`~ipr_exp.data.sequence.Sequence` interface as the other loaders. Poses are
T_world_rectified-left-camera: ground-truth body poses (nearest in time) composed with the
camera extrinsics ``T_BS`` and the rectifying rotation.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from ipr_exp.data.calib import StereoCalib
from ipr_exp.data.errors import DataError
from ipr_exp.data.sequence import Frame, Sequence

GT_TOLERANCE_S = 0.01


def _read_sensor(path: Path) -> dict[str, Any]:
    if not path.exists():
        raise DataError(f"{path.name}: missing camera calibration ({path})")
    text = path.read_text()
    text = "\n".join(line for line in text.splitlines() if not line.startswith("%YAML"))
    data = yaml.safe_load(text)
    try:
        T = np.array(data["T_BS"]["data"], float).reshape(4, 4)
        fu, fv, cu, cv = (float(v) for v in data["intrinsics"])
        dist = np.array(data["distortion_coefficients"], float).reshape(1, -1)
        w, h = (int(v) for v in data["resolution"])
    except (KeyError, TypeError, ValueError) as err:
        raise DataError(f"{path.name}: needs T_BS, intrinsics, distortion_coefficients and "
                        f"resolution ({err}) ({path})") from err
    K = np.array([[fu, 0, cu], [0, fv, cv], [0, 0, 1.0]])
    return {"T_BS": T, "K": K, "D": dist, "size": (w, h)}


def _read_csv(path: Path, cols: int) -> list[list[str]]:
    if not path.exists():
        raise DataError(f"{path.name}: file not found ({path})")
    rows = []
    for lineno, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip() or line.startswith("#"):
            continue
        parts = [p.strip() for p in line.split(",")]
        if len(parts) < cols:
            raise DataError(f"{path.name}: line {lineno} has {len(parts)} fields, expected "
                            f">= {cols} ({path})")
        rows.append(parts)
    return rows


def _images(cam_dir: Path) -> dict[int, Path]:
    out = {}
    for ts, name in (r[:2] for r in _read_csv(cam_dir / "data.csv", 2)):
        p = cam_dir / "data" / name
        if not p.exists():
            raise DataError(f"{name}: missing image ({p})")
        out[int(ts)] = p
    return out


class EurocSequence(Sequence):
    """A Sequence whose frames are undistorted and rectified on access."""

    maps: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]

    def __getitem__(self, i: int) -> Frame:
        fr = super().__getitem__(i)
        m1l, m2l, m1r, m2r = self.maps
        fr.left = cv2.remap(fr.left, m1l, m2l, cv2.INTER_LINEAR)
        fr.right = cv2.remap(fr.right, m1r, m2r, cv2.INTER_LINEAR)
        return fr


def load_euroc(path: Path) -> EurocSequence:
    """Load one EuRoC MAV sequence folder (the one holding ``mav0``)."""
    path = Path(path)
    mav = path / "mav0"
    if not mav.is_dir():
        raise DataError(f"{path.name}: no mav0 folder, not a EuRoC sequence ({path})")
    c0, c1 = _read_sensor(mav / "cam0" / "sensor.yaml"), _read_sensor(mav / "cam1" / "sensor.yaml")
    left, right = _images(mav / "cam0"), _images(mav / "cam1")
    stamps = sorted(set(left) & set(right))
    if not stamps:
        raise DataError(f"cam0 and cam1 share no timestamps ({mav})")
    gt = np.array([[float(v) for v in r[:8]] for r in _read_csv(
        mav / "state_groundtruth_estimate0" / "data.csv", 8)])
    t_img = np.array(stamps, float) * 1e-9
    t_gt = gt[:, 0] * 1e-9
    j = np.clip(np.searchsorted(t_gt, t_img), 1, len(t_gt) - 1)
    j = np.where(np.abs(t_gt[j - 1] - t_img) < np.abs(t_gt[j] - t_img), j - 1, j)
    keep = np.abs(t_gt[j] - t_img) <= GT_TOLERANCE_S
    if not keep.any():
        raise DataError(f"no ground-truth pose within {GT_TOLERANCE_S}s of any image ({mav})")
    stamps = [s for s, k in zip(stamps, keep, strict=True) if k]
    j, t_img = j[keep], t_img[keep]
    # stereo rectification: T_c1_c0 takes cam0 points into cam1
    T_c1_c0 = np.linalg.inv(c1["T_BS"]) @ c0["T_BS"]
    size = c0["size"]
    R1, R2, P1, P2, *_ = cv2.stereoRectify(c0["K"], c0["D"], c1["K"], c1["D"], size,
                                           T_c1_c0[:3, :3], T_c1_c0[:3, 3].reshape(3, 1), alpha=0,
                                           flags=cv2.CALIB_ZERO_DISPARITY)
    maps = (*cv2.initUndistortRectifyMap(c0["K"], c0["D"], R1, P1, size, cv2.CV_32FC1),
            *cv2.initUndistortRectifyMap(c1["K"], c1["D"], R2, P2, size, cv2.CV_32FC1))
    calib = StereoCalib(K=P1[:3, :3], baseline_m=float(-P2[0, 3] / P2[0, 0]))
    poses = np.repeat(np.eye(4)[None], len(j), axis=0)
    q = gt[j, 4:8]  # w x y z
    poses[:, :3, :3] = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()
    poses[:, :3, 3] = gt[j, 1:4]
    T_cam0_rect = np.eye(4)
    T_cam0_rect[:3, :3] = R1.T
    poses = poses @ c0["T_BS"] @ T_cam0_rect
    poses = np.linalg.inv(poses[0]) @ poses  # world = first rectified left camera
    meta = {"source": "euroc", "environment": "euroc", "session": path.name,
            "num_frames": len(stamps), "width": size[0], "height": size[1]}
    seq = EurocSequence(path=path, name=path.name, environment="euroc", calib=calib, meta=meta,
                        left_files=[left[s] for s in stamps],
                        right_files=[right[s] for s in stamps], times=t_img - t_img[0],
                        poses=poses, gray=True)
    seq.maps = maps
    return seq


def load_euroc_split(root: Path, patterns: list[str], split: str) -> list[EurocSequence]:
    """EuRoC MAV: the patterns are sequence folders (MH_01_easy), rectified on load."""
    return [load_euroc(Path(root) / p) for p in patterns]
