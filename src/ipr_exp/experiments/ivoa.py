"""Part ``ivoa``: introspective stereo depth on SGBM (the paper's IVOA experiments).

Stages and the files they exchange (all under ``ctx.part_work_dir()``):

- ``perceive``: F = SGBM on every kept frame -> ``perceive/<split>/<env>__<session>.npz``
  (depth maps, frame indices, milliseconds per frame);
- ``label``: L_F = cross-sensor labeler, against the supervisory sensor and, to measure
  label noise, against ground truth -> ``label/<split>/<...>.npz`` (per-pixel error
  maps, per-patch labels, obstacle distances, hard-case tag fractions per patch);
- ``train``: I_F = patch classifier on the train split's supervisory labels ->
  ``checkpoints/last.ckpt``, stamped with the trainer's fingerprint (config, data, seed):
  a rerun with the same stamp resumes or reuses it, another stamp retrains;
- ``evaluate``: ID (``id_test``) and OOD (``ood_test``) classification against ground
  truth and supervisory labels, figures, and clustering of predicted failures.

Stages read the dataset and files of earlier stages only, so each one can be rerun alone.
"""

from __future__ import annotations

import json
import logging
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from ipr_exp.atomic_io import atomic_open, atomic_write_text
from ipr_exp.data.errors import DataError
from ipr_exp.data.sampling import frame_indices
from ipr_exp.data.splits import resolve_splits
from ipr_exp.evaluation.error_sources import BLIND_BAND, blind_band_frac, tag_fractions
from ipr_exp.evaluation.ivoa_evaluation import FailureSet, IvoaEvaluation, SplitScores
from ipr_exp.evaluation.label_noise import SplitLabelStats, pooled_noise_rate
from ipr_exp.evaluation.obstacle_errors import OperatingPoint, choose_operating_point, driven_m
from ipr_exp.introspection.patch_classifier import PatchClassifier
from ipr_exp.introspection.patch_decision import macro_f1
from ipr_exp.labelers.cross_sensor import CLASSES, UNKNOWN, CrossSensorLabeler
from ipr_exp.perception.obstacles import ObstacleDetector, PatchGrid
from ipr_exp.pipeline import StageContext
from ipr_exp.report.tables import write_table
from ipr_exp.safe_files import load_npz
from ipr_exp.stages.conformal_sessions import conformal_sessions
from ipr_exp.training.trainer import fingerprint

log = logging.getLogger(__name__)

EVAL_SPLITS = {"id_test": "ID", "ood_test": "OOD"}
#: sessions held out of every fit, on which the conformal class sets are calibrated
CONFORMAL = "conformal"
#: Where the train stage leaves the decision rule chosen on held-out training frames.
DECISION_RULE = "decision_rule.json"


# ------------------------------------------------------------------------------ helpers


def _settings(cfg: DictConfig) -> dict[str, Any]:
    return OmegaConf.to_container(cfg.ivoa, resolve=True)  # type: ignore[return-value]


def _file(ctx: StageContext, stage: str, split: str, seq: Any) -> Path:
    return ctx.part_work_dir() / stage / split / f"{seq.environment}__{seq.name}.npz"


def _read(ctx: StageContext, stage: str, split: str, seq: Any) -> dict[str, np.ndarray]:
    """An earlier stage's arrays for ``seq``, every member read once, pickles refused."""
    return load_npz(ctx.require(_file(ctx, stage, split, seq), stage), f"{stage} output")


def _detector(cfg: DictConfig, seq: Any) -> ObstacleDetector:
    """The configured detector; a camera height recorded in meta.json wins over config."""
    over = {}
    if "camera_height_m" in getattr(seq, "meta", {}):
        over["camera_height_m"] = float(seq.meta["camera_height_m"])
    return instantiate(cfg.ivoa.obstacles, **over)


def _splits(ctx: StageContext) -> dict[str, list[Any]]:
    """Every split's sessions; the test splits only when this run applies another run's
    trained classifier (``paths.trained_dir``): training sessions feed only the fit."""
    splits = resolve_splits(ctx.cfg.dataset)
    if ctx.trained_dir is not None:
        splits.pop("train", None)
    calibration = conformal_sessions(ctx.cfg, "ivoa")
    if calibration:
        splits[CONFORMAL] = calibration
    return splits


