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
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from ipr_exp.atomic_io import atomic_write_text
from ipr_exp.data.errors import DataError
from ipr_exp.data.io import write_gray_png, write_rgb_png
from ipr_exp.data.sequence import Sequence
from ipr_exp.data.session_scan import session_dirs
from ipr_exp.data.sim_format import load_sequence
from ipr_exp.data.splits import resolve_split
from ipr_exp.evaluation import (
    cost_signal,
    feature_ranking,
    paired_stats,
    slam_hard_cases,
    slam_metrics,
    slam_runs,
)
from ipr_exp.evaluation.label_coverage import LabelCoverage
from ipr_exp.labelers.gt_reprojection import gt_reprojection_errors
from ipr_exp.perception.vslam import SlamSettings, StereoSlam
from ipr_exp.perception.vslam.logio import load_logs, save_logs
from ipr_exp.perception.vslam.tracker import run_sequence
from ipr_exp.pipeline import StageContext
from ipr_exp.report.tables import write_table
from ipr_exp.sim.presets import easy_root, testbed_root

log = logging.getLogger(__name__)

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


def _model_dir(ctx: StageContext, work: Path) -> Path:
    """Where the trained cost-map net (and the oracle's scale) is read: this run's
    ``<work>/model``, or the trained run's when this run applies it
    (``paths.trained_dir``; a leave-one-out fold reads the same fold's)."""
    if ctx.trained_dir is None:
        return work / "model"
    holdout = ctx.cfg.ivslam.get("holdout")
    sub = Path("loo") / str(holdout).replace("/", "_") if holdout else Path()
    return ctx.trained_part_dir() / sub / "model"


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
    bed = testbed_root(cfg) if not holdout else None
    if bed is not None and bed.is_dir():
        out += [("challenging", _testbed_session(bed, rel)) for rel in session_dirs(bed)]
    easy = easy_root(cfg)
    if easy is not None and easy.is_dir():
        out += [("easy", load_sequence(easy / rel)) for rel in session_dirs(easy)]
    return out


def _testbed_session(root: Path, rel: str) -> Sequence:
    """A test-bed session, named apart from the main dataset's sessions of the same
    environment and number (``city_tb_s000``)."""
    seq = load_sequence(root / rel)
    seq.name = f"tb_{seq.name}"
    return seq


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


def _applied(ctx: StageContext, stage: str) -> bool:
    """True (and says so) when this run applies another run's cost-map net: the training
    sessions' SLAM logs and labels feed only the fit, which this run does not do."""
    if ctx.trained_dir is None:
        return False
    log.info("ivslam %s: skipped (the trained net of %s is applied; %s feeds only its fit)",
             stage, ctx.trained_dir, stage)
    return True


def perceive(ctx: StageContext) -> None:
    if _applied(ctx, "perceive"):
        return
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
    if _applied(ctx, "label"):
        return
    work, results = _dirs(ctx)  # a leave-one-out fold's tables stay in its own folder
    labeler = instantiate(ctx.cfg.ivslam.labeler, _convert_="all")
    out = work / "labels"
    tally = LabelCoverage()
    # the perceive stage's sequences, reloaded by the dataset's own loader (KITTI, EuRoC or
    # simulator format), so labels never depend on one on-disk layout
    # the config's training sequences, each with its perceive log; a log of a session the
    # config no longer trains on (another dataset.train) is left alone and not labelled
    for seq in sorted(train_sequences(ctx.cfg), key=_tag):
        npz = ctx.require(work / "perceive" / f"{_tag(seq)}.npz", "perceive")
        _label_session(labeler, seq, npz, out / _tag(seq), tally)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "index.csv", tally.index().to_csv(index=False))
    ctx.tracker.log_metrics(tally.metrics())
    write_table(tally.table(), results, "ivslam_labels")
    log.info("labels: %d frames, %d of %d keyframes (%s)", len(tally.rows),
             tally.labelled_keyframes, tally.keyframes, tally.status_counts)


