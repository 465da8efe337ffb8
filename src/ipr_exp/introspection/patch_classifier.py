"""Introspection function I_F of the IVOA experiments: a patch classifier.

The paper implements I_F as a CNN "with the same architecture as AlexNet" over left-image
patches, outputting <p_TP, p_TN, p_FP, p_FN>, which parameterise the piecewise error
distribution (:class:`ipr_exp.contracts.distributions.Piecewise`). We keep
torchvision's AlexNet module structure (``features`` of five convolutions and three
max-pools, ``avgpool``, ``classifier``) with channel widths and the first convolution
sized for our small patches, trained from scratch (no weights can be downloaded), with
the head of the original code: Dropout-F->h1-ReLU-Dropout-h1->h2-ReLU-h2->4 (REFERENCE.md
section 4), cross-entropy, SGD with momentum, and inverse class-frequency sampling.

With ``perception_input`` the network also reads F's own output over the same window
(:data:`PERCEPTION_CHANNELS`), as the paper's IPr reads F's disparity: a departure from
the original IVOA, which reads the image only (docs/IVOA.md).
"""

from __future__ import annotations

import logging
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
import torch.nn.functional as Fn
from numpy.lib.stride_tricks import sliding_window_view
from torch import nn
from torch.utils.data import DataLoader, Sampler, TensorDataset
from torchvision.models import AlexNet

from ipr_exp.contracts.distributions import Piecewise
from ipr_exp.labelers.cross_sensor import CLASSES, FN, FP, TN, TP
from ipr_exp.safe_files import load_torch
from ipr_exp.training.trainer import TrainerSettings, fit_resumable

log = logging.getLogger(__name__)

_ALEXNET_CHANNELS = (64, 192, 384, 256, 256)
#: Planes of F's output stacked onto the image window with ``perception_input``: inverse
#: depth scaled by F's minimum depth (1 at F's nearest depth, 0 where F has none), F has
#: a depth, and F's depth makes an obstacle pixel (ObstacleDetector.obstacles).
PERCEPTION_CHANNELS = ("inverse_depth", "valid", "obstacle")
#: How much of the training class prior the calibration may restore (0 = none).
PRIOR_POWERS = (0.0, 0.25, 0.5, 0.75, 1.0)
#: Per-class weights the decision rule may give TP, FP and FN (TN's stays 1): half octaves
#: from 1/4 to 1024, enough to lift a class whose calibrated probability is 1 / 500 of TN's.
CLASS_WEIGHTS = tuple(float(2.0 ** (k / 2)) for k in range(-4, 21))
#: Coordinate-ascent sweeps over TP, FP, FN when choosing the class weights (at most).
WEIGHT_SWEEPS = 4


def macro_f1(labels: np.ndarray, pred: np.ndarray) -> float:
    """scikit-learn's macro F1 over the four classes (a class never true nor predicted
    scores 0, so it shifts every rule alike)."""
    from sklearn.metrics import f1_score

    return float(f1_score(labels, pred, labels=list(range(len(CLASSES))), average="macro",
                          zero_division=0))


def weighted_argmax(probs: np.ndarray, weights: np.ndarray | None) -> np.ndarray:
    """The decision rule: the class maximising ``weights[c] * probs[:, c]`` (plain argmax
    for weights None or all 1)."""
    p = np.asarray(probs, np.float64)
    if weights is not None:
        p = p * np.asarray(weights, np.float64)[None, :]
    return p.argmax(axis=1)


def choose_class_weights(probs: np.ndarray, labels: np.ndarray,
                         grid: Sequence[float] = CLASS_WEIGHTS,
                         sweeps: int = WEIGHT_SWEEPS) -> np.ndarray:
    """Per-class weights of :func:`weighted_argmax` that maximise macro F1 on ``labels``.

    TN's weight is fixed to 1; TP, FP and FN are searched on ``grid`` one at a time
    (coordinate ascent, at most ``sweeps`` sweeps). A weight moves only for a strictly
    higher macro F1, and the grid is tried nearest 1 first, so ties keep the mildest
    weight: the search is deterministic. A class absent from ``labels`` keeps weight 1
    (nothing to score it on).
    """
    labels = np.asarray(labels, np.int64)
    probs = np.asarray(probs, np.float64)
    w = np.ones(len(CLASSES))
    if not len(labels):
        return w
    present = set(np.unique(labels).tolist())
    free = [c for c in (TP, FP, FN) if c in present]
    order = sorted((float(v) for v in grid), key=lambda v: (abs(np.log(v)), v))
    best = macro_f1(labels, weighted_argmax(probs, w))
    for _ in range(int(sweeps)):
        moved = False
        for c in free:
            for v in order:
                if v == w[c]:
                    continue
                trial = w.copy()
                trial[c] = v
                score = macro_f1(labels, weighted_argmax(probs, trial))
                if score > best + 1e-12:
                    best, w, moved = score, trial, True
        if not moved:
            break
    return w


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


