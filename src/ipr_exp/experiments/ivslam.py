"""IV-SLAM against ORB-SLAM (the paper's first implementation of introspective perception).

perceive  plain ORB-SLAM on the training sessions -> frame logs (per-feature chi2, poses);
label     spatio-temporal labels, frame-gated against the reference poses, GP cost maps
train     the cost-map net (MobileNetV2 + C1 deep supervision), exported for inference
evaluate  ORB-SLAM and IV-SLAM on the test sessions (challenging) and the easy preset:
          RPE, failures, MDBF, TUM files, figures, feature ranking

Leave-one-out (the paper's protocol on KITTI / EuRoC): ``ivslam.holdout=<env>/<session>``
trains on every train + id_test session but that one and tests on it; sweep with
``ipr-exp -m experiment=ivslam ivslam.holdout=city/s000,city/s001,...``.
"""

from __future__ import annotations

import csv
import hashlib
import logging
import time
from pathlib import Path

import numpy as np
import pandas as pd
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from ipr_exp.atomic_io import atomic_write_text
from ipr_exp.data.errors import DataError
from ipr_exp.data.io import write_gray_png, write_rgb_png
from ipr_exp.data.sequence import Sequence
from ipr_exp.data.sim_format import load_sequence
from ipr_exp.data.splits import resolve_split, session_dirs
from ipr_exp.evaluation import cost_signal, feature_ranking, slam_hard_cases, slam_metrics
from ipr_exp.perception.vslam import SlamSettings, StereoSlam
from ipr_exp.perception.vslam.logio import load_logs, save_logs
from ipr_exp.perception.vslam.tracker import run_sequence
from ipr_exp.pipeline import StageContext
from ipr_exp.report.tables import write_table
from ipr_exp.sim.presets import easy_root

log = logging.getLogger(__name__)

METHODS = ("ORB-SLAM", "IV-SLAM")
UNTRAINED_NOTE = ("the cost-map net was exported untrained (the labeler labelled no "
                  "training frame), so IV-SLAM's thresholds are not introspective")


# ------------------------------------------------------------------------------ layout


def _tag(seq: Sequence) -> str:
    return f"{seq.environment}_{seq.name}"


def _dirs(ctx: StageContext) -> tuple[Path, Path]:
    """(work dir, results dir) of this run; a leave-one-out fold gets its own subfolders."""
    work, results = ctx.part_work_dir(), ctx.results_dir
    holdout = ctx.cfg.ivslam.get("holdout")
    if holdout:
        sub = Path("loo") / str(holdout).replace("/", "_")
        work, results = work / sub, results / sub
    work.mkdir(parents=True, exist_ok=True)
    results.mkdir(parents=True, exist_ok=True)
    return work, results


def _settings(cfg: DictConfig) -> SlamSettings:
    return instantiate(cfg.ivslam.perception, _convert_="all")


def _pool(cfg: DictConfig) -> list[Sequence]:
    seqs = resolve_split(cfg.dataset, "train")
    if cfg.dataset.id_test:
        seqs += [s for s in resolve_split(cfg.dataset, "id_test")
                 if s.path not in {q.path for q in seqs}]
    return seqs


def train_sequences(cfg: DictConfig) -> list[Sequence]:
    holdout = cfg.ivslam.get("holdout")
    if holdout:
        return [s for s in _pool(cfg) if f"{s.environment}/{s.name}" != holdout]
    return resolve_split(cfg.dataset, "train")


def test_sequences(cfg: DictConfig) -> list[tuple[str, Sequence]]:
    """(dataset label, sequence): the challenging test sessions and the easy preset."""
    holdout = cfg.ivslam.get("holdout")
    if holdout:
        tests = [s for s in _pool(cfg) if f"{s.environment}/{s.name}" == holdout]
        if not tests:
            raise ValueError(f"ivslam.holdout: '{holdout}' is not a train or id_test session")
    else:
        tests = []
        for split in ("id_test", "ood_test"):
            if cfg.dataset[split]:
                tests += resolve_split(cfg.dataset, split)
    out = [("challenging", s) for s in tests]
    easy = easy_root(cfg)
    if easy is not None and easy.is_dir():
        out += [("easy", load_sequence(easy / rel)) for rel in session_dirs(easy)]
    return out


