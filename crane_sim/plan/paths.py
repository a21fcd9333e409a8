"""Reference load trajectories gamma_d(t) with exact derivatives up to 4th order (paper section 6.1).

The rest-to-rest reference function s(t) of eq. (6.2) (Aschemann's 8th-order polynomial profile:
acceleration phase I, constant-speed phase II, deceleration phase III) is C^4: s and its first four
time derivatives are continuous at the phase joints t = tau_0 and t = tau - tau_0, and the
derivatives 1..4 vanish at t = 0 and t = tau. Two ways of imposing it on the load position:

* :class:`LinePath`, eq. (6.1): gamma_d(t) = gamma_0 + (gamma_f - gamma_0) s(t), a straight line;
* :class:`CylindricalPath`, end of section 6.1: bar_gamma_d(t) = bar_gamma_0 +
  (bar_gamma_f - bar_gamma_0) s(t) on the cylindrical coordinates bar_gamma = [r, phi, z], with
  x_d = r_d cos phi_d and y_d = r_d sin phi_d (the paper's maneuver 1).

Everything is in SI units, times are measured from t_0 = 0, and all evaluation is vectorized numpy
with analytic derivatives (no finite differences). ``reference(t)`` returns an array of shape
(5, 3, N): index 0 is gamma_d, index k the k-th time derivative, the middle axis is (x, y, z).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import cached_property
from numbers import Real
from typing import ClassVar

import numpy as np

from crane_sim.errors import ScenarioError

__all__ = [
    "PATH_KINDS",
    "CylindricalPath",
    "LinePath",
    "RestToRestProfile",
    "TrajectoryError",
    "make_path",
]

PATH_KINDS: tuple[str, ...] = ("line", "cylindrical", "waypoints", "table")
"""Allowed values of ``trajectory.kind``."""

#: Order of the highest time derivative returned (gamma_d, ..., d^4 gamma_d / dt^4).
MAX_ORDER = 4

#: Angle tolerance [rad] below which a target opposite the start (|phi_f - phi_0| = pi) is rejected.
TOWER_CLEARANCE = 0.5
"""[m] The default clearance of a line or cylindrical path from the world z axis, the rotary
crane's tower (a crane without a tower has none: see TrajectorySpec.on_crane)."""
OPPOSITE_TOL = 1e-9

# p(x) = 7 x^5 - 14 x^6 + 10 x^7 - 5/2 x^8, x = t / tau_0: phase I of eq. (6.2) is
# s_I(t) = tau_0 / (tau - tau_0) * p(t / tau_0). Coefficients in increasing powers of x.
_P_COEFFS = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 7.0, -14.0, 10.0, -2.5])
_P_DERIV = np.zeros((MAX_ORDER + 1, _P_COEFFS.size))
for _k in range(MAX_ORDER + 1):
    _c = np.polynomial.polynomial.polyder(_P_COEFFS, _k) if _k else _P_COEFFS
    _P_DERIV[_k, : _c.size] = _c
del _k, _c
# Phase III: d^k/dt^k [1 - s_I(tau - t)] = -(-1)^k s_I^(k)(tau - t) for k >= 1 (and 1 - s_I for k = 0).
_LATE_SIGN = np.array([-((-1.0) ** k) for k in range(MAX_ORDER + 1)])
_BINOM = [[math.comb(n, k) for k in range(n + 1)] for n in range(MAX_ORDER + 1)]


class TrajectoryError(ScenarioError):
    """A trajectory setting is not allowed; the message names the field, its value and the rule."""


def _fmt(value: object) -> str:
    """Value as it appears in error messages (arrays shown as lists)."""
    if isinstance(value, np.ndarray):
        return repr(value.tolist())
    if isinstance(value, tuple):
        return repr(list(value))
    return repr(value)


def _is_number(value: object) -> bool:
    return isinstance(value, Real) and not isinstance(value, bool)


def _positive_finite(name: str, value: object) -> float:
    if not _is_number(value):
        raise TrajectoryError(f"{name} must be a number, got {_fmt(value)}")
    v = float(value)  # type: ignore[arg-type]
    if not math.isfinite(v) or v <= 0.0:
        raise TrajectoryError(f"{name} must be finite and > 0, got {_fmt(value)}")
    return v


