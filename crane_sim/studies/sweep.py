"""Parameter sweeps over a base scenario: gain studies like the paper's Figs. 7 and 10, and beyond.

A sweep file (TOML) names a base scenario and a grid of dotted scenario keys::

    name = "gain_study_fig7"                      # default: the file's stem
    description = "..."                           # default: ""
    base = "../perturbed_offset_damping.toml"     # relative to the sweep file
    components = ["ex", "ey", "ez"]               # optional: error panels of the figure
    [grid]
    "control.beta" = [5, 10, 20, 30, 50, 100]
    "plant.trolley_damping" = [0.0, 75.0]         # any key of the scenario schema

The cases are the Cartesian product of the grid in file order (the last key varies fastest). Each
case is the base scenario's :meth:`~crane_sim.io.scenario.Scenario.to_dict` with the grid keys
replaced, parsed again by :func:`~crane_sim.io.scenario.parse_scenario`: every value is validated with
the usual messages, and :func:`load_sweep` checks all cases before anything runs. Keys the base file
leaves to their defaults and that derive from other keys (``control.alpha`` = sqrt(8 β),
``control.gamma`` = α β / 32) are derived again in every case, so sweeping β keeps the paper's
critically damped gains.

:func:`run_sweep` runs the cases in local worker processes ("spawn" context: every worker imports
casadi and loads the compiled stepper itself), a case that fails (loop diverged, Newton, infeasible
motion) is a result like the others, and the results come back ordered by case, whatever the
number of workers. :func:`write_sweep` writes ``sweep.csv`` (one row of key figures per case),
``sweep.json`` (the sweep definition and the table) and ``figures/<name>.png`` (the load errors of
all cases overlaid, failed cases up to their failure), all or nothing.
"""

from __future__ import annotations

import contextlib
import csv
import itertools
import json
import math
import multiprocessing
import os
import re
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from crane_sim.checks import check_keys, one_line, show
from crane_sim.errors import CraneSimError, ScenarioError
from crane_sim.io.folders import check_output_folder, staged_folder
from crane_sim.io.results import Results
from crane_sim.io.scenario import (
    DERIVED_KEYS,
    SCENARIOS_DIR,
    Scenario,
    check_dotted_key,
    check_name_and_description,
    derived_keys,
    load_scenario,
    override_scenario,
    parse_scenario,
    read_toml,
    resolve_shipped,
)

__all__ = [
    "CSV_NAME",
    "JSON_NAME",
    "SWEEPS_DIR",
    "CaseResult",
    "Sweep",
    "SweepResult",
    "check_sweep_folder",
    "format_table",
    "load_sweep",
    "resolve_sweep",
    "run_sweep",
    "write_sweep",
]

SWEEPS_DIR = SCENARIOS_DIR / "sweeps"
"""The shipped sweep files (``scenarios/sweeps/<name>.toml`` of the repository)."""

CSV_NAME, JSON_NAME, CASES_DIR = "sweep.csv", "sweep.json", "cases"

SWEEP_KEYS = ("name", "description", "base", "components", "grid")
ERROR_COMPONENTS = ("ex", "ey", "ez")

FIGURE_COLUMNS = (
    "max_abs_ex_m",
    "max_abs_ey_m",
    "max_abs_ez_m",
    "final_ex_m",
    "final_ey_m",
    "final_ez_m",
    "max_abs_e_m",
    "peak_abs_M_b_Nm",
    "peak_abs_F_N",
    "M_w_min_Nm",
    "M_w_max_Nm",
)
"""Key figures of a case after its id, grid values, status and failure time (SI units)."""
TIMING_COLUMN = "wall_time_s"
"""The last column of sweep.csv, and the only one that differs between two runs of a sweep."""

_GREEK = {"control.beta": "β", "control.alpha": "α", "control.gamma": "γ"}


# --------------------------------------------------------------------------------------------------
# the sweep
# --------------------------------------------------------------------------------------------------