def require_poses(seqs: list[Sequence], role: str) -> None:
    """IV-SLAM labels against, and is measured against, ground-truth (or reference) poses:
    stop with the first sequence that has none (a KITTI test sequence, a one-pair stereo
    benchmark) before any SLAM runs."""
    keys = "dataset.train" if role == "training" else "dataset.id_test / ood_test"
    for seq in seqs:
        if getattr(seq, "poses", None) is None or len(seq) < 2:
            what = "is a single stereo pair" if len(seq) < 2 else "has no ground-truth poses"
            raise DataError(f"{seq.name}: this ivslam {role} sequence {what}; IV-SLAM needs "
                            f"sequences with poses ({keys}) ({seq.path})")


def run_slam(seq: Sequence, settings: SlamSettings, cost_fn: object = None) -> tuple[
        StereoSlam, float]:
    slam = StereoSlam(settings, seq.calib, cost_fn)  # type: ignore[arg-type]
    t0 = time.perf_counter()
    run_sequence(slam, seq)
    return slam, time.perf_counter() - t0


# ------------------------------------------------------------------------------ perceive


def perceive(ctx: StageContext) -> None:
    work, _ = _dirs(ctx)
    settings = _settings(ctx.cfg)
    out = work / "perceive"
    frames = fails = 0
    secs = 0.0
    seqs = train_sequences(ctx.cfg)
    require_poses(seqs, "training")
    require_poses([s for _, s in test_sequences(ctx.cfg)], "test")
    for seq in seqs:
        slam, dt = run_slam(seq, settings)
        save_logs(out / f"{_tag(seq)}.npz", slam.logs, slam.failures,
                  [s.map_id for s in slam.subtrajectories])
        frames += len(seq)
        fails += len(slam.failures)
        secs += dt
        log.info("perceive %s: %d frames, %d failures, %.1f fps", _tag(seq), len(seq),
                 len(slam.failures), len(seq) / max(dt, 1e-9))
    ctx.tracker.log_metrics({"train_frames": frames, "train_failures": fails,
                             "orbslam_fps": frames / max(secs, 1e-9)})


# --------------------------------------------------------------------------------- label


