"""Composition of every experiment and profile, and config errors that name the key."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml
from helpers import REPO, compose_cfg, run_cli
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

from ipr_exp.cli import ConfigError, validate

EXPERIMENTS = {
    "ivoa": ["ivoa"],
    "stereo_uncertainty": ["stereo_uncertainty"],
    "ivslam": ["ivslam"],
    "paper": ["ivoa", "stereo_uncertainty", "ivslam"],
}
PROFILES = {"fast": (160, 120), "default": (320, 240), "paper": (640, 480)}


@pytest.mark.parametrize("experiment", sorted(EXPERIMENTS))
@pytest.mark.parametrize("profile", sorted(PROFILES))
def test_every_experiment_and_profile_composes(experiment: str, profile: str) -> None:
    cfg = validate(compose_cfg([f"experiment={experiment}", f"profile={profile}"]))
    assert [str(p.value) for p in cfg.experiment.parts] == EXPERIMENTS[experiment]
    assert cfg.profile.name == profile
    assert (cfg.sim.width, cfg.sim.height) == PROFILES[profile]
    assert re.search(f"simdata/{profile}/seed0-[0-9a-f]{{8}}$", cfg.dataset.root)
    assert cfg.paths.results_dir.endswith(f"results/{profile}")


def test_default_job_is_every_experiment_at_default_profile() -> None:
    cfg = compose_cfg()
    assert cfg.experiment.name == "paper" and cfg.profile.name == "default"
    assert [str(s.value) for s in cfg.stages] == [
        "simulate", "perceive", "label", "train", "evaluate", "report"]


def test_misspelt_key_names_it() -> None:
    with pytest.raises(ConfigCompositionException) as info:
        compose_cfg(["sim.widht=64"])
    chain = f"{info.value} {info.value.__cause__}"
    assert "widht" in chain


def test_unknown_stage_names_it() -> None:
    with pytest.raises(ConfigCompositionException) as info:
        compose_cfg(["stages=[simulate,trian]"])
    assert "trian" in f"{info.value} {info.value.__cause__}"


def test_unknown_experiment_lists_the_options() -> None:
    with pytest.raises(ConfigCompositionException) as info:
        compose_cfg(["experiment=ivsalm"])
    assert "ivsalm" in str(info.value) and "ivslam" in str(info.value)


def test_wrong_type_names_the_key() -> None:
    with pytest.raises(ConfigCompositionException) as info:
        compose_cfg(["sim.width=wide"])
    assert "width" in f"{info.value} {info.value.__cause__}"


def test_missing_dataset_root_names_the_key(tmp_path) -> None:
    cfg = compose_cfg(["dataset=custom", f"dataset.root={tmp_path / 'nope'}"])
    with pytest.raises(ConfigError, match="dataset.root"):
        validate(cfg)


def test_empty_stage_list_is_rejected() -> None:
    with pytest.raises(ConfigError, match="stages"):
        validate(compose_cfg(["stages=[]"]))


def test_stage_subset() -> None:
    cfg = compose_cfg(["stages=[report,simulate]"])
    assert {str(s.value) for s in cfg.stages} == {"simulate", "report"}


@pytest.mark.parametrize("launcher,target", [
    ("joblib", "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher"),
    ("submitit_slurm", "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"),
    ("slurm", "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"),
    ("local", "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher"),
])
def test_launchers_compose(launcher: str, target: str) -> None:
    cfg = compose_cfg([f"hydra/launcher={launcher}"], hydra_cfg=True)
    assert cfg.hydra.launcher._target_ == target
    assert "mlflow_sweep" in cfg.hydra.callbacks


def test_params_yaml_matches_conf() -> None:
    """DVC reads params.yaml; it must be what conf/ composes to (regenerate: make params)."""
    on_disk = yaml.safe_load((REPO / "params.yaml").read_text())
    composed = OmegaConf.to_container(compose_cfg(), enum_to_str=True)
    assert on_disk == composed


def test_cluster_launcher_asks_for_a_gpu_and_egl() -> None:
    launcher = compose_cfg(["hydra/launcher=slurm"], hydra_cfg=True).hydra.launcher
    assert launcher.gpus_per_node == 1
    assert "export MUJOCO_GL=egl" in launcher.setup


@pytest.mark.parametrize("dataset,fmt", [("kitti", "kitti"), ("euroc", "euroc"),
                                         ("middlebury", "middlebury"), ("eth3d", "eth3d"),
                                         ("kitti_stereo", "kitti_stereo"), ("custom", "sim")])
def test_real_dataset_presets_compose_and_need_a_root(tmp_path, dataset: str, fmt: str) -> None:
    cfg = validate(compose_cfg([f"dataset={dataset}", f"dataset.root={tmp_path}",
                                "profile=fast"]))
    assert cfg.dataset.format == fmt and not cfg.dataset.generate
    assert cfg.dataset.root == str(tmp_path)


def test_out_of_range_values_name_the_key_at_start_up() -> None:
    with pytest.raises(ConfigError, match=r"sim\.frames_per_session: -5 is out of range"):
        validate(compose_cfg(["sim.frames_per_session=-5"]))
    with pytest.raises(ConfigError, match=r"sim\.frames_per_session: 0"):
        validate(compose_cfg(["sim.frames_per_session=0"]))
    with pytest.raises(ConfigError, match=r"sim\.min_speed_mps: 5.0 exceeds sim\.max_speed_mps"):
        validate(compose_cfg(["sim.min_speed_mps=5", "sim.max_speed_mps=2"]))
    with pytest.raises(ConfigError, match=r"sim\.supervisory\.dropout_dark: 1.5 is out of range"):
        validate(compose_cfg(["sim.supervisory.dropout_dark=1.5"]))
    with pytest.raises(ConfigError, match=r"sim\.shard: 2 must be below sim\.num_shards"):
        validate(compose_cfg(["sim.shard=2", "sim.num_shards=2"]))
    with pytest.raises(ConfigError, match=r"sim\.sessions\.city: -1"):
        validate(compose_cfg(["sim.sessions.city=-1"]))
    validate(compose_cfg(["profile=fast"]))  # the shipped profiles pass


@pytest.mark.parametrize("override,needle", [
    ("ivoa.introspection.epochs=0", r"ivoa\.introspection\.epochs: 0 is out of range"),
    ("ivoa.labeler.min_valid_frac=1.5", r"ivoa\.labeler\.min_valid_frac: 1.5 .*\[0, 1\]"),
    ("stereo_uncertainty.schedule.stereo_lr=-0.1", r"schedule\.stereo_lr: -0.1"),
    ("ivoa.perception.num_disparities=20", r"num_disparities: 20 must be a multiple of 16"),
    ("ivoa.perception.block_size=4", r"ivoa\.perception\.block_size: 4 must be odd"),
    ("ivslam.perception.n_features=nan", r"n_features: nan is not a finite number"),
    ("ivslam.labeler.min_back=40", r"ivslam\.labeler\.min_back: 40 exceeds"),
    ("stereo_uncertainty.stereo_members=2.5", r"stereo_members: 2.5 must be a whole"),
    ("ivoa.obstacles.max_range_m=-3", r"ivoa\.obstacles\.max_range_m: -3"),
    ("ivslam.labeler.gp.length_scale_px=0", r"ivslam\.labeler\.gp\.length_scale_px: 0 is out"),
    ("ivslam.testbed.sessions.city=-2", r"ivslam\.testbed\.sessions\.city: -2 is out of range"),
    ("ivslam.testbed.enabled=maybe", r"ivslam\.testbed\.enabled: 'maybe' is not true or false"),
    ("+ivslam.repeats.cuont=3", r"ivslam\.repeats\.cuont: not a setting of ivslam\.repeats"),
    ("ivoa.clustering.k_min=9", r"ivoa\.clustering\.k_min: 9 exceeds ivoa\.clustering\.k_max"),
    ("stereo_uncertainty.conformal.levels=[0.5,1.0]", r"conformal\.levels: 1.0 is out of range"),
    ("ivslam.perception.local_ba_iterations=[0,3]", r"local_ba_iterations: 0 is out of range"),
    ("seed=-1", r"seed: -1 is negative"),
])
def test_out_of_range_part_settings_name_the_key_at_start_up(override: str,
                                                             needle: str) -> None:
    """Every setting of the parts is checked at start-up against its typed schema: the
    component's signature or the part's settings dataclass (``ipr_exp.settings``)."""
    with pytest.raises(ConfigError, match=needle):
        validate(compose_cfg(["profile=fast", override]))


@pytest.mark.parametrize("overrides", [["sim=kitti_like"], ["experiment=stereo_accuracy"],
                                       ["experiment=ivslam", "profile=paper"]])
def test_shipped_configs_pass_the_range_checks(overrides: list[str]) -> None:
    validate(compose_cfg(overrides))


def test_an_output_folder_that_cannot_be_created_fails_at_start_up(tmp_path) -> None:
    blocker = tmp_path / "results.txt"
    blocker.write_text("a file where a folder should be")
    with pytest.raises(ConfigError, match="paths.results_dir: .* is a file"):
        validate(compose_cfg([f"paths.results_dir={blocker / 'fast'}"]))


def test_cli_stops_before_rendering_on_a_bad_value(tmp_path) -> None:
    """The reported case: frames_per_session=-5 used to fail inside simulate and leave empty
    session folders that a later run listed as sessions."""
    proc = run_cli(["profile=fast", f"paths.root={tmp_path}", "sim.frames_per_session=-5"],
                   cwd=tmp_path, check=False)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2  # a user error: one line, no traceback (item 7)
    assert "sim.frames_per_session: -5 is out of range" in out and "Traceback" not in out
    assert not (tmp_path / "simdata").exists()
    full = run_cli(["profile=fast", f"paths.root={tmp_path}", "sim.frames_per_session=-5"],
                   cwd=tmp_path, check=False, env={"HYDRA_FULL_ERROR": "1"})
    assert full.returncode == 1 and "Traceback" in full.stdout + full.stderr


#: (Hydra flags, overrides, what the one line must say) for Hydra's composition errors
HOSTILE = [
    ([], ["sim.widht=3"], "Could not override 'sim.widht': Key 'widht' not in 'SimConfig'"),
    ([], ["seed=abc"], "override seed=abc: Value 'abc' of type 'str' could not be converted"),
    ([], ["sim.width=abc"], "override sim.width=abc: Value 'abc' of type 'str'"),
    ([], ["profile=nope"], "Could not find 'profile/nope' (options: default, fast, paper)"),
    ([], ["experiment=nope"], "Could not find 'experiment/nope' (options: ivoa, ivslam, "),
    ([], ["stages=[nope]"], "override stages=[nope]: Invalid value 'nope', expected one of"),
    ([], ["sim.width=[1"], "cannot parse override 'sim.width=[1'"),
    ([], ["seed=0,1"], "Ambiguous value for argument 'seed=0,1'"),  # a sweep without -m
    (["-m"], ["sim.width=abc,64"], "override sim.width=abc: Value 'abc'"),  # first value
    (["-m"], ["seed=0,1", "sim.widht=3"], "Key 'widht' not in 'SimConfig'"),
    (["-m"], ["hydra.job.chdir=true,false"], "Sweeping over Hydra's configuration"),
    ([], ["hydra/launcher=nope"], "Could not find 'hydra/launcher/nope' (options: basic"),
    (["--config-dir", str(REPO), "--config-name", "params"], ["sim.widht=3"],
     "Could not override 'sim.widht'"),
    (["--config-name", "nope"], [], "Cannot find primary config 'nope'"),
    (["--bogus"], [], "error: unrecognized arguments: --bogus"),  # argparse's, no usage
]


@pytest.mark.parametrize("flags,overrides,needle", HOSTILE,
                         ids=[" ".join(f[:1] + o) for f, o, _ in HOSTILE])
def test_a_composition_error_is_one_line_and_exit_2(tmp_path: Path, flags: list[str],
                                                   overrides: list[str], needle: str) -> None:
    """Issue 26 item 7: Hydra's own errors (exit 1, 7-12 lines) are user errors too. (Were
    one to compose, ``stages=[]`` stops its job at start-up.)"""
    proc = run_cli([*flags, "stages=[]", f"paths.root={tmp_path}", *overrides],
                   cwd=tmp_path, check=False)
    lines = [ln for ln in (proc.stdout + proc.stderr).splitlines() if ln.strip()]
    assert proc.returncode == 2, lines
    assert len(lines) == 1, lines
    assert lines[0].startswith(("ipr-exp: error: ", "__main__.py: error: ")), lines[0]
    assert needle in lines[0], lines[0]
    assert not list(tmp_path.iterdir())  # stopped before Hydra made a run folder


def test_hydra_full_error_still_shows_hydras_traceback(tmp_path: Path) -> None:
    proc = run_cli(["sim.widht=3", f"paths.root={tmp_path}"], cwd=tmp_path, check=False,
                   env={"HYDRA_FULL_ERROR": "1"})
    out = proc.stdout + proc.stderr
    assert proc.returncode == 1 and "Traceback" in out and "ConfigCompositionException" in out


def test_a_valid_sweep_still_starts(tmp_path: Path) -> None:
    """The check composes a sweep's first values only; Hydra then launches every job (here
    each stops at its own start-up check, so the sweep is cheap)."""
    proc = run_cli(["-m", "seed=0,1", "experiment=glob([ivoa,ivslam])", "profile=fast",
                    f"paths.root={tmp_path}", "mlflow.enabled=false", "stages=[]"],
                   cwd=tmp_path, check=False)
    out = proc.stdout + proc.stderr
    assert "ipr-exp: error" not in out
    assert "Launching 4 jobs locally" in out and "#3 : seed=1 experiment=ivslam" in out
    assert "stages: empty list" in out  # the jobs ran


def test_a_split_no_session_can_match_fails_before_rendering(tmp_path: Path) -> None:
    """Issue 26 item 7: ``sim.sessions.city=0`` rendered the whole dataset before the
    simulate stage found that the fast profile's splits name City sessions."""
    import time

    start = time.monotonic()
    proc = run_cli(["profile=fast", f"paths.root={tmp_path}", "sim.sessions.city=0"],
                   cwd=tmp_path, check=False)
    elapsed = time.monotonic() - start
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2 and "Traceback" not in out
    assert ("dataset.train: 'city/s000', 'city/s001' match no session the simulator renders "
            "(sim.sessions: city=0, neighborhood=1)") in out
    assert "dataset.id_test: 'city/s002' matches no session" in out
    assert not (tmp_path / "simdata").exists()  # nothing rendered, no session folder
    assert elapsed < 60, elapsed  # start-up only (rendering the rest takes minutes)


