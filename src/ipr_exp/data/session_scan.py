"""Finding the sessions of a simulator-layout dataset root
(``<environment>/<session>/``) and loading them all."""

from __future__ import annotations

from pathlib import Path

from ipr_exp.data.errors import DataError
from ipr_exp.data.patterns import match_patterns
from ipr_exp.data.sequence import Sequence
from ipr_exp.data.sim_format import load_sequence


def session_folders(env_dir: Path) -> list[Path]:
    """Session folders of one environment: those holding ``meta.json`` or ``image_2``."""
    return sorted(
        p for p in env_dir.iterdir()
        if p.is_dir() and p.name[0] not in "._"
        and ((p / "meta.json").exists() or (p / "image_2").is_dir())
    )


def session_dirs(root: Path) -> list[str]:
    """Every ``<environment>/<session>`` folder under a sim-format root."""
    if not root.is_dir():
        raise DataError(f"{root.name}: dataset root not found ({root})")
    return [
        f"{env.name}/{sess.name}"
        for env in sorted(root.iterdir()) if env.is_dir() and env.name[0] not in "._"
        for sess in session_folders(env)
    ]


def load_sim_split(root: Path, patterns: list[str], split: str) -> list[Sequence]:
    """Our on-disk format (docs/FORMAT.md): ``<environment>/<session>`` glob patterns."""
    chosen = match_patterns(session_dirs(root), patterns, split, root, "session")
    return [load_sequence(root / rel) for rel in chosen]


def load_dataset(root: Path, environments: list[str] | None = None) -> list[Sequence]:
    """Load every session under ``root/<environment>/<session>/``, sorted by (env, session).

    A session folder is one holding ``meta.json`` or ``image_2``; hidden folders are skipped.
    """
    root = Path(root)
    if not root.is_dir():
        raise DataError(f"{root.name}: dataset root not found ({root})")
    found_envs = sorted(p.name for p in root.iterdir() if p.is_dir() and p.name[0] not in "._")
    if environments is None:
        env_names = found_envs
    else:
        unknown = [e for e in environments if not (root / e).is_dir()]
        if unknown:
            raise DataError(f"unknown environments {unknown} in dataset root; found "
                            f"{found_envs} ({root})")
        env_names = sorted(dict.fromkeys(environments))
    sequences: list[Sequence] = []
    for env in env_names:
        for s in session_folders(root / env):
            seq = load_sequence(s)
            if seq.environment != env:
                raise DataError(
                    f"meta.json: environment {seq.environment!r} does not match its folder "
                    f"{env!r} ({s / 'meta.json'})"
                )
            sequences.append(seq)
    if not sequences:
        listing = {e: sorted(p.name for p in (root / e).iterdir()) for e in env_names}
        raise DataError(
            f"no sessions found under dataset root (expected <environment>/<session>/meta.json);"
            f" found {listing if listing else 'nothing'} ({root})"
        )
    return sequences
