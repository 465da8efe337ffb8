import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from data_builders import KITTI_CALIB, H, W, make_poses, rgb

from ipr_exp.data import (
    DataError,
    Frame,
    load_dataset,
    load_kitti_odometry,
    load_sequence,
    write_poses,
    write_rgb_png,
    write_times,
)

Builder = Callable[..., Path]


def test_load_sim_sequence(sim_sequence: Builder) -> None:
    path = sim_sequence()
    seq = load_sequence(path)
    assert (seq.name, seq.environment, len(seq)) == ("s000", "urban", 3)
    assert (seq.width, seq.height) == (W, H)
    assert seq.has_depth and seq.has_supervisory and seq.has_tags
    assert seq.calib.baseline_m == pytest.approx(0.12)
    assert seq.calib.sup_size == (2 * W, 2 * H)
    assert seq.meta["complete"] is True
    np.testing.assert_allclose(seq.times, [0.0, 0.1, 0.2])
    np.testing.assert_allclose(seq.poses, make_poses(3))
    f = seq[1]
    assert isinstance(f, Frame) and f.index == 1 and f.timestamp == pytest.approx(0.1)
    np.testing.assert_array_equal(f.left, rgb(1))
    np.testing.assert_array_equal(f.right, rgb(101))
    assert f.depth.dtype == np.float32 and np.isnan(f.depth[0, 0])
    assert f.depth[1, 1] == pytest.approx(3.0) and f.supervisory[1, 1] == pytest.approx(3.5)
    assert f.tags.dtype == np.uint16 and (f.tags == 2).all()
    np.testing.assert_allclose(f.reference_pose[:3, 3], make_poses(3)[1, :3, 3] + 0.01)
    assert [fr.index for fr in seq] == [0, 1, 2]
    assert seq[-1].index == 2
    with pytest.raises(IndexError):
        seq[3]


def test_optional_streams_absent(sim_sequence: Builder) -> None:
    path = sim_sequence(extras=False)
    (path / "reference_poses.txt").unlink()
    seq = load_sequence(path)
    assert not (seq.has_depth or seq.has_supervisory or seq.has_tags)
    f = seq[0]
    assert f.depth is None and f.supervisory is None and f.tags is None
    assert f.reference_pose is None and seq.reference_poses is None


def test_missing_image_is_named(sim_sequence: Builder) -> None:
    path = sim_sequence()
    (path / "image_3" / "000001.png").unlink()
    with pytest.raises(DataError, match="missing image") as exc:
        load_sequence(path)
    assert str(path / "image_3" / "000001.png") in str(exc.value)


def test_missing_last_image_is_named(sim_sequence: Builder) -> None:
    path = sim_sequence()
    (path / "image_3" / "000002.png").unlink()
    with pytest.raises(DataError, match="image_3 has 2 frames but image_2 has 3") as exc:
        load_sequence(path)
    assert str(path / "image_3" / "000002.png") in str(exc.value)


def test_image_deleted_after_load_is_named(sim_sequence: Builder) -> None:
    path = sim_sequence()
    seq = load_sequence(path)
    (path / "depth" / "000002.png").unlink()
    with pytest.raises(DataError, match="not found") as exc:
        seq[2]
    assert str(path / "depth" / "000002.png") in str(exc.value)


def test_corrupt_png_in_sequence(sim_sequence: Builder) -> None:
    path = sim_sequence()
    bad = path / "image_2" / "000001.png"
    bad.write_bytes(np.random.default_rng(3).integers(0, 256, 300, dtype=np.uint8).tobytes())
    seq = load_sequence(path)
    with pytest.raises(DataError, match="corrupt") as exc:
        seq[1]
    assert str(bad) in str(exc.value)


def test_mismatched_image_size(sim_sequence: Builder) -> None:
    path = sim_sequence()
    odd = path / "image_3" / "000002.png"
    write_rgb_png(odd, rgb(5, w=W + 2, h=H))
    seq = load_sequence(path)
    assert seq[0].right.shape == (H, W, 3)
    with pytest.raises(DataError, match=rf"size {W + 2}x{H} differs .* size {W}x{H}") as exc:
        seq[2]
    assert str(odd) in str(exc.value)


def test_first_image_size_must_match_meta(sim_sequence: Builder) -> None:
    path = sim_sequence(meta_overrides={"width": W + 1})
    with pytest.raises(DataError, match="meta.json says") as exc:
        _ = load_sequence(path).width
    assert str(path / "image_2" / "000000.png") in str(exc.value)


def test_frame_count_mismatch_poses(sim_sequence: Builder) -> None:
    path = sim_sequence()
    write_poses(path / "poses.txt", make_poses(4))
    with pytest.raises(DataError, match="poses.txt has 4 frames but image_2 has 3") as exc:
        load_sequence(path)
    assert str(path) in str(exc.value)


def test_frame_count_mismatch_times_and_meta(sim_sequence: Builder) -> None:
    path = sim_sequence()
    write_times(path / "times.txt", [0.0, 0.1])
    with pytest.raises(DataError, match="times.txt has 2 frames but image_2 has 3"):
        load_sequence(path)
    path2 = sim_sequence(session="s001", meta_overrides={"num_frames": 5})
    with pytest.raises(DataError, match="meta.json: num_frames=5") as exc:
        load_sequence(path2)
    assert str(path2 / "meta.json") in str(exc.value)


def test_incomplete_meta(sim_sequence: Builder) -> None:
    path = sim_sequence(meta_overrides={"complete": False})
    with pytest.raises(DataError, match="incomplete: generation was interrupted, rerun "
                                        "simulate to resume") as exc:
        load_sequence(path)
    assert str(path / "meta.json") in str(exc.value)


