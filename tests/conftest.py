"""Shared fixtures: the paper's crane and its two maneuvers (section 6.2); the order of the modules;
single-threaded BLAS."""

# ruff: noqa: E402  (the environment is set before numpy and casadi load their BLAS)
from __future__ import annotations

import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")
"""The tests' processes, and the CLI runs, notebook kernels and Dask workers they start, run their
BLAS single-threaded (as the sweeps' workers do: crane_sim.studies.engine.SINGLE_THREADED): two
xdist workers on two cores, each with a multi-threaded BLAS (numpy's, IPOPT's MUMPS), oversubscribe
the cores while OpenBLAS's idle threads spin (measured on the planner, notebook and closed-loop
modules with -n 2: 15 % more CPU). A variable already set is kept."""

import numpy as np
import pytest

from crane_sim.inverse.flatness import FlatnessSolver
from crane_sim.model.crane import CraneModel
from crane_sim.plan.paths import make_path

PAPER_START = (5.0, 0.0, -5.0)
PAPER_TARGET = (-2.0, 2.0, -2.0)
MANEUVERS = {"maneuver1": "cylindrical", "maneuver2": "line"}
SLOWEST_FIRST = (
    "test_sweep_dask.py",
    "test_notebooks.py",
    "test_codegen.py",
    "test_outputs.py",
    "test_packaging.py",
    "test_planners.py",
    "test_compiled_loop.py",
    "test_cli.py",
    "test_output_folders.py",
    "test_fuzz_scenario.py",
    "test_urdf_checks.py",
    "test_layout.py",
    "test_batched_ticks.py",
    "test_start.py",
)
"""The modules that take longest (wall time, measured with --durations), longest first.

The README's command runs the modules on two pytest-xdist workers, a module on one worker
(``--dist loadfile``, so a module's fixtures are built once), handed out in collection order
(``--no-loadscope-reorder``): the long modules go first and the many short ones fill the gaps, so
neither worker is left with one long module at the end. A module missing here just runs later."""


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Run the modules of :data:`SLOWEST_FIRST` first, in that order; the rest as collected."""
    rank = {name: k for k, name in enumerate(SLOWEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: keeps test order


@pytest.fixture(scope="session")
def crane() -> CraneModel:
    return CraneModel.from_parameters()


@pytest.fixture(scope="session")
def flat(crane: CraneModel) -> FlatnessSolver:
    return FlatnessSolver(crane)


def paper_path(kind: str):
    return make_path(kind, PAPER_START, PAPER_TARGET, 20.0, 5.0)


def time_grid(dt: float, duration: float = 20.0) -> np.ndarray:
    return np.arange(round(duration / dt) + 1) * dt


def one_error_line(stderr: str) -> str:
    """stderr must be exactly one 'error: ...' line, without a traceback."""
    assert "Traceback" not in stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("error: ")
    return lines[0]
