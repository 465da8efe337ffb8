"""DVC: repro from nothing, skip what is up to date, push / pull through the local remote."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from helpers import REPO, compose_cfg, sim_data
from omegaconf import OmegaConf

pytestmark = pytest.mark.slow
DVC = str(Path(sys.executable).parent / "dvc")
#: a smaller learned stereo net and schedule than profile=fast's: what is tested here is
#: DVC's wiring of the stages, and the net's own numbers are the stereo tests' business
TINY = ["stereo_uncertainty.perception.max_disp=16", "stereo_uncertainty.perception.channels=4",
        "stereo_uncertainty.perception.cost_channels=2",
        "stereo_uncertainty.schedule.train_frames_per_session=3",
        "stereo_uncertainty.schedule.eval_frames_per_session=2",
        # one method: each adds a training, a calibration and ~15 s of compute-cost runs
        "stereo_uncertainty.methods=[ipr]"]


def _sh(args: list[str], cwd: Path) -> str:
    env = {**os.environ, "MUJOCO_GL": "egl"}
    env.pop("MLFLOW_TRACKING_URI", None)
    proc = subprocess.run(args, cwd=cwd, capture_output=True, text=True, env=env, timeout=900)
    assert proc.returncode == 0, f"{' '.join(args)} failed:\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout + proc.stderr


@pytest.fixture(scope="module")
def project(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of the project (its git files) with params.yaml composed at profile=fast."""
    root = tmp_path_factory.mktemp("dvc_project")
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=REPO,
                           capture_output=True, text=True, check=True).stdout.split()
    for rel in files:
        if (REPO / rel).is_file():
            (root / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / rel, root / rel)
    (root / ".venv").symlink_to(Path(sys.executable).parents[1])
    params = OmegaConf.to_container(compose_cfg(["profile=fast", "experiment=paper", *TINY]),
                                    enum_to_str=True)
    (root / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    _sh(["git", "init", "-q"], root)
    _sh(["git", "add", "-A"], root)
    _sh(["git", "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "copy"], root)
    return root


def test_repro_builds_then_skips(project: Path) -> None:
    _sh([DVC, "repro"], project)
    results = project / "results" / "fast"
    assert (results / "REPORT.md").exists()
    assert (results / "dataset_metrics.json").exists()
    for part in ("ivoa", "stereo_uncertainty", "ivslam"):
        assert (results / f"{part}_metrics.json").exists()
    assert (results / "slam_aggregate.csv").exists()
    assert len(list(sim_data(project).rglob("image_2/*.png"))) == 4 * 12
    again = _sh([DVC, "repro"], project)
    assert "didn't change, skipping" in again
    assert "Running stage" not in again
    status = _sh([DVC, "status", "dvc.yaml"], project)
    assert "up to date" in status


def test_editing_a_loader_makes_the_stages_that_use_it_stale(project: Path) -> None:
    """Issue 13 item 5: a loader edit used to leave cached results 'up to date'."""
    loader = project / "src" / "ipr_exp" / "data" / "sim_format.py"
    original = loader.read_text()
    try:
        loader.write_text(original + "\n# an edit\n")
        out = _sh([DVC, "status", "dvc.yaml"], project)
        for stage in ("simulate:", "ivoa:", "stereo_uncertainty:", "ivslam:"):
            assert stage in out, out
        assert "changed deps" in out and "src/ipr_exp" in out
    finally:
        loader.write_text(original)
    assert "up to date" in _sh([DVC, "status", "dvc.yaml"], project)


def test_push_and_pull_through_the_local_remote(project: Path) -> None:
    _sh([DVC, "push", "dvc.yaml"], project)
    assert any((project / "dvcstore").rglob("*"))
    data = sim_data(project)
    shutil.rmtree(project / "simdata" / "fast")
    shutil.rmtree(project / ".dvc" / "cache")
    _sh([DVC, "pull", "dvc.yaml"], project)
    assert len(list(data.rglob("image_2/*.png"))) == 4 * 12


def test_changed_param_reruns_only_what_depends_on_it(project: Path) -> None:
    params = yaml.safe_load((project / "params.yaml").read_text())
    params["stages"] = ["report", "simulate"]  # not a dependency of any stage
    (project / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    out = _sh([DVC, "status", "dvc.yaml"], project)
    assert "up to date" in out
    params["sim"]["hard_cases"]["glare"] = False
    (project / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    out = _sh([DVC, "status", "dvc.yaml"], project)
    assert "simulate:" in out and "modified:" in out and "sim" in out
    assert "report:" not in out  # report depends on simulate's outputs, not on sim params


def test_exp_run_composes_conf_with_overrides(project: Path) -> None:
    """`dvc exp run -S` re-composes conf/ (Hydra) into params.yaml before running (only
    the simulate stage: the whole chain is what test_repro_builds_then_skips runs)."""
    _sh([DVC, "exp", "run", "-S", "profile=fast", "-S", "sim.frames_per_session=6",
         "simulate"], project)
    params = yaml.safe_load((project / "params.yaml").read_text())
    assert params["sim"]["frames_per_session"] == 6
    assert params["profile"]["name"] == "fast"
    metrics = (project / "results" / "fast" / "dataset_metrics.json").read_text()
    assert '"train_frames": 12.0' in metrics


def test_data_dvc_is_pulled_on_a_fresh_clone_after_make_data(project: Path,
                                                             tmp_path: Path) -> None:
    """data.dvc names bytes that `make data` writes on any machine and pushes; a second
    clone pointed at that remote gets them with `dvc pull` (issue 26, item 8)."""
    before = (project / "data.dvc").read_text()
    _sh(["make", "-s", "-o", "setup", "data"], project)
    assert (project / "data.dvc").read_text() == before  # the committed hash is reproduced
    assert (project / "dvcstore").is_dir()
    clone = tmp_path / "clone"
    _sh(["git", "clone", "-q", str(project), str(clone)], tmp_path)
    if not (clone / ".venv").exists():
        (clone / ".venv").symlink_to(Path(sys.executable).parents[1])
    assert not (clone / "data").exists()
    _sh([DVC, "remote", "modify", "--local", "local", "url", str(project / "dvcstore")], clone)
    _sh([DVC, "pull", "-q", "data.dvc"], clone)
    ours = sorted(p.relative_to(clone / "data") for p in (clone / "data").rglob("*")
                  if p.is_file())
    theirs = sorted(p.relative_to(project / "data") for p in (project / "data").rglob("*")
                    if p.is_file())
    assert ours == theirs and len(ours) > 100
    assert all((clone / "data" / p).read_bytes() == (project / "data" / p).read_bytes()
               for p in ours)
