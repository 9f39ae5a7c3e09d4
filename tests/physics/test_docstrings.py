"""The physics documents itself: numpydoc docstrings with units for every public function of more than three
arguments, and a nomenclature (docs/nomenclature.md) whose code names exist.

The functions are found by AST, so a new one is covered as soon as it is written. Each ``Parameters`` entry must end
with its unit in brackets (``[Pa]``, ``[-]``, ``[unit of span]``); an interval such as ``[0, 1]`` is not a unit.
The parameter sets ``p`` (ActuatorParams) and ``lp`` (LoopParams) carry no unit.
"""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

import pytest

import damadics_bench
from damadics_bench.physics.parameters import ActuatorParams
from damadics_bench.physics.process import LoopParams

REPO = Path(__file__).resolve().parents[2]
PACKAGE = Path(damadics_bench.__file__).resolve().parent
PHYSICS = PACKAGE / "physics"
NOMENCLATURE = REPO / "docs" / "nomenclature.md"

#: Arguments that are parameter sets, with the type their entry must name; they carry no unit.
PARAMETER_SETS = {"p": "ActuatorParams", "lp": "LoopParams"}
MAX_UNDOCUMENTED_ARGS = 3

_HEADER_RULE = re.compile(r"^-{3,}$")
_ENTRY = re.compile(r"^(?P<names>\w+(?:\s*,\s*\w+)*)\s*:\s*(?P<type>\S.*)$")
_UNIT_AT_END = re.compile(r"\[(?P<unit>[^\[\]]+)\]\.?$")


def _arguments(fn: ast.FunctionDef) -> list[str]:
    a = fn.args
    names = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs]
    names += [x.arg for x in (a.vararg, a.kwarg) if x is not None]
    return names


def documented_functions(folder: Path = PHYSICS) -> dict[str, tuple[list[str], str | None]]:
    """``{"module.function": (arguments, docstring)}`` of every public module-level function of ``folder/*.py``
    that takes more than three arguments."""
    found = {}
    for path in sorted(folder.glob("*.py")):
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and not node.name.startswith("_"):
                args = _arguments(node)
                if len(args) > MAX_UNDOCUMENTED_ARGS:
                    found[f"{path.stem}.{node.name}"] = (args, ast.get_docstring(node))
    return found


def sections(doc: str) -> dict[str, list[str]]:
    """numpydoc sections of a cleaned docstring: header -> the lines under its dashed rule (the summary and the
    extended description are under the key "")."""
    lines = doc.splitlines()
    out, name, i = {"": []}, "", 0
    while i < len(lines):
        if i + 1 < len(lines) and lines[i].strip() and _HEADER_RULE.match(lines[i + 1].strip()):
            name = lines[i].strip()
            out[name] = []
            i += 2
            continue
        out[name].append(lines[i])
        i += 1
    return out


def entries(lines: list[str]) -> list[tuple[list[str], str, str]]:
    """(names, type, description) of the entries of a Parameters or Returns section."""
    result = []
    for line in lines:
        if not line.strip():
            continue
        if not line[0].isspace():
            m = _ENTRY.match(line.strip())
            if m:
                names = [n.strip() for n in m["names"].split(",")]
                result.append((names, m["type"].strip(), ""))
            else:  # an unnamed entry: "float" in a Returns section
                result.append(([], line.strip(), ""))
        elif result:
            names, type_, text = result[-1]
            result[-1] = (names, type_, (text + " " + line.strip()).strip())
    return result


def unit_of(description: str) -> str | None:
    """The unit in brackets that ends an entry's description, or None (an interval like [0, 1] is no unit)."""
    m = _UNIT_AT_END.search(description.strip())
    if m is None or "," in m["unit"]:
        return None
    return m["unit"].strip()


def docstring_problems(args: list[str], doc: str | None) -> list[str]:
    """What is missing from the numpydoc docstring of a function with arguments ``args``."""
    if not doc:
        return ["no docstring"]
    problems = []
    lines = doc.splitlines()
    if not lines[0].strip() or (len(lines) > 1 and lines[1].strip()):
        problems.append("no one-line summary followed by a blank line")
    secs = sections(doc)
    if "Parameters" not in secs:
        return problems + ["no Parameters section"]
    params = entries(secs["Parameters"])
    named = [n for names, _, _ in params for n in names]
    if named != args:
        problems.append(f"Parameters names {named}, the signature {args}")
    for names, type_, text in params:
        for name in names:
            if name in PARAMETER_SETS:
                if type_ != PARAMETER_SETS[name]:
                    problems.append(f"{name} is documented as {type_!r}, not {PARAMETER_SETS[name]}")
            elif not text:
                problems.append(f"{name} has no description")
            elif unit_of(text) is None:
                problems.append(f"{name}: no unit in brackets at the end of {text!r}")
    if "Returns" not in secs:
        problems.append("no Returns section")
    else:
        returns = entries(secs["Returns"])
        if not returns:
            problems.append("empty Returns section")
        for names, type_, text in returns:
            if unit_of(text) is None:
                problems.append(f"return value {names or type_}: no unit in brackets at the end of {text!r}")
    return problems


