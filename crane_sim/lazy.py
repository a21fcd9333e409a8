"""A package's public names imported on first use (PEP 562).

A package ``__init__`` that imports its submodules eagerly makes every submodule cost as much as
the whole package: ``crane_sim.plan.paths`` (numpy only) would import Pinocchio through
``crane_sim.plan.limits``. With :func:`lazy_exports` the package's ``__init__`` names where each
public name lives and imports nothing; ``from crane_sim.plan import make_path`` imports only
``crane_sim.plan.paths``. A forked figure or recording writer thus imports only what it uses.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(
    package: str, exports: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """A module's ``__getattr__`` and ``__dir__`` for ``package``: the first imports
    ``exports[name]`` (a submodule's dotted name) on first access of ``name``, keeps the value in
    the package and returns it; the second lists the exports with what the package defines."""

    def __getattr__(name: str) -> Any:
        if name not in exports:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(exports[name]), name)
        setattr(importlib.import_module(package), name, value)
        return value

    def __dir__() -> list[str]:
        return sorted({*vars(importlib.import_module(package)), *exports})

    return __getattr__, __dir__
