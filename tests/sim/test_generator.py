"""Determinism, resume, sharding and the on-disk layout of generated datasets."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ipr_exp.sim.generator import frame_paths, generate_dataset, shard_jobs

from .conftest import tiny_config


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def test_deterministic_resume_and_parallel(tmp_path):
    cfg = tiny_config(width=64, height=48, frames_per_session=4,
                      sessions={"city": 1, "neighborhood": 1})
    a, b = tmp_path / "a", tmp_path / "b"
    dirs = generate_dataset(cfg, a, seed=11, progress=False)
    assert [d.relative_to(a).as_posix() for d in dirs] == ["city/s000", "neighborhood/s000"]
    generate_dataset(cfg, b, seed=11, progress=False)
    fa = _files(a)
    assert fa == _files(b)
    # interrupt: drop the last frames and the completeness flag, then resume (in parallel)
    s = a / "city" / "s000"
    for i in (2, 3):
        for p in frame_paths(s, i)[i - 2:]:
            p.unlink()
    meta = json.loads((s / "meta.json").read_text())
    meta["complete"] = False
    (s / "meta.json").write_text(json.dumps(meta))
    cfg.workers = 2
    generate_dataset(cfg, a, seed=11, progress=False)
    assert _files(a) == fa
    # a different seed gives different images
    c = tmp_path / "c"
    cfg.workers = 1
    cfg.sessions = {"city": 1}
    generate_dataset(cfg, c, seed=12, progress=False)
    assert (c / "city/s000/image_2/000000.png").read_bytes() != fa["city/s000/image_2/000000.png"]


def test_layout_and_loader(tmp_path):
    from ipr_exp.data import load_sequence

    cfg = tiny_config(width=64, height=48, frames_per_session=3, sessions={"city": 1})
    (sdir,) = generate_dataset(cfg, tmp_path, seed=0, progress=False)
    meta = json.loads((sdir / "meta.json").read_text())
    for k in ("environment", "session", "weather", "seed", "generator_version", "width",
              "height", "fps", "num_frames", "hard_cases", "tag_legend", "complete"):
        assert k in meta
    assert meta["complete"] is True and meta["num_frames"] == 3
    seq = load_sequence(sdir)
    assert len(seq) == 3
    f = seq[1]
    assert f.left.shape == (48, 64, 3) and f.depth.shape == (48, 64)
    assert np.allclose(seq.poses[0], np.eye(4))
    assert np.allclose(seq.times, [0.0, 0.1, 0.2])
    assert seq.calib.K_sup is not None and seq.calib.T_cam_sup is not None
    ref = seq.reference_poses
    d = np.linalg.norm(ref[:, :3, 3] - seq.poses[:, :3, 3], axis=1)
    assert d[0] == 0 and d.max() < 0.5


def test_shards_partition_sessions():
    cfg = tiny_config(sessions={"city": 4, "neighborhood": 2})
    seen = []
    for k in range(3):
        cfg.shard, cfg.num_shards = k, 3
        seen += shard_jobs(cfg)
    assert sorted(seen) == sorted([("city", i) for i in range(4)] +
                                  [("neighborhood", i) for i in range(2)])
    assert len(set(seen)) == 6


def test_one_worker_renders_outside_the_calling_process(tmp_path):
    """The caller never holds a GL context, so importing torchvision afterwards is safe
    (triton segfaults when imported after an EGL context exists in the process)."""
    import subprocess
    import sys

    script = tmp_path / "gen_then_torch.py"
    script.write_text(
        "from pathlib import Path\n"
        "from ipr_exp.sim.config import SimConfig\n"
        "from ipr_exp.sim.generator import generate_dataset\n"
        "if __name__ == '__main__':\n"
        "    cfg = SimConfig(width=64, height=48, frames_per_session=2,\n"
        "                    sessions={'city': 1, 'neighborhood': 0}, workers=1)\n"
        f"    generate_dataset(cfg, Path({str(tmp_path / 'd')!r}), seed=0, progress=False)\n"
        "    import torchvision  # noqa: F401\n"
        "    print('imported')\n")
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "imported" in proc.stdout
    assert (tmp_path / "d" / "city" / "s000" / "image_2" / "000001.png").exists()
