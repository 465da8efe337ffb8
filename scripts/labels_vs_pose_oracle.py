"""Do IV-SLAM's training labels (each edge's chi2 at ORB-SLAM's *estimated* pose, REFERENCE.md
s3) already say what the pose oracle says (its chi2 at the *reference* motion)? Runs plain
ORB-SLAM on the training sessions and prints, per session, the agreement of the two over the
final round's edges: Spearman's rho, the AUROC of the label for the edges the oracle gives a
cost >= 0.5, and how many of those edges ORB-SLAM kept as inliers (the ones that bias its
pose). Training sessions only.

With ``--net=PATH`` (an exported cost-map net) the net's cost at each feature's pixel is
scored the same way; ``--only=<env>/<session>`` keeps one session (e.g. a training session
held out of the net's fit: the fold the label settings are chosen by). The net is also
scored against the *point-mean* oracle (each edge's map point's running mean of its oracle
costs, which keeps most of the pose oracle's gain: docs/IVSLAM.md, "Where the headroom
lives"), the target of ``labeler.label_scope=point_mean``.

With ``--tags`` (simulated sessions, all training sessions) the appearance ceiling is scored
too: each edge's cost is the mean oracle cost of its pixel's hard-case tag set on the
*other* training sessions (a perfect recogniser of every hard case the simulator knows,
cross-fitted by session as a held-out fold is), and, as an oracle for what a frame-wide
cost could add, its frame's mean oracle cost.

Usage: ``.venv/bin/python scripts/labels_vs_pose_oracle.py [--net=PATH] [--only=S] [--tags]
[OVERRIDE ...]``
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_dir
from scipy.stats import spearmanr
from sklearn.metrics import roc_auc_score

import ipr_exp.config  # noqa: F401  (registers the schema)
from ipr_exp.experiments.ivslam import _settings, train_sequences
from ipr_exp.introspection.pose_oracle import PoseOracle
from ipr_exp.labelers.spatiotemporal import normalised_chi2
from ipr_exp.perception.vslam import StereoSlam

ROOT = Path(__file__).resolve().parents[1]


class _Recorder(PoseOracle):
    """Records the oracle's cost of each frame's last pose optimisation and applies none
    (cost 0 everywhere: the run is ORB-SLAM's exactly)."""

    def __init__(self, poses: np.ndarray) -> None:
        super().__init__(poses)
        self.last: dict[int, np.ndarray] = {}

    def edge_costs(self, index, last_index, T_last, points_w, obs, sigmas, intr):  # type: ignore[override]
        self.last[index] = super().edge_costs(index, last_index, T_last, points_w, obs,
                                              sigmas, intr)
        return np.zeros(len(points_w))


def _point_mean(logs: list, oracle: dict[int, np.ndarray]) -> np.ndarray:
    """Each edge's map point's running mean of the oracle's costs so far (causal), in the
    order of the logs' edges."""
    sums: dict[tuple[int, int], tuple[float, int]] = {}
    out = []
    for fl in logs:
        for pid, c in zip(fl.point_ids.tolist(), oracle[fl.index].tolist(), strict=True):
            s, n = sums.get((fl.map_id, pid), (0.0, 0))
            sums[(fl.map_id, pid)] = (s + c, n + 1)
            out.append((s + c) / (n + 1))
    return np.asarray(out)


def _flag(args: list[str], name: str) -> str | None:
    return next((a.split("=", 1)[1] for a in args if a.startswith(f"--{name}=")), None)


def _tags_at(tags: np.ndarray, uv: np.ndarray) -> np.ndarray:
    h, w = tags.shape
    u = np.clip(np.round(uv[:, 0]).astype(int), 0, w - 1)
    v = np.clip(np.round(uv[:, 1]).astype(int), 0, h - 1)
    return tags[v, u].astype(np.int64)


def appearance_ceiling(sessions: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]
                       ) -> dict[str, tuple[float, float, float]]:
    """Per session (tags, oracle costs, frame ids of its edges): the share of edges with a
    tag, and the AUROC for the edges the oracle gives >= 0.5 of E[oracle | tag set] (means
    from the *other* sessions; an unseen tag set gets their overall mean) and of the
    frame's mean oracle cost."""
    out = {}
    for name, (tag, ora, frame) in sessions.items():
        rest = [v for k, v in sessions.items() if k != name]
        t_all = np.concatenate([r[0] for r in rest])
        o_all = np.concatenate([r[1] for r in rest])
        keys, inv = np.unique(t_all, return_inverse=True)
        means = dict(zip(keys.tolist(), (np.bincount(inv, o_all) / np.bincount(inv)).tolist(),
                         strict=True))
        prior = float(o_all.mean())
        score = np.array([means.get(t, prior) for t in tag.tolist()])
        _, finv = np.unique(frame, return_inverse=True)
        fmean = (np.bincount(finv, ora) / np.bincount(finv))[finv]
        hi = ora >= 0.5
        two = 0 < hi.sum() < len(hi)
        out[name] = (float(np.mean(tag > 0)),
                     roc_auc_score(hi, score) if two else float("nan"),
                     roc_auc_score(hi, fmean) if two else float("nan"))
    return out


