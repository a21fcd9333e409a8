"""TOML scenario schema and validation (DESIGN.md, "Contracts").

A scenario file holds up to five tables, every one optional (an empty file is the paper's
maneuver 1 with the paper's crane data, section 6.2)::

    name = "maneuver1"                  # default: the file's stem
    description = "..."                 # default: ""
    [crane]       # CraneParameters: urdf, load_link, [crane.inputs], load_mass, ..., hoist_damping_Ns_per_m
    [trajectory]  # kind = "line" | "cylindrical", start, target, duration, accel_time
    [solver]      # method = "flat" | "bdf1" ... "bdf5", dt, tol, max_iter
    [control]     # mode = "open_loop" | "hybrid", beta, alpha, gamma
    [plant]       # initial_offset, the [crane] override keys (load_mass, ..., hoist_damping_Ns_per_m),
                  # wind = {kind = "gust" | "table", ...}

Every user mistake raises :class:`~crane_sim.errors.ScenarioError` with one line that names the key
with its table (``crane.load_mass``), the value given and what is allowed. The dataclasses validate
themselves on construction too, so a scenario built in Python is held to the same rules.
"""

from __future__ import annotations

import copy
import math
import os
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from crane_sim.checks import (
    Vector3,
    check_keys,
    choice,
    derived,
    integer,
    number,
    one_line,
    optional_number,
    regular_file,
    show,
    sub_table,
    vector3,
)
from crane_sim.control.wind import GustWind, TableWind, Wind, parse_wind
from crane_sim.errors import ScenarioError
from crane_sim.io.size import check_size
from crane_sim.model.parameters import (
    DEFAULT_URDF,
    OVERRIDES,
    CraneOverrides,
    CraneParameters,
    InputSpec,
)
from crane_sim.model.roles import CraneRoles, check_overrides, crane_roles
from crane_sim.model.shipped import shipped_folder
from crane_sim.plan.limits import Limits
from crane_sim.plan.paths import TOWER_CLEARANCE

__all__ = [
    "CONTROL_MODES",
    "DERIVED_KEYS",
    "SCENARIOS_DIR",
    "SCENARIO_TABLES",
    "SITE_KEYS",
    "SOLVER_METHODS",
    "TRAJECTORY_KINDS",
    "ControlSpec",
    "PlantSpec",
    "Scenario",
    "SolverSpec",
    "TrajectorySpec",
    "check_dotted_key",
    "crane_site",
    "derived_keys",
    "load_scenario",
    "overridden_data",
    "override_scenario",
    "parse_scenario",
    "resolve_scenario",
    "resolve_shipped",
    "set_dotted",
    "shipped_scenarios",
    "time_grid",
]

TRAJECTORY_KINDS = ("cylindrical", "line", "waypoints", "table")
POINT_KINDS = ("waypoints", "table")
SOLVER_METHODS = ("flat", "bdf1", "bdf2", "bdf3", "bdf4", "bdf5")
CONTROL_MODES = ("open_loop", "hybrid")


