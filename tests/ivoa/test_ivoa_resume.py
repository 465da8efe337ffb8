"""I_F's checkpoints follow the trainer's one fingerprint rule: the same config and data
reuse them, another config or other training data retrains from scratch."""

from __future__ import annotations

from pathlib import Path

from ivoa_stages import stage_context

from ipr_exp.experiments import ivoa
from ipr_exp.training.trainer import FINGERPRINT


def _train(root: Path, overrides: list[str] | None = None) -> tuple[Path, str]:
    ctx = stage_context(root, overrides)
    ivoa.train(ctx)
    ckpt = ctx.checkpoint_dir()
    assert (ckpt / "last.ckpt").exists() and (ckpt / ivoa.DECISION_RULE).exists()
    return ckpt, (ckpt / FINGERPRINT).read_text()


def test_same_stamp_reuses_another_config_or_data_retrains(tmp_path: Path) -> None:
    ctx = stage_context(tmp_path)
    ivoa.perceive(ctx)
    ivoa.label(ctx)
    ckpt, stamp = _train(tmp_path)
    marker = ckpt / "kept"
    marker.write_text("")
    # same config and data: the checkpoints are reused, not discarded
    assert _train(tmp_path) == (ckpt, stamp) and marker.exists()
    # another introspection config: discarded, retrained, restamped
    _, other = _train(tmp_path, ["ivoa.introspection.lr=0.001"])
    assert other != stamp and not marker.exists()
    marker.write_text("")
    # other training data (fewer labelled patches): retrained as well
    ivoa.label(stage_context(tmp_path, ["ivoa.labeler.min_valid_frac=0.99"]))
    _, relabelled = _train(tmp_path, ["ivoa.introspection.lr=0.001"])
    assert relabelled not in (stamp, other) and not marker.exists()


def test_perception_input_is_in_the_stamp() -> None:
    """Switching the classifier's input (image only vs image + F's output) changes the
    fingerprint through the introspection config it stamps, so it retrains."""
    from types import SimpleNamespace

    import numpy as np
    from helpers import compose_cfg

    data = {"x": np.zeros((2, 4, 4, 3), np.uint8), "c": np.zeros((2, 2), np.float32),
            "y": np.zeros(2, np.int64), "val": np.zeros(2, bool)}
    stamps = {}
    for value in (True, False):
        cfg = compose_cfg(["experiment=ivoa", "profile=fast",
                           f"ivoa.introspection.perception_input={value}"])
        assert cfg.ivoa.introspection.perception_input is value
        stamps[value] = ivoa._stamp(SimpleNamespace(cfg=cfg), data)
    assert stamps[True] != stamps[False]
