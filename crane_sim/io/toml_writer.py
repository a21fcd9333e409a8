"""Write a scenario back as a runnable TOML file (the inverse of :func:`load_scenario`).

``scenario_toml(scenario)`` gives the text of a scenario file whose :func:`load_scenario` is the same
scenario: every key written out (defaults included, so the file does not depend on later default
changes), paths absolute, None (= default) left out. ``dump_toml(table)`` is the general writer:
tables of strings, booleans, numbers (floats in full precision, ``inf``/``nan`` as TOML spells them),
lists of those and nested tables.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from crane_sim.io.scenario import Scenario

__all__ = ["dump_toml", "scenario_toml", "write_scenario_toml"]

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(name: str) -> str:
    return name if _BARE_KEY.match(name) else json.dumps(name, ensure_ascii=False)


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)  # shortest round-trip form; TOML accepts 1e-05, 5.0, -0.0
    if isinstance(value, str | Path):
        return json.dumps(str(value), ensure_ascii=False)  # a TOML basic string
    if isinstance(value, Mapping):
        items = ", ".join(
            f"{_key(str(k))} = {_value(v)}" for k, v in value.items() if v is not None
        )
        return "{ " + items + " }" if items else "{}"
    if isinstance(value, Sequence):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} ({type(value).__name__}) as TOML")


def _blocks(table: Mapping[str, Any], header: str) -> list[str]:
    plain = [
        f"{_key(str(k))} = {_value(v)}"
        for k, v in table.items()
        if v is not None and not isinstance(v, Mapping)
    ]
    blocks = (
        ["\n".join([f"[{header}]", *plain])] if header else (["\n".join(plain)] if plain else [])
    )
    for k, v in table.items():
        if isinstance(v, Mapping):
            blocks += _blocks(v, f"{header}.{_key(str(k))}" if header else _key(str(k)))
    return blocks


def dump_toml(table: Mapping[str, Any]) -> str:
    """``table`` as TOML text: its plain keys first, then each sub-table under its own header."""
    return "\n\n".join(_blocks(table, ""))


def scenario_toml(scenario: Scenario, comment: str = "") -> str:
    """The text of a scenario file that loads as ``scenario`` (``comment`` as leading # lines)."""
    data = scenario.to_dict()
    data.pop("source", None)
    head = "".join(f"# {line}\n" for line in comment.splitlines())
    return head + dump_toml(data) + "\n"


def write_scenario_toml(scenario: Scenario, path: str | Path, comment: str = "") -> Path:
    """Write :func:`scenario_toml` to ``path``."""
    path = Path(path)
    path.write_text(scenario_toml(scenario, comment), encoding="utf-8")
    return path
