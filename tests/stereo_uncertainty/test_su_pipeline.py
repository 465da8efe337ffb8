"""The whole part through the real console script on a tiny hand-made dataset (no simulator)."""

from __future__ import annotations

import sys
from pathlib import Path

from helpers import run_cli

sys.path.insert(0, str(Path(__file__).parent))
from su_checks import check_results  # noqa: E402

TINY = [
    "stereo_uncertainty.perception.max_disp=16", "stereo_uncertainty.perception.channels=4",
    "stereo_uncertainty.perception.cost_channels=2",
    "stereo_uncertainty.schedule.crop_height=32", "stereo_uncertainty.schedule.crop_width=48",
    "stereo_uncertainty.schedule.stereo_epochs=1",
    "stereo_uncertainty.schedule.introspection_epochs=2",
    "stereo_uncertainty.schedule.train_frames_per_session=3",
    "stereo_uncertainty.schedule.eval_frames_per_session=2",
]


def test_pipeline_on_handmade_data_writes_tables_figures_and_mlflow(
        stereo_root: Path, tmp_path: Path) -> None:
    args = ["experiment=stereo_uncertainty", "profile=fast", f"paths.root={tmp_path}",
            "dataset.generate=false", f"dataset.root={stereo_root}",
            "dataset.train=[city/s000,city/s001]", "dataset.id_test=[city/s002]",
            "dataset.ood_test=[neighborhood/*]",
            "stages=[perceive,label,train,evaluate,report]", *TINY]
    run_cli(args, cwd=tmp_path)
    check_results(tmp_path / "results" / "fast")
    work = tmp_path / "intermediate" / "fast" / "stereo_uncertainty"
    assert (work / "stereo_net" / "member2" / "last.ckpt").exists()
    assert (work / "pixel_net" / "member2" / "last.ckpt").exists()
    assert (tmp_path / "mlflow.db").exists()