def _point(name: str, value: object, ceiling: float = 0.0) -> tuple[float, float, float]:
    """Validate a load position [x, y, z] strictly below the plane z = ``ceiling`` the rope hangs
    from (the rotary crane's girder plane z = 0; ``math.inf``: not checked)."""
    if isinstance(value, str | bytes) or not isinstance(value, Sequence | np.ndarray):
        raise TrajectoryError(f"{name} must be 3 finite numbers [x, y, z] in m, got {_fmt(value)}")
    items = list(value)
    if len(items) != 3 or not all(_is_number(v) for v in items):
        raise TrajectoryError(f"{name} must be 3 finite numbers [x, y, z] in m, got {_fmt(value)}")
    x, y, z = (float(v) for v in items)
    if not all(math.isfinite(v) for v in (x, y, z)):
        raise TrajectoryError(f"{name} must be 3 finite numbers [x, y, z] in m, got {_fmt(value)}")
    if z >= ceiling:
        raise TrajectoryError(
            f"{name} must lie strictly below the plane the rope hangs from, z = {ceiling:g} m "
            f"(z < {ceiling:g}), got {_fmt(value)}"
        )
    return (x, y, z)


def _min_radius(value: object) -> float:
    if not _is_number(value) or not math.isfinite(float(value)) or float(value) < 0.0:  # type: ignore[arg-type]
        raise TrajectoryError(f"min_radius must be a finite number >= 0 (m), got {_fmt(value)}")
    return float(value)  # type: ignore[arg-type]


