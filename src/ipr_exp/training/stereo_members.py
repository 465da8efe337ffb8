"""F's members for the learned-stereo experiment: trained, or the committed ones.

The N GA-Net-like nets (member 0 is F, all N the Ensemble) are trained from different
seeds on the training sessions, validating on held-out *training* sessions, resumably and
fingerprinted (architecture, schedule, trainer, seed, data). At ``profile=default`` the
committed members (``weights/stereo_net/default``, ``make stereo-weights``) are used when
they are exactly what this run would train (docs/STEREO_NET.md).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from torch import nn

from ipr_exp.atomic_io import atomic_write_text
from ipr_exp.components import component_kwargs
from ipr_exp.contracts.members import MEMBERS_FILE, member_seeds
from ipr_exp.data.errors import DataError
from ipr_exp.data.frame_stack import gt_disparity, subset_frames
from ipr_exp.data.sequence import Sequence
from ipr_exp.perception.stereo_weights import (
    export_members,
    load_members,
    member_files,
    read_provenance,
    why_not_usable,
)
from ipr_exp.pipeline import StageContext
from ipr_exp.report.stereo_figures import learning_curve_figure
from ipr_exp.tracking import git_info, lightning_logger
from ipr_exp.training.datasets import CropDataset, ordered_loader, seeded_loader
from ipr_exp.training.stereo_module import StereoNetModule
from ipr_exp.training.trainer import LAST, TrainerSettings, fingerprint, fit_resumable

log = logging.getLogger(__name__)


def split_for_validation(frames: dict, val_sessions: int) -> tuple[dict, dict | None]:
    """F's fit frames and its validation frames: the last ``val_sessions`` *training*
    sessions are held out (never a test session); None when too few sessions."""
    sessions = list(dict.fromkeys(n.rsplit("/", 1)[0] for n in frames["name"]))
    if val_sessions <= 0 or len(sessions) <= val_sessions:
        if val_sessions > 0:
            log.warning("stereo_uncertainty: %d training session(s), none left to hold out "
                        "for validating F; no learning curve", len(sessions))
        return frames, None
    held = set(sessions[-val_sessions:])
    in_val = np.array([n.rsplit("/", 1)[0] in held for n in frames["name"]])
    return subset_frames(frames, list(np.flatnonzero(~in_val))), \
        subset_frames(frames, list(np.flatnonzero(in_val)))


def _stereo_stamp(cfg: DictConfig, net_kwargs: dict, module_kwargs: dict, seed: int,
                  epochs: int, fit_disp: np.ndarray, fit_left: np.ndarray) -> str:
    """What makes a member's weights: architecture, schedule, seed and data (the fit adds
    the trainer's settings)."""
    sched = OmegaConf.to_container(cfg.schedule, resolve=True)
    stereo_sched = {k: v for k, v in sched.items() if k.startswith(("stereo_", "crop_"))}
    return fingerprint(net_kwargs, module_kwargs, stereo_sched, seed, epochs,
                       fit_disp, fit_left)


def training_data_id(fit: dict, seqs: list[Sequence]) -> str:
    """What F's fit frames are: for simulated sessions the generator's config hash and
    version per session and the frame names (stable across machines whose renderers
    differ in the last bit); for other data the frames' content."""
    meta = {f"{s.environment}/{s.name}": s.meta for s in seqs}
    used = sorted({n.rsplit("/", 1)[0] for n in fit["name"]})
    if all(meta.get(u, {}).get("config_hash") for u in used):
        return fingerprint([(u, meta[u]["config_hash"], meta[u].get("generator_version"))
                            for u in used], list(map(str, fit["name"])))
    return fingerprint(gt_disparity(fit), fit["left"])


