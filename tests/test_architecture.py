"""The shape of the code: no import circles, the layers import downwards only, and modules stay small."""

from __future__ import annotations

import ast
import importlib
import pkgutil
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("protocol", "world_service", "coop_actors")
# Packages whose __init__ names a public surface; their names load lazily, so importing them stays cheap.
PUBLIC_PACKAGES = ("coop_actors", "coop_actors.trace", "coop_actors.campaign", "coop_actors.scenarios")
HEAVY = ("mcap", "matplotlib", "numpy", "rich", "shapely", "structlog", "zenoh")
MAX_LINES = 400
# A module over MAX_LINES keeps its size only when its docstring says why it must be one file.
ONE_FILE = "one file because"


@dataclass(frozen=True, slots=True)
class Edge:
    """Module source imports module target, at this line (inside a function or not: both run)."""

    source: str
    target: str
    line: int


def module_files() -> dict[str, Path]:
    """Every module of the project's packages by its dotted name (a package by its ``__init__``)."""
    out: dict[str, Path] = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


def _known(name: str, modules: dict[str, Path]) -> str | None:
    """The longest prefix of a dotted name that is one of the project's modules (None for other packages)."""
    parts = name.split(".")
    while parts:
        candidate = ".".join(parts)
        if candidate in modules:
            return candidate
        parts.pop()
    return None


def _imported(node: ast.Import | ast.ImportFrom, module: str, path: Path, modules: dict[str, Path]) -> Iterator[str]:
    """The dotted names one import statement loads: a submodule named in ``from x import y`` counts as itself."""
    if isinstance(node, ast.Import):
        yield from (alias.name for alias in node.names)
        return
    base = node.module or ""
    if node.level:
        package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
        package = package[: len(package) - (node.level - 1)]
        base = ".".join([*package, base] if base else package)
    for alias in node.names:
        sub = f"{base}.{alias.name}"
        yield sub if sub in modules else base


def import_edges() -> list[Edge]:
    """Every import of one project module by another, module-level and inside functions alike."""
    modules = module_files()
    edges: list[Edge] = []
    for module, path in modules.items():
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if not isinstance(node, ast.Import | ast.ImportFrom):
                continue
            for name in _imported(node, module, path, modules):
                target = _known(name, modules)
                if target is not None and target != module:
                    edges.append(Edge(module, target, node.lineno))
    return edges


def import_cycles(edges: list[Edge]) -> list[list[str]]:
    """One cycle (as a closed path of modules) for each strongly connected group of modules (Tarjan)."""
    graph: dict[str, set[str]] = {}
    for e in edges:
        graph.setdefault(e.source, set()).add(e.target)
        graph.setdefault(e.target, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[set[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.add(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(group)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return [_cycle_in(group, graph) for group in groups]


def _cycle_in(group: set[str], graph: dict[str, set[str]]) -> list[str]:
    """A shortest closed path through the group's first module, staying inside the group."""
    start = min(group)
    paths = {start: [start]}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v] & group):
                if w == start:
                    return [*paths[v], start]
                if w not in paths:
                    paths[w] = [*paths[v], w]
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"no cycle through {start}")  # a strongly connected group always has one


def test_no_module_imports_another_in_a_circle() -> None:
    cycles = import_cycles(import_edges())
    assert not cycles, "import circles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_the_cycle_finder_names_a_circle_it_is_given() -> None:
    edges = [Edge("a", "b", 1), Edge("b", "c", 1), Edge("c", "a", 1), Edge("c", "d", 1)]
    assert import_cycles(edges) == [["a", "b", "c", "a"]]


def test_the_edge_finder_sees_imports_inside_functions_and_submodules_named_by_from_imports() -> None:
    edges = import_edges()
    run_cli = {e.target for e in edges if e.source == "coop_actors.run_cli"}
    assert "coop_actors.launcher" in run_cli  # imported inside _cmd_run only
    trace_cli = {e.target for e in edges if e.source == "coop_actors.trace.cli"}
    assert {"coop_actors.trace.explain", "coop_actors.trace.lost"} <= trace_cli  # `from coop_actors.trace import ...`


def test_the_edge_finder_resolves_relative_imports_against_the_importing_module() -> None:
    modules = {name: ROOT / "x.py" for name in ("p", "p.a", "p.q", "p.q.b", "p.q.m")}
    tree = ast.parse("from . import b\nfrom .. import a\nfrom ..q.b import thing\n")
    names = [
        n
        for node in tree.body
        if isinstance(node, ast.ImportFrom)
        for n in _imported(node, "p.q.m", ROOT / "m.py", modules)
    ]
    assert names == ["p.q.b", "p.a", "p.q.b"]


def test_world_service_and_protocol_never_import_coop_actors() -> None:
    bad = [
        f"{e.source}:{e.line} imports {e.target}"
        for e in import_edges()
        if e.source.split(".")[0] in ("world_service", "protocol") and e.target.split(".")[0] == "coop_actors"
    ]
    assert not bad, "\n".join(bad)


def test_only_protocol_transport_imports_zenoh_within_protocol() -> None:
    modules = module_files()
    bad = []
    for module, path in modules.items():
        if module.split(".")[0] != "protocol" or module.startswith("protocol.transport"):
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import | ast.ImportFrom):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
                if any(n == "zenoh" or n.startswith("zenoh.") for n in names):
                    bad.append(f"{module}:{node.lineno}")
    assert not bad, "zenoh imported outside protocol.transport: " + ", ".join(bad)


def test_no_module_is_over_400_lines_unless_its_docstring_says_why() -> None:
    offenders = []
    for module, path in module_files().items():
        text = path.read_text()
        lines = len(text.splitlines())
        if lines <= MAX_LINES:
            continue
        doc = ast.get_docstring(ast.parse(text, str(path))) or ""
        if ONE_FILE not in doc:
            offenders.append(f"{module} ({lines} lines)")
    assert not offenders, f"over {MAX_LINES} lines without saying why it is '{ONE_FILE} ...': " + ", ".join(offenders)


def test_every_name_a_package_exports_is_there_and_is_not_also_a_submodule() -> None:
    missing, shadowing = [], []
    for package in PUBLIC_PACKAGES:
        module = importlib.import_module(package)
        missing += [f"{package}.{name}" for name in module.__all__ if not hasattr(module, name)]
        # `from package import x` must mean one thing: a name that is also a submodule means two.
        submodules = {m.name for m in pkgutil.iter_modules(module.__path__)}
        shadowing += [f"{package}.{name}" for name in module.__all__ if name in submodules]
    assert not missing, "exported but not there: " + ", ".join(missing)
    assert not shadowing, "exported names that are also submodules: " + ", ".join(shadowing)


def test_importing_the_lazy_packages_loads_nothing_heavy() -> None:
    lazy = ", ".join(p for p in PUBLIC_PACKAGES if p != "coop_actors.scenarios")  # scenarios reads TOML at once
    code = f"import sys; import {lazy}; print(' '.join(m for m in {HEAVY!r} if m in sys.modules))"
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert loaded == [], f"importing {lazy} loaded {loaded}"
