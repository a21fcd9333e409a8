"""What a scenario says about the crane: the URDF, the load link, the inputs and the values it overrides.

The URDF is the source of truth for masses, inertias, damping and limits; the keys of
:data:`OVERRIDES` replace a value only where a scenario names them (``[crane]`` for the control
model, ``[plant]`` for the real crane), so nobody edits the file to change a mass. The table holds
each key's meaning; its allowed range is in :data:`crane_sim.checks.BOUNDS` (the one place of
every numeric key's range).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from crane_sim.checks import number, show
from crane_sim.errors import ScenarioError
from crane_sim.model.shipped import shipped_folder

__all__ = [
    "DEFAULT_URDF",
    "NAME_PATTERN",
    "OVERRIDES",
    "CraneOverrides",
    "CraneParameters",
    "InputSpec",
    "ParameterError",
    "check_override",
]

DEFAULT_URDF = shipped_folder("models") / "crane.urdf"
NAME_PATTERN = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-]*$")
"""Input and coordinate names become CSV columns: a letter or _, then letters, digits, _ . -"""


class ParameterError(ScenarioError):
    """A physical parameter is outside what is allowed; the message names it and its value."""


OVERRIDES: dict[str, str] = {
    "load_mass": "m, the mass of the load (the body the hoist carries)",
    "trolley_mass": "m_t, the mass of the last carrier's body (the trolley)",
    "bridge_mass": "the mass of the first carrier's body (the bridge)",
    "bridge_inertia": "J_b, the first carrier's moment of inertia about its (revolute) axis",
    "winch_radius": "r_w, the winch drum's radius: M_w / r_w on its joint (eq. 2.9)",
    "winch_inertia": "J_w, the winch drum's inertia: J_w / r_w^2 on its joint",
    "gravity": "g, acting along -z",
    "bridge_damping": "D_phi, viscous damping of the first carrier joint",
    "trolley_damping": "D_s, viscous damping of the last carrier joint",
    "hoist_damping_Ns_per_m": "D_alpha / r_w^2 of (2.1), viscous damping of the rope length (the hoist joint) in "
    "N s/m, whatever drives it; a winch's D_alpha on its angle [N m s] is r_w^2 times it",
}
"""Every key a scenario's [crane] and [plant] may override, with its meaning; the allowed range
of each (``crane.<key>``, ``plant.<key>``) is in :data:`crane_sim.checks.BOUNDS`."""


def check_override(key: str, value: Any, table: str) -> float | None:
    """``value`` as a float if allowed for ``table.key`` (None stays None: the URDF's value)."""
    if value is None:
        return None
    try:
        return number(value, f"{table}.{key}")
    except ScenarioError as exc:
        raise ParameterError(str(exc)) from None


def check_name(name: Any, where: str) -> str:
    """An input or coordinate name that can be a CSV column."""
    if not isinstance(name, str) or not NAME_PATTERN.match(name):
        raise ParameterError(
            f"{where}: the name {show(name)} must start with a letter or _ and hold only letters, "
            "digits, _ . - (it names a CSV column)"
        )
    return name


def _winch_value(key: str, value: Any, where: str) -> float | None:
    """A winch datum of [crane.inputs], held to the range of crane.<key> (BOUNDS)."""
    if value is None:
        return None
    number(value, f"{where}.{key}")  # type and finiteness, named as given
    try:
        return number(value, f"crane.{key}")
    except ScenarioError as exc:
        raise ParameterError(f"{where}.{key}: {exc}") from None


@dataclass(frozen=True)
class InputSpec:
    """One control input of ``[crane.inputs]``: its name and the joint it drives.

    Attributes:
        name: the input's name (a CSV column).
        joint: the URDF joint it drives with a generalized force.
        winch_radius: r_w [m] of a winch: the input is a torque M on a drum, the joint feels
            M / r_w (eq. 2.9); None for a direct force or torque.
        winch_inertia: J_w [kg m^2] of the drum, rotor inertia J_w / r_w^2 on the joint
            (None: 0); needs ``winch_radius``.
    """

    name: str
    joint: str
    winch_radius: float | None = None
    winch_inertia: float | None = None

    def __post_init__(self) -> None:
        where = f"crane.inputs.{self.name}"
        check_name(self.name, "crane.inputs")
        if not isinstance(self.joint, str) or not self.joint:
            raise ParameterError(f"{where} must name a joint of the URDF, got {show(self.joint)}")
        radius = _winch_value("winch_radius", self.winch_radius, where)
        inertia = _winch_value("winch_inertia", self.winch_inertia, where)
        if inertia is not None and radius is None:
            raise ParameterError(
                f"{where}: winch_inertia = {show(self.winch_inertia)} needs a winch_radius (the "
                "drum's inertia acts as J_w / r_w^2 on the joint)"
            )
        object.__setattr__(self, "winch_radius", radius)
        object.__setattr__(self, "winch_inertia", inertia)

    @classmethod
    def parse(cls, name: Any, value: Any) -> InputSpec:
        """From a TOML entry: ``F = "s"`` or ``M_w = { joint = "l", winch_radius = 0.1, ... }``."""
        check_name(name, "crane.inputs")
        if isinstance(value, str):
            return cls(name=name, joint=value)
        where = f"crane.inputs.{name}"
        if not isinstance(value, Mapping):
            raise ParameterError(
                f'{where} must be a joint name or a table {{ joint = "...", winch_radius = ..., '
                f"winch_inertia = ... }}, got {show(value)}"
            )
        allowed = ("joint", "winch_radius", "winch_inertia")
        unknown = [k for k in value if k not in allowed]
        if unknown:
            raise ParameterError(
                f"unknown key {where}.{unknown[0]} (= {show(value[unknown[0]])}); allowed keys: "
                f"{', '.join(allowed)}"
            )
        if value.get("joint") is None:
            raise ParameterError(f"{where}.joint is missing: the joint this input drives")
        return cls(name=name, **{k: v for k, v in value.items() if v is not None})

    def to_dict(self) -> dict[str, Any]:
        """The TOML table of this input (None entries left out)."""
        out: dict[str, Any] = {"joint": self.joint}
        if self.winch_radius is not None:
            out["winch_radius"] = self.winch_radius
        if self.winch_inertia is not None:
            out["winch_inertia"] = self.winch_inertia
        return out


@dataclass(frozen=True, kw_only=True)
class CraneOverrides:
    """The keys of :data:`OVERRIDES` as keyword fields (None: keep the URDF's value); shared by the
    scenario's [crane] (:class:`CraneParameters`) and [plant] (the real crane)."""

    load_mass: float | None = None
    trolley_mass: float | None = None
    bridge_mass: float | None = None
    bridge_inertia: float | None = None
    winch_inertia: float | None = None
    winch_radius: float | None = None
    gravity: float | None = None
    bridge_damping: float | None = None
    trolley_damping: float | None = None
    hoist_damping_Ns_per_m: float | None = None

    def check_overrides(self, table: str) -> None:
        """Check every override given (ParameterError naming ``table.key``); store them as floats."""
        for key in OVERRIDES:
            object.__setattr__(self, key, check_override(key, getattr(self, key), table))

    def overrides(self) -> dict[str, float]:
        """The override keys given, with their values."""
        return {key: getattr(self, key) for key in OVERRIDES if getattr(self, key) is not None}


@dataclass(frozen=True)
class CraneParameters(CraneOverrides):
    """The crane of a scenario's ``[crane]`` table; every override None = the URDF's value.

    Attributes:
        urdf: path of the crane URDF (geometry, masses, inertias, damping, limits, inputs).
        load_link: the link whose origin is the output point Φ(q), the point-mass load.
        inputs: the control inputs, or None for the URDF's transmissions.
        load_mass ... hoist_damping_Ns_per_m: see :data:`OVERRIDES`; None keeps the URDF's value
            (gravity: 9.81 m/s², the paper's).

    Construction checks the URDF and the crane it describes (see
    :func:`crane_sim.model.roles.crane_roles`): every mistake is one line naming it.
    """

    urdf: Path = DEFAULT_URDF
    load_link: str = "load"
    inputs: tuple[InputSpec, ...] | None = None

    def __post_init__(self) -> None:
        from crane_sim.model.roles import check_overrides, crane_roles

        self.check_overrides("crane")
        if not isinstance(self.urdf, str | Path) or not str(self.urdf).strip():
            raise ParameterError(
                f"crane.urdf must be a path, got {show(self.urdf)} ({type(self.urdf).__name__})"
            )
        object.__setattr__(self, "urdf", Path(self.urdf))
        if not isinstance(self.load_link, str) or not self.load_link:
            raise ParameterError(f"crane.load_link must be a link name, got {show(self.load_link)}")
        if self.inputs is not None:
            inputs = tuple(self.inputs)
            if not all(isinstance(i, InputSpec) for i in inputs):
                raise ParameterError(
                    f"crane.inputs must be InputSpec entries, got {show(self.inputs)}"
                )
            object.__setattr__(self, "inputs", inputs)
        check_overrides(
            crane_roles(self.urdf, self.load_link, self.inputs), self.overrides(), "crane"
        )

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """The keys of a ``[crane]`` table: the file and its map first, then the overrides."""
        own = ("urdf", "load_link", "inputs")
        return (*own, *(f.name for f in fields(cls) if f.name not in own))
