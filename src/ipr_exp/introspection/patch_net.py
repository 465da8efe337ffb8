"""The patch classifier's network (torchvision's AlexNet structure sized for small
patches, trained from scratch), its inputs, its Lightning module and the inverse
class-frequency sampler it trains with (REFERENCE.md section 4)."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import lightning as L
import numpy as np
import torch
import torch.nn.functional as Fn
from torch import nn
from torch.utils.data import Sampler
from torchvision.models import AlexNet

from ipr_exp.labelers.cross_sensor import CLASSES

#: Planes of F's output stacked onto the image window with ``perception_input``: inverse
#: depth scaled by F's minimum depth (1 at F's nearest depth, 0 where F has none), F has
#: a depth, and F's depth makes an obstacle pixel (ObstacleDetector.obstacles).
PERCEPTION_CHANNELS = ("inverse_depth", "valid", "obstacle")
_ALEXNET_CHANNELS = (64, 192, 384, 256, 256)


def build_alexnet(input_size: int = 32, width_mult: float = 0.25,
                  hidden: Sequence[int] = (2048, 256), dropout: float = 0.5,
                  num_classes: int = len(CLASSES), in_channels: int = 3,
                  stem_stride: int = 1) -> AlexNet:
    """torchvision AlexNet with features scaled to ``input_size`` patches and IVOA's head."""
    c = [max(4, int(round(ch * width_mult))) for ch in _ALEXNET_CHANNELS]
    model = AlexNet(num_classes=num_classes, dropout=dropout)
    # AlexNet's 11x11/4 stem suits 224 px; at patch scale a 5x5/1 stem keeps the detail.
    model.features = nn.Sequential(
        nn.Conv2d(in_channels, c[0], kernel_size=5, stride=stem_stride, padding=2),
        nn.ReLU(inplace=True),
        nn.MaxPool2d(kernel_size=3, stride=2),
        nn.Conv2d(c[0], c[1], kernel_size=5, padding=2), nn.ReLU(inplace=True),
        nn.MaxPool2d(kernel_size=3, stride=2),
        nn.Conv2d(c[1], c[2], kernel_size=3, padding=1), nn.ReLU(inplace=True),
        nn.Conv2d(c[2], c[3], kernel_size=3, padding=1), nn.ReLU(inplace=True),
        nn.Conv2d(c[3], c[4], kernel_size=3, padding=1), nn.ReLU(inplace=True),
        nn.MaxPool2d(kernel_size=3, stride=2),
    )
    with torch.no_grad():
        side = model.features(torch.zeros(1, in_channels, input_size, input_size)).shape[-1]
    if side < 1:
        raise ValueError(f"patch_classifier.input_size={input_size} is too small")
    model.avgpool = nn.AdaptiveAvgPool2d((side, side))
    h1, h2 = (int(h) for h in hidden)
    model.classifier = nn.Sequential(
        nn.Dropout(p=dropout), nn.Linear(c[4] * side * side, h1), nn.ReLU(inplace=True),
        nn.Dropout(p=dropout), nn.Linear(h1, h2), nn.ReLU(inplace=True),
        nn.Linear(h2, num_classes),
    )
    # He initialisation (as torchvision's VGG): PyTorch's default init shrinks the signal
    # through five ReLU convolutions and SGD from scratch then stalls on one class.
    for m in model.modules():
        if isinstance(m, nn.Conv2d | nn.Linear):
            nn.init.kaiming_normal_(m.weight, mode="fan_in", nonlinearity="relu")
            nn.init.zeros_(m.bias)
    return model


def to_input(patches: np.ndarray | torch.Tensor, input_size: int,
             channels: int = 3) -> torch.Tensor:
    """uint8 (N, s, s, C) patches (RGB, then any planes of F's output) -> float
    (N, C, input_size, input_size) in [-1, 1]."""
    x = torch.as_tensor(np.asarray(patches) if not isinstance(patches, torch.Tensor)
                        else patches)
    if x.ndim != 4 or x.shape[-1] != channels:
        what = "RGB" if channels == 3 else f"RGB + {channels - 3} planes of F's output"
        raise ValueError(f"patches must be (N, s, s, {channels}) {what}, got "
                         f"{tuple(x.shape)}")
    x = x.permute(0, 3, 1, 2).float().div_(127.5).sub_(1.0)
    if x.shape[-1] != input_size or x.shape[-2] != input_size:
        x = Fn.interpolate(x, size=(input_size, input_size), mode="bilinear",
                           align_corners=False)
    return x.contiguous()


