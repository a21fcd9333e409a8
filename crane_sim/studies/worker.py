"""One case on a worker: run its scenario, keep its figures of merit, a failure as a result.

:func:`run_case` is what the Dask workers execute. It never raises for a case that fails: a loop
that had to stop, Newton, an infeasible motion, even an unexpected exception become an outcome
with status ``failed ...`` (the report counts them by reason), so one bad case cannot stop a sweep.
Only a case that kills its worker process is seen by the engine instead (Dask's KilledWorker).

The workers are long-lived processes: each keeps what :func:`crane_sim.run` builds and caches per
process (the compiled stepper, the model) from one case to the next.
"""

from __future__ import annotations

import json
import math
import re
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from crane_sim.checks import one_line
from crane_sim.control.start import START_IMPULSE_CAUSE
from crane_sim.errors import CraneSimError
from crane_sim.io.results import Results
from crane_sim.io.scenario import Scenario

__all__ = [
    "ERROR_COLUMNS",
    "LIMIT_USE",
    "LIMIT_VIOLATION",
    "CaseOutcome",
    "CaseTask",
    "InputFigures",
    "case_figures",
    "failure_reason",
    "figure_columns",
    "input_columns",
    "inputs_in",
    "run_case",
    "violation_reason",
]

ERROR_COLUMNS = (
    "max_abs_ex_m",
    "max_abs_ey_m",
    "max_abs_ez_m",
    "max_abs_e_m",
    "final_ex_m",
    "final_ey_m",
    "final_ez_m",
    "final_abs_e_m",
)
"""The load error figures of a case [m]: max |e| per axis and of the norm, the final error per
axis and its norm (closed-loop runs; empty otherwise)."""
LIMIT_USE = "limit_use"
"""Each limit's peak use (peak / bound, from summary.json's "limits" where the scenario has
limits) as a JSON object."""
LIMIT_VIOLATION = "limit_violation"
"""The run's first limit violation as the CLI's one line names it (its cause where known: the
start impulse of a sideways initial offset), empty when every limit holds."""
_UNIT_TAGS = {"N m": "Nm", "N": "N"}
_PEAK_COLUMN = re.compile(r"^peak_abs_(?P<name>.+)_(?P<tag>Nm|N)$")


@dataclass(frozen=True)
class InputFigures:
    """The figures of merit of one input u_i, named after it and its SI unit.

    Attributes:
        name: the input's name (the crane's [crane.inputs] or the URDF's transmissions).
        unit: "N m" (a torque: a revolute joint's or a winch's) or "N" (a force).
    """

    name: str
    unit: str

    @property
    def peak_column(self) -> str:
        """``peak_abs_<name>_<unit>``: max |u_i| [unit] (the rotary crane: ``peak_abs_M_b_Nm``)."""
        return f"peak_abs_{self.name}_{_UNIT_TAGS[self.unit]}"

    @property
    def range_columns(self) -> tuple[str, str]:
        """``<name>_min_<unit>``, ``<name>_max_<unit>``: the range of u_i (a winch's holds the
        load's weight, M_w = -m g r_w at rest)."""
        tag = _UNIT_TAGS[self.unit]
        return f"{self.name}_min_{tag}", f"{self.name}_max_{tag}"


def input_columns(inputs: Sequence[InputFigures]) -> tuple[str, ...]:
    """The input columns of sweep.csv: every input's peak, then every input's min and max."""
    ranges = (column for item in inputs for column in item.range_columns)
    return (*(item.peak_column for item in inputs), *ranges)


def figure_columns(inputs: Sequence[InputFigures]) -> tuple[str, ...]:
    """The figures of merit of a sweep over cranes with ``inputs``, in sweep.csv order: the load
    errors, the inputs, the limit uses (the rotary crane's inputs give today's
    ``peak_abs_M_b_Nm``, ``peak_abs_F_N``, ``M_w_min_Nm``, ``M_w_max_Nm`` and the rest)."""
    return (*ERROR_COLUMNS, *input_columns(inputs), LIMIT_USE)


def inputs_in(columns: Iterable[str]) -> list[InputFigures]:
    """The inputs whose peak columns are among ``columns`` (a sweep.csv header), in order."""
    units = {tag: unit for unit, tag in _UNIT_TAGS.items()}
    found = (_PEAK_COLUMN.match(column) for column in columns)
    return [InputFigures(m["name"], units[m["tag"]]) for m in found if m is not None]


@dataclass(frozen=True)
class CaseTask:
    """What a worker needs for one case: its index and id, the scenario, whether to send the run."""

    index: int
    case_id: str
    scenario: Scenario
    keep_results: bool = False


@dataclass
class CaseOutcome:
    """What a worker sends back for one case.

    Attributes:
        index, case_id: of the case.
        status: "ok", "failed at t = 0.16 s: <message>" or "failed: <message>".
        failure_time: time [s] the case stopped at, or None.
        figures: figure column -> value, for the case's crane (see :func:`case_figures`).
        samples: number of time samples computed (0 if none).
        controller_step_us: p50 and p99 of the controller step [µs], or None (open loop).
        wall_time: seconds the case took on its worker.
        cpu_time: CPU seconds of the worker thread on the case (what it costs on a quiet machine).
        violation: the run's first limit violation in one line (see LIMIT_VIOLATION), or None.
        results: the run's columns and summary when asked for (keep_results), else None.
    """

    index: int
    case_id: str
    status: str
    failure_time: float | None
    figures: dict[str, Any]
    samples: int
    controller_step_us: dict[str, float] | None
    wall_time: float
    cpu_time: float = 0.0
    violation: str | None = None
    results: Results | None = None

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def _limit_use(summary: dict[str, Any]) -> str | None:
    """Each limit's peak use (peak / bound) as compact JSON, from summary["limits"] if present."""
    limits = summary.get("limits")
    checks = limits.get("checks") if isinstance(limits, dict) else None
    if not isinstance(checks, dict) or not checks:
        return None
    use = {
        str(key): float(entry["use"])
        for key, entry in checks.items()
        if isinstance(entry, dict) and isinstance(entry.get("use"), int | float)
    }
    return json.dumps(use, separators=(",", ":"), allow_nan=False) if use else None


