"""The ``ipr-exp`` console script: a Hydra app on ``conf/config.yaml``."""

from __future__ import annotations

import inspect
import logging
import os
import warnings
from contextlib import AbstractContextManager, nullcontext
from pathlib import Path
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from hydra.utils import _locate
from omegaconf import DictConfig, ListConfig, OmegaConf

from ipr_exp.config import Config, register_configs
from ipr_exp.pipeline import run_pipeline
from ipr_exp.tracking import Tracker, parent_run_from_sweep
from ipr_exp.writer_lock import LockHeldError, writer_lock

log = logging.getLogger(__name__)
register_configs()

# Rendering runs on the CPU through Mesa's EGL unless the user picked otherwise.
os.environ.setdefault("MUJOCO_GL", "egl")


class ConfigError(ValueError):
    """A config value that the schema cannot catch (paths, empty lists)."""


def check_targets(node: Any, where: str) -> None:
    """Check every ``_target_`` under ``node`` exists and accepts the keys given to it.

    ``instantiate`` would find a misspelt key too, but only when the stage runs; this
    finds it at start-up, before anything is rendered or trained.
    """
    if isinstance(node, DictConfig):
        if "_target_" in node:
            try:
                target = _locate(str(node._target_))
            except ImportError as err:
                raise ConfigError(
                    f"{where}._target_: cannot import '{node._target_}': {err}") from err
            keys = {k: None for k in node if not str(k).startswith("_")}
            try:
                inspect.signature(target).bind_partial(**keys)
            except TypeError as err:
                raise ConfigError(f"{where}: {err} (target {node._target_})") from None
            except ValueError:  # builtins without a signature
                pass
        for key in node:
            if not str(key).startswith("_"):
                check_targets(node[key], f"{where}.{key}")
    elif isinstance(node, ListConfig):
        for i, item in enumerate(node):
            check_targets(item, f"{where}[{i}]")


def validate(cfg: DictConfig) -> DictConfig:
    """Re-check ``cfg`` against the schema and the checks a schema cannot express.

    Configs composed by Hydra from ``conf/`` are already typed; this also covers a
    ``params.yaml`` composed by DVC and loaded with ``--config-name params``.
    """
    merged = OmegaConf.merge(OmegaConf.structured(Config), cfg)
    if not merged.stages:
        raise ConfigError("stages: empty list; give at least one of the pipeline's stages")
    if not merged.experiment.parts:
        raise ConfigError("experiment.parts: empty list; name at least one part")
    for part in merged.experiment.parts:
        check_targets(merged[str(part)], str(part))
    check_targets(merged.trainer, "trainer")
    check_targets(merged.dataset.loader, "dataset.loader")
    from ipr_exp.config_ranges import range_errors as part_range_errors
    from ipr_exp.sim.config import range_errors

    problems = range_errors(OmegaConf.to_object(merged.sim))  # type: ignore[arg-type]
    for part in [*merged.experiment.parts, "trainer"]:
        problems += part_range_errors(merged[str(part)], str(part))
    if int(merged.seed) < 0:
        problems.append(f"seed: {merged.seed} is negative; give 0 or more")
    if problems:
        raise ConfigError("; ".join(problems))
    root = Path(merged.dataset.root)
    if not merged.dataset.generate and not root.is_dir():
        raise ConfigError(
            f"dataset.root: '{root}' is not a folder (dataset '{merged.dataset.name}' is read, "
            "not generated: point dataset.root at your data)"
        )
    keys = ["paths.results_dir", "paths.work_dir"] + (
        ["paths.sim_dir"] if merged.dataset.generate else [])
    for key in keys:
        _check_writable(key, Path(OmegaConf.select(merged, key)))
    return merged


