"""Control: the hybrid controller (5.2) driving a plant, the "real crane" with its own damping and wind.

``mujoco_check`` (the MuJoCo cross-check of the plant) is imported on its own: mujoco is a test dependency.
"""

from crane_sim.control.compiled_loop import simulate
from crane_sim.control.hybrid import (
    ClosedLoopError,
    ClosedLoopResult,
    Gains,
    HybridController,
    simulate_reference,
)
from crane_sim.control.plant import Plant, PlantOptions
from crane_sim.control.wind import WIND_KINDS, GustWind, TableWind

__all__ = [
    "WIND_KINDS",
    "ClosedLoopError",
    "ClosedLoopResult",
    "Gains",
    "GustWind",
    "HybridController",
    "Plant",
    "PlantOptions",
    "TableWind",
    "simulate",
    "simulate_reference",
]
