"""The labeler interface L_F: every configured labeler implements it, and the IVOA label
stage calls whatever labeler ``conf/labeler`` names (``_target_``) through it."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any, ClassVar

import numpy as np
import pytest
from helpers import CONF
from hydra.utils import instantiate
from ivoa_stages import stage_context
from omegaconf import OmegaConf

from ipr_exp.experiments import ivoa
from ipr_exp.labelers.base import Labeler
from ipr_exp.labelers.cross_sensor import (
    FN,
    FP,
    TN,
    TP,
    UNKNOWN,
    CrossSensorLabeler,
    CrossSensorPixelLabeler,
    PatchLabels,
)
from ipr_exp.labelers.spatiotemporal import SpatioTemporalLabeler
from ipr_exp.perception.obstacles import ObstacleDetector


class EverythingMissed(CrossSensorLabeler):
    """A stand-in labeler: every labelled patch is a missed obstacle (FN)."""

    calls: ClassVar[list[str]] = []

    def error_samples(self, estimate: np.ndarray, supervision: np.ndarray, **obs: Any
                      ) -> PatchLabels:
        EverythingMissed.calls.append(self.reference)
        out = super().error_samples(estimate, supervision, **obs)
        out.labels[out.labels != UNKNOWN] = FN
        return out


def test_the_label_stage_uses_the_configured_labeler(tmp_path: Path) -> None:
    EverythingMissed.calls.clear()
    ctx = stage_context(tmp_path, [f"ivoa.labeler._target_={__name__}.EverythingMissed"])
    ivoa.perceive(ctx)
    ivoa.label(ctx)
    # one call per frame against the supervisory sensor, one against ground truth
    frames = 3 * 4
    assert EverythingMissed.calls.count("supervisory") == frames
    assert EverythingMissed.calls.count("depth") == frames
    for npz in (ctx.part_work_dir() / "label").rglob("*.npz"):
        with np.load(npz) as z:
            for key in ("labels", "labels_gt"):
                known = z[key][z[key] != UNKNOWN]
                assert len(known) and (known == FN).all()


@pytest.mark.parametrize("name", ["cross_sensor", "cross_sensor_pixel", "spatiotemporal"])
def test_every_configured_labeler_is_a_labeler(name: str) -> None:
    labeler = instantiate(OmegaConf.load(CONF / "labeler" / f"{name}.yaml"), _convert_="all")
    assert isinstance(labeler, Labeler) and labeler.reference


def test_cross_sensor_error_samples_by_patch_and_by_pixel() -> None:
    rng = np.random.default_rng(0)
    ref = rng.uniform(2, 12, (72, 96)).astype(np.float32)
    pred = ref + rng.normal(0, 1, ref.shape).astype(np.float32)
    K = np.array([[60.0, 0, 47.5], [0, 60.0, 35.5], [0, 0, 1]])
    det = ObstacleDetector()
    lab = CrossSensorLabeler(tolerance_m=0.3)
    got = lab.error_samples(pred, ref, K=K, detector=det)
    assert got.labels.shape == got.ref_dist.shape
    assert np.isin(got.labels, [TP, TN, FP, FN, UNKNOWN]).all()
    pixel = CrossSensorPixelLabeler()
    assert np.array_equal(pixel.error_samples(pred, ref),
                          CrossSensorLabeler.error_map(pred, ref), equal_nan=True)
    gt = lab.with_reference("depth")
    assert (gt.reference, lab.reference, gt.tolerance_m) == ("depth", "supervisory", 0.3)
    with pytest.raises(ValueError, match="reference"):
        lab.with_reference("lidar")


def test_supervision_is_what_the_reference_names() -> None:
    frame = SimpleNamespace(supervisory="sup", depth="gt")
    assert CrossSensorLabeler().supervision_of(frame) == "sup"
    assert CrossSensorLabeler(reference="depth").supervision_of(frame) == "gt"
    st = SpatioTemporalLabeler()
    assert st.supervision_of(SimpleNamespace(reference_poses="ref", poses="gt")) == "ref"
    assert st.supervision_of(SimpleNamespace(reference_poses=None, poses="gt")) == "gt"
