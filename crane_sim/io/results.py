"""Results of a run: named time series (the trajectory.csv contract of DESIGN.md) and a summary.

``Results.write(dir)`` writes ``trajectory.csv`` and ``summary.json`` (and, through the writers
registered by the caller, figures and the Rerun recording) into a hidden sibling folder first and
swaps it into place only when everything succeeded (:mod:`crane_sim.io.folders`), so a failed or
killed run leaves no half-written folder and never damages an earlier one.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from crane_sim.io.folders import staged_folder
from crane_sim.io.forked import cancel_all
from crane_sim.io.json_write import dumps

LOAD_COLUMNS = ("x", "y", "z", "x_ref", "y_ref", "z_ref", "tension")
ERROR_COLUMNS = ("ex", "ey", "ez")
"""Load error e = actual − reference, closed-loop runs only."""


def trajectory_columns(coordinates: Sequence[str], inputs: Sequence[str]) -> tuple[str, ...]:
    """The columns of a crane's trajectory.csv, in order (DESIGN.md contract): t, the coordinates
    by joint name, their rates d<name>, the inputs by name, load position, reference, tension."""
    return ("t", *coordinates, *(f"d{c}" for c in coordinates), *inputs, *LOAD_COLUMNS)


def closed_loop_columns(inputs: Sequence[str]) -> tuple[str, ...]:
    """Columns a closed-loop run adds: the feedforward inputs <name>_ff and the load errors."""
    return (*(f"{name}_ff" for name in inputs), *ERROR_COLUMNS)


ROTARY_COORDINATES = ("phi", "s", "l", "theta1", "theta2")
ROTARY_INPUTS = ("M_b", "F", "M_w")
TRAJECTORY_COLUMNS = trajectory_columns(ROTARY_COORDINATES, ROTARY_INPUTS)
"""The columns of the shipped rotary crane's trajectory.csv (models/crane.urdf)."""


CSV_BLOCK_ROWS = 4096
"""Rows of trajectory.csv formatted at once (a few MiB of text)."""


@runtime_checkable
class Pending(Protocol):
    """What a writer working elsewhere (a forked process) returns: wait for it, or stop it."""

    def wait(self) -> Any: ...

    def cancel(self) -> None: ...


Writer = Callable[["Results", Path], Any]
"""Writes into a run's staging folder (e.g. :func:`crane_sim.io.plots.write_figures`); one that
works elsewhere returns a :class:`Pending`, which :meth:`Results.write` waits for after writing
its own files and cancels if anything fails. Other return values are ignored."""


@dataclass
class Results:
    """Time series of one run plus its summary.

    Attributes:
        columns: name -> array of shape (N,), in CSV order; at least
            ``trajectory_columns(coordinate_names, input_names)``.
        summary: JSON-serialisable dict (scenario, the crane's description, solver statistics,
            wall time, error maxima); ``summary["crane"]`` names the coordinates and inputs.
        extra: further arrays for figures and recordings that are not CSV columns.
    """

    columns: dict[str, np.ndarray]
    summary: dict[str, Any]
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if "crane" not in self.summary:
            raise ValueError("results need summary['crane'] (the model's coordinates and inputs)")
        expected = trajectory_columns(self.coordinate_names, self.input_names)
        missing = [c for c in expected if c not in self.columns]
        if missing:
            raise ValueError(f"results lack the contract columns {missing}")
        lengths = {name: np.shape(col) for name, col in self.columns.items()}
        if len(set(lengths.values())) != 1:
            raise ValueError(f"columns differ in length: {lengths}")

    def arrays_only(self) -> Results:
        """The same results with only the arrays of ``extra`` (no solver objects): what a writer in
        another process is sent, so that unpickling them does not import the crane model."""
        arrays = {k: v for k, v in self.extra.items() if isinstance(v, np.ndarray)}
        return Results(columns=self.columns, summary=self.summary, extra=arrays)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        """The crane's coordinates (joint names) in crane order, as in the CSV."""
        return tuple(self.summary["crane"]["coordinates"])

    @property
    def input_names(self) -> tuple[str, ...]:
        """The crane's inputs by name, as in the CSV."""
        return tuple(self.summary["crane"]["inputs"])

    @property
    def t(self) -> np.ndarray:
        """Sample times [s]."""
        return self.columns["t"]

    def table(self) -> np.ndarray:
        """All columns as one (N, n_columns) array, in CSV order."""
        return np.column_stack(list(self.columns.values()))

    def write_csv(self, path: Path) -> None:
        """Write the columns as CSV with a header row (full double precision: ``%.17g``).

        The bytes of ``np.savetxt(fmt="%.17g")``, formatted from Python floats a block of
        :data:`CSV_BLOCK_ROWS` rows at a time (a third faster than savetxt, which formats numpy
        scalars one by one; the block bounds the memory of the Python floats and text).
        """
        row = ",".join(["%.17g"] * len(self.columns)) + "\n"
        table = self.table()
        with path.open("w", encoding="utf-8") as out:
            out.write(",".join(self.columns) + "\n")
            for start in range(0, table.shape[0], CSV_BLOCK_ROWS):
                block = table[start : start + CSV_BLOCK_ROWS].tolist()
                out.write("".join(row % tuple(r) for r in block))

    def write_summary(self, path: Path) -> None:
        """Write the summary as indented JSON."""
        path.write_text(dumps(self.summary, indent=2) + "\n")

    def write(self, directory: str | Path, writers: Iterable[Writer] = ()) -> Path:
        """Write trajectory.csv, summary.json and whatever ``writers`` add, all or nothing.

        Each writer is called first; one that returns a :class:`Pending` (a writer in another
        process, which writes while this one writes the CSV) is waited for at the end, in order,
        and every one still writing is cancelled when anything fails or is interrupted.

        An existing ``directory`` is replaced only if it is empty or an earlier run folder holding
        nothing else (:func:`crane_sim.io.folders.staged_folder`); anything else raises
        OutputFolderError and is left untouched.
        """
        with staged_folder(directory, "run") as staging:
            pending: list[Pending] = []
            try:
                for writer in writers:
                    handle = writer(self, staging)
                    if isinstance(handle, Pending):  # it writes meanwhile, elsewhere
                        pending.append(handle)
                self.write_csv(staging / "trajectory.csv")
                self.write_summary(staging / "summary.json")
                for handle in pending:
                    handle.wait()
            except BaseException:  # stopped and reaped: none writes into a removed folder
                cancel_all(pending)
                raise
        return Path(directory)
