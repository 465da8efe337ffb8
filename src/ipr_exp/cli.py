"""The ``ipr-exp`` console script: a Hydra app on ``conf/config.yaml``."""

from __future__ import annotations

import fnmatch
import inspect
import logging
import os
import re
import sys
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
from ipr_exp.writer_lock import LockHeldError, writer_lock

log = logging.getLogger(__name__)
register_configs()

# Rendering runs on the CPU through Mesa's EGL unless the user picked otherwise.
os.environ.setdefault("MUJOCO_GL", "egl")
# numexpr (through pandas) logs a line on every start unless its thread cap is set
os.environ.setdefault("NUMEXPR_MAX_THREADS", str(os.cpu_count() or 1))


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


def builds_components(cfg: DictConfig) -> bool:
    """Whether a stage of this job builds a part's components (torch, Lightning): the
    shared stages (simulate, report) build none, so a job of only those imports neither."""
    from ipr_exp.pipeline import SHARED_STAGES

    return any(str(s) not in SHARED_STAGES for s in cfg.stages)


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
    from ipr_exp.config_ranges import range_errors as part_range_errors
    from ipr_exp.settings import PART_SETTINGS
    from ipr_exp.sim.config import SimConfig, range_errors

    problems = part_range_errors(merged.sim, "sim", SimConfig)
    problems += range_errors(OmegaConf.to_object(merged.sim))  # type: ignore[arg-type]
    # a part's components are checked against their targets' signatures, which imports
    # them (torch, OpenCV, GTSAM: seconds), so only when a stage of this job builds them
    # (an unimportable target or an unknown key of one: check_targets below names it)
    components = builds_components(merged)
    for part in merged.experiment.parts:
        problems += part_range_errors(merged[str(part)], str(part), PART_SETTINGS[str(part)],
                                      components)
    problems += part_range_errors(merged.trainer, "trainer", None, components)
    if int(merged.seed) < 0:
        problems.append(f"seed: {merged.seed} is negative; give 0 or more")
    problems += _trained_dir_errors(merged)
    problems += _split_errors(merged)
    if problems:
        raise ConfigError("; ".join(problems))
    # after the value checks: importing the targets (torch, Lightning) takes seconds, so
    # only when a stage builds them (simulate and report build no part's component; a
    # job that runs a part's stage imports them all here, before anything renders)
    if builds_components(merged):
        for part in merged.experiment.parts:
            check_targets(merged[str(part)], str(part))
        check_targets(merged.trainer, "trainer")
    check_targets(merged.dataset.loader, "dataset.loader")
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


def _trained_dir_errors(cfg: DictConfig) -> list[str]:
    """Evaluate without retraining: the trained run's folder must exist and hold every
    part this run applies, and nothing may be fitted (no ``train`` stage)."""
    trained = cfg.paths.trained_dir
    if not trained:
        return []
    folder = Path(str(trained))
    if "train" in [str(s) for s in cfg.stages]:
        return [f"paths.trained_dir: set to '{folder}', so this run applies trained parts "
                "and fits nothing; drop 'train' from stages (e.g. "
                "stages=[simulate,perceive,label,evaluate,report])"]
    if not folder.is_dir():
        return [f"paths.trained_dir: '{folder}' is not a folder (give the work dir of the "
                "run that trained, e.g. intermediate/default)"]
    missing = [str(p) for p in cfg.experiment.parts if not (folder / str(p)).is_dir()]
    if missing:
        return [f"paths.trained_dir: '{folder}' holds no trained {', '.join(missing)} "
                f"(no {'/, '.join(missing)}/ folder); train it there first"]
    return []


def _split_errors(cfg: DictConfig) -> list[str]:
    """Split patterns that no rendered session can match, and simulator settings the
    renderer would reject, found from the config alone: the simulate stage only checks the
    splits after rendering the whole dataset (``sim.sessions.city=0`` used to render
    before failing). Only for a generated dataset read by the simulator-format loader,
    whose session names the config decides."""
    from ipr_exp.sim.config import WEATHER_PRESETS
    from ipr_exp.sim.generator import session_jobs

    errors = [f"sim.weather: unknown preset '{w}'; expected one of {', '.join(WEATHER_PRESETS)}"
              for w in cfg.sim.weather if str(w) not in WEATHER_PRESETS]
    if not cfg.dataset.generate or (
            str(cfg.dataset.loader.get("_target_")) != "ipr_exp.data.session_scan.load_sim_split"):
        return errors
    try:
        names = [f"{env}/s{i:03d}" for env, i in session_jobs(cfg.sim)]
    except ValueError as err:  # an environment the simulator has no scene for
        return [*errors, f"sim.sessions: {err}"]
    root = Path(cfg.dataset.root)
    if root.is_dir():  # a dataset.root given by hand may hold sessions of its own
        from ipr_exp.data.session_scan import session_dirs

        names += session_dirs(root)
    counts = ", ".join(f"{env}={n}" for env, n in cfg.sim.sessions.items())
    for split in ("train", "id_test", "ood_test"):
        unmatched = [str(p) for p in cfg.dataset[split] if not fnmatch.filter(names, str(p))]
        if unmatched:
            errors.append(
                f"dataset.{split}: {', '.join(repr(p) for p in unmatched)} "
                f"match{'es' if len(unmatched) == 1 else ''} no session the simulator "
                f"renders (sim.sessions: {counts}); render more sessions or change the split")
    from ipr_exp.data.splits import shared_sessions

    return errors + shared_sessions(
        {split: [n for n in dict.fromkeys(names)
                 if any(fnmatch.fnmatchcase(n, str(p)) for p in cfg.dataset[split])]
         for split in ("train", "id_test", "ood_test")})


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
    from ipr_exp.tracking import parent_run_from_sweep

    return parent_run_from_sweep(hc.sweep.dir)


