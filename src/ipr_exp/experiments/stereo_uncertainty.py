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
  figures, the compute cost of each method, and conformal error bounds calibrated on
  frames held out of every fit (``perceive/conformal.npz``; docs/STEREO_NET.md).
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
from omegaconf import DictConfig
from torch import nn

from ipr_exp.atomic_io import atomic_open, atomic_write_text
from ipr_exp.contracts.members import MEMBERS_FILE
from ipr_exp.data.errors import DataError
from ipr_exp.data.frame_stack import load_frames, subset_frames
from ipr_exp.data.sampling import frame_indices
from ipr_exp.data.splits import resolve_split
from ipr_exp.evaluation.compute_cost import (
    COLUMNS,
    ComputeCost,
    perception_recipe,
)
from ipr_exp.evaluation.failure_prediction import FailurePrediction
from ipr_exp.evaluation.failure_study import FailureStudy
from ipr_exp.evaluation.perception_accuracy import COLUMNS as ACCURACY_COLUMNS
from ipr_exp.evaluation.perception_accuracy import AccuracyAccumulator, f_error_metrics
from ipr_exp.labelers.base import Labeler
from ipr_exp.methods.base import (
    CONFORMAL_SPLIT,
    MethodStage,
    UncertaintyMethod,
    batches,
    frame_tensors,
)
from ipr_exp.perception.sgbm import auto_num_disparities
from ipr_exp.perception.stereo_tensors import disparity_to_depth
from ipr_exp.perception.stereo_weights import (
    add_metrics,
)
from ipr_exp.pipeline import StageContext
from ipr_exp.progress import progress
from ipr_exp.report.degenerate import failure_table_reasons, record_degenerate
from ipr_exp.report.stereo_figures import cost_figure
from ipr_exp.report.tables import write_table
from ipr_exp.stages.conformal_sessions import conformal_sessions
from ipr_exp.training.stereo_members import (
    train_stereo_members,
    training_data_id,
    weights_dir,
)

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


# ----------------------------------------------------------------------------- perceive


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


def perceive(ctx: StageContext) -> None:
    """Train F's members; run F on every split and every method's perceive hook on the
    test splits and on ``schedule.calibration_frames`` evenly spaced training frames (0:
    all), which is what the baselines' sigma_h calibration needs
    (``perceive/calibration.npz``)."""
    cfg, stage = _part_cfg(ctx), _stage(ctx)
    sched = cfg.schedule
    out_dir = ctx.part_work_dir() / "perceive"
    out_dir.mkdir(parents=True, exist_ok=True)
    # a run that applies another run's trained parts (paths.trained_dir) reads no training
    # frames: F, its members and KG come from that run, and nothing is fitted
    applied = ctx.trained_dir is not None
    train_seqs = [] if applied else resolve_split(ctx.cfg.dataset, "train")
    train = {} if applied else load_frames(train_seqs, int(sched.train_frames_per_session),
                                           need_supervisory=True)
    nets = train_stereo_members(stage.ctx, stage.cfg, train, train_seqs)
    methods = build_methods(cfg)
    train_id = "" if applied else training_data_id(train, train_seqs)
    for method in methods:
        method.prepare(stage, nets, train, train_id)
    sgbm = instantiate(cfg.sgbm)  # F's accuracy beside the classical matcher's
    metrics: dict[str, float] = {}
    accuracy: list[dict] = []
    for split in SPLITS:
        if applied and split == "train":
            continue
        frames = train if split == "train" else load_frames(
            resolve_split(ctx.cfg.dataset, split), int(sched.eval_frames_per_session),
            need_supervisory=False)
        accuracy += _perceive_split(ctx, split, frames, nets[0], methods, sgbm, out_dir,
                                    metrics)
    _perceive_conformal(ctx, nets[0], methods, out_dir, metrics)
    _write_perceive_metrics(ctx, accuracy, metrics, out_dir)


