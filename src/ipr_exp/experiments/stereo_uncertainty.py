"""Part ``stereo_uncertainty``: IPr for a learned stereo net against the baselines.

The methods compared (``stereo_uncertainty.methods``: IPr, Ensemble, MC-Dropout, KG by
default) are :class:`~ipr_exp.methods.base.UncertaintyMethod` objects built from their
``_target_``; the stages below only orchestrate them and never branch on a name.
Stages (each reads only what earlier stages wrote under ``ctx.part_work_dir()``):

- ``perceive``: train the perception function F (a GA-Net-like net) N times from
  different seeds on the City training sessions against ground-truth disparity; member 0
  is F (the net IPr introspects and MC-Dropout samples), all N form the Ensemble. Each
  method then prepares (wraps the members, or trains its own net: KG) and runs over the
  ID / OOD frames and a calibration subset of the training frames; F's outputs and the
  methods' arrays go to ``perceive/<split>.npz`` and ``perceive/calibration.npz``.
- ``label``: autonomous supervision across sensors: per-pixel error of F's depth against
  the *supervisory* sensor on the training frames (``label/train_errors.npz``).
- ``train``: every method's fit: the introspection function I_F (pixel net; several
  seeds for IPr-Ensemble) by NLL on those errors; NLL calibration of sigma_h for
  MC-Dropout and Ensemble on the training frames (against ground truth, as the paper
  calibrates on its training data).
- ``evaluate``: failure prediction on ID (held-out City) and OOD (Neighborhood) frames,
  figures, and the compute cost of each method.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from torch import nn

from ipr_exp.atomic_io import atomic_open, atomic_write_text
from ipr_exp.components import component_kwargs
from ipr_exp.data.errors import DataError
from ipr_exp.data.sequence import Sequence
from ipr_exp.data.splits import resolve_split
from ipr_exp.evaluation.compute_cost import (
    COLUMNS,
    ComputeCost,
    cost_figure,
    perception_recipe,
)
from ipr_exp.evaluation.failure_prediction import (
    METRIC_COLUMNS,
    FailurePrediction,
    qualitative_figure,
    reliability_figure,
)
from ipr_exp.evaluation.learning_curve import learning_curve_figure
from ipr_exp.evaluation.perception_accuracy import COLUMNS as ACCURACY_COLUMNS
from ipr_exp.evaluation.perception_accuracy import AccuracyAccumulator
from ipr_exp.evaluation.sparsification import (
    failure_auroc,
    sparsification,
    sparsification_figure,
)
from ipr_exp.methods.base import (
    MEMBER_SEED_STRIDE,
    MEMBERS_FILE,
    MethodStage,
    UncertaintyMethod,
    batches,
    frame_tensors,
    gt_disparity,
)
from ipr_exp.perception.sgbm import auto_num_disparities
from ipr_exp.perception.stereo_tensors import disparity_to_depth
from ipr_exp.perception.stereo_weights import (
    add_metrics,
    export_members,
    load_members,
    member_files,
    read_provenance,
    why_not_usable,
)
from ipr_exp.pipeline import StageContext
from ipr_exp.progress import progress
from ipr_exp.report.degenerate import failure_table_reasons, record_degenerate
from ipr_exp.report.tables import write_table
from ipr_exp.tracking import git_info, lightning_logger
from ipr_exp.training.datasets import CropDataset, ordered_loader, seeded_loader
from ipr_exp.training.stereo_module import StereoNetModule
from ipr_exp.training.trainer import LAST, TrainerSettings, fingerprint, fit_resumable

#: name of the learned perception function in shared tables (hard_case_effects.csv)
F_NAME = "GA-Net-like"

log = logging.getLogger(__name__)

SPLITS = ("train", "id_test", "ood_test")
#: train/<this>: every method's fitted state (sigma_h, the number of I_F's nets, ...)
STATES_FILE = "method_states.json"
#: frames per inference batch of F
F_BATCH = 2


# ----------------------------------------------------------------------------- helpers


def _part_cfg(ctx: StageContext) -> DictConfig:
    """The part's config (torch's threads are the pipeline's: ``trainer.num_threads``)."""
    return ctx.cfg[ctx.part or "stereo_uncertainty"]


