"""Physical parameters of the crane (paper section 6.2 data as defaults).

One dataclass, one place: the URDF supplies the geometry, these values override its inertial data
(see :func:`crane_sim.model.crane.CraneModel.from_parameters`), so nobody edits the file to change a mass.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

from crane_sim.checks import derived, number, show
from crane_sim.errors import ScenarioError
from crane_sim.model.shipped import shipped_folder

DEFAULT_URDF = shipped_folder("models") / "crane.urdf"


class ParameterError(ScenarioError):
    """A physical parameter is outside what is allowed; the message names it and its value."""


@dataclass(frozen=True)
class CraneParameters:
    """Crane data of eq. (2.1) in SI units; defaults are the paper's (section 6.2, no damping).

    Attributes:
        urdf: path of the crane URDF (geometry and joint names).
        load_mass: m, point-mass load [kg].
        trolley_mass: m_t [kg].
        bridge_inertia: J_b, bridge moment of inertia about the slewing axis [kg m^2].
        winch_inertia: J_w [kg m^2], enters as rotor inertia J_w / r_w^2 on l.
        winch_radius: r_w [m]; winch angle alpha = (l - l0) / r_w.
        gravity: g [m/s^2], acting along -z.
        bridge_damping: D_phi [N m s], torque -D_phi * dphi.
        trolley_damping: D_s [N s/m], force -D_s * ds.
        winch_damping: D_alpha [N m s] on the winch angle, i.e. -(D_alpha / r_w^2) * dl on l.
    """

    urdf: Path = DEFAULT_URDF
    load_mass: float = 100.0
    trolley_mass: float = 10.0
    bridge_inertia: float = 480.0
    winch_inertia: float = 0.1
    winch_radius: float = 0.1
    gravity: float = 9.81
    bridge_damping: float = 0.0
    trolley_damping: float = 0.0
    winch_damping: float = 0.0

    def __post_init__(self) -> None:
        try:
            for f in fields(self):
                if f.name != "urdf":  # ranges: crane_sim.checks.BOUNDS
                    value = number(getattr(self, f.name), f"crane.{f.name}")
                    object.__setattr__(self, f.name, value)
            radius = f"crane.winch_radius = {self.winch_radius:g}"
            for name in ("winch_inertia", "winch_damping"):  # J_w / r_w², D_α / r_w² on l
                value = getattr(self, name)
                on_hoist = value / self.winch_radius**2
                given = f"crane.{name} = {value:g}, {radius}"
                derived(on_hoist, f"crane.{name} / crane.winch_radius²", given)
        except ScenarioError as exc:
            raise ParameterError(str(exc)) from None
        if not isinstance(self.urdf, str | Path):
            raise ParameterError(
                f"crane.urdf must be a path, got {show(self.urdf)} ({type(self.urdf).__name__})"
            )
        object.__setattr__(self, "urdf", Path(self.urdf))
        if not self.urdf.is_file():
            raise ParameterError(f"crane.urdf: file not found: {self.urdf}")
