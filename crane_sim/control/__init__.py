"""Control: the hybrid controller (5.2) driving a plant, the "real crane" with its own damping and wind.

``mujoco_check`` (the MuJoCo cross-check of the plant) is imported on its own: mujoco is a test dependency.
The names below are imported on first use (:mod:`crane_sim.lazy`): the wind models
(``crane_sim.control.wind``) need only numpy, the plant and the controller Pinocchio.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from crane_sim.lazy import lazy_exports

if TYPE_CHECKING:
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

_EXPORTS = {
    "WIND_KINDS": "crane_sim.control.wind",
    "ClosedLoopError": "crane_sim.control.hybrid",
    "ClosedLoopResult": "crane_sim.control.hybrid",
    "Gains": "crane_sim.control.hybrid",
    "GustWind": "crane_sim.control.wind",
    "HybridController": "crane_sim.control.hybrid",
    "Plant": "crane_sim.control.plant",
    "PlantOptions": "crane_sim.control.plant",
    "TableWind": "crane_sim.control.wind",
    "simulate": "crane_sim.control.compiled_loop",
    "simulate_reference": "crane_sim.control.hybrid",
}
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
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
