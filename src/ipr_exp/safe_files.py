"""Reading checkpoints, weight files and array archives without ever running their code.

A ``.ckpt``/``.pt`` is a pickle and an ``.npz`` may hold pickled object arrays: loading
either with pickles allowed runs whatever the file names. Work folders are DVC outputs
(a ``dvc pull`` of a colleague's push fills them), so every file the pipeline reads goes
through this module: tensors and plain containers only (``torch.load(weights_only=True)``,
``np.load(allow_pickle=False)``). Our own Lightning checkpoints need nothing more (their
RNG state, callbacks and hyper-parameters are stored as tensors and plain containers). A
refused or unreadable file is a :class:`~ipr_exp.data.errors.DataError` whose one line
names the file and what to do.
"""

from __future__ import annotations

import pickle
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from ipr_exp.data.errors import DataError


class UnsafeFileError(DataError):
    """A file that holds Python objects other than tensors, arrays and plain containers."""


class CorruptFileError(DataError):
    """A file that is truncated or not what its name says (e.g. a run killed mid-write);
    ``reason`` is the library's own word on it."""

    def __init__(self, message: str, reason: str = "") -> None:
        super().__init__(message)
        self.reason = reason


#: what numpy and torch raise for a truncated or garbled archive
_BROKEN = (EOFError, zipfile.BadZipFile, zlib.error, OSError, RuntimeError,
           pickle.UnpicklingError, ValueError, KeyError, IndexError, TypeError)


def _first_line(err: BaseException) -> str:
    """The first sentence of a library's error: torch's run on for several lines."""
    text = str(err).strip().splitlines()
    first = text[0].split(". ")[0].rstrip(".")[:160] if text else ""
    return f"{type(err).__name__}: {first}" if first else type(err).__name__


def _unsafe(path: Path, what: str) -> UnsafeFileError:
    return UnsafeFileError(
        f"{path}: {what} holds Python objects other than tensors and plain containers; "
        "refused, because loading it could run code. Delete it and rerun the stage that "
        "writes it (or get the file from a source you trust)")


def corrupt(path: Path, what: str, err: BaseException | str) -> CorruptFileError:
    """The one-line error for ``path`` that cannot be read."""
    why = err if isinstance(err, str) else _first_line(err)
    return CorruptFileError(f"{path}: {what} is corrupt or truncated ({why}); delete it and "
                            "rerun the stage that writes it", why)


def _require(path: Path, what: str) -> Path:
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: {what} not found")
    return path


def load_torch(path: Path | str, what: str = "checkpoint") -> Any:
    """A ``torch.save`` file (Lightning checkpoint, state dict, member file) on the CPU,
    refusing anything but tensors and plain containers."""
    import torch

    path = _require(Path(path), what)
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as err:
        # torch's refusal names the blocked GLOBAL; a pickle it cannot parse at all (another
        # protocol's opcodes) is refused too when the bytes are a pickle, else it is garbage
        if "global" in str(err).lower() or _looks_pickled(path):
            raise _unsafe(path, what) from None
        raise corrupt(path, what, err) from None
    except _BROKEN as err:
        raise corrupt(path, what, err) from None


def check_torch(path: Path | str, what: str = "checkpoint") -> dict[str, Any]:
    """``path`` loaded as a Lightning checkpoint (a dict with a ``state_dict``): what a
    fit checks before Lightning resumes from it."""
    blob = load_torch(path, what)
    if not isinstance(blob, dict) or "state_dict" not in blob:
        raise corrupt(Path(path), what, "no state_dict: not a Lightning checkpoint")
    return blob


def load_npz(path: Path | str, what: str = "array file") -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` (an ``.npy`` gives ``arr_0``), read at once with pickles
    refused, so a bad member fails here and the file is closed before use."""
    path = _require(Path(path), what)
    try:
        loaded = np.load(path, allow_pickle=False)
        if isinstance(loaded, np.ndarray):
            return {"arr_0": loaded}
        with loaded as z:
            return {k: z[k] for k in z.files}
    except ValueError as err:
        if "allow_pickle" in str(err):
            if _looks_pickled(path):
                raise _unsafe(path, what) from None
            raise corrupt(path, what, "neither an .npz nor an .npy file") from None
        raise corrupt(path, what, err) from None
    except _BROKEN as err:
        raise corrupt(path, what, err) from None


def _looks_pickled(path: Path) -> bool:
    """numpy reads any file that is neither zip nor .npy as a pickle: one that starts with
    a pickle's protocol mark, or a zip/.npy member with object arrays, is a pickle; other
    bytes are a broken file."""
    with open(path, "rb") as fh:
        head = fh.read(6)
    return head[:1] == b"\x80" or head[:2] == b"PK" or head == b"\x93NUMPY"