def _format_value(value: Any) -> str:
    """A grid value as it appears in case ids and labels: 10.0 -> "10", 0.25 -> "0.25"."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return value
    return json.dumps(_jsonable(value), separators=(",", ":"), ensure_ascii=False)


def _jsonable(obj: Any) -> Any:
    """Tuples to lists, non-finite floats to None, paths to strings (recursively)."""
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _normalise_grid(grid: Any) -> tuple[tuple[str, tuple[Any, ...]], ...]:
    items = grid.items() if isinstance(grid, Mapping) else grid
    try:
        pairs = [(key, values) for key, values in items]
    except (TypeError, ValueError):
        raise ScenarioError(
            f"grid must be a table of dotted scenario keys and lists of values, got {show(grid)}"
        ) from None
    if not pairs:
        raise ScenarioError('grid is empty: give at least one key, e.g. "control.beta" = [10, 30]')
    clean: list[tuple[str, tuple[Any, ...]]] = []
    seen: set[str] = set()
    for key, values in pairs:
        try:
            check_dotted_key(key)
        except ScenarioError as exc:
            raise ScenarioError(f"[grid] key {exc}") from None
        if key in seen:
            raise ScenarioError(f'[grid] key "{key}" is given twice')
        seen.add(key)
        if isinstance(values, str | bytes | Mapping) or not isinstance(values, Sequence):
            raise ScenarioError(
                f'[grid] "{key}" must be a list of values, e.g. "{key}" = [10, 30]; '
                f"got {show(values)}"
            )
        if not values:
            raise ScenarioError(f'[grid] "{key}" is an empty list: give at least one value')
        labels = [_format_value(v) for v in values]
        twice = sorted({label for label in labels if labels.count(label) > 1})
        if twice:
            raise ScenarioError(f'[grid] "{key}" lists {", ".join(twice)} more than once')
        clean.append((key, tuple(values)))
    return tuple(clean)


@dataclass(frozen=True)
class Sweep:
    """A base scenario and a grid of dotted scenario keys; the cases are the grid's product.

    Attributes:
        name: the sweep's name (output folder ``runs/<name>``, figure ``figures/<name>.png``).
        description: one line saying what the sweep reproduces.
        base: the scenario every case starts from.
        grid: ((dotted key, values), ...) in order; the last key varies fastest.
        components: error columns drawn in the figure, one panel each (``("ex",)`` for Fig. 10).
        derived: scenario keys re-derived in every case rather than copied from ``base``
            (default: control.alpha / control.gamma where they equal α = sqrt(8 β), γ = α β / 32;
            :func:`load_sweep` takes them from what the base file leaves out).
        source: the sweep file, or None when built in Python.
    """

    name: str
    base: Scenario
    grid: tuple[tuple[str, tuple[Any, ...]], ...]
    description: str = ""
    components: tuple[str, ...] = ERROR_COMPONENTS
    derived: tuple[str, ...] | None = None
    source: Path | None = None

    def __post_init__(self) -> None:
        check_name_and_description(self.name, self.description)
        if not isinstance(self.base, Scenario):
            raise ScenarioError(f"base must be a Scenario, got {show(self.base)}")
        object.__setattr__(self, "grid", _normalise_grid(self.grid))
        components = self.components
        if isinstance(components, str) or not isinstance(components, Sequence) or not components:
            raise ScenarioError(
                f"components must be a non-empty list of {', '.join(ERROR_COMPONENTS)}, "
                f"got {show(components)}"
            )
        for item in components:
            if item not in ERROR_COMPONENTS:
                raise ScenarioError(
                    f"components: {show(item)} is not allowed; allowed: "
                    f"{', '.join(ERROR_COMPONENTS)}"
                )
        if len(set(components)) != len(components):
            raise ScenarioError(f"components lists a column twice: {show(list(components))}")
        object.__setattr__(self, "components", tuple(components))
        derived = derived_keys(self.base) if self.derived is None else tuple(self.derived)
        object.__setattr__(self, "derived", derived)
        if self.source is not None:
            object.__setattr__(self, "source", Path(self.source))

    @property
    def keys(self) -> tuple[str, ...]:
        """The grid's dotted keys, in order."""
        return tuple(key for key, _ in self.grid)

    def __len__(self) -> int:
        return math.prod(len(values) for _, values in self.grid)

    def case_values(self) -> list[tuple[str, tuple[Any, ...]]]:
        """(case id, grid values) per case, in order; ids like ``control.beta=10``."""
        out = []
        for values in itertools.product(*(values for _, values in self.grid)):
            case_id = ",".join(
                f"{key}={_format_value(v)}" for key, v in zip(self.keys, values, strict=True)
            )
            out.append((case_id, values))
        return out

    def cases(self) -> list[tuple[str, Scenario]]:
        """(case id, validated scenario) per case, in order.

        Raises:
            ScenarioError: a grid key or value is not allowed; the message names the case and the
                key (``case control.bta=5: unknown key control.bta ...``).
        """
        out = []
        for case_id, values in self.case_values():
            try:
                chosen = dict(zip(self.keys, values, strict=True))
                scenario = override_scenario(self.base, chosen, self.derived)
            except ScenarioError as exc:
                raise ScenarioError(f"case {case_id}: {one_line(str(exc))}") from exc
            out.append((case_id, scenario))
        return out

    def to_dict(self) -> dict[str, Any]:
        """The sweep definition as plain JSON (the base scenario as its own dict)."""
        return {
            "name": self.name,
            "description": self.description,
            "source": None if self.source is None else str(self.source),
            "base": self.base.to_dict(),
            "grid": {key: _jsonable(list(values)) for key, values in self.grid},
            "components": list(self.components),
            "derived": list(self.derived or ()),
        }


