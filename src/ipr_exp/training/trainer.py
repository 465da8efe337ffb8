"""Lightning trainer settings from config (``conf/trainer/*.yaml``) and a resumable fit.

One place builds every ``lightning.Trainer`` so that scaling out is a config switch
(``trainer=ddp``: Lightning's own DDP strategy, several GPUs or CPU processes) and every
fit is checkpointed into the part's work folder and resumed from ``last.ckpt`` after a
kill.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import random
import shutil
import warnings
from pathlib import Path
from typing import Annotated, Any

import lightning as L  # noqa: N812
import numpy as np
import torch
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.plugins.io import TorchCheckpointIO
from torch.utils.data import DataLoader

from ipr_exp.atomic_io import atomic_write_text
from ipr_exp.contracts.ranges import Count, Range, Size
from ipr_exp.safe_files import CorruptFileError, check_torch

log = logging.getLogger(__name__)

LAST = "last.ckpt"
DONE = "done"
FINGERPRINT = "fingerprint.txt"
#: where a checkpoint that cannot be read is moved before the part trains again
SET_ASIDE = ".corrupt"

#: The checkpoint folder is ours: it holds the fingerprint and done marker next to
#: Lightning's files, and a resumed fit finds its own last.ckpt there. Lightning's warning
#: about a non-empty folder is then always about our own files.
OWN_FOLDER_WARNING = r"Checkpoint directory .* exists and is not empty"


class AtomicCheckpointIO(TorchCheckpointIO):
    """Lightning writes a checkpoint in place, so a kill during the write leaves half a
    ``last.ckpt``; this writes a sibling file and renames it over the old one."""

    def save_checkpoint(self, checkpoint: dict[str, Any], path: Any,
                        storage_options: Any | None = None) -> None:
        path = Path(path)
        partial = path.with_name(path.name + ".partial")
        super().save_checkpoint(checkpoint, partial, storage_options)
        os.replace(partial, path)


def fingerprint(*parts: Any) -> str:
    """A short hash of what makes a fit: config dicts, seeds and the training arrays.

    A checkpoint is only reused by a fit with the same fingerprint; numpy arrays are
    hashed by content, everything else through its sorted JSON form.
    """
    h = hashlib.sha256()
    for part in parts:
        if isinstance(part, np.ndarray):
            h.update(str((part.dtype, part.shape)).encode())
            h.update(np.ascontiguousarray(part).tobytes())
        else:
            h.update(json.dumps(part, sort_keys=True, default=str).encode())
    return h.hexdigest()[:16]


class RngState(L.Callback):
    """Keeps the global RNGs (dropout masks, random crops, augmentation) and the training
    loader's own generator (a shuffle carried across epochs) in every checkpoint and
    restores them on resume, so a fit resumed after a kill draws what the uninterrupted
    fit drew and ends with the same weights."""

    def __init__(self, loader_generator: torch.Generator | None = None) -> None:
        self.loader_generator = loader_generator

    def state_dict(self) -> dict[str, Any]:
        # tensors and plain lists only: Lightning reloads checkpoints with weights_only
        name, keys, pos, has_gauss, gauss = np.random.get_state()
        version, internal, gauss_next = random.getstate()
        state = {"torch": torch.get_rng_state(),
                 "numpy": [name, torch.from_numpy(keys.astype(np.int64)), int(pos),
                           int(has_gauss), float(gauss)],
                 "python": [int(version), list(internal), gauss_next]}
        if self.loader_generator is not None:
            state["loader"] = self.loader_generator.get_state()
        return state

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        if self.loader_generator is not None and "loader" in state_dict:
            self.loader_generator.set_state(state_dict["loader"])
        torch.set_rng_state(state_dict["torch"])
        name, keys, pos, has_gauss, gauss = state_dict["numpy"]
        np.random.set_state((name, keys.numpy().astype(np.uint32), pos, has_gauss, gauss))
        version, internal, gauss_next = state_dict["python"]
        random.setstate((version, tuple(internal), gauss_next))


class TrainerSettings:
    """What a ``lightning.Trainer`` needs besides the epochs: devices and strategy.

    ``strategy``: ``auto`` (one device) or a Lightning strategy name. ``ddp_spawn``
    starts its worker processes inside ``fit``, which is what a multi-stage pipeline
    needs (``ddp`` would re-launch the whole command); ``ddp`` suits jobs launched by
    torchrun or SLURM. ``process_group_backend``: ``gloo`` for CPU processes, ``nccl``
    for GPUs, or null for Lightning's choice. ``deterministic``: true for bitwise-
    reproducible CPU runs; ``warn`` on GPUs (trilinear upsampling has no deterministic
    CUDA backward).
    """

    def __init__(self, accelerator: str = "cpu", devices: Annotated[int | str, Range(1)] = 1,
                 num_nodes: Count = 1,
                 strategy: str = "auto", process_group_backend: str | None = None,
                 precision: str = "32-true", deterministic: bool | str = True,
                 log_every_n_steps: Count = 10, enable_progress_bar: bool = False,
                 num_threads: Size = 0) -> None:
        self.accelerator, self.devices, self.num_nodes = accelerator, devices, int(num_nodes)
        self.strategy, self.process_group_backend = strategy, process_group_backend
        self.precision, self.deterministic = precision, deterministic
        self.log_every_n_steps = int(log_every_n_steps)
        self.enable_progress_bar = bool(enable_progress_bar)
        self.num_threads = int(num_threads)

    #: settings that do not change what a fit computes (left out of its fingerprint)
    COSMETIC = ("log_every_n_steps", "enable_progress_bar")

    def stamp_fields(self) -> dict[str, Any]:
        """The settings that can change a fit's weights (devices, strategy, precision,
        determinism, threads): part of every fit's fingerprint."""
        return {k: v for k, v in sorted(vars(self).items()) if k not in self.COSMETIC}

    def _strategy(self) -> Any:
        if self.strategy == "ddp_spawn":
            # tensors go to the spawned workers through shared memory; passing file
            # descriptors fails in some containers ("unable to resize file"), files do not
            torch.multiprocessing.set_sharing_strategy("file_system")
        if self.strategy in ("ddp", "ddp_spawn") and self.process_group_backend:
            from lightning.pytorch.strategies import DDPStrategy

            start = "spawn" if self.strategy == "ddp_spawn" else "popen"
            return DDPStrategy(process_group_backend=self.process_group_backend,
                               start_method=start)
        return self.strategy

    def build(self, max_epochs: int, ckpt_dir: Path, logger: Any = False,
              callbacks: list[Any] | None = None, save_top_k: int = 1,
              batches: int | None = None) -> L.Trainer:
        """The one place a ``lightning.Trainer`` is made, for every learned part (stereo
        members, pixel nets, patch classifier, cost-map net): ``last.ckpt`` in ``ckpt_dir``
        after every epoch (plus the newest epoch's file unless ``save_top_k=0``).
        ``batches`` per epoch, when known, caps the logging interval (an epoch shorter
        than it would log nothing, and Lightning warns)."""
        if self.num_threads > 0:
            torch.set_num_threads(self.num_threads)
        if save_top_k == 0:
            # Lightning writes last.ckpt only after a top-k save: with no epoch files kept,
            # the top-1 file itself is last.ckpt, replaced after every epoch
            ckpt = ModelCheckpoint(dirpath=str(ckpt_dir), filename=Path(LAST).stem,
                                   save_top_k=1, every_n_epochs=1, save_last=False,
                                   enable_version_counter=False)
        else:
            # no version counter: a fit resumed in a moved folder (another project root)
            # found last.ckpt "not its own" and wrote last-v1.ckpt, leaving last.ckpt at
            # the epoch before the move for the next resume
            ckpt = ModelCheckpoint(dirpath=str(ckpt_dir), filename="epoch{epoch:03d}",
                                   auto_insert_metric_name=False, save_last=True,
                                   every_n_epochs=1, save_top_k=save_top_k,
                                   enable_version_counter=False)
        return L.Trainer(plugins=[AtomicCheckpointIO()],
            accelerator=self.accelerator, devices=self.devices, num_nodes=self.num_nodes,
            strategy=self._strategy(), precision=self.precision,
            deterministic=self.deterministic, max_epochs=int(max_epochs),
            logger=logger, callbacks=[ckpt, *(callbacks or [])],
            default_root_dir=str(ckpt_dir),
            log_every_n_steps=max(1, min(self.log_every_n_steps, batches or
                                         self.log_every_n_steps)),
            check_val_every_n_epoch=1, enable_progress_bar=self.enable_progress_bar,
            enable_model_summary=False,
            num_sanity_val_steps=0)


