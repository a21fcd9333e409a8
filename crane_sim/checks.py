"""Value checks that name the key: every user mistake becomes one line saying key, value, what is allowed.

Shared by the scenario schema, the sweep files and every spec that validates itself on construction
(paths, wind, ...), so a value built in Python is held to the same rules as one read from TOML.
"""

from __future__ import annotations

import difflib
import math
import numbers
import os
import re
import stat
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from crane_sim.errors import ScenarioError

Vector3 = tuple[float, float, float]


def show(value: Any, limit: int = 80) -> str:
    """A short one-line repr of a user value for an error message."""
    try:
        text = repr(value)
    except RecursionError:  # a value nested thousands of levels deep
        return f"<a {type(value).__name__} nested too deeply to show>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def is_number(value: Any) -> bool:
    """A real number: int, float or a numpy integer/float scalar; never a bool (nor numpy's)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


@dataclass(frozen=True)
class Bounds:
    """The physically sensible range of a numeric key: ``low`` (or above) to ``high``; units named.

    Attributes:
        low: smallest value allowed (None: no lower bound).
        high: largest value allowed (None: no upper bound).
        unit: the key's unit, shown in the message.
        low_open: the lower bound itself is not allowed (``> low`` instead of ``>= low``).
    """

    low: float | None = None
    high: float | None = None
    unit: str = ""
    low_open: bool = False

    def allows(self, value: float) -> bool:
        if self.low is not None and not (value > self.low if self.low_open else value >= self.low):
            return False
        return self.high is None or value <= self.high

    def describe(self) -> str:
        """The rule, e.g. ``>= 0.001 and <= 10 m``."""
        parts = []
        if self.low is not None:
            parts.append(f"{'>' if self.low_open else '>='} {self.low:g}")
        if self.high is not None:
            parts.append(f"<= {self.high:g}")
        rule = " and ".join(parts) or "any finite number"
        return f"{rule} {self.unit}".rstrip()


TIME = Bounds(-1e6, 1e6, "s")
"""A time of the scenario's clock: within about eleven days either side of t = 0."""
FORCE = Bounds(-1e6, 1e6, "N")
"""An external force component on the load (1 MN is far beyond any wind on a crane load)."""
POSITION = Bounds(-1e4, 1e4, "m")
"""A world coordinate of the load (10 km is beyond any crane's reach)."""

BOUNDS: dict[str, Bounds] = {
    # [crane]: the control model (eq. 2.1)
    "crane.load_mass": Bounds(1e-3, 1e6, "kg"),
    "crane.trolley_mass": Bounds(0.0, 1e6, "kg"),
    "crane.bridge_mass": Bounds(0.0, 1e7, "kg"),
    "crane.bridge_inertia": Bounds(0.0, 1e9, "kg·m²"),
    "crane.winch_inertia": Bounds(0.0, 1e4, "kg·m²"),
    "crane.winch_radius": Bounds(1e-3, 10.0, "m"),
    "crane.gravity": Bounds(0.1, 100.0, "m/s²"),
    "crane.bridge_damping": Bounds(
        0.0, 1e6, "N·m·s or N·s/m"
    ),  # as the first carrier turns or slides
    "crane.trolley_damping": Bounds(0.0, 1e6, "N·s/m or N·m·s"),
    "crane.hoist_damping_Ns_per_m": Bounds(
        0.0, 1e7, "N·s/m"
    ),  # D_α / r_w² on the rope length (2.1)
    # [crane] derived: what the winch puts on the hoist coordinate l
    "crane.winch_inertia / crane.winch_radius²": Bounds(0.0, 1e7, "kg"),
    # [trajectory]
    "trajectory.start": POSITION,
    "trajectory.target": POSITION,
    "trajectory.duration": Bounds(0.0, 1e6, "s", low_open=True),
    "trajectory.accel_time": Bounds(0.0, 1e6, "s", low_open=True),
    "trajectory.points": POSITION,
    "trajectory.times": Bounds(0.0, 1e6, "s"),
    "trajectory.node_spacing": Bounds(0.0, 1e6, "s", low_open=True),
    # [solver]
    "solver.dt": Bounds(0.0, 1e3, "s", low_open=True),
    "solver.tol": Bounds(1e-14, 1e-2),
    "solver.max_iter": Bounds(1, 1000, "iterations"),  # Newton converges in a few or not at all
    # [control]: gains of (5.2)
    "control.beta": Bounds(0.0, 1e4, "1/s²", low_open=True),
    "control.alpha": Bounds(0.0, 1e3, "1/s"),
    "control.gamma": Bounds(0.0, 1e5, "1/s³"),
    # [plant]: the real crane (its overrides of the [crane] values: at the end of this table)
    "plant.initial_offset": Bounds(-1e3, 1e3, "m"),
    "plant.winch_inertia / crane.winch_radius²": Bounds(0.0, 1e7, "kg"),
    "plant.wind.peak": Bounds(0.0, 1e6, "N"),
    "plant.wind.direction": Bounds(),
    "plant.wind.start": TIME,
    "plant.wind.end": TIME,
    "plant.wind.times": TIME,
    "plant.wind.forces": FORCE,
    # [limits]: bounds the motion must keep (the units depend on the named input or joint)
    "limits.max_swing": Bounds(0.0, math.pi / 2, "rad", low_open=True),
    "limits.min_tension": Bounds(0.0, 1e8, "N", low_open=True),
    "limits.inputs.*": Bounds(0.0, 1e9, low_open=True),
    "limits.speeds.*": Bounds(0.0, 1e4, low_open=True),
}
"""The allowed range of every numeric scenario key, by dotted key: the one place bounds live.

:func:`number` and :func:`vector3` apply the entry of their key (a vector's to each component).
Indices are ignored (``plant.wind.times[3]`` uses ``plant.wind.times``) and a ``*`` entry covers a
table of names (``limits.inputs.*`` covers ``limits.inputs.M_b``, ``crane.inputs.*.winch_radius``
covers ``crane.inputs.M_w.winch_radius``). Keys of derived values (the
winch's inertia on l, ...) are spelled as their formula; :func:`derived` checks them. A new key
gets its range by adding a line here.
"""
BOUNDS.update(
    {  # [plant] overrides any value of the control model's [crane] within the same range
        f"plant.{key.split('.', 1)[1]}": bounds
        for key, bounds in BOUNDS.items()
        if key.startswith("crane.") and "/" not in key
    }
)


