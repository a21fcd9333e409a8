"""The sweep file: a base scenario, a ``[grid]`` of dotted scenario keys and a ``[sample]`` table.

::

    name = "gain_study_fig7"                      # default: the file's stem
    description = "..."                           # default: ""
    base = "../perturbed_offset_damping.toml"     # relative to the sweep file
    components = ["ex", "ey", "ez"]               # optional: error panels of the overlay figure
    [grid]
    "control.beta" = [5, 10, 20, 30, 50, 100]     # any key of the scenario schema
    [sample]                                      # optional Monte Carlo (crane_sim.studies.sample)
    count = 200
    seed = 7
    "plant.trolley_damping" = { dist = "uniform", low = 0.0, high = 150.0 }

At least one of [grid] and [sample] is given. The cases are the Cartesian product of the grid in
file order (the last key varies fastest), each grid point combined with every sample. Keys the base
file leaves to their defaults and that derive from other keys (``control.alpha`` = sqrt(8 β),
``control.gamma`` = α β / 32) are derived again in every case, so sweeping β keeps the paper's
critically damped gains. :func:`load_sweep` checks the file and, through
:func:`crane_sim.studies.cases.validate_cases`, every case before anything runs.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from crane_sim.checks import check_keys, show
from crane_sim.errors import ScenarioError
from crane_sim.io.json_write import jsonable
from crane_sim.io.scenario import (
    DERIVED_KEYS,
    SCENARIOS_DIR,
    Scenario,
    check_dotted_key,
    check_name_and_description,
    derived_keys,
    load_scenario,
    read_toml,
    resolve_shipped,
)
from crane_sim.studies.sample import Sample, parse_sample

__all__ = [
    "ERROR_COMPONENTS",
    "SWEEPS_DIR",
    "Sweep",
    "format_value",
    "jsonable",
    "load_sweep",
    "resolve_sweep",
]

SWEEPS_DIR = SCENARIOS_DIR / "sweeps"
"""The shipped sweep files (``scenarios/sweeps/<name>.toml`` of the repository)."""

SWEEP_KEYS = ("name", "description", "base", "components", "grid", "sample")
ERROR_COMPONENTS = ("ex", "ey", "ez")


def format_value(value: Any) -> str:
    """A grid value as it appears in case ids and labels: 10.0 -> "10", 0.25 -> "0.25"."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return value
    return json.dumps(jsonable(value), separators=(",", ":"), ensure_ascii=False)


def check_swept_key(key: Any, where: str) -> None:
    """``key`` must be a dotted scenario key (``[grid]`` or ``[sample]`` named in the message)."""
    try:
        check_dotted_key(key)
    except ScenarioError as exc:
        raise ScenarioError(f"{where} key {exc}") from None


def _normalise_grid(grid: Any) -> tuple[tuple[str, tuple[Any, ...]], ...]:
    items = grid.items() if isinstance(grid, Mapping) else grid
    try:
        pairs = [(key, values) for key, values in items]
    except (TypeError, ValueError):
        raise ScenarioError(
            f"grid must be a table of dotted scenario keys and lists of values, got {show(grid)}"
        ) from None
    clean: list[tuple[str, tuple[Any, ...]]] = []
    seen: set[str] = set()
    for key, values in pairs:
        check_swept_key(key, "[grid]")
        if key in seen:
            raise ScenarioError(f'[grid] key "{key}" is given twice')
        seen.add(key)
        if isinstance(values, str | bytes | Mapping) or not isinstance(values, Sequence):
            raise ScenarioError(
                f'[grid] "{key}" must be a list of values, e.g. "{key}" = [10, 30]; '
                f"got {show(values)}"
            )
        if not values:
            raise ScenarioError(f'[grid] "{key}" is an empty list: give at least one value')
        labels = [format_value(v) for v in values]
        if len(set(labels)) != len(labels):
            twice = sorted({label for label in labels if labels.count(label) > 1})
            raise ScenarioError(f'[grid] "{key}" lists {", ".join(twice)} more than once')
        clean.append((key, tuple(values)))
    return tuple(clean)


