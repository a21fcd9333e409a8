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
from crane_sim.plan.limits import (
    Limit,
    LimitReport,
    check_limits,
    coordinate_at,
    coordinates,
    limit_values,
)

__all__ = ["Assessment", "LoadPath", "Violation", "assess", "check_requestable", "grid"]


class LoadPath(Protocol):
    """What a planner needs of a load path (every path of plan/paths.py and plan/splines.py)."""

    @property
    def duration(self) -> float: ...

    @property
    def waypoints(self) -> np.ndarray: ...

    def reference(self, t: np.ndarray | float) -> np.ndarray: ...

    def passing_times(self) -> np.ndarray: ...

    def with_duration(self, duration: float) -> Any: ...


@dataclass(frozen=True)
class Violation:
    """Where a motion breaks a bound: the worst sample of one contiguous stretch of the grid.

    Attributes:
        what: the limit key ("inputs.F", "max_swing", ...), "joints.<coordinate>" (a URDF position
            limit), "slack_rope" (tension ≤ 0) or "reach" (no crane pose puts the load there).
        time: the time of the stretch's worst sample [s].
        excess: how far beyond: use − target for a limit, the distance past the joint limit [m or
            rad], −tension / (m g) for a slack rope, 0 when unknown (reach).
        message: one line for a user.
    """

    what: str
    time: float
    excess: float
    message: str


@dataclass(frozen=True)
class Assessment:
    """A path's motion on a grid and the use of every limit.

    Attributes:
        t: the grid [s]; motion: the crane's motion there; report: the limits' use.
        feasible: every limit holds (use ≤ ``target``) and the pose stays within the joint limits.
        worst_use: the largest use of any limit (∞ when the crane cannot follow the path at all:
            no pose, a slack rope or a joint limit; never written to a document as such).
        violations: every stretch that breaks a bound, earliest first (empty when feasible).
    """

    t: np.ndarray
    motion: FlatMotion | None
    report: LimitReport | None
    feasible: bool
    worst_use: float
    limits: tuple[Limit, ...] = ()
    violations: tuple[Violation, ...] = ()

    @property
    def reason(self) -> str | None:
        """Why the path is infeasible: the earliest violation's message (None when feasible)."""
        return self.violations[0].message if self.violations else None

    def series(self) -> dict[str, np.ndarray]:
        """The signed values of every limited quantity on the grid, by limit key."""
        m = self.motion
        if m is None:
            return {}
        return {lim.key: limit_values(lim, m.u, m.dq, m.swing, m.tension) for lim in self.limits}


MAX_GRID = 100_001
"""A check grid holds at most this many times (a 100 s maneuver at 1 ms; longer ones, slower by
as much, are checked relatively as finely)."""


def grid(duration: float, step: float) -> np.ndarray:
    """Times from 0 to ``duration`` at most ``step`` apart (or MAX_GRID of them), ends included."""
    count = min(MAX_GRID, max(2, math.ceil(duration / step - 1e-9) + 1))
    return np.linspace(0.0, duration, count)


def _stretch_peaks(severity: np.ndarray) -> np.ndarray:
    """Index of the largest ``severity`` in each contiguous stretch where it is > 0."""
    bad = severity > 0
    if not bad.any():
        return np.zeros(0, dtype=int)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], bad.astype(np.int8), [0]])))
    starts, ends = edges[::2], edges[1::2]
    return np.array([a + int(np.argmax(severity[a:b])) for a, b in zip(starts, ends, strict=True)])


def _joint_violations(flat: FlatMap, t: np.ndarray, q: np.ndarray) -> list[Violation]:
    """Stretches where a coordinate leaves its URDF position limits."""
    model = flat.system.model
    out = []
    for coord in coordinates(flat.system):
        i, name = coord.row, coord.name
        lower, upper = float(model.lowerPositionLimit[i]), float(model.upperPositionLimit[i])
        for side, beyond in (("below its lower", lower - q[i]), ("above its upper", q[i] - upper)):
            for j in _stretch_peaks(beyond):
                bound = lower if side.startswith("below") else upper
                out.append(
                    Violation(
                        f"joints.{name}", float(t[j]), float(beyond[j]),
                        f"{name} = {q[i, j]:.4g} at t = {t[j]:.4g} s is {side} joint limit "
                        f"{bound:.4g} (URDF)",
                    )
                )  # fmt: skip
    return out


def _limit_violations(
    limits: tuple[Limit, ...], motion: FlatMotion, t: np.ndarray, target: float
) -> list[Violation]:
    """Stretches where a limit's use exceeds ``target``."""
    out = []
    for limit in limits:
        values = limit_values(limit, motion.u, motion.dq, motion.swing, motion.tension)
        if limit.is_lower:
            with np.errstate(divide="ignore"):
                use = np.where(values > 0, limit.bound / np.maximum(values, 1e-300), np.inf)
        else:
            use = np.abs(values) / limit.bound
        for j in _stretch_peaks(use - target):
            relation = "below" if limit.is_lower else "above"
            out.append(
                Violation(
                    limit.key, float(t[j]), float(use[j] - target),
                    f"{limit.key} = {values[j]:.4g} {limit.unit} at t = {t[j]:.4g} s is {relation} "
                    f"{100 * target:.3f} % of its bound {limit.bound:.4g} {limit.unit}",
                )
            )  # fmt: skip
    return out