def run(cfg: DictConfig) -> dict[str, dict[str, str]]:
    """Validate, open the MLflow job run, run the stages."""
    from ipr_exp.pipeline import run_pipeline  # MLflow and the stages: after the checks
    from ipr_exp.tracking import Tracker

    cfg = validate(cfg)
    quiet_libraries(lightning=builds_components(cfg))  # Lightning: seconds, after the checks
    tracker = Tracker(cfg)
    with _folder_lock(cfg), tracker.job(parent_run_id=_parent_run_id()):
        return run_pipeline(cfg, tracker)


def _folder_lock(cfg: DictConfig) -> AbstractContextManager[None]:
    """The project folder's writer lock, except for simulator shards: they render disjoint
    sessions of one dataset and are meant to run side by side."""
    if int(cfg.sim.num_shards) > 1 and [str(s) for s in cfg.stages] == ["simulate"]:
        return nullcontext()
    name = str(cfg.profile.name)
    if cfg.replicates.enabled:  # a replicate job writes its seed's own folders
        name += f"-seed{int(cfg.seed)}"
    return writer_lock(Path(cfg.paths.root), name, wait=_in_multirun())


#: the project's conf/ tree (the package is installed editable from the project root)
CONF_DIR = str(Path(__file__).resolve().parents[2] / "conf")


def _user_errors() -> tuple[type[Exception], ...]:
    """Errors a user fixes by changing a file, key or value (not bugs). The checkpoint
    error only once its module is loaded: nothing else can have raised it, and loading it
    imports torch (seconds, after a config error at start-up)."""
    from ipr_exp.data.errors import DataError

    checkpoints = sys.modules.get("ipr_exp.contracts.checkpoints")
    errors: tuple[type[Exception], ...] = (ConfigError, DataError, LockHeldError)
    return errors if checkpoints is None else (*errors, checkpoints.CheckpointMismatchError)


def _in_multirun() -> bool:
    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


class _FileOnly(logging.Filter):
    """Library INFO lines that belong in the job's log file, not on the console."""

    def filter(self, record: logging.LogRecord) -> bool:
        return record.levelno >= logging.WARNING or not record.name.startswith("lightning")


class _DropTips(logging.Filter):
    """Lightning's advertising tips ("install litlogger") say nothing about the run."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.getMessage()).startswith("💡 Tip")


def quiet_libraries(lightning: bool = True) -> None:
    """Readable logs: Lightning's lines once (its own console handlers dropped, records go
    to Hydra's), without its tips or its deprecation warning, and evo's per-file "Trajectory
    saved" and PyOpenGL's start-up note at warning level. ``lightning=False``: a job that
    trains nothing, which need not import it."""
    if lightning:
        import lightning  # noqa: F401  (it adds its console handlers when first imported)
    for name in ("lightning.pytorch", "lightning.fabric", "lightning"):
        lg = logging.getLogger(name)
        for h in list(lg.handlers):
            lg.removeHandler(h)
        lg.propagate = True
    rank_zero = logging.getLogger("lightning.pytorch.utilities.rank_zero")
    if not any(isinstance(f, _DropTips) for f in rank_zero.filters):
        rank_zero.addFilter(_DropTips())
    # Lightning's per-fit banner ("GPU available", "Trainer.fit stopped", "Seed set"): the
    # job's log file keeps it, the console does not (several lines per fit)
    for h in logging.getLogger().handlers:
        if not isinstance(h, logging.FileHandler) and not any(
                isinstance(f, _FileOnly) for f in h.filters):
            h.addFilter(_FileOnly())
    # MLflow's schema set-up on a new store
    for name in ("mlflow.store.db.utils", "alembic.runtime.migration"):
        logging.getLogger(name).setLevel(logging.WARNING)
    logging.getLogger("evo").setLevel(logging.WARNING)
    logging.getLogger("OpenGL").setLevel(logging.WARNING)  # "No OpenGL_accelerate module"
    # Lightning's own use of a torch API that torch deprecated: nothing a user can act on
    warnings.filterwarnings("ignore", message=r".*isinstance\(treespec, LeafSpec\)")


@hydra.main(version_base="1.3", config_path=CONF_DIR, config_name="config")
def _app(cfg: DictConfig) -> None:
    """One job. A user error is one logged line and exit status 2 (the MLflow job is
    already marked FAILED); ``HYDRA_FULL_ERROR=1`` shows the traceback, and sweeps keep
    Hydra's own handling."""
    try:
        summary = run(cfg)
    except _user_errors() as err:
        if os.environ.get("HYDRA_FULL_ERROR") == "1" or _in_multirun():
            raise
        log.error("%s", err)
        raise SystemExit(2) from None
    for stage, parts in summary.items():
        log.info("%s: %s", stage, ", ".join(f"{p}={s}" for p, s in parts.items()))