def _label_session(labeler: Any, seq: Sequence, npz: Path, base: Path,
                   tally: LabelCoverage) -> None:
    """Label the keyframes of one perceived run; write each label's image, cost map and
    mask PNGs under ``base``."""
    # the labeler's supervision: reference poses, or on real KITTI / EuRoC ground
    # truth plays the reference, as in the paper
    ref = labeler.supervision_of(seq)
    if ref is None:
        raise ValueError(f"{seq.path}: reference or ground-truth poses needed for labels")
    logs, _, _ = load_logs(npz)
    kf_index = {fl.index for fl in logs if fl.keyframe and fl.event == "tracked"}
    tally.keyframes += len(kf_index)
    for lab in labeler.error_samples(logs, ref, times=seq.times, focal_px=seq.calib.fx):
        tally.count(lab.status)
        if lab.status != "labelled":
            continue
        cost, mask = labeler.costmap(lab, (seq.height, seq.width))
        if not mask.any():
            tally.count("empty_mask")
            continue
        tally.labelled_keyframes += lab.index in kf_index
        paths = {k: base / k / f"{lab.index:06d}.png"
                 for k in ("image", "right", "costmap", "mask")}
        # the images as the loader gives them (rectified for EuRoC), next to their label;
        # the right one for a net that reads stereo pairs (introspection.views)
        frame = seq[lab.index]
        for key, img in (("image", frame.left), ("right", frame.right)):
            img = np.asarray(img, np.uint8)
            write_rgb_png(paths[key], img if img.ndim == 3 else np.dstack([img] * 3))
        write_gray_png(paths["costmap"], np.rint(cost * 255).astype(np.uint8))
        write_gray_png(paths["mask"], mask.astype(np.uint8) * 255)
        tally.rows.append({"session": npz.stem, "frame": lab.index,
                           "image": str(paths["image"]), "right": str(paths["right"]),
                           "costmap": str(paths["costmap"]),
                           "mask": str(paths["mask"]), "features": len(lab.uv),
                           "mean_label": float(np.mean(lab.value)),
                           "gate_chi2": lab.gate_chi2})


# --------------------------------------------------------------------------------- train


def train(ctx: StageContext) -> None:
    import lightning as L

    from ipr_exp.introspection.costmap_net import CostmapModule, export
    from ipr_exp.report.degenerate import record_degenerate

    work, results = _dirs(ctx)
    settings = instantiate(ctx.cfg.ivslam.introspection, _convert_="all")
    items = label_items(work / "labels" / "index.csv", settings.views)
    L.seed_everything(int(ctx.cfg.seed), workers=True)
    module = CostmapModule(settings)
    model_dir = work / "model"
    if not settings.resume:
        shutil.rmtree(model_dir, ignore_errors=True)
    untrained = [UNTRAINED_NOTE]
    record_degenerate(results, "slam_aggregate", [] if items else untrained)
    if not items:
        log.warning("no labelled frames: exporting the untrained cost-map net")
        ctx.tracker.set_tag("degenerate.slam_aggregate", untrained[0])
    else:
        _fit_costmap(ctx, module, items, model_dir)
    path = export(module, model_dir / "costmap_net.pt")
    ctx.tracker.log_metrics({"train_items": len(items)})
    ctx.tracker.log_artifact(path.with_suffix(".json"), "model")
    _fit_oracle_scale(ctx, model_dir)


def label_items(index: Path, views: str) -> list[tuple[Path, ...]]:
    """The cost-map net's training items from the label index: (image, cost map, mask), and
    the right image last for a net that reads stereo pairs."""
    with open(index) as fh:
        rows = list(csv.DictReader(fh))
    cols = ("image", "costmap", "mask") + (("right",) if views == "stereo" else ())
    if rows and not set(cols) <= set(rows[0]):
        raise ValueError(f"{index}: no column {sorted(set(cols) - set(rows[0]))} for "
                         f"introspection.views={views}; rerun the label stage")
    return [tuple(Path(r[k]) for k in cols) for r in rows]


