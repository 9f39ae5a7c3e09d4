"""The package's imports point one way: down the layers below, never up, never sideways into another sub-package
of the same layer, and never in a cycle. Function-level imports count too (they are imports all the same)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2] / "damadics_bench"

#: The allowed order, lowest first: a module may import from its own sub-package and from lower layers only.
LAYERS = [
    {"errors", "signals"},  # the one error family, the one table of signals
    {"_jit", "_lazy", "_files", "_yaml", "_text", "_validation", "_pool", "_plot"},  # shared helpers
    {"__init__"},  # the package face: lazy names only (and __version__, which any module may read)
    {"physics", "faults"},  # the model as functions, the fault catalogue
    {"effects", "score"},  # optional model extensions; the benchmark indexes (pure functions)
    {"simulate"},  # the kernel, its input terms and time grid, the run spec and its driver
    {"measured"},  # the one reader of measured files, column maps, records and their sanity checks
    {"scenario"},  # the YAML format and its validation, suites
    {"dataset", "detect"},  # run files and suites; the detector contract and its checker
    {"evaluate", "calibrate"},  # the harness; closing the loop with measured data
    {"cli"},  # the command line, over everything
]
LAYER = {name: i for i, names in enumerate(LAYERS) for name in names}


def modules():
    """(dotted name, top-level unit, path) of every module of the package."""
    for path in sorted(ROOT.rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        dotted = ".".join(("damadics_bench",) + (parts[:-1] if parts[-1] == "__init__" else parts))
        yield dotted, parts[0] if len(parts) > 1 else parts[0], path


def _is_module(dotted: str) -> bool:
    relative = Path(*dotted.split(".")[1:])
    return (ROOT / relative).with_suffix(".py").is_file() or (ROOT / relative / "__init__.py").is_file()


def imported(dotted: str, path: Path):
    """(target module, line, at module level) for every import of a package module in ``path``."""
    package = dotted if path.name == "__init__.py" else dotted.rpartition(".")[0]
    tree = ast.parse(path.read_text())
    top = {id(n) for n in tree.body}
    # an import under `if TYPE_CHECKING:` is read by type checkers only, never run: it is no import of the code
    typing_only = {id(n) for block in ast.walk(tree) if isinstance(block, ast.If) and _is_type_checking(block.test)
                   for stmt in block.body for n in ast.walk(stmt)}
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            # `from . import x` imports module x, or attribute x of the package
            names = [target] if node.module else [f"{target}.{a.name}" if _is_module(f"{target}.{a.name}")
                                                  else target for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        for name in names:
            if name.startswith("damadics_bench"):
                yield name, node.lineno, id(node) in top


def _is_type_checking(test) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def unit_of(target: str) -> str:
    parts = target.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def test_every_unit_has_a_layer():
    assert {unit for _, unit, _ in modules()} <= set(LAYER)


def test_imports_go_down_the_layers():
    wrong = []
    for dotted, unit, path in modules():
        for target, line, _ in imported(dotted, path):
            other = unit_of(target)
            if other != unit and (LAYER[other] >= LAYER[unit]) and not (other == "__init__" and unit != "__init__"):
                wrong.append(f"{path.relative_to(ROOT.parent)}:{line} ({unit}, layer {LAYER[unit]}) imports "
                             f"{target} ({other}, layer {LAYER[other]})")
    assert not wrong, "\n".join(wrong)


def import_graph(mods) -> dict[str, set[str]]:
    """Module -> the package modules it imports, at module level or inside a function alike."""
    mods = list(mods)
    known = {dotted for dotted, _, _ in mods}
    graph = {}
    for dotted, _, path in mods:
        targets = set()
        for target, _, _at_top in imported(dotted, path):
            while target not in known and "." in target:
                target = target.rpartition(".")[0]  # `from pkg import name` names an attribute, not a module
            if target in known and target != dotted:
                targets.add(target)
        graph[dotted] = targets
    return graph


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Import cycles of ``graph``, each as the trail of modules that closes it. A package imports its own modules
    from ``__init__``; those importing the package back is not a cycle of code."""
    state, cycles = {}, []

    def visit(node, trail):
        state[node] = "open"
        for nxt in sorted(graph[node]):
            if nxt.startswith(node + ".") or node.startswith(nxt + "."):
                continue
            if state.get(nxt) == "open":
                cycles.append(trail[trail.index(nxt):] + [nxt] if nxt in trail else trail + [nxt])
            elif nxt not in state:
                visit(nxt, trail + [nxt])
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    return cycles


def test_no_import_cycle():
    assert not find_cycles(import_graph(modules())), find_cycles(import_graph(modules()))


def test_a_function_level_import_closes_a_cycle(tmp_path):
    """The cycle test sees an import inside a function: two modules that import each other, one of them only when
    a function runs, are a cycle."""
    (tmp_path / "a.py").write_text("from damadics_bench.b import g\n\ndef f():\n    return g()\n")
    (tmp_path / "b.py").write_text("def g():\n    from damadics_bench.a import f\n    return f\n")
    mods = [("damadics_bench.a", "a", tmp_path / "a.py"), ("damadics_bench.b", "b", tmp_path / "b.py")]
    assert find_cycles(import_graph(mods)) == [["damadics_bench.a", "damadics_bench.b", "damadics_bench.a"]]
    (tmp_path / "b.py").write_text("def g():\n    return 1\n")
    assert find_cycles(import_graph(mods)) == []


@pytest.mark.parametrize("module", ["damadics_bench", "damadics_bench.detect", "damadics_bench.cli"])
def test_light_modules_load_neither_numba_nor_pydantic(module):
    code = f"import sys, {module}; print(sorted(m for m in ('numba', 'pydantic') if m in sys.modules))"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "[]", res.stdout