def _times(t: np.ndarray | float) -> np.ndarray:
    """t as a 1-D float array (a scalar becomes shape (1,))."""
    arr = np.asarray(t, dtype=float)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    elif arr.ndim != 1:
        raise TrajectoryError(f"t must be a float or a 1-D array, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise TrajectoryError("t must be finite, got a NaN or infinite time")
    return arr


def _wrap_angle(a: float) -> float:
    """Angle wrapped into (-pi, pi]."""
    w = math.remainder(a, 2.0 * math.pi)  # in [-pi, pi]
    return math.pi if w <= -math.pi else w


@dataclass(frozen=True)
class RestToRestProfile:
    """Rest-to-rest reference function s(t) of eq. (6.2) (after Aschemann, 2002).

    s_I(t)   = 1/(tau - tau_0) (-5 t^8/(2 tau_0^7) + 10 t^7/tau_0^6 - 14 t^6/tau_0^5 + 7 t^5/tau_0^4)
               for 0 <= t <= tau_0,
    s_II(t)  = 1/(tau - tau_0) (t - tau_0/2)                      for tau_0 < t < tau - tau_0,
    s_III(t) = 1 + 1/(tau - tau_0) (5 (tau-t)^8/(2 tau_0^7) - 10 (tau-t)^7/tau_0^6
               + 14 (tau-t)^6/tau_0^5 - 7 (tau-t)^5/tau_0^4)      for t >= tau - tau_0,

    i.e. s_III(t) = 1 - s_I(tau - t). s goes from 0 to 1, is C^4, and its peak rate is
    1/(tau - tau_0). ``2 * accel_time == duration`` is allowed (no phase II).

    Attributes:
        duration: tau = t_f - t_0 [s], > 0 and finite.
        accel_time: tau_0, acceleration (= deceleration) time [s]; 0 < 2 tau_0 <= tau.
    """

    duration: float
    accel_time: float

    def __post_init__(self) -> None:
        tau = _positive_finite("trajectory.duration", self.duration)
        if not _is_number(self.accel_time):
            raise TrajectoryError(
                f"trajectory.accel_time must be a number, got {_fmt(self.accel_time)}"
            )
        tau0 = float(self.accel_time)
        if not (math.isfinite(tau0) and tau0 > 0.0 and 2.0 * tau0 <= tau):
            raise TrajectoryError(
                f"trajectory.accel_time must satisfy 0 < 2 * accel_time <= trajectory.duration "
                f"= {tau!r} s, got {_fmt(self.accel_time)}"
            )
        object.__setattr__(self, "duration", tau)
        object.__setattr__(self, "accel_time", tau0)

    @cached_property
    def _coeffs(self) -> np.ndarray:
        """Row k: coefficients of d^k s_I/dt^k = tau_0^(1-k) / (tau - tau_0) p^(k)(t / tau_0)."""
        tau, tau0 = self.duration, self.accel_time
        scale = tau0 ** (1.0 - np.arange(MAX_ORDER + 1)) / (tau - tau0)
        return _P_DERIV * scale[:, None]

    @property
    def peak_rate(self) -> float:
        """Maximum of ds/dt, 1/(tau - tau_0) [1/s] (the phase II rate)."""
        return 1.0 / (self.duration - self.accel_time)

    def derivatives(self, t: np.ndarray | float) -> np.ndarray:
        """s(t) and its time derivatives, eq. (6.2).

        Args:
            t: time(s) [s] from t_0 = 0, a float or a 1-D array of N times.

        Returns:
            Array of shape (5, N): rows s, ds/dt, d2s/dt2, d3s/dt3, d4s/dt4. Before t = 0 the rest
            value s = 0, after t = tau the rest value s = 1 (derivatives 0 in both).
        """
        t = _times(t)
        tau, tau0 = self.duration, self.accel_time
        late = t > 0.5 * tau
        # Phase I variable: t itself, mirrored to tau - t for phase III (s_III = 1 - s_I(tau - t)).
        x = np.clip(np.where(late, tau - t, t), 0.0, tau0) * (1.0 / tau0)
        powers = np.empty((_P_COEFFS.size, t.size))
        powers[0] = 1.0
        powers[1] = x
        for k in range(2, _P_COEFFS.size):
            np.multiply(powers[k - 1], x, out=powers[k])
        out = self._coeffs @ powers
        out *= np.where(late, _LATE_SIGN[:, None], 1.0)
        out[0] += late
        mid = (t > tau0) & (t < tau - tau0)
        if mid.any():  # phase II: s_II = (t - tau_0/2) / (tau - tau_0)
            rate = 1.0 / (tau - tau0)
            out[0] = np.where(mid, rate * (t - 0.5 * tau0), out[0])
            out[1] = np.where(mid, rate, out[1])
            out[2:] = np.where(mid, 0.0, out[2:])
        return out


def _check_profile(profile: object) -> RestToRestProfile:
    if not isinstance(profile, RestToRestProfile):
        raise TrajectoryError(f"profile must be a RestToRestProfile, got {_fmt(profile)}")
    return profile


@dataclass(frozen=True)
class _RestToRestPath:
    """Start, target, profile and tower clearance shared by both path kinds (validated here).

    ``ceiling`` is the height z [m] of the plane the rope hangs from (the rotary crane's girder
    plane, 0), which start and target must lie below.
    """

    start: tuple[float, float, float]
    target: tuple[float, float, float]
    profile: RestToRestProfile
    min_radius: float = TOWER_CLEARANCE
    ceiling: float = 0.0

    def __post_init__(self) -> None:
        start = _point("trajectory.start", self.start, self.ceiling)
        target = _point("trajectory.target", self.target, self.ceiling)
        _check_profile(self.profile)
        rmin = _min_radius(self.min_radius)
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "target", target)
        object.__setattr__(self, "min_radius", rmin)
        self._check_clearance()

    def _check_clearance(self) -> None:
        """Raise TrajectoryError if the path would come too close to the tower axis."""
        raise NotImplementedError

    @property
    def duration(self) -> float:
        """tau = t_f - t_0 [s]."""
        return self.profile.duration

    @property
    def waypoints(self) -> np.ndarray:
        """The points the path is defined by, (2, 3) [m]: start and target."""
        return np.array([self.start, self.target])

    def passing_times(self) -> np.ndarray:
        """When the load is at the start and at the target: 0 and tau [s]."""
        return np.array([0.0, self.duration])

    def with_duration(self, duration: float) -> _RestToRestPath:
        """The same path in ``duration`` seconds, keeping the profile's tau_0/tau ratio."""
        ratio = self.profile.accel_time / self.profile.duration
        return replace(self, profile=RestToRestProfile(duration, ratio * duration))