class InverseFrequencySampler(Sampler[int]):
    """Draw with replacement, each class equally likely (weights 1 / class count).

    Seeded per epoch (``set_epoch``, which Lightning calls), so a resumed run draws the
    same batches as an uninterrupted one.
    """

    def __init__(self, labels: np.ndarray, seed: int, num_samples: int | None = None) -> None:
        labels = np.asarray(labels)
        counts = np.bincount(labels, minlength=len(CLASSES)).astype(np.float64)
        self.weights = torch.as_tensor(1.0 / counts[labels], dtype=torch.float64)
        self.num_samples = int(num_samples or len(labels))
        self.seed, self.epoch = int(seed), 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return self.num_samples

    def __iter__(self) -> Iterator[int]:
        g = torch.Generator().manual_seed(self.seed * 1000 + self.epoch)
        yield from torch.multinomial(self.weights, self.num_samples, True, generator=g).tolist()


def coord_planes(centres: torch.Tensor, size: int) -> torch.Tensor:
    """(N, 2, size, size) planes holding each patch's centre in [-1, 1] (CoordConv).

    Where a patch sits in the image says much about what F sees there (road at a known
    range below the horizon, SGBM's blind band at the left border), which the pixels of
    a small patch alone cannot tell.
    """
    c = centres.float().mul(2.0).sub(1.0)
    return c[:, :, None, None].expand(-1, -1, size, size)


class PatchClassifierModule(L.LightningModule):
    """Lightning wrapper: cross-entropy on the four classes, SGD with momentum."""

    def __init__(self, input_size: int = 32, width_mult: float = 0.25,
                 hidden: Sequence[int] = (2048, 256), dropout: float = 0.5, lr: float = 0.005,
                 momentum: float = 0.9, weight_decay: float = 0.0, seed: int = 0,
                 coords: bool = False, hflip: bool = True, stem_stride: int = 1,
                 perception_input: bool = False) -> None:
        super().__init__()
        self.save_hyperparameters()
        # The window's RGB and F's planes (perception_input), then the position planes.
        in_channels = (3 + (len(PERCEPTION_CHANNELS) if perception_input else 0)
                       + (2 if coords else 0))
        self.net = build_alexnet(input_size, width_mult, list(hidden), dropout,
                                 in_channels=in_channels, stem_stride=stem_stride)

    def inputs(self, x: torch.Tensor, centres: torch.Tensor | None) -> torch.Tensor:
        """Network input from float windows in [-1, 1] (RGB, then F's planes with
    ``perception_input``) and their centres."""
        if self.hparams.coords:
            if centres is None:
                raise ValueError("patch_classifier.coords: the patch centres are needed")
            x = torch.cat([x, coord_planes(centres, x.shape[-1]).to(x.dtype)], dim=1)
        # at inference, channels-last: oneDNN's convolutions and max-pooling on these small
        # windows run ~35 % faster (the per-frame budget); same values to float rounding.
        # Training keeps the layout its checkpoints were made with.
        return x if self.training else x.contiguous(memory_format=torch.channels_last)

    def forward(self, x: torch.Tensor, centres: torch.Tensor | None = None) -> torch.Tensor:
        return self.net(self.inputs(x, centres))

    def embed(self, x: torch.Tensor, centres: torch.Tensor | None = None) -> torch.Tensor:
        """The penultimate (h2) activations: the embedding used to cluster failures."""
        net = self.net
        z = torch.flatten(net.avgpool(net.features(self.inputs(x, centres))), 1)
        return net.classifier[:-1](z)

    def on_train_batch_start(self, batch: Any, batch_idx: int) -> None:
        # Dropout and flips draw from a stream fixed by (seed, step), so a resumed run is
        # bit-identical to an uninterrupted one whatever else consumed the global RNG.
        torch.manual_seed(int(self.hparams.seed) * 1_000_003 + int(self.global_step))

    def _step(self, batch: tuple[torch.Tensor, ...], stage: str) -> torch.Tensor:
        x, centres, y = batch
        x = x.float().div(127.5).sub(1.0)
        centres = centres.clone()
        if stage == "train" and self.hparams.hflip:
            # A mirrored patch is a patch at the mirrored position.
            flip = torch.rand(x.shape[0]) < 0.5
            x = torch.where(flip[:, None, None, None], x.flip(-1), x)
            centres[:, 0] = torch.where(flip, 1.0 - centres[:, 0], centres[:, 0])
        logits = self(x, centres)
        loss = Fn.cross_entropy(logits, y)
        acc = (logits.argmax(1) == y).float().mean()
        self.log(f"{stage}_loss", loss, on_epoch=True, on_step=False, prog_bar=False)
        self.log(f"{stage}_acc", acc, on_epoch=True, on_step=False, prog_bar=False)
        return loss

    def training_step(self, batch: Any, batch_idx: int) -> torch.Tensor:
        return self._step(batch, "train")

    def validation_step(self, batch: Any, batch_idx: int) -> torch.Tensor:
        return self._step(batch, "val")

    def configure_optimizers(self) -> torch.optim.Optimizer:
        h = self.hparams
        return torch.optim.SGD(self.parameters(), lr=h.lr, momentum=h.momentum,
                               weight_decay=h.weight_decay)
