"""Inverse dynamics: the control that makes the load follow its path, from the servo DAE or the closed form.

The DAE (4.1)-(4.2) by BDF-k Newton (5.1) compiled to C, the flatness closed form, reactions (2.10), feasibility.
"""

from crane_sim.inverse.feasibility import check_motion
from crane_sim.inverse.flatness import FlatnessSolver, FlatSolution
from crane_sim.inverse.reactions import constraint_reactions
from crane_sim.inverse.servo import (
    BDF_COEFFICIENTS,
    ServoEquations,
    ServoOptions,
    ServoResult,
    ServoSolver,
    partition_condition,
)

__all__ = [
    "BDF_COEFFICIENTS",
    "FlatSolution",
    "FlatnessSolver",
    "ServoEquations",
    "ServoOptions",
    "ServoResult",
    "ServoSolver",
    "check_motion",
    "constraint_reactions",
    "partition_condition",
]