def _perceive_split(ctx: StageContext, split: str, frames: dict, f: nn.Module,
                    methods: list[UncertaintyMethod], sgbm: Any, out_dir: Path,
                    metrics: dict[str, float]) -> list[dict]:
    """F and every method's perceive hook on one split's frames -> ``<split>.npz``; the
    accuracy rows of F, the methods' own estimates and SGBM (test splits only)."""
    cfg = _part_cfg(ctx)
    res = run_perception(f, frames, desc=f"F {split}")
    torch.manual_seed(int(ctx.cfg.seed))  # reproducible dropout masks
    kept = {k: v for k, v in frames.items() if k != "right"}
    rows: list[dict] = []
    if split == "train":
        _perceive_calibration(cfg, frames, methods, out_dir, metrics)
    else:  # the accuracy table is of the test splits only
        max_depth, threshold = float(cfg.evaluation.max_depth_m), float(cfg.evaluation.threshold_m)
        accs = _f_and_sgbm_accuracy(frames, res["f_disp"], sgbm, max_depth, threshold)
        own: dict[str, AccuracyAccumulator] = {}
        for method in methods:
            got = method.perceive(frames, split)
            res.update(got.arrays)
            own.update(got.accuracy)
        accs = {F_NAME: accs[F_NAME], **own, "SGBM": accs["SGBM"]}
        rows = [acc.row(name, split) for name, acc in accs.items()]
    with atomic_open(out_dir / f"{split}.npz") as fh:
        np.savez(fh, **kept, **res)
    metrics.update(f_error_metrics(split, res["f_depth"], frames["depth"],
                                   float(cfg.evaluation.max_depth_m),
                                   float(cfg.evaluation.threshold_m)))
    return rows


def _perceive_calibration(cfg: DictConfig, train: dict, methods: list[UncertaintyMethod],
                          out_dir: Path, metrics: dict[str, float]) -> None:
    """The methods' arrays on the training frames the baselines' sigma_h is fitted on."""
    idx = frame_indices(len(train["left"]), int(cfg.schedule.get("calibration_frames", 0)))
    calib = subset_frames(train, idx)
    base: dict[str, np.ndarray] = {}
    for method in methods:
        base.update(method.perceive(calib, "calibration").arrays)
    with atomic_open(out_dir / "calibration.npz") as fh:
        np.savez(fh, depth=calib["depth"], name=calib["name"], **base)
    metrics["train/calibration_frames"] = float(len(idx))


def _perceive_conformal(ctx: StageContext, f: nn.Module, methods: list[UncertaintyMethod],
                        out_dir: Path, metrics: dict[str, float]) -> None:
    """Every method's arrays on the frames its conformal bounds are calibrated on."""
    cfg = _part_cfg(ctx)
    conformal = conformal_sessions(ctx.cfg, ctx.part or "stereo_uncertainty")
    if not conformal:
        return
    frames = load_frames(conformal, int(cfg.conformal.frames_per_session),
                         need_supervisory=False)
    res = run_perception(f, frames, desc="F conformal")
    for method in methods:
        res.update(method.perceive(frames, CONFORMAL_SPLIT).arrays)
    kept = {k: v for k, v in frames.items() if k != "right"}
    with atomic_open(out_dir / f"{CONFORMAL_SPLIT}.npz") as fh:
        np.savez(fh, **kept, **res)
    metrics[f"{CONFORMAL_SPLIT}/frames"] = float(len(frames["left"]))


def _write_perceive_metrics(ctx: StageContext, accuracy: list[dict],
                            metrics: dict[str, float], out_dir: Path) -> None:
    for row in accuracy:
        key = f"{row['split']}/{row['method']}".replace(" ", "_")
        metrics.update({f"accuracy/{key}/{k}": float(row[k])
                        for k in ("epe", "bad_2", "failure_rate")})
    ctx.tracker.log_metrics(metrics)
    atomic_write_text(out_dir / "metrics.json", json.dumps(metrics, indent=2, sort_keys=True))
    atomic_write_text(out_dir / "perception_accuracy.json", json.dumps(accuracy, indent=2))
    export = _part_cfg(ctx).weights.export
    if export:  # the exported weights' provenance gets the accuracy they reach
        add_metrics(weights_dir(ctx, export), {"perception_accuracy": accuracy})
    log.info("stereo_uncertainty perceive: %s", metrics)


# ----------------------------------------------------------------------------- label


