"""Training: a killed fit resumes from its checkpoint to the uninterrupted fit's weights;
checkpoints of another config are never reused; 2-process DDP on the CPU (gloo)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import lightning as L  # noqa: N812
import pytest
import torch

sys.path.insert(0, str(Path(__file__).parent))
import su_train_script  # noqa: E402

from ipr_exp.contracts.checkpoints import load_net_checkpoint  # noqa: E402
from ipr_exp.perception.stereo_net import GANetLike  # noqa: E402
from ipr_exp.training.datasets import CropDataset, seeded_loader  # noqa: E402
from ipr_exp.training.stereo_module import StereoNetModule  # noqa: E402
from ipr_exp.training.trainer import fingerprint, fit_resumable  # noqa: E402

SCRIPT = Path(su_train_script.__file__)


def _epoch(ckpt: Path) -> int:
    return int(torch.load(ckpt, map_location="cpu", weights_only=False)["epoch"])


def test_killed_training_resumes_from_its_checkpoint(tmp_path: Path) -> None:
    out = tmp_path / "fit"
    proc = subprocess.Popen([sys.executable, str(SCRIPT), str(out), "6", "0.3"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    last = out / "last.ckpt"
    deadline = time.time() + 120
    try:
        while time.time() < deadline:  # wait for the first epoch's checkpoint
            if last.exists() and proc.poll() is None:
                time.sleep(0.5)  # let the write finish
                break
            assert proc.poll() is None, "training ended before it could be killed"
            time.sleep(0.2)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    assert not (out / "done").exists()
    killed_at = _epoch(last)
    assert killed_at < 5
    module = su_train_script.main(out, 6, 0.0, ddp=False)
    start_epoch = int((out / "start_rank0.txt").read_text().split()[0])
    assert start_epoch == killed_at + 1  # resumed, not restarted
    assert (out / "done").exists() and _epoch(last) == 5
    net = load_net_checkpoint(last, GANetLike, su_train_script.TINY)
    for a, b in zip(net.state_dict().values(), module.net.state_dict().values(), strict=True):
        torch.testing.assert_close(a, b)
    # a finished fit is not repeated
    (out / "start_rank0.txt").unlink()
    su_train_script.main(out, 6, 0.0, ddp=False)
    assert not (out / "start_rank0.txt").exists()


def test_two_process_ddp_on_cpu(tmp_path: Path) -> None:
    out = tmp_path / "ddp"
    proc = subprocess.run([sys.executable, str(SCRIPT), str(out), "2", "0", "ddp"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    starts = sorted(p.read_text() for p in out.glob("start_rank*.txt"))
    assert starts == ["0 2", "0 2"]  # both ranks trained, world size 2
    assert (out / "done").exists() and _epoch(out / "last.ckpt") == 1


class _Kill(L.Callback):
    """Stands in for a kill between two epochs (after the checkpoint of ``epoch - 1``)."""

    def __init__(self, epoch: int) -> None:
        self.epoch = epoch

    def on_train_epoch_start(self, trainer: L.Trainer, module: L.LightningModule) -> None:
        if trainer.current_epoch == self.epoch:
            raise RuntimeError("killed")


def _fit(out: Path, epochs: int, stamp: str = "s", lr: float = 1e-3,
         callbacks: list | None = None) -> StereoNetModule:
    torch.manual_seed(0)
    module = StereoNetModule(su_train_script.TINY, lr=lr)
    ds = CropDataset(su_train_script.tiny_data().arrays, (16, 16), length=8)
    loader = seeded_loader(ds, batch_size=2, seed=0)
    return fit_resumable(module, loader, su_train_script.settings(False), epochs, out, seed=0,
                         callbacks=callbacks, stamp=stamp)


def test_a_resumed_fit_ends_with_the_weights_of_an_uninterrupted_one(tmp_path: Path) -> None:
    # dropout, random crops, augmentation and the one-cycle schedule all continue where
    # the killed fit stopped (RNG state and sampler epoch are in the checkpoint)
    whole = _fit(tmp_path / "whole", 4)
    with pytest.raises(RuntimeError, match="killed"):
        _fit(tmp_path / "resumed", 4, callbacks=[_Kill(2)])
    assert _epoch(tmp_path / "resumed" / "last.ckpt") == 1
    resumed = _fit(tmp_path / "resumed", 4)
    for (name, a), b in zip(whole.net.state_dict().items(),
                            resumed.net.state_dict().values(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0, msg=name)


def test_checkpoints_of_another_config_are_not_reused(tmp_path: Path,
                                                      caplog: pytest.LogCaptureFixture) -> None:
    first = _fit(tmp_path / "fit", 2, stamp="lr=0.001")
    again = _fit(tmp_path / "fit", 2, stamp="lr=0.001")  # same fingerprint: loaded
    for a, b in zip(first.net.parameters(), again.net.parameters(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    with caplog.at_level("WARNING"):
        other = _fit(tmp_path / "fit", 2, stamp="lr=0.5", lr=0.5)
    assert "another config, data or seed" in caplog.text
    # the fit folds the trainer's settings into the stamp it was given
    assert (tmp_path / "fit" / "fingerprint.txt").read_text().strip() == fingerprint(
        "lr=0.5", su_train_script.settings(False).stamp_fields())
    diff = max(float((a - b).abs().max()) for a, b in
               zip(first.net.parameters(), other.net.parameters(), strict=True))
    assert diff > 1e-3  # retrained with the new learning rate, not the old weights
