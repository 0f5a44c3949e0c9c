"""The notebooks in ``notebooks/``: each runs headless without error, and none carries outputs.

The notebooks are executed with nbclient in a fresh ``python3`` kernel whose working
directory is ``notebooks/``. ``FTP_NOTEBOOK_FAST=1`` is set in this process before the
kernel starts (the kernel inherits the environment), so the notebooks plan at small
resolutions.
"""

from __future__ import annotations

import nbformat
import pytest
from conftest import ROOT
from nbclient import NotebookClient

NOTEBOOK_DIR = ROOT / "notebooks"
NOTEBOOKS = ("01_planar3r.ipynb", "02_rmms.ipynb", "03_your_arm.ipynb")
KERNEL = "python3"
CELL_TIMEOUT_S = 120


@pytest.fixture
def fast_mode(monkeypatch: pytest.MonkeyPatch) -> None:
    """Small resolutions in the notebooks' kernel."""
    monkeypatch.setenv("FTP_NOTEBOOK_FAST", "1")


def read(name: str) -> nbformat.NotebookNode:
    return nbformat.read(NOTEBOOK_DIR / name, as_version=nbformat.NO_CONVERT)


def test_every_notebook_is_tested() -> None:
    assert sorted(p.name for p in NOTEBOOK_DIR.glob("*.ipynb")) == sorted(NOTEBOOKS)


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_runs_without_errors(name: str, fast_mode: None) -> None:
    notebook = read(name)
    client = NotebookClient(
        notebook,
        timeout=CELL_TIMEOUT_S,
        kernel_name=KERNEL,
        resources={"metadata": {"path": str(NOTEBOOK_DIR)}},
    )
    client.execute()  # raises CellExecutionError at the first failing cell
    errors = [
        f"cell {i}: {output.get('ename')}: {output.get('evalue')}"
        for i, cell in enumerate(notebook.cells)
        if cell.cell_type == "code"
        for output in cell.outputs
        if output.output_type == "error"
    ]
    assert not errors, errors


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_is_committed_without_outputs(name: str) -> None:
    notebook = read(name)
    nbformat.validate(notebook)
    code_cells = [cell for cell in notebook.cells if cell.cell_type == "code"]
    assert code_cells
    with_outputs = [i for i, cell in enumerate(code_cells) if cell.outputs]
    counted = [i for i, cell in enumerate(code_cells) if cell.execution_count is not None]
    assert not with_outputs, f"code cells {with_outputs} have outputs"
    assert not counted, f"code cells {counted} have execution counts"
