"""The crane model: a URDF loaded into Pinocchio with the scenario's overrides (2.1), its casadi twin.

M(q), h(q, q̇), Φ(q), C(q), Ċq̇ of eqs. (2.7)-(2.9) from Pinocchio, the crane's structure (carriers, swing
joints, hoist, load) read from the URDF, and the same dynamics as exact symbolic expressions (the casadi
twin: a run whose compiled code is cached never needs casadi).

The names below are imported on first use (:mod:`crane_sim.lazy`): reading a URDF
(``crane_sim.model.urdf``) does not load Pinocchio's model of it, nor casadi.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from crane_sim.lazy import lazy_exports

if TYPE_CHECKING:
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
    from crane_sim.model.symbolic import SymbolicDynamics, symbolic_dynamics
    from crane_sim.model.system import ServoSystem, SystemEvaluator, mass_matrix

_EXPORTS = {
    "DEFAULT_URDF": "crane_sim.model.parameters",
    "OVERRIDES": "crane_sim.model.parameters",
    "CraneEvaluator": "crane_sim.model.crane",
    "CraneInput": "crane_sim.model.roles",
    "CraneModel": "crane_sim.model.crane",
    "CraneParameters": "crane_sim.model.parameters",
    "CraneRoles": "crane_sim.model.roles",
    "InputSpec": "crane_sim.model.parameters",
    "JointLimits": "crane_sim.model.crane",
    "ParameterError": "crane_sim.model.parameters",
    "PhysicalValue": "crane_sim.model.crane",
    "RopeKinematics": "crane_sim.model.kinematics",
    "ServoSystem": "crane_sim.model.system",
    "SymbolicDynamics": "crane_sim.model.symbolic",
    "SystemEvaluator": "crane_sim.model.system",
    "crane_roles": "crane_sim.model.roles",
    "mass_matrix": "crane_sim.model.system",
    "symbolic_dynamics": "crane_sim.model.symbolic",
}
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
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
