"""Stage ``report``: REPORT.md with every table and figure that exists, beside the paper's."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd
from omegaconf import OmegaConf

from ipr_exp.atomic_io import atomic_write_text
from ipr_exp.config import STAGE_ORDER
from ipr_exp.evaluation.conformal_study import informative_verdicts
from ipr_exp.pipeline import STATUS_FILE, StageContext
from ipr_exp.report.degenerate import degenerate_notes, recorded_degenerate
from ipr_exp.report.obstacle_verdicts import obstacle_verdicts
from ipr_exp.report.paper_numbers import PAPER_NOTES, PAPER_TABLES
from ipr_exp.report.provenance import describe, mixed_data, read_provenance
from ipr_exp.report.slam_verdicts import slam_verdicts
from ipr_exp.report.tables import to_markdown

#: Result tables in the order the report shows them (ARCHITECTURE.md 4.2), with titles.
SECTIONS: list[tuple[str, str]] = [
    ("dataset_summary", "Dataset"),
    ("hard_case_effects", "Hard cases: how much each one hurts each perception function"),
    ("ivoa_classification", "Introspective stereo depth (IVOA): patch classification"),
    ("ivoa_obstacle_errors", "Introspective stereo depth: obstacle errors before and after "
     "acting on introspection"),
    ("ivoa_conformal_sets", "Introspective stereo depth: conformal sets over the patch "
     "classes"),
    ("ivoa_label_persistence", "Introspective stereo depth: how predictable the labels are "
     "from where they occur"),
    ("error_clusters", "Introspective stereo depth: clusters of predicted failures"),
    ("stereo_accuracy", "Stereo accuracy"),
    ("perception_accuracy", "Learned stereo: accuracy of the perception functions themselves"),
    ("failure_prediction_id", "Learned stereo: failure prediction, in distribution (City)"),
    ("failure_prediction_ood", "Learned stereo: failure prediction, out of distribution"),
    ("compute_cost", "Learned stereo: compute cost of uncertainty estimation"),
    ("conformal_coverage", "Learned stereo: error bounds with a coverage guarantee"),
    ("slam_aggregate", "IV-SLAM vs ORB-SLAM: aggregate"),
    ("slam_per_trajectory", "IV-SLAM vs ORB-SLAM: per trajectory"),
    ("slam_failures", "IV-SLAM vs ORB-SLAM: each tracking failure and the hard case before it"),
    ("slam_cost_recognition", "IV-SLAM: how well the learned cost finds the edges the pose "
     "oracle distrusts"),
    ("ivslam_labels", "IV-SLAM: labeler coverage of the training keyframes"),
    ("feature_ranking", "IV-SLAM: feature ranking"),
]


#: what a reader needs to know to read a table (shown above it)
SECTION_NOTES: dict[str, str] = {
    "ivoa_classification": "Per patch of the left image. precision / recall / F1 of the "
    "predicted class (argmax of the class probabilities times per-class weights chosen "
    "for macro F1 on held-out training frames); auroc / ap: the class probability as a "
    "one-vs-rest ranking (AP of a guess = the class's share of the support); nll: mean "
    "negative log density of the piecewise error distribution over the patches of that "
    "true class (macro row: all labelled patches), its central piece as wide as the "
    "label's tolerance max(0.5 m, 0.1 x distance), over every labelled patch with the "
    "density floored at 1e-4 per m (a patch whose piece got probability 0 scores 9.21); "
    "nll_infinite / nll_infinite_share: the patches that hit the floor.",
    "ivoa_conformal_sets": "Class-conditional conformal prediction sets over TP / TN / FP / "
    "FN from the classifier's probabilities (nonconformity 1 - p(class)), calibrated on "
    "labelled patches of City sessions held out of every fit: where test patches are "
    "exchangeable with those, each true class is in its set at least `level` of the "
    "time, class by class (patches of a frame are correlated: approximate). "
    "mean_set_size / singleton_share: how decisive the sets are for patches of that "
    "class; most_confused_with / confused_share: the other class most often in the same "
    "sets (what the classifier cannot tell it from); `all`: every class pooled.",
    "ivoa_label_persistence": "Per failure class on the test sessions: its share of the "
    "labelled patches; persistence = P(the same grid cell has it in the next frame | it has "
    "it now); cell_oracle_f1 = F1 of predicting it wherever its rate on that very session "
    "is above the best threshold (fitted on what it scores: optimistic). A failure that "
    "jumps from cell to cell is driven by noise, not by something in view, and no "
    "classifier of the image finds it reliably.",
    "error_clusters": "k-means clusters of the patches predicted FP or FN, in the "
    "classifier's embedding. dominant_source: the local hard-case tag (at least "
    "min_tag_frac of the patch) most of the cluster's patches carry; purity: its share of "
    "all the cluster's patches (a patch under no local tag counts against it); "
    "sourced_frac: the share under any local tag; <tag>_frac: the share under a frame-wide "
    "condition (ivoa.clustering.frame_wide_tags), which is never a source.",
    "ivoa_obstacle_errors": "False obstacles (label FP) and missed obstacles (label FN) "
    "per 100 m driven on the test sessions. `SGBM + introspection` drops an SGBM obstacle "
    "where p(FP) >= drop_fp_at and flags an obstacle-free patch where p(FN) >= "
    "flag_fn_at; both thresholds are chosen on held-out frames of the training sessions "
    "to minimise false + missed_cost x missed obstacles (missed_cost: "
    "ivoa.missed_obstacle_cost; 1.01 = never act).",
    "perception_accuracy": "Pooled over the evaluated pixels (ground truth within the "
    "failure-prediction range). bad-k: share of pixels whose estimate is missing or off by "
    "more than k px (missing counted as bad, as Middlebury does); failure_rate: |depth "
    "error| > 1 m, the failures the tables below predict. weights: where F and its Ensemble "
    "members came from: committed weights trained by `make stereo-weights` at a longer "
    "schedule (seed 0 at profile=default only), or trained in this run at the profile's "
    "shorter schedule (every other seed or setting: a weaker F, and different "
    "introspection numbers).",
    "failure_prediction_id": "precision / recall / F1: macro over {failure, no failure} at "
    "p(failure) > 0.5; nll: mean negative log density of the depth error; ause_m / aurg_m: "
    "area between the sparsification curve and the oracle's / random removal's (m, lower / "
    "higher is better); auroc: p(failure) as a ranking of the failures. KG is not in the "
    "paper: F's architecture with a variance head fine-tuned by NLL against ground truth "
    "(Kendall and Gal), added as a baseline; its estimate is its own net's, not F's.",
    "slam_aggregate": "trans_err_pct: RPE translation RMSE over segments delta_m apart (evo, "
    "per sub-trajectory, SE3-aligned, length-weighted), in % of delta_m; failures: tracking "
    "losses of maps with more than 3 keyframes; mdbf_m: distance / failures. Every method "
    "runs each test session `repeats` times under the same seeded perturbation (start frame, "
    "sensor noise); errors are length-weighted over all runs, failures and distance_m per "
    "pass. `*_diff`: the method minus ORB-SLAM, with a 95 % paired bootstrap interval over "
    "the repeats (`*_ci_low` / `*_ci_high`). `IV-SLAM (pose oracle)` gives every matched "
    "edge the cost of its chi2 at the reference's motion since the last tracked frame (the "
    "labels' normalisation): the headroom of a perfect per-feature cost with IV-SLAM's "
    "consumer; `IV-SLAM (oracle cost)` (where switched on) the cost of its map point's "
    "ground-truth reprojection error. gain_captured: the learned row's share of the pose "
    "oracle's translation-error gain (the map-point oracle's without it). `easy` is the "
    "easy preset (clear weather, no hard case), `challenging` the ID and OOD test sessions "
    "and the SLAM test bed.",
    "slam_cost_recognition": "At the final-round edges of the pose oracle's runs (repeat 0): "
    "oracle_mean / oracle_high_share: the oracle's cost and the share of edges it costs >= "
    "0.5; learned_auroc: the learned cost (the net at the same pixels) as a ranking of those "
    "edges (0.5 = a guess); learned_spearman: its rank correlation with the oracle's cost. "
    "The learned row's share of the oracle's SLAM gain is bounded by how well it ranks them.",
    "feature_ranking": "Mean ground-truth reprojection error (each observation against its "
    "map point's true 3D position, projected with the true pose) of the top x% of ORB-SLAM's "
    "features, ordered at random, by the cost the introspection function predicts, and "
    "ideally; gap_closed = share of the random-to-ideal area introspection closes (0 = "
    "random, 1 = ideal). frame_oracle ranks each feature by the mean true error of the other "
    "features of its frame, label_oracle by the feature's own chi2 in the ORB-SLAM run (what "
    "IV-SLAM's labels are made of), tag_oracle (simulated data) by the mean true error of "
    "the features with the same hard-case tags (a perfect recogniser of every hard case, "
    "the most an image-only net can know of a feature's source); no predictor knows any of "
    "them: where their gap_closed is low, no cost map learnt from those labels can close "
    "much more.",
    "conformal_coverage": "Each method's interval estimate +- q sigma, q calibrated on "
    "frames held out of every fit (City sessions of their own, the training mix of "
    "weather and light) by conformal risk control with frames as the exchangeable unit: "
    "where test frames are exchangeable with those, the expected share of a frame's pixels "
    "inside the interval is at least `level` (`coverage`: mean over frames; "
    "`pixel_coverage`: pooled). Nothing is promised for one pixel or one frame, or out of "
    "distribution: `ACI` updates the level after each frame along the test sequence "
    "(Gibbs and Candes 2021), and its long-run coverage is within `aci_bound` of the level "
    "for any sequence. width_m: mean full width (m); worst_tag: the hard-case tag with the "
    "lowest coverage (where the guarantee breaks); `Constant width`: the same interval at "
    "every pixel, no introspection. infinite_frames: a level the calibration set is too "
    "small for gives infinite intervals.",
    "compute_cost": "time_ms / memory_mb (and their ratios): the extra cost beyond F's one "
    "pass, each method's timed on its own by one timer (torch.utils.benchmark) from F's "
    "inputs and disparity: I_F for IPr; members 1..N-1 / S-1 more dropout samples and the "
    "combination with F's pass for the sampling baselines; KG's variance head and sigma "
    "propagation. That is what the paper's table gives and what it is compared with; "
    "total_*: perception and uncertainty together. A sampling baseline runs in the faster "
    "of its two forms on this device (`form`: batched or one after another; "
    "other_form_total_time_ms: the other's time). Memory excludes the input tensors.",
}


def _status_section(results_dir: Path) -> list[str]:
    path = results_dir / STATUS_FILE
    if not path.exists():
        return []
    status = json.loads(path.read_text())
    order = {s: i for i, s in enumerate(STAGE_ORDER)}
    rows = []
    for stage in sorted(status, key=lambda s: order.get(s, len(order))):  # the chain's order
        for part, info in sorted(status[stage].items()):
            # this stage is the one writing the file: its own state is not known yet
            mine = stage == "report" and info["state"] == "running"
            rows.append({"stage": stage, "part": part,
                         "state": "writing this report" if mine else info["state"],
                         "seconds": "" if mine else f"{float(info['seconds']):.1f}"})
    return ["## Pipeline status", "", pd.DataFrame(rows).to_markdown(
        index=False, disable_numparse=True, colalign=("left", "left", "left", "right")), ""]


def _hard_case_verdicts(df: pd.DataFrame) -> list[str]:
    from ipr_exp.evaluation.hard_case_effects import HURT_RATIO, UNTAGGED_TEXTURED, verdicts

    v = verdicts(df)
    lines = [f"A hard case *hurts* a perception function when it raises the error at least "
             f"{HURT_RATIO:g}x over untagged pixels (features) in some split; otherwise it "
             "is *cosmetic* for that function; where no session has both the tag and untagged "
             "pixels (a frame-wide condition such as night), it is *not measurable*: a ratio "
             "against another session would compare places and light, not the hard case. "
             "Each tag is compared with the untagged pixels of its own sessions, the pooled "
             "`all` rows too. Largest ratio per pair:", "",
             to_markdown(v, ".2f"), ""]
    ref = df[(df["tag"] == UNTAGGED_TEXTURED) & (df["metric"] == "bad_2")]
    if len(ref):
        worst = ref.loc[ref["error_in_tag"].idxmax()]
        lines += [f"Untagged, textured, in-range pixels, worst split: {worst['perception']} "
                  f"bad-2 = {worst['error_in_tag']:.3f} on `{worst['split']}` (target <= 0.10: "
                  "the perception function works where nothing hard is in view).", ""]
    return lines


#: figures shown under a table whose stem does not share their prefix
EXTRA_FIGURES: dict[str, list[str]] = {"perception_accuracy": ["stereo_learning_curve.png"]}


def _report_view(stem: str, df: pd.DataFrame) -> tuple[pd.DataFrame, str]:
    """The part of a long table REPORT.md shows, and a caption saying what was left out."""
    if stem == "conformal_coverage" and "level" in df and (df["level"] == 0.9).any():
        cols = ["method", "split", "procedure", "coverage", "width_m", "median_width_m",
                "worst_tag", "worst_tag_coverage", "calibration_frames", "aci_bound"]
        return (df[df["level"] == 0.9][[c for c in cols if c in df]],
                ", the 90 % rows; every level in the csv")
    return df, ""


def _figures_for(stem: str, results_dir: Path) -> list[Path]:
    prefix = stem.split("_")[0]
    extra = [results_dir / n for n in EXTRA_FIGURES.get(stem, []) if (results_dir / n).exists()]
    return extra + sorted(p for p in results_dir.glob(f"{prefix}*.png")
                          if p.name not in {n for v in EXTRA_FIGURES.values() for n in v})


def _other_data(table: dict | None, figure: dict | None) -> str:
    """Why a figure shown under a table is not from the table's data ('' if it is)."""
    if not table or not figure:
        return ""
    if (table["dataset"], table["data_hash"]) == (figure["dataset"], figure["data_hash"]):
        return ""
    return describe(figure)


