"""What a sweep found: per figure of merit p50 / p95 / p99 / max, the failures by reason, the worst case.

Statistics are taken over the cases that ran to the end ("ok"); failed cases are counted apart
with their reason (the failure message without times and numbers, see
:func:`~crane_sim.studies.worker.failure_reason`). Percentiles are numpy's linear interpolation
between order statistics. With a [sample] and a [grid], every grid point gets its own statistics
(its samples are the distribution).
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from crane_sim.studies.worker import (
    LIMIT_USE,
    LIMIT_VIOLATION,
    failure_reason,
    inputs_in,
    violation_reason,
)

__all__ = [
    "PERCENTILES",
    "FailureCount",
    "Merit",
    "MeritStats",
    "failure_counts",
    "format_failures",
    "format_percentiles",
    "format_violations",
    "merit_stats",
    "merits",
    "violation_counts",
    "worst_row",
]

PERCENTILES = (50.0, 95.0, 99.0)
Row = dict[str, str]


def _number(text: str) -> float | None:
    return float(text) if text not in ("", None) else None


@dataclass(frozen=True)
class Merit:
    """A figure of merit of one case, from its sweep.csv row.

    Attributes:
        label: e.g. ``max |ex|``.
        unit: the unit it is shown in (e.g. ``mm``).
        value: row -> the value in that unit, or None (not computed for this case).
    """

    label: str
    unit: str
    value: Callable[[Row], float | None]


def _scaled(
    column: str, factor: float = 1.0, absolute: bool = False
) -> Callable[[Row], float | None]:
    def value(row: Row) -> float | None:
        x = _number(row.get(column, ""))
        if x is None:
            return None
        return factor * (abs(x) if absolute else x)

    return value


def _limit(key: str) -> Callable[[Row], float | None]:
    def value(row: Row) -> float | None:
        text = row.get(LIMIT_USE, "")
        return json.loads(text).get(key) if text else None

    return value


ERROR_MERITS = (
    Merit("max |ex|", "mm", _scaled("max_abs_ex_m", 1e3)),
    Merit("max |ey|", "mm", _scaled("max_abs_ey_m", 1e3)),
    Merit("max |ez|", "mm", _scaled("max_abs_ez_m", 1e3)),
    Merit("max |e|", "mm", _scaled("max_abs_e_m", 1e3)),
    Merit("final |e|", "mm", _scaled("final_abs_e_m", 1e3)),
)
"""The load errors every sweep reports (then the input peaks and, where the runs have limits,
the limit uses)."""


def merits(rows: Sequence[Row]) -> list[Merit]:
    """ERROR_MERITS, ``peak |<input>|`` for each input of the rows' crane(s) (the rotary crane:
    peak |M_b|, |F|, |M_w|), then ``use of <limit>`` (peak / bound; margin = 1 − use) for each
    limit seen."""
    inputs = inputs_in(rows[0]) if rows else []
    peaks = [
        Merit(f"peak |{i.name}|", i.unit.replace(" ", "·"), _scaled(i.peak_column)) for i in inputs
    ]
    keys: dict[str, None] = {}
    for row in rows:
        if row.get(LIMIT_USE):
            keys.update(dict.fromkeys(json.loads(row[LIMIT_USE])))
    return [*ERROR_MERITS, *peaks, *(Merit(f"use of {key}", "1", _limit(key)) for key in keys)]


@dataclass(frozen=True)
class MeritStats:
    """p50 / p95 / p99 / max of one figure of merit over the ok cases (None without any)."""

    merit: Merit
    count: int
    percentiles: tuple[float, ...] | None
    maximum: float | None
    worst_case: str | None


def merit_stats(rows: Sequence[Row], merit: Merit) -> MeritStats:
    values, ids = [], []
    for row in rows:
        if row["status"] == "ok":
            value = merit.value(row)
            if value is not None:
                values.append(value)
                ids.append(row["case"])
    if not values:
        return MeritStats(merit, 0, None, None, None)
    array = np.asarray(values)
    k = int(np.argmax(array))
    percentiles = tuple(float(p) for p in np.percentile(array, PERCENTILES))
    return MeritStats(merit, len(values), percentiles, float(array[k]), ids[k])


@dataclass(frozen=True)
class FailureCount:
    reason: str
    count: int
    first_case: str


def _counts(reasons: Sequence[tuple[str, str]]) -> list[FailureCount]:
    """(reason, case) pairs counted by reason, most frequent first (ties in order of appearance)."""
    counts: Counter[str] = Counter(reason for reason, _ in reasons)
    first: dict[str, str] = {}
    for reason, case in reasons:
        first.setdefault(reason, case)
    return [FailureCount(reason, n, first[reason]) for reason, n in counts.most_common()]


def failure_counts(rows: Sequence[Row]) -> list[FailureCount]:
    """Failed cases by reason, most frequent first (ties in order of appearance)."""
    return _counts([(failure_reason(r["status"]), r["case"]) for r in rows if r["status"] != "ok"])


def violation_counts(rows: Sequence[Row]) -> list[FailureCount]:
    """Cases that ran to the end but broke a limit, by limit and cause (the start impulse of a
    sideways initial offset, where it is that), most frequent first."""
    return _counts(
        [
            (violation_reason(row[LIMIT_VIOLATION]), row["case"])
            for row in rows
            if row["status"] == "ok" and row.get(LIMIT_VIOLATION)
        ]
    )


def _fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.4g}"


def format_percentiles(rows: Sequence[Row], title: str = "") -> str:
    """The percentile table of ``rows``: figure, unit, n, p50, p95, p99, max and the max's case."""
    header = ["figure of merit", "unit", "n", *(f"p{p:g}" for p in PERCENTILES), "max", "max at"]
    table = [header]
    for merit in merits(rows):
        stats = merit_stats(rows, merit)
        table.append(
            [
                merit.label,
                merit.unit,
                str(stats.count),
                *(_fmt(p) for p in stats.percentiles or (None,) * len(PERCENTILES)),
                _fmt(stats.maximum),
                stats.worst_case or "-",
            ]
        )
    widths = [max(len(r[k]) for r in table) for k in range(len(header))]
    lines = [title] if title else []
    for r in table:
        cells = [r[0].ljust(widths[0]), r[1].ljust(widths[1])]
        cells += [c.rjust(w) for c, w in zip(r[2:-1], widths[2:-1], strict=True)]
        cells.append(r[-1])
        lines.append("  ".join(cells).rstrip())
    return "\n".join(lines)


