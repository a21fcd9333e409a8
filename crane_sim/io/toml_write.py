"""A small TOML writer for scenario files (strings, numbers, booleans, lists and tables).

Python's tomllib only reads; what a scenario holds is simple enough to write here rather than
add a dependency. ``None`` means "not given" and is left out. :func:`dumps` output parses back with
tomllib to the same data (floats written with repr, so exactly).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["dumps"]


def _value(value: Any, key: str) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"{key}: TOML scenario values must be finite, got {value!r}")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # a JSON string is a TOML basic string
    if isinstance(value, Sequence):
        return "[" + ", ".join(_value(v, key) for v in value) + "]"
    raise TypeError(f"{key}: cannot write {type(value).__name__} to TOML")


def _table(data: Mapping[str, Any], prefix: str, out: list[str]) -> None:
    scalars = {k: v for k, v in data.items() if v is not None and not isinstance(v, Mapping)}
    tables = {k: v for k, v in data.items() if isinstance(v, Mapping)}
    if prefix and (scalars or not tables):
        out.append(f"\n[{prefix}]")
    for key, value in scalars.items():
        out.append(f"{_key(key)} = {_value(value, key)}")
    for key, value in tables.items():
        _table(value, f"{prefix}.{_key(key)}" if prefix else _key(key), out)


def _key(key: str) -> str:
    bare = key.replace("_", "").replace("-", "").isalnum() and key.isascii()
    return key if bare else json.dumps(key)


def dumps(data: Mapping[str, Any]) -> str:
    """``data`` as a TOML document: top-level keys first, then one ``[table]`` per mapping."""
    out: list[str] = []
    _table(data, "", out)
    return "\n".join(out).lstrip("\n") + "\n"
