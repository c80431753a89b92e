"""The seams of ARCHITECTURE.md: the arrows between the packages point one way.

Every import statement counts, also those inside functions (a lazy import is still a dependency):
no two project modules import each other, directly or around a circle, and the core library
(``flatplay``) imports neither the planner (``plan``) nor the training code (``train``). A table
that its entries register into (envs, scorer kinds, judges, reward terms) keeps it so.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("flatplay", "train", "plan")


def import_graph() -> dict[str, set[str]]:
    """module -> the project modules it imports (a package's own parents are not counted: Python
    imports them first whatever the code says)."""
    modules = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
            modules[name.removesuffix(".__init__")] = path

    def resolve(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {m: set() for m in modules}
    for module, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                targets = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            else:
                continue
            for target in map(resolve, targets):
                if target and target != module and not module.startswith(target + "."):
                    graph[module].add(target)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles():
    assert cycles(import_graph()) == []


def test_cycle_finder_sees_a_lazy_import_circle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(graph) == [["a", "b", "c"]]


def test_core_imports_neither_planner_nor_training():
    upward = sorted((m, t) for m, targets in import_graph().items() if m.split(".")[0] == "flatplay"
                    for t in targets if t.split(".")[0] in ("plan", "train"))
    assert upward == []


def test_run_directory_format_is_in_the_core():
    graph = import_graph()
    readers = ["flatplay.judges.run", "plan.compare.posthoc", "plan.viewer.site", "plan.rundir"]
    assert all("flatplay.runs" in graph[m] or any(t.startswith("flatplay.runs") for t in graph[m]) for m in readers)
    assert not any(t.startswith(("plan", "train")) for m in graph if m.startswith("flatplay.runs") for t in graph[m])


def test_train_subcommands_copy_matches_lightning():
    from train.cli import SUBCOMMANDS
    from train.lightning_cli import SUBCOMMANDS as LIGHTNING

    assert SUBCOMMANDS == LIGHTNING