def _format_counts(label: str, counts: Sequence[FailureCount], cases: int) -> str:
    """``<label>: 3 of 200 (1.5 %)`` and one line per reason with its count and first case."""
    total = sum(c.count for c in counts)
    line = f"{label}: {total} of {cases} ({100.0 * total / max(cases, 1):.3g} %)"
    details = [f"  {c.count:>5}  {c.reason}  (first: {c.first_case})" for c in counts]
    return "\n".join([line, *details])


def format_failures(rows: Sequence[Row]) -> str:
    """``failed: 3 of 200 (1.5 %)`` and one line per reason with its count and first case."""
    return _format_counts("failed", failure_counts(rows), len(rows))


def format_violations(rows: Sequence[Row]) -> str:
    """``limit-violating: 3 of 200 (1.5 %)`` (cases that ran to the end but broke a limit) and
    one line per limit and cause with its count and first case."""
    return _format_counts("limit-violating", violation_counts(rows), len(rows))


def worst_row(rows: Sequence[Row]) -> Row | None:
    """The worst case: a failed one if any (the one with the largest max |e| among them), else
    the ok case with the largest max |e|; None without rows."""
    if not rows:
        return None
    failed = [row for row in rows if row["status"] != "ok"]
    pool = failed or list(rows)

    def size(row: Row) -> float:
        value = _number(row.get("max_abs_e_m", ""))
        return -np.inf if value is None else value

    return max(pool, key=size)


def report_document(rows: Sequence[Row], groups: dict[str, list[Row]]) -> dict[str, Any]:
    """The statistics for sweep.json: per group, per figure of merit, and the failures."""

    def stats_of(group: Sequence[Row]) -> dict[str, Any]:
        out = {}
        for merit in merits(group):
            s = merit_stats(group, merit)
            out[merit.label] = {
                "unit": merit.unit,
                "n": s.count,
                **{
                    f"p{p:g}": (None if s.percentiles is None else s.percentiles[k])
                    for k, p in enumerate(PERCENTILES)
                },
                "max": s.maximum,
                "max_case": s.worst_case,
            }
        failures = failure_counts(group)
        violations = violation_counts(group)
        return {
            "cases": len(group),
            "failed": sum(f.count for f in failures),
            "failure_reasons": {f.reason: f.count for f in failures},
            "limit_violating": sum(v.count for v in violations),
            "violation_reasons": {v.reason: v.count for v in violations},
            "figures_of_merit": out,
        }

    document = {"all": stats_of(rows)}
    if len(groups) > 1:
        document["by_grid_point"] = {name: stats_of(group) for name, group in groups.items()}
    return document
