"""End to end on the simulator, read from the shared ``experiment=paper profile=fast`` run."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from su_checks import check_method_comparisons, check_results  # noqa: E402


@pytest.mark.slow
def test_stereo_uncertainty_in_the_fast_paper_run(fast_run: Path) -> None:
    check_results(fast_run / "results" / "fast")
    check_method_comparisons(fast_run / "results" / "fast")