def bounds_of(key: str) -> Bounds | None:
    """The :data:`BOUNDS` entry of ``key``: indices dropped, then the exact key, then the first
    entry whose ``*`` parts stand for ``key``'s names there (``crane.inputs.*.winch_radius``)."""
    bare = re.sub(r"\[[^\]]*\]", "", key)
    if bare in BOUNDS:
        return BOUNDS[bare]
    parts = bare.split(".")
    for pattern, bounds in BOUNDS.items():
        wanted = pattern.split(".")
        same_length = "*" in wanted and len(wanted) == len(parts)
        if same_length and all(w in ("*", p) for w, p in zip(wanted, parts, strict=True)):
            return bounds
    return None


def _check_bounds(value: float, key: str, shown: Any) -> None:
    bounds = bounds_of(key)
    if bounds is not None and not bounds.allows(value):
        raise ScenarioError(f"{key} must be {bounds.describe()}, got {show(shown)}")


def number(
    value: Any,
    key: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
) -> float:
    """Check that ``value`` is a finite real number (bools are not) within the bounds.

    The bounds are ``gt`` / ``ge`` and the key's entry in :data:`BOUNDS`. Returns a Python float.
    """
    if not is_number(value):
        raise ScenarioError(f"{key} must be a number, got {show(value)} ({type(value).__name__})")
    as_float = _as_float(value, key)
    if not math.isfinite(as_float):
        raise ScenarioError(f"{key} must be a finite number, got {show(value)}")
    if gt is not None and not as_float > gt:
        raise ScenarioError(f"{key} must be > {gt:g}, got {show(value)}")
    if ge is not None and not as_float >= ge:
        raise ScenarioError(f"{key} must be >= {ge:g}, got {show(value)}")
    _check_bounds(as_float, key, value)
    return as_float


def _as_float(value: Any, key: str) -> float:
    """``value`` as a Python float; a float32/float16 as its shortest decimal (0.01, not 0.0099...)."""
    if isinstance(value, np.floating) and value.dtype.itemsize < 8:
        return float(str(value))
    try:
        return float(value)
    except OverflowError:  # an int beyond the float range
        raise ScenarioError(f"{key} must be a finite number, got {show(value)}") from None


def integer(value: Any, key: str, *, ge: int | None = None) -> int:
    """Check that ``value`` is an int (or a numpy integer; not a bool) within ``ge`` and BOUNDS."""
    low = "" if ge is None else f" >= {ge}"
    if not isinstance(value, numbers.Integral) or isinstance(value, bool | np.bool_):
        raise ScenarioError(
            f"{key} must be an integer{low}, got {show(value)} ({type(value).__name__})"
        )
    as_int = int(value)
    if ge is not None and as_int < ge:
        raise ScenarioError(f"{key} must be an integer{low}, got {show(value)}")
    _check_bounds(as_int, key, value)
    return as_int


def optional_number(value: Any, key: str, *, ge: float | None = None) -> float | None:
    return None if value is None else number(value, key, ge=ge)


def derived(value: float, formula: str, given: str) -> float:
    """Check a value derived from keys (``formula`` names it, ``given`` shows the keys' values)."""
    bounds = bounds_of(formula)
    if not math.isfinite(value) or (bounds is not None and not bounds.allows(value)):
        rule = "finite" if bounds is None else bounds.describe()
        raise ScenarioError(f"{formula} = {value:.6g} (from {given}) must be {rule}")
    return value