def _flatten_grid(table: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """``{"control": {"beta": [...]}}`` (unquoted dotted TOML keys) -> ``[("control.beta", [...])]``."""
    out: list[tuple[str, Any]] = []
    for key, value in table.items():
        dotted = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, Mapping):
            out.extend(_flatten_grid(value, dotted))
        else:
            out.append((dotted, value))
    return out


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file, its base scenario and every case.

    Raises:
        ScenarioError: file missing or malformed, an unknown or bad key, a base scenario that is
            not valid, a grid key or value that a case rejects; the message starts with the file.
    """
    path = Path(path).expanduser()
    data = read_toml(path, "sweep")
    try:
        check_keys(data, "", SWEEP_KEYS)
        raw_base = data.get("base")
        if raw_base is None:
            raise ScenarioError(
                'base is missing: the scenario file to sweep over, e.g. base = "../wind_gust.toml"'
            )
        if not isinstance(raw_base, str) or not raw_base.strip():
            raise ScenarioError(f"base must be a path string, got {show(raw_base)}")
        base_path = Path(raw_base).expanduser()
        if not base_path.is_absolute():
            base_path = path.resolve().parent / base_path
        try:
            base = load_scenario(base_path)
        except ScenarioError as exc:
            raise ScenarioError(f"base = {raw_base!r}: {exc}") from exc
        grid = data.get("grid")
        if grid is None:
            raise ScenarioError('[grid] is missing: e.g. [grid] "control.beta" = [10, 30]')
        if not isinstance(grid, Mapping):
            raise ScenarioError(f"grid must be a table ([grid]), got {show(grid)}")
        sweep = Sweep(
            name=data.get("name", path.stem),
            description=data.get("description", ""),
            base=base,
            grid=tuple(_flatten_grid(grid)),
            components=data.get("components", ERROR_COMPONENTS),
            derived=_derived_in_file(base),
            source=path.resolve(),
        )
        sweep.cases()  # every case validated before anything runs
    except ScenarioError as exc:
        raise ScenarioError(f"{path}: {exc}") from exc
    return sweep


def _derived_in_file(base: Scenario) -> tuple[str, ...]:
    """The derived keys (control.alpha, control.gamma) that the base scenario file leaves out."""
    if base.control is None or base.source is None:
        return ()
    control = read_toml(base.source, "scenario").get("control") or {}
    return tuple(key for key in DERIVED_KEYS if key.split(".", 1)[1] not in control)


def resolve_sweep(spec: str | Path) -> Path:
    """The sweep file for ``spec``: an existing path, else a shipped sweep of that name.

    Raises:
        ScenarioError: neither a file nor a shipped sweep; the message lists the shipped ones.
    """
    return resolve_shipped(spec, SWEEPS_DIR, "sweep")


# --------------------------------------------------------------------------------------------------
# running
# --------------------------------------------------------------------------------------------------


@dataclass
class CaseResult:
    """One case of a sweep.

    Attributes:
        index: position in :meth:`Sweep.cases`.
        case_id: e.g. ``control.beta=10``.
        values: the grid values of the case.
        scenario: the case's scenario.
        status: "ok", or "failed at t = 0.16 s: <message>" (or "failed: <message>" without a time).
        failure_time: time [s] the case stopped at, or None.
        results: the run's results (partial for a stopped loop; None if nothing was computed).
        wall_time: seconds the case took in its worker (parsing included).
    """

    index: int
    case_id: str
    values: tuple[Any, ...]
    scenario: Scenario
    status: str
    failure_time: float | None
    results: Results | None
    wall_time: float

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def figures(self) -> dict[str, float | None]:
        """The key figures of FIGURE_COLUMNS (None where the run has no such figure)."""
        out: dict[str, float | None] = dict.fromkeys(FIGURE_COLUMNS)
        if self.results is None:
            return out
        summary = self.results.summary
        loop = summary.get("closed_loop")
        if loop is not None:
            for axis in "xyz":
                out[f"max_abs_e{axis}_m"] = loop["max_abs_error_m"][axis]
                out[f"final_e{axis}_m"] = loop["final_error_m"][axis]
            out["max_abs_e_m"] = loop["max_error_norm_m"]
        inputs = summary.get("inputs", {})
        for column, name in (
            ("peak_abs_M_b_Nm", "peak_abs_M_b"),
            ("peak_abs_F_N", "peak_abs_F"),
            ("M_w_min_Nm", "M_w_min"),
            ("M_w_max_Nm", "M_w_max"),
        ):
            out[column] = inputs.get(name)
        return out

    @property
    def controller_step_us(self) -> dict[str, float] | None:
        """p50 and p99 of the controller step [µs] (closed loop only; a timing, so not in the CSV)."""
        if self.results is None:
            return None
        return self.results.summary.get("closed_loop", {}).get("controller_step_us")


@dataclass
class SweepResult:
    """All cases of a sweep, ordered by case index."""

    sweep: Sweep
    cases: list[CaseResult]
    workers: int
    wall_time: float

    @property
    def failed(self) -> list[CaseResult]:
        return [case for case in self.cases if not case.ok]

    def columns(self) -> list[str]:
        """sweep.csv's header: case, the grid keys, status, failure_time_s, figures, wall time."""
        return [
            "case",
            *self.sweep.keys,
            "status",
            "failure_time_s",
            *FIGURE_COLUMNS,
            TIMING_COLUMN,
        ]

    def rows(self) -> list[dict[str, Any]]:
        """One dict per case with the keys of :meth:`columns`."""
        rows = []
        for case in self.cases:
            row: dict[str, Any] = {"case": case.case_id}
            row.update(zip(self.sweep.keys, case.values, strict=True))
            row["status"] = case.status
            row["failure_time_s"] = case.failure_time
            row.update(case.figures())
            row[TIMING_COLUMN] = case.wall_time
            rows.append(row)
        return rows


