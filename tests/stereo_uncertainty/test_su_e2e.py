"""End to end on the simulator: ``ipr-exp experiment=stereo_uncertainty profile=fast``."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest
from helpers import run_cli

sys.path.insert(0, str(Path(__file__).parent))
from su_checks import check_results  # noqa: E402


def _sim_available() -> bool:
    try:
        return importlib.util.find_spec("ipr_exp.sim.generator") is not None
    except ImportError:
        return False


@pytest.mark.slow
@pytest.mark.skipif(not _sim_available(),
                    reason="ipr_exp.sim.generator cannot be imported: no simulator to render "
                           "the fast dataset (tests/stereo_uncertainty/test_su_pipeline.py "
                           "covers the part on hand-made data)")
def test_stereo_uncertainty_fast_end_to_end(tmp_path: Path) -> None:
    run_cli(["experiment=stereo_uncertainty", "profile=fast", f"paths.root={tmp_path}"],
            cwd=tmp_path)
    check_results(tmp_path / "results" / "fast")