def label(ctx: StageContext) -> None:
    work, _ = _dirs(ctx)
    labeler = instantiate(ctx.cfg.ivslam.labeler, _convert_="all")
    out = work / "labels"
    rows = []
    status_counts: dict[str, int] = {}
    keyframes = labelled_keyframes = 0
    # the perceive stage's sequences, reloaded by the dataset's own loader (KITTI, EuRoC or
    # simulator format), so labels never depend on one on-disk layout
    by_tag = {_tag(s): s for s in train_sequences(ctx.cfg)}
    for npz in sorted((work / "perceive").glob("*.npz")):
        seq = by_tag.get(npz.stem)
        if seq is None:
            raise ValueError(f"{npz}: no training sequence '{npz.stem}' in this config's "
                             f"dataset (has: {', '.join(by_tag) or 'none'}); rerun perceive")
        # the labeler's supervision: reference poses, or on real KITTI / EuRoC ground
        # truth plays the reference, as in the paper
        ref = labeler.supervision_of(seq)
        if ref is None:
            raise ValueError(f"{seq.path}: reference or ground-truth poses needed for labels")
        logs, _, _ = load_logs(npz)
        kf_index = {fl.index for fl in logs if fl.keyframe and fl.event == "tracked"}
        keyframes += len(kf_index)
        shape = (seq.height, seq.width)
        for lab in labeler.error_samples(logs, ref, times=seq.times, focal_px=seq.calib.fx):
            status_counts[lab.status] = status_counts.get(lab.status, 0) + 1
            if lab.status != "labelled":
                continue
            cost, mask = labeler.costmap(lab, shape)
            if not mask.any():
                status_counts["empty_mask"] = status_counts.get("empty_mask", 0) + 1
                continue
            labelled_keyframes += lab.index in kf_index
            base = out / npz.stem
            paths = {k: base / k / f"{lab.index:06d}.png" for k in ("image", "costmap", "mask")}
            # the image as the loader gives it (rectified for EuRoC), next to its label
            left = np.asarray(seq[lab.index].left, np.uint8)
            write_rgb_png(paths["image"], left if left.ndim == 3 else np.dstack([left] * 3))
            write_gray_png(paths["costmap"], np.rint(cost * 255).astype(np.uint8))
            write_gray_png(paths["mask"], mask.astype(np.uint8) * 255)
            cpath, mpath = paths["costmap"], paths["mask"]
            rows.append({"session": npz.stem, "frame": lab.index,
                         "image": str(paths["image"]), "costmap": str(cpath),
                         "mask": str(mpath), "features": len(lab.uv),
                         "mean_label": float(np.mean(lab.value)), "gate_chi2": lab.gate_chi2})
    out.mkdir(parents=True, exist_ok=True)
    index = pd.DataFrame(rows, columns=["session", "frame", "image", "costmap", "mask",
                                        "features", "mean_label", "gate_chi2"])
    atomic_write_text(out / "index.csv", index.to_csv(index=False))
    coverage = labelled_keyframes / max(keyframes, 1)
    ctx.tracker.log_metrics({"labelled_frames": len(rows), "keyframes": keyframes,
                             "labelled_keyframes": labelled_keyframes,
                             "keyframe_coverage": coverage,
                             **{f"frames_{k}": v for k, v in status_counts.items()}})
    write_table(pd.DataFrame([{"frames": sum(status_counts.values()),
                               "labelled_frames": len(rows), "keyframes": keyframes,
                               "labelled_keyframes": labelled_keyframes,
                               "keyframe_coverage": coverage, **status_counts}]),
                ctx.results_dir, "ivslam_labels")
    log.info("labels: %d frames, %d of %d keyframes (%s)", len(rows), labelled_keyframes,
             keyframes, status_counts)


# --------------------------------------------------------------------------------- train


def train(ctx: StageContext) -> None:
    import lightning as L
    import torch

    from ipr_exp.introspection.costmap_net import CostmapDataset, CostmapModule, export
    from ipr_exp.tracking import lightning_logger

    work, _ = _dirs(ctx)
    settings = instantiate(ctx.cfg.ivslam.introspection, _convert_="all")
    with open(work / "labels" / "index.csv") as fh:
        items = [(Path(r["image"]), Path(r["costmap"]), Path(r["mask"]))
                 for r in csv.DictReader(fh)]
    L.seed_everything(int(ctx.cfg.seed), workers=True)
    module = CostmapModule(settings)
    model_dir = work / "model"
    # a finished fit is resumed (settings.resume) only if the same config, seed and labels
    # made it; otherwise its checkpoints are discarded and the net is trained again
    from ipr_exp.training.trainer import TrainerSettings, discard_stale_checkpoints, fingerprint

    labels = [hashlib.sha256(p.read_bytes()).hexdigest() for item in items for p in item]
    discard_stale_checkpoints(model_dir, fingerprint(
        OmegaConf.to_container(ctx.cfg.ivslam.introspection, resolve=True),
        int(ctx.cfg.seed), labels))
    from ipr_exp.report.degenerate import record_degenerate

    untrained = [UNTRAINED_NOTE]
    record_degenerate(ctx.results_dir, "slam_aggregate", [] if items else untrained)
    if not items:
        log.warning("no labelled frames: exporting the untrained cost-map net")
        ctx.tracker.set_tag("degenerate.slam_aggregate", untrained[0])
    else:
        loader = torch.utils.data.DataLoader(
            CostmapDataset(items, settings.input_width), batch_size=settings.batch_size,
            shuffle=True, num_workers=0, generator=torch.Generator().manual_seed(
                int(ctx.cfg.seed)))
        ckpt = model_dir / "last.ckpt"
        trainer_settings: TrainerSettings = instantiate(ctx.cfg.trainer)
        trainer = trainer_settings.build(settings.epochs, model_dir,
                                         logger=lightning_logger(ctx.tracker), save_top_k=0)
        trainer.fit(module, loader,
                    ckpt_path=str(ckpt) if settings.resume and ckpt.exists() else None)
        ctx.tracker.log_metrics({k: float(v) for k, v in trainer.callback_metrics.items()})
    path = export(module, model_dir / "costmap_net.pt")
    ctx.tracker.log_metrics({"train_items": len(items)})
    ctx.tracker.log_artifact(path.with_suffix(".json"), "model")


