"""Load paths of the user's own: through waypoints, or fitted to a table of times and positions.

Every path here is C⁴ in time with exact derivatives to 4th order (so the inputs u, which depend on
γ⁗, are continuous) and rest-to-rest: derivatives 1..4 vanish at t = 0 and t = τ.

* :class:`WaypointPath`: a quintic spline c(σ) through the points (C⁴ in the chord-length
  parameter σ ∈ [0, 1], c'' = c''' = 0 at both ends, so two points give the line 6.1), travelled
  with σ = s(t) of the rest-to-rest profile (6.2): γ_d(t) = c(s(t)), derivatives by Faà di Bruno.
* :class:`TimedSpline`: the chosen time law, each point passed at its own time: a degree-9 spline
  γ_d(t) through (t_i, p_i) with derivatives 1..4 zero at both ends (C⁸; two points give the
  rest-to-rest polynomial 126x⁵ − 420x⁶ + 540x⁷ − 315x⁸ + 70x⁹). It is linear in the points,
  γ_d^(k)(t) = τ^−k Σ_i L_i^(k)(t/τ) p_i, which is the flat output the optimal planner uses.
* :func:`fit_table`: a :class:`TimedSpline` on nodes every ``node_spacing`` seconds fitted by
  least squares to a table (first and last rows held exactly), with the residual reported.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import cached_property
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from crane_sim.plan.paths import MAX_ORDER, RestToRestProfile, TrajectoryError, _fmt, _point, _times

if TYPE_CHECKING:
    from scipy.interpolate import BSpline

__all__ = ["TablePath", "TimedSpline", "WaypointPath", "fit_table", "spline_basis"]

#: Degree of the time spline: 4 end conditions each side need k − 1 = 8, so k = 9.
TIMED_DEGREE = 9
#: Degree of the geometric spline c(σ) of a waypoint path (C⁴).
GEOMETRIC_DEGREE = 5


def _points(
    name: str, value: object, ceiling: float, least: int = 2
) -> tuple[tuple[float, float, float], ...]:
    """At least ``least`` load positions [x, y, z], each below the plane z = ``ceiling``."""
    if isinstance(value, str | bytes) or not isinstance(value, Sequence | np.ndarray):
        raise TrajectoryError(f"{name} must be a list of [x, y, z] points in m, got {_fmt(value)}")
    items = list(value)
    if len(items) < least:
        raise TrajectoryError(
            f"{name} must hold at least {least} points [x, y, z], got {len(items)}: {_fmt(value)}"
        )
    return tuple(_point(f"{name}[{i}]", p, ceiling) for i, p in enumerate(items))


def _increasing_times(name: str, value: object, count: int) -> tuple[float, ...]:
    """``count`` finite times starting at 0 and strictly increasing."""
    if isinstance(value, str | bytes) or not isinstance(value, Sequence | np.ndarray):
        raise TrajectoryError(f"{name} must be a list of times in s, got {_fmt(value)}")
    items = list(value)
    if len(items) != count:
        raise TrajectoryError(
            f"{name} must hold one time per point ({count}), got {len(items)}: {_fmt(value)}"
        )
    for i, v in enumerate(items):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise TrajectoryError(f"{name}[{i}] must be a finite number of s, got {_fmt(v)}")
    times = tuple(float(v) for v in items)
    if times[0] != 0.0:
        raise TrajectoryError(f"{name} must start at 0 s, got {times[0]!r}")
    steps = np.diff(times)
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise TrajectoryError(
            f"{name} must increase strictly, got {name}[{i}] = {times[i]!r} after {times[i - 1]!r}"
        )
    return times


def _rest_conditions(order: int, width: int) -> tuple[list, list]:
    """bc_type of make_interp_spline: derivatives 1..order zero at both ends."""
    zero = np.zeros(width)
    left = [(k, zero) for k in range(1, order + 1)]
    return left, left


def _interpolating_spline(*args, **kwargs) -> BSpline:
    """scipy's make_interp_spline, imported on first use (scipy takes ~1 s to import)."""
    from scipy.interpolate import make_interp_spline

    return make_interp_spline(*args, **kwargs)


