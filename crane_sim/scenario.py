"""TOML scenario schema and validation (DESIGN.md, "Contracts").

A scenario file holds up to five tables, every one optional (an empty file is the paper's
maneuver 1 with the paper's crane data, section 6.2)::

    name = "maneuver1"                  # default: the file's stem
    description = "..."                 # default: ""
    [crane]       # CraneParameters: urdf, load_mass, ..., winch_damping
    [trajectory]  # kind = "line" | "cylindrical", start, target, duration, accel_time
    [solver]      # method = "flat" | "bdf1" ... "bdf5", dt, tol, max_iter
    [control]     # mode = "open_loop" | "hybrid", beta, alpha, gamma
    [plant]       # initial_offset, bridge/trolley/winch_damping,
                  # wind = {kind = "gust" | "table", ...}

Every user mistake raises :class:`~crane_sim.errors.ScenarioError` with one line that names the key
with its table (``crane.load_mass``), the value given and what is allowed. The dataclasses validate
themselves on construction too, so a scenario built in Python is held to the same rules.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from crane_sim.errors import ScenarioError
from crane_sim.parameters import DEFAULT_URDF, CraneParameters

__all__ = [
    "CONTROL_MODES",
    "SOLVER_METHODS",
    "TRAJECTORY_KINDS",
    "WIND_KINDS",
    "ControlSpec",
    "GustWind",
    "PlantSpec",
    "Scenario",
    "SolverSpec",
    "TableWind",
    "TrajectorySpec",
    "load_scenario",
    "parse_scenario",
]

TRAJECTORY_KINDS = ("cylindrical", "line")
SOLVER_METHODS = ("flat", "bdf1", "bdf2", "bdf3", "bdf4", "bdf5")
CONTROL_MODES = ("open_loop", "hybrid")
WIND_KINDS = ("gust", "table")

Vector3 = tuple[float, float, float]


# --------------------------------------------------------------------------------------------------
# value checks shared by the dataclasses and the parser
# --------------------------------------------------------------------------------------------------


def _show(value: Any, limit: int = 80) -> str:
    """A short one-line repr of a user value for an error message."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _number(
    value: Any,
    key: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
) -> float:
    """Check that ``value`` is a finite int/float (bools are not numbers) within the bounds."""
    if not _is_number(value):
        raise ScenarioError(f"{key} must be a number, got {_show(value)} ({type(value).__name__})")
    if not math.isfinite(value):
        raise ScenarioError(f"{key} must be a finite number, got {_show(value)}")
    if gt is not None and not value > gt:
        raise ScenarioError(f"{key} must be > {gt:g}, got {_show(value)}")
    if ge is not None and not value >= ge:
        raise ScenarioError(f"{key} must be >= {ge:g}, got {_show(value)}")
    return float(value)


def _optional_number(value: Any, key: str, *, ge: float | None = None) -> float | None:
    return None if value is None else _number(value, key, ge=ge)


