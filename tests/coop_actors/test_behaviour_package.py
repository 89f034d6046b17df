"""The behaviours package: submodules import their siblings, never the package face, and the faces export every name."""

from __future__ import annotations

import ast
from pathlib import Path

import coop_actors.behaviours as behaviours

PACKAGE = Path(behaviours.__file__).parent
FACES = ("coop_actors.behaviours",)


def test_no_behaviours_module_imports_the_package() -> None:
    bad = []
    for path in sorted(PACKAGE.glob("*.py")):
        if path.name == "__init__.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom):
                names = [node.module or ""] if node.level == 0 else [f"relative level {node.level}"]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            if any(n in FACES or n.startswith("relative") for n in names):
                bad.append(f"{path.name}:{node.lineno} imports {names[0]}")
    assert not bad, "\n".join(bad)


def test_the_package_exports_each_public_name_once_and_each_exists() -> None:
    assert len(behaviours.__all__) == len(set(behaviours.__all__))
    assert all(hasattr(behaviours, n) for n in behaviours.__all__)