def _print_by_tag(sessions: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]) -> None:
    """Which hard cases the pose oracle's bad edges sit in, over every session."""
    from ipr_exp.sim.config import HARD_CASE_NAMES

    tag = np.concatenate([v[0] for v in sessions.values()])
    ora = np.concatenate([v[1] for v in sessions.values()])
    print("\n| tag | edges | oracle mean, tagged | untagged by it | oracle >= 0.5, tagged | "
          "untagged by it |")
    print("|---|---|---|---|---|---|")
    for bit, name in enumerate(HARD_CASE_NAMES):
        on = (tag >> bit) & 1 == 1
        if on.any() and (~on).any():
            print(f"| {name} | {on.mean():.3f} | {ora[on].mean():.3f} | {ora[~on].mean():.3f} "
                  f"| {np.mean(ora[on] >= 0.5):.3f} | {np.mean(ora[~on] >= 0.5):.3f} |")


def _print_ceiling(sessions: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]) -> None:
    _print_by_tag(sessions)
    print("\n| session | edges with a tag | AUROC, E[oracle given tag set] (other sessions) | "
          "AUROC, frame's mean oracle |")
    print("|---|---|---|---|")
    for name, (tagged, by_tag, by_frame) in appearance_ceiling(sessions).items():
        print(f"| {name} | {tagged:.3f} | {by_tag:.3f} | {by_frame:.3f} |")


def main(args: list[str]) -> None:
    net_path, only = _flag(args, "net"), _flag(args, "only")
    with_tags = "--tags" in args
    if with_tags and only:
        sys.exit("--tags cross-fits over every training session: leave out --only")
    overrides = [a for a in args if not a.startswith("--")]
    predictor = None
    if net_path:
        from ipr_exp.introspection.costmap_net import CostmapPredictor
        from ipr_exp.perception.vslam.costs import costs_at

        predictor = CostmapPredictor(Path(net_path))
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=["experiment=ivslam", "profile=default",
                                           *overrides])
    settings = _settings(cfg)
    print("| session | edges | oracle mean | oracle >= 0.5 | label mean | Spearman | "
          "AUROC | ORB-SLAM inliers among oracle >= 0.5 |"
          + (" net Spearman | net AUROC | net AUROC, point-mean oracle |" if predictor
             else ""))
    print("|---|---|---|---|---|---|---|---|" + ("---|---|---|" if predictor else ""))
    tagged: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    for seq in train_sequences(cfg):
        if only and f"{seq.environment}/{seq.name}" != only:
            continue
        rec = _Recorder(seq.poses)
        slam = StereoSlam(settings, seq.calib, None, rec)
        net: dict[int, np.ndarray] = {}
        tag_of: dict[int, np.ndarray] = {}
        for i in range(len(seq)):
            fr = seq[i]
            fl = slam.process(fr.index, fr.timestamp, fr.left, fr.right)
            if with_tags and fl.event == "tracked":
                if fr.tags is None:
                    sys.exit(f"{seq.path}: no hard-case tags (--tags needs simulated data)")
                tag_of[fl.index] = _tags_at(fr.tags, fl.uv)
            if predictor is not None and fl.event == "tracked":
                views = (fr.left, fr.right) if predictor.views == "stereo" else (fr.left,)
                net[fl.index] = costs_at(np.asarray(predictor(*views)), fl.uv)
        # the last pose optimisation of a tracked frame is the one its log describes
        keep = [fl for fl in slam.logs if fl.event == "tracked" and fl.index in rec.last
                and len(rec.last[fl.index]) == len(fl.chi2)]
        lab = np.concatenate([normalised_chi2(fl.chi2) for fl in keep])
        ora = np.concatenate([rec.last[fl.index] for fl in keep])
        inl = np.concatenate([fl.inlier for fl in keep])
        hi = ora >= 0.5
        two = 0 < hi.sum() < len(hi)
        pm_hi = _point_mean(keep, rec.last) >= 0.5
        auc = roc_auc_score(hi, lab) if two else float("nan")
        line = (f"| {seq.environment}/{seq.name} | {len(lab)} | {ora.mean():.3f} | "
                f"{hi.mean():.3f} | {lab.mean():.3f} | {spearmanr(lab, ora).statistic:.3f} | "
                f"{auc:.3f} | {inl[hi].mean():.2f} |")
        if predictor is not None:
            c = np.concatenate([net[fl.index] for fl in keep])
            pm_two = 0 < pm_hi.sum() < len(pm_hi)
            line += (f" {spearmanr(c, ora).statistic:.3f} | "
                     f"{roc_auc_score(hi, c) if two else float('nan'):.3f} | "
                     f"{roc_auc_score(pm_hi, c) if pm_two else float('nan'):.3f} |")
        print(line)
        if with_tags:
            tagged[f"{seq.environment}/{seq.name}"] = (
                np.concatenate([tag_of[fl.index] for fl in keep]), ora,
                np.concatenate([np.full(len(fl.chi2), fl.index) for fl in keep]))
    if with_tags:
        _print_ceiling(tagged)


if __name__ == "__main__":
    main(sys.argv[1:])
