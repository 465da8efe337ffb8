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
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any

import lightning as L
import numpy as np
import torch
from numpy.lib.stride_tricks import sliding_window_view
from torch.utils.data import DataLoader, TensorDataset

from ipr_exp.contracts.distributions import Piecewise
from ipr_exp.contracts.ranges import (
    Count,
    DropoutP,
    Fraction,
    ImageSize,
    LearningRate,
    NonNegative,
    Positive,
    Range,
    Size,
)
from ipr_exp.introspection.patch_decision import (
    choose_class_weights,
    weighted_argmax,
)
from ipr_exp.introspection.patch_net import (
    PERCEPTION_CHANNELS,
    InverseFrequencySampler,
    PatchClassifierModule,
    to_input,
)
from ipr_exp.labelers.cross_sensor import CLASSES, FN, FP, TN, TP
from ipr_exp.safe_files import load_torch
from ipr_exp.training.trainer import TrainerSettings, fit_resumable

log = logging.getLogger(__name__)

#: How much of the training class prior the calibration may restore (0 = none).
PRIOR_POWERS = (0.0, 0.25, 0.5, 0.75, 1.0)


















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

    def __init__(self, input_size: ImageSize = 32,
                 width_mult: Annotated[float, Range(1e-3)] = 0.25,
                 hidden: Annotated[Sequence[int], Range(1)] = (2048, 256),
                 dropout: DropoutP = 0.5, lr: LearningRate = 0.005,
                 momentum: Fraction = 0.9, weight_decay: NonNegative = 0.0, batch_size: Count = 64,
                 epochs: Count = 10, samples_per_epoch: Size = 0, alpha_m: Positive = 0.5,
                 r_max_m: Positive = 10.0, infer_batch_size: Count = 1024,
                 context: Annotated[float, Range(1)] = 1.0, coords: bool = False,
                 hflip: bool = True, stem_stride: Count = 1, perception_input: bool = False,
                 perception_min_depth_m: Positive = 1.0) -> None:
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
