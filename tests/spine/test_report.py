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