def _fit_costmap(ctx: StageContext, module: Any, items: list[tuple[Path, ...]],
                 model_dir: Path) -> None:
    """Fit the cost-map net on the labelled frames (resumably), then calibrate its export
    on them where ``ivslam.calibration`` asks."""
    import torch

    from ipr_exp.introspection.costmap_net import CostmapDataset
    from ipr_exp.tracking import lightning_logger
    from ipr_exp.training.trainer import TrainerSettings, fingerprint, fit_resumable

    settings = module.settings
    # a fit is reused or resumed only if the same config, seed and labels (and, added by
    # the fit, trainer settings) made it; otherwise the net is trained again
    labels = [hashlib.sha256(p.read_bytes()).hexdigest() for item in items for p in item]
    stamp = fingerprint(OmegaConf.to_container(ctx.cfg.ivslam.introspection, resolve=True),
                        int(ctx.cfg.seed), labels)
    # the loader's generator is kept in every checkpoint (RngState): a resumed fit
    # draws the orders the uninterrupted one drew
    loader = torch.utils.data.DataLoader(
        CostmapDataset(items, settings.input_width), batch_size=settings.batch_size,
        shuffle=True, num_workers=0, generator=torch.Generator().manual_seed(
            int(ctx.cfg.seed)))
    trainer_settings: TrainerSettings = instantiate(ctx.cfg.trainer)
    # the RNGs were seeded by the caller, before the weight init drew from them
    fitted: dict[str, float] = {}
    fit_resumable(module, loader, trainer_settings, settings.epochs, model_dir,
                  seed=None, logger=lightning_logger(ctx.tracker), stamp=stamp,
                  save_top_k=0, metrics=fitted)
    ctx.tracker.log_metrics(fitted)
    cal = ctx.cfg.ivslam.get("calibration")
    if cal is not None and cal.enabled:
        from ipr_exp.introspection.costmap_net import calibrate_export

        slope, center = calibrate_export(module, items, float(cal.low_quantile),
                                         float(cal.high_quantile))
        module.settings.export_slope, module.settings.export_center = slope, center
        ctx.tracker.log_metrics({"export_slope": slope, "export_center": center})


def _fit_oracle_scale(ctx: StageContext, model_dir: Path) -> None:
    """The oracle cost's error-to-cost map from the training sessions' ORB-SLAM features
    (their ground-truth reprojection errors); none without depth or when switched off."""
    from ipr_exp.introspection.oracle_cost import fit_scale

    work, _ = _dirs(ctx)
    path = model_dir / "oracle_cost.json"
    path.unlink(missing_ok=True)
    ocfg = ctx.cfg.ivslam.get("oracle")
    seqs = [s for s in train_sequences(ctx.cfg) if s.has_depth]
    if ocfg is None or not ocfg.enabled or not seqs:
        log.info("no oracle cost row (%s)", "switched off" if seqs else
                 "the training sessions have no ground-truth depth")
        return
    errors = []
    for seq in seqs:
        npz = work / "perceive" / f"{_tag(seq)}.npz"
        if not npz.exists():
            continue
        logs, _, _ = load_logs(npz)
        errors.append(gt_reprojection_errors(
            logs, seq.poses, lambda i, s=seq: s[i].depth, seq.calib.K).errors)
    e = np.concatenate(errors) if errors else np.zeros(0)
    if not np.isfinite(e).any():
        log.warning("oracle cost: no scored training feature; no oracle row")
        return
    scale = fit_scale(e, float(ocfg.low_quantile), float(ocfg.high_quantile))
    scale.save(path)
    ctx.tracker.log_metrics({"oracle_low_px": scale.low_px, "oracle_high_px": scale.high_px,
                             "oracle_train_features": scale.features})
    log.info("oracle cost: error %.2f px -> 0, %.2f px -> 1 (%d training features)",
             scale.low_px, scale.high_px, scale.features)


# ------------------------------------------------------------------------------ evaluate


