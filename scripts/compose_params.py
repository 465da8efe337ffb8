"""Write params.yaml, the DVC view of conf/ (what `dvc exp run` would compose)."""

from __future__ import annotations

import sys
from pathlib import Path

import yaml
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

import ipr_exp.config  # noqa: F401  (registers the schema)

ROOT = Path(__file__).resolve().parents[1]

if __name__ == "__main__":
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=sys.argv[1:])
    data = OmegaConf.to_container(cfg, enum_to_str=True)
    (ROOT / "params.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