class PatchClassifier:
    """I_F = IPr(SGBM): config, training, inference and the piecewise error distribution.

    ``context`` is the side of the window the network sees, in patch sizes (1 = the
    patch alone, as the original); ``coords`` adds the patch's image position as two
    input planes; ``perception_input`` adds F's output over the same window
    (:data:`PERCEPTION_CHANNELS`; inverse depth as ``perception_min_depth_m / depth``,
    F's minimum depth), so the network judges the obstacle or free space F claims rather
    than guessing whether F fails in this frame. ``alpha_m`` and ``r_max_m`` are the
    paper's constant error threshold and the depth estimator's maximum range, used to turn
    class probabilities into densities.
    """

    def __init__(self, input_size: int = 32, width_mult: float = 0.25,
                 hidden: Sequence[int] = (2048, 256), dropout: float = 0.5, lr: float = 0.005,
                 momentum: float = 0.9, weight_decay: float = 0.0, batch_size: int = 64,
                 epochs: int = 10, samples_per_epoch: int = 0, alpha_m: float = 0.5,
                 r_max_m: float = 10.0, infer_batch_size: int = 1024,
                 context: float = 1.0, coords: bool = False,
                 hflip: bool = True, stem_stride: int = 1, perception_input: bool = False,
                 perception_min_depth_m: float = 1.0) -> None:
        if context < 1.0:
            raise ValueError(f"patch_classifier.context must be >= 1 (patch sizes), got "
                             f"{context}")
        self.input_size, self.width_mult = int(input_size), float(width_mult)
        self.hidden, self.dropout = [int(h) for h in hidden], float(dropout)
        self.lr, self.momentum, self.weight_decay = float(lr), float(momentum), float(weight_decay)
        self.batch_size, self.epochs = int(batch_size), int(epochs)
        self.samples_per_epoch = int(samples_per_epoch)
        self.alpha_m, self.r_max_m = float(alpha_m), float(r_max_m)
        self.infer_batch_size = int(infer_batch_size)
        self.context, self.coords, self.hflip = float(context), bool(coords), bool(hflip)
        self.stem_stride = int(stem_stride)
        if perception_min_depth_m <= 0:
            raise ValueError(f"patch_classifier.perception_min_depth_m must be positive, got "
                             f"{perception_min_depth_m}")
        self.perception_input = bool(perception_input)
        self.perception_min_depth_m = float(perception_min_depth_m)
        self.module: PatchClassifierModule | None = None
        self.class_prior: np.ndarray | None = None
        self.prior_power = 0.0
        self.class_weights = np.ones(len(CLASSES))

    # -- inputs ------------------------------------------------------------------------------

    @property
    def channels(self) -> int:
        """Channels of a window as :meth:`frame_inputs` returns it (RGB [+ F's planes])."""
        return 3 + (len(PERCEPTION_CHANNELS) if self.perception_input else 0)

    def perception_planes(self, depth: np.ndarray, K: np.ndarray,
                          detector: Any) -> np.ndarray:
        """(H, W, 3) float32 planes of F's depth map in [0, 1] (:data:`PERCEPTION_CHANNELS`).

        Inverse depth ``min_depth / depth`` clipped to [0, 1] (0 where F has no depth: the
        validity plane tells that apart from far), F has a depth, and the obstacle pixels
        ``detector`` (an :class:`~ipr_exp.perception.obstacles.ObstacleDetector`) finds in
        F's depth with the camera matrix ``K``.
        """
        from ipr_exp.perception.obstacles import check_depth

        depth = check_depth(depth, depth.shape, "patch_classifier.perception_input")
        valid = np.isfinite(depth)
        inv = np.zeros(depth.shape, np.float32)
        np.divide(self.perception_min_depth_m, depth, out=inv, where=valid)
        obstacle, _ = detector.obstacles(depth, K)
        return np.stack([np.clip(inv, 0.0, 1.0), valid.astype(np.float32),
                         obstacle.astype(np.float32)], axis=-1)

    def frame_inputs(self, image: np.ndarray, grid: Any, depth: np.ndarray | None = None,
                     K: np.ndarray | None = None,
                     detector: Any = None) -> tuple[np.ndarray, np.ndarray]:
        """(windows, centres) of every patch of one left image, as the network reads them.

        The image is resized once so that a context window spans ``input_size`` pixels,
        then every window is cut from it: the same input as cropping each window and
        resizing it, at a fraction of the cost (the per-frame budget is 100 ms).

        With ``perception_input``, ``depth`` (F's depth map of this image, NaN = none),
        ``K`` and ``detector`` give :meth:`perception_planes`, resized alike (area
        averaging: a plane's pixel is the fraction of valid / obstacle pixels under it)
        and stacked after RGB before the windows are cut, so each window holds F's output
        over exactly its image pixels: uint8 (P, s, s, 6). Without it they are ignored and
        the windows are RGB only, (P, s, s, 3).
        """
        import cv2

        side = grid.context_size(self.context)
        scale = self.input_size / side
        if image.shape[:2] != (grid.height, grid.width):
            raise ValueError(f"image is {image.shape[1]}x{image.shape[0]} but the patch "
                             f"grid is for {grid.width}x{grid.height}")
        interp = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
        small = cv2.resize(np.ascontiguousarray(image), None, fx=scale, fy=scale,
                           interpolation=interp)
        if self.perception_input:
            if depth is None or K is None or detector is None:
                raise ValueError("patch_classifier.perception_input: frame_inputs needs F's "
                                 "depth map, the camera matrix K and the obstacle detector")
            if np.shape(depth) != image.shape[:2]:
                raise ValueError(f"depth map is {np.shape(depth)} but the image is "
                                 f"{image.shape[:2]}")
            planes = cv2.resize(self.perception_planes(depth, K, detector), None, fx=scale,
                                fy=scale, interpolation=interp)
            planes = np.clip(np.round(planes * 255.0), 0, 255).astype(np.uint8)
            if small.ndim == 2:
                small = small[..., None]
            small = np.concatenate([small, planes], axis=-1)
        s = self.input_size
        pad = s  # a window never reaches farther than its own side past the border
        small = np.pad(small, ((pad, pad), (pad, pad)) + ((0, 0),) * (small.ndim - 2),
                       mode="reflect" if min(small.shape[:2]) > pad else "edge")
        c = grid.centres()
        u0 = np.round(c[:, 0] * grid.width * scale - s / 2).astype(int) + pad
        v0 = np.round(c[:, 1] * grid.height * scale - s / 2).astype(int) + pad
        if small.ndim == 2:
            small = small[..., None]
        # a strided view of every s x s window, indexed at the patches' corners: one copy of
        # the windows (fancy indexing with broadcast index arrays took ~18 ms per frame)
        windows = sliding_window_view(small, (s, s), axis=(0, 1))[v0, u0]  # (P, C, s, s)
        windows = windows.transpose(0, 2, 3, 1)
        if image.ndim == 2 and not self.perception_input:
            windows = windows[..., 0]
        return np.ascontiguousarray(windows), c

    # -- training ----------------------------------------------------------------------------

    def new_module(self, seed: int) -> PatchClassifierModule:
        return PatchClassifierModule(self.input_size, self.width_mult, self.hidden, self.dropout,
                                     self.lr, self.momentum, self.weight_decay, seed,
                                     self.coords, self.hflip, self.stem_stride,
                                     self.perception_input)

    def prepare(self, patches: np.ndarray) -> torch.Tensor:
        """Resize once to the network input and keep uint8 (N, C, S, S): small in memory."""
        out = []
        for i in range(0, len(patches), 4096):
            x = to_input(patches[i:i + 4096], self.input_size, self.channels)
            out.append(((x + 1.0) * 127.5).round_().clamp_(0, 255).to(torch.uint8))
        if not out:
            return torch.zeros((0, self.channels, self.input_size, self.input_size),
                               dtype=torch.uint8)
        return torch.cat(out)

    @staticmethod
    def _centres(centres: np.ndarray | None, n: int) -> torch.Tensor:
        if centres is None:
            return torch.full((n, 2), 0.5)
        c = torch.as_tensor(np.asarray(centres, np.float32))
        if c.shape != (n, 2):
            raise ValueError(f"patch_classifier: centres must be ({n}, 2), got "
                             f"{tuple(c.shape)}")
        return c

    def fit(self, patches: np.ndarray, labels: np.ndarray, ckpt_dir: Path, seed: int = 0,
            logger: Any = False, val: tuple[np.ndarray, ...] | None = None,
            centres: np.ndarray | None = None,
            settings: TrainerSettings | None = None, stamp: str | None = None,
            callbacks: list[Any] | None = None) -> PatchClassifierModule:
        """Train (or resume from ``ckpt_dir/last.ckpt``, written every epoch) with
        inverse-frequency sampling, through the trainer's one resumable fit.

        ``val`` is (patches, labels[, centres]) of held-out training frames; ``settings``
        the ``trainer`` config (one CPU process by default); ``stamp`` what made the
        checkpoints (another stamp's are discarded); ``callbacks`` extra Lightning callbacks.
        """
        labels = np.asarray(labels, dtype=np.int64)
        if len(labels) == 0:
            raise ValueError("patch_classifier: no labelled patches to train on")
        present = np.bincount(labels, minlength=len(CLASSES))
        log.info("training patches per class: %s",
                 dict(zip(CLASSES, present.tolist(), strict=True)))
        # seeded here, not in the fit: the weight init below draws from these RNGs
        L.seed_everything(seed, workers=True, verbose=False)
        x = self.prepare(patches)
        sampler = InverseFrequencySampler(labels, seed, self.samples_per_epoch or None)
        train_dl = DataLoader(TensorDataset(x, self._centres(centres, len(labels)),
                                            torch.as_tensor(labels)),
                              batch_size=self.batch_size, sampler=sampler, num_workers=0)
        val_dl = None
        if val is not None and len(val[1]):
            vc = val[2] if len(val) > 2 else None
            val_dl = DataLoader(TensorDataset(self.prepare(val[0]),
                                              self._centres(vc, len(val[1])),
                                              torch.as_tensor(np.asarray(val[1], np.int64))),
                                batch_size=self.infer_batch_size, shuffle=False)
        module = self.new_module(seed)
        fit_resumable(module, train_dl, settings or TrainerSettings(), self.epochs,
                      Path(ckpt_dir), seed=None, logger=logger, stamp=stamp,
                      val_loader=val_dl, save_top_k=0, callbacks=callbacks)
        module.eval()
        self.module = module
        return module

    def load(self, ckpt: Path) -> PatchClassifierModule:
        """Load a trained checkpoint (what the evaluate stage reads)."""
        load_torch(ckpt, "patch-classifier checkpoint")  # refuses code before Lightning reads it
        module = PatchClassifierModule.load_from_checkpoint(str(ckpt), map_location="cpu",
                                                            weights_only=True)
        # Checkpoints written before perception_input read the image only.
        has = bool(module.hparams.get("perception_input", False))
        if has != self.perception_input:
            raise ValueError(f"{ckpt}: trained with perception_input={has}, but the config "
                             f"says {self.perception_input} (rerun the train stage)")
        self.module = module
        self.module.eval()
        return self.module

    # -- inference ---------------------------------------------------------------------------

    def _batches(self, patches: np.ndarray, centres: np.ndarray | None, fn: Any) -> np.ndarray:
        if self.module is None:
            raise RuntimeError("patch_classifier: fit() or load() first")
        c = self._centres(centres, len(patches))
        outs = []
        with torch.inference_mode():
            for i in range(0, len(patches), self.infer_batch_size):
                sl = slice(i, i + self.infer_batch_size)
                x = to_input(patches[sl], self.input_size, self.channels)
                outs.append(fn(x, c[sl]).float().numpy())
        return np.concatenate(outs) if outs else np.zeros((0, 0), np.float32)

    def predict_proba(self, patches: np.ndarray, centres: np.ndarray | None = None,
                      calibrated: bool = True) -> np.ndarray:
        """(N, 4) class probabilities in CLASSES order for uint8 (N, s, s, C) windows as
        :meth:`frame_inputs` gives them.

        ``calibrated``: with the class prior restored as :meth:`calibrate` chose (no
        change before it ran).
        """
        p = self._batches(patches, centres,
                          lambda x, c: torch.softmax(self.module(x, c), dim=1))
        return self.calibrated(p) if calibrated else p

    # -- calibration -------------------------------------------------------------------------

    def _restore_prior(self, probs: np.ndarray, power: float | None = None) -> np.ndarray:
        power = self.prior_power if power is None else power
        if self.class_prior is None or power == 0 or not len(probs):
            return probs
        p = probs.astype(np.float64) * self.class_prior[None, :] ** power
        return (p / p.sum(axis=1, keepdims=True)).astype(np.float32)

    def calibrated(self, probs: np.ndarray) -> np.ndarray:
        """Raw class probabilities with the class prior restored as calibrated."""
        return self._restore_prior(probs)

    def calibrate(self, probs: np.ndarray, labels: np.ndarray,
                  class_counts: np.ndarray) -> dict[str, Any]:
        """Choose how much of the training class prior to give back, by held-out NLL.

        Inverse-frequency sampling trains the network as if the four classes were equally
        common, so its raw probabilities overstate the rare failure classes (and the
        argmax floods them). Multiplying by prior**a and renormalising is the Bayes
        correction for a = 1; ``a`` is chosen from PRIOR_POWERS on held-out training
        frames (raw ``probs``, their ``labels``), never on test sessions.
        """
        counts = np.maximum(np.asarray(class_counts, np.float64), 1.0)
        self.class_prior = counts / counts.sum()
        labels = np.asarray(labels, np.int64)
        nll = {}
        for a in PRIOR_POWERS:
            p = self._restore_prior(np.asarray(probs), a)
            nll[a] = float(-np.log(np.clip(p[np.arange(len(labels)), labels], 1e-12, None))
                           .mean()) if len(labels) else float("nan")
        finite = {a: v for a, v in nll.items() if np.isfinite(v)}
        self.prior_power = min(finite, key=finite.get) if finite else 0.0
        return self.calibration()

    def choose_decision_rule(self, probs: np.ndarray, labels: np.ndarray) -> np.ndarray:
        """Choose the per-class weights of :meth:`decide` by macro F1 on held-out training
        frames (``probs`` calibrated, their ``labels``), never on test sessions; see
        :func:`choose_class_weights`. The probabilities themselves are left as they are."""
        self.class_weights = choose_class_weights(probs, labels)
        return self.class_weights

    def decide(self, probs: np.ndarray) -> np.ndarray:
        """The predicted class of each row of (calibrated) ``probs``: the argmax of
        ``class_weights * probs`` (plain argmax before :meth:`choose_decision_rule`)."""
        return weighted_argmax(probs, self.class_weights)

    def calibration(self) -> dict[str, Any]:
        """What :meth:`set_calibration` restores (JSON-ready)."""
        return {"class_prior": None if self.class_prior is None else
                self.class_prior.tolist(), "prior_power": self.prior_power,
                "class_weights": self.class_weights.tolist()}

    def set_calibration(self, calibration: dict[str, Any]) -> None:
        prior = calibration.get("class_prior")
        self.class_prior = None if prior is None else np.asarray(prior, np.float64)
        if self.class_prior is not None and self.class_prior.shape != (len(CLASSES),):
            raise ValueError(f"calibration: class_prior needs {len(CLASSES)} values, got "
                             f"{self.class_prior.tolist()}")
        self.prior_power = float(calibration.get("prior_power", 0.0))
        # Files written before the decision rule had weights decide by plain argmax.
        weights = calibration.get("class_weights")
        w = np.ones(len(CLASSES)) if weights is None else np.asarray(weights, np.float64)
        if w.shape != (len(CLASSES),) or not (np.isfinite(w) & (w > 0)).all():
            raise ValueError(f"calibration: class_weights needs {len(CLASSES)} positive "
                             f"values, got {np.asarray(weights).tolist()}")
        self.class_weights = w

    def embed(self, patches: np.ndarray, centres: np.ndarray | None = None) -> np.ndarray:
        """(N, h2) embeddings for clustering predicted failures."""
        return self._batches(patches, centres, lambda x, c: self.module.embed(x, c))

    def error_distribution(self, probs: np.ndarray, alpha: Any = None) -> Piecewise:
        """The paper's piecewise error distribution from class probabilities; ``alpha``
        (per patch, e.g. the labels' tolerance) replaces the constant ``alpha_m``."""
        p = np.asarray(probs, dtype=np.float64)
        return Piecewise.from_probs(p[..., TP], p[..., TN], p[..., FP], p[..., FN],
                                    alpha=self.alpha_m if alpha is None else alpha,
                                    r_max=self.r_max_m)
