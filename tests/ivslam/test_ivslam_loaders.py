"""KITTI and EuRoC loaders on tiny folders in those formats, and bad input."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest
from helpers import run_cli
from scipy.spatial.transform import Rotation

from ipr_exp.data import DataError, load_kitti_odometry, load_sequence, read_calib
from ipr_exp.data.euroc import load_euroc
from ipr_exp.data.street_scene import street_frames, write_street_session
from ipr_exp.perception.vslam import SlamSettings, StereoSlam

FX = 300.0
B = 0.11


def _write_kitti(root: Path, frames: list, with_p1: bool = True, name: str = "00",
                 calib=None) -> Path:
    """A KITTI odometry folder; ``calib`` (the frames' own) or a fixed test calibration."""
    seq = root / "sequences" / name
    lines = []
    fx, cx, cy, b = (FX, 80.0, 60.0, B) if calib is None else (
        calib.fx, calib.cx, calib.cy, calib.baseline_m)
    for k, tx in (("P0", 0.0), ("P1", -fx * b), ("P2", 0.0), ("P3", -fx * b)):
        if k == "P1" and not with_p1:
            continue
        P = np.array([[fx, 0, cx, tx], [0, fx, cy, 0], [0, 0, 1, 0]])
        lines.append(f"{k}: " + " ".join(f"{v:.6e}" for v in P.ravel()))
    seq.mkdir(parents=True)
    (seq / "calib.txt").write_text("\n".join(lines) + "\n")
    for i, f in enumerate(frames):
        for cam, img in (("image_0", f.left), ("image_1", f.right)):
            (seq / cam).mkdir(exist_ok=True)
            cv2.imwrite(str(seq / cam / f"{i:06d}.png"), img[..., 0])
    (seq / "times.txt").write_text("".join(f"{0.1 * i:.6e}\n" for i in range(len(frames))))
    (root / "poses").mkdir(exist_ok=True)
    (root / "poses" / f"{name}.txt").write_text("".join(
        " ".join(f"{v:.9e}" for v in f.pose[:3].ravel()) + "\n" for f in frames))
    return root


def _write_euroc(path: Path, frames: list, calib) -> list[int]:
    """A EuRoC MAV folder: cam0/cam1 (identity rectification), ground-truth states."""
    mav = path / "mav0"
    T0 = np.eye(4)
    T1 = np.eye(4)
    T1[:3, 3] = [calib.baseline_m, 0, 0]  # cam1 = cam0 shifted by the baseline along x
    stamps = [1_000_000_000 + 50_000_000 * i for i in range(len(frames))]
    h, w = frames[0].left.shape[:2]
    for cam, T, key in (("cam0", T0, "left"), ("cam1", T1, "right")):
        d = mav / cam / "data"
        d.mkdir(parents=True)
        rows = ["#timestamp [ns],filename"]
        for st, f in zip(stamps, frames, strict=True):
            cv2.imwrite(str(d / f"{st}.png"), getattr(f, key)[..., 0])
            rows.append(f"{st},{st}.png")
        (mav / cam / "data.csv").write_text("\n".join(rows) + "\n")
        (mav / cam / "sensor.yaml").write_text(_sensor_yaml(T, calib.K, (w, h)))
    gtd = mav / "state_groundtruth_estimate0"
    gtd.mkdir()
    rows = ["#timestamp, p_x, p_y, p_z, q_w, q_x, q_y, q_z"]
    for st, f in zip(stamps, frames, strict=True):
        q = Rotation.from_matrix(f.pose[:3, :3]).as_quat()  # x y z w
        p = f.pose[:3, 3]
        rows.append(f"{st},{p[0]},{p[1]},{p[2]},{q[3]},{q[0]},{q[1]},{q[2]}")
    (gtd / "data.csv").write_text("\n".join(rows) + "\n")
    return stamps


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
    stamps = _write_euroc(tmp_path / "MH_01", frames, calib)
    mav = tmp_path / "MH_01" / "mav0"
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


def _ivslam_stages(tmp_path: Path, dataset: list[str]) -> tuple[pd.DataFrame, Path]:
    run_cli(["experiment=ivslam", "profile=fast", f"paths.root={tmp_path}", *dataset,
             "dataset.ood_test=[]", "ivslam.easy.enabled=false",
             "stages=[perceive,label,train,evaluate]"], cwd=tmp_path)
    name = next(a.split("=", 1)[1] for a in dataset if a.startswith("dataset="))
    res = tmp_path / "results" / "fast" / name  # each dataset's results in its own folder
    return pd.read_csv(res / "slam_per_trajectory.csv"), res


def test_ivslam_runs_every_stage_on_a_kitti_layout_folder(tmp_path: Path) -> None:
    """KITTI odometry layout (grey image_0/1, calib.txt, poses/NN.txt): ground truth plays
    the labeler's reference, the label stage reloads through the KITTI loader."""
    root = tmp_path / "kitti"
    for name, seed in (("00", 0), ("01", 1), ("02", 2)):
        frames, calib = street_frames(12, 160, 120, seed=seed)
        _write_kitti(root, frames, name=name, calib=calib)
    per, res = _ivslam_stages(tmp_path, ["dataset=kitti", f"dataset.root={root}",
                                         "dataset.train=[\"00\",\"01\"]",
                                         "dataset.id_test=[\"02\"]"])
    # no true depth: no map-point oracle row; reference poses: the pose oracle's
    assert set(per["method"]) == {"ORB-SLAM", "IV-SLAM", "IV-SLAM (pose oracle)"}
    assert (per["frames"] == 12 - per["repeat"]).all() and (per["frames_tracked"] > 6).all()
    labels = pd.read_csv(tmp_path / "intermediate" / "fast" / "kitti" / "ivslam" / "labels" /
                         "index.csv")
    assert len(labels) > 0 and set(labels["session"]) <= {"kitti_00", "kitti_01"}
    assert all(Path(p).is_file() for p in labels["image"])  # images written with labels
    cov = pd.read_csv(res / "ivslam_labels.csv")
    assert cov["labelled_keyframes"].iloc[0] <= cov["keyframes"].iloc[0]


def test_ivslam_runs_every_stage_on_a_euroc_folder(tmp_path: Path) -> None:
    """EuRoC MAV layout: images rectified on access; the label stage stores those."""
    for name, seed in (("MH_01", 3), ("MH_02", 4)):
        frames, calib = street_frames(12, 160, 120, seed=seed)
        _write_euroc(tmp_path / "euroc" / name, frames, calib)
    per, _ = _ivslam_stages(tmp_path, ["dataset=euroc", f"dataset.root={tmp_path / 'euroc'}",
                                       "dataset.train=[MH_01]", "dataset.id_test=[MH_02]"])
    assert len(per) == 6 and (per["frames_tracked"] > 6).all()  # 3 methods x 2 repeats
    assert "IV-SLAM (oracle cost)" not in set(per["method"])  # it needs true depth
    assert np.isfinite(per["trans_err_pct"]).all()