def discard_stale_checkpoints(ckpt_dir: Path, stamp: str | None) -> None:
    """Delete checkpoints written by a fit with another fingerprint (config, data, seed)."""
    path = ckpt_dir / FINGERPRINT
    old = path.read_text().strip() if path.exists() else None
    has_ckpt = any(ckpt_dir.glob("*.ckpt"))
    if stamp is not None and has_ckpt and old != stamp:
        log.warning("%s: checkpoints were made by another config, data or seed "
                    "(fingerprint %s, now %s): retraining from scratch", ckpt_dir,
                    old or "none", stamp)
        shutil.rmtree(ckpt_dir)
    ckpt_dir.mkdir(parents=True, exist_ok=True)
    if stamp is not None:
        atomic_write_text(path, stamp + "\n")


def _batches(loader: DataLoader) -> int | None:
    try:
        return len(loader)
    except TypeError:  # an iterable dataset has no length
        return None


def usable_last(ckpt_dir: Path) -> tuple[Path, dict[str, Any]] | None:
    """``ckpt_dir/last.ckpt`` if it loads safely; a truncated or corrupt one (a kill during
    a write by an older version, a broken copy) is set aside with one warning and the part
    trains again. A file holding code is refused (:class:`UnsafeFileError`), never run."""
    last = Path(ckpt_dir) / LAST
    if not last.exists():
        return None
    try:
        return last, check_torch(last, "checkpoint")
    except CorruptFileError as err:
        aside = last.with_name(last.name + SET_ASIDE)
        os.replace(last, aside)
        (last.parent / DONE).unlink(missing_ok=True)
        log.warning("%s: checkpoint is corrupt or truncated (%s); moved to %s, training "
                    "this part again", last, err.reason, aside.name)
        return None