def _stage(ctx: StageContext) -> MethodStage:
    return MethodStage(ctx, _part_cfg(ctx))


def build_methods(cfg: DictConfig) -> list[UncertaintyMethod]:
    """The configured methods (``methods``: names of nodes of the part's config, each
    built from its ``_target_``), in table order."""
    out = []
    for name in cfg.methods:
        if name not in cfg:
            raise KeyError(f"stereo_uncertainty.methods names {name!r}, but there is no "
                           f"stereo_uncertainty.{name} node (one with a _target_)")
        method = instantiate(cfg[name])
        if not isinstance(method, UncertaintyMethod):
            raise TypeError(f"stereo_uncertainty.{name}._target_ builds a "
                            f"{type(method).__name__}, not an UncertaintyMethod")
        out.append(method)
    names = [m.name for m in out]
    if len(set(names)) != len(names):
        raise ValueError(f"stereo_uncertainty.methods: two methods share a name: {names}")
    return out


def frame_indices(n: int, max_frames: int) -> list[int]:
    """Evenly spaced frames (all if ``max_frames`` <= 0 or >= n)."""
    if max_frames <= 0 or max_frames >= n:
        return list(range(n))
    return sorted({int(round(i)) for i in np.linspace(0, n - 1, max_frames)})


def load_frames(seqs: list[Sequence], max_frames: int, need_supervisory: bool) -> dict:
    """Stack the chosen frames of ``seqs``: images, ground truth, supervisory depth."""
    out: dict[str, list] = {k: [] for k in ("left", "right", "depth", "supervisory", "fxb",
                                            "name", "tags")}
    for seq in seqs:
        if not seq.has_depth:
            raise DataError(f"{seq.path}: no ground-truth depth/ folder; the learned stereo "
                            "net is trained and evaluated against it")
        if need_supervisory and not seq.has_supervisory:
            raise DataError(f"{seq.path}: no supervisory/ folder; IPr is trained on the "
                            "supervisory sensor's depth")
        for i in frame_indices(len(seq), max_frames):
            f = seq[i]
            out["left"].append(f.left)
            out["right"].append(f.right)
            out["depth"].append(f.depth.astype(np.float32))
            sup = f.supervisory if f.supervisory is not None else np.full_like(f.depth, np.nan)
            out["supervisory"].append(sup.astype(np.float32))
            out["fxb"].append(seq.calib.fx * seq.calib.baseline_m)
            # hard-case tags (simulator only; 0 = untagged, also where a dataset has none)
            out["tags"].append(f.tags if f.tags is not None else
                               np.zeros(f.depth.shape, np.uint16))
            out["name"].append(f"{seq.environment}/{seq.name}/{i:06d}")
    if not out["left"]:
        raise DataError("stereo_uncertainty: the split has no frames")
    sizes = {a.shape for a in out["left"]}
    if len(sizes) != 1:
        raise DataError(f"stereo_uncertainty: sessions of one split differ in image size: "
                        f"{sorted(sizes)}")
    return {k: np.stack(v) if k != "name" else np.array(v) for k, v in out.items()}


# ----------------------------------------------------------------------------- perceive


def split_for_validation(frames: dict, val_sessions: int) -> tuple[dict, dict | None]:
    """F's fit frames and its validation frames: the last ``val_sessions`` *training*
    sessions are held out (never a test session); None when too few sessions."""
    sessions = list(dict.fromkeys(n.rsplit("/", 1)[0] for n in frames["name"]))
    if val_sessions <= 0 or len(sessions) <= val_sessions:
        if val_sessions > 0:
            log.warning("stereo_uncertainty: %d training session(s), none left to hold out "
                        "for validating F; no learning curve", len(sessions))
        return frames, None
    held = set(sessions[-val_sessions:])
    in_val = np.array([n.rsplit("/", 1)[0] in held for n in frames["name"]])
    return _subset(frames, list(np.flatnonzero(~in_val))), \
        _subset(frames, list(np.flatnonzero(in_val)))