def _vector3(value: Any, key: str, what: str = "[x, y, z]") -> Vector3:
    """Check that ``value`` is a list/tuple/array of exactly 3 finite numbers."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, str | bytes) or not isinstance(value, Sequence):
        raise ScenarioError(f"{key} must be a list of 3 numbers {what}, got {_show(value)}")
    if len(value) != 3:
        raise ScenarioError(
            f"{key} must be a list of 3 numbers {what}, got {len(value)} entries: {_show(value)}"
        )
    for item in value:
        if not _is_number(item) or not math.isfinite(item):
            raise ScenarioError(
                f"{key} must be a list of 3 finite numbers {what}, got {_show(value)}"
            )
    return (float(value[0]), float(value[1]), float(value[2]))


def _choice(value: Any, key: str, allowed: Sequence[str]) -> str:
    """Check that ``value`` is one of the strings ``allowed``."""
    listing = ", ".join(f'"{a}"' for a in allowed)
    if not isinstance(value, str):
        raise ScenarioError(
            f"{key} must be a string, one of {listing}; got {_show(value)} ({type(value).__name__})"
        )
    if value not in allowed:
        raise ScenarioError(
            f"{key} = {_show(value)} is not allowed; allowed: {listing}{_suggest(value, allowed)}"
        )
    return value


def _suggest(word: str, candidates: Sequence[str]) -> str:
    close = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.6)
    return f"; did you mean '{close[0]}'?" if close else ""


def _check_keys(table: Mapping[str, Any], prefix: str, allowed: Sequence[str]) -> None:
    """Reject keys of ``table`` not in ``allowed``; ``prefix`` names the table (e.g. ``crane``)."""
    for key, value in table.items():
        if key not in allowed:
            where = f"{prefix}.{key}" if prefix else str(key)
            scope = f"[{prefix}]" if prefix else "the top level"
            raise ScenarioError(
                f"unknown key {where} (= {_show(value)}); allowed keys of {scope}: "
                f"{', '.join(allowed)}{_suggest(str(key), allowed)}"
            )


def _table(data: Mapping[str, Any], key: str, where: str) -> dict[str, Any] | None:
    """The sub-table ``data[key]`` (None if absent); it must be a table."""
    if key not in data:
        return None
    value = data[key]
    if not isinstance(value, Mapping):
        raise ScenarioError(
            f"{where} must be a table (e.g. [{where}] or {where} = {{ ... }}), got {_show(value)}"
        )
    return dict(value)


def _one_line(text: str) -> str:
    return " ".join(text.split())


# --------------------------------------------------------------------------------------------------
# specs
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrajectorySpec:
    """The prescribed load path γ_d(t), rest to rest (paper section 6.1); defaults = maneuver 1.

    Attributes:
        kind: "cylindrical" (profile (6.2) on r, ϕ, z; maneuver 1) or "line" (eq. 6.1; maneuver 2).
        start: γ0, load start position [x, y, z] in m.
        target: γf, load target position [x, y, z] in m.
        duration: τ = t_f − t_0 [s].
        accel_time: τ0, acceleration (= deceleration) time of profile (6.2) [s].
    """

    kind: str = "cylindrical"
    start: Vector3 = (5.0, 0.0, -5.0)
    target: Vector3 = (-2.0, 2.0, -2.0)
    duration: float = 20.0
    accel_time: float = 5.0

    def __post_init__(self) -> None:
        _choice(self.kind, "trajectory.kind", TRAJECTORY_KINDS)
        object.__setattr__(self, "start", _vector3(self.start, "trajectory.start"))
        object.__setattr__(self, "target", _vector3(self.target, "trajectory.target"))
        duration = _number(self.duration, "trajectory.duration", gt=0.0)
        object.__setattr__(self, "duration", duration)
        accel = _number(self.accel_time, "trajectory.accel_time", gt=0.0)
        if accel > duration / 2:
            raise ScenarioError(
                f"trajectory.accel_time = {_show(self.accel_time)} must be <= "
                f"trajectory.duration / 2 = {duration / 2:g} s (acceleration plus deceleration "
                "must fit in the maneuver)"
            )
        object.__setattr__(self, "accel_time", accel)
        self._validate_path()

    def _validate_path(self) -> None:
        """Let the trajectory module check the path itself (reach, distance from the tower ...)."""
        from crane_sim.trajectory import TrajectoryError, make_path

        try:
            make_path(self.kind, self.start, self.target, self.duration, self.accel_time)
        except TrajectoryError as exc:
            message = _one_line(str(exc))
            if not message.startswith("trajectory"):
                message = f"trajectory: {message}"
            raise ScenarioError(message) from exc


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
        _choice(self.method, "solver.method", SOLVER_METHODS)
        object.__setattr__(self, "dt", _number(self.dt, "solver.dt", gt=0.0))
        object.__setattr__(self, "tol", _number(self.tol, "solver.tol", gt=0.0))
        if not isinstance(self.max_iter, int) or isinstance(self.max_iter, bool):
            raise ScenarioError(
                f"solver.max_iter must be an integer >= 1, got {_show(self.max_iter)} "
                f"({type(self.max_iter).__name__})"
            )
        if self.max_iter < 1:
            raise ScenarioError(f"solver.max_iter must be an integer >= 1, got {self.max_iter}")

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
        _choice(self.mode, "control.mode", CONTROL_MODES)
        beta = _number(self.beta, "control.beta", gt=0.0)
        alpha = _optional_number(self.alpha, "control.alpha", ge=0.0)
        if alpha is None:
            alpha = math.sqrt(8.0 * beta)
        gamma = _optional_number(self.gamma, "control.gamma", ge=0.0)
        if gamma is None:
            gamma = alpha * beta / 32.0
        object.__setattr__(self, "beta", beta)
        object.__setattr__(self, "alpha", alpha)
        object.__setattr__(self, "gamma", gamma)

    @property
    def gains(self) -> tuple[float, float, float]:
        """(α, β, γ)."""
        assert self.alpha is not None and self.gamma is not None
        return (self.alpha, self.beta, self.gamma)


@dataclass(frozen=True)
class GustWind:
    """A sin² force pulse on the load: F(t) = peak sin²(π (t − start)/(end − start)) û.

    Zero outside [start, end]; û = direction / ‖direction‖.

    Attributes:
        peak: maximum force magnitude [N], >= 0.
        direction: direction of the force (any non-zero length), world frame.
        start: time the gust begins [s].
        end: time the gust ends [s], > start.
    """

    kind: ClassVar[str] = "gust"
    peak: float
    direction: Vector3
    start: float
    end: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "peak", _number(self.peak, "plant.wind.peak", ge=0.0))
        direction = _vector3(self.direction, "plant.wind.direction", "[dx, dy, dz]")
        if not any(direction):
            raise ScenarioError(
                f"plant.wind.direction must be a non-zero vector, got {list(direction)}"
            )
        object.__setattr__(self, "direction", direction)
        start = _number(self.start, "plant.wind.start")
        end = _number(self.end, "plant.wind.end")
        if not end > start:
            raise ScenarioError(
                f"plant.wind.end = {_show(self.end)} must be > plant.wind.start = "
                f"{_show(self.start)}"
            )
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "end", end)

    @property
    def unit(self) -> np.ndarray:
        """û, the unit direction, shape (3,)."""
        d = np.asarray(self.direction, dtype=float)
        return d / np.linalg.norm(d)

    def force(self, t: np.ndarray | float) -> np.ndarray:
        """Force on the load [N] at time(s) ``t`` (scalar or 1-D), shape (3, N)."""
        tt = np.atleast_1d(np.asarray(t, dtype=float)).ravel()
        inside = (tt >= self.start) & (tt <= self.end)
        phase = (tt - self.start) / (self.end - self.start)
        magnitude = np.where(inside, self.peak * np.sin(np.pi * phase) ** 2, 0.0)
        return self.unit[:, None] * magnitude[None, :]


@dataclass(frozen=True)
class TableWind:
    """A tabulated force on the load, linearly interpolated; the end values hold outside the table.

    Attributes:
        times: sample times [s], strictly increasing.
        forces: force [fx, fy, fz] in N at each sample time (world frame).
    """

    kind: ClassVar[str] = "table"
    times: tuple[float, ...]
    forces: tuple[Vector3, ...]

    def __post_init__(self) -> None:
        times, forces = self.times, self.forces
        if isinstance(times, np.ndarray):
            times = times.tolist()
        if isinstance(forces, np.ndarray):
            forces = forces.tolist()
        if isinstance(times, str | bytes) or not isinstance(times, Sequence) or not times:
            raise ScenarioError(
                f"plant.wind.times must be a non-empty list of numbers, got {_show(times)}"
            )
        clean_times = tuple(_number(x, f"plant.wind.times[{i}]") for i, x in enumerate(times))
        for i in range(1, len(clean_times)):
            if not clean_times[i] > clean_times[i - 1]:
                raise ScenarioError(
                    f"plant.wind.times must be strictly increasing, but times[{i}] = "
                    f"{_show(times[i])} follows times[{i - 1}] = {_show(times[i - 1])}"
                )
        if isinstance(forces, str | bytes) or not isinstance(forces, Sequence):
            raise ScenarioError(
                f"plant.wind.forces must be a list of [fx, fy, fz] entries, got {_show(forces)}"
            )
        if len(forces) != len(clean_times):
            raise ScenarioError(
                f"plant.wind.forces must have one [fx, fy, fz] per entry of plant.wind.times: "
                f"got {len(forces)} forces for {len(clean_times)} times ({_show(forces)})"
            )
        clean_forces = tuple(
            _vector3(f, f"plant.wind.forces[{i}]", "[fx, fy, fz]") for i, f in enumerate(forces)
        )
        object.__setattr__(self, "times", clean_times)
        object.__setattr__(self, "forces", clean_forces)

    def force(self, t: np.ndarray | float) -> np.ndarray:
        """Force on the load [N] at time(s) ``t`` (scalar or 1-D), shape (3, N)."""
        tt = np.atleast_1d(np.asarray(t, dtype=float)).ravel()
        times = np.asarray(self.times, dtype=float)
        table = np.asarray(self.forces, dtype=float)
        return np.vstack([np.interp(tt, times, table[:, k]) for k in range(3)])


Wind = GustWind | TableWind


@dataclass(frozen=True)
class PlantSpec:
    """The "real crane" used in closed-loop runs, which may differ from the control model.

    Attributes:
        initial_offset: load start position minus trajectory.start [dx, dy, dz] in m.
        bridge_damping: D_φ of the plant [N m s]; None = same as [crane].
        trolley_damping: D_s of the plant [N s/m]; None = same as [crane].
        winch_damping: D_α of the plant [N m s]; None = same as [crane].
        wind: external force on the load, or None.
    """

    initial_offset: Vector3 = (0.0, 0.0, 0.0)
    bridge_damping: float | None = None
    trolley_damping: float | None = None
    winch_damping: float | None = None
    wind: Wind | None = None

    def __post_init__(self) -> None:
        offset = _vector3(self.initial_offset, "plant.initial_offset", "[dx, dy, dz]")
        object.__setattr__(self, "initial_offset", offset)
        for name in ("bridge_damping", "trolley_damping", "winch_damping"):
            value = _optional_number(getattr(self, name), f"plant.{name}", ge=0.0)
            object.__setattr__(self, name, value)
        if self.wind is not None and not isinstance(self.wind, GustWind | TableWind):
            raise ScenarioError(
                f"plant.wind must be a GustWind, a TableWind or None, got {_show(self.wind)}"
            )

    def damping(self, crane: CraneParameters) -> tuple[float, float, float]:
        """The plant's (bridge, trolley, winch) damping, falling back to ``crane``'s values."""

        def pick(own: float | None, model: float) -> float:
            return float(model) if own is None else own

        return (
            pick(self.bridge_damping, crane.bridge_damping),
            pick(self.trolley_damping, crane.trolley_damping),
            pick(self.winch_damping, crane.winch_damping),
        )

    def wind_force(self, t: np.ndarray | float) -> np.ndarray:
        """Wind force on the load, shape (3, N); zeros without wind."""
        if self.wind is None:
            return np.zeros((3, np.atleast_1d(np.asarray(t, dtype=float)).size))
        return self.wind.force(t)


def check_name_and_description(name: Any, description: Any) -> None:
    """``name`` must be a non-empty string and ``description`` a string (scenario and sweep files)."""
    if not isinstance(name, str) or not name.strip():
        raise ScenarioError(f"name must be a non-empty string, got {_show(name)}")
    if not isinstance(description, str):
        raise ScenarioError(
            f"description must be a string, got {_show(description)} ({type(description).__name__})"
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
        source: the scenario file, or None when built in Python.
    """

    name: str = "scenario"
    description: str = ""
    crane: CraneParameters = field(default_factory=CraneParameters)
    trajectory: TrajectorySpec = field(default_factory=TrajectorySpec)
    solver: SolverSpec = field(default_factory=SolverSpec)
    control: ControlSpec | None = None
    plant: PlantSpec | None = None
    source: Path | None = None

    def __post_init__(self) -> None:
        check_name_and_description(self.name, self.description)
        limit = self.trajectory.duration / 10.0
        if self.solver.dt > limit * (1.0 + 1e-12):
            raise ScenarioError(
                f"solver.dt = {self.solver.dt:g} is too large: must be <= trajectory.duration / 10"
                f" = {limit:g} s"
            )
        if self.closed_loop and self.solver.method == "flat":
            raise ScenarioError(
                "control.mode = 'hybrid' needs an inverse model to advance in the loop: "
                "solver.method must be one of bdf1 … bdf5, got 'flat'"
            )
        if self.source is not None:
            object.__setattr__(self, "source", Path(self.source))

    @property
    def closed_loop(self) -> bool:
        """True when the control mode is "hybrid"."""
        return self.control is not None and self.control.mode == "hybrid"

    def with_overrides(self, *, dt: float | None = None, method: str | None = None) -> Scenario:
        """A copy with the solver's ``dt`` and/or ``method`` replaced, validated again."""
        changes: dict[str, Any] = {}
        if dt is not None:
            changes["dt"] = dt
        if method is not None:
            changes["method"] = method
        if not changes:
            return self
        return replace(self, solver=replace(self.solver, **changes))

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-serialisable dict (paths as strings); its tables parse back unchanged."""
        crane = {f.name: getattr(self.crane, f.name) for f in fields(self.crane)}
        crane["urdf"] = str(self.crane.urdf)
        out: dict[str, Any] = {
            "name": self.name,
            "description": self.description,
            "source": None if self.source is None else str(self.source),
            "crane": crane,
            "trajectory": _plain(asdict(self.trajectory)),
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
        return out


def _plain(obj: Any) -> Any:
    """Tuples to lists, recursively (JSON has no tuples)."""
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    return obj


# --------------------------------------------------------------------------------------------------
# parsing
# --------------------------------------------------------------------------------------------------

TOP_LEVEL_KEYS = ("name", "description", "crane", "trajectory", "solver", "control", "plant")
CRANE_KEYS = tuple(f.name for f in fields(CraneParameters))
TRAJECTORY_KEYS = tuple(f.name for f in fields(TrajectorySpec))
SOLVER_KEYS = tuple(f.name for f in fields(SolverSpec))
CONTROL_KEYS = tuple(f.name for f in fields(ControlSpec))
PLANT_KEYS = tuple(f.name for f in fields(PlantSpec))
GUST_KEYS = ("kind", *(f.name for f in fields(GustWind)))
TABLE_KEYS = ("kind", *(f.name for f in fields(TableWind)))


def _without_none(table: Mapping[str, Any]) -> dict[str, Any]:
    """Drop keys set to None (JSON null, as in :meth:`Scenario.to_dict`): None means default."""
    return {k: v for k, v in table.items() if v is not None}


def _parse_crane(table: dict[str, Any] | None, base_dir: Path) -> CraneParameters:
    table = _without_none(table or {})
    _check_keys(table, "crane", CRANE_KEYS)
    kwargs: dict[str, Any] = {}
    for key, value in table.items():
        if key == "urdf":
            continue
        _number(value, f"crane.{key}")  # type and finiteness; bounds are CraneParameters'
        kwargs[key] = value
    if "urdf" in table:
        raw = table["urdf"]
        if not isinstance(raw, str | Path) or not str(raw).strip():
            raise ScenarioError(
                f"crane.urdf must be a path string, got {_show(raw)} ({type(raw).__name__})"
            )
        urdf = Path(raw).expanduser()
        if not urdf.is_absolute():
            urdf = base_dir / urdf
        urdf = urdf.resolve()
        if not urdf.is_file():
            raise ScenarioError(
                f"crane.urdf = {_show(str(raw))}: file not found (looked for {urdf}; relative "
                f"paths are resolved against the scenario's folder {base_dir})"
            )
        kwargs["urdf"] = urdf
    else:
        kwargs["urdf"] = DEFAULT_URDF
    crane = CraneParameters(**kwargs)  # bounds: ParameterError naming crane.<key>, raw value
    as_float = {k: float(v) for k, v in kwargs.items() if k != "urdf" and isinstance(v, int)}
    return replace(crane, **as_float) if as_float else crane


def _parse_trajectory(table: dict[str, Any] | None) -> TrajectorySpec:
    table = _without_none(table or {})
    _check_keys(table, "trajectory", TRAJECTORY_KEYS)
    return TrajectorySpec(**table)


def _parse_solver(table: dict[str, Any] | None) -> SolverSpec:
    table = _without_none(table or {})
    _check_keys(table, "solver", SOLVER_KEYS)
    return SolverSpec(**table)


def _parse_control(table: dict[str, Any] | None) -> ControlSpec | None:
    if table is None:
        return None
    table = _without_none(table)
    _check_keys(table, "control", CONTROL_KEYS)
    return ControlSpec(**table)


def _parse_wind(value: Any) -> Wind:
    if not isinstance(value, Mapping):
        raise ScenarioError(
            'plant.wind must be a table such as { kind = "gust", peak = 100, direction = '
            f"[-1, 0, 0], start = 5, end = 15 }}, got {_show(value)}"
        )
    table = dict(value)
    if "kind" not in table:
        raise ScenarioError(
            f"plant.wind.kind is missing; allowed: {', '.join(f'{k!r}' for k in WIND_KINDS)} "
            f"(got {_show(table)})"
        )
    kind = _choice(table["kind"], "plant.wind.kind", WIND_KINDS)
    cls: type[GustWind] | type[TableWind] = GustWind if kind == "gust" else TableWind
    allowed = GUST_KEYS if kind == "gust" else TABLE_KEYS
    _check_keys(table, "plant.wind", allowed)
    missing = [k for k in allowed if k not in table]
    if missing:
        raise ScenarioError(
            f'plant.wind with kind = "{kind}" needs {", ".join(f"plant.wind.{k}" for k in missing)}'
            f" (keys: {', '.join(allowed)}); got {_show(table)}"
        )
    return cls(**{k: v for k, v in table.items() if k != "kind"})


def _parse_plant(table: dict[str, Any] | None) -> PlantSpec | None:
    if table is None:
        return None
    table = _without_none(table)
    _check_keys(table, "plant", PLANT_KEYS)
    kwargs = dict(table)
    if "wind" in kwargs:
        kwargs["wind"] = _parse_wind(kwargs["wind"])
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
        raise ScenarioError(f"a scenario must be a table of keys, got {_show(data)}")
    data = _without_none(data)
    _check_keys(data, "", TOP_LEVEL_KEYS)
    base_dir = Path(base_dir).resolve()
    scenario_name = data.get("name", name)
    description = data.get("description", "")
    check_name_and_description(scenario_name, description)  # before parsing the tables
    return Scenario(
        name=scenario_name,
        description=description,
        crane=_parse_crane(_table(data, "crane", "crane"), base_dir),
        trajectory=_parse_trajectory(_table(data, "trajectory", "trajectory")),
        solver=_parse_solver(_table(data, "solver", "solver")),
        control=_parse_control(_table(data, "control", "control")),
        plant=_parse_plant(_table(data, "plant", "plant")),
        source=source,
    )


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """The TOML table of ``path`` (a ``what`` file); ScenarioError naming the file otherwise."""
    if not path.is_file():
        where = "is a folder, not a file" if path.is_dir() else "not found"
        raise ScenarioError(f"{what} file {where}: {path}")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: malformed TOML: {_one_line(str(exc))}") from exc
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not a UTF-8 text file ({exc.reason})") from exc
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read the {what} file: {exc.strerror}") from exc


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.

    Raises:
        ScenarioError: file missing or unreadable, malformed TOML (with line and column), or any
            invalid key or value; the message starts with the file name.
    """
    path = Path(path).expanduser()
    data = read_toml(path, "scenario")
    resolved = path.resolve()
    try:
        return parse_scenario(data, resolved.parent, path.stem, source=resolved)
    except ScenarioError as exc:
        raise type(exc)(f"{path}: {exc}") from exc