def test_bad_meta(sim_sequence: Builder) -> None:
    path = sim_sequence()
    meta_path = path / "meta.json"
    meta = json.loads(meta_path.read_text())
    del meta["fps"]
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(DataError, match=r"missing keys \['fps'\]") as exc:
        load_sequence(path)
    assert str(meta_path) in str(exc.value)
    meta_path.write_text('{"complete": tru')
    with pytest.raises(DataError, match="invalid JSON"):
        load_sequence(path)
    meta_path.unlink()
    with pytest.raises(DataError, match="meta.json: file not found"):
        load_sequence(path)


def test_load_dataset_sorted_and_filtered(sim_sequence: Builder, tmp_path: Path) -> None:
    sim_sequence("urban", "s001", n=2)
    sim_sequence("urban", "s000", n=2)
    sim_sequence("forest", "s000", n=2)
    (tmp_path / "ds" / "urban" / "notes").mkdir()
    seqs = load_dataset(tmp_path / "ds")
    assert [(s.environment, s.name) for s in seqs] == [
        ("forest", "s000"), ("urban", "s000"), ("urban", "s001"),
    ]
    assert [s.name for s in load_dataset(tmp_path / "ds", ["urban"])] == ["s000", "s001"]
    with pytest.raises(DataError, match=r"unknown environments \['desert'\].*'forest'"):
        load_dataset(tmp_path / "ds", ["desert"])


def test_unknown_dataset_root(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="dataset root not found") as exc:
        load_dataset(tmp_path / "nowhere")
    assert str(tmp_path / "nowhere") in str(exc.value)


def test_dataset_without_sessions_lists_contents(tmp_path: Path) -> None:
    (tmp_path / "ds" / "urban" / "junk").mkdir(parents=True)
    with pytest.raises(DataError, match=r"no sessions found.*'urban': \['junk'\]") as exc:
        load_dataset(tmp_path / "ds")
    assert str(tmp_path / "ds") in str(exc.value)


def _kitti(root: Path, colour: bool, poses: bool = True) -> None:
    seq = root / "sequences" / "00"
    seq.mkdir(parents=True)
    (seq / "calib.txt").write_text(KITTI_CALIB)
    (seq / "times.txt").write_text("0.000000e+00\n1.036224e-01\n2.072448e-01\n")
    import cv2

    for i in range(3):
        for cam in (0, 1):
            (seq / f"image_{cam}").mkdir(exist_ok=True)
            grey = np.full((H, W), 10 * i + cam, np.uint8)
            cv2.imwrite(str(seq / f"image_{cam}" / f"{i:06d}.png"), grey)
        if colour:
            write_rgb_png(seq / "image_2" / f"{i:06d}.png", rgb(i))
            write_rgb_png(seq / "image_3" / f"{i:06d}.png", rgb(50 + i))
    if poses:
        p = make_poses(3)
        (root / "poses").mkdir()
        lines = [" ".join(f"{v:e}" for v in T[:3].reshape(-1)) for T in p]
        (root / "poses" / "00.txt").write_text("\n".join(lines) + "\n")


def test_kitti_odometry_colour(tmp_path: Path) -> None:
    _kitti(tmp_path, colour=True)
    seq = load_kitti_odometry(tmp_path, "00")
    assert len(seq) == 3 and seq.name == "00" and seq.meta["pose_frame"] == "camera_0"
    assert seq.calib.baseline_m == pytest.approx((45.38225 + 337.2877) / 718.856)
    assert not (seq.has_depth or seq.has_supervisory or seq.has_tags)
    f = seq[2]
    np.testing.assert_array_equal(f.left, rgb(2))
    np.testing.assert_array_equal(f.right, rgb(52))
    np.testing.assert_allclose(f.pose, make_poses(3)[2], atol=1e-5)
    assert f.timestamp == pytest.approx(0.2072448)
    assert load_kitti_odometry(tmp_path, "0").name == "00"


def test_kitti_odometry_grey_without_poses(tmp_path: Path) -> None:
    _kitti(tmp_path, colour=False, poses=False)
    seq = load_kitti_odometry(tmp_path, "00")
    assert seq.poses is None and seq.meta["cameras"] == ["image_0", "image_1"]
    assert seq.calib.baseline_m == pytest.approx(386.1448 / 718.856)
    f = seq[1]
    assert f.pose is None
    assert f.left.shape == (H, W, 3) and f.left.dtype == np.uint8 and (f.left == 10).all()
    assert (f.right == 11).all()


def test_kitti_odometry_errors(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="sequence folder not found") as exc:
        load_kitti_odometry(tmp_path, "05")
    assert str(tmp_path / "sequences" / "05") in str(exc.value)
    _kitti(tmp_path, colour=True)
    (tmp_path / "poses" / "00.txt").write_text("1 0 0 0 0 1 0 0 0 0 1 0\n")
    with pytest.raises(DataError, match="poses/00.txt has 1 frames but image_2 has 3"):
        load_kitti_odometry(tmp_path, "00")


def test_short_left_folder_names_missing_file(sim_sequence: Builder) -> None:
    path = sim_sequence()
    (path / "image_2" / "000002.png").unlink()
    with pytest.raises(DataError, match="image_3 has 3 frames but image_2 has 2") as exc:
        load_sequence(path)
    assert str(path / "image_2" / "000002.png") in str(exc.value)


def test_sequence_arrays_are_protected(sim_sequence: Builder) -> None:
    seq = load_sequence(sim_sequence())
    with pytest.raises(ValueError):
        seq.poses[0, 0, 0] = 5.0
    f = seq[0]
    f.pose[0, 0] = 5.0  # frames get copies
    assert seq.poses[0, 0, 0] == 1.0
