"""Progress off a terminal: plain log lines, never a bar."""

from __future__ import annotations

import logging

import pytest

from ipr_exp.progress import Progress, progress


def test_off_a_terminal_progress_is_log_lines(caplog: pytest.LogCaptureFixture,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    caplog.set_level(logging.INFO, logger="ipr_exp.progress")
    with Progress(4, "render", "frame", every_s=0.0) as bar:
        for _ in range(4):
            bar.update(1)
    lines = [r.getMessage() for r in caplog.records]
    assert lines[-1] == "render: 4/4 frame" and len(lines) == 5  # 4 updates + the close
    assert list(progress(range(3), "F", "batch")) == [0, 1, 2]
    assert caplog.records[-1].getMessage() == "F: 3/3 batch"
    assert "\r" not in capsys.readouterr().err


def test_disabled_progress_says_nothing(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO, logger="ipr_exp.progress")
    with Progress(2, "quiet", enabled=False) as bar:
        bar.update(2)
    assert not caplog.records and bar.done == 2
