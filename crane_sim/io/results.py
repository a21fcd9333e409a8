"""Results of a run: named time series (the trajectory.csv contract of DESIGN.md) and a summary.

``Results.write(dir)`` writes ``trajectory.csv`` and ``summary.json`` (and, through the writers
registered by the caller, figures and the Rerun recording) into a hidden sibling folder first and
swaps it into place only when everything succeeded (:mod:`crane_sim.io.folders`), so a failed or
killed run leaves no half-written folder and never damages an earlier one.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from crane_sim.io.folders import staged_folder
from crane_sim.io.json_write import dumps

STATE_COLUMNS = ("phi", "s", "l", "theta1", "theta2", "dphi", "ds", "dl", "dtheta1", "dtheta2")
INPUT_COLUMNS = ("M_b", "F", "M_w")
LOAD_COLUMNS = ("x", "y", "z", "x_ref", "y_ref", "z_ref", "tension")
TRAJECTORY_COLUMNS = ("t", *STATE_COLUMNS, *INPUT_COLUMNS, *LOAD_COLUMNS)
"""Columns every trajectory.csv has, in this order (DESIGN.md contract)."""
CLOSED_LOOP_COLUMNS = ("M_b_ff", "F_ff", "M_w_ff", "ex", "ey", "ez")
"""Columns a closed-loop run adds (feedforward inputs, load error e = actual − reference)."""

Writer = Callable[["Results", Path], None]


@dataclass
class Results:
    """Time series of one run plus its summary.

    Attributes:
        columns: name -> array of shape (N,), in CSV order; at least TRAJECTORY_COLUMNS.
        summary: JSON-serialisable dict (scenario, solver statistics, wall time, error maxima).
        extra: further arrays for figures and recordings that are not CSV columns.
    """

    columns: dict[str, np.ndarray]
    summary: dict[str, Any]
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        missing = [c for c in TRAJECTORY_COLUMNS if c not in self.columns]
        if missing:
            raise ValueError(f"results lack the contract columns {missing}")
        lengths = {name: np.shape(col) for name, col in self.columns.items()}
        if len(set(lengths.values())) != 1:
            raise ValueError(f"columns differ in length: {lengths}")

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    @property
    def t(self) -> np.ndarray:
        """Sample times [s]."""
        return self.columns["t"]

    def table(self) -> np.ndarray:
        """All columns as one (N, n_columns) array, in CSV order."""
        return np.column_stack(list(self.columns.values()))

    def write_csv(self, path: Path) -> None:
        """Write the columns as CSV with a header row (full double precision)."""
        np.savetxt(
            path,
            self.table(),
            delimiter=",",
            header=",".join(self.columns),
            comments="",
            fmt="%.17g",
        )

    def write_summary(self, path: Path) -> None:
        """Write the summary as indented JSON."""
        path.write_text(dumps(self.summary, indent=2) + "\n")

    def write(self, directory: str | Path, writers: Iterable[Writer] = ()) -> Path:
        """Write trajectory.csv, summary.json and whatever ``writers`` add, all or nothing.

        An existing ``directory`` is replaced only if it is empty or an earlier run folder holding
        nothing else (:func:`crane_sim.io.folders.staged_folder`); anything else raises
        OutputFolderError and is left untouched.
        """
        with staged_folder(directory, "run") as staging:
            self.write_csv(staging / "trajectory.csv")
            for writer in writers:
                writer(self, staging)
            self.write_summary(staging / "summary.json")
        return Path(directory)
