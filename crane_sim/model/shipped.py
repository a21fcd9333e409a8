"""Where the shipped data lives: the URDFs of ``models/`` and the scenarios of ``scenarios/``.

In the repository both folders sit at the top level, beside the package (DESIGN.md fixes the
layout). A built wheel carries them as package data under ``crane_sim/_data/`` (pyproject.toml maps
the folders there), found through :mod:`importlib.resources`; a source checkout or an editable
install has no ``_data`` and uses the top-level folders. Either way the two keep their relative
layout, so a shipped scenario's ``urdf = "../models/crane.urdf"`` resolves in both.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

__all__ = ["SHIPPED_FOLDERS", "shipped_folder"]

SHIPPED_FOLDERS = ("models", "scenarios")
"""The data folders that travel with the package."""

_PACKAGE_DATA = "_data"
"""Sub-folder of the installed package holding the shipped folders (pyproject.toml)."""


def shipped_folder(name: str) -> Path:
    """The folder of shipped ``name`` data ("models" or "scenarios"), installed or in a checkout."""
    if name not in SHIPPED_FOLDERS:
        raise ValueError(f"no shipped folder {name!r}; shipped: {', '.join(SHIPPED_FOLDERS)}")
    packaged = resources.files("crane_sim").joinpath(_PACKAGE_DATA, name)
    if packaged.is_dir():
        return Path(str(packaged))
    return Path(__file__).resolve().parents[2] / name
