"""KITTI and EuRoC loaders on tiny folders in those formats, and bad input."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from ipr_exp.data import DataError, load_kitti_odometry, load_sequence, read_calib
from ipr_exp.data.euroc import load_euroc
from ipr_exp.data.street_scene import street_frames, write_street_session
from ipr_exp.perception.vslam import SlamSettings, StereoSlam

FX = 300.0
B = 0.11


def _write_kitti(root: Path, frames: list, with_p1: bool = True) -> Path:
    seq = root / "sequences" / "00"
    lines = []
    for k, tx in (("P0", 0.0), ("P1", -FX * B), ("P2", 0.0), ("P3", -FX * B)):
        if k == "P1" and not with_p1:
            continue
        P = np.array([[FX, 0, 80, tx], [0, FX, 60, 0], [0, 0, 1, 0]])
        lines.append(f"{k}: " + " ".join(f"{v:.6e}" for v in P.ravel()))
    seq.mkdir(parents=True)
    (seq / "calib.txt").write_text("\n".join(lines) + "\n")
    for i, f in enumerate(frames):
        for cam, img in (("image_0", f.left), ("image_1", f.right)):
            (seq / cam).mkdir(exist_ok=True)
            cv2.imwrite(str(seq / cam / f"{i:06d}.png"), img[..., 0])
    (seq / "times.txt").write_text("".join(f"{0.1 * i:.6e}\n" for i in range(len(frames))))
    (root / "poses").mkdir()
    (root / "poses" / "00.txt").write_text("".join(
        " ".join(f"{v:.9e}" for v in f.pose[:3].ravel()) + "\n" for f in frames))
    return root


def test_kitti_tiny_folder_runs_through_slam(tmp_path: Path) -> None:
    frames, _ = street_frames(4, 160, 120, seed=1)
    root = _write_kitti(tmp_path / "kitti", frames)
    seq = load_kitti_odometry(root, "00")
    assert len(seq) == 4 and seq.calib.baseline_m == pytest.approx(B)
    fr = seq[1]
    assert fr.left.shape == (120, 160, 3) and np.allclose(fr.pose, frames[1].pose, atol=1e-6)
    slam = StereoSlam(SlamSettings(n_features=300, n_levels=4, patch_size=15, cell_px=20,
                                   min_init_points=10), seq.calib)
    log = slam.process(0, 0.0, fr.left, fr.right)
    assert log.event in ("init", "skipped")


def test_calib_without_p1_is_a_clear_error(tmp_path: Path) -> None:
    frames, _ = street_frames(2, 64, 48)
    root = _write_kitti(tmp_path / "kitti", frames, with_p1=False)
    with pytest.raises(DataError, match="missing key 'P1'"):
        load_kitti_odometry(root, "00")
    with pytest.raises(DataError, match="P1"):
        read_calib(root / "sequences" / "00" / "calib.txt", "P0", "P1")


def test_missing_image_in_a_sequence_is_a_clear_error(tmp_path: Path) -> None:
    path = write_street_session(tmp_path / "city" / "s000", 4, 64, 48)
    (path / "image_3" / "000002.png").unlink()
    with pytest.raises(DataError, match="000002.png"):
        load_sequence(path)


def _sensor_yaml(T_BS: np.ndarray, K: np.ndarray, size: tuple[int, int]) -> str:
    return ("%YAML:1.0\nsensor_type: camera\ncomment: test\n"
            "T_BS:\n  cols: 4\n  rows: 4\n  data: [" + ", ".join(f"{v}" for v in T_BS.ravel())
            + "]\nrate_hz: 20\nresolution: [" + f"{size[0]}, {size[1]}]\n"
            + f"camera_model: pinhole\nintrinsics: [{K[0, 0]}, {K[1, 1]}, {K[0, 2]}, {K[1, 2]}]\n"
            + "distortion_model: radial-tangential\n"
            + "distortion_coefficients: [0.0, 0.0, 0.0, 0.0]\n")


def test_euroc_tiny_folder_is_rectified_and_posed(tmp_path: Path) -> None:
    frames, calib = street_frames(3, 160, 120, seed=2)
    mav = tmp_path / "MH_01" / "mav0"
    # body = cam0 rotated a little; cam1 = cam0 shifted by the baseline along its x axis
    T0 = np.eye(4)
    T1 = np.eye(4)
    T1[:3, 3] = [calib.baseline_m, 0, 0]
    stamps = [1_000_000_000 + 50_000_000 * i for i in range(3)]
    for cam, T, key in (("cam0", T0, "left"), ("cam1", T1, "right")):
        d = mav / cam / "data"
        d.mkdir(parents=True)
        rows = ["#timestamp [ns],filename"]
        for s, f in zip(stamps, frames, strict=True):
            cv2.imwrite(str(d / f"{s}.png"), getattr(f, key)[..., 0])
            rows.append(f"{s},{s}.png")
        (mav / cam / "data.csv").write_text("\n".join(rows) + "\n")
        (mav / cam / "sensor.yaml").write_text(_sensor_yaml(T, calib.K, (160, 120)))
    gtd = mav / "state_groundtruth_estimate0"
    gtd.mkdir()
    rows = ["#timestamp, p_x, p_y, p_z, q_w, q_x, q_y, q_z"]
    from scipy.spatial.transform import Rotation
    for s, f in zip(stamps, frames, strict=True):
        q = Rotation.from_matrix(f.pose[:3, :3]).as_quat()  # x y z w
        p = f.pose[:3, 3]
        rows.append(f"{s},{p[0]},{p[1]},{p[2]},{q[3]},{q[0]},{q[1]},{q[2]}")
    (gtd / "data.csv").write_text("\n".join(rows) + "\n")
    seq = load_euroc(tmp_path / "MH_01")
    assert len(seq) == 3
    assert seq.calib.baseline_m == pytest.approx(calib.baseline_m, rel=1e-6)
    assert np.allclose(seq.poses[2], frames[2].pose, atol=1e-6)
    fr = seq[0]
    assert fr.left.shape == (120, 160, 3)
    # identity rectification here: the rectified image equals the input (away from borders)
    diff = np.abs(fr.left[10:-10, 10:-10, 0].astype(int) - frames[0].left[10:-10, 10:-10, 0])
    assert np.median(diff) <= 2
    (mav / "cam1" / "data" / f"{stamps[1]}.png").unlink()
    with pytest.raises(DataError, match="missing image"):
        load_euroc(tmp_path / "MH_01")