def summary_inputs(summary: dict[str, Any]) -> list[InputFigures]:
    """The inputs of a run's crane, from its summary (none without one)."""
    crane = summary.get("crane", {}).get("inputs", {})
    return [InputFigures(name, item["unit"]) for name, item in crane.items()]


def case_figures(summary: dict[str, Any]) -> dict[str, Any]:
    """The figures of merit of a run's summary, for its crane's inputs (None where it has no such
    figure: a failed case's, the load errors of an open-loop run)."""
    inputs = summary_inputs(summary)
    out: dict[str, Any] = dict.fromkeys(figure_columns(inputs))
    loop = summary.get("closed_loop")
    if loop is not None:
        final = [loop["final_error_m"][axis] for axis in "xyz"]
        for axis, value in zip("xyz", final, strict=True):
            out[f"max_abs_e{axis}_m"] = loop["max_abs_error_m"][axis]
            out[f"final_e{axis}_m"] = value
        out["max_abs_e_m"] = loop["max_error_norm_m"]
        out["final_abs_e_m"] = math.hypot(*final)
    figures = summary.get("inputs", {})
    for item in inputs:
        low, high = item.range_columns
        out[item.peak_column] = figures.get(f"peak_abs_{item.name}")
        out[low] = figures.get(f"{item.name}_min")
        out[high] = figures.get(f"{item.name}_max")
    out[LIMIT_USE] = _limit_use(summary)
    return out


def _failure(exc: BaseException) -> tuple[str, float | None]:
    when = getattr(exc, "time", None)
    message = one_line(str(exc))
    if not isinstance(exc, CraneSimError):
        message = f"internal error {type(exc).__name__}: {message}"
    if when is None:
        return f"failed: {message}", None
    return f"failed at t = {when:.4g} s: {message}", float(when)


_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


def failure_reason(status: str) -> str:
    """The kind of a failure, for counting: the message without the time and the numbers.

    ``failed at t = 0.16 s: loop diverged at t = 0.16 s: load error |e| = 2.1 m exceeds 2 m``
    -> ``loop diverged``.
    """
    message = re.sub(r"^failed( at t = [^:]*)?: ", "", status)
    head = re.split(r" at t = |: | \(|, ", message, maxsplit=1)[0]
    return _NUMBER.sub("#", head).strip() or "failed"


_VIOLATED = re.compile(r"^limit exceeded at t = [^:]*: (?P<limit>\S+) = ")


def violation_reason(message: str) -> str:
    """The kind of a limit violation, for counting: the limit, and its cause where the run named
    it. ``limit exceeded at t = 0 s: inputs.F_y = 1.2e+04 N is above its bound 5000 N: the start
    impulse of the sideways initial offset (...)`` -> ``inputs.F_y exceeded by the start impulse
    of the sideways initial offset``."""
    match = _VIOLATED.match(message)
    reason = f"{match['limit']} exceeded" if match else "limit exceeded"
    return f"{reason} by {START_IMPULSE_CAUSE}" if START_IMPULSE_CAUSE in message else reason


def _violation(summary: dict[str, Any]) -> str | None:
    """The first limit violation of a run's summary in one line, None if every limit holds."""
    from crane_sim.plan.limits import LimitReport

    first = summary.get("limits", {}).get("first_violation")
    return None if first is None else one_line(LimitReport({}, first).message())


def dask_setup(worker: Any) -> None:
    """Preload of the embedded cluster's workers: Ctrl-C is the client's to handle.

    A Ctrl-C in the terminal reaches every process of its group, the workers too; they leave the
    shutdown to the client (which stops them at once) instead of dying with a traceback each.
    """
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_case(task: CaseTask) -> CaseOutcome:
    """Run one case (on a worker) and return its outcome; never raises for a failing case."""
    from crane_sim.runner import StoppedRunError, run

    start, cpu = time.perf_counter(), time.thread_time()
    results: Results | None = None
    failure_time: float | None = None
    status = "ok"
    try:
        results = run(task.scenario)
    except StoppedRunError as exc:  # the samples up to the failure are a result too
        results = exc.results
        status, failure_time = _failure(exc)
    except Exception as exc:  # Newton, infeasible motion, a bug: this case failed, not the sweep
        status, failure_time = _failure(exc)
    summary = results.summary if results is not None else {}
    step = summary.get("closed_loop", {}).get("controller_step_us")
    kept = None
    if task.keep_results and results is not None:  # only the columns and summary travel back
        kept = Results(columns=results.columns, summary=results.summary)
    return CaseOutcome(
        index=task.index,
        case_id=task.case_id,
        status=status,
        failure_time=failure_time,
        figures=case_figures(summary),
        samples=0 if results is None else int(np.asarray(results.t).size),
        controller_step_us=step,
        wall_time=time.perf_counter() - start,
        cpu_time=time.thread_time() - cpu,
        violation=_violation(summary),
        results=kept,
    )
