"""Test helpers: compose conf/ like the app does, run the real console script."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from hydra import compose, initialize_config_dir
from omegaconf import DictConfig

import ipr_exp.config  # noqa: F401  (registers the schema)

REPO = Path(__file__).resolve().parents[1]
CONF = REPO / "conf"
os.environ.setdefault("MUJOCO_GL", "egl")


def compose_cfg(overrides: list[str] | None = None, hydra_cfg: bool = False) -> DictConfig:
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose("config", overrides=overrides or [], return_hydra_config=hydra_cfg)


def sim_data(root: Path, profile: str = "fast", seed: int = 0) -> Path:
    """The simulated dataset a run at ``profile`` and ``seed`` rendered under ``root``
    (``simdata/<profile>/seed<seed>-<config hash>``)."""
    (folder,) = (root / "simdata" / profile).glob(f"seed{seed}-*")
    return folder


def run_cli(args: list[str], cwd: Path, env: dict[str, str] | None = None,
            check: bool = True) -> subprocess.CompletedProcess[str]:
    """Run the real console script (through ``python -m``, same venv)."""
    full_env = {**os.environ, "MUJOCO_GL": "egl", "HYDRA_FULL_ERROR": "0", **(env or {})}
    full_env.pop("MLFLOW_TRACKING_URI", None)
    proc = subprocess.run([sys.executable, "-m", "ipr_exp", *args], cwd=cwd, env=full_env,
                          capture_output=True, text=True, timeout=900)
    if check and proc.returncode != 0:
        raise AssertionError(f"ipr-exp {' '.join(args)} failed:\n{proc.stdout}\n{proc.stderr}")
    return proc




def names_as_sequences(root: Path, patterns: list[str], split: str) -> list[str]:
    """A stand-in dataset loader (``dataset.loader._target_``) that says what it was given."""
    return [f"{split}:{root.name}/{p}" for p in patterns]


def run_slam(seq, settings=None, cost_fn=None, oracle=None):  # type: ignore[no-untyped-def]
    """The stereo SLAM over every frame of ``seq`` (``StereoSlam``, finished)."""
    from ipr_exp.perception.vslam import SlamSettings, StereoSlam

    slam = StereoSlam(settings or SlamSettings(), seq.calib, cost_fn, oracle)
    for i in range(len(seq)):
        fr = seq[i]
        slam.process(fr.index, fr.timestamp, fr.left, fr.right)
    slam.finish()
    return slam