@dataclass(frozen=True)
class LinePath(_RestToRestPath):
    """Straight-line load trajectory, eq. (6.1): gamma_d(t) = gamma_0 + (gamma_f - gamma_0) s(t).

    The paper's maneuver 2. The line must not pass closer than ``min_radius`` to the tower axis
    (the world z axis); use :class:`CylindricalPath` for start and target on opposite sides.

    Attributes:
        start: gamma_0 = [x_0, y_0, z_0] [m], z_0 < 0.
        target: gamma_f = [x_f, y_f, z_f] [m], z_f < 0.
        profile: the reference function s(t), eq. (6.2).
        min_radius: least allowed distance of the path from the tower axis [m].
    """

    kind: ClassVar[str] = "line"

    def _check_clearance(self) -> None:
        _check_line_clearance(self.start, self.target, self.min_radius)

    @cached_property
    def _start(self) -> np.ndarray:
        return np.array(self.start)

    @cached_property
    def _delta(self) -> np.ndarray:
        """gamma_f - gamma_0 [m]."""
        return np.array(self.target) - self._start

    def reference(self, t: np.ndarray | float) -> np.ndarray:
        """gamma_d(t) and its 1st..4th time derivatives, eq. (6.1).

        Args:
            t: time(s) [s] from t_0 = 0, a float or a 1-D array of N times.

        Returns:
            Array of shape (5, 3, N): ``out[k, :, j]`` is d^k gamma_d / dt^k = (gamma_f - gamma_0)
            s^(k)(t_j) for k >= 1, and gamma_d(t_j) for k = 0 [m, m/s, ..., m/s^4].
        """
        sd = self.profile.derivatives(t)
        out = self._delta[None, :, None] * sd[:, None, :]
        out[0] += self._start[:, None]
        return out


def _check_line_clearance(
    start: tuple[float, float, float], target: tuple[float, float, float], rmin: float
) -> None:
    """Closest approach of the xy segment start -> target to the tower axis must be >= rmin."""
    x0, y0 = start[0], start[1]
    dx, dy = target[0] - x0, target[1] - y0
    d2 = dx * dx + dy * dy
    u = 0.0 if d2 == 0.0 else min(1.0, max(0.0, -(x0 * dx + y0 * dy) / d2))
    cx, cy = x0 + u * dx, y0 + u * dy
    dist = math.hypot(cx, cy)
    if dist >= rmin:
        return
    r0, rf = math.hypot(x0, y0), math.hypot(target[0], target[1])
    if r0 < rmin:
        raise TrajectoryError(
            f"trajectory.start = {list(start)!r} is {r0:.6g} m from the tower axis (the world "
            f"z axis); it must be at least min_radius = {rmin!r} m away"
        )
    if rf < rmin:
        raise TrajectoryError(
            f"trajectory.target = {list(target)!r} is {rf:.6g} m from the tower axis (the world "
            f"z axis); it must be at least min_radius = {rmin!r} m away"
        )
    dphi = _wrap_angle(math.atan2(target[1], target[0]) - math.atan2(y0, x0))
    if abs(abs(dphi) - math.pi) <= OPPOSITE_TOL:
        hint = (
            'the target is exactly opposite the start, so neither kind = "line" nor '
            'kind = "cylindrical" works: split the maneuver at an intermediate position'
        )
    else:
        hint = 'use trajectory.kind = "cylindrical" to swing around the tower instead'
    raise TrajectoryError(
        f"trajectory.kind = 'line': the straight line from trajectory.start = {list(start)!r} to "
        f"trajectory.target = {list(target)!r} passes {dist:.6g} m from the tower axis (the "
        f"world z axis) at (x, y) = ({cx:.6g}, {cy:.6g}), closer than min_radius = {rmin!r} m; "
        f"{hint}"
    )


