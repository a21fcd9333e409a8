"""External force on the load of the plant (the "real crane"): a gust pulse or a tabulated force.

Section 6.3 of the paper perturbs the crane with wind (Figs. 8-10); these models give that force
F_ext(t) in the world frame, which the plant applies at the load through its frame Jacobian.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any, ClassVar

import numpy as np

from crane_sim.checks import Vector3, check_keys, choice, number, show, vector3
from crane_sim.errors import ScenarioError

WIND_KINDS = ("gust", "table")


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
        object.__setattr__(self, "peak", number(self.peak, "plant.wind.peak", ge=0.0))
        direction = vector3(self.direction, "plant.wind.direction", "[dx, dy, dz]")
        if not any(direction):
            raise ScenarioError(
                f"plant.wind.direction must be a non-zero vector, got {list(direction)}"
            )
        object.__setattr__(self, "direction", direction)
        start = number(self.start, "plant.wind.start")
        end = number(self.end, "plant.wind.end")
        if not end > start:
            raise ScenarioError(
                f"plant.wind.end = {show(self.end)} must be > plant.wind.start = {show(self.start)}"
            )
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "end", end)

    @property
    def unit(self) -> np.ndarray:
        """û, the unit direction, shape (3,).

        The direction is scaled by its largest component first, so neither huge components
        ([1e308, 1e308, 0]: the norm overflows) nor tiny ones ([1e-320, 0, 0]: it underflows)
        lose the direction.
        """
        d = np.asarray(self.direction, dtype=float)
        d = d / np.abs(d).max()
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
                f"plant.wind.times must be a non-empty list of numbers, got {show(times)}"
            )
        clean_times = tuple(number(x, f"plant.wind.times[{i}]") for i, x in enumerate(times))
        for i in range(1, len(clean_times)):
            if not clean_times[i] > clean_times[i - 1]:
                raise ScenarioError(
                    f"plant.wind.times must be strictly increasing, but times[{i}] = "
                    f"{show(times[i])} follows times[{i - 1}] = {show(times[i - 1])}"
                )
        if isinstance(forces, str | bytes) or not isinstance(forces, Sequence):
            raise ScenarioError(
                f"plant.wind.forces must be a list of [fx, fy, fz] entries, got {show(forces)}"
            )
        if len(forces) != len(clean_times):
            raise ScenarioError(
                f"plant.wind.forces must have one [fx, fy, fz] per entry of plant.wind.times: "
                f"got {len(forces)} forces for {len(clean_times)} times ({show(forces)})"
            )
        clean_forces = tuple(
            vector3(f, f"plant.wind.forces[{i}]", "[fx, fy, fz]") for i, f in enumerate(forces)
        )
        object.__setattr__(self, "times", clean_times)
        object.__setattr__(self, "forces", clean_forces)
        # as arrays once: a call then costs a binary search per time, not a pass over the table
        object.__setattr__(self, "_times", np.asarray(clean_times, dtype=float))
        object.__setattr__(self, "_table", np.asarray(clean_forces, dtype=float).T.copy())

    def force(self, t: np.ndarray | float) -> np.ndarray:
        """Force on the load [N] at time(s) ``t`` (scalar or 1-D), shape (3, N)."""
        tt = np.atleast_1d(np.asarray(t, dtype=float)).ravel()
        return np.vstack([np.interp(tt, self._times, column) for column in self._table])


Wind = GustWind | TableWind
GUST_KEYS = ("kind", *(f.name for f in fields(GustWind)))
TABLE_KEYS = ("kind", *(f.name for f in fields(TableWind)))
"""The keys of a [plant.wind] table of each kind."""


def parse_wind(value: Any) -> Wind:
    """The wind of a [plant] table (or of summary.json's scenario): GustWind or TableWind."""
    if not isinstance(value, Mapping):
        raise ScenarioError(
            'plant.wind must be a table such as { kind = "gust", peak = 100, direction = '
            f"[-1, 0, 0], start = 5, end = 15 }}, got {show(value)}"
        )
    table = dict(value)
    if "kind" not in table:
        raise ScenarioError(
            f"plant.wind.kind is missing; allowed: {', '.join(f'{k!r}' for k in WIND_KINDS)} "
            f"(got {show(table)})"
        )
    kind = choice(table["kind"], "plant.wind.kind", WIND_KINDS)
    cls: type[GustWind] | type[TableWind] = GustWind if kind == "gust" else TableWind
    allowed = GUST_KEYS if kind == "gust" else TABLE_KEYS
    check_keys(table, "plant.wind", allowed)
    missing = [k for k in allowed if k not in table]
    if missing:
        raise ScenarioError(
            f'plant.wind with kind = "{kind}" needs {", ".join(f"plant.wind.{k}" for k in missing)}'
            f" (keys: {', '.join(allowed)}); got {show(table)}"
        )
    return cls(**{k: v for k, v in table.items() if k != "kind"})