@dataclass(frozen=True)
class Sweep:
    """A base scenario, a grid of dotted scenario keys and/or a Monte Carlo sample.

    Attributes:
        name: the sweep's name (output folder ``runs/<name>``, figure ``figures/<name>.png``).
        base: the scenario every case starts from.
        grid: ((dotted key, values), ...) in order; the last key varies fastest; may be empty
            when ``sample`` is given.
        sample: the Monte Carlo sample drawn for every grid point, or None.
        description: one line saying what the sweep reproduces.
        components: error columns drawn in the overlay figure, one panel each (``("ex",)``).
        derived: scenario keys re-derived in every case rather than copied from ``base``
            (default: control.alpha / control.gamma where they equal α = sqrt(8 β), γ = α β / 32;
            :func:`load_sweep` takes them from what the base file leaves out).
        source: the sweep file, or None when built in Python.
    """

    name: str
    base: Scenario
    grid: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    sample: Sample | None = None
    description: str = ""
    components: tuple[str, ...] = ERROR_COMPONENTS
    derived: tuple[str, ...] | None = None
    source: Path | None = None

    def __post_init__(self) -> None:
        check_name_and_description(self.name, self.description)
        if not isinstance(self.base, Scenario):
            raise ScenarioError(f"base must be a Scenario, got {show(self.base)}")
        object.__setattr__(self, "grid", _normalise_grid(self.grid))
        if not self.grid and self.sample is None:
            raise ScenarioError(
                '[grid] is missing: e.g. [grid] "control.beta" = [10, 30] (or a [sample] table)'
            )
        if self.sample is not None and not isinstance(self.sample, Sample):
            raise ScenarioError(f"sample must be a Sample or None, got {show(self.sample)}")
        twice = sorted(set(self.grid_keys) & set(self.sample_keys))
        if twice:
            raise ScenarioError(f"{twice[0]} is both in [grid] and in [sample]: choose one")
        components = self.components
        if isinstance(components, str) or not isinstance(components, Sequence) or not components:
            raise ScenarioError(
                f"components must be a non-empty list of {', '.join(ERROR_COMPONENTS)}, "
                f"got {show(components)}"
            )
        for item in components:
            if item not in ERROR_COMPONENTS:
                raise ScenarioError(
                    f"components: {show(item)} is not allowed; allowed: "
                    f"{', '.join(ERROR_COMPONENTS)}"
                )
        if len(set(components)) != len(components):
            raise ScenarioError(f"components lists a column twice: {show(list(components))}")
        object.__setattr__(self, "components", tuple(components))
        derived = derived_keys(self.base) if self.derived is None else tuple(self.derived)
        object.__setattr__(self, "derived", derived)
        if self.source is not None:
            object.__setattr__(self, "source", Path(self.source))

    @property
    def grid_keys(self) -> tuple[str, ...]:
        """The grid's dotted keys, in order."""
        return tuple(key for key, _ in self.grid)

    @property
    def sample_keys(self) -> tuple[str, ...]:
        """The sampled dotted keys, in order (empty without [sample])."""
        return () if self.sample is None else self.sample.keys

    @property
    def grid_size(self) -> int:
        """Number of grid points (1 without a grid); computed without building them."""
        return math.prod(len(values) for _, values in self.grid)

    @property
    def sample_count(self) -> int:
        return 1 if self.sample is None else self.sample.count

    def __len__(self) -> int:
        return self.grid_size * self.sample_count

    def to_dict(self) -> dict[str, Any]:
        """The sweep definition as plain JSON (the base scenario as its own dict)."""
        return jsonable(
            {
                "name": self.name,
                "description": self.description,
                "source": None if self.source is None else str(self.source),
                "base": self.base.to_dict(),
                "grid": {key: list(values) for key, values in self.grid},
                "sample": None if self.sample is None else self.sample.to_dict(),
                "components": list(self.components),
                "derived": list(self.derived or ()),
            }
        )

    def fingerprint(self) -> str:
        """A hash of what determines the cases (not the name, description or file location)."""
        definition = self.to_dict()
        for key in ("name", "description", "source", "components"):
            definition.pop(key)
        definition["base"].pop("source", None)
        text = json.dumps(definition, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def _flatten_grid(table: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """``{"control": {"beta": [...]}}`` (unquoted dotted TOML keys) -> ``[("control.beta", [...])]``."""
    out: list[tuple[str, Any]] = []
    for key, value in table.items():
        dotted = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, Mapping):
            out.extend(_flatten_grid(value, dotted))
        else:
            out.append((dotted, value))
    return out


def _derived_in_file(base: Scenario) -> tuple[str, ...]:
    """The derived keys (control.alpha, control.gamma) that the base scenario file leaves out."""
    if base.control is None or base.source is None:
        return ()
    control = read_toml(base.source, "scenario").get("control") or {}
    return tuple(key for key in DERIVED_KEYS if key.split(".", 1)[1] not in control)


def parse_sweep(data: Mapping[str, Any], path: Path) -> Sweep:
    """A sweep from the decoded file ``data`` (``path`` locates the base); the cases not checked."""
    check_keys(data, "", SWEEP_KEYS)
    raw_base = data.get("base")
    if raw_base is None:
        raise ScenarioError(
            'base is missing: the scenario file to sweep over, e.g. base = "../wind_gust.toml"'
        )
    if not isinstance(raw_base, str) or not raw_base.strip():
        raise ScenarioError(f"base must be a path string, got {show(raw_base)}")
    base_path = Path(raw_base).expanduser()
    if not base_path.is_absolute():
        base_path = path.resolve().parent / base_path
    try:
        base = load_scenario(base_path)
    except ScenarioError as exc:
        raise ScenarioError(f"base = {raw_base!r}: {exc}") from exc
    grid = data.get("grid", {})
    if not isinstance(grid, Mapping):
        raise ScenarioError(f"grid must be a table ([grid]), got {show(grid)}")
    if "grid" in data and not grid:
        raise ScenarioError('grid is empty: give at least one key, e.g. "control.beta" = [10, 30]')
    sample = parse_sample(data["sample"], check_swept_key) if "sample" in data else None
    return Sweep(
        name=data.get("name", path.stem),
        description=data.get("description", ""),
        base=base,
        grid=tuple(_flatten_grid(grid)),
        sample=sample,
        components=data.get("components", ERROR_COMPONENTS),
        derived=_derived_in_file(base),
        source=path.resolve(),
    )


def load_sweep(path: str | Path, max_cases: int | None = None) -> Sweep:
    """Read and validate a sweep file, its base scenario and every case.

    Args:
        path: the sweep file.
        max_cases: refuse more cases than this (default
            :data:`crane_sim.studies.cases.MAX_CASES`), before building any.

    Raises:
        ScenarioError: file missing or malformed, an unknown or bad key, a base scenario that is
            not valid, too many cases, a value that a case rejects; the message starts with the
            file.
    """
    from crane_sim.studies.cases import validate_cases

    path = Path(path).expanduser()
    data = read_toml(path, "sweep")
    try:
        sweep = parse_sweep(data, path)
        validate_cases(sweep, max_cases)
    except ScenarioError as exc:
        raise ScenarioError(f"{path}: {exc}") from exc
    return sweep


def resolve_sweep(spec: str | Path) -> Path:
    """The sweep file for ``spec``: an existing path, else a shipped sweep of that name.

    Raises:
        ScenarioError: neither a file nor a shipped sweep; the message lists the shipped ones.
    """
    return resolve_shipped(spec, SWEEPS_DIR, "sweep")
