"""Checkpoints, weight files and array archives are read without running their code.

Every reader the pipeline uses gets a planted pickle (one that would create a file when
unpickled): each refuses it with one line naming the file, and the file is never created.
A scan of the source checks that no other load path exists.
"""

from __future__ import annotations

import ast
import json
import os
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from ipr_exp.safe_files import CorruptFileError, UnsafeFileError, load_npz, load_torch

SRC = Path(__file__).resolve().parents[2] / "src" / "ipr_exp"


class _Planted:
    """Unpickling this runs ``open(marker, "w")``: the attack the loaders must refuse."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):  # noqa: ANN204
        return (open, (str(self.marker), "w"))


def _plant_torch(path: Path, marker: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"state_dict": {"net.w": torch.ones(2)}, "hyper_parameters": {},
                "epoch": 0, "payload": _Planted(marker)}, path)
    return path


def _plant_npz(path: Path, marker: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    obj = np.empty(1, dtype=object)
    obj[0] = _Planted(marker)
    np.savez(path, failures=np.zeros(0, int), payload=obj, key=np.array("k"),
             n_runs=np.array(0))
    return path


def _readers(tmp: Path) -> dict[str, tuple[Path, object]]:
    """Each way the pipeline reads a checkpoint, weights or arrays: (planted file, call)."""
    from ipr_exp.contracts.checkpoints import load_net_checkpoint
    from ipr_exp.evaluation import slam_run_store
    from ipr_exp.experiments import ivoa
    from ipr_exp.introspection.costmap_net import CostmapNet, CostmapPredictor
    from ipr_exp.introspection.patch_classifier import PatchClassifier
    from ipr_exp.perception.stereo_net_loading import load_stereo_net
    from ipr_exp.perception.vslam.logio import load_logs
    from ipr_exp.pipeline import StageContext

    costmap = tmp / "model" / "costmap_net.pt"
    costmap.parent.mkdir(parents=True, exist_ok=True)
    costmap.with_suffix(".json").write_text(json.dumps({"width_mult": 0.35,
                                                        "decoder_channels": 8}))
    job = SimpleNamespace(order=0)
    ctx = SimpleNamespace(part_work_dir=lambda: tmp / "work",
                          require=lambda p, stage: p)
    seq = SimpleNamespace(environment="city", name="s000")
    return {
        "member checkpoint (.ckpt)": (tmp / "member0" / "last.ckpt",
                                      lambda p: load_net_checkpoint(p)),
        "stereo member file (.pt)": (tmp / "weights" / "member0.pt", load_stereo_net),
        "patch classifier": (tmp / "ivoa" / "last.ckpt",
                             lambda p: PatchClassifier(input_size=16).load(p)),
        "exported cost map": (costmap, CostmapPredictor),
        "MobileNetV2 weights": (tmp / "mobilenet.pt",
                                lambda p: CostmapNet(0.35, 8, weights_path=str(p))),
        "SLAM log (.npz)": (tmp / "perceive" / "city__s000.npz", load_logs),
        "stored SLAM runs (.npz)": (tmp / "jobs" / "job00000.npz",
                                    lambda p: slam_run_store.load(p.parent, job)),
        "stage arrays (.npz)": (tmp / "work" / "perceive" / "train.npz",
                                lambda p: StageContext.load_npz(ctx, "perceive/train.npz",
                                                                "perceive")),
        "IVOA stage arrays (.npz)": (tmp / "work" / "label" / "train" / "city__s000.npz",
                                     lambda p: ivoa._read(ctx, "label", "train", seq)),
    }


READERS = ["member checkpoint (.ckpt)", "stereo member file (.pt)", "patch classifier",
           "exported cost map", "MobileNetV2 weights", "SLAM log (.npz)",
           "stored SLAM runs (.npz)", "stage arrays (.npz)", "IVOA stage arrays (.npz)"]


@pytest.mark.parametrize("reader", READERS)
def test_a_planted_pickle_is_refused_by_every_reader(tmp_path: Path, reader: str) -> None:
    path, call = _readers(tmp_path)[reader]
    marker = tmp_path / "code_ran"
    (_plant_npz if path.suffix == ".npz" else _plant_torch)(path, marker)
    with pytest.raises(UnsafeFileError) as err:
        call(path)  # type: ignore[operator]
    assert not marker.exists(), "the planted pickle ran"
    text = str(err.value)
    assert str(path) in text and "\n" not in text and "could run code" in text


def test_the_planted_pickle_would_run_if_loaded_unsafely(tmp_path: Path) -> None:
    """The test's attack is real: an unsafe load does run it."""
    marker = tmp_path / "code_ran"
    torch.load(_plant_torch(tmp_path / "x.ckpt", marker), weights_only=False)
    assert marker.exists()


