"""Run a sweep and write its folder: the public entry of crane_sim.studies.

:func:`run_sweep` validates every case, runs the missing ones on Dask (an embedded LocalCluster or
the user's scheduler), keeps each finished case on disk as it finishes (:mod:`.store`), and, with an
output folder, writes it all or nothing at the end::

    DIR/
      sweep.csv                     a row per case (columns below), in case order
      sweep.json                    the sweep definition, the columns, the statistics of the report
      figures/<name>.png            grids of up to OVERLAY_MAX_CASES cases: load errors overlaid
      figures/<name>_distributions.png  Monte Carlo or larger sweeps: CDF per figure of merit
      worst_case.toml               the worst case as a runnable scenario
      cases/<case>/                 with keep_runs: each case's trajectory.csv and summary.json

sweep.csv's columns: ``case``, the grid keys, the sampled keys (a vector key as ``key[0]``,
``key[1]``, ...), ``status`` ("ok" / "failed at t = ... s: ..."), ``failure_time_s``,
``limit_violation`` (the run's first limit violation as the CLI names it, with its cause where
known, e.g. the start impulse of a sideways initial offset; empty when every limit holds), the
figures of merit (:func:`~crane_sim.studies.worker.figure_columns`: the load errors, then per input
of the crane(s) ``peak_abs_<input>_<unit>`` and ``<input>_min_<unit>``, ``<input>_max_<unit>`` —
the rotary crane's ``peak_abs_M_b_Nm``, ``peak_abs_F_N``, ``M_w_min_Nm``, ... —, ``limit_use``),
``samples``, then the timings (controller step p50 / p99 in µs, the case's CPU and wall time on
its worker): every column but the timings is the same, bit for bit, however and wherever the
sweep ran.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from crane_sim.checks import one_line
from crane_sim.errors import CraneSimError
from crane_sim.io.folders import check_output_folder, claim_folder, staged_folder
from crane_sim.io.results import Results
from crane_sim.io.scenario import Scenario
from crane_sim.studies.cases import (
    Case,
    case_scenario,
    iter_cases,
    sweep_inputs,
    validate_cases,
)
from crane_sim.studies.engine import ClusterError, dask_cluster, run_cases
from crane_sim.studies.report import (
    Row,
    format_failures,
    format_percentiles,
    format_violations,
    report_document,
    worst_row,
)
from crane_sim.studies.spec import Sweep, format_value, jsonable
from crane_sim.studies.store import (
    CASES_DIR,
    PARTIAL_SUFFIX,
    PartStore,
    case_folder_name,
    partial_folder,
)
from crane_sim.studies.worker import (
    ERROR_COLUMNS,
    LIMIT_USE,
    LIMIT_VIOLATION,
    CaseOutcome,
    CaseTask,
    figure_columns,
    input_columns,
    inputs_in,
)

__all__ = [
    "CSV_NAME",
    "JSON_NAME",
    "OVERLAY_MAX_CASES",
    "TIMING_COLUMNS",
    "WORST_CASE_NAME",
    "CaseResult",
    "SweepInterrupted",
    "SweepResult",
    "check_sweep_folder",
    "format_report",
    "run_sweep",
    "write_sweep",
]

CSV_NAME, JSON_NAME, WORST_CASE_NAME = "sweep.csv", "sweep.json", "worst_case.toml"
TIMING_COLUMNS = ("controller_step_p50_us", "controller_step_p99_us", "cpu_time_s", "wall_time_s")
"""The last columns of sweep.csv, and the only ones that differ between two runs of a sweep."""
OVERLAY_MAX_CASES = 12
"""Grid sweeps (no [sample]) of at most this many cases keep every run for the overlay figure of
the load errors (the paper's Figs. 7 and 10) and print a row per case; the others print and draw
the distributions of their figures of merit."""

_GREEK = {"control.beta": "β", "control.alpha": "α", "control.gamma": "γ"}


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM) stopped the sweep; the finished cases are kept for ``--resume``.

    Attributes:
        finished, total: cases finished (earlier runs included) and in the sweep.
        kept: the folder that keeps them, or None (no output folder).
    """

    def __init__(self, finished: int, total: int, kept: Path | None) -> None:
        super().__init__(f"interrupted: {finished} of {total} cases finished")
        self.finished, self.total, self.kept = finished, total, kept


@dataclass
class CaseResult:
    """One case of a finished sweep.

    Attributes:
        index, case_id, values: the case (see :class:`~crane_sim.studies.cases.Case`).
        row: its sweep.csv row, as written (cells as strings).
        results: the run's results for a small grid (see OVERLAY_MAX_CASES), else None.
    """

    index: int
    case_id: str
    values: dict[str, Any]
    row: Row
    results: Results | None

    @property
    def status(self) -> str:
        return self.row["status"]

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def failure_time(self) -> float | None:
        cell = self.row["failure_time_s"]
        return float(cell) if cell else None

    @property
    def wall_time(self) -> float:
        return float(self.row["wall_time_s"])

    def figures(self) -> dict[str, float | str | None]:
        """Figure of merit -> value (floats; ``limit_use`` as its JSON text; None where empty)."""
        out: dict[str, float | str | None] = {}
        for column in (*ERROR_COLUMNS, *input_columns(inputs_in(self.row)), LIMIT_USE):
            cell = self.row[column]
            out[column] = None if cell == "" else (cell if column == LIMIT_USE else float(cell))
        return out


@dataclass
class SweepResult:
    """All cases of a sweep, in case order.

    Attributes:
        sweep: the sweep.
        cases: one per case.
        workers: worker threads of the cluster (0 when nothing had to run).
        wall_time: seconds of this run (not of an earlier one that was resumed).
        resumed: cases an earlier, interrupted run had finished.
        dashboard: the Dask dashboard's URL, or None.
    """

    sweep: Sweep
    cases: list[CaseResult]
    workers: int
    wall_time: float
    resumed: int = 0
    dashboard: str | None = None

    @property
    def failed(self) -> list[CaseResult]:
        return [case for case in self.cases if not case.ok]

    @property
    def rows(self) -> list[Row]:
        return [case.row for case in self.cases]

    def columns(self) -> list[str]:
        return sweep_columns(self.sweep)

    def groups(self) -> dict[str, list[Row]]:
        """Rows by grid point (label like ``β = 10``) when the sweep has both grid and sample."""
        if self.sweep.sample is None or not self.sweep.grid:
            return {"all cases": self.rows}
        groups: dict[str, list[Row]] = {}
        for case in self.cases:
            label = ", ".join(
                f"{_GREEK.get(k, k)} = {format_value(case.values[k])}" for k in self.sweep.grid_keys
            )
            groups.setdefault(label, []).append(case.row)
        return groups


def sample_columns(sweep: Sweep) -> list[str]:
    """The sampled keys as columns: ``key``, or ``key[0]``, ``key[1]``, ... for a vector key."""
    if sweep.sample is None:
        return []
    out: list[str] = []
    for dist in sweep.sample.distributions:
        out += [dist.key] if dist.size is None else [f"{dist.key}[{i}]" for i in range(dist.size)]
    return out


def sweep_columns(sweep: Sweep) -> list[str]:
    """sweep.csv's header."""
    return [
        "case",
        *sweep.grid_keys,
        *sample_columns(sweep),
        "status",
        "failure_time_s",
        LIMIT_VIOLATION,
        *figure_columns(sweep_inputs(sweep)),
        "samples",
        *TIMING_COLUMNS,
    ]


def case_row(sweep: Sweep, case: Case, outcome: CaseOutcome) -> dict[str, Any]:
    """The sweep.csv row of a finished case (values, not yet cells; the figures of its own crane's
    inputs only, another crane's input columns stay empty)."""
    row: dict[str, Any] = {"case": case.case_id}
    row.update((key, case.values[key]) for key in sweep.grid_keys)
    if sweep.sample is not None:
        for dist in sweep.sample.distributions:
            value = case.values[dist.key]
            if dist.size is None:
                row[dist.key] = value
            else:
                row.update((f"{dist.key}[{i}]", v) for i, v in enumerate(value))
    row["status"] = outcome.status
    row["failure_time_s"] = outcome.failure_time
    row[LIMIT_VIOLATION] = outcome.violation
    row.update(outcome.figures)
    row["samples"] = outcome.samples
    step = outcome.controller_step_us or {}
    row["controller_step_p50_us"] = step.get("p50")
    row["controller_step_p99_us"] = step.get("p99")
    row["cpu_time_s"] = outcome.cpu_time
    row["wall_time_s"] = outcome.wall_time
    return row


def check_sweep_folder(folder: str | Path) -> None:
    """Refuse to let a sweep replace anything but an earlier sweep folder (OutputFolderError)."""
    check_output_folder(folder, "sweep", siblings=(PARTIAL_SUFFIX,))


def _progress_bar(total: int, initial: int, desc: str, progress: bool) -> Any:
    from tqdm import tqdm

    return tqdm(
        total=total,
        initial=initial,
        desc=desc,
        unit="case",
        leave=not sys.stderr.isatty(),
        file=sys.stderr,
        disable=not progress,
        bar_format="{desc} {bar} {n_fmt}/{total_fmt} [{elapsed}<{remaining}]{postfix}",
    )


def _overlaid(sweep: Sweep) -> bool:
    """A small grid: its cases are drawn overlaid and listed one by one."""
    return sweep.sample is None and len(sweep) <= OVERLAY_MAX_CASES


def _tasks(sweep: Sweep, cases: Sequence[Case], keep: bool) -> Iterator[CaseTask]:
    for case in cases:
        yield CaseTask(case.index, case.case_id, case_scenario(sweep, case), keep)


def _complete(folder: Path | None, sweep: Sweep) -> bool:
    """True when ``folder`` already holds this sweep, finished (``--resume`` has nothing to do)."""
    if folder is None or not (folder / JSON_NAME).is_file():
        return False
    with contextlib.suppress(OSError, ValueError):
        document = json.loads((folder / JSON_NAME).read_text(encoding="utf-8"))
        return document.get("fingerprint") == sweep.fingerprint()
    return False


def run_sweep(
    sweep: Sweep,
    out: str | Path | None = None,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    keep_runs: bool = False,
    progress: bool = False,
    max_cases: int | None = None,
    say: Callable[[str], None] | None = None,
    titles: bool = False,
    figure_format: str = "png",
) -> SweepResult:
    """Run every case of ``sweep`` on Dask; failed cases are results ("failed at t = ...").

    Args:
        sweep: the sweep; all its cases are validated before the first one runs.
        out: the output folder, written at the end (all or nothing); its cases are kept in
            ``out.partial/`` while the sweep runs. None: nothing written.
        workers: processes of the embedded LocalCluster (default: the number of CPUs; never more
            than the cases to run).
        scheduler: ``tcp://host:port`` of a running Dask scheduler to use instead.
        resume: continue the interrupted sweep kept in ``out.partial/`` (only missing cases run).
        keep_runs: also write each case's trajectory.csv and summary.json to ``out/cases/``.
        progress: show a tqdm progress bar on stderr.
        max_cases: refuse sweeps of more cases (default :data:`~crane_sim.studies.cases.MAX_CASES`).
        say: receives one-line notes (the dashboard's address, what is resumed).
        titles, figure_format: of the figures (:class:`crane_sim.io.plots.FigureOptions`).

    Raises:
        ScenarioError: too many cases or a case's scenario is not valid (nothing has run).
        OutputFolderError: ``out`` is not a sweep folder, or ``out.partial`` holds an interrupted
            sweep and ``resume`` is not set.
        ClusterError: the cluster cannot be used or went away (finished cases are kept).
        SweepInterrupted: Ctrl-C; the finished cases are kept in ``out.partial/``.
    """
    say = say or (lambda text: None)
    start = time.perf_counter()
    total = validate_cases(sweep, max_cases)
    target = None if out is None else Path(out)
    if target is not None:
        check_sweep_folder(target)
        if resume and not partial_folder(target).exists() and _complete(target, sweep):
            say(f"nothing to resume: {target} holds this sweep, finished")
            return _read_finished(sweep, target)
    columns = sweep_columns(sweep)
    overlay = _overlaid(sweep)
    keep = keep_runs or overlay
    with contextlib.ExitStack() as stack:
        if target is not None:  # no other crane-sim writes there (nor in DIR.partial) meanwhile
            stack.enter_context(claim_folder(target))
        if target is None:
            scratch = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="crane_sim.")))
            store = PartStore.open(scratch / "sweep.partial", sweep, columns, resume=False)
        else:
            store = PartStore.open(partial_folder(target), sweep, columns, resume)
            stack.callback(store.close)
        if store.resumed:
            say(f"resuming: {store.resumed} of {total} cases finished earlier ({store.folder})")
        by_id = {case.case_id: case for case in iter_cases(sweep)}
        missing = [case for case in by_id.values() if case.case_id not in store.rows]
        cluster_workers, dashboard = 0, None
        if missing:
            cluster_workers, dashboard = _run_missing(
                sweep, store, missing, keep, workers, scheduler, progress, say, target
            )
        result = SweepResult(
            sweep=sweep,
            cases=[
                CaseResult(
                    case.index,
                    case.case_id,
                    case.values,
                    store.rows[case.case_id],
                    store.results(case.case_id) if overlay else None,
                )
                for case in by_id.values()
            ],
            workers=cluster_workers,
            wall_time=time.perf_counter() - start,
            resumed=store.resumed,
            dashboard=dashboard,
        )
        if target is not None:
            kept = store.folder / CASES_DIR if keep_runs else None
            write_sweep(result, target, kept_cases=kept, titles=titles, figure_format=figure_format)
            store.remove()
    return result


