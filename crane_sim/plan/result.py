"""What a planner returns: the planned load path, how it uses the limits, solver statistics."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from crane_sim.plan.assess import Assessment, LoadPath

__all__ = ["ACTIVE_USE", "PLAN_TARGET", "PlanResult"]

PLAN_TARGET = 1.0 - 1e-4
"""Planners keep every limit's use at or below this, so that a run of the planned scenario, whose
solver samples other times and carries its own small error, still keeps the limits."""
ACTIVE_USE = 0.995
"""A limit used this much or more by the plan is reported as active."""


@dataclass(frozen=True)
class PlanResult:
    """A planned maneuver.

    Attributes:
        method: "profile" or "optimal".
        path: the planned load path (runnable as a scenario's [trajectory]).
        assessment: the plan checked on a dense grid (1 ms): motion and limit report.
        stats: solver statistics (evaluations, iterations, wall time, ...).
    """

    method: str
    path: LoadPath
    assessment: Assessment
    stats: dict[str, Any]

    @property
    def duration(self) -> float:
        """τ of the plan [s]."""
        return float(self.path.duration)

    @property
    def fallback(self) -> str | None:
        """Why the ``optimal`` planner returned the ``profile`` plan instead (None: it did not)."""
        return self.stats.get("fallback")

    def to_dict(self) -> dict[str, Any]:
        """plan.json's planning part: duration, active limits, every limit's margin, what fell back
        (None, or why the optimal planner kept the profile plan), solver statistics."""
        report = self.assessment.report
        checks = {} if report is None else report.checks
        margins = {key: None if c["use"] is None else 1.0 - c["use"] for key, c in checks.items()}
        active = [
            key for key, c in checks.items() if c["use"] is not None and c["use"] >= ACTIVE_USE
        ]
        return {
            "method": self.method,
            "duration": self.duration,
            "active_limits": active,
            "margins": margins,
            "limits": checks,
            "fallback": self.fallback,
            "solver": self.stats,
        }