@pytest.mark.parametrize("override,needle", [
    ("sim.sessions.city=1", r"dataset\.train: 'city/s001' matches no session"),
    ("+sim.sessions.forest=1", r"sim\.sessions: unknown environment 'forest'"),
    ("sim.weather=[clear,sunny]", r"sim\.weather: unknown preset 'sunny'"),
])
def test_session_settings_the_renderer_would_reject_fail_at_start_up(override: str,
                                                                     needle: str) -> None:
    with pytest.raises(ConfigError, match=needle):
        validate(compose_cfg(["profile=fast", override]))


def test_a_session_two_splits_match_fails_at_start_up() -> None:
    """Issue 30, item 3: checked from the config, before anything is rendered."""
    with pytest.raises(ConfigError, match=r"'city/s000' is in dataset.train and "
                                          r"dataset.ood_test"):
        validate(compose_cfg(["profile=fast", 'dataset.ood_test=["*/s000"]']))
    validate(compose_cfg(["profile=default"]))  # the shipped splits are disjoint


def test_the_split_check_leaves_other_datasets_and_loaders_alone(tmp_path: Path) -> None:
    validate(compose_cfg(["profile=fast", "sim.sessions.city=0", "dataset=custom",
                          f"dataset.root={tmp_path}"]))  # read, not rendered
    validate(compose_cfg(["profile=fast", "sim.sessions.city=0",
                          "dataset.loader._target_=helpers.names_as_sequences"]))


