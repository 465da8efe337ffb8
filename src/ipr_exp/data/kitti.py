"""Loader for real KITTI odometry sequences (``sequences/NN`` and ``poses/NN.txt``)."""

from __future__ import annotations

from pathlib import Path

from ipr_exp.data.calib import read_calib
from ipr_exp.data.errors import DataError
from ipr_exp.data.frame_folders import check_frame_counts, frame_files
from ipr_exp.data.io import read_poses, read_times
from ipr_exp.data.sequence import Sequence


def load_kitti_odometry(root: Path, sequence: str) -> Sequence:
    """Load a real KITTI odometry sequence from ``root/sequences/NN`` (+ ``root/poses/NN.txt``).

    Colour images (image_2/3, calib P2/P3) are used when present, else the grey pair
    (image_0/1, P0/P1) replicated to 3 channels. Poses are optional (test sequences have
    none) and are kept exactly as KITTI gives them: T_world_cam0 in the camera-0 frame,
    even for the colour pair (cam2 is a ~6 cm x-offset of cam0 with the same orientation),
    as ``meta['pose_frame'] == 'camera_0'`` records.
    """
    root = Path(root)
    name = f"{int(sequence):02d}" if str(sequence).isdigit() else str(sequence)
    seq_dir = root / "sequences" / name
    if not seq_dir.is_dir():
        raise DataError(f"{name}: KITTI odometry sequence folder not found ({seq_dir})")
    if (seq_dir / "image_2").is_dir() and (seq_dir / "image_3").is_dir():
        left_key, right_key, gray = "image_2", "image_3", False
        calib = read_calib(seq_dir / "calib.txt", "P2", "P3")
    else:
        left_key, right_key, gray = "image_0", "image_1", True
        calib = read_calib(seq_dir / "calib.txt", "P0", "P1")
    folders = {left_key: seq_dir / left_key, right_key: seq_dir / right_key}
    files = {k: frame_files(f) for k, f in folders.items()}
    times = read_times(seq_dir / "times.txt")
    counts = {k: len(v) for k, v in files.items()}
    counts["times.txt"] = len(times)
    pose_path = root / "poses" / f"{name}.txt"
    poses = read_poses(pose_path) if pose_path.exists() else None
    if poses is not None:
        counts[f"poses/{name}.txt"] = len(poses)
    check_frame_counts(seq_dir, counts, left_key, folders)
    meta = {
        "source": "kitti_odometry",
        "environment": "kitti",
        "session": name,
        "cameras": [left_key, right_key],
        "pose_frame": "camera_0",
        "has_poses": poses is not None,
        "num_frames": counts[left_key],
    }
    return Sequence(
        path=seq_dir,
        name=name,
        environment="kitti",
        calib=calib,
        meta=meta,
        left_files=files[left_key],
        right_files=files[right_key],
        times=times,
        poses=poses,
        gray=gray,
    )


def load_kitti_split(root: Path, patterns: list[str], split: str) -> list[Sequence]:
    """KITTI odometry: the patterns are sequence numbers ("00", "05")."""
    return [load_kitti_odometry(root, p) for p in patterns]