def train_stereo_members(ctx: StageContext, cfg: DictConfig, frames: dict,
                         seqs: list[Sequence] | None = None) -> list[nn.Module]:
    """Train the N GA-Net-like nets (Ensemble members; member 0 is F) on the training
    sessions, validating on held-out training sessions each epoch, or take the committed
    members when they are what this run would train; a run that applies another run's
    trained parts (``paths.trained_dir``) takes that run's members as they are. ``cfg``:
    the part's config; ``cfg.stereo_members`` is how many."""
    if ctx.trained_dir is not None:
        return applied_members(ctx, cfg)
    sched = cfg.schedule
    members = int(cfg.stereo_members)
    net_kwargs = component_kwargs(cfg.perception)
    architecture = str(cfg.perception._target_)
    settings: TrainerSettings = instantiate(ctx.cfg.trainer)
    fit, val = split_for_validation(frames, int(sched.stereo_val_sessions))
    fit_disp = gt_disparity(fit)
    batch = int(sched.stereo_batch_size)
    steps = int(sched.stereo_steps_per_epoch)
    crop = sched.stereo_crop
    ds = CropDataset({"left": fit["left"], "right": fit["right"], "disparity": fit_disp},
                     (int(crop[0]), int(crop[1])), length=steps * batch if steps else None)
    val_loader = None
    if val is not None:
        val_loader = ordered_loader(CropDataset(
            {"left": val["left"], "right": val["right"], "disparity": gt_disparity(val)},
            None), 2)
    module_kwargs = {"lr": float(sched.stereo_lr),
                     "weight_decay": float(sched.stereo_weight_decay),
                     "augment": float(sched.stereo_augment)}
    epochs = int(sched.stereo_epochs)
    commit = git_info(Path(ctx.cfg.paths.root))[0]  # the code that trains, before it runs
    seeds = member_seeds(int(ctx.cfg.seed), members)
    data_hash = training_data_id(fit, seqs or [])
    weights = cfg.weights
    committed = _committed_members(ctx, weights.get("init"), net_kwargs, architecture,
                                   data_hash, seeds)
    if committed is not None:
        nets, curves, files, val_sessions = committed
        _learning_curve(ctx, curves, val_sessions if val is not None else None)
        _record_members(ctx, files)
        return nets
    nets, curves = [], {}
    for m, seed in enumerate(seeds):
        torch.manual_seed(seed)  # initialisation differs per member
        module = StereoNetModule(net_kwargs, architecture=architecture,
                                 log_prefix=f"stereo_net{m}", **module_kwargs)
        loader = seeded_loader(ds, batch, seed)  # and data order
        stamp = _stereo_stamp(cfg, net_kwargs, module_kwargs, seed, epochs, fit_disp,
                              fit["left"])
        fit_resumable(module, loader, settings, epochs, ctx.checkpoint_dir("stereo_net", m),
                      seed,
                      logger=lightning_logger(ctx.tracker), stamp=stamp,
                      val_loader=val_loader)
        curves[f"member{m}"] = list(module.val_history)
        nets.append(module.net.eval())
    if weights.get("export"):
        folder = weights_dir(ctx, weights["export"])
        export_members(folder, nets, seeds, list(curves.values()), {
            "architecture": architecture, "net_kwargs": net_kwargs, "data_hash": data_hash,
            "seed": int(ctx.cfg.seed),
            "git_commit": commit,
            "config": OmegaConf.to_container(cfg, resolve=True),
            "command": "make stereo-weights" + (f" SEED={int(ctx.cfg.seed)}"
                                                if int(ctx.cfg.seed) else ""),
            "fit_sessions": sorted({n.rsplit("/", 1)[0] for n in fit["name"]}),
            "val_sessions": _sessions(val) if val is not None else []})
        log.info("stereo_uncertainty: exported the %d members to %s", members, folder)
    _learning_curve(ctx, curves, _sessions(val) if val is not None else None)
    _record_members(ctx, [ctx.checkpoint_dir("stereo_net", m) / LAST
                          for m in range(members)])
    return nets


