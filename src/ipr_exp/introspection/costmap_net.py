"""IV-SLAM's introspection function: image -> per-pixel cost map c in [0, 1].
MobileNetV2 (torchvision, trained from scratch unless a local weights file is given) dilated
to output stride 8, with the "C1 deep supervision" decoder: a main head on the 320-channel
feature and an auxiliary head on the 160-channel one. Trained with a masked MSE against the
GP cost maps; exported as an eval-mode module that applies sigmoid(20 (pred - 0.5)).

``views="stereo"`` (not the original's) feeds the right image beside the left one (6 input
channels), so the net can see the stereo evidence a map point's depth is made from.

``decoder="skip"`` (not the original's) refines the main head's stride-8 map with the
encoder's stride-4 and stride-2 features (a DeepLabv3+-style decoder): the labels are
per-feature, a few pixels wide, and a bad map point often sits beside good ones, which one
stride-8 cell cannot tell apart. Measured on two training folds it fits its own sessions
better and ranks new ones worse, so it is off (docs/IVSLAM.md, "A finer decoder and more
sessions").
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Annotated

import cv2
import lightning as L
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from torchvision.models import mobilenet_v2

from ipr_exp.atomic_io import atomic_open, atomic_write_text
from ipr_exp.contracts.ranges import (
    Count,
    Fraction,
    ImageSize,
    LearningRate,
    NonNegative,
    Positive,
    Range,
)
from ipr_exp.safe_files import load_torch

# The original's fixed choices (REFERENCE.md section 3); not settings in conf.
#: loss weight of the auxiliary head on the 160-channel feature
AUX_WEIGHT = 0.4
#: the exported cost c = sigmoid(EXPORT_SLOPE (prediction - EXPORT_CENTER))
EXPORT_SLOPE = 20.0
EXPORT_CENTER = 0.5
#: the dilated encoder's output stride: input heights are multiples of it
OUTPUT_STRIDE = 8
#: torchvision's MobileNetV2 input normalisation (ImageNet channel statistics)
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
#: what the net sees: the left image (the original), or left and right side by side in depth
VIEWS = ("left", "stereo")
#: the main head's decoder: the original's C1 at stride 8, or C1 refined by skip features
DECODERS = ("c1", "skip")
#: encoder blocks whose outputs the skip decoder reads (stride 2 after block 1, 4 after 3)
SKIP_BLOCKS = {1: 2, 3: 4}


@dataclass
class CostmapNetSettings:
    """Net and training settings (``conf/introspection/costmap_net.yaml``)."""

    width_mult: Annotated[float, Range(1e-3)] = 1.0
    decoder_channels: Count = 64
    aux_weight: NonNegative = AUX_WEIGHT
    weights_path: str | None = None
    lr: LearningRate = 0.02
    momentum: Fraction = 0.9
    weight_decay: NonNegative = 1e-4
    epochs: Count = 10
    batch_size: Count = 8
    input_width: ImageSize = 320
    resume: bool = True
    export_slope: Positive = EXPORT_SLOPE
    export_center: Fraction = EXPORT_CENTER
    views: str = "left"
    decoder: str = "c1"

    def __post_init__(self) -> None:
        if self.views not in VIEWS:
            raise ValueError(f"introspection.views: unknown value {self.views!r}; one of "
                             f"{', '.join(VIEWS)}")
        if self.decoder not in DECODERS:
            raise ValueError(f"introspection.decoder: unknown value {self.decoder!r}; one "
                             f"of {', '.join(DECODERS)}")

    @property
    def n_views(self) -> int:
        return VIEWS.index(self.views) + 1


def _dilate(features: nn.Sequential) -> None:
    """Output stride 8: the stride-2 blocks at /16 and /32 become stride 1 and every later
    3x3 depthwise conv is dilated (2 after /16, 4 after /32), as in the PSPNet recipe."""
    for idx, block in enumerate(features):
        if idx < 7:
            continue
        dil = 1 if idx == 7 else (2 if idx < 14 else (2 if idx == 14 else 4))
        for m in block.modules():
            if isinstance(m, nn.Conv2d) and m.kernel_size == (3, 3):
                m.stride = (1, 1)
                m.dilation = (dil, dil)
                m.padding = (dil, dil)


def _conv_bn(cin: int, cout: int, k: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, k, padding=k // 2, bias=False),
                         nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class _C1(nn.Module):
    def __init__(self, cin: int, mid: int) -> None:
        super().__init__()
        self.conv = _conv_bn(cin, mid, 3)
        self.out = nn.Conv2d(mid, 1, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.out(self.conv(x))


class _Refine(nn.Module):
    """One skip step: the coarser features upsampled to the skip feature's size, joined
    with a 1x1 projection of it, mixed by a 3x3 conv."""

    def __init__(self, cin: int, cskip: int, mid: int) -> None:
        super().__init__()
        cproj = max(mid // 2, 4)
        self.proj = _conv_bn(cskip, cproj, 1)
        self.mix = _conv_bn(cin + cproj, mid, 3)

    def forward(self, x: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        x = F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False)
        return self.mix(torch.cat([x, self.proj(skip)], dim=1))


class _SkipHead(nn.Module):
    """C1 on the stride-8 feature, refined at stride 4 and stride 2."""

    def __init__(self, cin: int, c4: int, c2: int, mid: int) -> None:
        super().__init__()
        self.conv = _conv_bn(cin, mid, 3)
        self.up4 = _Refine(mid, c4, mid)
        self.up2 = _Refine(mid, c2, mid)
        self.out = nn.Conv2d(mid, 1, 1)

    def forward(self, x: torch.Tensor, skips: dict[int, torch.Tensor]) -> torch.Tensor:
        return self.out(self.up2(self.up4(self.conv(x), skips[4]), skips[2]))


class CostmapNet(nn.Module):
    """Returns (main, aux) raw cost predictions at the input resolution."""

    def __init__(self, width_mult: float = 1.0, decoder_channels: int = 64,
                 weights_path: str | None = None, n_views: int = 1,
                 decoder: str = "c1") -> None:
        super().__init__()
        feats = mobilenet_v2(weights=None, width_mult=width_mult).features
        first = feats[0][0]
        if n_views > 1:  # each view's 3 channels into the same first convolution
            feats[0][0] = nn.Conv2d(3 * n_views, first.out_channels, first.kernel_size,
                                    first.stride, first.padding, bias=False)
        if weights_path:
            state = load_torch(weights_path, "MobileNetV2 weights")
            own = feats.state_dict()
            feats.load_state_dict({k.removeprefix("features."): v for k, v in state.items()
                                   if k.startswith("features.")
                                   and own.get(k.removeprefix("features."), v).shape
                                   == v.shape}, strict=False)
        _dilate(feats)
        self.stem = feats[:17]  # up to the 160-channel feature (output of block 16)
        self.last = feats[17]  # the 320-channel block
        with torch.no_grad():
            f160, skips = self._encode(torch.zeros(1, 3 * n_views, 32, 32))
            c160, c320 = f160.shape[1], self.last(f160).shape[1]
        self.decoder = decoder
        self.head = (_C1(c320, decoder_channels) if decoder == "c1" else
                     _SkipHead(c320, skips[4].shape[1], skips[2].shape[1], decoder_channels))
        self.aux = _C1(c160, decoder_channels // 2)
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN * n_views).view(1, -1, 1, 1))
        self.register_buffer("std", torch.tensor(IMAGENET_STD * n_views).view(1, -1, 1, 1))

    def _encode(self, x: torch.Tensor) -> tuple[torch.Tensor, dict[int, torch.Tensor]]:
        """The 160-channel feature, and the stride-2 / stride-4 features on the way."""
        skips = {}
        for idx, block in enumerate(self.stem):
            x = block(x)
            if idx in SKIP_BLOCKS:
                skips[SKIP_BLOCKS[idx]] = x
        return x, skips

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        size = x.shape[-2:]
        x = (x - self.mean) / self.std
        f160, skips = self._encode(x)
        f320 = self.last(f160)
        main = self.head(f320) if self.decoder == "c1" else self.head(f320, skips)
        main = F.interpolate(main, size=size, mode="bilinear", align_corners=False)
        aux = F.interpolate(self.aux(f160), size=size, mode="bilinear", align_corners=False)
        return main[:, 0], aux[:, 0]


def input_size(height: int, width: int, input_width: int) -> tuple[int, int]:
    """(width, height) the net sees a ``height`` x ``width`` image at: ``input_width`` wide,
    the aspect ratio kept, the height a multiple of the output stride (training and
    inference resize the same way)."""
    h = max(OUTPUT_STRIDE, round(height * input_width / width / OUTPUT_STRIDE) * OUTPUT_STRIDE)
    return input_width, h


def masked_mse(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """sum(mask (pred - target)^2) / sum(mask)."""
    return (mask * (pred - target) ** 2).sum() / mask.sum().clamp_min(1.0)


class CostmapModule(L.LightningModule):
    """Lightning wrapper: masked MSE with the auxiliary head at ``aux_weight``; SGD."""

    def __init__(self, settings: CostmapNetSettings) -> None:
        super().__init__()
        self.settings = settings
        self.save_hyperparameters(asdict(settings))
        self.net = CostmapNet(settings.width_mult, settings.decoder_channels,
                              settings.weights_path, settings.n_views, settings.decoder)

    def training_step(self, batch: tuple[torch.Tensor, ...], _: int) -> torch.Tensor:
        img, target, mask = batch
        main, aux = self.net(img)
        loss_main = masked_mse(main, target, mask)
        loss = loss_main + self.settings.aux_weight * masked_mse(aux, target, mask)
        self.log("train_loss", loss, on_epoch=True, on_step=False, prog_bar=False)
        self.log("train_mse", loss_main, on_epoch=True, on_step=False)
        return loss

    def configure_optimizers(self) -> torch.optim.Optimizer:
        s = self.settings
        return torch.optim.SGD(self.parameters(), lr=s.lr, momentum=s.momentum,
                               weight_decay=s.weight_decay)


def _rgb(img: np.ndarray) -> np.ndarray:
    return np.dstack([img] * 3) if img.ndim == 2 else img


def net_input(views: list[np.ndarray], size: tuple[int, int]) -> torch.Tensor:
    """(3 * views, H, W) float tensor in [0, 1]: each RGB (or gray) view resized to ``size``
    (width, height), the same way in training and inference."""
    chans = [cv2.resize(_rgb(np.asarray(v)), size, interpolation=cv2.INTER_AREA)
             for v in views]
    x = np.ascontiguousarray(np.concatenate(chans, axis=2))
    return torch.from_numpy(x).permute(2, 0, 1).float() / 255.0


class CostmapDataset(torch.utils.data.Dataset):
    """(image, cost map, mask[, right image]) listed in the labeler's index, resized for
    training; a fourth path makes the input stereo."""

    def __init__(self, items: list[tuple[Path, ...]], width: int) -> None:
        self.items = items
        self.width = width

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, i: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        img_p, cost_p, mask_p, *right = self.items[i]
        views = [cv2.cvtColor(cv2.imread(str(p), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
                 for p in (img_p, *right)]
        cost = cv2.imread(str(cost_p), cv2.IMREAD_UNCHANGED).astype(np.float32) / 255.0
        mask = (cv2.imread(str(mask_p), cv2.IMREAD_UNCHANGED) > 0).astype(np.float32)
        size = input_size(*views[0].shape[:2], self.width)
        cost = cv2.resize(cost, size, interpolation=cv2.INTER_LINEAR)
        mask = cv2.resize(mask, size, interpolation=cv2.INTER_NEAREST)
        return net_input(views, size), torch.from_numpy(cost), torch.from_numpy(mask)


class ExportedCostmap(nn.Module):
    """The deployed introspection function: eval mode, main head, sigmoid(slope (pred -
    center)); the original's slope and center are the defaults."""

    def __init__(self, net: CostmapNet, slope: float = EXPORT_SLOPE,
                 center: float = EXPORT_CENTER) -> None:
        super().__init__()
        self.net = net.eval()
        self.slope, self.center = float(slope), float(center)

    @torch.no_grad()
    def forward(self, x: torch.Tensor) -> torch.Tensor:
        main, _ = self.net(x)
        return torch.sigmoid(self.slope * (main - self.center))


