"""The import graph of ``src/normrl``, function-level imports and the ``__init__`` of each
package entered included: no two modules import each other (directly or round a loop), no two
top-level subpackages do, and the environments import nothing from training. An import inside
a function says what it defers: JAX or an optional extra."""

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
        # importing a module of another package first runs that package's __init__
        own = {".".join(name.split(".")[:i]) for i in range(1, name.count(".") + 2)}
        found |= {".".join(d.split(".")[:i]) for d in set(found) for i in range(1, d.count(".") + 1)}
        graph[name] = {d for d in found if d in paths and d not in own}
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


# What an import inside a function may defer: JAX, or a package of an optional extra (import
# name: the extra that brings it). ``test_every_extra_package_is_known`` keeps this complete.
LAZY_PACKAGES = {"jax": "JAX", "jaxlib": "JAX", "chex": "JAX", "optax": "JAX",
                 "gymnasium": "gym", "stable_baselines3": "sb3", "torch": "sb3",
                 "sb3_contrib": "sb3", "matplotlib": "plot", "PIL": "plot",
                 "pettingzoo": "pettingzoo", "ray": "rllib", "reelay": "bench",
                 "gymnax": "jax-envs", "jumanji": "jax-envs", "tree": "jax-envs",
                 "orbax": "jax-envs"}
DISTRIBUTIONS = {"stable-baselines3": "stable_baselines3", "sb3-contrib": "sb3_contrib",
                 "pillow": "PIL", "ray[rllib]": "ray", "dm-tree": "tree",
                 "orbax-checkpoint": "orbax"}


def _imports(path: Path):
    """``(node, targets, in_function)`` for every import of a module but those under
    ``if TYPE_CHECKING:``; targets are module names, as in :func:`import_graph`."""
    name = _module(path)
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    tree = ast.parse(path.read_text())
    inside, typing_only = set(), set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            inside.update(id(n) for n in ast.walk(node))
        elif isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            typing_only.update(id(n) for n in ast.walk(node))
    for node in ast.walk(tree):
        if not isinstance(node, (ast.Import, ast.ImportFrom)) or id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        else:
            base = node.module or ""
            if node.level:
                base = ".".join(package[:len(package) - node.level + 1] + [base] * bool(base))
            targets = [f"{base}.{a.name}" for a in node.names] + [base]
        yield node, targets, id(node) in inside


def _deferred_packages() -> tuple[dict, list]:
    """Per module, the lazy packages its module-level imports load (parent packages and
    imported modules followed); and every function-level import."""
    paths = {_module(p): p for p in (SRC / "normrl").rglob("*.py")}
    direct, lazy = {}, []
    for name, path in paths.items():
        loads = {".".join(name.split(".")[:i]) for i in range(1, name.count(".") + 1)}
        for node, targets, in_function in _imports(path):
            if in_function:
                lazy.append((name, path, node, targets))
            else:
                loads.update(targets)
        direct[name] = loads
    memo: dict[str, set[str]] = {}

    def packages(module: str, seen: frozenset = frozenset()) -> set[str]:
        if module not in paths:
            root = module.split(".")[0]
            return {LAZY_PACKAGES[root]} if root in LAZY_PACKAGES else set()
        if module not in memo:
            found: set[str] = set()
            for target in direct[module]:
                if target not in seen:
                    found |= packages(target, seen | {module})
            memo[module] = found
        return memo[module]

    return {name: packages(name) for name in paths}, [
        (name, path, node, set().union(*(packages(t) for t in targets)) - packages(name))
        for name, path, node, targets in lazy]


def _first_of_its_group(tree: ast.AST) -> dict[int, int]:
    """For each import statement's line, the first line of the run of imports it stands in."""
    first = {}
    for node in ast.walk(tree):
        for field in ("body", "orelse", "finalbody"):
            run_start = None
            statements = getattr(node, field, None)
            for statement in statements if isinstance(statements, list) else []:
                if isinstance(statement, (ast.Import, ast.ImportFrom)):
                    run_start = run_start or statement
                    first[statement.lineno] = run_start.lineno
                else:
                    run_start = None
    return first


def test_a_function_level_import_defers_jax_or_an_extra_and_says_which():
    """An import inside a function stays only where it keeps a module free of JAX or an
    optional extra optional, and a ``# lazy:`` comment on it (or just above its group of
    imports) says which. The one other reason: ``normrl.cli`` imports the modules of the
    subcommands other than ``verify`` only when they run, so that ``normrl verify`` starts
    quickly."""
    _, lazy = _deferred_packages()
    wrong, groups = [], {}
    for name, path, node, deferred in lazy:
        if path not in groups:
            groups[path] = (path.read_text().splitlines(), _first_of_its_group(ast.parse(
                path.read_text())))
        lines, first = groups[path]
        head = first.get(node.lineno, node.lineno)
        says = next((line.partition("# lazy:")[2] for line in
                     (lines[head - 2], *lines[node.lineno - 1:node.end_lineno])
                     if "# lazy:" in line), "")
        where = f"{path.relative_to(SRC)}:{node.lineno}"
        names_jax, names_extra = "JAX" in says, "extra" in says
        if name == "normrl.cli" and "start-up of normrl verify" in says:
            continue  # the command imports a subcommand's modules only when it runs
        if not deferred:
            wrong.append(f"{where}: defers neither JAX nor an extra; import it at module level")
        elif not says:
            wrong.append(f"{where}: no '# lazy:' comment saying what it defers")
        elif (not (names_jax or names_extra) or (names_jax and "JAX" not in deferred)
              or (names_extra and not deferred - {"JAX"})):
            wrong.append(f"{where}: the comment says '{says.strip()}', it defers {sorted(deferred)}")
    assert wrong == []


def test_every_extra_package_is_known():
    import tomllib

    project = tomllib.loads((SRC.parent / "pyproject.toml").read_text())["project"]
    for extra, requirements in project["optional-dependencies"].items():
        for requirement in requirements:
            distribution = requirement.split(">")[0].split("<")[0].split("=")[0].strip()
            if distribution.startswith("normrl") or extra in ("test", "dev"):
                continue
            name = DISTRIBUTIONS.get(distribution, distribution)
            assert LAZY_PACKAGES.get(name) == extra, (extra, distribution)