# --------------------------------------------------------------------------------------------------
# specs
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrajectorySpec:
    """The prescribed load path γ_d(t), rest to rest (paper section 6.1); defaults = maneuver 1.

    Attributes:
        kind: "cylindrical" (profile (6.2) on r, ϕ, z; maneuver 1), "line" (eq. 6.1; maneuver 2),
            "waypoints" (through ``points``: profile (6.2) along a C⁴ spline, or each point at its
            time in ``times``) or "table" (``times`` and ``points``, or a CSV ``file`` with columns
            t, x, y, z, fitted by a C⁴ spline with nodes at most ``node_spacing`` apart).
        start: γ0, load start position [x, y, z] in m (the first point for waypoints and tables).
        target: γf, load target position [x, y, z] in m (the last point for waypoints and tables).
        duration: τ = t_f − t_0 [s] (the last time when ``times`` are given).
        accel_time: τ0, acceleration (= deceleration) time of profile (6.2) [s].
        points: the waypoints or the table's positions [m].
        times: the time of each point [s], from 0, increasing.
        file: the CSV file the table was read from (absolute), or None.
        node_spacing: longest time between the fitted spline's nodes of a table [s].
        ceiling: height z [m] of the plane the rope hangs from, which the path's points must lie
            below; min_radius: the clearance [m] of a line or cylindrical path from the world z
            axis. Both are the crane's, not keys of the file: unchecked (inf, 0) until
            :class:`Scenario` sets them from its URDF (the rotary crane's girder plane z = 0 and
            tower, 0.5 m; a gantry's rail height and no clearance; ``math.inf`` where the
            suspension point changes height).
    """

    kind: str = "cylindrical"
    start: Vector3 = (5.0, 0.0, -5.0)
    target: Vector3 = (-2.0, 2.0, -2.0)
    duration: float = 20.0
    accel_time: float = 5.0
    points: tuple[Vector3, ...] | None = None
    times: tuple[float, ...] | None = None
    file: Path | None = None
    node_spacing: float = 1.0
    ceiling: float = field(default=math.inf, compare=False)  # the crane's, not the path's
    min_radius: float = field(default=0.0, compare=False)

    def __post_init__(self) -> None:
        choice(self.kind, "trajectory.kind", TRAJECTORY_KINDS)
        if self.kind in POINT_KINDS:
            if self.points is None:
                raise ScenarioError(f'trajectory.kind = "{self.kind}" needs trajectory.points')
            if isinstance(self.points, str | bytes) or not isinstance(
                self.points, list | tuple | np.ndarray
            ):
                raise ScenarioError(
                    f"trajectory.points must be a list of [x, y, z] points, got {show(self.points)}"
                )
            points = tuple(vector3(p, f"trajectory.points[{i}]") for i, p in enumerate(self.points))
            if len(points) < 2:
                raise ScenarioError(
                    f"trajectory.points must hold at least 2 points, got {len(points)}"
                )
            object.__setattr__(self, "points", points)
            object.__setattr__(self, "start", points[0])
            object.__setattr__(self, "target", points[-1])
            if self.kind == "table" and self.times is None:
                raise ScenarioError('trajectory.kind = "table" needs trajectory.times')
        if self.times is not None:
            if isinstance(self.times, str | bytes) or not isinstance(
                self.times, list | tuple | np.ndarray
            ):
                raise ScenarioError(f"trajectory.times must be a list of s, got {show(self.times)}")
            times = tuple(number(v, f"trajectory.times[{i}]") for i, v in enumerate(self.times))
            object.__setattr__(self, "times", times)
            if times:
                object.__setattr__(self, "duration", times[-1])
                object.__setattr__(self, "accel_time", min(self.accel_time, times[-1] / 2))
        object.__setattr__(self, "start", vector3(self.start, "trajectory.start"))
        object.__setattr__(self, "target", vector3(self.target, "trajectory.target"))
        duration = number(self.duration, "trajectory.duration")
        object.__setattr__(self, "duration", duration)
        accel = number(self.accel_time, "trajectory.accel_time")
        if accel > duration / 2:
            raise ScenarioError(
                f"trajectory.accel_time = {show(self.accel_time)} must be <= "
                f"trajectory.duration / 2 = {duration / 2:g} s (acceleration plus deceleration "
                "must fit in the maneuver)"
            )
        object.__setattr__(self, "accel_time", accel)
        node_spacing = number(self.node_spacing, "trajectory.node_spacing", gt=0.0)
        object.__setattr__(self, "node_spacing", node_spacing)
        if self.file is not None:
            object.__setattr__(self, "file", Path(self.file))
        self._validate_path()

    @property
    def has_profile(self) -> bool:
        """True when the path is travelled by profile (6.2) (line, cylindrical, untimed waypoints)."""
        return self.kind in ("line", "cylindrical") or (
            self.kind == "waypoints" and self.times is None
        )

    def path(self):
        """The load path (plan/paths.py, plan/splines.py) this table describes (made once)."""
        return self._path

    def sampled(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The time grid at ``dt`` (:func:`time_grid`) and γ_d with its derivatives (5, 3, N) on
        it, computed once per Δt and shared (read-only)."""
        samples = self._samples.get(dt)
        if samples is None:
            t = time_grid(self.duration, dt)
            reference = self.path().reference(t)
            t.flags.writeable = reference.flags.writeable = False
            samples = self._samples[dt] = (t, reference)
        return samples

    @cached_property
    def _samples(self) -> dict[float, tuple[np.ndarray, np.ndarray]]:
        return {}

    def __getstate__(self) -> dict[str, Any]:
        """The fields without the path and samples made from them (a pickled scenario, e.g. a
        sweep's task, stays small; its copy makes them anew, read-only again)."""
        return {k: v for k, v in self.__dict__.items() if k not in ("_path", "_samples")}

    @cached_property
    def _path(self):
        from crane_sim.plan.paths import make_path

        return make_path(
            self.kind, self.start, self.target, self.duration, self.accel_time, self.min_radius,
            points=self.points, times=self.times, node_spacing=self.node_spacing,
            ceiling=self.ceiling,
        )  # fmt: skip

    def on_crane(self, roles: CraneRoles) -> TrajectorySpec:
        """This path on the crane of ``roles``: below its suspension plane, clear of its tower
        (checked again when they differ from this spec's)."""
        site = crane_site(roles)
        if all(getattr(self, key) == value for key, value in site.items()):
            return self
        return replace(self, **site)

    def _validate_path(self) -> None:
        """Let the trajectory module check the path itself (reach, distance from the tower ...)."""
        from crane_sim.plan.paths import TrajectoryError

        try:
            self.path()
        except TrajectoryError as exc:
            message = one_line(str(exc))
            if not message.startswith("trajectory"):
                message = f"trajectory: {message}"
            raise ScenarioError(message) from exc

    def to_dict(self) -> dict[str, Any]:
        """The keys that describe this kind of path (they parse back to the same spec)."""
        if self.kind in ("line", "cylindrical"):
            keys = ("kind", "start", "target", "duration", "accel_time")
        elif self.kind == "waypoints":
            keys = (
                ("kind", "points", "times")
                if self.times
                else ("kind", "points", "duration", "accel_time")
            )
        elif self.file is not None:
            keys = ("kind", "file", "node_spacing")
        else:
            keys = ("kind", "times", "points", "node_spacing")
        out = {key: getattr(self, key) for key in keys}
        if "file" in out:
            out["file"] = str(out["file"])
        return _plain(out)


def crane_site(roles: CraneRoles) -> dict[str, float]:
    """TrajectorySpec's ``ceiling`` and ``min_radius`` for the crane of ``roles``."""
    height = roles.suspension_height
    return {
        "ceiling": math.inf if height is None else height,
        "min_radius": TOWER_CLEARANCE if roles.tower else 0.0,
    }


@dataclass(frozen=True)
class SolverSpec:
    """How the inverse dynamics is computed.

    Attributes:
        method: "flat" (closed form, differential flatness) or "bdf1" (backward Euler, the
            paper's scheme 5.1) ... "bdf5".
        dt: time step Δt [s]; must be > 0 and <= trajectory.duration / 10 (checked by Scenario).
        tol: Newton tolerance: bound on the last update, relative to (1 + |z_i|), weighted 1 for q,
            dt for v and dt² for u.
        max_iter: maximum Newton iterations per step.
    """

    method: str = "bdf1"
    dt: float = 0.01
    tol: float = 1e-10
    max_iter: int = 25

    def __post_init__(self) -> None:
        choice(self.method, "solver.method", SOLVER_METHODS)
        object.__setattr__(self, "dt", number(self.dt, "solver.dt"))
        object.__setattr__(self, "tol", number(self.tol, "solver.tol"))
        object.__setattr__(self, "max_iter", integer(self.max_iter, "solver.max_iter", ge=1))

    @property
    def bdf_order(self) -> int | None:
        """k of BDF-k, or None for the closed form."""
        return None if self.method == "flat" else int(self.method[3:])


@dataclass(frozen=True)
class ControlSpec:
    """Hybrid control (paper section 5.2, eq. 5.2): c̈ + α ċ + β c + γ ∫c dt = 0.

    ``alpha`` and ``gamma`` left as None are resolved on construction to the critically damped
    PID choice of section 6.3: α = sqrt(8 β), γ = α β / 32. After construction both are floats.

    Attributes:
        mode: "open_loop" (feedforward only) or "hybrid" (feedforward + servo-constraint feedback).
        beta: β > 0 [1/s²].
        alpha: α >= 0 [1/s]; default sqrt(8 β).
        gamma: γ >= 0 [1/s³]; default α β / 32.
    """

    mode: str = "open_loop"
    beta: float = 10.0
    alpha: float | None = None
    gamma: float | None = None

    def __post_init__(self) -> None:
        choice(self.mode, "control.mode", CONTROL_MODES)
        beta = number(self.beta, "control.beta")
        alpha = optional_number(self.alpha, "control.alpha")
        if alpha is None:
            alpha = math.sqrt(8.0 * beta)
        gamma = optional_number(self.gamma, "control.gamma")
        if gamma is None:
            given = f"α β / 32, α = {alpha:g}, β = {beta:g}"
            gamma = derived(alpha * beta / 32.0, "control.gamma", given)
        if gamma > alpha * beta:
            raise ScenarioError(
                f"control.gamma = {gamma:g} must be <= control.alpha × control.beta = "
                f"{alpha * beta:g}: with a larger γ the load error of (5.2), c''' + α c'' + β c' "
                "+ γ c = 0, grows without bound (Routh-Hurwitz)"
            )
        object.__setattr__(self, "beta", beta)
        object.__setattr__(self, "alpha", alpha)
        object.__setattr__(self, "gamma", gamma)

    @property
    def gains(self) -> tuple[float, float, float]:
        """(α, β, γ)."""
        assert self.alpha is not None and self.gamma is not None
        return (self.alpha, self.beta, self.gamma)


@dataclass(frozen=True)
class PlantSpec(CraneOverrides):
    """The "real crane" used in closed-loop runs, which may differ from the control model.

    The real crane is the [crane] model with every override key of :data:`OVERRIDES` given here
    applied on top (its load mass, damping, winch, ...: see ``crane_sim.model.parameters``).

    Attributes:
        initial_offset: load start position minus trajectory.start [dx, dy, dz] in m.
        load_mass ... hoist_damping_Ns_per_m: the real crane's values; None = the control model's.
        wind: external force on the load, or None.
    """

    initial_offset: Vector3 = (0.0, 0.0, 0.0)
    wind: Wind | None = None

    def __post_init__(self) -> None:
        offset = vector3(self.initial_offset, "plant.initial_offset", "[dx, dy, dz]")
        object.__setattr__(self, "initial_offset", offset)
        self.check_overrides("plant")
        if self.wind is not None and not isinstance(self.wind, GustWind | TableWind):
            raise ScenarioError(
                f"plant.wind must be a GustWind, a TableWind or None, got {show(self.wind)}"
            )

    def wind_force(self, t: np.ndarray | float) -> np.ndarray:
        """Wind force on the load, shape (3, N); zeros without wind."""
        if self.wind is None:
            return np.zeros((3, np.atleast_1d(np.asarray(t, dtype=float)).size))
        return self.wind.force(t)


_SCENARIO_PARTS: tuple[tuple[str, type, bool], ...] = (
    ("crane", CraneParameters, False),
    ("trajectory", TrajectorySpec, False),
    ("solver", SolverSpec, False),
    ("control", ControlSpec, True),
    ("plant", PlantSpec, True),
)
"""(attribute, type, may be None) of a :class:`Scenario`'s parts."""


def check_name_and_description(name: Any, description: Any) -> None:
    """``name`` must be a non-empty string and ``description`` a string (scenario and sweep files)."""
    if not isinstance(name, str) or not name.strip():
        raise ScenarioError(f"name must be a non-empty string, got {show(name)}")
    if not isinstance(description, str):
        raise ScenarioError(
            f"description must be a string, got {show(description)} ({type(description).__name__})"
        )


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: the crane, the prescribed load motion, the solver, the control loop.

    Attributes:
        name: short identifier (default: the file's stem).
        description: one line saying what the scenario reproduces.
        crane: the crane model data used for inverse dynamics / control.
        trajectory: the prescribed load path.
        solver: how the inverse dynamics is solved.
        control: closed-loop settings, or None (no [control] table: open loop).
        plant: the perturbed "real crane", or None (no [plant] table: plant = model).
        limits: the [limits] table (None: the URDF's effort and velocity limits only).
        source: the scenario file, or None when built in Python.
    """

    name: str = "scenario"
    description: str = ""
    crane: CraneParameters = field(default_factory=CraneParameters)
    trajectory: TrajectorySpec = field(default_factory=TrajectorySpec)
    solver: SolverSpec = field(default_factory=SolverSpec)
    control: ControlSpec | None = None
    plant: PlantSpec | None = None
    limits: Limits | None = None
    source: Path | None = None

    def __post_init__(self) -> None:
        check_name_and_description(self.name, self.description)
        for name, kind, optional in _SCENARIO_PARTS:
            value = getattr(self, name)
            if not isinstance(value, kind) and not (optional and value is None):
                allowed = f"a {kind.__name__}" + (" or None" if optional else "")
                raise ScenarioError(
                    f"Scenario({name}=...) must be {allowed} (the [{name}] table of a scenario "
                    f"file), got {show(value)} ({type(value).__name__})"
                )
        limit = self.trajectory.duration / 10.0
        if self.solver.dt > limit * (1.0 + 1e-12):
            raise ScenarioError(
                f"solver.dt = {self.solver.dt:g} is too large: must be <= trajectory.duration / 10"
                f" = {limit:g} s"
            )
        with_plant = self.control is not None or self.plant is not None
        check_size(self.trajectory.duration, self.solver.dt, with_plant)  # before any allocation
        whole_steps(self.trajectory.duration, self.solver.dt)
        if self.closed_loop and self.solver.method == "flat":
            raise ScenarioError(
                "control.mode = 'hybrid' needs an inverse model to advance in the loop: "
                "solver.method must be one of bdf1 … bdf5, got 'flat'"
            )
        roles = crane_roles(self.crane.urdf, self.crane.load_link, self.crane.inputs)
        object.__setattr__(self, "trajectory", self.trajectory.on_crane(roles))
        if self.plant is not None:  # the plant's overrides must fit the crane too
            check_overrides(roles, self.plant.overrides(), "plant", self.crane.overrides())
        if self.source is not None:
            if not isinstance(self.source, str | Path):
                raise ScenarioError(
                    f"Scenario(source=...) must be a path or None, got {show(self.source)}"
                )
            object.__setattr__(self, "source", Path(self.source))

    @property
    def closed_loop(self) -> bool:
        """True when the control mode is "hybrid"."""
        return self.control is not None and self.control.mode == "hybrid"

    def with_overrides(self, **overrides: Any) -> Scenario:
        """A copy with dotted scenario keys replaced, validated like a sweep case.

        ``scenario.with_overrides(**{"crane.load_mass": 250.0, "trajectory.duration": 30.0})``
        accepts every key a sweep file's ``[grid]`` accepts; ``dt`` and ``method`` are short for
        ``solver.dt`` and ``solver.method``. A value of None restores the key's default. Keys
        derived from others (α, γ from β, see :func:`derived_keys`) are derived again.

        Raises:
            ScenarioError: a key or value that is not allowed, named as in a scenario file.
        """
        if not overrides:
            return self
        values = {SHORTHAND_KEYS.get(key, key): value for key, value in overrides.items()}
        return override_scenario(self, values)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-serialisable dict (paths as strings); its tables parse back unchanged."""
        crane = {f.name: getattr(self.crane, f.name) for f in fields(self.crane)}
        crane["urdf"] = str(self.crane.urdf)
        inputs = self.crane.inputs
        crane["inputs"] = None if inputs is None else {i.name: i.to_dict() for i in inputs}
        out: dict[str, Any] = {
            "name": self.name,
            "description": self.description,
            "source": None if self.source is None else str(self.source),
            "crane": crane,
            "trajectory": self.trajectory.to_dict(),
            "solver": _plain(asdict(self.solver)),
            "control": None if self.control is None else _plain(asdict(self.control)),
            "plant": None,
        }
        if self.plant is not None:
            plant = _plain(
                {
                    f.name: getattr(self.plant, f.name)
                    for f in fields(self.plant)
                    if f.name != "wind"
                }
            )
            wind = self.plant.wind
            plant["wind"] = None if wind is None else {"kind": wind.kind, **_plain(asdict(wind))}
            out["plant"] = plant
        out["limits"] = None if self.limits is None else self.limits.to_dict()
        return out


def _plain(obj: Any) -> Any:
    """Tuples to lists, recursively (JSON has no tuples)."""
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    return obj


def whole_steps(duration: float, dt: float) -> int:
    """The number of steps Δt in the duration; ScenarioError unless it is a whole number."""
    steps = round(duration / dt)
    if steps < 1 or abs(steps * dt - duration) > 1e-9 * max(1.0, duration):
        raise ScenarioError(
            f"solver.dt = {dt} does not divide trajectory.duration = {duration} into whole steps"
        )
    return steps


def time_grid(duration: float, dt: float) -> np.ndarray:
    """t_i = i Δt from 0 to the duration; the duration must be a whole number of steps."""
    steps = whole_steps(duration, dt)
    return np.arange(steps + 1) * (duration / steps)


# --------------------------------------------------------------------------------------------------
# dotted keys: "control.beta", "crane.load_mass", ... (sweep grids and Scenario.with_overrides)
# --------------------------------------------------------------------------------------------------

SCENARIO_TABLES = ("crane", "trajectory", "solver", "control", "plant")
"""The tables a dotted scenario key may start with."""
SHORTHAND_KEYS = {"dt": "solver.dt", "method": "solver.method"}
"""Bare names :meth:`Scenario.with_overrides` accepts for the dotted keys they stand for."""
DERIVED_KEYS = ("control.alpha", "control.gamma")
"""Scenario keys whose default derives from other keys (section 6.3: α² = 8β, 32γ = αβ)."""


def check_dotted_key(key: Any) -> tuple[str, ...]:
    """The parts of a dotted scenario key such as ``"control.beta"``; ScenarioError otherwise."""
    if not isinstance(key, str) or not key.strip():
        raise ScenarioError(f"dotted scenario keys must be strings, got {show(key)}")
    parts = tuple(key.split("."))
    if len(parts) < 2 or parts[0] not in SCENARIO_TABLES or not all(parts):
        raise ScenarioError(
            f'"{key}" is not a dotted scenario key such as "control.beta" '
            f"(its first part must be one of the tables {', '.join(SCENARIO_TABLES)})"
        )
    return parts


def set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    """Set the dotted ``key`` of the nested scenario dict ``data``, creating missing tables."""
    parts = check_dotted_key(key)
    node = data
    for depth, part in enumerate(parts[:-1]):
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        elif not isinstance(child, dict):
            where = ".".join(parts[: depth + 1])
            raise ScenarioError(f'key "{key}": {where} is a value ({show(child)}), not a table')
        node = child
    node[parts[-1]] = copy.deepcopy(value)


def derived_keys(scenario: Scenario) -> tuple[str, ...]:
    """The keys of :data:`DERIVED_KEYS` whose value in ``scenario`` equals its default formula.

    Such keys are derived again when other keys change (sweeping β keeps α = sqrt(8 β)).
    """
    control = scenario.control
    if control is None:
        return ()
    assert control.alpha is not None and control.gamma is not None
    derived = []
    if math.isclose(control.alpha, math.sqrt(8.0 * control.beta), rel_tol=1e-12):
        derived.append("control.alpha")
    if math.isclose(control.gamma, control.alpha * control.beta / 32.0, rel_tol=1e-12):
        derived.append("control.gamma")
    return tuple(derived)


def overridden_data(
    base: Scenario, values: Mapping[str, Any], derived: Sequence[str] | None = None
) -> dict[str, Any]:
    """``base.to_dict()`` with the dotted keys of ``values`` set (not yet validated).

    ``derived`` (default: :func:`derived_keys` of ``base``) are reset to their default unless
    ``values`` sets them, so they are derived again from the new values.
    """
    data = base.to_dict()
    data.pop("source", None)  # not a scenario key: parse_scenario takes it as an argument
    for key in derived_keys(base) if derived is None else derived:
        if key not in values:
            set_dotted(data, key, None)  # None = default, derived again
    for key, value in values.items():
        set_dotted(data, key, value)
    return data


def override_scenario(
    base: Scenario, values: Mapping[str, Any], derived: Sequence[str] | None = None
) -> Scenario:
    """``base`` with the dotted keys of ``values`` replaced, parsed and validated again.

    Relative paths resolve against ``base``'s file (the current folder for a scenario built
    in Python). See :func:`overridden_data` for ``derived``.
    """
    data = overridden_data(base, values, derived)
    base_dir = base.source.parent if base.source is not None else Path.cwd()
    return parse_scenario(data, base_dir, base.name, source=base.source)


# --------------------------------------------------------------------------------------------------
# parsing
# --------------------------------------------------------------------------------------------------

TOP_LEVEL_KEYS = (
    "name", "description", "crane", "trajectory", "solver", "control", "plant", "limits"
)  # fmt: skip
CRANE_KEYS = CraneParameters.keys()
SITE_KEYS = ("ceiling", "min_radius")
"""TrajectorySpec fields that come from the crane (TrajectorySpec.on_crane), not from the file."""
TRAJECTORY_KEYS = tuple(f.name for f in fields(TrajectorySpec) if f.name not in SITE_KEYS)
LIMITS_KEYS = tuple(f.name for f in fields(Limits))
TRAJECTORY_KIND_KEYS = {
    "line": ("kind", "start", "target", "duration", "accel_time"),
    "cylindrical": ("kind", "start", "target", "duration", "accel_time"),
    "waypoints": ("kind", "points", "times", "duration", "accel_time"),
    "table": ("kind", "times", "points", "file", "node_spacing"),
}
"""The keys each trajectory kind takes."""
SOLVER_KEYS = tuple(f.name for f in fields(SolverSpec))
CONTROL_KEYS = tuple(f.name for f in fields(ControlSpec))
PLANT_KEYS = tuple(f.name for f in fields(PlantSpec))


def _without_none(table: Mapping[str, Any]) -> dict[str, Any]:
    """Drop keys set to None (JSON null, as in :meth:`Scenario.to_dict`): None means default."""
    return {k: v for k, v in table.items() if v is not None}


def _parse_crane(table: dict[str, Any] | None, base_dir: Path) -> CraneParameters:
    table = _without_none(table or {})
    check_keys(table, "crane", CRANE_KEYS)
    kwargs: dict[str, Any] = {}
    for key, value in table.items():
        if key in OVERRIDES:
            number(value, f"crane.{key}")  # type and finiteness; bounds are CraneParameters'
            kwargs[key] = value
    if "load_link" in table:
        link = table["load_link"]
        if not isinstance(link, str) or not link.strip():
            raise ScenarioError(f"crane.load_link must be a link name, got {show(link)}")
        kwargs["load_link"] = link
    if "inputs" in table:
        inputs = sub_table(table, "inputs", "crane.inputs")
        assert inputs is not None
        if not inputs:
            raise ScenarioError(
                'crane.inputs is empty: name the joint each input drives, e.g. F_x = "bridge"'
            )
        kwargs["inputs"] = tuple(InputSpec.parse(name, value) for name, value in inputs.items())
    if "urdf" in table:
        raw = table["urdf"]
        if not isinstance(raw, str | Path) or not str(raw).strip():
            raise ScenarioError(
                f"crane.urdf must be a path string, got {show(raw)} ({type(raw).__name__})"
            )
        urdf = Path(raw).expanduser()
        if not urdf.is_absolute():
            urdf = base_dir / urdf
        urdf = urdf.resolve()
        if not urdf.exists():
            raise ScenarioError(
                f"crane.urdf = {show(str(raw))}: file not found (looked for {urdf}; relative "
                f"paths are resolved against the scenario's folder {base_dir})"
            )
        kwargs["urdf"] = urdf
    else:
        kwargs["urdf"] = DEFAULT_URDF
    return CraneParameters(**kwargs)  # bounds and the URDF: one line naming crane.<key>


def _read_table_file(raw: Any, base_dir: Path) -> tuple[Path, list[float], list[list[float]]]:
    """A CSV table of load positions: header t, x, y, z (any order, more columns ignored)."""
    if not isinstance(raw, str | Path) or not str(raw).strip():
        raise ScenarioError(f"trajectory.file must be a path string, got {show(raw)}")
    path = Path(raw).expanduser()
    path = (path if path.is_absolute() else base_dir / path).resolve()
    if not path.exists():
        raise ScenarioError(
            f"trajectory.file = {show(str(raw))}: file not found (looked for {path}; relative "
            f"paths are resolved against the scenario's folder {base_dir})"
        )
    regular_file(path, "CSV", "trajectory.file")
    try:
        with path.open(encoding="utf-8") as handle:
            header = [h.strip() for h in handle.readline().split(",")]
            missing = [c for c in ("t", "x", "y", "z") if c not in header]
            if missing:
                raise ScenarioError(
                    f"trajectory.file = {path}: the header must name the columns t, x, y, z; "
                    f"missing {', '.join(missing)} (header: {', '.join(header)})"
                )
            rows = np.loadtxt(handle, delimiter=",", ndmin=2)
    except ScenarioError:
        raise
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ScenarioError(
            f"trajectory.file = {path}: cannot read it: {one_line(str(exc))}"
        ) from exc
    if rows.shape[0] < 2 or rows.shape[1] != len(header):
        raise ScenarioError(
            f"trajectory.file = {path}: needs at least 2 rows of {len(header)} numbers, got "
            f"{rows.shape[0]} rows of {rows.shape[1] if rows.size else 0}"
        )
    cols = {name: rows[:, i] for i, name in enumerate(header)}
    points = np.column_stack([cols["x"], cols["y"], cols["z"]])
    return path, cols["t"].tolist(), points.tolist()


def _parse_trajectory(
    table: dict[str, Any] | None, base_dir: Path, site: Mapping[str, float]
) -> TrajectorySpec:
    table = _without_none(table or {})
    check_keys(table, "trajectory", TRAJECTORY_KEYS)
    kind = choice(table.get("kind", "cylindrical"), "trajectory.kind", TRAJECTORY_KINDS)
    allowed = TRAJECTORY_KIND_KEYS[kind]
    for key in table:
        if key not in allowed:
            raise ScenarioError(
                f"trajectory.{key} is not used with trajectory.kind = {kind!r}; its keys: "
                f"{', '.join(allowed)}"
            )
    if "times" in table and kind == "waypoints":
        for key in ("duration", "accel_time"):
            if key in table:
                raise ScenarioError(
                    f"trajectory.{key} is not used with trajectory.times (the last time is the "
                    "duration): give one or the other"
                )
    if kind == "table":
        if "file" in table:
            if "times" in table or "points" in table:
                raise ScenarioError(
                    "trajectory.file and trajectory.times/points both give the table: give one"
                )
            table["file"], table["times"], table["points"] = _read_table_file(
                table["file"], base_dir
            )
        elif "times" not in table or "points" not in table:
            raise ScenarioError(
                'trajectory.kind = "table" needs trajectory.times and trajectory.points, or '
                "trajectory.file (a CSV file with columns t, x, y, z)"
            )
    return TrajectorySpec(**table, **site)


def _parse_limits(table: dict[str, Any] | None) -> Limits | None:
    if table is None:
        return None
    table = _without_none(table)
    check_keys(table, "limits", LIMITS_KEYS)
    for key in ("inputs", "speeds"):
        if key in table:
            table[key] = sub_table(table, key, f"limits.{key}")
    return Limits(**table)


def _parse_solver(table: dict[str, Any] | None) -> SolverSpec:
    table = _without_none(table or {})
    check_keys(table, "solver", SOLVER_KEYS)
    return SolverSpec(**table)


def _parse_control(table: dict[str, Any] | None) -> ControlSpec | None:
    if table is None:
        return None
    table = _without_none(table)
    check_keys(table, "control", CONTROL_KEYS)
    return ControlSpec(**table)


def _parse_plant(table: dict[str, Any] | None) -> PlantSpec | None:
    if table is None:
        return None
    table = _without_none(table)
    check_keys(table, "plant", PLANT_KEYS)
    kwargs = dict(table)
    if "wind" in kwargs:
        kwargs["wind"] = parse_wind(kwargs["wind"])
    return PlantSpec(**kwargs)


def parse_scenario(
    data: Mapping[str, Any],
    base_dir: Path,
    name: str,
    *,
    source: Path | None = None,
) -> Scenario:
    """Validate a scenario given as a (TOML-decoded) dict.

    Args:
        data: the decoded document; every table is optional.
        base_dir: folder against which a relative ``crane.urdf`` is resolved.
        name: the scenario's name unless ``data`` has a ``name`` key.
        source: the file the data came from, recorded in :attr:`Scenario.source`.

    Raises:
        ScenarioError: one line naming the offending key, its value and what is allowed.
    """
    if not isinstance(data, Mapping):
        raise ScenarioError(f"a scenario must be a table of keys, got {show(data)}")
    data = _without_none(data)
    check_keys(data, "", TOP_LEVEL_KEYS)
    base_dir = Path(base_dir).resolve()
    scenario_name = data.get("name", name)
    description = data.get("description", "")
    check_name_and_description(scenario_name, description)  # before parsing the tables
    crane = _parse_crane(sub_table(data, "crane", "crane"), base_dir)
    site = crane_site(crane_roles(crane.urdf, crane.load_link, crane.inputs))
    return Scenario(
        name=scenario_name,
        description=description,
        crane=crane,
        trajectory=_parse_trajectory(sub_table(data, "trajectory", "trajectory"), base_dir, site),
        solver=_parse_solver(sub_table(data, "solver", "solver")),
        control=_parse_control(sub_table(data, "control", "control")),
        plant=_parse_plant(sub_table(data, "plant", "plant")),
        limits=_parse_limits(sub_table(data, "limits", "limits")),
        source=source,
    )


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """The TOML table of ``path`` (a ``what`` file); ScenarioError naming the file otherwise."""
    regular_file(path, what)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: malformed TOML: {one_line(str(exc))}") from exc
    except RecursionError:  # tomllib parses nested arrays and inline tables recursively
        raise ScenarioError(
            f"{path}: arrays or inline tables nested too deeply to parse; {what} files nest at "
            f"most {MAX_NESTING} levels"
        ) from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not a UTF-8 text file ({exc.reason})") from exc
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read the {what} file: {exc.strerror}") from exc
    deep = _too_deep(data)
    if deep is not None:
        shown = deep if len(deep) <= 60 else f"{deep[:57]}..."
        raise ScenarioError(
            f"{path}: {shown} nests tables, arrays or dotted keys more than "
            f"{MAX_NESTING} levels deep; {what} files nest at most {MAX_NESTING} levels"
        )
    return data


MAX_NESTING = 16
"""Deepest nesting of tables, arrays and dotted keys a scenario or sweep file may have (the
deepest real one, plant.wind.forces[i][k], has 4 levels)."""


def _too_deep(value: Any, where: str = "", depth: int = 0) -> str | None:
    """The key (``a.b[0][1]``) of the first value nested deeper than MAX_NESTING, or None."""
    if depth > MAX_NESTING:
        return where
    if isinstance(value, Mapping):
        items: Any = ((f"{where}.{k}" if where else str(k), v) for k, v in value.items())
    elif isinstance(value, list):
        items = ((f"{where}[{i}]", v) for i, v in enumerate(value))
    else:
        return None
    for key, item in items:
        found = _too_deep(item, key, depth + 1)
        if found is not None:
            return found
    return None


SCENARIOS_DIR = shipped_folder("scenarios")
"""The shipped scenarios (``scenarios/<name>.toml`` of the repository, package data when installed)."""


def shipped_scenarios() -> list[Path]:
    """The shipped scenario files, sorted by name."""
    return sorted(SCENARIOS_DIR.glob("*.toml")) if SCENARIOS_DIR.is_dir() else []


def resolve_shipped(spec: str | Path, folder: Path, what: str) -> Path:
    """The ``what`` file for ``spec``: an existing path, else the shipped one of that name in ``folder``.

    Raises:
        ScenarioError: neither a file nor a shipped one; the message lists the shipped ones.
    """
    if not isinstance(spec, str | os.PathLike):
        raise ScenarioError(
            f"a {what} is a file's path or a shipped {what}'s name, got {show(spec)}"
        )
    path = Path(spec).expanduser()
    if path.exists() and not path.is_dir():
        return path
    if path.name == str(spec):  # a bare name (no folder part) may be a shipped file
        shipped = folder / f"{str(spec).removesuffix('.toml')}.toml"
        if shipped.is_file():  # also when a folder of that name (an output?) is here
            return shipped
        if path.exists():
            return path
        names = ", ".join(p.stem for p in sorted(folder.glob("*.toml"))) or "none"
        raise ScenarioError(
            f"{what} file not found: {spec} (nor is it a shipped {what}; shipped: {names})"
        )
    if path.exists():
        return path
    raise ScenarioError(f"{what} file not found: {spec}")


def resolve_scenario(spec: str | Path) -> Path:
    """The scenario file for ``spec``: an existing path, else a shipped scenario of that name."""
    return resolve_shipped(spec, SCENARIOS_DIR, "scenario")


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file, or the shipped scenario of that name.

    ``load_scenario("maneuver1_cylindrical")`` loads the shipped scenario (see ``crane-sim list``)
    unless a file of that name exists in the current folder.

    Raises:
        ScenarioError: file missing or unreadable, malformed TOML (with line and column), or any
            invalid key or value; the message starts with the file name.
    """
    path = resolve_scenario(path)
    data = read_toml(path, "scenario")
    resolved = path.resolve()
    try:
        return parse_scenario(data, resolved.parent, path.stem, source=resolved)
    except ScenarioError as exc:
        raise type(exc)(f"{path}: {exc}") from exc
