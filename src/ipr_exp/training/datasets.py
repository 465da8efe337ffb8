"""Random-crop datasets over whole frames held in memory (the simulator's frames are small)."""

from __future__ import annotations

import numpy as np
import torch
from torch.utils.data import Dataset


class CropDataset(Dataset):
    """Random ``crop`` windows over aligned per-frame arrays of equal height and width.

    ``arrays`` maps a name to an (N, H, W[, C]) array; every item is a dict of float
    tensors, images (uint8, last axis 3) as (3, h, w) in [-0.5, 0.5]. Crop positions come
    from torch's global generator, which ``lightning.seed_everything`` seeds, so a fit is
    reproducible from its seed; the data order comes from the loader's own generator.
    """

    def __init__(self, arrays: dict[str, np.ndarray], crop: tuple[int, int] | None) -> None:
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

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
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


def seeded_loader(ds: Dataset, batch_size: int, seed: int) -> torch.utils.data.DataLoader:
    """Shuffled loader whose data order depends on ``seed`` only (Ensemble members differ)."""
    gen = torch.Generator().manual_seed(int(seed))
    return torch.utils.data.DataLoader(ds, batch_size=int(batch_size), shuffle=True,
                                       generator=gen, num_workers=0, drop_last=False)
