"""ETH3D two-view and KITTI stereo 2012 / 2015 folders the test writes: loading, the
calibration and disparity conventions, errors naming the file, and stereo_accuracy."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest
from helpers import compose_cfg, run_cli
from ivoa_synth import Box, Scene, stereo

from ipr_exp.data import DataError, write_rgb_png
from ipr_exp.data.kitti_stereo import load_kitti_stereo_split
from ipr_exp.data.middlebury import write_pfm
from ipr_exp.data.splits import resolve_split

W, H = 160, 120
BASELINE = 0.5


def _scene(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    left, right, depth, _, K = stereo(Scene(boxes=[Box(-1, 0.5, 5, 6, 1.0)], seed=seed), W, H,
                                      baseline=BASELINE)
    return left, right, depth, K


def write_eth3d_scene(folder: Path, gt: bool = True) -> np.ndarray:
    """ETH3D two-view: grey im0/im1, Middlebury-style calib.txt with ETH3D's extra keys,
    disp0GT.pfm (inf = unknown) and mask0nocc.png unpacked into the scene folder."""
    left, right, depth, K = _scene(7)
    folder.mkdir(parents=True, exist_ok=True)
    for name, img in (("im0.png", left), ("im1.png", right)):
        cv2.imwrite(str(folder / name), cv2.cvtColor(img, cv2.COLOR_RGB2GRAY))
    f, cx, cy = K[0, 0], K[0, 2], K[1, 2]
    (folder / "calib.txt").write_text(
        f"cam0=[{f} 0 {cx}; 0 {f} {cy}; 0 0 1]\ncam1=[{f} 0 {cx}; 0 {f} {cy}; 0 0 1]\n"
        f"doffs=0\nbaseline={BASELINE * 1000}\nwidth={W}\nheight={H}\nndisp=64\nisint=0\n"
        "vmin=2\nvmax=40\ndyavg=0\ndymax=0\n")
    disp = (f * BASELINE / depth).astype(np.float32)
    disp[~np.isfinite(disp)] = np.inf
    if gt:
        write_pfm(folder / "disp0GT.pfm", disp)
        cv2.imwrite(str(folder / "mask0nocc.png"),
                    np.where(np.isfinite(disp), 255, 0).astype(np.uint8))
    return depth


def _p_line(key: str, K: np.ndarray, tx: float) -> str:
    P = np.hstack([K, [[tx], [0.0], [0.0]]])
    return f"{key}: " + " ".join(f"{v:.12e}" for v in P.ravel())


def write_kitti_stereo(root: Path, year: int, ids: tuple[str, ...] = ("000000", "000001"),
                       cam_offset: float = 0.06) -> dict[str, np.ndarray]:
    """A KITTI stereo benchmark ``training/`` folder: the reference frames ``_10``, 16-bit
    disparity PNGs (value / 256, 0 = unknown) and per-pair calibration files. Both left
    and right projection matrices carry a camera offset (as KITTI 2015's P_rect_02 does),
    so only their difference is the baseline."""
    folder = root / "training"
    if year == 2015:
        dirs, keys = ("image_2", "image_3", "disp_occ_0", "calib_cam_to_cam"), \
            ("P_rect_02", "P_rect_03")
    else:
        dirs, keys = ("image_0", "image_1", "disp_occ", "calib"), ("P0", "P1")
    for d in dirs:
        (folder / d).mkdir(parents=True, exist_ok=True)
    depths = {}
    for k, pid in enumerate(ids):
        left, right, depth, K = _scene(11 + k)
        if year == 2015:
            write_rgb_png(folder / dirs[0] / f"{pid}_10.png", left)
            write_rgb_png(folder / dirs[1] / f"{pid}_10.png", right)
        else:
            for d, img in ((dirs[0], left), (dirs[1], right)):
                cv2.imwrite(str(folder / d / f"{pid}_10.png"),
                            cv2.cvtColor(img, cv2.COLOR_RGB2GRAY))
        disp = K[0, 0] * BASELINE / depth
        raw = np.where(np.isfinite(disp), np.round(disp * 256), 0).astype(np.uint16)
        cv2.imwrite(str(folder / dirs[2] / f"{pid}_10.png"), raw)
        fx = K[0, 0]
        lines = ["calib_time: 09-Jan-2012 13:57:47", "S_02: 1.24e+03 3.75e+02",
                 _p_line(keys[0], K, fx * cam_offset),
                 _p_line(keys[1], K, fx * (cam_offset - BASELINE))]
        (folder / dirs[3] / f"{pid}.txt").write_text("\n".join(lines) + "\n")
        depths[pid] = depth
    return depths


def test_eth3d_scene_loads_with_grey_images_and_inf_unknown(tmp_path: Path) -> None:
    depth = write_eth3d_scene(tmp_path / "eth3d" / "delivery_area_1l")
    write_eth3d_scene(tmp_path / "eth3d" / "lakeside_1l", gt=False)
    cfg = compose_cfg(["dataset=eth3d", f"dataset.root={tmp_path / 'eth3d'}"])
    pairs = resolve_split(cfg.dataset, "id_test")
    assert [(p.environment, p.name) for p in pairs] == [("eth3d", "delivery_area_1l"),
                                                       ("eth3d", "lakeside_1l")]
    pair, test_pair = pairs
    frame = pair[0]
    assert frame.left.shape == (H, W, 3)  # grey comes as three equal channels
    assert np.array_equal(frame.left[..., 0], frame.left[..., 2])
    assert pair.calib.baseline_m == pytest.approx(BASELINE) and pair.meta["ndisp"] == 64
    gt = pair.gt_disparity()
    assert np.isnan(gt).any() and np.nanmin(gt) > 0  # inf -> unknown
    valid = np.isfinite(depth)
    assert np.nanmax(np.abs(frame.depth[valid] - depth[valid])) < 1e-3
    assert not test_pair.has_depth and test_pair[0].depth is None
    cfg.dataset.id_test = ["playground*"]
    with pytest.raises(DataError, match="playground.*matches no eth3d pair"):
        resolve_split(cfg.dataset, "id_test")


@pytest.mark.parametrize("year", [2015, 2012])
def test_kitti_stereo_pairs_calibration_and_disparity(tmp_path: Path, year: int) -> None:
    depths = write_kitti_stereo(tmp_path / "kitti", year)
    # the benchmark root and its training/ folder both read
    for root in (tmp_path / "kitti", tmp_path / "kitti" / "training"):
        cfg = compose_cfg(["dataset=kitti_stereo", f"dataset.root={root}"])
        pairs = resolve_split(cfg.dataset, "id_test")
        assert [p.name for p in pairs] == ["000000", "000001"]
    pair = pairs[1]
    assert pair.environment == "kitti_stereo" and pair.meta["layout"] == f"kitti{year}"
    assert pair.calib.baseline_m == pytest.approx(BASELINE)  # the offsets cancel
    assert (pair.width, pair.height) == (W, H)
    frame = pair[0]
    assert frame.left.shape == (H, W, 3)
    gt = pair.gt_disparity()
    truth = pair.calib.fx * BASELINE / depths["000001"]
    known = np.isfinite(truth)
    assert np.isnan(gt[~known]).all()  # 0 in the PNG = unknown
    assert np.max(np.abs(gt[known] - truth[known])) <= 0.5 / 256 + 1e-6  # 1/256 px steps
    ok = known & np.isfinite(frame.depth)
    rel = np.abs(frame.depth[ok] - depths["000001"][ok]) / depths["000001"][ok]
    assert rel.max() < 1e-2
    assert [p.name for p in load_kitti_stereo_split(tmp_path / "kitti", ["*1"], "id_test")] \
        == ["000001"]


def test_kitti_stereo_bad_input_names_the_file(tmp_path: Path) -> None:
    write_kitti_stereo(tmp_path / "k", 2015, ids=("000000",))
    folder = tmp_path / "k" / "training"
    with pytest.raises(DataError, match="'7\\*' matches no KITTI stereo pair"):
        load_kitti_stereo_split(tmp_path / "k", ["7*"], "id_test")
    with pytest.raises(DataError, match="not a KITTI stereo folder"):
        load_kitti_stereo_split(tmp_path, ["*"], "id_test")
    calib = folder / "calib_cam_to_cam" / "000000.txt"
    good = calib.read_text()
    calib.write_text(good.replace("P_rect_03", "P_rect_99"))
    with pytest.raises(DataError, match=r"000000\.txt: missing keys \['P_rect_03'\]"):
        load_kitti_stereo_split(tmp_path / "k", ["*"], "id_test")
    calib.write_text(good.replace("P_rect_03: ", "P_rect_03: 1.0 x "))
    with pytest.raises(DataError, match=r"000000\.txt: line 4 'P_rect_03' is not numeric"):
        load_kitti_stereo_split(tmp_path / "k", ["*"], "id_test")
    calib.write_text(good)
    disp = folder / "disp_occ_0" / "000000_10.png"
    cv2.imwrite(str(disp), np.zeros((H, W), np.uint8))
    pair = load_kitti_stereo_split(tmp_path / "k", ["*"], "id_test")[0]
    with pytest.raises(DataError, match=r"000000_10\.png: expected a 16-bit"):
        pair.gt_disparity()
    cv2.imwrite(str(disp), np.zeros((H // 2, W), np.uint16))
    with pytest.raises(DataError, match=r"000000_10\.png: size 160x60 differs"):
        pair.gt_disparity()
    (folder / "image_3" / "000000_10.png").unlink()
    with pytest.raises(DataError, match=r"000000_10\.png: missing image"):
        load_kitti_stereo_split(tmp_path / "k", ["*"], "id_test")


def test_stereo_accuracy_cli_on_kitti_stereo_and_eth3d(tmp_path: Path) -> None:
    write_kitti_stereo(tmp_path / "kitti", 2015, ids=("000000",))
    write_eth3d_scene(tmp_path / "eth3d" / "delivery_area_1l")
    write_eth3d_scene(tmp_path / "eth3d" / "lakeside_1l", gt=False)  # a test scene: skipped
    for name, root in (("kitti_stereo", tmp_path / "kitti"), ("eth3d", tmp_path / "eth3d")):
        run_cli(["experiment=stereo_accuracy", "profile=fast", f"paths.root={tmp_path}",
                 f"dataset={name}", f"dataset.root={root}", "mlflow.enabled=false"],
                cwd=tmp_path)
        df = pd.read_csv(tmp_path / "results" / "fast" / name / "stereo_accuracy.csv")
        assert len(df) == 1 and df["sequence"][0].startswith(f"{name}/")
        # SGBM on a textured synthetic pair: most pixels within 4 px, most estimated
        assert df["bad_4"][0] < df["bad_1"][0] and df["bad_4"][0] < 0.5
        assert df["valid_frac"][0] > 0.5 and df["mae_disp_px"][0] < 1.0  # the conventions
    proc = run_cli(["experiment=stereo_accuracy", "profile=fast", f"paths.root={tmp_path}",
                    "dataset=eth3d", f"dataset.root={tmp_path / 'eth3d'}",
                    "dataset.id_test=[lakeside*]", "mlflow.enabled=false"], cwd=tmp_path,
                   check=False)
    out = proc.stdout + proc.stderr
    assert proc.returncode != 0 and "no pair has ground truth" in out and "lakeside_1l" in out


def test_ivslam_refuses_stereo_pairs_and_sequences_without_poses(tmp_path: Path) -> None:
    """IV-SLAM labels and measures against poses: a one-pair benchmark (or a sequence
    without ground truth) stops before any SLAM runs, naming it and the split keys."""
    from ipr_exp.experiments.ivslam import require_poses

    write_kitti_stereo(tmp_path / "k", 2015, ids=("000000",))
    pair = load_kitti_stereo_split(tmp_path / "k", ["*"], "id_test")[0]
    with pytest.raises(DataError, match=r"000000: this ivslam test sequence is a single "
                                        r"stereo pair.*dataset\.id_test / ood_test"):
        require_poses([pair], "test")

    class NoPoses:
        name, path, poses = "11", tmp_path, None

        def __len__(self) -> int:
            return 100

    with pytest.raises(DataError, match=r"11: this ivslam training sequence has no "
                                        r"ground-truth poses.*dataset\.train"):
        require_poses([NoPoses()], "training")  # type: ignore[list-item]