def _stereo_stamp(ctx: StageContext, net_kwargs: dict, module_kwargs: dict, seed: int,
                  epochs: int, fit_disp: np.ndarray, fit_left: np.ndarray) -> str:
    """What makes a member's weights: architecture, schedule, trainer, seed and data."""
    cfg = _part_cfg(ctx)
    trainer = OmegaConf.to_container(ctx.cfg.trainer, resolve=True)
    sched = OmegaConf.to_container(cfg.schedule, resolve=True)
    stereo_sched = {k: v for k, v in sched.items() if k.startswith(("stereo_", "crop_"))}
    return fingerprint(net_kwargs, module_kwargs, stereo_sched, trainer, seed, epochs,
                       fit_disp, fit_left)


def training_data_id(fit: dict, seqs: list[Sequence]) -> str:
    """What F's fit frames are: for simulated sessions the generator's config hash and
    version per session and the frame names (stable across machines whose renderers
    differ in the last bit); for other data the frames' content."""
    meta = {f"{s.environment}/{s.name}": s.meta for s in seqs}
    used = sorted({n.rsplit("/", 1)[0] for n in fit["name"]})
    if all(meta.get(u, {}).get("config_hash") for u in used):
        return fingerprint([(u, meta[u]["config_hash"], meta[u].get("generator_version"))
                            for u in used], list(map(str, fit["name"])))
    return fingerprint(gt_disparity(fit), fit["left"])


def train_stereo_members(ctx: StageContext, frames: dict,
                         seqs: list[Sequence] | None = None) -> list[nn.Module]:
    """Train the N GA-Net-like nets (Ensemble members; member 0 is F) on the training
    sessions, validating on held-out training sessions each epoch."""
    cfg = _part_cfg(ctx)
    sched = cfg.schedule
    members = int(cfg.ensemble.members)
    net_kwargs = component_kwargs(cfg.perception)
    architecture = str(cfg.perception._target_)
    settings: TrainerSettings = instantiate(ctx.cfg.trainer)
    fit, val = split_for_validation(frames, int(sched.stereo_val_sessions))
    fit_disp = gt_disparity(fit)
    batch = int(sched.stereo_batch_size)
    steps = int(sched.stereo_steps_per_epoch)
    crop = sched.stereo_crop
    ds = CropDataset({"left": fit["left"], "right": fit["right"], "disparity": fit_disp},
                     (int(crop[0]), int(crop[1])), length=steps * batch if steps else None)
    val_loader = None
    if val is not None:
        val_loader = ordered_loader(CropDataset(
            {"left": val["left"], "right": val["right"], "disparity": gt_disparity(val)},
            None), 2)
    module_kwargs = {"lr": float(sched.stereo_lr),
                     "weight_decay": float(sched.stereo_weight_decay),
                     "augment": float(sched.stereo_augment)}
    epochs = int(sched.stereo_epochs)
    commit = git_info(Path(ctx.cfg.paths.root))[0]  # the code that trains, before it runs
    seeds = [int(ctx.cfg.seed) + MEMBER_SEED_STRIDE * m for m in range(members)]
    data_hash = training_data_id(fit, seqs or [])
    weights = cfg.weights
    committed = _committed_members(ctx, weights.get("init"), net_kwargs, architecture,
                                   data_hash, seeds)
    if committed is not None:
        nets, curves, files = committed
        _learning_curve(ctx, curves, val)
        _record_members(ctx, files)
        return nets
    nets, curves = [], {}
    for m, seed in enumerate(seeds):
        torch.manual_seed(seed)  # initialisation differs per member
        module = StereoNetModule(net_kwargs, architecture=architecture,
                                 log_prefix=f"stereo_net{m}", **module_kwargs)
        loader = seeded_loader(ds, batch, seed)  # and data order
        stamp = _stereo_stamp(ctx, net_kwargs, module_kwargs, seed, epochs, fit_disp,
                              fit["left"])
        fit_resumable(module, loader, settings, epochs, _stage(ctx).ckpt_dir("stereo_net", m), seed,
                      logger=lightning_logger(ctx.tracker), stamp=stamp,
                      val_loader=val_loader)
        curves[f"member{m}"] = list(module.val_history)
        nets.append(module.net.eval())
    if weights.get("export"):
        folder = _weights_dir(ctx, weights["export"])
        export_members(folder, nets, seeds, list(curves.values()), {
            "architecture": architecture, "net_kwargs": net_kwargs, "data_hash": data_hash,
            "seed": int(ctx.cfg.seed),
            "git_commit": commit,
            "config": OmegaConf.to_container(cfg, resolve=True),
            "command": "make stereo-weights",
            "fit_sessions": sorted({n.rsplit("/", 1)[0] for n in fit["name"]}),
            "val_sessions": sorted({n.rsplit("/", 1)[0] for n in val["name"]})
            if val is not None else []})
        log.info("stereo_uncertainty: exported the %d members to %s", members, folder)
    _learning_curve(ctx, curves, val)
    _record_members(ctx, [_stage(ctx).ckpt_dir("stereo_net", m) / LAST for m in range(members)])
    return nets