@dataclass(frozen=True)
class CylindricalPath(_RestToRestPath):
    """Load trajectory with s(t) imposed on cylindrical coordinates (section 6.1, maneuver 1).

    bar_gamma_d(t) = bar_gamma_0 + (bar_gamma_f - bar_gamma_0) s(t) with bar_gamma = [r, phi, z],
    r_0 = hypot(x_0, y_0), phi_0 = atan2(y_0, x_0), and phi_f - phi_0 wrapped into (-pi, pi] so
    the load swings around the tower the shorter way; then x_d = r_d cos phi_d, y_d = r_d sin phi_d.
    Derivatives follow from x + i y = r(t) exp(i phi(t)) by Leibniz' rule, with the derivatives of
    exp(i phi(t)) from Faa di Bruno's formula (complete Bell polynomials in i phi^(k)).

    Start and target must be at least ``min_radius`` from the tower axis (then so is the whole
    path, r(t) lies between r_0 and r_f); a target exactly opposite the start is ambiguous.

    Attributes:
        start: gamma_0 = [x_0, y_0, z_0] [m], z_0 < 0.
        target: gamma_f = [x_f, y_f, z_f] [m], z_f < 0.
        profile: the reference function s(t), eq. (6.2).
        min_radius: least allowed distance of start and target from the tower axis [m].
    """

    kind: ClassVar[str] = "cylindrical"

    def _check_clearance(self) -> None:
        start, target, rmin = self.start, self.target, self.min_radius
        for name, p in (("trajectory.start", start), ("trajectory.target", target)):
            r = math.hypot(p[0], p[1])
            if r < rmin:
                raise TrajectoryError(
                    f"{name} = {list(p)!r} is {r:.6g} m from the tower axis (the world z axis); "
                    f"a cylindrical path needs at least min_radius = {rmin!r} m, else it would "
                    "cross the tower axis"
                )
        dphi = self._dcyl[1]
        if abs(abs(dphi) - math.pi) <= OPPOSITE_TOL:
            raise TrajectoryError(
                f"trajectory.target = {list(target)!r} is exactly opposite trajectory.start = "
                f"{list(start)!r} across the tower axis (angle difference pi within "
                f"{OPPOSITE_TOL:g} rad), so the direction of rotation is ambiguous: move the "
                "target or split the maneuver at an intermediate position"
            )

    @cached_property
    def _cyl0(self) -> np.ndarray:
        """bar_gamma_0 = [r_0, phi_0, z_0]."""
        x0, y0, z0 = self.start
        return np.array([math.hypot(x0, y0), math.atan2(y0, x0), z0])

    @cached_property
    def _dcyl(self) -> np.ndarray:
        """bar_gamma_f - bar_gamma_0 with phi_f - phi_0 wrapped into (-pi, pi]."""
        xf, yf, zf = self.target
        r0, phi0, z0 = self._cyl0
        return np.array([math.hypot(xf, yf) - r0, _wrap_angle(math.atan2(yf, xf) - phi0), zf - z0])

    @property
    def swing_angle(self) -> float:
        """phi_f - phi_0 [rad], in (-pi, pi); > 0 turns towards +phi (counter-clockwise)."""
        return float(self._dcyl[1])

    def cylindrical(self, t: np.ndarray | float) -> np.ndarray:
        """bar_gamma_d(t) = [r_d, phi_d, z_d] and its 1st..4th time derivatives, shape (5, 3, N).

        phi_d is continuous (not wrapped) and runs from phi_0 = atan2(y_0, x_0) to
        phi_0 + (phi_f - phi_0).
        """
        sd = self.profile.derivatives(t)
        out = self._dcyl[None, :, None] * sd[:, None, :]
        out[0] += self._cyl0[:, None]
        return out

    def reference(self, t: np.ndarray | float) -> np.ndarray:
        """gamma_d(t) and its 1st..4th time derivatives (section 6.1, cylindrical coordinates).

        With w = x + i y = r e^{i phi}: w^(n) = e^{i phi} sum_k C(n, k) r^(n-k) B_k, where
        B_k = (e^{i phi})^(k) e^{-i phi} is the complete Bell polynomial in a_j = i phi^(j):
        B_1 = a_1, B_2 = a_1^2 + a_2, B_3 = a_1^3 + 3 a_1 a_2 + a_3,
        B_4 = a_1^4 + 6 a_1^2 a_2 + 4 a_1 a_3 + 3 a_2^2 + a_4.

        Args:
            t: time(s) [s] from t_0 = 0, a float or a 1-D array of N times.

        Returns:
            Array of shape (5, 3, N): ``out[k, :, j]`` is d^k gamma_d / dt^k at t_j
            [m, m/s, ..., m/s^4], middle axis (x, y, z).
        """
        sd = self.profile.derivatives(t)
        (r0, phi0, z0), (dr, dphi, dz) = self._cyl0, self._dcyl
        r = dr * sd  # r^(k) = (r_f - r_0) s^(k), k >= 1
        r[0] += r0
        p = dphi * sd  # phi^(k) = (phi_f - phi_0) s^(k), k >= 1
        p1, p2, p3, p4 = p[1], p[2], p[3], p[4]
        # Complete Bell polynomials B_k with a_j = i phi^(j): real and imaginary parts.
        p1sq = p1 * p1
        bell_re = (None, None, -p1sq, -3.0 * p1 * p2, p1sq * p1sq - 4.0 * p1 * p3 - 3.0 * p2 * p2)
        bell_im = (None, p1, p2, p3 - p1sq * p1, p4 - 6.0 * p1sq * p2)
        phi = p[0] + phi0
        cos, sin = np.cos(phi), np.sin(phi)
        out = np.empty((MAX_ORDER + 1, 3, sd.shape[1]))
        out[0, 0] = r[0] * cos
        out[0, 1] = r[0] * sin
        for n in range(1, MAX_ORDER + 1):
            # G_n = sum_k C(n, k) r^(n-k) B_k with B_0 = 1 (real) and B_1 = i phi' (imaginary).
            g_re = r[n].copy()
            g_im = n * r[n - 1] * p1
            for k in range(2, n + 1):
                c = r[n - k] if k == n else _BINOM[n][k] * r[n - k]
                g_re += c * bell_re[k]
                g_im += c * bell_im[k]
            out[n, 0] = g_re * cos - g_im * sin
            out[n, 1] = g_re * sin + g_im * cos
        out[:, 2] = dz * sd
        out[0, 2] += z0
        return out


