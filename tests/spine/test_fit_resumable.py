"""The one fit routine: a checkpoint every epoch, resumed after kill -9 with the same final
weights, the trainer's settings in every fingerprint, corrupt checkpoints set aside."""

from __future__ import annotations

import ast
import logging
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import lightning as L
import pytest
import torch

from ipr_exp.safe_files import load_torch
from ipr_exp.training.trainer import LAST, TrainerSettings, fit_resumable

SCRIPT = Path(__file__).with_name("fit_kill_script.py")
SRC = Path(__file__).resolve().parents[2] / "src" / "ipr_exp"


def _run(kind: str, ckpt: Path, epochs: int, pause: float, out: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(SCRIPT), kind, str(ckpt), str(epochs),
                             str(pause), str(out), str(torch.get_num_threads())],
                            stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT)


def _epoch_of(last: Path) -> int:
    try:
        return int(load_torch(last)["epoch"])
    except Exception:  # noqa: BLE001 (not there yet)
        return -1


@pytest.mark.parametrize("kind", ["patch_classifier", "costmap"])
def test_a_fit_killed_mid_way_resumes_to_the_same_weights(tmp_path: Path, kind: str) -> None:
    """A real kill -9 of a fitting process after its first epoch's checkpoint; the rerun
    (here in-process) ends with the uninterrupted fit's weights, bit for bit."""
    import fit_kill_script as script

    epochs = 3
    (tmp_path / "full").mkdir()
    (tmp_path / "cut").mkdir()
    cut = _run(kind, tmp_path / "cut" / "ckpt", epochs, 1.5, tmp_path / "cut.npy")
    last = tmp_path / "cut" / "ckpt" / LAST
    deadline = time.time() + 240
    while _epoch_of(last) < 0 and time.time() < deadline and cut.poll() is None:
        time.sleep(0.2)
    cut.send_signal(signal.SIGKILL)
    cut.wait()
    killed_at = _epoch_of(last)
    assert 0 <= killed_at < epochs - 1, f"killed after epoch {killed_at}"
    assert not (tmp_path / "cut.npy").exists()
    fit = script.fit_patch_classifier if kind == "patch_classifier" else script.fit_costmap
    resumed = fit(tmp_path / "cut" / "ckpt", epochs, 0.0)
    assert _epoch_of(last) == epochs - 1
    full = fit(tmp_path / "full" / "ckpt", epochs, 0.0)
    assert torch.equal(full, resumed)


class _Tiny(L.LightningModule):
    def __init__(self) -> None:
        super().__init__()
        self.w = torch.nn.Linear(2, 1)

    def training_step(self, batch, _):  # noqa: ANN001, ANN202
        return (self.w(batch[0]) - 1).pow(2).mean()

    def configure_optimizers(self):  # noqa: ANN202
        return torch.optim.SGD(self.parameters(), lr=0.1)


def _fit(folder: Path, settings: TrainerSettings, epochs: int = 2) -> _Tiny:
    torch.manual_seed(0)
    module = _Tiny()
    loader = torch.utils.data.DataLoader(
        torch.utils.data.TensorDataset(torch.randn(8, 2, generator=torch.Generator()
                                                   .manual_seed(1))), batch_size=4)
    return fit_resumable(module, loader, settings, epochs, folder, seed=0, stamp="same data")


def test_a_trainer_setting_that_can_change_weights_retrains(tmp_path: Path,
                                                            caplog: pytest.LogCaptureFixture
                                                            ) -> None:
    """(and Lightning's warning about a non-empty folder, always our own files, is gone)"""
    folder = tmp_path / "fit"
    first = _fit(folder, TrainerSettings())
    with caplog.at_level(logging.INFO, "ipr_exp.training.trainer"):
        _fit(folder, TrainerSettings(log_every_n_steps=3))  # cosmetic: reused
        assert "training finished earlier" in caplog.text
        caplog.clear()
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            again = _fit(folder, TrainerSettings(precision="64-true"))
        assert "retraining from scratch" in caplog.text
    assert not [w for w in seen if "exists and is not empty" in str(w.message)]
    assert again.w.weight.dtype == torch.float64 and first.w.weight.dtype == torch.float32


def test_a_corrupt_last_checkpoint_is_set_aside_and_the_part_trains_again(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    ref = _fit(tmp_path / "ref", TrainerSettings())
    folder = tmp_path / "fit"
    _fit(folder, TrainerSettings())
    last = folder / LAST
    last.write_bytes(last.read_bytes()[:200])  # a broken copy
    with caplog.at_level(logging.WARNING, "ipr_exp.training.trainer"):
        redo = _fit(folder, TrainerSettings())
    lines = [r.getMessage() for r in caplog.records if "corrupt" in r.getMessage()]
    assert len(lines) == 1 and str(last) in lines[0] and "\n" not in lines[0]
    assert (folder / (LAST + ".corrupt")).exists() and _epoch_of(last) == 1
    assert torch.equal(ref.w.weight, redo.w.weight)


def test_every_fit_goes_through_fit_resumable_with_a_stamp() -> None:
    """One fit routine: no Lightning Trainer is built or fitted elsewhere, and every part
    names what made its weights (the routine adds the trainer's settings)."""
    bad = []
    for path in SRC.rglob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if not isinstance(node, ast.Call):
                continue
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
            rel = str(path.relative_to(SRC))
            if name == "Trainer" and rel != "training/trainer.py":
                bad.append(f"{rel}:{node.lineno} builds a Trainer")
            if name == "build" and rel != "training/trainer.py" and any(
                    k.arg == "save_top_k" for k in node.keywords):
                bad.append(f"{rel}:{node.lineno} builds a trainer outside fit_resumable")
            if name == "fit_resumable" and not any(k.arg == "stamp" for k in node.keywords):
                bad.append(f"{rel}:{node.lineno} fits without a stamp")
    assert not bad, bad


def test_a_fit_resumed_in_a_moved_folder_keeps_writing_its_last_checkpoint(
        tmp_path: Path) -> None:
    """A project folder moved between a kill and the resume: Lightning saw last.ckpt as
    another callback's and wrote last-v1.ckpt, so last.ckpt stayed at the epoch before
    the move (the next resume lost the epochs in between)."""
    import shutil

    from ipr_exp.training.trainer import DONE

    ref = _fit(tmp_path / "ref", TrainerSettings(), epochs=3)
    first = tmp_path / "before"
    _fit(first, TrainerSettings(), epochs=1)
    (first / DONE).unlink()  # as if killed after its first epoch
    moved = tmp_path / "after"
    shutil.move(str(first), str(moved))
    resumed = _fit(moved, TrainerSettings(), epochs=3)
    assert not list(moved.glob("last-v*.ckpt"))
    assert _epoch_of(moved / LAST) == 2
    assert torch.equal(ref.w.weight, resumed.w.weight)