def _jobs(cfg: DictConfig, tests: list[tuple[str, Sequence]], model_dir: Path) -> list[
        slam_runs.SessionJob]:
    """One job per (test session, repeat); repeat 0 keeps its frame logs for the ranking,
    the hard-case tables and the figures."""
    from ipr_exp.introspection.oracle_cost import OracleScale

    rep = cfg.ivslam.repeats
    scale_path = model_dir / "oracle_cost.json"
    ocfg = cfg.ivslam.get("oracle")
    scale = (OracleScale.load(scale_path) if ocfg is not None and ocfg.enabled
             and scale_path.exists() else None)
    settings = _settings(cfg)
    pose_oracle = bool(cfg.ivslam.get("pose_oracle", {}).get("enabled", False))
    jobs = []
    for k, (dataset, seq) in enumerate(tests):
        for r in range(int(rep.count)):
            jobs.append(slam_runs.SessionJob(
                order=k * int(rep.count) + r, dataset=dataset, trajectory=_tag(seq), seq=seq,
                perturbation=slam_runs.Perturbation.of_repeat(
                    r, int(rep.start_step_frames), float(rep.noise_std), int(cfg.seed)),
                settings=settings, delta_m=float(cfg.ivslam.delta_m),
                model_path=model_dir / "costmap_net.pt", oracle_scale=scale,
                pose_oracle=pose_oracle and seq.poses is not None, keep_logs=r == 0))
    return jobs


def evaluate(ctx: StageContext) -> None:
    from ipr_exp.introspection.costmap_net import CostmapPredictor

    work, results = _dirs(ctx)
    cfg = ctx.cfg
    tests = test_sequences(cfg)
    require_poses([s for _, s in tests], "test")
    by_key = {(d, _tag(s)): s for d, s in tests}
    t0 = time.perf_counter()
    # finished jobs are kept in evaluate_jobs/ (a killed evaluate resumes; a job whose
    # session, settings, net or oracle changed runs again)
    model_dir = _model_dir(ctx, work)
    ctx.require(model_dir / "costmap_net.pt", "train")
    done = slam_runs.run_jobs(_jobs(cfg, tests, model_dir), int(cfg.ivslam.repeats.workers),
                              work / "evaluate_jobs")
    wall = time.perf_counter() - t0
    per, runs = _write_runs(cfg, done, by_key, results / "trajectories")
    agg = _write_aggregate(ctx, per, results)
    _timing(ctx, done, per, wall)
    # the paper ranks ORB-SLAM's features (repeat 0) by the introspection function's cost
    predictor = CostmapPredictor(model_dir / "costmap_net.pt")
    rank, c = _write_ranking(ctx, runs, by_key, predictor, model_dir, results)
    _record_cost_signal(results, c, ctx.tracker, never_tracked_notes(agg))
    _write_recognition(ctx, _cost_recognition(runs, by_key, predictor), results)
    hce_cfg = ctx.cfg.ivslam.hard_case_effects
    write_table(slam_hard_cases.failure_table(runs, by_key, int(hce_cfg.loss_window_frames),
                                              float(hce_cfg.dominant_share)),
                results, "slam_failures")
    effects = [(d, by_key[(d, t)], run) for (d, t, m), run in runs.items()
               if m == slam_runs.ORB_SLAM and by_key[(d, t)].has_depth
               and by_key[(d, t)].has_tags]
    if effects:
        _hard_case_effects(ctx, effects, results)
    _figures(per, runs, by_key, rank, agg, results)
    for p in sorted(results.glob("slam_*")) + sorted(results.glob("feature_ranking*")):
        ctx.tracker.log_artifact(p, "ivslam")


