"""Aggregate a sweep's replicate jobs (one results folder per seed) across seeds.

Writes into the replicates folder (``paths.replicates_dir``):

- ``metrics.csv`` / ``.md``: every headline metric as mean and interval across seeds, with
  each seed's value;
- ``paired.csv`` / ``.md``: the paired differences the paper's claims are about, and the
  comparisons beside them (IPr minus each baseline in NLL, F1, AUSE and AUROC; IVOA
  after minus before; IV-SLAM minus ORB-SLAM), per seed then across seeds;
- ``claims.csv`` / ``.md``: each claim, the paper's numbers, our estimate with its
  interval and the verdict (:mod:`ipr_exp.replicates.claims`);
- ``REPORT.md``: the three tables, and which seeds and folders made them.

The main REPORT.md shows the claims table when it finds it (``stages/report.py``).
"""

from __future__ import annotations

import json
import logging
import os
import re
from pathlib import Path

import numpy as np
import pandas as pd

from ipr_exp.atomic_io import atomic_write_text
from ipr_exp.replicates.claims import CLAIMS, Claim, t_interval, verdict
from ipr_exp.replicates.metrics import read_seed_metrics
from ipr_exp.report.tables import to_markdown, write_table

log = logging.getLogger(__name__)

SEED_DIR = re.compile(r"^seed(-?\d+)$")
BASELINES = ("Ensemble", "MCDropout", "KG")
COLUMNS = ["metric", "mean", "ci_low", "ci_high", "seeds", "sd", "values"]


def seed_folders(replicates_dir: Path, seeds: list[int] | None = None) -> dict[int, Path]:
    """The seed folders to aggregate: those of ``seeds`` (each must exist), else every
    ``seed<k>`` folder present."""
    replicates_dir = Path(replicates_dir)
    if seeds is not None:
        out = {int(s): replicates_dir / f"seed{int(s)}" for s in seeds}
        missing = [str(p) for p in out.values() if not p.is_dir()]
        if missing:
            raise FileNotFoundError(f"replicates: no results folder for {', '.join(missing)}")
        return out
    found = {}
    for p in sorted(replicates_dir.glob("seed*")):
        m = SEED_DIR.match(p.name)
        if m and p.is_dir():
            found[int(m.group(1))] = p
    return dict(sorted(found.items()))


def _pairs(metrics: set[str]) -> list[tuple[str, str]]:
    """(a, b) metric pairs compared per seed: every claim's, then IPr against each
    baseline in every stereo metric, IPr-Ensemble against IPr on OOD, IVOA after against
    before, every IV-SLAM row against ORB-SLAM, and IPr's 90 % conformal interval width
    against each baseline's (split-conformal)."""
    pairs = [(c.a, c.b) for c in CLAIMS if c.b is not None]
    for m in sorted(metrics):
        parts = m.split("/")
        if parts[0] == "stereo" and len(parts) == 4 and parts[2] == "IPr":
            for base in (*BASELINES, "IPr-Ensemble"):
                other = "/".join([parts[0], parts[1], base, parts[3]])
                if other in metrics:
                    pair = (other, m) if base == "IPr-Ensemble" else (m, other)
                    pairs.append(pair)
        elif (parts[0] == "conformal" and len(parts) == 5 and parts[3] == "IPr"
              and parts[4] == "width_m"):
            for base in (*BASELINES, "IPr-Ensemble"):
                other = "/".join([*parts[:3], base, parts[4]])
                if other in metrics:
                    pairs.append((m, other))
        elif parts[0] == "ivoa_errors" and len(parts) == 4 and parts[2].endswith(
                " + introspection"):
            before = "/".join([parts[0], parts[1], parts[2].removesuffix(" + introspection"),
                               parts[3]])
            if before in metrics:
                pairs.append((m, before))
        elif parts[0] == "slam" and len(parts) == 4 and parts[2] != "ORB-SLAM":
            orb = "/".join([parts[0], parts[1], "ORB-SLAM", parts[3]])
            if orb in metrics:
                pairs.append((m, orb))
    return [p for p in dict.fromkeys(pairs) if p[0] in metrics and p[1] in metrics]


def _row(name: str, by_seed: dict[int, float], level: float) -> dict[str, object]:
    vals = np.array(list(by_seed.values()), dtype=np.float64)
    mean, lo, hi = t_interval(vals, level)
    fin = vals[np.isfinite(vals)]
    return {"metric": name, "mean": mean, "ci_low": lo, "ci_high": hi,
            "seeds": int(len(fin)), "sd": float(fin.std(ddof=1)) if len(fin) > 1 else np.nan,
            "values": "; ".join(f"seed{s}: {v:.4g}" for s, v in by_seed.items())}