def test_truncated_and_garbled_files_are_one_line_naming_the_file(tmp_path: Path) -> None:
    good = tmp_path / "good.ckpt"
    torch.save({"state_dict": {"w": torch.ones(3)}}, good)
    assert load_torch(good)["state_dict"]["w"].sum() == 3
    blob = good.read_bytes()
    cases = {"half.ckpt": blob[: len(blob) // 2], "junk.ckpt": b"not a checkpoint" * 8}
    np.savez(tmp_path / "good.npz", a=np.arange(4))
    arr = (tmp_path / "good.npz").read_bytes()
    cases |= {"half.npz": arr[: len(arr) // 2], "junk.npz": b"truncated"}
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        load = load_npz if name.endswith(".npz") else load_torch
        with pytest.raises(CorruptFileError) as err:
            load(tmp_path / name)
        text = str(err.value)
        assert str(tmp_path / name) in text and "\n" not in text and "rerun" in text, text


def test_a_truncated_member_checkpoint_names_the_file(tmp_path: Path) -> None:
    from ipr_exp.contracts.checkpoints import load_net_checkpoint

    path = tmp_path / "stereo_net" / "member1" / "last.ckpt"
    path.parent.mkdir(parents=True)
    torch.save({"state_dict": {}, "hyper_parameters": {}}, path)
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(CorruptFileError, match="member1/last.ckpt"):
        load_net_checkpoint(path)


def _calls(tree: ast.AST) -> list[tuple[str, ast.Call]]:
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            name = (f"{f.value.id}.{f.attr}" if isinstance(f, ast.Attribute)
                    and isinstance(f.value, ast.Name) else
                    f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", ""))
            out.append((name, node))
    return out


def test_no_load_path_bypasses_safe_files() -> None:
    """torch.load / np.load / pickle.load live in safe_files.py only; Lightning's own loads
    (resume, load_from_checkpoint) are told weights_only=True."""
    bad = []
    for path in SRC.rglob("*.py"):
        if path.name == "safe_files.py":
            continue
        for name, call in _calls(ast.parse(path.read_text())):
            where = f"{path.relative_to(SRC)}:{call.lineno} {name}"
            if name in ("torch.load", "np.load", "numpy.load", "pickle.load", "pickle.loads",
                        "joblib.load"):
                bad.append(where)
            if name.endswith("load_from_checkpoint") or (
                    name == "fit" and any(k.arg == "ckpt_path" for k in call.keywords)):
                kw = {k.arg: k.value for k in call.keywords}
                safe = isinstance(kw.get("weights_only"), ast.Constant) and \
                    kw["weights_only"].value is True
                if not safe:
                    bad.append(where + " without weights_only=True")
    assert not bad, bad


def test_lightning_resume_refuses_a_pickle_too(tmp_path: Path) -> None:
    """fit_resumable checks last.ckpt before Lightning reads it for a resume."""
    import lightning as L

    from ipr_exp.training.trainer import TrainerSettings, fit_resumable

    class Tiny(L.LightningModule):
        def __init__(self) -> None:
            super().__init__()
            self.w = torch.nn.Linear(1, 1)

        def training_step(self, batch, _):  # noqa: ANN001, ANN202
            return self.w(batch[0]).pow(2).mean()

        def configure_optimizers(self):  # noqa: ANN202
            return torch.optim.SGD(self.parameters(), lr=0.1)

    marker = tmp_path / "code_ran"
    _plant_torch(tmp_path / "fit" / "last.ckpt", marker)
    loader = torch.utils.data.DataLoader(torch.utils.data.TensorDataset(torch.ones(4, 1)),
                                         batch_size=2)
    with pytest.raises(UnsafeFileError, match="last.ckpt"):
        fit_resumable(Tiny(), loader, TrainerSettings(), 1, tmp_path / "fit", seed=0)
    assert not marker.exists()
    assert os.listdir(tmp_path / "fit") == ["last.ckpt"]  # left for the user to inspect


@pytest.mark.slow
def test_a_run_refuses_a_planted_checkpoint_in_one_line(fast_run: Path, tmp_path: Path) -> None:
    """The reported attack, end to end: a pickle placed at the IVOA classifier's
    last.ckpt (a DVC output) is refused by the next run with exit 2 and one line naming
    the file, and nothing it holds runs; a truncated one is one line too."""
    import shutil

    from helpers import run_cli

    shutil.copytree(fast_run / "simdata", tmp_path / "simdata")
    shutil.copytree(fast_run / "intermediate" / "fast" / "ivoa",
                    tmp_path / "intermediate" / "fast" / "ivoa")
    ckpt = tmp_path / "intermediate" / "fast" / "ivoa" / "checkpoints" / "last.ckpt"
    good = ckpt.read_bytes()
    marker = tmp_path / "code_ran"
    args = ["experiment=ivoa", "profile=fast", "stages=[evaluate]", f"paths.root={tmp_path}"]
    for name, plant in (("planted", lambda: _plant_torch(ckpt, marker)),
                        ("truncated", lambda: ckpt.write_bytes(good[: len(good) // 3]))):
        plant()
        proc = run_cli(args, cwd=tmp_path, check=False)
        errors = [ln for ln in (proc.stdout + proc.stderr).splitlines() if "ERROR" in ln
                  or "Traceback" in ln]
        assert proc.returncode == 2, (name, proc.stdout[-2000:], proc.stderr[-2000:])
        assert len(errors) == 1 and str(ckpt) in errors[0], (name, errors)
        assert ("could run code" if name == "planted" else "corrupt or truncated") in errors[0]
    assert not marker.exists()