def _write_runs(cfg: DictConfig, done: list[slam_runs.SlamRun],
                by_key: dict[tuple[str, str], Sequence], traj_root: Path
                ) -> tuple[pd.DataFrame, dict[tuple[str, str, str], slam_runs.SlamRun]]:
    """Every run's row and TUM files (``<dataset>/<trajectory>/<method>/r<repeat>_<k>.tum``,
    beside each trajectory's ``reference.tum``); the rows and the repeat-0 runs."""
    rows: list[dict] = []
    runs: dict[tuple[str, str, str], slam_runs.SlamRun] = {}  # repeat 0
    for run in done:
        seq = by_key[(run.dataset, run.trajectory)]
        rows.append({"method": run.method, "dataset": run.dataset,
                     "trajectory": run.trajectory, "repeat": run.repeat, **run.metrics,
                     "frames": len(seq) - run.repeat * int(cfg.ivslam.repeats.start_step_frames),
                     "frames_tracked": run.frames_tracked})
        if run.frames_tracked == 0:
            log.warning("%s %s repeat %d: %s never tracked a frame (recorded, evaluation "
                        "goes on)", run.dataset, run.trajectory, run.repeat, run.method)
        subs = slam_metrics.subtrajectory_poses(run.subtrajectories, seq.poses, seq.times)
        for k, (est, _, times) in enumerate(subs):
            slam_metrics.write_tum(traj_root / run.dataset / run.trajectory / run.method
                                   / f"r{run.repeat:02d}_{k:03d}.tum", est, times)
        if run.repeat == 0:
            runs[(run.dataset, run.trajectory, run.method)] = run
    for (dataset, traj), seq in by_key.items():
        slam_metrics.write_tum(traj_root / dataset / traj / "reference.tum", seq.poses,
                               seq.times)
    return pd.DataFrame(rows), runs


def _write_aggregate(ctx: StageContext, per: pd.DataFrame, results: Path) -> pd.DataFrame:
    """``slam_per_trajectory`` and ``slam_aggregate`` (with the paired intervals), the
    aggregate into MLflow."""
    cfg = ctx.cfg
    write_table(per[slam_metrics.PER_TRAJECTORY_COLUMNS[:3] + ["repeat"]
                    + slam_metrics.PER_TRAJECTORY_COLUMNS[3:]], results, "slam_per_trajectory")
    agg = slam_aggregate(per, float(cfg.ivslam.delta_m), int(cfg.ivslam.repeats.bootstrap),
                         int(cfg.seed))
    for a in agg.to_dict("records"):
        # MLflow metric names take no parentheses: "IV-SLAM (oracle cost)" -> "IV-SLAM oracle cost"
        name = a["method"].replace("(", "").replace(")", "")
        ctx.tracker.log_metrics({f"{a['dataset']}.{name}.{k}": a[k] for k in
                                 agg.columns if k not in ("method", "dataset")
                                 and isinstance(a[k], (int, float)) and np.isfinite(a[k])})
    write_table(agg, results, "slam_aggregate")
    return agg


def _write_ranking(ctx: StageContext, runs: dict, by_key: dict, predictor: object,
                   model_dir: Path, results: Path) -> tuple[pd.DataFrame, np.ndarray]:
    """The feature-ranking table of ORB-SLAM's features and its metrics; the table and
    every ranked feature's predicted cost."""
    cfg = ctx.cfg
    ranked = feature_ranking.orb_slam_features(runs, by_key, predictor, slam_runs.ORB_SLAM)
    e, c = ranked.errors, ranked.costs
    rank = feature_ranking.ranking_table(e, c, int(cfg.ivslam.ranking_shuffles), int(cfg.seed),
                                         ranked.frames, ranked.chi2, ranked.tags)
    write_table(rank, results, "feature_ranking")

    def first(col: str) -> float:
        return float(rank[col].iloc[0]) if len(rank) else float("nan")

    ctx.tracker.log_metrics({
        "ranked_features": len(e), "ranking_gap_closed": first("gap_closed"),
        **{f"ranking_{o}_gap_closed": first(f"{o}_gap_closed")
           for o in ("frame_oracle", "label_oracle", "tag_oracle")
           if f"{o}_gap_closed" in rank},
        # how much the cost map moves the Huber thresholds at all (c ~ 0 = ORB-SLAM)
        **cost_signal.cost_summary(c),
        **_high_error_recognition(model_dir, e, c)})
    return rank, c


