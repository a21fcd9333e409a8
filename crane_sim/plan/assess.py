"""Can the crane follow a load path within its limits? The planners' common yardstick.

:func:`assess` evaluates the flatness map (plan/flat_map.py) on a grid of the path and returns
the limit report; :func:`check_requestable` rejects, before any planning, requests no duration can
satisfy: a bound below what holding the load at rest at the start or the target needs, or a start
or target outside the crane's reach.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from crane_sim.errors import InfeasibleMotionError
from crane_sim.plan.flat_map import FlatMap, FlatMotion
from crane_sim.plan.limits import Limit, LimitReport, check_limits, limit_values

__all__ = ["Assessment", "LoadPath", "assess", "check_requestable", "grid"]


class LoadPath(Protocol):
    """What a planner needs of a load path (every path of plan/paths.py and plan/splines.py)."""

    @property
    def duration(self) -> float: ...

    @property
    def waypoints(self) -> np.ndarray: ...

    def reference(self, t: np.ndarray | float) -> np.ndarray: ...

    def with_duration(self, duration: float) -> Any: ...


@dataclass(frozen=True)
class Assessment:
    """A path's motion on a grid and the use of every limit.

    Attributes:
        t: the grid [s]; motion: the crane's motion there; report: the limits' use.
        feasible: every limit holds (use ≤ ``target``) and the pose stays within the joint limits.
        worst_use: the largest use of any limit.
    """

    t: np.ndarray
    motion: FlatMotion | None
    report: LimitReport | None
    feasible: bool
    worst_use: float
    limits: tuple[Limit, ...] = ()

    def series(self) -> dict[str, np.ndarray]:
        """The signed values of every limited quantity on the grid, by limit key."""
        m = self.motion
        if m is None:
            return {}
        return {lim.key: limit_values(lim, m.u, m.dq, m.swing, m.tension) for lim in self.limits}


def grid(duration: float, step: float) -> np.ndarray:
    """Times from 0 to ``duration`` at most ``step`` apart, both ends included."""
    count = max(2, math.ceil(duration / step - 1e-9) + 1)
    return np.linspace(0.0, duration, count)


def _outside_joint_limits(flat: FlatMap, q: np.ndarray) -> int | None:
    """Index of the first coordinate row outside its URDF position limits, or None."""
    model = flat.system.model
    lower = np.asarray(model.lowerPositionLimit)[:, None]
    upper = np.asarray(model.upperPositionLimit)[:, None]
    bad = np.flatnonzero(((q < lower) | (q > upper)).any(axis=1))
    return int(bad[0]) if bad.size else None


def assess(
    flat: FlatMap, path: LoadPath, limits: tuple[Limit, ...], step: float, target: float = 1.0
) -> Assessment:
    """The flatness map along ``path`` every ``step`` seconds, checked against ``limits``.

    A path the crane cannot follow at all (no pose, a slack rope, a joint limit) is infeasible
    with worst use ∞; otherwise it is feasible when every limit's use is at most ``target``.
    """
    t = grid(path.duration, step)
    reference = path.reference(t)
    try:
        motion = flat.solve(reference, t)
    except InfeasibleMotionError:
        return Assessment(t, None, None, False, math.inf, limits)
    if not np.all(motion.tension > 0) or _outside_joint_limits(flat, motion.q) is not None:
        return Assessment(t, motion, None, False, math.inf, limits)
    report = check_limits(limits, t, motion.u, motion.dq, motion.swing, motion.tension)
    uses = [c["use"] for c in report.checks.values()]
    worst = max((math.inf if u is None else u for u in uses), default=0.0)
    return Assessment(t, motion, report, worst <= target, worst, limits)


def check_requestable(flat: FlatMap, path: LoadPath, limits: tuple[Limit, ...]) -> None:
    """Raise InfeasibleMotionError when no duration can satisfy the request.

    At rest at the start and the target the inputs hold the load's weight and the tension is m g;
    a bound below those, or a start or target out of reach, can never be met.
    """
    ends = path.waypoints[[0, -1]].T  # (3, 2)
    reference = np.zeros((5, 3, 2))
    reference[0] = ends
    names = ("start", "target")
    try:
        rest = flat.solve(reference)
    except InfeasibleMotionError as exc:
        raise InfeasibleMotionError(
            f"the start or the target is out of the crane's reach: {exc}"
        ) from exc
    model = flat.system.model
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    for j, which in enumerate(names):
        outside = np.flatnonzero((rest.q[:, j] < lower) | (rest.q[:, j] > upper))
        if outside.size:
            i = int(outside[0])
            raise InfeasibleMotionError(
                f"the {which} {ends[:, j].tolist()} m is out of reach: holding the load there "
                f"needs {flat.system.coordinate_names[i]} = {rest.q[i, j]:.4g}, outside its joint "
                f"limits [{lower[i]:.4g}, {upper[i]:.4g}]"
            )
    for limit in limits:
        if limit.key.startswith("inputs."):
            need = float(np.abs(rest.u[limit.index]).max())
            if need > limit.bound:
                raise InfeasibleMotionError(
                    f"limits.{limit.key} = {limit.bound:.4g} {limit.unit} is below the "
                    f"{need:.4g} {limit.unit} that holding the {flat.load_mass:.4g} kg load at rest "
                    "needs"
                )
        elif limit.key == "min_tension":
            weight = float(rest.tension.min())
            if limit.bound > weight:
                raise InfeasibleMotionError(
                    f"limits.min_tension = {limit.bound:.4g} N exceeds the load's weight "
                    f"m g = {weight:.4g} N, the rope tension at rest"
                )
