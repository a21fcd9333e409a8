"""Monte Carlo samples: the ``[sample]`` table of a sweep file, drawn reproducibly from its seed.

::

    [sample]
    count = 200
    seed = 7
    "plant.trolley_damping" = { dist = "uniform", low = 0.0, high = 150.0 }
    "plant.initial_offset" = { dist = "normal", mean = [0.0, 0.0, 0.5], std = [0.05, 0.05, 0.1] }
    "plant.hoist_damping_Ns_per_m" = { dist = "normal", mean = 15.0, std = 5.0, low = 0.0 }

``uniform`` draws from [low, high); ``normal`` from N(mean, std²), truncated to [low, high] when
either bound is given (by redrawing the values outside, so the shape inside the bounds is kept).
A vector-valued key takes lists for its parameters (a number applies to every component).

Reproducible: key k's values come from their own stream ``numpy.random.default_rng([seed,
crc32(k)])``, so the same seed gives the same sample, and adding or reordering keys leaves the
values of the other keys as they were. Sample i is the same for every grid point of the sweep
(common random numbers: grid points are compared on the same perturbations).
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from crane_sim.checks import check_keys, is_number, show
from crane_sim.errors import ScenarioError

__all__ = ["DISTRIBUTIONS", "Distribution", "Sample", "parse_sample"]

DISTRIBUTIONS = ("uniform", "normal")
_PARAMETERS = {"uniform": ("low", "high"), "normal": ("mean", "std")}
_BOUNDS = ("low", "high")
MAX_REDRAWS = 100
"""A truncated normal gives up after this many rounds of redrawing (its bounds hold no mass)."""


@dataclass(frozen=True)
class Distribution:
    """The distribution of one dotted scenario key.

    Attributes:
        key: the dotted scenario key, e.g. ``plant.trolley_damping``.
        dist: "uniform" or "normal".
        size: None for a scalar key, else the length of the vector (e.g. 3 for an offset).
        params: "low"/"high" (uniform) or "mean"/"std" (normal), one array of ``size or 1`` each.
        low, high: the truncation of a normal (arrays, -inf/+inf where unbounded); for a uniform
            its range.
    """

    key: str
    dist: str
    size: int | None
    params: dict[str, np.ndarray]
    low: np.ndarray
    high: np.ndarray

    def draw(self, count: int, seed: int) -> list[Any]:
        """``count`` values: floats for a scalar key, lists of floats for a vector key."""
        rng = np.random.default_rng([seed, zlib.crc32(self.key.encode("utf-8"))])
        width = self.size or 1
        if self.dist == "uniform":
            values = rng.uniform(self.low, self.high, size=(count, width))
        else:
            values = self._truncated_normal(rng, count, width)
        if self.size is None:
            return [float(v) for v in values[:, 0]]
        return [[float(x) for x in row] for row in values]

    def _truncated_normal(self, rng: np.random.Generator, count: int, width: int) -> np.ndarray:
        mean, std = self.params["mean"], self.params["std"]
        values = rng.normal(mean, std, size=(count, width))
        for _ in range(MAX_REDRAWS):
            outside = (values < self.low) | (values > self.high)
            if not outside.any():
                return values
            fresh = rng.normal(mean, std, size=(count, width))
            values = np.where(outside, fresh, values)
        raise ScenarioError(
            f'[sample] "{self.key}": the bounds [{show(self.low.tolist())}, '
            f"{show(self.high.tolist())}] hold almost none of N(mean, std²); widen them"
        )

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"dist": self.dist}
        for name, value in self.params.items():
            out[name] = _plain(value, self.size)
        if self.dist == "normal":
            for name, value in (("low", self.low), ("high", self.high)):
                if np.isfinite(value).any():
                    out[name] = _plain(value, self.size)
        return out


def _plain(value: np.ndarray, size: int | None) -> Any:
    return float(value[0]) if size is None else [float(v) for v in value]


def _parameter(key: str, name: str, value: Any, size: int | None) -> tuple[np.ndarray, int | None]:
    """One parameter as an array; a list fixes the key's vector size."""
    where = f'[sample] "{key}".{name}'
    if is_number(value):
        if not math.isfinite(value):
            raise ScenarioError(f"{where} must be a finite number, got {show(value)}")
        return np.full(size or 1, float(value)), size
    if isinstance(value, Sequence) and not isinstance(value, str | bytes) and value:
        if not all(is_number(v) and math.isfinite(v) for v in value):
            raise ScenarioError(f"{where} must be a number or a list of numbers, got {show(value)}")
        if size is not None and len(value) != size:
            raise ScenarioError(
                f"{where} has {len(value)} entries, the other parameters of the key {size}: "
                f"{show(value)}"
            )
        return np.asarray(value, dtype=float), len(value)
    raise ScenarioError(f"{where} must be a number or a list of numbers, got {show(value)}")


