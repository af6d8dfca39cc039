"""The import graph of ``src/normrl``, function-level imports included: no two modules import
each other (directly or round a loop), no two top-level subpackages do, and the environments
import nothing from training."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"


def _module(path: Path) -> str:
    parts = path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph() -> dict[str, set[str]]:
    paths = {_module(p): p for p in (SRC / "normrl").rglob("*.py")}
    graph = {}
    for name, path in paths.items():
        package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        found = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                found.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    base = ".".join(package[:len(package) - node.level + 1] + [base] * bool(base))
                found.update(f"{base}.{a.name}" if f"{base}.{a.name}" in paths else base
                             for a in node.names)
        graph[name] = {d for d in found if d in paths and d != name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iteratively)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    if len(component) > 1:
                        found.append(sorted(component))
            elif child not in index:
                index[child] = low[child] = len(index)
                stack.append(child)
                on_stack.add(child)
                work.append((child, iter(sorted(graph[child]))))
            elif child in on_stack:
                low[node] = min(low[node], index[child])
    return found


def test_no_import_cycle_between_modules():
    assert cycles(import_graph()) == []


def subpackages(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """The graph collapsed to ``normrl.<top-level subpackage or module>``."""
    def top(module: str) -> str:
        return ".".join(module.split(".")[:2])
    collapsed: dict[str, set[str]] = {}
    for module, deps in graph.items():
        collapsed.setdefault(top(module), set()).update(top(d) for d in deps)
    return {name: deps - {name} for name, deps in collapsed.items()}


def test_no_import_cycle_between_subpackages():
    assert cycles(subpackages(import_graph())) == []


def test_the_collapsed_graph_sees_a_cycle_between_packages():
    graph = {"normrl.a.x": {"normrl.b.y"}, "normrl.b.y": set(), "normrl.b.z": {"normrl.a.w"},
             "normrl.a.w": set()}
    assert cycles(graph) == []
    assert cycles(subpackages(graph)) == [["normrl.a", "normrl.b"]]


def test_the_cycle_finder_finds_one():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_envs_import_nothing_from_train():
    graph = import_graph()
    assert [(m, d) for m, deps in graph.items() if m.startswith("normrl.envs")
            for d in deps if d.startswith("normrl.train")] == []
