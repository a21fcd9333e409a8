"""The notebooks in notebooks/ run top to bottom on a fresh kernel, in time, and are stored clean.

Each notebook is executed in memory with nbclient (kernel "python3", working directory
notebooks/, 300 s per cell); the file on disk is never rewritten. Outputs the notebooks write go to
a temporary folder through ``CRANE_SIM_NOTEBOOK_OUT``, which the kernel inherits.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

from jupyter_client.kernelspec import KernelSpecManager, NoSuchKernel  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK_DIR = ROOT / "notebooks"
NOTEBOOKS = ("explore_crane.ipynb", "hybrid_control.ipynb")
KERNEL = "python3"
CELL_TIMEOUT_S = 300
MAX_RUN_TIME_S = 120.0
MIN_FIGURES = {"explore_crane.ipynb": 3, "hybrid_control.ipynb": 6}
"""Inline figures each notebook draws at least (a notebook that plots nothing is broken)."""


def _read(name: str):
    return nbformat.read(NOTEBOOK_DIR / name, as_version=4)


@pytest.fixture(scope="session")
def kernel_name() -> str:
    """The python3 kernelspec; installed for the user only when no python3 kernel is found."""
    try:
        KernelSpecManager().get_kernel_spec(KERNEL)
    except NoSuchKernel:
        subprocess.run([sys.executable, "-m", "ipykernel", "install", "--user"], check=True)
        KernelSpecManager().get_kernel_spec(KERNEL)
    return KERNEL


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_stored_notebook_is_clean(name: str) -> None:
    nb = _read(name)
    nbformat.validate(nb)
    assert nb.metadata.get("kernelspec", {}).get("name") == KERNEL
    dirty = [
        i
        for i, cell in enumerate(nb.cells)
        if cell.cell_type == "code" and (cell.get("outputs") or cell.get("execution_count"))
    ]
    assert not dirty, f"{name}: code cells {dirty} have outputs or execution counts; clear them"
    assert "widgets" not in nb.metadata, f"{name}: stored widget state; clear it"


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_runs(name: str, kernel_name: str, tmp_path: Path, monkeypatch) -> None:
    out = tmp_path / "out"
    monkeypatch.setenv("CRANE_SIM_NOTEBOOK_OUT", str(out))
    nb = _read(name)
    client = nbclient.NotebookClient(
        nb,
        timeout=CELL_TIMEOUT_S,
        kernel_name=kernel_name,
        resources={"metadata": {"path": str(NOTEBOOK_DIR)}},
    )
    start = time.perf_counter()
    client.execute()  # raises CellExecutionError naming the cell on any error
    elapsed = time.perf_counter() - start
    print(f"{name}: {elapsed:.1f} s")

    errors = [
        out_.get("ename")
        for cell in nb.cells
        for out_ in cell.get("outputs", [])
        if out_.output_type == "error"
    ]
    assert not errors, f"{name}: errors {errors}"
    assert elapsed < MAX_RUN_TIME_S, f"{name} took {elapsed:.1f} s (limit {MAX_RUN_TIME_S} s)"
    figures = sum(
        "image/png" in out_.get("data", {}) for cell in nb.cells for out_ in cell.get("outputs", [])
    )
    assert figures >= MIN_FIGURES[name], f"{name}: only {figures} inline figures"
    if name == "explore_crane.ipynb":
        assert (out / "explore_maneuver1_bdf4" / "recording.rrd").is_file()