def _record_members(ctx: StageContext, files: list[Path]) -> None:
    """Which files hold the members perceive used (checkpoints or committed weights)."""
    out = ctx.part_work_dir() / "perceive"
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / MEMBERS_FILE, json.dumps([str(f) for f in files], indent=2))


#: the source checkout (editable install): where the committed weights live
_CHECKOUT = Path(__file__).resolve().parents[3]


def _weights_dir(ctx: StageContext, folder: str, must_exist: bool = False) -> Path:
    """``folder`` as given if absolute; else under paths.root, or (for reading) under the
    source checkout, so a run from another project folder still finds committed weights."""
    path = Path(folder)
    if path.is_absolute():
        return path
    here = Path(ctx.cfg.paths.root) / path
    if must_exist and not here.exists() and (_CHECKOUT / path).exists():
        return _CHECKOUT / path
    return here


def _committed_members(ctx: StageContext, folder: str | None, net_kwargs: dict,
                       architecture: str, data_hash: str, seeds: list[int]
                       ) -> tuple[list[nn.Module], dict[str, list], list[Path]] | None:
    """The committed members when they are what this run would train, else None."""
    if not folder:
        return None
    path = _weights_dir(ctx, folder, must_exist=True)
    if not path.exists():
        log.warning("stereo_uncertainty: committed stereo weights %s not found; training F "
                    "from scratch with the profile's schedule", path)
        ctx.tracker.set_tag("stereo_weights", f"trained from scratch ({path} not found)")
        return None
    prov = read_provenance(path)
    why = why_not_usable(prov, net_kwargs, data_hash, seeds, architecture)
    if why is not None:
        log.warning("stereo_uncertainty: not using the committed stereo weights in %s: %s; "
                    "training from scratch with the profile's schedule instead", path, why)
        ctx.tracker.set_tag("stereo_weights", f"trained from scratch ({why})"[:500])
        return None
    nets = load_members(path, prov)
    log.info("stereo_uncertainty: F's %d members from the committed weights in %s "
             "(trained by %s at commit %s)", len(nets), path, prov.get("command"),
             str(prov.get("git_commit"))[:10])
    ctx.tracker.set_tag("stereo_weights", f"committed: {folder}")
    curves = {f"member{k}": list(m.get("val_history", []))
              for k, m in enumerate(prov["members"])}
    return nets, curves, member_files(path, prov)


def _learning_curve(ctx: StageContext, curves: dict[str, list], val: dict | None) -> None:
    out = ctx.part_work_dir() / "perceive"
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "learning_curve.json", json.dumps(curves, indent=2))
    if val is not None and any(curves.values()):
        path = ctx.results_dir / "stereo_learning_curve.png"
        learning_curve_figure(curves, str(path),
                              sorted({n.rsplit("/", 1)[0] for n in val["name"]}))
        ctx.tracker.log_artifact(path, "figures")


