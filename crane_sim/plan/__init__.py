"""Planning: the prescribed load path γ_d(t) with exact derivatives to 4th order, limits, planners.

Paths: straight line (6.1) and cylindrical under the rest-to-rest profile (6.2) (paths.py);
waypoints, timed waypoints and tables (splines.py). Limits: the ``[limits]`` table and the use of
each bound along a motion (limits.py). The flatness map of any hoisted-load crane (flat_map.py).
Planners: ``profile`` (profile_planner.py) and ``optimal`` (optimal_planner.py).

The names below are imported on first use (:mod:`crane_sim.lazy`): ``crane_sim.plan.paths`` needs
only numpy, while ``limits`` loads the crane model.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from crane_sim.lazy import lazy_exports

if TYPE_CHECKING:
    from crane_sim.plan.limits import Limits, check_limits, resolve_limits
    from crane_sim.plan.paths import (
        CylindricalPath,
        LinePath,
        RestToRestProfile,
        TrajectoryError,
        make_path,
    )
    from crane_sim.plan.splines import TablePath, TimedSpline, WaypointPath

_EXPORTS = {
    "CylindricalPath": "crane_sim.plan.paths",
    "Limits": "crane_sim.plan.limits",
    "LinePath": "crane_sim.plan.paths",
    "RestToRestProfile": "crane_sim.plan.paths",
    "TablePath": "crane_sim.plan.splines",
    "TimedSpline": "crane_sim.plan.splines",
    "TrajectoryError": "crane_sim.plan.paths",
    "WaypointPath": "crane_sim.plan.splines",
    "check_limits": "crane_sim.plan.limits",
    "make_path": "crane_sim.plan.paths",
    "resolve_limits": "crane_sim.plan.limits",
}
__all__ = [
    "CylindricalPath",
    "Limits",
    "LinePath",
    "RestToRestProfile",
    "TablePath",
    "TimedSpline",
    "TrajectoryError",
    "WaypointPath",
    "check_limits",
    "make_path",
    "resolve_limits",
]
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
