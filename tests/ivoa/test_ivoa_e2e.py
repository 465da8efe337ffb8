"""End to end: ``ipr-exp experiment=ivoa`` through the real console script."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from helpers import run_cli
from ivoa_synth import write_dataset

pytestmark = pytest.mark.slow

def _check_results(results: Path) -> None:
    df = pd.read_csv(results / "ivoa_classification.csv")
    assert {"class", "precision", "recall", "f1", "support", "split"} <= set(df)
    assert set(df["class"]) == {"TP", "TN", "FP", "FN", "macro avg"}
    assert set(df["split"]) == {"ID", "OOD"}
    assert df[["precision", "recall", "f1"]].apply(lambda c: c.between(0, 1)).all().all()
    assert {"auroc", "ap", "nll", "nll_infinite", "nll_infinite_share"} <= set(df)
    gt = df[df["reference"] == "ground_truth"]
    # every labelled patch is in the mean, under the stated density floor
    scored = gt[gt["support"] > 0]
    assert scored["nll"].notna().all() and (scored["nll"] <= 9.2104).all()
    assert gt[["auroc", "ap"]].dropna().apply(lambda c: c.between(0, 1)).all().all()
    # samples whose NLL is infinite: a whole count, at most the split's patches
    for split, g in gt.groupby("split"):
        inf = g.loc[g["class"] == "macro avg", "nll_infinite"]
        total = g.loc[g["class"] != "macro avg", "support"].sum()
        assert ((inf == inf.round()) & (inf >= 0) & (inf <= total)).all(), (split, inf)
    obst = pd.read_csv(results / "ivoa_obstacle_errors.csv")
    assert set(obst["method"]) == {"SGBM", "SGBM + introspection"}
    assert {"false_per_100m", "missed_per_100m", "drop_fp_at", "flag_fn_at"} <= set(obst)
    # the operating point was chosen under the configured price of a missed obstacle
    acted = obst[obst["method"] == "SGBM + introspection"]
    assert (acted["missed_cost"] == 5.0).all() and obst.loc[
        obst["method"] == "SGBM", "missed_cost"].isna().all()
    raw = obst[obst["method"] == "SGBM"].set_index("split")
    # The raw counts are the classification table's FP / FN support.
    for split in raw.index:
        sup = gt[gt["split"] == split].set_index("class")["support"]
        assert raw.loc[split, "false_obstacles"] == sup["FP"]
        assert raw.loc[split, "missed_obstacles"] == sup["FN"]
    for png in ("ivoa_confusion.png", "ivoa_qualitative.png", "ivoa_precision_recall.png"):
        assert (results / png).stat().st_size > 1000
    report = (results / "REPORT.md").read_text()
    assert "Introspective stereo depth (IVOA): patch classification" in report
    assert "ivoa_confusion.png" in report
    assert "obstacle errors before and after acting on introspection" in report
    if (results / "error_clusters.csv").exists():
        clusters = pd.read_csv(results / "error_clusters.csv")
        assert {"cluster", "size", "dominant_source", "purity"} <= set(clusters)
        assert (results / "error_clusters_tsne.png").exists()
        assert "clusters of predicted failures" in report


def test_ivoa_on_synthetic_boxes(tmp_path: Path) -> None:
    """The whole part on a tiny ray-cast dataset (no simulator needed)."""
    data = write_dataset(tmp_path / "data", n=6, w=96, h=72)
    run_cli(["experiment=ivoa", "profile=fast", f"paths.root={tmp_path}", "dataset=custom",
             f"dataset.root={data}", "dataset.train=[city/s000,city/s001]",
             "dataset.id_test=[city/s002]", "dataset.ood_test=[neighborhood/*]",
             "ivoa.introspection.epochs=1", "ivoa.introspection.samples_per_epoch=1000",
             "ivoa.clustering.max_points=100"], cwd=tmp_path)
    results = tmp_path / "results" / "fast" / "custom"  # not the simulated data's folder
    _check_results(results)
    work = tmp_path / "intermediate" / "fast" / "custom" / "ivoa"
    assert (work / "checkpoints" / "last.ckpt").exists()
    assert list((work / "label" / "train").glob("*.npz"))
    # Rerunning evaluate alone reads only what earlier stages wrote, and gives the same
    # tables to the byte (nothing it needs is recomputed differently)
    tables = ("ivoa_classification.csv", "ivoa_obstacle_errors.csv")
    before = {t: (results / t).read_bytes() for t in tables}
    run_cli(["experiment=ivoa", "profile=fast", f"paths.root={tmp_path}", "dataset=custom",
             f"dataset.root={data}", "dataset.train=[city/s000,city/s001]",
             "dataset.id_test=[city/s002]", "dataset.ood_test=[neighborhood/*]",
             "stages=[evaluate]", "mlflow.enabled=false"], cwd=tmp_path)
    assert {t: (results / t).read_bytes() for t in tables} == before


def test_ivoa_in_the_fast_paper_run(fast_run: Path) -> None:
    """The shared `experiment=paper profile=fast` run on simulated data (tests/conftest.py)."""
    results = fast_run / "results" / "fast"
    _check_results(results)
    assert (results / "error_clusters.csv").exists()
    _check_conformal_sets(results)


def _check_conformal_sets(results: Path) -> None:
    """Class-conditional sets calibrated on the fast profile's held-out session: every
    level and test split, a row per true class present and an `all` row."""
    df = pd.read_csv(results / "ivoa_conformal_sets.csv")
    assert set(df["split"]) == {"ID", "OOD"} and set(df["level"]) == {0.8, 0.9, 0.95}
    assert (df["calibration_patches"] > 100).all()
    assert df[["coverage", "singleton_share", "empty_share"]].apply(
        lambda c: c.between(0, 1)).all().all()
    assert df["mean_set_size"].between(0, 4).all()
    for (split, level), g in df.groupby(["split", "level"]):
        cls = g[g["class"] != "all"]
        total = g.loc[g["class"] == "all", "support"].iloc[0]
        assert cls["support"].sum() == total, (split, level)
        # the pooled coverage is the support-weighted mean of the classes'
        pooled = g.loc[g["class"] == "all", "coverage"].iloc[0]
        assert abs((cls["coverage"] * cls["support"]).sum() / total - pooled) < 1e-9
    # a higher level never gives smaller sets
    sizes = df[df["class"] == "all"].sort_values("level").groupby("split")["mean_set_size"]
    assert all(s.is_monotonic_increasing for _, s in sizes)
    assert "conformal sets over the patch classes" in (results / "REPORT.md").read_text()