def main() -> None:
    """The ``ipr-exp`` command: Hydra's command line, whose composition errors are, like
    every other user error, one line and exit status 2."""
    problem = composition_error()
    if problem is not None:
        print(f"ipr-exp: error: {problem}", file=sys.stderr)
        raise SystemExit(2)
    _app()


def composition_error() -> str | None:
    """Why the command line's config does not compose, in one line, or None.

    Hydra composes inside its ``run_and_report``, which prints a composition error over
    7-12 lines and exits 1 before any of our code runs, with no hook to change that. So
    the config is composed here first, from the same search path, config name and
    overrides (a sweep's first value in multirun: its other values are only composed by
    Hydra's sweeper), and Hydra then starts as if this were not here. This costs one
    composition (~0.3 s; Hydra itself composes twice) and logs nothing. Skipped where
    Hydra runs no job (``--help``, ``--info``, ``--cfg``, shell completion, rerun), for
    ``--config-path`` (Hydra resolves it relative to this module) and with
    ``HYDRA_FULL_ERROR=1``, so Hydra's own report and traceback show.
    """
    from hydra._internal.hydra import Hydra
    from hydra._internal.utils import create_config_search_path, get_args_parser
    from hydra.core.config_search_path import SearchPathQuery
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.core.override_parser.types import Override
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    arg_parser = get_args_parser()  # what @hydra.main parses sys.argv with
    arg_parser.print_usage = lambda file=None: None  # type: ignore[method-assign]
    args = arg_parser.parse_args()  # a bad flag: "ipr-exp: error: ...", exit 2, no usage
    if (os.environ.get("HYDRA_FULL_ERROR") == "1" or args.help or args.hydra_help
            or args.cfg or args.info is not None or args.shell_completion
            or args.experimental_rerun is not None or args.config_path is not None):
        return None
    parser = OverridesParser.create()
    parsed: list[Override] = []
    for text in args.overrides:
        try:
            parsed.append(parser.parse_override(text))
        except HydraException as err:
            return f"cannot parse override '{text}': {_first_line(err)}"
    multirun = args.multirun or any(
        o.key_or_group == "hydra.mode" and str(o.value()) == "MULTIRUN" for o in parsed)
    try:
        with warnings.catch_warnings():  # Hydra gives them when it composes
            warnings.simplefilter("ignore")
            search_path = create_config_search_path(CONF_DIR)
            if args.config_dir is not None:  # as Hydra's _run_hydra adds it
                config_dir = os.path.abspath(args.config_dir)
                if not os.path.isdir(config_dir):
                    return f"--config-dir: '{config_dir}' is not a folder"
                search_path.prepend(provider="command-line", path=f"file://{config_dir}",
                                    anchor=SearchPathQuery(provider="schema"))
            hydra_app = Hydra.create_main_hydra2(task_name="cli", config_search_path=search_path)
            overrides: list[str] = []
            for o in parsed:
                if multirun and o.is_sweep_override() and not o.is_hydra_override():
                    if not o.is_discrete_sweep():
                        continue  # interval(): a sweeper plugin's to sample
                    o.config_loader = hydra_app.config_loader  # glob() lists a group
                    first = next(iter(o.sweep_string_iterator()), None)
                    if first is None:
                        continue
                    overrides.append(f"{o.get_key_element()}={first}")
                else:
                    overrides.append(o.input_line)
            hydra_app.compose_config(
                config_name=args.config_name or "config", overrides=overrides,
                run_mode=RunMode.MULTIRUN if multirun else RunMode.RUN, from_shell=True)
    except (HydraException, OmegaConfBaseException) as err:
        return _one_line(err)
    finally:
        GlobalHydra.instance().clear()
    return None


def _first_line(err: BaseException) -> str:
    return next((ln.strip() for ln in str(err).splitlines() if ln.strip()), type(err).__name__)


def _one_line(err: BaseException) -> str:
    """Hydra's message in one line: its first line, the options of an unknown group
    choice, the numbered fixes of an ambiguous value, the first line of OmegaConf's cause
    (which names the key and the type)."""
    from hydra.errors import MissingConfigException
    from omegaconf.errors import OmegaConfBaseException

    line = _first_line(err)
    if isinstance(err, MissingConfigException) and err.options:
        line += f" (options: {', '.join(err.options)})"
    fixes = [ln.strip() for ln in str(err).splitlines()[1:] if re.match(r"\s*\d+\. ", ln)]
    if fixes:
        line += f" ({'; '.join(fixes)})"
    if isinstance(err.__cause__, OmegaConfBaseException):
        line = f"{line.rstrip('.')}: {_first_line(err.__cause__)}"
    return line