def _check_writable(key: str, folder: Path) -> None:
    """Fail at start-up, not after hours of rendering, when an output folder can't be
    created or written (checked on the nearest existing ancestor; nothing is created)."""
    probe = folder.absolute()
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        raise ConfigError(f"{key}: '{folder}' can't be created: '{probe}' is a file, not a "
                          "folder; point it elsewhere")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ConfigError(f"{key}: '{folder}' is not writable (no write permission on "
                          f"'{probe}'); point it at a folder you can write")


def _parent_run_id() -> str | None:
    if not HydraConfig.initialized():
        return None
    hc = HydraConfig.get()
    if hc.mode != RunMode.MULTIRUN:
        return None
    return parent_run_from_sweep(hc.sweep.dir)


def run(cfg: DictConfig) -> dict[str, dict[str, str]]:
    """Validate, open the MLflow job run, run the stages."""
    cfg = validate(cfg)
    tracker = Tracker(cfg)
    with _folder_lock(cfg), tracker.job(parent_run_id=_parent_run_id()):
        return run_pipeline(cfg, tracker)


def _folder_lock(cfg: DictConfig) -> AbstractContextManager[None]:
    """The project folder's writer lock, except for simulator shards: they render disjoint
    sessions of one dataset and are meant to run side by side."""
    if int(cfg.sim.num_shards) > 1 and [str(s) for s in cfg.stages] == ["simulate"]:
        return nullcontext()
    return writer_lock(Path(cfg.paths.root), str(cfg.profile.name), wait=_in_multirun())


#: the project's conf/ tree (the package is installed editable from the project root)
CONF_DIR = str(Path(__file__).resolve().parents[2] / "conf")


def _user_errors() -> tuple[type[Exception], ...]:
    """Errors a user fixes by changing a file, key or value (not bugs)."""
    from ipr_exp.data.errors import DataError
    from ipr_exp.training.checkpoints import CheckpointMismatchError

    return ConfigError, DataError, CheckpointMismatchError, LockHeldError


def _in_multirun() -> bool:
    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


class _DropTips(logging.Filter):
    """Lightning's advertising tips ("install litlogger") say nothing about the run."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.getMessage()).startswith("💡 Tip")


def quiet_libraries() -> None:
    """Readable logs: Lightning's lines once (its own console handlers dropped, records go
    to Hydra's), without its tips or its deprecation warning, and evo's per-file "Trajectory
    saved" and PyOpenGL's start-up note at warning level."""
    import lightning  # noqa: F401  (it adds its console handlers when first imported)

    for name in ("lightning.pytorch", "lightning.fabric", "lightning"):
        lg = logging.getLogger(name)
        for h in list(lg.handlers):
            lg.removeHandler(h)
        lg.propagate = True
    rank_zero = logging.getLogger("lightning.pytorch.utilities.rank_zero")
    if not any(isinstance(f, _DropTips) for f in rank_zero.filters):
        rank_zero.addFilter(_DropTips())
    logging.getLogger("evo").setLevel(logging.WARNING)
    logging.getLogger("OpenGL").setLevel(logging.WARNING)  # "No OpenGL_accelerate module"
    # Lightning's own use of a torch API that torch deprecated: nothing a user can act on
    warnings.filterwarnings("ignore", message=r".*isinstance\(treespec, LeafSpec\)")


@hydra.main(version_base="1.3", config_path=CONF_DIR, config_name="config")
def main(cfg: DictConfig) -> None:
    """The ``ipr-exp`` command. A user error is one logged line and exit status 2 (the
    MLflow job is already marked FAILED); ``HYDRA_FULL_ERROR=1`` shows the traceback, and
    sweeps keep Hydra's own handling."""
    quiet_libraries()
    try:
        summary = run(cfg)
    except _user_errors() as err:
        if os.environ.get("HYDRA_FULL_ERROR") == "1" or _in_multirun():
            raise
        log.error("%s", err)
        raise SystemExit(2) from None
    for stage, parts in summary.items():
        log.info("%s: %s", stage, ", ".join(f"{p}={s}" for p, s in parts.items()))