def _run_missing(
    sweep: Sweep,
    store: PartStore,
    missing: list[Case],
    keep: bool,
    workers: int | None,
    scheduler: str | None,
    progress: bool,
    say: Callable[[str], None],
    target: Path | None,
) -> tuple[int, str | None]:
    """Run the ``missing`` cases, appending each to ``store``; (worker threads, dashboard URL)."""
    total = len(sweep)
    by_index = {case.index: case for case in missing}
    processes = min(workers or os.cpu_count() or 1, len(missing))  # no idle workers to start
    try:
        with dask_cluster(processes, scheduler) as cluster:
            where = "embedded LocalCluster" if cluster.embedded else "Dask scheduler"
            say(
                f"{where} at {cluster.address}, {cluster.workers} worker"
                f"{'s' if cluster.workers != 1 else ''}; dashboard: "
                f"{cluster.dashboard or 'not available (needs bokeh)'}"
            )
            with _progress_bar(total, len(store.rows), sweep.name, progress) as bar:

                def done(outcome: CaseOutcome) -> None:
                    case = by_index[outcome.index]
                    store.append(case_row(sweep, case, outcome), outcome.results if keep else None)
                    bar.set_postfix_str(f"{case.case_id}: {outcome.status.split(':')[0]}")
                    bar.update()

                tasks = _tasks(sweep, missing, keep)
                run_cases(cluster, tasks, done, f"{sweep.name}-{sweep.fingerprint()}")
            return cluster.workers, cluster.dashboard
    except KeyboardInterrupt:
        raise SweepInterrupted(len(store.rows), total, store.folder if target else None) from None
    except CraneSimError as exc:
        if not store.rows:  # nothing finished (e.g. no scheduler there): nothing kept to resume
            store.remove()
            raise
        if target is None:
            raise
        raise ClusterError(
            f"{one_line(str(exc))}; the {len(store.rows)} finished cases are kept in "
            f"{store.folder}: run again with --resume to complete the sweep"
        ) from exc