# ------------------------------------------------------------------------------ perceive


def perceive(ctx: StageContext) -> None:
    """Run F (SGBM) over the kept frames of every split and store the depth maps."""
    sgbm = instantiate(ctx.cfg.ivoa.perception)
    settings = _settings(ctx.cfg)
    times: list[float] = []
    for split, seqs in _splits(ctx).items():
        max_frames = int(settings["conformal"]["frames_per_session"] if split == CONFORMAL
                         else settings.get("max_frames_per_session", 0))
        for seq in seqs:
            idx = frame_indices(len(seq), max_frames)
            depths = []
            for i in idx:
                frame = seq[int(i)]
                t0 = time.perf_counter()
                depths.append(sgbm(frame.left, frame.right, seq.calib))
                times.append((time.perf_counter() - t0) * 1000)
            out = _file(ctx, "perceive", split, seq)
            out.parent.mkdir(parents=True, exist_ok=True)
            with atomic_open(out) as fh:
                np.savez_compressed(fh, depth=np.stack(depths).astype(np.float32), frames=idx)
    ctx.tracker.log_metrics({"sgbm_ms_per_frame": float(np.mean(times)) if times else 0.0,
                             "perceived_frames": float(len(times))})


# ------------------------------------------------------------------------------ label


def label(ctx: StageContext) -> None:
    """L_F: per-pixel errors and per-patch labels against the supervisory sensor and GT."""
    labeler: CrossSensorLabeler = instantiate(ctx.cfg.ivoa.labeler)
    gt_labeler = labeler.with_reference("depth")  # the same rule, to measure label noise
    metrics: dict[str, float] = {}
    summary: dict[str, Any] = {}
    for split, seqs in _splits(ctx).items():
        stats = SplitLabelStats(CLASSES)
        for seq in seqs:
            _label_session(ctx, labeler, gt_labeler, split, seq, stats)
        summary[split] = stats.summary()
        metrics.update(stats.metrics(split))
    metrics["label_noise_rate"] = pooled_noise_rate(  # of the experiment's own splits
        [(s["compared_patches"], s["label_noise_rate"]) for k, s in summary.items()
         if k != CONFORMAL])
    path = ctx.part_work_dir() / "label" / "summary.json"
    atomic_write_text(path, json.dumps(summary, indent=2) + "\n")
    ctx.tracker.log_metrics({k: v for k, v in metrics.items() if np.isfinite(v)})
    ctx.tracker.log_artifact(path)


def _label_session(ctx: StageContext, labeler: CrossSensorLabeler,
                   gt_labeler: CrossSensorLabeler, split: str, seq: Any,
                   stats: SplitLabelStats) -> None:
    """Label every perceived frame of ``seq`` against the supervisory sensor and, with
    the same rule (``gt_labeler``), against ground truth; write its npz."""
    data = _read(ctx, "perceive", split, seq)
    det = _detector(ctx.cfg, seq)
    grid = det.patch_grid(seq.width, seq.height)
    legend = {int(k): v for k, v in seq.meta.get("tag_legend", {}).items()}
    bits = sorted(legend)
    out: dict[str, list[np.ndarray]] = {k: [] for k in (
        "labels", "labels_gt", "pred_dist", "ref_dist", "gt_dist", "tag_frac", "error_map")}
    for j, i in enumerate(data["frames"]):
        frame = seq[int(i)]
        ref = labeler.supervision_of(frame)
        if ref is None:
            raise DataError(f"{seq.name}: no '{labeler.reference}' depth to label "
                            f"against ({seq.path})")
        pred = data["depth"][j]
        lab = labeler.error_samples(pred, ref, K=seq.calib.K, detector=det, grid=grid)
        err = labeler.error_map(pred, ref)
        gt = (gt_labeler.error_samples(pred, frame.depth, K=seq.calib.K, detector=det,
                                       grid=grid) if frame.depth is not None else None)
        stats.add(lab.labels, err, gt.labels if gt is not None else None)
        for k, v in (("labels", lab.labels), ("pred_dist", lab.pred_dist),
                     ("ref_dist", lab.ref_dist), ("error_map", err.astype(np.float16)),
                     ("tag_frac", tag_fractions(frame.tags, grid, bits))):
            out[k].append(v)
        if gt is not None:
            out["labels_gt"].append(gt.labels)
            out["gt_dist"].append(gt.ref_dist)
    _write_labels(_file(ctx, "label", split, seq), data["frames"], grid,
                  [legend[b] for b in bits], {k: np.stack(v) for k, v in out.items() if v})


