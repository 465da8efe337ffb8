"""One shape for every uncertainty method of the learned-stereo experiment.

IPr, the Ensemble, MC-Dropout and any added baseline are each an
:class:`UncertaintyMethod`: per pixel of F's test frames it gives a depth estimate and an
:class:`~ipr_exp.contracts.distributions.ErrorDistribution`. The part's stages
(``experiments/stereo_uncertainty.py``) only loop over the configured methods
(``stereo_uncertainty.methods``, each node built from its ``_target_``): evaluation,
compute cost and figures never branch on a method's name, so adding a method is one
class and one config file.

A method takes part in the stages through hooks; each has a default that does nothing:

- :meth:`~UncertaintyMethod.prepare` (perceive, after F's members exist): wrap them or
  train the method's own nets;
- :meth:`~UncertaintyMethod.perceive`: arrays it needs later, per split, stored in
  ``perceive/<split>.npz`` (right images are not kept past perceive);
- :meth:`~UncertaintyMethod.fit` (train): its calibration or introspection nets; returns
  a JSON state kept in ``train/method_states.json``;
- :meth:`~UncertaintyMethod.outputs` (evaluate): the table rows it contributes;
- :meth:`~UncertaintyMethod.cost_recipe`: what a fresh process needs to time it.
"""

from __future__ import annotations

import json
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig
from torch import nn

from ipr_exp.contracts.distributions import ErrorDistribution
from ipr_exp.contracts.members import MEMBERS_FILE
from ipr_exp.evaluation.perception_accuracy import AccuracyAccumulator
from ipr_exp.pipeline import StageContext
from ipr_exp.training.trainer import LAST

#: the split of frames held out of every fit on which the conformal bounds are calibrated:
#: a method gives it every row it gives any test split
CONFORMAL_SPLIT = "conformal"


@dataclass
class MethodOutput:
    """One row of the failure-prediction tables: an estimate and its error distribution,
    both over every pixel of the split's frames (N, H, W)."""

    row: str
    estimate: np.ndarray
    distribution: ErrorDistribution


@dataclass
class PerceiveResult:
    """What a method's perceive hook gives back: arrays to store for later stages, and
    accuracy accumulators of any depth estimate of its own (perception_accuracy.csv)."""

    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    accuracy: dict[str, AccuracyAccumulator] = field(default_factory=dict)


@dataclass
class MethodStage:
    """What a method's hook gets: the stage context (its shared helpers: ``load_npz``,
    ``checkpoint_dir``) and the part's config, with the part's member conventions."""

    ctx: StageContext
    cfg: DictConfig

    @property
    def work(self) -> Path:
        return self.ctx.part_work_dir()

    @property
    def seed(self) -> int:
        return int(self.ctx.cfg.seed)

    def member_ckpts(self, kind: str, members: int, stage: str) -> list[Path]:
        """The last checkpoint of every member of ``kind``; missing ones name the stage."""
        paths = [self.ctx.checkpoint_dir(kind, m) / LAST for m in range(members)]
        missing = [p for p in paths if not p.exists()]
        if missing:
            what = kind.replace("_", " ")
            raise FileNotFoundError(f"stereo_uncertainty: missing {what} checkpoints "
                                    f"{[str(p) for p in missing]}; run the {stage} stage "
                                    "first")
        return paths

    def stereo_files(self) -> list[Path]:
        """F's members as perceive used them: its record, else the part's checkpoints."""
        record = self.work / "perceive" / MEMBERS_FILE
        if record.exists():
            files = [Path(p) for p in json.loads(record.read_text())]
            missing = [str(p) for p in files if not p.exists()]
            if missing:
                raise FileNotFoundError(f"stereo_uncertainty: stereo-net members {missing} "
                                        f"(listed in {record}) are gone; run perceive again")
            return files
        return self.member_ckpts("stereo_net", int(self.cfg.stereo_members), "perceive")


#: a zero-argument function that runs a method once on fixed inputs (compute cost)
Runner = Callable[[], Any]


class UncertaintyMethod(ABC):
    """A way to give each pixel of F's frames a depth estimate and an error distribution."""

    #: the method's table row (variants add a suffix, e.g. ``-Uncalib``)
    name: str = ""

    def prepare(self, stage: MethodStage, members: list[nn.Module], train: dict,
                train_data_id: str) -> None:
        """Perceive, once F's members exist: wrap them, or train the method's own nets."""
        return None

    def perceive(self, frames: dict, split: str) -> PerceiveResult:
        """Arrays this method needs from ``frames`` (``split``: a test split or
        ``calibration``, a subset of the training frames)."""
        return PerceiveResult()

    def fit(self, stage: MethodStage) -> dict[str, Any]:
        """Train stage: calibration or introspection nets; the returned state is JSON."""
        return {}

    @abstractmethod
    def outputs(self, stage: MethodStage, split: str, data: dict[str, np.ndarray],
                state: dict[str, Any]) -> list[MethodOutput]:
        """The rows this method contributes for ``split`` (``data``: perceive's arrays)."""

    @abstractmethod
    def cost_recipe(self, stage: MethodStage) -> dict[str, Any]:
        """JSON a fresh process needs to rebuild and time the method: ``runner`` (the
        dotted path of a function ``(recipe, mode, inputs, device) -> Runner | None``)
        and whatever that function reads (files, options)."""


def batches(n: int, size: int) -> list[slice]:
    return [slice(i, min(i + size, n)) for i in range(0, n, size)]


def frame_tensors(frames: dict, sl: slice | list[int]
                  ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The left and right images of the frames in ``sl`` as net inputs, and f*b (B,1,1)."""
    from ipr_exp.perception.stereo_tensors import images_to_tensor

    left = images_to_tensor(frames["left"][sl])
    right = images_to_tensor(frames["right"][sl])
    fxb = torch.as_tensor(frames["fxb"][sl], dtype=torch.float32)[:, None, None]
    return left, right, fxb
