"""Every notebook under ``notebooks/`` runs top to bottom in a real Jupyter kernel, and is
committed without outputs.

Notebooks are found by themselves: a new ``.ipynb`` is tested without touching this file.
Each runs through nbclient in an IPython kernel (ipykernel) of the Python running the tests,
started from a kernel spec this module writes to a temporary Jupyter path: nothing has to be
registered on the machine, and a ``python3`` kernel the user has installed elsewhere is never
picked up by mistake. The kernel's working folder is an empty temporary one, so what a notebook
writes never lands in the repository. Outputs are not checked, errors are.

Committed notebooks carry no outputs (and no execution counts), so that a diff shows only
source. Clear them in Jupyter (Edit > Clear Outputs of All Cells) before saving, or run
``.venv/bin/python tests/test_notebooks.py --clear notebooks/NAME.ipynb``.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat", reason="needs the dev extra: pip install -e '.[dev]'")
nbclient = pytest.importorskip("nbclient", reason="needs the dev extra: pip install -e '.[dev]'")

NOTEBOOK_DIR = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(p for p in NOTEBOOK_DIR.rglob("*.ipynb") if ".ipynb_checkpoints" not in p.parts)
KERNEL = "modsoccer-tests"  # a name of our own: no installed kernel spec can shadow it
# A guard against a hung cell, not a timing check (a notebook is meant to run in < 2 min).
CELL_TIMEOUT_S = 120


def notebook_id(path: Path) -> str:
    return str(path.relative_to(NOTEBOOK_DIR))


@pytest.fixture(scope="module")
def jupyter_path(tmp_path_factory) -> Path:
    """A Jupyter data folder holding one kernel spec: this interpreter's IPython kernel."""
    root = tmp_path_factory.mktemp("jupyter")
    spec = root / "kernels" / KERNEL
    spec.mkdir(parents=True)
    kernel = {
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": f"Python ({sys.executable})",
        "language": "python",
        # A profile folder of its own: no user startup files, no history written home.
        "env": {"IPYTHONDIR": str(root / "ipython")},
    }
    (spec / "kernel.json").write_text(json.dumps(kernel))
    return root


@pytest.mark.parametrize("path", NOTEBOOKS, ids=notebook_id)
def test_notebook_runs_in_a_jupyter_kernel(path, jupyter_path, tmp_path, monkeypatch):
    monkeypatch.setenv("JUPYTER_PATH", str(jupyter_path))
    nb = nbformat.read(path, as_version=4)
    # One more cell, run last, says which Python the kernel was.
    nb.cells.append(nbformat.v4.new_code_cell("import sys; print(sys.executable)"))
    client = nbclient.NotebookClient(
        nb,
        kernel_name=KERNEL,
        timeout=CELL_TIMEOUT_S,
        resources={"metadata": {"path": str(tmp_path)}},
    )
    client.execute()  # raises CellExecutionError, with the cell's traceback, on an error
    (stream,) = nb.cells[-1].outputs
    assert stream.text.strip() == sys.executable


def uncommittable(path: Path) -> list[int]:
    """Indices of the code cells that carry outputs or execution counts.

    Raises:
        nbformat.ValidationError: The notebook is not valid nbformat 4.
        Warning: nbformat warns, e.g. of cells without ids (Jupyter adds them on save).
    """
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        nb = nbformat.read(path, as_version=4)
        nbformat.validate(nb)
    return [
        index
        for index, cell in enumerate(nb.cells)
        if cell.cell_type == "code" and (cell.outputs or cell.execution_count is not None)
    ]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=notebook_id)
def test_notebook_is_committed_without_outputs(path):
    dirty = uncommittable(path)
    assert not dirty, (
        f"{notebook_id(path)}: code cells {dirty} carry outputs or execution counts; clear "
        f"them: .venv/bin/python tests/test_notebooks.py --clear notebooks/{notebook_id(path)}"
    )


def test_outputs_are_found_and_cleared(tmp_path):
    path = tmp_path / "run.ipynb"
    cells = [nbformat.v4.new_markdown_cell("# A run"), nbformat.v4.new_code_cell("1 + 1")]
    cells[1].execution_count = 1
    cells[1].outputs = [
        nbformat.v4.new_output("execute_result", {"text/plain": "2"}, execution_count=1)
    ]
    nbformat.write(nbformat.v4.new_notebook(cells=cells), path)
    assert uncommittable(path) == [1]
    assert clear_outputs(path) and not clear_outputs(path)
    assert uncommittable(path) == []
    assert nbformat.read(path, as_version=4).cells[1].source == "1 + 1"


def test_there_is_a_notebook():
    assert NOTEBOOKS


def clear_outputs(path: Path) -> bool:
    """Drop a notebook's outputs and execution counts in place; True if it changed."""
    nb = nbformat.read(path, as_version=4)
    changed = False
    for cell in nb.cells:
        if cell.cell_type == "code" and (cell.outputs or cell.execution_count is not None):
            cell.outputs, cell.execution_count, changed = [], None, True
    if changed:
        nbformat.write(nb, path)
    return changed


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="Clear notebooks' outputs in place.")
    parser.add_argument("--clear", nargs="+", type=Path, required=True, metavar="NOTEBOOK")
    for path in parser.parse_args(argv).clear:
        print(f"{path}: {'cleared' if clear_outputs(path) else 'already clear'}")


if __name__ == "__main__":
    main()