def _failure(exc: CraneSimError) -> tuple[str, float | None]:
    when = getattr(exc, "time", None)
    message = one_line(str(exc))
    if when is None:
        return f"failed: {message}", None
    return f"failed at t = {when:.4g} s: {message}", float(when)


def _run_case(
    task: tuple[int, dict[str, Any], str, str | None],
) -> tuple[int, str, float | None, Results | None, float]:
    """Run one case (in a worker process): parse its dict, run it, keep what was computed."""
    from crane_sim.runner import StoppedRunError, run

    index, data, base_dir, source = task
    start = time.perf_counter()
    scenario = parse_scenario(
        data, Path(base_dir), data["name"], source=None if source is None else Path(source)
    )
    results: Results | None = None
    failure_time: float | None = None
    status = "ok"
    try:
        results = run(scenario)
    except StoppedRunError as exc:  # the samples up to the failure are a result too
        results = exc.results
        status, failure_time = _failure(exc)
    except CraneSimError as exc:  # Newton, infeasible motion, ...: this case failed, not the sweep
        status, failure_time = _failure(exc)
    if results is not None:  # only the columns and summary travel back
        results = Results(columns=results.columns, summary=results.summary)
    return index, status, failure_time, results, time.perf_counter() - start


def _progress_bar(total: int, desc: str, progress: bool) -> Any:
    import sys

    from tqdm import tqdm

    return tqdm(
        total=total,
        desc=desc,
        unit="case",
        leave=not sys.stderr.isatty(),
        file=sys.stderr,
        disable=not progress,
        bar_format="{desc} {bar} {n_fmt}/{total_fmt} [{elapsed}<{remaining}]{postfix}",
    )


