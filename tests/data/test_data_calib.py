from pathlib import Path

import numpy as np
import pytest
from data_builders import KITTI_CALIB

from ipr_exp.data import DataError, StereoCalib, read_calib, write_calib

SIM_CALIB = (
    "P0: 100 0 50 0 0 100 40 0 0 0 1 0\n"
    "P1: 100 0 50 -12 0 100 40 0 0 0 1 0\n"
    "P2: 100 0 50 0 0 100 40 0 0 0 1 0\n"
    "P3: 100 0 50 -12 0 100 40 0 0 0 1 0\n"
)


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "calib.txt"
    p.write_text(text)
    return p


def test_real_kitti_calib(tmp_path: Path) -> None:
    c = read_calib(_write(tmp_path, KITTI_CALIB))
    assert c.fx == pytest.approx(718.856) and c.cy == pytest.approx(185.2157)
    assert c.baseline_m == pytest.approx((45.38225 + 337.2877) / 718.856)
    c0 = read_calib(tmp_path / "calib.txt", "P0", "P1")
    assert c0.baseline_m == pytest.approx(386.1448 / 718.856)
    assert c.K_sup is None and c.T_cam_sup is None and c.sup_size is None


def test_round_trip_with_supervisory(tmp_path: Path) -> None:
    K = np.array([[100.0, 0, 50], [0, 110.0, 40], [0, 0, 1]])
    a = 0.2
    T = np.eye(4)
    T[:3, :3] = [[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]
    T[:3, 3] = [0.1, -0.2, 0.05]
    c = StereoCalib(K=K, baseline_m=0.12, K_sup=K * 2 * [[1], [1], [0.5]], T_cam_sup=T,
                    sup_size=(640, 480))
    p = tmp_path / "calib.txt"
    write_calib(p, c)
    keys = [line.split(":")[0] for line in p.read_text().splitlines()]
    assert keys == ["P0", "P1", "P2", "P3", "K_sup", "T_cam_sup", "S_sup"]
    r = read_calib(p)
    np.testing.assert_array_equal(r.K, K)
    assert r.baseline_m == pytest.approx(0.12, rel=1e-12)
    np.testing.assert_array_equal(r.K_sup, c.K_sup)
    np.testing.assert_array_equal(r.T_cam_sup, T)
    assert r.sup_size == (640, 480)
    np.testing.assert_array_equal(r.P_left, read_calib(p, "P0", "P1").P_left)
    assert r.P_right[0, 3] == pytest.approx(-100.0 * 0.12)
    assert r.P_left.shape == (3, 4) and r.P_left[0, 3] == 0


def test_calib_is_immutable() -> None:
    c = StereoCalib(K=np.eye(3), baseline_m=0.5)
    with pytest.raises(ValueError):
        c.K[0, 0] = 3.0
    with pytest.raises(AttributeError):
        c.baseline_m = 1.0  # type: ignore[misc]


def test_disparity_depth_conversion() -> None:
    c = StereoCalib(K=np.array([[100.0, 0, 50], [0, 100.0, 40], [0, 0, 1]]), baseline_m=0.5)
    disp = np.array([[50.0, 25.0, 0.0], [-1.0, np.nan, np.inf]], dtype=np.float32)
    depth = c.disparity_to_depth(disp)
    assert depth.dtype == np.float32
    np.testing.assert_allclose(depth[0, :2], [1.0, 2.0])
    assert np.isnan(depth[0, 2]) and np.isnan(depth[1]).all()
    np.testing.assert_allclose(c.depth_to_disparity(depth[0, :2]), [50.0, 25.0])
    assert np.isnan(c.depth_to_disparity(np.array([0.0, -2.0, np.nan]))).all()
    assert c.disparity_to_depth(np.array([10.0])).dtype == np.float64


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        (SIM_CALIB.replace("P3: 100", "P3: abc"), r"line 4 'P3' has non-numeric"),
        (SIM_CALIB.replace("P2: 100 0 50 0 ", "P2: 100 0 50 "), r"line 3 'P2' has 11 values, "
                                                                r"expected 12"),
        ("\n".join(SIM_CALIB.splitlines()[:3]) + "\n", r"missing key 'P3'"),
        (SIM_CALIB + "just some words\n", r"line 5 is not 'KEY: values'"),
        (SIM_CALIB.replace("P3: 100 0 50 -12", "P3: 100 0 50 12"), r"'P3'.*positive baseline"),
        (SIM_CALIB.replace("P3: 100 0 50", "P3: 90 0 50"), r"line 4 'P3' intrinsics differ"),
        (SIM_CALIB.replace("P1: 100", "P1: nan"), r"line 2 'P1' has non-finite"),
        (SIM_CALIB + "P2: 1 2 3\n", r"line 5 'P2' duplicates line 3"),
        (SIM_CALIB + "K_sup: 1 0 0 0 1 0 0 0\n", r"'K_sup' has 8 values, expected 9"),
        (SIM_CALIB + "K_sup: 1 0 0 0 1 0 0 0 1\nT_cam_sup: 2 0 0 0 0 1 0 0 0 0 1 0\n",
         r"line 6 'T_cam_sup' rotation is not orthonormal"),
        (SIM_CALIB + "K_sup: 1 0 0 0 1 0 0 0 1\n", r"'K_sup' present but 'T_cam_sup' missing"),
        (SIM_CALIB + "S_sup: 640.5 480\n", r"line 5 'S_sup' must be two positive integers"),
        (SIM_CALIB + "S_sup: 640 0\n", r"'S_sup' must be two positive integers"),
    ],
)
def test_corrupt_calib_names_file_and_key(tmp_path: Path, text: str, pattern: str) -> None:
    p = _write(tmp_path, text)
    with pytest.raises(DataError, match=pattern) as exc:
        read_calib(p)
    msg = str(exc.value)
    assert msg.startswith("calib.txt:") and str(p) in msg


def test_missing_calib_names_path(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="not found") as exc:
        read_calib(tmp_path / "calib.txt")
    assert str(tmp_path / "calib.txt") in str(exc.value)
