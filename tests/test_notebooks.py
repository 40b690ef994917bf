"""Every notebook's code runs top to bottom (outputs are not checked, errors are)."""

from __future__ import annotations

import json
import sys
import types
from pathlib import Path

import matplotlib
import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs(path, monkeypatch, tmp_path):
    matplotlib.use("Agg")
    monkeypatch.chdir(tmp_path)
    cells = json.loads(path.read_text())["cells"]
    # A real module, as Jupyter's __main__ is: dataclasses look their module up.
    module = types.ModuleType("__notebook__")
    monkeypatch.setitem(sys.modules, module.__name__, module)
    for cell in cells:
        if cell["cell_type"] == "code":
            exec(compile("".join(cell["source"]), f"{path.name}", "exec"), module.__dict__)
    import matplotlib.pyplot as plt

    plt.close("all")


def test_there_is_a_notebook():
    assert NOTEBOOKS
