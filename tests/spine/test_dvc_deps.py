"""dvc.yaml's dependencies cover every module a stage's command imports (issue 13, item 5)."""

from __future__ import annotations

import ast
from pathlib import Path

import yaml
from helpers import REPO

SRC = REPO / "src"


def _module_file(name: str) -> Path | None:
    base = SRC / Path(*name.split("."))
    for cand in (base.with_suffix(".py"), base / "__init__.py"):
        if cand.exists():
            return cand
    return None


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
    return {n for n in names if n.startswith("ipr_exp")}


def transitive_files(*entry: str) -> set[Path]:
    """Every ipr_exp source file reachable by imports (lazy ones included) from ``entry``."""
    todo, seen = list(entry), set()
    files: set[Path] = set()
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        f = _module_file(name)
        if f is None:
            continue
        files.add(f)
        parts = name.split(".")
        todo += [".".join(parts[:i]) for i in range(1, len(parts))]  # parent packages
        todo += sorted(_imports(f))
    return files


def _covered(f: Path, deps: list[str]) -> bool:
    rel = f.relative_to(REPO).as_posix()
    return any(rel == d or rel.startswith(d.rstrip("/") + "/") for d in deps)


def test_simulate_stage_depends_on_everything_rendering_imports() -> None:
    stages = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]
    deps = [d for d in stages["simulate"]["deps"] if d.startswith("src/")]
    needed = transitive_files("ipr_exp.cli", "ipr_exp.stages.simulate")
    missing = sorted(f.relative_to(REPO).as_posix() for f in needed
                     if not _covered(f, deps) and f.name != "__init__.py")
    assert not missing, f"dvc.yaml simulate stage: add {missing} to its deps"


def test_part_and_report_stages_depend_on_the_package() -> None:
    stages = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]
    for name in ("ivoa", "stereo_uncertainty", "ivslam", "report"):
        assert "src/ipr_exp" in stages[name]["deps"], name