@torch.no_grad()
def run_perception(net: nn.Module, frames: dict, batch: int = F_BATCH,
                   desc: str = "F") -> dict[str, np.ndarray]:
    """F's disparity and depth for every frame."""
    out: dict[str, list] = {"f_disp": [], "f_depth": []}
    for sl in progress(batches(len(frames["left"]), batch), desc, "batch"):
        left, right, fxb = frame_tensors(frames, sl)
        disp = net.eval()(left, right)
        out["f_disp"].append(disp)
        out["f_depth"].append(disparity_to_depth(disp, 1.0, net.min_disparity) * fxb)
    return {k: torch.cat(v).numpy().astype(np.float32) for k, v in out.items()}


def _f_and_sgbm_accuracy(frames: dict, f_disp: np.ndarray, sgbm: Any, max_depth: float,
                         threshold: float) -> dict[str, AccuracyAccumulator]:
    """F's accuracy (from its disparities) and SGBM's on the same frames."""
    accs = {F_NAME: AccuracyAccumulator(max_depth, threshold),
            "SGBM": AccuracyAccumulator(max_depth, threshold)}
    width = frames["left"].shape[2]
    for j in range(len(frames["left"])):
        fxb = float(frames["fxb"][j])
        accs[F_NAME].add(f_disp[j], frames["depth"][j], fxb)
        nd = auto_num_disparities(fxb, sgbm.min_depth_m, width)
        accs["SGBM"].add(sgbm.disparity(frames["left"][j], frames["right"][j], nd),
                         frames["depth"][j], fxb)
    return accs


def _subset(frames: dict, idx: list[int]) -> dict:
    return {k: v[idx] for k, v in frames.items()}


def perceive(ctx: StageContext) -> None:
    """Train F's members; run F on every split and every method's perceive hook on the
    test splits and on ``schedule.calibration_frames`` evenly spaced training frames (0:
    all), which is what the baselines' sigma_h calibration needs
    (``perceive/calibration.npz``)."""
    cfg, stage = _part_cfg(ctx), _stage(ctx)
    sched = cfg.schedule
    out_dir = ctx.part_work_dir() / "perceive"
    out_dir.mkdir(parents=True, exist_ok=True)
    train_seqs = resolve_split(ctx.cfg.dataset, "train")
    train = load_frames(train_seqs, int(sched.train_frames_per_session), need_supervisory=True)
    nets = train_stereo_members(ctx, train, train_seqs)
    methods = build_methods(cfg)
    train_id = training_data_id(train, train_seqs)
    for method in methods:
        method.prepare(stage, nets, train, train_id)
    sgbm = instantiate(cfg.sgbm)  # F's accuracy beside the classical matcher's
    max_depth, threshold = float(cfg.evaluation.max_depth_m), float(cfg.evaluation.threshold_m)
    metrics: dict[str, float] = {}
    accuracy: list[dict] = []
    for split in SPLITS:
        frames = train if split == "train" else load_frames(
            resolve_split(ctx.cfg.dataset, split), int(sched.eval_frames_per_session),
            need_supervisory=False)
        res = run_perception(nets[0], frames, desc=f"F {split}")
        torch.manual_seed(int(ctx.cfg.seed))  # reproducible dropout masks
        kept = {k: v for k, v in frames.items() if k != "right"}
        if split == "train":
            idx = frame_indices(len(frames["left"]), int(sched.get("calibration_frames", 0)))
            calib = _subset(frames, idx)
            base: dict[str, np.ndarray] = {}
            for method in methods:
                base.update(method.perceive(calib, "calibration").arrays)
            with atomic_open(out_dir / "calibration.npz") as fh:
                np.savez(fh, depth=calib["depth"], name=calib["name"], **base)
            metrics["train/calibration_frames"] = float(len(idx))
        else:  # the accuracy table is of the test splits only
            accs = _f_and_sgbm_accuracy(frames, res["f_disp"], sgbm, max_depth, threshold)
            own: dict[str, AccuracyAccumulator] = {}
            for method in methods:
                got = method.perceive(frames, split)
                res.update(got.arrays)
                own.update(got.accuracy)
            accs = {F_NAME: accs[F_NAME], **own, "SGBM": accs["SGBM"]}
            accuracy += [acc.row(name, split) for name, acc in accs.items()]
        with atomic_open(out_dir / f"{split}.npz") as fh:
            np.savez(fh, **kept, **res)
        gt = frames["depth"]
        ok = np.isfinite(gt) & (gt > 0) & (gt <= float(cfg.evaluation.max_depth_m))
        err = np.abs(res["f_depth"] - gt)[ok]
        metrics[f"{split}/f_depth_mae_m"] = float(err.mean())
        metrics[f"{split}/f_failure_rate"] = float(
            (err > float(cfg.evaluation.threshold_m)).mean())
        metrics[f"{split}/frames"] = float(len(gt))
    for row in accuracy:
        key = f"{row['split']}/{row['method']}".replace(" ", "_")
        metrics.update({f"accuracy/{key}/{k}": float(row[k])
                        for k in ("epe", "bad_2", "failure_rate")})
    ctx.tracker.log_metrics(metrics)
    atomic_write_text(out_dir / "metrics.json", json.dumps(metrics, indent=2, sort_keys=True))
    atomic_write_text(out_dir / "perception_accuracy.json", json.dumps(accuracy, indent=2))
    export = cfg.weights.export
    if export:  # the exported weights' provenance gets the accuracy they reach
        add_metrics(_weights_dir(ctx, export), {"perception_accuracy": accuracy})
    log.info("stereo_uncertainty perceive: %s", metrics)


