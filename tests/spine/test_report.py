"""REPORT.md gathers what exists and puts the paper's numbers beside ours."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ipr_exp.report.paper_numbers import FAILURE_PREDICTION_ID
from ipr_exp.report.tables import write_table
from ipr_exp.stages.report import build_report


def test_report_shows_ours_beside_the_paper(tmp_path: Path) -> None:
    ours = FAILURE_PREDICTION_ID.copy()
    ours["nll"] = [-0.1, -0.2, -0.3, -0.4, -0.5]
    write_table(ours, tmp_path, "failure_prediction_id")
    (tmp_path / "failure_reliability.png").write_bytes(b"\x89PNG")
    (tmp_path / "misc.png").write_bytes(b"\x89PNG")
    text = build_report(tmp_path, "fast")
    section = text.split("## Learned stereo: failure prediction, in distribution")[1]
    assert "-0.3000" in section            # ours
    assert "-0.8717" in section            # the paper's IPr NLL
    assert "![failure_reliability](failure_reliability.png)" in section
    assert "![misc](misc.png)" in text.split("## Other figures")[1]
    assert "`slam_aggregate`" in text.split("## Not produced yet")[1]


def test_write_table_writes_csv_and_markdown(tmp_path: Path) -> None:
    df = pd.DataFrame({"method": ["IPr"], "nll": [-0.87171]})
    csv = write_table(df, tmp_path, "t")
    assert pd.read_csv(csv).equals(df)
    assert "-0.8717" in (tmp_path / "t.md").read_text()


def _stamp(data_hash: str, dataset: str = "sim") -> dict:
    return {"stage": "ivoa/evaluate", "dataset": dataset, "data_root": "simdata/x",
            "data_hash": data_hash, "config_hash": "c0ffee", "git_commit": "0123456789abc",
            "git_dirty": "false", "mlflow_run": "r", "written": "2026-01-01T00:00:00"}


def test_report_says_which_data_made_each_table_and_when_they_differ(tmp_path: Path) -> None:
    """Issue 13 item 4: a report never mixes tables of different data without saying so."""
    import json

    df = pd.DataFrame({"class": ["FP"], "f1": [0.5]})
    write_table(df, tmp_path, "ivoa_classification")
    write_table(df, tmp_path, "dataset_summary")
    write_table(df, tmp_path, "slam_aggregate")
    (tmp_path / "ivoa_confusion.png").write_bytes(b"\x89PNG")
    prov = {"ivoa_classification.csv": _stamp("aaaa"), "dataset_summary.csv": _stamp("aaaa"),
            "ivoa_confusion.png": _stamp("bbbb", "custom")}
    (tmp_path / "provenance.json").write_text(json.dumps(prov))
    text = build_report(tmp_path, "fast")
    assert "come from different data" not in text  # the figure is not a table
    ivoa = text.split("## Introspective stereo depth (IVOA): patch classification")[1]
    assert "data `sim` (hash `aaaa`" in ivoa and "commit `0123456789`" in ivoa
    assert "`ivoa_confusion.png` comes from other data" in ivoa
    assert "Provenance: not recorded" in text.split("## IV-SLAM vs ORB-SLAM: aggregate")[1]

    prov["dataset_summary.csv"] = _stamp("cccc", "custom")
    (tmp_path / "provenance.json").write_text(json.dumps(prov))
    text = build_report(tmp_path, "fast")
    warning = text.split("## Read this first: these tables come from different data")[1]
    warning = warning.split("\n## ")[0]
    assert "`sim aaaa`: `ivoa_classification`" in warning
    assert "`custom cccc`: `dataset_summary`" in warning


def test_a_rise_in_missed_obstacles_is_never_called_an_improvement() -> None:
    """Issue 30, item 5: false and missed obstacles are read apart; the total falls here
    (1000 -> 300) while missed obstacles rise, and the report says so."""
    import pandas as pd

    from ipr_exp.report.obstacle_verdicts import obstacle_verdicts

    df = pd.DataFrame([
        {"split": "ID", "reference": "ground_truth", "method": "SGBM",
         "false_per_100m": 900.0, "missed_per_100m": 100.0},
        {"split": "ID", "reference": "ground_truth", "method": "SGBM + introspection",
         "false_per_100m": 150.0, "missed_per_100m": 150.0},
        {"split": "OOD", "reference": "ground_truth", "method": "SGBM",
         "false_per_100m": 400.0, "missed_per_100m": 200.0},
        {"split": "OOD", "reference": "ground_truth", "method": "SGBM + introspection",
         "false_per_100m": 300.0, "missed_per_100m": 180.0}])
    lines = [ln for ln in obstacle_verdicts(df) if ln.startswith("- ")]
    assert len(lines) == 2
    assert "100 -> 150 (+50 %)" in lines[0] and "not an improvement" in lines[0]
    assert "not an improvement" not in lines[1] and "no more of the other" in lines[1]
    assert "Priced" not in lines[0]  # no missed_cost column: no priced sentence


def test_fewer_missed_but_more_false_obstacles_is_read_as_a_trade_with_its_price() -> None:
    import pandas as pd

    from ipr_exp.report.obstacle_verdicts import obstacle_verdicts

    df = pd.DataFrame([
        {"split": "ID", "method": "SGBM", "false_per_100m": 100.0, "missed_per_100m": 50.0,
         "missed_cost": float("nan")},
        {"split": "ID", "method": "SGBM + introspection", "false_per_100m": 140.0,
         "missed_per_100m": 40.0, "missed_cost": 5.0}])
    (line,) = [ln for ln in obstacle_verdicts(df) if ln.startswith("- ")]
    assert "at the price of more false ones" in line
    assert "= 5 false ones): 350 -> 340 (-3 %)" in line


def test_pipeline_status_reads_in_the_chains_order_and_not_as_a_running_report(
        tmp_path: Path) -> None:
    import json

    status = {"evaluate": {"ivoa": {"state": "done", "seconds": 3.0}},
              "report": {"shared": {"state": "running", "seconds": 0.0}},
              "simulate": {"shared": {"state": "done", "seconds": 9.0}},
              "train": {"ivoa": {"state": "failed", "seconds": 1.0}}}
    (tmp_path / "pipeline_status.json").write_text(json.dumps(status))
    section = build_report(tmp_path, "fast").split("## Pipeline status")[1].split("##")[0]
    rows = [line.split("|")[1].strip() for line in section.splitlines()
            if line.startswith("| ") and "stage" not in line]
    assert rows == ["simulate", "train", "evaluate", "report"]
    assert "writing this report" in section and "running" not in section
    assert "failed" in section


def test_an_unsealed_test_split_is_marked_beside_its_tables_at_its_seeds_only(
        tmp_path: Path) -> None:
    """Issue 30, item 3: a test split changed after its results were read is recorded in
    the profile (``unsealed_tests``), and REPORT.md says so beside its tables."""
    from helpers import compose_cfg

    ours = FAILURE_PREDICTION_ID.copy()
    write_table(ours, tmp_path, "failure_prediction_id")
    write_table(ours, tmp_path, "failure_prediction_ood")
    unsealed = {"id_test": {"seeds": [0], "why": "s003 was redesigned"}}
    text = build_report(tmp_path, "default", unsealed, 0)
    id_section = text.split("## Learned stereo: failure prediction, in distribution")[1]
    assert "Not a sealed test at seed 0" in id_section.split("##")[0]
    assert "s003 was redesigned" in id_section.split("##")[0]
    ood_section = text.split("## Learned stereo: failure prediction, out of distribution")[1]
    assert "Not a sealed test" not in ood_section.split("##")[0]
    assert "Not a sealed test" not in build_report(tmp_path, "default", unsealed, 1)
    # the default profile records its redesigned ID session
    cfg = compose_cfg([])
    assert list(cfg.profile.unsealed_tests.id_test.seeds) == [0]
    assert "s003" in cfg.profile.unsealed_tests.id_test.why
    assert not compose_cfg(["profile=fast"]).profile.unsealed_tests
