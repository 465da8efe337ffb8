"""Random-crop datasets over whole frames held in memory (the simulator's frames are small)."""

from __future__ import annotations

import numpy as np
import torch
from torch.utils.data import Dataset


class CropDataset(Dataset):
    """Random ``crop`` windows over aligned per-frame arrays of equal height and width.

    ``arrays`` maps a name to an (N, H, W[, C]) array; every item is a dict of float
    tensors, images (uint8, last axis 3) as (3, h, w) in [-0.5, 0.5]. Item k is a crop of
    frame k mod N (``length`` items per epoch). Crop positions come from torch's global
    generator, which ``lightning.seed_everything`` seeds and the checkpoints keep, so a
    fit is reproducible from its seed, also across a resume; the data order comes from
    :class:`EpochSampler`.
    """

    def __init__(self, arrays: dict[str, np.ndarray], crop: tuple[int, int] | None,
                 length: int | None = None) -> None:
        if not arrays:
            raise ValueError("CropDataset: no arrays")
        shapes = {k: v.shape[:3] for k, v in arrays.items()}
        if len(set(shapes.values())) != 1:
            raise ValueError(f"CropDataset: arrays differ in (N, H, W): {shapes}")
        self.arrays = arrays
        n, h, w = next(iter(shapes.values()))
        if n == 0:
            raise ValueError("CropDataset: no frames to train on")
        self.n, self.h, self.w = n, h, w
        ch, cw = crop if crop else (h, w)
        self.crop = (min(int(ch), h), min(int(cw), w))
        # crops per epoch (default one per frame): small crops need many per frame
        self.length = int(length) if length else n

    def __len__(self) -> int:
        return self.length

    def __getitem__(self, k: int) -> dict[str, torch.Tensor]:
        i = int(k) % self.n
        ch, cw = self.crop
        y = int(torch.randint(0, self.h - ch + 1, (1,)))
        x = int(torch.randint(0, self.w - cw + 1, (1,)))
        out = {}
        for k, a in self.arrays.items():
            win = np.ascontiguousarray(a[i, y:y + ch, x:x + cw])
            t = torch.from_numpy(win)
            if a.dtype == np.uint8 and a.ndim == 4:
                t = t.permute(2, 0, 1).float() / 255.0 - 0.5
            else:
                t = t.float()
            out[k] = t
        return out


class EpochSampler(torch.utils.data.Sampler[int]):
    """A shuffle that is a function of (seed, epoch) alone.

    Lightning calls ``set_epoch`` before every epoch, so a fit resumed at epoch k sees
    the order the uninterrupted fit saw (a generator carried across epochs would restart
    from epoch 0's order after a resume).
    """

    def __init__(self, n: int, seed: int) -> None:
        self.n, self.seed, self.epoch = int(n), int(seed), 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return self.n

    def __iter__(self):  # noqa: ANN204
        gen = torch.Generator().manual_seed(self.seed * 1_000_003 + self.epoch)
        return iter(torch.randperm(self.n, generator=gen).tolist())


def seeded_loader(ds: Dataset, batch_size: int, seed: int) -> torch.utils.data.DataLoader:
    """Shuffled loader whose data order depends on ``seed`` and the epoch only (Ensemble
    members differ; a resumed fit repeats the uninterrupted order)."""
    return torch.utils.data.DataLoader(ds, batch_size=int(batch_size),
                                       sampler=EpochSampler(len(ds), seed), num_workers=0,
                                       drop_last=False)


def ordered_loader(ds: Dataset, batch_size: int) -> torch.utils.data.DataLoader:
    """Validation loader: every item once, in order."""
    return torch.utils.data.DataLoader(ds, batch_size=int(batch_size), shuffle=False,
                                       num_workers=0)
