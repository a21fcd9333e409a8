"""Planning: the prescribed load path γ_d(t) with exact derivatives to 4th order, limits, planners.

Paths: straight line (6.1) and cylindrical under the rest-to-rest profile (6.2) (paths.py);
waypoints, timed waypoints and tables (splines.py). Limits: the ``[limits]`` table and the use of
each bound along a motion (limits.py). The flatness map of any hoisted-load crane (flat_map.py).
Planners: ``profile`` (profile_planner.py) and ``optimal`` (optimal_planner.py).
"""

from crane_sim.plan.limits import Limits, check_limits, resolve_limits
from crane_sim.plan.paths import (
    CylindricalPath,
    LinePath,
    RestToRestProfile,
    TrajectoryError,
    make_path,
)
from crane_sim.plan.splines import TablePath, TimedSpline, WaypointPath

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
