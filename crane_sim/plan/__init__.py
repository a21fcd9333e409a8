"""Planning: the prescribed load path γ_d(t) with exact derivatives to 4th order.

Straight line (6.1) and cylindrical paths under the rest-to-rest profile (6.2).
"""

from crane_sim.plan.paths import (
    CylindricalPath,
    LinePath,
    RestToRestProfile,
    TrajectoryError,
    make_path,
)

__all__ = ["CylindricalPath", "LinePath", "RestToRestProfile", "TrajectoryError", "make_path"]