def spline_basis(nodes: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Cardinal functions L_i^(k)(x) of the degree-9 rest-to-rest spline on ``nodes``, (5, N, K).

    ``nodes`` are K strictly increasing abscissae; the spline through values y_i at the nodes with
    derivatives 1..4 zero at both ends is y(x) = Σ_i L_i(x) y_i, and its k-th derivative at the
    abscissae ``x`` (N,) is ``basis[k] @ y``.
    """
    count = nodes.size
    cardinal = _interpolating_spline(
        nodes, np.eye(count), k=TIMED_DEGREE, bc_type=_rest_conditions(4, count)
    )
    inside = np.clip(x, nodes[0], nodes[-1])
    out = np.empty((MAX_ORDER + 1, x.size, count))
    out[0] = cardinal(inside)
    for k in range(1, MAX_ORDER + 1):
        out[k] = cardinal.derivative(k)(inside)
        out[k][(x < nodes[0]) | (x > nodes[-1])] = 0.0  # at rest outside the maneuver
    return out


@dataclass(frozen=True)
class TimedSpline:
    """γ_d(t) through ``points[i]`` at ``times[i]``, rest to rest (degree-9 spline, C⁸).

    Attributes:
        points: the load positions [x, y, z] [m], below ``ceiling``; the first is the start, the
            last the target.
        times: when each point is passed [s]; 0 first, strictly increasing; the last is τ.
        ceiling: height z [m] of the plane the rope hangs from (the rotary crane's girder plane,
            0; ``math.inf``: not checked, e.g. for a planner's own spline, kept in reach by the
            joint limits).
    """

    points: tuple[tuple[float, float, float], ...]
    times: tuple[float, ...]
    ceiling: float = 0.0
    kind: ClassVar[str] = "waypoints"

    def __post_init__(self) -> None:
        points = _points("trajectory.points", self.points, self.ceiling)
        object.__setattr__(self, "points", points)
        times = _increasing_times("trajectory.times", self.times, len(points))
        object.__setattr__(self, "times", times)

    @property
    def duration(self) -> float:
        """τ = the last point's time [s]."""
        return self.times[-1]

    @property
    def waypoints(self) -> np.ndarray:
        """The points the path passes, (M, 3) [m]."""
        return np.array(self.points)

    def passing_times(self) -> np.ndarray:
        """t_i at which the load passes each point: the given times."""
        return np.array(self.times)

    @cached_property
    def _spline(self) -> BSpline:
        return _interpolating_spline(
            np.array(self.times), self.waypoints, k=TIMED_DEGREE, bc_type=_rest_conditions(4, 3)
        )

    def with_duration(self, duration: float) -> TimedSpline:
        """The same path in ``duration`` seconds: every time scaled by duration / τ."""
        scale = duration / self.duration
        return replace(self, times=tuple(t * scale for t in self.times))

    def reference(self, t: np.ndarray | float) -> np.ndarray:
        """γ_d and its 1st..4th time derivatives, shape (5, 3, N) [m, m/s, ..., m/s⁴]."""
        t = _times(t)
        inside = np.clip(t, 0.0, self.duration)
        out = np.empty((MAX_ORDER + 1, 3, t.size))
        out[0] = self._spline(inside).T
        outside = (t < 0.0) | (t > self.duration)
        for k in range(1, MAX_ORDER + 1):
            out[k] = self._spline.derivative(k)(inside).T
            out[k][:, outside] = 0.0
        return out


@dataclass(frozen=True)
class WaypointPath:
    """γ_d(t) = c(s(t)): a C⁴ quintic spline through the points, travelled by profile (6.2).

    c(σ) interpolates the points at their normalised chord lengths σ_i (0 first, 1 last) with
    c'' = c''' = 0 at both ends (two points: the straight line 6.1). With s^(k) = d^k s / dt^k,

        γ̇ = c' s',  γ̈ = c'' s'² + c' s'',  γ⃛ = c''' s'³ + 3 c'' s' s'' + c' s''',
        γ⁗ = c'''' s'⁴ + 6 c''' s'² s'' + c'' (3 s''² + 4 s' s''') + c' s''''   (Faà di Bruno).

    Attributes:
        points: the load positions [x, y, z] [m], below ``ceiling``, consecutive points distinct.
        profile: the reference function s(t) of eq. (6.2) along the path.
        ceiling: height z [m] of the plane the rope hangs from (the rotary crane's girder plane).
    """

    points: tuple[tuple[float, float, float], ...]
    profile: RestToRestProfile
    ceiling: float = 0.0
    kind: ClassVar[str] = "waypoints"

    def __post_init__(self) -> None:
        points = _points("trajectory.points", self.points, self.ceiling)
        object.__setattr__(self, "points", points)
        if not isinstance(self.profile, RestToRestProfile):
            raise TrajectoryError(f"profile must be a RestToRestProfile, got {_fmt(self.profile)}")
        gaps = np.linalg.norm(np.diff(np.array(points), axis=0), axis=1)
        if np.any(gaps == 0.0):
            i = int(np.flatnonzero(gaps == 0.0)[0]) + 1
            raise TrajectoryError(
                f"trajectory.points[{i}] = {list(points[i])!r} repeats the point before it; "
                "consecutive waypoints must differ"
            )

    @property
    def duration(self) -> float:
        """τ = t_f − t_0 [s]."""
        return self.profile.duration

    @property
    def waypoints(self) -> np.ndarray:
        """The points the path passes, (M, 3) [m]."""
        return np.array(self.points)

    @cached_property
    def chord_parameters(self) -> np.ndarray:
        """σ_i: cumulative chord length of the points, normalised to [0, 1]."""
        gaps = np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1)
        lengths = np.concatenate([[0.0], np.cumsum(gaps)])
        return lengths / lengths[-1]

    @cached_property
    def _curve(self) -> BSpline:
        zero = np.zeros(3)
        ends = [(2, zero), (3, zero)]
        return _interpolating_spline(
            self.chord_parameters, self.waypoints, k=GEOMETRIC_DEGREE, bc_type=(ends, ends)
        )

    def with_duration(self, duration: float) -> WaypointPath:
        """The same path in ``duration`` seconds, keeping the profile's τ0/τ ratio."""
        ratio = self.profile.accel_time / self.profile.duration
        return replace(self, profile=RestToRestProfile(duration, ratio * duration))

    def passing_times(self) -> np.ndarray:
        """t_i at which the load passes each point, s(t_i) = σ_i (bisection on the monotone s)."""
        sigma = self.chord_parameters
        low, high = np.zeros(sigma.size), np.full(sigma.size, self.duration)
        for _ in range(60):
            mid = 0.5 * (low + high)
            below = self.profile.derivatives(mid)[0] < sigma
            low, high = np.where(below, mid, low), np.where(below, high, mid)
        out = 0.5 * (low + high)
        out[0], out[-1] = 0.0, self.duration
        return out

    def reference(self, t: np.ndarray | float) -> np.ndarray:
        """γ_d and its 1st..4th time derivatives, shape (5, 3, N) [m, m/s, ..., m/s⁴]."""
        s = self.profile.derivatives(t)
        sigma = np.clip(s[0], 0.0, 1.0)
        c = [self._curve(sigma).T] + [self._curve.derivative(k)(sigma).T for k in range(1, 5)]
        s1, s2, s3, s4 = s[1], s[2], s[3], s[4]
        out = np.empty((MAX_ORDER + 1, 3, s.shape[1]))
        out[0] = c[0]
        out[1] = c[1] * s1
        out[2] = c[2] * s1**2 + c[1] * s2
        out[3] = c[3] * s1**3 + 3.0 * c[2] * s1 * s2 + c[1] * s3
        out[4] = (
            c[4] * s1**4
            + 6.0 * c[3] * s1**2 * s2
            + c[2] * (3.0 * s2**2 + 4.0 * s1 * s3)
            + c[1] * s4
        )
        return out


