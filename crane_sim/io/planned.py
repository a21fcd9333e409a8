"""A plan as files: ``planned.toml`` (a complete, runnable scenario), ``plan.json``, figures.

planned.toml runs from any folder: its only path, ``crane.urdf``, is absolute, or left out for the
shipped crane (which then resolves wherever crane_sim is installed); a table's file becomes the
fitted spline's nodes.

:func:`planned_scenario` turns a :class:`~crane_sim.plan.result.PlanResult` into a scenario: the
same crane, control, plant and limits, the planned path as its [trajectory] (the line and the
cylindrical and waypoint paths keep their kind with the new duration; a timed or fitted path and
the optimal plan become ``kind = "waypoints"`` with the times of its nodes, which is the same
spline exactly) and the scenario's time step, adjusted to divide the new duration (and coarser
when the plan is so slow that it would take more than MAX_PLANNED_STEPS steps).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from crane_sim.io.folders import check_output_folder, staged_folder
from crane_sim.io.json_write import dumps as json_dumps
from crane_sim.io.scenario import Scenario, TrajectorySpec
from crane_sim.io.toml_write import dumps
from crane_sim.model.parameters import DEFAULT_URDF
from crane_sim.plan.result import PlanResult
from crane_sim.plan.splines import TimedSpline, WaypointPath

__all__ = ["check_plan_folder", "planned_scenario", "write_plan"]


def _trajectory(path: Any) -> TrajectorySpec:
    """The [trajectory] table of a planned path."""
    if isinstance(path, TimedSpline):
        return TrajectorySpec(kind="waypoints", points=path.points, times=path.times)
    if isinstance(path, WaypointPath):
        profile = path.profile
        return TrajectorySpec(
            kind="waypoints", points=path.points, duration=profile.duration,
            accel_time=profile.accel_time,
        )  # fmt: skip
    return TrajectorySpec(
        kind=path.kind, start=path.start, target=path.target, duration=path.profile.duration,
        accel_time=path.profile.accel_time,
    )  # fmt: skip


MAX_PLANNED_STEPS = 50_000
"""A planned scenario keeps its time step unless that takes more steps than this (or than the
scenario had): a plan 100 times slower than asked is solved in as many steps, not 100 times more."""


def planned_scenario(scenario: Scenario, result: PlanResult) -> Scenario:
    """The scenario with the planned path and its time step, adjusted to divide the new τ."""
    trajectory = _trajectory(result.path)
    given = round(scenario.trajectory.duration / scenario.solver.dt)
    steps = min(round(trajectory.duration / scenario.solver.dt), max(given, MAX_PLANNED_STEPS))
    steps = max(10, steps)
    solver = replace(scenario.solver, dt=trajectory.duration / steps)
    description = (
        f"{scenario.name} planned by crane-sim plan --method {result.method}: "
        f"{result.duration:.4f} s instead of {scenario.trajectory.duration:g} s"
    )
    return replace(
        scenario,
        name=f"{scenario.name}_{result.method}",
        description=description,
        trajectory=trajectory,
        solver=solver,
        source=None,
    )


def check_plan_folder(folder: str | Path) -> None:
    """Refuse, before planning, to let a plan replace anything but an earlier plan folder."""
    check_output_folder(folder, "plan")


def write_plan(
    folder: str | Path,
    planned: Scenario,
    result: PlanResult,
    verification: dict[str, Any] | None,
    closed_loop: dict[str, Any] | None = None,
    figures: bool = True,
    titles: bool = False,
    figure_format: str = "png",
) -> Path:
    """Write planned.toml, plan.json and figures/limits.png into ``folder``, all or nothing
    (:func:`crane_sim.io.folders.staged_folder`: only an earlier plan folder is replaced).

    ``verification`` and ``closed_loop`` are the check runs of the planned scenario (the
    feedforward, and with [control] or [plant] the closed loop), written as plan.json says."""
    data = planned.to_dict()
    data.pop("source", None)
    if Path(data["crane"].get("urdf", DEFAULT_URDF)) == DEFAULT_URDF:
        data["crane"].pop("urdf", None)  # the shipped crane, wherever crane_sim is installed
    plan = {
        **result.to_dict(),
        "planned_scenario": "planned.toml",
        "verification": verification,
    }
    if closed_loop is not None:
        plan["closed_loop"] = closed_loop
    with staged_folder(folder, "plan") as staging:
        (staging / "planned.toml").write_text(dumps(data), encoding="utf-8")
        (staging / "plan.json").write_text(json_dumps(plan, indent=2) + "\n", encoding="utf-8")
        if figures:
            _figures(staging, planned, result, titles, figure_format)
    return Path(folder)


def _figures(
    folder: Path, planned: Scenario, result: PlanResult, titles: bool, figure_format: str
) -> None:
    from crane_sim.io.plots import FIGURES_DIR, FigureOptions, limits_figure

    assessment = result.assessment
    if assessment.report is None:
        return
    out = folder / FIGURES_DIR
    out.mkdir()
    title = (
        f"{planned.name}: {result.duration:.3f} s ({result.method}), limited quantities "
        "against their bounds (1 ms grid)"
    )
    checks = assessment.report.checks
    options = FigureOptions(titles=titles, file_format=figure_format)
    limits_figure(
        assessment.t, assessment.series(), checks, options.title(title), options.path(out, "limits")
    )
