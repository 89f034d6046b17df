"""The behaviours package: submodules import their siblings, never the package face, and the faces export every name."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import coop_actors.behaviours as behaviours
import coop_actors.behaviours.types as types_face

PACKAGE = Path(behaviours.__file__).parent
ROOMS = ("tunables", "persona", "memory", "context")
FACES = ("coop_actors.behaviours", "coop_actors.behaviours.types")


def test_no_behaviours_module_imports_the_package_or_the_types_face() -> None:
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


def test_the_types_face_still_offers_every_name_of_the_rooms() -> None:
    names = [n for room in ROOMS for n in importlib.import_module(f"coop_actors.behaviours.{room}").__all__]
    assert len(names) == len(set(names))
    assert sorted(types_face.__all__) == sorted(names)
    assert all(hasattr(types_face, n) for n in names)
