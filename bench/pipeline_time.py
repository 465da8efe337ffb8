"""Wall-clock of a whole pipeline run, per stage, from a fresh project root.

Usage: python bench/pipeline_time.py [overrides...]   (default: experiment=paper profile=fast)
Prints a table of seconds per stage and part, read from pipeline_status.json.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main(overrides: list[str]) -> None:
    overrides = overrides or ["experiment=paper", "profile=fast"]
    profile = next((o.split("=", 1)[1] for o in overrides if o.startswith("profile=")),
                   "default")
    with tempfile.TemporaryDirectory() as root:
        env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
        env.pop("MLFLOW_TRACKING_URI", None)
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "ipr_exp", *overrides, f"paths.root={root}"],
                       check=True, env=env)
        total = time.perf_counter() - start
        status = json.loads((Path(root) / "results" / profile / "pipeline_status.json")
                            .read_text())
    print(f"\n{' '.join(overrides)}: {total:.1f} s wall-clock in all")
    print(f"{'stage':<10} {'part':<20} {'state':<16} {'seconds':>8}")
    for stage, parts in status.items():
        for part, info in parts.items():
            print(f"{stage:<10} {part:<20} {info['state']:<16} {info['seconds']:>8.1f}")


if __name__ == "__main__":
    main(sys.argv[1:])