# ------------------------------------------------------------------------------ evaluate


def evaluate(ctx: StageContext) -> None:
    from ipr_exp.evaluation import ivslam_figures as figs
    from ipr_exp.introspection.costmap_net import CostmapPredictor

    work, results = _dirs(ctx)
    cfg = ctx.cfg
    settings = _settings(cfg)
    delta = float(cfg.ivslam.delta_m)
    predictor = CostmapPredictor(work / "model" / "costmap_net.pt")
    traj_root = results / "trajectories"
    rows: list[dict] = []
    runs: dict[tuple[str, str, str], StereoSlam] = {}
    errs, costs, frames, chi2, tags = [], [], [], [], []
    effects: list[tuple[str, Sequence, StereoSlam]] = []
    timing = {m: 0.0 for m in METHODS}
    n_frames = 0
    tests = test_sequences(cfg)
    require_poses([s for _, s in tests], "test")
    for dataset, seq in tests:
        traj = _tag(seq)
        gt = seq.poses
        slam_metrics.write_tum(traj_root / dataset / traj / "reference.tum", gt, seq.times)
        n_frames += len(seq)
        for method in METHODS:
            cost_fn = predictor if method == "IV-SLAM" else None
            before = predictor.seconds
            slam, dt = run_slam(seq, settings, cost_fn)
            timing[method] += dt - (predictor.seconds - before)
            runs[(dataset, traj, method)] = slam
            subs = slam_metrics.subtrajectory_poses(slam.subtrajectories, gt, seq.times)
            for k, (est, _, times) in enumerate(subs):
                slam_metrics.write_tum(traj_root / dataset / traj / method / f"{k:03d}.tum",
                                       est, times)
            m = slam_metrics.trajectory_metrics(subs, len(slam.failures), delta)
            tracked = slam_metrics.frames_tracked(slam.logs)
            rows.append({"method": method, "dataset": dataset, "trajectory": traj, **m,
                         "frames": len(seq), "frames_tracked": tracked})
            if tracked == 0:
                log.warning("%s %s: %s never tracked a frame (recorded, evaluation goes on)",
                            dataset, traj, method)
            if method == "ORB-SLAM" and seq.has_depth:
                # the paper ranks ORB-SLAM's features by the introspection function's cost
                before = predictor.seconds
                with_cost = feature_ranking.predicted_costs(
                    slam.logs, lambda i, s=seq: s[i].left, predictor)
                timing["ORB-SLAM"] -= predictor.seconds - before
                fe = feature_ranking.gt_reprojection_errors(
                    with_cost, gt, lambda i, s=seq: s[i].depth, seq.calib.K,
                    (lambda i, s=seq: s[i].tags) if seq.has_tags else None)
                errs.append(fe.errors)
                costs.append(fe.costs)
                chi2.append(fe.chi2)
                tags.append(fe.tags if seq.has_tags else None)
                frames.append(fe.frames + 1_000_000 * len(frames))  # unique per sequence
            if method == "ORB-SLAM" and seq.has_depth and seq.has_tags:
                effects.append((dataset, seq, slam))
    per = pd.DataFrame(rows)
    write_table(per[slam_metrics.PER_TRAJECTORY_COLUMNS], results, "slam_per_trajectory")
    agg = slam_metrics.aggregate_table(per, delta)
    for a in agg.to_dict("records"):
        ctx.tracker.log_metrics({f"{a['dataset']}.{a['method']}.{k}": a[k] for k in
                                 ("trans_err_pct", "rot_err_deg_per_m", "failures", "mdbf_m")})
    write_table(agg, results, "slam_aggregate")
    e = np.concatenate(errs) if errs else np.zeros(0)
    c = np.concatenate(costs) if costs else np.zeros(0)
    rank = feature_ranking.ranking_table(
        e, c, int(cfg.ivslam.ranking_shuffles), int(cfg.seed),
        np.concatenate(frames) if frames else np.zeros(0, np.int64),
        np.concatenate(chi2) if chi2 else np.zeros(0),
        # the tag oracle only where every ranked sequence is tagged (simulated data)
        np.concatenate(tags) if tags and all(t is not None for t in tags) else None)
    write_table(rank, results, "feature_ranking")
    ctx.tracker.log_metrics({
        "orbslam_ms_per_frame": 1e3 * timing["ORB-SLAM"] / max(n_frames, 1),
        "ivslam_ms_per_frame_without_net": 1e3 * timing["IV-SLAM"] / max(n_frames, 1),
        "costmap_net_ms_per_frame": 1e3 * predictor.seconds / max(predictor.calls, 1),
        "ranked_features": len(e),
        "ranking_gap_closed": float(rank["gap_closed"].iloc[0]) if len(rank) else float("nan"),
        **{f"ranking_{o}_gap_closed": (float(rank[f"{o}_gap_closed"].iloc[0]) if len(rank)
                                        else float("nan"))
           for o in ("frame_oracle", "label_oracle", "tag_oracle")
           if f"{o}_gap_closed" in rank},
        # how much the cost map moves the Huber thresholds at all (c ~ 0 = ORB-SLAM)
        **cost_signal.cost_summary(c)})
    _record_cost_signal(results, c, ctx.tracker)
    by_key = {(d, _tag(s)): s for d, s in tests}
    hce_cfg = ctx.cfg.ivslam.hard_case_effects
    write_table(slam_hard_cases.failure_table(runs, by_key, int(hce_cfg.loss_window_frames),
                                              float(hce_cfg.dominant_share)),
                results, "slam_failures")
    if effects:
        _hard_case_effects(ctx, effects, results)
    figs.per_trajectory_bars(per, results / "slam_per_trajectory.png")
    figs.trajectories(per, runs, by_key, results / "slam_trajectories.png")
    figs.feature_snapshot(runs, by_key, results / "slam_features.png")
    figs.ranking_curve(rank, results / "feature_ranking.png")
    for p in sorted(results.glob("slam_*")) + sorted(results.glob("feature_ranking*")):
        ctx.tracker.log_artifact(p, "ivslam")