def _read_finished(sweep: Sweep, folder: Path) -> SweepResult:
    """The SweepResult of a finished sweep folder (its sweep.csv)."""
    import csv

    with (folder / CSV_NAME).open(encoding="utf-8", newline="") as fh:
        rows = {row["case"]: row for row in csv.DictReader(fh)}
    cases = [
        CaseResult(case.index, case.case_id, case.values, rows[case.case_id], None)
        for case in iter_cases(sweep)
    ]
    return SweepResult(sweep=sweep, cases=cases, workers=0, wall_time=0.0, resumed=len(cases))


# --------------------------------------------------------------------------------------------------
# writing
# --------------------------------------------------------------------------------------------------


def _case_label(sweep: Sweep, case: CaseResult) -> str:
    parts = [
        f"{_GREEK.get(key, key)} = {format_value(case.values[key])}" for key in sweep.grid_keys
    ]
    if case.values and sweep.sample is not None:
        parts.append(case.case_id.rsplit(",", 1)[-1])
    label = ", ".join(parts)
    if case.failure_time is not None:
        label += f" (failed at t = {case.failure_time:.3g} s)"
    elif not case.ok:
        label += " (failed)"
    return label


def write_overlay(
    result: SweepResult, folder: Path, titles: bool = False, figure_format: str = "png"
) -> Path | None:
    """figures/<name>.png: the load errors of every case with kept results (None if none)."""
    from crane_sim.io.plots import FigureOptions, write_gain_study

    components = result.sweep.components
    cases = [
        (_case_label(result.sweep, case), case.results)
        for case in result.cases
        if case.results is not None and all(c in case.results.columns for c in components)
    ]
    if not cases:
        return None
    options = FigureOptions(titles=titles, file_format=figure_format)
    name = case_folder_name(result.sweep.name)
    return write_gain_study(cases, folder, name, components, options)