def label(ctx: StageContext) -> None:
    if ctx.trained_dir is not None:
        log.info("stereo_uncertainty label: skipped (the trained parts of %s are applied; "
                 "labels feed only their fit)", ctx.trained_dir)
        return
    cfg = _part_cfg(ctx)
    data = ctx.load_npz("perceive/train.npz", "perceive")
    labeler: Labeler = instantiate(cfg.labeler)
    if labeler.reference not in data:
        raise DataError(f"stereo_uncertainty.labeler.reference={labeler.reference!r}: "
                        f"perceive keeps {sorted(data)} per frame")
    errors = np.stack([labeler.error_samples(p, r) for p, r in
                       zip(data["f_depth"], data[labeler.reference], strict=True)])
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
        data = ctx.load_npz(f"perceive/{split}.npz", "perceive")
        if not seqs or not any(s.has_tags for s in seqs) or "tags" not in data:
            continue
        eff = PixelEffects(tag_names(seqs[0].meta), float(hc.failure_threshold_m),
                           float(hc.bad_px), max_depth_m=float(hc.max_depth_m))
        for j in range(len(data["depth"])):
            eff.add(data["f_depth"][j], data["depth"][j], data["tags"][j],
                    float(data["fxb"][j]), textured_mask(data["left"][j]),
                    session=str(data["name"][j]).rsplit("/", 1)[0])
        by_split[split] = eff
    if by_split:
        for p in write_effects(ctx.results_dir, effects_table(by_split, F_NAME), [F_NAME]):
            ctx.tracker.log_artifact(p, "tables")


def _conformal_rows(stage: MethodStage, outputs: list, data: dict[str, np.ndarray]) -> list:
    """Every method's rows as (estimate, sigma), and the constant-width reference."""
    from ipr_exp.evaluation.conformal_study import CONSTANT_ROW, Row

    rows = [Row(o.row, o.estimate, np.asarray(o.distribution.spread())) for o in outputs]
    return rows + [Row(CONSTANT_ROW, data["f_depth"], np.ones_like(data["f_depth"]))]


def _split_outputs(stage: MethodStage, methods: list[UncertaintyMethod], states: dict,
                   split: str, data: dict[str, np.ndarray]) -> list:
    return [o for m in methods for o in m.outputs(stage, split, data, states[m.name])]


def _conformal_study(stage: MethodStage, methods: list[UncertaintyMethod], states: dict,
                     ev: FailurePrediction) -> Any:
    """The conformal study calibrated on the held-out frames (perceive/conformal.npz), or
    None when there are none (switched off, or no calibration sessions: logged)."""
    from ipr_exp.evaluation.conformal_study import ConformalStudy

    node = stage.cfg.get("conformal")
    if not node or not node.enabled or not (
            stage.work / "perceive" / f"{CONFORMAL_SPLIT}.npz").is_file():
        log.info("stereo_uncertainty evaluate: no conformal calibration frames; "
                 "conformal_coverage.csv not written")
        return None
    study = ConformalStudy(levels=[float(v) for v in node.levels],
                           aci_gamma=float(node.aci_gamma),
                           min_tag_pixels=int(node.min_tag_pixels), in_range=ev.in_range)
    cal = stage.ctx.load_npz(f"perceive/{CONFORMAL_SPLIT}.npz", "perceive")
    study.calibrate(_conformal_rows(
        stage, _split_outputs(stage, methods, states, CONFORMAL_SPLIT, cal), cal),
        cal["depth"])
    return study


def _conformal_split(ctx: StageContext, stage: MethodStage, study: Any, split: str,
                     tag: str, outputs: list, data: dict[str, np.ndarray]
                     ) -> tuple[list[dict], dict]:
    """One test split's conformal rows (split-conformal and ACI), from the outputs the
    failure tables scored."""
    from ipr_exp.evaluation.hard_case_effects import tag_names

    seqs = resolve_split(ctx.cfg.dataset, split)
    names = tag_names(seqs[0].meta) if seqs and seqs[0].has_tags else []
    rows, got = study.score(tag, _conformal_rows(stage, outputs, data), data["depth"],
                            data["tags"], names, adaptive=True)
    return rows, {(tag, *k): v for k, v in got.items()}


def _write_conformal(ctx: StageContext, table: list[dict], series: dict) -> dict[str, float]:
    """conformal_coverage.csv, its figures and its MLflow metrics."""
    from ipr_exp.evaluation.conformal_study import COLUMNS as CONFORMAL_COLUMNS
    from ipr_exp.report.conformal_figures import aci_figure, coverage_figure

    df = pd.DataFrame(table)[CONFORMAL_COLUMNS]
    ctx.tracker.log_artifact(write_table(df, ctx.results_dir, "conformal_coverage"), "tables")
    for png, draw in (("conformal_coverage.png", lambda p: coverage_figure(df, p)),
                      ("conformal_aci.png", lambda p: aci_figure(series, p))):
        draw(ctx.results_dir / png)
        ctx.tracker.log_artifact(ctx.results_dir / png, "figures")
    return {f"conformal/{r.split}/{r.method}/{r.procedure}/{r.level:g}/{k}": float(getattr(r, k))
            for r in df.itertuples() for k in ("coverage", "width_m")
            if np.isfinite(float(getattr(r, k)))}