def _write_labels(path: Path, frames: np.ndarray, grid: PatchGrid, tag_names: list[str],
                  arrays: dict[str, np.ndarray]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(path) as fh:
        np.savez_compressed(
            fh, frames=frames, boxes=grid.boxes,
            grid=grid.to_array(),
            tag_names=np.array(tag_names, dtype=str), **arrays)


# ------------------------------------------------------------------------------ patches


def _f_depths(ctx: StageContext, split: str, seq: Any, frames: np.ndarray) -> np.ndarray:
    """F's depth maps of ``frames`` (the perceive stage's), read once per session (an
    npz member is decompressed again on every access)."""
    path = ctx.require(_file(ctx, "perceive", split, seq), "perceive")
    per = load_npz(path, "perceive output")
    if not np.array_equal(per["frames"], frames):
        raise DataError(f"{seq.name}: the perceive and label stages ran on different frames "
                        f"(rerun label) ({path})")
    return per["depth"]


def _patches(ctx: StageContext, split: str, seqs: list[Any], model: PatchClassifier,
             val_fraction: float = 0.0) -> dict[str, np.ndarray]:
    """Network inputs of every labelled patch, with its supervisory label and distances.

    ``val`` marks the patches of the last ``val_fraction`` of each session's frames: held
    out to monitor training and to choose the operating point (never test sessions).
    With ``perception_input`` the inputs hold F's depth of the frame (perceive stage).
    """
    out: dict[str, list[np.ndarray]] = {k: [] for k in ("x", "c", "y", "val", "pred_obs",
                                                         "ref_obs")}
    for seq in seqs:
        lab = _read(ctx, "label", split, seq)
        grid = PatchGrid.from_array(lab["grid"])
        n = len(lab["frames"])
        first_val = n - int(np.floor(n * val_fraction))
        depths = (_f_depths(ctx, split, seq, lab["frames"]) if model.perception_input
                  else None)
        det = _detector(ctx.cfg, seq)
        for j, i in enumerate(lab["frames"]):
            y = lab["labels"][j]
            keep = y != UNKNOWN
            x, c = model.frame_inputs(seq[int(i)].left, grid,
                                      None if depths is None else depths[j], seq.calib.K, det)
            out["x"].append(x[keep])
            out["c"].append(c[keep])
            out["y"].append(y[keep])
            out["val"].append(np.full(int(keep.sum()), j >= first_val))
            out["pred_obs"].append(np.isfinite(lab["pred_dist"][j])[keep])
            out["ref_obs"].append(np.isfinite(lab["ref_dist"][j])[keep])
    if not out["x"]:
        return {"x": np.zeros((0, 1, 1, model.channels), np.uint8),
                "c": np.zeros((0, 2), np.float32),
                "y": np.zeros(0, np.int64), "val": np.zeros(0, bool),
                "pred_obs": np.zeros(0, bool), "ref_obs": np.zeros(0, bool)}
    data = {k: np.concatenate(v) for k, v in out.items()}
    data["y"] = data["y"].astype(np.int64)
    return data


def _stamp(ctx: StageContext, data: dict[str, np.ndarray]) -> str:
    """What makes I_F's weights, in the trainer's one fingerprint rule: its config (with
    ``perception_input``), the seed and the training patches (inputs with any planes of
    F's output, positions, labels, held-out mask); the fit adds the trainer's settings.
    Checkpoints of another stamp are discarded, never resumed."""
    cfg = ctx.cfg
    return fingerprint(OmegaConf.to_container(cfg.ivoa.introspection, resolve=True),
                       int(cfg.seed),
                       data["x"], data["c"], data["y"], data["val"])


def _calibrate(model: PatchClassifier, data: dict[str, np.ndarray], ckpt_dir: Path,
               missed_cost: float) -> tuple[dict[str, Any], OperatingPoint, dict[str, float]]:
    """The decision rule, chosen on the held-out training frames: the class prior given
    back to the probabilities (by NLL), the per-class weights that turn them into a class
    (by macro F1), then the thresholds for acting on them; with the held-out macro F1 of
    plain argmax and of the weighted rule (metrics). The thresholds minimise false +
    ``missed_cost`` x missed obstacles."""
    val = data["val"]
    counts = np.bincount(data["y"][~val], minlength=len(CLASSES))
    metrics: dict[str, float] = {}
    if not val.any():
        log.warning("ivoa train: no held-out training frames (ivoa.val_fraction); "
                    "probabilities stay uncalibrated, classes are the plain argmax and the "
                    "obstacle map is never corrected")
        op = OperatingPoint(missed_cost=missed_cost)
    else:
        y = data["y"][val]
        raw = model.predict_proba(data["x"][val], data["c"][val], calibrated=False)
        model.calibrate(raw, y, counts)
        probs = model.calibrated(raw)
        model.choose_decision_rule(probs, y)
        metrics = {"heldout_macro_f1_argmax": macro_f1(y, probs.argmax(1)),
                   "heldout_macro_f1": macro_f1(y, model.decide(probs))}
        op = choose_operating_point(y, data["pred_obs"][val], data["ref_obs"][val], probs,
                                    missed_cost=missed_cost)
    calib = model.calibration()
    out = {"calibration": calib, "operating_point": op.to_dict()}
    atomic_write_text(ckpt_dir / DECISION_RULE, json.dumps(out, indent=2) + "\n")
    return calib, op, metrics


# ------------------------------------------------------------------------------ train


def train(ctx: StageContext) -> None:
    """Train I_F on the train split's supervisory labels (resumes from last.ckpt)."""
    cfg = ctx.cfg
    settings = _settings(cfg)
    seqs = _splits(ctx).get("train", [])
    if not seqs:
        raise DataError("dataset.train: no training sessions for the patch classifier")
    model: PatchClassifier = instantiate(cfg.ivoa.introspection)
    data = _patches(ctx, "train", seqs, model, float(settings.get("val_fraction", 0.1)))
    x, c, y, val_mask = data["x"], data["c"], data["y"], data["val"]
    ckpt_dir = ctx.checkpoint_dir()
    from ipr_exp.tracking import lightning_logger

    start = time.perf_counter()
    model.fit(x[~val_mask], y[~val_mask], ckpt_dir, seed=int(cfg.seed),
              logger=lightning_logger(ctx.tracker), centres=c[~val_mask],
              val=(x[val_mask], y[val_mask], c[val_mask]),
              settings=instantiate(cfg.trainer), stamp=_stamp(ctx, data))
    calib, op, held_out = _calibrate(model, data, ckpt_dir, _missed_cost(cfg))
    counts = np.bincount(y[~val_mask], minlength=len(CLASSES))
    ctx.tracker.log_metrics({"train_seconds": time.perf_counter() - start,
                             "prior_power": float(calib["prior_power"]),
                             **{f"class_weight_{c}": float(w) for c, w in
                                zip(CLASSES, calib["class_weights"], strict=True)},
                             **held_out,
                             "operating_point_drop_fp_at": op.drop_fp_at,
                             "operating_point_flag_fn_at": op.flag_fn_at,
                             "operating_point_missed_cost": op.missed_cost,
                             "train_patches": float((~val_mask).sum()),
                             "val_patches": float(val_mask.sum()),
                             **{f"train_{c}": float(n) for c, n in zip(CLASSES, counts,
                                                                        strict=True)}})


# ------------------------------------------------------------------------------ evaluate


def _missed_cost(cfg: DictConfig) -> float:
    return float(cfg.ivoa.get("missed_obstacle_cost", 1.0))


def _decision_rule(ctx: StageContext, model: PatchClassifier) -> OperatingPoint:
    """Restore the calibration (class prior and class weights) into ``model``; return the
    operating point. A rule chosen under another ``ivoa.missed_obstacle_cost`` is refused:
    its thresholds price errors differently from what the config says."""
    path = ctx.checkpoint_dir() / DECISION_RULE
    cost = _missed_cost(ctx.cfg)
    if not path.exists():
        log.warning("ivoa evaluate: %s missing (rerun the train stage); probabilities are "
                    "uncalibrated, classes are the plain argmax and the obstacle map is not "
                    "corrected", path.name)
        return OperatingPoint(missed_cost=cost)
    try:
        rule = json.loads(path.read_text())
        model.set_calibration(rule["calibration"])
        op = OperatingPoint(**rule["operating_point"])
    except (ValueError, TypeError, KeyError) as e:
        raise DataError(f"{path.name}: not a decision rule ({e}) ({path})") from e
    if not math.isclose(op.missed_cost, cost):
        raise DataError(f"ivoa.missed_obstacle_cost: {cost:g}, but the operating point in "
                        f"{path} was chosen at {op.missed_cost:g}; rerun the train stage "
                        f"(the fit is reused, only the decision rule is chosen again)")
    return op


def evaluate(ctx: StageContext) -> None:
    """ID / OOD classification, ranking, NLL, obstacle errors, figures, error clusters."""
    cfg = ctx.cfg
    model: PatchClassifier = instantiate(cfg.ivoa.introspection)
    model.load(ctx.require(ctx.checkpoint_dir() / "last.ckpt", "train"))
    study = IvoaEvaluation(model, _decision_rule(ctx, model))
    failures = FailureSet()
    sgbm = instantiate(cfg.ivoa.perception)
    splits = _splits(ctx)
    for split, name in EVAL_SPLITS.items():
        if not splits.get(split):
            continue
        scores = SplitScores(name, model, float(cfg.ivoa.labeler.tolerance_m),
                             float(cfg.ivoa.labeler.tolerance_frac))
        for seq in splits[split]:
            _score_session(ctx, split, seq, sgbm, scores, failures, study.infer_ms)
        study.add(scores)
    if not study.rows:
        raise DataError("ivoa evaluate: dataset has neither id_test nor ood_test sessions")
    paths = study.write(ctx.results_dir)
    paths += failures.write(ctx.results_dir, int(cfg.seed),
                            _settings(cfg).get("clustering", {}) or {}, study.metrics)
    paths += _hard_case_effects(ctx, {k: v for k, v in splits.items() if k != CONFORMAL},
                                study.metrics)
    paths += _conformal_sets(ctx, model, splits.get(CONFORMAL, []), study.curves,
                             study.metrics)
    ctx.tracker.log_metrics({k: v for k, v in study.metrics.items() if np.isfinite(v)})
    for p in paths:
        ctx.tracker.log_artifact(p, "ivoa")


def _score_session(ctx: StageContext, split: str, seq: Any, sgbm: Any, scores: SplitScores,
                   failures: FailureSet, infer_ms: list[float]) -> None:
    """Run I_F on every labelled frame of ``seq`` and hand the evaluators its output."""
    model = scores.model
    lab = _read(ctx, "label", split, seq)
    depths = _f_depths(ctx, split, seq, lab["frames"])
    grid = PatchGrid.from_array(lab["grid"])
    failures.tag_names = [BLIND_BAND] + [str(t) for t in lab["tag_names"]]
    band = blind_band_frac(grid, sgbm.range_for(seq.calib, grid.width))
    det = _detector(ctx.cfg, seq)
    scores.add_session(lab, driven_m(getattr(seq, "poses", None), lab["frames"]))
    for j, i in enumerate(lab["frames"]):
        frame = seq[int(i)]
        crops, centres = model.frame_inputs(frame.left, grid, depths[j], seq.calib.K, det)
        t0 = time.perf_counter()
        probs = model.predict_proba(crops, centres)
        infer_ms.append((time.perf_counter() - t0) * 1000)
        pred = model.decide(probs)
        truth, known = scores.add_frame(lab, j, probs, pred)
        failures.add(model, crops, centres, frame.left, grid, band, lab["tag_frac"][j], pred,
                     truth, known, scores.name)
        scores.consider_qualitative(pred, truth, known, {
            "image": frame.left, "grid": grid, "title": f"{seq.name}#{int(i)}",
            "obstacles": det.grid(depths[j], seq.calib.K)})


def _conformal_sets(ctx: StageContext, model: PatchClassifier, seqs: list[Any],
                    curves: dict[str, tuple[np.ndarray, np.ndarray]],
                    metrics: dict[str, float]) -> list[Path]:
    """ivoa_conformal_sets.csv: class-conditional conformal sets over the patch classes,
    calibrated on the held-out sessions' labelled patches (against ground truth where the
    data has it, as the test rows), scored on each test split's (``curves``: its truth
    and class probabilities)."""
    from ipr_exp.evaluation.ivoa_conformal import set_rows

    node = ctx.cfg.ivoa.get("conformal")
    if not seqs or not node or not node.enabled:
        log.info("ivoa evaluate: no conformal calibration sessions; no conformal sets")
        return []
    probs, truth = [], []
    for seq in seqs:
        lab = _read(ctx, "label", CONFORMAL, seq)
        depths = _f_depths(ctx, CONFORMAL, seq, lab["frames"])
        grid, det = PatchGrid.from_array(lab["grid"]), _detector(ctx.cfg, seq)
        labels = lab["labels_gt"] if "labels_gt" in lab else lab["labels"]
        for j, i in enumerate(lab["frames"]):
            known = labels[j] != UNKNOWN
            crops, centres = model.frame_inputs(seq[int(i)].left, grid, depths[j],
                                                seq.calib.K, det)
            probs.append(model.predict_proba(crops[known], centres[known]))
            truth.append(labels[j][known])
    cal_p, cal_y = np.concatenate(probs), np.concatenate(truth).astype(np.int64)
    rows = [r for name, (y, p) in curves.items()
            for r in set_rows(name, cal_p, cal_y, p, y, [float(v) for v in node.levels],
                              CLASSES)]
    from ipr_exp.evaluation.ivoa_conformal import COLUMNS

    df = pd.DataFrame(rows)[COLUMNS]
    metrics.update({f"conformal_{r['split'].lower()}_{r['level']:g}_{r['class']}_{k}":
                    float(r[k]) for r in rows for k in ("coverage", "mean_set_size")})
    table = write_table(df, ctx.results_dir, "ivoa_conformal_sets")
    return [table, table.with_suffix(".md")]


def _hard_case_effects(ctx: StageContext, splits: dict[str, list[Any]],
                       metrics: dict[str, float]) -> list[Path]:
    """SGBM's failure rate and bad-2 inside each hard-case tag vs untagged pixels, on the
    frames F ran on (every split). Needs ground-truth depth and tags (the simulator)."""
    from ipr_exp.evaluation.hard_case_effects import (
        UNTAGGED_TEXTURED,
        PixelEffects,
        effects_table,
        tag_names,
        textured_mask,
        write_effects,
    )

    sgbm = instantiate(ctx.cfg.ivoa.perception)
    hc = ctx.cfg.ivoa.hard_case_effects
    by_split: dict[str, PixelEffects] = {}
    for split, seqs in splits.items():
        seqs = [s for s in seqs if s.has_depth and s.has_tags]
        if not seqs:
            continue
        eff = PixelEffects(tag_names(seqs[0].meta), float(hc.failure_threshold_m),
                           float(hc.bad_px), min_depth_m=float(sgbm.min_depth_m),
                           max_depth_m=float(hc.max_depth_m))
        for seq in seqs:
            per = _read(ctx, "perceive", split, seq)
            fb = seq.calib.fx * seq.calib.baseline_m
            depths = per["depth"]  # once: each access of an npz member decompresses it
            for j, i in enumerate(per["frames"]):
                frame = seq[int(i)]
                eff.add(depths[j], frame.depth, frame.tags, fb, textured_mask(frame.left),
                        border_px=sgbm.range_for(seq.calib, frame.left.shape[1]),
                        session=f"{seq.environment}/{seq.name}")
        by_split[split] = eff
    if not by_split:
        return []
    df = effects_table(by_split, "SGBM")
    for r in df[df["tag"] == UNTAGGED_TEXTURED].itertuples():
        metrics[f"sgbm_{r.split}_untagged_textured_{r.metric}"] = float(r.error_in_tag)
    return write_effects(ctx.results_dir, df, ["SGBM"])


STAGES = {"perceive": perceive, "label": label, "train": train, "evaluate": evaluate}