#: the tables that hold rows of each test split (an unsealed split marks them)
SPLIT_TABLES: dict[str, tuple[str, ...]] = {
    "id_test": ("hard_case_effects", "ivoa_classification", "ivoa_obstacle_errors",
                "ivoa_conformal_sets", "ivoa_label_persistence", "error_clusters",
                "perception_accuracy", "failure_prediction_id", "conformal_coverage"),
    "ood_test": ("hard_case_effects", "ivoa_classification", "ivoa_obstacle_errors",
                 "ivoa_conformal_sets", "ivoa_label_persistence", "error_clusters",
                 "perception_accuracy", "failure_prediction_ood", "conformal_coverage"),
}


def unsealed_notes(unsealed: dict[str, Any] | None, seed: int | None) -> dict[str, list[str]]:
    """Per table, a line for each of its test splits that this seed did not keep sealed
    (``profile.unsealed_tests``)."""
    out: dict[str, list[str]] = {}
    for split, entry in (unsealed or {}).items():
        if seed is None or int(seed) not in [int(s) for s in entry.get("seeds", [])]:
            continue
        line = (f"**Not a sealed test at seed {seed}:** the `{split}` rows. "
                f"{str(entry.get('why', '')).strip()}. Read the claim from the replicate "
                "seeds, whose sessions nobody looked at before their numbers were written.")
        for stem in SPLIT_TABLES.get(str(split), ()):
            out.setdefault(stem, []).append(line)
    return out


