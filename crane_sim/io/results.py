"""Results of a run: named time series (the trajectory.csv contract of DESIGN.md) and a summary.

``Results.write(dir)`` writes ``trajectory.csv`` and ``summary.json`` (and, through the writers
registered by the caller, figures and the Rerun recording) into a temporary sibling folder first and
moves it into place only when everything succeeded, so a failed run leaves no half-written folder.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from crane_sim.errors import CraneSimError

STATE_COLUMNS = ("phi", "s", "l", "theta1", "theta2", "dphi", "ds", "dl", "dtheta1", "dtheta2")
INPUT_COLUMNS = ("M_b", "F", "M_w")
LOAD_COLUMNS = ("x", "y", "z", "x_ref", "y_ref", "z_ref", "tension")
TRAJECTORY_COLUMNS = ("t", *STATE_COLUMNS, *INPUT_COLUMNS, *LOAD_COLUMNS)
"""Columns every trajectory.csv has, in this order (DESIGN.md contract)."""
CLOSED_LOOP_COLUMNS = ("M_b_ff", "F_ff", "M_w_ff", "ex", "ey", "ez")
"""Columns a closed-loop run adds (feedforward inputs, load error e = actual − reference)."""

Writer = Callable[["Results", Path], None]

RUN_FILES = frozenset({"trajectory.csv", "summary.json", "figures", "recording.rrd"})
"""What a run folder holds; only such a folder (or an empty one) may be replaced by a new run."""


class OutputFolderError(CraneSimError):
    """The output folder cannot be used: a file, the current folder, or not an earlier output."""


def check_replaceable(folder: str | Path, files: frozenset[str], marker: str, what: str) -> None:
    """Refuse to let an output replace anything but an earlier output of its kind.

    ``folder`` may be missing, empty, or hold only ``files`` including ``marker`` (an earlier
    ``what`` folder). It may not be a file, the current folder or one that contains it.
    """
    folder = Path(folder)
    if not folder.exists():
        if folder.parent.exists() and not folder.parent.is_dir():
            raise OutputFolderError(f"output folder {folder}: {folder.parent} is a file")
        return
    if not folder.is_dir():
        raise OutputFolderError(f"output folder {folder}: a file of that name exists")
    resolved, cwd = folder.resolve(), Path.cwd().resolve()
    if resolved == cwd or resolved in cwd.parents:
        raise OutputFolderError(
            f"output folder {folder}: refusing to replace the current folder or one that contains it"
        )
    entries = {p.name for p in folder.iterdir()}
    if entries and (marker not in entries or not entries <= files):
        others = ", ".join(sorted(entries - files)) or f"no {marker}"
        raise OutputFolderError(
            f"output folder {folder} exists and is not a crane-sim {what} folder ({others}); "
            f"a {what} replaces its output folder, so choose another folder or empty this one"
        )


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
        path.write_text(json.dumps(self.summary, indent=2, allow_nan=False) + "\n")

    def write(self, directory: str | Path, writers: Iterable[Writer] = ()) -> Path:
        """Write trajectory.csv, summary.json and whatever ``writers`` add, all or nothing.

        An existing ``directory`` is replaced only if it is empty or an earlier run folder;
        anything else raises OutputFolderError and is left untouched.
        """
        check_replaceable(directory, RUN_FILES, "summary.json", "run")
        with staged_folder(directory) as staging:
            self.write_csv(staging / "trajectory.csv")
            for writer in writers:
                writer(self, staging)
            self.write_summary(staging / "summary.json")
        return Path(directory)


@contextmanager
def staged_folder(directory: str | Path) -> Iterator[Path]:
    """A temporary sibling folder that replaces ``directory`` only if the block succeeds.

    So a failed write leaves neither a half-written folder nor a damaged earlier one.
    """
    target = Path(directory)
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    umask = os.umask(0)
    os.umask(umask)
    staging.chmod(0o777 & ~umask)  # mkdtemp makes it private; an output folder is an ordinary one
    try:
        yield staging
        if target.exists():
            shutil.rmtree(target)
        staging.rename(target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
