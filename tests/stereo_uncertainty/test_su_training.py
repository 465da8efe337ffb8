"""Training: a killed fit resumes from its checkpoint; 2-process DDP on the CPU (gloo)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
import su_train_script  # noqa: E402

from ipr_exp.perception.stereo_net import GANetLike, load_net_checkpoint  # noqa: E402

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
