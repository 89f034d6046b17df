"""Built-in scenarios, shipped as TOML files beside this module."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from protocol.errors import ScenarioError
from protocol.scenario import Scenario, load_scenario

__all__ = ["builtin_names", "resolve_scenario"]


def builtin_names() -> list[str]:
    """Names of the built-in scenarios."""
    files = resources.files(__name__)
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))


def resolve_scenario(name_or_path: str) -> Scenario:
    """A built-in scenario by name, or a scenario file by path."""
    path = Path(name_or_path)
    if name_or_path.endswith(".toml") or path.exists():
        if not path.is_file():
            raise ScenarioError(f"scenario file {name_or_path!r} does not exist")
        return load_scenario(path.read_text(), str(path))
    if name_or_path not in builtin_names():
        raise ScenarioError(f"no built-in scenario named {name_or_path!r}; built-ins: {', '.join(builtin_names())}")
    text = resources.files(__name__).joinpath(f"{name_or_path}.toml").read_text()
    return load_scenario(text, name_or_path)
