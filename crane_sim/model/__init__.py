"""The crane model: a URDF loaded into Pinocchio with the paper's parameters (2.1), its casadi twin.

M(q), h(q, q̇), Φ(q), C(q), Ċq̇ of eqs. (2.7)-(2.9) from Pinocchio, and the same as exact symbolic expressions.
"""

from crane_sim.model.crane import INPUT_NAMES, PAPER_COORDINATES, CraneEvaluator, CraneModel
from crane_sim.model.parameters import DEFAULT_URDF, CraneParameters, ParameterError
from crane_sim.model.symbolic import SymbolicDynamics, symbolic_dynamics
from crane_sim.model.system import ServoSystem, SystemEvaluator, mass_matrix

__all__ = [
    "DEFAULT_URDF",
    "INPUT_NAMES",
    "PAPER_COORDINATES",
    "CraneEvaluator",
    "CraneModel",
    "CraneParameters",
    "ParameterError",
    "ServoSystem",
    "SymbolicDynamics",
    "SystemEvaluator",
    "mass_matrix",
    "symbolic_dynamics",
]
