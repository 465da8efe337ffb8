"""A dataset's splits are read by its ``loader`` (issue 14: ``_target_`` is used, not an
if-chain on the format)."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers import compose_cfg

from ipr_exp.data.errors import DataError
from ipr_exp.data.splits import resolve_split, resolve_splits


def test_the_loader_target_is_what_reads_the_splits(tmp_path: Path) -> None:
    cfg = compose_cfg(["dataset=custom", f"dataset.root={tmp_path}",
                       "dataset.train=[a/*]", "dataset.id_test=[b]", "dataset.ood_test=[]",
                       "dataset.loader._target_=helpers.names_as_sequences"])
    assert resolve_splits(cfg.dataset) == {"train": [f"train:{tmp_path.name}/a/*"],
                                           "id_test": [f"id_test:{tmp_path.name}/b"]}


@pytest.mark.parametrize("dataset,target", [
    ("sim", "session_scan.load_sim_split"), ("custom", "session_scan.load_sim_split"),
    ("kitti", "kitti.load_kitti_split"), ("euroc", "euroc.load_euroc_split"),
    ("middlebury", "middlebury.load_middlebury_split"),
    ("eth3d", "middlebury.load_eth3d_split"),
    ("kitti_stereo", "kitti_stereo.load_kitti_stereo_split")])
def test_each_dataset_names_its_own_loader(tmp_path: Path, dataset: str, target: str) -> None:
    """Issue 28: every dataset yaml names its loader, the one FORMAT_LOADERS gives a
    node built by hand, and the target imports."""
    from hydra.utils import get_method

    from ipr_exp.data.splits import FORMAT_LOADERS

    cfg = compose_cfg([f"dataset={dataset}", f"dataset.root={tmp_path}"])
    assert cfg.dataset.loader._target_ == f"ipr_exp.data.{target}"
    assert FORMAT_LOADERS[str(cfg.dataset.format)] == cfg.dataset.loader._target_
    assert callable(get_method(cfg.dataset.loader._target_))


def test_a_node_without_loader_reads_with_its_formats_and_refuses_an_unknown_one(
        tmp_path: Path) -> None:
    from omegaconf import OmegaConf

    (tmp_path / "city" / "s000").mkdir(parents=True)
    node = OmegaConf.create({"root": str(tmp_path), "format": "sim", "train": ["x/*"]})
    with pytest.raises(DataError, match=r"pattern 'x/\*' matches no session"):
        resolve_split(node, "train")
    node.format = "lidar"
    with pytest.raises(DataError, match="dataset.format: unknown format 'lidar'"):
        resolve_split(node, "train")


def test_the_sim_loader_names_a_pattern_that_matches_nothing(tmp_path: Path) -> None:
    (tmp_path / "city" / "s000").mkdir(parents=True)
    cfg = compose_cfg(["dataset=custom", f"dataset.root={tmp_path}", "dataset.train=[x/*]"])
    with pytest.raises(DataError, match=r"dataset.train: pattern 'x/\*' matches no session"):
        resolve_split(cfg.dataset, "train")


def test_a_session_in_two_splits_is_refused(tmp_path: Path) -> None:
    """Issue 30, item 3: a test session that is also a training session is no test."""
    from ipr_exp.data.street_scene import write_street_session

    for env, name in (("site", "s000"), ("site", "s001"), ("other", "s000")):
        write_street_session(tmp_path / env / name, 3, 64, 48, seed=1)
    ok = compose_cfg(["dataset=custom", f"dataset.root={tmp_path}", "dataset.train=[site/*]",
                      "dataset.id_test=[other/s000]", "dataset.ood_test=[]"])
    assert set(resolve_splits(ok.dataset)) == {"train", "id_test"}
    bad = compose_cfg(["dataset=custom", f"dataset.root={tmp_path}", "dataset.train=[site/*]",
                       "dataset.id_test=[site/s001]", "dataset.ood_test=[*/s000]"])
    with pytest.raises(DataError) as err:
        resolve_splits(bad.dataset)
    text = str(err.value)
    assert "site/s001' is in dataset.train and dataset.id_test" in text
    assert "site/s000' is in dataset.train and dataset.ood_test" in text
    assert "other/s000" not in text


def test_conformal_calibration_sessions_must_be_held_out_of_every_split(tmp_path: Path
                                                                         ) -> None:
    """Issue 29: a user's calibration sessions (``<part>.conformal.patterns``) are read
    with the dataset's loader; one that is also in a split is no held-out set."""
    from ipr_exp.data.street_scene import write_street_session
    from ipr_exp.stages.conformal_sessions import conformal_sessions

    for name in ("s000", "s001", "s002"):
        write_street_session(tmp_path / "site" / name, 3, 64, 48, seed=1)
    base = ["experiment=stereo_uncertainty", "dataset=custom", f"dataset.root={tmp_path}",
            "dataset.train=[site/s000]", "dataset.id_test=[site/s001]", "dataset.ood_test=[]"]
    ok = compose_cfg([*base, "stereo_uncertainty.conformal.patterns=[site/s002]"])
    got = conformal_sessions(ok, "stereo_uncertainty")
    assert [Path(s.path).relative_to(tmp_path).as_posix() for s in got] == ["site/s002"]
    bad = compose_cfg([*base, "stereo_uncertainty.conformal.patterns=[site/s001]"])
    with pytest.raises(DataError, match=r"s001' is also in dataset.id_test"):
        conformal_sessions(bad, "stereo_uncertainty")
    # none named, or switched off: no calibration sessions, no conformal table
    assert conformal_sessions(compose_cfg(base), "stereo_uncertainty") == []
    off = compose_cfg([*base, "stereo_uncertainty.conformal.patterns=[site/s002]",
                       "stereo_uncertainty.conformal.enabled=false"])
    assert conformal_sessions(off, "stereo_uncertainty") == []