def applied_members(ctx: StageContext, cfg: DictConfig) -> list[nn.Module]:
    """The trained run's F and Ensemble members (the files its perceive stage recorded),
    loaded as they are: nothing is fitted, whatever data this run reads."""
    from ipr_exp.perception.stereo_net_loading import load_stereo_net

    record = ctx.require(ctx.trained_part_dir() / "perceive" / MEMBERS_FILE, "perceive")
    files = [Path(p) for p in json.loads(record.read_text())]
    want = int(cfg.stereo_members)
    if len(files) != want:
        raise DataError(f"stereo_uncertainty.stereo_members: {want}, but {record} lists "
                        f"{len(files)} trained members")
    nets = [load_stereo_net(f).eval() for f in files]
    log.info("stereo_uncertainty: F's %d members from the trained run (%s)", want, record)
    ctx.tracker.set_tag("stereo_weights", f"applied: {record}"[:500])
    _record_members(ctx, files)
    return nets


def _record_members(ctx: StageContext, files: list[Path]) -> None:
    """Which files hold the members perceive used (checkpoints or committed weights)."""
    out = ctx.part_work_dir() / "perceive"
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / MEMBERS_FILE, json.dumps([str(f) for f in files], indent=2))


#: the source checkout (editable install): where the committed weights live
_CHECKOUT = Path(__file__).resolve().parents[3]


def weights_dir(ctx: StageContext, folder: str, must_exist: bool = False) -> Path:
    """``folder`` as given if absolute; else under paths.root, or (for reading) under the
    source checkout, so a run from another project folder still finds committed weights."""
    path = Path(folder)
    if path.is_absolute():
        return path
    here = Path(ctx.cfg.paths.root) / path
    if must_exist and not here.exists() and (_CHECKOUT / path).exists():
        return _CHECKOUT / path
    return here


def _committed_members(ctx: StageContext, folder: str | None, net_kwargs: dict,
                       architecture: str, data_hash: str, seeds: list[int]
                       ) -> tuple[list[nn.Module], dict[str, list], list[Path], list[str]] | None:
    """The committed members when they are what this run would train, else None; with
    their learning curves and the sessions those were measured on (their provenance's)."""
    if not folder:
        return None
    path = weights_dir(ctx, folder, must_exist=True)
    if not path.exists():
        log.warning("stereo_uncertainty: committed stereo weights %s not found; training F "
                    "from scratch with the profile's schedule", path)
        ctx.tracker.set_tag("stereo_weights", f"trained from scratch ({path} not found)")
        return None
    prov = read_provenance(path)
    why = why_not_usable(prov, net_kwargs, data_hash, seeds, architecture)
    if why is not None:
        log.warning("stereo_uncertainty: not using the committed stereo weights in %s: %s; "
                    "training from scratch with the profile's schedule instead", path, why)
        ctx.tracker.set_tag("stereo_weights", f"trained from scratch ({why})"[:500])
        return None
    nets = load_members(path, prov)
    log.info("stereo_uncertainty: F's %d members from the committed weights in %s "
             "(trained by %s at commit %s)", len(nets), path, prov.get("command"),
             str(prov.get("git_commit"))[:10])
    ctx.tracker.set_tag("stereo_weights", f"committed: {folder}")
    curves = {f"member{k}": list(m.get("val_history", []))
              for k, m in enumerate(prov["members"])}
    return nets, curves, member_files(path, prov), [str(v) for v in prov.get("val_sessions", [])]


def _sessions(frames: dict) -> list[str]:
    """The sessions (environment/session) that a frame stack's frames come from."""
    return sorted({str(n).rsplit("/", 1)[0] for n in frames["name"]})


def _learning_curve(ctx: StageContext, curves: dict[str, list],
                    val_sessions: list[str] | None) -> None:
    """The curves and their figure, titled with the sessions the curves were measured on
    (a committed net's own validation sessions, not this run's)."""
    out = ctx.part_work_dir() / "perceive"
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "learning_curve.json", json.dumps(curves, indent=2))
    if val_sessions is not None and any(curves.values()):
        path = ctx.results_dir / "stereo_learning_curve.png"
        learning_curve_figure(curves, str(path), val_sessions)
        ctx.tracker.log_artifact(path, "figures")