FUNCTIONS = documented_functions()


def test_the_scan_finds_the_physics_functions():
    assert {"valve.valve_flow", "servomotor.stem_force", "backlash.play"} <= set(FUNCTIONS)


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_numpydoc_with_units(name):
    args, doc = FUNCTIONS[name]
    assert docstring_problems(args, doc) == []


# ---------------------------------------------------------------------------------------------------- nomenclature

TABLE_HEADER = ["Symbol", "Meaning", "Unit", "Code"]
_CELL_SPLIT = re.compile(r"(?<!\\)\|")
_PARAM_REF = re.compile(r"^(ActuatorParams|LoopParams)\.(\w+)$")
_DOTTED = re.compile(r"^[A-Za-z_]\w*(\.\w+)+$")
_FIELDS = {"ActuatorParams": set(ActuatorParams._fields), "LoopParams": set(LoopParams._fields)}


def _cells(line: str) -> list[str]:
    return [c.strip() for c in _CELL_SPLIT.split(line.strip().strip("|"))]


def symbol_rows(text: str) -> list[list[str]]:
    """Rows (Symbol, Meaning, Unit, Code) of every table with the nomenclature header."""
    rows, in_table = [], False
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if not line.lstrip().startswith("|"):
            in_table = False
            continue
        cells = _cells(line)
        if not in_table:
            nxt = lines[i + 1] if i + 1 < len(lines) else ""
            in_table = cells == TABLE_HEADER and set(nxt.replace("|", "").strip()) <= set("-: ")
            continue
        if set("".join(cells)) <= set("-: "):
            continue  # the rule under the header
        rows.append(cells)
    return rows


def code_names(cell: str) -> list[str]:
    return re.findall(r"`([^`]+)`", cell)


def _resolves(dotted: str) -> bool:
    """Whether ``damadics_bench.<dotted>`` is a module, or an attribute or a (NamedTuple, dataclass or pydantic)
    field reached from one."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(["damadics_bench", *parts[:cut]]))
        except ImportError:
            continue
        for i, attr in enumerate(parts[cut:], start=cut):
            last = i == len(parts) - 1
            if hasattr(obj, attr):
                obj = getattr(obj, attr)
            elif last:
                fields = set(getattr(obj, "_fields", ())) | set(getattr(obj, "__dataclass_fields__", {}))
                fields |= set(getattr(obj, "model_fields", {}))
                return attr in fields
            else:
                return False
        return True
    return False


def _is_package_path(name: str) -> bool:
    """Whether ``name`` starts with a sub-package or module of damadics_bench."""
    first = name.split(".")[0]
    return (PACKAGE / first).is_dir() or (PACKAGE / f"{first}.py").is_file()


@pytest.fixture(scope="module")
def nomenclature_rows():
    rows = symbol_rows(NOMENCLATURE.read_text(encoding="utf-8"))
    assert len(rows) >= 40, "the nomenclature tables were not found (header Symbol | Meaning | Unit | Code)"
    return rows


def test_nomenclature_rows_have_four_cells(nomenclature_rows):
    bad = [row for row in nomenclature_rows if len(row) != len(TABLE_HEADER) or not all(row[:3])]
    assert bad == []


def test_nomenclature_parameter_fields_exist(nomenclature_rows):
    refs, unknown = 0, []
    for row in nomenclature_rows:
        for name in code_names(row[-1]):
            m = _PARAM_REF.match(name)
            if m:
                refs += 1
                if m[2] not in _FIELDS[m[1]]:
                    unknown.append(f"{row[0]}: {name}")
            elif name.split(".")[0] in _FIELDS or name.startswith("p."):
                unknown.append(f"{row[0]}: {name} (write ActuatorParams.<field> or LoopParams.<field>)")
    assert unknown == []
    assert refs >= 30  # the table does name the parameter set


def test_nomenclature_code_paths_exist(nomenclature_rows):
    missing = [
        f"{row[0]}: {name}"
        for row in nomenclature_rows
        for name in code_names(row[-1])
        if _DOTTED.match(name) and not _PARAM_REF.match(name) and _is_package_path(name) and not _resolves(name)
    ]
    assert missing == []
