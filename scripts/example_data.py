"""Write ``data/``: a small example of your own data in the layout ``dataset=custom`` reads
(docs/FORMAT.md: ``train/*``, ``test/*``, ``ood/*`` session folders), tracked by data.dvc.

The sessions are procedural stereo street scenes (numpy and PNG encoding only, no
renderer), so the bytes, and with them data.dvc's hash, are the same on every machine:
``make data`` writes them and pushes them to the DVC remote, and ``dvc pull`` on a clone
restores them. Replace them with your robot's sessions and ``dvc add data && dvc push``.

    .venv/bin/python scripts/example_data.py [folder]
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from ipr_exp.data.street_scene import write_street_session

#: (split folder, session, seed): two training sessions, one test, one out of distribution
SESSIONS = [("train", "s000", 11), ("train", "s001", 12), ("test", "s000", 13),
            ("ood", "s000", 14)]
FRAMES, WIDTH, HEIGHT = 12, 160, 120


def write_example(root: Path) -> list[Path]:
    """The example sessions under ``root`` (replacing what was there)."""
    shutil.rmtree(root, ignore_errors=True)
    return [write_street_session(root / split / name, FRAMES, WIDTH, HEIGHT, seed=seed,
                                 environment=split)
            for split, name, seed in SESSIONS]


if __name__ == "__main__":
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "data")
    for path in write_example(out):
        print(path)
