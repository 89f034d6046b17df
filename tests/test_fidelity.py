"""FIDELITY.md's Constants table says what the code uses: every value, and every constant of the brain and world."""

from __future__ import annotations

import ast
import importlib
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import msgspec

ROOT = Path(__file__).resolve().parent.parent
REPORT = ROOT / "FIDELITY.md"
HEADER = "| Constant | Value | Where |"
TUNABLES = "coop_actors.behaviours.tunables"
# Folders whose module-level numeric constants must each have a row: the brain and the world.
COVERED = ("coop_actors/behaviours", "world_service")
ORIGINS = ("paper", "paper (value ours)", "added")


@dataclass(frozen=True, slots=True)
class Row:
    """One row of the Constants table, with its line in FIDELITY.md."""

    constant: str
    value: str
    where: str
    origin: str
    why: str
    line: int


def _cell(text: str) -> str:
    text = text.strip()
    if len(text) >= 2 and text.startswith("`") and text.endswith("`"):
        return text[1:-1]
    return text


def constants_table() -> list[Row]:
    """The rows of the table whose header starts with HEADER."""
    lines = REPORT.read_text(encoding="utf-8").splitlines()
    starts = [i for i, line in enumerate(lines) if line.startswith(HEADER)]
    assert len(starts) == 1, f"FIDELITY.md needs exactly one table headed {HEADER!r}, found {len(starts)}"
    rows: list[Row] = []
    for i in range(starts[0] + 2, len(lines)):  # past the header and its |---| line
        line = lines[i]
        if not line.startswith("|"):
            break
        cells = [_cell(c) for c in line.strip().strip("|").split("|")]
        assert len(cells) == 5, f"FIDELITY.md:{i + 1}: a Constants row has 5 cells, got {len(cells)}: {line}"
        constant, value, where, origin, why = cells
        rows.append(Row(constant, value, where, origin, why, line=i + 1))
    return rows


MISSING = object()


def resolve(module: ModuleType, dotted: str) -> object:
    """A module attribute, or a struct field's default (``Budget.ops``), by its dotted name; MISSING if none."""
    value: object = module
    for part in dotted.split("."):
        if isinstance(value, type) and issubclass(value, msgspec.Struct) and part in value.__struct_fields__:
            field = {f.name: f for f in msgspec.structs.fields(value)}[part]
            value = MISSING if field.default is msgspec.NODEFAULT else field.default
        else:
            value = getattr(value, part, MISSING)
        if value is MISSING:
            return MISSING
    return value


def numeric_constants(path: Path) -> list[str]:
    """Names assigned at module level in one source file, upper-case (a leading underscore allowed)."""
    names: list[str] = []
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        targets: list[ast.expr] = []
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, ast.AnnAssign) and node.value is not None:
            targets = [node.target]
        for target in targets:
            if isinstance(target, ast.Name) and target.id.lstrip("_").isupper():
                names.append(target.id)
    return names


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def test_the_report_has_a_constants_table_with_one_row_per_constant() -> None:
    rows = constants_table()
    assert rows, "the Constants table has no rows"
    keys = [(r.where, r.constant) for r in rows]
    twice = sorted({k for k in keys if keys.count(k) > 1})
    assert twice == [], f"constants with more than one row: {twice}"


def test_every_constant_in_the_table_has_the_value_the_code_uses() -> None:
    wrong: list[str] = []
    for row in constants_table():
        actual = resolve(importlib.import_module(row.where), row.constant)
        expected = ast.literal_eval(row.value)
        where = f"FIDELITY.md:{row.line}: {row.where}.{row.constant}"
        if actual is MISSING:
            wrong.append(f"{where} does not exist (or has no default); the table says {row.value}")
        elif type(actual) is not type(expected) or actual != expected:
            wrong.append(f"{where} is {actual!r}; the table says {row.value}")
    assert wrong == [], "\n".join(wrong)


def test_every_value_in_the_table_is_written_as_python_prints_it() -> None:
    unlike = [
        f"FIDELITY.md:{r.line}: {r.constant} written {r.value}, Python prints {ast.literal_eval(r.value)!r}"
        for r in constants_table()
        if repr(ast.literal_eval(r.value)) != r.value
    ]
    assert unlike == [], "\n".join(unlike)


def test_every_tunable_of_the_brain_has_a_row() -> None:
    tunables = importlib.import_module(TUNABLES)
    listed = {r.constant for r in constants_table() if r.where == TUNABLES}
    missing = sorted(set(tunables.__all__) - listed)
    assert missing == [], f"constants of {TUNABLES} without a row in FIDELITY.md: {missing}"
    unknown = sorted(listed - set(tunables.__all__))
    assert unknown == [], f"rows naming constants {TUNABLES} does not export: {unknown}"


def test_every_numeric_constant_of_the_brain_and_the_world_has_a_row() -> None:
    listed = {(r.where, r.constant) for r in constants_table()}
    missing: list[str] = []
    for folder in COVERED:
        for path in sorted((ROOT / folder).rglob("*.py")):
            name = module_name(path)
            module = importlib.import_module(name)
            for constant in numeric_constants(path):
                value = getattr(module, constant)
                if type(value) in (int, float) and (name, constant) not in listed:
                    missing.append(f"{name}.{constant} = {value!r}")
    assert missing == [], f"constants without a row in FIDELITY.md: {missing}"


def test_every_row_says_whether_the_paper_gives_the_constant_and_why_it_has_its_value() -> None:
    bad = [
        f"FIDELITY.md:{r.line}: {r.constant}: origin {r.origin!r}, why {r.why!r}"
        for r in constants_table()
        if r.origin not in ORIGINS or not r.why
    ]
    assert bad == [], "\n".join(bad)