# ----------------------------------------------------------------------------- label


def label(ctx: StageContext) -> None:
    cfg = _part_cfg(ctx)
    data = _stage(ctx).load("perceive/train.npz", "perceive")
    labeler = instantiate(cfg.labeler)
    ref_key = "supervisory" if labeler.reference == "supervisory" else "depth"
    errors = np.stack([labeler.error_map(p, r)
                       for p, r in zip(data["f_depth"], data[ref_key], strict=True)])
    out_dir = ctx.part_work_dir() / "label"
    out_dir.mkdir(parents=True, exist_ok=True)
    with atomic_open(out_dir / "train_errors.npz") as fh:
        np.savez(fh, error=errors.astype(np.float32))
    valid = np.isfinite(errors)
    gt_err = data["f_depth"] - data["depth"]
    both = valid & np.isfinite(gt_err)
    metrics = {
        "label/labelled_fraction": float(valid.mean()),
        "label/mean_abs_error_m": float(np.abs(errors[valid]).mean()) if valid.any() else 0.0,
        # how well autonomous supervision agrees with ground truth (never used to train)
        "label/abs_diff_vs_gt_error_m": float(np.abs(errors[both] - gt_err[both]).mean())
        if both.any() else 0.0,
    }
    ctx.tracker.log_metrics(metrics)
    atomic_write_text(out_dir / "metrics.json", json.dumps(metrics, indent=2, sort_keys=True))


# ----------------------------------------------------------------------------- train


def train(ctx: StageContext) -> None:
    """Every method's fit (I_F's nets, the baselines' sigma_h), in table order; their
    states go to ``train/method_states.json`` for evaluate."""
    stage = _stage(ctx)
    states = {m.name: m.fit(stage) for m in build_methods(stage.cfg)}
    out_dir = ctx.part_work_dir() / "train"
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out_dir / STATES_FILE, json.dumps(states, indent=2))
    ctx.tracker.log_metrics({f"{key}/{name}": float(v) for name, st in states.items()
                             for key, v in st.items() if isinstance(v, int | float)})


# ----------------------------------------------------------------------------- evaluate


