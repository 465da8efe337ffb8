"""Same config + seed = same numbers, for the learned-stereo part's trained artefacts."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import torch
from helpers import run_cli

sys.path.insert(0, str(Path(__file__).parent))
from test_su_pipeline import TINY  # noqa: E402


def _run(root: Path, data: Path, seed: int) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    run_cli(["experiment=stereo_uncertainty", "profile=fast", f"paths.root={root}",
             f"seed={seed}", "dataset.generate=false", f"dataset.root={data}",
             "dataset.train=[city/s000,city/s001]", "dataset.id_test=[city/s002]",
             "dataset.ood_test=[neighborhood/*]", "stages=[perceive,label,train]",
             "stereo_uncertainty.schedule.calibration_frames=2",
             "stereo_uncertainty.schedule.introspection_members=2", *TINY], cwd=root)
    return root / "intermediate" / "fast" / "stereo_uncertainty"


def _arrays(work: Path) -> dict[str, np.ndarray]:
    out = {}
    for npz in sorted((work / "perceive").glob("*.npz")):
        with np.load(npz) as z:
            out.update({f"{npz.stem}/{k}": z[k] for k in z.files})
    for ckpt in sorted(work.glob("*/member*/last.ckpt")):
        state = torch.load(ckpt, map_location="cpu", weights_only=False)["state_dict"]
        out.update({f"{ckpt.parent.parent.name}/{ckpt.parent.name}/{k}": v.numpy()
                    for k, v in state.items()})
    return out


def test_same_seed_same_numbers_other_seed_other_numbers(stereo_root: Path,
                                                         tmp_path: Path) -> None:
    a = _arrays(_run(tmp_path / "a", stereo_root, 3))
    b_work = _run(tmp_path / "b", stereo_root, 3)
    b = _arrays(b_work)
    assert a.keys() == b.keys() and "calibration/mc_var" in a
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    calib = [json.loads((w / "train" / "method_states.json").read_text())
             for w in (tmp_path / "a" / "intermediate" / "fast" / "stereo_uncertainty",
                       b_work)]
    assert calib[0] == calib[1]
    c = _arrays(_run(tmp_path / "c", stereo_root, 4))
    assert not np.array_equal(a["id_test/f_disp"], c["id_test/f_disp"])
    assert not np.array_equal(a["calibration/mc_var"], c["calibration/mc_var"])