def build_report(results_dir: Path, profile: str, unsealed: dict[str, Any] | None = None,
                 seed: int | None = None) -> str:
    """Markdown of everything in ``results_dir``; missing tables are listed as not yet run.
    ``unsealed`` / ``seed``: the profile's ``unsealed_tests`` and the run's seed."""
    lines = [f"# ipr-exp report: profile `{profile}`", "",
             "Our numbers come from this run's `results/` folder; the paper's numbers are "
             "from its AirSim and real-robot experiments (REFERENCE.md section 2).", ""]
    notes = degenerate_notes(results_dir)
    if notes:
        lines += ["## Read this first: tables that measure nothing yet", ""]
        lines += [f"- {n}" for n in notes] + [""]
    provenance = read_provenance(results_dir)
    tables = {stem: provenance.get(f"{stem}.csv") for stem, _ in SECTIONS
              if (results_dir / f"{stem}.csv").exists()}
    mixed = mixed_data(tables)
    if mixed:
        lines += ["## Read this first: these tables come from different data", "",
                  "A later run on other data rewrote some tables and not others; compare "
                  "only tables of one group (each table's provenance line says which):", ""]
        lines += [f"- data `{key}`: {', '.join(f'`{t}`' for t in stems)}"
                  for key, stems in mixed.items()] + [""]
    lines += _status_section(results_dir)
    from ipr_exp.replicates.aggregate import claims_section

    lines += claims_section(results_dir)
    shown: set[Path] = set()
    missing = []
    degenerate = recorded_degenerate(results_dir)
    not_sealed = unsealed_notes(unsealed, seed)
    for stem, title in SECTIONS:
        csv = results_dir / f"{stem}.csv"
        if not csv.exists():
            missing.append(f"`{stem}`")
            continue
        lines += [f"## {title}", ""]
        if stem in degenerate:
            lines += [f"**This table is degenerate and measures nothing:** "
                      f"{'; '.join(degenerate[stem])}.", ""]
        for note in not_sealed.get(stem, []):
            lines += [note, ""]
        if stem in SECTION_NOTES:
            lines += [SECTION_NOTES[stem], ""]
        stamp = provenance.get(csv.name)
        shown_df, caption = _report_view(stem, pd.read_csv(csv))
        lines += [f"Ours (`{csv.name}`{caption}):", "", to_markdown(shown_df), "",
                  describe(stamp), ""]
        if stem == "hard_case_effects":
            lines += _hard_case_verdicts(pd.read_csv(csv))
        if stem == "slam_aggregate":
            lines += slam_verdicts(pd.read_csv(csv))
        if stem == "ivoa_obstacle_errors":
            lines += obstacle_verdicts(pd.read_csv(csv))
        if stem == "conformal_coverage":
            lines += [f"- {v}" for v in informative_verdicts(pd.read_csv(csv), 0.9)] + [""]
        if stem in PAPER_TABLES:
            lines += ["Paper:", "", to_markdown(PAPER_TABLES[stem]), "",
                      f"_{PAPER_NOTES[stem]}_", ""]
        for fig in _figures_for(stem, results_dir):
            if fig not in shown:
                shown.add(fig)
                lines += [f"![{fig.stem}]({fig.name})", ""]
                other = _other_data(stamp, provenance.get(fig.name))
                if other:
                    lines += [f"**`{fig.name}` comes from other data than the table "
                              f"above:** {other}", ""]
    others = sorted(p for p in results_dir.glob("*.png") if p not in shown)
    if others:
        lines += ["## Other figures", ""] + [f"![{p.stem}]({p.name})\n" for p in others]
    if missing:
        lines += ["## Not produced yet", "", ", ".join(missing), ""]
    return "\n".join(lines)


def run(ctx: StageContext) -> None:
    node = ctx.cfg.profile.get("unsealed_tests")
    unsealed = OmegaConf.to_container(node, resolve=True) if node else {}
    text = build_report(ctx.results_dir, str(ctx.cfg.profile.name), unsealed,  # type: ignore[arg-type]
                        int(ctx.cfg.seed))
    path = ctx.results_dir / "REPORT.md"
    atomic_write_text(path, text)
    ctx.tracker.log_artifact(path)
    for png in ctx.results_dir.glob("*.png"):
        ctx.tracker.log_artifact(png, "figures")
    for csv in ctx.results_dir.glob("*.csv"):
        ctx.tracker.log_artifact(csv, "tables")