def _members_source(work: Path, applied_from: Path | None = None) -> str:
    """Where F and its Ensemble members came from, as the table says it: committed weights
    (trained by ``make stereo-weights`` at a longer schedule, seed 0 at ``profile=default``)
    or trained in this run at the profile's schedule. A seed that trains its own F gets a
    weaker net: the column keeps that beside every number it explains (issue 30)."""
    path = work / "perceive" / MEMBERS_FILE
    if not path.is_file():
        return "unknown"
    if applied_from is not None:
        return f"applied from {applied_from}"
    files = [Path(f) for f in json.loads(path.read_text())]
    if files and all("checkpoints" not in f.parts and "stereo_net" in f.parts
                     and f.suffix == ".pt" for f in files):
        return f"committed ({files[0].parent.as_posix()})"
    return "trained in this run"


def _accuracy_table(ctx: StageContext, work: Path) -> pd.DataFrame:
    """perception_accuracy.csv: F, every Ensemble member and SGBM on ID / OOD."""
    rows = json.loads(ctx.require(work / "perceive" / "perception_accuracy.json",
                                  "perceive").read_text())
    df = pd.DataFrame(rows)[ACCURACY_COLUMNS]
    source = _members_source(work, ctx.trained_dir)
    is_member = (df["method"] == F_NAME) | df["method"].str.startswith("Ensemble member")
    df["weights"] = np.where(is_member, source, "")
    ctx.tracker.log_artifact(write_table(df, ctx.results_dir, "perception_accuracy"), "tables")
    return df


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


def evaluate(ctx: StageContext) -> None:
    cfg, stage = _part_cfg(ctx), _stage(ctx)
    study = FailureStudy(instantiate(cfg.evaluation))
    work = ctx.part_work_dir()
    accuracy = _accuracy_table(ctx, work)
    methods, states = _trained_methods(ctx, cfg)
    bounds = _conformal_study(stage, methods, states, study.ev)
    conformal_table: list[dict] = []
    conformal_series: dict = {}
    for split, stem in (("id_test", "failure_prediction_id"),
                        ("ood_test", "failure_prediction_ood")):
        data = stage.ctx.load_npz(f"perceive/{split}.npz", "perceive")
        outputs = _split_outputs(stage, methods, states, split, data)
        tag = "ID" if split == "id_test" else "OOD"
        if bounds is not None:  # the same outputs the failure table scores
            rows, got = _conformal_split(ctx, stage, bounds, split, tag, outputs, data)
            conformal_table += rows
            conformal_series.update(got)
        df = study.add_split(tag, data, outputs)
        f_row = accuracy[(accuracy["method"] == F_NAME) & (accuracy["split"] == split)]
        guard_degenerate(ctx, stem, study.f_failure_rate(data),
                         float(f_row["epe"].iloc[0]) if len(f_row) else None)
        ctx.tracker.log_artifact(write_table(df, ctx.results_dir, stem), "tables")
    _hard_case_effects(ctx, cfg, work)
    if bounds is not None:
        study.metrics.update(_write_conformal(ctx, conformal_table, conformal_series))
    for png in study.write_figures(ctx.results_dir):
        ctx.tracker.log_artifact(png, "figures")
    _compute_cost(ctx, stage, methods, data, study.metrics)
    ctx.tracker.log_metrics({k.replace("-", "_"): v for k, v in study.metrics.items()})


def _trained_methods(ctx: StageContext, cfg: DictConfig
                     ) -> tuple[list[UncertaintyMethod], dict[str, Any]]:
    """The configured methods and the states the train stage left for them."""
    states_path = ctx.trained_part_dir() / "train" / STATES_FILE  # the trained run's
    states = json.loads(ctx.require(states_path, "train").read_text())
    methods = build_methods(cfg)
    missing = [m.name for m in methods if m.name not in states]
    if missing:
        raise FileNotFoundError(f"{states_path}: no state of {missing}; "
                                "run the train stage with these methods first")
    return methods, states


def _compute_cost(ctx: StageContext, stage: MethodStage, methods: list[UncertaintyMethod],
                  data: dict[str, np.ndarray], metrics: dict[str, float]) -> None:
    """The compute-cost table and figure, on the experiment's image size."""
    costs: ComputeCost = instantiate(_part_cfg(ctx).compute_cost)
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


STAGES = {"perceive": perceive, "label": label, "train": train, "evaluate": evaluate}