def _write_recognition(ctx: StageContext, recog: pd.DataFrame, results: Path) -> None:
    if len(recog):
        write_table(recog, results, "slam_cost_recognition")
        for r in recog.to_dict("records"):
            ctx.tracker.log_metrics({f"{r['dataset']}.cost_recognition.{k}": float(v)
                                     for k, v in r.items() if k != "dataset"
                                     and np.isfinite(float(v))})


def _figures(per: pd.DataFrame, runs: dict, by_key: dict, rank: pd.DataFrame,
             agg: pd.DataFrame, results: Path) -> None:
    from ipr_exp.report import ivslam_figures as figs

    per0 = per[per["repeat"] == 0]
    figs.per_trajectory_bars(per0, results / "slam_per_trajectory.png")
    figs.trajectories(per0, runs, by_key, results / "slam_trajectories.png")
    figs.feature_snapshot(runs, by_key, results / "slam_features.png")
    figs.ranking_curve(rank, results / "feature_ranking.png")
    figs.paired_differences(agg, results / "slam_paired_differences.png")


def slam_aggregate(per: pd.DataFrame, delta_m: float, n_boot: int, seed: int) -> pd.DataFrame:
    """One row per (dataset, method) over every repeat: the aggregate metrics, then for
    each IV-SLAM variant its paired difference to ORB-SLAM with a 95 % bootstrap interval
    and, for the learned row, its share of the headroom oracle's gain (translation error:
    the pose oracle where it ran, else the map-point oracle)."""
    rows = []
    for dataset in dict.fromkeys(per["dataset"]):
        d = per[per["dataset"] == dataset]
        present = paired_stats.methods_present(d, slam_runs.METHOD_ORDER)
        for method in present:
            row: dict = {"method": method, "dataset": dataset,
                         **paired_stats.repeat_aggregate(d[d["method"] == method], delta_m)}
            if method != slam_runs.ORB_SLAM and slam_runs.ORB_SLAM in present:
                row.update(paired_stats.paired_differences(d, method, slam_runs.ORB_SLAM,
                                                           delta_m, n_boot, seed))
            rows.append(row)
        by = {r["method"]: r for r in rows if r["dataset"] == dataset}
        # a share of the headroom oracle's gain only where it gains significantly (its
        # interval below 0): a share of noise reads as any number
        oracle = slam_runs.headroom_oracle(by)
        if oracle is not None and {slam_runs.ORB_SLAM, slam_runs.IV_SLAM} <= set(by) and float(
                by[oracle].get("trans_err_diff_ci_high", np.nan)) < 0:
            by[slam_runs.IV_SLAM]["gain_captured"] = paired_stats.gain_captured(
                by[slam_runs.ORB_SLAM]["trans_err_pct"], by[slam_runs.IV_SLAM]["trans_err_pct"],
                by[oracle]["trans_err_pct"])
    out = pd.DataFrame(rows)
    diff_cols = [f"{n}_diff{s}" for n in paired_stats.PAIRED_METRICS.values()
                 for s in ("", "_ci_low", "_ci_high")]
    cols = slam_metrics.AGGREGATE_COLUMNS + ["repeats", "never_tracked", "evaluated_m"] + \
        diff_cols + ["gain_captured"]
    return out.reindex(columns=cols)


