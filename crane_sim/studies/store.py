"""Nothing lost: every finished case is on disk the moment it finishes, and a sweep can resume.

While a sweep into ``DIR`` runs, its finished cases live in the sibling folder ``DIR.partial/``::

    DIR.partial/
      sweep.json        what sweep this is (its fingerprint: the cases it has) and the columns
      sweep.part.csv    sweep.csv's header, then one row per finished case, appended as it finishes
      cases/<case>/     trajectory.csv and summary.json of finished cases, where they are kept

A killed sweep (Ctrl-C, SIGKILL, a lost machine) leaves ``DIR.partial/`` with every case that
finished; ``--resume`` reads it and runs only the missing cases. A row is appended only after its
case folder is complete, and a row cut short by a kill is dropped on resume (that case runs again),
so every finished row is whole. When all cases are done the final ``DIR`` is written all or nothing
and ``DIR.partial/`` is removed.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
import shutil
from pathlib import Path
from typing import Any

from crane_sim.io.folders import OutputFolderError
from crane_sim.io.results import Results
from crane_sim.io.run_folder import read_run
from crane_sim.studies.spec import Sweep, jsonable

__all__ = ["CASES_DIR", "PART_CSV", "PartStore", "case_folder_name", "cell", "partial_folder"]

PART_CSV, PART_JSON, CASES_DIR = "sweep.part.csv", "sweep.json", "cases"
PARTIAL_SUFFIX = ".partial"
FORMAT = "crane_sim sweep in progress"


def partial_folder(target: Path) -> Path:
    """Where the finished cases of a sweep into ``target`` are kept while it runs."""
    target = Path(target)
    return target.with_name(target.name + PARTIAL_SUFFIX)


def cell(value: Any) -> str:
    """A CSV cell: floats in full double precision (repr), None and non-finite as empty."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    if isinstance(value, int | str):
        return str(value)
    return json.dumps(jsonable(value), separators=(",", ":"))


def case_folder_name(case_id: str) -> str:
    """A case id as a folder name."""
    return re.sub(r"[^\w.=,+-]+", "_", case_id).strip("._") or "case"


class PartStore:
    """The ``DIR.partial`` folder of a running sweep: rows and case folders as they finish.

    Attributes:
        folder: the partial folder.
        columns: sweep.csv's header.
        rows: case id -> the row's cells, for every finished case (earlier runs included).
        resumed: how many of ``rows`` an earlier, interrupted run had finished.
    """

    def __init__(self, folder: Path, columns: list[str], rows: dict[str, dict[str, str]]) -> None:
        self.folder = folder
        self.columns = columns
        self.rows = rows
        self.resumed = len(rows)
        self._case_folders: dict[str, str] = {}
        self._csv = (folder / PART_CSV).open("a", encoding="utf-8", newline="")
        self._writer = csv.writer(self._csv, lineterminator="\n")

    @classmethod
    def open(cls, folder: Path, sweep: Sweep, columns: list[str], resume: bool) -> PartStore:
        """Start ``folder`` (empty), or with ``resume`` continue the interrupted sweep kept there.

        A ``folder`` in which no case finished is started over.

        Raises:
            OutputFolderError: ``folder`` holds an interrupted sweep and ``resume`` is not set
                (nothing is deleted), it belongs to another sweep, or it is not a sweep's folder.
        """
        folder = Path(folder)
        fingerprint = sweep.fingerprint()
        kept = cls._describe(folder) if folder.exists() else None
        if kept is not None and not cls._read_rows(folder):
            # no case finished (the scheduler was unreachable, a kill before the first case
            # ended): nothing to keep or resume, so it does not stand in the way
            shutil.rmtree(folder)
            kept = None
        if kept is not None:
            if kept.get("fingerprint") != fingerprint or kept.get("columns") != columns:
                raise OutputFolderError(
                    f"{folder} holds the finished cases of another sweep (different cases or "
                    "columns): remove it to start this one, or run that sweep with --resume"
                )
            rows = cls._read_rows(folder, columns)
            if not resume:
                raise OutputFolderError(
                    f"{folder} holds {len(rows)} finished cases of this sweep, interrupted: "
                    "pass --resume to run only the missing cases, or remove the folder to start over"
                )
            store = cls(folder, columns, rows)
            return store
        (folder / CASES_DIR).mkdir(parents=True)
        description = {"format": FORMAT, "fingerprint": fingerprint, "columns": columns}
        description["sweep"] = sweep.to_dict()
        (folder / PART_JSON).write_text(json.dumps(description, indent=2) + "\n", encoding="utf-8")
        with (folder / PART_CSV).open("w", encoding="utf-8", newline="") as fh:
            csv.writer(fh, lineterminator="\n").writerow(columns)
        return cls(folder, columns, {})

    @staticmethod
    def _describe(folder: Path) -> dict[str, Any]:
        try:
            kept = json.loads((folder / PART_JSON).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            kept = None
        if not isinstance(kept, dict) or kept.get("format") != FORMAT:
            raise OutputFolderError(
                f"{folder} exists and is not the folder of an interrupted crane-sim sweep: "
                "move it away, or choose another --out"
            )
        return kept

    @staticmethod
    def _read_rows(folder: Path, columns: list[str] | None = None) -> dict[str, dict[str, str]]:
        """The whole rows of the part file (with ``columns``, or its own header when None); a last
        row cut short by a kill is cut off the file."""
        path = folder / PART_CSV
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:  # killed between sweep.json and the part file
            return {}
        if not text.endswith("\n"):
            text = text[: text.rfind("\n") + 1]
            path.write_text(text, encoding="utf-8")
        reader = csv.DictReader(io.StringIO(text))
        rows = {}
        for row in reader:
            if list(row) == (columns or reader.fieldnames) and None not in row.values():
                rows[row["case"]] = row
        return rows

    def case_folder(self, case_id: str) -> Path | None:
        """The kept trajectory.csv / summary.json folder of a finished case, or None."""
        path = self.folder / CASES_DIR / case_folder_name(case_id)
        return path if (path / "summary.json").is_file() else None

    def results(self, case_id: str) -> Results | None:
        folder = self.case_folder(case_id)
        return None if folder is None else read_run(folder)

    def append(self, row: dict[str, Any], results: Results | None = None) -> None:
        """Keep one finished case: its folder first (when given), then its row, flushed.

        A column the row lacks is left empty (a figure of another crane's input, in a sweep over
        several cranes).
        """
        case_id = str(row["case"])
        if results is not None:
            results.write(self.folder / CASES_DIR / case_folder_name(case_id))
        cells = [cell(row.get(c)) for c in self.columns]
        self._writer.writerow(cells)
        self._csv.flush()
        self.rows[case_id] = dict(zip(self.columns, cells, strict=True))

    def close(self) -> None:
        self._csv.close()

    def remove(self) -> None:
        """Delete the folder (its content is in the final sweep folder now)."""
        self.close()
        shutil.rmtree(self.folder, ignore_errors=True)
