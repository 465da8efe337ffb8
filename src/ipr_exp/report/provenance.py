"""What made each result file: config hash, data hash, git commit (``provenance.json``).

The pipeline stamps every table and figure a stage wrote, so REPORT.md can say which
data, config and code made each table, and warn when one report mixes tables of
different data (a later run on other data overwrote some tables, not all).
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

PROVENANCE_FILE = "provenance.json"
#: what the pipeline writes about itself, not a result
_NOT_RESULTS = {PROVENANCE_FILE, "pipeline_status.json", "REPORT.md"}
_RESULT_SUFFIXES = {".csv", ".md", ".png", ".json"}


@dataclass(frozen=True)
class Stamp:
    """One result file's origin."""

    stage: str
    dataset: str
    data_root: str
    data_hash: str
    config_hash: str
    git_commit: str
    git_dirty: str
    mlflow_run: str
    written: str


def config_hash(cfg: DictConfig, part: str | None) -> str:
    """Hash of the settings a stage's results depend on: the dataset, the simulator and
    the seed, plus the part's own components (not paths, tracking or the stage list)."""
    keys = ["dataset", "sim", "seed"] + ([part] if part else [])
    picked = {k: OmegaConf.to_container(cfg[k], resolve=True, enum_to_str=True)
              if isinstance(cfg[k], DictConfig) else cfg[k] for k in keys}
    # the dataset root is where the data sits, not what it is (the data hash says that)
    picked["dataset"] = {k: v for k, v in picked["dataset"].items() if k != "root"}
    blob = json.dumps(picked, sort_keys=True, default=str)
    return hashlib.sha1(blob.encode()).hexdigest()[:12]


def snapshot(results_dir: Path) -> dict[str, tuple[int, int]]:
    """(mtime, size) of the result files in ``results_dir`` (not its per-dataset
    subfolders). Compared before and after a stage rather than against the stage's start
    time: file times come from a coarse clock that can lag the wall clock."""
    if not results_dir.is_dir():
        return {}
    out = {}
    for p in results_dir.iterdir():
        if p.is_file() and p.suffix in _RESULT_SUFFIXES and p.name not in _NOT_RESULTS:
            st = p.stat()
            out[p.name] = (st.st_mtime_ns, st.st_size)
    return out


def written_since(results_dir: Path, before: dict[str, tuple[int, int]]) -> list[Path]:
    """Result files created or rewritten since ``before`` was taken."""
    return [results_dir / name for name, sig in sorted(snapshot(results_dir).items())
            if before.get(name) != sig]


def read_provenance(results_dir: Path) -> dict[str, dict[str, Any]]:
    path = results_dir / PROVENANCE_FILE
    if not path.is_file():
        return {}
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: not valid JSON ({err}); delete it and rerun") from None


def stamp_files(results_dir: Path, files: list[Path], stamp: Stamp) -> None:
    """Record ``stamp`` for ``files`` in ``provenance.json`` (atomically replaced)."""
    if not files:
        return
    data = read_provenance(results_dir)
    for path in files:
        data[path.name] = asdict(stamp)
    out = results_dir / PROVENANCE_FILE
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, out)


def now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def describe(stamp: dict[str, Any] | None) -> str:
    """One line for a reader of REPORT.md."""
    if not stamp:
        return "_Provenance: not recorded (written before provenance stamps, or by hand)._"
    dirty = " with uncommitted changes" if stamp.get("git_dirty") == "true" else ""
    return (f"_Made by `{stamp['stage']}` on {stamp['written']}: data `{stamp['dataset']}` "
            f"(hash `{stamp['data_hash']}`, `{stamp['data_root']}`), config "
            f"`{stamp['config_hash']}`, commit `{stamp['git_commit'][:10]}`{dirty}._")


def mixed_data(stamps: dict[str, dict[str, Any] | None]) -> dict[str, list[str]]:
    """{data hash: tables made from it}, only when the tables come from more than one."""
    groups: dict[str, list[str]] = {}
    for stem, stamp in stamps.items():
        if stamp:
            groups.setdefault(f"{stamp['dataset']} {stamp['data_hash']}", []).append(stem)
    return groups if len(groups) > 1 else {}