def worst_scenario(result: SweepResult) -> tuple[CaseResult, Scenario] | None:
    """The worst case (see :func:`~crane_sim.studies.report.worst_row`) and its scenario."""
    row = worst_row(result.rows)
    if row is None:
        return None
    case = next(c for c in result.cases if c.case_id == row["case"])
    scenario = case_scenario(result.sweep, _as_case(case))
    return case, scenario


def _as_case(case: CaseResult) -> Case:
    return Case(case.index, case.case_id, case.values, 0, None)


def _write_worst_case(result: SweepResult, path: Path) -> None:
    from dataclasses import replace

    from crane_sim.io.toml_writer import write_scenario_toml

    worst = worst_scenario(result)
    if worst is None:
        return
    case, scenario = worst
    why = case.status if not case.ok else f"largest max |e| = {case.row['max_abs_e_m']} m"
    name = f"{result.sweep.name}_worst"
    scenario = replace(scenario, name=name, description=f"worst case of sweep {result.sweep.name}")
    comment = (
        f"The worst case of sweep {result.sweep.name} ({len(result.cases)} cases): case "
        f"{case.case_id}\n{why}\nrun it with: crane-sim run {path.name}"
    )
    write_scenario_toml(scenario, path, comment)


def sweep_document(result: SweepResult) -> dict[str, Any]:
    """sweep.json's content: the definition, its fingerprint, the columns and the statistics."""
    return jsonable(
        {
            "sweep": result.sweep.to_dict(),
            "fingerprint": result.sweep.fingerprint(),
            "cases": len(result.cases),
            "columns": result.columns(),
            "workers": result.workers,
            "wall_time_s": result.wall_time,
            "resumed_cases": result.resumed,
            "report": report_document(result.rows, result.groups()),
        }
    )