def export(module: CostmapModule, path: Path) -> Path:
    """Write the exported weights and the settings needed to rebuild the net."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(path) as fh:  # slope/center in the .json
        torch.save(ExportedCostmap(module.net).state_dict(), fh)
    atomic_write_text(path.with_suffix(".json"), json.dumps(asdict(module.settings), indent=2))
    return path


class CostmapPredictor:
    """Loads an exported cost-map net and maps an RGB frame to its cost map (H, W) float32;
    this is the ``cost_fn`` IV-SLAM calls on every frame."""

    def __init__(self, path: Path, input_width: int | None = None) -> None:
        settings = CostmapNetSettings(**json.loads(Path(path).with_suffix(".json").read_text()))
        settings.weights_path = None
        net = CostmapNet(settings.width_mult, settings.decoder_channels,
                         n_views=settings.n_views, decoder=settings.decoder)
        self.model = ExportedCostmap(net, settings.export_slope, settings.export_center)
        #: "stereo": the tracker passes the right image too
        self.views = settings.views
        self.model.load_state_dict(load_torch(path, "exported cost-map net"))
        self.model.eval()
        self.width = input_width or settings.input_width
        self.seconds = 0.0
        self.calls = 0

    def __call__(self, rgb: np.ndarray, right: np.ndarray | None = None) -> np.ndarray:
        import time

        if self.views == "stereo" and right is None:
            raise ValueError("this cost-map net reads stereo pairs (views=stereo): call it "
                             "with the right image too")
        t0 = time.perf_counter()
        h, w = rgb.shape[:2]
        size = input_size(h, w, self.width)
        views = [rgb] if self.views == "left" else [rgb, right]
        c = self.model(net_input(views, size)[None])[0].numpy()
        out = cv2.resize(c, (w, h), interpolation=cv2.INTER_LINEAR)
        self.seconds += time.perf_counter() - t0
        self.calls += 1
        return out


@torch.no_grad()
def calibrate_export(module: CostmapModule, items: list[tuple[Path, ...]],
                     low_quantile: float, high_quantile: float) -> tuple[float, float]:
    """(slope, center) of the exported sigmoid from the net's own predictions on the
    training labels' masks: their ``low_quantile`` maps to cost 0.1, ``high_quantile`` to
    0.9. The labels average ~0.1 (few features are badly wrong), so the original's fixed
    sigmoid(20 (pred - 0.5)) gives every test feature a cost near 0 and IV-SLAM reduces to
    ORB-SLAM; this normalisation is chosen on training sessions only."""
    net = module.net.eval()
    data = CostmapDataset(items, module.settings.input_width)
    preds = []
    for i in range(len(data)):
        x, _, mask = data[i]
        main, _ = net(x[None])
        preds.append(main[0][mask > 0].numpy())
    p = np.concatenate(preds) if preds else np.zeros(0)
    if len(p) < 2:
        return EXPORT_SLOPE, EXPORT_CENTER
    lo, hi = np.quantile(p, [low_quantile, high_quantile])
    if not hi - lo > 1e-6:  # a constant predictor: keep the original's map
        return EXPORT_SLOPE, EXPORT_CENTER
    return float(2.0 * np.log(9.0) / (hi - lo)), float((lo + hi) / 2.0)