def make_path(
    kind: str,
    start: Sequence[float],
    target: Sequence[float],
    duration: float,
    accel_time: float,
    min_radius: float = TOWER_CLEARANCE,
    *,
    points: Sequence[Sequence[float]] | None = None,
    times: Sequence[float] | None = None,
    node_spacing: float = 1.0,
    ceiling: float = 0.0,
):
    """Build the reference load trajectory of a ``[trajectory]`` scenario table.

    Args:
        kind: "line" (eq. 6.1, maneuver 2), "cylindrical" (section 6.1, maneuver 1),
            "waypoints" (through ``points``; profile (6.2) along a C⁴ spline, or each point at its
            time in ``times``) or "table" (``times`` and ``points`` fitted by a C⁴ spline).
        start: gamma_0 = [x_0, y_0, z_0] [m], below the girder plane (z_0 < 0).
        target: gamma_f = [x_f, y_f, z_f] [m], z_f < 0.
        duration: tau = t_f - t_0 [s] (the last time for timed waypoints and tables).
        accel_time: tau_0 [s], 0 < 2 tau_0 <= tau.
        min_radius: least allowed distance of the path from the tower axis [m] (line, cylindrical).
        points: the waypoints or table positions [m] (waypoints, table).
        times: the time of each point [s] (table; optional for waypoints).
        node_spacing: longest time between the nodes of a table's fitted spline [s].
        ceiling: height z [m] of the plane the rope hangs from, which every given point must lie
            below (the rotary crane's girder plane, 0; ``math.inf`` for a crane whose suspension
            point changes height).

    Returns:
        A path with ``reference(t)`` (5, 3, N), ``duration``, ``waypoints`` and ``with_duration``.

    Raises:
        TrajectoryError: a setting is not allowed (the message names the ``trajectory.*`` key).
    """
    if kind not in PATH_KINDS:
        allowed = ", ".join(f'"{k}"' for k in PATH_KINDS)
        raise TrajectoryError(f"trajectory.kind must be one of {allowed}, got {_fmt(kind)}")
    from crane_sim.plan import splines  # the spline paths build on this module's profile

    if kind == "table":
        if points is None or times is None:
            raise TrajectoryError('trajectory.kind = "table" needs trajectory.times and .points')
        return splines.fit_table(times, points, node_spacing, ceiling)
    if kind == "waypoints":
        if points is None:
            raise TrajectoryError('trajectory.kind = "waypoints" needs trajectory.points')
        if times is not None:
            return splines.TimedSpline(points=points, times=times, ceiling=ceiling)
        profile = RestToRestProfile(duration, accel_time)
        return splines.WaypointPath(points=points, profile=profile, ceiling=ceiling)
    profile = RestToRestProfile(duration=duration, accel_time=accel_time)
    cls = LinePath if kind == "line" else CylindricalPath
    return cls(start=start, target=target, profile=profile, min_radius=min_radius, ceiling=ceiling)  # type: ignore[arg-type]