@dataclass(frozen=True)
class TablePath(TimedSpline):
    """A table of times and load positions fitted by a :class:`TimedSpline` (its nodes).

    Attributes:
        max_residual: max over the table's rows of |γ_d(t_i) − p_i| [m].
        rms_residual: root mean square of |γ_d(t_i) − p_i| [m].
    """

    max_residual: float = 0.0
    rms_residual: float = 0.0
    kind: ClassVar[str] = "table"


def _snap_to_rows(nodes: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Each node moved to the nearest row time (duplicates dropped): a node between rows of a
    sparse table would leave the spline free to swing between them (metres, at residual 0)."""
    right = np.clip(np.searchsorted(t, nodes), 1, t.size - 1)
    nearest = np.where(nodes - t[right - 1] <= t[right] - nodes, right - 1, right)
    return t[np.unique(nearest)]


def fit_table(
    times: Sequence[float],
    points: Sequence[Sequence[float]],
    node_spacing: float,
    ceiling: float = 0.0,
) -> TablePath:
    """Least-squares C⁴ (here C⁸) rest-to-rest fit of a table of load positions.

    The nodes are spread evenly, ``node_spacing`` apart at most, each moved to the nearest row's
    time (so a sparse table, or a sparse stretch of one, is interpolated at its rows rather than
    left free between them); the first and last rows are held exactly (the load starts and ends
    at rest there), the interior node values minimise Σ_i |γ_d(t_i) − p_i|².

    Raises:
        TrajectoryError: fewer than two rows, times not starting at 0 or not increasing, a point
            at or above the plane z = ``ceiling`` the rope hangs from, or a node spacing that is
            not > 0.
    """
    pts = _points("trajectory.points", points, ceiling)
    t = np.array(_increasing_times("trajectory.times", times, len(pts)))
    if (
        isinstance(node_spacing, bool)
        or not isinstance(node_spacing, int | float)
        or not (math.isfinite(node_spacing) and node_spacing > 0)
    ):
        raise TrajectoryError(
            f"trajectory.node_spacing must be a finite number of s > 0, got {_fmt(node_spacing)}"
        )
    table = np.array(pts)
    duration = float(t[-1])
    count = max(2, math.ceil(duration / node_spacing - 1e-9) + 1)
    nodes = _snap_to_rows(np.linspace(0.0, duration, count), t)
    count = nodes.size
    basis = spline_basis(nodes, t)[0]  # (rows, nodes)
    values = np.empty((count, 3))
    values[0], values[-1] = table[0], table[-1]
    if count > 2:
        rhs = table - basis[:, :1] @ table[:1] - basis[:, -1:] @ table[-1:]
        values[1:-1] = np.linalg.lstsq(basis[:, 1:-1], rhs, rcond=None)[0]
    path = TimedSpline(points=tuple(map(tuple, values)), times=tuple(nodes), ceiling=ceiling)
    residual = np.linalg.norm(path.reference(t)[0].T - table, axis=1)
    return TablePath(
        points=path.points,
        times=path.times,
        ceiling=ceiling,
        max_residual=float(residual.max()),
        rms_residual=float(np.sqrt(np.mean(residual**2))),
    )