def _hard_case_effects(ctx: StageContext, cfg: DictConfig, work: Path) -> None:
    """F's failure rate and bad-2 inside each hard-case tag vs untagged pixels (test splits)."""
    from ipr_exp.evaluation.hard_case_effects import (
        PixelEffects,
        effects_table,
        tag_names,
        textured_mask,
        write_effects,
    )

    hc = cfg.hard_case_effects
    by_split: dict[str, PixelEffects] = {}
    for split in ("id_test", "ood_test"):
        seqs = resolve_split(ctx.cfg.dataset, split)
        data = _stage(ctx).load(f"perceive/{split}.npz", "perceive")
        if not seqs or not any(s.has_tags for s in seqs) or "tags" not in data:
            continue
        eff = PixelEffects(tag_names(seqs[0].meta), float(hc.failure_threshold_m),
                           float(hc.bad_px), max_depth_m=float(hc.max_depth_m))
        for j in range(len(data["depth"])):
            eff.add(data["f_depth"][j], data["depth"][j], data["tags"][j],
                    float(data["fxb"][j]), textured_mask(data["left"][j]))
        by_split[split] = eff
    if by_split:
        for p in write_effects(ctx.results_dir, effects_table(by_split, F_NAME), [F_NAME]):
            ctx.tracker.log_artifact(p, "tables")


def _accuracy_table(ctx: StageContext, work: Path) -> pd.DataFrame:
    """perception_accuracy.csv: F, every Ensemble member and SGBM on ID / OOD."""
    rows = json.loads(_read_text(work / "perceive" / "perception_accuracy.json", "perceive"))
    df = pd.DataFrame(rows)[ACCURACY_COLUMNS]
    ctx.tracker.log_artifact(write_table(df, ctx.results_dir, "perception_accuracy"), "tables")
    return df


def _read_text(path: Path, stage: str) -> str:
    if not path.exists():
        raise FileNotFoundError(f"{path}: not found; run the {stage} stage first")
    return path.read_text()


def guard_degenerate(ctx: StageContext, stem: str, failure_rate: float,
                     f_epe_px: float | None) -> list[str]:
    """Say so (log, MLflow tag, REPORT.md via degenerate.json) when a failure-prediction
    table cannot mean anything; returns the reasons (empty: the table is meaningful)."""
    lim = _part_cfg(ctx).degenerate
    reasons = failure_table_reasons(failure_rate, f_epe_px, float(lim.min_failure_rate),
                                    float(lim.max_failure_rate),
                                    float(lim.max_perception_epe_px))
    record_degenerate(ctx.results_dir, stem, reasons)
    if reasons:
        log.warning("%s is degenerate: %s", stem, "; ".join(reasons))
        ctx.tracker.set_tag(f"degenerate.{stem}", "; ".join(reasons)[:500])
    return reasons


def merged_order(orders: list[list[str]]) -> list[str]:
    """Row names of several splits in one order: each new name right after the name it
    follows in its own split (IPr-Ensemble after IPr)."""
    out: list[str] = []
    for names in orders:
        for i, name in enumerate(names):
            if name not in out:
                out.insert(out.index(names[i - 1]) + 1 if i else 0, name)
    return out


