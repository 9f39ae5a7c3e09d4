"""The package is typed (PEP 561: ``py.typed``), and its public faces type-check: mypy reads a user's script that
goes through them (``typing_face.py`` beside this file), and finds the errors of a script that misuses them.

The faces that load their names lazily (PEP 562) have a stub, ``__init__.pyi``, that names the same objects for type
checkers; a test keeps each stub equal to its ``_EXPORTS``. After adding an export, rewrite the stubs with
``python tests/architecture/test_typing.py --write``.
"""

from __future__ import annotations

import ast
import importlib
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
PACKAGE = ROOT / "damadics_bench"
#: The package faces whose names load lazily, each with a stub beside its __init__.py.
LAZY_FACES = ("damadics_bench", "damadics_bench.calibrate", "damadics_bench.evaluate", "damadics_bench.simulate")
#: mypy on the user's script only: the library's modules are read for their signatures (errors inside them are not
#: the user's), every function the script calls must be annotated, and no cache is left in the repository.
MYPY = [sys.executable, "-m", "mypy", "--follow-imports=silent", "--ignore-missing-imports", "--no-incremental",
        "--disallow-untyped-calls", "--warn-unused-ignores", "--no-error-summary", "--hide-error-context",
        "--cache-dir=/dev/null"]


def _stub_path(face: str) -> Path:
    return PACKAGE.joinpath(*face.split(".")[1:], "__init__.pyi")


def stub_text(face: str) -> str:
    """The stub of a lazy face, written from its ``_EXPORTS``."""
    exports = importlib.import_module(face)._EXPORTS
    by_module: dict[str, list[str]] = {}
    for name, (module, attribute) in sorted(exports.items()):
        by_module.setdefault(module, []).append(attribute if attribute == name else f"{attribute} as {name}")
    lines = [f'"""Names of ``{face}`` for type checkers: the module loads them lazily (written by '
             f'tests/architecture/test_typing.py)."""', ""]
    lines += [f"from {module} import {', '.join(f'{n} as {n}' if ' as ' not in n else n for n in names)}"
              for module, names in sorted(by_module.items())]
    if face == "damadics_bench":
        lines += ["", "__version__: str"]
    lines += ["", f"__all__ = {sorted(exports)!r}", ""]
    return "\n".join(lines)


def _stub_names(path: Path) -> dict[str, tuple[str, str]]:
    names = {}
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom):
            for alias in node.names:
                names[alias.asname or alias.name] = ("." * node.level + (node.module or ""), alias.name)
    return names


def test_the_package_is_marked_typed():
    assert (PACKAGE / "py.typed").is_file()
    text = (ROOT / "pyproject.toml").read_text()
    assert '"damadics_bench" = ["py.typed", "*.pyi", "*/*.pyi"]' in text  # shipped as package data


@pytest.mark.parametrize("face", LAZY_FACES)
def test_each_lazy_face_has_a_stub_naming_its_exports(face):
    stub = _stub_path(face)
    assert stub.is_file(), f"{stub} is missing: python tests/architecture/test_typing.py --write"
    exports = importlib.import_module(face)._EXPORTS
    assert _stub_names(stub) == exports, f"{stub} is out of date: python tests/architecture/test_typing.py --write"


#: A script that misuses the public faces: mypy must report lines 4, 5 and 6.
MISUSE = (
    "from damadics_bench.dataset import plan_hidden\n"
    "from damadics_bench.evaluate import evaluate_lineup\n"
    "from damadics_bench.scenario.versions import resolve\n"
    "plan = plan_hidden('out', secret_seed='seven')\n"       # a string for an int
    "evaluate_lineup(['a.py'], 'data', 'train', out_dir=3)\n"  # an int for a folder
    "version: int = resolve('step1')\n"                    # a SuiteVersion, not an int
)


@pytest.fixture(scope="module")
def mypy_run(tmp_path_factory) -> tuple[subprocess.CompletedProcess, Path, Path]:
    """mypy once over both scripts, the good one and the misuse (it checks each file on its own, and names the file
    on every line it reports; one run instead of two saves a start of mypy and a reading of the library)."""
    if shutil.which("mypy") is None and importlib.util.find_spec("mypy") is None:
        pytest.fail("mypy is not installed: pip install -e '.[dev]'")
    good = HERE / "typing_face.py"
    misuse = tmp_path_factory.mktemp("typing") / "misuse.py"
    misuse.write_text(MISUSE)
    res = subprocess.run([*MYPY, str(good), str(misuse)], capture_output=True, text=True, cwd=ROOT)
    return res, good, misuse


def _lines_of(res: subprocess.CompletedProcess, script: Path) -> list[str]:
    """What mypy said about ``script`` (it names the file as given, or relative to the working folder)."""
    names = {str(script), str(script.relative_to(ROOT)) if script.is_relative_to(ROOT) else str(script)}
    return [line for line in res.stdout.splitlines() if line.split(":")[0] in names]


@pytest.mark.slow
def test_a_script_through_the_public_faces_type_checks(mypy_run):
    res, good, misuse = mypy_run
    # the only words of the run are about the misuse: nothing about this script, no crash, no usage error
    assert res.returncode in (0, 1) and res.stderr == "", res.stdout + res.stderr
    assert _lines_of(res, good) == [], res.stdout
    assert all(line.split(":")[0] == str(misuse) for line in res.stdout.splitlines()), res.stdout


@pytest.mark.slow
def test_mypy_finds_a_misuse_of_the_public_faces(mypy_run):
    res, _, misuse = mypy_run
    lines = [line for line in _lines_of(res, misuse) if ": error:" in line]
    assert res.returncode == 1 and [line.split(":")[1] for line in lines] == ["4", "5", "6"], res.stdout


if __name__ == "__main__":  # maintenance: rewrite the stubs of the lazy faces
    if sys.argv[1:] == ["--write"]:
        sys.path.insert(0, str(ROOT))
        for face in LAZY_FACES:
            _stub_path(face).write_text(stub_text(face))
            print(_stub_path(face))
    else:
        sys.exit("usage: python tests/architecture/test_typing.py --write")
