"""Shared fixtures: the paper's crane and its two maneuvers (section 6.2)."""

from __future__ import annotations

import numpy as np
import pytest

from crane_sim.inverse.flatness import FlatnessSolver
from crane_sim.model.crane import CraneModel
from crane_sim.plan.paths import make_path

PAPER_START = (5.0, 0.0, -5.0)
PAPER_TARGET = (-2.0, 2.0, -2.0)
MANEUVERS = {"maneuver1": "cylindrical", "maneuver2": "line"}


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
