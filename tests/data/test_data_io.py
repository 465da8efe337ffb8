from pathlib import Path

import numpy as np
import pytest

from ipr_exp.data import (
    DataError,
    atomic_write_bytes,
    read_depth_png,
    read_json,
    read_poses,
    read_rgb_png,
    read_tags_png,
    read_times,
    write_depth_png,
    write_json_atomic,
    write_poses,
    write_rgb_png,
    write_tags_png,
    write_times,
)


def test_rgb_round_trip_keeps_rgb_order(tmp_path: Path) -> None:
    img = np.zeros((4, 5, 3), np.uint8)
    img[..., 0] = 200  # pure red
    p = tmp_path / "a.png"
    write_rgb_png(p, img)
    np.testing.assert_array_equal(read_rgb_png(p), img)
    import cv2

    assert cv2.imread(str(p))[0, 0].tolist() == [0, 0, 200]  # BGR on disk


def test_png_bytes_are_deterministic(tmp_path: Path) -> None:
    img = np.random.default_rng(0).integers(0, 256, (16, 16, 3), dtype=np.uint8)
    write_rgb_png(tmp_path / "a.png", img)
    write_rgb_png(tmp_path / "b.png", img)
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()


def test_atomic_write_leaves_no_temp_files(tmp_path: Path) -> None:
    p = tmp_path / "sub" / "x.bin"
    atomic_write_bytes(p, b"one")
    atomic_write_bytes(p, b"two")
    assert p.read_bytes() == b"two"
    assert [q.name for q in p.parent.iterdir()] == ["x.bin"]


def test_depth_round_trip_mm_rounding_and_invalids(tmp_path: Path) -> None:
    d = np.array([[1.0, 1.2344, 1.2346, np.nan], [np.inf, -1.0, 0.0, 65.535],
                  [65.6, 0.0004, 0.0006, 10.0]], dtype=np.float32)
    p = tmp_path / "d.png"
    write_depth_png(p, d)
    import cv2

    raw = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    assert raw.dtype == np.uint16
    assert raw.tolist() == [[1000, 1234, 1235, 0], [0, 0, 0, 65535], [0, 0, 1, 10000]]
    back = read_depth_png(p)
    assert back.dtype == np.float32
    np.testing.assert_array_equal(np.isnan(back), raw == 0)
    np.testing.assert_allclose(back[raw > 0], raw[raw > 0] / 1000.0, rtol=1e-6)


def test_depth_write_rejects_non_float(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="d.png"):
        write_depth_png(tmp_path / "d.png", np.ones((2, 2), np.uint16))


def test_tags_round_trip(tmp_path: Path) -> None:
    t = np.array([[0, 1, 2**15 + 3]], dtype=np.uint16)
    write_tags_png(tmp_path / "t.png", t)
    back = read_tags_png(tmp_path / "t.png")
    assert back.dtype == np.uint16
    np.testing.assert_array_equal(back, t)


def test_missing_and_corrupt_png_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(DataError, match=r"nope\.png.*not found"):
        read_rgb_png(tmp_path / "nope.png")
    bad = tmp_path / "bad.png"
    bad.write_bytes(np.random.default_rng(1).integers(0, 256, 500, dtype=np.uint8).tobytes())
    for reader in (read_rgb_png, read_depth_png, read_tags_png):
        with pytest.raises(DataError, match=str(bad).replace(".", r"\.")):
            reader(bad)
    empty = tmp_path / "empty.png"
    empty.write_bytes(b"")
    with pytest.raises(DataError, match="empty.png"):
        read_rgb_png(empty)


def test_wrong_dtype_or_channels_name_the_file(tmp_path: Path) -> None:
    write_depth_png(tmp_path / "d.png", np.ones((3, 3), np.float32))
    with pytest.raises(DataError, match=r"d\.png.*8-bit"):
        read_rgb_png(tmp_path / "d.png")
    write_rgb_png(tmp_path / "c.png", np.zeros((3, 3, 3), np.uint8))
    with pytest.raises(DataError, match=r"c\.png.*uint16"):
        read_depth_png(tmp_path / "c.png")
    import cv2

    cv2.imwrite(str(tmp_path / "g.png"), np.zeros((3, 3), np.uint8))
    with pytest.raises(DataError, match=r"g\.png.*grey"):
        read_rgb_png(tmp_path / "g.png")
    assert read_rgb_png(tmp_path / "g.png", allow_gray=True).shape == (3, 3, 3)
    with pytest.raises(DataError, match="x.png"):
        write_rgb_png(tmp_path / "x.png", np.zeros((3, 3), np.uint8))


def test_poses_round_trip_exact(tmp_path: Path) -> None:
    a = 0.3
    T = np.eye(4)
    T[:3, :3] = [[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]]
    T[:3, 3] = [1.0 / 3.0, -2.5, 1e-9]
    poses = np.stack([np.eye(4), T])
    write_poses(tmp_path / "poses.txt", poses)
    lines = (tmp_path / "poses.txt").read_text().splitlines()
    assert len(lines) == 2 and all(len(line.split()) == 12 for line in lines)
    np.testing.assert_array_equal(read_poses(tmp_path / "poses.txt"), poses)


@pytest.mark.parametrize(
    ("content", "pattern"),
    [
        ("1 0 0 0 0 1 0 0 0 0 1\n", r"line 1 has 11 values, expected 12"),
        ("1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0 1 nan\n", r"line 2 has non-finite"),
        ("1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 x 0 1 0 0 0 0 1 0\n", r"line 2 is not numeric"),
        ("1 0 0 0 0 1 0 0 0 0 1 0\n\n1 0 0 0 0 1 0 0 0 0 1 0\n", r"line 2 has 0 values"),
        ("2 0 0 0 0 1 0 0 0 0 1 0\n", r"line 1 rotation is not orthonormal"),
    ],
)
def test_bad_poses_name_file_and_line(tmp_path: Path, content: str, pattern: str) -> None:
    p = tmp_path / "poses.txt"
    p.write_text(content)
    with pytest.raises(DataError, match=pattern) as exc:
        read_poses(p)
    assert str(p) in str(exc.value)


def test_times_round_trip_and_validation(tmp_path: Path) -> None:
    t = np.array([0.0, 0.1, 0.1, 0.30000000000000004])
    write_times(tmp_path / "times.txt", t)
    back = read_times(tmp_path / "times.txt")
    assert back.dtype == np.float64
    np.testing.assert_array_equal(back, t)
    p = tmp_path / "bad.txt"
    p.write_text("0.0\n0.2\n0.1\n")
    with pytest.raises(DataError, match=r"bad\.txt: line 3.*non-decreasing"):
        read_times(p)
    p.write_text("0.0\ninf\n")
    with pytest.raises(DataError, match=r"bad\.txt: line 2 is not finite"):
        read_times(p)
    with pytest.raises(DataError, match=r"missing\.txt.*not found"):
        read_times(tmp_path / "missing.txt")


def test_json_round_trip_and_invalid(tmp_path: Path) -> None:
    write_json_atomic(tmp_path / "m.json", {"b": 1, "a": [1, 2]})
    assert read_json(tmp_path / "m.json") == {"b": 1, "a": [1, 2]}
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(DataError, match=r"bad\.json: invalid JSON"):
        read_json(tmp_path / "bad.json")
