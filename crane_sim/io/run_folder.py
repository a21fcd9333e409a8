"""A run folder read back: ``trajectory.csv`` and ``summary.json`` as :class:`Results`.

What ``crane-sim compare`` overlays and a sweep's kept cases are read with; no figure code here,
so a Dask worker reading a case pulls in no matplotlib.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from crane_sim.errors import ScenarioError
from crane_sim.io.results import Results

__all__ = ["RunFolderError", "read_run"]


class RunFolderError(ScenarioError):
    """A run folder is missing, incomplete or holds files crane-sim did not write."""


def read_run(folder: str | Path) -> Results:
    """The ``trajectory.csv`` and ``summary.json`` of a run folder as :class:`Results`.

    Raises:
        RunFolderError: no such folder, a file missing, or a file that is not what crane-sim writes.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise RunFolderError(f"run folder not found: {folder}")
    csv, summary_path = folder / "trajectory.csv", folder / "summary.json"
    for path in (csv, summary_path):
        if not path.is_file():
            raise RunFolderError(f"{folder} is not a run folder: it has no {path.name}")
    try:
        with csv.open(encoding="utf-8") as fh:
            header = fh.readline().strip().split(",")
        table = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise RunFolderError(f"{folder}: cannot read the run ({exc})") from None
    if table.shape[1] != len(header) or table.shape[0] < 2:
        raise RunFolderError(
            f"{csv}: {table.shape[1]} columns under a header of {len(header)} names and "
            f"{table.shape[0]} rows; expected a trajectory.csv of crane-sim (2 rows or more)"
        )
    columns = {name: table[:, k].copy() for k, name in enumerate(header)}
    try:
        return Results(columns=columns, summary=summary)
    except ValueError as exc:
        raise RunFolderError(f"{csv}: {exc}") from None
