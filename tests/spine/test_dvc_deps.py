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


def test_every_part_stage_lists_the_parameters_that_make_its_weights() -> None:
    """A learned part's weights depend on the seed, the data, the trainer and its own node:
    `dvc exp run -S trainer.precision=...` must rerun every part stage (issue 26, item 3)."""
    stages = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]
    parts = [name for name, st in stages.items() if "experiment.parts=" in st["cmd"]]
    assert set(parts) >= {"ivoa", "stereo_uncertainty", "ivslam"}
    for name in parts:
        params = set(stages[name]["params"])
        assert params >= {"seed", "dataset", "trainer", name}, (name, sorted(params))
