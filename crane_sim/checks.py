"""Value checks that name the key: every user mistake becomes one line saying key, value, what is allowed.

Shared by the scenario schema, the sweep files and every spec that validates itself on construction
(paths, wind, ...), so a value built in Python is held to the same rules as one read from TOML.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from crane_sim.errors import ScenarioError

Vector3 = tuple[float, float, float]


def show(value: Any, limit: int = 80) -> str:
    """A short one-line repr of a user value for an error message."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def number(
    value: Any,
    key: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
) -> float:
    """Check that ``value`` is a finite int/float (bools are not numbers) within the bounds."""
    if not is_number(value):
        raise ScenarioError(f"{key} must be a number, got {show(value)} ({type(value).__name__})")
    if not math.isfinite(value):
        raise ScenarioError(f"{key} must be a finite number, got {show(value)}")
    if gt is not None and not value > gt:
        raise ScenarioError(f"{key} must be > {gt:g}, got {show(value)}")
    if ge is not None and not value >= ge:
        raise ScenarioError(f"{key} must be >= {ge:g}, got {show(value)}")
    return float(value)


def optional_number(value: Any, key: str, *, ge: float | None = None) -> float | None:
    return None if value is None else number(value, key, ge=ge)


def vector3(value: Any, key: str, what: str = "[x, y, z]") -> Vector3:
    """Check that ``value`` is a list/tuple/array of exactly 3 finite numbers."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, str | bytes) or not isinstance(value, Sequence):
        raise ScenarioError(f"{key} must be a list of 3 numbers {what}, got {show(value)}")
    if len(value) != 3:
        raise ScenarioError(
            f"{key} must be a list of 3 numbers {what}, got {len(value)} entries: {show(value)}"
        )
    for item in value:
        if not is_number(item) or not math.isfinite(item):
            raise ScenarioError(
                f"{key} must be a list of 3 finite numbers {what}, got {show(value)}"
            )
    return (float(value[0]), float(value[1]), float(value[2]))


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


def check_keys(table: Mapping[str, Any], prefix: str, allowed: Sequence[str]) -> None:
    """Reject keys of ``table`` not in ``allowed``; ``prefix`` names the table (e.g. ``crane``)."""
    for key, value in table.items():
        if key not in allowed:
            where = f"{prefix}.{key}" if prefix else str(key)
            scope = f"[{prefix}]" if prefix else "the top level"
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
