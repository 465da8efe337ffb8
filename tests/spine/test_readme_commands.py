"""Every ``ipr-exp`` command in README.md, so the README cannot rot (issue 13).

Each command is composed with Hydra exactly as written (the profile moved to ``fast``);
the ones that can run on the embedded data are then run for real at ``profile=fast`` in
one project folder, sweeps included. Their stages are cut to ``simulate`` and ``report``
unless the command names its own: what rots in a README is a key, an option or a folder
rule (the seed sweep used to stop at its second job), and the full chain of every
experiment at ``profile=fast`` is run by the end-to-end tests already.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
from helpers import REPO, compose_cfg, run_cli

pytestmark = pytest.mark.slow

#: commands that need a cluster or data that is not embedded: composed, not run
NOT_EMBEDDED = ("/path/to/", "hydra/launcher=slurm")


def readme_commands(text: str) -> list[list[str]]:
    """The argument lists of the ``ipr-exp`` lines in the README's bash blocks."""
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.split("  #")[0].strip()
            if line.startswith(".venv/bin/ipr-exp"):
                commands.append(shlex.split(line)[1:])
    return commands


def at_fast(args: list[str]) -> list[str]:
    return [a for a in args if not a.startswith("profile=")] + ["profile=fast"]


#: sessions of 3 frames instead of the profile's 12 (the SLAM test bed's too): a README
#: command rots in its keys, options and folder rules, which 3 frames exercise as well as
#: 12 (4x less rendering)
SHORT = ["sim.frames_per_session=3", "ivslam.testbed.frames_per_session=3"]


COMMANDS = readme_commands((REPO / "README.md").read_text())


def test_the_readme_has_commands_and_a_seed_sweep() -> None:
    assert len(COMMANDS) >= 8
    assert any(c[:2] == ["-m", "seed=0,1,2"] for c in COMMANDS)


@pytest.mark.parametrize("args", COMMANDS, ids=[" ".join(c) for c in COMMANDS])
def test_every_readme_command_composes(args: list[str]) -> None:
    overrides = [a for a in at_fast(args) if a != "-m"]
    if "-m" in args:  # a sweep: compose its first job
        overrides = [re.sub(r"^([\w.]+)=([^,\[]+),.*$", r"\1=\2", a) for a in overrides]
    cfg = compose_cfg(overrides, hydra_cfg=True)
    assert cfg.profile.name == "fast"


def test_every_runnable_readme_command_runs_at_fast_profile(tmp_path: Path) -> None:
    runnable = [c for c in COMMANDS if not any(m in " ".join(c) for m in NOT_EMBEDDED)]
    assert any("-m" in c for c in runnable), "no sweep left to run"
    for args in runnable:
        cmd = at_fast(args)
        if not any(a.startswith("stages=") for a in cmd):
            cmd.append("stages=[simulate,report]")
        run_cli([*cmd, *SHORT, f"paths.root={tmp_path}"], cwd=tmp_path)
    # the seed sweep rendered one dataset per seed, side by side, each complete
    folders = sorted(p.name for p in (tmp_path / "simdata" / "fast").glob("seed*"))
    assert {f.split("-")[0] for f in folders} >= {"seed0", "seed1", "seed2"}
    assert (tmp_path / "results" / "fast" / "REPORT.md").exists()
