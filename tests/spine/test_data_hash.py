"""The dataset's content fingerprint while other jobs still write into the dataset."""

from __future__ import annotations

import errno
from pathlib import Path

from ipr_exp import tracking
from ipr_exp.tracking import data_hash


def _dataset(root: Path) -> Path:
    (root / "city" / "s000" / "left").mkdir(parents=True)
    (root / "city" / "s000" / "meta.json").write_text('{"complete": true}')
    for i in range(3):
        (root / "city" / "s000" / "left" / f"{i:06d}.png").write_bytes(bytes([i]) * 100)
    return root


def test_files_being_written_by_another_shard_are_not_part_of_the_hash(tmp_path) -> None:
    """A shard that finished first hashes the dataset while another shard still renders
    into it: its in-flight temporary files (atomic_io's ``.<name>.<token>.tmp``) are no
    part of the data, and the CI once saw one vanish between listing and reading."""
    root = _dataset(tmp_path / "d")
    before = data_hash(root)
    (root / "city" / "s000" / "left" / ".000003.png.a1b2c3.tmp").write_bytes(b"half")
    assert data_hash(root) == before
    (root / "city" / "s000" / "left" / "000003.png").write_bytes(b"new frame")
    assert data_hash(root) != before  # a finished frame is


def test_a_file_replaced_while_it_is_hashed_is_skipped_not_a_crash(tmp_path,
                                                                  monkeypatch) -> None:
    root = _dataset(tmp_path / "d")
    gone = root / "city" / "s000" / "left" / "000001.png"
    real_stat, calls = Path.stat, []

    def stat(self: Path, *args, **kwargs):  # noqa: ANN202
        if self == gone:
            calls.append(self)
            if len(calls) > 1:  # listed, then gone before it is read
                raise FileNotFoundError(errno.ENOENT, "No such file", str(self))
        return real_stat(self, *args, **kwargs)

    monkeypatch.setattr(tracking.Path, "stat", stat)
    got = data_hash(root)
    assert len(calls) >= 2 and len(got) == 16
    monkeypatch.undo()
    gone.unlink()
    assert got == data_hash(root)  # as if the file had never been there