def write_sweep(
    result: SweepResult,
    folder: str | Path,
    *,
    kept_cases: Path | None = None,
    titles: bool = False,
    figure_format: str = "png",
) -> Path:
    """Write sweep.csv, the figures, sweep.json, worst_case.toml (and cases/ from ``kept_cases``);
    ``titles``, ``figure_format``: of the figures.

    All or nothing: everything goes to a temporary sibling folder that replaces ``folder`` (an
    earlier sweep folder only) at the end.

    Raises:
        OutputFolderError: ``folder`` exists and is not a sweep folder.
    """
    import csv
    import shutil

    from crane_sim.studies.figures import write_distributions

    target = Path(folder)
    columns = result.columns()
    with staged_folder(target, "sweep") as staging:
        with (staging / CSV_NAME).open("w", newline="", encoding="utf-8") as fh:
            writer = csv.writer(fh, lineterminator="\n")
            writer.writerow(columns)
            writer.writerows([case.row[c] for c in columns] for case in result.cases)
        if _overlaid(result.sweep):
            write_overlay(result, staging, titles, figure_format)
        else:
            name = case_folder_name(result.sweep.name)
            write_distributions(result.groups(), staging, name, titles, figure_format)
        _write_worst_case(result, staging / WORST_CASE_NAME)
        if kept_cases is not None and kept_cases.is_dir():
            shutil.copytree(kept_cases, staging / CASES_DIR)
        text = json.dumps(sweep_document(result), indent=2, allow_nan=False, ensure_ascii=False)
        (staging / JSON_NAME).write_text(text + "\n", encoding="utf-8")
    return target


# --------------------------------------------------------------------------------------------------
# report
# --------------------------------------------------------------------------------------------------


def _mm(cell: str) -> str:
    return "-" if cell == "" else f"{1e3 * float(cell):.4g}"


def format_cases(result: SweepResult) -> str:
    """A row per case: status, max |e| and final e per axis in mm."""
    header = ["case", "status", "max|ex|", "max|ey|", "max|ez|", "final ex", "final ey", "final ez"]
    rows = [header]
    for case in result.cases:
        status = case.status if case.ok else case.status.split(": ", 1)[0]
        row = case.row
        rows.append(
            [
                case.case_id,
                status,
                *(_mm(row[f"max_abs_e{a}_m"]) for a in "xyz"),
                *(_mm(row[f"final_e{a}_m"]) for a in "xyz"),
            ]
        )
    widths = [max(len(row[k]) for row in rows) for k in range(len(header))]
    lines = []
    for number, row in enumerate(rows):
        cells = [row[0].ljust(widths[0]), row[1].ljust(widths[1])]
        cells += [cell.rjust(width) for cell, width in zip(row[2:], widths[2:], strict=True)]
        line = "  ".join(cells).rstrip()
        lines.append(line + ("   [mm]" if number == 0 else ""))
    return "\n".join(lines)


def format_report(result: SweepResult) -> str:
    """The sweep's text report: a row per case (small sweeps) or the percentile tables, failures."""
    parts = []
    if _overlaid(result.sweep):
        parts.append(format_cases(result))
    else:
        groups = result.groups()
        for label, rows in groups.items():
            title = f"{label} ({len(rows)} cases):" if len(groups) > 1 else ""
            parts.append(format_percentiles(rows, title))
    parts.append(format_failures(result.rows))
    parts.append(format_violations(result.rows))
    return "\n".join(parts)
