"""Which hil_plant modules may import which, read from the source with ``ast`` (nothing is imported).

Every ``import`` and ``from ... import`` counts, wherever it stands: at module level, inside a
function, under ``if TYPE_CHECKING:``. Rules:

- the benchmarks (``hil_plant.bench``) are imported only by the CLI (``hil_plant.cli``,
  ``hil_plant.subcommands``) and by each other: the truth simulator stays apart from the library;
- no module outside the CLI imports the CLI;
- no import cycle among hil_plant's modules (a package's ``__init__`` counts as the package: importing
  ``a.b`` does not count as importing ``a``, which Python runs first but which is free to import
  ``a.b`` in turn).
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parent.parent / "hil_plant"
CLI = ("hil_plant.cli", "hil_plant.subcommands")
BENCH = ("hil_plant.bench",)


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE_ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(path): path for path in sorted(PACKAGE_ROOT.rglob("*.py"))}


def _is_package(path: Path) -> bool:
    return path.name == "__init__.py"


def _imports_of(name: str, path: Path, known: set[str]) -> set[str]:
    """The hil_plant modules that ``name`` imports, as module names (``from a import b`` is ``a.b``
    when ``a.b`` is a module, else ``a``)."""
    package = name if _is_package(path) else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = package.split(".")
                base_parts = base_parts[: len(base_parts) - (node.level - 1)]
                base = ".".join(base_parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            for alias in node.names:
                candidate = f"{base}.{alias.name}"
                found.add(candidate if candidate in known else base)
    return {module for module in found if module == "hil_plant" or module.startswith("hil_plant.")}


def import_graph() -> dict[str, set[str]]:
    """Module -> the hil_plant modules it imports, over every file of the package."""
    modules = _modules()
    known = set(modules)
    return {name: _imports_of(name, path, known) for name, path in modules.items()}


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every strongly connected group of modules that import one another, each as one cycle through
    it (``[a, b, a]``), found by Tarjan's algorithm."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[set[str]] = []

    def visit(module: str) -> None:
        index[module] = low[module] = len(index)
        stack.append(module)
        on_stack.add(module)
        for target in sorted(graph.get(module, ())):
            if target not in index:
                visit(target)
                low[module] = min(low[module], low[target])
            elif target in on_stack:
                low[module] = min(low[module], index[target])
        if low[module] == index[module]:
            group = set()
            while True:
                member = stack.pop()
                on_stack.discard(member)
                group.add(member)
                if member == module:
                    break
            if len(group) > 1 or module in graph.get(module, ()):
                groups.append(group)

    for module in sorted(graph):
        if module not in index:
            visit(module)
    return [_cycle_through(group, graph) for group in groups]


def _cycle_through(group: set[str], graph: dict[str, set[str]]) -> list[str]:
    """One closed path inside ``group``, from its first module back to it (breadth first)."""
    start = min(group)
    came_from: dict[str, str] = {}
    frontier = [start]
    while frontier:
        following = []
        for module in frontier:
            for target in sorted(graph[module] & group):
                if target == start:
                    path = [module]
                    while path[-1] != start:
                        path.append(came_from[path[-1]])
                    return [start, *reversed(path[:-1]), start]
                if target not in came_from:
                    came_from[target] = module
                    following.append(target)
        frontier = following
    raise AssertionError(f"{sorted(group)} is not strongly connected")


def _within(module: str, prefixes: tuple[str, ...]) -> bool:
    return any(module == prefix or module.startswith(prefix + ".") for prefix in prefixes)


def test_the_graph_sees_imports_at_module_and_function_level() -> None:
    graph = import_graph()
    # module level, and a function-level import (the benchmark imports the plant loop lazily)
    assert "hil_plant.errors" in graph["hil_plant.subcommands.bench"]
    assert "hil_plant.runtime.loop" in graph["hil_plant.bench.loop"]
    assert "hil_plant.bench.empty_loop" in graph["hil_plant.bench.loop"]


def test_the_cycle_finder_finds_and_prints_a_cycle() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"e"}}
    assert sorted(import_cycles(graph)) == [["a", "b", "c", "a"], ["e", "e"]]
    assert import_cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle() -> None:
    cycles = import_cycles(import_graph())
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(cycle) for cycle in cycles)


def test_only_the_cli_imports_the_benchmarks() -> None:
    offenders = {
        module: sorted(target for target in targets if _within(target, BENCH))
        for module, targets in import_graph().items()
        if not _within(module, BENCH + CLI)
    }
    assert not {module: targets for module, targets in offenders.items() if targets}


def test_no_module_outside_the_cli_imports_the_cli() -> None:
    offenders = {
        module: sorted(target for target in targets if _within(target, CLI))
        for module, targets in import_graph().items()
        if not _within(module, CLI)
    }
    assert not {module: targets for module, targets in offenders.items() if targets}