def parse_distribution(key: str, table: Any) -> Distribution:
    """A ``{ dist = "uniform", low = ..., high = ... }`` table for ``key``, checked."""
    if not isinstance(table, Mapping):
        raise ScenarioError(
            f'[sample] "{key}" must be a table such as {{ dist = "uniform", low = 0.0, '
            f"high = 1.0 }}, got {show(table)}"
        )
    dist = table.get("dist")
    if dist not in DISTRIBUTIONS:
        allowed = ", ".join(f'"{d}"' for d in DISTRIBUTIONS)
        raise ScenarioError(f'[sample] "{key}".dist must be one of {allowed}, got {show(dist)}')
    names = _PARAMETERS[dist]
    allowed_keys = ("dist", *names, *(_BOUNDS if dist == "normal" else ()))
    check_keys(table, f'sample."{key}"', allowed_keys)
    missing = [n for n in names if n not in table]
    if missing:
        raise ScenarioError(
            f'[sample] "{key}" with dist = "{dist}" needs {", ".join(missing)} '
            f"(keys: {', '.join(allowed_keys[1:])})"
        )
    size: int | None = None
    for name in allowed_keys[1:]:  # the first list fixes the vector size
        value = table.get(name)
        if size is None and isinstance(value, Sequence) and not isinstance(value, str):
            size = len(value) or None
    raw: dict[str, np.ndarray] = {}
    for name in allowed_keys[1:]:
        if name in table:
            raw[name], size = _parameter(key, name, table[name], size)
    width = size or 1
    params = {n: np.broadcast_to(raw[n], width).copy() for n in names}
    if dist == "uniform":
        low, high = params["low"], params["high"]
        if not np.all(low < high):
            raise ScenarioError(
                f'[sample] "{key}": low must be < high, got low = {show(table["low"])}, '
                f"high = {show(table['high'])}"
            )
    else:
        if not np.all(params["std"] >= 0):
            raise ScenarioError(f'[sample] "{key}".std must be >= 0, got {show(table["std"])}')
        low = np.broadcast_to(raw.get("low", np.array([-np.inf])), width).copy()
        high = np.broadcast_to(raw.get("high", np.array([np.inf])), width).copy()
        if not np.all(low < high):
            raise ScenarioError(
                f'[sample] "{key}": low must be < high, got low = {show(table.get("low"))}, '
                f"high = {show(table.get('high'))}"
            )
    return Distribution(key=key, dist=dist, size=size, params=params, low=low, high=high)


@dataclass(frozen=True)
class Sample:
    """``count`` draws of the distributions from ``seed``.

    Attributes:
        count: number of samples (>= 1).
        seed: the seed (an integer >= 0).
        distributions: one per dotted key, in file order.
    """

    count: int
    seed: int
    distributions: tuple[Distribution, ...]

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(d.key for d in self.distributions)

    def draw(self) -> list[dict[str, Any]]:
        """The values of every key per sample: ``[{key: value, ...}, ...]`` of length count."""
        columns = {d.key: d.draw(self.count, self.seed) for d in self.distributions}
        return [{key: columns[key][i] for key in self.keys} for i in range(self.count)]

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"count": self.count, "seed": self.seed}
        out.update({d.key: d.to_dict() for d in self.distributions})
        return out


def _flatten(table: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """Unquoted dotted keys arrive as nested tables; a table with ``dist`` is a distribution."""
    out: list[tuple[str, Any]] = []
    for key, value in table.items():
        dotted = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, Mapping) and "dist" not in value:
            out.extend(_flatten(value, dotted))
        else:
            out.append((dotted, value))
    return out


def _whole(table: Mapping[str, Any], name: str, minimum: int) -> int:
    value = table.get(name)
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        raise ScenarioError(f"sample.{name} must be an integer >= {minimum}, got {show(value)}")
    return value


def parse_sample(table: Any, check_key: Any) -> Sample:
    """The ``[sample]`` table; ``check_key(key, where)`` checks that a dotted key is a scenario key.

    Raises:
        ScenarioError: a missing count or seed, an unknown distribution or parameter, bad values.
    """
    if not isinstance(table, Mapping):
        raise ScenarioError(f"sample must be a table ([sample]), got {show(table)}")
    for name in ("count", "seed"):
        if name not in table:
            raise ScenarioError(
                f"sample.{name} is missing: [sample] needs count (cases) and seed (e.g. seed = 7)"
            )
    count, seed = _whole(table, "count", 1), _whole(table, "seed", 0)
    items = _flatten({k: v for k, v in table.items() if k not in ("count", "seed")})
    if not items:
        raise ScenarioError(
            '[sample] has no keys: add e.g. "plant.trolley_damping" = '
            '{ dist = "uniform", low = 0.0, high = 150.0 }'
        )
    distributions = []
    for key, value in items:
        check_key(key, "[sample]")
        distributions.append(parse_distribution(key, value))
    return Sample(count=count, seed=seed, distributions=tuple(distributions))
