"""Structured-config schemas, registered in Hydra's ConfigStore.

The schemas are the reason a misspelt key (``sim.widht=64``) or an unknown stage
fails at start-up with a message naming it, instead of being silently ignored.
Component settings that are swapped by config (perception functions, labelers,
introspection models) stay open dicts with a ``_target_`` and are built with
``hydra.utils.instantiate``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, OmegaConf

from ipr_exp.contracts.failure import FAILURE_THRESHOLD_M, MAX_DEPTH_M
from ipr_exp.sim.config import SimConfig


class Stage(StrEnum):
    """The pipeline's stages, in the order they run (ARCHITECTURE.md section 2)."""

    simulate = "simulate"
    perceive = "perceive"
    label = "label"
    train = "train"
    evaluate = "evaluate"
    report = "report"


STAGE_ORDER: tuple[str, ...] = tuple(s.value for s in Stage)


class Part(StrEnum):
    """The paper's three implementations of introspective perception, plus stereo accuracy."""

    ivoa = "ivoa"
    stereo_uncertainty = "stereo_uncertainty"
    ivslam = "ivslam"
    stereo_accuracy = "stereo_accuracy"


class DatasetFormat(StrEnum):
    sim = "sim"
    kitti = "kitti"
    middlebury = "middlebury"
    eth3d = "eth3d"
    kitti_stereo = "kitti_stereo"
    euroc = "euroc"


@dataclass
class PathsConfig:
    root: str = "."
    #: your own and real datasets (tracked by data.dvc)
    data_dir: str = "${paths.root}/data"
    #: datasets our simulator renders (a DVC stage output, so not under data/)
    sim_dir: str = "${paths.root}/simdata"
    #: results of the simulated data here, of any other dataset in a subfolder named for it;
    #: a replicate job's (``replicates.enabled``) in ``<replicates_dir>/seed<k>``
    results_dir: str = ("${paths.root}/results/${profile.name}${dataset_subdir:${dataset.name}}"
                        "${replicate_subdir:${replicates.enabled},${seed}}"
                        "${applied_subdir:${paths.trained_dir},${seed}}")
    work_dir: str = ("${paths.root}/intermediate/${profile.name}${dataset_subdir:${dataset.name}}"
                     "${replicate_subdir:${replicates.enabled},${seed}}"
                     "${applied_subdir:${paths.trained_dir},${seed}}")
    #: evaluate without retraining: the work dir (``intermediate/<profile>...``) of the
    #: run whose trained parts (checkpoints, decision rules, F's members, calibrations)
    #: this run applies to its own test splits; its results and intermediate files then
    #: go to ``.../applied/seed<k>``, so neither run's files are overwritten
    trained_dir: str | None = None
    #: where the replicate jobs' folders and their aggregate (across seeds) go
    replicates_dir: str = ("${paths.root}/results/${profile.name}"
                           "${dataset_subdir:${dataset.name}}/replicates")


@dataclass
class MlflowConfig:
    tracking_uri: str = "${oc.env:MLFLOW_TRACKING_URI,sqlite:///${paths.root}/mlflow.db}"
    experiment_name: str = "ipr-exp"
    #: where new MLflow experiments keep their artifacts (tables, figures, configs)
    artifact_location: str = "${paths.root}/mlartifacts"
    enabled: bool = True


@dataclass
class DatasetConfig:
    """Where sequences live and how they split into train / ID test / OOD test.

    Splits are glob patterns ``<environment>/<session>`` relative to ``root``.
    ``generate: true`` means the simulate stage renders the data; a user's own
    data sets it to false and the stage only validates (ingests) it.
    """

    name: str = "sim"
    format: DatasetFormat = DatasetFormat.sim
    root: str = "${paths.sim_dir}/${profile.name}/${sim_dataset:${sim},${seed}}"
    generate: bool = True
    train: list[str] = field(default_factory=lambda: ["city/*"])
    id_test: list[str] = field(default_factory=list)
    ood_test: list[str] = field(default_factory=lambda: ["neighborhood/*"])
    #: what reads a split: a callable (root, patterns, split) -> sequences; each
    #: ``conf/dataset/*.yaml`` names its format's (``data.splits.FORMAT_LOADERS``); point
    #: ``dataset.loader._target_`` at your own to read another layout
    loader: dict[str, Any] = field(default_factory=lambda: {
        "_target_": "ipr_exp.data.session_scan.load_sim_split", "_partial_": True})


@dataclass
class ExperimentConfig:
    name: str = "paper"
    parts: list[Part] = field(
        default_factory=lambda: [Part.ivoa, Part.stereo_uncertainty, Part.ivslam])