def evaluate(ctx: StageContext) -> None:
    cfg, stage = _part_cfg(ctx), _stage(ctx)
    ev: FailurePrediction = instantiate(cfg.evaluation)
    work = ctx.part_work_dir()
    accuracy = _accuracy_table(ctx, work)
    states = json.loads(_read_text(work / "train" / STATES_FILE, "train"))
    methods = build_methods(cfg)
    missing = [m.name for m in methods if m.name not in states]
    if missing:
        raise FileNotFoundError(f"{work / 'train' / STATES_FILE}: no state of {missing}; "
                                "run the train stage with these methods first")
    curves: dict[str, dict] = {}
    sparse: dict[str, dict] = {}
    panels, orders = [], []
    metrics: dict[str, float] = {}
    for split, stem in (("id_test", "failure_prediction_id"),
                        ("ood_test", "failure_prediction_ood")):
        data = stage.load(f"perceive/{split}.npz", "perceive")
        outputs = [o for m in methods for o in m.outputs(stage, split, data, states[m.name])]
        orders.append([o.row for o in outputs])
        table = []
        tag = "ID" if split == "id_test" else "OOD"
        frame = len(data["left"]) // 2
        gt = data["depth"]
        panel_rows = {}
        for out in outputs:
            ok = ev.in_range(gt, out.estimate)
            dist = out.distribution.masked(ok)
            err = (out.estimate - gt)[ok]
            m = ev.metrics(err, dist)
            sp = sparsification(err, dist.spread())
            m.update(ause_m=sp.ause, aurg_m=sp.aurg,
                     auroc=failure_auroc(err, ev.p_failure(dist), ev.threshold_m))
            sparse.setdefault(out.row, {})[tag] = sp
            table.append({"method": out.row, **m})
            metrics.update({f"{tag}/{out.row}/{key}": v for key, v in m.items()})
            curves.setdefault(out.row, {})[tag] = ev.reliability(err, dist)
            in_frame = np.zeros_like(ok)
            in_frame[frame] = ok[frame]
            p = np.zeros(gt.shape[1:], dtype=bool)
            p[ok[frame]] = ev.p_failure(out.distribution.masked(in_frame)) > ev.p_threshold
            panel_rows[out.row] = p
        in_range = ev.in_range(gt[frame], data["f_depth"][frame])
        with np.errstate(invalid="ignore"):
            gt_fail = np.abs(data["f_depth"][frame] - gt[frame]) > ev.threshold_m
        panels.append({"title": f"{tag}: {data['name'][frame]}", "image": data["left"][frame],
                       "in_range": in_range,
                       "rows": {"Ground truth (F)": gt_fail & in_range, **panel_rows}})
        df = pd.DataFrame(table)
        df = df[METRIC_COLUMNS + [c for c in df.columns if c not in METRIC_COLUMNS]]
        f_row = accuracy[(accuracy["method"] == F_NAME) & (accuracy["split"] == split)]
        f_ok = ev.in_range(gt, data["f_depth"])
        guard_degenerate(ctx, stem, ev.failure_rate((data["f_depth"] - gt)[f_ok]),
                         float(f_row["epe"].iloc[0]) if len(f_row) else None)
        path = write_table(df, ctx.results_dir, stem)
        ctx.tracker.log_artifact(path, "tables")
    _hard_case_effects(ctx, cfg, work)
    sparsification_figure(sparse, str(ctx.results_dir / "failure_sparsification.png"))
    ctx.tracker.log_artifact(ctx.results_dir / "failure_sparsification.png", "figures")
    # qualitative figure: the rows of every split (a method may report on one split only)
    rows = ["Ground truth (F)", *merged_order(orders)]
    for panel in panels:
        panel["rows"] = {r: panel["rows"].get(r, np.zeros_like(panel["in_range"]))
                         for r in rows}
    qualitative_figure(panels, str(ctx.results_dir / "failure_qualitative.png"))
    reliability_figure(curves, str(ctx.results_dir / "failure_reliability.png"))
    for png in ("failure_qualitative.png", "failure_reliability.png"):
        ctx.tracker.log_artifact(ctx.results_dir / png, "figures")
    # compute cost, on the experiment's image size
    costs: ComputeCost = instantiate(cfg.compute_cost)
    h, w = data["left"].shape[1:3]
    rows_cost = costs.measure([(m.name, m.cost_recipe(stage)) for m in methods],
                              perception_recipe(str(stage.stereo_files()[0])), int(h), int(w),
                              float(data["fxb"][0]))
    cost_df = pd.DataFrame(rows_cost)[COLUMNS]
    path = write_table(cost_df, ctx.results_dir, "compute_cost")
    cost_figure(rows_cost, str(ctx.results_dir / "compute_cost.png"))
    ctx.tracker.log_artifact(path, "tables")
    ctx.tracker.log_artifact(ctx.results_dir / "compute_cost.png", "figures")
    for r in rows_cost:
        metrics.update({f"cost/{r['method']}/{k}": float(r[k]) for k in
                        ("time_ms", "memory_mb", "time_ratio_vs_ipr", "memory_ratio_vs_ipr",
                         "total_time_ms", "total_memory_mb", "total_time_ratio_vs_ipr")})
    ctx.tracker.log_metrics({k.replace("-", "_"): v for k, v in metrics.items()})


STAGES = {"perceive": perceive, "label": label, "train": train, "evaluate": evaluate}
