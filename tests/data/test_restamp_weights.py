"""scripts/restamp_stereo_weights.py: the committed weights follow a dataset only when its
fit sessions are byte for byte the frames they were trained on."""

from __future__ import annotations

import json
import runpy
import sys
from pathlib import Path

import pytest
from data_builders import rgb, write_rgb_png, write_sim_sequence
from helpers import REPO

from ipr_exp.data.frame_stack import load_frames
from ipr_exp.data.sim_format import load_sequence
from ipr_exp.training.stereo_members import training_data_id

SCRIPT = REPO / "scripts" / "restamp_stereo_weights.py"
FIT = ["city/s000", "city/s001"]


def _dataset(root: Path, config_hash: str) -> Path:
    for s in FIT:
        write_sim_sequence(root / s, meta_overrides={"config_hash": config_hash})
    return root


def _fit_id(root: Path) -> str:
    seqs = [load_sequence(root / s) for s in FIT]
    return training_data_id(load_frames(seqs, 2, need_supervisory=False), seqs)


def _weights(folder: Path, data_hash: str) -> Path:
    folder.mkdir(parents=True)
    prov = {"data_hash": data_hash, "fit_sessions": FIT,
            "config": {"schedule": {"train_frames_per_session": 2}}}
    (folder / "provenance.json").write_text(json.dumps(prov))
    return folder


def _run(capsys, monkeypatch, *args: object) -> tuple[int, str]:
    """(exit status, stderr) of the script's main, run in this process."""
    monkeypatch.setattr(sys, "argv", [str(SCRIPT), *map(str, args), "--why", "test"])
    status = runpy.run_path(str(SCRIPT), run_name="restamp")["main"]()
    return status, capsys.readouterr().err


@pytest.fixture
def datasets(tmp_path: Path) -> tuple[Path, Path, Path]:
    old = _dataset(tmp_path / "old", "aaaa")
    new = _dataset(tmp_path / "new", "bbbb")
    return old, new, _weights(tmp_path / "weights", _fit_id(old))


def test_same_frames_under_a_new_config_hash_are_restamped(datasets, capsys,
                                                            monkeypatch) -> None:
    old, new, weights = datasets
    assert _fit_id(old) != _fit_id(new)  # the config hash alone changes the id
    status, err = _run(capsys, monkeypatch, old, new, "--weights", weights)
    assert status == 0, err
    prov = json.loads((weights / "provenance.json").read_text())
    assert prov["data_hash"] == _fit_id(new)
    assert prov["data_hash_history"][0]["data_hash"] == _fit_id(old)
    assert "metrics" not in prov["data_hash_history"][0]


def test_accuracy_measured_on_the_old_data_moves_into_the_history(datasets, capsys,
                                                                  monkeypatch) -> None:
    """Issue 30, item 6: what was once edited by hand is the script's job."""
    old, new, weights = datasets
    path = weights / "provenance.json"
    prov = json.loads(path.read_text())
    prov["metrics"] = {"perception_accuracy": [{"method": "GA-Net-like", "epe_px": 0.8}]}
    path.write_text(json.dumps(prov))
    status, err = _run(capsys, monkeypatch, old, new, "--weights", weights)
    assert status == 0, err
    prov = json.loads(path.read_text())
    assert "metrics" not in prov
    (entry,) = prov["data_hash_history"]
    assert entry["metrics"]["perception_accuracy"][0]["epe_px"] == 0.8
    assert entry["metrics_note"] == "F's accuracy as measured on the old dataset"


def test_a_changed_fit_frame_is_refused(datasets, capsys, monkeypatch) -> None:
    old, new, weights = datasets
    write_rgb_png(new / "city/s001/image_2/000001.png", rgb(7))
    before = (weights / "provenance.json").read_text()
    status, err = _run(capsys, monkeypatch, old, new, "--weights", weights)
    assert status == 2 and "city/s001: its files differ" in err
    assert (weights / "provenance.json").read_text() == before


def test_an_old_folder_that_is_not_the_weights_data_is_refused(datasets, capsys,
                                                               monkeypatch) -> None:
    old, new, weights = datasets
    status, err = _run(capsys, monkeypatch, new, new, "--weights", weights)
    assert status == 2 and "not the dataset they were trained on" in err