@dataclass
class ProfileConfig:
    name: str = MISSING
    description: str = ""
    #: split patterns of the simulated dataset at this profile's session counts
    sim_splits: dict[str, list[str]] = field(default_factory=lambda: {
        "train": ["city/*"], "id_test": [], "ood_test": ["neighborhood/*"]})
    #: test splits chosen or changed after their results were read: ``{split: {seeds:
    #: [...], why: "..."}}``; at those seeds their numbers are no sealed test, and
    #: REPORT.md says so beside every table with rows of that split (docs/SIMULATOR.md)
    unsealed_tests: dict[str, Any] = field(default_factory=dict)


@dataclass
class ReplicatesConfig:
    """``ipr-exp -m seed=0,1,2 replicates.enabled=true``: each seed's job writes its own
    results and intermediate folders, and the sweep's end aggregates them across seeds
    (``ipr_exp.replicates``): means, intervals, paired differences and the paper's claims."""

    enabled: bool = False
    #: two-sided level of the intervals across seeds
    level: float = 0.95


@dataclass
class FailureConfig:
    """The paper's depth failure, shared by every part that scores depth: |error| >
    ``threshold_m`` within ``max_depth_m`` (``conf/evaluation/*`` interpolate it)."""

    threshold_m: float = FAILURE_THRESHOLD_M
    max_depth_m: float = MAX_DEPTH_M


@dataclass
class Config:
    paths: PathsConfig = field(default_factory=PathsConfig)
    mlflow: MlflowConfig = field(default_factory=MlflowConfig)
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    experiment: ExperimentConfig = field(default_factory=ExperimentConfig)
    profile: ProfileConfig = field(default_factory=ProfileConfig)
    replicates: ReplicatesConfig = field(default_factory=ReplicatesConfig)
    failure: FailureConfig = field(default_factory=FailureConfig)
    stages: list[Stage] = field(default_factory=lambda: list(Stage))
    seed: int = 0
    #: every learned part's Lightning trainer and torch threads (conf/trainer: cpu, ddp)
    trainer: dict[str, Any] = field(default_factory=dict)
    # Each part's components (perception function, labeler, introspection function,
    # baselines, training), filled by the experiment presets. Open dicts: every
    # component has a ``_target_`` whose signature the CLI checks at start-up.
    ivoa: dict[str, Any] = field(default_factory=dict)
    stereo_uncertainty: dict[str, Any] = field(default_factory=dict)
    ivslam: dict[str, Any] = field(default_factory=dict)
    stereo_accuracy: dict[str, Any] = field(default_factory=dict)


def _sim_dataset(sim: Any, seed: Any) -> str:
    from ipr_exp.sim.generator import dataset_folder

    return dataset_folder(sim, int(seed))


def _dataset_subdir(name: Any) -> str:
    """Results of the simulated data sit in ``results/<profile>/``; every other dataset
    gets its own subfolder, so tables of different data never overwrite each other."""
    return "" if str(name) == "sim" else f"/{name}"


def _replicate_subdir(enabled: Any, seed: Any) -> str:
    """A replicate job's own folder (``/replicates/seed<k>``), so the seeds of a sweep
    neither overwrite each other's tables nor discard each other's checkpoints."""
    return f"/replicates/seed{int(seed)}" if str(enabled).lower() == "true" else ""


def _applied_subdir(trained_dir: Any, seed: Any) -> str:
    """The folder of a run that applies another run's trained parts (``/applied/seed<k>``):
    same profile and dataset, but its perceive outputs must not overwrite the trained
    run's."""
    return "" if trained_dir in (None, "", "None", "null") else f"/applied/seed{int(seed)}"


def _seed_suffix(seed: Any) -> str:
    """``-seed<k>`` for every seed but 0: per-seed folders beside seed 0's (F's committed
    weights: ``weights/stereo_net/default`` for seed 0, ``default-seed1`` for seed 1)."""
    return "" if int(seed) == 0 else f"-seed{int(seed)}"


def register_configs() -> None:
    """Register the schema so ``conf/config.yaml`` can list it first in its defaults, and
    the resolvers its paths use (``${sim_dataset:${sim},${seed}}``: the simulated
    dataset's folder, one per distinct simulator config and seed)."""
    cs = ConfigStore.instance()
    cs.store(name="schema", node=Config)
    if not OmegaConf.has_resolver("sim_dataset"):
        OmegaConf.register_new_resolver("sim_dataset", _sim_dataset)
    if not OmegaConf.has_resolver("dataset_subdir"):
        OmegaConf.register_new_resolver("dataset_subdir", _dataset_subdir)
    if not OmegaConf.has_resolver("applied_subdir"):
        OmegaConf.register_new_resolver("applied_subdir", _applied_subdir)
    if not OmegaConf.has_resolver("seed_suffix"):
        OmegaConf.register_new_resolver("seed_suffix", _seed_suffix)
    if not OmegaConf.has_resolver("replicate_subdir"):
        OmegaConf.register_new_resolver("replicate_subdir", _replicate_subdir)