def test_a_second_job_on_the_same_folder_stops_naming_the_holder(tmp_path: Path) -> None:
    """Issue 13 item 2: while another process holds the folder's lock for the profile, a
    run stops at once with exit status 2 and says who holds it; another profile runs."""
    import subprocess
    import sys

    holder = (
        "import sys, time\n"
        "from pathlib import Path\n"
        "from ipr_exp.writer_lock import writer_lock\n"
        f"with writer_lock(Path({str(tmp_path)!r}), 'fast', wait=False):\n"
        "    print('ready', flush=True)\n"
        "    time.sleep(600)\n")
    proc = subprocess.Popen([sys.executable, "-c", holder, "my-long-job"],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        second = run_cli(["profile=fast", f"paths.root={tmp_path}", "stages=[report]",
                          "mlflow.enabled=false"], cwd=tmp_path, check=False)
        assert second.returncode == 2
        err = second.stdout + second.stderr
        assert "another job is writing profile 'fast'" in err
        assert f"pid {proc.pid}" in err and "my-long-job" in err
        assert "Traceback" not in err
    finally:
        proc.kill()
        proc.wait()
    # The lock dies with its holder (kill -9 included): the next job takes it at once.
    from ipr_exp.writer_lock import writer_lock

    with writer_lock(tmp_path, "fast", wait=False):
        pass


def test_two_jobs_started_at_once_in_a_new_folder(tmp_path: Path) -> None:
    """Issue 13 item 2, the reported case: two `ipr-exp experiment=ivoa profile=fast &` in a
    folder without mlflow.db. One renders and reports; the other stops at once naming it
    (no sqlite 'table already exists', no half-read file, one Hydra folder each)."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "MUJOCO_GL": "egl"}
    env.pop("MLFLOW_TRACKING_URI", None)
    args = [sys.executable, "-m", "ipr_exp", "experiment=ivoa", "profile=fast",
            "stages=[simulate,report]", f"paths.root={tmp_path}"]
    procs = [subprocess.Popen(args, cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=600)[0] for p in procs]
    codes = sorted(p.returncode for p in procs)
    assert codes == [0, 2], "\n".join(outs)
    loser = outs[[p.returncode for p in procs].index(2)]
    assert "another job is writing profile 'fast'" in loser
    assert not any("OperationalError" in o or "Traceback" in o for o in outs)
    assert (tmp_path / "results" / "fast" / "REPORT.md").exists()
    runs = [p for p in (tmp_path / "outputs").rglob(".hydra") if p.is_dir()]
    assert len(runs) == 2


def test_one_trainer_config_reaches_every_learned_part() -> None:
    """Issue 14: `trainer=ddp` is one override for every part; `lightning.Trainer` is made
    in one place in src/."""
    cfg = compose_cfg(["trainer=ddp"])
    assert cfg.trainer.strategy == "ddp_spawn"
    for part in ("ivoa", "stereo_uncertainty", "ivslam"):
        assert "trainer" not in cfg[part], f"{part} has a trainer of its own"
    assert compose_cfg(["profile=default"]).trainer.num_threads == 2
    made = [p for p in (REPO / "src").rglob("*.py") if "L.Trainer(" in p.read_text()]
    assert [p.name for p in made] == ["trainer.py"]


def test_a_job_of_shared_stages_imports_no_lightning_and_a_part_stage_does(
        tmp_path: Path) -> None:
    """Start-up cost: simulate and report build no component, so such a job skips the
    imports of torch's training stack (6.5 s of a 14 s start); a job with a part's stage
    imports every component before anything renders (and checks their keys)."""
    import subprocess
    import sys

    probe = ("import sys, runpy; sys.argv = ['ipr-exp', *sys.argv[1:]]\n"
             "try:\n    runpy.run_module('ipr_exp', run_name='__main__')\n"
             "except SystemExit:\n    pass\n"
             "print('LIGHTNING', 'lightning' in sys.modules)")
    report_only = subprocess.run(
        [sys.executable, "-c", probe, "stages=[report]", "profile=fast",
         f"paths.root={tmp_path}"], capture_output=True, text=True, cwd=tmp_path,
        timeout=300)
    assert "LIGHTNING False" in report_only.stdout, report_only.stdout + report_only.stderr
    cfg = validate(compose_cfg(["profile=fast", "stages=[report]",
                                f"paths.root={tmp_path}"]))
    from ipr_exp.cli import builds_components

    assert not builds_components(cfg)
    assert builds_components(validate(compose_cfg(["profile=fast", "stages=[evaluate]",
                                                   f"paths.root={tmp_path}"])))