def assess(
    flat: FlatMap,
    path: LoadPath,
    limits: tuple[Limit, ...],
    step: float,
    target: float = 1.0,
    guess: FlatMotion | None = None,
) -> Assessment:
    """The flatness map along ``path`` every ``step`` seconds, checked against ``limits``.

    A path the crane cannot follow at all (no pose, a slack rope, a joint limit) is infeasible
    with worst use ∞; otherwise it is feasible when every limit's use is at most ``target``.
    Either way ``violations`` says where and why. ``guess``: the motion of a nearby path on a grid
    of as many samples (its poses start the flatness map's Newton iteration).
    """
    t = grid(path.duration, step)
    reference = path.reference(t)
    try:
        motion = flat.solve(reference, t, None if guess is None else guess.q)
    except InfeasibleMotionError as exc:
        when = math.nan if exc.time is None else exc.time
        return Assessment(
            t, None, None, False, math.inf, limits, (Violation("reach", when, 0.0, str(exc)),)
        )
    weight = flat.load_mass * flat.gravity
    broken = [
        Violation(
            "slack_rope", float(t[j]), float(-motion.tension[j] / weight),
            f"the rope goes slack at t = {t[j]:.4g} s (the load would need to fall faster than g)",
        )
        for j in _stretch_peaks(-motion.tension)
    ]  # fmt: skip
    broken += _joint_violations(flat, t, motion.q)
    if broken:
        return Assessment(t, motion, None, False, math.inf, limits, _by_time(broken))
    report = check_limits(limits, t, motion.u, motion.dq, motion.swing, motion.tension)
    uses = [c["use"] for c in report.checks.values()]
    worst = max((math.inf if u is None else u for u in uses), default=0.0)
    if worst <= target:
        return Assessment(t, motion, report, True, worst, limits)
    violations = _by_time(_limit_violations(limits, motion, t, target))
    return Assessment(t, motion, report, False, worst, limits, violations)


def _by_time(violations: list[Violation]) -> tuple[Violation, ...]:
    return tuple(sorted(violations, key=lambda v: (math.isnan(v.time), v.time)))


STATIC_SAMPLES = 2000
"""At most this many points of a path are checked at rest by :func:`check_requestable`."""


def _where(path: LoadPath, t: float, point: np.ndarray, index: int) -> str:
    """The place a static check failed: a point the user gave, or one of the path between them
    (and then which two points it lies between, where the spline through them swings out)."""
    passing = path.passing_times()
    if index == 0 or t <= 0.0:
        return f"the start {point.tolist()} m"
    if index == passing.size - 1 or t >= path.duration:
        return f"the target {point.tolist()} m"
    if math.isnan(t):
        return f"waypoint {index} {point.tolist()} m"
    where = f"the path's point {point.round(4).tolist()} m (at t = {t:.4g} s as given"
    if passing.size <= 2:
        return where + ")"
    i = int(np.searchsorted(passing, t)) - 1
    return where + (
        f", where the spline through waypoints {i} and {i + 1} swings out: give it more time "
        "there, or more points)"
    )


def check_requestable(
    flat: FlatMap, path: LoadPath, limits: tuple[Limit, ...], target: float = 1.0
) -> None:
    """Raise InfeasibleMotionError when no duration can satisfy the request.

    However slowly the path is travelled, the crane must hold the load at rest at every point
    of it: there the inputs carry the load's weight and the tension is m g, and a limit's use
    tends to that static use as the duration grows. A point out of reach, or a limit whose static
    use exceeds ``target`` (the planners' ceiling of use), can never be met.
    """
    waypoints = path.waypoints
    given = grid(path.duration, path.duration / STATIC_SAMPLES)
    t = np.concatenate([np.full(len(waypoints), np.nan), given])  # the user's points first
    points = np.concatenate([waypoints.T, path.reference(given)[0]], axis=1)
    reference = np.zeros((5, 3, t.size))
    reference[0] = points

    def where(j: int) -> str:
        return _where(path, t[j], points[:, j], j)

    try:
        rest = flat.solve(reference, np.arange(t.size))
    except InfeasibleMotionError as exc:
        if exc.time is None:  # the sample is not known: the error names the point
            raise InfeasibleMotionError(f"the path leaves the crane's reach: {exc}") from exc
        raise InfeasibleMotionError(
            f"{where(int(exc.time))} is out of the crane's reach: no crane pose holds the "
            "load there at rest"
        ) from exc
    model = flat.system.model
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    outside = (rest.q < lower[:, None]) | (rest.q > upper[:, None])
    if outside.any():
        j = int(np.flatnonzero(outside.any(axis=0))[0])
        i = int(np.flatnonzero(outside[:, j])[0])
        raise InfeasibleMotionError(
            f"{where(j)} is out of reach: holding the load there "
            f"needs {coordinate_at(flat.system, i).name} = {rest.q[i, j]:.4g}, outside its joint "
            f"limits [{lower[i]:.4g}, {upper[i]:.4g}]"
        )
    margin = f" (the planners keep every limit's use ≤ {100 * target:g} %)"
    for limit in limits:
        if limit.key.startswith("inputs."):
            need = np.abs(rest.u[limit.index])
            j = int(np.argmax(need))
            if need[j] > target * limit.bound:
                below = need[j] > limit.bound
                raise InfeasibleMotionError(
                    f"limits.{limit.key} = {limit.bound:.4g} {limit.unit} "
                    f"{'is below' if below else 'leaves no margin over'} the {need[j]:.4g} "
                    f"{limit.unit} that holding the {flat.load_mass:.4g} kg load at rest needs at "
                    f"{where(j)}{'' if below else margin}"
                )
        elif limit.key == "min_tension":
            weight = float(rest.tension.min())
            if limit.bound > target * weight:
                above = limit.bound > weight
                raise InfeasibleMotionError(
                    f"limits.min_tension = {limit.bound:.4g} N "
                    f"{'exceeds' if above else 'leaves no margin below'} the load's weight "
                    f"m g = {weight:.4g} N, the rope tension at rest (and every vertical stop "
                    f"or start dips below it){'' if above else margin}"
                )