def run_sweep(sweep: Sweep, workers: int = 1, progress: bool = False) -> SweepResult:
    """Run every case of ``sweep``; failed cases are results (status "failed at t = ...").

    Args:
        sweep: the sweep; all its cases are validated before the first one runs.
        workers: number of worker processes (at most one per case); 1 runs the cases in this
            process, one after the other. The results are the same whatever the number.
        progress: show a tqdm progress bar over the cases on stderr.

    Raises:
        ScenarioError: a case's scenario is not valid (nothing has run).
        CraneSimError: a worker process died (the message says which cases were running).
    """
    if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    cases = sweep.cases()
    values = dict(sweep.case_values())
    base_dir = str(sweep.base.source.parent if sweep.base.source is not None else Path.cwd())
    tasks = []
    for index, (_, scenario) in enumerate(cases):
        data = scenario.to_dict()
        source = data.pop("source")
        tasks.append((index, data, base_dir, source))
    workers = min(workers, len(tasks))
    outcomes: dict[int, tuple[int, str, float | None, Results | None, float]] = {}
    start = time.perf_counter()
    with _progress_bar(len(tasks), sweep.name, progress) as bar:

        def done(outcome: tuple[int, str, float | None, Results | None, float]) -> None:
            outcomes[outcome[0]] = outcome
            bar.set_postfix_str(f"{cases[outcome[0]][0]}: {outcome[1].split(':')[0]}")
            bar.update()

        if workers == 1:
            for task in tasks:
                done(_run_case(task))
        else:
            _run_in_pool(tasks, workers, done, [case_id for case_id, _ in cases])
    wall = time.perf_counter() - start
    results = []
    for index, (case_id, scenario) in enumerate(cases):
        _, status, failure_time, res, case_wall = outcomes[index]
        results.append(
            CaseResult(
                index=index,
                case_id=case_id,
                values=tuple(values[case_id]),
                scenario=scenario,
                status=status,
                failure_time=failure_time,
                results=res,
                wall_time=case_wall,
            )
        )
    return SweepResult(sweep=sweep, cases=results, workers=workers, wall_time=wall)


THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
"""Set to 1 for the worker processes unless already set (see :func:`_single_threaded_children`)."""


@contextlib.contextmanager
def _single_threaded_children() -> Iterator[None]:
    """Let processes started in this block run their BLAS single-threaded.

    N workers on N cores, each with a multi-threaded OpenBLAS, oversubscribe the cores: measured on
    2 cores, every case ran twice as slowly as alone. The variables are read when a worker loads
    its BLAS, so they are set in the environment the spawned processes inherit, then restored.
    """
    added = [name for name in THREAD_VARIABLES if name not in os.environ]
    for name in added:
        os.environ[name] = "1"
    try:
        yield
    finally:
        for name in added:
            os.environ.pop(name, None)


def _run_in_pool(tasks: list[Any], workers: int, done: Any, ids: list[str]) -> None:
    """Run ``tasks`` on a pool of spawned processes, calling ``done`` as each one finishes."""
    context = multiprocessing.get_context("spawn")  # no fork of a process holding casadi/ctypes
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context)
    pending: dict[Future[Any], int] = {}
    try:
        with _single_threaded_children():  # the workers are spawned as the tasks are submitted
            pending = {pool.submit(_run_case, task): task[0] for task in tasks}
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                pending.pop(future)
                done(future.result())
    except BrokenProcessPool as exc:
        running = ", ".join(ids[i] for i in sorted(pending.values())) or "none"
        raise CraneSimError(
            f"a sweep worker process died ({exc}); unfinished cases: {running}"
        ) from exc
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


# --------------------------------------------------------------------------------------------------
# writing
# --------------------------------------------------------------------------------------------------


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    if isinstance(value, int | str):
        return str(value)
    return json.dumps(_jsonable(value), separators=(",", ":"))


def _case_label(sweep: Sweep, case: CaseResult) -> str:
    parts = [
        f"{_GREEK.get(key, key)} = {_format_value(value)}"
        for key, value in zip(sweep.keys, case.values, strict=True)
    ]
    label = ", ".join(parts)
    if case.failure_time is not None:
        label += f" (failed at t = {case.failure_time:.3g} s)"
    elif not case.ok:
        label += " (failed)"
    return label


def _case_folder(case_id: str) -> str:
    return re.sub(r"[^\w.=,+-]+", "_", case_id).strip("._") or "case"


def check_sweep_folder(folder: str | Path) -> None:
    """Refuse to let a sweep replace anything but an earlier sweep folder (OutputFolderError)."""
    check_output_folder(folder, "sweep")


