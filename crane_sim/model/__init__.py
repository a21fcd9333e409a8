"""The crane model: a URDF loaded into Pinocchio with the scenario's overrides (2.1), its casadi twin.

M(q), h(q, q̇), Φ(q), C(q), Ċq̇ of eqs. (2.7)-(2.9) from Pinocchio, the crane's structure (carriers, swing
joints, hoist, load) read from the URDF, and the same dynamics as exact symbolic expressions (the casadi
twin, imported on first use: a run whose compiled code is cached never needs casadi).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from crane_sim.model.crane import CraneEvaluator, CraneModel, JointLimits, PhysicalValue
from crane_sim.model.kinematics import RopeKinematics
from crane_sim.model.parameters import (
    DEFAULT_URDF,
    OVERRIDES,
    CraneParameters,
    InputSpec,
    ParameterError,
)
from crane_sim.model.roles import CraneInput, CraneRoles, crane_roles
from crane_sim.model.system import ServoSystem, SystemEvaluator, mass_matrix

if TYPE_CHECKING:
    from crane_sim.model.symbolic import SymbolicDynamics, symbolic_dynamics

__all__ = [
    "DEFAULT_URDF",
    "OVERRIDES",
    "CraneEvaluator",
    "CraneInput",
    "CraneModel",
    "CraneParameters",
    "CraneRoles",
    "InputSpec",
    "JointLimits",
    "ParameterError",
    "PhysicalValue",
    "RopeKinematics",
    "ServoSystem",
    "SymbolicDynamics",
    "SystemEvaluator",
    "crane_roles",
    "mass_matrix",
    "symbolic_dynamics",
]


def __getattr__(name: str) -> Any:
    if name not in ("SymbolicDynamics", "symbolic_dynamics"):
        raise AttributeError(f"module 'crane_sim.model' has no attribute {name!r}")
    from crane_sim.model import symbolic

    return getattr(symbolic, name)
