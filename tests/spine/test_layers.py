"""The package's layers: no import runs back up and no modules import each other in a
circle (issue 28, item 3). Lazy imports inside functions count: they are imports too."""

from __future__ import annotations

import ast
from pathlib import Path

from helpers import REPO

PACKAGE = REPO / "src" / "ipr_exp"


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in PACKAGE.rglob("*.py")}


def _imports(path: Path, known: set[str]) -> set[str]:
    """The ipr_exp modules ``path`` imports (``from a import b``: module a.b where it is
    one, else a)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            subs = {f"{node.module}.{a.name}" for a in node.names} & known
            out |= subs or ({node.module} & known)
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names} & known
    return out


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    return {m: _imports(p, set(mods)) - {m} for m, p in mods.items()}


def _room(module: str) -> str:
    """A module's layer: its subpackage (``ipr_exp.perception``), or itself at the top."""
    return ".".join(module.split(".")[:2])


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a path (first node repeated at the end), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state and (found := visit(m)):
                return found
        state[n] = 2
        stack.pop()
        return None

    for n in sorted(graph):
        if n not in state and (found := visit(n)):
            return found
    return None


def test_find_cycle_finds_a_circle_and_only_a_circle() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


def test_no_two_modules_import_each_other_in_a_circle() -> None:
    graph = _graph()
    assert len(graph) > 100  # the scan found the package
    ties = {m: {d for d in deps if not m.startswith(d + ".")} for m, deps in graph.items()}
    assert find_cycle(ties) is None


def test_no_import_runs_back_up_the_layers() -> None:
    """The layers (subpackages and top-level modules) form a DAG, so they stack with
    every import pointing down; a back-arrow closes a circle of layers."""
    layers: dict[str, set[str]] = {}
    for mod, deps in _graph().items():
        layers.setdefault(_room(mod), set()).update(_room(d) for d in deps)
    layers = {k: v - {k} for k, v in layers.items()}
    assert find_cycle(layers) is None
    assert "ipr_exp.contracts" in layers
    # the shared contracts sit below every layer that uses them
    assert not layers["ipr_exp.contracts"] & {"ipr_exp.perception", "ipr_exp.training",
                                              "ipr_exp.introspection", "ipr_exp.evaluation",
                                              "ipr_exp.methods", "ipr_exp.baselines"}
