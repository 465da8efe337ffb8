"""Every method is an UncertaintyMethod built from its config node: the part's stages
loop over them and never know one by name, and nets are the classes their ``_target_``
names."""

from __future__ import annotations

import ast
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from ipr_exp.baselines.ensemble import EnsembleMethod
from ipr_exp.contracts.checkpoints import CheckpointMismatchError, load_net_checkpoint
from ipr_exp.contracts.distributions import Gaussian
from ipr_exp.evaluation.failure_study import merged_order
from ipr_exp.experiments.stereo_uncertainty import build_methods
from ipr_exp.methods.base import MethodOutput, MethodStage, UncertaintyMethod
from ipr_exp.perception.stereo_net import GANetLike
from ipr_exp.pipeline import StageContext
from ipr_exp.training.stereo_module import StereoNetModule

SRC = Path(__file__).resolve().parents[2] / "src" / "ipr_exp"
TINY = dict(max_disp=8, channels=4, cost_channels=2, dropout=0.1, refine_channels=0)


class ConstantSigma(UncertaintyMethod):
    """A method made for this test: F's depth with one sigma everywhere."""

    name = "Constant"

    def __init__(self, sigma_m: float = 1.0) -> None:
        self.sigma_m = sigma_m

    def outputs(self, stage: MethodStage, split: str, data: dict[str, np.ndarray],
                state: dict[str, Any]) -> list[MethodOutput]:
        return [MethodOutput(self.name, data["f_depth"],
                             Gaussian(np.full(data["f_depth"].shape, self.sigma_m)))]

    def cost_recipe(self, stage: MethodStage) -> dict[str, Any]:
        return {"runner": "none"}


class WiderNet(GANetLike):
    """Another architecture, named by ``_target_`` only."""


def _stage(tmp_path: Path) -> MethodStage:
    cfg = OmegaConf.create({"seed": 0, "stereo_uncertainty": {
        "evaluation": {"_target_": "ipr_exp.evaluation.failure_prediction.FailurePrediction",
                       "threshold_m": 1.0, "max_depth_m": 20.0}}})
    ctx = StageContext(cfg, None, tmp_path, tmp_path, tmp_path, "stereo_uncertainty")
    return MethodStage(ctx, cfg.stereo_uncertainty)  # type: ignore[arg-type]


def test_a_method_is_added_by_config_alone() -> None:
    cfg = OmegaConf.create({
        "methods": ["ensemble", "constant"],
        "ensemble": {"_target_": "ipr_exp.baselines.ensemble.EnsembleMethod"},
        "constant": {"_target_": f"{__name__}.ConstantSigma", "sigma_m": 0.5}})
    methods = build_methods(cfg)
    assert [type(m) for m in methods] == [EnsembleMethod, ConstantSigma]
    assert methods[1].sigma_m == 0.5
    with pytest.raises(KeyError, match="stereo_uncertainty.nope"):
        build_methods(OmegaConf.merge(cfg, {"methods": ["nope"]}))
    cfg.constant = {"_target_": "ipr_exp.evaluation.failure_prediction.FailurePrediction"}
    with pytest.raises(TypeError, match="not an UncertaintyMethod"):
        build_methods(cfg)


def test_the_orchestration_names_no_method() -> None:
    """Evaluation, compute cost and the part's stages hold no method's name: they loop."""
    names = {"IPr", "IPr-Ensemble", "Ensemble", "MCDropout", "KG", "Ensemble-Uncalib",
             "MCDropout-Uncalib"}
    for rel in ("experiments/stereo_uncertainty.py", "evaluation/compute_cost.py",
                "evaluation/failure_prediction.py"):
        tree = ast.parse((SRC / rel).read_text())
        found = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)
                 and isinstance(n.value, str) and n.value in names}
        assert not found, (rel, found)


def test_sampling_method_calibrates_sigma_h_and_gives_two_rows(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    depth = rng.uniform(2, 10, (4, 8, 8)).astype(np.float32)
    var = rng.uniform(0, 0.5, depth.shape).astype(np.float32)
    true_sigma_h = 0.4
    mean = depth + rng.normal(0, 1, depth.shape) * np.sqrt(var + true_sigma_h ** 2)
    work = tmp_path / "stereo_uncertainty" / "perceive"
    work.mkdir(parents=True)
    np.savez(work / "calibration.npz", depth=depth,
             ens_mean=mean.astype(np.float32), ens_var=var)
    method = EnsembleMethod(uncalibrated_sigma_m=0.1)
    state = method.fit(_stage(tmp_path))
    assert state["sigma_h"] == pytest.approx(true_sigma_h, rel=0.15)
    rows = method.outputs(_stage(tmp_path), "id_test",
                          {"ens_mean": mean.astype(np.float32), "ens_var": var}, state)
    assert [r.row for r in rows] == ["Ensemble", "Ensemble-Uncalib"]
    np.testing.assert_allclose(rows[0].distribution.spread(),
                               np.sqrt(var + state["sigma_h"] ** 2), rtol=1e-6)
    np.testing.assert_allclose(rows[1].distribution.spread(), np.sqrt(var + 0.01), rtol=1e-6)
    ok = np.zeros(depth.shape, bool)
    ok[0, :2] = True
    assert rows[0].distribution.masked(ok).spread().shape == (16,)


def test_the_ensemble_is_every_one_of_fs_members_and_needs_two() -> None:
    """Issue 28: F's member count is a setting of F (stereo_uncertainty.stereo_members);
    the Ensemble takes all of them and has no count of its own."""
    nets = [GANetLike(**TINY) for _ in range(3)]
    sampler = EnsembleMethod(parallel=False).build_sampler(nets)
    left = torch.rand(1, 3, 16, 32)
    assert sampler.disparity_samples(left, left).shape[0] == 3
    with pytest.raises(ValueError, match="stereo_members must be >= 2"):
        EnsembleMethod().build_sampler(nets[:1])


def test_rows_of_several_splits_keep_their_neighbours() -> None:
    assert merged_order([["IPr", "Ens", "MC"], ["IPr", "IPr-Ens", "Ens", "MC"]]) == \
        ["IPr", "IPr-Ens", "Ens", "MC"]


def test_the_perception_target_is_the_net_trained_and_loaded(tmp_path: Path) -> None:
    target = f"{__name__}.WiderNet"
    module = StereoNetModule(TINY, architecture=target)
    assert type(module.net) is WiderNet
    path = tmp_path / "last.ckpt"
    torch.save({"hyper_parameters": dict(module.hparams),
                "state_dict": {f"net.{k}": v for k, v in module.net.state_dict().items()}},
               path)
    assert type(load_net_checkpoint(path)) is WiderNet
    assert type(load_net_checkpoint(path, target, TINY)) is WiderNet
    with pytest.raises(CheckpointMismatchError, match="not a GANetLike"):
        load_net_checkpoint(path, GANetLike)