def _record_cost_signal(results: Path, costs: np.ndarray, tracker: object = None) -> None:
    """Mark the IV-SLAM tables when the cost map hardly moves a threshold (next to a note
    the train stage left about an untrained net), so equal-looking rows are read as such."""
    from ipr_exp.report.degenerate import record_degenerate, recorded_degenerate

    keep = [r for r in recorded_degenerate(results).get("slam_aggregate", [])
            if r == UNTRAINED_NOTE]
    keep += cost_signal.cost_signal_reasons(costs)
    record_degenerate(results, "slam_aggregate", keep)
    if keep and tracker is not None:
        tracker.set_tag("degenerate.slam_aggregate", keep[-1])  # type: ignore[attr-defined]


def _hard_case_effects(ctx: StageContext, runs: list[tuple[str, Sequence, StereoSlam]],
                       results: Path) -> None:
    """ORB-SLAM's hard-case effects per dataset, merged into the shared table."""
    from ipr_exp.evaluation import hard_case_effects as hce

    cfg = ctx.cfg.ivslam.hard_case_effects
    table = slam_hard_cases.effects_table(runs, "ORB-SLAM", int(cfg.loss_window_frames),
                                          float(cfg.dominant_share))
    if table is not None:
        for p in hce.write_effects(ctx.results_dir, table, ["ORB-SLAM"]):
            ctx.tracker.log_artifact(p, "ivslam")


STAGES = {"perceive": perceive, "label": label, "train": train, "evaluate": evaluate}
