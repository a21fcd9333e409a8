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

__all__ = ["Assessment", "LoadPath", "Violation", "assess", "check_requestable", "grid"]


class LoadPath(Protocol):
    """What a planner needs of a load path (every path of plan/paths.py and plan/splines.py)."""

    @property
    def duration(self) -> float: ...

    @property
    def waypoints(self) -> np.ndarray: ...

    def reference(self, t: np.ndarray | float) -> np.ndarray: ...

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


def grid(duration: float, step: float) -> np.ndarray:
    """Times from 0 to ``duration`` at most ``step`` apart, both ends included."""
    count = max(2, math.ceil(duration / step - 1e-9) + 1)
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
    names = flat.system.coordinate_names
    out = []
    for i, name in enumerate(names):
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