def _timing(ctx: StageContext, done: list[slam_runs.SlamRun], per: pd.DataFrame,
            wall: float) -> None:
    """Tracking rates per method (net time apart) and the evaluate's wall time."""
    frames = {m: 0 for m in slam_runs.METHOD_ORDER}
    secs = {m: 0.0 for m in slam_runs.METHOD_ORDER}
    net_s, net_calls = 0.0, 0
    for run, (_, row) in zip(done, per.iterrows(), strict=True):
        frames[run.method] += int(row["frames"])
        secs[run.method] += run.seconds
        net_s += run.net_seconds
        net_calls += run.net_calls
    metrics = {"slam_evaluate_wall_s": wall, "slam_runs": len(done),
               "costmap_net_ms_per_frame": 1e3 * net_s / max(net_calls, 1)}
    names = {slam_runs.ORB_SLAM: "orbslam", slam_runs.IV_SLAM: "ivslam",
             slam_runs.ORACLE: "ivslam_oracle", slam_runs.POSE_ORACLE: "ivslam_pose_oracle"}
    for m, n in names.items():
        if frames[m]:
            metrics[f"{n}_ms_per_frame_without_net"] = 1e3 * secs[m] / frames[m]
    ctx.tracker.log_metrics(metrics)
    log.info("IV-SLAM evaluate: %d runs in %.0f s; %s", len(done), wall,
             ", ".join(f"{k} {v:.1f}" for k, v in metrics.items() if "ms_per" in k))


def _cost_recognition(runs: dict, by_key: dict, predictor: object) -> pd.DataFrame:
    """The learned cost against the pose oracle's at the oracle run's edges (repeat 0),
    per dataset (``evaluation.cost_recognition``); empty without a pose-oracle run."""
    from ipr_exp.evaluation import cost_recognition

    pairs: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for (dataset, traj, method), run in runs.items():
        if method != slam_runs.POSE_ORACLE or not run.logs:
            continue
        seq = by_key[(dataset, traj)]
        tracked = [fl for fl in run.logs if fl.event == "tracked" and len(fl.uv)]
        learned = feature_ranking.predicted_costs(tracked, lambda i, s=seq: s[i].left,
                                                  predictor)  # type: ignore[arg-type]
        pairs.setdefault(dataset, []).append(
            (np.concatenate([fl.cost for fl in tracked]) if tracked else np.zeros(0),
             np.concatenate([fl.cost for fl in learned]) if learned else np.zeros(0)))
    return cost_recognition.recognition_table(pairs)


def _high_error_recognition(model_dir: Path, errors: np.ndarray, costs: np.ndarray) -> dict[
        str, float]:
    """How well the learned cost finds the features the oracle distrusts most (true error
    at or over its high knot): AUROC and AP of the cost, and that class's prevalence (the
    AP of a guess). Empty without an oracle scale."""
    from sklearn.metrics import average_precision_score, roc_auc_score

    from ipr_exp.introspection.oracle_cost import OracleScale

    path = model_dir / "oracle_cost.json"
    ok = np.isfinite(errors) & np.isfinite(costs)
    if not path.exists() or not ok.any():
        return {}
    y = errors[ok] >= OracleScale.load(path).high_px
    if y.all() or not y.any():
        return {}
    return {"high_error_prevalence": float(y.mean()),
            "high_error_cost_auroc": float(roc_auc_score(y, costs[ok])),
            "high_error_cost_ap": float(average_precision_score(y, costs[ok]))}


def never_tracked_notes(agg: pd.DataFrame) -> list[str]:
    """One note per (dataset, method) with runs that never tracked a frame: the cause is
    the images (no map could be initialised), not the cost map."""
    notes = []
    for r in agg.to_dict("records"):
        n = int(r.get("never_tracked", 0) or 0)
        if n:
            notes.append(f"{r['method']} never tracked a frame in {n} of its runs on "
                         f"{r['dataset']}: no map could be initialised (too few stereo "
                         "matches: black, blank or textureless images, or a wrong "
                         "calibration), so its failures and MDBF are undefined; the "
                         "cost-map net is not the cause")
    return notes


def _record_cost_signal(results: Path, costs: np.ndarray, tracker: object = None,
                        never: list[str] | None = None) -> None:
    """Mark the IV-SLAM tables when the cost map hardly moves a threshold (next to a note
    the train stage left about an untrained net), so equal-looking rows are read as such;
    runs that never tracked a frame are named first, as the cause they are."""
    from ipr_exp.report.degenerate import record_degenerate, recorded_degenerate

    keep = [*(never or []),
            *[r for r in recorded_degenerate(results).get("slam_aggregate", [])
              if r == UNTRAINED_NOTE]]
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