def aggregate(replicates_dir: Path, seeds: list[int] | None = None, level: float = 0.95,
              also: dict[int, Path] | None = None) -> dict[str, pd.DataFrame]:
    """Read every seed folder (and ``also``: seed -> a results folder elsewhere, such as a
    plain run's ``results/<profile>/`` for its seed), write the across-seed tables and
    REPORT.md; return them."""
    replicates_dir = Path(replicates_dir)
    folders = seed_folders(replicates_dir, seeds)
    for seed, folder in (also or {}).items():
        if seed in folders:
            raise ValueError(f"replicates: seed {seed} given twice ({folders[seed]} and "
                             f"{folder})")
        if not Path(folder).is_dir():
            raise FileNotFoundError(f"replicates: no results folder {folder} (seed {seed})")
        folders[int(seed)] = Path(folder)
    folders = dict(sorted(folders.items()))
    if not folders:
        raise FileNotFoundError(f"replicates: no seed<k> results folders in {replicates_dir}")
    per_seed = {s: read_seed_metrics(p) for s, p in folders.items()}
    names = sorted(set().union(*(m.keys() for m in per_seed.values())))
    metrics = pd.DataFrame(
        [_row(n, {s: m.get(n, np.nan) for s, m in per_seed.items()}, level) for n in names],
        columns=COLUMNS)
    paired_rows = []
    for a, b in _pairs(set(names)):
        diffs = {s: m.get(a, np.nan) - m.get(b, np.nan) for s, m in per_seed.items()}
        paired_rows.append(_row(f"{a} - {b}", diffs, level))
    paired = pd.DataFrame(paired_rows, columns=COLUMNS)
    claims = pd.DataFrame([_claim_row(c, per_seed, level) for c in CLAIMS])
    out = {"metrics": metrics, "paired": paired, "claims": claims}
    for stem, df in out.items():
        write_table(df, replicates_dir, stem, floatfmt=".4g")
    shown = {s: _shown(p, replicates_dir) for s, p in folders.items()}
    atomic_write_text(replicates_dir / "REPORT.md", report_text(out, shown, level))
    atomic_write_text(replicates_dir / "seeds.json",
                      json.dumps({str(s): p for s, p in shown.items()}, indent=2))
    log.info("replicates: %d seeds, %d metrics, %d paired differences, %d claims -> %s",
             len(folders), len(metrics), len(paired), len(claims), replicates_dir)
    return out


def _shown(folder: Path, replicates_dir: Path) -> str:
    """A seed's folder as REPORT.md names it: relative to the replicates folder."""
    return Path(os.path.relpath(Path(folder).resolve(), replicates_dir.resolve())).as_posix()


def _claim_row(claim: Claim, per_seed: dict[int, dict[str, float]], level: float
               ) -> dict[str, object]:
    diffs, scale = [], []
    for m in per_seed.values():
        a = m.get(claim.a, np.nan)
        b = m.get(claim.b, np.nan) if claim.b is not None else claim.bound
        diffs.append(a - b)
        scale.append(abs(b))
    mean, lo, hi = t_interval(np.array(diffs), level)
    sc = np.asarray(scale, dtype=np.float64)
    sc = float(np.nanmean(sc)) if np.isfinite(sc).any() else float("nan")
    vs = claim.b if claim.b is not None else f"{claim.bound:g}"
    return {"claim": claim.text, "paper": claim.paper, "compared": f"{claim.a} - {vs}",
            "estimate": mean, "ci_low": lo, "ci_high": hi,
            "seeds": int(np.isfinite(np.asarray(diffs, dtype=np.float64)).sum()),
            "verdict": verdict(claim, lo, hi, sc)}


def report_text(tables: dict[str, pd.DataFrame], folders: dict[int, str], level: float) -> str:
    """REPORT.md of the replicates folder (``folders``: seed -> folder as shown)."""
    pct = f"{100 * level:g} %"
    lines = ["# Replicates across seeds", "",
             f"Seeds {', '.join(str(s) for s in folders)} (folders "
             f"{', '.join(folders.values())}). Intervals: two-sided {pct} "
             "Student-t across seeds (each seed has its own sessions, F and introspection "
             "function); a verdict needs the whole interval on one side of 0, so one or two "
             "seeds rarely decide anything.", "",
             "## The paper's claims", "", to_markdown(tables["claims"], ".4g"), "",
             "## Paired differences (per seed, then across seeds)", "",
             to_markdown(tables["paired"], ".4g"), "",
             "## Every headline metric", "", to_markdown(tables["metrics"], ".4g"), ""]
    return "\n".join(lines)


def claims_section(results_dir: Path) -> list[str]:
    """The main REPORT.md's section on the claims across seeds, when a replicate sweep
    of this profile wrote one (``<results_dir>/replicates/claims.csv``)."""
    path = Path(results_dir) / "replicates" / "claims.csv"
    if not path.is_file():
        return []
    df = pd.read_csv(path)
    seeds = json.loads((path.parent / "seeds.json").read_text()) if (
        path.parent / "seeds.json").is_file() else {}
    return ["## The paper's claims across seeds", "",
            f"From the replicate sweep in `replicates/` (seeds {', '.join(seeds) or '?'}; "
            "its own REPORT.md has every metric): a claim *holds* only when the interval "
            "of the paired difference across seeds lies on its side of 0.", "",
            to_markdown(df, ".4g"), ""]


__all__ = ["aggregate", "claims_section", "report_text", "seed_folders"]
