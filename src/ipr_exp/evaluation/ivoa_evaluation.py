"""IVOA's evaluation, as evaluator objects the stage driver feeds frame by frame (in the
manner of evo's metric objects): :class:`SplitScores` scores one test split's labelled
patches, :class:`FailureSet` gathers the patches predicted FP or FN for clustering, and
:class:`IvoaEvaluation` turns every split into the tables, headline metrics and figures.
The driver (``experiments/ivoa.py``) only loads, loops and writes."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ipr_exp.evaluation.clustering import cluster_failures
from ipr_exp.evaluation.ivoa_metrics import (
    classification_rows,
    headline_metrics,
    label_tolerance,
    patch_nll,
)
from ipr_exp.evaluation.label_persistence import persistence_rows
from ipr_exp.evaluation.obstacle_errors import OperatingPoint, error_rows
from ipr_exp.introspection.patch_classifier import PatchClassifier
from ipr_exp.labelers.cross_sensor import FN, FP, UNKNOWN
from ipr_exp.report import ivoa_figures as figs
from ipr_exp.report.tables import write_table

log = logging.getLogger(__name__)


@dataclass
class SplitScores:
    """Every labelled patch of one test split: its ground-truth (else supervisory) label,
    the predicted class probabilities and NLL, and whether F and the reference see an
    obstacle there; the frame with the most predicted failures for the qualitative figure."""

    name: str
    model: PatchClassifier
    tolerance_m: float
    tolerance_frac: float
    has_gt: bool = False
    distance_m: float = 0.0
    best: dict[str, Any] | None = None
    session_labels: list[np.ndarray] = field(default_factory=list)
    parts: dict[str, list[np.ndarray]] = field(default_factory=lambda: {
        k: [] for k in ("truth", "probs", "sup", "sup_probs", "nll", "pred_obs", "ref_obs")})

    def add_session(self, lab: dict[str, np.ndarray], distance_m: float) -> None:
        self.has_gt = "labels_gt" in lab
        self.session_labels.append(lab["labels_gt"] if self.has_gt else lab["labels"])
        self.distance_m += distance_m

    def add_frame(self, lab: dict[str, np.ndarray], j: int, probs: np.ndarray,
                  pred: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Score frame ``j`` of the session's labels; return its truth and labelled mask."""
        truth = lab["labels_gt"][j] if self.has_gt else lab["labels"][j]
        ref_d = lab["gt_dist"][j] if self.has_gt else lab["ref_dist"][j]
        known = truth != UNKNOWN
        sup = lab["labels"][j]
        ks = sup != UNKNOWN
        p = self.parts
        p["truth"].append(truth[known])
        p["probs"].append(probs[known])
        p["sup"].append(sup[ks])
        p["sup_probs"].append(probs[ks])
        p["pred_obs"].append(np.isfinite(lab["pred_dist"][j])[known])
        p["ref_obs"].append(np.isfinite(ref_d)[known])
        # NLL of every labelled patch, the bins at the labels' own tolerance.
        alpha = label_tolerance(ref_d[known], self.tolerance_m, self.tolerance_frac,
                                self.model.r_max_m)
        p["nll"].append(patch_nll(self.model.error_distribution(probs[known], alpha),
                                  truth[known]))
        return truth, known

    def consider_qualitative(self, pred: np.ndarray, truth: np.ndarray, known: np.ndarray,
                             frame: dict[str, Any]) -> None:
        """Keep ``frame`` (image, grid, title, obstacles) if it has the most predicted
        failures of the split so far."""
        score = int(np.isin(pred[known], (FP, FN)).sum())
        if self.best is None or score > self.best["score"]:
            self.best = {"score": score, "pred": pred, "truth": truth, "split": self.name,
                         **frame}

    def cat(self, name: str) -> np.ndarray:
        return np.concatenate(self.parts[name])

    @property
    def reference(self) -> str:
        return "ground_truth" if self.has_gt else "supervisory"