def write_table(result: SweepResult, path: Path) -> None:
    """sweep.csv: a header row and one row per case (numbers in full double precision)."""
    columns = result.columns()
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(columns)
        for row in result.rows():
            writer.writerow([_cell(row[c]) for c in columns])


def write_figure(result: SweepResult, folder: Path) -> Path | None:
    """figures/<name>.png: the load errors of every case that computed samples (None if none)."""
    from crane_sim.io.plots import write_gain_study

    components = result.sweep.components
    cases = [
        (_case_label(result.sweep, case), case.results)
        for case in result.cases
        if case.results is not None and all(c in case.results.columns for c in components)
    ]
    if not cases:
        return None
    return write_gain_study(cases, folder, _case_folder(result.sweep.name), components)


def sweep_document(result: SweepResult) -> dict[str, Any]:
    """sweep.json's content: the sweep definition, the table and per-case details."""
    cases = []
    for case, row in zip(result.cases, result.rows(), strict=True):
        entry = dict(row)
        entry["values"] = dict(zip(result.sweep.keys, case.values, strict=True))
        for key in result.sweep.keys:
            entry.pop(key)
        step = case.controller_step_us
        entry["controller_step_p50_us"] = None if step is None else step["p50"]
        entry["controller_step_p99_us"] = None if step is None else step["p99"]
        entry["samples"] = None if case.results is None else int(case.results.t.size)
        entry["scenario"] = case.scenario.to_dict()
        cases.append(entry)
    return _jsonable(
        {
            "sweep": result.sweep.to_dict(),
            "columns": result.columns(),
            "workers": result.workers,
            "wall_time_s": result.wall_time,
            "cases": cases,
        }
    )


def write_sweep(result: SweepResult, folder: str | Path, *, keep_runs: bool = False) -> Path:
    """Write sweep.csv, figures/<name>.png, sweep.json (and cases/<id>/ with ``keep_runs``).

    All or nothing: everything goes to a temporary sibling folder that replaces ``folder`` (an
    earlier sweep folder only) at the end.

    Raises:
        OutputFolderError: ``folder`` exists and is not a sweep folder.
    """
    target = Path(folder)
    with staged_folder(target, "sweep") as staging:
        write_table(result, staging / CSV_NAME)
        write_figure(result, staging)
        if keep_runs:
            used: set[str] = set()
            for case in result.cases:
                if case.results is None:
                    continue
                name = _case_folder(case.case_id)
                if name in used:
                    name = f"{name}_{case.index}"
                used.add(name)
                case.results.write(staging / CASES_DIR / name)
        text = json.dumps(sweep_document(result), indent=2, allow_nan=False, ensure_ascii=False)
        (staging / JSON_NAME).write_text(text + "\n", encoding="utf-8")
    return target


# --------------------------------------------------------------------------------------------------
# report
# --------------------------------------------------------------------------------------------------


def _mm(value: float | None) -> str:
    return "-" if value is None else f"{1e3 * value:.4g}"


def format_table(result: SweepResult, cases: Iterable[CaseResult] | None = None) -> str:
    """The sweep as a text table: case, status, max |e| and final e per axis in mm; then failures."""
    header = [
        "case",
        "status",
        "max|ex|",
        "max|ey|",
        "max|ez|",
        "final ex",
        "final ey",
        "final ez",
    ]
    rows = [header]
    chosen = list(result.cases if cases is None else cases)
    for case in chosen:
        fig = case.figures()
        status = case.status if case.ok else case.status.split(": ", 1)[0]
        rows.append(
            [
                case.case_id,
                status,
                *(_mm(fig[f"max_abs_e{a}_m"]) for a in "xyz"),
                *(_mm(fig[f"final_e{a}_m"]) for a in "xyz"),
            ]
        )
    widths = [max(len(row[k]) for row in rows) for k in range(len(header))]
    lines = []
    for number, row in enumerate(rows):
        cells = [row[0].ljust(widths[0]), row[1].ljust(widths[1])]
        cells += [cell.rjust(width) for cell, width in zip(row[2:], widths[2:], strict=True)]
        line = "  ".join(cells).rstrip()
        lines.append(line + ("   [mm]" if number == 0 else ""))
    failed = [case for case in chosen if not case.ok]
    if failed:
        lines.append("failures:")
        lines.extend(f"  {case.case_id}: {case.status}" for case in failed)
    return "\n".join(lines)
