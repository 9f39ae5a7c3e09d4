"""matplotlib is loaded in one place (``damadics_bench._plot``): every figure of the package gets pyplot on the Agg
backend from it, and a missing matplotlib gives the same error everywhere."""

from __future__ import annotations

import ast
import sys

import pytest

from damadics_bench._plot import PlottingUnavailable, pyplot
from damadics_bench.errors import DamadicsError

from .test_layers import ROOT


def test_no_module_but_the_loader_imports_matplotlib_or_pyplot():
    found = []
    for path in sorted(ROOT.rglob("*.py")):
        if path.name == "_plot.py" and path.parent == ROOT:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            # matplotlib.colors and the like, once pyplot() has loaded matplotlib, are parts, not loaders
            found += [f"{path.relative_to(ROOT)}:{node.lineno}" for name in names
                      if name in ("matplotlib", "matplotlib.pyplot")]
    assert found == []


def test_without_matplotlib_the_loader_says_how_to_get_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # importing it now raises ImportError
    with pytest.raises(PlottingUnavailable, match=r"pip install 'damadics-bench\[plot\]'") as caught:
        pyplot()
    # one line from the CLI (a DamadicsError), and no figure for a caller that draws only when it can (ImportError)
    assert isinstance(caught.value, DamadicsError) and isinstance(caught.value, ImportError)


def test_the_loader_selects_agg():
    pytest.importorskip("matplotlib")
    plt = pyplot()
    assert plt.get_backend().lower() == "agg"