@dataclass
class FailureSet:
    """The patches predicted FP or FN, with their embeddings and hard-case sources, for
    clustering the introspection function's predicted failures."""

    tag_names: list[str] = field(default_factory=list)
    parts: dict[str, list[np.ndarray]] = field(default_factory=lambda: {
        k: [] for k in ("emb", "x", "tags", "pred", "true", "split")})

    def add(self, model: PatchClassifier, crops: np.ndarray, centres: np.ndarray,
            image: np.ndarray, grid: Any, band: np.ndarray, tag_frac: np.ndarray,
            pred: np.ndarray, truth: np.ndarray, known: np.ndarray, split: str) -> None:
        """One frame's failures (``band``: each patch's share in SGBM's blind band;
        ``tag_frac``: its hard-case tag shares)."""
        failed = np.flatnonzero(known & np.isin(pred, (FP, FN)))
        if not len(failed):
            return
        p = self.parts
        p["emb"].append(model.embed(crops[failed], centres[failed]))
        p["x"].append(grid.crops(image)[failed])
        p["tags"].append(np.concatenate(
            [band[failed, None], tag_frac[failed].astype(np.float32)], axis=1))
        p["pred"].append(pred[failed])
        p["true"].append(truth[failed])
        p["split"].append(np.full(len(failed), split))

    def write(self, results_dir: Path, seed: int, settings: dict[str, Any],
              metrics: dict[str, float]) -> list[Path]:
        """The clusters' table and t-SNE figure; their count and purity into ``metrics``."""
        if not self.parts["emb"]:
            log.warning("ivoa evaluate: no patch predicted FP or FN; no error clusters")
            return []
        cat = {k: np.concatenate(v) for k, v in self.parts.items()}
        result = cluster_failures(cat["emb"], cat["x"], cat["tags"], self.tag_names,
                                  cat["pred"], cat["true"], cat["split"], seed=seed,
                                  **settings)
        table = write_table(result.table, results_dir, "error_clusters")
        metrics["error_clusters_k"] = float(result.k)
        if len(result.table):
            metrics["error_clusters_mean_purity"] = float(
                np.average(result.table["purity"], weights=result.table["size"]))
        return [table, table.with_suffix(".md"),
                figs.tsne_figure(result, results_dir / "error_clusters_tsne.png")]


@dataclass
class IvoaEvaluation:
    """Every test split's tables: patch classification (against ground truth and the
    supervisory labels), obstacle errors before and after acting on introspection at the
    operating point, label persistence; headline metrics and the figures' inputs."""

    model: PatchClassifier
    operating_point: OperatingPoint
    rows: list[dict[str, Any]] = field(default_factory=list)
    obstacle_rows: list[dict[str, Any]] = field(default_factory=list)
    persistence: list[dict[str, Any]] = field(default_factory=list)
    metrics: dict[str, float] = field(default_factory=dict)
    confusions: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    curves: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    qualitative: list[dict[str, Any]] = field(default_factory=list)
    infer_ms: list[float] = field(default_factory=list)

    def add(self, s: SplitScores) -> None:
        model = self.model
        self.persistence += [{**r, "reference": s.reference}
                             for r in persistence_rows(s.session_labels, s.name)]
        yt, pt, nll = s.cat("truth"), s.cat("probs"), s.cat("nll")
        mine = classification_rows(yt, pt, s.name, s.reference, nll, np.isinf(nll),
                                   y_pred=model.decide(pt))
        self.rows += mine
        if s.has_gt:
            sp = s.cat("sup_probs")
            self.rows += classification_rows(s.cat("sup"), sp, s.name, "supervisory",
                                             y_pred=model.decide(sp))
        self.confusions[s.name] = (yt, model.decide(pt))
        self.curves[s.name] = (yt, pt)
        if s.best is not None:
            self.qualitative.append(s.best)
        split_errors = error_rows(s.name, s.reference, yt, s.cat("pred_obs"),
                                  s.cat("ref_obs"), pt, self.operating_point, s.distance_m)
        self.obstacle_rows += split_errors
        self.metrics.update(headline_metrics(s.name.lower(), mine, split_errors))

    def write(self, results_dir: Path) -> list[Path]:
        """The three tables (csv and md) and the confusion, precision-recall and
        qualitative figures; the inference time into the metrics."""
        paths: list[Path] = []
        for rows, stem in ((self.rows, "ivoa_classification"),
                           (self.obstacle_rows, "ivoa_obstacle_errors"),
                           (self.persistence, "ivoa_label_persistence")):
            table = write_table(pd.DataFrame(rows), results_dir, stem)
            paths += [table, table.with_suffix(".md")]
        self.metrics["ivoa_infer_ms_per_frame"] = (float(np.mean(self.infer_ms))
                                                   if self.infer_ms else 0.0)
        return paths + [
            figs.confusion_figure(self.confusions, results_dir / "ivoa_confusion.png"),
            figs.precision_recall_figure(self.curves, results_dir / "ivoa_precision_recall.png"),
            figs.qualitative_figure(self.qualitative, results_dir / "ivoa_qualitative.png")]
