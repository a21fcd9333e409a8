"""Operating limits of a crane and how much of each a motion uses (the ``[limits]`` table).

    |u_i| ≤ U_i        by input name (``[limits.inputs]``; default: the URDF joint's effort limit
                       divided by the input's gain in Bᵀ, eq. 2.9, e.g. M_w ≤ effort_l · r_w)
    |q̇_j| ≤ V_j        by coordinate name (``[limits.speeds]``; default: the URDF velocity limit)
    swing ≤ max_swing  the rope's angle from the vertical [rad]
    T ≥ min_tension    the rope tension [N]

A limit's *use* is peak / bound (bound / least tension for ``min_tension``): ≤ 1 keeps it, and its
margin is 1 − use. :func:`check_limits` returns a plain dict for summary.json and plan.json.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from crane_sim.checks import number, show, suggest
from crane_sim.errors import ScenarioError
from crane_sim.model.system import ServoSystem, per_system

__all__ = [
    "Coordinate",
    "Limit",
    "LimitReport",
    "Limits",
    "check_limits",
    "coordinate_at",
    "coordinates",
    "limit_values",
    "resolve_limits",
    "swing_angle",
]


def _bounds(table: Any, key: str) -> dict[str, float]:
    if table is None:
        return {}
    if not isinstance(table, Mapping):
        raise ScenarioError(f"{key} must be a table of name = bound, got {show(table)}")
    return {str(name): number(value, f"{key}.{name}", gt=0.0) for name, value in table.items()}


@dataclass(frozen=True)
class Limits:
    """The ``[limits]`` table: bounds the scenario sets (None / absent: the URDF's, or unchecked).

    Attributes:
        max_swing: largest rope angle from the vertical [rad], 0 < max_swing < π/2.
        min_tension: least rope tension [N], > 0.
        inputs: |u| bound by input name [N·m or N].
        speeds: |q̇| bound by coordinate name [rad/s or m/s].
    """

    max_swing: float | None = None
    min_tension: float | None = None
    inputs: Mapping[str, float] = field(default_factory=dict)
    speeds: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.max_swing is not None:
            swing = number(self.max_swing, "limits.max_swing", gt=0.0)
            if swing >= math.pi / 2:
                raise ScenarioError(
                    f"limits.max_swing must be < pi/2 rad (the rope below the trolley), got "
                    f"{show(self.max_swing)}"
                )
            object.__setattr__(self, "max_swing", swing)
        if self.min_tension is not None:
            object.__setattr__(
                self, "min_tension", number(self.min_tension, "limits.min_tension", gt=0.0)
            )
        object.__setattr__(self, "inputs", _bounds(self.inputs, "limits.inputs"))
        object.__setattr__(self, "speeds", _bounds(self.speeds, "limits.speeds"))

    def to_dict(self) -> dict[str, Any]:
        """The table as a TOML/JSON-ready dict (absent bounds left out)."""
        out: dict[str, Any] = {}
        if self.max_swing is not None:
            out["max_swing"] = self.max_swing
        if self.min_tension is not None:
            out["min_tension"] = self.min_tension
        if self.inputs:
            out["inputs"] = dict(self.inputs)
        if self.speeds:
            out["speeds"] = dict(self.speeds)
        return out


@dataclass(frozen=True)
class Limit:
    """One resolved bound.

    Attributes:
        key: "inputs.<name>", "speeds.<name>", "max_swing" or "min_tension".
        bound: the value of the limit (SI).
        unit: its unit, for reports.
        source: "scenario" or "urdf" (a default from the URDF's effort or velocity limit).
        index: the row of u (inputs) or of q̇ (speeds: the coordinate's joint's idx_v, found by
            name); None otherwise.
    """

    key: str
    bound: float
    unit: str
    source: str
    index: int | None = None

    @property
    def is_lower(self) -> bool:
        """True for a lower bound (min_tension), False for an upper one."""
        return self.key == "min_tension"


def _check_names(given: Mapping[str, float], known: tuple[str, ...], key: str, what: str) -> None:
    for name in given:
        if name not in known:
            raise ScenarioError(
                f"{key}.{name}: the crane has no {what} named {name!r}; its {what}s: "
                f"{', '.join(known)}{suggest(name, known)}"
            )


@dataclass(frozen=True)
class Coordinate:
    """One coordinate of a system, found by its joint's name (never by its position in a list).

    Attributes:
        name: the joint's (= coordinate's) name; row: its index in q and q̇ (Pinocchio's idx_v);
        revolute: True for a revolute joint (rad), False for a prismatic one (m).
    """

    name: str
    row: int
    revolute: bool


@per_system
def coordinates(system: ServoSystem) -> tuple[Coordinate, ...]:
    """Every coordinate of ``system`` by name, in ``system.coordinate_names``' order."""
    model = system.model
    out = []
    for name in system.coordinate_names:
        joint = model.joints[model.getJointId(name)]
        revolute = joint.shortname().startswith("JointModelR")
        out.append(Coordinate(name, int(joint.idx_v), revolute))
    return tuple(out)


def coordinate_at(system: ServoSystem, row: int) -> Coordinate:
    """The coordinate whose index in q and q̇ is ``row``."""
    return next(c for c in coordinates(system) if c.row == row)


def resolve_limits(limits: Limits | None, system: ServoSystem) -> tuple[Limit, ...]:
    """Every bound that applies to ``system``: the scenario's, else the URDF's effort/velocity.

    An input's URDF default is min over the joints it drives of effort_j / |B_ij| (a joint with
    effort 0 or infinite bounds nothing). Raises ScenarioError for a name the crane does not have.
    """
    limits = limits or Limits()
    model = system.model
    inputs, coords = system.input_names, system.coordinate_names
    _check_names(limits.inputs, inputs, "limits.inputs", "input")
    _check_names(limits.speeds, coords, "limits.speeds", "coordinate")
    out: list[Limit] = []
    for i, name in enumerate(inputs):
        unit = _input_unit(system, i)
        if name in limits.inputs:
            out.append(Limit(f"inputs.{name}", limits.inputs[name], unit, "scenario", i))
            continue
        gains = np.abs(system.actuation[i])
        efforts = np.asarray(model.effortLimit, dtype=float)
        usable = (gains > 0) & (efforts > 0) & np.isfinite(efforts)
        if usable.any():
            bound = float(np.min(efforts[usable] / gains[usable]))
            out.append(Limit(f"inputs.{name}", bound, unit, "urdf", i))
    for coord in coordinates(system):
        name, row = coord.name, coord.row
        unit = "rad/s" if coord.revolute else "m/s"
        if name in limits.speeds:
            out.append(Limit(f"speeds.{name}", limits.speeds[name], unit, "scenario", row))
            continue
        bound = float(model.velocityLimit[row])
        if bound > 0 and math.isfinite(bound):
            out.append(Limit(f"speeds.{name}", bound, unit, "urdf", row))
    if limits.max_swing is not None:
        out.append(Limit("max_swing", limits.max_swing, "rad", "scenario"))
    if limits.min_tension is not None:
        out.append(Limit("min_tension", limits.min_tension, "N", "scenario"))
    return tuple(out)


def _input_unit(system: ServoSystem, i: int) -> str:
    """N·m for an input that turns a revolute joint or scales a prismatic one (a winch), else N."""
    row = system.actuation[i]
    j = int(np.argmax(np.abs(row)))
    revolute = coordinate_at(system, j).revolute
    return "N·m" if revolute or not math.isclose(abs(row[j]), 1.0) else "N"


@dataclass(frozen=True)
class LimitReport:
    """How much of every limit a motion uses.

    Attributes:
        checks: key -> {"limit", "unit", "source", "peak", "use", "first_exceeded_s"} (plain dict).
        first_violation: the earliest exceedance {"limit", "time_s", "value", "bound", "unit"}
            (and "cause" where the run knows it: a closed loop's start impulse), or None when
            every limit holds.
    """

    checks: dict[str, dict[str, Any]]
    first_violation: dict[str, Any] | None

    @property
    def ok(self) -> bool:
        return self.first_violation is None

    def to_dict(self) -> dict[str, Any]:
        return {"checks": self.checks, "first_violation": self.first_violation}

    def message(self) -> str:
        """One line naming the first violation ("" when none)."""
        v = self.first_violation
        if v is None:
            return ""
        relation = "below" if v["limit"] == "min_tension" else "above"
        value, bound = _distinct(v["value"], v["bound"])
        cause = f": {v['cause']}" if v.get("cause") else ""
        return (
            f"limit exceeded at t = {v['time_s']:.4g} s: {v['limit']} = {value} "
            f"{v['unit']} is {relation} its bound {bound} {v['unit']}{cause}"
        )


def _distinct(value: float, bound: float) -> tuple[str, str]:
    """``value`` and ``bound`` with as many digits (4 or more) as it takes to tell them apart."""
    for digits in range(4, 17):
        shown = f"{value:.{digits}g}", f"{bound:.{digits}g}"
        if shown[0] != shown[1]:
            return shown
    return shown


def limit_values(
    limit: Limit, u: np.ndarray, dq: np.ndarray, swing: np.ndarray, tension: np.ndarray
) -> np.ndarray:
    """The signed quantity ``limit`` bounds along a motion (an input, a speed, swing, tension)."""
    if limit.key.startswith("inputs."):
        return np.asarray(u[limit.index])
    if limit.key.startswith("speeds."):
        return np.asarray(dq[limit.index])
    return np.asarray(swing if limit.key == "max_swing" else tension)


def _bounded_values(
    limit: Limit, u: np.ndarray, dq: np.ndarray, swing: np.ndarray, tension: np.ndarray
) -> np.ndarray:
    """What ``limit`` bounds: |u_i|, |q̇_i|, the swing or the tension, (N,)."""
    values = limit_values(limit, u, dq, swing, tension)
    return np.abs(values) if limit.key.startswith(("inputs.", "speeds.")) else values


def _use(limit: Limit, peak: float) -> float | None:
    """peak / bound of an upper bound, bound / peak of a lower one (None where the peak is <= 0)."""
    if not limit.is_lower:
        return peak / limit.bound
    return limit.bound / peak if peak > 0 else None


def check_limits(
    limits: tuple[Limit, ...],
    t: np.ndarray,
    u: np.ndarray,
    dq: np.ndarray,
    swing: np.ndarray,
    tension: np.ndarray,
) -> LimitReport:
    """Peak use and first exceedance of every limit along a motion.

    Args:
        limits: from :func:`resolve_limits`.
        t: times [s] (N,); u: inputs (n_u, N); dq: q̇ in Pinocchio order (nv, N);
        swing: rope angle from the vertical [rad] (N,); tension: rope tension [N] (N,).
        Non-finite samples (the stopped sample of a closed loop has no input) are skipped.
    """
    checks: dict[str, dict[str, Any]] = {}
    first: dict[str, Any] | None = None
    if not limits:
        return LimitReport(checks=checks, first_violation=first)
    # every bounded quantity as one row, a lower bound negated so that all read "value <= bound"
    sign = np.array([-1.0 if limit.is_lower else 1.0 for limit in limits])[:, None]
    values = np.array([_bounded_values(limit, u, dq, swing, tension) for limit in limits])
    bounds = np.array([limit.bound for limit in limits])[:, None]
    signed = np.where(np.isfinite(values), sign * values, -np.inf)
    peaks = signed.max(axis=1)
    over = signed > sign * bounds
    exceeded_any, exceeded_first = over.any(axis=1), over.argmax(axis=1)
    for k, limit in enumerate(limits):
        if peaks[k] == -np.inf:  # no finite sample
            continue
        peak = float(sign[k, 0] * peaks[k])
        use = _use(limit, peak)
        index = int(exceeded_first[k]) if exceeded_any[k] else None
        when = None if index is None else float(t[index])
        checks[limit.key] = {
            "limit": limit.bound,
            "unit": limit.unit,
            "source": limit.source,
            "peak": peak,
            "use": use,
            "first_exceeded_s": when,
        }
        if when is not None and (first is None or when < first["time_s"]):
            first = {
                "limit": limit.key,
                "time_s": when,
                "value": float(values[k, index]),
                "bound": limit.bound,
                "unit": limit.unit,
            }
    return LimitReport(checks=checks, first_violation=first)


def swing_angle(rope: np.ndarray) -> np.ndarray:
    """The angle [rad] of the rope direction e (3, N) from the vertical, acos(−e_z), (N,)."""
    return np.arccos(np.clip(-rope[2], -1.0, 1.0))