def vector3(value: Any, key: str, what: str = "[x, y, z]") -> Vector3:
    """Check that ``value`` is a list/tuple/array of exactly 3 finite numbers within BOUNDS."""
    if isinstance(value, np.ndarray):
        value = list(value) if value.ndim == 1 else value.tolist()  # numpy scalars: as number()
    if isinstance(value, str | bytes) or not isinstance(value, Sequence):
        raise ScenarioError(f"{key} must be a list of 3 numbers {what}, got {show(value)}")
    if len(value) != 3:
        raise ScenarioError(
            f"{key} must be a list of 3 numbers {what}, got {len(value)} entries: {show(value)}"
        )
    for item in value:
        if not is_number(item) or not math.isfinite(_as_float(item, key)):
            raise ScenarioError(
                f"{key} must be a list of 3 finite numbers {what}, got {show(value)}"
            )
    x, y, z = (_as_float(item, key) for item in value)
    for index, component in enumerate((x, y, z)):
        _check_bounds(component, f"{key}[{index}]", value[index])
    return (x, y, z)


def choice(value: Any, key: str, allowed: Sequence[str]) -> str:
    """Check that ``value`` is one of the strings ``allowed``."""
    listing = ", ".join(f'"{a}"' for a in allowed)
    if not isinstance(value, str):
        raise ScenarioError(
            f"{key} must be a string, one of {listing}; got {show(value)} ({type(value).__name__})"
        )
    if value not in allowed:
        raise ScenarioError(
            f"{key} = {show(value)} is not allowed; allowed: {listing}{suggest(value, allowed)}"
        )
    return value


def suggest(word: str, candidates: Sequence[str]) -> str:
    close = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.6)
    return f"; did you mean '{close[0]}'?" if close else ""


RENAMED_KEYS: dict[str, str] = {
    "winch_damping": (
        "its unit was ambiguous (the paper's D_alpha = 15 'Ns'); give the damping of the rope "
        "length as {prefix}.hoist_damping_Ns_per_m in N·s/m, D_alpha / r_w² of a winch damped "
        "D_alpha N·m·s on its angle (15 N·m·s with r_w = 0.1 m is 1500 N·s/m)"
    ),
}
"""Keys that no longer exist, with what to write instead ({prefix}: the table, e.g. plant)."""


def check_keys(table: Mapping[str, Any], prefix: str, allowed: Sequence[str]) -> None:
    """Reject keys of ``table`` not in ``allowed``; ``prefix`` names the table (e.g. ``crane``)."""
    for key, value in table.items():
        if key not in allowed:
            where = f"{prefix}.{key}" if prefix else str(key)
            scope = f"[{prefix}]" if prefix else "the top level"
            if key in RENAMED_KEYS:
                hint = RENAMED_KEYS[key].format(prefix=prefix)
                raise ScenarioError(f"{where} (= {show(value)}) is no longer a key: {hint}")
            raise ScenarioError(
                f"unknown key {where} (= {show(value)}); allowed keys of {scope}: "
                f"{', '.join(allowed)}{suggest(str(key), allowed)}"
            )


def sub_table(data: Mapping[str, Any], key: str, where: str) -> dict[str, Any] | None:
    """The sub-table ``data[key]`` (None if absent); it must be a table."""
    if key not in data:
        return None
    value = data[key]
    if not isinstance(value, Mapping):
        raise ScenarioError(
            f"{where} must be a table (e.g. [{where}] or {where} = {{ ... }}), got {show(value)}"
        )
    return dict(value)


def one_line(text: str) -> str:
    return " ".join(text.split())


_FILE_KINDS = {
    stat.S_ISDIR: "a folder",
    stat.S_ISCHR: "a character device",
    stat.S_ISBLK: "a block device",
    stat.S_ISFIFO: "a named pipe",
    stat.S_ISSOCK: "a socket",
}


def regular_file(path: Path, what: str, key: str | None = None) -> None:
    """``path`` must be an existing, readable regular file, else one line saying what it is
    (/dev/null is a character device, not a missing file; a named pipe would block the reader).
    Messages start with ``key`` where given (the ``crane.urdf`` that named the file)."""
    start = f"{key}: " if key else ""
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        raise ScenarioError(f"{start or what + ' '}file not found: {path}") from None
    except OSError as exc:
        raise ScenarioError(f"{start}cannot read {path}: {exc.strerror}") from None
    for test, kind in _FILE_KINDS.items():
        if test(mode):
            raise ScenarioError(f"{start}{path} is {kind}, not a {what} file")
    if not os.access(path, os.R_OK):
        raise ScenarioError(f"{start}cannot read {path}: permission denied")