def fit_resumable(module: L.LightningModule, loader: DataLoader, settings: TrainerSettings,
                  max_epochs: int, ckpt_dir: Path, seed: int | None, logger: Any = False,
                  callbacks: list[Any] | None = None, stamp: str | None = None,
                  val_loader: DataLoader | None = None, save_top_k: int = 1,
                  metrics: dict[str, float] | None = None) -> L.LightningModule:
    """Fit ``module``, resuming from ``ckpt_dir/last.ckpt`` when a run was interrupted:
    the one fit routine of every learned part.

    A ``done`` marker records a finished fit; a finished fit is not repeated, its last
    checkpoint is loaded instead (so a re-run stage is cheap and gives the same weights).
    ``stamp`` (see :func:`fingerprint`) names what made the checkpoints, besides the
    trainer settings, which are added here so that no part can leave them out: a folder
    holding another fit's checkpoints is emptied and the fit starts again, never silently
    reused. ``seed`` seeds the global RNGs before the fit; None keeps the state the caller left
    (a caller that seeded before building the module, whose weight init drew from them).
    Checkpoints are written every epoch and loaded with tensors and plain containers only.
    ``metrics``, if given, receives the last epoch's logged values of a fit that ran.
    """
    ckpt_dir = Path(ckpt_dir)
    if stamp is not None:
        stamp = fingerprint(stamp, settings.stamp_fields())
    discard_stale_checkpoints(ckpt_dir, stamp)
    found = usable_last(ckpt_dir)
    last = None if found is None else found[0]
    done = ckpt_dir / DONE
    if done.exists() and found is not None:
        state = found[1]
        if int(state.get("epoch", -1)) + 1 >= max_epochs:
            module.load_state_dict(state["state_dict"])
            module.on_load_checkpoint(state)  # e.g. the validation history
            log.info("%s: training finished earlier; loaded %s", ckpt_dir.name, last)
            return module
        done.unlink()  # asked for more epochs than were trained: continue from last
    if seed is not None:
        L.seed_everything(seed, workers=True, verbose=False)
    trainer = settings.build(max_epochs, ckpt_dir, logger=logger,
                             callbacks=[RngState(getattr(loader, "generator", None)),
                                        *(callbacks or [])], save_top_k=save_top_k,
                             batches=_batches(loader))
    if last is not None:
        log.info("%s: resuming from %s", ckpt_dir.name, last)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=OWN_FOLDER_WARNING)
        # held-out data is optional for the parts that validate (none: no val loop)
        warnings.filterwarnings("ignore", message=r"You defined a `validation_step` but have "
                                                  r"no `val_dataloader`")
        trainer.fit(module, loader, val_dataloaders=val_loader,
                    ckpt_path=None if last is None else str(last), weights_only=True)
    if metrics is not None:
        metrics.update({k: float(v) for k, v in trainer.callback_metrics.items()})
    if trainer.is_global_zero:
        done.write_text(f"epochs={max_epochs}\n")
    return module
